"""``toolpath smooth --time-column NAME [--rate HZ]``: the command line's side of timed keyframes.

The library (:mod:`toolpath.keyframes`) names its parameters (``alpha``, ``rate``); here the options that
do not apply are refused and its errors are worded with the flags (``--alpha``, ``--rate``), exit 2.
"""

from __future__ import annotations

import contextlib
import os

from toolpath.errors import InputError, UsageError
from toolpath.io import read_waypoints
from toolpath.io.output import atomic_output
from toolpath.keyframes import check_alpha, check_times, keyframe_curve, positions, rate_times, write_rows
from toolpath.waypoints import check_values

__all__ = ["smooth_timed"]


@contextlib.contextmanager
def _flags():
    """A library error naming its parameter (``rate must be …``) as a usage error naming the flag
    (``--rate must be …``)."""
    try:
        yield
    except (UsageError, InputError):
        raise
    except ValueError as exc:
        raise UsageError(f"--{exc}") from None


def smooth_timed(warn, input, output, to, input_format, columns, alpha, closed, time_column, rate,
                 decimals, count=None, step=None, tolerance=None, gcode_params=None) -> None:
    """``toolpath smooth --time-column NAME [--rate HZ]``: read, check, build, sample, write.

    G-code output (``--to gcode`` or a G-code extension) follows the keyframe times with inverse-time
    moves (G93, an F word per move), read from ``gcode_params`` (the command's G-code options)."""
    if time_column is None:
        raise UsageError("--rate needs --time-column NAME (the keyframe times)")
    if closed:
        raise UsageError("--closed does not apply to timed keyframes (time does not wrap around)")
    if count is not None or step is not None or tolerance is not None:
        raise UsageError("--count, --step and --tolerance sample a path by length; timed keyframes are "
                         "sampled in time: use --rate HZ")
    fmt = to or ({".json": "json"}.get(os.path.splitext(output)[1].lower(), "csv")
                 if output and output != "-" else "csv")
    if fmt not in ("csv", "json", "gcode"):
        raise UsageError(f"timed keyframes are written as csv, json or gcode, not {fmt}")
    if not 0.0 <= alpha <= 1.0:
        raise UsageError(f"--alpha must lie in [0, 1], got {alpha}")
    with _flags():
        check_alpha(alpha)                                    # the §7.1 refusal, before any reading
    wp = read_waypoints(input, input_format, columns, time_column)
    for message in wp.warnings:
        warn(message)
    if wp.times is None:
        raise UsageError(f"--time-column {time_column}: no time column was read")
    check_values(wp)
    check_times(wp.times, wp.lines, wp.source)
    if len(wp.times) < 2:
        raise InputError("timed keyframes need at least 2 rows", wp.source)
    curve = keyframe_curve(wp.times, wp.points, alpha)
    with _flags():
        query = wp.times if rate is None else rate_times(wp.times[0], wp.times[-1], rate)
    rows = positions(curve, query)
    dim = wp.points.shape[1]
    names = ["t"] + (list("xyz")[:dim] if dim <= 3 else [f"c{i}" for i in range(dim)])
    if fmt == "gcode":
        from toolpath.gcode.cli_glue import write_timed_output
        if dim not in (2, 3):
            raise UsageError("G-code needs 2 or 3 coordinates besides the time")
        write_timed_output(gcode_params or {}, output, rows[:, 0], rows[:, 1:], wp.source,
                           getattr(wp, "units", None), alpha)
        return
    with atomic_output(output) as stream:
        write_rows(stream, rows, names, fmt, alpha, decimals)
