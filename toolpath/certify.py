"""Certify a Catmull-Rom path: local, adjacent and global rules of the paper (§3, §5), with repairs.

Paper: Yuksel, Schaefer & Keyser, *Parameterization and applications of Catmull-Rom curves*.

* **Local** (Theorems 1–3): a segment has no cusp or self-intersection when its interior Bézier points
  project inside ``B₀→B₃`` (Theorem 2; ``B₁ = B₀`` allowed, Theorem 3's boundary case). Always true at
  α = ½ (Theorem 3); other α can fail (Theorem 1), and such segments are reported.
* **Adjacent** (§5): the angle of the control polygon at every interior vertex (and at the wrap of a closed
  path) must exceed π/3, because at α = ½ each curve leaves its edge towards the inside of the "V" within
  ``γ ≤ π/6``. For α ≠ ½ the paper proves no such angle; there every adjacent pair must in addition pass the
  exact hull test below. Violations are split (exact-stop corner), refused, or ignored.
* **Split corners**: the two segments meeting at a split corner are certified by an exact, sound test: the
  convex hull of each segment's Bézier points lies in the cone at the shared waypoint spanned by its
  control points; if a plane through the waypoint has one cone strictly on each side (save the apex), the
  hulls — hence the curves — meet only at the waypoint. The plane's normal is found for all corners at
  once: two candidate normals, then the interior of the dual cone from its extreme rays; a linear
  program only where the generators do not span the space.
* **Global** (§4–5): the bounding regions (boxes in 2D, cylinders ⊂ capsules in 3D, :mod:`toolpath.bounds`)
  of non-adjacent segments must not overlap. The path is processed window by window
  (:class:`toolpath.path.Path`); candidates come from a sort-and-sweep of the regions' axis-aligned boxes
  (kept in single precision, rounded outward), or, where the sweep would be dense and in refinement rounds,
  from the compiled grid of :mod:`toolpath.broadphase` (without it, a k-d tree on enclosing balls, a few
  levels by radius, O(n log n)); exact tests follow: separating axes for oriented
  boxes (2D), segment–segment distance for capsules (3D). Sound: touching counts as overlap.
* **Repairs** (``overlaps="refine"``): the offending polygon edges are subdivided at their midpoints (every
  waypoint stays) and everything is re-checked, up to a limit. Once few segments change per round, a round
  recomputes only their regions (from one curve of just those segments, :meth:`Path.segments_curve`; the
  others are carried over, renumbered) and re-tests only the pairs that involve them. Polygon edges that
  themselves touch or cross cannot be repaired and raise :class:`NotCertifiedError` naming the pair.

For α < ½ the deviation from the polygon is unbounded in general (§4), so the result is never certified.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import chain

import numpy as np

from toolpath import bounds, broadphase
from toolpath.curve import Curve, edge_lengths
from toolpath.path import Path
from toolpath.errors import NotCertifiedError, UsageError

MIN_ANGLE = np.pi / 3            # §5: adjacent control-polygon edges must meet at more than this
CORNER_POLICIES = ("split", "error", "ignore", "report")
OVERLAP_POLICIES = ("refine", "error", "ignore", "report")
MAX_ROUNDS = 40                  # refinement rounds before giving up
MAX_INSERT_FACTOR = 8            # ... or when more than this many times the waypoints were inserted
LOCAL_TOL = 1e-12                # relative to the edge: rounding, not geometry


# --- the frame of certification ------------------------------------------------------------------------
#: Coordinates whose largest magnitude lies in [2^-FRAME_WINDOW, 2^FRAME_WINDOW] are certified as given.
#: There every predicate's highest power of a length (the fourth: |a|²|b|² of two edges, the
#: segment-distance determinant, the mesh face normal's square) stays far from overflow (about 1e122 at
#: most) and, for edges down to the default merge tolerance, from underflow.
FRAME_WINDOW = 100
#: Edges shorter than this (input units) are refused: rounding near the subnormal range, absolute and
#: not relative, would exceed the bounds' rounding allowance (``bounds.SAFETY`` of the edge).
MIN_EDGE = 2.0 ** -1000


class MagnitudeError(ValueError):
    """Waypoints that cannot be certified in double precision; ``index``: the offending waypoint."""

    def __init__(self, message: str, index: int):
        super().__init__(message)
        self.index = int(index)


def frame_exponent(points: np.ndarray) -> int:
    """The power of two ``k`` by which the points are certified: 0 when their largest magnitude is within
    the window, else the even ``k`` that brings it into [½, 2).

    Outside the window every predicate runs on ``points · 2^k``. Scaling by a power of two is exact (no
    digit changes, unlike a translation) and even ``k`` keeps ``√`` exact too, so each sum, product,
    quotient and square root — hence each comparison of the certifier, all homogeneous in the lengths —
    is the one of the input, scaled: the proof in that frame is a proof of the input's curve, and no
    predicate overflows (coordinates up to 1e150) or loses digits to subnormal numbers (down to any
    magnitude). Lengths found there are scaled back by ``2^−k``, exactly, into the input's units.
    """
    P = np.asarray(points, dtype=float)
    M = max(float(P.max()), -float(P.min())) if P.size else 0.0     # no |P| temporary: 10⁷ points
    if not (np.isfinite(M) and M > 0) or 2.0 ** -FRAME_WINDOW <= M <= 2.0 ** FRAME_WINDOW:
        return 0
    _, e = np.frexp(M)                              # M in [2^(e−1), 2^e)
    return -(e - (e % 2))                           # even: M · 2^k in [½, 2)


def to_frame(points: np.ndarray, k: int) -> np.ndarray:
    """``points · 2^k``, refusing (:class:`MagnitudeError`) points that this would change: scaled down,
    a coordinate about 10^−300 times smaller than the largest would become subnormal and lose digits."""
    P = np.asarray(points, dtype=float)
    Q = np.ldexp(P, k)
    if k < 0:
        lost = np.ldexp(Q, -k) != P
        if lost.any():
            row, col = map(int, np.argwhere(lost)[0])
            raise MagnitudeError(f"coordinate {col + 1} of waypoint {row}, {P[row, col]:g}, is too small "
                                 f"beside the largest magnitude {float(np.abs(P).max()):g} to be certified "
                                 "in double precision (its digits are below the range of the scaled frame)",
                                 row)
    return Q


# --- the rules, vectorized over segments / vertices ------------------------------------------------------
def vertex_angles(points: np.ndarray, closed: bool, vertices=None) -> tuple[np.ndarray, np.ndarray]:
    """Angle at vertices between their two edges: ``(vertex indices, angles in radians)``.

    By default every vertex that has two edges: the interior ones 1..n−2 of an open path, all of a
    closed one (the wrap included).
    """
    P = np.asarray(points, dtype=float)
    n = len(P)
    if vertices is None:
        vertices = np.arange(n) if closed else np.arange(1, max(n - 1, 1))
    v = np.asarray(vertices, dtype=np.intp)
    a = P[(v - 1) % n] - P[v]
    b = P[(v + 1) % n] - P[v]
    dot = np.einsum("ij,ij->i", a, b)
    if P.shape[1] == 2:
        cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    else:
        cross = edge_lengths(np.cross(a, b))
    return v, np.arctan2(cross, dot)              # atan2: accurate for tiny and near-π angles


def corner_violations(points: np.ndarray, closed: bool, chunk: int = 1 << 18) -> tuple[np.ndarray, np.ndarray]:
    """Vertices whose angle is ≤ π/3 (§5 adjacent rule) and their angles.

    A vertex can only violate where cos θ = a·b / (|a||b|) is at least about ½: that cheap test (with a
    margin far beyond rounding) picks the candidates chunk by chunk, and only they get the exact angle.
    Computed in the frame of :func:`frame_exponent` (angles do not depend on it): at 1e80 the products
    ``|a|²|b|²`` would overflow and every corner would pass.
    """
    P = np.asarray(points, dtype=float)
    k = frame_exponent(P)
    if k:
        P = to_frame(P, k)
    n = len(P)
    first, stop = (0, n) if closed else (1, n - 1)
    found = []
    for s in range(first, stop, chunk):
        e = min(stop, s + chunk)
        if closed:
            v = np.arange(s, e)
            a, b = P[(v - 1) % n] - P[v], P[(v + 1) % n] - P[v]
        else:
            a, b = P[s - 1:e - 1] - P[s:e], P[s + 1:e + 1] - P[s:e]
        dot = np.einsum("ij,ij->i", a, b)
        norms = np.sqrt(np.einsum("ij,ij->i", a, a) * np.einsum("ij,ij->i", b, b))
        found.append(s + np.flatnonzero(dot >= (0.5 - 1e-6) * norms))
    idx, ang = vertex_angles(P, closed, np.concatenate(found) if found else np.zeros(0, np.intp))
    bad = ang <= MIN_ANGLE * (1 + 1e-12)
    return idx[bad], ang[bad]


def local_violations(curve: Curve, f: bounds.Frame | None = None) -> np.ndarray:
    """Segments whose interior Bézier points do not project inside ``B₀→B₃`` (Theorem 2's hypothesis).

    ``0 ≤ x₁ < L`` and ``0 < x₂ ≤ L`` (``B₁ = B₀`` / ``B₂ = B₃`` is Theorem 3's harmless boundary case).
    """
    f = bounds.frame(curve) if f is None else f
    tol = LOCAL_TOL * f.length
    bad = (f.x1 < -tol) | (f.x1 >= f.length - tol) | (f.x2 <= tol) | (f.x2 > f.length + tol)
    return np.flatnonzero(bad)


def hulls_meet_only_at_joint(first: np.ndarray, second: np.ndarray, exact_limit: int = 2000) -> np.ndarray:
    """For Bézier segments ``first[k]`` (ending at X) and ``second[k]`` (starting at X), shape (k, 4, d):
    True where their control hulls provably meet only at X.

    The hull of ``first`` lies in the cone at X spanned by ``B₀..B₂ − X``, the hull of ``second`` in the
    cone spanned by ``B₁..B₃ − X``. A normal ``n`` with ``n·g < 0`` on the first cone's generators and
    ``n·g > 0`` on the second's separates the hulls except for X. Two candidate normals are tried for all
    pairs at once, then the interior of the cone of such normals from its extreme rays
    (:func:`_interior_normal`), which decides every pair whose generators span the space; the rest get
    a small linear program (up to ``exact_limit`` of them; beyond, False: a false alarm is allowed, a
    false all-clear is not). Every normal found is checked exactly before a pair is cleared.
    """
    first = np.asarray(first, dtype=float)
    second = np.asarray(second, dtype=float)
    X = first[:, 3]
    g1 = first[:, :3] - X[:, None]
    g2 = second[:, 1:] - X[:, None]
    scale = np.maximum(edge_lengths(g1.reshape(-1, g1.shape[-1])).reshape(len(X), 3).max(axis=1),
                       edge_lengths(g2.reshape(-1, g2.shape[-1])).reshape(len(X), 3).max(axis=1))
    small = np.flatnonzero((scale < 2.0 ** -400) & (scale > 0))
    if len(small):          # tiny segments (merge tolerance 0): norms would underflow, generators vanish
        e = np.frexp(scale[small])[1]
        g1[small] = np.ldexp(g1[small], -e[:, None, None])   # exact; unit vectors are the same
        g2[small] = np.ldexp(g2[small], -e[:, None, None])
        scale[small] = np.ldexp(scale[small], -e)
    tiny = 1e-12 * scale[:, None]

    def units(g):
        n = np.linalg.norm(g, axis=2, keepdims=True)
        return np.where(n > tiny[..., None], g / np.where(n > 0, n, 1), 0.0), (n[..., 0] > tiny)

    u1, live1 = units(g1)
    u2, live2 = units(g2)

    def separates_rows(n, rows):
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        s1 = np.einsum("kjd,kd->kj", u1[rows], n)
        s2 = np.einsum("kjd,kd->kj", u2[rows], n)
        ok1 = np.where(live1[rows], s1 < -1e-12, True).all(axis=1)
        ok2 = np.where(live2[rows], s2 > 1e-12, True).all(axis=1)
        return ok1 & ok2

    def separates(n):
        return separates_rows(n, slice(None))

    ok = separates(u2[:, 2] - u1[:, 0])                       # bisector of the two polygon arms
    ok |= separates(u2.sum(axis=1) - u1.sum(axis=1))
    todo = np.flatnonzero(~ok)
    if len(todo):
        n = _interior_normal(-u1[todo], live1[todo], u2[todo], live2[todo])
        ok[todo] = separates_rows(n, todo)
        todo = np.flatnonzero(~ok)
        # Where the generators span the space the cone is pointed and the rays were all of its
        # extreme rays: no separating plane exists. Only rank-deficient rows need the linear program.
        todo = todo[~_spanning(u1[todo], live1[todo], u2[todo], live2[todo])]
    if len(todo) and len(todo) <= exact_limit:
        from scipy.optimize import linprog
        d = first.shape[2]
        for k in todo:                                        # few: only the corners the candidates miss
            A = np.vstack([np.hstack([u1[k][live1[k]], np.ones((live1[k].sum(), 1))]),
                           np.hstack([-u2[k][live2[k]], np.ones((live2[k].sum(), 1))])])
            c = np.zeros(d + 1)
            c[-1] = -1.0
            res = linprog(c, A_ub=A, b_ub=np.zeros(len(A)), bounds=[(-1, 1)] * d + [(None, 1)],
                          method="highs")
            if res.status == 0 and -res.fun > 1e-9:
                ok[k] = _check_normal(u1[k], live1[k], u2[k], live2[k], res.x[:d])
    return ok


def _interior_normal(g1, live1, g2, live2) -> np.ndarray:
    """A candidate normal ``n`` with ``n·g > 0`` for every live generator g of both rows (k, 3, d).

    The normals with ``n·g ≥ 0`` for all g form a polyhedral cone whose extreme rays are perpendicular
    to one generator (2D) or to two of them (3D: their cross product). All such rays are formed, the
    ones (weakly) inside the cone are kept, and their sum — a positive combination of every extreme
    ray, hence interior when the cone has interior — is returned; the caller checks it exactly.
    """
    g = np.concatenate([np.where(live1[..., None], g1, 0.0), np.where(live2[..., None], g2, 0.0)], axis=1)
    live = np.concatenate([live1, live2], axis=1)
    d = g.shape[2]
    if d == 2:
        perp = np.stack([-g[..., 1], g[..., 0]], axis=-1)
    else:
        i, j = np.triu_indices(g.shape[1], 1)
        perp = np.cross(g[:, i], g[:, j])
    rays = np.concatenate([perp, -perp], axis=1)                          # (k, r, d)
    norm = np.linalg.norm(rays, axis=2, keepdims=True)
    rays = np.where(norm > 1e-9, rays / np.where(norm > 0, norm, 1.0), 0.0)
    dots = np.einsum("krd,kjd->krj", rays, g)
    inside = np.where(live[:, None, :], dots >= -1e-12, True).all(axis=2) & (norm[..., 0] > 1e-9)
    return np.einsum("kr,krd->kd", inside.astype(float), rays)


def _spanning(g1, live1, g2, live2) -> np.ndarray:
    """Rows whose live generators (unit vectors) span the space: some pair (2D) or triple (3D) of them
    is far from dependent."""
    g = np.concatenate([np.where(live1[..., None], g1, 0.0), np.where(live2[..., None], g2, 0.0)], axis=1)
    if g.shape[2] == 2:
        i, j = np.triu_indices(g.shape[1], 1)
        vol = g[:, i, 0] * g[:, j, 1] - g[:, i, 1] * g[:, j, 0]
    else:
        i, j, k = (np.array(x) for x in zip(*[(a, b, c) for a in range(6) for b in range(a + 1, 6)
                                                for c in range(b + 1, 6)]))
        vol = np.einsum("krd,krd->kr", np.cross(g[:, i], g[:, j]), g[:, k])
    return np.abs(vol).max(axis=1) > 1e-6


def _check_normal(u1, live1, u2, live2, n) -> bool:
    n = n / np.linalg.norm(n)
    return bool((u1[live1] @ n < -1e-12).all() and (u2[live2] @ n > 1e-12).all())


# --- global rule ----------------------------------------------------------------------------------------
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


#: Refinement stops (exit 4) before an edge gets shorter than this fraction of the path's diagonal: a
#: midpoint would soon coincide with an end point, and no finer polygon can separate the regions anyway.
REFINE_FLOOR = 1e-9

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
    order = np.argsort(lo[:, axis])
    start = lo[order, axis]
    end = np.searchsorted(start, hi[order, axis], side="right")
    count = np.maximum(end - np.arange(1, n + 1), 0)
    if int(count.sum()) > limit:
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
        second = np.arange(total) - np.repeat(np.cumsum(c) - c, c) + first + 1
        i, j = order[first], order[second]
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
    if a.shape[1] != 2:
        return bounds.segment_distances(a[i], b[i], a[j], b[j]) <= radius[i] + radius[j]
    ai, bi, aj, bj = a[i], b[i], a[j], b[j]                    # only the pairs' segments

    def axes(p, q):
        ax = q - p
        hl = 0.5 * edge_lengths(ax)
        u = ax / np.maximum(2 * hl, 1e-300)[:, None]
        return hl, u, np.column_stack([-u[:, 1], u[:, 0]])

    (hli, ui, vi), (hlj, uj, vj) = axes(ai, bi), axes(aj, bj)
    d = 0.5 * ((aj + bj) - (ai + bi))
    ri_, rj_ = radius[i], radius[j]
    separated = np.zeros(len(pairs), dtype=bool)
    for n in (ui, vi, uj, vj):
        ri = hli * np.abs(np.einsum("ij,ij->i", ui, n)) + ri_ * np.abs(np.einsum("ij,ij->i", vi, n))
        rj = hlj * np.abs(np.einsum("ij,ij->i", uj, n)) + rj_ * np.abs(np.einsum("ij,ij->i", vj, n))
        separated |= np.abs(np.einsum("ij,ij->i", d, n)) > ri + rj
    return ~separated


# --- the certificate ------------------------------------------------------------------------------------
@dataclass
class Certificate:
    """What the certifier found and did. ``path`` is the whole certified path (:class:`Path`; ``curve``
    builds it as one :class:`Curve` whose ``breaks`` split it into the pieces); segments are numbered
    along it. ``point_origin`` of a point is its index among the *input* waypoints (−1: inserted)."""

    alpha: float
    closed: bool
    path: Path | None = field(default=None, repr=False)
    point_origin: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.intp), repr=False)
    corner_violations: list = field(default_factory=list, repr=False)   # [(input waypoint, angle rad)]
    corners_split: bool = False
    local: list = field(default_factory=list, repr=False)               # [global segment]
    overlap_pairs: np.ndarray = field(default_factory=lambda: np.empty((0, 2), dtype=np.intp), repr=False)
    crossing_pairs: np.ndarray = field(default_factory=lambda: np.empty((0, 2), dtype=np.intp), repr=False)
    joins_failed: list = field(default_factory=list, repr=False)        # [(global seg a, global seg b)]
    adjacent_failed: list = field(default_factory=list, repr=False)     # α ≠ ½: adjacent pairs failing the hull test
    inserted_points: int = 0
    rounds: int = 0
    max_deviation_bound: float = 0.0
    notes: list = field(default_factory=list)
    crossings_allowed: bool = False     # the polygon crosses itself and the caller allows it

    @property
    def curve(self) -> Curve:
        return self.path.curve()

    @property
    def pieces(self) -> list:
        """The pieces as Curves of their own (views of ``curve``, made on first use)."""
        cached = self.__dict__.get("_pieces")
        if cached is None or cached[0] is not self.curve:
            cached = (self.curve, self.curve.pieces())
            self.__dict__["_pieces"] = cached
        return cached[1]

    @property
    def origin(self) -> list:
        """Per piece, the input waypoint index of every point (−1: inserted)."""
        off = self.path.piece_offsets
        return [self.point_origin[s:e + 1] for s, e in zip(off[:-1], off[1:])] if not self.path.closed \
            else [self.point_origin]

    @property
    def n_segments(self) -> int:
        return self.path.n_segments

    @property
    def n_pieces(self) -> int:
        return self.path.n_pieces

    @property
    def certified(self) -> bool:
        return (self.alpha >= 0.5 and not self.local and len(self.overlap_pairs) == 0
                and (len(self.crossing_pairs) == 0 or self.crossings_allowed) and not self.joins_failed
                and not self.adjacent_failed and (self.corners_split or not self.corner_violations))

    def segment_origin(self, g: int) -> tuple:
        """Input waypoint indices (None when inserted) at both ends of global segment ``g``."""
        o = self.point_origin
        a, b = int(o[g]), int(o[(g + 1) % len(o)])
        return (a if a >= 0 else None, b if b >= 0 else None)


def _opened(points, origin, closed, at):
    """The path split at the vertex positions ``at`` (sorted) as one curve's ``(points, origin, closed,
    breaks)``: an open path keeps its points with breaks at ``at``; a closed one is opened at its first
    corner (that point repeated at the end) with breaks at the others."""
    if len(at) == 0:
        return points, origin, closed, np.empty(0, dtype=np.intp)
    if not closed:
        return points, origin, False, np.asarray(at, dtype=np.intp)
    k = (at[0] + np.arange(len(points) + 1)) % len(points)
    return points[k], origin[k], False, np.asarray(at[1:], dtype=np.intp) - at[0]


class _Layout:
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


def _outward32(x: np.ndarray, toward: float) -> np.ndarray:
    """``x`` in single precision, rounded outward (toward −inf or +inf): boxes that still contain."""
    with np.errstate(over="ignore"):                          # beyond float32: ±inf, still outward
        return np.nextafter(x.astype(np.float32), np.float32(toward))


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
class _Geometry:
    """What a pass keeps per segment for the next one: the region, the deviation bound and whether the
    local rule fails. ``known``: segments carried over from the pass before (None: all computed)."""

    a: np.ndarray
    b: np.ndarray
    rad: np.ndarray
    dev: np.ndarray
    local: np.ndarray
    known: np.ndarray | None = None

    def after_refine(self, todo: np.ndarray, m_new: int, changed: np.ndarray) -> "_Geometry":
        """The same segments in the numbering after halving the edges ``todo`` (sorted): those not
        halved move up by the halvings before them; the ``changed`` ones are left unknown."""
        keep = np.ones(len(self.rad), dtype=bool)
        keep[todo] = False
        old = np.flatnonzero(keep)
        new = old + np.searchsorted(todo, old)
        out = _Geometry(*(np.zeros((m_new,) + x.shape[1:], dtype=x.dtype)
                          for x in (self.a, self.b, self.rad, self.dev, self.local)),
                        known=np.zeros(m_new, dtype=bool))
        for src, dst in zip((self.a, self.b, self.rad, self.dev, self.local),
                            (out.a, out.b, out.rad, out.dev, out.local)):
            dst[new] = src[old]
        out.known[new] = True
        out.known[changed] = False
        return out


def _regions_into(geo: _Geometry, at, curve: Curve, alpha: float, rows=slice(None)) -> None:
    """Regions, deviation bounds and local-rule flags of ``curve``'s segments ``rows`` into ``geo`` at
    ``at``."""
    f = bounds.frame(curve)
    ext = bounds.segment_extents(curve, True, f)
    reg = bounds.bounding_regions(curve, True, ext)
    geo.a[at], geo.b[at], geo.rad[at] = reg.a[rows], reg.b[rows], reg.radius[rows]
    geo.dev[at] = bounds.deviation_bounds(curve, True, f, ext)[rows]
    if alpha != 0.5:
        bad = np.zeros(curve.n_segments, dtype=bool)
        bad[local_violations(curve, f)] = True
        geo.local[at] = bad[rows]


def _patch(path: Path, layout: _Layout, alpha: float, geo: _Geometry, changed: np.ndarray, fresh):
    """The incremental pass's geometry: only the ``changed`` segments (and the partners of the adjacent
    pairs to re-test) are computed, from one curve of just those segments; returns the failed joins and
    adjacent pairs. Raises ValueError where that curve cannot be built (the caller builds windows)."""
    joins = fresh(layout.joins)
    inner = fresh(layout.inner(0, path.n_segments)) if alpha != 0.5 else np.empty((0, 2), dtype=np.intp)
    need = np.unique(np.concatenate([changed, joins.ravel(), inner.ravel()]))
    if geo.known is None or not np.isin(np.flatnonzero(~geo.known), need).all():
        raise ValueError("a segment of unknown region is not among those computed")   # never: be safe
    curve, loc = path.segments_curve(need)
    _regions_into(geo, need, curve, alpha, loc)
    B = curve.bezier

    def failed(pairs):
        if not len(pairs):
            return []
        at = loc[np.searchsorted(need, pairs)]
        ok = hulls_meet_only_at_joint(B[at[:, 0]], B[at[:, 1]])
        return sorted(set(tuple(map(int, q)) for q in pairs[~ok]))

    return failed(joins), failed(inner)


def _windows_pass(path: Path, layout: _Layout, alpha: float, geo: _Geometry, fresh):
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


def _boxes32(a, b, rad, chunk: int = 1 << 16):
    """The regions' axis-aligned boxes in single precision, rounded outward (chunked: small temporaries)."""
    lo, hi = np.empty(a.shape, dtype=np.float32), np.empty(a.shape, dtype=np.float32)
    for s in range(0, len(rad), chunk):
        box_lo, box_hi = region_boxes(a[s:s + chunk], b[s:s + chunk], rad[s:s + chunk])
        lo[s:s + chunk], hi[s:s + chunk] = _outward32(box_lo, -np.inf), _outward32(box_hi, np.inf)
    return lo, hi


