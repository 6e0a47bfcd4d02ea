"""Pictures of a tool path: waypoints, control polygon, curve, bounds, violations, obstacles.

Nothing here computes the curve or its certificate: the caller builds the pieces with the same
pipeline as ``toolpath smooth`` (so the picture is the curve the user gets) and hands over what the
other modules found. This package only projects and draws: :mod:`~toolpath.plot.scene` (what to draw),
:mod:`~toolpath.plot.projection` (views and outlines), :mod:`~toolpath.plot.figure` and
:mod:`~toolpath.plot.violations` (drawing), :mod:`~toolpath.plot.output` (PNG/SVG files),
:mod:`~toolpath.plot.style` (colours of Figure 7, matplotlib).

matplotlib is an optional dependency (``pip install 'toolpath[plot]'``); it is imported only when a
picture is drawn, with the non-interactive Agg backend.
"""

from toolpath.plot.figure import draw
from toolpath.plot.output import FORMATS, format_for, pixel_transform, save
from toolpath.plot.projection import VIEWS, project, projection, view_direction
from toolpath.plot.scene import Marks, Region, Scene, describe, marks_from_certificate, regions_of, with_alpha
from toolpath.plot.style import alpha_color, alpha_label, parse_alphas, require_matplotlib

__all__ = ["FORMATS", "VIEWS", "Marks", "Region", "Scene", "alpha_color", "alpha_label", "describe", "draw",
           "format_for", "marks_from_certificate", "parse_alphas", "pixel_transform", "project", "projection",
           "regions_of", "require_matplotlib", "save", "view_direction", "with_alpha"]
