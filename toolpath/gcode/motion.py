"""Motion plans: what the machine does, before any number is printed.

A :class:`Motion` is one piece's moves after its start point: straight lines (G1), circular or helical
arcs (G2/G3, absolute centre kept exact until printing) and cubic Béziers (G5). Pieces of one path meet at
exact-stop corners; the writer puts them one after the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from toolpath.curve import Curve
from toolpath.errors import UsageError

__all__ = ["as3d", "dense_points", "Fragment", "Motion", "join_fragments", "plan_lines",
           "plan_lines_pieces", "plan_splines", "plan_timed", "printed_centres"]

LINE, CW, CCW, SPLINE, DWELL = 1, 2, 3, 5, 6   # DWELL: a timed hold (G4 P seconds)


@dataclass
class Motion:
    start: np.ndarray              # (3,)
    kind: np.ndarray               # (k,) LINE / CW / CCW / SPLINE
    end: np.ndarray                # (k, 3)
    center: np.ndarray | None = None   # (k, 2) absolute XY centre of arcs (NaN elsewhere)
    ctrl: np.ndarray | None = None     # (k, 4) absolute B1 xy, B2 xy of G5 moves (NaN elsewhere)
    inverse_feed: np.ndarray | None = None  # (k,) G93 F per move (1 / minutes)
    t_end: np.ndarray | None = None    # (k,) timed moves: the time each move ends at (named in messages)

    def __len__(self) -> int:
        return len(self.kind)

    @property
    def points(self) -> np.ndarray:
        return np.vstack([self.start[None], self.end])


class Fragment(NamedTuple):
    """A run of one piece's moves, as a plan made window by window hands them on (issue 19): ``first``
    when it begins the piece (``motion.start`` is then the piece's start), ``last`` when it ends it (it
    then holds the piece's last move, if the piece has any)."""

    motion: Motion
    first: bool
    last: bool


def join_fragments(fragments) -> list[Motion]:
    """The pieces' whole Motions from their fragments, in order."""
    runs: list[list[Motion]] = []
    for f in fragments:
        if f.first:
            runs.append([])
        runs[-1].append(f.motion)

    def cat(ms, name, width):
        if all(getattr(m, name) is None for m in ms):
            return None
        return np.concatenate([getattr(m, name) for m in ms]).reshape(-1, width)

    return [Motion(ms[0].start, np.concatenate([m.kind for m in ms]),
                   np.concatenate([m.end for m in ms]).reshape(-1, 3),
                   center=cat(ms, "center", 2), ctrl=cat(ms, "ctrl", 4)) for ms in runs]


def as3d(points: np.ndarray, z: float = 0.0) -> np.ndarray:
    """(n, 2) → (n, 3) at height ``z``; (n, 3) unchanged. A 2D path is cut at Z = z."""
    points = np.asarray(points, dtype=float)
    if points.shape[1] == 3:
        return points
    return np.column_stack([points, np.full(len(points), z)])


def dense_points(curve: Curve, eps: float) -> np.ndarray:
    """Points along ``curve`` whose chords are within ``eps`` of it (a rigorous bound, all segments at once).

    On a segment with parameter step h the chord of a C² curve deviates by at most ``M h² / 8`` where
    ``M`` bounds ``|C''(t)|``; for a cubic Bézier ``|C''| ≤ 6 max |B_{k+2} − 2B_{k+1} + B_k|``.
    """
    B = curve.bezier
    second = B[:, 2:] - 2 * B[:, 1:3] + B[:, :2]                       # (m, 2, d)
    M = 6.0 * np.sqrt((second ** 2).sum(axis=2)).max(axis=1)
    n = np.maximum(1, np.ceil(np.sqrt(M / (8.0 * eps)))).astype(np.int64)
    seg = np.repeat(np.arange(curve.n_segments), n)
    first = np.cumsum(n) - n
    j = np.arange(n.sum()) - np.repeat(first, n)
    u = np.concatenate([seg + j / np.repeat(n, n), [float(curve.n_segments)]])
    return curve(u)


def _sampler_points(curve: Curve, tol: float, sampler) -> np.ndarray:
    if sampler is None:
        from toolpath.chords import sample_tolerance as sampler
    try:
        pts = sampler(curve, tol)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if isinstance(pts, tuple):        # arclength.sample_tolerance returns (vertices, optimum)
        pts = pts[0]
    return np.asarray(getattr(pts, "points", pts), dtype=float)


def plan_lines(curve: Curve, tol: float, sampler=None, z: float = 0.0) -> Motion:
    """G1 moves through tolerance samples of ``curve`` (chord error ≤ ``tol``)."""
    P = as3d(_sampler_points(curve, tol, sampler), z)
    return Motion(P[0].copy(), np.full(len(P) - 1, LINE, np.int8), P[1:].copy())


def plan_lines_pieces(curve: Curve, tol: float, z: float = 0.0) -> list[Motion]:
    """:func:`plan_lines` for every piece of a curve with breaks, placed all at once
    (:func:`toolpath.arclength.tolerance_polyline`; each corner is a vertex)."""
    from toolpath.chords import tolerance_polyline
    try:
        pts, u, _ = tolerance_polyline(curve, tol)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    P = as3d(pts, z)
    starts = np.append(np.searchsorted(u, curve.piece_offsets[:-1]), len(P) - 1)
    return [Motion(P[a].copy(), np.full(b - a, LINE, np.int8), P[a + 1:b + 1].copy())
            for a, b in zip(starts[:-1], starts[1:])]


def plan_splines(curve: Curve, z: float = 0.0) -> Motion:
    """One G5 per Catmull-Rom segment, exact: I J = B1 − B0, P Q = B2 − B3 (offsets taken by the writer)."""
    B = curve.bezier
    if B.shape[2] == 3:
        zs = B[:, :, 2]
        if np.ptp(zs) > 0:
            raise UsageError("--splines needs a path at constant Z (G5 moves in the XY plane only), "
                             f"but this piece's Z spans {zs.min():.6g} … {zs.max():.6g}; use --arcs or "
                             "lines")
        z = float(zs[0, 0])
    m = len(B)
    end = as3d(B[:, 3, :2], z)
    ctrl = np.column_stack([B[:, 1, :2], B[:, 2, :2]])
    return Motion(as3d(B[:1, 0, :2], z)[0], np.full(m, SPLINE, np.int8), end, ctrl=ctrl)


def plan_timed(times, positions) -> Motion:
    """Inverse-time moves (G93) through timed keyframes: each move's F is 1 / its duration in minutes.

    ``times`` in seconds, strictly increasing; ``positions`` (k, 2 or 3) the keyframe points.
    """
    t = np.asarray(times, dtype=float)
    P = as3d(positions)
    if t.ndim != 1 or len(t) != len(P) or len(t) < 2:
        raise UsageError("timed keyframes need one time per position and at least two keyframes")
    dt = np.diff(t)
    if not (np.isfinite(t).all() and (dt > 0).all()):
        bad = int(np.flatnonzero(~(dt > 0))[0]) + 1 if not (dt > 0).all() else 0
        raise UsageError(f"keyframe times must be finite and strictly increasing (keyframe {bad})")
    return Motion(P[0].copy(), np.full(len(P) - 1, LINE, np.int8), P[1:].copy(),
                  inverse_feed=60.0 / dt, t_end=t[1:].copy())


# --- arcs ---------------------------------------------------------------------------------------------

def printed_centres(S: np.ndarray, E: np.ndarray, C: np.ndarray, decimals: int):
    """The I J a controller reads for arcs from printed ``S`` to printed ``E`` about (exact) centres ``C``.

    The centre is projected onto the bisector of the printed ends (where a centre of equal radii lies),
    then of the four roundings of I, J the one whose start and end radii agree best is kept.
    Returns (ij counts (k, 2) int64, |r_start − r_end| (k,), r_start (k,)) in program units.
    """
    unit = 10.0 ** -decimals
    M = 0.5 * (S + E)
    chord = E - S
    n = np.column_stack([-chord[:, 1], chord[:, 0]])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = n / np.where(norm > 0, norm, 1.0)
    Cp = M + ((C - M) * n).sum(axis=1, keepdims=True) * n
    lo = np.floor((Cp - S) / unit)
    cand = np.stack([lo + np.array(o) for o in ((0, 0), (1, 0), (0, 1), (1, 1))], axis=1)  # (k, 4, 2)
    Si, Ei = S / unit, E / unit
    r_start = np.linalg.norm(cand, axis=2)
    r_end = np.linalg.norm(Si[:, None] + cand - Ei[:, None], axis=2)
    mismatch = np.abs(r_start - r_end)
    best = mismatch.argmin(axis=1)
    rows = np.arange(len(S))
    return (cand[rows, best].astype(np.int64), mismatch[rows, best] * unit, r_start[rows, best] * unit)
