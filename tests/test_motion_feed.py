"""The time-optimal feed profile (toolpath.motion.feed) and its trajectories (toolpath.motion.trajectory).

Everything is checked against computations that do not use the profile's own formulas: trapezoids and
the centripetal limit v = √(a·R) by hand, positions from the Curve differenced in time, and a classic
forward/backward integration in arc length on a fine grid (:func:`reference_duration`).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import run_cli
from toolpath.curve import Curve
from toolpath.motion import feed as feedmod
from toolpath.motion.feed import feed_profile
from toolpath.motion.trajectory import column_names, sample_times, trajectory


# --- helpers ---------------------------------------------------------------------------------------
def wiggle(n: int, dim: int = 2, seed: int = 0, turn: float = 0.9) -> np.ndarray:
    """An x-monotone wiggly path (its polygon cannot cross itself; vertex angles > 90°)."""
    rng = np.random.default_rng(seed)
    h = np.clip(np.cumsum(rng.uniform(-turn, turn, n - 1)), -1.2, 1.2)
    steps = np.column_stack([np.cos(h), np.sin(h)]) * rng.uniform(0.5, 3.0, n - 1)[:, None]
    if dim == 3:
        steps = np.column_stack([steps, rng.uniform(-0.5, 0.5, n - 1)])
    return np.vstack([np.zeros(dim), np.cumsum(steps, axis=0)])


def dense_ratios(profile, samples_per_interval: int = 12):
    """Largest |v_i|/vmax_i, |a_i|/amax_i and |v|/feed at many times inside every interval."""
    n = profile.n_intervals
    u = np.linspace(0, n, samples_per_interval * n + 1)
    t = np.interp(u, np.arange(n + 1), profile.times)
    _, vel, acc = profile.evaluate(t)
    return (float((np.abs(vel) / profile.vmax).max()), float((np.abs(acc) / profile.amax).max()),
            float(np.linalg.norm(vel, axis=1).max() / profile.feed))


def curve_positions(profile, t):
    """Positions at times t found without Profile.evaluate: σ(t) from the node times and w (constant σ̈
    per interval), then the Curve at that global parameter."""
    g = profile._g
    k = np.clip(np.searchsorted(profile.times, t, side="right") - 1, 0, profile.n_intervals - 1)
    tau = t - profile.times[k]
    w0, w1 = profile.w[k], profile.w[k + 1]
    b = (w1 - w0) / (2 * g.H[k])
    dsig = np.sqrt(w0) * tau + 0.5 * b * tau ** 2
    u = g.seg[k] + g.t0[k] + dsig / g.span[k]
    out = np.empty((len(t), profile.dim))
    for p, c in enumerate(g.parts):
        sel = g.part[k] == p
        out[sel] = c(np.minimum(u[sel], c.n_segments))
    return out


def reference_duration(curve: Curve, feed, vmax, amax, n: int = 20000) -> float:
    """A classic numerical TOPP in arc length s (u = ṡ², ṡ̈ = a): on n points the velocity limit curve
    by bisection, forward with the largest a, backward with the smallest, each clamped to that curve.
    Limits only at the points (not sound between them), so this is a close estimate of the continuous
    optimum from below-ish, independent of the module under test."""
    m = curve.n_segments
    u = np.linspace(0, m, n + 1)
    seg, t = curve.split_parameter(u)
    d1 = curve.segment_eval(seg, t, 1)
    d2 = curve.segment_eval(seg, t, 2)
    sp = np.linalg.norm(d1, axis=1)
    xs = d1 / sp[:, None]                                           # x'(s)
    xss = (d2 - (np.einsum("ij,ij->i", xs, d2))[:, None] * xs) / (sp ** 2)[:, None]   # x''(s)
    # s at the points by the trapezoid rule on a 4x finer grid
    uf = np.linspace(0, m, 4 * n + 1)
    sf = np.linalg.norm(curve(uf, 1), axis=1)
    cum = np.concatenate([[0], np.cumsum(0.5 * (sf[1:] + sf[:-1]) * np.diff(uf))])[::4]
    ds = np.diff(cum)

    def a_range(k, uu):
        lo, hi = -np.inf, np.inf
        for i in range(len(amax)):
            q, p = xs[k, i], xss[k, i]
            if abs(q) < 1e-12:
                if abs(p * uu) > amax[i]:
                    return 1.0, -1.0
                continue
            l, h = sorted(((-amax[i] - p * uu) / q, (amax[i] - p * uu) / q))
            lo, hi = max(lo, l), min(hi, h)
        return lo, hi

    mvc = np.minimum(feed ** 2, np.min(vmax ** 2 / np.maximum(xs ** 2, 1e-300), axis=1))
    for k in range(n + 1):
        lo, hi = 0.0, mvc[k]
        if a_range(k, hi)[0] > a_range(k, hi)[1]:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                r = a_range(k, mid)
                lo, hi = (mid, hi) if r[0] <= r[1] else (lo, mid)
            mvc[k] = lo
    fw = np.zeros(n + 1)
    for k in range(n):
        fw[k + 1] = min(mvc[k + 1], max(fw[k] + 2 * ds[k] * a_range(k, fw[k])[1], 0.0))
    bw = np.zeros(n + 1)
    for k in range(n, 0, -1):
        bw[k - 1] = min(mvc[k - 1], max(bw[k] - 2 * ds[k - 1] * a_range(k, bw[k])[0], 0.0))
    v = np.sqrt(np.minimum(fw, bw))
    return float(np.sum(2 * ds / np.maximum(v[1:] + v[:-1], 1e-300)))


# --- by hand ---------------------------------------------------------------------------------------
def test_straight_line_trapezoid_exact_when_the_switch_is_a_node():
    # L = 10, feed 5, a 10: accelerate over 1.25 = L/8 (a grid node at 8 intervals), cruise, brake.
    line = Curve(np.array([[0.0, 0.0], [10.0, 0.0]]))
    p = feed_profile(line, feed=5.0, vmax=[100, 100], amax=[10, 100], per_segment=8)
    assert p.duration == pytest.approx(10 / 5 + 5 / 10, rel=1e-12)
    np.testing.assert_allclose(p.speed_at([0.625, 1.25, 5.0, 8.75, 10.0]),
                               [math.sqrt(2 * 10 * 0.625), 5, 5, 5, 0], atol=1e-9)
    # (t(s) has a square-root end at a stop: 1e-13 in s is 2e-10 in t there)
    np.testing.assert_allclose(p.time_at([1.25, 5.0, 10.0]), [0.5, 0.5 + 3.75 / 5, 2.5], atol=1e-9)


@pytest.mark.parametrize("length,feed,acc", [(10.0, 5.0, 7.0), (3.0, 50.0, 20.0), (7.3, 1.1, 0.4)])
def test_straight_line_trapezoid_and_triangle(length, feed, acc):
    """A line of several collinear waypoints: the trapezoid (or triangle) by hand, from above."""
    pts = np.column_stack([np.linspace(0, length, 5), np.zeros(5)])
    p = feed_profile(Curve(pts), feed=feed, vmax=[np.inf, np.inf], amax=[acc, acc])
    exact = length / feed + feed / acc if length >= feed ** 2 / acc else 2 * math.sqrt(length / acc)
    assert exact * (1 - 1e-12) <= p.duration <= exact * 1.01
    vr, ar, fr = dense_ratios(p)
    assert ar <= 1 + 1e-12 and fr <= 1 + 1e-12


def test_per_axis_velocity_on_a_diagonal():
    """At 45° both axes move at v/√2: vmax (3, 4) allows 3√2 along the line, the feed 10 does not bind."""
    pts = np.array([[0.0, 0.0], [50.0, 50.0], [100.0, 100.0]])
    p = feed_profile(Curve(pts), feed=10.0, vmax=[3.0, 4.0], amax=[1e3, 1e3])
    assert p.speeds.max() == pytest.approx(3 * math.sqrt(2), rel=1e-9)
    exact = 100 * math.sqrt(2) / (3 * math.sqrt(2)) + 3 / 1e3        # cruise + ramps at 1000 per axis
    assert exact * (1 - 1e-12) <= p.duration <= exact * 1.001
    vr, ar, _ = dense_ratios(p)
    assert vr <= 1 + 1e-12 and ar <= 1 + 1e-12


def test_per_axis_limits_3d_helix():
    """A helix: z slow (vmax_z 0.2 binds: dz/ds = pitch/(2π·√(R² + c²)) fixed), x/y acceleration binds
    the centripetal part; every axis' limit holds everywhere and each one binds somewhere."""
    th = np.linspace(0, 4 * np.pi, 49)
    pts = np.column_stack([10 * np.cos(th), 10 * np.sin(th), 0.5 * th])
    vmax, amax = np.array([30.0, 30.0, 0.2]), np.array([50.0, 50.0, 5.0])
    p = feed_profile(Curve(pts), feed=100.0, vmax=vmax, amax=amax)
    n = p.n_intervals
    t = np.interp(np.linspace(0, n, 12 * n + 1), np.arange(n + 1), p.times)
    _, vel, acc = p.evaluate(t)
    ratio_v, ratio_a = np.abs(vel).max(axis=0) / vmax, np.abs(acc).max(axis=0) / amax
    assert ratio_v.max() <= 1 + 1e-12 and ratio_a.max() <= 1 + 1e-12
    assert ratio_v[2] > 0.99                       # z speed binds
    # Path speed v, z speed v·|dz/ds|: v <= 0.2/|dz/ds| at every node, dz/ds from the curve itself
    # (≈ 0.5/√(10² + 0.5²) on an exact helix).
    c = Curve(pts)
    g = p._g
    d1 = c.segment_eval(g.seg, g.t0, 1)
    dzds = np.abs(d1[:, 2]) / np.linalg.norm(d1, axis=1)
    assert np.all(p.speeds[:-1] <= 0.2 / dzds * (1 + 1e-9))
    assert p.speeds.max() >= 0.99 * 0.2 * math.sqrt(100.25) / 0.5


