"""Writers for sampled polylines (CSV, JSON, SVG) and for the Bézier curve itself (JSON).

``pieces`` is a list of ``(points, closed)``; pieces of one path meet at exact-stop corners, so CSV
writes them as one continuous polyline (the shared corner once) and JSON keeps them apart.
Numbers are written in the shortest form that reads back to the same double (formatted by orjson, about
five times faster than Python's repr: at 10⁶ points the writer was most of ``smooth --step``'s time),
unless ``decimals`` fixes them; a non-finite value is a bug and is refused before anything is written.
Every writer writes as it goes, :data:`CHUNK` rows at a time: the text of the whole output (hundreds of
megabytes at 10⁶ points) is never held at once, and any chunk size gives the same bytes.
"""

from __future__ import annotations

import numpy as np
import orjson

__all__ = ["AXES", "CHUNK", "check_finite", "joined", "json_value", "rounded", "write_csv", "write_json",
           "write_json_doc", "write_json_items", "write_polyline_csv", "write_svg", "write_table"]

AXES = ("x", "y", "z")
#: Rows formatted at once by every writer (``chunk=None``): some megabytes of text.
CHUNK = 1 << 16


def check_finite(arrays) -> None:
    """Refuse (ValueError) a non-finite number in any of ``arrays``: a bug upstream, never written."""
    for a in arrays:
        if not np.isfinite(a).all():
            raise ValueError("refusing to write a non-finite coordinate")


def joined(pieces) -> np.ndarray:
    """All pieces as one polyline: the first point of each later piece repeats the last of the one before."""
    arrays = [p for p, _ in pieces if len(p)]
    parts = arrays[:1] + [p[1:] if np.array_equal(p[0], prev[-1]) else p
                          for p, prev in zip(arrays[1:], arrays[:-1])]
    return np.concatenate(parts)


def _shortest_rows(rows: np.ndarray) -> str:
    """CSV lines for a float array (k, dim), each number in its shortest round-trip form: orjson writes
    the array as ``[[x,y],[x,y]]``, whose row brackets become line breaks."""
    text = orjson.dumps(np.ascontiguousarray(rows, dtype=np.float64), option=orjson.OPT_SERIALIZE_NUMPY)
    return text[2:-2].replace(b"],[", b"\n").decode("ascii")


def _smallest_nonzero(decimals: int) -> float:
    """The smallest magnitude that does not print as zero at ``decimals`` (formatting rounds correctly, so
    it is monotone: everything below prints as zero). Half a unit of the last digit, or the double just
    above it where that half prints as zero (a tie rounded to even, or a half that rounds down)."""
    t = 0.5 * 10.0 ** -decimals
    return t if float(format(t, f".{decimals}f")) != 0 else float(np.nextafter(t, np.inf))


def _fixed_rows(rows: list, dim: int, decimals: int) -> list[str]:
    """CSV lines for ``rows`` (lists of floats) at fixed decimals; f-strings in a comprehension are the
    fastest here."""
    fmt = f".{decimals}f"
    if dim == 2:
        return [f"{x:{fmt}},{y:{fmt}}" for x, y in rows]
    if dim == 3:
        return [f"{x:{fmt}},{y:{fmt}},{z:{fmt}}" for x, y, z in rows]
    return [",".join(format(v, fmt) for v in r) for r in rows]


def write_csv(stream, pieces, decimals: int | None = None, chunk: int | None = None) -> None:
    write_polyline_csv(stream, joined(pieces), decimals, chunk)


def write_polyline_csv(stream, points: np.ndarray, decimals: int | None = None, chunk: int | None = None) -> None:
    """One polyline as CSV under the header x,y(,z)."""
    dim = points.shape[1]
    write_table(stream, points, AXES[:dim] if dim <= 3 else [f"c{i}" for i in range(dim)], decimals, chunk)


def write_table(stream, points: np.ndarray, names, decimals: int | None = None,
                chunk: int | None = None) -> None:
    """Rows of ``points`` as CSV under the header ``names``, in chunks."""
    check_finite([points])
    dim, chunk = points.shape[1], chunk or CHUNK
    stream.write(",".join(names) + "\n")
    for start in range(0, len(points), chunk):
        rows = points[start:start + chunk] + 0.0      # -0.0 + 0.0 is 0.0: no "-0.0" in the output
        if decimals is None:
            stream.write(_shortest_rows(rows))
        else:                                         # nor "-0.000" for values that round to zero
            rows[np.abs(rows) < _smallest_nonzero(decimals)] = 0.0
            stream.write("\n".join(_fixed_rows(rows.tolist(), dim, decimals)))
        stream.write("\n")


def rounded(a: np.ndarray, decimals: int | None) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a if decimals is None else np.round(a, decimals) + 0.0     # + 0.0: no -0.0


