"""The tolerance placement's bounds and polylines against independent computations (issue 21, stop 27).

Kill tests for ``tools/mutation.py --file chords.py / placement.py``. The claim under test: every chord of a
tolerance polyline stays within the tolerance of the curve. Two independent oracles:

- the *dense* deviation: 10⁴ de Casteljau points of the chord's span of the curve (from the Bézier control
  points, not the package's power basis), their distance to the chord's segment; every bound must be at
  least that (soundness);
- the *hull* bound recomputed by a second formula: the control points of a sub-arc ``[s, s']`` of a Bézier
  cubic are its blossom values ``f(s,s,s), f(s,s,s'), f(s,s',s'), f(s',s',s')`` (not the Taylor form the
  package uses), the bound the largest distance of those points to the chord's segment (the convex-hull
  argument of the docstrings). The package's bound must equal it to rounding (tightness and routing: which
  parts, which sub-arcs, which chord a part belongs to).
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from tests.conftest import random_walk
from toolpath import chords, placement, sizes
from toolpath.curve import Curve
from toolpath.path import Path

# --- independent oracles -------------------------------------------------------------------------------


def _blossom(b: np.ndarray, t1, t2, t3) -> np.ndarray:
    """Blossom f(t1, t2, t3) of the Bézier cubics ``b`` (n, 4, d) by de Casteljau with one t per level;
    ``t1..t3`` shape (n, k): returns (n, k, d)."""
    a = [b[:, i][:, None, :] for i in range(4)]
    for t in (t1, t2, t3):
        t = np.asarray(t, float)[..., None]
        a = [(1 - t) * x + t * y for x, y in zip(a, a[1:])]
    return a[0]


def _segment_distance(X: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Distance of points X (n, k, d) to the segments A[n] → B[n] (a point where A = B)."""
    d = (B - A)[:, None, :]
    r = X - A[:, None, :]
    dd = (d * d).sum(-1)
    lam = np.clip(np.where(dd > 0, (r * d).sum(-1) / np.where(dd > 0, dd, 1.0), 0.0), 0.0, 1.0)
    return np.linalg.norm(r - lam[..., None] * d, axis=-1)


def _hull_bound(b: np.ndarray, ta, tb, A, B, pieces: int) -> np.ndarray:
    """Largest distance to A → B of the control points of the ``pieces`` equal sub-arcs of [ta, tb] of
    every cubic b (n, 4, d): the blossom form."""
    ta, tb = np.asarray(ta, float), np.asarray(tb, float)
    k = np.arange(pieces + 1) / pieces
    s = ta[:, None] + (tb - ta)[:, None] * k[None, :]                  # sub-arc ends (n, pieces + 1)
    s0, s1 = s[:, :-1], s[:, 1:]
    pts = [_blossom(b, s0, s0, s0), _blossom(b, s0, s0, s1), _blossom(b, s0, s1, s1), _blossom(b, s1, s1, s1)]
    return np.max([_segment_distance(p, A, B).max(axis=1) for p in pts], axis=0)


def _parts(curve: Curve, u0, u1):
    """The chords [u0[k], u1[k]] cut at the segment joints inside them: (chord, segment, ta, tb) lists."""
    out = []
    m = curve.n_segments
    for k, (a, z) in enumerate(zip(u0, u1)):
        i = min(int(np.floor(a)), m - 1)
        while True:
            lo, hi = max(a, i) - i, min(z, i + 1) - i
            out.append((k, i, lo, hi))
            i += 1
            if i >= z or i >= m:
                break
    k, seg, ta, tb = (np.array(x) for x in zip(*out))
    return k, seg, ta.astype(float), tb.astype(float)


