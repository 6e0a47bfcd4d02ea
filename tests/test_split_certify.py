"""The certifier split into rules / pairs / passes / certify and the clearance code into distance / obstacles /
clearance (issue 20): what the split made explicit — a Path's deviation bounds, the declared
``Certificate.clearance``, the named findings of a pass, the incremental pass's explicit fallback, and what
``ClearanceCheck.lower`` is for segments that did not pass."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.conftest import random_walk
from tests.geometry_util import bezier_points
from tests.test_mutation_guards_clearance import _box_triangles, _dense_clearance
from toolpath import bounds, passes
from toolpath.certify import Certificate, certify
from toolpath.clearance import check_clearance
from toolpath.curve import Curve
from toolpath.obstacles import Obstacles
from toolpath.path import Path


def _point_edge_distance(X, a, b):
    """Distance of points X (m, k, d) to the segments [a, b] (m, d), by projection (clamped)."""
    ab = (b - a)[:, None, :]
    t = np.clip(np.einsum("mkd,mkd->mk", X - a[:, None, :], ab) / np.einsum("mkd,mkd->mk", ab, ab), 0, 1)
    return np.linalg.norm(X - (a[:, None, :] + t[..., None] * ab), axis=2)


@pytest.mark.parametrize("closed, alpha, tight", [(False, 0.5, True), (True, 0.5, True), (False, 0.7, True),
                                                  (False, 0.5, False), (True, 1.0, False)])
def test_deviation_bounds_of_a_path_window_by_window(closed, alpha, tight):
    """``deviation_bounds`` takes a Path (an IndexError before): window by window it gives the whole
    curve's bounds, and they hold for dense points of every segment's curve."""
    P = random_walk(700, 2 + closed, 10.0, seed=3 + closed)
    breaks = [] if closed else [100, 333, 334, 600]
    path = Path(P, alpha, closed, breaks=breaks, window=128)
    assert path.n_windows > 1
    h = bounds.deviation_bounds(path, tight)
    whole = path.curve()
    assert h.shape == (whole.n_segments,)
    np.testing.assert_array_equal(h, bounds.deviation_bounds(whole, tight))
    X = bezier_points(whole.bezier, 48)
    d = _point_edge_distance(X, whole.bezier[:, 0], whole.bezier[:, 3]).max(axis=1)
    assert np.all(d <= h) and np.all(np.isfinite(h))
    with pytest.raises(ValueError, match="Path"):
        bounds.deviation_bounds(path, tight, f=bounds.frame(whole))


def test_certificate_clearance_is_a_declared_field():
    names = {f.name: f for f in dataclasses.fields(Certificate)}
    assert "clearance" in names and names["clearance"].default is None
    cert = certify(random_walk(40, 3, 5.0, seed=1), 0.5, False, "split", "refine")
    assert cert.clearance is None
    assert "clearance" not in repr(cert)


def test_a_pass_names_what_it_found():
    """``check_once`` returns named findings (not a 7-tuple), and they are what the certificate holds."""
    P = random_walk(300, 3, 100.0, seed=12)
    path = Path(P, 0.5, False)
    found = passes.check_once(path, passes.Layout(path, False), 0.5)
    assert isinstance(found, passes.Findings)
    cert = certify(P, 0.5, False, "report", "report")
    assert np.array_equal(found.overlap_pairs, cert.overlap_pairs) and len(found.overlap_pairs)
    assert np.array_equal(found.crossing_pairs, cert.crossing_pairs)
    assert found.local == cert.local and found.joins_failed == cert.joins_failed == []
    assert found.max_deviation_bound == cert.max_deviation_bound
    assert found.geometry.rad.shape == (path.n_segments,)


def _refined_state(P, alpha=0.5):
    """A path after one refinement round of its overlaps, with the pass before's geometry carried."""
    path = Path(P, alpha, False)
    first = passes.check_once(path, passes.Layout(path, False), alpha)
    todo = np.unique(first.overlap_pairs.ravel())
    assert len(todo)
    Q, _ = bounds.refine_edges(P, todo, False)
    m_new = len(Q) - 1
    ne = todo + np.arange(len(todo))
    changed = np.unique(np.clip((ne[:, None] + np.arange(-1, 3)).ravel(), 0, m_new - 1))
    return Path(Q, alpha, False), changed, first.geometry.after_refine(todo, m_new, changed)


def test_incremental_pass_falls_back_to_windows_explicitly():
    """Where the carried geometry has a segment of unknown region outside those the incremental pass
    would compute, ``_patch`` says so (None) and the pass builds windows: the findings of a full pass."""
    P = random_walk(400, 3, 100.0, seed=108)
    path, changed, carried = _refined_state(P)
    layout = passes.Layout(path, False)
    full = passes.check_once(path, layout, 0.5)

    def fresh(pairs):
        return pairs
    outside = np.setdiff1d(np.arange(path.n_segments), changed)[0]
    carried.known[outside] = False
    assert passes._patch(path, layout, 0.5, carried, changed, fresh) is None
    got = passes.check_once(path, layout, 0.5, changed, carried)
    for name in ("lo", "hi", "rad", "dev", "local"):
        np.testing.assert_array_equal(getattr(got.geometry, name), getattr(full.geometry, name))
    every = np.arange(path.n_segments)
    for x, y in zip(got.geometry.ends(path.points, every), full.geometry.ends(path.points, every)):
        np.testing.assert_array_equal(x, y)
    assert np.array_equal(got.overlap_pairs, full.overlap_pairs[np.isin(full.overlap_pairs, changed).any(axis=1)])
    carried.known = None                                      # nothing known: also the windows
    assert passes._patch(path, layout, 0.5, carried, changed, fresh) is None


def test_clearance_lower_of_segments_that_did_not_pass():
    """``ClearanceCheck.lower`` is a proven lower bound only where a segment passed; elsewhere it is the
    smaller of the closest measured point and ``edge_distance + h``: the curve really comes that close."""
    T = np.concatenate([_box_triangles([2, 1.2, -1], [4, 3, 1]), _box_triangles([6, -3, -1], [7, -1.0, 1])])
    x = np.linspace(0, 9, 13)
    c = Curve(np.column_stack([x, 0.6 * np.sin(1.3 * x), 0.3 * np.cos(x)]))
    true = _dense_clearance(c, T, per=400)           # an upper estimate of the curve's true distance
    spacing = float(np.max(c.edge_lengths)) / 400    # ... by at most the sample spacing
    chk = check_clearance([c], Obstacles(T), 1.2)
    bad = ~chk.ok
    assert bad.any() and chk.ok.any()
    assert np.all(chk.lower[chk.ok] <= true[chk.ok] + 1e-9)
    assert np.all(chk.lower[bad] <= np.minimum(chk.measured[bad], chk.edge_distance[bad] + chk.h[bad]))
    assert np.all(chk.lower[bad] >= true[bad] - spacing)     # not a lower bound: the curve comes this close
    assert np.all(chk.lower[bad] < 1.2 + chk.h[bad])