def write_json_doc(stream, doc) -> None:
    """``doc`` (numpy arrays allowed) as one line of compact JSON, numbers in shortest round-trip form."""
    stream.write(orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY).decode("ascii"))
    stream.write("\n")


def json_value(value) -> str:
    """One value as compact JSON text, numbers in shortest round-trip form (as :func:`write_json_doc`)."""
    return orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY).decode("ascii")


def write_json_items(stream, rows: np.ndarray, decimals: int | None = None, chunk: int | None = None,
                     sep: bool = False) -> bool:
    """The items of ``rows`` (a float array, along its first axis) as the comma-separated inside of a JSON
    array, formatted ``chunk`` items at a time (``rounded`` to ``decimals`` first); ``sep``: an item was
    written before, so a comma comes first. orjson formats each number on its own, so a chunk's text
    ``[a,b]`` without its brackets is exactly its part of the whole array's text. Returns whether an
    item has now been written (the next call's ``sep``)."""
    chunk = chunk or CHUNK
    for start in range(0, len(rows), chunk):
        text = orjson.dumps(rounded(rows[start:start + chunk], decimals), option=orjson.OPT_SERIALIZE_NUMPY)
        stream.write(("," if sep else "") + text[1:-1].decode("ascii"))
        sep = True
    return sep


def write_json(stream, pieces, alpha: float, decimals: int | None = None, chunk: int | None = None) -> None:
    """``{"alpha", "pieces": [{"closed", "points": [[x, y], …]}]}`` on one line, written as it goes."""
    check_finite(p for p, _ in pieces)
    stream.write('{"alpha":' + json_value(alpha) + ',"pieces":[')
    for i, (p, closed) in enumerate(pieces):
        stream.write(("," if i else "") + '{"closed":' + json_value(bool(closed)) + ',"points":[')
        write_json_items(stream, p, decimals, chunk)
        stream.write("]}")
    stream.write("]}\n")


def write_svg(stream, pieces, waypoints: np.ndarray | None = None, size: float = 800.0,
              chunk: int | None = None) -> None:
    """An SVG picture of the polyline (x right, y up), scaled to fit ``size`` pixels, written as it goes."""
    chunk = chunk or CHUNK
    check_finite(p for p, _ in pieces)
    drawn = [p[:, :2] for p, _ in pieces] + ([np.asarray(waypoints, float)[:, :2]]
                                            if waypoints is not None and len(waypoints) else [])
    drawn = [d for d in drawn if len(d)]
    # Everything drawn (the waypoints too) is fitted into the picture, in coordinates divided by a power
    # of two above their magnitude: differences cannot overflow at 1e308, and a picture of one point (a
    # --count 2 of a closed path) or of points that differ by rounding only is centred, never scaled to
    # infinity. Bounds array by array: all points are never copied into one.
    big = max((float(np.abs(d).max()) for d in drawn), default=0.0)
    unit = 2.0 ** np.ceil(np.log2(big)) if big > 0 else 1.0
    if drawn:
        lo = np.min([d.min(axis=0) for d in drawn], axis=0) / unit
        hi = np.max([d.max(axis=0) for d in drawn], axis=0) / unit
    else:
        lo = hi = np.zeros(2)
    extent = float((hi - lo).max()) if drawn else 0.0
    margin = 0.05 * size
    scale = (size - 2 * margin) / extent if extent > 1e-12 else 0.0
    centre = np.where(scale > 0, 0.0, 0.5 * (size - 2 * margin))

    def xy(p):                 # pixels x, y, x, y, … as Python floats: one %-format takes them all
        q = (p[:, :2] / unit - lo) * scale + centre
        return tuple(np.column_stack([q[:, 0] + margin, size - margin - q[:, 1]]).ravel().tolist())

    stream.write(f'<svg xmlns="http://www.w3.org/2000/svg" width="{size:.0f}" height="{size:.0f}" '
                 f'viewBox="0 0 {size:.0f} {size:.0f}">\n'
                 '<rect width="100%" height="100%" fill="white"/>\n')
    for p, closed in pieces:
        tag = "polygon" if closed else "polyline"
        stream.write(f'<{tag} points="')
        for start in range(0, len(p), chunk):
            rows = p[start:start + chunk]
            stream.write((" " if start else "") + (" ".join(["%.3f,%.3f"] * len(rows)) % xy(rows)))
        stream.write('" fill="none" stroke="#1f5fbf" stroke-width="1.5"/>\n')
    if waypoints is not None and len(waypoints):
        waypoints = np.asarray(waypoints, float)
        for start in range(0, len(waypoints), chunk):
            rows = waypoints[start:start + chunk]
            stream.write(('<circle cx="%.3f" cy="%.3f" r="2.5" fill="#c0392b"/>\n' * len(rows)) % xy(rows))
    stream.write("</svg>\n")
