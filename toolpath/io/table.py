"""Delimited tables of waypoints: CSV (any common delimiter, header or not) and planner matrices.

OMPL's ``PathGeometric::printAsMatrix`` prints one state per row, whitespace separated, and a trailing
blank line; SE(3) states have 7 values (position, then quaternion), so by default the first 3 columns are
the position. The same reader serves both: the delimiter is found from the first data line.

Good input takes the fast path (``numpy.loadtxt``, in C); anything it rejects is re-read line by line
to say exactly which line and column are wrong and why.
"""

from __future__ import annotations

import re

import numpy as np

from toolpath.errors import InputError, UsageError
from toolpath.waypoints import Waypoints

_DELIMITERS = ((";", "semicolon"), (",", "comma"), ("\t", "tab"))


def _delimiter_name(delimiter: str | None) -> str:
    return dict(_DELIMITERS).get(delimiter, "whitespace")


def _is_number(field: str) -> bool:
    try:
        float(field)
        return True
    except ValueError:
        return False


def _split(line: str, delimiter: str | None) -> list[str]:
    body = line.split("#", 1)[0]
    return [f.strip() for f in body.split(delimiter)] if delimiter else body.split()


def _data_lines(text: str):
    """(line number, line) for every line that is neither blank nor a comment."""
    for number, line in enumerate(text.split("\n"), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            yield number, line


def _choose_columns(names: list[str] | None, first_row: list[str], columns: str | None,
                    time_column: str | None, source: str) -> tuple[list[int], list[str], int | None]:
    """Indices and names of the coordinate columns, and the index of the time column (or None)."""
    width = len(first_row)
    lowered = [n.lower() for n in names] if names else None

    def index_of(token: str) -> int:
        token = token.strip()
        if lowered is not None and token.lower() in lowered:
            return lowered.index(token.lower())
        if re.fullmatch(r"\d+", token):
            i = int(token)
            if i < width:
                return i
            raise UsageError(f"--columns: index {i} is out of range: {source} has {width} columns "
                             "(indices start at 0)")
        known = f"; the header names {', '.join(names)}" if names else "; the input has no header, use indices from 0"
        raise UsageError(f"--columns: no column named {token!r} in {source}{known}")

    t_index = index_of(time_column) if time_column else None
    if columns:
        picked = [index_of(tok) for tok in columns.split(",") if tok.strip()]
        if not 1 <= len(picked) <= 3 and time_column is None:
            raise UsageError("--columns takes 2 or 3 columns (x,y or x,y,z)")
    elif lowered is not None and "x" in lowered and "y" in lowered:
        picked = [lowered.index("x"), lowered.index("y")] + ([lowered.index("z")] if "z" in lowered else [])
    else:
        numeric = [i for i, f in enumerate(first_row) if _is_number(f) and i != t_index]
        picked = numeric[:3]
        if len(picked) < 2:
            raise InputError(f"need at least 2 numeric columns, found {len(picked)}", source)
    if t_index is not None and t_index in picked:
        raise UsageError("--time-column names one of the coordinate columns")
    labels = [names[i] if names else "xyz"[k] if k < 3 else f"column {i}" for k, i in enumerate(picked)]
    return picked, labels, t_index


def _locate_problem(rows, delimiter, width, usecols, labels, source):
    """Slow path: find the first line that is wrong and raise an InputError saying why."""
    for number, line in rows:
        fields = _split(line, delimiter)
        if len(fields) != width and not (len(fields) > max(usecols) and width == -1):
            raise InputError(f"ragged row: {len(fields)} fields where the first data row has {width} "
                             f"({_delimiter_name(delimiter)}-separated)", source, number)
        for k, i in enumerate(usecols):
            if i >= len(fields):
                raise InputError(f"missing column {i + 1}", source, number)
            if not _is_number(fields[i]):
                shown = fields[i] if len(fields[i]) <= 40 else fields[i][:40] + "…"
                what = "empty field" if not fields[i] else f"non-numeric field {shown!r}"
                raise InputError(f"{what} in column {i + 1} ({labels[k]})", source, number, i + 1)


def _layout(text: str, source: str, columns, time_column):
    """From the head of the text: lines before the data, delimiter, chosen columns, labels."""
    rows = _data_lines(text)
    try:
        first_no, first = next(rows)
    except StopIteration:
        raise InputError("empty input: no data lines", source) from None
    delimiter = next((d for d, _ in _DELIMITERS if d in first.split("#", 1)[0]), None)
    fields = _split(first, delimiter)
    names, data_no, data_line = None, first_no, first
    if not all(_is_number(f) for f in fields if f):
        names = fields
        try:
            data_no, data_line = next(rows)
        except StopIteration:
            raise InputError("header only: no data rows", source, first_no) from None
        data_delim = next((d for d, _ in _DELIMITERS if d in data_line.split("#", 1)[0]), None)
        if data_delim != delimiter:
            raise InputError("the header and the first data row use different delimiters", source,
                             data_no)
    first_row = _split(data_line, delimiter)
    if names is not None and len(names) != len(first_row):
        raise InputError(f"ragged row: {len(first_row)} fields where the header has {len(names)}",
                         source, data_no)
    usecols, labels, t_index = _choose_columns(names, first_row, columns, time_column, source)
    skip = first_no if names is not None else 0       # physical lines up to and including the header
    return skip, delimiter, first_row, usecols, labels, t_index


_INTERIOR_GAP = re.compile(r"\n[ \t]*(?:#|\n)")


def read_table(text: str, source: str, columns: str | None = None,
               time_column: str | None = None, path: str | None = None) -> Waypoints:
    """Parse a CSV or whitespace matrix into :class:`Waypoints`.

    ``text`` is the whole input, or, when ``path`` names the file, at least its head: the body is then
    streamed from the file by numpy, so that huge inputs never exist as Python strings.
    """
    text = text.lstrip("\ufeff")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    if "\x00" in text:
        raise InputError("binary data (NUL byte) where text was expected", source,
                         text[: text.index("\x00")].count("\n") + 1)
    skip, delimiter, first_row, usecols, labels, t_index = _layout(text, source, columns, time_column)
    all_numeric = all(_is_number(f) for f in first_row)
    width = len(first_row)
    wanted = usecols + ([t_index] if t_index is not None else [])
    body = None if path else text.split("\n")[skip:]
    try:
        data = np.loadtxt(path if path else body, delimiter=delimiter, comments="#",
                          skiprows=skip if path else 0, usecols=None if all_numeric else wanted,
                          ndmin=2, dtype=float, encoding="utf-8-sig")
    except (ValueError, UnicodeDecodeError) as exc:
        if path:
            from toolpath.io import read_text
            text = read_text(path).replace("\r\n", "\n").replace("\r", "\n")
        rows = [(n, line) for n, line in _data_lines(text) if n > skip]
        _locate_problem(rows, delimiter, width if all_numeric else -1, wanted, labels + ["time"], source)
        raise InputError(f"could not read the table: {exc}", source) from None
    if all_numeric and wanted != list(range(data.shape[1])):
        data = data[:, wanted]
    lines = _row_lines(text if not path else None, path, skip, len(data))
    times = data[:, -1].copy() if t_index is not None else None
    return Waypoints(np.ascontiguousarray(data[:, : len(usecols)]), lines, source, times, tuple(labels))


_GAP_BYTES = re.compile(rb"\n[ \t\r]*(?:#|\n)")


def _file_has_gaps(path: str, skip: int) -> bool:
    """Whether the body of the file has a blank or comment line before its last data line."""
    with open(path, "rb") as fh:
        for _ in range(skip):
            fh.readline()
        carry, pending = b"\n", False
        while chunk := fh.read(1 << 24):
            if pending and chunk.strip():
                return True
            buf = carry + chunk
            m = _GAP_BYTES.search(buf)
            if m and buf[m.end():].strip():
                return True
            pending = pending or m is not None
            carry = buf[-256:]
    return False


def _row_lines(text, path, skip, count) -> np.ndarray:
    """Input line of every data row; cheap when the body has no interior blank or comment lines."""
    if path is not None:
        if not _file_has_gaps(path, skip):
            return np.arange(skip + 1, skip + 1 + count, dtype=np.int64)
        with open(path, "r", encoding="utf-8-sig", newline=None) as fh:
            text = fh.read()
    rows = [n for n, _ in _data_lines(text) if n > skip]
    return np.array(rows[:count], dtype=np.int64)
