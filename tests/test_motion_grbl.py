"""The Grbl planner model (toolpath.motion.grbl) against hand-worked cases and a literal port of planner.c.

Factory Grbl: 500 mm/min = 8.333 mm/s per axis, 10 mm/s^2, junction deviation 0.01 mm, arcs 0.002 mm.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from tests.conftest import run_cli
from toolpath.errors import InputError
from toolpath.motion import load_machine, predict
from toolpath.motion import grbl
from toolpath.motion.program import read_program

GRBL = load_machine("grbl")
# No step rounding: the hand-worked numbers below are for exact lengths.
EXACT = replace(GRBL, steps_per_mm=None)


def run(text, machine=EXACT):
    return grbl.simulate(read_program(text), machine)


def test_one_line_is_a_trapezoid_worked_by_hand():
    # F300 = 5 mm/s, a = 10 mm/s^2: 0.5 s and 1.25 mm to get up to speed, the same to stop,
    # 7.5 mm cruising at 5 mm/s (1.5 s): 2.5 s.
    r = run("G21 G90\nG1 X10 F300\nM2\n")
    assert r["time"].sum() == pytest.approx(2.5, rel=1e-12)
    assert r["peak"][0] == pytest.approx(5.0)
    # 1 mm never reaches 5 mm/s: a triangle, peak sqrt(a L) = sqrt(10), time 2 sqrt(L / a).
    r = run("G21 G90\nG1 X1 F300\nM2\n")
    assert r["time"].sum() == pytest.approx(2 * math.sqrt(0.1), rel=1e-12)
    assert r["peak"][0] == pytest.approx(math.sqrt(10))
    assert r["binds"][0] == "acceleration"


def ramp_time(u, w, v, a, length):
    """Accelerate u -> v, cruise, decelerate v -> w, by hand (assumes there is room to cruise)."""
    d = (v * v - u * u) / (2 * a) + (v * v - w * w) / (2 * a)
    assert d <= length
    return (v - u) / a + (v - w) / a + (length - d) / v


def test_junction_speed_of_two_lines_at_right_angles():
    # theta = 90 deg: cos(theta) = -u1.u2 = 0, sin(theta/2) = sqrt(1/2). The junction's direction is
    # (-1, 1)/sqrt(2): each axis takes 1/sqrt(2) of it, so a_j = 10 sqrt(2).
    # v^2 = a_j * delta * s / (1 - s) (planner.c).
    s = math.sqrt(0.5)
    vj = math.sqrt(10 * math.sqrt(2) * 0.01 * s / (1 - s))
    r = run("G21 G90\nG1 X10 F300\nY10\nM2\n")
    assert r["exit"][0] == pytest.approx(vj, rel=1e-12)
    assert r["entry"][1] == pytest.approx(vj, rel=1e-12)
    expected = ramp_time(0, vj, 5, 10, 10) + ramp_time(vj, 0, 5, 10, 10)
    assert r["time"].sum() == pytest.approx(expected, rel=1e-12)
    # 60 degrees off straight on (theta = 120 deg between the directions): faster corner.
    r = run("G21 G90\nG1 X10 F300\nX15 Y8.660254037844386\nM2\n")
    theta = math.radians(120)
    s = math.sin(theta / 2)
    ju = np.array([0.5 - 1, math.sqrt(3) / 2]) / np.linalg.norm([0.5 - 1, math.sqrt(3) / 2])
    a_j = min(10 / abs(ju[0]), 10 / abs(ju[1]))
    assert r["exit"][0] == pytest.approx(math.sqrt(a_j * 0.01 * s / (1 - s)), rel=1e-9)


def test_junction_is_also_capped_by_the_slower_block():
    # Straight on (no junction limit), F300 then F120: entry of the second at most 2 mm/s.
    r = run("G21 G90\nG1 X10 F300\nX20 F120\nM2\n")
    assert r["entry"][1] == pytest.approx(2.0)
    expected = ramp_time(0, 2, 5, 10, 10) + ramp_time(2, 0, 2, 10, 10)
    assert r["time"].sum() == pytest.approx(expected, rel=1e-12)


def test_per_axis_limits_on_a_diagonal():
    # Direction (2, 1)/sqrt(5): X moves 2/sqrt(5) of the path speed, so X binds:
    # v <= 8.333 * sqrt(5)/2 = 9.317 mm/s (F2000 = 33.3 mm/s asked), a <= 10 sqrt(5)/2 = 11.18 mm/s^2.
    r = run("G21 G90\nG1 X20 Y10 F2000\nM2\n")
    v = (500 / 60) * math.sqrt(5) / 2
    a = 10 * math.sqrt(5) / 2
    length = math.hypot(20, 10)
    assert r["peak"][0] == pytest.approx(v)
    assert r["time"].sum() == pytest.approx(ramp_time(0, 0, v, a, length), rel=1e-12)
    assert r["binds"][0] == "machine_velocity"
    rep = predict("G21 G90\nG1 X20 Y10 F2000\nM2\n", GRBL)
    assert rep["over_feed"]["count"] == 1
    assert rep["over_feed"]["machine_limit"] == pytest.approx(v * 60, rel=1e-3)
    assert "above what the machine can do" in rep["warnings"][0]


def test_rapids_run_at_the_axis_limited_rate():
    r = run("G21 G90\nG0 X30 Y30\nM2\n")
    v = (500 / 60) * math.sqrt(2)
    a = 10 * math.sqrt(2)
    assert r["time"].sum() == pytest.approx(ramp_time(0, 0, v, a, 30 * math.sqrt(2)), rel=1e-12)


def test_arc_split_count_is_mc_arcs_formula():
    # Full circle, r = 5: floor(|0.5 * 2 pi * 5| / sqrt(0.002 * (10 - 0.002))) = floor(111.13) = 111.
    by_hand = math.floor(0.5 * 2 * math.pi * 5 / math.sqrt(0.002 * (2 * 5 - 0.002)))
    assert by_hand == 111
    assert grbl.arc_segments(2 * math.pi, 5.0, 0.002) == by_hand
    b = grbl.blocks(read_program("G21 G90\nG0 X5\nG2 X5 Y0 I-5 J0 F300\nM2\n"), EXACT)
    assert len(b["length"]) == 1 + by_hand
    # Independent check on the chords: equal angles 2 pi / n, end points on the circle. Grbl floors the
    # count, so its chords' sagitta r (1 - cos(phi / 2)) is a little over $12 (one chord more would be
    # within it).
    chord = b["length"][1:]
    phi = 2 * np.arcsin(chord / (2 * 5))
    np.testing.assert_allclose(phi, 2 * np.pi / by_hand, rtol=1e-9)
    sagitta = 5 * (1 - np.cos(phi / 2))
    assert np.all(sagitta > 0.002) and np.all(sagitta < 0.002 * 1.02)
    assert 5 * (1 - np.cos(np.pi / (by_hand + 1))) <= 0.002
    assert chord.sum() == pytest.approx(2 * 5 * by_hand * math.sin(math.pi / by_hand), rel=1e-9)


def test_arc_too_small_to_split_is_one_line():
    # a 90 degree arc of radius 0.001: floor(0.5 * pi/2 * 0.001 / sqrt(0.002 * 0)) -> tolerance > radius:
    # sqrt of a negative is not taken; radius 0.01: floor(0.00785 / 0.0060) = 1 ... use the formula.
    n = grbl.arc_segments(math.pi / 2, 0.01, 0.002)
    assert n == math.floor(0.5 * math.pi / 2 * 0.01 / math.sqrt(0.002 * (0.02 - 0.002)))
    b = grbl.blocks(read_program("G21 G90\nG0 X0.01\nG3 X0 Y0.01 I-0.01 J0 F300\nM2\n"), EXACT)
    assert len(b["length"]) == 1 + max(n, 1)


def test_dwell_waits_for_the_machine_to_stop_and_rounds_up_to_50_ms():
    # Two collinear lines run through without stopping; a G4 between them stops the machine first.
    through = run("G21 G90\nG1 X10 F300\nX20\nM2\n")
    stopped = run("G21 G90\nG1 X10 F300\nG4 P0.12\nX20\nM2\n")
    assert through["time"].sum() == pytest.approx(ramp_time(0, 0, 5, 10, 20))
    assert stopped["time"].sum() == pytest.approx(2 * ramp_time(0, 0, 5, 10, 10))
    assert stopped["dwell"] == pytest.approx(0.15)        # ceil(0.12 / 0.05) steps of 50 ms
    rep = predict("G21 G90\nG1 X10 F300\nG4 P0.12\nX20\nM2\n", EXACT)
    assert rep["time"] == pytest.approx(2 * 2.5 + 0.15)
    assert rep["binds"]["dwell"]["time"] == pytest.approx(0.15)
    # spindle words stop the machine too
    m3 = run("G21 G90\nG1 X10 F300\nM3 S1000\nX20\nM2\n")
    assert m3["time"].sum() == pytest.approx(2 * ramp_time(0, 0, 5, 10, 10))


def test_lookahead_of_15_blocks_limits_a_line_of_short_blocks():
    # 400 collinear blocks of 0.05 mm at F300. When block j is taken the buffer holds j..j+14 and the
    # last must be able to stop: the entry of j+1 is at most sqrt(2 a 14 L) = 3.742 mm/s < 5 mm/s.
    # In steady state each block enters and leaves at that speed and peaks at sqrt(a L + u^2).
    L, a = 0.05, 10.0
    text = "G21 G90\nG1 F300\n" + "".join(f"X{L * (k + 1):.4f}\n" for k in range(400)) + "M2\n"
    r = run(text)
    u = math.sqrt(2 * a * 14 * L)
    peak = math.sqrt(a * L + u * u)
    mid = slice(150, 250)
    np.testing.assert_allclose(r["entry"][mid], u, rtol=1e-9)
    np.testing.assert_allclose(r["time"][mid], 2 * (peak - u) / a, rtol=1e-9)
    assert set(r["binds"][mid]) == {"lookahead"}
    # the same distance as one block is much faster
    one = run("G21 G90\nG1 X20 F300\nM2\n")
    assert one["time"].sum() < 0.8 * r["time"].sum()


def literal_planner(length, accel, nominal, max_junction_sqr):
    """A direct port of planner.c's planner_recalculate (with its planned pointer) and stepper.c's ramp
    types, streaming: the buffer holds 15 blocks, a block's profile is fixed when it is taken and the
    next block enters the buffer after. Returns each block's time."""
    n = len(length)
    entry = np.zeros(n)
    prev_nom = np.concatenate([[0.0], nominal[:-1]])
    max_entry = np.minimum(np.minimum(nominal, prev_nom) ** 2, max_junction_sqr)
    max_entry[0] = 0.0
    state = {"head": 0, "planned": 0}

    def recalc():
        head, planned = state["head"], state["planned"]
        bi = head - 1
        if bi == planned:
            return
        cur = bi
        entry[cur] = min(max_entry[cur], 2 * accel[cur] * length[cur])
        bi -= 1
        while bi != planned:
            nxt, cur = cur, bi
            bi -= 1
            if entry[cur] != max_entry[cur]:
                e = entry[nxt] + 2 * accel[cur] * length[cur]
                entry[cur] = e if e < max_entry[cur] else max_entry[cur]
        nxt, bi = planned, planned + 1
        while bi != head:
            cur, nxt = nxt, bi
            if entry[cur] < entry[nxt]:
                e = entry[cur] + 2 * accel[cur] * length[cur]
                if e < entry[nxt]:
                    entry[nxt] = e
                    planned = bi
            if entry[nxt] == max_entry[nxt]:
                planned = bi
            bi += 1
        state["planned"] = planned

    def add():
        state["head"] += 1
        recalc()

    while state["head"] < min(15, n):
        add()
    times = np.zeros(n)
    for j in range(n):
        exit_sqr = entry[j + 1] if j + 1 < state["head"] else 0.0
        u2, w2, v, a, L = entry[j], exit_sqr, nominal[j], accel[j], length[j]
        # stepper.c: intersect_distance, decelerate_after (distances from the block's end).
        inv_2a = 0.5 / a
        intersect = 0.5 * (L + inv_2a * (u2 - w2))
        dec_after = inv_2a * (v * v - w2)
        if dec_after < intersect:               # trapezoid
            acc_d = inv_2a * (v * v - u2)
            t = 2 * acc_d / (math.sqrt(u2) + v) + (L - acc_d - dec_after) / v + 2 * dec_after / (v + math.sqrt(w2))
        else:                                   # triangle
            vmax = math.sqrt(2 * a * intersect + w2)
            # stepper.c measures from the block's end: the last `intersect` mm decelerate
            t = 2 * (L - intersect) / (math.sqrt(u2) + vmax) + 2 * intersect / (vmax + math.sqrt(w2))
        times[j] = t
        if state["planned"] == j:               # plan_discard_current_block
            state["planned"] = j + 1
        if state["head"] < n:
            add()
    return times


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_vectorized_planner_matches_a_literal_port_of_planner_c(seed):
    rng = np.random.default_rng(seed)
    n = 300
    steps = rng.normal(size=(n, 2)) * rng.choice([0.05, 0.3, 2.0], size=(n, 1))
    steps[rng.random(n) < 0.3] *= 0.1                     # runs of tiny blocks
    pts = np.cumsum(steps, axis=0)
    feeds = rng.choice([300.0, 600.0, 2000.0], size=n)
    text = "G21 G90\n" + "".join(f"G1 X{x:.6f} Y{y:.6f} F{f:g}\n" for (x, y), f in zip(pts, feeds)) + "M2\n"
    fast = replace(EXACT, vmax=np.array([5000 / 60] * 3), amax=np.array([500.0] * 3))
    for machine in (EXACT, fast):
        r = run(text, machine)
        b = r["blocks"]
        times = literal_planner(b["length"], b["accel"], b["nominal"], grbl.junction_speed_sqr(b["unit"], machine))
        np.testing.assert_allclose(r["time"], times, rtol=1e-7, atol=1e-12)


