"""The figure: obstacles, bounding regions, control polygon, curves and waypoints, projected by a view,
at equal scale on both axes, with title, legend and (iso view) an axis triad.
"""

from __future__ import annotations

import numpy as np

from toolpath.plot.projection import feature_edges, project, projection, region_outline, view_direction
from toolpath.plot.scene import Marks, Scene
from toolpath.plot.style import (
    AXES_RECT,
    COLOR_BOUNDS,
    COLOR_CENTRIPETAL,
    COLOR_CHORDAL,
    COLOR_OBSTACLE,
    COLOR_OVERLAP,
    COLOR_POLYGON,
    COLOR_UNIFORM,
    MAX_DRAWN_SAMPLES,
    alpha_color,
    alpha_label,
    require_matplotlib,
)
from toolpath.plot.violations import draw_marks

__all__ = ["draw"]

_LIGHT = np.array([0.35, -0.55, 0.76]) / np.linalg.norm([0.35, -0.55, 0.76])


def _per_segment(pieces) -> int:
    segments = max(1, sum(c.n_segments for c in pieces))
    return int(min(48, max(2, MAX_DRAWN_SAMPLES // segments)))


def _polygon(curve) -> np.ndarray:
    return np.vstack([curve.points, curve.points[:1]]) if curve.closed else curve.points


def _sampled(curves, per_segment):
    from toolpath.pipeline import sample_pieces
    return sample_pieces(curves, per_segment=per_segment)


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
        creases = feature_edges(tri, normals)
        if len(creases):
            ax.add_collection(LineCollection(project(creases, view), colors="#4d4d55",
                                             linewidths=0.6, zorder=0.7))
        extent_parts.append(flat)
        handles.append(Patch(facecolor=COLOR_OBSTACLE, label="obstacles"))

    if scene.regions:
        outlines = [o for r in scene.regions for o in region_outline(r, view, dim)]
        ax.add_collection(PolyCollection(outlines, facecolors=COLOR_BOUNDS + "55",
                                         edgecolors=COLOR_BOUNDS, linewidths=0.8, zorder=1))
        extent_parts.extend(outlines)
        handles.append(Patch(facecolor=COLOR_BOUNDS + "88", edgecolor=COLOR_BOUNDS,
                             label="bounding regions (§4)"))
    if marks.overlap_regions:
        outlines = [o for r in marks.overlap_regions for o in region_outline(r, view, dim)]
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
    draw_marks(ax, marks, view, handles, offset)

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