def _check_once(path: Path, layout: _Layout, alpha: float, changed=None, carried: _Geometry | None = None):
    """One pass of the local, split-corner and global rules over the whole path (all pieces at once),
    window by window: only the regions (and single-precision boxes for the broad phase) are kept.

    ``changed`` (indices of segments whose curve differs from the pass before; None: all): the global
    rule is then applied only to pairs with at least one of them, when they are few. Every other pair
    was certified apart in that pass (a pair that overlapped had both its edges refined, so changed).
    The hull tests of adjacent pairs (split corners; all pairs for α ≠ ½) are likewise repeated only
    for pairs with a changed segment: a pair that failed had its edges refined too. With ``carried``
    (the pass before's geometry, renumbered), only the changed segments' regions are computed then.
    Returns the findings and this pass's geometry."""
    m, d = path.n_segments, path.dim
    few = changed is not None and len(changed) < INCREMENTAL_SHARE * m
    retest = None
    if changed is not None:
        retest = np.zeros(m, dtype=bool)
        retest[changed] = True

    def fresh(pairs):                       # the adjacent pairs whose hulls may differ from the last pass
        return pairs if retest is None else pairs[retest[pairs].any(axis=1)]

    geo, patched = carried, False
    if few and carried is not None:
        try:
            joins_failed, inner_failed = _patch(path, layout, alpha, carried, changed, fresh)
            patched = True
        except ValueError:                  # the few segments' curve cannot be built: windows
            pass
    if not patched:
        geo = _Geometry(np.empty((m, d)), np.empty((m, d)), np.empty(m), np.empty(m), np.zeros(m, dtype=bool))
        joins_failed, inner_failed = _windows_pass(path, layout, alpha, geo, fresh)
    a, b, rad = geo.a, geo.b, geo.rad
    geo.known = None
    lo, hi = _boxes32(a, b, rad)
    local = np.flatnonzero(geo.local).tolist() if alpha != 0.5 else []
    hmax = float(geo.dev.max()) if m else 0.0
    grid = broadphase.available()           # the compiled grid, where the sweep cannot serve
    pairs = None
    if few and grid:
        active = np.zeros(m, dtype=bool)
        active[changed] = True
        pairs = broadphase.box_pairs(lo, hi, active)
        pairs = pairs[layout.non_adjacent(pairs)]
    elif not few:                           # sparse paths: the sweep, in blocks, with little memory
        pairs = sweep_pairs(lo, hi, SWEEP_DENSITY * m + 1000, keep=layout.non_adjacent)
        if pairs is None and grid:          # dense in every axis
            pairs = broadphase.box_pairs(lo, hi)
            pairs = pairs[layout.non_adjacent(pairs)]
    del lo, hi
    if few and not grid:
        pairs = candidate_pairs_of(0.5 * (a + b), 0.5 * edge_lengths(b - a) + rad, changed)
        pairs = pairs[boxes_meet(a, b, rad, pairs)]
        pairs = pairs[layout.non_adjacent(pairs)]
    elif pairs is None:                     # dense, no grid: enclosing balls in a k-d tree, then boxes
        pairs = candidate_pairs(0.5 * (a + b), 0.5 * edge_lengths(b - a) + rad)
        pairs = pairs[boxes_meet(a, b, rad, pairs)]
        pairs = pairs[layout.non_adjacent(pairs)]
    over = pairs[regions_overlap(a, b, rad, pairs)]
    over = over[np.lexsort((over[:, 1], over[:, 0]))]          # in order, whichever broad phase ran
    # Polygon edges that touch or cross: no subdivision can separate them.
    P, n = path.points, len(path.points)
    i, j = over[:, 0], over[:, 1]
    P0i, P1i, P0j, P1j = P[i], P[(i + 1) % n], P[j], P[(j + 1) % n]
    dist = bounds.segment_distances(P0i, P1i, P0j, P1j)
    crossing = over[dist <= 1e-12 * (edge_lengths(P1i - P0i) + edge_lengths(P1j - P0j))]
    return local, over, crossing, joins_failed, inner_failed, hmax, geo


