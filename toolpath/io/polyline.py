"""Writers for sampled polylines (CSV, JSON, SVG) and for the Bézier curve itself (JSON).

``pieces`` is a list of ``(points, closed)``; pieces of one path meet at exact-stop corners, so CSV
writes them as one continuous polyline (the shared corner once) and JSON keeps them apart.
Numbers are written in the shortest form that reads back to the same double (formatted by orjson, about
five times faster than Python's repr: at 10⁶ points the writer was most of ``smooth --step``'s time),
unless ``decimals`` fixes them; a non-finite value is a bug and is refused before anything is written.
"""

from __future__ import annotations

import numpy as np
import orjson

__all__ = ["AXES", "joined", "rounded", "write_bezier", "write_csv", "write_json", "write_json_doc",
           "write_polyline_csv", "write_svg", "write_table"]

AXES = ("x", "y", "z")


def _finite(arrays) -> None:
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


def write_csv(stream, pieces, decimals: int | None = None, chunk: int = 200_000) -> None:
    write_polyline_csv(stream, joined(pieces), decimals, chunk)


def write_polyline_csv(stream, points: np.ndarray, decimals: int | None = None, chunk: int = 200_000) -> None:
    """One polyline as CSV under the header x,y(,z)."""
    dim = points.shape[1]
    write_table(stream, points, AXES[:dim] if dim <= 3 else [f"c{i}" for i in range(dim)], decimals, chunk)


def write_table(stream, points: np.ndarray, names, decimals: int | None = None,
                chunk: int = 200_000) -> None:
    """Rows of ``points`` as CSV under the header ``names``, in chunks."""
    _finite([points])
    dim = points.shape[1]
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


def write_json(stream, pieces, alpha: float, decimals: int | None = None) -> None:
    _finite(p for p, _ in pieces)
    doc = {"alpha": alpha,
           "pieces": [{"closed": bool(c), "points": rounded(p, decimals)} for p, c in pieces]}
    write_json_doc(stream, doc)


def write_bezier(stream, curves, decimals: int | None = None) -> None:
    """``{"alpha", "pieces": [{"closed", "segments": [[B0, B1, B2, B3], …]}]}`` (DESIGN.md)."""
    _finite(c.bezier for c in curves)
    doc = {"alpha": curves[0].alpha if curves else None,
           "pieces": [{"closed": bool(c.closed), "segments": rounded(c.bezier, decimals)} for c in curves]}
    write_json_doc(stream, doc)


def write_svg(stream, pieces, waypoints: np.ndarray | None = None, size: float = 800.0) -> None:
    """An SVG picture of the polyline (x right, y up), scaled to fit ``size`` pixels."""
    _finite(p for p, _ in pieces)
    drawn = [p[:, :2] for p, _ in pieces] + ([np.asarray(waypoints, float)[:, :2]]
                                            if waypoints is not None and len(waypoints) else [])
    allpts = np.concatenate(drawn)
    # Everything drawn (the waypoints too) is fitted into the picture, in coordinates divided by a power
    # of two above their magnitude: differences cannot overflow at 1e308, and a picture of one point (a
    # --count 2 of a closed path) or of points that differ by rounding only is centred, never scaled to
    # infinity.
    big = float(np.abs(allpts).max()) if len(allpts) else 0.0
    unit = 2.0 ** np.ceil(np.log2(big)) if big > 0 else 1.0
    lo, hi = allpts.min(axis=0) / unit, allpts.max(axis=0) / unit
    extent = float((hi - lo).max()) if len(allpts) else 0.0
    margin = 0.05 * size
    scale = (size - 2 * margin) / extent if extent > 1e-12 else 0.0
    centre = np.where(scale > 0, 0.0, 0.5 * (size - 2 * margin))

    def xy(p):
        q = (p[:, :2] / unit - lo) * scale + centre
        return np.column_stack([q[:, 0] + margin, size - margin - q[:, 1]])

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{size:.0f}" height="{size:.0f}" '
           f'viewBox="0 0 {size:.0f} {size:.0f}">',
           '<rect width="100%" height="100%" fill="white"/>']
    for p, closed in pieces:
        coords = " ".join(f"{x:.3f},{y:.3f}" for x, y in xy(p))
        tag = "polygon" if closed else "polyline"
        out.append(f'<{tag} points="{coords}" fill="none" stroke="#1f5fbf" stroke-width="1.5"/>')
    if waypoints is not None and len(waypoints):
        for x, y in xy(np.asarray(waypoints, float)):
            out.append(f'<circle cx="{x:.3f}" cy="{y:.3f}" r="2.5" fill="#c0392b"/>')
    out.append("</svg>")
    stream.write("\n".join(out) + "\n")
