"""The tolerance polyline of a long path, window by window (paper §7.2): :func:`windowed_polyline`.

:func:`toolpath.chords.tolerance_polyline` places the vertices of a path of more than ``_BIG_PATH``
segments here. The path (a :class:`~toolpath.curve.Curve` or a :class:`~toolpath.path.Path`) is read by
runs of segments (a Path's windows), so its curve is never held at once:

1. **Φ = ∫√κ ds** on K cells a segment (midpoint rule), its prefix sums Φ(i) at the segment joints kept
   (8 bytes a segment). A run's sums start from the previous run's last value, and ``np.cumsum`` adds in
   order, so the sums are those of the whole path whatever the runs are.
2. **Placement**: every piece gets n = ⌈share/h⌉ chords equidistributing its share of Φ (h = √(8·tol)),
   its ends at its corners; a vertex is located in its segment from Φ(i) and that segment's cells.
3. **Check**, run by run with the placement: every chord's rigorous bound (:func:`part_bounds`, the
   convex hull of Bézier control points of sub-arcs; parts cleared by the hull of the whole part are
   not refined), in blocks of parts.
4. **Local re-placement**: the chords are grouped in *blocks* of ``block`` chords of the first placement;
   a block holding a failing chord (bound ρ·tol > tol) is placed again with the chord's weight raised to
   √ρ·1.05 and one chord more for every piece spacing gained, its ends fixed (a few rounds); a chord
   still failing after that is split at its parameter midpoint until none does.

Every step works on one vertex, chord, part or block at a time (elementwise arithmetic, sums in a fixed
order, maxima), so the vertices do not depend on the runs the path was read in: a Path with windows of
16 segments gives the very bytes of one window. For the same reason steps 2–5 are made for ``_CHUNK``
vertices of the first placement at a time (:func:`polyline_runs`, whole blocks): only Φ (8 bytes a
segment) is held for the whole path, and G-code lines take the vertices run by run (issue 19).
"""

from __future__ import annotations

import numpy as np

from toolpath.arcseries import horner
from toolpath.curve import Curve
from toolpath.sizes import _check_size, sample_limit

__all__ = ["part_bounds", "polyline_runs", "split_failing", "windowed_polyline"]

_RUN = 1 << 14              # segments a run of a Curve (a Path is read by its windows)
_PARTS = 1 << 14            # chord parts per block of the bound
_TOLERANCE_BYTES = 256      # bytes per vertex while a tolerance polyline is placed and checked
_CHUNK = 1 << 18            # vertices of the first placement re-placed and checked at a time


def _endpoint(curve) -> np.ndarray:
    return curve.points[0] if curve.closed else curve.points[-1]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Σ a[..., k]·b[..., k] in the order k = 0, 1, … (einsum may pick its order by the arrays' shape)."""
    out = a[..., 0] * b[..., 0]
    for k in range(1, a.shape[-1]):
        out += a[..., k] * b[..., k]
    return out


def _runs(curve):
    """(start, stop) of the runs of segments the path is read in: a Path's windows, else runs of _RUN."""
    step = getattr(curve, "window", _RUN)
    m = curve.n_segments
    return [(s, min(m, s + step)) for s in range(0, m, step)]


def _coef_at(curve, segs: np.ndarray) -> np.ndarray:
    """Power-basis coefficients (4, len(segs), d) of the sorted segments ``segs``, a window at a time."""
    if isinstance(curve, Curve):
        return curve._coef[:, segs]
    if curve.n_windows == 1:
        return curve.curve()._coef[:, segs]
    w = curve.window
    cuts = np.searchsorted(segs, np.arange(0, curve.n_segments + w, w))
    parts = [curve.window_curve(k)._coef[:, segs[a:b] - k * w]
             for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])) if b > a]
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)