def test_steps_round_targets_like_grbl():
    # 250 steps/mm: X0.0019 is 0.475 steps -> 0 (no block); X0.0021 is 0.525 -> 1 step of 0.004 mm.
    b = grbl.blocks(read_program("G21 G90\nG1 X0.0019 F300\nG1 X0.0021\nM2\n"), GRBL)
    np.testing.assert_allclose(b["length"], [0.004])


def test_program_reader_units_incremental_and_r_arcs():
    m = read_program("G20 G91\nG1 X1 Y1 F10\nG90 G21\nG2 X35.4 Y25.4 R10\nM2\n")
    np.testing.assert_allclose(m.end[0], [25.4, 25.4, 0])
    assert m.feed[0] == pytest.approx(254.0)            # 10 in/min
    c = m.centre[1]
    assert math.dist(c[:2], m.start[1][:2]) == pytest.approx(10)
    assert math.dist(c[:2], m.end[1][:2]) == pytest.approx(10)


def test_program_reader_refuses_what_it_cannot_time():
    for text, line in (("G21\nG28\n", 2), ("G1 X1 F100\nG1 X2 A5\n", 2), ("G1 X1\n", 1),
                       ("G1 X1 F100\nG81 X1 Y1 Z-1 R1\n", 2), ("G1 X#1 F100\n", 1), ("G4\n", 1),
                       ("G1 X0 F100\nG2 X1 Y1 I5 J5\n", 2)):
        with pytest.raises(InputError) as e:
            read_program(text, "p.nc")
        assert e.value.line == line, text