def _oracle_chord_bounds(curve, u0, u1, P0, P1, pieces=4, tol=None):
    """Per chord: the largest hull bound of its parts; with ``tol`` the mixed form of placement._bounds
    (a part whose whole hull clears ``tol`` keeps that figure, the others are refined into ``pieces``)."""
    k, seg, ta, tb = _parts(curve, u0, u1)
    b = curve.bezier[seg]
    fine = _hull_bound(b, ta, tb, P0[k], P1[k], pieces)
    if tol is not None:
        whole = _hull_bound(b, ta, tb, P0[k], P1[k], 1)
        fine = np.where(whole > tol, fine, whole)
    out = np.zeros(len(u0))
    np.maximum.at(out, k, fine)
    return out


def _dense_deviation(curve: Curve, u0, u1, P0, P1, per: int = 10_000) -> np.ndarray:
    """Largest distance to its chord of ``per`` + 1 de Casteljau points of every chord's span."""
    out = np.empty(len(u0))
    m = curve.n_segments
    f = np.linspace(0.0, 1.0, per + 1)
    for k in range(len(u0)):
        u = u0[k] + f * (u1[k] - u0[k])
        seg = np.minimum(np.floor(u).astype(int), m - 1)
        t = u - seg
        X = _blossom(curve.bezier[seg], t[:, None], t[:, None], t[:, None])[:, 0]
        out[k] = _segment_distance(X[None], P0[k:k + 1], P1[k:k + 1]).max()
    return out


def _curve_points(curve: Curve, u) -> np.ndarray:
    m = curve.n_segments
    seg = np.minimum(np.floor(u).astype(int), m - 1)
    t = np.asarray(u, float) - seg
    return _blossom(curve.bezier[seg], t[:, None], t[:, None], t[:, None])[:, 0]


def test_blossom_oracle_matches_curve_evaluation():
    c = Curve(random_walk(7, 3, 5.0, 2))
    u = np.random.default_rng(1).uniform(0, c.n_segments, 50)
    np.testing.assert_allclose(_curve_points(c, u), c(u), atol=1e-12)


# --- chords of every kind: on and off the curve, across joints, from and to joints, degenerate --------------

def _chords(curve: Curve, seed: int, n: int = 24):
    """Chords over random spans (some within a segment, some across up to three joints, some starting or
    ending exactly at a joint or at the curve's end), their end points on the curve or moved off it (so
    that the clamp of the projection to the segment matters), and two degenerate (a point) chords."""
    rng = np.random.default_rng(seed)
    m = curve.n_segments
    u0 = rng.uniform(0, m - 0.5, n)
    u1 = np.minimum(u0 + rng.choice([0.2, 0.7, 1.5, 2.6, 3.4], n), m)
    u0[:3] = np.floor(u0[:3])                          # from a joint
    u1[3:6] = np.minimum(np.ceil(u1[3:6]), m)          # to a joint
    u1[6] = m
    u0[7], u1[7] = m - 1, m                            # exactly the last segment
    u0[8], u1[8] = 1.0, 3.0                            # exactly two segments
    order = np.lexsort((u1, u0))
    u0, u1 = u0[order], u1[order]
    P0, P1 = curve(u0), curve(u1)
    scale = float(np.ptp(curve.points, axis=0).max())
    off = rng.normal(size=P0.shape) * 0.1 * scale
    move = rng.random(n) < 0.5
    P0[move] += off[move]
    P1[move] -= 0.5 * off[move]
    P1[-1] = P0[-1]                                    # a point chord
    P1[len(P1) // 2] = P0[len(P1) // 2]
    return u0, u1, P0, P1


_CURVES = [Curve(random_walk(9, 2, 6.0, 11)), Curve(random_walk(8, 3, 6.0, 12), alpha=1.0),
           Curve(random_walk(7, 2, 4.0, 13), alpha=0.75, closed=True)]


@pytest.mark.parametrize("which", range(len(_CURVES)))
@pytest.mark.parametrize("pieces", [1, 3, 4])
def test_chord_bounds_equal_the_hull_of_sub_arc_control_points(which, pieces):
    c = _CURVES[which]
    u0, u1, P0, P1 = _chords(c, which)
    want = _oracle_chord_bounds(c, u0, u1, P0, P1, pieces)
    scale = float(np.abs(c.points).max())
    got = chords._chord_bounds(c, u0, u1, P0, P1, pieces)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * scale)
    got = chords._chord_bounds_block(c, u0, u1, P0, P1, pieces)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * scale)


