"""JSON waypoints: a list of points, or ``{"waypoints": [...]}``.

A point is a list of 2–3 numbers or an object with ``x``, ``y`` (and ``z``; a time key with
``--time-column``). The line of every point is found by a token scan, so that errors and reports can name it.

Hostile documents are refused with the line where it is known: numbers beyond the range of a double
(``1e400``, an integer of 5,000 digits: Python would refuse to convert it, or make it infinite), NaN and
Infinity, and nesting too deep for Python's parser (about 1,000 levels; the line named is where it passes
:data:`MAX_DEPTH`).
"""

from __future__ import annotations

import itertools
import json
import math
import re
import warnings

import numpy as np

from toolpath.errors import InputError, UsageError
from toolpath.waypoints import Waypoints

__all__ = ["MAX_DEPTH", "read_json"]

_TOKENS = re.compile(r'"(?:\\.|[^"\\])*"|[\[\]{}]|\n')
#: Deepest nesting read: waypoints need 3 levels ({"waypoints": [[x, y]]}); Python's parser recurses.
MAX_DEPTH = 64


def _depth_line(text: str, limit: int) -> int | None:
    """Line where the nesting first passes ``limit`` levels (strings skipped), or None."""
    depth, line = 0, 1
    for m in _TOKENS.finditer(text):
        tok = m.group()
        if tok == "\n":
            line += 1
        elif tok in "[{":
            depth += 1
            if depth > limit:
                return line
        elif tok in "]}":
            depth -= 1
    return None


def _fast_lists(items: list) -> np.ndarray | None:
    """The points when every one is a list of 2–3 finite numbers, all of one length (numpy converts
    them in C); None otherwise, and the point-by-point loop says what is wrong where."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arr = np.array(items, dtype=float)
    except (ValueError, TypeError, OverflowError):
        return None
    if arr.ndim != 2 or not 2 <= arr.shape[1] <= 3 or not np.isfinite(arr).all():
        return None
    # numpy also converts true, null and "1.5": only numbers (all floats, see parse_int) pass.
    return arr if set(map(type, itertools.chain.from_iterable(items))) == {float} else None


def _describe(value) -> str:
    """A JSON value in a message, short and without recursion (a list may be nested 900 deep)."""
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, str):
        return json.dumps(value if len(value) <= 30 else value[:30] + "…")
    return json.dumps(value)


def _element_lines(text: str, key: str | None) -> list[int]:
    """1-based line where each element of the waypoint list starts."""
    lines, depth, line, target, pending_key = [], 0, 1, None, False
    for m in _TOKENS.finditer(text):
        tok = m.group()
        if tok == "\n":
            line += 1
        elif tok[0] == '"':
            pending_key = key is not None and depth == 1 and tok[1:-1] == key
        elif tok in "[{":
            if target is None and ((key is None and depth == 0 and tok == "[") or
                                   (pending_key and tok == "[")):
                target = depth + 1
            elif target is not None and depth == target:
                lines.append(line)
            depth += 1
            pending_key = False
        else:
            depth -= 1
            if target is not None and depth < target:
                break
    return lines


class _DuplicateKey(Exception):
    pass


def _unique_keys(pairs):
    """An object's dict, refusing a repeated key: Python keeps the last silently ({"x": 0, "x": 5})."""
    doc = dict(pairs)
    if len(doc) != len(pairs):
        seen = set()
        raise _DuplicateKey(next(k for k, _ in pairs if k in seen or seen.add(k)))
    return doc


def _indices(names: list[str], length: int) -> list[int]:
    """``--columns`` for a list of lists: plain indices from 0 (no "-1" counting from the end, no "٣")."""
    if not all(re.fullmatch(r"[0-9]{1,9}", c) and int(c) < length for c in names):
        raise UsageError("--columns for a JSON list of lists takes indices from 0 within the point's "
                         f"length ({length})")
    return [int(c) for c in names]


def _number(value, source, line, what):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{what} is {_describe(value)}, not a number", source, line)
    if math.isnan(value):
        raise InputError(f"{what} is NaN, not a finite number", source, line)
    if not math.isfinite(value):
        raise InputError(f"{what} is infinite (Infinity, or a number beyond ±1.8e308)", source, line)
    return float(value)