def test_circle_centripetal_limit_by_hand():
    """A circle of radius R through 64 waypoints, per-axis acceleration A, no speed limit: where the
    tangent is along y, x alone carries the centripetal v²/R, so v <= √(A·R) there — and the optimum
    reaches it (halfway round, far from the stops)."""
    R, A = 20.0, 100.0
    th = np.linspace(0, 2 * np.pi, 65)[:-1]
    circle = Curve(np.column_stack([R * np.cos(th), R * np.sin(th)]), closed=True)
    p = feed_profile(circle, feed=1e6, vmax=[1e6, 1e6], amax=[A, A], per_segment=32)
    half = p.length / 2                                       # the point (−R, 0)
    v = float(p.speed_at(half)[0])
    assert 0.98 * math.sqrt(A * R) <= v <= math.sqrt(A * R) * 1.001
    # At 45° both axes share it: v²/R·cos 45° <= A, so v <= √(√2·A·R) anywhere.
    assert p.speeds.max() <= math.sqrt(math.sqrt(2) * A * R) * 1.001
    _, ar, _ = dense_ratios(p)
    assert ar <= 1 + 1e-12


def test_exact_stops_at_the_corners():
    """A path split at a sharp corner: speed 0 there, and the two pieces take as long as apart."""
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 1.0], [11.0, 4.0], [2.0, 6.0]])
    c = Curve(pts, breaks=[2])
    kw = dict(feed=8.0, vmax=[10.0, 10.0], amax=[20.0, 20.0])
    p = feed_profile(c, **kw)
    from toolpath.arclength import ArcLength
    corner_s = ArcLength(c.pieces()[0]).total
    # (s to the corner has rounding ~1e-14; the speed grows as √(2·a·Δs) out of a stop)
    assert p.speed_at(corner_s)[0] <= 1e-5
    t_corner = float(p.time_at(corner_s)[0])
    pos, vel, _ = p.evaluate([t_corner])
    np.testing.assert_allclose(pos[0], pts[2], atol=1e-9)
    assert np.abs(vel).max() <= 1e-5
    before, after = p.evaluate([t_corner - 0.05])[1], p.evaluate([t_corner + 0.05])[1]
    assert np.linalg.norm(before) > 0.1 and np.linalg.norm(after) > 0.1
    apart = sum(feed_profile(piece, **kw).duration for piece in c.pieces())
    assert p.duration == pytest.approx(apart, rel=1e-12)
    # and as a list of pieces
    assert feed_profile(c.pieces(), **kw).duration == pytest.approx(apart, rel=1e-12)