def test_cli_time_prints_and_reports_json(tmp_path):
    prog = tmp_path / "p.nc"
    prog.write_text("G21 G90\nG1 X10 F300\nY10\nM2\n")
    r = run_cli("time", prog, "--machine", "grbl", "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    for key in ("time", "ideal_time", "min_speed", "max_speed", "peak_block_rate", "shortest_block_s", "binds"):
        assert key in rep
    assert rep["ideal_time"] == pytest.approx(20 / 5)
    assert rep["max_speed"] == pytest.approx(300)
    assert rep["time"] > rep["ideal_time"]
    r = run_cli("time", prog, "--machine", "grbl")
    assert r.returncode == 0 and "predicted time" in r.stdout
    bad = tmp_path / "bad.nc"
    bad.write_text("G21\nG1 X1 F100\nG92 X0\n")
    r = run_cli("time", bad, "--machine", "grbl")
    assert r.returncode == 3 and f"{bad}:3" in r.stderr


def test_inverse_time_feed_is_f_times_length():
    # G93 F6: the move takes 1/6 min; Grbl sets its rate to F * length = 60 mm/min = 1 mm/s, then ramps
    # (0.1 s and 0.05 mm each way at 10 mm/s^2): 10 s + 0.1 s.
    r = run("G21 G90 G93\nG1 X10 F6\nM2\n")
    assert r["time"].sum() == pytest.approx(ramp_time(0, 0, 1.0, 10, 10), rel=1e-12)
    assert r["time"].sum() == pytest.approx(10.1, rel=1e-12)


def test_inverse_time_arc_runs_at_f_times_segments_as_mc_arc_does():
    # mc_arc multiplies an inverse-time feed by its segment count and then treats it as mm/min.
    text = "G21 G90\nG0 X5\nG93 G2 X5 Y0 I-5 J0 F0.5\nM2\n"
    b = grbl.blocks(read_program(text), EXACT)
    n = grbl.arc_segments(2 * math.pi, 5.0, 0.002)
    np.testing.assert_allclose(b["programmed"][1:], 0.5 * n / 60)


def test_marlin_dwell_is_in_milliseconds():
    rep = predict("G21 G90\nG1 X10 F300\nG4 P230\nM2\n", load_machine("marlin"))
    assert rep["dwell_time"] == pytest.approx(0.23)         # not in Grbl's 50 ms steps


def test_profile_block_rate_caps_short_blocks(tmp_path):
    # 10 blocks/s: 0.1 mm blocks at most 1 mm/s (F300 asks 5 mm/s); 10 mm take 10 s plus a 0.1 s ramp.
    path = tmp_path / "slow.toml"
    path.write_text('controller = "grbl"\nblock_rate = 10\n')
    text = "G21 G90\nG1 F300\n" + "".join(f"X{0.1 * (k + 1):.1f}\n" for k in range(100)) + "M2\n"
    assert predict(text, GRBL)["time"] == pytest.approx(2.5, rel=1e-9)
    assert predict(text, load_machine(str(path)))["time"] == pytest.approx(10.1, rel=1e-9)


def test_report_rates_and_speeds_from_the_block_times():
    text = "G21 G90\nG1 F300\n" + "".join(f"X{0.5 * (k + 1):.1f}\n" for k in range(40)) + "G0 X0\nM2\n"
    rep = predict(text, EXACT)
    r = run(text)
    t = r["time"]
    windows = [t[i:i + 15].sum() for i in range(len(t) - 14)]
    assert rep["peak_block_rate"] == pytest.approx(15 / min(windows))
    assert rep["shortest_block_s"] == pytest.approx(t.min())
    assert rep["max_speed"] == pytest.approx(500.0)             # the rapid back, at $110
    assert rep["min_speed"] == pytest.approx(60 * r["peak"][:40].min())
    assert rep["time"] == pytest.approx(t.sum())
    assert set(rep["binds"]) <= {"feed", "acceleration", "lookahead", "rapid", "machine_velocity"}
    assert sum(b["time"] for b in rep["binds"].values()) == pytest.approx(rep["time"])
