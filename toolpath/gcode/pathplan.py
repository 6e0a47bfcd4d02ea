"""G-code motion plans of a whole :class:`~toolpath.path.Path`, window by window (issue 19).

:func:`toolpath.gcode.plan` takes the pieces as Curves: at 10⁷ segments their Bézier points and
coefficients alone are about a gigabyte. Here nothing of the curve is held whole: the fail-fast checks
take their maxima over the windows, G1 lines are the tolerance placement made a run of vertices at a
time (:func:`toolpath.chords.tolerance_runs` of the Path), arcs are fitted window by window
(:mod:`toolpath.gcode.arcwin`) and G5 splines are one move per segment, a window at a time.
:func:`plan_windows` hands the moves on as they are made (:class:`~toolpath.gcode.motion.Fragment` s of
the pieces), so the whole plan is never held; :func:`plan_path` joins them. The plans are the same, move
for move, as :func:`~toolpath.gcode.plan` of the path's pieces.
"""

from __future__ import annotations

import numpy as np

from toolpath.chords import rounding_floor, tolerance_runs
from toolpath.errors import UsageError
from toolpath.gcode.arcwin import arc_windows
from toolpath.gcode.motion import LINE, SPLINE, Fragment, Motion, as3d, join_fragments
from toolpath.gcode.numfmt import check_writable
from toolpath.gcode.settings import ARC_RADIUS_TOL, MIN_ARC_RADIUS, GcodeSettings, check_motion_supported
from toolpath.gcode.writer import check_safe_z_reach
from toolpath.path import Path

__all__ = ["LINE_RUN", "bezier_top", "check_arc_floor", "check_budget", "plan_path", "plan_windows", "scale_path"]

#: G1 moves handed on at a time by :func:`plan_windows` (the program is the same whatever it is).
LINE_RUN = 1 << 16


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


def bezier_top(path: Path) -> float:
    """The highest Z of the Bézier control points over the windows (0 for a 2D path, cut at Z = 0)."""
    if path.dim != 3:
        return 0.0
    return max((float(c.bezier[..., 2].max()) for _, c in path.windows()), default=0.0)


def _piece_cuts(path: Path, s0: int, n: int):
    """(piece, a, b) for every piece with segments in ``s0 .. s0 + n − 1`` (a, b local to the window)."""
    off = path.piece_offsets
    lo = int(np.searchsorted(off, s0, side="right")) - 1
    hi = int(np.searchsorted(off, s0 + n, side="left"))
    return [(p, max(off[p], s0) - s0, min(off[p + 1], s0 + n) - s0) for p in range(lo, hi)]


def _spline_heights(path: Path) -> np.ndarray:
    """Every piece's Z (0 in 2D), refusing a piece that is not flat (as :func:`plan_splines` would)."""
    if path.dim == 2:
        return np.zeros(path.n_pieces)
    lo, hi = np.full(path.n_pieces, np.inf), np.full(path.n_pieces, -np.inf)
    for s0, c in path.windows():
        Z = c.bezier[:, :, 2]
        for p, a, b in _piece_cuts(path, s0, c.n_segments):
            lo[p], hi[p] = min(lo[p], float(Z[a:b].min())), max(hi[p], float(Z[a:b].max()))
    for p in np.flatnonzero(hi > lo):
        raise UsageError("--splines needs a path at constant Z (G5 moves in the XY plane only), "
                         f"but this piece's Z spans {lo[p]:.6g} … {hi[p]:.6g}; use --arcs or lines")
    return lo


def _spline_windows(path: Path):
    """One G5 per segment, exact (:func:`toolpath.gcode.motion.plan_splines` of every piece), a window's
    fragments at a time."""
    z = _spline_heights(path)
    last = path.piece_offsets[1:]
    for s0, c in path.windows():
        B = c.bezier
        out = []
        for p, a, b in _piece_cuts(path, s0, c.n_segments):
            start = as3d(B[a:a + 1, 0, :2], z[p])[0]
            ctrl = np.column_stack([B[a:b, 1, :2], B[a:b, 2, :2]])
            out.append(Fragment(Motion(start, np.full(b - a, SPLINE, np.int8), as3d(B[a:b, 3, :2], z[p]),
                                       ctrl=ctrl), s0 + a == path.piece_offsets[p], s0 + b == last[p]))
        yield out


def _line_windows(path: Path, budget: float):
    """G1 moves through the tolerance placement of the path (:func:`plan_lines_pieces`'s: each piece's
    moves from its corner vertex to the next), a run of vertices at a time
    (:func:`toolpath.chords.tolerance_runs`): a move is handed on with the run of its end vertex."""
    try:
        runs = tolerance_runs(path, budget)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    off = path.piece_offsets
    p = 0                               # the piece of the next move
    prev = None                         # the vertex before the run (the start of its first move)
    fresh = True                        # the next move begins its piece
    while True:
        try:
            X, u = next(runs)
        except StopIteration:
            return
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        P = as3d(X)
        if prev is None:
            prev, P, u = P[0], P[1:], u[1:]
        # Piece p + 1 begins at the first vertex at or past its first parameter (its corner).
        corners = np.searchsorted(u, off[p + 1:-1])
        corners = corners[corners < len(u)]
        cuts = np.r_[0, corners + 1, len(P)]
        corner_set = set(corners.tolist())
        out = []
        for a, b in zip(cuts[:-1].tolist(), cuts[1:].tolist()):
            if b > a:
                # A run of moves ends its piece at a corner, or at the path's end (u = number of segments).
                ends_piece = b < len(P) or (b - 1 in corner_set) or bool(u[-1] == off[-1])
                start = prev if a == 0 else P[a - 1]
                out.append(Fragment(Motion(start, np.full(b - a, LINE, np.int8), P[a:b]), fresh, ends_piece))
                fresh = ends_piece
        p += len(corners)
        prev = P[-1]
        yield out


def plan_windows(path: Path, settings: GcodeSettings):
    """The motion plan of the path's pieces (in the program's units: the path must already be in them),
    window by window: an iterator of lists of :class:`~toolpath.gcode.motion.Fragment`, the moves of
    :func:`toolpath.gcode.plan` of the pieces in order. The fail-fast checks are made here, before the
    iterator is returned."""
    s = settings.resolved()
    check_motion_supported(s)
    P = path.points
    # Fail fast, before any planning: a safe Z below the waypoints (the curve passes through them) ...
    check_safe_z_reach(float(P[:, 2].max()) if path.dim == 3 and len(P) else 0.0, s)
    # ... and coordinates too large to print (the curve lies in the hull of its Bézier control points).
    check_writable(_max_bezier(path), s.decimals)
    tol, budget = check_budget(s)
    if s.motion == "splines":
        return _spline_windows(path)
    if s.motion == "arcs":
        check_arc_floor(P, tol, s)
        # Every move is checked as printed (rounded ends, printed I J): the whole tolerance is the budget.
        return arc_windows(path, tol, rmin=MIN_ARC_RADIUS[s.units], decimals=s.decimals,
                           radius_tol=ARC_RADIUS_TOL[s.units])
    if s.motion == "lines":
        return _line_windows(path, budget)
    raise UsageError(f"unknown motion {s.motion!r}")


def plan_path(path: Path, settings: GcodeSettings) -> list[Motion]:
    """Motion plans of the path's pieces in the program's units (the path must already be in them):
    :func:`toolpath.gcode.plan` of its pieces, the same moves, window by window (whole, for the library
    and the tests; the CLI writes :func:`plan_windows` as it comes)."""
    return join_fragments(f for window in plan_windows(path, settings) for f in window)
