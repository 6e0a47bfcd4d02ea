"""The local and adjacent rules of the paper (§3, §5), vectorized over segments and vertices.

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
"""

from __future__ import annotations

import numpy as np

from toolpath import bounds
from toolpath.curve import Curve, edge_lengths
from toolpath.frame import frame_exponent, to_frame

__all__ = ["LOCAL_TOL", "MIN_ANGLE", "corner_violations", "hulls_meet_only_at_joint", "local_violations",
           "vertex_angles"]

MIN_ANGLE = np.pi / 3            # §5: adjacent control-polygon edges must meet at more than this
LOCAL_TOL = 1e-12                # relative to the edge: rounding, not geometry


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
    # Each arm scaled by its own power of two (exact; the angle does not change): edges of 1e-160 in a
    # path of size 1 had products of 1e-320, subnormal, and angles off by 1e-3 (59.99° passed).
    a = _power_scaled(P[(v - 1) % n] - P[v])
    b = _power_scaled(P[(v + 1) % n] - P[v])
    dot = np.einsum("ij,ij->i", a, b)
    if P.shape[1] == 2:
        cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    else:
        cross = edge_lengths(np.cross(a, b))
    return v, np.arctan2(cross, dot)              # atan2: accurate for tiny and near-π angles


def _power_scaled(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` times the power of two that brings their largest component into [½, 1)."""
    big = np.abs(v).max(axis=1) if v.size else np.zeros(len(v))
    _, e = np.frexp(np.where(big > 0, big, 1.0))
    return np.ldexp(v, -e[:, None])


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
        # Rows whose |a|²|b|² is near or below the subnormal range go to the exact angle whatever it is.
        found.append(s + np.flatnonzero((dot >= (0.5 - 1e-6) * norms) | (norms < 2.0 ** -400)))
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
    # Each side in its own power-of-two frame (exact; unit vectors unchanged), and a generator taken as
    # X itself only below 1e-12 of its OWN segment: measured against the larger neighbour, a whole
    # segment 1e-13 its size was cleared unchecked (found by mutation testing, issue 21).
    def own_frame(g):
        scale = edge_lengths(g.reshape(-1, g.shape[-1])).reshape(len(X), 3).max(axis=1)
        live = scale > 0
        e = np.frexp(scale[live])[1]
        g[live] = np.ldexp(g[live], -e[:, None, None])
        scale[live] = np.ldexp(scale[live], -e)
        return (1e-12 * scale)[:, None]

    tiny1, tiny2 = own_frame(g1), own_frame(g2)

    def units(g, tiny):
        n = np.linalg.norm(g, axis=2, keepdims=True)
        return np.where(n > tiny[..., None], g / np.where(n > 0, n, 1), 0.0), (n[..., 0] > tiny)

    u1, live1 = units(g1, tiny1)
    u2, live2 = units(g2, tiny2)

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
