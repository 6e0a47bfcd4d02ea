"""One pass of the rules over a whole path (all pieces at once), window by window, and the incremental pass
of a refinement round: the local rule and the hull tests of adjacent pairs (:mod:`toolpath.rules`), the
regions and deviation bounds of every segment (:mod:`toolpath.bounds`), the global rule
(:mod:`toolpath.pairs`). The path is processed window by window (:class:`toolpath.path.Path`); only the
regions are kept. Once few segments change per round, a pass recomputes only their regions (from one
curve of just those segments, :meth:`Path.segments_curve`; the others are carried over, renumbered) and
re-tests only the pairs that involve them. :mod:`toolpath.certify` runs the rounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toolpath import bounds
from toolpath.curve import Curve, edge_lengths
from toolpath.pairs import boxes32, overlapping_boxes
from toolpath.path import Path
from toolpath.rules import hulls_meet_only_at_joint, local_violations

__all__ = ["INCREMENTAL_SHARE", "Findings", "Geometry", "Layout", "check_once"]


class Layout:
    """Which segment pairs are adjacent (excluded from the global rule) and which meet at a split corner."""

    def __init__(self, path: Path, closed_path_split: bool):
        m = path.n_segments
        self.m = m
        self.wraps = path.closed or closed_path_split             # segments 0 and m − 1 meet
        self.closed = path.closed
        self.breaks = path.breaks
        joins = [np.column_stack([path.breaks - 1, path.breaks])]
        if closed_path_split:
            joins.append(np.array([[m - 1, 0]]))
        self.joins = np.concatenate(joins).astype(np.intp).reshape(-1, 2)

    def inner(self, s: int, e: int) -> np.ndarray:
        """Adjacent pairs (g, g + 1) with g in [s, e) that are not at a split corner, and the wrap of a
        closed curve with its window (tested by hulls for α ≠ ½)."""
        g = np.arange(s, min(e, self.m - 1))
        pairs = np.column_stack([g, g + 1])[~np.isin(g + 1, self.breaks)]
        if self.closed and s <= self.m - 1 < e:
            pairs = np.vstack([pairs, [[self.m - 1, 0]]])
        return pairs

    def non_adjacent(self, pairs: np.ndarray) -> np.ndarray:
        i, j = pairs[:, 0], pairs[:, 1]
        adj = j - i <= 1
        if self.wraps:
            adj |= (i == 0) & (j == self.m - 1)
        return ~adj


class _Hulls:
    """Adjacent pairs for the exact hull test, collected window by window: a pair inside one window is
    tested there; the Bézier points of a pair split across windows are kept until both are seen."""

    def __init__(self):
        self.failed = []
        self.pending = {}                                      # segment → Bézier points (4, d)
        self.later = []

    def see(self, pairs: np.ndarray, s: int, B: np.ndarray) -> None:
        e = s + len(B)
        if not len(pairs):
            return
        inside = (pairs >= s) & (pairs < e)
        both = inside.all(axis=1)
        if both.any():
            p = pairs[both]
            ok = hulls_meet_only_at_joint(B[p[:, 0] - s], B[p[:, 1] - s])
            self.failed += [tuple(map(int, q)) for q in p[~ok]]
        for q in pairs[~both]:
            for g in q:
                if s <= g < e:
                    self.pending[int(g)] = B[g - s].copy()
            self.later.append(tuple(map(int, q)))

    def finish(self) -> list:
        if self.later:
            later = np.array(sorted(set(self.later)), dtype=np.intp)
            first = np.stack([self.pending[int(i)] for i in later[:, 0]])
            second = np.stack([self.pending[int(j)] for j in later[:, 1]])
            ok = hulls_meet_only_at_joint(first, second)
            self.failed += [tuple(map(int, q)) for q in later[~ok]]
        return sorted(set(self.failed))


#: After a refinement round, a pass looks only at pairs with a changed segment once fewer than this
#: share of the segments changed (the other pairs were tested in the round before and are the same).
INCREMENTAL_SHARE = 0.2


@dataclass
class Geometry:
    """What a pass keeps per segment for the next one: the region, the deviation bound and whether the
    local rule fails. ``known``: segments carried over from the pass before (None: all computed).

    A region is kept as its axis-aligned box in single precision, rounded outward (``lo``, ``hi``: the
    broad phase's input), its radius, and its overshoots ``before`` and ``after`` the edge, from which
    :meth:`ends` rebuilds the axis exactly as :func:`toolpath.bounds.bounding_regions` made it: 32
    bytes a region in 3D where its axis ends, radius and boxes took 80 (at 10⁷ segments, 480 MB less).
    The overshoots are None while all are 0, as they are on every path at α = ½ seen so far (the
    control points project inside their edge)."""

    lo: np.ndarray
    hi: np.ndarray
    before: np.ndarray | None
    after: np.ndarray | None
    rad: np.ndarray
    dev: np.ndarray
    local: np.ndarray
    known: np.ndarray | None = None

    FIELDS = ("lo", "hi", "before", "after", "rad", "dev", "local")

    @classmethod
    def empty(cls, m: int, d: int) -> "Geometry":
        return cls(np.empty((m, d), dtype=np.float32), np.empty((m, d), dtype=np.float32), None, None,
                   np.empty(m), np.empty(m), np.zeros(m, dtype=bool))

    def set_overshoots(self, at, before: np.ndarray, after: np.ndarray) -> None:
        """Store the overshoots of segments ``at`` (an absent array holds zeros: made when one is not)."""
        for name, values in (("before", before), ("after", after)):
            if getattr(self, name) is None and values.any():
                setattr(self, name, np.zeros(len(self.rad)))
            if getattr(self, name) is not None:
                getattr(self, name)[at] = values

    def _overshoot(self, name: str, seg: np.ndarray) -> np.ndarray:
        values = getattr(self, name)
        return np.zeros(len(seg)) if values is None else values[seg]

    def ends(self, points: np.ndarray, seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The axis ends ``a``, ``b`` of the regions of segments ``seg`` of the path through ``points``:
        the same operations on the same numbers as :func:`toolpath.bounds.bounding_regions` (the
        segment's edge ``Pᵢ₊₁ − Pᵢ``, its length, ``B₀ = Pᵢ``, ``B₃ = Pᵢ₊₁``), so the same bits."""
        p0, p1 = points[seg], points[(seg + 1) % len(points)]
        E = p1 - p0
        axis = E / edge_lengths(E)[:, None]
        before, after = self._overshoot("before", seg), self._overshoot("after", seg)
        return p0 - before[:, None] * axis, p1 + after[:, None] * axis

    def after_refine(self, todo: np.ndarray, m_new: int, changed: np.ndarray) -> "Geometry":
        """The same segments in the numbering after halving the edges ``todo`` (sorted): those not
        halved move up by the halvings before them; the ``changed`` ones are left unknown."""
        keep = np.ones(len(self.rad), dtype=bool)
        keep[todo] = False
        old = np.flatnonzero(keep)
        new = old + np.searchsorted(todo, old)
        fields = [getattr(self, name) for name in self.FIELDS]
        out = Geometry(*(None if x is None else np.zeros((m_new,) + x.shape[1:], dtype=x.dtype)
                         for x in fields), known=np.zeros(m_new, dtype=bool))
        for name, src in zip(self.FIELDS, fields):
            if src is not None:
                getattr(out, name)[new] = src[old]
        out.known[new] = True
        out.known[changed] = False
        return out


def _regions_into(geo: Geometry, at, curve: Curve, alpha: float, rows=slice(None)) -> None:
    """Regions, deviation bounds and local-rule flags of ``curve``'s segments ``rows`` into ``geo`` at
    ``at``."""
    f = bounds.frame(curve)
    ext = bounds.segment_extents(curve, True, f)
    reg = bounds.bounding_regions(curve, True, ext)
    grown = bounds.region_extents(curve, ext)                   # the overshoots the regions were made of
    geo.lo[at], geo.hi[at] = boxes32(reg.a[rows], reg.b[rows], reg.radius[rows])
    geo.set_overshoots(at, grown.before[rows], grown.after[rows])
    geo.rad[at] = reg.radius[rows]
    geo.dev[at] = bounds.deviation_bounds(curve, True, f, ext)[rows]
    if alpha != 0.5:
        bad = np.zeros(curve.n_segments, dtype=bool)
        bad[local_violations(curve, f)] = True
        geo.local[at] = bad[rows]


def _patch(path: Path, layout: Layout, alpha: float, geo: Geometry, changed: np.ndarray, fresh):
    """The incremental pass's geometry: only the ``changed`` segments (and the partners of the adjacent
    pairs to re-test) are computed, from one curve of just those segments; returns the failed joins and
    adjacent pairs, or None where this pass cannot serve and the caller must build windows: where that
    curve cannot be built, or where a segment of unknown region would not be computed (never: be safe)."""
    joins = fresh(layout.joins)
    inner = fresh(layout.inner(0, path.n_segments)) if alpha != 0.5 else np.empty((0, 2), dtype=np.intp)
    need = np.unique(np.concatenate([changed, joins.ravel(), inner.ravel()]))
    if geo.known is None or not np.isin(np.flatnonzero(~geo.known), need).all():
        return None
    try:
        curve, loc = path.segments_curve(need)
    except ValueError:              # a throw-away edge of zero length (the path passes a point twice)
        return None
    _regions_into(geo, need, curve, alpha, loc)
    B = curve.bezier

    def failed(pairs):
        if not len(pairs):
            return []
        at = loc[np.searchsorted(need, pairs)]
        ok = hulls_meet_only_at_joint(B[at[:, 0]], B[at[:, 1]])
        return sorted(set(tuple(map(int, q)) for q in pairs[~ok]))

    return failed(joins), failed(inner)


def _windows_pass(path: Path, layout: Layout, alpha: float, geo: Geometry, fresh):
    """The full pass's geometry, window by window, into ``geo``; the hull tests of the adjacent pairs
    that ``fresh`` keeps. Returns the failed joins and adjacent pairs."""
    m = path.n_segments
    joins, inner = _Hulls(), _Hulls()
    J = layout.joins
    by_first, by_second = np.argsort(J[:, 0], kind="stable"), np.argsort(J[:, 1], kind="stable")
    first, second = J[by_first, 0], J[by_second, 1]
    breaks = set(layout.breaks.tolist())
    for s, curve in path.windows():
        e = s + curve.n_segments
        _regions_into(geo, slice(s, e), curve, alpha)
        rows = np.union1d(by_first[np.searchsorted(first, s):np.searchsorted(first, e)],
                          by_second[np.searchsorted(second, s):np.searchsorted(second, e)])
        joins.see(fresh(J[rows]), s, curve.bezier)          # the joins with a segment in this window
        if alpha != 0.5:
            extra = [[s - 1, s]] if s > 0 and s not in breaks else []
            extra += [[m - 1, 0]] if layout.closed and s == 0 and e < m else []
            inner.see(fresh(np.vstack([layout.inner(s, e), np.array(extra, dtype=np.intp).reshape(-1, 2)])),
                      s, curve.bezier)
    return joins.finish(), inner.finish() if alpha != 0.5 else []


@dataclass
class Findings:
    """What one pass found (segments and pairs numbered along the path): the :class:`Certificate`'s fields
    of the same names, and this pass's ``geometry`` for the next one."""

    local: list                 # segments failing the local rule (α ≠ ½ only)
    overlap_pairs: np.ndarray   # (k, 2) non-adjacent pairs whose regions overlap
    crossing_pairs: np.ndarray  # those of them whose polygon edges touch or cross
    joins_failed: list          # [(a, b)] pairs at split corners failing the hull test
    adjacent_failed: list       # α ≠ ½: [(g, g + 1)] adjacent pairs failing it
    max_deviation_bound: float  # the largest §4 deviation bound
    geometry: Geometry


def check_once(path: Path, layout: Layout, alpha: float, changed=None,
               carried: Geometry | None = None) -> Findings:
    """One pass of the local, split-corner and global rules over the whole path (all pieces at once),
    window by window: only the regions (and single-precision boxes for the broad phase) are kept.

    ``changed`` (indices of segments whose curve differs from the pass before; None: all): the global
    rule is then applied only to pairs with at least one of them, when they are few. Every other pair
    was certified apart in that pass (a pair that overlapped had both its edges refined, so changed).
    The hull tests of adjacent pairs (split corners; all pairs for α ≠ ½) are likewise repeated only
    for pairs with a changed segment: a pair that failed had its edges refined too. With ``carried``
    (the pass before's geometry, renumbered), only the changed segments' regions are computed then.
    Returns the findings, this pass's geometry among them."""
    m, d = path.n_segments, path.dim
    few = changed is not None and len(changed) < INCREMENTAL_SHARE * m
    retest = None
    if changed is not None:
        retest = np.zeros(m, dtype=bool)
        retest[changed] = True

    def fresh(pairs):                       # the adjacent pairs whose hulls may differ from the last pass
        return pairs if retest is None else pairs[retest[pairs].any(axis=1)]

    geo, found = carried, None
    if few and carried is not None:
        found = _patch(path, layout, alpha, carried, changed, fresh)
    if found is None:                       # all, or the few segments' curve cannot serve: windows
        geo = Geometry.empty(m, d)
        found = _windows_pass(path, layout, alpha, geo, fresh)
    geo.known = None
    over = overlapping_boxes(geo.lo, geo.hi, geo.rad, lambda seg: geo.ends(path.points, seg),
                             layout.non_adjacent, changed if few else None)
    # Polygon edges that touch or cross: no subdivision can separate them.
    P, n = path.points, len(path.points)
    i, j = over[:, 0], over[:, 1]
    P0i, P1i, P0j, P1j = P[i], P[(i + 1) % n], P[j], P[(j + 1) % n]
    dist = bounds.segment_distances(P0i, P1i, P0j, P1j)
    crossing = over[dist <= 1e-12 * (edge_lengths(P1i - P0i) + edge_lengths(P1j - P0j))]
    return Findings(local=np.flatnonzero(geo.local).tolist() if alpha != 0.5 else [], overlap_pairs=over,
                    crossing_pairs=crossing, joins_failed=found[0], adjacent_failed=found[1],
                    max_deviation_bound=float(geo.dev.max()) if m else 0.0, geometry=geo)
