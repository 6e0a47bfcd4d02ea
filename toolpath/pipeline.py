"""The one-way flow of ``toolpath smooth``: waypoints → pieces (Curves) → samples, plus the report.

The CLI parses options and calls :func:`prepare`, :func:`certify_path` and
:func:`toolpath.sampling.sample_path` (or :func:`certify_and_sample`, which does both, side by side where
it can); the library prints nothing:
warnings are collected in ``Prepared.warnings``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from toolpath.curve import Curve
from toolpath.errors import InputError, UsageError
from toolpath.sampling import sample_path
from toolpath.waypoints import DEFAULT_MERGE_TOL, Merged, Waypoints, merge_duplicates

__all__ = ["EARLY_SAMPLING_MAX", "Prepared", "Samples", "certify_and_sample", "certify_as_given", "certify_path",
           "prepare", "sample_pieces"]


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
    waypoint stays); ``cert.pieces`` are its pieces as Curves. Raises NotCertifiedError when a policy
    says ``error`` or repair is impossible.
    With ``obstacles`` (:class:`toolpath.obstacles.Obstacles`) the curve is also certified ``clearance``
    away from them, refining edges where needed (``cert.clearance`` holds the report's summary).
    """
    if obstacles is not None:
        from toolpath.clearance import certify_with_clearance
        return certify_with_clearance(prep, obstacles, clearance, corners, overlaps)[0]
    return _certify(prep, corners, overlaps)


def _certify(prep: Prepared, corners: str, overlaps: str, corners_found=None):
    """:func:`toolpath.certify.certify` on the prepared waypoints; a curve that cannot be built (zero
    or extreme edges) is an input error."""
    from toolpath.certify import certify
    from toolpath.report import input_error, input_lines, input_origin
    # Every waypoint kept: the input lines are the waypoints' own (no copy, 80 MB at 10⁷ waypoints).
    every = not prep.merged.merged and not prep.merged.dropped_closing
    lines = prep.waypoints.lines if every else input_lines(prep)[1]
    try:
        return certify(prep.waypoints.points, prep.alpha, prep.closed, corners, overlaps,
                       origin=input_origin(prep), corners_found=corners_found, lines=lines)
    except (UsageError, InputError):         # ValueErrors too, but already the user's own message
        raise
    except ValueError as exc:
        raise input_error(exc, prep) from None


def certify_as_given(prep: Prepared, obstacles=None, clearance: float | None = None):
    """Certify the path as given, repairing nothing (what ``check`` reports; ``plot`` draws it when the
    policies cannot repair the path). Returns the certificate; ``cert.clearance`` with obstacles."""
    if obstacles is not None:
        from toolpath.clearance import certify_with_clearance
        return certify_with_clearance(prep, obstacles, clearance, "report", "report", refine=False)[0]
    return _certify(prep, "report", "report")


class Samples:
    """What :func:`certify_and_sample` hands back for the samples: call it for the
    :class:`~toolpath.sampling.Sampling` of the certified path (or the error that sampling raised).
    ``used_early`` tells whether they were taken while the path was being certified."""

    def __init__(self, path, modes: dict, early: dict | None):
        self._path, self._modes, self._early = path, modes, early
        self.used_early = early is not None

    def __call__(self):
        try:
            if self._early is None:
                return sample_path(self._path, **self._modes)
            if "error" in self._early:
                raise self._early["error"]
            return self._early["sampling"]
        except (UsageError, InputError):
            raise
        except ValueError as exc:            # the sampler names the request: a usage error (exit 2)
            raise UsageError(str(exc)) from None


#: Waypoints up to which the path is sampled while it is certified. Both passes' memory is then held at
#: once: at 10⁷ waypoints `smooth --step` peaked at 2,463 MiB so (1,739 MiB one after the other), above
#: the 2 GB that 10⁷ waypoints must stay within; at 2·10⁶ it stays below 600 MiB.
EARLY_SAMPLING_MAX = 2_000_000


def _is_as_given(path, prep: Prepared) -> bool:
    """The certified ``path`` is the path through the prepared waypoints: same points, no breaks."""
    points = prep.waypoints.points
    return (path.closed == prep.closed and path.alpha == prep.alpha and len(path.breaks) == 0
            and (path.points is points or np.array_equal(path.points, points)))


def certify_and_sample(prep: Prepared, corners: str = "split", overlaps: str = "refine", obstacles=None,
                       clearance: float | None = None, **modes) -> tuple:
    """:func:`certify_path` and the samples of the certified path (``modes``: the keywords of
    :func:`toolpath.sampling.sample_path`): returns ``(cert, samples)``, ``samples()`` giving the
    :class:`~toolpath.sampling.Sampling` or raising what sampling raised, so that the caller reports the
    certificate first, as when the two run one after the other.

    Where the certified path is likely to be the path as given (no obstacles, no corner to split, at
    most :data:`EARLY_SAMPLING_MAX` waypoints), that path is sampled on a second thread while it is
    certified: numpy and the compiled kernels release the GIL, so on two cores the two run side by side.
    Those samples are used only when the certified path is that path (no refinement either); they are
    then the very numbers that sampling it afterwards gives (the same curve and code). Otherwise they
    are dropped and the certified path is sampled.
    """
    if obstacles is not None or len(prep.waypoints.points) > EARLY_SAMPLING_MAX:
        cert = certify_path(prep, corners, overlaps, obstacles, clearance)
        return cert, Samples(cert.path, modes, None)
    from toolpath.report import input_error
    from toolpath.rules import corner_violations
    try:
        found = corner_violations(prep.waypoints.points, prep.closed)   # handed on: found once
    except ValueError as exc:                    # digits the certification frame cannot hold
        raise input_error(exc, prep) from None
    if corners == "split" and len(found[0]):     # the path will be split: nothing to sample early
        cert = _certify(prep, corners, overlaps, found)
        return cert, Samples(cert.path, modes, None)
    from toolpath.path import Path
    early: dict = {}

    def run() -> None:
        try:
            early["sampling"] = sample_path(Path(prep.waypoints.points, prep.alpha, prep.closed), **modes)
        except BaseException as exc:             # handed to the caller if these samples are used
            early["error"] = exc

    worker = threading.Thread(target=run, name="toolpath-sampling", daemon=True)
    worker.start()
    try:
        cert = _certify(prep, corners, overlaps, found)
    except BaseException as exc:
        if not isinstance(exc, KeyboardInterrupt):   # an interrupt does not wait (a daemon thread)
            worker.join()
        raise
    worker.join()
    return cert, Samples(cert.path, modes, early if _is_as_given(cert.path, prep) else None)


def sample_pieces(curves: list[Curve], count: int | None = None, step: float | None = None,
                  per_segment: int = 16) -> list[tuple[np.ndarray, bool]]:
    """Sample every piece: ``count`` or ``step`` by arc length (:func:`toolpath.sampling.sample_path`);
    otherwise ``per_segment`` points per segment at uniform curve parameter (for pictures)."""
    if count is not None or step is not None:
        return sample_path(curves, count=count, step=step).pieces
    return [(c.sample_parameter(per_segment * c.n_segments + 1), c.closed) for c in curves]
