"""Clearance certification (distance.py, obstacles.py, clearance.py) against independent geometry (issue 21).

Fast, so that ``tools/mutation.py`` can run it for every mutant of the clearance code. The oracles here
share nothing with the code under test: point–triangle distance by barycentric projection, segment
distances by the exact case analysis of ``tests/test_oracles``, segment–triangle distance by minimising
the (convex) point–triangle distance along the segment, curve points by de Casteljau.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.geometry_util import bezier_points
from tests.test_oracles import _point_segment, _random_segment_pairs, _segment_distance_oracle
from toolpath import clearance, distance
from toolpath import obstacles as ob
from toolpath.curve import Curve


def _point_triangle(p, T):
    """Distance of points p (k, 3) to triangles T (k, 3, 3) or (3, 3): the plane distance where the
    projection falls inside (barycentric coordinates ≥ 0), else the nearest edge."""
    T = np.broadcast_to(T, (len(p), 3, 3))
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    edges = np.min([_point_segment(p, u, v) for u, v in ((a, b), (b, c), (c, a))], axis=0)
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    ok = nn > 1e-30
    nn1 = np.where(ok, nn, 1.0)
    h = np.einsum("ij,ij->i", p - a, n) / nn1
    q = p - h[:, None] * n
    v0, v1, v2 = b - a, c - a, q - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    den = np.where(ok, d00 * d11 - d01 * d01, 1.0)
    beta = (d11 * d20 - d01 * d21) / den
    gamma = (d00 * d21 - d01 * d20) / den
    inside = ok & (beta >= 0) & (gamma >= 0) & (beta + gamma <= 1)
    return np.where(inside, np.abs(h) * np.sqrt(nn1), edges)


def _segment_triangle(p0, p1, T):
    """Distances of segments p0→p1 (k, 3) to triangles T (k, 3, 3): the point–triangle distance is
    convex along the segment, so a dense scan and then a ternary search around its best point find
    the minimum (all pairs at once)."""
    s = np.linspace(0, 1, 65)
    d = np.stack([_point_triangle(p0 + x * (p1 - p0), T) for x in s], axis=1)
    k = d.argmin(axis=1)
    lo, hi = s[np.maximum(k - 1, 0)], s[np.minimum(k + 1, 64)]
    def f(x):
        return _point_triangle(p0 + x[:, None] * (p1 - p0), T)

    for _ in range(80):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        left = f(m1) <= f(m2)
        lo, hi = np.where(left, lo, m1), np.where(left, m2, hi)
    return np.minimum(d.min(axis=1), f(0.5 * (lo + hi)))


def _to_mesh(p0, p1, T):
    """Distance of every segment to the nearest of the triangles T (t, 3, 3)."""
    k = len(p0)
    return _segment_triangle(np.repeat(p0, len(T), 0), np.repeat(p1, len(T), 0),
                             np.tile(T, (k, 1, 1))).reshape(k, len(T)).min(axis=1)


def _box_triangles(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    V = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=float)
    F = [(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5),
         (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]
    return V[np.array(F)]


def test_point_and_segment_distances_squared_against_the_oracle():
    a0, a1, b0, b1 = _random_segment_pairs(2000, 3, 17)
    np.testing.assert_allclose(distance.segment_segment_sq(a0, a1, b0, b1),
                               _segment_distance_oracle(a0, a1, b0, b1) ** 2, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(distance.point_segment_sq(a0, b0, b1), _point_segment(a0, b0, b1) ** 2, rtol=1e-12,
                               atol=1e-14)
    P = np.random.default_rng(1).normal(size=(5, 2))
    np.testing.assert_array_equal(distance.lift3(P), np.column_stack([P, np.zeros(5)]))


def test_segment_triangle_distance_against_the_oracle():
    rng = np.random.default_rng(4)
    n = 300
    T = rng.uniform(-2, 2, (n, 3, 3))
    T[:20, 2] = T[:20, 0] + 0.5 * (T[:20, 1] - T[:20, 0])          # slivers (collinear corners)
    p0 = rng.uniform(-3, 3, (n, 3))
    p1 = p0 + rng.normal(size=(n, 3)) * rng.uniform(0, 3, (n, 1))
    p1[20:40] = p0[20:40]                                           # points
    c = T.mean(axis=1)                                              # segments through the face: distance 0
    p0[40:60] = c[40:60] + rng.normal(size=(20, 3))
    p1[40:60] = 2 * c[40:60] - p0[40:60]
    got = np.sqrt(distance.segment_triangle_sq(p0, p1, T[:, 0], T[:, 1], T[:, 2]))
    want = _segment_triangle(p0, p1, T)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)    # (the oracle's minimiser: ~1e-8)
    assert np.all(got <= want + 1e-12)                              # never an overestimate
    assert np.all(got[40:60] <= 1e-12) and np.all(want[60:] > 0)
    # Parallel to the face above it: the distance is the height, attained by the endpoints' projections.
    tri = np.array([[[0.0, 0, 0], [4, 0, 0], [0, 4, 0]]])
    d = distance.segment_triangle_sq(np.array([[0.5, 0.5, 2.0]]), np.array([[1.5, 0.5, 2.0]]), tri[:, 0], tri[:, 1],
                               tri[:, 2])
    assert d.tolist() == [4.0]


def test_obstacle_index_distances_equal_brute_force():
    rng = np.random.default_rng(9)
    T = np.concatenate([_box_triangles([0, 0, 0], [1, 1, 1]), _box_triangles([3, 0, 0], [3.2, 5, 0.5]),
                        rng.uniform(-4, 8, (30, 3, 3)) * [1, 1, 0.2] + [0, 0, 4]])
    obs = ob.Obstacles(T)
    p0 = rng.uniform(-2, 6, (200, 3))
    p1 = p0 + rng.normal(size=(200, 3)) * rng.uniform(0, 4, (200, 1))
    radius = rng.uniform(0.05, 3.0, 200)
    dist, nearest = obs.segment_distance(p0, p1, radius)
    true = _to_mesh(p0, p1, T)
    within = true < radius
    assert 30 < within.sum() < 190
    np.testing.assert_allclose(dist[within], true[within], rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(dist[~within], radius[~within])
    assert np.all(nearest[~within] == -1) and np.all(nearest[within] >= 0)
    near_d = _segment_triangle(p0[within], p1[within], T[nearest[within]])
    np.testing.assert_allclose(near_d, true[within], rtol=1e-6, atol=1e-7)
    q, t = obs.candidates(p0, p1, radius)
    have = set(zip(q.tolist(), t.tolist()))
    k = len(T)
    each = _segment_triangle(np.repeat(p0, k, 0), np.repeat(p1, k, 0), np.tile(T, (len(p0), 1, 1)))
    need = {(i // k, i % k) for i in np.flatnonzero(each < np.repeat(radius, k))}
    assert need and need <= have                    # every triangle within the radius is a candidate
    pd, _ = obs.point_distance(p0[:20], 10.0)
    np.testing.assert_allclose(pd, _to_mesh(p0[:20], p0[:20], T), rtol=1e-9, atol=1e-12)


def _dense_clearance(c, T, per=200):
    X = bezier_points(distance.lift3(c.bezier.reshape(-1, c.dim)).reshape(-1, 4, 3), per)
    pts = X.reshape(-1, 3)
    d = np.min([_point_triangle(pts, t) for t in T], axis=0)
    return d.reshape(X.shape[:2]).min(axis=1)


@pytest.mark.parametrize("dim", [2, 3])
def test_check_clearance_is_sound_against_dense_distances(dim):
    # A wavy path past two boxes (prisms standing on z = 0 in 2D: the planar distance).
    T = np.concatenate([_box_triangles([2, 1.2, -1], [4, 3, 1]), _box_triangles([6, -3, -1], [7, -1.0, 1])])
    x = np.linspace(0, 9, 13)
    P = np.column_stack([x, 0.6 * np.sin(1.3 * x)] + ([0.3 * np.cos(x)] if dim == 3 else []))
    c = Curve(P)
    true = _dense_clearance(c, T)
    obs = ob.Obstacles(T)
    kinds = set()
    for C in (0.3, 0.6, 0.9, 1.2):
        chk = clearance.check_clearance([c], obs, C)
        assert np.all(true[chk.ok] >= C - 1e-9)                     # certified ⇒ really clear
        assert np.all(chk.ok[true >= C + 0.05]) or not chk.ok.all()   # (sanity of the fixture below)
        assert np.all(chk.lower[chk.ok] <= true[chk.ok] + 1e-9)       # proven lower bounds are lower
        # Measured at real curve points (each capped at C or more: "at least" beyond it).
        assert np.all(chk.measured >= np.minimum(true, C) - 1e-9)
        assert np.all(~chk.ok[true < C])                              # too close is never certified
        assert chk.certified == bool(chk.ok.all()) and chk.failed.tolist() == np.flatnonzero(~chk.ok).tolist()
        edge = _to_mesh(distance.lift3(c.bezier[:, 0]), distance.lift3(c.bezier[:, 3]), T)
        cap = chk.edge_distance < 2 * C + chk.h
        np.testing.assert_allclose(chk.edge_distance[cap], edge[cap], rtol=1e-6, atol=1e-9)
        kinds |= {"bound"} if chk.by_bound.any() else set()
        kinds |= {"dense"} if (chk.ok & ~chk.by_bound).any() else set()
        kinds |= {"failed"} if (~chk.ok).any() else set()
        # Segments certified only densely are clear by a margin the bound could not show.
        assert np.all(chk.lower[chk.ok] >= C - 1e-12)
    assert kinds == {"bound", "dense", "failed"}, kinds


def test_bisection_halves_are_the_curve():
    B = np.random.default_rng(3).normal(size=(4, 4, 3))
    H = clearance._bisect(B)
    t = np.linspace(0, 1, 9)
    whole = bezier_points(B, 16)
    halves = bezier_points(H, 8).reshape(4, 2, 9, 3)
    np.testing.assert_allclose(halves[:, 0], whole[:, :9], atol=1e-12)
    np.testing.assert_allclose(halves[:, 1], whole[:, 8:], atol=1e-12)
    assert len(t) == 9
