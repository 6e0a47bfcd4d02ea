"""The command line: parse options, call the library, map errors to exit codes (DESIGN.md).

Exit codes: 0 done; 2 usage error; 3 bad input; 4 not certified (policy ``error``, or ``check`` found a
violation); 1 only for a bug; 128 + n stopped by signal n (``toolpath.io.output``). Messages go to stderr;
stdout carries only the output.
"""

from __future__ import annotations

import os
import sys

import click

from toolpath import pipeline
from toolpath.cli_common import load, load_clearance, open_outputs, warn
from toolpath.cli_plot import plot_input
from toolpath.cli_smooth import OUTPUT_FORMATS, output_format, write_curve
from toolpath.errors import ToolpathError, UsageError
from toolpath.gcode.cli_glue import NAMES as GCODE_NAMES
from toolpath.gcode.dialects import DIALECT_NAMES
from toolpath.gcode.cli_glue import check_before_planning, gcode_options
from toolpath.io import INPUT_FORMATS
from toolpath.io.output import STDOUT
from toolpath.motion.cli_trajectory import output_kind, smooth_trajectory, trajectory_options
from toolpath.waypoints import DEFAULT_MERGE_TOL

__all__ = ["Group", "check", "clearance_options", "cli", "input_options", "main", "plot", "policy_options",
           "smooth"]


class Group(click.Group):
    """Maps :class:`ToolpathError` to its exit code with a one-line message, never a traceback."""

    def main(self, *args, **kwargs):
        try:
            return super().main(*args, **kwargs)
        except ToolpathError as exc:      # raised outside a command: writing --help or --version
            click.echo(f"toolpath: error: {exc}", err=True)
            sys.exit(exc.exit_code)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except ToolpathError as exc:
            click.echo(f"toolpath: error: {exc}", err=True)
            ctx.exit(exc.exit_code)
        except BrokenPipeError:
            # The reader of our stdout went away (`| head`): not an error of ours.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            ctx.exit(0)
        except MemoryError:
            click.echo("toolpath: error: out of memory", err=True)
            ctx.exit(1)
        except OSError as exc:
            if exc.filename is None or os.environ.get("TOOLPATH_DEBUG"):
                return self._internal_error(ctx, exc)
            # A file the system refused us (rights, a full disk, a vanished directory): the user's to fix.
            click.echo(f"toolpath: error: {exc.filename}: {(exc.strerror or 'cannot use it').lower()}",
                       err=True)
            ctx.exit(2)
        except (click.exceptions.Exit, click.ClickException, click.Abort):
            raise
        except Exception as exc:  # a bug: say so plainly; the traceback only on request
            return self._internal_error(ctx, exc)

    @staticmethod
    def _internal_error(ctx, exc):
        if os.environ.get("TOOLPATH_DEBUG"):
            raise exc
        click.echo(f"toolpath: internal error (a bug, please report it): "
                   f"{type(exc).__name__}: {exc}", err=True)
        ctx.exit(1)


def input_options(f):
    """Options that say how to read the input and shape the curve (shared by every command)."""
    options = [
        click.option("--input-format", type=click.Choice(INPUT_FORMATS), default=None,
                     help="Force the input format (default: from the extension, else from the content)."),
        click.option("--columns", metavar="COLS", default=None,
                     help="Coordinate columns by header name or 0-based index, e.g. 'x,y,z' or '0,1'. "
                          "Default: x,y[,z] by name, else the first 2-3 numeric columns."),
        click.option("--alpha", type=float, default=0.5, show_default=True,
                     help="Knot exponent of Eq. 1: 0 uniform, 0.5 centripetal, 1 chordal."),
        click.option("--closed", is_flag=True,
                     help="The path is a loop: the curve wraps from the last waypoint to the first."),
        click.option("--merge-tol", type=float, default=DEFAULT_MERGE_TOL, show_default=True,
                     help="Merge consecutive waypoints closer than this fraction of the path's "
                          "bounding-box diagonal."),
        click.option("-q", "--quiet", is_flag=True, help="No warnings or progress on stderr."),
    ]
    for option in reversed(options):
        f = option(f)
    return f


def clearance_options(f):
    """--obstacles MESH (repeatable) and --clearance C: certify the curve at least C from the meshes."""
    f = click.option("--clearance", type=float, default=None, metavar="C",
                     help="Required distance of every point of the curve from the --obstacles meshes "
                          "(input units). Certified by the paper's §4 bound, else by a dense check; "
                          "edges are refined where needed; exit 4 when a polygon edge itself is closer.")(f)
    f = click.option("--obstacles", "obstacles", metavar="MESH", multiple=True,
                     help="Obstacle mesh (STL, OBJ, PLY, OFF, GLB ... anything trimesh loads); repeatable. "
                          "A 2D path lies in the plane z = 0.")(f)
    return f