# --- independent dense checks -----------------------------------------------------------------------
@pytest.mark.parametrize("dim", [2, 3])
def test_finite_differences_of_curve_positions_at_1khz(dim):
    """Positions taken from the Curve itself (not from Profile.evaluate), differenced at 1 kHz: speed
    and acceleration per axis within the limits; the trajectory's own v and a columns agree with the
    differences; its positions are those curve points."""
    pts = wiggle(40, dim, seed=4)
    vmax = np.array([20.0, 15.0, 3.0])[:dim]
    amax = np.array([150.0, 100.0, 40.0])[:dim]
    p = feed_profile(Curve(pts), feed=18.0, vmax=vmax, amax=amax)
    h = 1e-3
    t = np.arange(0, p.duration, h)
    X = curve_positions(p, t)
    v = np.diff(X, axis=0) / h
    a = np.diff(X, 2, axis=0) / h ** 2
    assert (np.abs(v) / vmax).max() <= 1 + 1e-6
    assert (np.abs(a) / amax).max() <= 1 + 1e-4     # rounding of second differences ≈ 4ε|x|/h²
    assert np.linalg.norm(v, axis=1).max() <= 18.0 * (1 + 1e-6)
    rows = trajectory(p, 1000.0)
    np.testing.assert_allclose(rows[:len(t), 1:1 + dim], X, atol=1e-9)
    # Central differences at the inner samples: the mean of v over [t − h, t + h], so within amax·h of
    # v(t) (the acceleration steps at grid nodes) and far closer where it is smooth.
    err = np.abs(rows[1:len(t) - 1, 1 + dim:1 + 2 * dim] - 0.5 * (v[1:] + v[:-1]))
    assert np.all(err <= amax * h * (1 + 1e-6))
    assert np.median(err) <= 1e-4 * vmax.max()
    # The acceleration steps at grid nodes: compare where both neighbours are in the interval of the
    # sample (there the second difference is a(t) + O(h²·a''), and a'' is large near stops).
    k = p.interval_at_time(t)
    same = (k[:-2] == k[1:-1]) & (k[1:-1] == k[2:])
    err = np.abs(rows[1:len(t) - 1][same, 1 + 2 * dim:] - a[same])
    assert err.max() <= 5e-3 * amax.max() and np.median(err) <= 1e-5 * amax.max()


