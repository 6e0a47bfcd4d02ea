"""Progress on long work: the library *reports* it, only the command line *draws* it.

The hook (for every module): a function that does long work takes ``progress=None``, a callable
``progress(stage, done, total)`` — ``stage`` a short verb phrase (``"reading"``, ``"certifying"``,
``"sampling"``, ``"writing"``), ``done`` and ``total`` numbers in any unit (points, segments, passes,
bytes). Call it once with ``done=0`` when a stage starts, as it advances, and with ``done == total``
when it ends; use :func:`report` (a no-op for ``None``) or :func:`steps` (wraps an iterable)::

    from toolpath import progress as _progress

    def refine(curve, ..., progress=None):
        for k in _progress.steps(range(passes), progress, "refining", passes):
            ...

The library never prints: without a callback nothing happens. The command line passes a :class:`Bar`
(from :func:`for_cli`) that draws on stderr only when stderr is a terminal and ``--quiet`` is not given,
never on stdout, and only for work that lasts longer than ``delay`` seconds, so quick runs show nothing.
No dependency: a bar is one ``\\r``-rewritten line.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Callable, Iterable, Iterator, TypeVar

__all__ = ["Bar", "Callback", "DEFAULT_DELAY", "for_cli", "report", "steps"]

Callback = Callable[[str, float, float], None]
T = TypeVar("T")

#: Seconds of work before a bar appears (``TOOLPATH_PROGRESS_DELAY`` overrides it, e.g. 0 in tests).
DEFAULT_DELAY = 0.4


def report(progress: Callback | None, stage: str, done: float, total: float) -> None:
    """Tell ``progress`` (if any) that ``done`` of ``total`` of ``stage`` is done."""
    if progress is not None:
        progress(stage, done, total)


def steps(iterable: Iterable[T], progress: Callback | None, stage: str, total: float | None = None,
          every: int = 1) -> Iterator[T]:
    """Yield from ``iterable``, reporting each ``every`` items (and the start and the end)."""
    if progress is None:
        yield from iterable
        return
    if total is None:
        total = len(iterable)  # type: ignore[arg-type]
    progress(stage, 0, total)
    done = 0
    for item in iterable:
        yield item
        done += 1
        if done % every == 0 or done == total:
            progress(stage, done, total)
    if done != total:
        progress(stage, total, total)


class Bar:
    """A one-line progress bar on ``stream`` (default stderr), redrawn at most every ``interval`` s.

    Use as a callback; :meth:`close` (or leaving a ``with`` block) erases the line, so messages that
    follow start on a clean line.
    """

    def __init__(self, stream=None, width: int = 28, interval: float = 0.1,
                 delay: float | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.interval = interval
        if delay is None:
            try:
                delay = float(os.environ.get("TOOLPATH_PROGRESS_DELAY", DEFAULT_DELAY))
            except ValueError:
                delay = DEFAULT_DELAY
        self.delay = delay
        self._start = time.monotonic()
        self._last = -1.0
        self._shown = 0            # length of the line on screen (0: nothing shown)
        self._stage = None

    def __call__(self, stage: str, done: float, total: float) -> None:
        now = time.monotonic()
        finished = total > 0 and done >= total
        if stage != self._stage:
            self._stage = stage
        elif not finished and now - self._last < self.interval:
            return
        if now - self._start < self.delay:
            return
        self._last = now
        self._draw(self.line(stage, done, total))

    def line(self, stage: str, done: float, total: float) -> str:
        """The text of the bar, e.g. ``toolpath: sampling [##########----------]  50% 500/1000``."""
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 0.0
        full = int(round(frac * self.width))
        count = (f" {int(done)}/{int(total)}" if float(total).is_integer() and float(done).is_integer()
                 else "")
        return (f"toolpath: {stage:<11} [{'#' * full}{'-' * (self.width - full)}] "
                f"{100 * frac:3.0f}%{count}")

    def _draw(self, text: str) -> None:
        pad = " " * max(0, self._shown - len(text))
        try:
            self.stream.write("\r" + text + pad)
            self.stream.flush()
        except (OSError, ValueError):
            return
        self._shown = len(text)

    def close(self) -> None:
        if self._shown:
            try:
                self.stream.write("\r" + " " * self._shown + "\r")
                self.stream.flush()
            except (OSError, ValueError):
                pass
            self._shown = 0

    def __enter__(self) -> "Bar":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def for_cli(quiet: bool, stream=None) -> Bar | None:
    """A :class:`Bar` when ``stream`` (default stderr) is a terminal and not ``quiet``; else None."""
    stream = stream if stream is not None else sys.stderr
    if quiet:
        return None
    try:
        if not stream.isatty():
            return None
    except (AttributeError, ValueError):
        return None
    return Bar(stream)
