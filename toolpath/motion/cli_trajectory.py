"""``toolpath smooth --to trajectory --rate HZ --machine SPEC``: the time-optimal motion along the certified
curve as timed rows (CSV or JSON by the output's extension) or as a G93 program (a G-code extension).

The command line only forwards its options here (:func:`smooth_trajectory`); the mathematics is in
:mod:`toolpath.motion.feed` and :mod:`toolpath.motion.trajectory`.
"""

from __future__ import annotations

import functools
import os

import click
import numpy as np

from toolpath.errors import UsageError

__all__ = ["GCODE_EXTENSIONS", "machine_limits", "output_kind", "smooth_trajectory", "trajectory_options"]

GCODE_EXTENSIONS = (".nc", ".ngc", ".gcode", ".tap")


def trajectory_options(f):
    """``--machine SPEC``, handed to the command as ``motion={"machine": SPEC}``."""
    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        kwargs["motion"] = {"machine": kwargs.pop("machine")}
        return f(*args, **kwargs)
    return click.option("--machine", metavar="SPEC", default=None,
                        help="The machine's limits (grbl, linuxcnc, marlin, a Grbl $$ dump, a LinuxCNC "
                             "INI or a TOML file). With G-code output: the fastest program it runs within "
                             "--tolerance (lines/arcs at E, E/2, E/5), its predicted cycle time in the header "
                             "and the report's motion key. With --to trajectory: the motion stays within its "
                             "per-axis velocity and acceleration everywhere.")(wrapper)


def output_kind(output: str | None) -> str:
    """csv, json or gcode (G93) from the output's extension; stdout is csv."""
    ext = os.path.splitext(output)[1].lower() if output and output != "-" else ""
    return "json" if ext == ".json" else "gcode" if ext in GCODE_EXTENSIONS else "csv"


def machine_limits(machine, dim: int, units: str | None, feed_per_min: float | None):
    """(feed, vmax, amax) per second in the input's units for a path of ``dim`` axes (a 2D path moves
    X and Y). The feed: ``--feed`` (units/min) when given, else the machine's path speed limit, else
    none beyond the axes' (|v| <= |vmax|)."""
    scale = 1 / 25.4 if units == "in" else 1.0          # machine profiles are in mm
    vmax = np.asarray(machine.vmax, dtype=float)[:dim] * scale
    amax = np.asarray(machine.amax, dtype=float)[:dim] * scale
    if len(vmax) < dim or len(amax) < dim:
        raise UsageError(f"the machine has limits for {len(vmax)} axes; the path has {dim}")
    if feed_per_min is not None:
        if not (feed_per_min > 0 and np.isfinite(feed_per_min)):
            raise UsageError(f"--feed must be a positive number, got {feed_per_min}")
        feed = feed_per_min / 60.0
    elif getattr(machine, "path_vmax", None):
        feed = machine.path_vmax * scale
    else:
        feed = float(np.linalg.norm(vmax))
    return feed, vmax, amax


def smooth_trajectory(load_prepared, warn, output, out, machine_spec, rate, decimals, corners, overlaps,
                      report, gcode: dict, obstacles=None, clearance=None, conflicts=()) -> None:
    """Certify the path (as ``smooth`` does), plan the time-optimal feed profile for the machine and
    write its trajectory at ``rate`` Hz. ``load_prepared()`` reads the input (Prepared); ``output`` is
    the -o name (its extension picks the format), ``out`` and ``report`` the run's
    :class:`~toolpath.io.output.Output` entries (the caller commits them); ``conflicts``: names of
    options given that do not apply (a usage error)."""
    from toolpath import pipeline
    from toolpath.io.output import atomic_output
    from toolpath.keyframes import write_rows
    from toolpath.report import certification_status
    from toolpath.motion.feed import feed_profile
    from toolpath.motion.machine import load_machine
    from toolpath.motion.trajectory import column_names, trajectory

    if conflicts:
        raise UsageError(f"--to trajectory samples the motion in time: {', '.join(conflicts)} "
                         "do not apply")
    if machine_spec is None:
        raise UsageError("--to trajectory needs --machine SPEC (the limits the motion must keep)")
    if rate is None:
        raise UsageError("--to trajectory needs --rate HZ (samples per second)")
    if not (rate > 0 and np.isfinite(rate)):
        raise UsageError(f"--rate must be a positive number, got {rate}")
    kind = output_kind(output)
    machine = load_machine(machine_spec)
    prep = load_prepared()
    cert = pipeline.certify_path(prep, corners, overlaps, obstacles, clearance)
    if not cert.certified:
        warn("the curve is not certified (" + "; ".join(cert.notes or ["a rule was ignored"]) + ")")
    if getattr(machine, "jerk", None) is not None:
        warn("the machine's jerk limits are not applied: the trajectory keeps velocity and acceleration "
             "limits, its acceleration steps")
    dim = prep.waypoints.points.shape[1]
    units = getattr(prep.waypoints, "units", None)
    feed, vmax, amax = machine_limits(machine, dim, units, gcode.get("feed"))
    try:
        profile = feed_profile(cert.pieces, feed=feed, vmax=vmax, amax=amax)
        rows = trajectory(profile, rate)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if kind == "gcode":
        from toolpath.gcode.cli_glue import write_timed_output
        write_timed_output({"gcode": gcode, "decimals": decimals}, out, rows[:, 0],
                           rows[:, 1:1 + dim], prep.waypoints.source, units, prep.alpha,
                           certification_status(cert))
    else:
        with atomic_output(out) as stream:
            write_rows(stream, rows, column_names(dim), kind, prep.alpha, decimals)
    if report is not None:
        import json

        from toolpath.report import make_report
        with atomic_output(report) as stream:
            json.dump(make_report(cert, prep, length=profile.length, samples=len(rows)), stream, indent=1)
            stream.write("\n")
