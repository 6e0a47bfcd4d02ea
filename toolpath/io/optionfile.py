"""Files named by an option (``--preamble``, ``--postamble``, ``--machine``): read once, bounded, never
waited on for ever.

A regular file is read whole up to :data:`LIMIT` bytes. Anything else that can be opened for reading (a
FIFO, ``<(…)``, a character device) is read without blocking: a source that gives nothing for
:data:`IDLE_WAIT` seconds (a FIFO nobody writes to) is refused, and so is one longer than :data:`LIMIT`
(``/dev/zero``). A directory is refused by name. The text is UTF-8 (a BOM allowed) with its line ends made
``\\n`` (a file saved with ``\\r`` line ends would otherwise become one long line).
"""

from __future__ import annotations

import os
import select
import stat
import time

from toolpath.errors import InputError, UsageError
from toolpath.io.output import path_problem

__all__ = ["IDLE_WAIT", "LIMIT", "read_option_bytes", "read_option_text"]

#: The largest file an option may name (a preamble, a machine profile): 16 MiB.
LIMIT = 16 << 20
#: Seconds a FIFO or device may stay silent before it is refused.
IDLE_WAIT = 20.0


def read_option_bytes(path: str, option: str, limit: int = LIMIT) -> bytes:
    """The bytes of the file ``path`` given to ``option`` (at most ``limit``); a :class:`UsageError`
    naming both otherwise."""
    if path == "":
        raise UsageError(f"{option} '': the file name is empty")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise UsageError(f"{path}: cannot read {option} ({path_problem(exc)})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise UsageError(f"{path}: {option} names a directory; give a file")
        if stat.S_ISREG(st.st_mode):
            os.set_blocking(fd, True)
        chunks, size, quiet_since = [], 0, time.monotonic()
        while size <= limit:
            if not stat.S_ISREG(st.st_mode):
                left = IDLE_WAIT - (time.monotonic() - quiet_since)
                if left <= 0 or not select.select([fd], [], [], left)[0]:
                    raise UsageError(f"{path}: nothing to read for {option} in {IDLE_WAIT:g} s "
                                     "(a FIFO no program writes to?)")
            try:
                chunk = os.read(fd, 1 << 16)
            except BlockingIOError:
                continue
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            quiet_since = time.monotonic()
        if size > limit:
            raise UsageError(f"{path}: {option} is larger than {limit >> 20} MiB; refusing to read it all")
        return b"".join(chunks)
    except OSError as exc:
        raise UsageError(f"{path}: cannot read {option} ({path_problem(exc)})") from None
    finally:
        os.close(fd)


def read_option_text(path: str | None, option: str) -> str | None:
    """The UTF-8 text of a file given to ``option`` (e.g. ``--preamble``), line ends ``\\n``; errors name
    the file (and the line of a byte that is not UTF-8).

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "pre.nc")
    >>> with open(path, "wb") as f:
    ...     _ = f.write(b"(one)\\r(two)\\r\\n")
    >>> read_option_text(path, "--preamble")
    '(one)\\n(two)\\n'
    """
    if path is None:
        return None
    data = read_option_bytes(path, option)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{option}: not UTF-8 text (byte 0x{data[exc.start]:02x}); save it as UTF-8",
                         path, line) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")
