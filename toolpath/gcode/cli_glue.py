"""The G-code options of ``toolpath smooth`` (grouped here so cli.py only forwards them).

``gcode_options`` adds the options and hands them to the command as one ``gcode`` dict;
``write_gcode_output`` turns the certified pieces into a program, atomically.
"""

from __future__ import annotations

import functools
import os
import re

import click
import numpy as np

from toolpath.curve import Curve
from toolpath.errors import InputError, UsageError
from toolpath.gcode.dialects import DIALECT_NAMES
from toolpath.gcode.settings import GcodeSettings
from toolpath.gcode.writer import check_safe_z_reach
from toolpath.io.optionfile import read_option_text

__all__ = ["check_before_planning", "GCODE_EXTENSIONS", "gcode_options", "is_gcode_path", "NAMES", "parse_envelope",
           "read_text_options", "scale_curves", "settings_from", "write_gcode_output", "write_timed_output"]

GCODE_EXTENSIONS = (".nc", ".ngc", ".gcode", ".tap")

_OPTIONS = [
    click.option("--dialect", type=click.Choice(DIALECT_NAMES), default="linuxcnc", show_default=True,
                 help="G-code dialect: linuxcnc (G5, G64 P blending, G93), grbl (no G5; short lines), "
                      "marlin (G5, ';' comments, G1 on every line, no G93/M2), generic (RS274 core). "
                      "With --machine grbl|linuxcnc|marlin (or a profile of one) the default is that controller."),
    click.option("--arcs", is_flag=True,
                 help="Fit G2/G3 arcs (helical where Z is linear in the angle) within --tolerance, G1 "
                      "elsewhere."),
    click.option("--splines", is_flag=True,
                 help="One exact G5 cubic per Catmull-Rom segment (linuxcnc, marlin; path at constant Z)."),
    click.option("--feed", type=float, default=None,
                 help="Cutting feed in units/min (default 600 mm/min, 24 in/min; stated in the header)."),
    click.option("--plunge-feed", "plunge_feed", type=float, default=None,
                 help="Feed of the plunge to the start (default 150 mm/min, 6 in/min)."),
    click.option("--safe-z", "safe_z", type=float, default=None,
                 help="Height of rapid moves (default 5 mm, 0.2 in, over the path's top, rounded up)."),
    click.option("--units", type=click.Choice(("mm", "in")), default=None,
                 help="Program units G21/G20; coordinates are converted from the input's units (G-code "
                      "input: its own; other input: mm). Default: the input's units."),
    click.option("--line-numbers", "line_numbers", is_flag=True, help="Number the blocks N1, N2, ..."),
    click.option("--preamble", type=click.Path(exists=True, dir_okay=False), default=None,
                 help="Insert this file's lines after the standard preamble."),
    click.option("--postamble", type=click.Path(exists=True, dir_okay=False), default=None,
                 help="Insert this file's lines before the program end."),
    click.option("--spindle", type=float, default=None, metavar="RPM",
                 help="Start the spindle (M3 S RPM) before the plunge, stop it (M5) after the retract."),
    click.option("--envelope", default=None, metavar="X0:X1,Y0:Y1[,Z0:Z1]",
                 help="Machine travel: refuse (exit 4) a program that would leave it, naming the point."),
]
NAMES = ("dialect", "arcs", "splines", "feed", "plunge_feed", "safe_z", "units", "line_numbers",
         "preamble", "postamble", "spindle", "envelope")


def gcode_options(f):
    """Add the G-code options; the command receives them as ``gcode=dict``."""
    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        kwargs["gcode"] = {name: kwargs.pop(name) for name in NAMES}
        return f(*args, **kwargs)
    for option in reversed(_OPTIONS):
        wrapper = option(wrapper)
    return wrapper


def is_gcode_path(path: str | None) -> bool:
    return bool(path) and path != "-" and os.path.splitext(path)[1].lower() in GCODE_EXTENSIONS


