"""The LinuxCNC model's blends where it disagreed with LinuxCNC 2.9's own planner (benchmarks/linuxcnc_time.py):
short line remnants consumed into blend arcs, and kinked joints between G2/G3 arcs blended, not stopped.

Factory profile (sim/axis/axis_mm.ini): 30.48 mm/s and 508 mm/s^2 per axis, 1 ms servo period. The checks
are by hand: on these paths every blend is fast enough that the feed binds, so the time is the path's length
over the feed plus the ramps from and to rest: v / (2 a) each, a between the blend arcs' half and the lines'
full 508 mm/s^2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolpath.motion import linuxcnc, load_machine
from toolpath.motion.program import read_program

LC = load_machine("linuxcnc")
F = 20.0                     # mm/s (F1200)
A_ARC = 0.5 * 508.0          # a blend arc accelerates at half the axes' limit (BLEND_ACC_RATIO_TANGENTIAL)


def run(text):
    return linuxcnc.simulate(read_program(text), LC)


def polygon(n, radius, start_deg=0.0):
    ang = np.radians(start_deg) + np.arange(n + 1) * 0.1
    return np.column_stack([radius * np.cos(ang), radius * np.sin(ang)])


def test_short_remnants_between_blend_arcs_are_consumed():
    # Chords of 0.17 mm turning 0.1 rad each, G64 P0.002: each blend arc takes d = cos(th) P / (1 - sin(th))
    # = 0.08 mm off both ends (th = (pi - 0.1) / 2), so 0.01 mm of each chord is left. Held to one servo
    # period that remnant could be crossed at 0.01 / 1.02 ms = 9.8 mm/s only; LinuxCNC folds it into the
    # next blend arc (it crosses it in under 4 periods), so the feed holds all the way.
    th = (math.pi - 0.1) / 2
    d = math.cos(th) * 0.002 / (1 - math.sin(th))
    radius = 0.17 / (2 * math.sin(0.05))
    pts = polygon(300, radius)
    chord = np.linalg.norm(pts[1] - pts[0])
    assert chord == pytest.approx(0.17)
    assert 0.005 < chord - 2 * d < 0.015
    body = "".join(f"X{x:.6f} Y{y:.6f}\n" for x, y in pts[1:])
    r = run(f"G21 G90 G64 P0.002\nG0 X{pts[0, 0]:.6f} Y{pts[0, 1]:.6f}\nG1 F1200\n{body}M2\n")
    feed_part = r["blocks"]["rapid"] == 0
    t = r["time"][feed_part].sum()
    length = r["blocks"]["length"][feed_part].sum()
    assert length / F + F / 508.0 - 1e-9 <= t <= length / F + F / A_ARC + 1e-9
    at_feed = r["peak"][feed_part] >= F * (1 - 1e-9)
    assert r["blocks"]["length"][feed_part][at_feed].sum() > 0.95 * length
    # what the blend arcs replace is about a chord's worth of path each: none is lost or doubled
    assert length == pytest.approx(300 * chord, rel=0.01)


def test_kinked_arc_joints_are_blended_at_speed():
    # 8 arcs of radius 50 mm, 6 mm long, each joint kinked by 3 degrees (toolpath's --arcs output kinks by
    # up to a few degrees within its tolerance). A blend within P0.01 has R = d / tan(1.5 deg) with
    # d = 4 P / 0.052 ~ 0.76 mm, so R ~ 29 mm and sqrt(0.866 a R) ~ 113 mm/s: the feed binds. (Taken as
    # kinks, 3 degrees at 20 mm/s need 20 / 1 ms * 0.052 / 508 ~ 2 times the axes' acceleration: under
    # 2 mm/s.)
    r0, travel, kink = 50.0, 6.0 / 50.0, math.radians(3.0)
    pos, heading = np.zeros(2), 0.0
    lines = ["G21 G90 G64 P0.01", "G1 X0 Y0 F1200"]
    total = 0.0
    for _ in range(8):
        normal = np.array([-math.sin(heading), math.cos(heading)])       # CCW: the centre on the left
        centre = pos + r0 * normal
        rel = pos - centre
        ang = math.atan2(rel[1], rel[0]) + travel
        end = centre + r0 * np.array([math.cos(ang), math.sin(ang)])
        lines.append(f"G3 X{end[0]:.6f} Y{end[1]:.6f} I{centre[0] - pos[0]:.6f} J{centre[1] - pos[1]:.6f}")
        total += r0 * travel
        pos, heading = end, heading + travel - kink                        # the next arc starts turned back
    r = run("\n".join(lines) + "\nM2\n")
    length = r["blocks"]["length"].sum()
    assert length == pytest.approx(total, rel=0.01)
    t = r["time"].sum()
    assert length / F + F / 508.0 - 1e-9 <= t <= length / F + F / A_ARC + 1e-9
    assert r["exit"][:-1].min() > 0.9 * F


def ccw_arc(pos, heading, r, sweep):
    """End point, centre offset (I, J) and end heading of a G3 arc from ``pos`` heading ``heading``."""
    centre = pos + r * np.array([-math.sin(heading), math.cos(heading)])
    end = centre + r * np.array([math.sin(heading + sweep), -math.cos(heading + sweep)])
    return end, centre - pos, heading + sweep


def test_convex_arc_joint_blend_uses_the_secant_by_hand():
    # Two G3 arcs (r 5 mm, 0.6 rad each) meeting at a 10 degree kink that turns the way they do
    # ("convex", blendInit3FromArcArc): phi1_max = 2/3 of the first arc, phi2_max = 1/3 of the second;
    # theta = theta_tan - phi_max / 4 for each; usable lengths r sin(phi_max / 4); then
    # blendComputeParameters: d = min(L1, L2, cos(theta) P / (1 - sin(theta))), R = d tan(theta),
    # v = sqrt(0.866 a R) -- under the feed here, so it is the blend arc's speed.
    r, sweep, kink = 5.0, 0.6, math.radians(10.0)
    end1, ij1, h = ccw_arc(np.zeros(2), 0.0, r, sweep)
    end2, ij2, _ = ccw_arc(end1, h + kink, r, sweep)
    text = (f"G21 G90 G64 P0.01\nG1 X0 Y0 F1200\nG3 X{end1[0]:.6f} Y{end1[1]:.6f} I{ij1[0]:.6f} J{ij1[1]:.6f}\n"
            f"G3 X{end2[0]:.6f} Y{end2[1]:.6f} I{ij2[0]:.6f} J{ij2[1]:.6f}\nM2\n")
    theta_tan = (math.pi - kink) / 2
    phi1, phi2 = 2 * sweep / 3, sweep / 3
    theta = theta_tan - max(phi1, phi2) / 4
    d = min(r * math.sin(phi1 / 4), r * math.sin(phi2 / 4), math.cos(theta) * 0.01 / (1 - math.sin(theta)))
    v = math.sqrt(math.sqrt(0.75) * 508 * d * math.tan(theta))
    assert 5 < v < F                                   # the blend, not the feed, binds
    res = run(text)
    assert len(res["time"]) == 3                       # arc, blend arc, arc
    assert res["peak"][1] == pytest.approx(v, rel=1e-6)
    # taken along the tangents (no secant) the same corner would blend faster: the rule matters here
    d_tan = min(r * phi1, r * phi2, math.cos(theta_tan) * 0.01 / (1 - math.sin(theta_tan)))
    assert math.sqrt(math.sqrt(0.75) * 508 * d_tan * math.tan(theta_tan)) > 1.5 * v
