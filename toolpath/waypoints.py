"""Waypoints as read from an input, and their clean-up before a curve is built.

A zero-length edge must never reach Eq. 1–2 (its span would be 0 and Eq. 2 divides by it), so
consecutive duplicates and near-duplicates are merged here, before any curve exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toolpath.curve import MAX_COORDINATE, edge_lengths
from toolpath.errors import InputError

__all__ = ["DEFAULT_MERGE_TOL", "MAX_INPUT_COORDINATE", "MIN_INPUT_EXTENT", "Merged", "Waypoints", "check_values",
           "merge_duplicates"]

#: Default merge tolerance, relative to the diagonal of the waypoints' bounding box.
DEFAULT_MERGE_TOL = 1e-9
#: Largest coordinate read. The curve's own bound (MAX_COORDINATE) keeps squared lengths finite, but the
#: certificate and the arc lengths multiply up to four lengths (|a|²·|b|² in the panel and corner
#: tests): at 1e75 those overflow into RuntimeWarnings and NaN, at 1e60 they stay below 1e250.
MAX_INPUT_COORDINATE = 1e60
#: Smallest extent (bounding-box diagonal) of a path read: below it squared lengths underflow to 0
#: (1e-200 merged every point away), the mirror of the bound above.
MIN_INPUT_EXTENT = 1e-60


@dataclass
class Waypoints:
    """Points of shape ``(n, d)`` with, for each, the 1-based input line it came from (0: unknown).

    What :func:`toolpath.read` returns; ``numpy.asarray(wp)`` gives the points.

    Examples
    --------
    >>> wp = Waypoints([[0, 0], [1, 0], [1, 1]])
    >>> len(wp), wp.lines.tolist()
    (3, [0, 0, 0])
    >>> wp                                   # one line, however many points
    Waypoints(n=3, dim=2, source='<input>')
    """

    points: np.ndarray
    lines: np.ndarray | None = None   # None: unknown for every point
    source: str = "<input>"
    times: np.ndarray | None = None
    columns: tuple = ()
    warnings: list = field(default_factory=list)
    units: str | None = None          # "mm" / "in" when the input says (G-code G21/G20), else unknown

    def __post_init__(self):
        self.points = np.asarray(self.points, dtype=float)
        self.lines = (np.zeros(len(self.points), dtype=np.int64) if self.lines is None
                      else np.asarray(self.lines, dtype=np.int64))

    def __array__(self, dtype=None, copy=None):
        return self.points if dtype is None else self.points.astype(dtype)

    def __repr__(self) -> str:
        dim = self.points.shape[1] if self.points.ndim == 2 else 0
        extra = (f", units={self.units!r}" if self.units else "") + (", timed" if self.times is not None else "")
        return f"Waypoints(n={len(self.points)}, dim={dim}, source={self.source!r}{extra})"

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, keep: np.ndarray) -> "Waypoints":
        if len(keep) == len(self.points):               # all kept (keep is increasing): no copies
            return Waypoints(self.points, self.lines, self.source, self.times, self.columns,
                             list(self.warnings), self.units)
        return Waypoints(self.points[keep], self.lines[keep], self.source,
                         None if self.times is None else self.times[keep], self.columns,
                         list(self.warnings), self.units)

    def line_of(self, index: int) -> int | None:
        line = int(self.lines[index]) if 0 <= index < len(self.lines) else 0
        return line or None


def check_values(wp: Waypoints) -> None:
    """Refuse NaN, infinity and magnitudes whose squares would overflow, naming the line."""
    if not len(wp.points):
        return
    limit = min(MAX_COORDINATE, MAX_INPUT_COORDINATE)
    lo, hi = float(wp.points.min()), float(wp.points.max())     # NaN propagates into both
    if -limit <= lo and hi <= limit:                            # the usual case: two reductions
        return
    bad = ~np.isfinite(wp.points) | (np.abs(np.nan_to_num(wp.points)) > limit)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        value = wp.points[row, col]
        what = ("NaN" if np.isnan(value) else "infinite value" if np.isinf(value)
                else f"value {value:g} beyond the supported magnitude {limit:g}")
        name = wp.columns[col] if col < len(wp.columns) else f"coordinate {col + 1}"
        raise InputError(f"{what} in {name}", wp.source, wp.line_of(row))


@dataclass
class Merged:
    """Result of :func:`merge_duplicates`: the kept waypoints and what was done."""

    waypoints: Waypoints
    merged: int                      # consecutive duplicates removed
    merged_lines: list = field(repr=False)            # input lines of the removed waypoints
    dropped_closing: bool = False    # a closed path's repeated first point was dropped
    tolerance: float = 0.0
    kept: np.ndarray | None = field(default=None, repr=False)   # input index of every kept waypoint


def _squared_edges(P: np.ndarray, chunk: int = 1 << 16) -> np.ndarray:
    """Squared lengths of the edges of ``P``, in chunks: the edge vectors of 10⁷ 3D points at once
    would take 240 MB."""
    d2 = np.empty(max(len(P) - 1, 0))
    for s in range(0, len(d2), chunk):
        E = np.diff(P[s:s + chunk + 1], axis=0)
        d2[s:s + len(E)] = np.einsum("ij,ij->i", E, E)
    return d2


def merge_duplicates(wp: Waypoints, rel_tol: float = DEFAULT_MERGE_TOL, closed: bool = False) -> Merged:
    """Drop waypoints closer than ``rel_tol`` × (bounding-box diagonal) to their predecessor.

    The first and last waypoints are always kept (the path's ends are where the user put them). Merging
    repeats until no short edge is left, since removing a point can leave its neighbours close. For a
    closed path a last point that repeats the first is dropped: the curve wraps by itself.
    Raises :class:`InputError` when fewer than 2 (closed: 3) distinct waypoints remain. ``wp`` may be
    an ``(n, d)`` array.

    Examples
    --------
    >>> m = merge_duplicates([[0, 0], [0, 0], [1, 0], [1, 1]])
    >>> m.waypoints.points.tolist(), m.merged
    ([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 1)
    """
    if not isinstance(wp, Waypoints):
        wp = Waypoints(wp)
    check_values(wp)
    P = wp.points
    if len(P) == 0:
        raise InputError("no waypoints", wp.source)
    top, bottom = P.max(axis=0), P.min(axis=0)
    span = top - bottom
    scale = float(np.abs(span).max())
    diag = scale * float(edge_lengths((span / scale)[None])[0]) if scale > 0 else 0.0   # no underflow
    if 0 < diag < MIN_INPUT_EXTENT:
        raise InputError(f"the waypoints span only {diag:.3g}, too small to compute with (the least "
                         f"extent read is {MIN_INPUT_EXTENT:g}); scale them up", wp.source)
    # Edges at the level of the coordinates' rounding noise are duplicates whatever the path's size.
    noise = 64 * np.finfo(float).eps * float(max(np.abs(top).max(), np.abs(bottom).max()))
    tol = max(rel_tol * diag, noise)
    keep = np.arange(len(P))
    while len(keep) >= 2:
        d2 = _squared_edges(P if len(keep) == len(P) else P[keep])
        # Edge (k, k+1) of the kept chain is too short; squares compare where they cannot underflow.
        short = np.flatnonzero(d2 <= tol * tol if tol > 1e-150 else np.sqrt(d2) <= tol)
        if len(short) == 0:
            break
        drop = short + 1                             # drop the later point of each short edge ...
        drop[drop == len(keep) - 1] = len(keep) - 2  # ... but keep the last waypoint itself
        drop = np.unique(drop[drop > 0])
        if len(drop) == 0:                           # only the two ends remain and they coincide
            keep = keep[:1]
            break
        # Dropping two neighbours at once could open a long gap; drop every other one per pass.
        drop = drop[np.concatenate([[True], np.diff(drop) > 1])]
        keep = np.delete(keep, drop)
    dropped_closing = False
    if closed and len(keep) >= 2 and edge_lengths((P[keep[-1]] - P[keep[0]])[None])[0] <= tol:
        keep = keep[:-1]
        dropped_closing = True
    need = 3 if closed else 2
    if len(keep) < need:
        raise InputError(f"fewer than {need} distinct waypoints ({len(keep)} after merging "
                         f"duplicates closer than {tol:.3g}); {'a closed' if closed else 'an open'} "
                         f"path needs at least {need}", wp.source)
    gone = np.ones(len(P), dtype=bool)
    gone[keep] = False
    removed = np.flatnonzero(gone)                   # (setdiff1d hashes: seconds for 10⁶ points)
    out = wp.subset(keep)
    return Merged(out, len(removed) - int(dropped_closing), [int(wp.lines[i]) for i in removed[:50]],
                  dropped_closing, tol, keep)