def policy_options(corners_help: str, overlaps_help: str):
    """``--corners split|error|ignore`` and ``--overlaps refine|error|ignore`` (paper §5 rules)."""
    def decorate(f):
        f = click.option("--overlaps", type=click.Choice(("refine", "error", "ignore")), default="refine",
                         show_default=True, help=overlaps_help)(f)
        return click.option("--corners", type=click.Choice(("split", "error", "ignore")), default="split",
                            show_default=True, help=corners_help)(f)
    return decorate
@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="toolpath")
def cli():
    """Turn waypoints into smooth, certified centripetal Catmull-Rom tool paths.

    Input: CSV (any common delimiter, header optional), a planner's whitespace matrix (OMPL
    printAsMatrix), JSON, or the G0/G1 moves of a G-code program; a file or '-' for stdin.
    """


@cli.command()
@click.argument("input", metavar="INPUT")
@click.option("-o", "--output", metavar="OUT", default=None,
              help="Output file; '-' or absent: stdout. Checked before any work (never the input, a directory "
                   "or a device); written atomically (temporary file, then rename).")
@click.option("--to", "to", type=click.Choice(OUTPUT_FORMATS), default=None,
              help="Output format (default: from OUT's extension, else csv). 'bezier' writes the curve "
                   "itself as JSON.")
@input_options
@click.option("--count", type=click.IntRange(min=2), default=None,
              help="Sample N points at equal arc-length spacing over the whole path, both ends included.")
@click.option("--step", type=float, default=None,
              help="Sample at arc-length spacing S from the start of every piece, its end included (the "
                   "final, shorter step is reported on stderr).")
@click.option("--tolerance", type=float, default=None, metavar="E",
              help="Polyline (or G-code) whose distance from the curve never exceeds E; default for "
                   "polylines: 1e-3 x the waypoints' bounding-box diagonal.")
@click.option("--time-column", "time_column", metavar="NAME", default=None,
              help="The rows are timed keyframes (paper §7.1): NAME is the time column, the curve is "
                   "parameterized by time only; output rows are t,x,y[,z] (needs alpha >= 0.5).")
@click.option("--rate", type=float, default=None, metavar="HZ",
              help="With --time-column: positions at HZ samples per time unit (default: at the keyframe "
                   "times). With --to trajectory: samples per second.")
@click.option("--decimals", type=click.IntRange(0, 17), default=None,
              help="Fixed decimals for coordinates (default: shortest exact form).")
@policy_options("A vertex whose angle is <= 60° (paper §5 adjacent rule): split the path there into "
                "pieces meeting at an exact-stop corner, exit 4, or go on uncertified.",
                "Bounding regions of non-adjacent segments overlap (§5 global rule): subdivide the "
                "offending edges (every waypoint stays) until certified, exit 4, or go on uncertified.")
@click.option("--report", "report_path", metavar="FILE.json", default=None,
              help="Write the certification report (the keys of `check --json`) to FILE, atomically, "
                   "together with OUT; '-': stdout (the curve then needs -o FILE).")
