"""G5 cubic splines timed as LinuxCNC and Marlin run them (toolpath.motion.splines), by hand.

LinuxCNC (emccanon NURBS_FEED): 16 equal parameter steps, each a biarc. Marlin (cubic_b_spline): adaptive
parameter steps, each a line planned with the step in t as its length. Grbl has no G5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolpath.errors import InputError
from toolpath.motion import load_machine, predict, splines
from toolpath.motion import program as prog
from toolpath.motion.program import read_program

K = 4 * (math.sqrt(2) - 1) / 3          # the Bézier quarter circle's handle length (radius 1)


def quarter(radius=10.0):
    r = radius
    return np.array([[r, 0.0], [r, K * r], [K * r, r], [0.0, r]])


def test_reader_takes_control_points_and_mirrors_them():
    m = read_program("G21 G90 G17\nG0 X1 Y2\nG5 X5 Y2 I1 J1 P-1 Q1 F600\nG5 X9 Y2 P-1 Q-1\nM2\n")
    assert m.kind.tolist() == [prog.RAPID, prog.SPLINE, prog.SPLINE]
    assert m.control[1].tolist() == [2.0, 3.0, 4.0, 3.0]
    # no I J after a G5: the first control point mirrors the previous second one (LinuxCNC's cycle_i/j)
    assert m.control[2].tolist() == [6.0, 1.0, 8.0, 1.0]


@pytest.mark.parametrize("text, words", [
    ("G18\nG5 X1 I0 J1 P0 Q1 F100\n", "XY plane"),
    ("G5 X1 Z1 I0 J1 P0 Q1 F100\n", "Z word"),
    ("G5 X1 I0 P0 Q1 F100\n", "both I and J"),
    ("G5 X1 I0 J1 P0 F100\n", "both P and Q"),
    ("G5 X1 P0 Q1 F100\n", "unless it follows another G5"),
])
def test_reader_refuses_what_linuxcnc_refuses(text, words):
    with pytest.raises(InputError, match=words):
        read_program("G21 G90\n" + text, "p.nc")


def test_linuxcnc_biarcs_follow_the_curve():
    p = quarter()
    pieces = splines.linuxcnc_pieces(p)
    assert len(pieces) == 2 * splines.LINUXCNC_STEPS
    ends = np.array([e for _, e, _ in pieces])
    # every second arc ends on the curve at u = k / 16; consecutive arcs meet tangentially
    u = np.arange(1, 17) / 16
    assert np.allclose(ends[1::2], splines.bezier(p, u), atol=1e-12)
    start = p[0]
    prev_dir = None
    length = 0.0
    for kind, end, centre in pieces:
        assert kind == prog.CCW
        r0, r1 = start - centre, end - centre
        assert np.hypot(*r0) == pytest.approx(np.hypot(*r1), rel=1e-12)
        out = np.array([-r0[1], r0[0]]) / np.hypot(*r0)
        if prev_dir is not None:
            assert out @ prev_dir == pytest.approx(1.0, abs=1e-9)
        prev_dir = np.array([-r1[1], r1[0]]) / np.hypot(*r1)
        # each arc near the radius 10 the curve approximates (the Bézier's radius of curvature runs from
        # r (2/3)^-1 K^2 / (1 - K) = 1.022 r at its ends to 0.98 r mid-way)
        assert abs(np.hypot(*r0) - 10.0) < 0.25
        length += np.hypot(*r0) * math.atan2(r0[0] * r1[1] - r0[1] * r1[0], r0 @ r1)
        start = end
    # the arcs' length is the curve's (Gauss-Legendre over the Bézier's speed)
    x, w = np.polynomial.legendre.leggauss(40)
    t = 0.5 * (x + 1)
    d = 3 * ((1 - t) ** 2)[:, None] * (p[1] - p[0]) + 6 * ((1 - t) * t)[:, None] * (p[2] - p[1]) \
        + 3 * (t ** 2)[:, None] * (p[3] - p[2])
    assert length == pytest.approx(0.5 * np.sum(w * np.linalg.norm(d, axis=1)), rel=1e-6)


def test_linuxcnc_straight_spline_is_lines_and_runs_at_the_feed():
    # control points on the chord, evenly: 16 collinear lines, tangent joints; F1200 = 20 mm/s, 508 mm/s^2
    text = "G21 G90 G64\nG5 X12 Y0 I4 J0 P-4 Q0 F1200\nM2\n"
    moves = splines.expand(read_program(text), "linuxcnc")
    assert (moves.kind == prog.LINE).sum() == 16
    r = predict(text, load_machine("linuxcnc"))
    assert r["time"] == pytest.approx(12 / 20 + 20 / 508, rel=1e-9)


def test_marlin_plans_the_parameter_not_the_length():
    # A straight G5 of 3 mm with even control points: Marlin's steps double to 0.2 (the curve is straight),
    # 5 lines of 0.6 mm, each planned as 0.2 "mm" long: the planner moves t at F = 10/s (F600), so the tool
    # runs at 30 mm/s; accelerations (3000 mm/s^2) shrink to 1000 in t's scale. One trapezoid in t:
    # 1 / 10 + 10 / 1000 s (axis rates, 300 mm/s, allow 100 in t's scale: no cap).
    pieces = splines.marlin_pieces(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]))
    assert [round(h, 12) for _, h in pieces] == [0.2] * 5
    r = predict("G21 G90\nG5 X3 Y0 I1 J0 P-1 Q0 F600\nM2\n", load_machine("marlin"))
    assert r["time"] == pytest.approx(1 / 10 + 10 / 1000, rel=1e-9)
    assert r["max_speed"] == pytest.approx(30 * 60, rel=1e-9)
    assert r["ideal_time"] == pytest.approx(3 / 10, rel=1e-9)      # L/F as programmed
    assert any("parameter" in w for w in r["warnings"])


def test_marlin_refines_where_the_curve_bends():
    pieces = splines.marlin_pieces(quarter(50.0))
    ends = np.array([e for e, _ in pieces])
    starts = np.vstack([quarter(50.0)[:1], ends[:-1]])
    # each chord's midpoint is within 0.1 mm (sum of |dx|, |dy|) of the curve's point halfway in t
    t = np.cumsum([h for _, h in pieces])
    mid = splines.bezier(quarter(50.0), t - 0.5 * np.array([h for _, h in pieces]))
    assert np.all(np.sum(np.abs(mid - 0.5 * (starts + ends)), axis=1) <= splines.MARLIN_SIGMA + 1e-12)
    assert t[-1] == pytest.approx(1.0)
    assert len(pieces) > 5


def test_grbl_refuses_g5_with_the_line():
    with pytest.raises(InputError, match="Grbl 1.1 has no G5") as e:
        predict("G21 G90\nG1 X1 F100\nG5 X3 Y0 I1 J0 P-1 Q0\nM2\n", load_machine("grbl"), "p.nc")
    assert e.value.line == 3
