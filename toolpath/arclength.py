"""Arc length of a Catmull-Rom piece, its inverse, and sampling by step, count or chord tolerance (§7.2).

Paper §7.2: "the desired reparameterization of the curve may not have an analytical solution (for example
arc-length parameterization); however, most reparameterizations can be easily computed numerically."
This module does it numerically, vectorized over all segments and all samples.

* **Lengths.** The speed of segment ``i`` in its local parameter is ``v(t) = |C'(t)|``, with
  ``C'(t) = c₁ + 2c₂t + 3c₃t²`` from the power-basis coefficients of the Bézier form (Eq. 2).
  Every segment is cut into *panels*; on each, v is interpolated at the 41 Gauss–Legendre nodes (a
  Chebyshev series of degree 40) and the panel is split until the last coefficients fall below 1e-11
  of the first (or the rounding level of v). The series' exact integral is the arc length on the panel:
  at Gauss nodes it equals the Gauss rule, whose error is about the *square* of that tail, so lengths
  are at the rounding level; the tail bounds the error of the integral *inside* the panel, which only
  the inverse uses (:class:`ArcLength`).
* **Cumulative lengths** over 10⁶ segments: ``np.cumsum`` is sequential, so the rounding error of every
  addition is recovered exactly by TwoSum and summed separately (a vectorized compensated prefix sum);
  prefix sums are kept as an unevaluated pair ``hi + lo`` with error ≈ n·ε²·total.
* **Inverse** ``s → (segment, t)``: the panel holding ``s`` is found by binary search, then the panel's
  polynomial ``F(t) = r`` is solved by Newton's method from a piecewise monotone cubic guess (8 knots
  per panel), bracketed by bisection; ``F`` is non-decreasing (``v ≥ 0``), so the bracket is always
  valid. At α ≠ ½ a cusp can make ``v`` vanish (Theorem 1): a step that leaves the bracket or is not
  finite becomes a bisection, and iterations are capped, so there is no hang and no NaN.
* **Sampling:** :func:`sample_step`, :func:`sample_count`, :func:`sample_tolerance`.
* **Compiled kernel.** The panels, the inverse's tables and the Newton steps run in C
  (``toolpath/_arckernel.c`` through :mod:`toolpath.arckernel`) where it was compiled at install; the
  numpy code here (:func:`_panels`, :class:`_Window`) is the same algorithm and the fallback. The C form
  splits panels depth first, evaluates the speed at the guess's knots instead of interpolating it, and
  advances samples 16 at a time; tests hold both to the same references and to each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toolpath import arckernel
from toolpath.curve import Curve

_EPS = np.finfo(float).eps
_CHUNK = 1 << 15                               # samples per vectorized block (keeps temporaries small)


# --- exact-ish arithmetic helpers ------------------------------------------------------------------
def compensated_cumsum(x: np.ndarray, h0: float = 0.0, l0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Prefix sums ``S_k = h0 + l0 + x₀ + … + x_{k−1}`` (k = 0..n) as a pair ``hi + lo``.

    ``np.cumsum`` adds sequentially, so ``hi[k] = fl(hi[k−1] + x[k−1])`` and the rounding error of each
    addition is recovered exactly by Knuth's TwoSum; their running sum ``lo`` restores the lost digits.
    """
    x = np.asarray(x, dtype=float)
    hi = np.empty(len(x) + 1)
    hi[0] = h0
    hi[1:] = x
    np.cumsum(hi, out=hi)
    prev, s = hi[:-1], hi[1:]
    bp = s - prev
    lo = np.empty(len(x) + 1)
    lo[0] = l0
    lo[1:] = (prev - (s - bp)) + (x - bp)      # TwoSum(prev, x) error, exact
    np.cumsum(lo, out=lo)
    return hi, lo


