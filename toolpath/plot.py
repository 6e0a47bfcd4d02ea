"""Pictures of a tool path: waypoints, control polygon, curve, bounds, violations, obstacles.

Nothing here computes the curve or its certificate: the caller builds the pieces with the same
pipeline as ``toolpath smooth`` (so the picture is the curve the user gets) and hands over what the
other modules found. This module only projects and draws.

Colours follow the paper's Figure 7: green α = 0 (uniform), blue α = ½ (centripetal), red α = 1
(chordal); other α blend between them. Bounding regions (Figure 5) are pale blue; violations are red
(corners, local, clearance) or orange (overlapping pairs), each labelled; refined edges are purple.

matplotlib is an optional dependency (``pip install 'toolpath[plot]'``); it is imported only when a
picture is drawn, with the non-interactive Agg backend. A PNG carries, in its text chunk
``toolpath:axes`` (SVG: in its ``dc:description``), the affine map from the projected plane to image
pixels, so a test — or a person — can find the curve in the picture.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from toolpath.errors import UsageError

VIEWS = ("xy", "xz", "yz", "iso")
FORMATS = ("png", "svg")
INSTALL_HINT = ("plotting needs matplotlib, which is not installed; install it with "
                "\"pip install 'toolpath[plot]'\" (or \"pip install matplotlib\")")

COLOR_UNIFORM = "#2ca02c"
COLOR_CENTRIPETAL = "#1f5fbf"
COLOR_CHORDAL = "#d62728"
COLOR_POLYGON = "#7f7f7f"
COLOR_BOUNDS = "#9ecae1"
COLOR_VIOLATION = "#e31a1c"
COLOR_OVERLAP = "#ff7f00"
COLOR_REFINED = "#7b3294"
COLOR_OBSTACLE = "#8c8c8c"

#: Most sample points drawn for a curve; beyond it fewer points per segment are used.
MAX_DRAWN_SAMPLES = 200_000
#: Where the axes sit in the figure (fractions: left, bottom, width, height); the legend is right of it.
AXES_RECT = (0.07, 0.09, 0.64, 0.81)
#: Most labels written next to violations; the rest are counted in the legend.
MAX_LABELS = 24


def require_matplotlib():
    """Import matplotlib with the Agg backend, or raise :class:`UsageError` saying how to install it."""
    try:
        import matplotlib
        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot  # noqa: F401  (fails on a broken install, too)
    except ImportError:
        raise UsageError(INSTALL_HINT) from None
    return matplotlib


# --- projection ---------------------------------------------------------------------------------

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


_LIGHT = np.array([0.35, -0.55, 0.76]) / np.linalg.norm([0.35, -0.55, 0.76])


def view_direction(view: str) -> np.ndarray:
    """Unit vector from the picture towards the viewer (for depth sorting and shading)."""
    right, up = projection(view)
    return np.cross(right, up)


# --- colours and labels -------------------------------------------------------------------------

def _rgb(hex_color: str) -> np.ndarray:
    return np.array([int(hex_color[i:i + 2], 16) / 255 for i in (1, 3, 5)])


def alpha_color(alpha: float) -> str:
    """Figure 7's colours: green at 0, blue at ½, red at 1, blended in between."""
    stops = [(0.0, COLOR_UNIFORM), (0.5, COLOR_CENTRIPETAL), (1.0, COLOR_CHORDAL)]
    for (a0, c0), (a1, c1) in zip(stops, stops[1:]):
        if a0 <= alpha <= a1:
            f = (alpha - a0) / (a1 - a0)
            rgb = (1 - f) * _rgb(c0) + f * _rgb(c1)
            return "#" + "".join(f"{int(round(255 * v)):02x}" for v in rgb)
    raise ValueError(f"alpha must lie in [0, 1], got {alpha}")


def alpha_label(alpha: float) -> str:
    name = {0.0: " (uniform)", 0.5: " (centripetal)", 1.0: " (chordal)"}.get(float(alpha), "")
    return f"α = {alpha:g}{name}"


def parse_alphas(text: str) -> list[float]:
    """``"0,0.5,1"`` → ``[0.0, 0.5, 1.0]``; each value in [0, 1], at least one."""
    values = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            value = float(part)
        except ValueError:
            raise UsageError(f"--compare-alpha takes numbers separated by commas, e.g. 0,0.5,1; "
                             f"{part!r} is not a number") from None
        if not 0.0 <= value <= 1.0:
            raise UsageError(f"--compare-alpha values must lie in [0, 1], got {part}")
        if value not in values:
            values.append(value)
    if not values:
        raise UsageError("--compare-alpha needs at least one value, e.g. 0,0.5,1")
    return values


