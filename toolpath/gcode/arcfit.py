"""G2/G3 arcs and G1 lines fitted greedily within a tolerance, every move checked as printed.

The fit runs on dense samples of the curve whose chords are within ``tol/16`` of it (a rigorous bound,
:func:`toolpath.gcode.motion.dense_points`), and every candidate move is checked *as printed* (ends
rounded to the program's decimals, the arc's I J as the writer will print them) within ``15/16 tol`` of
the samples' polygon: the printed move is then within ``tol`` of the curve both ways, next to corners
and in 3D. From each start the longest line and the longest arc are found by doubling then bisection
(:func:`longest`), and the longer one is taken (greedy).

The search runs in C (``toolpath/_arcfit.c``, the same operations in the same order, hence the same
moves) where it was built: a rough 3D walk emits about one move per few samples, and one numpy step
per candidate cost 20× the G1 program's time there. :func:`fit_reference` is the numpy form, used
without the compiled kernel (``TOOLPATH_NO_KERNEL=1``) and as the tests' reference.
"""

from __future__ import annotations

import ctypes

import numpy as np

from toolpath import compiled
from toolpath.curve import Curve, join_pieces
from toolpath.gcode.motion import CCW, CW, LINE, Motion, as3d, dense_points, printed_centres
from toolpath.gcode.numfmt import quantize

__all__ = ["arc_ok", "dense_pieces", "fit", "fit_reference", "kernel_available", "line_ok", "longest",
           "plan_arcs", "plan_arcs_pieces"]

ABI = 1                                  # tp_arcfit_abi() of toolpath/_arcfit.c
_LIB = compiled.library("_arcfit", "tp_arcfit_abi", ABI, "the numpy arc fit")
if _LIB is not None:
    _P, _I, _F = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
    _LIB.tp_arcfit.restype = _I
    _LIB.tp_arcfit.argtypes = [_I, _P, _P, _I, _P, _P, _F, _F, _F, _F, _P, _P, _P, _P]


def kernel_available() -> bool:
    return _LIB is not None


# --- the tests of one candidate move --------------------------------------------------------------

def line_ok(D: np.ndarray, Dq: np.ndarray, i: int, j: int, tol: float) -> bool:
    """The *printed* line Dq[i] → Dq[j] within ``tol`` of every sample D[i..j] and they of it.

    Distance to a segment is convex, so each chord between samples is within ``tol`` of the line; by
    continuity of the projection every point of the line is within ``tol`` of a chord point (the printed
    ends are paired with D[i] and D[j]). Sums of products are written out, in a fixed order (the C form
    does the same).
    """
    S, E = Dq[i], Dq[j]
    P = D[i:j + 1] - S
    v = E - S
    vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    if vv > 0:
        s = np.clip((P[:, 0] * v[0] + P[:, 1] * v[1] + P[:, 2] * v[2]) / vv, 0.0, 1.0)
    else:
        s = np.zeros(len(P))
    r = P - s[:, None] * v
    a, b = D[i] - S, D[j] - E
    ends = max(a[0] * a[0] + a[1] * a[1] + a[2] * a[2], b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
    rr = r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1] + r[:, 2] * r[:, 2]
    return bool(max(float(rr.max()), ends) <= tol * tol)