@pytest.mark.parametrize("which", range(len(_CURVES)))
def test_chord_bounds_are_sound_against_dense_sampling(which):
    c = _CURVES[which]
    u0, u1, P0, P1 = _chords(c, 100 + which)
    dense = _dense_deviation(c, u0, u1, P0, P1)
    scale = float(np.abs(c.points).max())
    for pieces in (1, 4):
        got = chords._chord_bounds(c, u0, u1, P0, P1, pieces)
        assert np.all(got >= dense - 1e-12 * scale)
    # The default is 4 sub-arcs a part.
    got = chords._chord_bounds(c, u0, u1, P0, P1)
    np.testing.assert_allclose(got, _oracle_chord_bounds(c, u0, u1, P0, P1, 4), rtol=1e-9,
                               atol=1e-12 * scale)


def test_chord_bounds_in_blocks_equal_at_once(monkeypatch):
    """Beyond _BOUND_CHUNK chords the bound is made a block at a time: the same figures, every chord."""
    c = _CURVES[0]
    u0, u1, P0, P1 = _chords(c, 7, n=23)
    want = _oracle_chord_bounds(c, u0, u1, P0, P1)
    for chunk in (5, 22, 23):
        monkeypatch.setattr(chords, "_BOUND_CHUNK", chunk)
        np.testing.assert_allclose(chords._chord_bounds(c, u0, u1, P0, P1), want, rtol=1e-9, atol=1e-12)
    assert chords._chord_bounds(c, u0[:0], u1[:0], P0[:0], P1[:0]).shape == (0,)


@pytest.mark.parametrize("which", range(len(_CURVES)))
def test_chord_deviation_bounds_of_consecutive_vertices(which):
    """Consecutive vertices u (a polyline, inner vertices moved off the curve): chord k runs from u[k] to
    u[k + 1]; the default 4 sub-arcs a part, or as given."""
    c = _CURVES[which]
    rng = np.random.default_rng(which)
    u = np.unique(np.concatenate([[0.0, 1.0, float(c.n_segments)], rng.uniform(0, c.n_segments, 9)]))
    P = c(u)
    P[1:-1] += rng.normal(size=P[1:-1].shape) * 0.05
    for pieces in (4, 2):
        args = () if pieces == 4 else (pieces,)
        got = chords._chord_deviation_bounds(c, u, P, *args)
        want = _oracle_chord_bounds(c, u[:-1], u[1:], P[:-1], P[1:], pieces)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        assert np.all(got >= _dense_deviation(c, u[:-1], u[1:], P[:-1], P[1:], 2000) - 1e-12)


# --- placement.py: _dot, part_bounds, _bounds ---------------------------------------------------------------

@pytest.mark.parametrize("shape", [(5, 1), (6, 2), (4, 3), (3, 4, 3), (2, 5, 6)])
def test_fixed_order_dot_is_the_row_dot_product(shape):
    rng = np.random.default_rng(len(shape) * 10 + shape[-1])
    a, b = rng.normal(size=shape), rng.normal(size=shape)
    a0, b0 = a.copy(), b.copy()
    want = np.array([sum(float(x) * float(y) for x, y in zip(p, q))
                     for p, q in zip(a.reshape(-1, shape[-1]), b.reshape(-1, shape[-1]))]).reshape(shape[:-1])
    got = placement._dot(a, b)
    assert got.shape == shape[:-1]
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14)
    # In the order k = 0, 1, …: exactly the left-to-right sum (the windows' bytes rely on it).
    seq = a[..., 0] * b[..., 0]
    for k in range(1, shape[-1]):
        seq = seq + a[..., k] * b[..., k]
    assert np.array_equal(got, seq)
    assert np.array_equal(a, a0) and np.array_equal(b, b0)          # the sum is not made in an input


