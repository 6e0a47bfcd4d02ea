"""The library façade: :func:`smooth`, :func:`check` and :func:`read`, plain arrays in and out.

Everything here is keyword-only after the points, validated at the edge, and raises ``ValueError``
subclasses (:class:`~toolpath.errors.UsageError`, :class:`~toolpath.errors.InputError`) whose messages
name the *parameter* (``alpha must lie in [0, 1], got 2``); the command line words the same checks with
its flags (``--alpha``). The numbers are those of ``toolpath smooth`` / ``toolpath check`` on the same
waypoints and options: the façade calls the same pipeline (:mod:`toolpath.pipeline`), so
``smooth(read(f)).report`` is the JSON that ``toolpath smooth f --report`` writes.

Examples
--------
>>> import toolpath
>>> r = toolpath.smooth([[0, 0], [10, 0], [12, 4], [20, 6]], count=5)
>>> r.certified, r.points.shape
(True, (5, 2))
"""

from __future__ import annotations

import io
import math
import numbers
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from toolpath.arguments import (
    CORNER_POLICIES,
    OVERLAP_POLICIES,
    as_waypoints,
    choice,
    flag,
    number,
    parameter_words,
    positive,
)
from toolpath.errors import InputError, UsageError
from toolpath.results import Report, Result
from toolpath.waypoints import DEFAULT_MERGE_TOL, Waypoints

__all__ = ["Report", "Result", "check", "read", "smooth"]


def _prepare(points, alpha, closed, merge_tol):
    from toolpath.pipeline import prepare
    wp = as_waypoints(points)
    alpha = number("alpha", alpha)
    if not 0.0 <= alpha <= 1.0:
        raise UsageError(f"alpha must lie in [0, 1], got {alpha:g}")
    closed = flag("closed", closed)
    merge_tol = number("merge_tol", merge_tol)
    if not (0 <= merge_tol < math.inf):
        raise UsageError(f"merge_tol must be a finite number >= 0, got {merge_tol:g}")
    return prepare(wp, alpha, closed, merge_tol)


def _obstacles(obstacles, clearance):
    """(Obstacles, clearance) or (None, None); ``obstacles``: mesh file(s) or an Obstacles."""
    if obstacles is None and clearance is None:
        return None, None
    if obstacles is None:
        raise UsageError("clearance needs obstacles (mesh files to keep clear of)")
    if clearance is None:
        raise UsageError("obstacles need clearance (the distance to keep from them)")
    clearance = positive("clearance", clearance)
    from toolpath.obstacles import Obstacles, load_obstacles
    if isinstance(obstacles, Obstacles):
        return obstacles, clearance
    try:
        paths = [obstacles] if isinstance(obstacles, (str, os.PathLike)) else list(obstacles)
    except TypeError:
        paths = []
    if not paths or not all(isinstance(p, (str, os.PathLike)) for p in paths):
        raise UsageError("obstacles must be a mesh file name or a list of them")
    return load_obstacles(paths), clearance


# --- the façade ----------------------------------------------------------------------------------