# --- what to draw -------------------------------------------------------------------------------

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


def _per_segment(pieces) -> int:
    segments = max(1, sum(c.n_segments for c in pieces))
    return int(min(48, max(2, MAX_DRAWN_SAMPLES // segments)))


def _polygon(curve) -> np.ndarray:
    return np.vstack([curve.points, curve.points[:1]]) if curve.closed else curve.points


def _sampled(curves, per_segment):
    from toolpath.pipeline import sample_pieces
    return sample_pieces(curves, per_segment=per_segment)


def _region_outline(region: Region, view: str, dim: int, n: int = 24) -> list[np.ndarray]:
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


def _feature_edges(tri: np.ndarray, normals: np.ndarray, degrees: float = 20.0) -> np.ndarray:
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


def _extent(arrays) -> tuple[np.ndarray, np.ndarray]:
    stacked = np.vstack([a.reshape(-1, 2) for a in arrays if a.size])
    return stacked.min(axis=0), stacked.max(axis=0)


def draw(scene: Scene, view: str = "xy", size=(9.0, 6.0), dpi: int = 100, progress=None):
    """Draw ``scene`` projected by ``view``; returns the matplotlib Figure (caller saves it)."""
    from toolpath import progress as _progress

    require_matplotlib()
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    dim = scene.waypoints.shape[1]
    fig = Figure(figsize=size, dpi=dpi)
    fig.patch.set_facecolor("white")
    ax = fig.add_axes(AXES_RECT)
    ax.set_facecolor("white")
    handles = []
    extent_parts = []
    marks = scene.marks or Marks()

    # Obstacles first, painter's order (far faces first), shaded by how squarely they face the viewer.
    triangles = [t for t in scene.obstacles if len(t)]
    if triangles:
        tri = np.concatenate(triangles)
        towards = view_direction(view)
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(normals, axis=1)
        ok = norm > 0
        tri, normals = tri[ok], normals[ok] / norm[ok, None]
        order = np.argsort(tri.mean(axis=1) @ towards)
        tri, normals = tri[order], normals[order]
        flat = project(tri, view)
        light = 0.62 + 0.33 * np.abs(normals @ _LIGHT)
        colors = np.column_stack([light * 0.62, light * 0.64, light * 0.68, np.ones(len(light))])
        ax.add_collection(PolyCollection(flat, facecolors=colors, edgecolors=colors, linewidths=0.3,
                                         zorder=0.6))   # above the grid (0.5)
        creases = _feature_edges(tri, normals)
        if len(creases):
            ax.add_collection(LineCollection(project(creases, view), colors="#4d4d55",
                                             linewidths=0.6, zorder=0.7))
        extent_parts.append(flat)
        handles.append(Patch(facecolor=COLOR_OBSTACLE, label="obstacles"))

    if scene.regions:
        outlines = [o for r in scene.regions for o in _region_outline(r, view, dim)]
        ax.add_collection(PolyCollection(outlines, facecolors=COLOR_BOUNDS + "55",
                                         edgecolors=COLOR_BOUNDS, linewidths=0.8, zorder=1))
        extent_parts.extend(outlines)
        handles.append(Patch(facecolor=COLOR_BOUNDS + "88", edgecolor=COLOR_BOUNDS,
                             label="bounding regions (§4)"))
    if marks.overlap_regions:
        outlines = [o for r in marks.overlap_regions for o in _region_outline(r, view, dim)]
        ax.add_collection(PolyCollection(outlines, facecolors=COLOR_OVERLAP + "40",
                                         edgecolors=COLOR_OVERLAP, linewidths=1.0, zorder=1.5))
        extent_parts.extend(outlines)

    # Control polygon and waypoints.
    polygons = [project(_polygon(c), view) for c in scene.pieces]
    ax.add_collection(LineCollection(polygons, colors=COLOR_POLYGON, linewidths=0.9,
                                     linestyles=(0, (4, 3)), zorder=2))
    handles.append(Line2D([], [], color=COLOR_POLYGON, lw=0.9, ls=(0, (4, 3)), label="control polygon"))
    extent_parts.extend(polygons)

    per_segment = _per_segment(scene.pieces)
    main_alpha = scene.pieces[0].alpha if scene.pieces else 0.5
    total_curves = 1 + len(scene.compare)
    for k, (alpha, curves) in enumerate(scene.compare):
        _progress.report(progress, "drawing", k, total_curves)
        if alpha == main_alpha:
            continue
        lines = [project(p, view) for p, _ in _sampled(curves, per_segment)]
        ax.add_collection(LineCollection(lines, colors=alpha_color(alpha), linewidths=1.4, zorder=3))
        handles.append(Line2D([], [], color=alpha_color(alpha), lw=1.4, label=alpha_label(alpha)))
        extent_parts.extend(lines)
    _progress.report(progress, "drawing", total_curves - 1, total_curves)
    lines = [project(p, view) for p, _ in _sampled(scene.pieces, per_segment)]
    ax.add_collection(LineCollection(lines, colors=alpha_color(main_alpha), linewidths=2.2, zorder=4,
                                     capstyle="round", joinstyle="round"))
    handles.insert(0, Line2D([], [], color=alpha_color(main_alpha), lw=2.2,
                             label=f"curve, {alpha_label(main_alpha)}"))
    extent_parts.extend(lines)

    wp = project(scene.waypoints, view)
    if len(wp) <= 5000:
        ax.plot(wp[:, 0], wp[:, 1], "o", ms=3.2 if len(wp) <= 500 else 1.5, color="black", zorder=5)
        handles.append(Line2D([], [], marker="o", ms=3.2, ls="none", color="black",
                              label=f"waypoints ({len(wp)})"))
    extent_parts.append(wp)

    lo, hi = _extent(extent_parts)
    span = float(max((hi - lo).max(), 1e-12))
    offset = 0.012 * span
    _draw_marks(ax, marks, view, handles, offset)

    # Equal scale on both axes: widen the data range to the axes' own aspect ratio, so that
    # matplotlib needs to adjust nothing.
    pad = 0.04 * span
    centre = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2 + pad, 1e-12)
    box_w, box_h = AXES_RECT[2] * size[0], AXES_RECT[3] * size[1]
    if half[0] / half[1] < box_w / box_h:
        half[0] = half[1] * box_w / box_h
    else:
        half[1] = half[0] * box_h / box_w
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_aspect("equal", adjustable="box")
    labels = {"xy": ("x", "y"), "xz": ("x", "z"), "yz": ("y", "z"), "iso": (None, None)}[view]
    if view == "iso":
        ax.set_xticks([])
        ax.set_yticks([])
        _draw_triad(ax)
    else:
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.tick_params(labelsize=8)
    ax.grid(True, color="#eeeeee", lw=0.6, zorder=-1)
    ax.set_axisbelow(True)
    # parse_math=False: a title or file name is text, not mathtext ('$' in either made matplotlib fail).
    if scene.title:
        fig.suptitle(scene.title, x=0.07, ha="left", y=0.975, fontsize=11, parse_math=False)
    if scene.subtitle:
        fig.text(0.07, 0.925, scene.subtitle, fontsize=8.5, color="#444444", parse_math=False)
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.73, 0.90), fontsize=8,
               frameon=False)
    _progress.report(progress, "drawing", total_curves, total_curves)
    return fig