@pytest.mark.parametrize("which", range(len(_CURVES)))
@pytest.mark.parametrize("pieces", [1, 2, 4])
@pytest.mark.parametrize("einsum", [False, True])
def test_part_bounds_equal_the_hull_of_sub_arc_control_points(which, pieces, einsum):
    c = _CURVES[which]
    u0, u1, P0, P1 = _chords(c, 30 + which)
    k, seg, ta, tb = _parts(c, u0, u1)
    want = _hull_bound(c.bezier[seg], ta, tb, P0[k], P1[k], pieces) ** 2
    kw = {"dot": chords._einsum_dot} if einsum else {}
    got = placement.part_bounds(c._coef[:, seg], ta, tb, P0[k], P1[k], pieces, **kw)
    scale = float(np.abs(c.points).max())
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * scale ** 2)
    if pieces == 4 and not einsum:
        np.testing.assert_allclose(placement.part_bounds(c._coef[:, seg], ta, tb, P0[k], P1[k]), want,
                                   rtol=1e-9, atol=1e-12 * scale ** 2)


def _polyline_chords(curve: Curve, seed: int, n: int = 20, to_end: bool = True):
    """Sorted chords that do not overlap (placement._bounds' contract): consecutive vertices over random
    parameters (joints and the ends among them, the chord before the last across four segments), a few
    chords left out (gaps; with ``to_end`` False the last one too, so the chords stop short of the end),
    the inner vertices moved off the curve, two point chords."""
    rng = np.random.default_rng(seed)
    m = curve.n_segments
    u = np.unique(np.concatenate([[0.0, 1.0, 2.0, m - 3.6, m - 0.2, float(m)],
                                  rng.uniform(0, m - 3.6, n - 5)]))
    P = curve(u)
    P[1:-1] += rng.normal(size=P[1:-1].shape) * 0.05 * float(np.ptp(curve.points, axis=0).max())
    keep = np.ones(len(u) - 1, dtype=bool)
    keep[[3, len(keep) - 4]] = False
    keep[-1] = to_end
    u0, u1, P0, P1 = u[:-1][keep], u[1:][keep], P[:-1][keep], P[1:][keep].copy()
    P1[[0, len(P1) // 2]] = P0[[0, len(P1) // 2]]
    return u0, u1, P0, P1


def _between(b: np.ndarray) -> float:
    """A tolerance halfway between the middle two distinct bounds (none at it, to rounding)."""
    v = np.unique(b)
    return float(0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2]))


@pytest.mark.parametrize("which", range(len(_CURVES)))
@pytest.mark.parametrize("parts", [1 << 14, 3, 7])
@pytest.mark.parametrize("to_end", [True, False])
def test_windowed_bounds_refine_exactly_the_parts_above_the_tolerance(monkeypatch, which, parts, to_end):
    """placement._bounds: a part whose whole hull clears the tolerance keeps that figure, the others are
    refined into 4 sub-arcs; a chord's bound is the largest of its parts, over blocks of _PARTS parts (a
    chord's parts split between blocks included)."""
    monkeypatch.setattr(placement, "_PARTS", parts)
    c = _CURVES[which]
    u0, u1, P0, P1 = _polyline_chords(c, 50 + which, to_end=to_end)
    fine = _oracle_chord_bounds(c, u0, u1, P0, P1, 4)
    tol = _between(fine)
    want = _oracle_chord_bounds(c, u0, u1, P0, P1, 4, tol=tol)
    got = placement._bounds(c, u0, u1, P0, P1, tol)
    scale = float(np.abs(c.points).max())
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * scale)
    # Sound, and a chord fails (bound > tol) exactly when its refined bound does.
    assert np.all(got >= _dense_deviation(c, u0, u1, P0, P1, 2000) - 1e-12 * scale)
    assert np.array_equal(got > tol, fine > tol) and 0 < (fine > tol).sum() < len(fine)
    np.testing.assert_allclose(got[fine > tol], fine[fine > tol], rtol=1e-9, atol=1e-12 * scale)
    assert placement._bounds(c, u0[:0], u1[:0], P0[:0], P1[:0], tol).shape == (0,)


