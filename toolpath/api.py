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
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from toolpath.errors import InputError, UsageError
from toolpath.waypoints import DEFAULT_MERGE_TOL, Waypoints

__all__ = ["Report", "Result", "check", "read", "smooth"]

CORNER_POLICIES = ("split", "error", "ignore")
OVERLAP_POLICIES = ("refine", "error", "ignore")
MOTIONS = ("lines", "arcs", "splines")
#: The source name of waypoints given as an array (it is what messages and the G-code header show).
ARRAY_SOURCE = "points"


# --- validation at the edge ------------------------------------------------------------------------

def _number(name: str, value: Any) -> float:
    """``value`` as a float, or a UsageError naming the parameter (bools and strings are not numbers)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.number)):
        raise UsageError(f"{name} must be a number, got {value!r}")
    return float(value)


def _positive(name: str, value: Any) -> float | None:
    if value is None:
        return None
    x = _number(name, value)
    if not (0 < x < math.inf):
        raise UsageError(f"{name} must be a positive finite number, got {value!r}")
    return x


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise UsageError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _choice(name: str, value: Any, choices: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise UsageError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def _waypoints(points: Any) -> Waypoints:
    """Waypoints from a list, an ndarray, anything with ``__array__`` or :class:`Waypoints` (as given,
    with their source and lines: what :func:`read` returns)."""
    if isinstance(points, Waypoints):
        return points
    if isinstance(points, (str, bytes, os.PathLike)):
        raise UsageError("points must be an (n, 2) or (n, 3) array of numbers, got a "
                         f"{type(points).__name__}; read a file with toolpath.read(path)")
    try:
        P = np.array(points, dtype=float)            # a copy: the caller's array is never changed
    except (TypeError, ValueError):
        raise UsageError("points must be an (n, 2) or (n, 3) array of numbers "
                         "(every point with the same number of coordinates)") from None
    if P.ndim != 2 or P.shape[1] not in (2, 3):
        raise UsageError(f"points must be (n, 2) or (n, 3), got shape {P.shape}")
    bad = ~np.isfinite(P)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise UsageError(f"points[{row}, {col}] is {P[row, col]}: every coordinate must be finite")
    return Waypoints(P, np.zeros(len(P), dtype=np.int64), ARRAY_SOURCE)


def _prepare(points, alpha, closed, merge_tol):
    from toolpath.pipeline import prepare
    wp = _waypoints(points)
    alpha = _number("alpha", alpha)
    if not 0.0 <= alpha <= 1.0:
        raise UsageError(f"alpha must lie in [0, 1], got {alpha:g}")
    closed = _flag("closed", closed)
    merge_tol = _number("merge_tol", merge_tol)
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
    clearance = _positive("clearance", clearance)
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


_FLAG = re.compile(r"--([a-z][a-z-]*)")
_FLAG_NAMES = {"arcs": "motion='arcs'", "splines": "motion='splines'"}


def _parameter_words(exc: UsageError) -> UsageError:
    """The message of a library error worded for the command line (``--safe-z``), worded with the
    façade's parameter names instead (``safe_z``)."""
    text = _FLAG.sub(lambda m: _FLAG_NAMES.get(m.group(1), m.group(1).replace("-", "_")), str(exc))
    return UsageError(text)


# --- results -------------------------------------------------------------------------------------

class Report(dict):
    """The certification report: the dict of ``toolpath check --json`` (DESIGN.md's stable keys).

    A plain ``dict`` (``json.dumps(report)`` works) with a short repr; ``str(report)`` is the summary
    ``toolpath check`` prints.

    Examples
    --------
    >>> import toolpath
    >>> rep = toolpath.check([[0, 0], [10, 0], [0, 1]])     # a 5.7 degree vertex at waypoint 1
    >>> rep.certified, rep["segments"], rep["corners"]["violations"]
    (False, 2, [{'waypoint': 1, 'line': None, 'angle_deg': 5.710593}])
    >>> rep
    Report(certified=False, waypoints=3, segments=2, pieces=1, corners=1, overlaps=0, ...)
    """

    @property
    def certified(self) -> bool:
        """Whether every rule of the paper's §3-5 (and the clearance, if asked for) holds."""
        return bool(self["certified"])

    def __repr__(self) -> str:
        return (f"Report(certified={self.get('certified')}, waypoints={self.get('waypoints')}, "
                f"segments={self.get('segments')}, pieces={self.get('pieces')}, "
                f"corners={len(self.get('corners', {}).get('violations', []))}, "
                f"overlaps={len(self.get('overlaps', {}).get('pairs', []))}, ...)")

    def __str__(self) -> str:
        from toolpath.report import summary_text
        return summary_text(self)