@gcode_options
@clearance_options
@trajectory_options
@click.pass_context
def smooth(ctx, input, output, to, input_format, columns, alpha, closed, merge_tol, quiet, count, step,
           tolerance, time_column, rate, decimals, corners, overlaps, report_path, gcode, obstacles,
           clearance, motion):
    """Smooth INPUT into a curve and write it as a polyline or as Bézier segments."""
    if sum(x is not None for x in (count, step, tolerance)) > 1:
        raise UsageError("--count, --step and --tolerance exclude each other")
    if step is not None and not (step > 0 and step < float("inf")):
        raise UsageError(f"--step must be a positive number, got {step}")
    if tolerance is not None and not (tolerance > 0 and tolerance < float("inf")):
        raise UsageError(f"--tolerance must be a positive number, got {tolerance}")
    # Every output checked (and its temporary file made) before any work; committed together at the end.
    fmt = output_format(output, to)
    trajectory = fmt == "trajectory"
    timed = (time_column is not None or rate is not None) and not trajectory
    if fmt in ("gcode", "bezier") and not timed and (count is not None or step is not None):
        # Neither output is a list of samples: refuse rather than silently ignore the option.
        raise UsageError(f"--{'count' if count is not None else 'step'} samples a polyline; "
                         + ("G-code moves are planned within --tolerance (G1 lines, --arcs or --splines)"
                            if fmt == "gcode" else "--to bezier writes the curve's own Bezier segments")
                         + ": drop it, or write csv/json/svg")
    given = [n for n in GCODE_NAMES if ctx.get_parameter_source(n) in (click.core.ParameterSource.COMMANDLINE,
                                                                       click.core.ParameterSource.ENVIRONMENT)]
    if given and fmt in ("csv", "json", "svg", "bezier"):
        # A G-code option with another output would be silently ignored (an --envelope never checked).
        flags = ", ".join("--" + n.replace("_", "-") for n in given)
        raise UsageError(f"{flags} appl{'ies' if len(given) == 1 else 'y'} to G-code output (-o FILE.nc or "
                         f"--to gcode), not to {fmt}: drop {'it' if len(given) == 1 else 'them'} or write "
                         "G-code")
    if timed and report_path is not None:
        raise UsageError("--report does not apply to timed keyframes (nothing is certified there)")
    outs = open_outputs(ctx, [("INPUT", input), ("--preamble", gcode["preamble"]),
                              ("--postamble", gcode["postamble"])] + [("--obstacles", m) for m in obstacles])
    if report_path == STDOUT and output in (None, STDOUT):
        raise UsageError("--report -: standard output already carries the curve (no -o FILE); write the "
                         "curve with -o FILE, or the report with --report FILE")
    out = outs.add(output, "-o")
    report = outs.add(report_path, "--report") if report_path is not None else None
    if fmt == "gcode" or (trajectory and output_kind(output) == "gcode"):
        from toolpath.gcode.cli_glue import read_text_options
        read_text_options(gcode)
    machine = None
    if motion["machine"] is not None and not trajectory:
        if fmt != "gcode":
            raise UsageError(f"--machine applies to G-code output (the fastest program for the machine, "
                             f"its predicted cycle time) and to --to trajectory, not to {fmt}")
        from toolpath.motion import load_machine
        machine = load_machine(motion["machine"])
        if machine.controller in DIALECT_NAMES and gcode["dialect"] != machine.controller:
            if "dialect" in given:
                warn(ctx, f"--dialect {gcode['dialect']} on a {machine.controller} machine: the program may "
                          f"use words {machine.controller} does not accept (e.g. G64 P, G5)")
            else:       # a Grbl machine gets a Grbl program unless told otherwise
                gcode["dialect"] = machine.controller
    if trajectory:                               # the time-optimal motion (toolpath.motion)
        smooth_trajectory(lambda: load(ctx, input, input_format, columns, alpha, closed, merge_tol),
                          lambda message: warn(ctx, message), output, out, motion["machine"], rate, decimals,
                          corners, overlaps, report, gcode, *load_clearance(obstacles, clearance),
                          conflicts=[n for n, v in (("--count", count), ("--step", step), ("--tolerance",
                                     tolerance), ("--time-column", time_column)) if v is not None])
        outs.commit()
        return
    if timed:
        from toolpath.cli_keyframes import smooth_timed
        smooth_timed(lambda message: warn(ctx, message), input, out, fmt, input_format, columns,
                     alpha, closed, time_column, rate, decimals, count, step, tolerance,
                     gcode_params=ctx.params)
        outs.commit()
        return
    prep = load(ctx, input, input_format, columns, alpha, closed, merge_tol)
    check_before_planning(fmt, prep, gcode, tolerance, decimals)   # e.g. --safe-z below the waypoints
    from toolpath.sizes import size_refusal   # too many points: refused before any curve work
    problem = size_refusal(prep.waypoints.points, closed, step, count) if fmt in ("csv", "json", "svg") else None
    if problem:
        raise UsageError(problem)
    obs, clearance = load_clearance(obstacles, clearance)
    write_curve(ctx, prep, fmt, outs, out, report, corners=corners, overlaps=overlaps, obs=obs,
                clearance=clearance, count=count, step=step, tolerance=tolerance, decimals=decimals,
                gcode=gcode, machine=machine, quiet=quiet)


