"""The façade's arguments checked at the edge: numbers, flags, choices and waypoints.

Every check raises :class:`~toolpath.errors.UsageError` (a ``ValueError``) whose message names the
*parameter* (``alpha must lie in [0, 1], got 2``); messages of the library's own checks, worded for the
command line (``--safe-z``), are reworded with the parameter names by :func:`parameter_words`.
"""

from __future__ import annotations

import math
import numbers
import os
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from toolpath.errors import UsageError
from toolpath.waypoints import Waypoints

__all__ = ["ARRAY_SOURCE", "CORNER_POLICIES", "MOTIONS", "OVERLAP_POLICIES", "as_waypoints", "choice",
           "flag", "number", "parameter_words", "positive"]

CORNER_POLICIES = ("split", "error", "ignore")
OVERLAP_POLICIES = ("refine", "error", "ignore")
MOTIONS = ("lines", "arcs", "splines")
#: The source name of waypoints given as an array (it is what messages and the G-code header show).
ARRAY_SOURCE = "points"


# --- validation at the edge ------------------------------------------------------------------------

def number(name: str, value: Any) -> float:
    """``value`` as a float, or a UsageError naming the parameter (bools and strings are not numbers)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.number)):
        raise UsageError(f"{name} must be a number, got {value!r}")
    return float(value)


def positive(name: str, value: Any) -> float | None:
    if value is None:
        return None
    x = number(name, value)
    if not (0 < x < math.inf):
        raise UsageError(f"{name} must be a positive finite number, got {value!r}")
    return x


def flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise UsageError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def choice(name: str, value: Any, choices: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise UsageError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def as_waypoints(points: Any) -> Waypoints:
    """Waypoints from a list, an ndarray, anything with ``__array__`` or :class:`Waypoints` (as given,
    with their source and lines: what :func:`read` returns).

    Examples
    --------
    >>> as_waypoints([[0, 0], [1, 2]]).points.tolist()
    [[0.0, 0.0], [1.0, 2.0]]
    >>> as_waypoints([[0, 0], [1, None]])
    Traceback (most recent call last):
    ...
    toolpath.errors.UsageError: points[1, 1] is None: every coordinate must be a finite number
    """
    if isinstance(points, Waypoints):
        _check_points(points.points, points.points)
        return points
    if isinstance(points, (str, bytes, os.PathLike)):
        raise UsageError("points must be an (n, 2) or (n, 3) array of numbers, got a "
                         f"{type(points).__name__}; read a file with toolpath.read(path)")
    try:
        raw = np.asarray(points)
    except (TypeError, ValueError):
        raw = None
    if raw is not None and raw.dtype.kind not in "biufO":     # text, complex numbers, dates: not coordinates
        what = {"c": "complex numbers", "U": "text", "S": "text"}.get(raw.dtype.kind, "other values")
        raise UsageError(f"points must be an (n, 2) or (n, 3) array of numbers, got {what}")
    try:
        P = np.array(raw, dtype=float)               # a copy: the caller's array is never changed
    except (TypeError, ValueError):
        raw = None
    if raw is None:
        raise UsageError("points must be an (n, 2) or (n, 3) array of numbers "
                         "(every point with the same number of coordinates)")
    _check_points(P, raw)
    return Waypoints(P, np.zeros(len(P), dtype=np.int64), ARRAY_SOURCE)


def _check_points(P: np.ndarray, raw: np.ndarray) -> None:
    """Shape (n, 2) or (n, 3), every coordinate finite (``raw``: as given, to name a non-number)."""
    if P.ndim != 2 or P.shape[1] not in (2, 3):
        raise UsageError(f"points must be (n, 2) or (n, 3), got shape {P.shape}")
    bad = ~np.isfinite(P)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        given = raw[row, col]
        what = repr(given) if raw.dtype.kind == "O" and not isinstance(given, numbers.Real) else P[row, col]
        raise UsageError(f"points[{row}, {col}] is {what}: every coordinate must be a finite number")


_FLAG = re.compile(r"(?<![\w-])--([a-z][a-z-]*)")
_FLAG_NAMES = {"arcs": "motion='arcs'", "splines": "motion='splines'"}


def parameter_words(exc: UsageError) -> UsageError:
    """The message of a library error worded for the command line (``--safe-z``), worded with the
    façade's parameter names instead (``safe_z``)."""
    text = _FLAG.sub(lambda m: _FLAG_NAMES.get(m.group(1), m.group(1).replace("-", "_")), str(exc))
    return UsageError(text)
