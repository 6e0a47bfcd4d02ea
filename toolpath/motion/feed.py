"""The time-optimal feed profile along the certified curve (issue 22, part 2).

The tool follows the certified curve ``C`` (paper Eq. 2) and should get to the end as soon as the machine
allows: path speed at most ``feed``, every axis' speed at most ``vmax[i]``, every axis' acceleration —
tangential and centripetal alike — within ``±amax[i]``, and an exact stop (speed 0) at every piece's ends
(the corners the certificate split the path at). This is the TOPP problem (time-optimal path
parameterization) and is solved as TOPP-RA does — controllable sets backward, the greedy choice forward —
with one difference that makes the limits hold *everywhere on the curve*, not only at grid points.

**The path parameter.** The profile is planned in the curve's own knot parameter σ (Eq. 1: the segment
``i`` spans ``[kᵢ, kᵢ + aᵢ]`` of σ, local ``t = (σ − kᵢ)/aᵢ``), which is C¹ along a piece, so
``w = σ̇²`` is continuous. In σ the derivatives of the curve are polynomials — C'(σ) quadratic, C''(σ)
linear on each segment — where in arc length s they are rational (``x'(s) = C'/|C'|``). With

    ẋ = C'(σ) σ̇,    ẍ = C''(σ) σ̇² + C'(σ) σ̈,

and ``σ̈ = b`` constant on each grid interval (so ``w`` is linear in σ there), every axis' acceleration
on an interval is *exactly* a quadratic polynomial of the interval's parameter τ ∈ [0, 1], and every
axis' squared speed (and the squared path speed) exactly one of degree 5, with coefficients linear in
the two nodes' ``w``. The speed ``|ẋ|`` is the speed along the curve's exact arc length; the arc length
s itself (:class:`~toolpath.arclength.ArcLength`) is needed only to state the profile as ``t(s)``,
``v(s)``.

**Why the limits hold between grid points.** A polynomial on [0, 1] written in the Bernstein basis lies
within the range of its coefficients (the basis is nonnegative and sums to 1: the convex hull property
the paper's Theorems use for the curve itself). The passes (``toolpath/_feedkernel.c``) require every
Bernstein coefficient of every axis' acceleration to be within ``±amax`` and every coefficient of the
squared speeds within ``vmax²`` (``feed²``), so the limits hold at every point of every interval, for the
very motion the profile describes (:meth:`Profile.evaluate` evaluates exactly that motion).

**How close to optimal.** The hull overestimates a polynomial's range by only O(h²) on an interval of
width h, but the largest admissible σ̈ changes along an interval, and one σ̈ for all of it must suit
its worst point: where an acceleration limit binds, the duration converges as O(h) (TOPP-RA's grid has
the same order, from the other side: it checks the limits at grid points only). The constant grows
with how much the parameter speed |C'(σ)| varies inside a segment (uneven edge lengths). With
``per_segment`` intervals per Catmull-Rom segment (default 24) the duration came out 0.1–1 % above the
limit of a fine grid, and within 0.5 % of TOPP-RA's duration on the same curve at 1 to 64 grid points
per segment, in 2D and 3D (``benchmarks/motion_topp.py``). A ramp from rest spans a whole interval
(w is linear in σ), so the first and last interval of every piece are split into ``GRADED`` intervals
halving toward the stop.

Jerk is not limited (the acceleration is piecewise constant in σ̈, so it steps at grid nodes).
"""

from __future__ import annotations

import ctypes
import functools
import math

import numpy as np

from toolpath import compiled
from toolpath.curve import Curve, join_pieces

ABI = 5                                  # tp_feed_abi() of toolpath/_feedkernel.c
MAX_DIM = 3
#: Grid intervals per Catmull-Rom segment (uniform in the segment's parameter).
PER_SEGMENT = 24

_LIB = compiled.library("_feedkernel", "tp_feed_abi", ABI, "the Python feed passes")
if _LIB is not None:
    _P = ctypes.c_void_p
    _LIB.tp_feed_passes.restype = ctypes.c_int64
    _LIB.tp_feed_passes.argtypes = [ctypes.c_int64, ctypes.c_int64, ctypes.c_int64, _P, _P,
                                    ctypes.c_int64, ctypes.c_int64, _P, _P, _P, _P, ctypes.c_double, _P,
                                    _P, _P, _P]


def kernel_available() -> bool:
    return _LIB is not None


# --- the grid ---------------------------------------------------------------------------------------
def _parts(curves) -> list[Curve]:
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


