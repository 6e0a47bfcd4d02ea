"""The global rule of the paper (§4–5): which non-adjacent segments' bounding regions overlap.

The bounding regions (boxes in 2D, cylinders ⊂ capsules in 3D, :mod:`toolpath.bounds`) of non-adjacent
segments must not overlap. Candidates come from a sort-and-sweep of the regions' axis-aligned boxes (kept
in single precision, rounded outward), or, where the sweep would be dense and in refinement rounds, from
the compiled grid of :mod:`toolpath.broadphase` (without it, a k-d tree on enclosing balls, a few levels
by radius, O(n log n)); exact tests follow: separating axes for oriented boxes (2D), segment–segment
distance for capsules (3D). Sound: touching counts as overlap.
"""

from __future__ import annotations

from itertools import chain

import numpy as np

from toolpath import bounds, broadphase
from toolpath.curve import edge_lengths

__all__ = ["SWEEP_DENSITY", "boxes32", "boxes_meet", "candidate_pairs", "candidate_pairs_of", "overlapping_boxes",
           "overlapping_pairs", "region_boxes", "regions_overlap", "sweep_pairs"]

def candidate_pairs(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """All pairs ``i < j`` (a superset allowed) with ``|cᵢ − cⱼ| ≤ Rᵢ + Rⱼ``: enclosing balls that meet.

    Level by level: the balls up to the 80th percentile of the radius, τ, are paired by one k-d tree query
    at distance 2τ; the larger ones are queried against them with their own radius + τ and then treated the
    same way among themselves. Each level keeps a fifth, so O(n log n) overall. (The 80th percentile
    gave the fewest candidates per second on 3D and 2D random walks, against the 70th to 90th.)
    """
    idx = np.arange(len(radii))
    out = []
    slack = 1 + 1e-9
    while len(idx) > 1:
        R = radii[idx]
        tau = float(np.quantile(R, 0.8)) if len(idx) > 20 else float(R.max())
        small = idx[R <= tau]
        large = idx[R > tau]
        from scipy.spatial import cKDTree      # imported only where the sweep would be too dense
        tree = cKDTree(centers[small])
        p = tree.query_pairs(2 * tau * slack, output_type="ndarray")
        out.append(small[p])
        if len(large):
            lists = tree.query_ball_point(centers[large], (radii[large] + tau) * slack,
                                          return_sorted=False)
            counts = np.fromiter(map(len, lists), dtype=np.intp, count=len(lists))
            flat = np.fromiter(chain.from_iterable(lists), dtype=np.intp, count=int(counts.sum()))
            out.append(np.column_stack([np.repeat(large, counts), small[flat]]))
        idx = large
    if not out:
        return np.empty((0, 2), dtype=np.intp)
    pairs = np.vstack(out)
    return np.sort(pairs, axis=1)


def candidate_pairs_of(centers: np.ndarray, radii: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The pairs of :func:`candidate_pairs` that involve a ball of ``active`` (indices, few): the balls
    are put in k-d trees level by level (radius up to τ of that level) and the active ones are queried
    against each with their own radius + τ. Each pair once, ``i < j``."""
    from scipy.spatial import cKDTree
    idx = np.arange(len(radii))
    out = []
    slack = 1 + 1e-9
    while len(idx):
        R = radii[idx]
        tau = float(np.quantile(R, 0.8)) if len(idx) > 20 else float(R.max())
        level = idx[R <= tau]
        idx = idx[R > tau]
        tree = cKDTree(centers[level])
        lists = tree.query_ball_point(centers[active], (radii[active] + tau) * slack, return_sorted=False)
        counts = np.fromiter(map(len, lists), dtype=np.intp, count=len(lists))
        flat = np.fromiter(chain.from_iterable(lists), dtype=np.intp, count=int(counts.sum()))
        out.append(np.column_stack([np.repeat(active, counts), level[flat]]))
    pairs = np.sort(np.vstack(out), axis=1) if out else np.empty((0, 2), dtype=np.intp)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0) if len(pairs) else pairs


#: The sweep is used while it yields at most this many candidate pairs per region.
SWEEP_DENSITY = 16


def region_boxes(a: np.ndarray, b: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned boxes [min(a, b) − r, max(a, b) + r]: each contains its region (box or capsule)."""
    return np.minimum(a, b) - radius[:, None], np.maximum(a, b) + radius[:, None]


def sweep_pairs(lo: np.ndarray, hi: np.ndarray, limit: int, keep=None,
                block: int = 1 << 15) -> np.ndarray | None:
    """All pairs ``i < j`` whose boxes ``[lo, hi]`` meet, by sort and sweep on the widest axis.

    Boxes are sorted by their low end on that axis; box i meets in that axis exactly the boxes whose low
    end lies in [lo_i, hi_i] after it in the order (a binary search gives the range), and the other axes
    are then compared pair by pair. ``keep(pairs) -> mask`` (e.g. "not adjacent") filters each block as
    it is made, so only the survivors are ever held. Returns None when the axis ranges would give more
    than ``limit`` candidates (a path that doubles back along every axis): the k-d tree handles those.
    """
    n = len(lo)
    axis = int(np.argmax(hi.max(axis=0) - lo.min(axis=0)))
    # Indices in 32 bits where they fit, the counts made block by block: at 10⁷ boxes the whole-size
    # int64 temporaries of one expression (order, ends, a range, their difference) took 400 MB.
    small = np.int32 if n < 2 ** 31 - 1 else np.intp
    order = np.argsort(lo[:, axis]).astype(small)
    start = lo[order, axis]
    count = np.empty(n, dtype=small)
    for s in range(0, n, block):
        end = np.searchsorted(start, hi[order[s:s + block], axis], side="right")
        count[s:s + block] = np.maximum(end - np.arange(s + 1, s + 1 + len(end)), 0)
    del start
    if int(count.sum(dtype=np.int64)) > limit:
        return None
    others = [k for k in range(lo.shape[1]) if k != axis]
    out = []
    for s in range(0, n, block):
        c = count[s:s + block]
        total = int(c.sum())
        if not total:
            continue
        rows = np.arange(s, s + len(c))
        first = np.repeat(rows, c)
        second = np.arange(total) - np.repeat(np.cumsum(c, dtype=np.intp) - c, c) + first + 1
        i, j = order[first].astype(np.intp), order[second].astype(np.intp)
        ok = np.ones(total, dtype=bool)
        for k in others:
            ok &= (lo[i, k] <= hi[j, k]) & (lo[j, k] <= hi[i, k])
        pairs = np.column_stack([i[ok], j[ok]])
        pairs.sort(axis=1)
        if keep is not None and len(pairs):
            pairs = pairs[keep(pairs)]
        out.append(pairs)
    return np.concatenate(out) if out else np.empty((0, 2), dtype=np.intp)


def boxes_meet(a: np.ndarray, b: np.ndarray, radius: np.ndarray, pairs: np.ndarray,
               chunk: int = 1 << 16) -> np.ndarray:
    """Sound prefilter: do the axis-aligned boxes [min(a, b) − r, max(a, b) + r] of the pairs meet?

    Every region (box around an edge in 2D, capsule in 3D) lies in its axis-aligned box, so a pair whose
    boxes are apart cannot overlap; only the survivors need the exact test. Chunked, so that the gathered
    coordinates stay small.
    """
    lo, hi = region_boxes(a, b, radius)
    keep = np.ones(len(pairs), dtype=bool)
    for start in range(0, len(pairs), chunk):
        i, j = pairs[start:start + chunk, 0], pairs[start:start + chunk, 1]
        k = keep[start:start + chunk]
        for axis in range(a.shape[1]):
            lo_a, hi_a = lo[:, axis], hi[:, axis]
            k &= (lo_a[i] <= hi_a[j]) & (lo_a[j] <= hi_a[i])
    return keep


def regions_overlap(a: np.ndarray, b: np.ndarray, radius: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Exact test on candidate pairs: do the regions of segments ``i`` and ``j`` overlap (touching counts)?

    2D: oriented boxes ``[a, b] ⊕ [−radius, radius]`` perpendicular, separating-axis theorem on the four
    axes. 3D: capsules (containing the cylinders) meet iff the axis distance ≤ rᵢ + rⱼ.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    return _overlap(a[i], b[i], a[j], b[j], radius[i], radius[j])     # only the pairs' segments


def _overlap(ai, bi, aj, bj, ri_, rj_) -> np.ndarray:
    """:func:`regions_overlap` on the pairs' own axes and radii (row by row)."""
    if ai.shape[1] != 2:
        return bounds.segment_distances(ai, bi, aj, bj) <= ri_ + rj_

    def axes(p, q):
        ax = q - p
        hl = 0.5 * edge_lengths(ax)
        u = ax / np.maximum(2 * hl, 1e-300)[:, None]
        return hl, u, np.column_stack([-u[:, 1], u[:, 0]])

    (hli, ui, vi), (hlj, uj, vj) = axes(ai, bi), axes(aj, bj)
    d = 0.5 * ((aj - ai) + (bj - bi))       # differences first: sums of far coordinates lose their digits
    separated = np.zeros(len(ai), dtype=bool)
    for n in (ui, vi, uj, vj):
        ri = hli * np.abs(np.einsum("ij,ij->i", ui, n)) + ri_ * np.abs(np.einsum("ij,ij->i", vi, n))
        rj = hlj * np.abs(np.einsum("ij,ij->i", uj, n)) + rj_ * np.abs(np.einsum("ij,ij->i", vj, n))
        separated |= np.abs(np.einsum("ij,ij->i", d, n)) > ri + rj
    return ~separated


def _outward32(x: np.ndarray, toward: float) -> np.ndarray:
    """``x`` in single precision, rounded outward (toward −inf or +inf): boxes that still contain."""
    with np.errstate(over="ignore"):                          # beyond float32: ±inf, still outward
        return np.nextafter(x.astype(np.float32), np.float32(toward))


def boxes32(a, b, rad, chunk: int = 1 << 16):
    """The regions' axis-aligned boxes in single precision, rounded outward (chunked: small temporaries)."""
    lo, hi = np.empty(a.shape, dtype=np.float32), np.empty(a.shape, dtype=np.float32)
    for s in range(0, len(rad), chunk):
        box_lo, box_hi = region_boxes(a[s:s + chunk], b[s:s + chunk], rad[s:s + chunk])
        lo[s:s + chunk], hi[s:s + chunk] = _outward32(box_lo, -np.inf), _outward32(box_hi, np.inf)
    return lo, hi


def overlapping_pairs(a: np.ndarray, b: np.ndarray, rad: np.ndarray, non_adjacent, changed=None) -> np.ndarray:
    """The pairs ``(i, j)``, ``i < j``, sorted, of regions ``[a, b] ⊕ rad`` that overlap (touching counts)
    among those ``non_adjacent(pairs) -> mask`` keeps; with ``changed`` (indices, few) only the pairs that
    involve one of them (:func:`overlapping_boxes` on the regions' boxes)."""
    lo, hi = boxes32(a, b, rad)
    return overlapping_boxes(lo, hi, rad, lambda idx: (a[idx], b[idx]), non_adjacent, changed)


def overlapping_boxes(lo: np.ndarray, hi: np.ndarray, rad: np.ndarray, ends, non_adjacent, changed=None,
                      chunk: int = 1 << 16) -> np.ndarray:
    """:func:`overlapping_pairs` of the regions whose single-precision boxes (:func:`boxes32`) are
    ``lo``, ``hi``, radii ``rad``, and axes ``ends(indices) -> (a, b)``: the axes are asked for only
    where the exact test needs them, so that a caller can keep the boxes and rebuild the axes.

    The broad phase: the compiled grid where the sweep cannot serve (few changed regions, or a path
    dense in every axis), else the sort-and-sweep; without the grid, enclosing balls in k-d trees. Then
    the exact test, :func:`regions_overlap`, in chunks of pairs.
    """
    m = len(rad)
    few = changed is not None
    grid = broadphase.available()           # the compiled grid, where the sweep cannot serve
    pairs = None
    if few and grid:
        active = np.zeros(m, dtype=bool)
        active[changed] = True
        pairs = broadphase.box_pairs(lo, hi, active)
        pairs = pairs[non_adjacent(pairs)]
    elif not few:                           # sparse paths: the sweep, in blocks, with little memory
        pairs = sweep_pairs(lo, hi, SWEEP_DENSITY * m + 1000, keep=non_adjacent)
        if pairs is None and grid:          # dense in every axis
            pairs = broadphase.box_pairs(lo, hi)
            pairs = pairs[non_adjacent(pairs)]
    if pairs is None or (few and not grid):  # no grid: the axes of all, for balls in k-d trees
        a, b = ends(np.arange(m))
        if few:
            pairs = candidate_pairs_of(0.5 * (a + b), 0.5 * edge_lengths(b - a) + rad, changed)
        else:                               # dense: enclosing balls in a k-d tree, then boxes
            pairs = candidate_pairs(0.5 * (a + b), 0.5 * edge_lengths(b - a) + rad)
        pairs = pairs[boxes_meet(a, b, rad, pairs)]
        pairs = pairs[non_adjacent(pairs)]
        del a, b
    ok = np.zeros(len(pairs), dtype=bool)
    for s in range(0, len(pairs), chunk):
        i, j = pairs[s:s + chunk, 0], pairs[s:s + chunk, 1]
        (ai, bi), (aj, bj) = ends(i), ends(j)
        ok[s:s + chunk] = _overlap(ai, bi, aj, bj, rad[i], rad[j])
    over = pairs[ok]
    over = over[np.lexsort((over[:, 1], over[:, 0]))]          # in order, whichever broad phase ran
    return over
