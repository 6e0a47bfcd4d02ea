"""The grid and the two passes of the time-optimal feed profile (:mod:`toolpath.motion.feed`, where the
method is explained): the intervals of every part (:class:`Grid`), the rows a x + b y <= 1 that keep
every axis' speed and acceleration within its limits on a whole interval (Bernstein hull), and the
backward (controllable sets) and forward (greedy) passes over them — in C (``toolpath/_feedkernel.c``,
loaded here) or, where it is not built, in Python (same rows, same answers).
"""

from __future__ import annotations

import ctypes
import functools
import math

import numpy as np

from toolpath import compiled
from toolpath.curve import Curve, join_pieces

__all__ = ["ABI", "ADAPTIVE_BASE", "ADAPTIVE_MAX", "ADAPTIVE_MIN", "GRADED", "MAX_DIM", "MAX_PER_SEGMENT", "Grid",
           "adaptive_counts", "kernel_available", "limits", "passes", "path_parts"]

ABI = 6                                  # tp_feed_abi() of toolpath/_feedkernel.c
MAX_DIM = 3
#: The most intervals of one segment (the C passes' buffer: K + 2 GRADED + 2 <= 1024).
MAX_PER_SEGMENT = 1000

_LIB = compiled.library("_feedkernel", "tp_feed_abi", ABI, "the Python feed passes")
if _LIB is not None:
    _P = ctypes.c_void_p
    _LIB.tp_feed_passes.restype = ctypes.c_int64
    _LIB.tp_feed_passes.argtypes = [ctypes.c_int64, ctypes.c_int64, ctypes.c_int64, _P, _P,
                                    _P, ctypes.c_int64, _P, _P, _P, _P, ctypes.c_double, _P,
                                    _P, _P, _P]


def kernel_available() -> bool:
    return _LIB is not None


# --- the grid ---------------------------------------------------------------------------------------
def path_parts(curves) -> list[Curve]:
    """The path as few Curves as possible (pieces that join become one Curve with breaks)."""
    from toolpath.path import Path
    if isinstance(curves, Path):
        return [curves.curve()]
    if isinstance(curves, Curve):
        return [curves]
    curves = [c.curve() if isinstance(c, Path) else c for c in curves]
    if not curves:
        raise ValueError("the path has no pieces")
    joined = join_pieces(curves) if len(curves) > 1 else curves[0]
    return [joined] if joined is not None else curves


#: Intervals halving toward every exact stop (inside the first/last uniform interval of a piece): a
#: ramp from rest takes a whole interval (w is linear in σ), so a coarse interval at a stop would make
#: the start as slow as a ramp over all of it.
GRADED = 10

#: The default grid (``per_segment=None``): ``ADAPTIVE_BASE``·ρ² intervals on a segment whose parameter
#: speed |C'(t)| varies by the factor ρ = max/min over it, within [ADAPTIVE_MIN, ADAPTIVE_MAX].
ADAPTIVE_BASE = 13
ADAPTIVE_MIN = 16
ADAPTIVE_MAX = 96


def adaptive_counts(c: Curve, base: int = ADAPTIVE_BASE, low: int = ADAPTIVE_MIN,
                    top: int = ADAPTIVE_MAX) -> np.ndarray:
    """Intervals per segment of ``c`` for the default grid: ``base``·ρ² within [low, top], ρ the ratio of
    the largest to the smallest parameter speed |C'(t)| on the segment (at five points: this chooses a
    grid, it bounds nothing; every grid keeps the limits).

    Why the parameter speed: the profile is linear in σ̇² = v²/|C'(σ)|² on each interval, so where |C'|
    varies inside a segment a motion at a steady or steadily growing speed v is far from linear in σ
    there, and the grid's error (first order where an acceleration limit binds: module docstring of
    :mod:`toolpath.motion.feed`) grows with it. Measured on the benchmark's certified walk (10⁴
    waypoints, 8 per segment): the segment's time 1.5 % above a fine grid's at ρ < 1.1, 5.6 % at ρ
    1.3–1.6, 11 % at ρ 1.6–2. With these counts: 235 000 intervals and 0.89 % above a grid of 192 per
    segment, against 240 000 and 1.02 % at 24 everywhere; on other paths between 0.1 % and 1.4 %
    (a 3D walk: 1.38 % against 1.15 % at 24, at 5 % fewer intervals)."""
    coef = c.coef(0, c.n_segments)                          # (4, m, d): C'(t) = c1 + 2 c2 t + 3 c3 t²
    t = np.array([0.0, 0.25, 0.5, 0.75, 1.0])[:, None]
    speed2 = np.zeros((len(t), c.n_segments))
    for i in range(c.dim):              # axis by axis: numpy is slow over a last axis of 2 or 3
        d1 = coef[1, :, i] + t * (2.0 * coef[2, :, i] + 3.0 * t * coef[3, :, i])
        speed2 += d1 * d1
    lo, hi = speed2.min(axis=0), speed2.max(axis=0)
    rho2 = np.where(lo > 0, hi / np.where(lo > 0, lo, 1.0), np.inf)       # ρ²
    return np.clip(np.round(base * np.minimum(rho2, 1e6)), low, top).astype(np.int64)