def arc_ok(D: np.ndarray, Dq: np.ndarray, i: int, j: int, tol: float, rmin: float, rmax: float,
           decimals: int, radius_tol: float):
    """The circular/helical arc through D[i], D[mid], D[j] (XY) if *as printed* it is within ``tol``.

    The arc checked is the one a controller runs: printed ends Dq[i], Dq[j], the printed I J of
    :func:`~toolpath.gcode.motion.printed_centres`, its radius going linearly
    from the start radius to the end radius (LinuxCNC) and Z linear in the angle (a helix). Each sample
    D[m] is paired with the arc point at its angle (the ends with the printed ends); the distance between
    the arc and the polygon of samples is then at most the largest pair distance plus the arc's deviation
    from its chords between paired points (``Δφ²/8 · max|A''|``, ``|A''| = √(r² + 4 r'²)`` per radian²),
    plus ``|r_end − r_start|`` for controllers that run the start radius and step to the end (Grbl,
    Marlin). Returns (centre xy, ccw) or None. The angle must grow monotonically and sweep at most a half
    turn.
    """
    m = (i + j) // 2
    a, b, c = D[i, :2], D[m, :2], D[j, :2]
    ab, ac = b - a, c - a
    cross = ab[0] * ac[1] - ab[1] * ac[0]
    if cross == 0:
        return None
    ab2, ac2 = ab[0] * ab[0] + ab[1] * ab[1], ac[0] * ac[0] + ac[1] * ac[1]
    centre = a + np.array([ac[1] * ab2 - ab[1] * ac2, ab[0] * ac2 - ac[0] * ab2]) / (2 * cross)
    r = float(np.hypot(*(a - centre)))
    if not (rmin <= r <= rmax):
        return None
    ccw = bool(cross > 0)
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
    d = P - np.column_stack([C[0] + rad * np.cos(ang), C[1] + rad * np.sin(ang),
                             S[2] + (E[2] - S[2]) * lam])
    pair = float(np.sqrt((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]).max()))
    dphi = sweep * float(np.diff(lam).max())
    sag = dphi * dphi / 8.0 * np.hypot(max(r0, r1), 2.0 * (r1 - r0) / sweep)
    if pair + sag + abs(r1 - r0) > tol:
        return None
    return centre, ccw


def longest(ok, first: int, last: int) -> int:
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


# --- the greedy fit -------------------------------------------------------------------------------

def fit_reference(D, Dq, starts, rmax, tol, rmin, decimals, radius_tol):
    """The greedy fit in numpy, piece by piece: (kind, end sample, centre (k, 2), moves per piece).

    From sample i: the longest printed line, and (where a line does not reach the piece's end and a
    short arc fits) the longest printed arc; the longer one is the move and its end the next start."""
    kinds, ends, centres, moves = [], [], [], []
    for p in range(len(starts) - 1):
        i, last, before = int(starts[p]), int(starts[p + 1]) - 1, len(kinds)

        def arc(i, j):
            return arc_ok(D, Dq, i, j, tol, rmin, float(rmax[p]), decimals, radius_tol)

        while i < last:
            jl = longest(lambda j: line_ok(D, Dq, i, j, tol), i + 1, last)
            ja = i
            if jl < last and i + 2 <= last and arc(i, i + 2) is not None:
                ja = longest(lambda j: arc(i, j) is not None, i + 2, last)
            if ja > jl:
                centre, ccw = arc(i, ja)
                kinds.append(CCW if ccw else CW)
                centres.append(centre)
                ends.append(ja)
                i = ja
            else:
                kinds.append(LINE)
                centres.append((np.nan, np.nan))
                ends.append(jl)
                i = jl
        moves.append(len(kinds) - before)
    return (np.array(kinds, np.int8), np.array(ends, np.int64),
            np.array(centres, dtype=float).reshape(-1, 2), np.array(moves, np.int64))


def fit(D, Dq, starts, rmax, tol, rmin, decimals, radius_tol):
    """:func:`fit_reference`, in C where the kernel was built (the same moves)."""
    if _LIB is None:
        return fit_reference(D, Dq, starts, rmax, tol, rmin, decimals, radius_tol)
    D, Dq = (np.ascontiguousarray(a, dtype=float) for a in (D, Dq))
    starts = np.ascontiguousarray(starts, dtype=np.int64)
    rmax = np.ascontiguousarray(rmax, dtype=float)
    n, pieces = len(D), len(starts) - 1
    kind, end = np.empty(n, np.int8), np.empty(n, np.int64)
    centre, moves = np.empty((n, 2)), np.empty(pieces, np.int64)
    k = _LIB.tp_arcfit(n, D.ctypes.data, Dq.ctypes.data, pieces, starts.ctypes.data, rmax.ctypes.data,
                       float(tol), float(rmin), 10.0 ** -decimals, float(radius_tol), kind.ctypes.data,
                       end.ctypes.data, centre.ctypes.data, moves.ctypes.data)
    if k < 0:
        raise ValueError("arc fit: inconsistent piece starts")
    return kind[:k].copy(), end[:k].copy(), centre[:k].copy(), moves