def parse_envelope(text: str | None):
    if text is None:
        return None
    try:
        parts = [tuple(float(v) for v in p.split(":")) for p in text.split(",")]
    except ValueError:
        parts = []
    if not parts or len(parts) not in (2, 3) or any(len(p) != 2 or not p[0] < p[1] or
                                                    not np.isfinite(p).all() for p in parts):
        raise UsageError(f"--envelope {text!r}: expected xmin:xmax,ymin:ymax[,zmin:zmax] with min < max")
    return tuple(parts)


_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")
_PROGRAM_END = re.compile(r"M0*(?:2|30)(?![0-9.])")
_COMMENTS = re.compile(r"\([^)]*\)?|;.*")


def _gcode_text(text: str, path: str, option: str) -> str:
    """``text`` of ``option``, refused (exit 3, file:line) where it would break the program around it: a
    control character (a controller stops on it), a ``%`` line (it delimits a whole program) and, in the
    preamble, M2/M30 (the program would end before the tool path, which then never runs)."""
    for lineno, line in enumerate(text.split("\n"), 1):
        bad = _CONTROL.search(line)
        if bad:
            raise InputError(f"{option}: control character 0x{ord(bad.group()):02x}; G-code is plain text",
                             path, lineno)
        if line.strip() == "%":
            raise InputError(f"{option}: a '%' line delimits a whole program; drop it", path, lineno)
        code = _COMMENTS.sub("", line).replace(" ", "").replace("\t", "").upper()
        if option == "--preamble" and _PROGRAM_END.search(code):
            raise InputError(f"{option}: {line.strip()!r} ends the program before the tool path; drop it "
                             "(the program ends with M2 after the postamble)", path, lineno)
    return text


def _read(opts: dict, name: str):
    """The text of --preamble or --postamble, read once (a FIFO or ``<(…)`` cannot be read twice)."""
    path, option = opts.get(name), "--" + name
    if path is None:
        return None
    cache = opts.setdefault("_texts", {})
    if name not in cache:
        cache[name] = _gcode_text(read_option_text(path, option), path, option)
    return cache[name]


def read_text_options(opts: dict) -> None:
    """Read --preamble and --postamble once up front, so a bad one is refused before any work."""
    _read(opts, "preamble")
    _read(opts, "postamble")


def settings_from(opts: dict, tolerance, decimals, input_units: str | None, header: dict):
    if opts["arcs"] and opts["splines"]:
        raise UsageError("--arcs and --splines exclude each other")
    units = opts["units"] or input_units or "mm"
    header = dict(header)
    if input_units is None:
        header["units_note"] = "input assumed in mm" if units == "mm" else "converted from mm input"
    elif units != input_units:
        header["units_note"] = f"converted from {input_units}"
    if tolerance is None:
        tolerance = 0.01 if units == "mm" else 0.0004
        header.setdefault("defaults", []).append("tolerance")
    return GcodeSettings(dialect=opts["dialect"], units=units, decimals=decimals, feed=opts["feed"],
                         plunge_feed=opts["plunge_feed"], safe_z=opts["safe_z"],
                         line_numbers=opts["line_numbers"], preamble=_read(opts, "preamble"),
                         postamble=_read(opts, "postamble"), spindle=opts["spindle"],
                         tolerance=tolerance,
                         motion="arcs" if opts["arcs"] else "splines" if opts["splines"] else "lines",
                         envelope=parse_envelope(opts["envelope"]), header=header)


def scale_curves(curves: list[Curve], factor: float) -> list[Curve]:
    """Curves of the scaled waypoints: the Catmull-Rom construction commutes with uniform scaling."""
    if factor == 1.0:
        return curves
    return [Curve(c.points * factor, c.alpha, c.closed) for c in curves]


