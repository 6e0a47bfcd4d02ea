"""Mutants of the clearance certification (toolpath/obstacles.py) killed against independent geometry.

Written for issue 21 (``tools/mutation.py --file obstacles.py``): each test checks a primitive or a
decision of the clearance proof against a computation that shares no code with it — exact rational
arithmetic (``fractions``) for segment distances, dense sampling and brute force elsewhere.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from toolpath import obstacles as ob


def _exact_segment_distance(p0, p1, q0, q1) -> float:
    """Distance of two segments in exact rational arithmetic on the given doubles: |p0 + s·u − q0 − t·v|²
    is a convex quadratic on the unit square, so its minimum is at the interior critical point (if
    the lines are not parallel and it lies in the square) or on an edge of the square (an end point of
    one segment against the other, clamped exactly)."""
    p0, p1, q0, q1 = ([Fraction(float(x)) for x in v] for v in (p0, p1, q0, q1))
    u = [b - a for a, b in zip(p0, p1)]
    v = [b - a for a, b in zip(q0, q1)]
    w = [a - b for a, b in zip(p0, q0)]

    def dot(x, y):
        return sum(i * j for i, j in zip(x, y))

    def d2(s, t):
        D = [wi + s * ui - t * vi for wi, ui, vi in zip(w, u, v)]
        return dot(D, D)

    def clamp(x):
        return min(max(x, Fraction(0)), Fraction(1))

    a, b, c, du, dv = dot(u, u), dot(u, v), dot(v, v), dot(u, w), dot(v, w)
    cands = [d2(s, clamp((b * s + dv) / c) if c else Fraction(0)) for s in (Fraction(0), Fraction(1))]
    cands += [d2(clamp((b * t - du) / a) if a else Fraction(0), t) for t in (Fraction(0), Fraction(1))]
    den = a * c - b * b
    if den > 0:
        s, t = (b * dv - c * du) / den, (a * dv - b * du) / den
        if 0 < s < 1 and 0 < t < 1:
            cands.append(d2(s, t))
    return float(min(cands)) ** 0.5


def _skew_near_parallel_pairs(n, seed):
    """Segments of length ~10 crossing over another at tiny angles (sin θ from 1e-3 down to 1e-9) and
    tiny distances, in random orientations: the closest points are interior to both."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        tilt = 10.0 ** -rng.uniform(2, 8)
        gap = rng.uniform(0, 1e-6) if k % 3 else 0.0
        x0 = rng.uniform(-1, 1)
        P = np.array([[x0, gap, -tilt], [10 + x0, gap, tilt]])
        Q = np.array([[0.0, 0, 0], [10, 0, 0]])
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        P, Q = P @ R + 3.0, Q @ R + 3.0
        out.append((P[0], P[1], Q[0], Q[1]))
    return [np.array(x) for x in zip(*out)]


def test_near_parallel_skew_segments_are_not_overestimated():
    p0, p1, q0, q1 = _skew_near_parallel_pairs(120, 5)
    got = np.sqrt(ob.segment_segment_sq(p0, p1, q0, q1))
    want = np.array([_exact_segment_distance(*x) for x in zip(p0, p1, q0, q1)])
    # Obstacles.slack is 1e-12 of the scale: an overestimate beyond it would be unsound.
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert np.all(got < 2e-6) and np.all(want[::3] < 1e-9)
    # The same pairs in the other order, and against an edge of a triangle (segment_triangle_sq).
    np.testing.assert_allclose(np.sqrt(ob.segment_segment_sq(q0, q1, p0, p1)), want, rtol=0, atol=1e-13)
    side = np.cross(q1 - q0, p1 - p0)
    apex = (q0 + q1) / 2 + 5 * np.cross(side, q1 - q0) / np.linalg.norm(np.cross(side, q1 - q0), axis=1)[:, None]
    tri = np.sqrt(ob.segment_triangle_sq(p0, p1, q0, q1, apex))
    assert np.all(tri <= want + 1e-13)


def test_segment_distances_exact_on_random_and_degenerate_pairs():
    rng = np.random.default_rng(8)
    n = 300
    p0, p1, q0, q1 = (rng.uniform(-4, 4, (n, 3)) for _ in range(4))
    p1[:30] = p0[:30]                                   # points
    q1[30:60] = q0[30:60]
    q0[60:90] = p0[60:90] + rng.uniform(-1, 1, (30, 3))        # parallel (direction scaled by ±2)
    q1[60:90] = q0[60:90] + (p1[60:90] - p0[60:90]) * rng.uniform(-2, 2, (30, 1))
    got = np.sqrt(ob.segment_segment_sq(p0, p1, q0, q1))
    want = np.array([_exact_segment_distance(*x) for x in zip(p0, p1, q0, q1)])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)
