"""What ``toolpath smooth`` writes: the output format from OUT's name, then the curve certified (and
sampled alongside where it can be) and written as a polyline (CSV, JSON, SVG), Bézier JSON or G-code, with
the report; every output put in place at once."""

from __future__ import annotations

import os

import click

from toolpath import pipeline
from toolpath.cli_common import warn
from toolpath.errors import UsageError
from toolpath.io.output import STDOUT, atomic_output

__all__ = ["MESH_EXTENSIONS", "OUTPUT_BY_EXTENSION", "OUTPUT_FORMATS", "PICTURE_EXTENSIONS", "finish",
           "output_format", "write_curve"]

OUTPUT_FORMATS = ("csv", "json", "svg", "bezier", "gcode", "trajectory")
OUTPUT_BY_EXTENSION = {".csv": "csv", ".txt": "csv", ".json": "json", ".svg": "svg",
                       ".nc": "gcode", ".ngc": "gcode", ".gcode": "gcode", ".tap": "gcode"}
#: Extensions of formats smooth does not write: refused rather than filled with CSV (``--to`` overrides).
PICTURE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".gif", ".bmp", ".tif", ".tiff", ".webp", ".pdf", ".eps",
                      ".ps")
MESH_EXTENSIONS = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf", ".3mf", ".step", ".stp", ".dxf")


def output_format(output, to) -> str:
    """smooth's output format: ``--to``, else OUT's extension, else csv.

    An extension naming a format smooth does not write (a picture, a mesh) is refused: filling
    ``pic.png`` with CSV helps nobody."""
    if to or not output or output == STDOUT:
        return to or "csv"
    ext = os.path.splitext(output)[1].lower()
    if ext in PICTURE_EXTENSIONS:
        raise UsageError(f"{output}: smooth does not draw pictures; use `toolpath plot INPUT -o {output}`, "
                         "or give --to csv|json|svg|bezier|gcode to write that format under this name")
    if ext in MESH_EXTENSIONS:
        raise UsageError(f"{output}: smooth writes csv, json, svg, bezier or gcode, not a {ext[1:]} file; "
                         "choose one with --to")
    return OUTPUT_BY_EXTENSION.get(ext, "csv")

def write_curve(ctx, prep, fmt, outs, out, report, *, corners, overlaps, obs, clearance, count, step,
                tolerance, decimals, gcode, machine, quiet) -> None:
    """Certify ``prep`` by the policies and write the curve as ``fmt`` to ``out`` (the report to
    ``report`` when asked for), then put every output of ``outs`` in place."""
    from toolpath import progress
    bar = progress.for_cli(bool(quiet))          # stderr only, and only on a terminal
    try:
        progress.report(bar, "certifying", 0, 1)
        if fmt in ("gcode", "bezier"):
            cert = pipeline.certify_path(prep, corners, overlaps, obs, clearance)
        else:                                    # the samples are taken alongside where they can be
            cert, samples = pipeline.certify_and_sample(prep, corners, overlaps, obs, clearance, count=count,
                                                        step=step, tolerance=tolerance)
        progress.report(bar, "certifying", 1, 1)
    finally:
        if bar is not None:
            bar.close()
    if not cert.certified:
        warn(ctx, "the curve is not certified (" + "; ".join(cert.notes or ["a rule was ignored"]) + ")")
    elif cert.crossings_allowed:
        warn(ctx, cert.notes[-1])
    if fmt == "gcode":
        from toolpath.gcode.cli_glue import write_gcode_output
        from toolpath.report import certification_status
        motion_report = write_gcode_output(out, prep, cert.path, gcode, tolerance,
                                           decimals, certification_status(cert), machine)
        for message in (motion_report or {}).get("warnings", []):
            warn(ctx, message)
        finish(outs, report, cert, prep, motion=motion_report)
        return
    if fmt == "bezier":
        from toolpath.io.bezier import write_bezier
        with atomic_output(out) as stream:
            write_bezier(stream, cert.path, decimals)         # window by window: never the whole curve
        finish(outs, report, cert, prep)
        return
    bar = progress.for_cli(bool(quiet))
    try:
        progress.report(bar, "sampling", 0, 1)
        sampling = samples()
        progress.report(bar, "sampling", 1, 1)
        pieces = sampling.pieces
        from toolpath.io import polyline
        progress.report(bar, "writing", 0, 1)
        with atomic_output(out) as stream:
            if fmt == "csv":
                polyline.write_polyline_csv(stream, sampling.points, decimals)
            elif fmt == "json":
                polyline.write_json(stream, pieces, prep.alpha, decimals)
            else:
                polyline.write_svg(stream, pieces, prep.waypoints.points)
        progress.report(bar, "writing", 1, 1)
    finally:
        if bar is not None:
            bar.close()
    if sampling.last_step is not None and not quiet:
        click.echo(f"toolpath: info: length {sampling.length:.17g}, {sampling.written(fmt)} samples, final "
                   f"step {sampling.last_step:.17g} (step {step:g})", err=True)
    finish(outs, report, cert, prep, length=sampling.length, samples=sampling.written(fmt))


def finish(outs, report, cert, prep, length=None, samples=None, motion=None) -> None:
    """Write the report (when asked for; ``motion``: the predicted cycle time on a machine), then put
    every output in place at once."""
    if report is not None:
        import json

        from toolpath.report import make_report
        content = make_report(cert, prep, length=length, samples=samples)
        if motion is not None:
            content["motion"] = motion
        with atomic_output(report) as stream:
            json.dump(content, stream, indent=1)
            stream.write("\n")
    outs.commit()