def _changed_after(todo: np.ndarray, m_new: int, closed: bool) -> np.ndarray:
    """Segments (new numbering) whose curve changes when the edges ``todo`` (sorted) are halved: both
    halves, and the segment on each side (its neighbour edge changed)."""
    ne = todo + np.arange(len(todo))                 # first half of edge e in the new numbering
    near = (ne[:, None] + np.arange(-1, 3)[None, :]).ravel()
    near = near % m_new if closed else near[(near >= 0) & (near < m_new)]
    return np.unique(near)


def _near_crossing(pairs: np.ndarray, crossing: np.ndarray) -> np.ndarray:
    """Pairs (i, j) with i and j each within one segment of the two sides of a crossing pair."""
    if not len(pairs) or not len(crossing):
        return np.zeros(len(pairs), dtype=bool)
    near = np.zeros(len(pairs), dtype=bool)
    for ci, cj in crossing:
        near |= (np.abs(pairs[:, 0] - ci) <= 1) & (np.abs(pairs[:, 1] - cj) <= 1)
        near |= (np.abs(pairs[:, 0] - cj) <= 1) & (np.abs(pairs[:, 1] - ci) <= 1)
    return near


def _pair_text(cert, pairs, wp=None, limit=5) -> str:
    parts = []
    for i, j in pairs[:limit]:
        wi, wj = cert.segment_origin(int(i)), cert.segment_origin(int(j))
        if wp is None:
            parts.append(f"segments {i} and {j} (waypoints {_wp(wi)} and {_wp(wj)})")
        else:                           # as `check` names them: waypoints with their input lines
            parts.append(f"segment {i} ({' to '.join(map(wp, wi))}) and segment {j} ({' to '.join(map(wp, wj))})")
    more = f" and {len(pairs) - limit} more" if len(pairs) > limit else ""
    return ", ".join(parts) + more


