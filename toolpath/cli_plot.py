"""What ``toolpath plot`` does: the curve built as ``smooth`` builds it from the same options (so the
picture shows the curve you get), drawn with what the certifier found, to PNG or SVG."""

from __future__ import annotations

import os

from toolpath import pipeline
from toolpath.cli_common import load, load_clearance, open_outputs, warn
from toolpath.errors import NotCertifiedError, UsageError
from toolpath.io.output import atomic_output

__all__ = ["plot_input"]


def plot_input(ctx, input, output, to, input_format, columns, alpha, closed, merge_tol, quiet, view, bounds,
               compare_alpha, obstacles, title, corners, overlaps, clearance) -> None:
    """Draw INPUT to ``output`` (the options of ``toolpath plot``)."""
    from toolpath import plot as plotting
    from toolpath import progress

    if output == "-" and not to:
        raise UsageError("-o - writes the picture to stdout: say which format with --to png|svg")
    fmt = plotting.format_for(output, to)
    outs = open_outputs(ctx, [("INPUT", input)] + [("--obstacles", m) for m in obstacles])
    out = outs.add(output, "-o", binary=True)
    alphas = plotting.parse_alphas(compare_alpha) if compare_alpha is not None else []
    plotting.require_matplotlib()
    bar = progress.for_cli(quiet)
    try:
        prep = load(ctx, input, input_format, columns, alpha, closed, merge_tol)
        obs = None
        if obstacles:
            from toolpath.obstacles import load_obstacles
            obs = load_obstacles(obstacles)
        if clearance is not None:
            obs, clearance = load_clearance(obstacles, clearance)
        progress.report(bar, "certifying", 0, 1)
        try:
            cert = pipeline.certify_path(prep, corners, overlaps, obs if clearance is not None else None,
                                         clearance)
            curves = cert.pieces
        except NotCertifiedError as exc:
            if "error" in (corners, overlaps):
                raise
            # Nothing can repair it: show the path as given, and why (that is what a picture is for).
            warn(ctx, f"not certified: {exc}; the picture shows the path as given, with its violations")
            cert = pipeline.certify_as_given(prep, obs if clearance is not None else None, clearance)
            curves = cert.pieces
        progress.report(bar, "certifying", 1, 1)
        dim = prep.waypoints.points.shape[1]
        if view is None:
            view = "xy"
        elif dim == 2 and view in ("xz", "yz"):
            warn(ctx, f"the path is 2D (z = 0): --view {view} shows it edge-on")
        scene = plotting.Scene(prep.waypoints.points, curves,
                               title=title if title is not None else
                               os.path.basename(prep.waypoints.source))
        scene.marks = plotting.marks_from_certificate(cert)
        scene.certified = bool(cert.certified) and bool(
            (cert.clearance or {}).get("certified", True))
        scene.compare = [(a, plotting.with_alpha(curves, a)) for a in alphas]
        if obs is not None:
            scene.obstacles = [obs.triangles]
        if bounds:
            scene.regions = plotting.regions_of(curves)
        scene.subtitle = plotting.describe(scene, view)
        fig = plotting.draw(scene, view, progress=bar)
        with atomic_output(out, binary=True) as stream:
            plotting.save(fig, stream, fmt, view)
        outs.commit()
    finally:
        if bar is not None:
            bar.close()