@pytest.mark.parametrize("parts", [1 << 14, 4])
def test_windowed_bounds_of_a_path_read_by_windows(monkeypatch, parts):
    """The same bounds for a Path read by windows of 3 segments as for its Curve."""
    monkeypatch.setattr(placement, "_PARTS", parts)
    P = random_walk(12, 2, 5.0, 21)
    c = Curve(P)
    u0, u1, Q0, Q1 = _polyline_chords(c, 60)
    tol = _between(_oracle_chord_bounds(c, u0, u1, Q0, Q1))
    want = _oracle_chord_bounds(c, u0, u1, Q0, Q1, 4, tol=tol)
    got = placement._bounds(Path(P, 0.5, window=3), u0, u1, Q0, Q1, tol)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * float(np.abs(P).max()))


@pytest.mark.parametrize("which", range(len(_CURVES)))
def test_a_chord_over_a_single_parameter_bounds_that_curve_point(which):
    """A chord over [u, u] (a single curve point: at a joint, at the end, inside a segment): its bound is
    that point's distance to the chord, not 0 and not an error."""
    c = _CURVES[which]
    m = c.n_segments
    u = np.array([0.0, 2.0, 2.5, float(m)])
    C = _curve_points(c, u)
    rng = np.random.default_rng(which)
    P0, P1 = C + rng.normal(size=C.shape), C + rng.normal(size=C.shape)
    want = _segment_distance(C[:, None, :], P0, P1)[:, 0]
    assert np.all(want > 0.01)
    seg = np.minimum(u.astype(int), m - 1)
    for got in (chords._chord_bounds(c, u, u, P0, P1), chords._chord_bounds_block(c, u, u, P0, P1),
                np.sqrt(placement.part_bounds(c._coef[:, seg], u - seg, u - seg, P0, P1))):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(placement._bounds(c, u, u, P0, P1, 0.01), want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(placement._bounds(c, u, u, P0, P1, 1e6), want, rtol=1e-9, atol=1e-12)


def _peak(f, *args) -> int:
    tracemalloc.start()
    try:
        f(*args)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_chord_bounds_in_blocks_hold_a_few_floats_a_chord(monkeypatch):
    """The bound's temporaries (about 1 KB a chord) are held for one block of chords at a time only: with
    blocks of 64, 4000 chords take a small fraction of the memory they take at once."""
    c = Curve(random_walk(50, 2, 5.0, 3))
    u = np.sort(np.random.default_rng(0).uniform(0, 49, 4001))
    u[0], u[-1] = 0.0, 49.0
    P = c(u)
    args = (c, u[:-1], u[1:], P[:-1], P[1:])
    at_once = _peak(chords._chord_bounds_block, *args)
    monkeypatch.setattr(chords, "_BOUND_CHUNK", 64)
    assert _peak(chords._chord_bounds, *args) < 0.2 * at_once


# --- tolerance_polyline: every chord within the tolerance, near the optimum -----------------------------------

def _phi_by_gauss(curve: Curve, nodes: int = 64) -> np.ndarray:
    """∫√κ ds of every segment: 64-point Gauss–Legendre, |B'| and |B'×B''| from the Bézier control points
    (√κ·|B'| = (|B'×B''| / |B'|)^½, Lagrange's identity for the cross product in any dimension)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    T = (0.5 * (x + 1))[None, :, None]
    B = curve.bezier
    d0, d1, d2 = (3 * (B[:, k + 1] - B[:, k])[:, None, :] for k in range(3))
    v = (1 - T) ** 2 * d0 + 2 * T * (1 - T) * d1 + T * T * d2
    a = 2 * ((1 - T) * (d1 - d0) + T * (d2 - d1))
    vv, aa, va = (v * v).sum(-1), (a * a).sum(-1), (v * a).sum(-1)
    g = np.sqrt(np.sqrt(np.maximum(vv * aa - va * va, 0.0)) / np.sqrt(vv))
    return (g * 0.5 * w).sum(axis=1)


_POLY_CURVES = [Curve(random_walk(12, 2, 6.0, 1)), Curve(random_walk(10, 2, 4.0, 2), alpha=0.75, closed=True),
                Curve(random_walk(12, 3, 6.0, 3), alpha=1.0, breaks=[4, 8])]


def _check_polyline(c: Curve, tol: float, P, u):
    """The contract of a tolerance polyline: parameters from 0 to m strictly increasing with every corner
    among them, vertices on the curve (corners and the end exactly the waypoints), every chord within
    ``tol`` of the curve (dense sampling); returns the densest chord's deviation."""
    m = c.n_segments
    assert u[0] == 0 and u[-1] == m and np.all(np.diff(u) > 0) and len(P) == len(u)
    scale = float(np.abs(c.points).max())
    np.testing.assert_allclose(P, _curve_points(c, u), rtol=0, atol=1e-12 * scale)
    off = c.piece_offsets
    at = np.searchsorted(u, off[:-1])
    assert np.array_equal(u[at], off[:-1].astype(float))
    assert np.array_equal(P[at], c.points[off[:-1]])
    assert np.array_equal(P[-1], c.points[0] if c.closed else c.points[-1])
    err = _dense_deviation(c, u[:-1], u[1:], P[:-1], P[1:], 2000)
    assert err.max() <= tol
    return float(err.max())


@pytest.mark.parametrize("which", range(len(_POLY_CURVES)))
@pytest.mark.parametrize("rel", [1e-2, 1e-3])
def test_tolerance_polyline_meets_its_tolerance_with_near_the_fewest_chords(which, rel):
    c = _POLY_CURVES[which]
    tol = rel * float(np.linalg.norm(np.ptp(c.points, axis=0)))
    P, u, opt = chords.tolerance_polyline(c, tol)
    err = _check_polyline(c, tol, P, u)
    independent = _phi_by_gauss(c).sum() / np.sqrt(8 * tol)
    assert abs(opt / independent - 1) <= 2e-3                     # measured 3e-4 .. 5e-4 (K = 32 cells)
    # Near the asymptotic optimum (measured 1.03 .. 1.08 at 1e-3, 1.12 .. 1.16 at 1e-2), not wastefully
    # dense (some chord uses most of the tolerance).
    assert len(P) - 1 <= (1.1 if rel < 5e-3 else 1.2) * independent + c.n_pieces
    assert err >= 0.9 * tol
    P2, opt2 = chords.sample_tolerance(c, tol)
    assert np.array_equal(P2, P) and opt2 == opt


@pytest.mark.parametrize("which", range(len(_POLY_CURVES)))
def test_tolerance_polyline_by_splits_only_and_at_half_the_spacing(which):
    """rounds=0: the estimate's placement repaired by midpoint splits only (sound, within 1.5x the optimum);
    safety ½: the estimate at half the spacing, every piece ⌈2·share/h⌉ chords (no chord fails there)."""
    c = _POLY_CURVES[which]
    tol = 1e-3 * float(np.linalg.norm(np.ptp(c.points, axis=0)))
    per = _phi_by_gauss(c)
    independent = per.sum() / np.sqrt(8 * tol)
    P, u, opt = chords.tolerance_polyline(c, tol, rounds=0)
    _check_polyline(c, tol, P, u)
    assert len(P) - 1 <= 1.5 * independent + c.n_pieces
    P, u, opt = chords.tolerance_polyline(c, tol, safety=0.5)
    _check_polyline(c, tol, P, u)
    off = c.piece_offsets
    share = np.array([per[a:z].sum() for a, z in zip(off[:-1], off[1:])]) / np.sqrt(8 * tol)
    assert abs(opt / independent - 1) <= 2e-3
    assert abs((len(P) - 1) - np.ceil(2 * share).sum()) <= 1
    P3, u3, opt3 = chords.tolerance_polyline(c, tol, safety=0.5, per_segment=8)
    _check_polyline(c, tol, P3, u3)
    assert abs(opt3 / independent - 1) <= 1e-2                    # 8 cells a segment: a coarser guide


def test_tolerance_polyline_of_a_path_equals_that_of_its_curve():
    P = random_walk(12, 3, 6.0, 3)
    c = Curve(P, 1.0, breaks=[4, 8])
    want = chords.tolerance_polyline(c, 0.01)
    got = chords.tolerance_polyline(Path(P, 1.0, breaks=[4, 8], window=5), 0.01)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]) and got[2] == want[2]


