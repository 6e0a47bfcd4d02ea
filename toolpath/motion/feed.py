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
width h (measured: the limits checked at 33 points per interval instead, which is not sound, close only
1-3 % of the gap to a fine grid), but the largest admissible σ̈ changes along an interval, and one σ̈
for all of it must suit its worst point: where an acceleration limit binds, the duration converges as
O(h) (TOPP-RA's grid has the same order, from the other side: it checks the limits at grid points only;
measured here between h and h^1.5, mostly on the accelerating arcs). The constant grows with how much
the parameter speed |C'(σ)| varies inside a segment (uneven edge lengths), so the default grid gives
such segments more intervals (:func:`~toolpath.motion.feed_passes.adaptive_counts`: 16 to 96 per
segment, about 24 on average on certified walks); the duration came out 0.1–1.4 % above the limit of a
fine grid (0.9 % on the benchmark's 10⁴-waypoint walk), and within 0.8 % of TOPP-RA's duration on the
same curve at 16 to 64 grid points per segment (``benchmarks/motion_topp.py``). A ramp from rest spans a
whole interval (w is linear in σ), so the first and last interval of every piece are split into
``GRADED`` intervals halving toward the stop.

Jerk is not limited (the acceleration is piecewise constant in σ̈, so it steps at grid nodes).
"""

from __future__ import annotations

import functools

import numpy as np

from toolpath.motion.feed_passes import (MAX_DIM, MAX_PER_SEGMENT, Grid, adaptive_counts, kernel_available,
                                         limits, passes, path_parts)

__all__ = ["Profile", "feed_profile", "kernel_available"]


# --- the profile ------------------------------------------------------------------------------------
class Profile:
    """A time-optimal feed profile: the motion along the curve, node by node of its grid.

    ``duration`` (s); ``times`` (s) and ``w`` (σ̇²) at the grid nodes; :meth:`evaluate` positions,
    velocities and accelerations at any times; :meth:`time_at` and :meth:`speed_at` the time and the
    path speed at arc lengths s; ``s`` the arc length at the nodes, ``speeds`` the path speed there.
    On interval k (σ from σ_k to σ_k + H_k): σ̇(τ) = √w_k + b_k τ, σ(τ) = σ_k + √w_k τ + b_k τ²/2 with
    b_k = (w_{k+1} − w_k)/(2H_k), reached in 2H_k/(√w_k + √w_{k+1}) seconds.
    """

    def __init__(self, grid: Grid, w: np.ndarray, dt: np.ndarray, feed: float, vmax: np.ndarray,
                 amax: np.ndarray):
        self._g = grid
        self.w = w
        self.feed, self.vmax, self.amax = feed, vmax, amax
        self._dt = dt
        self.times = np.empty(len(dt) + 1)
        self.times[0] = 0.0
        np.cumsum(dt, out=self.times[1:])
        self.duration = float(self.times[-1])
        if not np.isfinite(self.duration):          # the durations are >= 0: one inf makes the sum inf
            raise ValueError("no motion along the path satisfies these limits (a grid interval "
                             "would take forever)")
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


def feed_profile(curves, *, feed: float, vmax, amax, jerk=None, per_segment: int | None = None,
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
    per_segment : grid intervals per Catmull-Rom segment (2 to 1000), or None (the default): per
        segment from how much its parameter speed varies
        (:func:`~toolpath.motion.feed_passes.adaptive_counts`, 16 to 96; on certified walks about 24 on
        average).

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
    parts = path_parts(curves)
    dim = parts[0].dim
    if any(c.dim != dim for c in parts):
        raise ValueError("all pieces must have the same dimension")
    if not 1 <= dim <= MAX_DIM:
        raise ValueError(f"the feed profile takes paths of 1 to {MAX_DIM} axes, not {dim}")
    if per_segment is None:
        counts = [adaptive_counts(c) for c in parts]
    else:
        counts = int(per_segment)
        if not 2 <= counts <= MAX_PER_SEGMENT:
            raise ValueError(f"per_segment must be 2 to {MAX_PER_SEGMENT} (a piece must not be a single "
                             f"interval), got {counts}")
    feed, vmax, amax = limits(dim, feed, vmax, amax)
    grid = Grid(parts, counts)
    w, dt = passes(grid, feed, vmax, amax, use_kernel)
    return Profile(grid, w, dt, feed, vmax, amax)
