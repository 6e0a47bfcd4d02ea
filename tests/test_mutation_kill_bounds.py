"""bounds.segment_distances against exact rational arithmetic on near-parallel skew segments (issue 21).

A defect found by the oracle of tests/test_mutation_kill_clearance.py: the a·c − b² form overestimated
near-parallel crossing 3D segments by ~1e-8 of their length, above the 2·SAFETY·L the two capsule radii of
certify's 3D overlap test carry. Fixed in bounds.segment_distances (candidates that are all real distances,
the interior one from the cross-product form of s); this test holds it.
"""

from __future__ import annotations

import numpy as np

from tests.test_mutation_kill_clearance import _exact_segment_distance, _skew_near_parallel_pairs
from toolpath import bounds


def test_near_parallel_skew_segments_within_the_capsule_padding():
    p0, p1, q0, q1 = _skew_near_parallel_pairs(120, 5)
    got = bounds.segment_distances(p0, p1, q0, q1)
    want = np.array([_exact_segment_distance(*x) for x in zip(p0, p1, q0, q1)])
    L = np.linalg.norm(p1 - p0, axis=1)
    assert np.all(got - want <= 2 * bounds.SAFETY * L)


def test_near_parallel_crossing_2d_segments_meet():
    """2D segments crossing at angles down to 1e-9 rad: distance 0, within the capsule padding."""
    rng = np.random.default_rng(7)
    n = 400
    c = rng.uniform(-50, 50, (n, 2))                  # the crossing point
    th = rng.uniform(0, 2 * np.pi, n)
    da = 10.0 ** rng.uniform(-9, -3, n)
    L = rng.uniform(1, 20, n)
    u = np.column_stack([np.cos(th), np.sin(th)])
    v = np.column_stack([np.cos(th + da), np.sin(th + da)])
    fa, fb = rng.uniform(0.05, 0.95, (2, n))         # where along each segment they cross
    p0, p1 = c - fa[:, None] * L[:, None] * u, c + (1 - fa)[:, None] * L[:, None] * u
    q0, q1 = c - fb[:, None] * L[:, None] * v, c + (1 - fb)[:, None] * L[:, None] * v
    got = bounds.segment_distances(p0, p1, q0, q1)
    assert np.all(got <= 2 * bounds.SAFETY * L + 1e-12 * np.abs(c).max())


def test_tiny_crossing_segments_are_measured_by_rescaling():
    """Segments of length about 2^-300 (a merge tolerance of 0 keeps them) that cross: |n|², a fourth
    power of their lengths, underflows to 0, so only the rescaled computation finds that they meet."""
    rng = np.random.default_rng(11)
    n = 200
    scale = 2.0 ** -300
    c = rng.uniform(-1, 1, (n, 2)) * scale
    th = rng.uniform(0, 2 * np.pi, n)
    da = rng.uniform(0.05, 1.5, n)
    L = rng.uniform(1, 4, n) * scale
    u = np.column_stack([np.cos(th), np.sin(th)])
    v = np.column_stack([np.cos(th + da), np.sin(th + da)])
    fa, fb = rng.uniform(0.2, 0.8, (2, n))
    p0, p1 = c - fa[:, None] * L[:, None] * u, c + (1 - fa)[:, None] * L[:, None] * u
    q0, q1 = c - fb[:, None] * L[:, None] * v, c + (1 - fb)[:, None] * L[:, None] * v
    got = bounds.segment_distances(p0, p1, q0, q1)
    assert np.all(got <= 1e-9 * L)
    # ... and the same pairs at ordinary scale give the same distances, scaled (power-of-two exactness).
    big = bounds.segment_distances(p0 / scale, p1 / scale, q0 / scale, q1 / scale)
    assert np.allclose(got / scale, big, rtol=0, atol=1e-12)
    # Tiny segments apart, by up to 1000 of their lengths across and along (so |a0 − b0| is what sets the
    # scale in some rows, the segments' own lengths in others): the scaled computation, scaled back.
    off = rng.uniform(-1000, 1000, (n, 2)) * (10.0 ** rng.uniform(-3, 0, n))[:, None] * L[:, None]
    far = bounds.segment_distances(p0, p1, q0 + off, q1 + off)
    want = bounds.segment_distances(p0 / scale, p1 / scale, (q0 + off) / scale, (q1 + off) / scale) * scale
    assert np.all(np.abs(far - want) <= 1e-9 * (want + L))


def test_deviation_bound_is_the_tighter_of_its_two_bounds_on_a_smooth_contour():
    """Kills deviation_bounds fb15670e (the control-hull bound alone): on a smooth closed contour the Eq. 5/8
    form is the tighter one, at most 1.69x the curve's true distance to its edge (dense sampling), where
    the hull bound alone reaches 2.25x (measured, stop 26)."""
    from tests.geometry_util import bezier_points
    from tests.shapes import clean_contour
    from toolpath.curve import Curve

    P = clean_contour(40)
    c = Curve(P)
    q = bezier_points(c.bezier, 2000)
    a, d = P[:-1, None], (P[1:] - P[:-1])[:, None]
    t = np.clip(((q - a) * d).sum(-1) / (d * d).sum(-1), 0, 1)
    true = np.linalg.norm(q - (a + t[..., None] * d), axis=-1).max(axis=1)
    ratio = bounds.deviation_bounds(c) / true
    assert ratio.min() >= 1 and ratio.max() <= 1.8


def test_region_growth_for_rounding_is_only_on_moved_ends_and_of_the_rounding_order():
    """bounds.region_extents grows a region only where an end is moved out by an overshoot, by a bound on
    the rounding of that end. Far from the origin (1e15, an α = 1 contour and a straight run): unmoved rows
    are left exactly alone, and a moved row grows by at least half an ulp of its end points per axis (the
    rounding it must cover) and at most 16·√d·ε times their magnitude (not a margin that would raise false
    alarms). Kills the `> 0` → `>= 0` and the growth-magnitude mutants of stop 26's run."""
    from tests.shapes import clean_contour
    from toolpath.curve import Curve

    P = np.vstack([clean_contour(30) * 3, [[5, 0], [6, 0], [7, 0], [8, 0]]]) + 1e15
    for alpha in (1.0, 0.75):
        c = Curve(P, alpha)
        ext = bounds.segment_extents(c)
        reg = bounds.region_extents(c, ext)
        moved = (ext.before > 0) | (ext.after > 0)
        assert 0 < moved.sum() < len(moved)
        grow = reg.lateral - ext.lateral
        assert (grow[~moved] == 0).all()
        assert (reg.before[~moved] == ext.before[~moved]).all() and (reg.after[~moved] == ext.after[~moved]).all()
        M = np.maximum(np.abs(P[:-1]).max(axis=1), np.abs(P[1:]).max(axis=1))[moved]
        d = P.shape[1]
        assert (grow[moved] >= 0.5 * np.sqrt(d) * np.spacing(M)).all()
        assert (grow[moved] <= 16 * np.sqrt(d) * np.finfo(float).eps * M).all()
        assert np.allclose(reg.before[moved] - ext.before[moved], grow[moved], rtol=1e-6)
