"""Kill tests for the mutants of ``toolpath/certify.py``'s verdict helpers (``python tools/mutation.py
--file certify.py``, issue 21): how a path is opened at its split corners, which overlaps are exempt
next to an allowed crossing, and which segments a refinement round re-tests — each against its
definition enumerated here.
"""

from __future__ import annotations

import numpy as np

from toolpath.certify import _changed_after, _near_crossing, _opened


def test_an_open_path_keeps_its_points_and_breaks_at_the_corners():
    P = np.arange(14.0).reshape(7, 2)
    origin = np.arange(7) + 10
    Q, o, closed, breaks = _opened(P, origin, False, [2, 5])
    assert Q is P and o is origin and closed is False and breaks.tolist() == [2, 5]
    Q, o, closed, breaks = _opened(P, origin, True, [])            # no corner: unchanged, still closed
    assert Q is P and closed is True and breaks.tolist() == []


def test_a_closed_path_is_opened_at_its_first_corner():
    P = np.arange(14.0).reshape(7, 2)
    origin = np.arange(7) + 10
    for at in ([0], [3], [2, 5], [1, 4, 6]):
        Q, o, closed, breaks = _opened(P, origin, True, at)
        k = at[0]
        order = [(k + i) % 7 for i in range(8)]                    # once around, the corner repeated
        assert closed is False and Q.tolist() == P[order].tolist() and o.tolist() == origin[order].tolist()
        # the other corners, numbered from the first: where they fall in the opened path
        assert breaks.tolist() == [order.index(c) for c in at[1:]], at


def _near_by_definition(pairs, crossing):
    out = []
    for i, j in pairs:
        out.append(any((abs(i - a) <= 1 and abs(j - b) <= 1) or (abs(i - b) <= 1 and abs(j - a) <= 1)
                       for a, b in crossing))
    return out


def test_overlaps_next_to_a_crossing_pair_are_exempt_in_either_order():
    ii, jj = np.triu_indices(30, 2)
    pairs = np.column_stack([ii, jj])
    for crossing in ([[5, 20]], [[5, 20], [11, 13]], [[0, 29]]):
        c = np.array(crossing)
        got = _near_crossing(pairs, c)
        assert got.tolist() == _near_by_definition(pairs, crossing)
        assert 4 <= got.sum() < len(pairs) // 2
        swapped = _near_crossing(pairs[:, ::-1], c)                   # the same pairs, the other way
        assert swapped.tolist() == got.tolist()
    assert _near_crossing(pairs, np.empty((0, 2), dtype=np.intp)).tolist() == [False] * len(pairs)
    assert _near_crossing(np.empty((0, 2), dtype=np.intp), np.array([[1, 5]])).shape == (0,)


def test_changed_segments_by_definition_open_and_closed():
    rng = np.random.default_rng(3)
    for closed in (False, True):
        for _ in range(20):
            m = int(rng.integers(3, 40))                 # segments before
            todo = np.sort(rng.choice(m, size=int(rng.integers(1, m)), replace=False))
            m_new = m + len(todo)
            new_of = {}                                   # old edge -> its new first half
            shift = 0
            for e in range(m):
                new_of[e] = e + shift
                shift += e in todo
            want = set()
            for e in todo:
                for g in range(new_of[e] - 1, new_of[e] + 3):
                    if closed:
                        want.add(g % m_new)
                    elif 0 <= g < m_new:
                        want.add(g)
            assert _changed_after(todo, m_new, closed).tolist() == sorted(want), (closed, todo.tolist())