def test_close_to_a_classic_fine_grid_integration():
    """Duration within a few per cent above an independent forward/backward integration in arc length
    on 20000 points (which enforces the limits at its points only, so it may be slightly shorter)."""
    pts = wiggle(14, 2, seed=11)
    c = Curve(pts)
    vmax, amax = np.array([12.0, 9.0]), np.array([60.0, 45.0])
    ref = reference_duration(c, 14.0, vmax, amax)
    ours = feed_profile(c, feed=14.0, vmax=vmax, amax=amax).duration
    fine = feed_profile(c, feed=14.0, vmax=vmax, amax=amax, per_segment=128).duration
    assert 0.995 * ref <= fine <= ours <= 1.02 * ref


def test_kernel_and_python_passes_agree():
    if not feedmod.kernel_available():
        pytest.skip("the C feed kernel is not built")
    c = Curve(wiggle(12, 3, seed=2), breaks=[5])
    kw = dict(feed=9.0, vmax=[10.0, 7.0, 2.0], amax=[40.0, 30.0, 10.0], per_segment=6)
    a = feed_profile(c, use_kernel=True, **kw)
    b = feed_profile(c, use_kernel=False, **kw)   # bisection instead of Seidel's LP
    np.testing.assert_allclose(a.w, b.w, rtol=1e-9, atol=1e-12 * a.w.max())
    assert a.duration == pytest.approx(b.duration, rel=1e-9)