class Result:
    """What :func:`smooth` made: the certified curve, its samples and its report.

    Attributes
    ----------
    points : ndarray, shape (m, d)
        The samples of all pieces joined, as ``toolpath smooth`` writes them to CSV.
    pieces : list of ndarray
        The samples of each piece (pieces meet at exact-stop corners, sharing that point).
    bezier : list of ndarray, shape (segments, 4, d)
        Each piece's cubic Bézier control points (the paper's Eq. 2).
    curves : list of Curve
        Each piece as a :class:`~toolpath.curve.Curve`, to evaluate anywhere.
    report : Report
        The dict ``toolpath smooth --report`` writes.
    certified : bool
        ``report["certified"]``.
    length : float
        Arc length of the whole path.
    warnings : list of str
        What the command line would have warned about (merged duplicates, an uncertified curve).

    Examples
    --------
    >>> import toolpath
    >>> r = toolpath.smooth([[0, 0], [10, 0], [12, 4], [20, 6]], step=2.5)
    >>> r
    Result(certified=True, waypoints=4, pieces=1, samples=11, length=22.9997)
    >>> r.points[0].tolist(), r.points[-1].tolist()
    ([0.0, 0.0], [20.0, 6.0])
    >>> [b.shape for b in r.bezier]
    [(3, 4, 2)]
    """

    def __init__(self, prep, cert, sampling, report: dict, warnings: list, tolerance: float | None):
        self._prep, self._cert, self._sampling = prep, cert, sampling
        self._tolerance = tolerance
        self.report = Report(report)
        self.warnings = list(warnings)

    @property
    def points(self) -> np.ndarray:
        return self._sampling.points

    @property
    def pieces(self) -> list[np.ndarray]:
        return [p for p, _ in self._sampling.pieces]

    @property
    def bezier(self) -> list[np.ndarray]:
        return [c.bezier for c in self._cert.pieces]

    @property
    def curves(self) -> list:
        return list(self._cert.pieces)

    @property
    def certified(self) -> bool:
        return self.report.certified

    @property
    def length(self) -> float:
        return float(self._sampling.length)

    def __repr__(self) -> str:
        return (f"Result(certified={self.certified}, waypoints={self.report['waypoints']}, "
                f"pieces={self.report['pieces']}, samples={len(self.points)}, length={self.length:.6g})")

    def to_gcode(self, *, dialect: str = "linuxcnc", motion: str = "lines", tolerance: float | None = None,
                 units: str | None = None, decimals: int | None = None, feed: float | None = None,
                 plunge_feed: float | None = None, safe_z: float | None = None,
                 spindle: float | None = None, line_numbers: bool = False,
                 envelope: Sequence[Sequence[float]] | None = None, preamble: str | None = None,
                 postamble: str | None = None) -> str:
        """The G-code program of the certified curve: the text ``toolpath smooth -o part.nc`` writes.

        Parameters
        ----------
        dialect : {'linuxcnc', 'grbl', 'marlin', 'generic'}
        motion : {'lines', 'arcs', 'splines'}
            G1 lines, G2/G3 arcs (and G1) within ``tolerance``, or one exact G5 cubic per segment.
        tolerance : float, optional
            Largest distance of the tool from the curve; default the ``tolerance`` given to
            :func:`smooth`, else 0.01 mm (0.0004 in).
        units : {'mm', 'in'}, optional
            Program units (G21/G20); the waypoints are taken as mm unless read from G-code that says.
        decimals : int, optional
            Fixed decimals (default 4 in mm, 5 in inches).
        feed, plunge_feed, safe_z, spindle : float, optional
            Cutting feed and plunge feed (units/min), rapid height, spindle speed (RPM, M3/M5).
        line_numbers : bool
            Number the blocks N1, N2, ...
        envelope : sequence of (min, max), optional
            Machine travel per axis; a program leaving it raises NotCertifiedError.
        preamble, postamble : str, optional
            Lines inserted after the standard preamble / before the program end.

        Returns
        -------
        str
            The program.

        Raises
        ------
        ValueError
            A parameter out of range, naming it (``feed must be a positive number, got -1``).

        Examples
        --------
        >>> import toolpath
        >>> text = toolpath.smooth([[0, 0], [10, 0], [12, 4], [20, 6]]).to_gcode(feed=300)
        >>> [line for line in text.splitlines() if line.startswith("G1 X")]
        ['G1 X0.8029 Y-0.0201 F300.0000']
        """
        from toolpath.gcode import render_curves
        from toolpath.gcode.cli_glue import scale_curves
        from toolpath.gcode.dialects import DIALECT_NAMES
        from toolpath.gcode.writer import GcodeSettings
        from toolpath.report import certification_status
        _choice("dialect", dialect, DIALECT_NAMES)
        _choice("motion", motion, MOTIONS)
        if units is not None:
            _choice("units", units, ("mm", "in"))
        if decimals is not None and (isinstance(decimals, bool) or not isinstance(decimals, numbers.Integral)
                                     or not 0 <= decimals <= 17):
            raise UsageError(f"decimals must be an integer from 0 to 17, got {decimals!r}")
        for name, value in (("tolerance", tolerance), ("feed", feed), ("plunge_feed", plunge_feed),
                            ("spindle", spindle)):
            _positive(name, value)
        if safe_z is not None and not math.isfinite(_number("safe_z", safe_z)):
            raise UsageError(f"safe_z must be finite, got {safe_z!r}")
        _flag("line_numbers", line_numbers)
        for name, text in (("preamble", preamble), ("postamble", postamble)):
            if text is not None and not isinstance(text, str):
                raise UsageError(f"{name} must be text (str), got {type(text).__name__}")
        env = None
        if envelope is not None:
            try:
                env = tuple((float(a), float(b)) for a, b in envelope)
            except (TypeError, ValueError):
                env = ()
            if len(env) not in (2, 3) or not all(a < b and math.isfinite(a) and math.isfinite(b)
                                                 for a, b in env):
                raise UsageError(f"envelope must be 2 or 3 (min, max) pairs with min < max, got {envelope!r}")
        # The header and defaults exactly as toolpath.gcode.cli_glue.settings_from makes them.
        wp, prep = self._prep.waypoints, self._prep
        header = {"input": wp.source, "waypoints": len(wp), "pieces": len(self._cert.pieces),
                  "closed": prep.closed, "alpha": prep.alpha,
                  "certification": certification_status(self._cert)}
        units = units or wp.units or "mm"
        if wp.units is None:
            header["units_note"] = "input assumed in mm" if units == "mm" else "converted from mm input"
        elif units != wp.units:
            header["units_note"] = f"converted from {wp.units}"
        tolerance = self._tolerance if tolerance is None else tolerance
        if tolerance is None:
            tolerance = 0.01 if units == "mm" else 0.0004
            header["defaults"] = ["tolerance"]
        settings = GcodeSettings(dialect=dialect, units=units, decimals=decimals, feed=feed,
                                 plunge_feed=plunge_feed, safe_z=safe_z, line_numbers=bool(line_numbers),
                                 preamble=preamble, postamble=postamble, spindle=spindle,
                                 tolerance=float(tolerance), motion=motion, envelope=env, header=header)
        factor = {("mm", "in"): 1 / 25.4, ("in", "mm"): 25.4}.get((wp.units or "mm", units), 1.0)
        try:
            return render_curves(scale_curves(self._cert.pieces, factor), settings)
        except UsageError as exc:
            raise _parameter_words(exc) from None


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
    corners = _choice("corners", corners, CORNER_POLICIES)
    overlaps = _choice("overlaps", overlaps, OVERLAP_POLICIES)
    if sum(x is not None for x in (step, count, tolerance)) > 1:
        raise UsageError("step, count and tolerance exclude each other: give at most one")
    step, tolerance = _positive("step", step), _positive("tolerance", tolerance)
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
        raise _parameter_words(exc) from None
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
        _choice("format", format, INPUT_FORMATS)
    if columns is not None and not isinstance(columns, str):
        try:
            columns = ",".join(str(c) for c in columns)
        except TypeError:
            raise UsageError(f"columns must be names or indices, got {columns!r}") from None
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source):
        try:
            return read_waypoints(os.fspath(source), format, columns)
        except OSError as exc:
            raise InputError((exc.strerror or "cannot read it").lower(), os.fspath(source)) from None
    if not isinstance(source, str):
        raise UsageError(f"source must be a file name or text, got {type(source).__name__}")
    stream = TextStream(io.BytesIO(source.encode("utf-8", "surrogatepass")), "<text>")
    return _read(stream, format or detect_format("<text>", stream.head(1 << 16)), "<text>", columns, None)

