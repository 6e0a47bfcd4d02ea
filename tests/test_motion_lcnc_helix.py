"""The LinuxCNC model at joints next to helical arcs, where LinuxCNC 2.9 makes no blend arc (the plane of the
two tangents is not the arc's: tpCreateArcArcBlend's coplanarity checks) and takes a parabolic blend or a
tangent joint instead (tpChooseBestBlend). Worked by hand from the rules of tp.c / tc.c / blendmath.c.

Factory profile (sim/axis/axis_mm.ini): 30.48 mm/s and 508 mm/s^2 per axis, 1 ms servo period.
The path: a planar quarter circle of radius 10 mm (X10 Y0 to X0 Y10), then a quarter that rises 1 mm (to
X-10 Y0 Z1). In the plane the joint is smooth; the rise kinks the tangent by atan(1 / (5 pi)) = 3.6 degrees
in the vertical plane, which is not the arcs' plane.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolpath.motion import linuxcnc, linuxcnc_blend, load_machine
from toolpath.motion.program import read_program

LC = load_machine("linuxcnc")
A, R, F = 508.0, 10.0, 20.0           # axis acceleration, radius, feed (F1200)
QUARTER = R * math.pi / 2
STRETCH = math.hypot(QUARTER, 1.0) / QUARTER   # emccanon spreads the plane's limits over the helix
PROGRAM = ("G21 G90 G17\nG0 X10 Y0\nG64 P{p}\nG3 X0 Y10 I-10 J0 F1200\nG3 X-10 Y0 Z{z} I0 J-10\nM2\n")


def run(p="0.001", z="1"):
    r = linuxcnc.simulate(read_program(PROGRAM.format(p=p, z=z)), LC)
    feed = ~r["blocks"]["rapid"]
    return {k: r[k][feed] for k in ("time", "peak", "entry", "exit")} | {"length": r["blocks"]["length"][feed]}


def by_hand(tol):
    """The parabolic blend's speed and the arcs' accelerations, step by step."""
    # Both arcs run with half their acceleration (the parabolic blend), 254 mm/s^2; pmCircleActualMaxVel
    # leaves the tangential share sqrt(1 - (a_n / a)^2) of it, a_n = v^2 / r at the arc's top speed 30.48
    # mm/s. The helix has both stretched by its length over its planar length.
    def tangential(overall, v):
        return overall * math.sqrt(1 - (v ** 2 / R / overall) ** 2)
    a1, a2 = tangential(0.5 * A, 30.48), tangential(0.5 * A * STRETCH, 30.48 * STRETCH)
    # "Acceleration directions": the first arc's planar tangent at its end (-1, 0); the second's planar
    # tangent weighted by its acceleration plus the inward normal weighted by (F / 2)^2 / r = 10 mm/s^2.
    alpha = math.atan2((0.5 * F) ** 2 / R, 0.5 * A * STRETCH)
    cos_theta = math.cos((math.pi - alpha) / 2)
    # Blend speed: the feed, unless the tolerance caps it at 2 sqrt(a1 T / cos(theta)).
    v_b = min(F, 2 * math.sqrt(a1 * tol / cos_theta))
    return v_b, a1, a2


def test_helical_arc_joint_has_no_blend_arc():
    arcs = {"arc": np.array([True, True]), "turn_axis": np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])}
    lines = {"arc": np.array([False, False]), "turn_axis": np.zeros((2, 3))}
    t1 = np.array([[-1.0, 0.0, 0.0]])
    rising = np.array([[-QUARTER, 0.0, 1.0]]) / math.hypot(QUARTER, 1.0)
    turning = np.array([[-math.cos(0.05), -math.sin(0.05), 0.0]])     # a kink in the arcs' own plane
    assert not linuxcnc_blend.coplanar(t1, rising, arcs)[0]
    assert linuxcnc_blend.coplanar(t1, turning, arcs)[0]
    assert linuxcnc_blend.coplanar(t1, rising, lines)[0]                # two lines are always coplanar
    # the model: no blend arc, so no element of blend-arc length R * phi between the arcs
    g = linuxcnc._segments(read_program(PROGRAM.format(p="0.001", z="1")), LC)
    feed = ~g["rapid"]
    assert np.allclose(g["t_out"][feed][0], t1[0]) and np.allclose(g["t_in"][feed][1], rising[0])


def test_parabolic_blend_speed_and_time_by_hand():
    v_b, a1, a2 = by_hand(0.001)
    assert v_b == pytest.approx(6.94, abs=0.01)            # far below the feed: the tolerance binds
    r = run()
    # three pieces: the first arc less d, the blend (2 d at v_b), the second arc less d
    d = v_b ** 2 / (2 * a1)
    assert len(r["time"]) == 3
    assert r["length"][1] == pytest.approx(2 * d, rel=1e-9)
    assert r["peak"][1] == pytest.approx(v_b, rel=1e-9)
    assert r["exit"][0] == pytest.approx(v_b, rel=1e-9) and r["entry"][2] == pytest.approx(v_b, rel=1e-9)
    L1, L2 = QUARTER - d, QUARTER * STRETCH - d
    t1 = F / a1 + (F - v_b) / a1 + (L1 - F ** 2 / (2 * a1) - (F ** 2 - v_b ** 2) / (2 * a1)) / F
    t2 = (F - v_b) / a2 + F / a2 + (L2 - (F ** 2 - v_b ** 2) / (2 * a2) - F ** 2 / (2 * a2)) / F
    assert r["time"].sum() == pytest.approx(t1 + 2 * d / v_b + t2, rel=1e-9)


def test_looser_tolerance_blends_at_the_feed():
    v_b, a1, a2 = by_hand(0.1)
    assert v_b == F
    r = run(p="0.1")
    assert r["peak"][1] == pytest.approx(F, rel=1e-9)
    # the feed holds from the first ramp to the last; still a parabolic blend: both arcs ramp at half
    # their acceleration (times their tangential share)
    t = (QUARTER + QUARTER * STRETCH) / F + F / (2 * a1) + F / (2 * a2)
    assert r["time"].sum() == pytest.approx(t, rel=1e-9)


def test_planar_quarters_are_tangent():
    # Without the rise the joint is smooth: no blend, the feed holds through it.
    r = run(z="0")
    assert len(r["time"]) == 2
    assert r["exit"][0] == pytest.approx(F, rel=1e-9)


def test_slight_rise_is_a_tangent_joint_at_the_kink_velocity():
    # A rise of 0.05 mm kinks the tangent by only 0.18 degrees: tpChooseBestBlend then prefers the tangent
    # joint. tpSetupTangent's kink velocity: v = min(1.2 F, 30.48) = 24 mm/s, a_inst = v / T + a (the second
    # arc's, stretched), the direction change needs a_inst sin(kink) of Z, over Z's 508 and over the arcs'
    # tangential share 0.5: kink velocity = v 0.1 / that. The parabolic blend, valued at half its speed
    # (within P0.001 about 2.3 mm/s), is slower.
    h = 0.05
    stretch = math.hypot(QUARTER, h) / QUARTER
    sin_kink = h / math.hypot(QUARTER, h)
    a_inst = 24.0 / 0.001 + A * stretch
    acc_scale = a_inst * sin_kink / A / 0.5
    kink_vel = 24.0 * 0.1 / acc_scale
    assert 7 < kink_vel < 9
    r = run(z=str(h))
    assert len(r["time"]) == 2                                # no blend element between the arcs
    assert r["exit"][0] == pytest.approx(kink_vel, rel=1e-9)