def _wp(pair) -> str:
    return "–".join("new" if w is None else str(w) for w in pair)


def certify(points, alpha: float = 0.5, closed: bool = False, corners: str = "report",
            overlaps: str = "report", origin=None, max_rounds: int = MAX_ROUNDS,
            allow_crossings: bool = False, corners_found=None, lines=None) -> Certificate:
    """Certify the path through ``points`` (distinct consecutive waypoints), applying the policies.

    ``corners``: ``split`` (pieces meeting at exact-stop corners), ``error`` (raise), ``ignore`` (go on,
    uncertified), ``report`` (record only; what ``toolpath check`` does). ``overlaps``: ``refine``
    (subdivide offending edges and re-check, up to ``max_rounds``), ``error``, ``ignore``, ``report``.
    ``origin``: input index of every point (default ``0..n−1``). Raises :class:`NotCertifiedError` when a
    policy says ``error``, when refinement cannot help (the polygon touches itself) or gives up.

    ``allow_crossings`` (paths among obstacles): where the polygon itself crosses or touches a
    non-adjacent edge — a roadmap planner's path may cross its own earlier part, which no robot minds —
    the curve must cross there too. Such pairs are then not an error: they are kept in
    ``crossing_pairs`` and reported, the overlaps within one segment of them are left alone (refining
    cannot separate them), and the certificate covers every other rule and pair. ``corners_found``: what
    :func:`corner_violations` returns for these points, when the caller has it already. ``lines``: the
    input line of every input waypoint (0: unknown), for the messages.

    The local rule (Theorem 2; only α ≠ ½ can fail it) follows ``overlaps``: ``error`` raises, the other
    policies go on, uncertified (no refinement is attempted for it). An uncertified result of the
    ``ignore``/``refine`` policies carries a first note naming what was not certified.

    Coordinates far from ordinary magnitudes are certified in an exactly scaled frame
    (:func:`frame_exponent`); the certificate's path and lengths are in the input's units.
    """
    if corners not in CORNER_POLICIES:
        raise UsageError(f"corners policy must be one of {', '.join(CORNER_POLICIES)}, got {corners!r}")
    if overlaps not in OVERLAP_POLICIES:
        raise UsageError(f"overlaps policy must be one of {', '.join(OVERLAP_POLICIES)}, got {overlaps!r}")
    P = np.asarray(points, dtype=float)
    k = frame_exponent(P)
    if k > 0:                              # tiny: the output curve's rounding is absolute near 1e-308
        L = edge_lengths(np.diff(np.vstack([P, P[:1]]) if closed else P, axis=0))
        short = np.flatnonzero(L < MIN_EDGE)
        if len(short):
            i = int(short[0])
            raise MagnitudeError(f"waypoints {i} and {(i + 1) % len(P)} are {L[i]:g} apart, below "
                                 f"{MIN_EDGE:.3g}: too close to the range of subnormal numbers to be "
                                 "certified in double precision", (i + 1) % len(P))
    if k:
        Q = to_frame(P, k)
        cert = _certify(Q, alpha, closed, corners, overlaps, origin, max_rounds, allow_crossings,
                        corners_found, lines, k)
        # Back to the input's units, exactly (powers of two): an unchanged path is the input itself.
        path = cert.path
        points_out = P if path.points is Q else np.ldexp(path.points, -k)
        cert.path = Path(points_out, path.alpha, path.closed, breaks=path.breaks, check=False)
        cert.max_deviation_bound = float(np.ldexp(cert.max_deviation_bound, -k))
        return cert
    return _certify(P, alpha, closed, corners, overlaps, origin, max_rounds, allow_crossings,
                    corners_found, lines, 0)


