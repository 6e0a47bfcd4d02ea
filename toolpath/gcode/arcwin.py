"""The arc fit of a :class:`~toolpath.path.Path`, window by window (issue 19: 10⁷ segments in 2 GB).

:func:`toolpath.gcode.arcfit.plan_arcs_pieces` takes the dense samples of every piece at once (tens of
bytes a sample, several samples a segment). Here they are made one window of segments at a time, bit for
bit as there (each sample's parameter formed in its piece's numbering, the segment evaluated on the
window's curve, which has the whole path's segments), and the greedy fit runs on a buffer of them,
carrying its state over the window's edge: the moves the fit found up to the buffer's end are kept when
the search could not have looked past the buffer, and the fit goes on from the end of the last kept move
with the next window's samples appended. The moves are therefore those of one window, whatever the
windows (``tests/test_gcode_windows.py``).

Why the kept moves are exact: from sample ``i`` the fit searches the longest line from ``i + 1`` and
the longest arc from ``i + 2`` by doubling then bisection (:func:`~toolpath.gcode.arcfit.longest`); a
search that ends at ``j`` probed at most ``first + max(1, 2 (j − first))``, and both ``j`` are at most
the move's end ``e``. So a move with ``max(i + 3, 2e − i − 1)`` within the buffer saw exactly the samples
the whole fit sees (the arc's ``jl < last`` test included); any other is fitted again with more samples.
A piece's ``rmax`` (1000 × the extent of its samples) takes a first pass over the windows.
"""

from __future__ import annotations

import numpy as np

from toolpath.gcode.arcfit import fit
from toolpath.gcode.motion import Fragment, Motion, as3d, join_fragments
from toolpath.gcode.numfmt import quantize

__all__ = ["arc_windows", "plan_arcs_path", "window_samples"]


def window_samples(path, k: int, eps: float, z: float = 0.0):
    """Dense samples of window ``k`` of ``path`` (:func:`~toolpath.gcode.arcfit.dense_pieces`'s, bit for
    bit): (D (N, 3), the piece of every sample, True at every piece's end sample)."""
    s0 = k * path.window
    W = path.window_curve(k)
    B = W.bezier
    second = B[:, 2:] - 2 * B[:, 1:3] + B[:, :2]
    M = 6.0 * np.sqrt((second ** 2).sum(axis=2)).max(axis=1)
    n = np.maximum(1, np.ceil(np.sqrt(M / (8.0 * eps)))).astype(np.int64)
    off = path.piece_offsets
    nseg = np.diff(off)
    gseg = s0 + np.arange(W.n_segments)                        # the path's numbering
    piece = np.searchsorted(off, gseg, side="right") - 1
    ends_here = np.flatnonzero((off[1:] > s0) & (off[1:] <= s0 + W.n_segments))   # pieces ending here
    seg = np.repeat(gseg, n)
    j = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    ps = np.repeat(piece, n)
    u_in = (seg - off[ps]) + j / np.repeat(n, n)
    # Each ending piece's end sample goes after its last segment's samples.
    last_seg = off[ends_here + 1] - 1 - s0
    pos = np.cumsum(n)[last_seg] + np.arange(len(ends_here))
    total = len(u_in) + len(ends_here)
    is_end = np.zeros(total, bool)
    is_end[pos] = True
    u = np.empty(total)
    pid = np.empty(total, np.intp)
    u[~is_end], pid[~is_end] = u_in, ps
    u[is_end], pid[is_end] = nseg[ends_here], ends_here
    top = nseg[pid]
    u = np.clip(u, 0.0, top.astype(float))                    # as Curve.split_parameter, per piece
    local = np.minimum(np.floor(u).astype(np.intp), top - 1)
    D = as3d(W.segment_eval(local + off[pid] - s0, u - local), z)
    return D, pid, is_end


def _extents(path, eps, z):
    """Per piece: the largest XY extent of its dense samples (the fit's ``rmax`` is 1000 times it)."""
    lo = np.full((path.n_pieces, 2), np.inf)
    hi = np.full((path.n_pieces, 2), -np.inf)
    for k in range(path.n_windows):
        D, pid, _ = window_samples(path, k, eps, z)
        cut = np.flatnonzero(np.diff(pid)) + 1
        first = np.r_[0, cut]
        p = pid[first]
        lo[p] = np.minimum(lo[p], np.minimum.reduceat(D[:, :2], first))
        hi[p] = np.maximum(hi[p], np.maximum.reduceat(D[:, :2], first))
    return (hi - lo).max(axis=1)


def arc_windows(path, tol: float, z: float = 0.0, rmin: float = 0.0, decimals: int = 4,
                radius_tol: float = 0.0005):
    """The moves of :func:`~toolpath.gcode.arcfit.plan_arcs_pieces` of the path's pieces, window by window:
    for every window, the :class:`~toolpath.gcode.motion.Fragment` of each piece the fit settled there
    (a piece that goes on past the buffer keeps its unsettled tail for the next window)."""
    eps = tol / 16.0
    extent = _extents(path, eps, z)
    rmax = 1000.0 * np.where(extent > 0, extent, 1.0)
    started = np.zeros(path.n_pieces, bool)
    bD, bpid, bend = np.empty((0, 3)), np.empty(0, np.intp), np.empty(0, bool)
    for k in range(path.n_windows):
        D, pid, is_end = window_samples(path, k, eps, z)
        bD, bpid, bend = np.vstack([bD, D]), np.concatenate([bpid, pid]), np.concatenate([bend, is_end])
        cut = np.flatnonzero(np.diff(bpid)) + 1
        first = np.r_[0, cut]
        starts = np.r_[first, len(bD)].astype(np.int64)
        pieces = bpid[first]
        kind, end, centre, moves = fit(bD, quantize(bD, decimals) * 10.0 ** -decimals, starts,
                                       rmax[pieces], tol - eps, rmin, decimals, radius_tol)
        mcut = np.r_[0, np.cumsum(moves)]
        keep_from = len(bD)                                   # the buffer kept for the next window
        out = []
        for q, p in enumerate(pieces):
            kq, eq, cq = kind[mcut[q]:mcut[q + 1]], end[mcut[q]:mcut[q + 1]], centre[mcut[q]:mcut[q + 1]]
            ends_here = bool(bend[starts[q + 1] - 1])
            if not ends_here:                                 # the piece goes on past the buffer
                L = len(bD) - 1
                i = np.r_[starts[q], eq[:-1]]
                ok = np.maximum(i + 3, 2 * eq - i - 1) <= L
                n_ok = len(ok) if ok.all() else int(np.argmin(ok))
                kq, eq, cq = kq[:n_ok], eq[:n_ok], cq[:n_ok]
                keep_from = int(eq[-1]) if n_ok else int(starts[q])
            # The buffer's first sample of a piece is its start, or the end of its last move settled.
            if len(kq) or not started[p] or ends_here:
                out.append(Fragment(Motion(bD[starts[q]].copy(), kq, bD[eq], center=cq.reshape(-1, 2)),
                                    not started[p], ends_here))
                started[p] = True
        bD, bpid, bend = bD[keep_from:], bpid[keep_from:], bend[keep_from:]
        yield out


def plan_arcs_path(path, tol: float, z: float = 0.0, rmin: float = 0.0, decimals: int = 4,
                   radius_tol: float = 0.0005) -> list[Motion]:
    """:func:`~toolpath.gcode.arcfit.plan_arcs_pieces` of the path's pieces, window by window."""
    return join_fragments(f for window in arc_windows(path, tol, z, rmin, decimals, radius_tol) for f in window)
