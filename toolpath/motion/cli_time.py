"""``toolpath time PROGRAM.nc --machine SPEC [--json]``: the predicted cycle time of any G-code program."""

from __future__ import annotations

import json

import click

__all__ = ["format_summary", "time_command"]

_BIND_NAMES = {"feed": "at the programmed feed", "machine_velocity": "capped by an axis's max rate",
               "acceleration": "accelerating (junctions, short blocks, stops)",
               "lookahead": "held back by the planner's look-ahead", "rapid": "rapids", "dwell": "dwells"}


def _lines(ranges) -> str:
    if not ranges:
        return ""
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in ranges[:3])
    word = "line" if len(ranges) == 1 and ranges[0][0] == ranges[0][1] else "lines"
    return f" ({word} {text}{', ...' if len(ranges) > 3 else ''})"


def format_summary(report: dict) -> str:
    """The human-readable summary ``toolpath time`` prints."""
    t, ideal = report["time"], report["ideal_time"]
    ratio = f", {t / ideal:.2f}x" if ideal > 0 else ""
    out = [f"predicted time {t:.2f} s (programmed feeds without acceleration: {ideal:.2f} s{ratio})",
           f"on {report['machine']['description']}",
           f"model: {report['model']}"]
    if report["blocks"]:
        out.append(f"{report['blocks']} blocks, {report['length']:.3f} mm; speed {report['min_speed'] or 0:.0f}"
                   f"-{report['max_speed']:.0f} mm/min; peak block rate "
                   f"{report['peak_block_rate'] or 0:.3g}/s; shortest block {report['shortest_block_s']:.4f} s")
    for name, b in report["binds"].items():
        share = 100 * b["time"] / t if t > 0 else 0
        out.append(f"  {share:5.1f} % of the time {_BIND_NAMES[name]}{_lines(b['lines'])}")
    return "\n".join(out)


@click.command("time")
@click.argument("program", metavar="PROGRAM")
@click.option("--machine", "machine_spec", metavar="SPEC", required=True,
              help="grbl, linuxcnc, marlin (factory settings) or a file: a Grbl $$ dump, a LinuxCNC INI "
                   "or a TOML profile (see the README's Motion section).")
@click.option("--json", "as_json", is_flag=True, help="Print the motion report as JSON.")
@click.option("-q", "--quiet", is_flag=True, help="No warnings on stderr.")
def time_command(program, machine_spec, as_json, quiet):
    """Predict how long PROGRAM (any G-code, '-' for stdin) takes on a machine.

    The controller's planner is modelled (Grbl 1.1h: junction deviation, its 15-block look-ahead,
    per-axis limits, arcs split at $12; LinuxCNC 2.9: G64 blend arcs, arc speed limits, one servo
    period per segment). Prints the time, the time at the programmed feeds without
    acceleration, speeds, the peak block rate and what limited the speed where.
    """
    from toolpath.io import read_text, source_name
    from toolpath.motion import load_machine, predict
    machine = load_machine(machine_spec)
    report = predict(read_text(program), machine, source_name(program))
    if as_json:
        click.echo(json.dumps(report, indent=2, allow_nan=False))
    else:
        click.echo(format_summary(report))
    if not quiet:                       # after the summary, which they qualify
        for w in report["warnings"]:
            click.echo(f"toolpath: warning: {w}", err=True)