def smooth(points: Any, *, alpha: float = 0.5, closed: bool = False, corners: str = "split",
           overlaps: str = "refine", step: float | None = None, count: int | None = None,
           tolerance: float | None = None, obstacles: Any = None, clearance: float | None = None,
           merge_tol: float = DEFAULT_MERGE_TOL) -> Result:
    """Smooth waypoints into a certified centripetal Catmull-Rom curve and sample it.

    What ``toolpath smooth`` does, with the same defaults: near-duplicate waypoints are merged, vertices
    of 60° or less split the path into pieces meeting at exact-stop corners, and edges whose bounding
    regions overlap are subdivided until the curve is certified (paper §3-5).

    Parameters
    ----------
    points : array_like, shape (n, 2) or (n, 3)
        The waypoints: a list, an ndarray, anything with ``__array__``, or what :func:`read` returns.
    alpha : float
        Knot exponent of Eq. 1 in [0, 1]: 0 uniform, 0.5 centripetal, 1 chordal.
    closed : bool
        The path is a loop (the curve wraps from the last waypoint to the first).
    corners : {'split', 'error', 'ignore'}
        A vertex of 60° or less: split there, raise NotCertifiedError, or go on uncertified.
    overlaps : {'refine', 'error', 'ignore'}
        Overlapping bounding regions: subdivide the edges, raise NotCertifiedError, or go on uncertified.
    step : float, optional
        Sample at this arc-length spacing from the start of every piece (its end included).
    count : int, optional
        Sample this many points (>= 2) at equal arc-length spacing over the whole path.
    tolerance : float, optional
        Sample a polyline within this distance of the curve (the default: 1e-3 of the waypoints'
        bounding-box diagonal); also the default tolerance of :meth:`Result.to_gcode`.
    obstacles : str or list of str, optional
        Mesh file(s) (STL, OBJ, PLY ...) the curve must stay ``clearance`` away from.
    clearance : float, optional
        Distance to keep from ``obstacles`` (both or neither).
    merge_tol : float
        Merge consecutive waypoints closer than this fraction of the bounding-box diagonal.

    Returns
    -------
    Result
        ``.points``, ``.pieces``, ``.bezier``, ``.curves``, ``.report``, ``.certified``, ``.to_gcode()``.

    Raises
    ------
    ValueError
        A bad parameter (UsageError, naming it) or bad waypoints (InputError: fewer than 2 distinct).
    NotCertifiedError
        A policy said ``'error'``, or nothing can repair the path (a polygon edge too close to an
        obstacle).

    Examples
    --------
    >>> import numpy as np, toolpath
    >>> r = toolpath.smooth(np.array([[0, 0], [10, 0], [12, 4], [20, 6]]), count=3)
    >>> r.points.round(3).tolist()
    [[0.0, 0.0], [10.799, 1.106], [20.0, 6.0]]
    >>> r.report["samples"], round(r.report["length"], 4)
    (3, 22.9997)
    >>> toolpath.smooth([[0, 0], [1, 0]], alpha=2)
    Traceback (most recent call last):
    ...
    toolpath.errors.UsageError: alpha must lie in [0, 1], got 2
    """
    from toolpath import pipeline
    from toolpath.report import make_report
    corners = choice("corners", corners, CORNER_POLICIES)
    overlaps = choice("overlaps", overlaps, OVERLAP_POLICIES)
    if sum(x is not None for x in (step, count, tolerance)) > 1:
        raise UsageError("step, count and tolerance exclude each other: give at most one")
    step, tolerance = positive("step", step), positive("tolerance", tolerance)
    if count is not None and (isinstance(count, (bool, np.bool_)) or
                              not isinstance(count, (numbers.Integral, np.integer)) or count < 2):
        raise UsageError(f"count must be an integer >= 2, got {count!r}")
    count = None if count is None else int(count)
    prep = _prepare(points, alpha, closed, merge_tol)
    obs, clearance = _obstacles(obstacles, clearance)
    try:
        cert, samples = pipeline.certify_and_sample(prep, corners, overlaps, obs, clearance, count=count,
                                                    step=step, tolerance=tolerance)
        sampling = samples()
    except UsageError as exc:
        raise parameter_words(exc) from None
    warnings = list(prep.warnings)
    if not cert.certified:
        warnings.append("the curve is not certified (" + "; ".join(cert.notes or ["a rule was ignored"])
                        + ")")
    elif cert.crossings_allowed:
        warnings.append(cert.notes[-1])
    report = make_report(cert, prep, length=sampling.length, samples=sampling.samples)
    return Result(prep, cert, sampling, report, warnings, tolerance)


