"""Output safety: the files of a run are checked before any work and written all together, or not at all.

A run writes up to two files (``-o`` and ``--report``, or a picture). :class:`Outputs` is that run's
transaction:

1. :meth:`Outputs.add` checks a path at once, before the command does any heavy work, and refuses
   (:class:`UsageError`, exit 2, naming the file) an empty name, a name ending in ``/``, a directory, a
   device, FIFO or socket (standard output is ``-``), a missing or unwritable directory, an existing
   read-only file, the input itself and a second name for another output (compared through links by
   device and inode, and by resolved path); then it creates the temporary sibling the output will be
   written to, so that nothing a later step could fail on is left untried.
2. The output is written to that temporary file (:meth:`Output.writing`); a symlink is written through:
   the temporary file sits beside the link's target and replaces the target, the link stays a link.
3. :meth:`Outputs.commit` renames every temporary file onto its target, one after another with nothing in
   between that can fail for lack of room or rights; any failure before it (or :meth:`Outputs.abort`)
   removes every temporary file and leaves every existing file as it was, byte for byte.

Temporary files are also removed when the process is stopped by SIGINT, SIGTERM, SIGHUP or any other
signal that would end it (:data:`SIGNALS`; :func:`install_signal_handlers`, command line only): it then
exits ``128 + signal`` (130 for SIGINT) with one line on stderr.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import stat
import sys
import tempfile

from toolpath.errors import UsageError

__all__ = ["CLOSED_STD", "Output", "Outputs", "SIGNALS", "STDOUT", "atomic_output", "guard_std_streams",
           "install_signal_handlers", "path_problem", "remove_temporaries", "require_stdin"]

STDOUT = "-"

#: Temporary files of this process not yet renamed or removed: what a signal handler must remove.
_LIVE: set[str] = set()
#: Standard streams that were closed when the command started (they now hold /dev/null).
CLOSED_STD: set[int] = set()
#: Every signal whose default action ends the process and that a handler can catch: any of them would
#: otherwise leave the temporary files behind. Not SIGPIPE (Python ignores it, so that a closed pipe is an
#: EPIPE error, handled where stdout is written), nor the faults (SIGSEGV ...: a handler cannot return).
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1",
                                                    "SIGUSR2", "SIGALRM", "SIGVTALRM", "SIGPROF", "SIGXCPU",
                                                    "SIGPOLL", "SIGPWR") if hasattr(signal, name))


class _State:
    critical = 0          # > 0: a signal waits (a temp file is being registered, or files renamed)
    pending = None        # the signal that waited
    committed = False     # some output was renamed into place


def path_problem(exc: OSError) -> str:
    """What an OSError met on an output path means, in a user's words."""
    return {errno.ELOOP: "too many levels of symbolic links (a symlink loop?)",
            errno.ENAMETOOLONG: "the name is too long",
            errno.ENOTDIR: "a part of the path is not a directory",
            errno.EACCES: "permission denied",
            errno.EPERM: "permission denied",
            errno.EROFS: "read-only file system",
            errno.ENOSPC: "no space left on the device",
            errno.EDQUOT: "disk quota exceeded",
            errno.EISDIR: "is a directory"}.get(exc.errno, (exc.strerror or "cannot write").lower())


def _fd_open(fd: int) -> bool:
    if fd in CLOSED_STD:
        return False
    try:
        os.fstat(fd)
    except OSError:
        return False
    return True


def require_stdin(label: str) -> None:
    """Refuse ``label -`` when standard input was closed (``<&-``)."""
    if sys.stdin is None or not _fd_open(0):
        raise UsageError(f"{label} -: standard input is closed; give a file name")


