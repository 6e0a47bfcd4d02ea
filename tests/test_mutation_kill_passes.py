"""Kill tests for the mutants of ``toolpath/passes.py`` (``python tools/mutation.py --file passes.py``,
issue 21): which pairs the global rule skips as adjacent and which adjacent pairs get the hull test,
against their definitions enumerated pair by pair; the regions' axes rebuilt from the kept overshoots
against the edge moved out by them, computed here.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolpath.passes import Geometry, Layout
from toolpath.path import Path


def _layout_cases():
    P = np.column_stack([np.arange(13.0), np.sin(np.arange(13.0))])
    yield P, False, np.array([], dtype=np.intp), False
    yield P, False, np.array([1, 4, 5, 11]), False
    yield P, True, np.array([], dtype=np.intp), False
    yield P, False, np.array([3, 8]), True                  # a closed path opened at its first corner
    yield P[:3], False, np.array([1]), False
    yield P[:3], True, np.array([], dtype=np.intp), False


@pytest.mark.parametrize("case", range(6))
def test_layout_against_its_definition_pair_by_pair(case):
    P, closed, breaks, split = list(_layout_cases())[case]
    path = Path(P, 0.75, closed, breaks=breaks)
    lay = Layout(path, split)
    m = len(P) if closed else len(P) - 1
    assert lay.m == m and lay.closed == closed and lay.wraps == (closed or split)
    joins = [[b - 1, b] for b in breaks] + ([[m - 1, 0]] if split else [])
    assert lay.joins.tolist() == joins and lay.joins.shape == (len(joins), 2)
    # Adjacent: consecutive segments, and the first and last where the path wraps (closed, or opened).
    ii, jj = np.triu_indices(m, 1)
    pairs = np.column_stack([ii, jj])
    want = [not (j - i == 1 or ((closed or split) and i == 0 and j == m - 1)) for i, j in pairs]
    assert lay.non_adjacent(pairs).tolist() == want
    # The hull-tested adjacent pairs of a window [s, e): (g, g + 1) for g in it, except at a break (a
    # split corner: a join), and the closed curve's wrap (m − 1, 0) with the window holding m − 1.
    for s in range(0, m):
        for e in range(s + 1, m + 2):
            want = [[g, g + 1] for g in range(s, min(e, m - 1)) if g + 1 not in breaks]
            if closed and s <= m - 1 < e:
                want.append([m - 1, 0])
            got = lay.inner(s, e)
            assert got.tolist() == want and got.shape == (len(want), 2), (s, e)


def test_region_axes_are_the_edges_moved_out_by_their_overshoots():
    rng = np.random.default_rng(9)
    for dim in (2, 3):
        P = np.cumsum(rng.normal(size=(30, dim)), axis=0)
        m = len(P)                                            # a closed path: the last edge wraps
        geo = Geometry.empty(m, dim)
        seg = np.arange(m)
        before, after = rng.uniform(0, 0.3, m), rng.uniform(0, 0.3, m)
        before[::3], after[1::4] = 0.0, 0.0
        a, b = geo.ends(P, seg)                               # no overshoots kept: the edges themselves
        assert np.array_equal(a, P) and np.array_equal(b, np.roll(P, -1, axis=0))
        geo.set_overshoots(seg, before, after)
        pick = np.array([m - 1, 4, 0, 17])
        a, b = geo.ends(P, pick)
        for k, g in enumerate(pick):
            p0, p1 = P[g], P[(g + 1) % m]
            u = (p1 - p0) / np.sqrt(((p1 - p0) ** 2).sum())
            np.testing.assert_allclose(a[k], p0 - before[g] * u, rtol=0, atol=1e-14)
            np.testing.assert_allclose(b[k], p1 + after[g] * u, rtol=0, atol=1e-14)
            assert np.isclose(np.linalg.norm(b[k] - a[k]), np.linalg.norm(p1 - p0) + before[g] + after[g])