def _unit_factor(input_units: str | None, units: str) -> float:
    """Program units per input unit (input of unknown units is taken as mm)."""
    return {("mm", "in"): 1 / 25.4, ("in", "mm"): 25.4}.get((input_units or "mm", units), 1.0)


def check_before_planning(fmt: str, prep, opts: dict, tolerance=None, decimals=None) -> None:
    """Refuse, from the waypoints alone and before any curve work, a G-code run that cannot succeed
    (fail fast, issue 19): a ``--safe-z`` below the path (:func:`toolpath.gcode.writer.check_safe_z_reach`).
    Nothing to do for other outputs."""
    if fmt != "gcode":
        return
    wp = prep.waypoints
    s = settings_from(opts, tolerance, decimals, wp.units, {})
    P = wp.points
    top = float(P[:, 2].max()) * _unit_factor(wp.units, s.units) if P.shape[1] == 3 and len(P) else 0.0
    check_safe_z_reach(top, s)


def write_gcode_output(output, prep, path, opts: dict, tolerance=None, decimals=None,
                       certification=None, machine=None) -> dict | None:
    """Plan, check everything, then write the program atomically, a chunk of moves at a time.

    ``path`` is the certified :class:`toolpath.path.Path`: the program is planned from it window by
    window (:func:`toolpath.gcode.pathplan.plan_windows`), never its whole curve at once. With a ``machine``
    (:class:`toolpath.motion.Machine`) the fastest program it runs within the tolerance is written
    (:mod:`toolpath.motion.choose`, which renders whole candidate programs from the pieces as Curves)
    and its ``motion`` report returned."""
    from toolpath.gcode import render_curves, write_program
    from toolpath.gcode.pathplan import bezier_top, plan_windows, scale_path
    from toolpath.gcode.writer import table_of_windows, with_default_safe_z
    from toolpath.io.output import atomic_output
    wp = prep.waypoints
    header = {"input": wp.source, "waypoints": len(wp), "pieces": path.n_pieces, "closed": prep.closed,
              "alpha": prep.alpha, "certification": certification}
    s = settings_from(opts, tolerance, decimals, wp.units, header)
    factor = _unit_factor(wp.units, s.units)
    scaled_path = scale_path(path, factor)
    s = with_default_safe_z(s, bezier_top(scaled_path))
    if machine is None:
        # Planned and printed window by window: only the printed counts of the moves are held whole
        # (every check is made on them before the first line is written).
        table = table_of_windows(plan_windows(scaled_path, s), s)
        with atomic_output(output) as stream:
            write_program(stream, table, s)
        return None
    from toolpath.motion.choose import fastest
    scaled = scale_curves(path.curve().pieces(), factor)
    text, motion = fastest(lambda settings: render_curves(scaled, settings), s, machine, wp.source)
    with atomic_output(output) as stream:
        stream.write(text)
    return motion


def write_timed_output(params: dict, output, times, positions, source: str = "<input>",
                       input_units: str | None = None, alpha: float = 0.5, certification=None) -> None:
    """G-code for timed keyframes (for the keyframes command path): G93 moves through ``positions``.

    ``params`` is the command's ``ctx.params`` (the G-code options are read from it by name);
    ``times`` in seconds, one per position; each move's F is 1 / its duration in minutes.
    """
    from toolpath.gcode import render_timed
    from toolpath.io.output import atomic_output
    opts = params["gcode"] if "gcode" in params else {name: params.get(name) for name in NAMES}
    if opts.get("arcs") or opts.get("splines"):
        raise UsageError("timed keyframes are written as G93 G1 moves; --arcs/--splines do not apply")
    header = {"input": source, "waypoints": len(positions), "alpha": alpha, "certification": certification}
    s = settings_from(opts, params.get("tolerance"), params.get("decimals"), input_units, header)
    factor = _unit_factor(input_units, s.units)
    text = render_timed(np.asarray(times, float), np.asarray(positions, float) * factor, s)
    with atomic_output(output) as stream:
        stream.write(text)