@cli.command()
@click.argument("input", metavar="INPUT")
@input_options
@click.option("--json", "as_json", is_flag=True, help="Print the JSON report instead of the summary.")
@clearance_options
@click.pass_context
def check(ctx, input, input_format, columns, alpha, closed, merge_tol, quiet, as_json, obstacles, clearance):
    """Certify INPUT as given, repairing nothing (paper §3-5): exit 0 certified, 4 not.

    Checks the local rule (Theorems 1-3), the adjacent rule (every vertex angle > 60°) and the global
    rule (bounding regions of non-adjacent segments do not overlap). Lists every violation with its
    waypoint index (0-based, as in the input) and input line.
    """
    import json

    from toolpath.io.output import require_stdin
    from toolpath.report import make_report, summary_text
    if input == STDOUT:
        require_stdin("INPUT")
    prep = load(ctx, input, input_format, columns, alpha, closed, merge_tol)
    cert = pipeline.certify_as_given(prep)   # the curve as given: no repairs (obstacles below)
    obs, clearance = load_clearance(obstacles, clearance)
    if obs is not None:                      # the curve as given: no refinement
        from toolpath.clearance import check_clearance, clearance_summary
        cert.clearance = clearance_summary(cert, check_clearance([cert.curve], obs, clearance), obs)
    report = make_report(cert, prep)
    click.echo(json.dumps(report, indent=1) if as_json else summary_text(report))
    ctx.exit(0 if report["certified"] else 4)


@cli.command()
@click.argument("input", metavar="INPUT")
@click.option("-o", "--output", metavar="FILE", required=True,
              help="The picture: FILE.png or FILE.svg ('-' with --to: stdout). Written atomically.")
@click.option("--to", "to", type=click.Choice(("png", "svg")), default=None,
              help="Picture format (default: from FILE's extension).")
@input_options
@click.option("--view", type=click.Choice(("xy", "xz", "yz", "iso")), default=None,
              help="Projection of a 3D path (default: xy; iso looks from (1,-1,1)).")
@click.option("--bounds", is_flag=True,
              help="Draw the bounding regions of §4 (boxes in 2D as in Figure 5, cylinders in 3D).")
@click.option("--compare-alpha", "compare_alpha", metavar="A,B,...", default=None,
              help="Also draw the curves of these alphas on the same polygon (Figures 1, 2, 7), "
                   "e.g. 0,0.5,1: green uniform, blue centripetal, red chordal.")
@click.option("--obstacles", "obstacles", metavar="MESH", multiple=True,
              help="Draw this mesh (STL, OBJ, PLY, ...; repeatable), projected like the path.")
@click.option("--title", default=None, help="Title of the picture (default: the input's name).")
@policy_options("As in smooth: split at vertices <= 60° (circled and labelled), exit 4, or ignore "
                "(the violations are drawn, in red).",
                "As in smooth: refine overlapping edges (inserted points drawn as purple diamonds), "
                "exit 4, or ignore (the overlapping pairs are drawn, in orange).")
@click.option("--clearance", type=float, default=None, metavar="C",
              help="As in smooth, with --obstacles: certify (and refine) the curve C away from them; "
                   "segments not certified clear are drawn in red.")
@click.pass_context
def plot(ctx, input, output, to, input_format, columns, alpha, closed, merge_tol, quiet, view, bounds,
         compare_alpha, obstacles, title, corners, overlaps, clearance):
    """Draw INPUT: waypoints, control polygon and curve, with bounds, violations and obstacles.

    The curve is built exactly as `smooth` builds it from the same options, so the picture shows the
    curve you get. Needs matplotlib: pip install 'toolpath[plot]'.
    """
    plot_input(ctx, input, output, to, input_format, columns, alpha, closed, merge_tol, quiet, view, bounds,
               compare_alpha, obstacles, title, corners, overlaps, clearance)


def main():
    from toolpath.io.output import guard_std_streams, install_signal_handlers
    from toolpath.io.stdstreams import protect_std_streams
    guard_std_streams()           # before anything opens a file: 0, 1, 2 must not be handed out
    protect_std_streams()         # a failing stdout is exit 2 (a closed pipe: 0), a failing stderr silent
    install_signal_handlers()     # SIGINT/TERM/HUP/...: temporary files removed, exit 128 + signal
    _single_threaded_blas()
    cli(prog_name="toolpath")


def _single_threaded_blas() -> None:
    """One BLAS thread for the command line. The matrix products here are small and many (arc-length
    panels); on a 2-core machine with the other core busy, OpenBLAS's second thread made `smooth --step`
    on 10⁵ waypoints 13% slower (4.9 s against 4.3 s). Library users keep their own setting."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:                     # an optional speed-up, not a requirement
        return
    threadpool_limits(1, user_api="blas")


if __name__ == "__main__":
    main()
from toolpath.motion.cli_time import time_command as _time_command  # noqa: E402

cli.add_command(_time_command)
