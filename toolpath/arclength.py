"""Arc length of a Catmull-Rom path and its inverse (paper §7.2): :class:`ArcLength`.

Paper §7.2: "the desired reparameterization of the curve may not have an analytical solution (for example
arc-length parameterization); however, most reparameterizations can be easily computed numerically."
This is done numerically, vectorized over all segments and all samples: the speed's series on adaptive
panels (:mod:`toolpath.arcseries`), windows of segments with the inverse ``s → (segment, t)``
(:mod:`toolpath.arcwindow`, or the compiled kernel :mod:`toolpath.arckernel` where it was built). The
samplers are in :mod:`toolpath.sampling` (step, count) and :mod:`toolpath.chords` (chord tolerance), the
size checks in :mod:`toolpath.sizes`.
"""

from __future__ import annotations

import numpy as np

from toolpath import arckernel
from toolpath.arcseries import (_ATOL_ROUNDING, _BRACKET, _KX, _MAX_DEPTH, _MAX_PANELS, _MIN_WIDTH,
                                _NODES, _NOISE, _PANEL_RTOL, _SPLIT_HI, _SPLIT_LO, _TAIL, _TEST, _TINY,
                                _TRUNCATED, _VALUES_TO_F, _VALUES_TO_KF, _WEIGHTS, _derivative_coefficients,
                                _two_diff, _two_product)
from toolpath.arcwindow import _CompiledWindow, _Window
from toolpath.sizes import sample_limit, size_problem

__all__ = ["ArcLength"]

# The tables and tolerances the compiled kernel takes (in its Consts): the numpy form's own.
_KERNEL_CONSTANTS = dict(nodes=_NODES, panel_rows=np.column_stack([_TEST, _WEIGHTS]),
                         table_rows=np.hstack([_VALUES_TO_F, _VALUES_TO_KF[:, 1:-1]]), kx=_KX,
                         tail=_TAIL, min_width=_MIN_WIDTH, max_depth=_MAX_DEPTH, max_panels=_MAX_PANELS,
                         truncated=_TRUNCATED, noise=_NOISE, split_lo=_SPLIT_LO, split_hi=_SPLIT_HI,
                         panel_rtol=_PANEL_RTOL, tiny=_TINY, atol_rounding=_ATOL_ROUNDING, bracket=_BRACKET)
# The compiled form of _panels and _Window (toolpath/_arckernel.c), None where it was not built.
_KERNEL = arckernel.load(**_KERNEL_CONSTANTS)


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
        noise = _NOISE * np.sqrt(np.einsum("kij,kij->ki", dc, dc)).sum(axis=0)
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