@pytest.mark.parametrize("tol", [0.0, -1.0, float("nan"), float("inf")])
def test_tolerance_polyline_refuses_a_tolerance_that_is_not_positive_and_finite(tol):
    with pytest.raises(ValueError, match="tolerance must be a positive finite number"):
        chords.tolerance_polyline(_POLY_CURVES[0], tol)


def test_tolerance_polyline_refuses_a_tolerance_below_the_rounding():
    c = Curve(random_walk(6, 2, 3.0, 4) + 1e6)
    with pytest.raises(ValueError, match="below the rounding"):
        chords.tolerance_polyline(c, 1e-12)


def test_tolerance_polyline_size_is_refused_before_placing(monkeypatch):
    """The vertices the placement writes (optimum/safety, plus one a piece end) are refused beyond the
    sample limit, before any is placed: the limit just below the count refuses, at the count it passes."""
    c = _POLY_CURVES[2]
    safety = 0.5
    opt = chords.tolerance_polyline(c, 0.01, safety=safety)[2]
    n = opt / safety + len(c.piece_offsets)
    monkeypatch.setattr(sizes, "MAX_SAMPLES", int(np.floor(n)) - 1)
    with pytest.raises(ValueError, match=f"would write {int(n):,} points"):
        chords.tolerance_polyline(c, 0.01, safety=safety)
    monkeypatch.setattr(sizes, "MAX_SAMPLES", int(np.ceil(n)))
    chords.tolerance_polyline(c, 0.01, safety=safety)