def dense_pieces(curves: list[Curve], eps: float, z: float = 0.0):
    """(D (N, 3), starts (pieces + 1)): :func:`~toolpath.gcode.motion.dense_points` of every piece, one
    after the other (piece p is ``D[starts[p]:starts[p + 1]]``), 2D pieces at height ``z``.

    Pieces that join are done at once on their joined curve, bit for bit as piece by piece: each
    sample's parameter is formed in its piece's own numbering and split as ``Curve.split_parameter``
    does (the joined curve has the same segments, :func:`toolpath.curve.join_pieces`).
    """
    whole = join_pieces(curves) if len(curves) > 1 else None
    if whole is None:
        parts = [as3d(dense_points(c, eps), z) for c in curves]
        return np.vstack(parts), np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)
    B = whole.bezier
    second = B[:, 2:] - 2 * B[:, 1:3] + B[:, :2]
    M = 6.0 * np.sqrt((second ** 2).sum(axis=2)).max(axis=1)
    n = np.maximum(1, np.ceil(np.sqrt(M / (8.0 * eps)))).astype(np.int64)
    off = whole.piece_offsets
    count = len(off) - 1
    nseg = np.diff(off)
    piece = np.repeat(np.arange(count), nseg)                  # the piece of every segment
    seg = np.repeat(np.arange(whole.n_segments), n)
    first = np.cumsum(n) - n
    j = np.arange(n.sum()) - np.repeat(first, n)
    ps = piece[seg]
    per_piece = np.add.reduceat(n, off[:-1])
    end_pos = np.cumsum(per_piece) + np.arange(count)          # after each piece's samples, its end
    total = int(n.sum()) + count
    u = np.empty(total)
    pid = np.empty(total, np.intp)
    at = np.arange(len(seg)) + ps
    u[at] = (seg - off[ps]) + j / np.repeat(n, n)
    pid[at] = ps
    u[end_pos] = nseg
    pid[end_pos] = np.arange(count)
    top = nseg[pid]
    u = np.clip(u, 0.0, top.astype(float))                    # as Curve.split_parameter, per piece
    local = np.minimum(np.floor(u).astype(np.intp), top - 1)
    D = as3d(whole.segment_eval(local + off[pid], u - local), z)
    return D, np.concatenate([[0], end_pos + 1]).astype(np.int64)


def plan_arcs_pieces(curves: list[Curve], tol: float, z: float = 0.0, rmin: float = 0.0,
                     decimals: int = 4, radius_tol: float = 0.0005) -> list[Motion]:
    """G2/G3 arcs (helical where Z is linear in the angle) and G1 lines within ``tol`` of every piece,
    one :class:`~toolpath.gcode.motion.Motion` per piece (see the module's docstring for the proof)."""
    eps = tol / 16.0
    D, starts = dense_pieces(curves, eps, z)
    Dq = quantize(D, decimals) * 10.0 ** -decimals
    xy = D[:, :2]
    extent = (np.maximum.reduceat(xy, starts[:-1]) - np.minimum.reduceat(xy, starts[:-1])).max(axis=1)
    rmax = 1000.0 * np.where(extent > 0, extent, 1.0)
    kind, end, centre, moves = fit(D, Dq, starts, rmax, tol - eps, rmin, decimals, radius_tol)
    cut = np.concatenate([[0], np.cumsum(moves)])
    return [Motion(D[starts[p]].copy(), kind[cut[p]:cut[p + 1]], D[end[cut[p]:cut[p + 1]]],
                   center=centre[cut[p]:cut[p + 1]]) for p in range(len(moves))]


def plan_arcs(curve: Curve, tol: float, z: float = 0.0, rmin: float = 0.0, decimals: int = 4,
              radius_tol: float = 0.0005) -> Motion:
    """:func:`plan_arcs_pieces` of one curve."""
    return plan_arcs_pieces([curve], tol, z, rmin, decimals, radius_tol)[0]
