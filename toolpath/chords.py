"""A polyline within a chord tolerance of the curve (paper §7.2): the rigorous bound of a chord's distance
from the curve, and the placement of the fewest vertices it lets through (:func:`tolerance_polyline`).
"""

from __future__ import annotations

import numpy as np

from toolpath.arcseries import _EPS
from toolpath.curve import Curve
from toolpath.path import Path
from toolpath.placement import (_TOLERANCE_BYTES, _endpoint, part_bounds, polyline_runs, split_failing,
                                windowed_polyline)
from toolpath.sizes import _check_size

__all__ = ["rounding_floor", "sample_tolerance", "tolerance_polyline", "tolerance_runs"]


def _sqrt_curvature_density(curve: Curve, u: np.ndarray) -> np.ndarray:
    """√κ · ds/du = √(|C'×C''| / |C'|) at global parameters u (Lagrange's identity for |C'×C''|)."""
    seg, t = curve.split_parameter(u)
    d1 = curve.segment_eval(seg, t, 1)
    d2 = curve.segment_eval(seg, t, 2)
    aa = np.einsum("ij,ij->i", d1, d1)
    bb = np.einsum("ij,ij->i", d2, d2)
    ab = np.einsum("ij,ij->i", d1, d2)
    cross = np.sqrt(np.maximum(aa * bb - ab * ab, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.sqrt(cross / np.sqrt(aa))
    return np.nan_to_num(g, nan=0.0, posinf=0.0)


def _chord_deviation_bounds(curve: Curve, u: np.ndarray, P: np.ndarray, pieces: int = 4) -> np.ndarray:
    """Upper bound of the distance from the curve between consecutive vertices u to their chord.

    Why this is a guarantee: the curve between two vertices is split at segment joints and each part into
    ``pieces`` sub-arcs; every sub-arc is a cubic, so it lies in the convex hull of its own Bézier control
    points. The distance to a line *segment* (a convex set) is a convex function, so its maximum over
    a hull is reached at a control point. The maximum over all those control points therefore bounds
    the true deviation; refining by ``pieces`` makes the hull hug the curve (overestimate ≈ 1/pieces²).
    """
    return _chord_bounds(curve, u[:-1], u[1:], P[:-1], P[1:], pieces)


_BOUND_CHUNK = 1 << 14      # chords per block of the bound (its temporaries: about 1 KB a chord)


def _chord_bounds(curve: Curve, u0: np.ndarray, u1: np.ndarray, P0: np.ndarray, P1: np.ndarray,
                  pieces: int = 4) -> np.ndarray:
    """:func:`_chord_deviation_bounds` for chords ``P0[k] → P1[k]`` over parameters ``[u0[k], u1[k]]``,
    in blocks of chords, so that memory grows by a few floats per chord only."""
    if len(u0) <= _BOUND_CHUNK:
        return _chord_bounds_block(curve, u0, u1, P0, P1, pieces)
    out = np.empty(len(u0))
    for a in range(0, len(u0), _BOUND_CHUNK):
        sl = slice(a, a + _BOUND_CHUNK)
        out[sl] = _chord_bounds_block(curve, u0[sl], u1[sl], P0[sl], P1[sl], pieces)
    return out


def _einsum_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ijk,ijk->ij", a, b)


def _chord_bounds_block(curve: Curve, u0: np.ndarray, u1: np.ndarray, P0: np.ndarray, P1: np.ndarray,
                        pieces: int = 4) -> np.ndarray:
    # (With einsum's sums, as before the windowed placement came: its fixed-order sums would move the
    # small paths' bounds by a rounding and `smooth samples/helix3d.csv` its bytes.)
    m = curve.n_segments
    if not len(u0):
        return np.zeros(0)
    # Every chord is cut at the segment joints strictly inside it: parts k = 0 .. nparts − 1.
    base = np.floor(u0)
    nparts = np.maximum(np.ceil(u1) - base, 1).astype(np.intp)
    chord = np.repeat(np.arange(len(u0)), nparts)
    k = np.arange(int(nparts.sum())) - np.repeat(np.cumsum(nparts) - nparts, nparts)
    ua = np.where(k == 0, u0[chord], base[chord] + k)
    ub = np.where(k == nparts[chord] - 1, u1[chord], base[chord] + k + 1)
    seg = np.minimum(np.floor(ua).astype(np.intp), m - 1)
    ta, tb = ua - seg, ub - seg
    coef = np.stack([c[seg] for c in curve._coef])
    best = part_bounds(coef, ta, tb, P0[chord], P1[chord], pieces, dot=_einsum_dot)
    starts = np.flatnonzero(np.concatenate([[True], chord[1:] != chord[:-1]]))
    bound = np.zeros(len(u0))
    bound[chord[starts]] = np.sqrt(np.maximum.reduceat(best, starts))
    return bound


_BIG_PATH = 2000            # segments beyond which vertices are placed window by window


def sample_tolerance(curve: Curve, tol: float, **options) -> tuple[np.ndarray, float]:
    """A polyline whose distance from the curve never exceeds ``tol``: returns (vertices, optimum)
    (see :func:`tolerance_polyline`)."""
    P, _, optimum = tolerance_polyline(curve, tol, **options)
    return P, optimum


def tolerance_polyline(curve: Curve | Path, tol: float, per_segment: int = 32, safety: float | None = None,
                       rounds: int | None = None, max_splits: int = 60):
    """A polyline whose distance from the curve (a Curve or a :class:`~toolpath.path.Path`) never exceeds
    ``tol``: returns (vertices, their global parameters u, optimum). Every piece (:meth:`Curve.pieces`)
    is placed on its own, so its corners are vertices; all pieces are handled at once. Paths of more
    than ``_BIG_PATH`` segments are placed window by window, blocks of chords re-placed locally
    (:func:`toolpath.placement.windowed_polyline`); what follows is the algorithm of the others.

    A chord of length ℓ where the curvature is κ deviates by ≈ κℓ²/8, so the fewest chords for a given
    deviation equidistribute ``Φ = ∫√κ ds`` at a spacing ``h = √(8·tol)``; their number tends to the
    optimum ``∫√(κ/(8·tol)) ds`` as tol → 0. Vertices are placed that way (at ``safety·h``), then every
    chord is checked with the rigorous bound of :func:`_chord_deviation_bounds`. A chord whose bound is
    ρ·tol > tol gets extra weight ``(√ρ·1.02 − 1)·h`` spread over its span and the vertices are placed
    again (a few rounds); a chord still failing after that is split at its parameter midpoint until none
    does. The result is returned only after the check passed for every chord: the guarantee does not
    rest on the asymptotic estimate.
    """
    _check_tolerance(curve, tol)
    m = curve.n_segments
    if m > _BIG_PATH:
        # Long paths: window by window, blocks of chords re-placed locally (toolpath.placement); a
        # Path's curve is never built at once there.
        return windowed_polyline(curve, tol, 1.0 if safety is None else safety, min(per_segment, 16),
                                 max_splits=max_splits)
    # Small paths: one window, whatever the Path's windows are (so the same bytes with any window by
    # construction). Re-placing all vertices converges to within a few per cent of the optimum but costs
    # a check of every chord per round: cheap at this size.
    if isinstance(curve, Path):
        curve = curve.curve()
    rounds = 12 if rounds is None else rounds
    safety = 1.0 if safety is None else safety
    K = per_segment
    # Φ on a grid of K cells per segment by the midpoint rule (a guide only; the check guarantees).
    grid = np.linspace(0.0, m, m * K + 1)
    g = _sqrt_curvature_density(curve, 0.5 * (grid[:-1] + grid[1:])) * (1.0 / K)
    phi = np.concatenate([[0.0], np.cumsum(g)])
    h = np.sqrt(8.0) * np.sqrt(tol)                              # (8·tol overflows at 1e308)
    optimum = float(phi[-1] / h)
    # The placement writes about optimum/safety vertices (plus one per piece): refused before they are
    # placed when that is more than may be written or held (about 200 bytes a vertex while they are).
    _check_size(optimum / safety + len(curve.piece_offsets), curve.dim, f"a tolerance of {tol:g}",
                bytes_per_sample=_TOLERANCE_BYTES)
    phi = phi / safety

    off = curve.piece_offsets
    ends = off * K                                               # grid index of every piece boundary

    def place(phi):
        # Per piece k: n_k chords equidistributing its share of Φ, its end points exactly at its corners.
        share = phi[ends[1:]] - phi[ends[:-1]]
        n = np.maximum(1, np.ceil(share / h)).astype(np.intp)
        piece = np.repeat(np.arange(len(n)), n)
        frac = (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)) / n[piece]
        u = np.interp(phi[ends[:-1]][piece] + frac * share[piece], phi, grid)
        # A piece's first vertex is its corner exactly (a piece with no curvature, share 0, has just it).
        u[frac == 0] = off[:-1][piece[frac == 0]]
        return np.unique(np.concatenate([u, [float(m)]]))

    def vertices(u):
        P = curve(u)
        P[np.searchsorted(u, off[:-1])] = curve.points[off[:-1]]
        P[-1] = _endpoint(curve)
        return P

    u = place(phi)
    for _ in range(rounds):
        P = vertices(u)
        ratio = _chord_deviation_bounds(curve, u, P) / tol
        if not (ratio > 1).any():
            return P, u, optimum
        extra = np.where(ratio > 1, (np.sqrt(ratio) * 1.02 - 1.0) * h, 0.0)
        phi = phi + np.interp(grid, u, np.concatenate([[0.0], np.cumsum(extra)]))
        u = place(phi)
    # Split failing chords at their parameter midpoints; chords that passed keep their vertices, so
    # only the new halves are checked again.
    P = vertices(u)
    bad = np.flatnonzero(_chord_deviation_bounds(curve, u, P) > tol)
    P, u = split_failing(curve, u, P, bad, tol, max_splits, curve,
                         lambda u0, u1, P0, P1: _chord_bounds(curve, u0, u1, P0, P1))
    return P, u, optimum


def _check_tolerance(curve, tol: float) -> None:
    if not (tol > 0 and np.isfinite(tol)):
        raise ValueError(f"tolerance must be a positive finite number, got {tol}")
    floor = rounding_floor(curve.points)
    if tol < floor:
        raise ValueError(f"tolerance {tol:g} is below the rounding of coordinates of magnitude "
                         f"{np.abs(curve.points).max():.3g} (about {floor:.3g}); the chords could not be "
                         f"certified that close")


def tolerance_runs(curve: Curve | Path, tol: float):
    """The vertices and parameters of :func:`tolerance_polyline` (default options) as runs ``(X, u)``
    one after another: on a long path they are placed a run at a time
    (:func:`toolpath.placement.polyline_runs`), never all held at once. Every check is made (and the
    size refused) before this returns."""
    if curve.n_segments > _BIG_PATH:
        _check_tolerance(curve, tol)
        return polyline_runs(curve, tol, 1.0, 16)[1]
    X, u, _ = tolerance_polyline(curve, tol)
    return iter([(X, u)])


def rounding_floor(points: np.ndarray) -> float:
    """The smallest chord tolerance that can be certified on coordinates ``points``: 4ε·max |coordinate|
    (a few units in the last place). The vertices and the curve are only known to their rounding, and
    below it the check of a chord fails by rounding alone: measured at coordinates near 10¹⁵, half a unit
    in the last place placed 100 times the optimum of vertices, a tenth of one exhausted memory."""
    return 4.0 * _EPS * float(np.abs(points).max()) if len(points) else 0.0
