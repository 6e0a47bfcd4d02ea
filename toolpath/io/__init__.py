"""Readers and writers. ``read_waypoints`` picks the reader from the extension or the content.

Every input is read ONCE, front to back, from one stream: a regular file, standard input, a FIFO or a
``<(...)`` process substitution all work the same way (nothing is reopened or sought, so a pipe loses no
rows). :class:`TextStream` decodes it as UTF-8 in blocks of whole lines and refuses, with file and line,
what cannot be text (a NUL byte, bytes that are not UTF-8) or a line longer than a reader allows, as soon
as the first such block arrives: ``/dev/zero`` or ``/dev/urandom`` end after one block, in bounded memory.
"""

from __future__ import annotations

import codecs
import io
import os
import re
import sys

import numpy as np

from toolpath.errors import InputError, UsageError
from toolpath.waypoints import Waypoints

__all__ = ["FORMATS_BY_EXTENSION", "INPUT_FORMATS", "MAX_JSON_BYTES", "MAX_TABLE_LINE", "TextStream", "count_lines",
           "detect_format", "open_input", "read_text", "read_waypoints", "source_name"]

FORMATS_BY_EXTENSION = {
    ".csv": "csv", ".txt": "csv", ".tsv": "csv", ".dat": "csv", ".json": "json",
    ".nc": "gcode", ".ngc": "gcode", ".gcode": "gcode", ".tap": "gcode",
}
INPUT_FORMATS = ("csv", "matrix", "json", "gcode")

#: Longest line a table accepts (characters): far beyond any row of numbers, small enough to hold.
MAX_TABLE_LINE = 1 << 20
#: Longest JSON input (bytes, decoded): a JSON document is parsed whole, as Python objects of about ten
#: times its size; larger paths belong in CSV, which is streamed.
MAX_JSON_BYTES = 32 << 20

_GCODE_HINT = re.compile(r"^\s*(?:N\d+\s*)?[Gg]0*[0-3](?!\d)", re.M)
_CHUNK = 1 << 20


def count_lines(text: str) -> int:
    """Number of ``\\n`` in ``text``: on its UTF-8 bytes with numpy, 6x faster than ``str.count``."""
    data = text.encode("utf-8", "surrogatepass")
    return int(np.count_nonzero(np.frombuffer(data, np.uint8) == 10))


def source_name(path: str) -> str:
    return "<stdin>" if path == "-" else path


