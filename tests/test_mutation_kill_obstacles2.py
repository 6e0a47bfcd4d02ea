"""Kill tests for ``toolpath/obstacles.py``'s ``Obstacles.candidates`` and ``Obstacles.segment_distance``
(``python tools/mutation.py --file obstacles.py``, issue 21, stop 27).

The index must find every triangle within a segment's radius: checked against the exhaustive minimum over
all triangles (every pair measured by ``distance.segment_triangle_sq``, itself mutation-tested against
exact oracles), for long segments cut into many pieces, segments centred on the origin and far from it,
points (zero-length segments), scalar and per-query radii, 2D and 3D queries.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolpath.distance import segment_triangle_sq
from toolpath.obstacles import Obstacles


def _brute(P0, P1, T):
    """Exhaustive distance of every segment to the triangles, and the index of a nearest one."""
    n, m = len(P0), len(T)
    q = np.repeat(np.arange(n), m)
    t = np.tile(np.arange(m), n)
    d = np.sqrt(segment_triangle_sq(P0[q], P1[q], T[t, 0], T[t, 1], T[t, 2])).reshape(n, m)
    return d.min(axis=1), d


def _lift(P):
    return np.column_stack([P, np.zeros(len(P))]) if P.shape[1] == 2 else P


@pytest.mark.parametrize("offset", [0.0, 40.0])
def test_segment_distance_equals_the_exhaustive_minimum(offset):
    rng = np.random.default_rng(7)
    # small triangles scattered along the x axis between -6 and 6 (sizes 0.02 .. 0.6: several size classes)
    c = np.column_stack([rng.uniform(-6, 6, 300), rng.uniform(-1, 1, 300), rng.uniform(-0.5, 0.5, 300)])
    size = np.exp(rng.uniform(np.log(0.02), np.log(0.6), 300))
    T = c[:, None, :] + size[:, None, None] * rng.normal(size=(300, 3, 3)) + offset
    obs = Obstacles(T)
    # segments of length 10 centred on the origin (P0 = −P1 there), shorter ones, and points
    P0 = np.vstack([[[-5.0, 0.2, 0.0]], [[-5.0, -0.7, 0.3]], rng.uniform(-6, 6, (20, 3)), [[4.9, 0.1, 0.0]]])
    P1 = np.vstack([[[5.0, 0.2, 0.0]], [[5.0, 0.6, -0.2]], rng.uniform(-6, 6, (20, 3)), [[4.9, 0.1, 0.0]]])
    P0, P1 = P0 + offset, P1 + offset
    want, _ = _brute(P0, P1, T)
    for radius in (0.25, np.linspace(0.05, 1.5, len(P0))):
        R = np.broadcast_to(radius, (len(P0),))
        assert ((want < R).sum() > 5) and ((want >= R).sum() > 3)       # both cases present
        dist, nearest = obs.segment_distance(P0, P1, radius)
        near = want < R
        assert np.allclose(dist[near], want[near], rtol=1e-12, atol=1e-12)
        assert (dist[~near] == R[~near]).all() and (nearest[~near] == -1).all()
        # the triangle named is one at that distance
        got = np.sqrt(segment_triangle_sq(P0[near], P1[near], *(T[nearest[near], k] for k in range(3))))
        assert np.allclose(got, want[near], rtol=1e-12, atol=1e-12)


def test_candidates_cover_every_triangle_within_the_radius_2d_queries():
    rng = np.random.default_rng(11)
    c = np.column_stack([rng.uniform(-8, 8, 200), rng.uniform(-2, 2, 200), np.zeros(200)])
    T = c[:, None, :] + 0.1 * rng.normal(size=(200, 3, 3))
    obs = Obstacles(T)
    P0 = np.array([[-8.0, 0.0], [-3.0, 1.0], [2.0, -1.5]])
    P1 = np.array([[8.0, 0.0], [3.0, -1.0], [2.0, -1.5]])
    radius = 0.4
    q, t = obs.candidates(_lift(P0), _lift(P1), radius)
    pairs = set(zip(q.tolist(), t.tolist()))
    assert len(pairs) == len(q)                                    # de-duplicated
    ql, tl = obs.candidates(_lift(P0).tolist(), _lift(P1).tolist(), [radius] * len(P0))   # array-likes
    assert ql.tolist() == q.tolist() and tl.tolist() == t.tolist()
    _, d = _brute(_lift(P0), _lift(P1), T)
    within = np.argwhere(d < radius)
    assert len(within) > 10
    assert {(int(i), int(j)) for i, j in within} <= pairs
    dist, _ = obs.segment_distance(P0, P1, radius)
    assert np.allclose(dist, np.minimum(d.min(axis=1), radius), rtol=1e-12, atol=1e-12)


def _tiny_triangles(centres, size=1e-4):
    """Near-point triangles (one size class, radius about ``size``) at the given centres."""
    shape = size * np.array([[1.0, 0.0, 0.0], [-0.5, 0.8, 0.0], [-0.5, -0.8, 0.3]])
    return np.asarray(centres, float)[:, None, :] + shape[None]


def test_triangles_just_beyond_the_ends_along_the_axis_are_found():
    # A segment of 10 at radius 0.25 is cut into 40 pieces; a triangle 0.99·radius beyond an end along the
    # axis lies half a piece plus 0.99·radius from the last piece's midpoint: the ball must reach it.
    R = 0.25
    for offset in (0.0, 40.0):
        P0, P1 = np.array([[-5.0, 0, 0]]) + offset, np.array([[5.0, 0, 0]]) + offset
        T = _tiny_triangles(np.array([[5 + 0.99 * R, 0, 0], [-5 - 0.99 * R, 0, 0], [0, 3.0, 0]]) + offset)
        obs = Obstacles(T)
        want, _ = _brute(P0, P1, T)
        assert want[0] < R
        dist, nearest = obs.segment_distance(P0, P1, R)
        assert dist[0] == pytest.approx(want[0], rel=1e-12) and nearest[0] in (0, 1)


def test_a_single_triangle_within_reach_and_none_at_all():
    T = _tiny_triangles([[0.0, 0.1, 0.0]])
    obs = Obstacles(T)
    P0, P1 = np.array([[-1.0, 0, 0], [5.0, 5.0, 0]]), np.array([[1.0, 0, 0], [6.0, 5.0, 0]])
    want, _ = _brute(P0, P1, T)
    dist, nearest = obs.segment_distance(P0, P1, 0.5)              # one hit in all: the first query's
    assert dist[0] == pytest.approx(want[0], rel=1e-12) and nearest.tolist() == [0, -1] and dist[1] == 0.5
    # one query, one piece, one triangle: a single hit in all
    dist, nearest = obs.point_distance(np.array([[0.0, 0.0, 0.0]]), 0.5)
    want, _ = _brute(np.zeros((1, 3)), np.zeros((1, 3)), T)
    assert want[0] < 0.5 and dist[0] == pytest.approx(want[0], rel=1e-12) and nearest.tolist() == [0]
    dist, nearest = obs.segment_distance(P0[1:], P1[1:], 0.5)      # no hit at all
    q, t = obs.candidates(P0[1:], P1[1:], 0.5)
    assert q.shape == t.shape == (0,)
    assert dist.tolist() == [0.5] and nearest.tolist() == [-1]


def test_more_candidate_pairs_than_one_block():
    # 420 triangles and 420 short segments all within reach of each other: 176400 pairs, more than one
    # block of segment_distance (2^17): every block must be measured.
    rng = np.random.default_rng(5)
    T = _tiny_triangles(rng.uniform(-1, 1, (420, 3)), size=1e-2)
    P0 = rng.uniform(-1, 1, (420, 3))
    P1 = P0 + rng.uniform(-0.05, 0.05, (420, 3))
    obs = Obstacles(T)
    q, _ = obs.candidates(P0, P1, 4.0)
    assert len(q) == 420 * 420 > 1 << 17
    want, _ = _brute(P0, P1, T)
    dist, nearest = obs.segment_distance(P0, P1, 4.0)
    assert np.allclose(dist, want, rtol=1e-12, atol=1e-15)
    got = np.sqrt(segment_triangle_sq(P0, P1, *(T[nearest, k] for k in range(3))))
    assert np.allclose(got, want, rtol=1e-12, atol=1e-15)