def _certify(P, alpha, closed, corners, overlaps, origin, max_rounds, allow_crossings, corners_found,
             lines, k) -> Certificate:
    """:func:`certify` on points ``P`` in the frame ``2^k`` (lengths in messages are scaled back)."""
    origin = np.arange(len(P)) if origin is None else np.asarray(origin, dtype=np.intp)
    wp = _waypoint_namer(lines)
    cert = Certificate(float(alpha), bool(closed))
    if alpha < 0.5:
        cert.notes.append(f"alpha {alpha:g} < 1/2: the distance of the curve to its polygon is unbounded in "
                          "general (paper §4) and segments may cusp (Theorem 1); never certified")
    elif alpha != 0.5:
        cert.notes.append(f"alpha {alpha:g} != 1/2: the adjacent rule is checked with exact hull tests, "
                          "since the paper's pi/3 angle is proven for alpha = 1/2 only")
    at, ang = corner_violations(P, closed) if corners_found is None else corners_found
    cert.corner_violations = [(int(origin[v]), float(x)) for v, x in zip(at, ang)]
    if len(at) and corners == "error":
        raise NotCertifiedError(f"{len(at)} corner{'s' if len(at) > 1 else ''} at or below 60° (adjacent "
                                "rule, §5): " +
                                ", ".join(f"{wp(origin[v])} ({np.degrees(x):.1f}°)"
                                          for v, x in list(zip(at, ang))[:8]) +
                                ("" if len(at) <= 8 else f" and {len(at) - 8} more"))
    split = corners == "split" and len(at) > 0
    P, origin, open_closed, breaks = _opened(P, origin, closed, at if split else [])
    cert.corners_split = split
    budget = MAX_INSERT_FACTOR * len(P) + 1000
    scale = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))) if len(P) else 0.0
    changed = carried = None
    for round_ in range(max_rounds + 1):
        path = Path(P, alpha, open_closed, breaks=breaks, check=round_ == 0)   # later: midpoints added
        layout = _Layout(path, split and closed)
        cert.path, cert.point_origin = path, origin
        local, over, crossing, joins_failed, adjacent_failed, hmax, geo = _check_once(
            path, layout, alpha, None if allow_crossings else changed,
            None if allow_crossings else carried)
        cert.local, cert.overlap_pairs, cert.crossing_pairs = local, over, crossing
        cert.joins_failed, cert.adjacent_failed = joins_failed, adjacent_failed
        cert.max_deviation_bound = hmax
        cert.rounds = round_
        if len(crossing) and overlaps in ("refine", "error") and not allow_crossings:
            raise NotCertifiedError("the control polygon touches or crosses itself, so no refinement can "
                                    "separate the curve: " + _pair_text(cert, crossing, wp))
        if allow_crossings and len(crossing):
            cert.crossings_allowed = True
            over = over[~_near_crossing(over, crossing)]
            cert.overlap_pairs = over
        todo = [over.ravel()]
        todo += [np.array(p) for p in joins_failed] + [np.array(p) for p in adjacent_failed]
        todo = np.unique(np.concatenate(todo)).astype(np.intp)
        if len(todo) == 0 or overlaps != "refine":
            break
        if round_ == max_rounds or cert.inserted_points + len(todo) > budget:
            raise NotCertifiedError(f"bounding regions still overlap after {round_} refinement rounds "
                                    f"({cert.inserted_points} points inserted): " + _pair_text(cert, over, wp))
        lengths = edge_lengths(P[(todo + 1) % len(P)] - P[todo])
        if lengths.min() <= REFINE_FLOOR * scale:
            raise NotCertifiedError(
                f"bounding regions still overlap where refinement has reached edges of "
                f"{np.ldexp(lengths.min(), -k):.3g} ({cert.inserted_points} points inserted in {round_} "
                "rounds): " + _pair_text(cert, over if len(over) else np.array(joins_failed + adjacent_failed),
                                         wp))
        n_new = len(P) + len(todo)                      # one midpoint per halved edge
        m_new = n_new if open_closed else n_new - 1
        changed = _changed_after(todo, m_new, open_closed)
        carried = geo.after_refine(todo, m_new, changed)      # the unchanged segments' regions
        del geo
        P, mask = bounds.refine_edges(P, todo, open_closed)
        new_origin = np.full(len(P), -1, dtype=np.intp)
        new_origin[~mask] = origin
        origin = new_origin
        breaks = breaks + np.searchsorted(todo, breaks, side="left")   # edges before a break shift it
        cert.inserted_points += int(mask.sum())
    if cert.crossings_allowed:
        cert.notes.append("the path crosses itself (" + _pair_text(cert, cert.crossing_pairs) + "); the "
                          "curve crosses there too. Allowed for a path among obstacles: those pairs are "
                          "exempt from the global rule, clearance is certified")
    if cert.local and overlaps == "error":
        raise NotCertifiedError(_local_text(cert, wp))
    if len(cert.overlap_pairs) and overlaps == "error":
        raise NotCertifiedError("bounding regions of non-adjacent segments overlap (paper §5 global rule): "
                                + _pair_text(cert, cert.overlap_pairs, wp))
    if (cert.joins_failed or cert.adjacent_failed) and overlaps == "error":
        raise NotCertifiedError("adjacent segments are not certified free of crossings: "
                                + _pair_text(cert, np.array(cert.joins_failed + cert.adjacent_failed), wp))
    if not cert.certified and "report" not in (corners, overlaps):
        reasons = _reasons(cert, wp)
        if reasons:                     # first: the CLI's warning and the G-code header quote the notes
            cert.notes.insert(0, "; ".join(reasons))
    return cert


