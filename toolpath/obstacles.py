"""Clearance against triangle meshes: exact segment–triangle distances and the obstacle index.

Everything here works in 3D; a 2D path is lifted to the plane ``z = 0`` (the distance from a point of that
plane to a prism standing on it, or to a flat mesh lying in it, is the planar distance to its footprint).

Soundness: the distance of a segment to a triangle is the minimum over a finite candidate set that is
known to contain the minimiser (see :func:`segment_triangle_sq`), computed with array operations over all
candidate (segment, triangle) pairs at once. The spatial prefilter (:class:`Obstacles`) may return more
triangles than needed, never fewer: a triangle with centroid ``c`` and circumradius-about-the-centroid
``r`` that comes within ``R`` of a segment has ``c`` within ``R + r`` of that segment.
"""

from __future__ import annotations

import itertools
import os

import numpy as np
from scipy.spatial import cKDTree

from toolpath.curve import MAX_COORDINATE, edge_lengths
from toolpath.errors import InputError, UsageError

# Pairs evaluated per block in the exact distance (bounds the size of the temporaries).
_BLOCK = 1 << 17


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def _frame(*arrays) -> int:
    """The power of two by which these coordinates are measured (``toolpath.certify.frame_exponent``):
    0 at ordinary magnitudes; elsewhere the distances below, whose determinants and face normals are
    fourth powers of lengths (overflowing from about 1e77, subnormal below about 1e-77), are computed on
    coordinates scaled exactly into [½, 2) and the distances scaled back."""
    from toolpath.certify import frame_exponent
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
    den = _dot(AB, AB)
    t = np.where(den > 0, _dot(AP, AB) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    D = AP - t[:, None] * AB
    return _dot(D, D)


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
    den = _dot(n, n)
    ok = den > 0
    s = _dot(np.cross(Q0 - P0, v), n) / np.where(ok, den, 1.0)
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
    nn = _dot(n, n)
    face = nn > 1e-24 * _dot(AB, AB) * _dot(CA, CA)
    if not face.any():
        return d
    f = np.flatnonzero(face)
    A, B, C, AB, BC, CA, n, nn = A[f], B[f], C[f], AB[f], BC[f], CA[f], n[f], nn[f]
    Pa, Pb = P0[f], P1[f]

    def inside(X, k=slice(None)):
        # The projection of X along n lies in the triangle iff it is on the inner side of all edges.
        return ((_dot(np.cross(AB[k], X - A[k]), n[k]) >= 0) & (_dot(np.cross(BC[k], X - B[k]), n[k]) >= 0)
                & (_dot(np.cross(CA[k], X - C[k]), n[k]) >= 0))

    s0 = _dot(Pa - A, n)
    s1 = _dot(Pb - A, n)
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


class Obstacles:
    """Triangles of one or more meshes with a spatial index for sound segment-distance queries.

    ``triangles``: (T, 3, 3). ``watertight``: per mesh, whether inside/outside is meaningful.
    Triangles are grouped by size (radius about their centroid, in factor-2 classes) with one k-d tree of
    centroids per class, so a query around a segment need only widen its ball by the largest radius of
    each class, not of the whole mesh.
    """

    def __init__(self, triangles, names=None, mesh_of_triangle=None, watertight=None):
        T = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
        if len(T) == 0:
            raise ValueError("no triangles")
        if not np.isfinite(T).all():
            raise ValueError("mesh coordinates must be finite")
        if np.abs(T).max() > MAX_COORDINATE:
            raise ValueError(f"mesh coordinates must lie within ±{MAX_COORDINATE:g}")
        self.triangles = T
        self.names = list(names or ["<mesh>"])
        self.mesh_of_triangle = (np.zeros(len(T), dtype=np.intp) if mesh_of_triangle is None
                                 else np.asarray(mesh_of_triangle, dtype=np.intp))
        self.watertight = list(watertight if watertight is not None else [False] * len(self.names))
        centroid = T.mean(axis=1)
        # Lengths that stay exact for tiny meshes too (squares of 1e-200 underflow to 0).
        radius = edge_lengths((T - centroid[:, None, :]).reshape(-1, 3)).reshape(-1, 3).max(axis=1)
        self.centroid, self.radius = centroid, radius
        scale = max(float(np.abs(T).max()), float(radius.max()), 1e-300)
        # Rounding slack subtracted from every certified distance (coordinates are exact to ~1e-16 rel.).
        self.slack = 1e-12 * scale
        r_floor = max(float(radius.max()) * 1e-6, 1e-300)
        cls = np.floor(np.log2(np.maximum(radius, r_floor) / r_floor)).astype(int)
        self._classes = []
        for k in np.unique(cls):
            idx = np.flatnonzero(cls == k)
            self._classes.append((idx, cKDTree(centroid[idx]), float(radius[idx].max())))

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def candidates(self, P0, P1, radius):
        """Pairs (query index, triangle index) covering every triangle within ``radius`` of a segment.

        Long segments are cut into pieces no longer than about their query radius so that the balls
        around piece midpoints stay tight; pairs are de-duplicated.
        """
        P0, P1 = np.asarray(P0, float), np.asarray(P1, float)
        radius = np.broadcast_to(np.asarray(radius, float), (len(P0),))
        L = edge_lengths(P1 - P0)                       # not 0 for a tiny segment: its ball holds it
        piece = np.maximum(radius, 1e-9 * (L + 1e-300))
        k = np.clip(np.ceil(L / piece), 1, 1 << 16).astype(np.intp)
        owner = np.repeat(np.arange(len(P0)), k)
        start = np.cumsum(k) - k
        j = np.arange(len(owner)) - np.repeat(start, k)
        kk = k[owner].astype(float)
        mid = P0[owner] + ((j + 0.5) / kk)[:, None] * (P1 - P0)[owner]
        half = L[owner] / (2 * kk)
        qs, ts = [], []
        for idx, tree, rmax in self._classes:
            # The 1e-9 relative widening absorbs the rounding of the midpoint and of the tree's metric.
            r = (half + radius[owner] + rmax) * (1 + 1e-9) + self.slack
            hits = tree.query_ball_point(mid, r, return_sorted=False, workers=-1)
            counts = np.fromiter((len(h) for h in hits), dtype=np.intp, count=len(hits))
            if counts.sum() == 0:
                continue
            qs.append(np.repeat(owner, counts))
            ts.append(idx[np.fromiter(itertools.chain.from_iterable(hits), dtype=np.intp,
                                      count=int(counts.sum()))])
        if not qs:
            return np.empty(0, np.intp), np.empty(0, np.intp)
        q = np.concatenate(qs)
        t = np.concatenate(ts)
        key = np.unique(q * np.int64(self.n_triangles) + t)
        return (key // self.n_triangles).astype(np.intp), (key % self.n_triangles).astype(np.intp)

    def segment_distance(self, P0, P1, radius):
        """Distance of each segment ``P0[i]→P1[i]`` to the obstacles, capped at ``radius[i]``.

        Returns ``(dist, nearest)``: ``dist[i]`` is the exact distance when it is below ``radius[i]``,
        else ``radius[i]`` (a lower bound); ``nearest[i]`` is the index of a closest triangle (−1 if none
        within the radius).
        """
        P0, P1 = lift3(P0), lift3(P1)
        radius = np.broadcast_to(np.asarray(radius, float), (len(P0),)).copy()
        q, t = self.candidates(P0, P1, radius)
        dist = np.full(len(P0), np.inf)
        nearest = np.full(len(P0), -1, dtype=np.intp)
        T = self.triangles
        for s in range(0, len(q), _BLOCK):
            qb, tb = q[s:s + _BLOCK], t[s:s + _BLOCK]
            args = (P0[qb], P1[qb], T[tb, 0], T[tb, 1], T[tb, 2])
            k = _frame(*args)
            d2 = segment_triangle_sq(*(np.ldexp(a, k) for a in args) if k else args)
            # per query minimum within the block (pairs are sorted by query index)
            order = np.lexsort((d2, qb))
            qb, tb, d2 = qb[order], tb[order], d2[order]
            first = np.flatnonzero(np.r_[True, qb[1:] != qb[:-1]])
            # Distances (not squares) in the input's units: squares of 1e150 or of 1e-200 do not fit.
            d = np.sqrt(d2[first])
            if k:
                d = np.ldexp(d, -k)
            better = d < dist[qb[first]]
            dist[qb[first[better]]] = d[better]
            nearest[qb[first[better]]] = tb[first[better]]
        far = dist >= radius
        dist[far] = radius[far]
        nearest[far] = -1
        return dist, nearest

    def point_distance(self, P, radius):
        """Distance of points to the obstacles, capped at ``radius`` (as :meth:`segment_distance`)."""
        P = lift3(P)
        return self.segment_distance(P, P, radius)

    def winding_number(self, P):
        """Generalized winding number of points w.r.t. every watertight mesh (shape (n, meshes)).

        For a closed, consistently oriented surface it is 1 inside and 0 outside (±1 by orientation);
        the solid angle of each triangle by Van Oosterom & Strackee, summed over all triangles at once.
        Meant for a few points (one per curve piece): O(points × triangles).
        """
        P = lift3(np.atleast_2d(P))
        out = np.zeros((len(P), len(self.names)))
        for i, p in enumerate(P):
            a = self.triangles[:, 0] - p
            b = self.triangles[:, 1] - p
            c = self.triangles[:, 2] - p
            k = _frame(a, b, c)            # the terms are cubes of lengths: exactly scaled where needed
            if k:
                a, b, c = np.ldexp(a, k), np.ldexp(b, k), np.ldexp(c, k)
            la, lb, lc = (np.sqrt(_dot(x, x)) for x in (a, b, c))
            num = _dot(a, np.cross(b, c))
            den = la * lb * lc + _dot(a, b) * lc + _dot(b, c) * la + _dot(c, a) * lb
            omega = 2 * np.arctan2(num, den)
            out[i] = np.bincount(self.mesh_of_triangle, weights=omega, minlength=len(self.names)) / (4 * np.pi)
        return out

    def inside(self, P) -> np.ndarray:
        """(n, meshes) bool: point inside a watertight mesh (|winding number| ≥ ½); False for open ones."""
        w = np.abs(self.winding_number(P)) >= 0.5
        return w & np.asarray(self.watertight, dtype=bool)[None, :]


def is_closed(faces) -> bool:
    """Whether the oriented faces bound a volume: every directed edge (u, v) is matched by as many (v, u).

    True for a watertight mesh and also for unions of closed surfaces that share vertices or edges (boxes
    touching each other), which trimesh's ``is_watertight`` refuses; the winding number of such a chain is
    an integer (the number of enclosing surfaces, with sign by orientation).
    """
    F = np.asarray(faces, dtype=np.int64)
    if len(F) == 0:
        return False
    u = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    v = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    n = int(F.max()) + 1
    fwd = np.sort(u * n + v)
    back = np.sort(v * n + u)
    return bool(np.array_equal(fwd, back))


def _watertight(V: np.ndarray, F: np.ndarray) -> bool:
    """Whether the mesh bounds a volume: trimesh's test on its processed mesh where processing merged only
    coincident vertices, else :func:`is_closed` on the faces with exactly coincident vertices merged."""
    import trimesh
    used = V[np.unique(F)]
    exact = len(np.unique(used, axis=0))
    with np.errstate(all="ignore"):
        processed = trimesh.Trimesh(vertices=V, faces=F, process=True)
    if len(processed.vertices) == exact:
        return bool(processed.is_watertight) or is_closed(np.asarray(processed.faces))
    _, inverse = np.unique(V, axis=0, return_inverse=True)
    return is_closed(inverse.reshape(-1)[F])


def load_obstacles(paths) -> Obstacles:
    """Load every mesh file trimesh can read into one :class:`Obstacles`; InputError (exit 3) otherwise."""
    import trimesh

    tris, owners, names, tight = [], [], [], []
    for k, path in enumerate(paths):
        name = os.fspath(path)
        if not os.path.isfile(name):
            raise InputError("obstacle mesh not found (no such file)", name)
        try:
            # Unprocessed: trimesh's processing merges vertices on a 1e-8 grid (rounded to 64-bit
            # integers), which collapses a mesh of coordinates below ~1e-8 or above ~1e11 into one point.
            # The distances are to the file's own triangles; the processed mesh serves only for topology.
            loaded = trimesh.load(name, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many kinds; each means "not a mesh we can read"
            raise InputError(f"not a mesh trimesh can read ({type(exc).__name__}: {exc})", name) from None
        faces = getattr(loaded, "faces", None)
        vertices = getattr(loaded, "vertices", None)
        if faces is None or vertices is None or len(faces) == 0:
            raise InputError("not a triangle mesh (no faces found)", name)
        V, F = np.asarray(vertices, dtype=float), np.asarray(faces)
        if F.ndim != 2 or F.shape[1] != 3:
            raise InputError("not a triangle mesh", name)
        T = V[F]
        if not np.isfinite(T).all():
            raise InputError("mesh has non-finite coordinates", name)
        if np.abs(T).max() > MAX_COORDINATE:
            raise InputError(f"mesh coordinate {float(np.abs(T).max()):g} beyond the supported magnitude "
                             f"{MAX_COORDINATE:g}", name)
        tight.append(_watertight(V, F))
        tris.append(T)
        owners.append(np.full(len(T), k, dtype=np.intp))
        names.append(name)
    if not tris:
        raise ValueError("no obstacle meshes given")
    return Obstacles(np.concatenate(tris), names, np.concatenate(owners), tight)


# --- certification of a curve's clearance ------------------------------------------------------------
#: Subdivision depth limit of the dense check (a segment is cut into at most 2**MAX_DEPTH pieces).
MAX_DEPTH = 18
#: At most this many sub-pieces are examined at one depth (beyond it the rest stay undecided).
MAX_PIECES = 1 << 21


def _bisect(Q):
    """de Casteljau at t = ½ of cubic Bézier pieces (K, 4, 3) → (2K, 4, 3), halves of piece k at 2k, 2k+1."""
    q0, q1, q2, q3 = Q[:, 0], Q[:, 1], Q[:, 2], Q[:, 3]
    a, b, c = (q0 + q1) / 2, (q1 + q2) / 2, (q2 + q3) / 2
    d, e = (a + b) / 2, (b + c) / 2
    m = (d + e) / 2
    out = np.empty((len(Q), 2, 4, 3))
    out[:, 0] = np.stack([q0, a, d, m], axis=1)
    out[:, 1] = np.stack([m, e, c, q3], axis=1)
    return out.reshape(-1, 4, 3)


def _control_distance(Q) -> np.ndarray:
    """max(dist(Q₁, [Q₀, Q₃]), dist(Q₂, [Q₀, Q₃])) of Bézier pieces (K, 4, 3), in an exactly scaled frame
    where squares would overflow or underflow (:func:`_frame`): an underflowing e = 0 would be unsound."""
    k = _frame(Q)
    S = np.ldexp(Q, k) if k else Q
    e = np.sqrt(np.maximum(point_segment_sq(S[:, 1], S[:, 0], S[:, 3]),
                           point_segment_sq(S[:, 2], S[:, 0], S[:, 3])))
    return np.ldexp(e, -k) if k else e


class ClearanceCheck:
    """Per-segment outcome of :func:`check_clearance` (segments numbered along the pieces, in order).

    ``edge_distance``: exact distance of polygon edge i to the obstacles (capped at ``C + h_i``: a value
    at the cap means "at least"); ``h``: the §4 deviation bound; ``by_bound``: certified by
    ``edge_distance − h ≥ C``; ``lower``: proven lower bound of the distance of segment i's curve;
    ``measured``: smallest exact distance found at a point of that curve (inf if none was measured);
    ``ok``: the curve of segment i is certified at least C away.
    """

    def __init__(self, clearance, edge_distance, h, by_bound, lower, measured, ok):
        self.clearance = clearance
        self.edge_distance, self.h, self.by_bound = edge_distance, h, by_bound
        self.lower, self.measured, self.ok = lower, measured, ok

    @property
    def certified(self) -> bool:
        return bool(self.ok.all())

    @property
    def failed(self) -> np.ndarray:
        return np.flatnonzero(~self.ok)


def check_clearance(curves, obstacles: Obstacles, clearance: float) -> ClearanceCheck:
    """Certify that every point of the curve pieces is at least ``clearance`` from the obstacles.

    1. **By the bound** (paper §4, Eq. 5–8 via :func:`toolpath.bounds.deviation_bounds`): every point of
       segment i's curve lies within ``h_i`` of polygon edge i, and the distance to a set is 1-Lipschitz,
       so ``dist(edge_i, mesh) ≥ C + h_i`` proves the whole segment clear without sampling.
    2. **Densely, where the bound does not decide**: the segment's Bézier form is bisected (de Casteljau)
       into sub-pieces. A sub-piece lies in the convex hull of its control points ``Q₀..Q₃``, and distance
       to its chord ``[Q₀, Q₃]`` is a convex function, so every point of it is within
       ``e = max(dist(Q₁, chord), dist(Q₂, chord))`` of the chord; again by the Lipschitz property the
       sub-piece is clear when ``dist(chord, mesh) − e ≥ C``. So nothing *between* the examined chords can
       dip below C: the spacing is tied to the remaining margin, since a sub-piece is cut again (e shrinks
       4× per cut) exactly while ``dist(chord) − e < C ≤ dist(chord)``-ish margins leave it undecided. A
       chord end point is a point of the curve: one closer than C proves the segment is not clear.
    Every certified distance gives up a rounding slack (:attr:`Obstacles.slack`).
    """
    from toolpath import bounds

    C = float(clearance)
    B = np.concatenate([lift3(c.bezier.reshape(-1, c.dim)).reshape(-1, 4, 3) for c in curves])
    h = np.concatenate([bounds.deviation_bounds(c) for c in curves])
    m = len(B)
    slack = obstacles.slack + 1e-12 * float(np.abs(B).max())
    # Resolved up to C beyond the bound (for the report); beyond the cap a distance means "at least".
    cap = 2 * C + h + 2 * slack
    d_edge, _ = obstacles.segment_distance(B[:, 0], B[:, 3], cap)
    by_bound = d_edge - slack - h >= C
    lower = np.where(by_bound, d_edge - slack - h, -np.inf)
    measured = np.full(m, np.inf)
    ok = by_bound.copy()
    todo = np.flatnonzero(~by_bound)
    Q, owner = B[todo], todo
    failed = np.zeros(m, dtype=bool)
    piece_lower = np.full(m, np.inf)
    for depth in range(MAX_DEPTH + 1):
        if len(Q) == 0:
            break
        keep = ~failed[owner]
        Q, owner = Q[keep], owner[keep]
        if len(Q) == 0:
            break
        if len(Q) > MAX_PIECES:                 # give up on the rest: they stay undecided (not clear)
            failed[np.unique(owner[MAX_PIECES:])] = True
            Q, owner = Q[:MAX_PIECES], owner[:MAX_PIECES]
        e = _control_distance(Q)
        D, _ = obstacles.segment_distance(Q[:, 0], Q[:, 3], C + e + 2 * slack)
        clear = D - slack - e >= C
        np.minimum.at(piece_lower, owner[clear], D[clear] - slack - e[clear])
        # Chords closer than C: measure their end points exactly (points of the curve).
        near = np.flatnonzero(~clear & (D < C + slack))
        if len(near):
            ends = np.concatenate([Q[near, 0], Q[near, 3]])
            who = np.concatenate([owner[near], owner[near]])
            pd, _ = obstacles.point_distance(ends, C + 2 * slack)
            np.minimum.at(measured, who, pd)
            bad = who[pd < C]
            failed[bad] = True
        undecided = ~clear
        if depth == MAX_DEPTH:
            failed[np.unique(owner[undecided])] = True
            break
        Q, owner = _bisect(Q[undecided]), np.repeat(owner[undecided], 2)
    sampled = np.zeros(m, dtype=bool)
    sampled[todo] = True
    good = sampled & ~failed
    ok[good] = True
    lower[good] = piece_lower[good]
    lower[failed] = np.minimum(measured[failed], d_edge[failed] + h[failed])
    # Measured: exact distances at the start and the middle of every segment's curve (and the end of
    # the last), beside the points the dense check measured; resolved up to 2C + h_i.
    curve_pts = np.concatenate([B[:, 0], (B[:, 0] + 3 * B[:, 1] + 3 * B[:, 2] + B[:, 3]) / 8, B[-1:, 3]])
    who = np.concatenate([np.arange(m), np.arange(m), [m - 1]])
    pd, _ = obstacles.point_distance(curve_pts, 2 * C + h[who])
    np.minimum.at(measured, who, pd)
    return ClearanceCheck(C, d_edge, h, by_bound, lower, measured, ok)


#: Rounds of clearance refinement (each halves the polygon edges whose curve was not certified).
MAX_CLEARANCE_ROUNDS = 12


def _join_pieces(cert):
    """The whole polygon (points, origin) of a certificate's curve; global segment g is its edge g.

    A closed path split at corners was opened at its first corner (repeated at the end): it comes back
    as the closed polygon starting there (the same loop)."""
    P, O = cert.path.points, cert.point_origin
    if cert.closed and not cert.path.closed:
        P, O = P[:-1], O[:-1]
    return P, O


def _segment_text(cert, g, lines) -> str:
    a, b = cert.segment_origin(int(g))

    def wp(w):
        if w is None:
            return "an inserted point"
        line = lines[w] if 0 <= w < len(lines) and lines[w] else None
        return f"waypoint {w}" + (f" (line {line})" if line else "")

    return f"segment {int(g)} from {wp(a)} to {wp(b)}"


def certify_with_clearance(prep, obstacles: Obstacles, clearance: float, corners: str = "split",
                           overlaps: str = "refine", refine: bool = True,
                           max_rounds: int = MAX_CLEARANCE_ROUNDS):
    """Certify the prepared path (paper §3–5) and its clearance ``C`` from ``obstacles``.

    Where a segment's curve is not certified clear, its polygon edge is halved
    (:func:`toolpath.bounds.refine_edges`: the curve moves toward the planner's validated edge and its
    §4 bound halves) and everything is certified again, up to ``max_rounds``. Raises
    :class:`NotCertifiedError` (exit 4) when a polygon edge itself is closer than C where its curve is
    not clear (no refinement can help), when a waypoint lies inside a watertight obstacle, or when the
    rounds run out. With ``refine=False`` (``toolpath check``) nothing is raised for clearance: the
    outcome is in the returned summary.

    Returns ``(cert, summary)``; the summary is the report's ``clearance`` dict, also set as
    ``cert.clearance``.
    """
    from toolpath import bounds
    from toolpath.certify import certify
    from toolpath.errors import NotCertifiedError
    from toolpath.report import input_lines, input_origin

    C = float(clearance)
    if not (C > 0 and np.isfinite(C)):
        raise UsageError(f"--clearance must be a positive number, got {clearance}")
    _, lines = input_lines(prep)
    P, O = prep.waypoints.points, input_origin(prep)
    refined, inserted = [], 0
    for round_ in range(max_rounds + 1):
        try:
            cert = certify(P, prep.alpha, prep.closed, corners, overlaps, origin=O,
                           allow_crossings=True, lines=lines)
        except (UsageError, InputError):     # ValueErrors too, but already the user's own message
            raise
        except ValueError as exc:
            from toolpath.pipeline import input_error
            raise input_error(exc, prep) from None
        chk = check_clearance([cert.curve], obstacles, C)
        bad = chk.failed
        if len(bad) == 0 or not refine:
            break
        too_close = bad[chk.edge_distance[bad] < C]
        if len(too_close):
            g = int(too_close[np.argmin(chk.edge_distance[too_close])])
            raise NotCertifiedError(
                f"the path is not clear of the obstacles: polygon {_segment_text(cert, g, lines)} is "
                f"{chk.edge_distance[g]:.6g} from "
                f"{obstacles.names[0] if len(obstacles.names) == 1 else 'the obstacles'}"
                f", closer than the required clearance {C:g}"
                + (f" ({len(too_close) - 1} more segment{'s' if len(too_close) > 2 else ''} too close)"
                   if len(too_close) > 1 else ""))
        if round_ == max_rounds:
            g = int(bad[np.argmin(chk.lower[bad])])
            raise NotCertifiedError(
                f"clearance {C:g} not certified after {round_} refinement rounds: "
                f"{_segment_text(cert, g, lines)} (its polygon edge is {chk.edge_distance[g]:.6g} away, "
                f"its curve comes to {chk.lower[g]:.6g}); {len(bad)} segment(s) not certified")
        Pj, Oj = _join_pieces(cert)
        refined.extend(_segment_text(cert, g, lines) for g in bad[:200 - len(refined)])
        P2, mask = bounds.refine_edges(Pj, bad, prep.closed)
        O2 = np.full(len(P2), -1, dtype=np.intp)
        O2[~mask] = Oj
        inserted += int(mask.sum())
        P, O = P2, O2
    summary = clearance_summary(cert, chk, obstacles, inserted, refined, round_)
    cert.clearance = summary
    if refine:
        inside = summary["inside"]
        if inside:
            raise NotCertifiedError(f"the path lies inside obstacle mesh {inside[0]['mesh']} "
                                    f"(waypoint {inside[0]['waypoint']})")
    return cert, summary


def clearance_summary(cert, chk: ClearanceCheck, obstacles: Obstacles, inserted=0, refined=(),
                      rounds=0) -> dict:
    """The report's ``clearance`` dict (see README, "Clearance among obstacles")."""
    # Inside a watertight mesh: a curve certified C > 0 away from every surface never crosses one, so
    # one point per piece decides for the whole piece (and pieces are joined at their corners).
    probes = np.array([c.points[0] for c in cert.pieces[:16]])
    inside = []
    flags = obstacles.inside(probes)
    for k, row in enumerate(flags):
        for j in np.flatnonzero(row):
            w = cert.origin[k][0]
            inside.append({"mesh": obstacles.names[j], "waypoint": int(w) if w >= 0 else None,
                           "piece": k})
    certified = chk.certified and not inside
    m = len(chk.ok)
    return {
        "required": chk.clearance,
        "certified": bool(certified),
        "min_measured": float(np.min(chk.measured)),
        "min_lower_bound": float(np.min(chk.lower)),
        "certified_by_bound": {"count": int(chk.by_bound.sum()), "share": float(chk.by_bound.mean()) if m else 1.0},
        "segments_checked_densely": int((~chk.by_bound).sum()),
        "segments_not_certified": [int(g) for g in chk.failed[:200]],
        "segments_refined": list(refined)[:200],
        "inserted_points": int(inserted),
        "refinement_rounds": int(rounds),
        "min_edge_distance": float(np.min(chk.edge_distance)),
        "inside": inside,
        "meshes": list(obstacles.names),
        "triangles": int(obstacles.n_triangles),
        "watertight": [bool(w) for w in obstacles.watertight],
    }
