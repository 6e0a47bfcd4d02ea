"""The violations of a :class:`~toolpath.plot.scene.Marks` drawn on the axes, each labelled (at most
``MAX_LABELS`` labels; the rest are counted in the legend).
"""

from __future__ import annotations

import numpy as np

from toolpath.plot.projection import project
from toolpath.plot.scene import Marks
from toolpath.plot.style import COLOR_OVERLAP, COLOR_REFINED, COLOR_VIOLATION, MAX_LABELS

__all__ = ["draw_marks"]

def _label(ax, xy, text, color, offset):
    ax.annotate(text, xy, xytext=(xy[0] + offset, xy[1] + offset), fontsize=7.5, color=color,
                zorder=7, bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=color, lw=0.5,
                                     alpha=0.85))


def draw_marks(ax, marks: Marks, view, handles, offset) -> None:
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
