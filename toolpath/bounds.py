"""Distance bounds of a Catmull-Rom segment to its polygon edge, and bounding regions (paper §4).

Paper: Yuksel, Schaefer & Keyser, *Parameterization and applications of Catmull-Rom curves*.

For the segment from ``P₁`` to ``P₂`` (Bézier points ``B₀..B₃`` of Eq. 2, edge length ``d₂ = |P₂ − P₁|``,
neighbour ratio ``r = d₁/d₂``, ``θ`` the angle at ``P₁`` between ``P₀ − P₁`` and ``P₂ − P₁``):

* Eq. 5 — distance of ``B₁`` to the infinite line ``B₀B₃``: ``h₁ = d₂ r^{1−α} |sin θ| / (3 (1 + r^α))``.
* ¾ factor — a cubic Bézier is within ¾ · max(h₁, h₂) of the line through its end points, because the
  Bernstein weights of the interior points sum to ``3t(1 − t) ≤ ¾``.
* Eq. 6 — with ``|sin θ| ≤ 1``: ``h ≤ d₂ r^{1−α} / (4 (1 + r^α))``; its supremum over ``r`` is a constant
  times ``d₂`` (¼ at α = ½ and α = 1, ⅛ at α = ⅔, unbounded for α < ½): :func:`loose_line_constant`.
* Eq. 7–8 — where ``B₁`` projects before ``B₀`` (``cos θ > r^{2α−1}``), the end cap
  ``l₁ = |B₁ − B₀| ≤ d₂ √(r² − r^{4α}) / (3 r^α (1 + r^α))``; identically 0 at α = ½, up to ⅓ d₂ at α = 1,
  unbounded for α < ½: :func:`cap_constant`.

What the code uses (sound, in any dimension). In the frame of the edge (axial ``x`` from ``B₀``, ``L = d₂``,
lateral vectors ``yⱼ`` perpendicular to it) a curve point is ``Σ bⱼ(t) (Bⱼ − B₀)``, with ``b₁ + b₂ = 3t(1−t)
≤ ¾``.  Hence for every point of the segment's curve

* lateral distance to the line  ≤ ``lateral = ¾ max(|y₁|, |y₂|)``            (Eq. 5 with the ¾ factor),
* axial overshoot before ``B₀`` ≤ ``before = ¾ max(0, −x₁, −x₂)``              (the cap of Eq. 8, ``|x₁| ≤ l₁``),
* axial overshoot after ``B₃``  ≤ ``after  = ¾ max(0, x₁ − L, x₂ − L)``,

so the curve lies in the box (2D) / cylinder (3D) around the edge extended by ``before``/``after``, of
half-width ``lateral``, and its distance to the *finite* edge is at most ``√(lateral² + max(before,
after)²)``.  The control-hull bound ``max(dist(B₁, edge), dist(B₂, edge))`` (the curve lies in the convex
hull of ``B₀..B₃`` and distance to a segment is convex) is also sound; :func:`deviation_bounds` returns
the smaller of the two.  At α = ½ (Theorem 3) ``before = after = 0``: boxes, no caps, as the paper says.

The computed values are inflated by a relative ``SAFETY`` of the edge length so that rounding can never
make a bound smaller than the true distance.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from toolpath.curve import Curve, edge_lengths
from toolpath.path import Path

__all__ = ["SAFETY", "Extents", "Frame", "Regions", "bounding_regions", "cap_constant", "deviation_bounds",
           "eq5_h", "eq6_bound", "eq8_cap", "frame", "hull_bounds", "loose_line_constant", "neighbour_geometry",
           "refine_edges", "region_extents", "segment_distances", "segment_extents"]

#: Relative inflation (of the edge length) added to every computed bound against rounding.
SAFETY = 1e-9


class Frame(NamedTuple):
    """Per-segment coordinates of the interior Bézier points in the frame of the edge ``B₀→B₃``."""

    length: np.ndarray      # (m,) L = |B₃ − B₀|
    axis: np.ndarray        # (m, d) unit vector B₀→B₃
    x1: np.ndarray          # (m,) axial coordinate of B₁ (0 at B₀, L at B₃)
    x2: np.ndarray          # (m,) axial coordinate of B₂
    y1: np.ndarray          # (m,) distance of B₁ to the infinite line B₀B₃ (Eq. 5)
    y2: np.ndarray          # (m,) distance of B₂ to that line


class Extents(NamedTuple):
    """Sound per-segment extents of the curve around its edge (see the module docstring)."""

    lateral: np.ndarray     # (m,) half-width of the box / radius of the cylinder
    before: np.ndarray      # (m,) axial overshoot before B₀ (end cap, 0 at α = ½)
    after: np.ndarray       # (m,) axial overshoot after B₃


class Regions(NamedTuple):
    """Bounding regions: the box (2D) or cylinder (3D) of half-width ``radius`` around ``[a, b]``.

    ``a``/``b`` are the edge's end points moved outwards by the axial overshoots. A 3D test may treat the
    cylinder as the capsule (points within ``radius`` of ``[a, b]``) that contains it.
    """

    a: np.ndarray           # (m, d)
    b: np.ndarray           # (m, d)
    radius: np.ndarray      # (m,)


def _bezier(curve_or_bezier) -> np.ndarray:
    return curve_or_bezier.bezier if isinstance(curve_or_bezier, Curve) else np.asarray(curve_or_bezier)


def frame(curve_or_bezier, chunk: int = 1 << 15) -> Frame:
    """Axial and lateral coordinates of ``B₁``, ``B₂`` for every segment (vectorized, in chunks so that
    the temporaries stay small: fresh memory costs more here than the arithmetic)."""
    B = _bezier(curve_or_bezier)
    m, d = B.shape[0], B.shape[2]
    L, x1, x2, y1, y2 = (np.empty(m) for _ in range(5))
    u = np.empty((m, d))
    for s in range(0, m, chunk):
        b = B[s:s + chunk]
        E = b[:, 3] - b[:, 0]
        Lc = edge_lengths(E)
        uc = E / Lc[:, None]
        D1 = b[:, 1] - b[:, 0]
        D2 = b[:, 2] - b[:, 3]             # from B₃: no cancellation for B₂ near B₃
        a1 = np.einsum("ij,ij->i", D1, uc)
        a2 = np.einsum("ij,ij->i", D2, uc)
        L[s:s + chunk], u[s:s + chunk], x1[s:s + chunk] = Lc, uc, a1
        x2[s:s + chunk] = Lc + a2
        y1[s:s + chunk] = edge_lengths(D1 - a1[:, None] * uc)
        y2[s:s + chunk] = edge_lengths(D2 - a2[:, None] * uc)
    return Frame(L, u, x1, x2, y1, y2)


def segment_extents(curve: Curve, tight: bool = True, f: Frame | None = None) -> Extents:
    """Lateral half-width and axial overshoots of every segment's curve around its edge.

    ``tight``: from the actual control points (Eq. 5 and Eq. 8 with the actual ``r`` and ``θ``, ¾ factor).
    Loose: from the edge length alone (the suprema of Eq. 6 and Eq. 8 over ``r`` and ``θ``); infinite for
    α < ½, where the paper shows no such bound exists.
    """
    if not tight:
        L = curve.edge_lengths
        lat = loose_line_constant(curve.alpha) * L
        cap = 0.75 * cap_constant(curve.alpha) * L
        pad = SAFETY * L
        return Extents(lat + pad, cap + pad, cap + pad)
    f = frame(curve) if f is None else f
    pad = SAFETY * f.length
    lateral = 0.75 * np.maximum(f.y1, f.y2) + pad
    before = 0.75 * np.maximum(0.0, np.maximum(-f.x1, -f.x2))
    after = 0.75 * np.maximum(0.0, np.maximum(f.x1, f.x2) - f.length)
    return Extents(lateral, np.where(before > 0, before + pad, 0.0), np.where(after > 0, after + pad, 0.0))


def _hypot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``√(a² + b²)`` of non-negative rows; numpy's hypot where the squares would underflow or overflow
    (below about 1e-136 or above 1e135: a curve of size 1e-200 had its bound flushed to 0, and the
    clearance check certified it by that bound), the same bits as the squares elsewhere."""
    out = np.sqrt(a * a + b * b)
    big = np.maximum(a, b)
    odd = np.flatnonzero(((big < 2.0 ** -450) & (big > 0)) | (big > 2.0 ** 450))
    if len(odd):
        out[odd] = np.hypot(a[odd], b[odd])
    return out