def test_time_and_speed_along_arc_length_match_the_nodes():
    p = feed_profile(Curve(wiggle(10, 2, seed=5)), feed=10.0, vmax=[8.0, 8.0], amax=[30.0, 30.0])
    inner = slice(1, -1)            # at the two stops t(s) has a square-root end (see the line test)
    np.testing.assert_allclose(p.time_at(p.s)[inner], p.times[inner], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(p.time_at(p.s[[0, -1]]), p.times[[0, -1]], atol=1e-7)
    np.testing.assert_allclose(p.speed_at(p.s[:-1]), p.speeds[:-1], rtol=1e-7, atol=1e-9)
    assert p.length == pytest.approx(float(np.sum(np.diff(p.s))), rel=1e-14)
    assert np.all(np.diff(p.times) > 0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 30), dim=st.sampled_from([2, 3]), seed=st.integers(0, 10_000),
       feed=st.floats(0.5, 200.0), vscale=st.floats(0.3, 50.0), ascale=st.floats(0.5, 500.0),
       split=st.booleans())
def test_random_certified_paths_keep_every_limit(n, dim, seed, feed, vscale, ascale, split):
    from toolpath.certify import certify
    pts = wiggle(n, dim, seed=seed) * (1 + seed % 7)
    rng = np.random.default_rng(seed)
    vmax = vscale * rng.uniform(0.5, 2.0, dim)
    amax = ascale * rng.uniform(0.5, 2.0, dim)
    cert = certify(pts, 0.5, False, "split", "refine")
    pieces = cert.pieces
    if split and n >= 4:                          # an exact stop halfway as well
        pieces = Curve(pts, breaks=[n // 2]).pieces()
    p = feed_profile(pieces, feed=feed, vmax=vmax, amax=amax)
    vr, ar, fr = dense_ratios(p, 8)
    assert vr <= 1 + 1e-9 and ar <= 1 + 1e-9 and fr <= 1 + 1e-9
    # No motion is faster than the whole length at the largest speed any limit allows.
    vtop = min(feed, float(np.linalg.norm(vmax)))
    assert p.duration >= p.length / vtop * (1 - 1e-12)
    assert np.isfinite(p.duration)
    # The trajectory ends at rest at the path's end.
    rows = trajectory(p, 50.0)
    np.testing.assert_allclose(rows[-1, 1:1 + dim], pieces[-1].points[-1],
                               atol=1e-9 * (1 + np.abs(pts).max()))
    assert np.abs(rows[-1, 1 + dim:1 + 2 * dim]).max() <= 1e-9 * vmax.max()


def test_refusals():
    c = Curve(np.array([[0.0, 0.0], [1.0, 0.0]]))
    with pytest.raises(ValueError, match="feed"):
        feed_profile(c, feed=0.0, vmax=[1, 1], amax=[1, 1])
    with pytest.raises(ValueError, match="vmax"):
        feed_profile(c, feed=1.0, vmax=[1, 1, 1], amax=[1, 1])
    with pytest.raises(ValueError, match="amax"):
        feed_profile(c, feed=1.0, vmax=[1, 1], amax=[1, -1])
    with pytest.raises(ValueError, match="jerk"):
        feed_profile(c, feed=1.0, vmax=[1, 1], amax=[1, 1], jerk=[1, 1])
    with pytest.raises(ValueError, match="rate"):
        sample_times(1.0, 0.0)


def test_sample_times_both_ends():
    np.testing.assert_allclose(sample_times(1.0, 4), [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(sample_times(1.1, 4), [0, 0.25, 0.5, 0.75, 1.0, 1.1])
    assert column_names(3) == ["t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"]


# --- the command line -------------------------------------------------------------------------------
def _write(path, pts):
    path.write_text("x,y" + (",z" if pts.shape[1] == 3 else "") + "\n" +
                    "\n".join(",".join(repr(float(v)) for v in row) for row in pts) + "\n")


def test_cli_trajectory_csv_json_and_g93(tmp_path):
    from toolpath.motion.machine import load_machine
    pts = wiggle(12, 2, seed=9) * 5
    src = tmp_path / "p.csv"
    _write(src, pts)
    out = tmp_path / "t.csv"
    r = run_cli("smooth", src, "--to", "trajectory", "--rate", "200", "--machine", "grbl", "-o", out)
    assert r.returncode == 0, r.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "t,x,y,vx,vy,ax,ay"
    m = load_machine("grbl")
    vmax, amax = m.vmax[:2], m.amax[:2]
    assert (np.abs(rows[:, 3:5]) / vmax).max() <= 1 + 1e-9
    assert (np.abs(rows[:, 5:7]) / amax).max() <= 1 + 1e-9
    np.testing.assert_allclose(np.diff(rows[:-1, 0]), 1 / 200, rtol=1e-9)
    np.testing.assert_allclose(rows[0, 1:3], pts[0], atol=1e-12)
    np.testing.assert_allclose(rows[-1, 1:3], pts[-1], atol=1e-9)
    # JSON: the same rows
    js = tmp_path / "t.json"
    r = run_cli("smooth", src, "--to", "trajectory", "--rate", "200", "--machine", "grbl", "-o", js)
    assert r.returncode == 0, r.stderr
    doc = json.loads(js.read_text())
    assert doc["columns"] == ["t", "x", "y", "vx", "vy", "ax", "ay"]
    np.testing.assert_allclose(np.array(doc["rows"]), rows, rtol=1e-15, atol=1e-15)
    # G93: one inverse-time move per sample, the same duration
    nc = tmp_path / "t.nc"
    r = run_cli("smooth", src, "--to", "trajectory", "--rate", "50", "--machine", "grbl", "-o", nc)
    assert r.returncode == 0, r.stderr
    text = nc.read_text()
    assert "G93" in text and "G94" in text
    feeds = [float(line.split("F")[1]) for line in text.splitlines()
             if "F" in line and not line.startswith("(") and ("X" in line or "Y" in line)
             and "G0" not in line]
    minutes = sum(1 / f for f in feeds if f > 0)
    assert minutes * 60 == pytest.approx(rows[-1, 0], rel=0.05)


def test_cli_trajectory_usage_errors(tmp_path):
    src = tmp_path / "p.csv"
    _write(src, wiggle(6, 2, seed=1))
    for args, word in [((), "--machine"), (("--machine", "grbl"), "--rate"),
                       (("--machine", "grbl", "--rate", "0"), "--rate"),
                       (("--machine", "grbl", "--rate", "10", "--count", "5"), "--count"),
                       (("--machine", "nosuchmachine", "--rate", "10"), "nosuchmachine")]:
        r = run_cli("smooth", src, "--to", "trajectory", *args)
        assert r.returncode == 2, (args, r.stderr)
        assert word in r.stderr
        assert r.stdout == ""


def test_against_toppra_when_installed():
    """TOPP-RA (a bench extra, absent in a plain test install) on the same curve in its knot
    parameter, 32 grid points per segment: ours is within 1 % of its duration and keeps the limits."""
    toppra = pytest.importorskip("toppra", reason="TOPP-RA is not installed (pip install 'toolpath[bench]')")
    import toppra.algorithm as algo
    import toppra.constraint as constraint
    from toppra.interpolator import AbstractGeometricPath
    c = Curve(wiggle(12, 2, seed=21))
    vmax, amax = np.array([50.0, 40.0]), np.array([500.0, 400.0])

    class KnotPath(AbstractGeometricPath):
        def __call__(self, ss, order=0):
            scalar = np.ndim(ss) == 0
            ss = np.atleast_1d(np.asarray(ss, dtype=float))
            seg = np.clip(np.searchsorted(c.knots, ss, side="right") - 1, 0, c.n_segments - 1)
            out = c.segment_eval(seg, (ss - c.knots[seg]) / c.spans[seg], order) / \
                (c.spans[seg] ** order)[:, None]
            return out[0] if scalar else out

        dof = property(lambda self: 2)
        path_interval = property(lambda self: np.array([0.0, c.knots[-1]]))

    toppra.setup_logging("WARNING")
    grid = np.interp(np.linspace(0, c.n_segments, 32 * c.n_segments + 1), np.arange(c.n_segments + 1),
                     c.knots)
    grid[-1] = c.knots[-1]
    inst = algo.TOPPRA([constraint.JointVelocityConstraint(np.column_stack([-vmax, vmax])),
                        constraint.JointAccelerationConstraint(np.column_stack([-amax, amax]))],
                       KnotPath(), gridpoints=grid, solver_wrapper="seidel")
    theirs = inst.compute_trajectory(0, 0).duration
    p = feed_profile(c, feed=float(np.linalg.norm(vmax)), vmax=vmax, amax=amax)
    assert p.duration <= 1.01 * theirs
    vr, ar, _ = dense_ratios(p)
    assert vr <= 1 + 1e-12 and ar <= 1 + 1e-12
