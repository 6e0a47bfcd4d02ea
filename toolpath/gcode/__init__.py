"""G-code output: dialects, G1 lines within a tolerance, G2/G3 arcs, G5 splines, G93 timed moves.

Library use::

    from toolpath.gcode import GcodeSettings, render_curves
    text = render_curves(curves, GcodeSettings(dialect="linuxcnc", motion="arcs", tolerance=0.01))

``curves`` are the pieces of one path; they meet at exact-stop corners, written as a zero dwell ``G4 P0``
after the move into each corner (every dialect: a dwell drains the motion queue, so the machine stops
exactly there; LinuxCNC has no G9). A 2D path is cut at Z = 0.
"""

from __future__ import annotations

import numpy as np

from toolpath.curve import Curve, join_pieces
from toolpath.errors import UsageError
from toolpath.gcode.numfmt import check_writable
from toolpath.gcode.dialects import DIALECT_NAMES, DIALECTS, Dialect, get_dialect
from toolpath.gcode.arcfit import plan_arcs, plan_arcs_pieces
from toolpath.gcode.motion import Motion, dense_points, plan_lines, plan_lines_pieces, plan_splines, plan_timed
from toolpath.gcode.settings import (ARC_RADIUS_TOL, DEFAULT_FEED, DEFAULT_PLUNGE, DEFAULT_SAFE_Z,
                                     MIN_ARC_RADIUS, GcodeSettings, check_motion_supported)
from toolpath.gcode.writer import check_safe_z_reach, render, with_default_safe_z, write_program
from toolpath.gcode.pathplan import check_arc_floor, check_budget, plan_path

__all__ = ["ARC_RADIUS_TOL", "DEFAULT_FEED", "DEFAULT_PLUNGE", "DEFAULT_SAFE_Z", "DIALECTS",
           "DIALECT_NAMES", "Dialect", "GcodeSettings", "Motion", "dense_points", "get_dialect", "plan",
           "plan_arcs", "plan_lines", "plan_path", "plan_splines", "plan_timed", "render", "render_curves",
           "render_timed", "write_program"]


def plan(curves: list[Curve], settings: GcodeSettings, sampler=None) -> list[Motion]:
    """Motion plans for the pieces, in the program's units (curves must already be in them)."""
    s = settings.resolved()
    check_motion_supported(s)
    # Fail fast, before any planning: a safe Z below the waypoints (the curve passes through them) ...
    check_safe_z_reach(max((float(c.points[:, 2].max()) for c in curves if c.dim == 3), default=0.0), s)
    # ... and coordinates too large to print (the curve lies in the hull of its Bézier control points).
    check_writable(max((float(np.abs(c.bezier).max()) for c in curves), default=0.0), s.decimals)
    tol, budget = check_budget(s)
    if s.motion == "splines":
        return [plan_splines(c) for c in curves]
    if s.motion == "arcs":
        check_arc_floor(np.concatenate([c.points for c in curves]) if curves else np.empty((0, 2)), tol, s)
        # Every move is checked as printed (rounded ends, printed I J): the whole tolerance is the budget.
        return plan_arcs_pieces(curves, tol, rmin=MIN_ARC_RADIUS[s.units], decimals=s.decimals,
                                radius_tol=ARC_RADIUS_TOL[s.units])
    if s.motion == "lines":
        whole = join_pieces(curves) if sampler is None and len(curves) > 1 else None
        if whole is not None:                   # all pieces placed at once
            return plan_lines_pieces(whole, budget)
        return [plan_lines(c, budget, sampler) for c in curves]
    raise UsageError(f"unknown motion {s.motion!r}")


def render_curves(curves: list[Curve], settings: GcodeSettings, sampler=None) -> str:
    top = max((float(c.bezier[..., 2].max()) for c in curves if c.dim == 3), default=0.0)
    s = with_default_safe_z(settings, top)
    return render(plan(curves, s, sampler), s)


def render_timed(times, positions, settings: GcodeSettings) -> str:
    """A program that follows timed keyframes: G93 inverse-time G1 moves, F per move, then G94."""
    s = GcodeSettings(**{k: getattr(settings, k) for k in settings.__dataclass_fields__})
    s.motion = "timed"
    return render([plan_timed(times, positions)], s)