def hull_bounds(curve_or_bezier, f: Frame | None = None) -> np.ndarray:
    """max(dist(B₁, [B₀, B₃]), dist(B₂, [B₀, B₃])): the convex-hull bound on the distance to the edge."""
    f = frame(curve_or_bezier) if f is None else f

    def dist(x, y):
        return _hypot(np.maximum(0.0, np.maximum(-x, x - f.length)), y)

    return np.maximum(dist(f.x1, f.y1), dist(f.x2, f.y2)) * (1 + SAFETY) + SAFETY * f.length


def deviation_bounds(curve: Curve | Path, tight: bool = True, f: Frame | None = None,
                     ext: Extents | None = None) -> np.ndarray:
    """A sound bound ``h`` (shape ``(m,)``) on the distance of every point of segment ``i``'s curve to
    the finite polygon edge ``[Pᵢ, Pᵢ₊₁]``. ``curve``: a :class:`Curve`, or a
    :class:`~toolpath.path.Path`, whose windows are bounded one after another (``f`` and ``ext``, which
    belong to one curve, are then not accepted).

    ``tight=True``: the smaller of two sound bounds, ``√(lateral² + max(before, after)²)`` from Eq. 5/8
    with the ¾ Bézier factor (:func:`segment_extents`) and the control-hull bound (:func:`hull_bounds`).
    ``tight=False``: the edge-only form ``d₂ √(c₆² + (¾ c₈)²)`` with the constants of Eq. 6 and Eq. 8
    (¼ d₂ at α = ½); infinite for α < ½ (no bound exists in general, §4).
    """
    if isinstance(curve, Path):
        if f is not None or ext is not None:
            raise ValueError("f and ext belong to one curve: not accepted with a Path")
        return np.concatenate([deviation_bounds(c, tight) for _, c in curve.windows()])
    if tight and f is None:
        f = frame(curve)
    ext = segment_extents(curve, tight, f) if ext is None else ext
    h = _hypot(ext.lateral, np.maximum(ext.before, ext.after))
    if tight:
        h = np.minimum(h, hull_bounds(curve, f))
    return h