class _Grid:
    """The intervals of all parts, in order along each: K per segment, uniform in the segment's t, the
    first and last of every piece split toward the stop into ``GRADED`` halving ones. ``base``: the
    first interval of every part; ``flags`` per part and segment (bit 1: a piece starts there, 2: ends).
    Per interval (built on first use: the C passes enumerate the intervals themselves) its part,
    segment ``seg``, local range [``t0``, ``t1``], the segment's span (σ = knot + span·t) and width ``H``
    in σ; ``stop`` per node (the ends of every piece)."""

    def __init__(self, parts: list[Curve], K: int, graded: int = GRADED):
        self.K, self.G = K, graded
        self.parts = parts
        # Edges of the graded intervals at a stop: 0 < 2^-G/K < … < 1/(2K) < 1/K.
        self.edges = np.concatenate([[0.0], 2.0 ** -np.arange(graded, 0, -1) / K, [1.0 / K]])
        self.flags, self.counts = [], []
        for c in parts:
            m = c.n_segments
            brk = np.asarray(c.breaks, dtype=np.intp)
            flags = np.zeros(m, dtype=np.uint8)
            flags[0] |= 1
            flags[brk] |= 1
            flags[m - 1] |= 2
            flags[brk - 1] |= 2
            self.flags.append(flags)
            ends = (flags & 1).astype(np.intp) + (flags >> 1).astype(np.intp)
            self.counts.append(K + graded * ends)
        self.base = np.concatenate([[0], np.cumsum([int(n.sum()) for n in self.counts])]).astype(np.intp)
        self.n = int(self.base[-1])

    @functools.cached_property
    def _arrays(self):
        K, G = self.K, self.G
        g0, g1 = self.edges[:-1], self.edges[1:]
        segs, t0s, t1s, stops = [], [], [], []
        for c, flags, cnt in zip(self.parts, self.flags, self.counts):
            m = c.n_segments
            # Intervals of a segment in order: G + 1 graded ones where a piece starts (replacing the first
            # uniform one), the uniform ones j/K … (j + 1)/K, G + 1 graded ones where a piece ends
            # (``segment_intervals`` in the C file).
            seg = np.repeat(np.arange(m), cnt)
            r = np.arange(len(seg)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            f, l = (flags[seg] & 1).astype(bool), (flags[seg] & 2).astype(bool)
            j = r - G * f                                     # index on the uniform grid (after the start)
            head = f & (r <= G)
            tail = l & (j >= K - 1)
            e = np.clip(j - (K - 1), 0, G)
            rr = np.minimum(r, G)
            t0 = np.where(head, g0[rr], np.where(tail, 1.0 - g1[::-1][e], j / K))
            t1 = np.where(head, g1[rr], np.where(tail, 1.0 - g0[::-1][e], (j + 1) / K))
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
def _limits(dim: int, feed, vmax, amax):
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


def _passes_python(g: _Grid, p: int, inv_a, inv_v2, inv_f2) -> np.ndarray:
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


def _passes(g: _Grid, feed, vmax, amax, use_kernel: bool | None = None):
    """σ̇² at every node of the grid and every interval's duration: each part's passes (parts meet at
    exact stops)."""
    inv_a = np.ascontiguousarray(1.0 / amax)
    inv_v2 = np.ascontiguousarray(1.0 / vmax ** 2)
    inv_f2 = 1.0 / feed ** 2
    if use_kernel is None:
        use_kernel = _LIB is not None
    w = np.zeros(g.n + 1)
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
        out, bounds = np.empty(hi - lo + 1), np.empty(hi - lo + 1)
        reach = np.empty(hi - lo, dtype=np.uint8)
        part_dt = dt[lo:hi]
        rc = _LIB.tp_feed_passes(hi - lo, m, c.dim, coef.ctypes.data, span.ctypes.data, g.K, g.G,
                                 edges.ctypes.data, flags.ctypes.data, inv_a.ctypes.data,
                                 inv_v2.ctypes.data, inv_f2, out.ctypes.data, part_dt.ctypes.data,
                                 bounds.ctypes.data, reach.ctypes.data)
        if rc != 0:
            raise ValueError(f"the feed kernel takes paths of 1 to {MAX_DIM} axes and up to "
                             f"{1024 - 2 * g.G - 2} intervals per segment")
        w[lo:hi + 1] = out
    return w, dt


# --- the profile ------------------------------------------------------------------------------------
class Profile:
    """A time-optimal feed profile: the motion along the curve, node by node of its grid.

    ``duration`` (s); ``times`` (s) and ``w`` (σ̇²) at the grid nodes; :meth:`evaluate` positions,
    velocities and accelerations at any times; :meth:`time_at` and :meth:`speed_at` the time and the
    path speed at arc lengths s; ``s`` the arc length at the nodes, ``speeds`` the path speed there.
    On interval k (σ from σ_k to σ_k + H_k): σ̇(τ) = √w_k + b_k τ, σ(τ) = σ_k + √w_k τ + b_k τ²/2 with
    b_k = (w_{k+1} − w_k)/(2H_k), reached in 2H_k/(√w_k + √w_{k+1}) seconds.
    """

    def __init__(self, grid: _Grid, w: np.ndarray, dt: np.ndarray, feed: float, vmax: np.ndarray,
                 amax: np.ndarray):
        self._g = grid
        self.w = w
        self.feed, self.vmax, self.amax = feed, vmax, amax
        if not np.isfinite(dt).all():
            raise ValueError("no motion along the path satisfies these limits (a grid interval "
                             "would take forever)")
        self._dt = dt
        self.times = np.concatenate([[0.0], np.cumsum(dt)])
        self.duration = float(self.times[-1])
        self.dim = grid.parts[0].dim

    @functools.cached_property
    def _sd(self) -> np.ndarray:
        return np.sqrt(self.w)

    @functools.cached_property
    def _b(self) -> np.ndarray:
        return (self.w[1:] - self.w[:-1]) / (2.0 * self._g.H)

    @property
    def n_intervals(self) -> int:
        return len(self._dt)

    def _at(self, k: np.ndarray, dsig: np.ndarray, sd: np.ndarray, b: np.ndarray):
        """Position, velocity, acceleration at σ = σ_k + dsig on interval k with σ̇ = sd, σ̈ = b."""
        g = self._g
        pos = np.empty((len(k), self.dim))
        vel = np.empty_like(pos)
        acc = np.empty_like(pos)
        for p in np.unique(g.part[k]) if len(g.parts) > 1 else [0]:
            sel = slice(None) if len(g.parts) == 1 else g.part[k] == p
            kk = k[sel]
            c = g.parts[p]
            seg, a = g.seg[kk], g.span[kk]
            t = np.minimum(g.t0[kk] + dsig[sel] / a, g.t1[kk])
            pos[sel] = c.segment_eval(seg, t)
            d1 = c.segment_eval(seg, t, 1) / a[:, None]
            d2 = c.segment_eval(seg, t, 2) / (a * a)[:, None]
            vel[sel] = d1 * sd[sel, None]
            acc[sel] = d2 * (sd[sel] ** 2)[:, None] + d1 * b[sel, None]
        return pos, vel, acc

    def interval_at_time(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.n_intervals - 1)

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations (each (len(t), d)) at times ``t`` in [0, duration]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        k = self.interval_at_time(t)
        tau = np.minimum(t - self.times[k], self._dt[k])
        b = self._b[k]
        sd = np.maximum(self._sd[k] + b * tau, 0.0)
        dsig = np.clip(self._sd[k] * tau + 0.5 * b * tau * tau, 0.0, self._g.H[k])
        return self._at(k, dsig, sd, b)

    @functools.cached_property
    def _arcs(self):
        from toolpath.arclength import ArcLength
        return [ArcLength(c) for c in self._g.parts]

    @functools.cached_property
    def s(self) -> np.ndarray:
        """Arc length at every grid node: the segments' lengths from ArcLength (exact to rounding), split
        among a segment's intervals by a 10-point Gauss–Legendre rule on each, scaled to that length."""
        g = self._g
        x, wts = np.polynomial.legendre.leggauss(10)
        x, wts = 0.5 * (x + 1.0), 0.5 * wts
        out = np.empty(len(g.H) + 1)
        start = 0.0
        for p, (c, arc) in enumerate(zip(g.parts, self._arcs)):
            sl = slice(g.base[p], g.base[p + 1])
            seg, t0, t1 = g.seg[sl], g.t0[sl], g.t1[sl]
            t = t0[:, None] + (t1 - t0)[:, None] * x[None, :]
            speed = np.linalg.norm(c.segment_eval(seg[:, None], t, 1), axis=-1)
            piece = (speed * wts).sum(axis=1) * (t1 - t0)
            total = np.bincount(seg, piece, minlength=c.n_segments)
            piece *= (arc.segment_lengths / np.where(total > 0, total, 1.0))[seg]
            cum = np.concatenate([[0.0], np.cumsum(piece)]) + start
            out[g.base[p]:g.base[p + 1] + 1] = cum
            start = cum[-1]
        return out

    @property
    def length(self) -> float:
        return float(self.s[-1])

    @property
    def speeds(self) -> np.ndarray:
        """Path speed |ẋ| at every grid node (at a segment joint, from the interval after it; the end
        of every part is a stop)."""
        g = self._g
        k = np.arange(len(g.H))
        d1 = np.empty((len(k), self.dim))
        for p, c in enumerate(g.parts):
            sl = slice(g.base[p], g.base[p + 1])
            d1[sl] = c.segment_eval(g.seg[sl], g.t0[sl], 1) / g.span[sl, None]
        return np.concatenate([np.linalg.norm(d1, axis=1) * self._sd[:-1], [0.0]])

    def _locate(self, s):
        """Arc lengths → (interval, dsig within it)."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        g = self._g
        k = np.empty(len(s), dtype=np.intp)
        dsig = np.empty(len(s))
        starts = self.s[g.base]
        which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(g.parts) - 1)
        for p, arc in enumerate(self._arcs):
            sel = which == p
            if not sel.any():
                continue
            seg, t = arc.locate(np.minimum(s[sel] - starts[p], arc.total))
            u0 = g.u0[g.base[p]:g.base[p + 1]]
            u = seg + t                                   # (i, 1) and (i + 1, 0) are the same point
            kk = g.base[p] + np.clip(np.searchsorted(u0, u, side="right") - 1, 0, len(u0) - 1)
            k[sel] = kk
            dsig[sel] = np.clip((u - g.u0[kk]) * g.span[kk], 0.0, g.H[kk])
        # A part's ends exactly (the inverse of arc length is exact there only to rounding, and out of a
        # stop the speed grows as the square root of the distance).
        at_start = s == starts[which]
        k[at_start], dsig[at_start] = g.base[which[at_start]], 0.0
        at_end = s >= self.length
        k[at_end], dsig[at_end] = len(g.H) - 1, g.H[-1]
        return k, dsig

    def time_at(self, s) -> np.ndarray:
        """t(s): the time at which the tool passes arc length s."""
        k, dsig = self._locate(s)
        sd0, b = self._sd[k], self._b[k]
        root = np.sqrt(np.maximum(sd0 * sd0 + 2.0 * b * dsig, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(dsig > 0, 2.0 * dsig / (sd0 + root), 0.0)   # the stable root of σ(τ) = dsig
        return self.times[k] + np.minimum(tau, self._dt[k])

    def speed_at(self, s) -> np.ndarray:
        """v(s): the path speed |ẋ| at arc length s."""
        k, dsig = self._locate(s)
        sd = np.sqrt(np.maximum(self.w[k] + 2.0 * self._b[k] * dsig, 0.0))
        _, vel, _ = self._at(k, dsig, sd, self._b[k])
        return np.linalg.norm(vel, axis=1)


def feed_profile(curves, *, feed: float, vmax, amax, jerk=None, per_segment: int = PER_SEGMENT,
                 use_kernel: bool | None = None) -> Profile:
    """The time-optimal feed profile along a certified path.

    Parameters
    ----------
    curves : a :class:`~toolpath.curve.Curve` (its breaks are exact stops), a
        :class:`~toolpath.path.Path`, or a list of Curves (the certificate's ``pieces``), each piece
        starting and ending at rest.
    feed : the path speed limit (units/s).
    vmax, amax : per-axis velocity (units/s) and acceleration (units/s²) limits, one value per axis
        (or one for all); ``inf`` for no limit.
    jerk : not supported (must be None): the profile's acceleration steps at grid nodes.
    per_segment : grid intervals per Catmull-Rom segment (>= 2).

    Returns
    -------
    Profile : its ``duration`` is the shortest time over the grid's motions (σ̈ piecewise constant)
        within all the limits, which hold at every point of the curve (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> from toolpath import Curve
    >>> line = Curve(np.array([[0.0, 0.0], [10.0, 0.0]]))
    >>> round(feed_profile(line, feed=5.0, vmax=[10, 10], amax=[10, 10]).duration, 6)
    2.5
    """
    if jerk is not None:
        raise ValueError("jerk limits are not supported by the feed profile (its acceleration steps)")
    parts = _parts(curves)
    dim = parts[0].dim
    if any(c.dim != dim for c in parts):
        raise ValueError("all pieces must have the same dimension")
    if not 1 <= dim <= MAX_DIM:
        raise ValueError(f"the feed profile takes paths of 1 to {MAX_DIM} axes, not {dim}")
    per_segment = int(per_segment)
    if per_segment < 2:
        raise ValueError("per_segment must be at least 2 (a piece must not be a single interval)")
    feed, vmax, amax = _limits(dim, feed, vmax, amax)
    grid = _Grid(parts, per_segment)
    w, dt = _passes(grid, feed, vmax, amax, use_kernel)
    return Profile(grid, w, dt, feed, vmax, amax)