class TextStream:
    """One pass over an input as UTF-8 text in blocks of whole lines, with line ends made ``\\n``.

    ``line`` is the number of lines handed out so far, so a reader's block-relative line numbers become
    the input's. Nothing is ever read twice: the head kept for format detection is handed out first.
    """

    def __init__(self, raw, source: str):
        self.raw = raw
        self.source = source
        self.line = 0                 # lines (``\n``) in the blocks handed out so far
        self._decoder = io.IncrementalNewlineDecoder(codecs.getincrementaldecoder("utf-8-sig")(), True)
        self._pending = ""            # decoded text not handed out yet (whole lines, then a partial one)
        self._eof = False
        self._bytes = 0               # bytes read from the input

    # -- raw side ------------------------------------------------------------------------------
    def _fill(self) -> bool:
        """Read and decode one more chunk into ``_pending``; False at the end of the input."""
        if self._eof:
            return False
        data = self.raw.read(_CHUNK)
        self._eof = not data
        self._bytes += len(data)
        try:
            text = self._decoder.decode(data, final=self._eof)
        except UnicodeDecodeError as exc:
            bad = exc.object[exc.start] if exc.start < len(exc.object) else 0
            before = exc.object[: exc.start]
            ends = before.count(b"\n") or before.count(b"\r")
            line = self.line + self._pending.count("\n") + ends + 1
            raise InputError(f"not UTF-8 text (byte 0x{bad:02x})", self.source, line) from None
        nul = text.find("\x00")
        if nul >= 0:
            line = self.line + self._pending.count("\n") + text.count("\n", 0, nul) + 1
            raise InputError("binary data (NUL byte) where text was expected", self.source, line)
        self._pending += text
        return not self._eof or bool(text)

    def head(self, size: int = _CHUNK) -> str:
        """At least ``size`` characters of the start (all of a shorter input), for format detection."""
        while len(self._pending) < size and self._fill():
            pass
        return self._pending

    # -- text side -----------------------------------------------------------------------------
    def blocks(self, max_line: int | None = None):
        """Blocks of whole lines (the last may lack its ``\\n``), each about a chunk long or more.

        With ``max_line``, a line longer than that many characters is refused as soon as it is seen,
        so that one endless line is never held whole.
        """
        if max_line is not None:
            self._check_lines(self._pending, max_line)        # the head, read before this was called
        while True:
            while not self._eof and (len(self._pending) < _CHUNK or "\n" not in self._pending):
                old = len(self._pending)
                self._fill()
                if max_line is not None:                       # from the line the new text extends
                    self._check_lines(self._pending, max_line, self._pending.rfind("\n", 0, old) + 1)
            if self._eof:
                block, self._pending = self._pending, ""
            else:
                cut = self._pending.rfind("\n") + 1
                block, self._pending = self._pending[:cut], self._pending[cut:]
            if not block:
                return
            yield block
            self.line += count_lines(block)

    def _check_lines(self, text: str, max_line: int, start: int = 0) -> None:
        """Refuse a line longer than ``max_line`` that starts at or after ``start``: any such line covers
        a whole window of half that width without a ``\\n``, so a few ``find`` calls per block screen
        it, exactly."""
        half = max(1, max_line // 2)
        for a in range(start, len(text), half):
            if text.find("\n", a, a + half) >= 0:
                continue
            begin = text.rfind("\n", 0, a) + 1
            end = text.find("\n", a)
            if end < 0:
                end = len(text)
                if end - begin <= max_line:
                    return                        # the last line, unfinished or not: not too long yet
            if end - begin > max_line:
                line = self.line + text.count("\n", 0, begin) + 1
                raise InputError(f"line longer than {max_line:,} characters", self.source, line)

    def read_all(self, max_chars: int | None = None, what: str = "input") -> str:
        """The rest of the input as one string (refused as soon as it passes ``max_chars``)."""
        parts, total = [], 0
        while True:
            if self._pending:
                total += len(self._pending)
                parts.append(self._pending)
                self._pending = ""
                if max_chars is not None and total > max_chars:
                    raise InputError(f"{what} larger than {max_chars >> 20} MiB; give a path this long "
                                     "as CSV, which is read in blocks", self.source)
            if not self._fill():
                return "".join(parts)


def open_input(path: str):
    """The binary stream of ``path`` (``-``: standard input), opened once."""
    source = source_name(path)
    if path == "-":
        if sys.stdin is None:                 # started with stdin closed (``<&-``)
            raise UsageError("- (standard input) is closed; give a file name")
        return sys.stdin.buffer
    try:
        return open(path, "rb", buffering=0)
    except FileNotFoundError:
        raise UsageError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{source}: is a directory, not a file") from None
    except PermissionError:
        raise UsageError(f"{source}: permission denied") from None
    except OSError as exc:
        raise UsageError(f"{source}: cannot be read ({exc.strerror or 'error'})") from None


def read_text(path: str) -> str:
    """The whole input as text (UTF-8, BOM allowed, line ends made ``\\n``); ``-`` is standard input."""
    fh = open_input(path)
    try:
        return TextStream(fh, source_name(path)).read_all()
    finally:
        if path != "-":
            fh.close()


def detect_format(path: str, text: str) -> str:
    ext = os.path.splitext(path)[1].lower() if path != "-" else ""
    if ext in FORMATS_BY_EXTENSION:
        return FORMATS_BY_EXTENSION[ext]
    head = text.lstrip("\ufeff \t\r\n")[:1]
    if head in "[{" and head:
        return "json"
    if _GCODE_HINT.search(text[:20000]):
        return "gcode"
    return "csv"


def read_waypoints(path: str, fmt: str | None = None, columns: str | None = None,
                   time_column: str | None = None) -> Waypoints:
    """Read waypoints from ``path`` (``-``: stdin) in ``fmt`` (None: inferred), in one pass.

    :func:`toolpath.read` does the same and also reads text.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "path.csv")
    >>> with open(path, "w") as f:
    ...     _ = f.write("x,y\\n0,0\\n3,4\\n")
    >>> wp = read_waypoints(path)
    >>> wp.points.tolist(), wp.lines.tolist()
    ([[0.0, 0.0], [3.0, 4.0]], [2, 3])
    """
    if fmt is not None and fmt not in INPUT_FORMATS:
        raise UsageError(f"unknown input format {fmt!r}; choose one of {', '.join(INPUT_FORMATS)}")
    source = source_name(path)
    fh = open_input(path)
    try:
        stream = TextStream(fh, source)
        try:
            fmt = fmt or detect_format(path, stream.head(1 << 16))
        except OSError as exc:
            raise InputError(f"read error ({exc.strerror or 'error'})", source) from None
        return _read(stream, fmt, source, columns, time_column)
    except OSError as exc:
        raise InputError(f"read error ({exc.strerror or 'error'})", source) from None
    finally:
        if path != "-":
            fh.close()


def _read(stream: TextStream, fmt: str, source: str, columns, time_column) -> Waypoints:
    if fmt in ("csv", "matrix"):
        # Tables come in blocks, each parsed by numpy in C: a huge input never exists as Python strings.
        from toolpath.io.table import read_table
        return read_table(stream.blocks(MAX_TABLE_LINE), source, columns, time_column)
    if fmt == "json":
        from toolpath.io.jsonin import read_json
        return read_json(stream.read_all(MAX_JSON_BYTES, "JSON input"), source, columns, time_column)
    try:
        from toolpath.io.gcodein import MAX_LINE, read_gcode
    except ImportError:
        raise UsageError("reading G-code is not available in this build") from None
    return read_gcode(stream.blocks(MAX_LINE), source)