def _label(ax, xy, text, color, offset):
    ax.annotate(text, xy, xytext=(xy[0] + offset, xy[1] + offset), fontsize=7.5, color=color,
                zorder=7, bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=color, lw=0.5,
                                     alpha=0.85))


def _draw_marks(ax, marks: Marks, view, handles, offset) -> None:
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    labels = 0

    def label(xy, text, color):
        nonlocal labels
        if labels < MAX_LABELS:
            _label(ax, xy, text, color, offset)
        labels += 1

    if marks.refined_edges:
        lines = [project(np.array([a, b]), view) for a, b in marks.refined_edges]
        ax.add_collection(LineCollection(lines, colors=COLOR_REFINED, linewidths=2.6, alpha=0.45,
                                         zorder=3.5))
    if marks.refined_points is not None and len(marks.refined_points):
        q = project(marks.refined_points, view)
        ax.plot(q[:, 0], q[:, 1], "D", ms=4, mfc="white", mec=COLOR_REFINED, mew=1.2, zorder=6)
        handles.append(Line2D([], [], marker="D", ms=4, ls="none", mfc="white", mec=COLOR_REFINED,
                              label=f"refined edges: {len(q)} inserted point"
                                    f"{'s' if len(q) != 1 else ''}"))
    if marks.overlaps:
        lines = []
        for (a, b, text) in marks.overlaps:
            for edge in (a, b):
                lines.append(project(np.asarray(edge), view))
            mid = project(np.mean(np.asarray(a), axis=0), view)
            label(mid, text, COLOR_OVERLAP)
        ax.add_collection(LineCollection(lines, colors=COLOR_OVERLAP, linewidths=3.0, alpha=0.8,
                                         zorder=3.6))
        handles.append(Line2D([], [], color=COLOR_OVERLAP, lw=3, label=f"overlapping pairs "
                                                                        f"({len(marks.overlaps)})"))
    if marks.local:
        lines = [project(np.array([a, b]), view) for a, b, _ in marks.local]
        ax.add_collection(LineCollection(lines, colors=COLOR_VIOLATION, linewidths=3.0, alpha=0.7,
                                         zorder=3.6))
        for (a, b, text), line in zip(marks.local, lines):
            label(line.mean(axis=0), text, COLOR_VIOLATION)
        handles.append(Line2D([], [], color=COLOR_VIOLATION, lw=3,
                              label=f"local certificate fails ({len(marks.local)})"))
    if marks.corners:
        q = project(np.array([p for p, _, _ in marks.corners]), view)
        ax.plot(q[:, 0], q[:, 1], "o", ms=11, mfc="none", mec=COLOR_VIOLATION, mew=1.8, zorder=6)
        for xy, (_, angle, text) in zip(q, marks.corners):
            label(xy, text or f"corner {angle:.0f}°", COLOR_VIOLATION)
        handles.append(Line2D([], [], marker="o", ms=9, ls="none", mfc="none", mec=COLOR_VIOLATION,
                              mew=1.8, label=f"corners ≤ 60° ({len(marks.corners)})"
                              + (", split: exact stops" if marks.corners_split else "")))
    if marks.clearance:
        lines = [project(np.asarray(p), view) for p, _ in marks.clearance]
        ax.add_collection(LineCollection(lines, colors=COLOR_VIOLATION, linewidths=5.0, alpha=0.45,
                                         zorder=4.5))
        for line, (_, text) in zip(lines, marks.clearance):
            if text:
                label(line[len(line) // 2], text, COLOR_VIOLATION)
        handles.append(Line2D([], [], color=COLOR_VIOLATION, lw=5, alpha=0.45,
                              label=f"not certified clear ({len(marks.clearance)} segments)"))
    if labels > MAX_LABELS:
        handles.append(Line2D([], [], ls="none", label=f"({labels - MAX_LABELS} more labels not shown)"))


def _draw_triad(ax) -> None:
    """A small x/y/z axis cross in the lower left corner (iso view)."""
    origin = np.array([0.06, 0.08])
    for name, color, axis in (("x", COLOR_CHORDAL, 0), ("y", COLOR_UNIFORM, 1),
                              ("z", COLOR_CENTRIPETAL, 2)):
        d = projection("iso")[:, axis] * 0.06
        ax.annotate("", origin + d, origin, xycoords="axes fraction",
                    arrowprops=dict(arrowstyle="-|>", color=color, lw=1.2), zorder=8)
        ax.text(*(origin + 1.35 * d), name, transform=ax.transAxes, fontsize=8, color=color,
                ha="center", va="center", zorder=8)


# --- saving -------------------------------------------------------------------------------------

def pixel_transform(fig) -> dict:
    """The affine map from picture-plane coordinates to pixels of the saved image (y down).

    ``{"scale": [sx, sy], "offset": [tx, ty], "size": [width, height]}``: a projected point ``(u, v)``
    is at column ``sx·u + tx``, row ``sy·v + ty``.
    """
    fig.canvas.draw()  # applies the equal aspect, fixing the limits
    ax = fig.axes[0]
    width, height = fig.canvas.get_width_height()
    (x0, y0), (x1, y1) = ax.transData.transform([[0.0, 0.0], [1.0, 1.0]])
    return {"scale": [float(x1 - x0), float(-(y1 - y0))], "offset": [float(x0), float(height - y0)],
            "size": [int(width), int(height)]}


def save(fig, stream, fmt: str, view: str = "xy") -> dict:
    """Write ``fig`` as PNG or SVG to the binary ``stream``; returns :func:`pixel_transform`."""
    if fmt not in FORMATS:
        raise UsageError(f"plot writes {' or '.join(FORMATS)}, not {fmt!r}")
    info = dict(pixel_transform(fig), view=view)
    text = json.dumps(info)
    if fmt == "png":
        fig.savefig(stream, format="png", dpi=fig.dpi,
                    metadata={"Software": "toolpath", "toolpath:axes": text})
    else:
        import matplotlib
        with matplotlib.rc_context({"svg.hashsalt": "toolpath", "svg.fonttype": "none"}):
            fig.savefig(stream, format="svg", dpi=fig.dpi,
                        metadata={"Date": None, "Creator": "toolpath", "Description": text})
    return info


def format_for(path: str | None, to: str | None) -> str:
    """``png`` or ``svg`` from ``--to`` or the output's extension."""
    import os
    if to:
        return to
    ext = os.path.splitext(path or "")[1].lower().lstrip(".")
    if ext in FORMATS:
        return ext
    raise UsageError(f"cannot tell the picture format from {path!r}: name the output FILE.png or "
                     "FILE.svg, or give --to png|svg")


# --- inputs from other modules ------------------------------------------------------------------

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