def region_extents(curve: Curve, ext: Extents) -> Extents:
    """The extents of :func:`segment_extents` as the regions need them, where an end is moved out by an
    overshoot: ``B₀ − before·axis`` is rounded to the coordinates' grid, and far from the origin (1e15
    with features of 1) that grid is coarser than ``SAFETY``·L, so the rounded end could cut off the
    curve. There the overshoots and the half-width grow by a bound on that rounding (√d · 4ε · the
    magnitudes involved); an unmoved end (no overshoot, every segment at α = ½ but for rounding) is
    the waypoint itself, exact, and is left alone."""
    moved = (ext.before > 0) | (ext.after > 0)
    if not moved.any():
        return ext
    B = curve.bezier
    mag = np.maximum(np.abs(B[:, 0]).max(axis=1), np.abs(B[:, 3]).max(axis=1)) + ext.before + ext.after
    grow = np.where(moved, 4 * np.finfo(float).eps * np.sqrt(B.shape[2]) * mag, 0.0)
    return Extents(ext.lateral + grow, np.where(moved, ext.before + grow, 0.0),
                   np.where(moved, ext.after + grow, 0.0))


def bounding_regions(curve: Curve, tight: bool = True, ext: Extents | None = None) -> Regions:
    """Boxes (2D) / cylinders (3D) that contain every segment's curve (§4, Figure 5; §5 global rule).
    ``ext``: the :func:`segment_extents`; the regions use their :func:`region_extents`."""
    ext = region_extents(curve, segment_extents(curve, tight) if ext is None else ext)
    f_axis = curve.edges / curve.edge_lengths[:, None]
    B = curve.bezier
    a = B[:, 0] - ext.before[:, None] * f_axis
    b = B[:, 3] + ext.after[:, None] * f_axis
    return Regions(a, b, ext.lateral)


# --- the paper's formulas, per segment (used by tests and by the report) ---------------------------------
def neighbour_geometry(curve: Curve):
    """For every segment: ``r₁ = d₁/d₂``, ``cos θ₁`` at its start and ``r₃ = d₃/d₂``, ``cos θ₃`` at its end
    (the ratio and angle of Eq. 3–8 seen from each end; open ends use the reflected phantom point)."""
    E = curve.edges
    L = curve.edge_lengths
    E_prev, E_next = curve.neighbour_edges()
    L_prev, L_next = edge_lengths(E_prev), edge_lengths(E_next)
    cos1 = np.einsum("ij,ij->i", -E_prev, E) / (L_prev * L)
    cos3 = np.einsum("ij,ij->i", E_next, -E) / (L_next * L)
    return L_prev / L, np.clip(cos1, -1, 1), L_next / L, np.clip(cos3, -1, 1)


