"""Saving a figure as PNG or SVG, with the affine map from the picture plane to pixels in its metadata
(PNG text chunk ``toolpath:axes``, SVG ``dc:description``), so a test — or a person — can find the curve
in the picture.
"""

from __future__ import annotations

import json

from toolpath.errors import UsageError

__all__ = ["FORMATS", "format_for", "pixel_transform", "save"]

FORMATS = ("png", "svg")


def pixel_transform(fig) -> dict:
    """The affine map from picture-plane coordinates to pixels of the saved image (y down).

    ``{"scale": [sx, sy], "offset": [tx, ty], "size": [width, height]}``: a projected point ``(u, v)``
    is at column ``sx·u + tx``, row ``sy·v + ty``.
    """
    fig.canvas.draw()  # applies the equal aspect, fixing the limits
    ax = fig.axes[0]
    width, height = fig.canvas.get_width_height()
    (x0, y0), (x1, y1) = ax.transData.transform([[0.0, 0.0], [1.0, 1.0]])
    return {"scale": [float(x1 - x0), float(-(y1 - y0))], "offset": [float(x0), float(height - y0)],
            "size": [int(width), int(height)]}


def save(fig, stream, fmt: str, view: str = "xy") -> dict:
    """Write ``fig`` as PNG or SVG to the binary ``stream``; returns :func:`pixel_transform`."""
    if fmt not in FORMATS:
        raise UsageError(f"plot writes {' or '.join(FORMATS)}, not {fmt!r}")
    info = dict(pixel_transform(fig), view=view)
    text = json.dumps(info)
    if fmt == "png":
        fig.savefig(stream, format="png", dpi=fig.dpi,
                    metadata={"Software": "toolpath", "toolpath:axes": text})
    else:
        import matplotlib
        with matplotlib.rc_context({"svg.hashsalt": "toolpath", "svg.fonttype": "none"}):
            fig.savefig(stream, format="svg", dpi=fig.dpi,
                        metadata={"Date": None, "Creator": "toolpath", "Description": text})
    return info


def format_for(path: str | None, to: str | None) -> str:
    """``png`` or ``svg`` from ``--to`` or the output's extension."""
    import os
    if to:
        return to
    ext = os.path.splitext(path or "")[1].lower().lstrip(".")
    if ext in FORMATS:
        return ext
    raise UsageError(f"cannot tell the picture format from {path!r}: name the output FILE.png or "
                     "FILE.svg, or give --to png|svg")