class Output:
    """One output of a run: standard output, or a file written to ``tmp`` and renamed onto ``target``."""

    def __init__(self, path: str, option: str, binary: bool):
        self.path = path                  # as the user wrote it (messages name it)
        self.option = option              # "-o", "--report", ...
        self.binary = binary
        self.target: str | None = None    # the file replaced at commit (a symlink's target)
        self.tmp: str | None = None
        self.identity: tuple | None = None   # (st_dev, st_ino) of an existing target
        self._fd: int | None = None
        self.written = False

    @property
    def is_stdout(self) -> bool:
        return self.path == STDOUT

    def __repr__(self) -> str:
        return f"Output({self.path!r}, {self.option!r})"

    @contextlib.contextmanager
    def writing(self):
        """The stream to write this output to (text: UTF-8 with ``\\n`` line ends; else bytes)."""
        if self.written:
            raise RuntimeError(f"{self.option} {self.path} is written twice")
        self.written = True
        if self.is_stdout:
            stream = sys.stdout.buffer if self.binary else sys.stdout
            try:
                yield stream
                stream.flush()
            except BrokenPipeError:
                raise                      # the reader went away: the command line says nothing
            except OSError as exc:
                raise UsageError(f"standard output: cannot write ({path_problem(exc)})") from None
            return
        fd, self._fd = self._fd, None
        try:
            with os.fdopen(fd, "wb" if self.binary else "w", encoding=None if self.binary else "utf-8",
                           newline=None if self.binary else "\n") as stream:
                yield stream
        except OSError as exc:             # a full disk, a quota, an I/O error while writing
            raise UsageError(f"{self.path}: cannot write ({path_problem(exc)})") from None