def _waypoint_namer(lines):
    """``wp(w)``: "waypoint w (line N)" for input waypoint ``w`` ("an inserted point" for −1 / None)."""
    def wp(w) -> str:
        if w is None or w < 0:
            return "an inserted point"
        line = int(lines[w]) if lines is not None and w < len(lines) and lines[w] else 0
        return f"waypoint {w}" + (f" (line {line})" if line else "")
    return wp


def _segment_text(cert, g: int, wp) -> str:
    a, b = cert.segment_origin(int(g))
    return f"segment {int(g)} from {wp(a)} to {wp(b)}"


def _local_text(cert, wp, limit: int = 5) -> str:
    more = f" and {len(cert.local) - limit} more" if len(cert.local) > limit else ""
    return ("local rule (Theorem 2) fails: interior Bézier points project outside B0→B3, so the curve may "
            "cusp or loop, on " + ", ".join(_segment_text(cert, g, wp) for g in cert.local[:limit]) + more)


def _reasons(cert, wp) -> list:
    """What keeps ``cert`` from being certified, one phrase per rule (the CLI's warning quotes them)."""
    out = []
    if cert.local:
        out.append(_local_text(cert, wp))
    if cert.corner_violations and not cert.corners_split:
        out.append(f"{len(cert.corner_violations)} corner(s) at or below 60° left unsplit (adjacent rule, "
                   "§5): " + ", ".join(f"{wp(w)} ({np.degrees(x):.1f}°)" for w, x in cert.corner_violations[:5]))
    if len(cert.overlap_pairs):
        out.append("bounding regions overlap (global rule, §5): " + _pair_text(cert, cert.overlap_pairs, wp))
    if len(cert.crossing_pairs) and not cert.crossings_allowed:
        out.append("the control polygon crosses itself: " + _pair_text(cert, cert.crossing_pairs, wp))
    failed = cert.joins_failed + cert.adjacent_failed
    if failed:
        out.append("adjacent segments not certified apart (hull test): " + _pair_text(cert, np.array(failed), wp))
    return out
