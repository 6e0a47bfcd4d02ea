"""The numpy form of the compiled arc-length kernel: one window of segments, its panels and the inverse
``s → (segment, t)`` for the samples that fall in it (paper §7.2, numerically).

* **Inverse** ``s → (segment, t)``: the panel holding ``s`` is found by binary search, then the panel's
  polynomial ``F(t) = r`` is solved by Newton's method from a piecewise monotone cubic guess (8 knots
  per panel), bracketed by bisection; ``F`` is non-decreasing (``v ≥ 0``), so the bracket is always
  valid. At α ≠ ½ a cusp can make ``v`` vanish (Theorem 1): a step that leaves the bracket or is not
  finite becomes a bisection, and iterations are capped, so there is no hang and no NaN.
* **Compiled kernel.** The panels, the inverse's tables and the Newton steps run in C
  (``toolpath/_arckernel.c`` through :mod:`toolpath.arckernel`) where it was compiled at install
  (:class:`_CompiledWindow`); :class:`_Window` here is the same algorithm and the fallback. The C form
  splits panels depth first, evaluates the speed at the guess's knots instead of interpolating it, and
  advances samples 16 at a time; tests hold both to the same references and to each other.
"""

from __future__ import annotations

import numpy as np

from toolpath.arcseries import (_ATOL_ROUNDING, _BRACKET, _BUILD_CHUNK, _CHEAP_STEPS, _KNOTS, _KX,
                                _PANEL_RTOL, _TINY, _TRUNCATED, _VALUES_TO_F, _VALUES_TO_KF, _VALUES_TO_KV,
                                _WEIGHTS, _clenshaw_rows, _panels, _two_diff, _two_product,
                                compensated_cumsum, horner)

__all__: list[str] = []       # the windows are ArcLength's (toolpath.arclength)

_CHUNK = 1 << 15                               # samples per vectorized block (keeps temporaries small)