def _dense_deviation_all(curve: Curve, u, P, per: int = 200) -> np.ndarray:
    """_dense_deviation of the chords of a polyline, all at once (``per`` + 1 de Casteljau points a chord)."""
    f = np.linspace(0.0, 1.0, per + 1)
    U = u[:-1, None] + f[None, :] * np.diff(u)[:, None]
    X = _curve_points(curve, U.ravel()).reshape(U.shape + (curve.dim,))
    A, d = P[:-1, None, :], (P[1:] - P[:-1])[:, None, :]
    lam = np.clip(((X - A) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(X - A - lam[..., None] * d, axis=-1).max(axis=1)


def _long_wiggle(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(1.0, 2.0, n))
    return np.column_stack([x, 3.0 * np.sin(x / 40.0) + 0.2 * np.sin(x / 3.1)])


def test_a_long_path_is_placed_window_by_window_without_building_its_curve(monkeypatch):
    """Beyond _BIG_PATH segments a Path is read by its windows (its whole curve never built), with the same
    vertices as its Curve, every chord within the tolerance and near the optimum."""
    P = _long_wiggle(chords._BIG_PATH + 2, 5)
    c = Curve(P)
    tol = 0.01
    V, u, opt = chords.tolerance_polyline(c, tol)
    W, w, o = placement.windowed_polyline(c, tol)
    assert np.array_equal(W, V) and np.array_equal(w, u) and o == opt
    assert u[0] == 0 and u[-1] == c.n_segments and np.all(np.diff(u) > 0)
    np.testing.assert_allclose(V, _curve_points(c, u), rtol=0, atol=1e-12 * float(np.abs(P).max()))
    assert _dense_deviation_all(c, u, V).max() <= tol
    independent = _phi_by_gauss(c).sum() / np.sqrt(8 * tol)
    assert abs(opt / independent - 1) <= 1e-2 and len(V) - 1 <= 1.2 * independent
    monkeypatch.setattr(Path, "curve", lambda self: pytest.fail("the whole curve was built"))
    W, w, o = chords.tolerance_polyline(Path(P, 0.5, window=700), tol)
    assert np.array_equal(W, V) and np.array_equal(w, u) and o == opt


def test_point_chords_are_bounded_without_a_floating_point_error():
    """A chord whose ends coincide (A = B) is a point: its bound is the farthest control point's distance to
    it, computed without a division by zero (which would reach the user as a numpy warning)."""
    c = _CURVES[1]
    u0, u1 = np.array([0.3, 1.0, 4.2]), np.array([0.9, 2.5, 5.0])
    A = _curve_points(c, u0)
    want = _oracle_chord_bounds(c, u0, u1, A, A)
    with np.errstate(divide="raise", invalid="raise"):
        got = chords._chord_bounds(c, u0, u1, A, A)
        got_w = placement._bounds(c, u0, u1, A, A, 1e-9)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got_w, want, rtol=1e-9, atol=1e-12)


def test_a_straight_piece_is_one_chord_and_its_corners_stay_vertices():
    """A piece whose waypoints are equally spaced on a line is a straight segment (Φ = 0 on it, exactly):
    the fewest chords is one, from corner to corner, and the corners of the pieces around it are vertices."""
    P = np.array([[4, 9], [5, 6], [8, 5], [10, 2], [10, 5], [10, 8], [10, 11], [12, 13], [15, 12], [17, 14]],
                 float)
    for c in (Curve(P, breaks=[3, 6]), Curve(P[:7], breaks=[3])):       # straight in the middle, at the end
        assert _phi_by_gauss(c)[3:6].max() == 0.0
        for tol in (0.05, 0.002):
            V, u, opt = chords.tolerance_polyline(c, tol)
            _check_polyline(c, tol, V, u)
            assert u[(u >= 3) & (u <= 6)].tolist() == [3.0, 6.0]
            independent = _phi_by_gauss(c).sum() / np.sqrt(8 * tol)
            assert abs(opt / independent - 1) <= 5e-3              # (a short piece: 2e-3 measured)


def test_pieces_that_begin_straight_still_begin_at_their_corners():
    """Pieces whose first segment is straight (three equally spaced waypoints on a line: Φ = 0 on it): Φ does
    not grow there, but the piece's first vertex is still its corner (u = 0 for the first piece)."""
    P = np.array([[0, 0], [3, 0], [6, 0], [8, 2], [9, 5], [12, 5], [15, 5], [18, 5], [19, 8], [17, 10]], float)
    c = Curve(P, breaks=[5])
    phi = _phi_by_gauss(c)
    assert phi[0] == 0.0 and phi[5] == 0.0 and phi[1:5].min() > 0
    for tol in (0.05, 0.002):
        V, u, opt = chords.tolerance_polyline(c, tol)
        _check_polyline(c, tol, V, u)
        assert abs(opt / (phi.sum() / np.sqrt(8 * tol)) - 1) <= 2e-3


@pytest.mark.parametrize("alpha", [0.5, 1.0])
def test_tolerance_polyline_does_not_depend_on_the_unit(alpha):
    """The same curve and tolerance in another unit (both times 2⁻⁸, exact in binary; Φ and h scale by 2⁻⁴)
    give the same parameters and the same vertices in that unit."""
    P = random_walk(12, 3, 6.0, 3)
    s = 2.0 ** -8
    for tol in (0.05, 0.005):
        V, u, opt = chords.tolerance_polyline(Curve(P, alpha, breaks=[4, 8]), tol)
        W, w, o = chords.tolerance_polyline(Curve(P * s, alpha, breaks=[4, 8]), tol * s)
        assert np.array_equal(w, u) and np.array_equal(W, V * s) and o == opt