def _cells(coef: np.ndarray, K: int) -> np.ndarray:
    """∫√κ ds over K equal cells of every segment (midpoint rule), shape (n, K).

    √κ·|C'| = (|C'×C''|² / |C'|²)^¼. With C' = c₁ + 2c₂t + 3c₃t² and C'' = 2c₂ + 6c₃t both are quartics in
    t whose coefficients come from the Gram matrix Gᵢⱼ = cᵢ·cⱼ (C'×C'' = 2c₁∧c₂ + 6t c₁∧c₃ + 6t² c₂∧c₃,
    ⟨a∧b, c∧d⟩ = (a·c)(b·d) − (a·d)(b·c), Lagrange's identity): a few products a segment, then Horner
    at the K midpoints, in any dimension."""
    c1, c2, c3 = coef[1], coef[2], coef[3]
    g11, g22, g33 = _dot(c1, c1), _dot(c2, c2), _dot(c3, c3)
    g12, g13, g23 = _dot(c1, c2), _dot(c1, c3), _dot(c2, c3)
    speed = (g11, 4 * g12, 4 * g22 + 6 * g13, 12 * g23, 9 * g33)               # |C'|², t⁰ … t⁴
    cross = (4 * (g11 * g22 - g12 * g12), 24 * (g11 * g23 - g12 * g13),
             36 * (g11 * g33 - g13 * g13) + 24 * (g12 * g23 - g13 * g22),
             72 * (g12 * g33 - g13 * g23), 36 * (g22 * g33 - g23 * g23))      # |C'×C''|²
    t = (np.arange(K) + 0.5) / K

    def horner(c):
        out = c[4][:, None] * t
        for k in (3, 2, 1):
            out += c[k][:, None]
            out *= t
        out += c[0][:, None]
        return out

    a, q = horner(speed), horner(cross)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.sqrt(np.sqrt(np.maximum(q, 0.0) / a))
    g = np.where(a > 0, g, 0.0)
    g *= 1.0 / K
    return np.nan_to_num(g, nan=0.0, posinf=0.0)