def eq5_h(curve: Curve) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 5: distances of ``B₁`` and ``B₂`` to the line ``B₀B₃`` from ``r`` and ``θ`` (both ends)."""
    a = curve.alpha
    d2 = curve.edge_lengths
    r1, c1, r3, c3 = neighbour_geometry(curve)
    s1 = np.sqrt(np.maximum(0.0, 1 - c1 * c1))
    s3 = np.sqrt(np.maximum(0.0, 1 - c3 * c3))
    return (d2 * r1 ** (1 - a) * s1 / (3 * (1 + r1 ** a)),
            d2 * r3 ** (1 - a) * s3 / (3 * (1 + r3 ** a)))


def eq6_bound(curve: Curve) -> np.ndarray:
    """Eq. 6 with the actual neighbour ratios: ``d₂ r^{1−α} / (4 (1 + r^α))``, the larger of both ends."""
    a = curve.alpha
    r1, _, r3, _ = neighbour_geometry(curve)
    d2 = curve.edge_lengths
    return d2 * np.maximum(r1 ** (1 - a) / (4 * (1 + r1 ** a)), r3 ** (1 - a) / (4 * (1 + r3 ** a)))


def eq8_cap(curve: Curve) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 8 with the actual ratios: the bound on ``l₁`` (start) and ``l₂`` (end); 0 where Eq. 7 cannot hold."""
    a = curve.alpha
    r1, _, r3, _ = neighbour_geometry(curve)
    d2 = curve.edge_lengths

    def cap(r):
        return d2 * np.sqrt(np.maximum(0.0, r * r - r ** (4 * a))) / (3 * r ** a * (1 + r ** a))

    return cap(r1), cap(r3)


def _sup_over_r(f, alpha: float) -> float:
    """Supremum over r > 0 of f(r): a dense log grid, refined around the best point, plus a margin."""
    r = np.logspace(-12, 12, 20001)
    v = f(r, alpha)
    k = int(np.argmax(v))
    lo, hi = r[max(k - 1, 0)], r[min(k + 1, len(r) - 1)]
    fine = np.geomspace(lo, hi, 20001)
    best = max(float(v.max()), float(f(fine, alpha).max()))
    return best * (1 + 1e-6)


def loose_line_constant(alpha: float) -> float:
    """sup over r of Eq. 6 divided by d₂: ``r^{1−α}/(4(1+r^α))``. ¼ at α = ½ and 1, ⅛ at α = ⅔, ∞ for α < ½.

    For ½ < α < 1 the maximum is at ``r^α = (1 − α)/(2α − 1)``; at α = ½ and α = 1 it is the limit ¼.
    """
    if alpha < 0.5:
        return float("inf")
    if alpha == 0.5 or alpha == 1.0:
        return 0.25
    ra = (1 - alpha) / (2 * alpha - 1)
    r = ra ** (1 / alpha)
    return float(r ** (1 - alpha) / (4 * (1 + ra))) * (1 + 1e-12)


def cap_constant(alpha: float) -> float:
    """sup over r of Eq. 8 divided by d₂: 0 at α = ½, ⅓ (a limit) at α = 1, ∞ for α < ½."""
    if alpha < 0.5:
        return float("inf")
    if alpha == 0.5:
        return 0.0
    if alpha == 1.0:
        return 1.0 / 3.0

    def f(r, a):
        return np.sqrt(np.maximum(0.0, r * r - r ** (4 * a))) / (3 * r ** a * (1 + r ** a))

    return _sup_over_r(f, alpha)


