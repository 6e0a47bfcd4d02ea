"""G-code motion plans of a whole :class:`~toolpath.path.Path`, window by window (issue 19).

:func:`toolpath.gcode.plan` takes the pieces as Curves: at 10⁷ segments their Bézier points and
coefficients alone are about a gigabyte. Here nothing of the curve is held whole: the fail-fast checks
take their maxima over the windows, G1 lines are the windowed tolerance placement
(:func:`toolpath.chords.tolerance_polyline` of the Path), arcs are fitted window by window
(:mod:`toolpath.gcode.arcwin`) and G5 splines are one move per segment, a window at a time. The plans
are the same, move for move, as :func:`~toolpath.gcode.plan` of the path's pieces.
"""

from __future__ import annotations

import numpy as np

from toolpath.chords import rounding_floor
from toolpath.errors import UsageError
from toolpath.gcode.arcwin import plan_arcs_path
from toolpath.gcode.motion import SPLINE, Motion, as3d, plan_lines_pieces
from toolpath.gcode.numfmt import check_writable
from toolpath.gcode.settings import ARC_RADIUS_TOL, MIN_ARC_RADIUS, GcodeSettings, check_motion_supported
from toolpath.gcode.writer import check_safe_z_reach
from toolpath.path import Path

__all__ = ["check_arc_floor", "check_budget", "plan_path", "scale_path"]


def scale_path(path: Path, factor: float) -> Path:
    """The path of the scaled waypoints (same α, closed, breaks): the Catmull-Rom construction commutes
    with uniform scaling, and its curves are bit for bit those of the scaled pieces
    (:func:`toolpath.gcode.cli_glue.scale_curves`: the same products ``points * factor``)."""
    if factor == 1.0:
        return path
    return Path(path.points * factor, path.alpha, path.closed, breaks=path.breaks, window=path.window,
                check=False)


def check_budget(s: GcodeSettings) -> tuple[float, float]:
    """(tolerance of the moves, budget of G1 lines), refusing a tolerance not above the print precision."""
    tol = s.path_tolerance                      # the tolerance less the controller's blending
    budget = tol - s.print_error
    # Arcs move by about two print errors (rounded end points and centres), lines by one.
    needed = (2 if s.motion == "arcs" else 1) * s.print_error
    if tol <= needed:
        raise UsageError(f"--tolerance {s.tolerance:g} is not above the print precision "
                         f"({needed:.2g} {s.units} at {s.decimals} decimals for {s.motion}"
                         + (f", of which the moves get {tol:g}" if tol != s.tolerance else "")
                         + "); use more --decimals or a larger --tolerance")
    return tol, budget


def check_arc_floor(points: np.ndarray, tol: float, s: GcodeSettings) -> None:
    """Refuse an --arcs tolerance below what the fit can resolve on coordinates ``points``."""
    # The fit's dense points lie within tol/16 of the curve: below the coordinates' rounding every
    # fit fails by rounding alone, and the greedy fit crawls one sample at a time.
    floor = rounding_floor(points)
    if tol / 16 < floor:
        raise UsageError(f"--tolerance {s.tolerance:g} is below what --arcs can fit on coordinates of "
                         f"this magnitude (at least {16 * floor * s.tolerance / tol:.3g}); use a "
                         "larger --tolerance")


def _max_bezier(path: Path) -> float:
    """max |Bézier control point| over the windows (the curve lies in their hull)."""
    return max((float(np.abs(c.bezier).max()) for _, c in path.windows()), default=0.0)


def _splines(path: Path) -> list[Motion]:
    """One G5 per segment, exact (:func:`toolpath.gcode.motion.plan_splines` of every piece)."""
    off = path.piece_offsets
    parts = [[] for _ in range(path.n_pieces)]
    for s0, c in path.windows():
        B = c.bezier
        for p in range(path.n_pieces):
            a, b = max(off[p], s0) - s0, min(off[p + 1], s0 + c.n_segments) - s0
            if a < b:
                parts[p].append(B[a:b])
    out = []
    for Bs in parts:
        if Bs[0].shape[2] == 3:
            lo = min(float(B[:, :, 2].min()) for B in Bs)
            hi = max(float(B[:, :, 2].max()) for B in Bs)
            if hi > lo:
                raise UsageError("--splines needs a path at constant Z (G5 moves in the XY plane only), "
                                 f"but this piece's Z spans {lo:.6g} … {hi:.6g}; use --arcs or lines")
            z = float(Bs[0][0, 0, 2])
        else:
            z = 0.0
        end = as3d(np.concatenate([B[:, 3, :2] for B in Bs]), z)
        ctrl = np.concatenate([np.column_stack([B[:, 1, :2], B[:, 2, :2]]) for B in Bs])
        out.append(Motion(as3d(Bs[0][:1, 0, :2], z)[0], np.full(len(end), SPLINE, np.int8), end, ctrl=ctrl))
    return out


def plan_path(path: Path, settings: GcodeSettings) -> list[Motion]:
    """Motion plans of the path's pieces in the program's units (the path must already be in them):
    :func:`toolpath.gcode.plan` of its pieces, the same moves, window by window."""
    s = settings.resolved()
    check_motion_supported(s)
    P = path.points
    # Fail fast, before any planning: a safe Z below the waypoints (the curve passes through them) ...
    check_safe_z_reach(float(P[:, 2].max()) if path.dim == 3 and len(P) else 0.0, s)
    # ... and coordinates too large to print (the curve lies in the hull of its Bézier control points).
    check_writable(_max_bezier(path), s.decimals)
    tol, budget = check_budget(s)
    if s.motion == "splines":
        return _splines(path)
    if s.motion == "arcs":
        check_arc_floor(P, tol, s)
        # Every move is checked as printed (rounded ends, printed I J): the whole tolerance is the budget.
        return plan_arcs_path(path, tol, rmin=MIN_ARC_RADIUS[s.units], decimals=s.decimals,
                              radius_tol=ARC_RADIUS_TOL[s.units])
    if s.motion == "lines":
        return plan_lines_pieces(path, budget)
    raise UsageError(f"unknown motion {s.motion!r}")