class Outputs:
    """The outputs of one run, checked when added and committed together (see the module's docstring).

    ``inputs``: ``(label, path)`` of every file the run reads (``-``: standard input); an output that is
    one of them is refused. As a context manager it commits on success and aborts on an exception.
    """

    def __init__(self, inputs=()):
        self.outputs: list[Output] = []
        self._inputs: list[tuple[str, str, tuple | None]] = []
        for label, path in inputs:
            if path is None:
                continue
            if path == STDOUT:
                require_stdin(label)
                st = _stat_or_none(None, fd=0)
                if st is not None and stat.S_ISREG(st.st_mode):
                    self._inputs.append(("standard input", "", (st.st_dev, st.st_ino)))
                continue
            st = _stat_or_none(path)
            self._inputs.append((path, os.path.realpath(path),
                                 (st.st_dev, st.st_ino) if st is not None else None))

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
        else:
            self.abort()
        return False

    def add(self, path: str | None, option: str, binary: bool = False) -> Output:
        """Check ``path`` as the output of ``option`` and create its temporary file (or take stdout)."""
        if path is None:
            path = STDOUT
        out = Output(path, option, binary)
        if path == "":
            raise UsageError(f"{option} '': the file name is empty")
        if path == STDOUT:
            other = next((o for o in self.outputs if o.is_stdout), None)
            if other is not None:
                raise UsageError(f"{option} -: standard output already carries the output of "
                                 f"{other.option}; write one of them to a file")
            if sys.stdout is None or not _fd_open(1):
                raise UsageError(f"{option} -: standard output is closed; give {option} FILE")
            st = _stat_or_none(None, fd=1)
            out.identity = (st.st_dev, st.st_ino) if st is not None and stat.S_ISREG(st.st_mode) else None
            for name, _, ident in self._inputs:
                if out.identity is not None and out.identity == ident:
                    # `toolpath smooth in.csv > in.csv`: the shell has emptied the input already.
                    raise UsageError(f"{option} -: standard output is redirected to the input {name}; "
                                     "write to another file")
            self._refuse_same(out, out.identity, None)
            self.outputs.append(out)
            return out
        if path.endswith(os.sep) or (os.altsep and path.endswith(os.altsep)):
            raise UsageError(f"{path}: names a directory (it ends with '{path[-1]}'); give a file name")
        if os.path.basename(path) in (".", ".."):
            raise UsageError(f"{path}: names a directory; give a file name")
        # The directory as the kernel resolves it: realpath below is lexical where a part is missing
        # (`nodir/../x.csv` would become `x.csv`, a name open() refuses).
        given_dir = os.path.dirname(path) or "."
        try:
            if not stat.S_ISDIR(os.stat(given_dir).st_mode):
                raise UsageError(f"{path}: {given_dir} is not a directory")
        except FileNotFoundError:
            raise UsageError(f"{path}: the directory {given_dir} does not exist") from None
        except OSError as exc:
            raise UsageError(f"{path}: {path_problem(exc)}") from None
        try:
            st = os.stat(path)             # follows links: the file that would be replaced
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise UsageError(f"{path}: {path_problem(exc)}") from None
        target = os.path.realpath(path)
        if st is not None:
            if stat.S_ISDIR(st.st_mode):
                raise UsageError(f"{path}: is a directory; give a file name")
            if not stat.S_ISREG(st.st_mode):
                raise UsageError(f"{path}: is not a regular file (a device, FIFO or socket); refusing to "
                                 "replace it (give '-' to write to standard output)")
            # As root os.access says yes to anything: a file without any write bit is read-only too.
            if not os.access(path, os.W_OK) or not st.st_mode & 0o222:
                raise UsageError(f"{path}: is read-only; refusing to replace it")
        identity = (st.st_dev, st.st_ino) if st is not None else None
        for name, real, ident in self._inputs:
            if (identity is not None and identity == ident) or (real and real == target):
                what = "the input" if name == "standard input" else f"the input {name}"
                raise UsageError(f"{path}: is {what}; refusing to overwrite it (write to another file)")
        self._refuse_same(out, identity, target)
        directory = os.path.dirname(target) or "."
        try:
            dst = os.stat(directory)
        except FileNotFoundError:
            raise UsageError(f"{path}: the directory {directory} does not exist") from None
        except OSError as exc:
            raise UsageError(f"{path}: {path_problem(exc)}") from None
        if not stat.S_ISDIR(dst.st_mode):
            raise UsageError(f"{path}: {directory} is not a directory")
        if not os.access(directory, os.W_OK | os.X_OK):
            raise UsageError(f"{path}: cannot write in the directory {directory} (permission denied)")
        out.target, out.identity = target, identity
        # A short prefix: the temporary name must fit where the target's own (long) name just fits.
        prefix = "." + os.path.basename(target)[:48] + "."
        with _critical():                 # a signal now must not miss the new file
            try:
                out._fd, out.tmp = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=directory)
            except OSError as exc:
                raise UsageError(f"{path}: cannot write here ({path_problem(exc)})") from None
            _LIVE.add(out.tmp)
        self.outputs.append(out)
        return out

    def _refuse_same(self, out: Output, identity, target) -> None:
        """Two outputs of one file: the second rename would drop the first (``> out.csv`` included)."""
        for other in self.outputs:
            same = (identity is not None and identity == other.identity) or \
                (target is not None and other.target == target)
            if not same:
                continue
            if out.is_stdout or other.is_stdout:
                file = other if out.is_stdout else out
                raise UsageError(f"{file.path}: standard output is redirected to this file, which "
                                 f"{file.option} replaces; give them different files")
            raise UsageError(f"{out.path}: {out.option} names the same file as {other.option} "
                             f"({other.path}); give them different names")

    def commit(self) -> None:
        """Rename every written temporary file onto its target; an output never written is dropped."""
        files = [o for o in self.outputs if not o.is_stdout and o.tmp is not None]
        try:
            for o in files:
                if not o.written:
                    continue
                _close(o)
                try:
                    old = os.stat(o.target)
                except FileNotFoundError:
                    os.chmod(o.tmp, 0o666 & ~_umask())
                else:                      # the replacement keeps the file's mode (and owner, as root)
                    os.chmod(o.tmp, stat.S_IMODE(old.st_mode) & 0o777)
                    if os.geteuid() == 0 and (old.st_uid, old.st_gid) != (0, 0):
                        with contextlib.suppress(OSError):
                            os.chown(o.tmp, old.st_uid, old.st_gid)
        except OSError as exc:
            self.abort()
            raise UsageError(f"{o.path}: cannot write ({path_problem(exc)})") from None
        with _critical():                 # all renames, or a signal waits until they are done
            for o in files:
                if not o.written:
                    continue
                try:
                    os.replace(o.tmp, o.target)
                except OSError as exc:
                    self.abort()
                    raise UsageError(f"{o.path}: cannot replace it ({path_problem(exc)})") from None
                _LIVE.discard(o.tmp)
                o.tmp = None
                _State.committed = True
            self.abort()                   # the temporary files of outputs never written

    def abort(self) -> None:
        """Remove every temporary file not yet renamed; existing files stay as they were."""
        for o in self.outputs:
            _close(o)
            if o.tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(o.tmp)
                _LIVE.discard(o.tmp)
                o.tmp = None


