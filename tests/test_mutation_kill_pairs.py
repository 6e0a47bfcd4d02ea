"""Kill tests for the mutants of ``toolpath/pairs.py`` (``python tools/mutation.py --file pairs.py``,
issue 21): the broad phase (sort and sweep, box prefilter) against brute force over all pairs, with
boxes that exactly touch (touching counts as meeting: sound), and the exact region test against
independent geometry (2D: the boxes' corners and edges; 3D: capsules by dense sampling of the axes).
"""

from __future__ import annotations

import numpy as np
import pytest

from toolpath.pairs import boxes_meet, region_boxes, regions_overlap, sweep_pairs


def _brute_meet(lo, hi):
    n = len(lo)
    return {(i, j) for i in range(n) for j in range(i + 1, n)
            if all(lo[i, k] <= hi[j, k] and lo[j, k] <= hi[i, k] for k in range(lo.shape[1]))}


def _touching_boxes(rng, n, dim):
    """Integer boxes on a small grid: many pairs share a face, an edge or a corner exactly."""
    lo = rng.integers(0, 12, (n, dim)).astype(float)
    hi = lo + rng.integers(0, 4, (n, dim))
    lo[:, 0] *= 3                                     # axis 0 the widest: the sweep's axis
    hi[:, 0] = lo[:, 0] + rng.integers(0, 4, n)
    return lo, hi


def _axis_count(lo, hi, axis):
    """Pairs whose intervals meet on ``axis``: what the sweep must count before the other axes."""
    n = len(lo)
    return sum(1 for i in range(n) for j in range(i + 1, n)
               if lo[i, axis] <= hi[j, axis] and lo[j, axis] <= hi[i, axis])


@pytest.mark.parametrize("dim", [2, 3])
def test_sweep_finds_every_meeting_pair_touching_included(dim):
    rng = np.random.default_rng(60 + dim)
    lo, hi = _touching_boxes(rng, 120, dim)
    want = _brute_meet(lo, hi)
    touching = {(i, j) for i, j in want if any(lo[i, k] == hi[j, k] or lo[j, k] == hi[i, k] for k in range(dim))}
    assert len(touching) > 20 and len(want) > 60
    for block in (1, 3, 1 << 15):
        got = sweep_pairs(lo, hi, 10 ** 6, block=block)
        assert got.dtype.kind == "i" and got.shape[1] == 2
        assert sorted(map(tuple, got.tolist())) == sorted(want), block
        assert (got[:, 0] < got[:, 1]).all()
        kept = sweep_pairs(lo, hi, 10 ** 6, keep=lambda p: (p[:, 0] + p[:, 1]) % 3 == 0, block=block)
        assert sorted(map(tuple, kept.tolist())) == sorted(p for p in want if sum(p) % 3 == 0)


def test_sweep_limit_counts_the_pairs_on_the_widest_axis_exactly():
    rng = np.random.default_rng(8)
    lo, hi = _touching_boxes(rng, 90, 2)
    assert _axis_count(lo, hi, 0) != _axis_count(lo, hi, 1)
    c = _axis_count(lo, hi, 0)
    assert sweep_pairs(lo, hi, c) is not None and sweep_pairs(lo, hi, c, block=4) is not None
    assert sweep_pairs(lo, hi, c - 1) is None and sweep_pairs(lo, hi, c - 1, block=4) is None


def test_sweep_of_one_box_and_of_apart_boxes():
    lo = np.zeros((1, 2))                             # a path of one segment
    assert sweep_pairs(lo, lo + 1, 10).shape == (0, 2)
    lo = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    assert sweep_pairs(lo, lo + 1, 10).shape == (0, 2)                      # apart: no pair
    assert sweep_pairs(lo, lo + 2, 10).tolist() == [[0, 1], [1, 2]]         # exactly touching


