"""Arc length, its inverse and the three sampling modes, against independent computations.

The reference is computed here from the Bézier control points (Eq. 2) with scipy: |C'(t)| of the
Bernstein form, integrated by adaptive quadrature on pieces, and inverted by brentq.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq

from tests.conftest import SAMPLES, random_walk, run_cli
from toolpath.arclength import ArcLength
from toolpath.arcseries import compensated_cumsum
from toolpath.chords import sample_tolerance
from toolpath.sampling import sample_count, sample_step
from toolpath.curve import Curve
from toolpath.io import read_waypoints


def bezier_d1(B, t):
    """Derivative of the cubic Bézier with control points B (4, d) at t (Bernstein form)."""
    return 3 * ((1 - t) ** 2 * (B[1] - B[0]) + 2 * t * (1 - t) * (B[2] - B[1]) + t * t * (B[3] - B[2]))


def bezier_point(B, t):
    return ((1 - t) ** 3 * B[0] + 3 * t * (1 - t) ** 2 * B[1] + 3 * t * t * (1 - t) * B[2] + t ** 3 * B[3])


def ref_length(B, a=0.0, b=1.0, pieces=8):
    edges = np.linspace(a, b, pieces + 1)
    return sum(quad(lambda t: np.linalg.norm(bezier_d1(B, t)), x, y, epsabs=0, epsrel=1e-13, limit=200)[0]
               for x, y in zip(edges[:-1], edges[1:]))


def ref_point_at(curve, cum, s):
    """The exact point at arc length s: segment by the reference cumulative lengths, t by brentq."""
    i = min(int(np.searchsorted(cum, s, side="right")) - 1, curve.n_segments - 1)
    B = curve.bezier[i]
    r = s - cum[i]
    if r <= 0:
        return B[0]
    if r >= cum[i + 1] - cum[i]:
        return B[3]
    t = brentq(lambda x: ref_length(B, 0.0, x, 2) - r, 0.0, 1.0, xtol=1e-15, rtol=1e-15)
    return bezier_point(B, t)


@pytest.fixture(scope="module")
def walk():
    P = random_walk(400, 3, ratio=100.0, seed=5)
    c = Curve(P, 0.5)
    ref = np.array([ref_length(B) for B in c.bezier])
    return c, ArcLength(c), ref


def test_segment_and_total_lengths_match_quad(walk):
    c, arc, ref = walk
    np.testing.assert_allclose(arc.segment_lengths, ref, rtol=1e-12, atol=0)
    assert abs(arc.total - np.sum(ref)) <= 1e-12 * arc.total
    assert arc.cumulative[0] == 0 and np.all(np.diff(arc.cumulative) > 0)


def test_step_samples_lie_at_exact_arc_lengths(walk):
    c, arc, ref = walk
    cum = np.concatenate([[0.0], np.cumsum(ref)])
    S = arc.total / 3001.7
    pts, last = sample_step(c, S, arc)
    K = int(np.floor(np.sum(ref) / S))
    assert len(pts) == K + 2                         # 0, S, …, K·S and the endpoint
    assert abs(last - (np.sum(ref) - K * S)) <= 1e-9 * S
    np.testing.assert_array_equal(pts[-1], c.points[-1])
    rng = np.random.default_rng(1)
    for k in np.concatenate([[0, 1, K], rng.integers(0, K, 60)]):
        assert np.linalg.norm(pts[k] - ref_point_at(c, cum, k * S)) <= 1e-9 * S


def test_fine_steps_stay_within_1e_9_of_the_step():
    """At 4000 samples per segment (the Newton residual is then bounded by 1e-10 of the step, not only
    by 1e-12 of a panel) every checked sample is within 1e-9·S of the exact point."""
    P = random_walk(12, 3, ratio=100.0, seed=3)
    c = Curve(P, 0.5)
    ref = np.array([ref_length(B) for B in c.bezier])
    cum = np.concatenate([[0.0], np.cumsum(ref)])
    S = cum[-1] / (4000 * c.n_segments)
    pts, _ = sample_step(c, S)
    rng = np.random.default_rng(2)
    for k in np.concatenate([[1, len(pts) - 2], rng.integers(1, len(pts) - 1, 40)]):
        assert np.linalg.norm(pts[k] - ref_point_at(c, cum, k * S)) <= 1e-9 * S


def test_count_samples_are_equally_spaced_in_arc_length(walk):
    c, arc, ref = walk
    cum = np.concatenate([[0.0], np.cumsum(ref)])
    n = 777
    pts = sample_count(c, n, arc)
    S = np.sum(ref) / (n - 1)
    assert len(pts) == n
    np.testing.assert_array_equal(pts[0], c.points[0])
    np.testing.assert_array_equal(pts[-1], c.points[-1])
    for k in np.random.default_rng(2).integers(1, n - 1, 40):
        assert np.linalg.norm(pts[k] - ref_point_at(c, cum, k * S)) <= 1e-9 * S


def test_locate_inverts_the_length_function(walk):
    c, arc, ref = walk
    cum = np.concatenate([[0.0], np.cumsum(ref)])
    s = np.random.default_rng(3).uniform(0, arc.total, 50)
    seg, t = arc.locate(s)
    for si, g, ti in zip(s, seg, t):
        assert abs(cum[g] + ref_length(c.bezier[g], 0.0, ti, 2) - si) <= 1e-10 * arc.total / 400


def test_compensated_cumsum_keeps_digits_over_a_million_terms():
    x = np.random.default_rng(4).uniform(0.1, 1.0, 1_000_000) * 1.0000001
    hi, lo = compensated_cumsum(x)
    import math
    exact = math.fsum(x)
    assert abs((hi[-1] - exact) + lo[-1]) <= 2 * np.spacing(exact)
    assert abs(np.cumsum(x)[-1] - exact) > abs((hi[-1] - exact) + lo[-1])  # plain cumsum loses digits


def lengths_against_quad(P, alpha, rtol):
    """Curve, ArcLength and quad reference lengths (64 pieces a segment), segment lengths asserted."""
    c = Curve(P, alpha)
    arc = ArcLength(c)
    ref = np.array([ref_length(B, pieces=64) for B in c.bezier])
    np.testing.assert_allclose(arc.segment_lengths, ref, rtol=rtol)
    return c, arc, ref


@pytest.mark.parametrize("alpha", [0.0, 0.2, 1.0])
def test_cusps_at_other_alpha_give_finite_answers(alpha):
    # A hairpin: uniform and chordal curves can have cusps (speed 0) here (Theorem 1).
    P = np.array([[0, 0], [10, 0], [10.01, 0.001], [0, 0.002], [5, 3]], float)
    c, arc, ref = lengths_against_quad(P, alpha, rtol=1e-9)
    pts, _ = sample_step(c, arc.total / 97, arc)
    assert np.isfinite(pts).all() and len(pts) >= 98
    assert np.isfinite(sample_tolerance(c, 1e-4)[0]).all()


@pytest.mark.parametrize("alpha", [0.0, 0.2, 1.0])
def test_exact_cusps_are_sampled_at_exact_arc_lengths(alpha):
    # Collinear back-and-forth waypoints: the speed of a uniform, chordal or α = 0.2 segment vanishes
    # at an interior point (a true cusp, |C'| has a kink there, Theorem 1). Panels halve down to the
    # kink; lengths and every sample must still be exact, in finite time and without NaN.
    P = np.array([[0, 0], [2, 0], [1, 0], [3, 0], [3, 1]], float)
    c, arc, ref = lengths_against_quad(P, alpha, rtol=1e-12)
    cum = np.concatenate([[0.0], np.cumsum(ref)])
    S = cum[-1] / 203.3
    pts, _ = sample_step(c, S, arc)
    assert np.isfinite(pts).all() and len(pts) == int(np.floor(cum[-1] / S)) + 2
    for k in range(0, len(pts) - 1, 3):
        assert np.linalg.norm(pts[k] - ref_point_at(c, cum, k * S)) <= 1e-9 * S


def test_streamed_walk_lengths_unbiased_and_samples_exact():
    """The guarantee over 10⁶ segments rests on segment lengths without a systematic error: a bias b
    per segment adds up to b·n·L. Against quad on 8 pieces per segment (unbiased to ~1e-17) the mean
    relative error must stay below 1e-16 (the former Chebyshev rule had +5e-16); samples streamed over
    small windows, near the end and at random, lie within 1e-9·S of the exact points."""
    P = random_walk(2000, 3, ratio=100.0, seed=23)
    c = Curve(P, 0.5)
    # The reference speed from the power basis of the edge-relative Bézier form (Curve._coef): the control
    # points themselves, far from the origin, carry absolute rounding that reaches 1e-13 of a short edge.
    _, c1, c2, c3 = c._coef

    def length(i, a, b):
        return quad(lambda t: np.linalg.norm(c1[i] + 2 * c2[i] * t + 3 * c3[i] * t * t), a, b,
                    epsabs=0, epsrel=1e-13, limit=200)[0]

    edges = np.linspace(0, 1, 9)
    ref = np.array([sum(length(i, a, b) for a, b in zip(edges[:-1], edges[1:])) for i in range(c.n_segments)])
    arc = ArcLength(c, window=256)
    rel = (arc.segment_lengths - ref) / ref
    assert np.abs(rel).max() <= 2e-15 and abs(rel.mean()) <= 1e-16
    cum = np.array([math.fsum(ref[:i]) for i in range(len(ref) + 1)])      # cumsum would lose 1e-10·S
    S = cum[-1] / 20011.3
    pts, last = sample_step(c, S, arc)
    K = int(np.floor(cum[-1] / S))
    assert len(pts) == K + 2 and abs(last - (cum[-1] - K * S)) <= 1e-9 * S
    picks = np.concatenate([np.arange(K - 40, K + 1), np.random.default_rng(6).integers(0, K, 40)])
    for k in picks:
        i = min(int(np.searchsorted(cum, k * S, side="right")) - 1, c.n_segments - 1)
        r = k * S - cum[i]
        t = brentq(lambda x: length(i, 0.0, x) - r, 0.0, 1.0, xtol=1e-15, rtol=1e-15)
        exact = ((c._coef[3][i] * t + c2[i]) * t + c1[i]) * t + c._coef[0][i]
        assert np.linalg.norm(pts[k] - exact) <= 1e-9 * S


def dense_distance(curve, V, per_segment=4000):
    """Max distance from densely sampled curve points to the polyline V (exact point-segment distance)."""
    u = np.linspace(0, curve.n_segments, curve.n_segments * per_segment + 1)
    X = curve(u)
    A, AB = V[:-1], np.diff(V, axis=0)
    best = np.full(len(X), np.inf)
    for i in range(0, len(A), 64):
        a, ab = A[i:i + 64], AB[i:i + 64]
        w = X[:, None, :] - a[None]
        lam = np.clip((w * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
        d = np.linalg.norm(w - lam[..., None] * ab, axis=-1).min(axis=1)
        best = np.minimum(best, d)
    return best.max()


@pytest.mark.parametrize("name,closed", [("contour.csv", True), ("helix3d.csv", False)])
@pytest.mark.parametrize("rel", [1e-2, 1e-3, 1e-4])
def test_tolerance_never_exceeded_and_near_optimal(name, closed, rel):
    P = read_waypoints(str(SAMPLES / name)).points
    c = Curve(P, 0.5, closed)
    E = rel * np.linalg.norm(P.max(0) - P.min(0))
    V, optimum = sample_tolerance(c, E)
    assert dense_distance(c, V, 2000) <= E
    chords = len(V) - 1
    # Near ∫√(κ/8E) ds, computed here independently (quad of √κ |C'| per Bézier segment), not the
    # package's own estimate (which must agree with it too).
    independent = sqrt_curvature_integral(c.bezier) / math.sqrt(8 * E)
    assert abs(optimum - independent) <= 1e-3 * independent
    assert chords <= 1.1 * independent + 3            # a few extra at coarse E
    if rel <= 1e-3:
        assert chords <= 1.1 * independent


def sqrt_curvature_integral(B) -> float:
    """∫√κ ds over cubic Bézier segments B (m, 4, d), κ = |C' × C''| / |C'|³ (Lagrange's identity), by
    adaptive quadrature on each segment."""
    def integrand(t, b):
        d0, d1, d2 = 3 * (b[1] - b[0]), 3 * (b[2] - b[1]), 3 * (b[3] - b[2])
        v = (1 - t) ** 2 * d0 + 2 * t * (1 - t) * d1 + t * t * d2
        a = 2 * ((1 - t) * (d1 - d0) + t * (d2 - d1))
        vv = float(v @ v)
        cross = math.sqrt(max(vv * float(a @ a) - float(v @ a) ** 2, 0.0))
        return math.sqrt(cross) / vv ** 0.25 if vv > 0 else 0.0          # √κ · |C'|
    return sum(quad(integrand, 0, 1, args=(b,), limit=200, epsabs=1e-13, epsrel=1e-10)[0] for b in B)


def test_gauss_legendre_table_against_mpmath():
    """The 41-point Gauss–Legendre nodes and weights of the length panels, recomputed at 40 digits
    (Newton on P₄₁ from Tricomi's initial guesses; w = 2 / ((1 − x²) P₄₁'(x)²)) and rounded to double:
    the table holds exactly those numbers."""
    mp = pytest.importorskip("mpmath")
    from toolpath import arcseries
    mp.mp.dps = 40
    n = 41
    nodes, weights = [], []
    for i in range(1, n + 1):
        x = mp.cos(mp.pi * (i - mp.mpf(1) / 4) / (n + mp.mpf(1) / 2))
        for _ in range(100):
            dp = n * (x * mp.legendre(n, x) - mp.legendre(n - 1, x)) / (x * x - 1)
            step = mp.legendre(n, x) / dp
            x -= step
            if abs(step) < mp.mpf(10) ** -38:
                break
        dp = n * (x * mp.legendre(n, x) - mp.legendre(n - 1, x)) / (x * x - 1)
        nodes.append(x)
        weights.append(2 / ((1 - x * x) * dp * dp))
    assert abs(mp.fsum(weights) - 2) < mp.mpf(10) ** -35
    half = sorted((float(x) if abs(x) > mp.mpf(10) ** -30 else 0.0, float(w))
                  for x, w in zip(nodes, weights) if x > -mp.mpf(10) ** -30)
    np.testing.assert_array_equal(arcseries._GL_X, [x for x, _ in half])
    np.testing.assert_array_equal(arcseries._GL_W, [w for _, w in half])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(3, 12), rel=st.sampled_from([1e-1, 1e-2, 1e-3]),
       alpha=st.sampled_from([0.5, 0.5, 0.0, 1.0]), dim=st.sampled_from([2, 3]))
def test_tolerance_guarantee_on_random_paths(seed, n, rel, alpha, dim):
    P = random_walk(n, dim, ratio=30.0, seed=seed)
    c = Curve(P, alpha)
    E = rel * np.linalg.norm(P.max(0) - P.min(0))
    V, _ = sample_tolerance(c, E)
    assert np.isfinite(V).all()
    np.testing.assert_array_equal(V[0], P[0])
    np.testing.assert_array_equal(V[-1], P[-1])
    assert dense_distance(c, V, 800) <= E


def test_cli_step_count_tolerance(tmp_path):
    P = random_walk(60, 3, ratio=100.0, seed=8)
    src = tmp_path / "w.csv"
    np.savetxt(src, P, delimiter=",", header="x,y,z", comments="")
    c = Curve(P, 0.5)
    ref_total = sum(ref_length(B) for B in c.bezier)
    S = ref_total / 500.5
    common = ("--corners", "ignore", "--overlaps", "ignore")
    proc = run_cli("smooth", src, "--step", repr(S), *common)
    assert proc.returncode == 0, proc.stderr
    pts = np.loadtxt(proc.stdout.splitlines()[1:], delimiter=",")
    assert len(pts) == int(np.floor(ref_total / S)) + 2
    assert "final step" in proc.stderr
    d = np.linalg.norm(np.diff(pts[:-1], axis=0), axis=1)
    assert np.all(d <= S * (1 + 1e-9))                # chords never longer than the arcs
    quiet = run_cli("smooth", src, "--step", repr(S), "-q", *common)
    assert quiet.stderr == "" and quiet.stdout == proc.stdout
    proc = run_cli("smooth", src, "--count", "101", *common)
    assert proc.returncode == 0 and len(proc.stdout.splitlines()) == 102
    proc = run_cli("smooth", src, "--tolerance", "0.01", *common, "--report", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr
    V = np.loadtxt(proc.stdout.splitlines()[1:], delimiter=",")
    assert dense_distance(c, V, 1000) <= 0.01
    import json
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["samples"] == len(V) and abs(rep["length"] - ref_total) <= 1e-10 * ref_total


@pytest.mark.parametrize("args", [("--step", "0"), ("--step", "-1"), ("--tolerance", "nan"),
                                  ("--step", "1", "--count", "5"), ("--tolerance", "1", "--step", "1")])
def test_cli_bad_sampling_options_exit_2(tmp_path, args):
    src = tmp_path / "w.csv"
    src.write_text("x,y\n0,0\n1,0\n2,1\n")
    proc = run_cli("smooth", src, *args)
    assert proc.returncode == 2 and proc.stdout == ""


@pytest.mark.slow
def test_long_walk_step_spacing():
    P = random_walk(20_000, 3, ratio=100.0, seed=99)
    c = Curve(P, 0.5)
    arc = ArcLength(c)
    S = arc.total / 200_000.37
    pts, _ = sample_step(c, S, arc)
    rng = np.random.default_rng(0)
    segs = np.unique(rng.integers(0, c.n_segments, 30))
    ref = np.array([ref_length(B) for B in c.bezier])
    cum = np.concatenate([[0.0], np.cumsum(ref)])
    assert len(pts) == int(np.floor(cum[-1] / S)) + 2
    for i in segs:
        k = int(np.ceil(cum[i] / S))
        assert np.linalg.norm(pts[k] - ref_point_at(c, cum, k * S)) <= 1e-9 * S


def test_step_over_pieces_restarts_at_every_corner():
    """--step on a curve with breaks, streamed over small windows, equals each piece sampled alone."""
    from toolpath.sampling import step_polyline
    P = random_walk(3000, 3, 100.0, seed=21)
    br = [1, 2, 400, 401, 1777, 2998]
    c = Curve(P, 0.5, breaks=br)
    S = 0.9
    pts, starts, rem = step_polyline(c, S, ArcLength(c, window=64))
    cuts = [0] + br + [len(P) - 1]
    assert len(starts) == len(cuts) - 1
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        alone = Curve(P[a:b + 1], 0.5)
        q, r = sample_step(alone, S)
        stop = starts[k + 1] + 1 if k + 1 < len(starts) else len(pts)
        assert np.array_equal(pts[starts[k]], P[a]) and np.array_equal(pts[stop - 1], P[b])
        assert len(pts[starts[k]:stop]) == len(q)
        assert np.abs(pts[starts[k]:stop] - q).max() <= 1e-9 * S
        assert abs(rem[k] - r) <= 1e-9 * S and 0 < rem[k] <= S


def test_step_pieces_whose_length_is_a_multiple_of_the_step():
    """Straight pieces 4 and 3 long at S = 0.5, between curved ones, streamed over 2-segment windows:
    their last multiple is their endpoint (kept once, with a last step of S), wherever the window and
    chunk boundaries fall; the other pieces are sampled as alone."""
    from toolpath.sampling import step_polyline
    rng = np.random.default_rng(4)
    head = np.cumsum(rng.uniform(0.3, 1.0, (5, 2)), axis=0) - np.array([[0.0, 6.0]])
    head[-1] = [0.0, 0.0]
    line_x = np.array([[1.0, 0.0], [2.5, 0.0], [4.0, 0.0]])             # (0,0) -> (4,0): length 4
    line_y = np.array([[4.0, 1.0], [4.0, 2.2], [4.0, 3.0]])             # (4,0) -> (4,3): length 3
    tail = np.array([4.0, 3.0]) + np.cumsum(rng.uniform(0.3, 1.0, (5, 2)), axis=0)
    P = np.vstack([head, line_x, line_y, tail])
    br = [4, 7, 10]
    c = Curve(P, 0.5, breaks=br)
    S = 0.5
    for window in (2, 3, 64):
        pts, starts, rem = step_polyline(c, S, ArcLength(c, window=window))
        assert np.isfinite(pts).all() and len(starts) == 4
        x_piece = pts[starts[1]:starts[2] + 1]
        y_piece = pts[starts[2]:starts[3] + 1]
        assert len(x_piece) == 9 and len(y_piece) == 7, window
        assert np.abs(x_piece - np.column_stack([np.arange(9) * S, np.zeros(9)])).max() <= 1e-9 * S
        assert np.abs(y_piece - np.column_stack([np.full(7, 4.0), np.arange(7) * S])).max() <= 1e-9 * S
        assert abs(rem[1] - S) <= 1e-12 * S and abs(rem[2] - S) <= 1e-12 * S
        cuts = [0] + br + [len(P) - 1]
        for k in (0, 3):
            q, r = sample_step(Curve(P[cuts[k]:cuts[k + 1] + 1], 0.5), S)
            stop = starts[k + 1] + 1 if k + 1 < len(starts) else len(pts)
            assert len(pts[starts[k]:stop]) == len(q) and np.abs(pts[starts[k]:stop] - q).max() <= 1e-9 * S
            assert abs(rem[k] - r) <= 1e-9 * S
