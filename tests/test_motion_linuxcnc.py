"""The LinuxCNC planner model (toolpath.motion.linuxcnc) against hand-worked cases.

Factory profile (sim/axis/axis_mm.ini): 30.48 mm/s and 508 mm/s^2 per axis, 1 ms servo period.
"""

from __future__ import annotations

import math

import pytest

from toolpath.motion import load_machine, predict
from toolpath.motion import linuxcnc
from toolpath.motion.program import read_program

LC = load_machine("linuxcnc")


def run(text):
    return linuxcnc.simulate(read_program(text), LC)


def test_one_line_trapezoid_and_axis_cap():
    # F1200 = 20 mm/s: ramps of 20/508 s each way cover 20^2/508 mm; the rest cruises: 100/20 + 20/508.
    r = run("G21 G90\nG1 X100 F1200\nM2\n")
    assert r["time"].sum() == pytest.approx(100 / 20 + 20 / 508, rel=1e-12)
    # F2400 = 40 mm/s is above X's 30.48 mm/s
    rep = predict("G21 G90\nG1 X100 F2400\nM2\n", LC)
    assert rep["max_speed"] == pytest.approx(30.48 * 60)
    assert rep["over_feed"]["count"] == 1


def test_short_segment_needs_one_servo_period():
    # 0.01 mm can be crossed at most at 0.01 / 1.02 ms = 9.8 mm/s (TP_MIN_SEGMENT_CYCLES).
    text = "G21 G90 G64\nG1 X5 F1200\n" + "".join(f"X{5 + 0.01 * (k + 1):.2f}\n" for k in range(50)) + "X20\nM2\n"
    r = run(text)
    short = r["blocks"]["length"] < 0.02
    assert short.sum() >= 40
    assert r["peak"][short].max() <= 0.01 / 1.02e-3 * (1 + 1e-9)


def test_exact_stop_corner_is_two_trapezoids():
    r = run("G21 G90 G61.1\nG1 X10 F1200\nY10\nM2\n")
    one = 10 / 20 + 20 / 508
    assert r["time"].sum() == pytest.approx(2 * one, rel=1e-12)


def test_blended_right_angle_corner_speed_by_hand():
    # G64 P0.01 at a 90 degree corner: half-angle theta = 45 deg, h = T / (1 - sin theta),
    # d = h cos theta (well under half of each 10 mm line), R = d tan theta, v = sqrt(0.866 a R).
    T = 0.01
    theta = math.pi / 4
    d = math.cos(theta) * T / (1 - math.sin(theta))
    R = d * math.tan(theta)
    v = math.sqrt(math.sqrt(0.75) * 508 * R)
    r = run("G21 G90 G64 P0.01\nG1 X10 F1200\nY10\nM2\n")
    assert min(r["peak"]) == pytest.approx(v, rel=1e-9)
    assert len(r["time"]) == 3                      # line, blend arc, line
    assert r["blocks"]["length"][1] == pytest.approx(R * math.pi / 2, rel=1e-9)
    stopped = run("G21 G90 G61.1\nG1 X10 F1200\nY10\nM2\n")
    assert r["time"].sum() < stopped["time"].sum()


def test_arc_speed_is_limited_by_normal_acceleration():
    # r = 1 mm: v <= sqrt(0.866 * 508 * 1) = 20.97 mm/s although F2000 asks 33 mm/s.
    r = run("G21 G90\nG0 X1\nG2 X1 Y0 I-1 J0 F2000\nM2\n")
    assert r["peak"][1] == pytest.approx(math.sqrt(math.sqrt(0.75) * 508 * 1.0), rel=1e-9)


def test_dwell_is_counted_exactly():
    rep = predict("G21 G90\nG1 X10 F1200\nG4 P0.3\nX20\nM2\n", LC)
    assert rep["time"] == pytest.approx(2 * (10 / 20 + 20 / 508) + 0.3, rel=1e-12)