@pytest.mark.parametrize("dim", [2, 3])
def test_box_prefilter_equals_brute_force_touching_included(dim):
    rng = np.random.default_rng(70 + dim)
    a = rng.integers(0, 10, (80, dim)).astype(float)
    b = a + rng.integers(-3, 4, (80, dim))
    r = rng.integers(0, 3, 80).astype(float) * 0.5
    lo, hi = region_boxes(a, b, r)
    want = _brute_meet(lo, hi)
    ii, jj = np.triu_indices(80, 1)
    pairs = np.column_stack([ii, jj])
    for chunk in (7, 1 << 16):
        got = boxes_meet(a, b, r, pairs, chunk=chunk)
        assert {(int(i), int(j)) for i, j in pairs[got]} == want
    # the same pairs in the other order: the test is symmetric
    got = boxes_meet(a, b, r, pairs[:, ::-1])
    assert {(int(j), int(i)) for i, j in pairs[:, ::-1][got]} == want


def _box_polygon(a, b, r):
    u = (b - a) / np.linalg.norm(b - a)
    n = np.array([-u[1], u[0]]) * r
    return np.array([a - n, b - n, b + n, a + n])


def _polygons_meet(P, Q) -> bool:
    """Two convex polygons meet iff no edge normal of either separates them (projections compared
    with a margin of 1e-12: the cases below are exact or clearly apart)."""
    for poly in (P, Q):
        for k in range(4):
            e = poly[(k + 1) % 4] - poly[k]
            n = np.array([-e[1], e[0]])
            p, q = P @ n, Q @ n
            if p.max() < q.min() - 1e-12 * np.abs(n).sum() or q.max() < p.min() - 1e-12 * np.abs(n).sum():
                return False
    return True


def test_2d_regions_overlap_against_their_polygons_rotated_and_scaled():
    """Boxes around edges at all angles, apart, touching and overlapping, against the separating-axis
    test on their corner polygons written here; the same at 2^±300 (only ratios matter)."""
    rng = np.random.default_rng(12)
    k = 400
    a = rng.uniform(-2, 2, (2 * k, 2))
    b = a + rng.normal(size=(2 * k, 2)) * rng.uniform(0.1, 3, (2 * k, 1))
    r = rng.uniform(0.01, 1.0, 2 * k)
    pairs = np.column_stack([np.arange(k), np.arange(k, 2 * k)])
    want = np.array([_polygons_meet(_box_polygon(a[i], b[i], r[i]), _box_polygon(a[j], b[j], r[j]))
                     for i, j in pairs])
    assert 0.2 * k < want.sum() < 0.8 * k
    for s in (0, 300, -300):
        got = regions_overlap(np.ldexp(a, s), np.ldexp(b, s), np.ldexp(r, s), pairs)
        assert np.array_equal(got, want), (s, np.flatnonzero(got != want)[:5])


def test_3d_capsules_overlap_against_dense_axis_sampling():
    rng = np.random.default_rng(13)
    k = 300
    a = rng.uniform(-3, 3, (2 * k, 3))
    a[k:] = a[:k] + rng.uniform(-1.5, 1.5, (k, 3))   # partners near: both answers common
    b = a + rng.normal(size=(2 * k, 3)) * rng.uniform(0.1, 3, (2 * k, 1))
    r = rng.uniform(0.05, 1.0, 2 * k)
    pairs = np.column_stack([np.arange(k), np.arange(k, 2 * k)])
    t = np.linspace(0, 1, 401)[:, None]
    gap = np.empty(k)
    for q, (i, j) in enumerate(pairs):
        p = a[i] + t * (b[i] - a[i])
        s = a[j] + t * (b[j] - a[j])
        gap[q] = np.sqrt(((p[:, None] - s[None]) ** 2).sum(axis=2)).min() - r[i] - r[j]
    # Dense sampling overestimates the axis distance (never under), by at most half the sample spacing
    # of each axis: apart for sure beyond that slack, meeting for sure at or below 0.
    slack = 0.5 * (np.linalg.norm(b - a, axis=1)[pairs[:, 0]] + np.linalg.norm(b - a, axis=1)[pairs[:, 1]]) / 400
    sure_apart, sure_meet = gap > slack, gap <= 0
    assert sure_apart.sum() > 0.2 * k and sure_meet.sum() > 0.2 * k
    got = regions_overlap(a, b, r, pairs)
    assert not got[sure_apart].any() and got[sure_meet].all()
