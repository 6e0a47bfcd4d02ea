"""Exact squared distances in 3D: point–segment, segment–segment and segment–triangle, vectorized over rows.

Everything here works in 3D; a 2D path is lifted to the plane ``z = 0`` (:func:`lift3`: the distance from a
point of that plane to a prism standing on it, or to a flat mesh lying in it, is the planar distance to its
footprint). The distance of a segment to a triangle is the minimum over a finite candidate set that is
known to contain the minimiser (see :func:`segment_triangle_sq`), computed with array operations over all
rows at once. Where squares would overflow or underflow, callers measure in the exactly scaled frame of
:func:`frame_of`.
"""

from __future__ import annotations

import numpy as np

from toolpath.frame import frame_exponent

__all__ = ["dot_rows", "frame_of", "lift3", "point_segment_sq", "segment_segment_sq", "segment_triangle_sq"]


def dot_rows(a, b):
    """Row-wise dot products of (N, d) arrays."""
    return np.einsum("ij,ij->i", a, b)


def frame_of(*arrays) -> int:
    """The power of two by which these coordinates are measured (:func:`toolpath.frame.frame_exponent`):
    0 at ordinary magnitudes; elsewhere the distances below, whose determinants and face normals are
    fourth powers of lengths (overflowing from about 1e77, subnormal below about 1e-77), are computed on
    coordinates scaled exactly into [½, 2) and the distances scaled back."""
    big = max((float(np.abs(a).max()) for a in arrays if np.size(a)), default=0.0)
    return frame_exponent(np.array([big]))


def lift3(points: np.ndarray) -> np.ndarray:
    """(n, 2) or (n, 3) → (n, 3): 2D points go to the plane z = 0."""
    P = np.asarray(points, dtype=float)
    if P.shape[-1] == 3:
        return P
    if P.shape[-1] == 2:
        return np.concatenate([P, np.zeros(P.shape[:-1] + (1,))], axis=-1)
    raise ValueError(f"points must have 2 or 3 coordinates, got {P.shape[-1]}")


def point_segment_sq(P, A, B):
    """Squared distance of points ``P`` to segments ``A→B`` (all (N, 3)); degenerate segments allowed."""
    AB = B - A
    AP = P - A
    den = dot_rows(AB, AB)
    t = np.where(den > 0, dot_rows(AP, AB) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    D = AP - t[:, None] * AB
    return dot_rows(D, D)


def segment_segment_sq(P0, P1, Q0, Q1):
    """Squared distance between segments ``P0→P1`` and ``Q0→Q1`` (all (N, 3)).

    The minimum is attained either with an endpoint of one segment (four point–segment distances) or at
    an interior point ``P(s)`` of the first, on the common perpendicular of the two lines; that candidate
    is the distance of ``P(s)`` to the second segment (a distance between real points, never below the
    minimum). Parallel segments attain it at an endpoint.

    Near-parallel pairs decide soundness here: with ``n = u × v``, ``s = ((Q0 − P0) × v)·n / |n|²`` is
    accurate to about eps/sin θ, and ``P(s)`` moves only ``sin θ`` across the other line per unit of
    ``s``, so the candidate is right to about eps·|P0 − Q0|. (The textbook ``a·c − b²`` form, with a
    cut-off at ``1e-12·a·c``, overestimated skew segments 1e-5 apart in 10 by up to 1e-5.)
    """
    d = np.minimum(np.minimum(point_segment_sq(P0, Q0, Q1), point_segment_sq(P1, Q0, Q1)),
                   np.minimum(point_segment_sq(Q0, P0, P1), point_segment_sq(Q1, P0, P1)))
    u = P1 - P0
    v = Q1 - Q0
    n = np.cross(u, v)
    den = dot_rows(n, n)
    ok = den > 0
    s = dot_rows(np.cross(Q0 - P0, v), n) / np.where(ok, den, 1.0)
    inner = ok & (s > 0) & (s < 1)
    if inner.any():
        i = np.flatnonzero(inner)
        d[i] = np.minimum(d[i], point_segment_sq(P0[i] + s[i, None] * u[i], Q0[i], Q1[i]))
    return d


def segment_triangle_sq(P0, P1, A, B, C):
    """Exact squared distance between segments ``P0→P1`` and triangles ``ABC`` (all (N, 3)).

    Candidates, which together contain the minimiser: the segment against each of the three triangle
    edges; each segment endpoint against the face where its orthogonal projection falls inside the
    triangle; and zero where the segment pierces the triangle. (If the closest point of the triangle is
    on its boundary, an edge candidate has it; if it is interior to the face and the segment does not
    cross the face, the segment's closest point is an endpoint, or the segment is parallel to the face
    and an endpoint does as well.) Degenerate segments (points) and triangles (slivers) are handled: a
    sliver's face terms drop out and its edges remain.
    """
    d = np.minimum(np.minimum(segment_segment_sq(P0, P1, A, B), segment_segment_sq(P0, P1, B, C)),
                   segment_segment_sq(P0, P1, C, A))
    AB, BC, CA = B - A, C - B, A - C
    n = np.cross(AB, C - A)
    nn = dot_rows(n, n)
    face = nn > 1e-24 * dot_rows(AB, AB) * dot_rows(CA, CA)
    if not face.any():
        return d
    f = np.flatnonzero(face)
    A, B, C, AB, BC, CA, n, nn = A[f], B[f], C[f], AB[f], BC[f], CA[f], n[f], nn[f]
    Pa, Pb = P0[f], P1[f]

    def inside(X, k=slice(None)):
        # The projection of X along n lies in the triangle iff it is on the inner side of all edges.
        return ((dot_rows(np.cross(AB[k], X - A[k]), n[k]) >= 0) & (dot_rows(np.cross(BC[k], X - B[k]), n[k]) >= 0)
                & (dot_rows(np.cross(CA[k], X - C[k]), n[k]) >= 0))

    s0 = dot_rows(Pa - A, n)
    s1 = dot_rows(Pb - A, n)
    best = d[f]
    best = np.where(inside(Pa), np.minimum(best, s0 * s0 / nn), best)
    best = np.where(inside(Pb), np.minimum(best, s1 * s1 / nn), best)
    cross = (s0 * s1 <= 0) & (s0 != s1)
    if cross.any():
        k = np.flatnonzero(cross)
        lam = (s0[k] / (s0[k] - s1[k]))[:, None]
        X = Pa[k] + lam * (Pb[k] - Pa[k])
        best[k[inside(X, k)]] = 0.0
    d[f] = best
    return d