def _eval(coef: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points of the segments of ``coef`` (4, n, d) at local t (n,), Horner in Curve's order."""
    return horner(coef, t[:, None])


def _locate(curve, phi: np.ndarray, tau: np.ndarray, seg: np.ndarray, K: int):
    """Global parameters u and points of targets Φ = ``tau`` in segments ``seg`` (sorted): inside a
    segment, linear in Φ on its cells (the same cells as the prefix sums ``phi``)."""
    u, X = np.empty(len(tau)), np.empty((len(tau), curve.dim))
    for a in range(0, len(tau), _PARTS):
        sl = slice(a, a + _PARTS)
        s = seg[sl]
        coef = _coef_at(curve, s)
        C = np.cumsum(_cells(coef, K), axis=1)
        r = np.minimum(tau[sl] - phi[s], C[:, -1])
        j = (C[:, :-1] <= r[:, None]).sum(axis=1)
        rows = np.arange(len(s))
        start = np.where(j > 0, C[rows, np.maximum(j - 1, 0)], 0.0)
        width = C[rows, j] - start
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(width > 0, (r - start) / width, 0.0)
        t = (j + np.clip(frac, 0.0, 1.0)) / K
        u[sl] = s + t
        X[sl] = _eval(coef, t)
    return u, X


def part_bounds(coef: np.ndarray, ta: np.ndarray, tb: np.ndarray, A: np.ndarray, B: np.ndarray,
                pieces: int = 4, dot=None) -> np.ndarray:
    """Squared upper bound of the distance from the chord ``A → B`` of the part ``[ta, tb]`` of every
    segment of ``coef`` (4, parts, d).

    Why this is a guarantee: the part is split into ``pieces`` sub-arcs; every sub-arc is a cubic, so it
    lies in the convex hull of its own Bézier control points. The distance to a line *segment* (a convex
    set) is a convex function, so its maximum over a hull is reached at a control point: the maximum
    over the control points bounds the true deviation; refining by ``pieces`` makes the hull hug the
    curve (overestimate ≈ 1/pieces²).

    ``dot``: the row-wise dot product (default: sums in a fixed order, so the bound cannot depend on how
    the chords are cut into windows)."""
    _dot_ = _dot if dot is None else dot
    c0, c1, c2, c3 = (c[:, None, :] for c in coef)                        # (parts, 1, d)
    A = A[:, None, :]
    AB = B[:, None, :] - A
    h = ((tb - ta) / pieces)[:, None, None]
    t = ta[:, None, None] + (tb - ta)[:, None, None] * (np.arange(pieces) / pieces)[None, :, None]
    # Taylor coefficients at each sub-arc start: C(t + hτ) = x0 + e1 τ + e2 τ² + e3 τ³, τ in [0, 1].
    x0 = ((c3 * t + c2) * t + c1) * t + c0 - A                   # relative to the chord start
    e1 = ((3 * c3 * t + 2 * c2) * t + c1) * h
    e2 = (3 * c3 * t + c2) * (h * h)
    e3 = c3 * (h * h * h)
    L2 = _dot_(AB, AB)
    inv = np.where(L2 > 0, 1.0 / np.where(L2 > 0, L2, 1.0), 0.0)
    best = np.zeros(len(ta))
    # Bézier control points of that cubic: x0, x0 + e1/3, x0 + (2e1 + e2)/3, x0 + e1 + e2 + e3.
    for w in (x0, x0 + e1 / 3.0, x0 + (2 * e1 + e2) / 3.0, x0 + e1 + e2 + e3):
        lam = np.clip(_dot_(w, AB) * inv, 0.0, 1.0)
        r = w - lam[..., None] * AB
        best = np.maximum(best, _dot_(r, r).max(axis=1))
    return best


def _bounds(curve, u0, u1, P0, P1, tol: float) -> np.ndarray:
    """Upper bound of the distance from the curve of every chord ``P0[k] → P1[k]`` over ``[u0[k], u1[k]]``
    (sorted, not overlapping): the chords cut at the segment joints inside them into parts, the parts
    taken in blocks of _PARTS (a window at a time), each part's bound on its own, a chord's the maximum.
    Exact (4 sub-arcs a part) where it exceeds ``tol``; below ``tol`` it may be the coarser hull of whole
    parts."""
    tol2 = tol * tol
    m = curve.n_segments
    out = np.zeros(len(u0))
    if not len(u0):
        return out
    base = np.floor(u0).astype(np.intp)
    nparts = np.maximum(np.ceil(u1).astype(np.intp) - base, 1)
    first = np.cumsum(nparts) - nparts
    total = int(first[-1] + nparts[-1])
    for a in range(0, total, _PARTS):
        p = np.arange(a, min(total, a + _PARTS))
        chord = np.searchsorted(first, p, side="right") - 1
        seg = np.minimum(base[chord] + (p - first[chord]), m - 1)
        ta = np.maximum(u0[chord], seg) - seg
        tb = np.minimum(u1[chord], seg + 1) - seg
        coef, A, B = _coef_at(curve, seg), P0[chord], P1[chord]
        # The hull of the whole part first; only parts it does not clear are refined into sub-arcs. A
        # chord fails exactly when a refined part exceeds the tolerance (a cleared part is below it), and
        # a failing chord's bound is its refined maximum: only a passing chord's figure is coarser.
        best = part_bounds(coef, ta, tb, A, B, pieces=1)
        near = np.flatnonzero(best > tol2)
        if len(near):
            best[near] = part_bounds(coef[:, near], ta[near], tb[near], A[near], B[near])
        starts = np.flatnonzero(np.concatenate([[True], chord[1:] != chord[:-1]]))
        c = chord[starts]
        out[c] = np.maximum(out[c], np.maximum.reduceat(best, starts))
    return np.sqrt(out)


def _points_at(curve, u: np.ndarray) -> np.ndarray:
    seg = np.minimum(np.floor(u).astype(np.intp), curve.n_segments - 1)
    return _eval(_coef_at(curve, seg), u - seg)


def windowed_polyline(curve, tol: float, safety: float = 1.0, per_segment: int = 16, block: int = 64,
                      rounds: int = 6, max_splits: int = 60):
    """A polyline whose distance from ``curve`` (a Curve or a Path) never exceeds ``tol``: (vertices,
    their global parameters u, optimum ∫√(κ/(8·tol)) ds), placed as the module docstring says (the runs
    of :func:`polyline_runs`, joined)."""
    optimum, runs = polyline_runs(curve, tol, safety, per_segment, block, rounds, max_splits)
    parts = list(runs)
    return (np.concatenate([X for X, _ in parts]), np.concatenate([u for _, u in parts]), optimum)


def polyline_runs(curve, tol: float, safety: float = 1.0, per_segment: int = 16, block: int = 64,
                  rounds: int = 6, max_splits: int = 60):
    """(optimum, an iterator of (vertices, u) runs) of :func:`windowed_polyline`: steps 2–5 are made
    ``_CHUNK`` vertices of the first placement at a time (whole blocks, each run ending at a block's
    first vertex, which the next run begins with), so the vertices are never all held at once (at 10⁷,
    some 250 bytes a vertex while they are placed). Every step works on one vertex, chord or block, so
    the runs are the placement of all vertices at once; only the split step's cap on new vertices is
    counted per run. Φ and the size check are made before this returns."""
    m, K = curve.n_segments, per_segment
    off = curve.piece_offsets
    h = np.sqrt(8.0) * np.sqrt(tol)                              # (8·tol overflows at 1e308)
    # 1. Φ at the segment joints, run by run.
    phi = np.zeros(m + 1)
    for s, e in _runs(curve):
        T = np.cumsum(_cells(curve.coef(s, e), K), axis=1)[:, -1]
        phi[s + 1:e + 1] = np.cumsum(np.concatenate([phi[s:s + 1], T]))[1:]
    optimum = float(phi[-1] / h)
    _check_size(optimum / safety + len(off), curve.dim, f"a tolerance of {tol:g}",
                bytes_per_sample=_TOLERANCE_BYTES)
    # 2. n chords a piece equidistributing its share of Φ.
    share = phi[off[1:]] - phi[off[:-1]]
    spacing = safety * h
    n = np.maximum(1, np.ceil(share / spacing)).astype(np.intp)
    first_v = np.cumsum(n) - n                                   # every piece's first vertex
    N = int(n.sum())
    # Runs end at block anchors (a piece's vertex j with j % block == 0), or at the last vertex N.
    per = -(-n // block)
    anchors = np.append(np.repeat(first_v, per)
                        + block * (np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per)), N)
    ends = np.unique(np.append(anchors[np.searchsorted(anchors, np.arange(_CHUNK, N, _CHUNK))], N))
    del anchors

    def run(g0: int, g1: int):
        return _place_run(curve, tol, phi, share, n, first_v, g0, g1, K, block, rounds, max_splits)

    def gen():
        g0 = 0
        for g1 in ends.tolist():
            X, u = run(g0, g1)
            yield (X, u) if g1 == N else (X[:-1], u[:-1])
            g0 = g1

    return optimum, gen()


def _place_run(curve, tol, phi, share, n, first_v, g0: int, g1: int, K: int, block: int, rounds: int,
               max_splits: int):
    """Steps 2–5 for the vertices ``g0 .. g1`` of the first placement (both ends included; ``g1`` is a
    block anchor or the last vertex): (vertices, u) from ``g0`` to ``g1``."""
    m = curve.n_segments
    off = curve.piece_offsets
    N = int(n.sum())
    inner = np.arange(g0, min(g1 + 1, N))
    piece = np.searchsorted(first_v, inner, side="right") - 1
    j = inner - first_v[piece]
    tau = phi[off[:-1]][piece] + (j / n[piece]) * share[piece]
    seg = np.clip(np.searchsorted(phi, tau, side="right") - 1, off[:-1][piece], off[1:][piece] - 1)
    corner = j == 0
    L = len(inner)
    u, X = np.empty(L + (g1 == N)), np.empty((L + (g1 == N), curve.dim))
    if g1 == N:
        u[L], X[L] = m, _endpoint(curve)
    # 3. Placed and checked a block of vertices at a time (_locate), then every chord of the run.
    u[:L], X[:L] = _locate(curve, phi, tau, seg, K)
    at = np.flatnonzero(corner)
    u[at] = off[:-1][piece[at]]
    X[at] = curve.points[off[:-1][piece[at]]]
    ratio = _bounds(curve, u[:-1], u[1:], X[:-1], X[1:], tol) / tol
    if g1 == N:
        tau = np.append(tau, phi[-1])
        anchor = np.append(j % block == 0, True)
        piece = np.append(piece, len(n) - 1)
    else:
        anchor = j % block == 0
        anchor[-1] = True
    # Equal parameters (rounding): one vertex, the last (a corner or the end is exact), an anchor if
    # either was; the chord that now ends there is checked again.
    keep = np.concatenate([np.diff(u) > 0, [True]])
    if not keep.all():
        grp = np.searchsorted(np.flatnonzero(keep), np.arange(len(u)))
        merged = np.zeros(int(keep.sum()), dtype=bool)
        np.logical_or.at(merged, grp, anchor)
        ratio = np.append(ratio, 0.0)[keep][:-1]
        u, X, tau, piece, anchor = u[keep], X[keep], tau[keep], piece[keep], merged
        ends = np.unique(grp[~keep])
        redo = ends[ends > 0] - 1
        ratio[redo] = _bounds(curve, u[redo], u[redo + 1], X[redo], X[redo + 1], tol) / tol
    # 4. Blocks holding a failing chord are placed again, each on its own (the same numbers whatever else
    # fails), a few rounds; then checked together. Per vertex: the chord that starts there (its bound
    # ratio and its span of the block's measure M, which starts as Φ).
    ratio = np.append(ratio, 0.0)
    span = np.append(np.diff(tau), 0.0)
    delta = share / n                                  # a piece's spacing in Φ: one chord's worth
    for _ in range(rounds):
        A = np.flatnonzero(anchor)
        bad_blocks = np.unique(np.searchsorted(A, np.flatnonzero(ratio > 1), side="right") - 1)
        if not len(bad_blocks):
            break
        new_tau, new_piece, new_span, where = [], [], [], []
        for b in bad_blocks.tolist():
            a, z = int(A[b]), int(A[b + 1])
            p = int(piece[a])
            w = np.where(ratio[a:z] > 1, np.sqrt(ratio[a:z]) * 1.05, 1.0)
            M = np.concatenate([[0.0], np.cumsum(w * span[a:z])])
            gained = np.ceil(((w - 1.0) * span[a:z]).sum() / delta[p]) if delta[p] > 0 else 0.0
            k = z - a + int(gained)
            new_tau.append(np.interp(M[-1] * (np.arange(1, k) / k), M, tau[a:z + 1]))
            new_piece.append(np.full(k - 1, p))
            new_span.append(M[-1] / k)
            where.append((a, z))
        t_new = np.concatenate(new_tau)
        p_new = np.concatenate(new_piece)
        s_new = np.clip(np.searchsorted(phi, t_new, side="right") - 1, off[p_new], off[p_new + 1] - 1)
        u_new, X_new = _locate(curve, phi, t_new, s_new, K)
        drop = np.concatenate([np.arange(a + 1, z) for a, z in where])
        at = np.concatenate([np.full(len(t), z) for t, (a, z) in zip(new_tau, where)])
        first = np.array([a for a, _ in where])
        span[first] = new_span
        mark = np.zeros(len(u), dtype=bool)
        mark[first] = True                             # the first chord of a re-placed block
        keep = np.ones(len(u), dtype=bool)
        keep[drop] = False
        at = at - np.searchsorted(drop, at)            # insertion points once the interiors are dropped
        spans = np.concatenate([np.full(len(t), sp) for t, sp in zip(new_tau, new_span)])
        u = np.insert(u[keep], at, u_new)
        X = np.insert(X[keep], at, X_new, axis=0)
        tau = np.insert(tau[keep], at, t_new)
        span = np.insert(span[keep], at, spans)
        piece = np.insert(piece[keep], at, p_new)
        anchor = np.insert(anchor[keep], at, False)
        ratio = np.insert(ratio[keep], at, 0.0)
        mark = np.insert(mark[keep], at, True)
        ok = np.concatenate([np.diff(u) > 0, [True]])
        if not ok.all():                               # (rounding: equal parameters, one vertex)
            u, X, tau, span, piece, anchor, ratio, mark = (x[ok] for x in (u, X, tau, span, piece, anchor,
                                                                            ratio, mark))
        redo = np.flatnonzero(mark[:-1])
        ratio[redo] = _bounds(curve, u[redo], u[redo + 1], X[redo], X[redo + 1], tol) / tol
    ratio = ratio[:-1]
    # 5. Chords still failing: split at their parameter midpoints; only the new halves are checked again.
    bad = np.flatnonzero(ratio > 1)
    X, u = split_failing(curve, u, X, bad, tol, max_splits, lambda m: _points_at(curve, m),
                         lambda u0, u1, P0, P1: _bounds(curve, u0, u1, P0, P1, tol))
    return X, u


def split_failing(curve, u: np.ndarray, X: np.ndarray, bad: np.ndarray, tol: float, max_splits: int, points,
                  bound) -> tuple[np.ndarray, np.ndarray]:
    """Split the chords ``bad`` (indices into ``u``) at their parameter midpoints until ``bound`` (chords
    ``u0, u1, P0, P1`` → upper bounds of their distance from the curve) passes all; chords that passed
    keep their vertices, so only the new halves are checked again. Returns (vertices, parameters).

    A chord that fails by rounding fails again in both halves: its splits would double every round (at a
    tolerance near the rounding of the coordinates, 10⁵ vertices for an optimum of 900, then memory
    exhausted). Twice the vertices placed (and at least 10⁴ more) is far more than genuine splits need."""
    cap = min(2 * len(u) + 10_000, sample_limit(curve.dim, _TOLERANCE_BYTES))
    for _ in range(max_splits):
        if not len(bad):
            return X, u
        mids = 0.5 * (u[bad] + u[bad + 1])
        if np.any((mids <= u[bad]) | (mids >= u[bad + 1])) or len(u) + len(bad) > cap:
            break
        Xm = points(mids)
        at = bad + 1 + np.arange(len(bad))              # where the midpoints land in the new order
        u = np.insert(u, bad + 1, mids)
        X = np.insert(X, bad + 1, Xm, axis=0)
        halves = np.concatenate([at - 1, at])           # the two halves of every split chord
        halves.sort()
        bad = halves[bound(u[halves], u[halves + 1], X[halves], X[halves + 1]) > tol]
    raise ValueError(f"tolerance {tol:g} is too small for double precision on this curve")
