"""Delimited tables of waypoints: CSV (any common delimiter, header or not) and planner matrices.

OMPL's ``PathGeometric::printAsMatrix`` prints one state per row, whitespace separated, and a trailing
blank line; SE(3) states have 7 values (position, then quaternion), so by default the first 3 columns are
the position. The same reader serves both: the delimiter is found from the first data line.

The input comes as blocks of whole lines (``toolpath.io.TextStream``: one pass, a pipe works like a
file). Each block takes the fast path (``numpy.loadtxt``, in C); a block it rejects is searched line by
line to say exactly which line and column are wrong and why. The first row is a header only when none of
its fields is a number; a row mixing numbers and words there is refused (it is not clear which it is).
"""

from __future__ import annotations

import io
import re
import warnings

import numpy as np

from toolpath.errors import InputError, UsageError
from toolpath.io import count_lines
from toolpath.waypoints import Waypoints

__all__ = ["read_table"]

_DELIMITERS = ((";", "semicolon"), (",", "comma"), ("\t", "tab"))


def _delimiter_name(delimiter: str | None) -> str:
    return dict(_DELIMITERS).get(delimiter, "whitespace")


# What numpy's parser reads as a number: ASCII digits only (``\d`` would take "٣", which numpy refuses).
_NUMBER = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)", re.I)
_HEX = re.compile(r"[+-]?0[xX][0-9a-fA-F.]+(?:[pP][+-]?[0-9]+)?")
#: Longest column index read (digits): an index of 5,000 digits is out of range, not an internal error.
_MAX_INDEX_DIGITS = 9


def _is_number(field: str) -> bool:
    return _NUMBER.fullmatch(field.strip()) is not None


def _number_elsewhere(field: str) -> bool:
    """A field that is a number in a notation the reader does not take (Python's float() takes "1_0" and
    "٣", C's strtod "0x1p3"): as a header name it would silently drop a row the user meant as data."""
    field = field.strip()
    if _HEX.fullmatch(field):
        return True
    try:
        float(field)
    except ValueError:
        return False
    return True


def _show(field: str) -> str:
    return repr(field if len(field) <= 40 else field[:40] + "…")


def _split(line: str, delimiter: str | None) -> list[str]:
    body = line.split("#", 1)[0]
    return [f.strip() for f in body.split(delimiter)] if delimiter else body.split()


# A line that is blank or a comment (what numpy skips, and also blanks and comments after white space).
_GAP_LINE = re.compile(r"[^\S\n]*(?:#.*)?")
# In "\n" + block: the start of each blank or comment line.
_GAP_START = re.compile(r"\n[^\S\n]*(?=[#\n]|\Z)")


def _data_lines(text: str, first: int = 1):
    """(line number, line) for every line that is neither blank nor a comment."""
    for number, line in enumerate(text.split("\n"), start=first):
        if not _GAP_LINE.fullmatch(line):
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
        if re.fullmatch(r"[0-9]+", token):
            i = int(token) if len(token) <= _MAX_INDEX_DIGITS else width
            if i < width:
                return i
            raise UsageError(f"--columns: index {_show(token)[1:-1]} is out of range: {source} has {width} "
                             "columns (indices start at 0)")
        known = f"; the header names {', '.join(names)}" if names else "; the input has no header, use indices from 0"
        raise UsageError(f"--columns: no column named {token!r} in {source}{known}")

    t_index = index_of(time_column) if time_column else None
    if columns:
        picked = [index_of(tok) for tok in columns.split(",") if tok.strip()]
        if not 2 <= len(picked) <= 3 and time_column is None:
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
                what = "empty field" if not fields[i] else f"non-numeric field {_show(fields[i])}"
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
    numeric = [_is_number(f) for f in fields]
    words = [k for k, f in enumerate(fields) if f and not numeric[k]]
    if words and any(numeric):
        # "0,1O": a header would lose a waypoint, a data row has a typo; which one is not ours to guess.
        k = words[0]
        raise InputError(f"the first row mixes numbers and words: field {k + 1} {_show(fields[k])} is "
                         "not a number (a header row has no numbers)", source, first_no, k + 1)
    if words:
        hidden = next((k for k, f in enumerate(fields) if _number_elsewhere(f)), None)
        if hidden is not None:
            # "0x0,0x0" or "1_0,5": not a header a person writes, and read so the first waypoint is lost.
            raise InputError(f"the first row's field {hidden + 1} {_show(fields[hidden])} is a number in a "
                             "notation not read here (hexadecimal, digit separators, non-ASCII digits); "
                             "write plain decimal numbers, or words in a header row", source, first_no,
                             hidden + 1)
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


def _first_bad_line(lines: list[str], kwargs) -> int:
    """Index of the first line numpy cannot read: the shortest failing prefix, found by bisection."""
    lo, hi = 0, len(lines)          # the prefix of lo lines reads; that of hi lines fails
    while hi - lo > 1:
        mid = (lo + hi) // 2
        try:
            _load(lines[:mid], kwargs)
            lo = mid
        except ValueError:
            hi = mid
    return hi - 1


def _load(lines, kwargs) -> np.ndarray:
    with warnings.catch_warnings():          # "input contained no data": a block of comments is fine
        warnings.simplefilter("ignore")
        return np.loadtxt(lines, comments="#", ndmin=2, dtype=float, **kwargs)