def check(points: Any, *, alpha: float = 0.5, closed: bool = False, obstacles: Any = None,
          clearance: float | None = None, merge_tol: float = DEFAULT_MERGE_TOL) -> Report:
    """Certify the waypoints as given, repairing nothing: the report of ``toolpath check --json``.

    Parameters
    ----------
    points : array_like, shape (n, 2) or (n, 3)
        The waypoints (as for :func:`smooth`).
    alpha : float
        Knot exponent of Eq. 1 in [0, 1].
    closed : bool
        The path is a loop.
    obstacles : str or list of str, optional
        Mesh file(s) to check the clearance from (with ``clearance``).
    clearance : float, optional
        Required distance from ``obstacles``.
    merge_tol : float
        Merge consecutive waypoints closer than this fraction of the bounding-box diagonal.

    Returns
    -------
    Report
        A dict; ``report.certified`` tells whether every rule holds, the violations are listed with
        their waypoint indices.

    Raises
    ------
    ValueError
        A bad parameter, naming it, or bad waypoints.

    Examples
    --------
    >>> import toolpath
    >>> toolpath.check([[0, 0], [10, 0], [12, 4], [20, 6]]).certified
    True
    >>> [v["waypoint"] for v in toolpath.check([[0, 0], [10, 0], [0, 1]])["corners"]["violations"]]
    [1]
    """
    from toolpath import pipeline
    from toolpath.report import make_report
    prep = _prepare(points, alpha, closed, merge_tol)
    obs, clearance = _obstacles(obstacles, clearance)
    cert = pipeline.certify_as_given(prep)
    if obs is not None:                       # as the command line does: the curve as given
        from toolpath.clearance import check_clearance, clearance_summary
        cert.clearance = clearance_summary(cert, check_clearance([cert.curve], obs, clearance), obs)
    return Report(make_report(cert, prep))


def read(source: str | os.PathLike, *, format: str | None = None,
         columns: str | Sequence[str | int] | None = None) -> Waypoints:
    """Read waypoints from a file or from text: CSV, a planner's matrix, JSON or G-code.

    Parameters
    ----------
    source : str or path-like
        A file name (``'-'``: standard input), or the text itself when it holds a line break.
    format : {'csv', 'matrix', 'json', 'gcode'}, optional
        Default: from the extension, else from the content.
    columns : str or sequence, optional
        Coordinate columns by header name or 0-based index, e.g. ``'x,y'`` or ``[0, 1]``.

    Returns
    -------
    Waypoints
        ``.points`` (an ``(n, d)`` array; ``numpy.asarray`` works on the Waypoints too) with the input
        line of every point, which :func:`smooth` and :func:`check` name in their reports.

    Raises
    ------
    ValueError
        InputError naming the file (or ``<text>``) and line of bad data; UsageError for bad parameters.

    Examples
    --------
    >>> import toolpath
    >>> wp = toolpath.read("x,y\\n0,0\\n10,0\\n12,4\\n")
    >>> wp.points.tolist(), wp.lines.tolist()
    ([[0.0, 0.0], [10.0, 0.0], [12.0, 4.0]], [2, 3, 4])
    >>> toolpath.read("x,y\\n0,0\\n1,zero\\n")
    Traceback (most recent call last):
    ...
    toolpath.errors.InputError: <text>:3:2: non-numeric field 'zero' in column 2 (y)
    """
    from toolpath.io import INPUT_FORMATS, TextStream, _read, detect_format, read_waypoints
    if format is not None:
        choice("format", format, INPUT_FORMATS)
    if columns is not None and not isinstance(columns, str):
        try:
            columns = ",".join(str(c) for c in columns)
        except TypeError:
            raise UsageError(f"columns must be names or indices, got {columns!r}") from None
    if isinstance(source, str) and not source.strip():
        raise UsageError("source must be a file name or text, got an empty string")
    try:
        if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source):
            try:
                return read_waypoints(os.fspath(source), format, columns)
            except OSError as exc:
                raise InputError((exc.strerror or "cannot read it").lower(), os.fspath(source)) from None
        if not isinstance(source, str):
            raise UsageError(f"source must be a file name or text, got {type(source).__name__}")
        stream = TextStream(io.BytesIO(source.encode("utf-8", "surrogatepass")), "<text>")
        return _read(stream, format or detect_format("<text>", stream.head(1 << 16)), "<text>", columns, None)
    except UsageError as exc:                # the readers word their options as flags (--columns)
        raise parameter_words(exc) from None
