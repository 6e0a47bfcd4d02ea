"""Motion plans: what the machine does, before any number is printed.

A :class:`Motion` is one piece's moves after its start point: straight lines (G1), circular or helical
arcs (G2/G3, absolute centre kept exact until printing) and cubic Béziers (G5). Pieces of one path meet at
exact-stop corners; the writer puts them one after the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toolpath.curve import Curve
from toolpath.errors import UsageError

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


def _line_ok(D: np.ndarray, Dq: np.ndarray, i: int, j: int, tol: float) -> bool:
    """The *printed* line Dq[i] → Dq[j] within ``tol`` of every sample D[i..j] and they of it.

    Distance to a segment is convex, so each chord between samples is within ``tol`` of the line; by
    continuity of the projection every point of the line is within ``tol`` of a chord point (the printed
    ends are paired with D[i] and D[j]).
    """
    S, E = Dq[i], Dq[j]
    P = D[i:j + 1] - S
    v = E - S
    vv = float(v @ v)
    s = np.clip(P @ v / vv, 0.0, 1.0) if vv > 0 else np.zeros(len(P))
    r = P - s[:, None] * v
    ends = max(float(np.sum((D[i] - S) ** 2)), float(np.sum((D[j] - E) ** 2)))
    return bool(max(float(np.einsum("ij,ij->i", r, r).max()), ends) <= tol * tol)


def _arc(D: np.ndarray, Dq: np.ndarray, i: int, j: int, tol: float, rmin: float, rmax: float,
         decimals: int, radius_tol: float):
    """The circular/helical arc through D[i], D[mid], D[j] (XY) if *as printed* it is within ``tol``.

    The arc checked is the one a controller runs: printed ends Dq[i], Dq[j], the printed I J of
    :func:`printed_centres`, its radius going linearly from the start radius to the end radius (LinuxCNC)
    and Z linear in the angle (a helix). Each sample D[m] is paired with the arc point at its angle
    (the ends with the printed ends); the distance between the arc and the polygon of samples is then at
    most the largest pair distance plus the arc's deviation from its chords between paired points
    (``Δφ²/8 · max|A''|``, ``|A''| = √(r² + 4 r'²)`` per radian²), plus ``|r_end − r_start|`` for
    controllers that run the start radius and step to the end (Grbl, Marlin).
    Returns (centre xy, ccw) or None. The angle must grow monotonically and sweep at most a half turn.
    """
    m = (i + j) // 2
    a, b, c = D[i, :2], D[m, :2], D[j, :2]
    ab, ac = b - a, c - a
    cross = ab[0] * ac[1] - ab[1] * ac[0]
    if cross == 0:
        return None
    ab2, ac2 = ab @ ab, ac @ ac
    centre = a + np.array([ac[1] * ab2 - ab[1] * ac2, ab[0] * ac2 - ac[0] * ab2]) / (2 * cross)
    r = float(np.hypot(*(a - centre)))
    if not (rmin <= r <= rmax):
        return None
    ccw = cross > 0
    P = D[i:j + 1]
    rel = P[:, :2] - centre
    # A quick necessary test on the exact circle first (most candidates of the search fail here): the
    # samples within ``tol`` of the circle, radially.
    radial = np.hypot(rel[:, 0], rel[:, 1]) - r
    if np.abs(radial).max() > tol:
        return None
    S, E = Dq[i], Dq[j]
    if (S[:2] == E[:2]).all():
        return None
    ij, mismatch, r0 = printed_centres(S[None, :2], E[None, :2], centre[None], decimals)
    if mismatch[0] > radius_tol or r0[0] < 0.5 * rmin:
        return None
    C = S[:2] + ij[0] * 10.0 ** -decimals
    r0, r1 = float(np.hypot(*(S[:2] - C))), float(np.hypot(*(E[:2] - C)))
    a0 = np.arctan2(S[1] - C[1], S[0] - C[0])
    a1 = np.arctan2(E[1] - C[1], E[0] - C[0])
    sign = 1.0 if ccw else -1.0
    sweep = ((a1 - a0) * sign) % (2 * np.pi)          # as the controller reads it: 0 < sweep < 2π
    if not (0 < sweep <= np.pi):
        return None
    rel = P[:, :2] - C
    theta = ((np.arctan2(rel[:, 1], rel[:, 0]) - a0) * sign + np.pi) % (2 * np.pi) - np.pi
    lam = theta / sweep
    lam[0], lam[-1] = 0.0, 1.0
    if (lam < 0).any() or (lam > 1).any() or (np.diff(lam) < 0).any():
        return None
    ang = a0 + sign * sweep * lam
    rad = r0 + (r1 - r0) * lam
    A = np.column_stack([C[0] + rad * np.cos(ang), C[1] + rad * np.sin(ang), S[2] + (E[2] - S[2]) * lam])
    pair = float(np.sqrt(np.einsum("ij,ij->i", P - A, P - A).max()))
    dphi = sweep * float(np.diff(lam).max())
    sag = dphi * dphi / 8.0 * np.hypot(max(r0, r1), 2.0 * (r1 - r0) / sweep)
    if pair + sag + abs(r1 - r0) > tol:
        return None
    return centre, ccw


def _longest(ok, first: int, last: int) -> int:
    """Largest j in [first, last] with ok(j), by doubling then bisection (greedy; ok(first) assumed)."""
    good, span = first, 1
    while True:
        j = min(first + span, last)
        if j == good:
            return good
        if not ok(j):
            bad = j
            break
        good, span = j, span * 2
    while bad - good > 1:
        mid = (good + bad) // 2
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good


def plan_arcs(curve: Curve, tol: float, z: float = 0.0, rmin: float = 0.0, decimals: int = 4,
              radius_tol: float = 0.0005) -> Motion:
    """G2/G3 arcs (helical where Z is linear in the angle) and G1 lines fitted greedily within ``tol``.

    The fit runs on dense samples of the curve whose chords are within ``tol/16`` of it (a rigorous
    bound, :func:`dense_points`), and every candidate move is checked *as printed* (ends rounded to
    ``decimals``, the arc's I J as the writer will print them) within ``15/16 tol`` of the samples'
    polygon: the printed move is then within ``tol`` of the curve both ways, next to corners and in 3D.
    One Python step per emitted move, each vectorized over the samples it covers.
    """
    from toolpath.gcode.numfmt import quantize
    eps = tol / 16.0
    D = as3d(dense_points(curve, eps), z)
    Dq = quantize(D, decimals) * 10.0 ** -decimals
    fit_tol = tol - eps
    extent = float(np.ptp(D[:, :2], axis=0).max()) or 1.0
    rmax = 1000.0 * extent
    n = len(D)
    kinds, ends, centres = [], [], []

    def arc(i, j):
        return _arc(D, Dq, i, j, fit_tol, rmin, rmax, decimals, radius_tol)

    i = 0
    while i < n - 1:
        jl = _longest(lambda j: _line_ok(D, Dq, i, j, fit_tol), i + 1, n - 1)
        ja = i
        if jl < n - 1 and i + 2 <= n - 1 and arc(i, i + 2) is not None:
            ja = _longest(lambda j: arc(i, j) is not None, i + 2, n - 1)
        if ja > jl:
            centre, ccw = arc(i, ja)
            kinds.append(CCW if ccw else CW)
            centres.append(centre)
            ends.append(D[ja])
            i = ja
        else:
            kinds.append(LINE)
            centres.append((np.nan, np.nan))
            ends.append(D[jl])
            i = jl
    return Motion(D[0].copy(), np.array(kinds, np.int8), np.array(ends),
                  center=np.array(centres, dtype=float))