def _blank_gaps(block: str):
    """The block with blank and comment lines emptied (numpy skips "" and "#…" but not "  #…" with a
    delimiter), and the 0-based index of each such line in the block."""
    text = "\n" + block
    first = _GAP_START.search(text)
    if first is None:
        return block, None
    gaps, bad, count, pos = [], False, 0, 0
    for m in _GAP_START.finditer(text, first.start()):
        if m.end() == len(text) == m.start() + 1:    # the "line" after the block's final newline
            break
        count += text.count("\n", pos, m.start())
        pos = m.start()
        gaps.append(count)
        bad |= m.end() > m.start() + 1
    if bad:
        lines = block.split("\n")
        for k in gaps:
            lines[k] = ""
        block = "\n".join(lines)
    return block, gaps


def read_table(text, source: str, columns: str | None = None,
               time_column: str | None = None) -> Waypoints:
    """Parse a CSV or whitespace matrix into :class:`Waypoints`.

    ``text`` is the whole input, or an iterator of blocks of whole lines (``TextStream.blocks``), read
    once: a huge input never exists whole as a Python string, and a pipe loses nothing.
    """
    if isinstance(text, str):
        text = text.lstrip("\ufeff")
        if "\r" in text:
            text = text.replace("\r\n", "\n").replace("\r", "\n")
        if "\x00" in text:
            raise InputError("binary data (NUL byte) where text was expected", source,
                             text[: text.index("\x00")].count("\n") + 1)
        blocks = iter([text])
    else:
        blocks = iter(text)
    # The head: blocks enough to hold the header and the first data row (one block, but for comments).
    head = ""
    for block in blocks:
        head += block
        if sum(1 for _ in zip(range(2), _data_lines(head))) == 2:
            break
    skip, delimiter, first_row, usecols, labels, t_index = _layout(head, source, columns, time_column)
    all_numeric = all(_is_number(f) for f in first_row)
    width = len(first_row)
    wanted = usecols + ([t_index] if t_index is not None else [])
    kwargs = dict(delimiter=delimiter, usecols=None if all_numeric else wanted)
    points, line_numbers = _Rows((len(usecols),), float), _Rows((), np.int64)
    times = _Rows((), float) if t_index is not None else None
    cut = 0
    for _ in range(skip):                     # the lines before the data (the header and above)
        cut = head.index("\n", cut) + 1
    first_line = skip
    for block in _chain(head[cut:], blocks):
        ends = count_lines(block)
        n_lines = ends + (not block.endswith("\n"))
        body, gaps = block, None
        try:
            data = _load(io.StringIO(body), kwargs)
        except ValueError:
            data = None
        if data is None or len(data) != n_lines:
            # Blank or comment lines in the block: where they are (for the rows' line numbers), and
            # emptied where numpy would not skip them ("  # note" with a delimiter).
            body, gaps = _blank_gaps(block)
            if data is None or body is not block:
                try:
                    data = _load(io.StringIO(body), kwargs)
                except ValueError:
                    lines = body.split("\n")
                    bad = _first_bad_line(lines, kwargs)
                    _refuse(lines, bad, first_line, delimiter, width if all_numeric else -1, wanted,
                            labels + ["time"], source)
        if not len(data):
            first_line += ends
            continue
        if all_numeric and data.shape[1] != width:       # the block is consistent, but not with the first
            lines = body.split("\n")
            bad = next(k for k, line in enumerate(lines) if not _GAP_LINE.fullmatch(line))
            _refuse(lines, bad, first_line, delimiter, width, wanted, labels + ["time"], source)
        if all_numeric and wanted != list(range(data.shape[1])):
            data = data[:, wanted]
        numbers = np.arange(first_line + 1, first_line + 1 + n_lines, dtype=np.int64)
        if gaps:
            numbers = np.delete(numbers, gaps)
        if len(numbers) != len(data):          # numpy skipped a line that is not blank nor a comment
            raise InputError("cannot tell which lines hold the rows (unusual blank characters?)",
                             source, first_line + 1)
        points.add(data[:, : len(usecols)])
        line_numbers.add(numbers)
        if times is not None:
            times.add(data[:, -1])
        first_line += ends
    if not line_numbers.n:
        raise InputError("no data rows", source)
    return Waypoints(points.result(), line_numbers.result(), source,
                     None if times is None else times.result(), tuple(labels))


class _Rows:
    """Rows appended block by block to one array that grows in place (``ndarray.resize``: ``realloc``,
    which moves a large array's pages rather than copying them): a list of blocks joined at the end
    held the input twice: 651 MB to read 10⁷ 3D waypoints (the points are 240 MB), 385 MB so."""

    GROWTH = 1.25                   # capacity overshoot at most a quarter (resize zeroes what it adds)

    def __init__(self, shape: tuple, dtype):
        self.data = np.zeros((0,) + shape, dtype=dtype)
        self.n = 0

    def add(self, rows: np.ndarray) -> None:
        need = self.n + len(rows)
        if need > len(self.data):
            grown = max(need, int(self.GROWTH * len(self.data)), 1024)
            self.data.resize((grown,) + self.data.shape[1:], refcheck=False)   # no view of it exists
        self.data[self.n:need] = rows
        self.n = need

    def result(self) -> np.ndarray:
        self.data.resize((self.n,) + self.data.shape[1:], refcheck=False)
        data, self.data = self.data, None
        return data


def _refuse(lines, bad, first_line, delimiter, width, wanted, labels, source):
    """Raise the InputError explaining block line ``bad`` (0-based), which numpy could not read."""
    row = [(first_line + 1 + bad, lines[bad])]
    _locate_problem(row, delimiter, width, wanted, labels, source)
    raise InputError("cannot read this row as numbers", source, row[0][0])


def _chain(first: str, rest):
    if first:
        yield first
    yield from rest
