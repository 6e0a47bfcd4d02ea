"""What one picture shows, in geometric terms: the curve's pieces, the bounding regions and the
violations the certifier found (mapped from its indices to points).

Nothing here computes the curve or its certificate: the caller builds the pieces with the same
pipeline as ``toolpath smooth`` and hands over what the other modules found.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Marks", "Region", "Scene", "describe", "marks_from_certificate", "regions_of", "with_alpha"]

@dataclass
class Region:
    """A bounding region around one polygon edge ``start → end`` (paper §4, Figure 5).

    ``radius``: the curve stays within this distance of the edge's line (2D: a box of half-width
    ``radius`` along the edge; 3D: a cylinder). ``caps``: radii of discs (spheres) at the two ends
    that the curve may also reach (the end caps ``l1`` of Eq. 8, zero for α = ½).
    """

    start: np.ndarray
    end: np.ndarray
    radius: float
    caps: tuple = (0.0, 0.0)


@dataclass
class Marks:
    """Violations in geometric terms, ready to draw (the caller maps report indices to points)."""

    corners: list = field(default_factory=list)        # (point, angle in degrees, label)
    local: list = field(default_factory=list)          # (start, end, label): segments failing Thm 1–3
    overlaps: list = field(default_factory=list)       # ((a0, a1), (b0, b1), label): edge pairs
    overlap_regions: list = field(default_factory=list)  # Regions of the overlapping edges
    refined_points: np.ndarray | None = None           # waypoints inserted by refinement, (k, d)
    refined_edges: list = field(default_factory=list)  # (start, end) of subdivided original edges
    clearance: list = field(default_factory=list)      # (curve points, label): segments not clear
    corners_split: bool = False                         # corners were repaired (exact-stop splits)

    def count(self) -> int:
        """Violations left in the curve (split corners are repaired, so they do not count)."""
        return ((0 if self.corners_split else len(self.corners)) + len(self.local) + len(self.overlaps)
                + len(self.clearance))


@dataclass
class Scene:
    """Everything one picture shows. ``pieces`` are :class:`toolpath.curve.Curve` objects."""

    waypoints: np.ndarray
    pieces: list
    compare: list = field(default_factory=list)     # (alpha, [Curve, ...]) on the same polygon
    regions: list = field(default_factory=list)     # [Region, ...] for --bounds
    marks: Marks | None = None
    obstacles: list = field(default_factory=list)   # triangles, each an array of shape (m, 3, 3)
    title: str = ""
    subtitle: str = ""
    certified: bool | None = None                   # the certifier's verdict, None: not certified


def with_alpha(curves, alpha: float) -> list:
    """The same pieces (same polygon, same splits) with another α: the comparison of Figures 1, 2, 7."""
    from toolpath.curve import Curve
    return [Curve(c.points, alpha, c.closed) for c in curves]


def describe(scene: Scene, view: str) -> str:
    """One line under the title: what the picture shows."""
    segments = sum(c.n_segments for c in scene.pieces)
    dim = scene.waypoints.shape[1]
    parts = [f"{len(scene.waypoints)} waypoints", f"{segments} segments"]
    if len(scene.pieces) > 1:
        parts.append(f"{len(scene.pieces)} pieces")
    if any(c.closed for c in scene.pieces):
        parts.append("closed")
    parts.append(f"{dim}D" + (f", view {view}" if dim == 3 or view != "xy" else ""))
    n = scene.marks.count() if scene.marks is not None else 0
    if scene.certified:
        parts.append("certified")
    elif scene.certified is not None or n:
        parts.append("NOT certified" + (f" ({n} violation{'s' if n != 1 else ''})" if n else ""))
    return " · ".join(parts)


def regions_of(curves) -> list[Region]:
    """The bounding regions the certifier tests (:func:`toolpath.bounds.bounding_regions`, §4–5): boxes
    (2D) or cylinders (3D) of half-width ``radius`` around each edge, extended by the axial overshoots
    (the end caps of Eq. 8; none at α = ½)."""
    from toolpath.bounds import bounding_regions
    out = []
    for c in curves:
        r = bounding_regions(c)
        out.extend(Region(a, b, float(h)) for a, b, h in zip(r.a, r.b, r.radius))
    return out


def marks_from_certificate(cert) -> Marks:
    """What :func:`toolpath.certify.certify` found, as things to draw (indices mapped to points: corner
    waypoints are named by input index, found through ``cert.origin``; segments are global along
    ``cert.pieces``; inserted points have origin −1)."""
    import math

    pieces = cert.pieces
    B = np.concatenate([c.bezier for c in pieces])
    starts, ends = B[:, 0], B[:, 3]
    marks = Marks()
    where = {}
    for c, o in zip(pieces, cert.origin):
        for p, w in zip(c.points, o):
            if w >= 0:
                where.setdefault(int(w), p)
    split = ", split" if cert.corners_split else ""
    marks.corners_split = bool(cert.corners_split)
    for w, angle in cert.corner_violations:
        if int(w) in where:
            deg = math.degrees(angle)
            marks.corners.append((where[int(w)], deg, f"corner {deg:.0f}° at waypoint {w}{split}"))
    for g in cert.local:
        marks.local.append((starts[g], ends[g], f"local: segment {g}"))
    crossing = {tuple(map(int, p)) for p in cert.crossing_pairs}
    pairs = [(tuple(map(int, p)), "overlap") for p in cert.overlap_pairs]
    pairs += [(tuple(map(int, p)), "join") for p in cert.joins_failed]
    pairs += [(tuple(map(int, p)), "adjacent") for p in cert.adjacent_failed]
    regions = regions_of(pieces) if pairs else []
    for (i, j), kind in pairs:
        if (i, j) in crossing:
            kind = "polygon crosses"
        marks.overlaps.append(((starts[i], ends[i]), (starts[j], ends[j]), f"{kind} {i}–{j}"))
        marks.overlap_regions.extend([regions[i], regions[j]])
    inserted = []
    for c, o in zip(pieces, cert.origin):
        o = np.asarray(o)
        new = np.flatnonzero(o < 0)
        if not len(new):
            continue
        inserted.append(c.points[new])
        orig = np.flatnonzero(o >= 0)
        n = len(o)
        for k, a in enumerate(orig):
            b = orig[k + 1] if k + 1 < len(orig) else (orig[0] + n if c.closed else None)
            if b is not None and b - a > 1:
                marks.refined_edges.append((c.points[a], c.points[b % n]))
    if inserted:
        marks.refined_points = np.concatenate(inserted)
    summary = cert.clearance
    if summary:
        offsets = np.cumsum([0] + [c.n_segments for c in pieces])
        for g in summary.get("segments_not_certified", []):
            k = int(np.searchsorted(offsets, g, side="right") - 1)
            points = pieces[k].segment_eval(g - offsets[k], np.linspace(0, 1, 33))
            marks.clearance.append((points, f"clearance < {summary['required']:g}: segment {g}"))
    return marks
