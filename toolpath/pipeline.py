"""The one-way flow of ``toolpath smooth``: waypoints → pieces (Curves) → samples, plus the report.

The CLI parses options and calls :func:`prepare`, :func:`certify_path` and :func:`sample_path`; the
library prints nothing: warnings are collected in ``Prepared.warnings``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toolpath.curve import Curve
from toolpath.errors import InputError, UsageError
from toolpath.waypoints import DEFAULT_MERGE_TOL, Merged, Waypoints, merge_duplicates


@dataclass
class Prepared:
    """Waypoints ready for a curve: duplicates merged, values checked."""

    waypoints: Waypoints
    alpha: float
    closed: bool
    merged: Merged
    warnings: list = field(default_factory=list)


def _lines_text(lines) -> str:
    shown = ", ".join(str(n) for n in lines[:8] if n)
    more = f" and {len(lines) - 8} more" if len(lines) > 8 else ""
    return f" (input line{'s' if len(lines) > 1 else ''} {shown}{more})" if shown else ""


def prepare(wp: Waypoints, alpha: float = 0.5, closed: bool = False,
            merge_tol: float = DEFAULT_MERGE_TOL) -> Prepared:
    """Check values and merge consecutive (near-)duplicates so that no zero-length edge reaches Eq. 1–2."""
    if not 0.0 <= alpha <= 1.0:
        raise UsageError(f"--alpha must lie in [0, 1], got {alpha}")
    if merge_tol < 0 or not np.isfinite(merge_tol):
        raise UsageError(f"--merge-tol must be a finite number ≥ 0, got {merge_tol}")
    if wp.points.shape[1] not in (2, 3):
        raise InputError(f"waypoints must have 2 or 3 coordinates, these have {wp.points.shape[1]}",
                         wp.source)
    merged = merge_duplicates(wp, merge_tol, closed)
    warnings = list(wp.warnings)
    if merged.merged:
        warnings.append(f"merged {merged.merged} duplicate waypoint{'s' if merged.merged > 1 else ''} "
                        f"closer than {merged.tolerance:.3g} to the one before"
                        f"{_lines_text(merged.merged_lines)}")
    if merged.dropped_closing:
        warnings.append("the last waypoint repeats the first; a closed path wraps by itself, so the "
                        "repeat was dropped")
    return Prepared(merged.waypoints, alpha, closed, merged, warnings)


def certify_path(prep: Prepared, corners: str = "split", overlaps: str = "refine", obstacles=None,
                 clearance: float | None = None):
    """Certify the prepared path under the policies (paper §3–5, :mod:`toolpath.certify`).

    Returns the certificate: ``cert.path`` is split at corners and refined as the policies say (every
    waypoint stays); ``cert.pieces`` are its pieces as Curves. Raises NotCertifiedError when a policy says ``error`` or repair is impossible.
    With ``obstacles`` (:class:`toolpath.obstacles.Obstacles`) the curve is also certified ``clearance``
    away from them, refining edges where needed (``cert.clearance`` holds the report's summary).
    """
    if obstacles is not None:
        from toolpath.obstacles import certify_with_clearance
        return certify_with_clearance(prep, obstacles, clearance, corners, overlaps)[0]
    return _certify(prep, corners, overlaps)


def _certify(prep: Prepared, corners: str, overlaps: str):
    """:func:`toolpath.certify.certify` on the prepared waypoints; a curve that cannot be built (zero
    or extreme edges) is an input error."""
    from toolpath.certify import certify
    from toolpath.report import input_origin
    try:
        return certify(prep.waypoints.points, prep.alpha, prep.closed, corners, overlaps,
                       origin=input_origin(prep))
    except ValueError as exc:
        raise InputError(str(exc), prep.waypoints.source) from None


def certify_as_given(prep: Prepared, obstacles=None, clearance: float | None = None):
    """Certify the path as given, repairing nothing (what ``check`` reports; ``plot`` draws it when the
    policies cannot repair the path). Returns the certificate; ``cert.clearance`` with obstacles."""
    if obstacles is not None:
        from toolpath.obstacles import certify_with_clearance
        return certify_with_clearance(prep, obstacles, clearance, "report", "report", refine=False)[0]
    return _certify(prep, "report", "report")


def polyline_length(points: np.ndarray) -> float:
    return float(np.sqrt((np.diff(points, axis=0) ** 2).sum(axis=1)).sum())


def sample_path(curves: list[Curve], count: int | None = None, step: float | None = None,
                tolerance: float | None = None):
    """Sample the pieces by arc length (``step``/``count``) or chord tolerance (the default): a
    :class:`toolpath.arclength.Sampling` (``.pieces`` for the writers, ``.length``/``.samples`` for the
    report). See :func:`toolpath.arclength.sample_path`."""
    from toolpath.arclength import sample_path as _sample_path
    try:
        return _sample_path(curves, step=step, count=count, tolerance=tolerance)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def sample_pieces(curves: list[Curve], count: int | None = None, step: float | None = None,
                  per_segment: int = 16) -> list[tuple[np.ndarray, bool]]:
    """Sample every piece: ``count`` or ``step`` by arc length (:func:`sample_path`); otherwise
    ``per_segment`` points per segment at uniform curve parameter (for pictures)."""
    if count is not None or step is not None:
        return sample_path(curves, count=count, step=step).pieces
    return [(c.sample_parameter(per_segment * c.n_segments + 1), c.closed) for c in curves]