def _close(o: Output) -> None:
    if o._fd is not None:
        with contextlib.suppress(OSError):
            os.close(o._fd)
        o._fd = None


def _stat_or_none(path, fd=None):
    try:
        return os.fstat(fd) if fd is not None else os.stat(path)
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def atomic_output(path, binary: bool = False):
    """Yield a stream for ``path`` (``None`` or ``-``: standard output), all or nothing.

    ``path`` may be an :class:`Output` of a run's :class:`Outputs`: its temporary file is written and
    the run commits it. A plain path is a run of one output, renamed into place when the block ends
    without an exception; on an exception the temporary file is removed and an existing file untouched.
    """
    if isinstance(path, Output):
        if binary != path.binary:
            raise ValueError(f"{path!r} was added with binary={path.binary}")
        with path.writing() as stream:
            yield stream
        return
    with Outputs() as outs:
        with outs.add(path, "output", binary).writing() as stream:
            yield stream


# --- signals ------------------------------------------------------------------------------------

@contextlib.contextmanager
def _critical():
    """Defer SIGINT/SIGTERM/SIGHUP while the block runs (Python runs handlers in the main thread only,
    between bytecodes, so a flag is enough, whichever thread the kernel delivered the signal to)."""
    _State.critical += 1
    try:
        yield
    finally:
        _State.critical -= 1
        if not _State.critical and _State.pending is not None:
            _stop(_State.pending)


def _on_signal(signum, frame):
    if _State.critical:
        _State.pending = signum
        return
    _stop(signum)


def _stop(signum: int) -> None:
    """Remove the temporary files, say so in one line and exit 128 + signum at once.

    ``os._exit``: no unwinding through code that may be in the middle of anything, and no waiting for a
    sampling thread to finish its window."""
    remove_temporaries()
    name = signal.Signals(signum).name
    text = (f"toolpath: stopped by {name}" +
            ("" if _State.committed else "; no output file was written or changed") + "\n")
    with contextlib.suppress(OSError):
        if os.isatty(2):
            text = "\n" + text             # after a progress bar or ^C
        os.write(2, text.encode())
    os._exit(128 + signum)


def remove_temporaries() -> None:
    """Remove every temporary file of this process not yet renamed (before an immediate exit)."""
    for tmp in list(_LIVE):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    _LIVE.clear()


def install_signal_handlers() -> None:
    """Clean up temporary files on every terminating signal (:data:`SIGNALS`; the command line calls
    this).

    A signal ignored when the command started stays ignored (``nohup``, a shell's background job)."""
    for sig in SIGNALS:
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue
        signal.signal(sig, _on_signal)


def guard_std_streams() -> None:
    """Put /dev/null on standard streams that were closed at start (``<&-``, ``>&-``), remembering them.

    Without this the next file opened would get descriptor 0, 1 or 2, and output meant for the terminal
    could end up in a temporary file; with it, ``-`` on a closed stream is refused by name instead."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            try:
                new = os.open(os.devnull, os.O_RDWR)
            except OSError:
                continue
            if new != fd:                  # a lower descriptor was free after all
                os.dup2(new, fd)
                os.close(new)
            CLOSED_STD.add(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