def _two_product(a: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """``a·b = p + e`` exactly (Dekker's splitting; no FMA needed)."""
    a = np.asarray(a, dtype=float)
    p = a * b
    split = 134217729.0                        # 2^27 + 1
    ca = split * a
    ah = ca - (ca - a)
    al = a - ah
    cb = split * b
    bh = cb - (cb - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


def _derivative_coefficients(coef: np.ndarray) -> np.ndarray:
    """``C'(t) = d₀ + d₁t + d₂t²`` per segment from the power basis (4, m, d) of Eq. 2: shape (3, m, d)."""
    _, c1, c2, c3 = coef
    return np.stack([c1, 2.0 * c2, 3.0 * c3])


# --- Chebyshev machinery (degree _N on [−1, 1], interpolation at the Gauss–Legendre nodes) --------
_N = 40
# The non-negative Gauss–Legendre nodes of degree 41 and their weights, computed with mpmath at 40 digits
# (Newton on P₄₁) and rounded: numpy's leggauss weights are off by up to 1e-12 (relative), and even a
# 1e-15 pattern in the weights biases every segment length alike, which 10⁶ segments add up.
_GL_X = np.array([
    0.0, 0.075623258989163, 0.15081335486399217, 0.22513960563342278, 0.2981762773418249,
    0.36950502264048146, 0.43871727705140706, 0.5054165991994061, 0.5692209416102159,
    0.6297648390721963, 0.6867015020349513, 0.7397048030699261, 0.7884711450474093,
    0.8327212004013613, 0.8722015116924414, 0.9066859447581012, 0.9359769874978539,
    0.9599068917303463, 0.9783386735610834, 0.9911671096990163, 0.9983215885747715])
_GL_W = np.array([
    0.07569553564729838, 0.07547874709271582, 0.07482962317622155, 0.07375188202722346,
    0.07225169686102308, 0.07033766062081749, 0.06802073676087676, 0.06531419645352741,
    0.06223354258096632, 0.05879642094987195, 0.05502251924257874, 0.05093345429461749,
    0.04655264836901434, 0.04190519519590969, 0.03701771670350799, 0.03191821173169928,
    0.026635899207110444, 0.021201063368779555, 0.01564493840781859, 0.009999938773905946,
    0.0043061403581648875])
_NODES = np.concatenate([-_GL_X[:0:-1], _GL_X])                                 # ascending
_WEIGHTS = np.concatenate([_GL_W[:0:-1], _GL_W])                                 # values → ∫ (Gauss)
_TO_COEF = np.linalg.inv(np.polynomial.chebyshev.chebvander(_NODES, _N)).T       # values @ → coefs
_INTEGRATE = np.array([np.polynomial.chebyshev.chebint(np.eye(_N + 1)[k], lbnd=-1)
                       for k in range(_N + 1)])                                  # (N+1, N+2)
_TRUNCATED = 21                        # coefficients of F used for the first, cheap Newton step
_CHEAP_STEPS = 1                       # Newton steps on the truncated series
_MIN_WIDTH = 2.0 ** -48                # a panel narrower than this (of a segment) is accepted as it is
_MAX_DEPTH = 400                       # splits by at least 0.9 reach _MIN_WIDTH within 317 levels
_TAIL = 1e-11                          # relative size of the last Chebyshev coefficients of the speed


def _clenshaw_rows(coef: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Σₖ coef[k, :] Tₖ(x) with coefficients by rows: ``coef`` (n, k), ``x`` (k,)."""
    b1 = np.zeros(x.shape)
    b2 = np.zeros(x.shape)
    x2 = 2.0 * x
    for k in range(coef.shape[0] - 1, 0, -1):
        b1, b2 = coef[k] + x2 * b1 - b2, b1
    return coef[0] + x * b1 - b2


_KNOTS = 7                             # sub-intervals per panel of the piecewise-cubic inverse guess
_KX = -np.cos(np.pi * np.arange(_KNOTS + 1) / _KNOTS)                            # −1 … 1 (Chebyshev)
_KX[0], _KX[-1] = -1.0, 1.0
_KT = np.polynomial.chebyshev.chebvander(_KX, _N + 1).T                          # (N+2, K+1)
_TEST = np.ascontiguousarray(_TO_COEF[:, [0, _N - 1, _N]])                      # values → c₀, tail
_VALUES_TO_F = _TO_COEF @ _INTEGRATE                                              # values → F series
# F(1) = Σ coefficients must be the Gauss rule exactly: the rounding of the inverse Vandermonde is moved
# into T₀ and T₁ (half each keeps F(−1) = 0).
_VALUES_TO_F[:, :2] += 0.5 * (_WEIGHTS - _VALUES_TO_F.sum(axis=1))[:, None]
_VALUES_TO_KF = _VALUES_TO_F @ _KT                                                # values → F(knots)
_VALUES_TO_KV = _TO_COEF @ _KT[:_N + 1]                                           # values → v(knots)
_BUILD_CHUNK = 1024                    # segments per block of panel building (temporaries stay small)


_POWERS = np.vander(_NODES, 3, increasing=True).T                                 # (3, N+1): 1, x, x²
_MAX_PANELS = 64                       # panels per segment at most

# The compiled form of _panels and _Window (toolpath/_arckernel.c), None where it was not built.
_KERNEL = arckernel.load(nodes=_NODES, panel_rows=np.column_stack([_TEST, _WEIGHTS]),
                         table_rows=np.hstack([_VALUES_TO_F, _VALUES_TO_KF[:, 1:-1]]), kx=_KX,
                         tail=_TAIL, min_width=_MIN_WIDTH, max_depth=_MAX_DEPTH,
                         max_panels=_MAX_PANELS, truncated=_TRUNCATED)


def _node_speeds(dc: np.ndarray, local: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|C'| at the nodes of the panels [a, b] of segments ``local``: shape (P, N+1). ``dc`` holds the
    derivative coefficients coordinate-major, (3, dim, k).

    The derivative is re-expanded about each panel's midpoint c, ``C'(c + h·x) = e₀ + e₁x + e₂x²``
    (``e₀ = C'(c)``, ``e₁ = h·C''(c)``, ``e₂ = h²d₂``), so the values at all nodes of all panels are one
    matrix product (dim·P, 3) @ (3, N+1); the vector form is kept (no √ of a quartic).
    """
    d = np.take(dc, local, axis=2)                                    # (3, dim, P)
    c = 0.5 * (a + b)
    h = 0.5 * (b - a)
    dim = d.shape[1]
    E = np.empty((dim, len(local), 3))
    E[..., 2] = d[2] * (h * h)
    g = d[2] * c
    E[..., 1] = (d[1] + 2.0 * g) * h
    E[..., 0] = (g + d[1]) * c + d[0]
    D = (E.reshape(-1, 3) @ _POWERS).reshape(dim, len(local), _N + 1)  # coordinate-major
    v = D[0] * D[0]
    for k in range(1, dim):
        v += D[k] * D[k]
    return np.sqrt(v, out=v)


def _panels(dc: np.ndarray, noise: np.ndarray, seg: np.ndarray):
    """Adaptive panels of the segments ``seg`` (derivative coefficients (3, k, d), noise (k,)): list of
    accepted (segment, a, b, speeds at the nodes) groups, splitting unresolved panels level by level.

    The speed is evaluated in vector form, |d₀ + d₁t + d₂t²|, not as √ of the quartic |C'|²: the quartic
    loses half the digits where the speed nearly vanishes (a cusp at α ≠ ½), and the noise floor
    ``noise`` (the rounding level ε·Σ|dₖ| of the vector form) would then not hold. A cap on the panel
    count (64 per segment) makes sure no input can make the splitting explode.

    An unresolved panel is split at its slowest node (kept within its middle 80%), not at its midpoint:
    what limits the series is the complex zero of |C'|² nearest to the panel, which lies near the speed
    minimum, and a singularity at a panel *end* costs far fewer terms than one above its middle
    (Bernstein ellipse ρ ≈ 1 + √δ instead of 1 + δ). About 10% fewer panels and 15% fewer evaluations
    than halving; at a cusp the split lands next to the kink, so it is isolated quickly.
    """
    local = np.arange(len(seg))
    a, b = np.zeros(len(seg)), np.ones(len(seg))
    out = []
    cap = _MAX_PANELS * len(seg)
    for depth in range(_MAX_DEPTH + 1):
        v = _node_speeds(dc, local, a, b)
        coef = v @ _TEST                                    # the speed series' c₀, c_{N−1}, c_N
        ok = np.abs(coef[:, 1:]).max(axis=1) <= _TAIL * np.abs(coef[:, 0]) + noise[local]
        ok |= (b - a) <= _MIN_WIDTH
        if depth == _MAX_DEPTH or 2 * len(local) > cap:
            ok[:] = True
        out.append((seg[local[ok]], a[ok], b[ok], v[ok]))
        if ok.all():
            break
        bad = ~ok
        ab, bb = a[bad], b[bad]
        frac = np.clip(0.5 * (_NODES[v[bad].argmin(axis=1)] + 1.0), 0.1, 0.9)
        mid = ab + (bb - ab) * frac
        local = np.concatenate([local[bad], local[bad]])
        a, b = np.concatenate([ab, mid]), np.concatenate([mid, bb])
    return out


# --- the arc-length function ----------------------------------------------------------------------
class ArcLength:
    """Arc length of a :class:`~toolpath.curve.Curve` and its inverse.

    ``segment_lengths`` (m,), ``cumulative`` (m+1,) rounded from the compensated prefix sums, ``total``;
    :meth:`locate` maps arc lengths to (segment, local t); :meth:`points` evaluates there.

    How (paper §7.2, numerically): every segment is cut into *panels* [a, b] of its local parameter. On
    each panel the speed ``v(t) = |C'(t)|`` (in vector form, see :func:`_panels`) is interpolated at the
    41 Gauss–Legendre nodes; the panel is accepted when its last Chebyshev coefficients are below 1e-11
    of the first (or at the rounding level of the speed), otherwise it is split at its slowest node —
    only the unresolved panels, all at once. The interpolant's Chebyshev integral is the arc length
    ``F`` on the panel; its total equals the Gauss rule (error ≈ tail², so the lengths that are summed
    over 10⁶ segments are at the rounding level), and inside the panel it is within a few times the tail
    of the panel length. The Newton tolerance is 1e-12 of the panel and, for ``--step``, 1e-10 of the
    step: samples stay within 1e-9 of a step (measured against a 30-digit reference: at most 2.4e-10·S
    for steps from 1/1000 to below 1/50000 of the segment; the 8.8e-10·S at 1/5000 and 3.5e-9·S at
    1/20000 once stated here were measured against a double-precision quad + brentq reference, itself
    only good to about 1e-13 of a segment). The inverse solves ``F(t) = r`` per sample by
    Newton's method on that polynomial (F' = v), from a piecewise monotone cubic guess, bracketed by
    bisection; at α ≠ ½ the speed may vanish (Theorem 1): steps that leave the bracket become
    bisections, iterations are capped, and panels stop splitting at 2^-48 and at the noise floor, so
    there is no hang and no NaN.

    Panels are built in windows of segments and their series are not kept: the lengths come from a
    first pass, and :meth:`locate` rebuilds the window holding each group of samples. Memory stays a
    few floats per segment, and fresh memory, which costs more here than the arithmetic, is reused.
    """

    def __init__(self, curve, window: int = 4096):
        """``curve``: a :class:`~toolpath.curve.Curve` or a :class:`~toolpath.path.Path` (whose windows
        are built as they are reached, so that a long path is never held as one curve)."""
        self.curve = curve
        self._window = window
        self._starts = np.arange(0, curve.n_segments, window)
        self._single = None
        self._lengths = None

    def _windows(self):
        """Every window in order, yielded while it exists as ``(start, window, chi, clo)`` with the
        compensated prefix sums ``chi + clo`` of the path's segment lengths filled up to its end; at the
        end, the lengths and prefix sums are kept. (A caller drops its window before it asks for the
        next one, so that the freed buffers are taken again: see arckernel.Kernel.buffers.)"""
        m = self.curve.n_segments
        lengths, chi, clo = np.empty(m), np.zeros(m + 1), np.zeros(m + 1)
        for start in self._starts.tolist():
            w = self._build(start, chi[start], clo[start])
            lengths[start:w.stop] = w.segment_lengths
            chi[start:w.stop + 1], clo[start:w.stop + 1] = w.prefix
            yield start, w, chi, clo
            del w
        self._lengths, self._chi, self._clo = lengths, chi, clo

    def _ensure_lengths(self) -> None:
        """First pass: the length of every segment, window by window (kept: one window only)."""
        if self._lengths is not None:
            return
        for _, w, _, _ in self._windows():
            if len(self._starts) == 1:
                self._single = w                    # one window: keep it, nothing to rebuild
            del w

    @property
    def segment_lengths(self) -> np.ndarray:
        self._ensure_lengths()
        return self._lengths

    @property
    def cumulative(self) -> np.ndarray:
        self._ensure_lengths()
        return self._chi + self._clo

    @property
    def total_hi(self) -> float:
        self._ensure_lengths()
        return float(self._chi[-1])

    @property
    def total_lo(self) -> float:
        self._ensure_lengths()
        return float(self._clo[-1])

    @property
    def total(self) -> float:
        return self.total_hi + self.total_lo

    def step_windows(self, step: float):
        """Samples at exact arc lengths j·step from the start of every piece (:meth:`Curve.pieces`), in
        one streaming pass: yields ``(segment, t)`` for all j·step < piece length, window by window, in
        order of piece and j.

        Each window is built once: its samples are located while it exists, and the segment lengths
        are kept as a by-product (so ``total`` and the piece lengths are known once the generator is
        exhausted, and per piece ``step_counts``, the multiples placed, and ``step_rems``, the distance
        from the last one to the piece's end). Positions are formed as unevaluated pairs relative to the
        window (the piece's start offset from the compensated prefix sums plus the exact product
        j·step), so no rounding of a long sum enters.
        """
        off = self.curve.piece_offsets
        next_j = np.zeros(len(off) - 1)                       # per piece: the next multiple to place
        rems = np.zeros(len(off) - 1)
        limit, placed = sample_limit(self.curve.dim), 0
        for start, w, chi, clo in self._windows():
            stop = w.stop
            # The window's samples are known from its length before any is allocated: (its length)/step,
            # plus a first and a last per piece. Beyond the limit the whole path's count is stated.
            # Pieces a .. b−1 meet the window: their bounds in it (piece a may have begun before).
            a = int(off.searchsorted(start, side="right")) - 1
            b = int(off.searchsorted(stop, side="left"))
            hi, lo = w.prefix
            with np.errstate(over="ignore"):
                placed += ((hi[-1] - hi[0]) + (lo[-1] - lo[0])) / step + 2 * (b - a)
            if not placed <= limit:
                del w
                raise ValueError(size_problem(_step_samples(ArcLength(self.curve), step), self.curve.dim,
                                              f"a step of {step:g}") or
                                 f"a step of {step:g} would write more than {limit:,} points")
            bounds = off[a:b + 1] - start
            bounds[0], bounds[-1] = 0, stop - start
            sg, t, rems[a:b] = w.step(bounds, chi[off[a]], clo[off[a]], next_j[a:b], step, 1e-10 * step)
            del w
            if len(sg):
                yield sg, t
        self.step_counts = next_j.astype(np.intp)
        self.step_rems = rems

    def _build(self, start: int, h0: float = 0.0, l0: float = 0.0) -> "_Window":
        """The window of segments from ``start``; the prefix sums of its lengths start at ``h0 + l0``."""
        stop = min(self.curve.n_segments, start + self._window)
        coef = self.curve.coef(start, stop)
        if _KERNEL is not None:
            return _CompiledWindow(coef, start, _KERNEL, h0, l0)
        dc = _derivative_coefficients(coef)                                         # (3, k, d)
        # Rounding level of Q: ε·(|d₀| + |d₁| + |d₂|)², the scale below which v carries no information.
        noise = 64 * _EPS * np.sqrt(np.einsum("kij,kij->ki", dc, dc)).sum(axis=0)
        return _Window(np.ascontiguousarray(dc.transpose(0, 2, 1)), noise, start, h0, l0)  # (3, d, k)

    def locate(self, s, s_lo=None) -> tuple[np.ndarray, np.ndarray]:
        """Arc lengths ``s`` (clipped to [0, total]) → (segment index, local t).

        ``s_lo`` optionally carries the low part of ``s`` as an unevaluated pair ``s + s_lo`` (used for
        the exact multiples ``k·S`` of a step).
        """
        self._ensure_lengths()
        s = np.atleast_1d(np.asarray(s, dtype=float))
        shape = s.shape
        s = s.ravel()
        lo = np.zeros_like(s) if s_lo is None else np.broadcast_to(np.asarray(s_lo, float), shape).ravel()
        seg = np.empty(len(s), dtype=np.intp)
        t = np.empty(len(s))
        wstart_hi, wstart_lo = self._chi[self._starts], self._clo[self._starts]
        which = np.clip(np.searchsorted(wstart_hi, s, side="right") - 1, 0, len(self._starts) - 1)
        order = np.argsort(which, kind="stable")
        bounds = np.searchsorted(which[order], np.arange(len(self._starts) + 1))
        for w_index in range(len(self._starts)):
            idx = order[bounds[w_index]:bounds[w_index + 1]]
            if not len(idx):
                continue
            w = self._single or self._build(int(self._starts[w_index]))
            # Position inside the window from the pairs (s, s_lo) − (start_hi, start_lo).
            rs, rl = _two_diff(s[idx], wstart_hi[w_index])
            rl += lo[idx] - wstart_lo[w_index]
            seg[idx], t[idx] = w.locate(rs, rl)
        return seg.reshape(shape), t.reshape(shape)

    @property
    def n_panels(self) -> int:
        return sum(self._build(int(k)).n_panels for k in self._starts) if self._single is None \
            else self._single.n_panels

    def points(self, s) -> np.ndarray:
        """Points at arc lengths ``s``, shape ``(k, d)``."""
        seg, t = self.locate(s)
        return self.curve.segment_eval(seg, t)

    def multiples(self, step: float, count: int) -> np.ndarray:
        """Points at exact arc lengths ``k·step`` for k = 0..count−1 (products formed without rounding)."""
        k = np.arange(count, dtype=float)
        hi, lo = _two_product(k, float(step))
        seg, t = self.locate(hi, lo)
        return self.curve.segment_eval(seg, t)


def _step_samples(arc: ArcLength, step: float) -> float:
    """The points a step of ``step`` writes on the path of ``arc`` (a lengths pass): per piece of length
    L its multiples 0, S, … below L and its end, floor(L/S) + 2, the corners shared by two pieces once."""
    off = arc.curve.piece_offsets
    with np.errstate(over="ignore", invalid="ignore"):
        lengths = np.diff(arc.cumulative[off])
        return float(np.floor(lengths / step).sum() + 2 * len(lengths) - (len(lengths) - 1))


def _two_diff(a: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """``a − b = d + e`` exactly (Knuth's TwoSum)."""
    d = a - b
    bb = a - d
    return d, (a - (d + bb)) + (bb - b)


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
        self._ptol = 1e-12 * self._plen + self._noise[self._lseg] * half + 1e-300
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
        A = np.take(self._gA, j, axis=1)
        x = A[3] * th
        x += A[2]
        x *= th
        x += A[1]
        x *= th
        x += A[0]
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
            tol = np.minimum(tol, atol + 8 * _EPS * self._plen[p])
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
            narrow = ((hi[act] - lo[act]) <= 4 * _EPS) | (inside & final)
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


# --- sizes: refused before they are allocated ------------------------------------------------------
#: The most points one sampling may write. A --step of 1e-9 or a --count of 10¹² would otherwise end in
#: "out of memory" (or the kernel's OOM killer) after minutes; refusing it first, with the number, is a
#: usage error the user can act on.
MAX_SAMPLES = 10 ** 9
#: Bytes a sample costs at least while it is sampled and written (its coordinates and one copy):
#: a request whose samples need more than the memory available is refused too.
_BYTES_PER_COORD = 16


def _memory_available() -> float:
    """Bytes of memory available: MemAvailable of /proc/meminfo, or less where the process's address
    space is limited (``ulimit -v``); inf where neither is known."""
    avail = float("inf")
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            avail = next((float(line.split()[1]) * 1024.0 for line in f if line.startswith("MemAvailable:")),
                         avail)
        import resource
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm", encoding="ascii") as f:
                used = float(f.read().split()[0]) * resource.getpagesize()
            avail = min(avail, max(soft - used, 0.0))
    except (OSError, ValueError, IndexError, ImportError):
        pass
    return avail


def sample_limit(dim: int, bytes_per_sample: float | None = None) -> int:
    """The most samples of ``dim`` coordinates a sampling may produce: :data:`MAX_SAMPLES`, or fewer where
    their memory (``bytes_per_sample``, default ``16·dim``) is more than the machine has available."""
    per = _BYTES_PER_COORD * dim if bytes_per_sample is None else bytes_per_sample
    return int(min(MAX_SAMPLES, _memory_available() // per))


def size_problem(n: float, dim: int, what: str, bytes_per_sample: float | None = None,
                 at_least: bool = False) -> str | None:
    """A sentence refusing ``n`` samples (``what`` names the request) when they exceed
    :func:`sample_limit`, else None."""
    limit = sample_limit(dim, bytes_per_sample)
    if not n > limit:                                  # (n may be inf or nan: both refused)
        return None
    howmany = f"{n:.3g}" if n >= 1e15 or not np.isfinite(n) else f"{int(n):,}"
    why = (f"more than the {MAX_SAMPLES:,} a run may write" if limit == MAX_SAMPLES else
           f"more than the {limit:,} that fit in the memory available")
    return f"{what} would write {'at least ' if at_least else ''}{howmany} points, {why}"


def _check_size(n: float, dim: int, what: str, **options) -> None:
    problem = size_problem(n, dim, what, **options)
    if problem:
        raise ValueError(problem)


def polygon_length(points: np.ndarray, closed: bool = False, chunk: int = 1 << 16) -> float:
    """Length of the polygon through ``points`` (wrapping when ``closed``), in chunks (no temporary of the
    size of a long path). The curve through the points is at least this long (its segment i runs from
    point i to point i + 1), so it bounds the samples of a step from below."""
    P = np.asarray(points, dtype=float)
    total = 0.0
    for a in range(0, max(len(P) - 1, 0), chunk):
        d = np.diff(P[a:a + chunk + 1], axis=0)
        total += float(np.sqrt(np.einsum("ij,ij->i", d, d)).sum())
    if closed and len(P) > 1:
        total += float(np.linalg.norm(P[0] - P[-1]))
    return total


def size_refusal(points: np.ndarray, closed: bool = False, step: float | None = None,
                 count: int | None = None) -> str | None:
    """Why a ``--step``/``--count`` sampling of the path through ``points`` cannot be written, judged
    from the waypoints alone (before any curve is built), or None: a count is known at once, and a step
    writes at least (polygon length)/step points, the curve being no shorter than its polygon."""
    dim = np.shape(points)[1] if np.ndim(points) == 2 else 3
    if count is not None:
        return size_problem(float(count), dim, f"a count of {count}")
    if step is not None and step > 0:
        with np.errstate(over="ignore"):
            n = polygon_length(points, closed) / step
        return size_problem(n, dim, f"a step of {step:g}", at_least=True)
    return None


# --- sampling -------------------------------------------------------------------------------------
@dataclass
class Sampling:
    """What a sampler produced: the polyline ``points`` with all pieces joined, ``bounds`` (start, stop)
    of every piece in it (a piece's last point may be the next one's first: the shared corner),
    ``closed`` per piece, and figures for the report (keys ``length``, ``samples``)."""

    points: np.ndarray = field(repr=False)      # a short repr: the figures, not every point
    bounds: np.ndarray = field(repr=False)
    closed: np.ndarray = field(repr=False)
    length: float
    mode: str = ""
    last_step: float | None = None            # --step: the final, shorter step of the last piece
    last_steps: list = field(default_factory=list, repr=False)
    vertex_optimum: float | None = None        # --tolerance: ∫√(κ/(8E)) ds, the asymptotic optimum
    tolerance: float | None = None

    @property
    def samples(self) -> int:
        """Points of the polyline: a corner shared by two pieces once (what CSV writes)."""
        return len(self.points)

    def written(self, fmt: str = "csv") -> int:
        """Points a writer of ``fmt`` writes: CSV writes the pieces as one polyline (:attr:`samples`); JSON
        and SVG write every piece as its own list, so a corner shared by two pieces is in both."""
        return self.samples if fmt == "csv" else int((self.bounds[:, 1] - self.bounds[:, 0]).sum())

    @property
    def pieces(self) -> list:
        """``[(points, closed), …]`` per piece (views), the writers' input."""
        return [(self.points[a:b], bool(c)) for (a, b), c in zip(self.bounds, self.closed)]


def _shared_bounds(starts: np.ndarray, n: int) -> np.ndarray:
    """(start, stop) of pieces that begin at ``starts`` and end on the next one's first point."""
    stops = np.concatenate([starts[1:] + 1, [n]])
    return np.column_stack([starts, stops])


def _endpoint(curve: Curve) -> np.ndarray:
    return curve.points[0] if curve.closed else curve.points[-1]


def step_polyline(curve: Curve, step: float, arc: ArcLength | None = None):
    """Every piece of ``curve`` sampled at arc lengths 0, S, 2S, … from its own start (its corner is an
    exact stop), then its endpoint: returns ``(points, starts, last_steps)`` with the pieces joined
    (piece k is ``points[starts[k]:starts[k + 1] + 1]``, its corner shared) and each piece's final step.

    The last step (from the last multiple of S to the end) is in (0, S]; when the length is a multiple of
    S to within max(1e-12·S, 8ε·length) the last multiple *is* the endpoint.
    """
    if not (step > 0 and np.isfinite(step)):
        raise ValueError(f"step must be a positive finite number, got {step}")
    problem = size_refusal(curve.points, curve.closed, step=step)    # at once, from the waypoints
    if problem:
        raise ValueError(problem)
    arc = arc or ArcLength(curve)
    off = curve.piece_offsets
    m = curve.n_segments
    limit = sample_limit(curve.dim)
    # The samples' points, evaluated window by window into one buffer (while the window is at hand: a
    # Path keeps the curve of one window only), sized from the samples per segment so far, with a row
    # to spare for the endpoint: no chunks to join (fresh memory costs more here than the arithmetic).
    pts, n = np.empty((1, curve.dim)), 0
    for sg, t in arc.step_windows(step):
        need = n + len(sg) + 1
        if need > len(pts):
            reached = int(sg[-1]) + 1
            rows = need if reached == m else max(need, min(int(need * 1.02 * m / reached) + 16, limit + 1))
            pts = _grown(pts, n, rows)
        curve.segment_eval(sg, t, out=pts[n:n + len(sg)])
        n += len(sg)
    count, rem = arc.step_counts, arc.step_rems          # per piece: multiples placed, distance to the end
    last = np.maximum(count - 1, 0)
    on_end = (rem <= np.maximum(1e-12 * step, 8 * _EPS * (last * step + rem))) & (last > 0)
    rem = rem + step * on_end
    # Samples come piece by piece with j = 0, 1, … (step_windows): piece k holds [first, first + count).
    # A last multiple that is the piece's end itself is dropped (the next piece's start, or the
    # endpoint, takes its place): the rows after it move up, run by run.
    starts = count.cumsum() - count
    drop = []
    if on_end.any():
        drop = (starts + last)[on_end].tolist()
        for k, (a, b) in enumerate(zip(drop, drop[1:] + [n])):
            pts[a - k:b - k - 1] = pts[a + 1:b]
        starts -= on_end.cumsum() - on_end
    pts = pts[:n + 1 - len(drop)]                            # (the buffer may hold a few rows more)
    pts[starts] = curve.points[off[:-1]]                     # corners and the start exactly
    pts[-1] = _endpoint(curve)
    return pts, starts, rem


def _grown(pts: np.ndarray, n: int, rows: int) -> np.ndarray:
    """A buffer of ``rows`` rows holding the first ``n`` of ``pts``."""
    out = np.empty((rows, pts.shape[1]))
    out[:n] = pts[:n]
    return out


def sample_step(curve: Curve, step: float, arc: ArcLength | None = None) -> tuple[np.ndarray, float]:
    """Points at arc lengths 0, S, 2S, … from the start, then the endpoint: returns (points, last step)
    (see :func:`step_polyline`; a curve with breaks restarts the spacing at every corner)."""
    pts, _, rem = step_polyline(curve, step, arc)
    return pts, float(rem[-1])


def sample_count(curve: Curve, n: int, arc: ArcLength | None = None) -> np.ndarray:
    """``n ≥ 2`` points at equal arc-length spacing, both ends included."""
    if n < 2:
        raise ValueError("count must be at least 2")
    _check_size(float(n), curve.dim, f"a count of {n}")
    arc = arc or ArcLength(curve)
    step = arc.total / (n - 1)
    pts = arc.multiples(step, n)
    pts[0], pts[-1] = curve.points[0], _endpoint(curve)
    return pts


# --- chord tolerance -------------------------------------------------------------------------------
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


def _chord_bounds_block(curve: Curve, u0: np.ndarray, u1: np.ndarray, P0: np.ndarray, P1: np.ndarray,
                        pieces: int = 4) -> np.ndarray:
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
    c0, c1, c2, c3 = (c[seg][:, None, :] for c in curve._coef)   # (parts, 1, d)
    A = P0[chord][:, None, :]
    AB = P1[chord][:, None, :] - A
    h = ((tb - ta) / pieces)[:, None, None]
    t = ta[:, None, None] + (tb - ta)[:, None, None] * (np.arange(pieces) / pieces)[None, :, None]
    # Taylor coefficients at each sub-arc start: C(t + hτ) = x0 + e1 τ + e2 τ² + e3 τ³, τ in [0, 1].
    x0 = ((c3 * t + c2) * t + c1) * t + c0 - A                   # relative to the chord start
    e1 = ((3 * c3 * t + 2 * c2) * t + c1) * h
    e2 = (3 * c3 * t + c2) * (h * h)
    e3 = c3 * (h * h * h)
    L2 = np.einsum("ijk,ijk->ij", AB, AB)[:, 0]
    inv = np.where(L2 > 0, 1.0 / np.where(L2 > 0, L2, 1.0), 0.0)[:, None]
    best = np.zeros(len(chord))
    # Bézier control points of that cubic: x0, x0 + e1/3, x0 + (2e1 + e2)/3, x0 + e1 + e2 + e3.
    for w in (x0, x0 + e1 / 3.0, x0 + (2 * e1 + e2) / 3.0, x0 + e1 + e2 + e3):
        lam = np.clip(np.einsum("ijk,ijk->ij", w, AB) * inv, 0.0, 1.0)
        r = w - lam[..., None] * AB
        best = np.maximum(best, np.einsum("ijk,ijk->ij", r, r).max(axis=1))
    starts = np.flatnonzero(np.concatenate([[True], chord[1:] != chord[:-1]]))
    bound = np.zeros(len(u0))
    bound[chord[starts]] = np.sqrt(np.maximum.reduceat(best, starts))
    return bound


_BIG_PATH = 2000            # segments beyond which sample_tolerance places vertices in one pass
_TOLERANCE_BYTES = 256      # bytes per vertex while a tolerance polyline is placed and checked


def sample_tolerance(curve: Curve, tol: float, **options) -> tuple[np.ndarray, float]:
    """A polyline whose distance from the curve never exceeds ``tol``: returns (vertices, optimum)
    (see :func:`tolerance_polyline`)."""
    P, _, optimum = tolerance_polyline(curve, tol, **options)
    return P, optimum


def tolerance_polyline(curve: Curve, tol: float, per_segment: int = 32, safety: float | None = None,
                       rounds: int | None = None, max_splits: int = 60):
    """A polyline whose distance from the curve never exceeds ``tol``: returns (vertices, their global
    parameters u, optimum). Every piece (:meth:`Curve.pieces`) is placed on its own, so its corners are
    vertices; all pieces are handled at once.

    A chord of length ℓ where the curvature is κ deviates by ≈ κℓ²/8, so the fewest chords for a given
    deviation equidistribute ``Φ = ∫√κ ds`` at a spacing ``h = √(8·tol)``; their number tends to the
    optimum ``∫√(κ/(8·tol)) ds`` as tol → 0. Vertices are placed that way (at ``safety·h``), then every
    chord is checked with the rigorous bound of :func:`_chord_deviation_bounds`. A chord whose bound is
    ρ·tol > tol gets extra weight ``(√ρ·1.02 − 1)·h`` spread over its span and the vertices are placed
    again (a few rounds); a chord still failing after that is split at its parameter midpoint until none
    does. The result is returned only after the check passed for every chord: the guarantee does not
    rest on the asymptotic estimate.
    """
    if not (tol > 0 and np.isfinite(tol)):
        raise ValueError(f"tolerance must be a positive finite number, got {tol}")
    floor = rounding_floor(curve.points)
    if tol < floor:
        raise ValueError(f"tolerance {tol:g} is below the rounding of coordinates of magnitude "
                         f"{np.abs(curve.points).max():.3g} (about {floor:.3g}); the chords could not be "
                         f"certified that close")
    m = curve.n_segments
    # Re-placing all vertices converges to within a few per cent of the optimum but costs a check of
    # every chord per round: worth it for small paths. Long paths are placed once, 10% denser, and only
    # the failing chords are split: about 1.1–1.15x the optimum at a quarter of the time.
    big = m > _BIG_PATH
    rounds = (0 if big else 12) if rounds is None else rounds
    safety = (0.9 if big else 1.0) if safety is None else safety
    per_segment = min(per_segment, 8) if big else per_segment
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
        flat = share[piece] <= 0                                 # no curvature: uniform in u
        u[flat] = off[:-1][piece[flat]] + frac[flat] * (off[1:] - off[:-1])[piece[flat]]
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
    # A chord that fails by rounding fails again in both halves: its splits would double every round (at
    # a tolerance near the rounding of the coordinates, 10⁵ vertices for an optimum of 900, then memory
    # exhausted). Twice the vertices placed (and at least 10⁴ more) is far more than genuine splits need.
    cap = min(2 * len(u) + 10_000, sample_limit(curve.dim, _TOLERANCE_BYTES))
    for _ in range(max_splits):
        if not len(bad):
            return P, u, optimum
        mids = 0.5 * (u[bad] + u[bad + 1])
        if np.any((mids <= u[bad]) | (mids >= u[bad + 1])) or len(u) + len(bad) > cap:
            break
        X = curve(mids)
        at = bad + 1 + np.arange(len(bad))              # where the midpoints land in the new order
        u = np.insert(u, bad + 1, mids)
        P = np.insert(P, bad + 1, X, axis=0)
        halves = np.concatenate([at - 1, at])           # the two halves of every split chord
        fail = _chord_bounds(curve, u[halves], u[halves + 1], P[halves], P[halves + 1]) > tol
        bad = np.sort(halves[fail])
    raise ValueError(f"tolerance {tol:g} is too small for double precision on this curve")


# --- a whole path ---------------------------------------------------------------------------------
#: Default chord tolerance of polyline output, relative to the waypoints' bounding-box diagonal.
DEFAULT_TOLERANCE = 1e-3


def default_tolerance(curves) -> float:
    """``DEFAULT_TOLERANCE`` × the diagonal of the bounding box of all waypoints of all pieces, or the
    :func:`rounding_floor` of the coordinates where that is larger (small features far from the origin:
    below it no chord can be certified)."""
    P = np.concatenate([c.points for c in curves])
    diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    return max(DEFAULT_TOLERANCE * diag, rounding_floor(P))


def rounding_floor(points: np.ndarray) -> float:
    """The smallest chord tolerance that can be certified on coordinates ``points``: 4ε·max |coordinate|
    (a few units in the last place). The vertices and the curve are only known to their rounding, and
    below it the check of a chord fails by rounding alone: measured at coordinates near 10¹⁵, half a unit
    in the last place placed 100 times the optimum of vertices, a tenth of one exhausted memory."""
    return 4.0 * _EPS * float(np.abs(points).max()) if len(points) else 0.0


def sample_path(curves, step: float | None = None, count: int | None = None,
                tolerance: float | None = None) -> Sampling:
    """Sample a path — a Curve or :class:`~toolpath.path.Path` whose breaks split it into pieces
    meeting at corners, or a list of Curves each ending where the next begins — by one of the three
    modes (``step`` and ``count`` stream a Path window by window; ``tolerance`` builds its curve).

    * ``step``: every piece from its own start (its corner is an exact stop, so it is a sample) at
      spacing S, its endpoint included; ``last_steps`` holds each piece's final, shorter step.
    * ``count``: N points at equal spacing over the *whole* path by arc length, both ends included
      (a corner is a sample only if it falls on the spacing).
    * ``tolerance`` (the default, :func:`default_tolerance`, when none is given): every piece by
      :func:`sample_tolerance`; ``vertex_optimum`` sums the pieces' optima.
    """
    given = [x is not None for x in (step, count, tolerance)]
    if sum(given) > 1:
        raise ValueError("step, count and tolerance exclude each other")
    from toolpath.path import Path
    curves = [curves] if isinstance(curves, (Curve, Path)) else list(curves)
    arcs = [ArcLength(c) for c in curves]
    if step is not None:
        parts = [step_polyline(c, step, a) for c, a in zip(curves, arcs)]
        rems = np.concatenate([r for _, _, r in parts])
        result = _joined(curves, [(p, b) for p, b, _ in parts], shared=True)
        return Sampling(*result, float(sum(a.total for a in arcs)), "step", float(rems[-1]), rems.tolist())
    if count is not None:                   # refused before the lengths pass
        if count < 2:
            raise ValueError("count must be at least 2")
        _check_size(float(count), curves[0].dim, f"a count of {count}")
    length = float(sum(a.total for a in arcs))
    if count is not None:
        spacing = length / (count - 1)
        first = np.concatenate([[0.0], np.cumsum([a.total for a in arcs])])
        k = np.arange(count, dtype=float)
        which = np.clip(np.searchsorted(first, k * spacing, side="right") - 1, 0, len(curves) - 1)
        which[-1] = len(curves) - 1
        parts = []
        for i, (c, a) in enumerate(zip(curves, arcs)):
            kk = k[which == i]
            if len(curves) == 1:
                hi, lo = _two_product(kk, spacing)
            else:
                hi, lo = kk * spacing - first[i], np.zeros(len(kk))
            seg, t = a.locate(hi, lo)
            pts = c.segment_eval(seg, t)
            off = c.piece_offsets
            starts = np.searchsorted(seg, off[:-1], side="left")   # samples of a piece lie on its segments
            parts.append((pts, starts))
        pts, bounds, closed = _joined(curves, parts, shared=False)
        if len(pts):
            pts[0], pts[-1] = curves[0].points[0], _endpoint(curves[-1])
        return Sampling(pts, bounds, closed, length, "count")
    tol = default_tolerance(curves) if tolerance is None else tolerance
    parts, optimum = [], 0.0
    for c in curves:
        pts, u, opt = tolerance_polyline(c.curve() if isinstance(c, Path) else c, tol)
        parts.append((pts, np.searchsorted(u, c.piece_offsets[:-1])))
        optimum += opt
    result = _joined(curves, parts, shared=True)
    return Sampling(*result, length, "tolerance", vertex_optimum=optimum, tolerance=tol)


def _joined(curves, parts, shared: bool):
    """One polyline from per-curve ``(points, piece starts)``: (points, bounds, closed per piece).

    ``shared``: a piece ends on the next piece's first point (step and tolerance modes); otherwise the
    pieces' samples follow each other (count mode). A curve's first point that repeats the previous
    curve's last one is written once."""
    pts, bounds, closed, n = [], [], [], 0
    for c, (p, starts) in zip(curves, parts):
        skip = 1 if pts and len(p) and len(pts[-1]) and np.array_equal(p[0], pts[-1][-1]) else 0
        b = _shared_bounds(starts, len(p)) if shared else \
            np.column_stack([starts, np.concatenate([starts[1:], [len(p)]])])
        b = b + (n - skip)
        pts.append(p[skip:])
        bounds.append(b)
        closed.append(np.full(len(b), c.closed and not len(c.breaks)))
        n += len(p) - skip
    cat = np.concatenate
    return (cat(pts) if pts else np.zeros((0, 2)), cat(bounds).astype(np.intp), cat(closed))
