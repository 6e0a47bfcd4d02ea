"""Obstacles: the triangles of one or more meshes with a spatial index for sound distance queries, and
loading them from mesh files (trimesh).

Soundness: the spatial prefilter (:class:`Obstacles`) may return more triangles than needed, never fewer:
a triangle with centroid ``c`` and circumradius-about-the-centroid ``r`` that comes within ``R`` of a
segment has ``c`` within ``R + r`` of that segment. The distances are exact (:mod:`toolpath.distance`).
The clearance of a curve is certified in :mod:`toolpath.clearance`.
"""

from __future__ import annotations

import io
import itertools
import os
import re
import stat

import numpy as np
from scipy.spatial import cKDTree

from toolpath.curve import MAX_COORDINATE, edge_lengths
from toolpath.distance import dot_rows, frame_of, lift3, segment_triangle_sq
from toolpath.errors import InputError, UsageError
from toolpath.io.optionfile import read_option_bytes

__all__ = ["MAX_MESH_BYTES", "MAX_MESH_TRIANGLES", "Obstacles", "is_closed", "load_obstacles"]

# Pairs evaluated per block in the exact distance (bounds the size of the temporaries).
_BLOCK = 1 << 17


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
            k = frame_of(*args)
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
            k = frame_of(a, b, c)            # the terms are cubes of lengths: exactly scaled where needed
            if k:
                a, b, c = np.ldexp(a, k), np.ldexp(b, k), np.ldexp(c, k)
            la, lb, lc = (np.sqrt(dot_rows(x, x)) for x in (a, b, c))
            num = dot_rows(a, np.cross(b, c))
            den = la * lb * lc + dot_rows(a, b) * lc + dot_rows(b, c) * la + dot_rows(c, a) * lb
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


#: Largest mesh file read (bytes) and most triangles: loading and indexing take ~40 µs a triangle (a
#: million: 40 s before any distance), so a bigger mesh is refused, naming the sizes, rather than run.
MAX_MESH_BYTES = 128 << 20
MAX_MESH_TRIANGLES = 500_000
# An OBJ face with a vertex index 0 (indices start at 1): trimesh reads it as the last vertex, silently.
_OBJ_ZERO_INDEX = re.compile(rb"(?m)^[ \t]*f[ \t][^\n]*?(?<![0-9.eE+-])0(?=[/ \t\r\n]|$)")


def _sniff(head: bytes, size: int | None) -> str | None:
    """The mesh format of a file whose name does not say (no extension, a FIFO, ``<(...)``)."""
    if head.startswith(b"glTF"):
        return "glb"
    if head[:3] == b"ply":
        return "ply"
    if head.lstrip()[:3] == b"OFF":
        return "off"
    if len(head) >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little"):
        return "stl"
    if head.lstrip()[:5].lower() == b"solid" and b"facet" in head:
        return "stl_ascii"
    if re.search(rb"(?m)^[ \t]*v[ \t]", head):
        return "obj"
    return None


def _read_mesh_file(name: str):
    """(file object or name, trimesh file type) of one mesh file, read at most once and within
    :data:`MAX_MESH_BYTES`; InputError (exit 3) naming the file for anything that is not one."""
    import trimesh

    if name == "-":
        raise InputError("an obstacle mesh is read from a file, not from standard input", name)
    try:
        st = os.stat(name)
    except FileNotFoundError:
        raise InputError("obstacle mesh not found (no such file)", name) from None
    except OSError as exc:
        raise InputError(f"obstacle mesh cannot be read ({exc.strerror or 'error'})", name) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError("is a directory, not an obstacle mesh file", name)
    regular = stat.S_ISREG(st.st_mode)
    if regular and st.st_size > MAX_MESH_BYTES:
        raise InputError(f"obstacle mesh of {st.st_size:,} bytes, more than the {MAX_MESH_BYTES >> 20} MiB "
                         "read", name)
    ext = os.path.splitext(name)[1].lower().lstrip(".")
    if not regular:         # a FIFO, a device or <(...): read once, bounded, never waited on for ever
        try:
            data = read_option_bytes(name, "--obstacles", limit=MAX_MESH_BYTES)
        except UsageError as exc:       # a mesh is input: exit 3, as for a regular file
            raise InputError(str(exc).removeprefix(f"{name}: "), name) from None
    else:
        try:
            with open(name, "rb") as fh:
                data = fh.read(MAX_MESH_BYTES + 1) if ext == "obj" else fh.read(1024)
        except OSError as exc:
            raise InputError(f"obstacle mesh cannot be read ({exc.strerror or 'error'})", name) from None
    if not data:
        raise InputError("obstacle mesh file is empty", name)
    if len(data) > MAX_MESH_BYTES:
        raise InputError(f"obstacle mesh larger than the {MAX_MESH_BYTES >> 20} MiB read", name)
    known = ext in trimesh.available_formats()
    file_type = ext if known else _sniff(data[:1024], st.st_size if regular else len(data))
    if file_type is None:
        raise InputError("cannot tell the mesh format (give the file an extension: .stl, .obj, .ply, "
                         ".off, .glb)", name)
    if file_type == "obj" and _OBJ_ZERO_INDEX.search(data):
        raise InputError("an OBJ face uses vertex index 0 (OBJ indices start at 1)", name)
    source = name if regular and known and file_type != "obj" else io.BytesIO(data)
    return source, file_type


def load_obstacles(paths) -> Obstacles:
    """Load every mesh file trimesh can read into one :class:`Obstacles`; InputError (exit 3) otherwise."""
    import trimesh

    tris, owners, names, tight = [], [], [], []
    for k, path in enumerate(paths):
        name = os.fspath(path)
        source, file_type = _read_mesh_file(name)
        try:
            # Unprocessed: trimesh's processing merges vertices on a 1e-8 grid (rounded to 64-bit
            # integers), which collapses a mesh of coordinates below ~1e-8 or above ~1e11 into one point.
            # The distances are to the file's own triangles; the processed mesh serves only for topology.
            loaded = trimesh.load(source, file_type=file_type, force="mesh", process=False)
        except (ImportError, NotImplementedError):
            raise InputError(f"the {file_type.upper()} format cannot be read here (its reader is not "
                             "installed); convert the mesh to STL, OBJ, PLY or OFF", name) from None
        except Exception:  # trimesh raises many kinds (IndexError, KeyError ...): none is worded for users
            raise InputError(f"cannot be read as a mesh in {file_type.split('_')[0].upper()} format "
                             "(damaged, truncated, or another format under this name)", name) from None
        faces = getattr(loaded, "faces", None)
        vertices = getattr(loaded, "vertices", None)
        if faces is None or vertices is None or len(faces) == 0:
            raise InputError("not a triangle mesh (no faces found)", name)
        V, F = np.asarray(vertices, dtype=float), np.asarray(faces)
        if F.ndim != 2 or F.shape[1] != 3:
            raise InputError("not a triangle mesh", name)
        if len(F) > MAX_MESH_TRIANGLES:
            raise InputError(f"obstacle mesh of {len(F):,} triangles, more than the {MAX_MESH_TRIANGLES:,} "
                             "read; simplify it (decimate) first", name)
        if len(V) and (F.min() < 0 or F.max() >= len(V)):
            raise InputError("a face refers to a vertex the mesh does not have", name)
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