def read_json(text: str, source: str, columns: str | None = None,
              time_column: str | None = None) -> Waypoints:
    text = text.lstrip("\ufeff")
    if not text.strip():
        raise InputError("empty input", source)
    try:
        # Integers as floats (float() in C, no Python call): a coordinate needs no exactness, int()
        # refuses 4,300 digits or more, and beyond ±1.8e308 both kinds become inf, refused below.
        doc = json.loads(text, parse_int=float, object_pairs_hook=_unique_keys)
    except _DuplicateKey as exc:
        raise InputError(f"the key {_describe(exc.args[0])} appears twice in one object (which one is "
                         "meant?)", source) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg}", source, exc.lineno, exc.colno) from None
    except RecursionError:
        raise InputError(f"nested too deeply (deeper than {MAX_DEPTH} levels here)", source,
                         _depth_line(text, MAX_DEPTH)) from None
    key = None
    if isinstance(doc, dict):
        keys = [k for k in ("waypoints", "points") if k in doc]
        if not keys:
            raise InputError('a JSON object must hold the list of points under "waypoints"', source, 1)
        if len(keys) > 1:
            raise InputError('the object has both "waypoints" and "points" (which one is meant?)', source, 1)
        key = keys[0]
        items = doc[key]
    else:
        items = doc
    if not isinstance(items, list):
        raise InputError("the waypoints must be a JSON list", source, 1)
    if not items:
        raise InputError("empty list of waypoints", source, 1)
    # One line (as json.dumps writes): every point is on line 1, no need to scan for them.
    lines = [1] * len(items) if "\n" not in text.rstrip() else _element_lines(text, key)
    if len(lines) != len(items):          # elements that are not containers: no positions known
        lines = [0] * len(items)
    if columns is None and time_column is None:
        fast = _fast_lists(items)
        if fast is not None:
            return Waypoints(fast, np.array(lines, dtype=np.int64), source, None,
                             ("x", "y", "z")[: fast.shape[1]])
    names = [c.strip() for c in columns.split(",") if c.strip()] if columns else None
    if names is not None and time_column is None and not 2 <= len(names) <= 3:
        raise UsageError("--columns takes 2 or 3 columns (x,y or x,y,z)")
    if time_column is not None and time_column in (names or ("x", "y", "z")):
        raise UsageError("--time-column names one of the coordinate columns")
    rows, times = [], []
    for k, item in enumerate(items):
        line = lines[k] or None
        if isinstance(item, dict):
            keys = names or [c for c in ("x", "y", "z") if c in item]
            if not names and not {"x", "y"} <= set(item):
                raise InputError('a point object needs "x" and "y"', source, line)
            missing = [c for c in keys if c not in item]
            if missing:
                raise InputError(f'point has no "{missing[0]}"', source, line)
            rows.append([_number(item[c], source, line, f'"{c}"') for c in keys])
            if time_column:
                if time_column not in item:
                    raise InputError(f'point has no time "{time_column}"', source, line)
                times.append(_number(item[time_column], source, line, f'"{time_column}"'))
        elif isinstance(item, list):
            if names:
                picked = [item[i] for i in _indices(names, len(item))]
            else:
                picked = item
            if not 2 <= len(picked) <= 3:
                raise InputError(f"a point needs 2 or 3 coordinates, this one has {len(picked)}",
                                 source, line)
            rows.append([_number(v, source, line, f"coordinate {i + 1}") for i, v in enumerate(picked)])
            if time_column:
                raise UsageError("--time-column with JSON needs points as objects with a time key")
        else:
            raise InputError(f"a point must be a list or an object, not {_describe(item)}",
                             source, line)
        if len(rows[-1]) != len(rows[0]):
            raise InputError(f"point has {len(rows[-1])} coordinates where the first has {len(rows[0])}",
                             source, line)
    labels = tuple(names or ("x", "y", "z")[: len(rows[0])])
    return Waypoints(np.array(rows, dtype=float), np.array(lines, dtype=np.int64), source,
                     np.array(times) if time_column else None, labels)
