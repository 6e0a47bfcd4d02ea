"""Orthographic views of a 2D or 3D path and the outlines of what is drawn on them (regions, hulls,
mesh creases).
"""

from __future__ import annotations

import math

import numpy as np

from toolpath.errors import UsageError
from toolpath.plot.scene import Region

__all__ = ["VIEWS", "feature_edges", "project", "projection", "region_outline", "view_direction"]

VIEWS = ("xy", "xz", "yz", "iso")

_ISO_RIGHT = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
_ISO_UP = np.array([-1.0, 1.0, 2.0]) / math.sqrt(6.0)   # camera at (1, -1, 1): front-right-top


def projection(view: str) -> np.ndarray:
    """The 2×3 orthographic projection for ``view``: rows are screen-right and screen-up in 3D.

    ``iso`` looks from (1, −1, 1) towards the origin: x runs right and down, y right and up, z up.
    """
    if view not in VIEWS:
        raise UsageError(f"--view must be one of {', '.join(VIEWS)}, got {view!r}")
    eye = np.eye(3)
    return {"xy": eye[[0, 1]], "xz": eye[[0, 2]], "yz": eye[[1, 2]],
            "iso": np.stack([_ISO_RIGHT, _ISO_UP])}[view]


def project(points, view: str = "xy") -> np.ndarray:
    """Project points of shape ``(..., 2 or 3)`` to the picture plane (2D points are at z = 0)."""
    P = np.asarray(points, dtype=float)
    if P.shape[-1] == 2:
        P = np.concatenate([P, np.zeros(P.shape[:-1] + (1,))], axis=-1)
    return P @ projection(view).T


def view_direction(view: str) -> np.ndarray:
    """Unit vector from the picture towards the viewer (for depth sorting and shading)."""
    right, up = projection(view)
    return np.cross(right, up)


def region_outline(region: Region, view: str, dim: int, n: int = 24) -> list[np.ndarray]:
    """Projected outlines (closed polygons) of a region: its box / cylinder and its end caps."""
    a = np.asarray(region.start, float)
    b = np.asarray(region.end, float)
    h = float(region.radius)
    out = []
    if dim == 2:
        e = b - a
        length = float(np.hypot(*e))
        normal = np.array([-e[1], e[0]]) / length if length > 0 else np.array([0.0, 1.0])
        box = np.array([a + h * normal, b + h * normal, b - h * normal, a - h * normal])
        out.append(project(box, view))
    else:
        # A cylinder of radius h around a→b projects (orthographically) to the convex hull of its two
        # projected end discs.
        e = b - a
        length = float(np.linalg.norm(e))
        axis = e / length if length > 0 else np.array([0.0, 0.0, 1.0])
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        u = np.cross(axis, helper)
        u /= np.linalg.norm(u)
        v = np.cross(axis, u)
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = h * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)
        pts = project(np.vstack([a + ring, b + ring]), view)
        out.append(_hull(pts))
    t = np.linspace(0, 2 * np.pi, 2 * n, endpoint=False)
    circle = np.column_stack([np.cos(t), np.sin(t)])
    for centre, r in zip((a, b), region.caps):
        if r > 0:  # a disc (2D) or a sphere (3D) projects to a circle of the same radius
            out.append(project(centre, view) + r * circle)
    return out


def _turn(o, a, b) -> float:
    """z of the cross product (a − o) × (b − o): > 0 for a left turn."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2D points (Andrew's monotone chain), counter-clockwise."""
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        chain = []
        for p in seq:
            while len(chain) >= 2 and _turn(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def feature_edges(tri: np.ndarray, normals: np.ndarray, degrees: float = 20.0) -> np.ndarray:
    """Edges of a triangle soup worth drawing: borders and creases sharper than ``degrees``.

    Edges are matched by their (rounded) end points; an edge shared by two faces whose normals agree
    within ``degrees`` is the diagonal of a flat face and is left out. Shape ``(k, 2, 3)``.
    """
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    face = np.tile(np.arange(len(tri)), 3)
    scale = max(float(np.abs(tri).max()), 1e-300)
    q = np.round(edges / (1e-9 * scale)).astype(np.int64)
    # order the two end points of every edge lexicographically, so that shared edges get equal keys
    a, b = q[:, 0], q[:, 1]
    diff = a - b
    lead = np.argmax(diff != 0, axis=1)
    low_first = diff[np.arange(len(diff)), lead] <= 0
    key = np.where(low_first[:, None], np.hstack([a, b]), np.hstack([b, a]))
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    keep = np.ones(len(edges), dtype=bool)
    pair = counts[inverse[order]] == 2
    idx = order[pair].reshape(-1, 2)
    flat = (normals[face[idx[:, 0]]] * normals[face[idx[:, 1]]]).sum(axis=1) > np.cos(np.radians(degrees))
    keep[idx[flat].reshape(-1)] = False
    # each kept shared edge appears twice: draw it once
    first = np.zeros(len(edges), dtype=bool)
    first[order[np.r_[True, inverse[order][1:] != inverse[order][:-1]]]] = True
    return edges[keep & first]