class _Window:
    """Panels of a run of segments: their lengths, and the inverse for samples that fall in them."""

    def __init__(self, dc: np.ndarray, noise: np.ndarray, offset: int, h0: float = 0.0, l0: float = 0.0):
        m = dc.shape[2]                                      # dc: (3, dim, m), coordinate-major
        self.stop = offset + m
        keep = []
        for start in range(0, m, _BUILD_CHUNK):
            seg = np.arange(start, min(m, start + _BUILD_CHUNK))
            keep.extend(_panels(dc[:, :, start:start + _BUILD_CHUNK], noise[seg], seg))
        seg, a, b, vals = (np.concatenate(x) for x in zip(*keep))
        order = np.lexsort((a, seg))
        self._lseg, self._pa, self._pb = seg[order], a[order], b[order]
        self._pseg = self._lseg + offset
        self._half = half = 0.5 * (self._pb - self._pa)
        vals = vals[order]
        vals *= half[:, None]                                # dF/dx at the nodes, x in [−1, 1]
        self._plen = vals @ _WEIGHTS                         # F(1): the Gauss–Legendre rule
        self._phi, self._plo = compensated_cumsum(self._plen)
        first = np.searchsorted(self._lseg, np.arange(m + 1))  # first panel of every segment (and end)
        self.segment_lengths = np.add.reduceat(self._plen, first[:-1]) if m else np.zeros(0)
        self.prefix = compensated_cumsum(self.segment_lengths, h0, l0)
        self._vals, self._dc, self._noise = vals, dc, noise
        self._fT = None                                      # the inverse's tables: on first locate

    def _inverse_tables(self) -> None:
        vals, dc, half = self._vals, self._dc, self._half
        # F(x) = arc length from a, as a Chebyshev series by rows (N+2, panels): gathers by column.
        self._fT = _VALUES_TO_F.T @ vals.T
        # The piecewise cubic guess of the inverse: on every knot interval [X₀, X₁] of every panel, the
        # monotone cubic Hermite interpolant of x(σ) through F(Xₖ) with slopes dx/dσ = 1/F'(Xₖ), clipped
        # to [0, 3·secant] (Fritsch–Carlson), as x = A₀ + A₁θ + A₂θ² + A₃θ³ in θ = (σ − F(X₀))/w.
        kF = vals @ _VALUES_TO_KF                            # (panels, K+1)
        kV = vals @ _VALUES_TO_KV
        w = kF[:, 1:] - kF[:, :-1]
        dX = np.diff(_KX)
        with np.errstate(divide="ignore", invalid="ignore"):
            # fmin/fmax: a zero speed (slope +inf) and 0/0 give 3; both are only reached when w = 0,
            # where θ = 0 anyway.
            m0 = np.fmax(np.fmin(w / (dX * kV[:, :-1]), 3.0), 0.0)
            m1 = np.fmax(np.fmin(w / (dX * kV[:, 1:]), 3.0), 0.0)
            self._gIW = np.where(w > 0, 1.0 / w, 0.0).ravel()
        self._gF0 = kF[:, :-1].ravel()
        A = np.empty((4,) + w.shape)
        A[0] = _KX[:-1]
        np.multiply(m0, dX, out=A[1])
        A[2] = 3.0 - 2.0 * m0 - m1
        A[2] *= dX
        A[3] = m0 + m1 - 2.0
        A[3] *= dX
        self._gA = A.reshape(4, -1)
        # Where each knot interval starts inside its panel. F of the series may dip by its (tiny) error
        # where the speed nearly vanishes: the running maximum keeps the starts sorted.
        self._kmono = np.maximum.accumulate(kF[:, :-1], axis=1)
        self._ptol = _PANEL_RTOL * self._plen + self._noise[self._lseg] * half + _TINY
        # |F''(x)| = half²·|C'·C''|/|C'| ≤ half²·max |C''| on the panel (C'' = d₁ + 2d₂t is linear in t,
        # so its largest length is at an end): bounds the residual ½F''·dx² left by a Newton step.
        d1, d2 = np.take(dc[1], self._lseg, axis=1), np.take(dc[2], self._lseg, axis=1)  # (dim, P)
        ca = d1 + 2.0 * self._pa * d2
        cb = d1 + 2.0 * self._pb * d2
        self._pcurv = np.maximum(np.einsum("ij,ij->j", ca, ca), np.einsum("ij,ij->j", cb, cb))
        np.sqrt(self._pcurv, out=self._pcurv)
        self._pcurv *= half * half
        self._vals = None

    def step(self, bounds, start_hi: float, start_lo: float, next_j, step: float, atol: float):
        """Samples at exact arc lengths j·step from the starts of the pieces meeting this window: piece
        k covers its segments ``bounds[k]`` to ``bounds[k + 1]`` (local) and starts at the prefix sum of
        ``bounds[k]``, except piece 0, which starts at ``start_hi + start_lo`` (it may have begun in an
        earlier window). Its samples are j = next_j[k], next_j[k] + 1, … while j·step is before its end
        in the window; ``next_j`` is advanced past them (in place). Returns (segment, t) per sample, in
        order of piece and j, and per piece the distance from its last multiple so far to that end."""
        (hi, lo), k = self.prefix, len(bounds) - 1
        sh, sl = hi[bounds], lo[bounds]
        sh[0], sl[0] = start_hi, start_lo
        rh, rl = _two_diff(sh, hi[0])                           # starts and ends from the window start
        rl += sl - lo[0]
        ps_hi, ps_lo, end_hi, end_lo = rh[:-1], rl[:-1], rh[1:], rl[1:]
        reach = (end_hi + end_lo) - (ps_hi + ps_lo)
        count = np.maximum(np.floor(reach / step) + 2 - next_j, 0).astype(np.intp)
        which = np.repeat(np.arange(k), count)
        j = next_j[which] + (np.arange(len(which)) - np.repeat(np.cumsum(count) - count, count))
        ph, pl = _two_product(j, step)
        rs, rl = _two_diff(ph, -ps_hi[which])
        rl += pl + ps_lo[which]
        inside = (rs - end_hi[which]) + (rl - end_lo[which]) < 0.0
        sg, t = self.locate(rs[inside], rl[inside], atol)
        next_j += np.bincount(which[inside], minlength=k)
        ph, pl = _two_product(np.maximum(next_j - 1, 0), step)     # the last multiple: where it is
        rs, e = _two_diff(ph, -ps_hi)
        e += pl + ps_lo
        return sg, t, (end_hi - rs) + (end_lo - e)

    @property
    def n_panels(self) -> int:
        return len(self._plen)

    def locate(self, s, s_lo, atol: float = np.inf):
        """Arc lengths (pairs ``s + s_lo`` from the window start) → (segment, t); the residual of
        F(x) = s is brought below 1e-12 of the panel length and below ``atol`` (e.g. 1e-10 of a step)."""
        if self._fT is None:
            self._inverse_tables()
        out_seg = np.empty(len(s), dtype=np.intp)
        out_t = np.empty(len(s))
        for start in range(0, len(s), _CHUNK):
            sl = slice(start, start + _CHUNK)
            out_seg[sl], out_t[sl] = self._locate_block(s[sl], s_lo[sl], atol)
        return out_seg, out_t

    def _locate_block(self, s, s_lo, atol=np.inf):
        # The panel p holding s, by the panels' starts. (Not by a grid of all knots: where the speed
        # vanishes, a panel's series may overshoot its length at an inner knot, and a sample early in
        # the next panel would land at the end of this one.)
        p = np.searchsorted(self._phi[:-1], s, side="right") - 1
        np.clip(p, 0, len(self._plen) - 1, out=p)
        # Residual inside the panel from the pairs (s, s_lo) and (hi, lo): s − hi is exact (Sterbenz)
        # except near the very start, where s itself is small.
        r = (s - self._phi[p]) + (s_lo - self._plo[p])
        np.clip(r, 0.0, self._plen[p], out=r)
        # The knot interval j inside the panel: the last one starting at or before r.
        j = (self._kmono[p, 1:] <= r[:, None]).sum(axis=1)
        j += p * _KNOTS
        # The cubic guess on that knot interval.
        th = r - self._gF0[j]
        th *= self._gIW[j]
        np.clip(th, 0.0, 1.0, out=th)
        x = horner(np.take(self._gA, j, axis=1), th)
        np.clip(x, -1.0, 1.0, out=x)
        x = self._newton(p, r, x, atol)
        a, b = self._pa[p], self._pb[p]
        return self._pseg[p], a + 0.5 * (b - a) * (x + 1.0)

    def _newton(self, p, r, x, atol=np.inf, max_iter: int = 60):
        """Solve F_p(x) = r on [−1, 1] (F non-decreasing): Newton with F' = |C'|·(b − a)/2, kept inside
        the bracket. The first two steps run on all samples at once (no index bookkeeping); only the
        few samples not final after them iterate on."""
        # np.take along axis 1 keeps rows contiguous (a fancy index [:, p] returns them strided, which
        # makes every Clenshaw step several times slower).
        F = np.take(self._fT, p, axis=1)                      # (N+2, k)
        tol, a, half, curv = self._ptol[p], self._pa[p], self._half[p], self._pcurv[p]
        if np.isfinite(atol):                                # never below the rounding level of F
            tol = np.minimum(tol, atol + _ATOL_ROUNDING * self._plen[p])
        dc = np.take(self._dc, self._lseg[p], axis=2)         # (3, d, k)

        def speed(d, ti):                                     # |C'(t)|, d: (3, dim, k)
            D = d[2] * ti
            D += d[1]
            D *= ti
            D += d[0]
            v = D[0] * D[0]
            for k in range(1, len(D)):
                v += D[k] * D[k]
            return np.sqrt(v, out=v)

        # From the knot guess (typically within 1e-5, rarely 1e-3) one cheap step on the series truncated
        # to half its degree (its root is within ~1e-7 of F's, the coefficients decaying geometrically),
        # then full steps, bracketed, until F itself is met (one for almost every sample).
        head = F[:_TRUNCATED]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for _ in range(_CHEAP_STEPS):
                v = speed(dc, a + half * (x + 1.0)) * half
                xn = x - (_clenshaw_rows(head, x) - r) / v
                x = np.clip(np.where(np.isfinite(xn), xn, x), -1.0, 1.0)
            # First full step on all samples. After a Newton step the residual is at most ½·max|F''|·dx²
            # (curv bounds |F''| on the panel): when curv·dx² (a factor 2 of safety) is below the
            # tolerance, the step is final (no re-check).
            f = _clenshaw_rows(F, x) - r
            met = np.abs(f) <= tol
            # F(−1) = 0 and F(1) = the panel length are known: where one meets r, that end is the answer.
            end = ~met & ((r <= tol) | (self._plen[p] - r <= tol))
            below = f < 0
            lo = np.where(below, x, -1.0)
            hi = np.where(below, 1.0, x)
            dx = f / (speed(dc, a + half * (x + 1.0)) * half)
            raw = x - dx
            xn = np.clip(raw, -1.0, 1.0)
            # Strictly inside the bracket, or a bisection: a step clipped onto an end (where r is not
            # met) or onto a point already evaluated would go back and forth for ever.
            inside = np.isfinite(xn) & (xn > lo) & (xn < hi)
            final = met | end | (inside & (xn == raw) & (dx * dx * curv <= tol))
            x = np.where(met, x, np.where(inside, xn, 0.5 * (lo + hi)))    # a met sample stays put
            x[end] = np.where(r[end] <= tol[end], -1.0, 1.0)
        idx = np.flatnonzero(~final)
        if not len(idx):
            return x
        # The rest (near cusps, or a poor guess): the general bracketed loop on those samples only.
        F, r, tol, a, half, curv = np.take(F, idx, axis=1), r[idx], tol[idx], a[idx], half[idx], curv[idx]
        dc, lo, hi = np.take(dc, idx, axis=2), lo[idx], hi[idx]
        xs = x[idx]
        act = np.arange(len(idx))
        for _ in range(max_iter):
            xi = xs[act]
            f = _clenshaw_rows(np.take(F, act, axis=1), xi) - r[act]
            active = np.abs(f) > tol[act]
            if not active.any():
                break
            act, xi, f = act[active], xi[active], f[active]
            below = f < 0
            lo[act] = np.where(below, xi, lo[act])
            hi[act] = np.where(below, hi[act], xi)
            hh = half[act]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                dx = f / (speed(np.take(dc, act, axis=2), a[act] + hh * (xi + 1.0)) * hh)
                raw = xi - dx
                xn = np.clip(raw, -1.0, 1.0)
                final = (xn == raw) & (dx * dx * curv[act] <= tol[act])
            inside = np.isfinite(xn) & (xn > lo[act]) & (xn < hi[act])
            xs[act] = np.where(inside, xn, 0.5 * (lo[act] + hi[act]))
            narrow = ((hi[act] - lo[act]) <= _BRACKET) | (inside & final)
            act = act[~narrow]
            if not len(act):
                break
        x[idx] = xs
        return x


class _CompiledWindow:
    """:class:`_Window` computed by the compiled kernel: the same panels (split depth first instead of
    level by level), tables and Newton steps, samples advanced 16 at a time; the derivative coefficients,
    noise levels and prefix sums are formed there too."""

    def __init__(self, coef: np.ndarray, offset: int, kernel, h0: float = 0.0, l0: float = 0.0):
        self.stop = offset + coef.shape[1]
        self._w = kernel.window(coef, h0, l0, offset)
        self.segment_lengths, self.prefix = self._w.segment_lengths, self._w.prefix

    @property
    def n_panels(self) -> int:
        return self._w.n_panels

    def locate(self, s, s_lo, atol: float = np.inf):
        return self._w.locate(s, s_lo, atol)

    def step(self, bounds, start_hi: float, start_lo: float, next_j, step: float, atol: float):
        return self._w.step(bounds, start_hi, start_lo, next_j, step, atol)
