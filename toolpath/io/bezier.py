"""The Bézier curve itself as JSON (``smooth --to bezier``), written window by window.

The whole curve of 10⁶ waypoints as one array of control points and one JSON text took 1.1 GB; the
certified :class:`~toolpath.path.Path` gives it one window of segments at a time
(:meth:`~toolpath.path.Path.windows`, the same segments as the whole curve), and each window's segments
are written as they come, split where the pieces meet. The bytes do not depend on the window: orjson
formats every number on its own (:func:`~toolpath.io.polyline.write_json_items`).
"""

from __future__ import annotations

from toolpath.io.polyline import check_finite, json_value, write_json_items

__all__ = ["write_bezier"]


def write_bezier(stream, path, decimals: int | None = None, chunk: int | None = None) -> None:
    """``{"alpha", "pieces": [{"closed", "segments": [[B0, B1, B2, B3], …]}]}`` (DESIGN.md) of ``path``
    (a :class:`~toolpath.path.Path`: its windows, ``piece_offsets``, ``alpha`` and ``closed``), on one
    line. A piece is closed only when the whole path is one closed piece (a path with breaks is open).
    A non-finite control point (a bug: a Curve refuses one) is refused when its window comes."""
    ends = path.piece_offsets[1:].tolist()           # the segment each piece ends before
    stream.write('{"alpha":' + json_value(path.alpha) + ',"pieces":[{"closed":' + json_value(path.closed)
                 + ',"segments":[')
    piece, sep = 0, False
    for first, curve in path.windows():
        B = curve.bezier
        check_finite([B])
        seg, stop = first, first + len(B)
        while seg < stop:
            end = min(stop, ends[piece])
            sep = write_json_items(stream, B[seg - first:end - first], decimals, chunk, sep)
            seg = end
            if seg == ends[piece] and piece + 1 < len(ends):     # this piece ends: the next one begins
                stream.write(']},{"closed":false,"segments":[')
                piece, sep = piece + 1, False
    stream.write("]}]}\n")
