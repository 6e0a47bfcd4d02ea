"""What the commands of the command line share: warnings on stderr, the input read into prepared
waypoints, the clearance options checked and loaded, and the run's outputs."""

from __future__ import annotations

import click

from toolpath import pipeline
from toolpath.errors import UsageError
from toolpath.io import read_waypoints
from toolpath.io.output import Outputs

__all__ = ["load", "load_clearance", "open_outputs", "warn"]


def warn(ctx, message: str) -> None:
    if not ctx.find_root().params.get("quiet") and not ctx.params.get("quiet"):
        click.echo(f"toolpath: warning: {message}", err=True)

def load_clearance(obstacles, clearance):
    """(Obstacles, C) from the options, or (None, None) when not asked for."""
    if not obstacles and clearance is None:
        return None, None
    if not obstacles:
        raise UsageError("--clearance needs at least one --obstacles MESH")
    if clearance is None:
        raise UsageError("--obstacles needs --clearance C (the distance to keep from them)")
    if not (clearance > 0 and clearance < float("inf")):
        raise UsageError(f"--clearance must be a positive number, got {clearance}")
    from toolpath.obstacles import load_obstacles
    return load_obstacles(obstacles), clearance

def load(ctx, path, input_format, columns, alpha, closed, merge_tol, time_column=None):
    from toolpath import progress
    bar = progress.for_cli(bool(ctx.params.get("quiet")))     # stderr only, and only on a terminal
    try:
        progress.report(bar, "reading", 0, 1)
        wp = read_waypoints(path, input_format, columns, time_column)
        progress.report(bar, "reading", 1, 1)
    finally:
        if bar is not None:
            bar.close()
    prep = pipeline.prepare(wp, alpha, closed, merge_tol)
    for message in prep.warnings:
        warn(ctx, message)
    return prep


def open_outputs(ctx, inputs) -> Outputs:
    """The run's outputs; whatever ends the command before ``commit`` removes their temporary files."""
    outs = Outputs([(label, path) for label, path in inputs if path is not None])
    ctx.call_on_close(outs.abort)
    return outs
