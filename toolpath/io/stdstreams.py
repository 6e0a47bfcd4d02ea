"""Standard output and standard error that fail in a user's words, never with a traceback.

:func:`protect_std_streams` (command line only) replaces ``sys.stdout`` and ``sys.stderr`` with thin
wrappers. A write that fails on standard error (a full disk, a closed pipe) is dropped: messages are not
the output, and losing one must not turn an exit code into 1. A write that fails on standard output:

- a closed pipe (``| head -1``): the reader went away; the temporary files are removed and the process
  ends quietly with exit 0 (nothing is committed);
- anything else (``> /full/disk``): :class:`~toolpath.errors.UsageError` ("standard output: cannot
  write (no space left on the device)", exit 2).

Either way the descriptor is pointed at the null device first, so that nothing later (the interpreter
flushing at exit) fails again and prints "Exception ignored".
"""

from __future__ import annotations

import errno
import io
import os
import sys

from toolpath.errors import UsageError
from toolpath.io.output import path_problem, remove_temporaries

__all__ = ["protect_std_streams"]


def _silence(fd: int) -> None:
    try:
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        return
    try:
        os.dup2(null, fd)
    except OSError:
        pass
    finally:
        os.close(null)


class _Guarded:
    """``stream`` (text or binary) whose write errors are handled as the module says."""

    #: The first error met on standard output: every later write raises it again (a caller that
    #: swallowed it must not then write on, into the null device, as if nothing had happened).
    _stdout_error: UsageError | None = None

    def __init__(self, stream, fd: int, is_stdout: bool):
        self._stream, self._fd, self._is_stdout = stream, fd, is_stdout
        self._text = isinstance(stream, io.TextIOBase)

    def _failed(self, exc: OSError):
        _silence(self._fd)
        try:                          # the bytes still buffered go to the null device now
            self._stream.flush()
        except (OSError, ValueError):
            pass
        if not self._is_stdout:
            return None
        if exc.errno == errno.EPIPE:
            remove_temporaries()
            os._exit(0)
        _Guarded._stdout_error = UsageError(f"standard output: cannot write ({path_problem(exc)})")
        raise _Guarded._stdout_error from None

    def write(self, data):
        if self._is_stdout and _Guarded._stdout_error is not None:
            raise _Guarded._stdout_error
        if isinstance(data, str if self._text else (bytes, bytearray, memoryview)) and not len(data):
            return 0                  # TextIOWrapper.write("") may flush: click probes streams with it
        try:
            return self._stream.write(data)
        except OSError as exc:
            self._failed(exc)
            return len(data)

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def flush(self):
        try:
            self._stream.flush()
        except OSError as exc:
            self._failed(exc)

    @property
    def buffer(self):
        return _Guarded(self._stream.buffer, self._fd, self._is_stdout)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def protect_std_streams() -> None:
    """Wrap ``sys.stdout`` and ``sys.stderr`` (see the module's docstring); idempotent."""
    for name, fd in (("stdout", 1), ("stderr", 2)):
        stream = getattr(sys, name)
        if stream is not None and not isinstance(stream, _Guarded):
            setattr(sys, name, _Guarded(stream, fd, name == "stdout"))