class Grid:
    """The intervals of all parts, in order along each: ``K[p][i]`` on segment i of part p (one K for
    all: an int), uniform in the segment's t, the first and last of every piece split toward the stop
    into ``GRADED`` halving ones. ``base``: the first interval of every part; ``flags`` per part and
    segment (bit 1: a piece starts there, 2: ends). Per interval (built on first use: the C passes
    enumerate the intervals themselves) its part, segment ``seg``, local range [``t0``, ``t1``], the
    segment's span (σ = knot + span·t) and width ``H`` in σ; ``stop`` per node (the ends of every
    piece)."""

    def __init__(self, parts: list[Curve], K, graded: int = GRADED):
        self.G = graded
        self.parts = parts
        if np.ndim(K) == 0:
            K = [np.full(c.n_segments, int(K), dtype=np.int64) for c in parts]
        self.K = [np.ascontiguousarray(k, dtype=np.int64) for k in K]
        # Edges of the graded intervals at a stop, in units of the segment's first uniform interval
        # 1/K: 0 < 2^-G < … < 1/2 < 1 (divided by K where used, the same division in C).
        self.edges = np.concatenate([[0.0], 2.0 ** -np.arange(graded, 0, -1), [1.0]])
        self.flags, self.counts = [], []
        for c, k in zip(parts, self.K):
            m = c.n_segments
            brk = np.asarray(c.breaks, dtype=np.intp)
            flags = np.zeros(m, dtype=np.uint8)
            flags[0] |= 1
            flags[brk] |= 1
            flags[m - 1] |= 2
            flags[brk - 1] |= 2
            self.flags.append(flags)
            ends = (flags & 1).astype(np.intp) + (flags >> 1).astype(np.intp)
            self.counts.append(k + graded * ends)
        self.base = np.concatenate([[0], np.cumsum([int(n.sum()) for n in self.counts])]).astype(np.intp)
        self.n = int(self.base[-1])

    @functools.cached_property
    def _arrays(self):
        G = self.G
        g0, g1 = self.edges[:-1], self.edges[1:]
        segs, t0s, t1s, stops = [], [], [], []
        for c, flags, cnt, Ks in zip(self.parts, self.flags, self.counts, self.K):
            m = c.n_segments
            # Intervals of a segment in order: G + 1 graded ones where a piece starts (replacing the first
            # uniform one), the uniform ones j/K … (j + 1)/K, G + 1 graded ones where a piece ends
            # (``segment_intervals`` in the C file).
            seg = np.repeat(np.arange(m), cnt)
            K = Ks[seg].astype(float)
            r = np.arange(len(seg)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            f, l = (flags[seg] & 1).astype(bool), (flags[seg] & 2).astype(bool)
            j = r - G * f                                     # index on the uniform grid (after the start)
            head = f & (r <= G)
            tail = l & (j >= K - 1)
            e = np.clip(j - (K - 1), 0, G).astype(np.intp)
            rr = np.minimum(r, G)
            t0 = np.where(head, g0[rr] / K, np.where(tail, 1.0 - g1[::-1][e] / K, j / K))
            t1 = np.where(head, g1[rr] / K, np.where(tail, 1.0 - g0[::-1][e] / K, (j + 1) / K))
            stop = np.zeros(len(seg) + 1, dtype=np.uint8)
            stop[:-1] = head & (r == 0)
            stop[-1] = 1
            segs.append(seg)
            t0s.append(t0)
            t1s.append(t1)
            stops.append(stop if not stops else stop[1:])              # a part's first node: the last's end
        seg = np.concatenate(segs)
        t0, t1 = np.concatenate(t0s), np.concatenate(t1s)
        span = np.concatenate([c.spans[s] for c, s in zip(self.parts, segs)])
        part = np.repeat(np.arange(len(self.parts)), np.diff(self.base))
        return dict(seg=seg, t0=t0, t1=t1, span=span, H=span * (t1 - t0), u0=seg + t0, part=part,
                    stop=np.concatenate(stops))

    seg = property(lambda self: self._arrays["seg"])
    t0 = property(lambda self: self._arrays["t0"])
    t1 = property(lambda self: self._arrays["t1"])
    span = property(lambda self: self._arrays["span"])
    H = property(lambda self: self._arrays["H"])
    u0 = property(lambda self: self._arrays["u0"])               # global parameter of the start
    part = property(lambda self: self._arrays["part"])
    stop = property(lambda self: self._arrays["stop"])

    def bernstein(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """The Bernstein coefficients of C''(σ) (P, n × 2 × d) and C'(σ) (Q, n × 3 × d) on every
        interval of part p (the numpy form of ``interval_data`` in the C file)."""
        c = self.parts[p]
        sl = slice(self.base[p], self.base[p + 1])
        seg, a = self.seg[sl], self.span[sl][:, None]
        d0 = c.segment_eval(seg, self.t0[sl], 1) / a          # C'(σ) = C'(t)/a, C''(σ) = C''(t)/a²
        d1 = c.segment_eval(seg, self.t1[sl], 1) / a
        e0 = c.segment_eval(seg, self.t0[sl], 2) / a ** 2
        e1 = c.segment_eval(seg, self.t1[sl], 2) / a ** 2
        # Bernstein middle point of a quadratic: Q1 = Q0 + (H/2)·dQ/dσ at the start.
        q1 = d0 + 0.5 * self.H[sl][:, None] * e0
        return np.stack([e0, e1], axis=1), np.stack([d0, q1, d1], axis=1)


# --- the passes -------------------------------------------------------------------------------------
def limits(dim: int, feed, vmax, amax):
    def per_axis(value, name):
        v = np.broadcast_to(np.asarray(value, dtype=float), (dim,)) if np.ndim(value) == 0 else \
            np.asarray(value, dtype=float)
        if v.shape != (dim,):
            raise ValueError(f"{name} needs one value per axis ({dim}), got {np.shape(value)}")
        if not (v > 0).all() or np.isnan(v).any():
            raise ValueError(f"{name} must be positive (inf for no limit), got {v.tolist()}")
        return v
    vmax, amax = per_axis(vmax, "vmax"), per_axis(amax, "amax")
    feed = float(feed)
    if not (feed > 0 and np.isfinite(feed)):
        raise ValueError(f"feed must be a positive finite speed, got {feed}")
    return feed, vmax, amax


def _rows(P, Q, H, inv_a, inv_v2, inv_f2):
    """The rows a x + b y <= 1 of every interval (the numpy form of ``interval_rows`` in the C file):
    A, B of shape (n, 6 + 6d); a row of zeros holds always. P (n, 2, d), Q (n, 3, d), H (n,)."""
    q0, q1, q2 = Q[:, 0], Q[:, 1], Q[:, 2]
    r = np.stack([q0 * q0, q0 * q1, (q0 * q2 + 2 * q1 * q1) / 3, q1 * q2, q2 * q2], axis=1)  # (n, 5, d)
    R = r.sum(axis=2) * inv_f2
    with np.errstate(invalid="ignore"):
        axes = np.where(inv_v2 > 0, r * inv_v2, -np.inf)
    R = np.maximum(R, axes.max(axis=2))                       # (n, 5): the merged speed rows' r_j
    zero = np.zeros((len(H), 1))
    A = [np.concatenate([(5 - np.arange(5)) * R / 5, zero], axis=1)]
    B = [np.concatenate([zero, np.arange(1, 6) * R / 5], axis=1)]
    k = (0.5 / H)[:, None]
    p0, p1 = P[:, 0], P[:, 1]
    s = np.where(inv_a > 0, inv_a, 0.0)
    for ga, gb in ((p0 - q0 * k, q0 * k), (0.5 * p1 - q1 * k, 0.5 * p0 + q1 * k), (-q2 * k, p1 + q2 * k)):
        A += [-ga * s, ga * s]
        B += [-gb * s, gb * s]
    return np.concatenate(A, axis=1), np.concatenate(B, axis=1)


def _y_range(A, B, x, Y):
    lo, hi = 0.0, Y
    for a, b in zip(A, B):
        r = 1.0 - a * x
        if b > 0:
            if r < hi * b:
                hi = r / b
        elif b < 0:
            if r < lo * b:
                lo = r / b
        elif r < 0:
            lo = math.inf
    return lo, hi


def _lp_max_x(A, B, X, Y):
    """Largest x <= X with some y in [0, Y] on all rows (the Python form of the C file's LP): at y = Y
    the least bound of the rows with a > 0 when it is optimal (see ``fast_max_x`` there), else by
    bisection on x (x = 0 is always feasible)."""
    x, bb = X, 0.0
    for a, b in zip(A, B):
        if a > 0 and 1.0 - b * Y < x * a:
            x, bb = (1.0 - b * Y) / a, b
    if x >= 0 and bb <= 0 and all(a > 0 or a * x + b * Y <= 1.0 for a, b in zip(A, B)):
        return x
    lo, hi = 0.0, X
    ylo, yhi = _y_range(A, B, hi, Y)
    if ylo <= yhi:
        return hi
    for _ in range(200):
        if hi - lo <= 1e-15 * hi:
            break
        mid = 0.5 * (lo + hi)
        ylo, yhi = _y_range(A, B, mid, Y)
        lo, hi = (mid, hi) if ylo <= yhi else (lo, mid)
    return lo


def _passes_python(g: Grid, p: int, inv_a, inv_v2, inv_f2) -> np.ndarray:
    """The passes of the C file in Python (where it is not built): the rows of all intervals at once
    in numpy, the sequential passes over them as Python floats."""
    P, Q = g.bernstein(p)
    lo = g.base[p]
    H, stop = g.H[lo:g.base[p + 1]], g.stop[lo:g.base[p + 1] + 1].tolist()
    A, B = _rows(P, Q, H, inv_a, inv_v2, inv_f2)
    A, B = A.tolist(), B.tolist()
    n = len(A)
    c = [0.0] * (n + 1)
    for k in range(n - 1, 0, -1):
        if not stop[k]:
            X = 1.0 / A[k][0] if A[k][0] > 0 else math.inf
            c[k] = _lp_max_x(A[k], B[k], X, c[k + 1])
    w = [0.0] * (n + 1)
    for k in range(n):
        if not (k + 1 == n or stop[k + 1]):
            w[k + 1] = max(_y_range(A[k], B[k], w[k], c[k + 1])[1], 0.0)
    return np.array(w)


def passes(g: Grid, feed, vmax, amax, use_kernel: bool | None = None):
    """σ̇² at every node of the grid and every interval's duration: each part's passes (parts meet at
    exact stops)."""
    inv_a = np.ascontiguousarray(1.0 / amax)
    inv_v2 = np.ascontiguousarray(1.0 / vmax ** 2)
    inv_f2 = 1.0 / feed ** 2
    if use_kernel is None:
        use_kernel = _LIB is not None
    w = np.empty(g.n + 1)
    if not use_kernel:
        for p in range(len(g.parts)):
            w[g.base[p]:g.base[p + 1] + 1] = _passes_python(g, p, inv_a, inv_v2, inv_f2)
        with np.errstate(divide="ignore"):
            return w, 2.0 * g.H / (np.sqrt(w[:-1]) + np.sqrt(w[1:]))
    dt = np.empty(g.n)
    edges = np.ascontiguousarray(g.edges)
    for p, c in enumerate(g.parts):
        lo, hi = g.base[p], g.base[p + 1]
        m = c.n_segments
        coef = np.ascontiguousarray(c.coef(0, m), dtype=float)
        span = np.ascontiguousarray(c.spans[:m], dtype=float)
        flags = np.ascontiguousarray(g.flags[p])
        out, bounds = w[lo:hi + 1], np.empty(hi - lo + 1)        # parts share a node: a stop, 0 in both
        reach = np.empty(hi - lo, dtype=np.uint8)
        part_dt = dt[lo:hi]
        rc = _LIB.tp_feed_passes(hi - lo, m, c.dim, coef.ctypes.data, span.ctypes.data, g.K[p].ctypes.data,
                                 g.G, edges.ctypes.data, flags.ctypes.data, inv_a.ctypes.data,
                                 inv_v2.ctypes.data, inv_f2, out.ctypes.data, part_dt.ctypes.data,
                                 bounds.ctypes.data, reach.ctypes.data)
        if rc != 0:
            raise ValueError(f"the feed kernel takes paths of 1 to {MAX_DIM} axes and 2 to "
                             f"{MAX_PER_SEGMENT} intervals per segment")
    return w, dt