# --- geometry helpers shared by the certifier and the clearance check -------------------------------------
def segment_distances(a0, a1, b0, b1) -> np.ndarray:
    """Distances between segments ``[a0, a1]`` and ``[b0, b1]`` (row-wise, 2D or 3D, vectorized),
    degenerate segments included.

    Every candidate is a distance between real points of the two segments, so none is below the minimum,
    and together they contain it: the four endpoint–segment distances, and the distance to ``[b0, b1]``
    of the foot on ``[a0, a1]`` of the common perpendicular, with s from the cross-product form
    ``s = ((b0 − a0) × d2)·n / |n|²``, ``n = d1 × d2`` (2D rows as z = 0). That s is accurate to about
    eps/sin θ and the foot moves only sin θ across the other line per unit of s, so the candidate is
    right to about eps·|a0 − b0| even for near-parallel segments that cross. (The closest-point form
    A·E − B² of Ericson, §5.1.9, used before, put s on such pairs off by 1e-7 of the length, 2D and 3D,
    above the capsules' 2·SAFETY·L padding: unsound.)
    """
    a0, a1, b0, b1 = (np.asarray(v, dtype=float) for v in (a0, a1, b0, b1))
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    # Every vector is a difference of the inputs (or small multiples of one), never an absolute point
    # rounded: far from the origin (1e15 + features of 1) a rounded point is off by a whole unit.
    out = np.minimum(np.minimum(_point_segment(r, d2), _point_segment(a1 - b0, d2)),
                     np.minimum(_point_segment(-r, d1), _point_segment(b1 - a0, d1)))
    u, v, w = (_as3(x) for x in (d1, d2, -r))
    n = np.cross(u, v)
    nn = np.einsum("ij,ij->i", n, n)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        sc = np.einsum("ij,ij->i", np.cross(w, v), n) / np.where(nn > 0, nn, 1.0)
    inner = np.flatnonzero((nn > 0) & (sc > 0) & (sc < 1))
    if len(inner):
        foot = r[inner] + sc[inner, None] * d1[inner]            # the foot, from b0
        out[inner] = np.minimum(out[inner], _point_segment(foot, d2[inner]))
    # Rows of tiny segments (merge tolerance 0): |n|², a fourth power of their lengths, underflows and the
    # interior candidate is lost; they are recomputed on their differences scaled by a power of two.
    big = np.maximum(np.abs(d1).max(axis=1), np.maximum(np.abs(d2).max(axis=1), np.abs(r).max(axis=1)))
    rows = np.flatnonzero((big < 2.0 ** -240) & (big > 0))
    if len(rows):
        e = np.frexp(big[rows])[1][:, None]
        zero = np.zeros((len(rows), a0.shape[1]))
        out[rows] = np.ldexp(segment_distances(np.ldexp(r[rows], -e), np.ldexp(r[rows] + d1[rows], -e),
                                               zero, np.ldexp(d2[rows], -e)), e[:, 0])
    return out


def _point_segment(w: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Distance of points ``a + w`` to segments ``[a, a + d]`` (row-wise; a point where d = 0), from the
    differences ``w`` and ``d`` alone: ``|w − t d|`` has the rounding of the local lengths, where
    ``p − (a + t d)`` had that of the coordinates."""
    dd = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.einsum("ij,ij->i", w, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return edge_lengths(w - t[:, None] * d)


def _as3(x: np.ndarray) -> np.ndarray:
    """Rows of 2 or 3 coordinates as 3D rows (z = 0 for 2D)."""
    if x.shape[1] not in (2, 3):
        raise ValueError(f"segments must have 2 or 3 coordinates, these have {x.shape[1]}")
    return x if x.shape[1] == 3 else np.column_stack([x, np.zeros(len(x))])


def refine_edges(points, edges, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Insert the midpoint of every listed polygon edge (edge ``i`` joins point ``i`` and ``i + 1``, the
    last edge of a closed polygon wraps to point 0). Every original point stays, in order.

    Returns ``(new_points, inserted_mask)``; ``inserted_mask[k]`` is True where ``new_points[k]`` is new.
    """
    P = np.asarray(points, dtype=float)
    n = len(P)
    edges = np.unique(np.asarray(edges, dtype=np.intp))
    n_edges = n if closed else n - 1
    if len(edges) and (edges[0] < 0 or edges[-1] >= n_edges):
        raise ValueError(f"edge indices must lie in [0, {n_edges}), got {edges[0]}..{edges[-1]}")
    nxt = (edges + 1) % n
    mid = 0.5 * (P[edges] + P[nxt])
    new = np.insert(P, edges + 1, mid, axis=0)
    mask = np.insert(np.zeros(n, dtype=bool), edges + 1, True)
    return new, mask
