"""Timed keyframes (paper §7.1): positions x = F(t) = X(T⁻¹(t)) from keyframes (tᵢ, xᵢ) (Eq. 9).

The Catmull-Rom curve runs through the control points ``Pᵢ = (tᵢ, xᵢ)``, but its knots come from the
keyframe *times* only, ``sᵢ₊₁ = sᵢ + |tᵢ₊₁ − tᵢ|^α``: a Euclidean distance mixing time and position units
means nothing (§7.1). Its first coordinate is ``T(s)`` and the others are ``X(s)``.

For strictly increasing times and α in [½, 1], ``T(s)`` is monotonic on every segment (§7.1), so
``T⁻¹(τ)`` is found per segment by Newton's method safeguarded by bisection over ``[tᵢ, tᵢ₊₁]``. For
α < ½ an interior cusp of ``T`` may exist (Eq. 4 can hold), ``T`` need not be invertible, and such input
is refused. At α = 1, ``T(s) = s`` (linear precision) and the inverse is the identity up to rounding.
"""

from __future__ import annotations

import numpy as np

from toolpath.curve import MAX_COORDINATE, Curve
from toolpath.errors import InputError

__all__ = ["MAX_ROWS", "check_alpha", "check_times", "keyframe_curve", "positions", "rate_times", "write_rows"]

#: Refuse to write more rows than this (a mistyped rate).
MAX_ROWS = 50_000_000


def check_times(times: np.ndarray, lines, source: str = "<input>") -> None:
    """Times must be finite and strictly increasing; otherwise :class:`InputError` naming the line."""
    times = np.asarray(times, dtype=float)
    lines = np.asarray(lines)

    def line(i):
        return int(lines[i]) if i < len(lines) and lines[i] else None

    bad = np.flatnonzero(~np.isfinite(times))
    if len(bad):
        raise InputError(f"time {times[bad[0]]} is not a finite number", source, line(bad[0]))
    # The time is the curve's first coordinate: the same magnitude limit as any coordinate (its
    # squares must not overflow).
    big = np.flatnonzero(np.abs(times) > MAX_COORDINATE)
    if len(big):
        raise InputError(f"time {times[big[0]]:g} beyond the supported magnitude {MAX_COORDINATE:g}",
                         source, line(big[0]))
    back = np.flatnonzero(np.diff(times) <= 0)
    if len(back):
        i = int(back[0]) + 1
        raise InputError(f"time {times[i]:.17g} does not increase after {times[i - 1]:.17g}: keyframe "
                         "times must strictly increase (paper §7.1)", source, line(i))


def check_alpha(alpha: float) -> None:
    """α below ½ is refused (``ValueError`` naming ``alpha``): ``T(s)`` may then have an interior cusp and
    not be invertible (§7.1)."""
    if alpha < 0.5:
        raise ValueError(f"alpha {alpha:g} < 0.5 is refused for timed keyframes: T(s) may have an "
                         "interior cusp and not be invertible (paper §7.1); use alpha in [0.5, 1]")


def keyframe_curve(times, values, alpha: float = 0.5) -> Curve:
    """The curve through (tᵢ, xᵢ) with knot spans |tᵢ₊₁ − tᵢ|^α (Eq. 1 on times only, §7.1)."""
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    check_alpha(alpha)
    if len(times) < 2 or len(values) != len(times):
        raise ValueError("need at least 2 keyframes, one time per row")
    if np.any(np.diff(times) <= 0):
        raise ValueError("keyframe times must strictly increase")
    return Curve(np.column_stack([times, values]), alpha, spans=np.diff(times) ** alpha)


def positions(curve: Curve, query, max_iter: int = 100) -> np.ndarray:
    """``F(τ) = X(T⁻¹(τ))`` for times τ in [t₀, tₙ] (clipped): rows ``(τ, x…)``, shape (k, 1 + d).

    A τ equal to a keyframe time gives that keyframe's values exactly.
    """
    times = curve.points[:, 0]
    tau = np.clip(np.asarray(query, dtype=float).ravel(), times[0], times[-1])
    m = curve.n_segments
    seg = np.clip(np.searchsorted(times, tau, side="right") - 1, 0, m - 1)
    c0, c1, c2, c3 = (c[seg, 0] for c in curve._coef)
    span = times[seg + 1] - times[seg]
    t = np.clip((tau - times[seg]) / span, 0.0, 1.0)          # exact for α = 1 (T linear)
    lo, hi = np.zeros_like(t), np.ones_like(t)
    idx = np.arange(len(t))
    for _ in range(max_iter):
        if not len(idx):
            break
        ti = t[idx]
        f = ((c3[idx] * ti + c2[idx]) * ti + c1[idx]) * ti + c0[idx] - tau[idx]
        d = (3 * c3[idx] * ti + 2 * c2[idx]) * ti + c1[idx]
        neg = f < 0
        lo[idx] = np.where(neg, ti, lo[idx])
        hi[idx] = np.where(neg, hi[idx], ti)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            tn = ti - f / d
        inside = np.isfinite(tn) & (tn > lo[idx]) & (tn < hi[idx])
        tn = np.where(inside, tn, 0.5 * (lo[idx] + hi[idx]))
        done = (np.abs(f) <= 4 * np.finfo(float).eps * np.maximum(np.abs(tau[idx]), span[idx])) | \
               (hi[idx] - lo[idx] <= 1e-16) | (f == 0)
        # A converged row keeps the point whose residual was just measured: its Newton step may have
        # rounded onto a bracket end and been replaced by the bisection midpoint, which is no answer.
        t[idx] = np.where(done, ti, tn)
        idx = idx[~done]
    X = curve.segment_eval(seg, t)[:, 1:]
    exact = np.searchsorted(times, tau)                       # keyframes reproduced bit for bit
    hit = (exact < len(times)) & (times[np.minimum(exact, len(times) - 1)] == tau)
    X[hit] = curve.points[exact[hit], 1:]
    return np.column_stack([tau, X])


def rate_times(t0: float, t1: float, rate: float) -> np.ndarray:
    """t₀, t₀ + 1/rate, … up to t₁, and t₁ itself when the rate does not land on it (``ValueError``
    naming ``rate`` for a rate that is not positive, or that gives more than :data:`MAX_ROWS` rows)."""
    if not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f"rate must be a positive number, got {rate}")
    count = np.floor(float(t1 - t0) * float(rate) * (1 + 1e-12)) + 1     # a float: 1e308 overflows to inf
    if not count <= MAX_ROWS:
        # An exact count while it reads as one; 1e150 · 10 is no int to print, and inf is endless.
        rows = (f"{int(count)}" if count < 1e15 else f"{count:.3g}") if np.isfinite(count) else "endless"
        raise ValueError(f"rate {rate:g} over {t1 - t0:g} time units gives {rows} rows, more than "
                         f"{MAX_ROWS}")
    tau = t0 + np.arange(int(count)) / rate
    tau = tau[tau <= t1]
    # The last sample within a billionth of a step of t1 becomes t1, unless it is t0 itself (a step
    # longer than the whole span, --rate 1e-300: both keyframe times are kept).
    if len(tau) > 1 and t1 - tau[-1] <= 1e-9 / rate:
        tau[-1] = t1
    elif tau[-1] < t1:
        tau = np.append(tau, t1)
    if len(tau) > 1 and not np.all(np.diff(tau) > 0):
        # At t ~ 1e15 doubles are 0.125 apart: t0 + k/rate repeats a time (two rows, one instant).
        k = int(np.flatnonzero(np.diff(tau) <= 0)[0])
        raise ValueError(f"rate {rate:g}: sample times t0 + k/rate cannot be told apart at t = "
                         f"{tau[k]:.17g} (doubles there are {np.spacing(tau[k]):.3g} apart, the step is "
                         f"{1 / rate:.3g}); lower the rate or shift the times towards 0")
    return tau


def write_rows(stream, rows: np.ndarray, names, fmt: str, alpha: float, decimals=None) -> None:
    """Timed rows ``t, x, y[, z]`` as CSV (header from ``names``) or JSON ``{"columns", "rows"}``."""
    from toolpath.io.polyline import rounded, write_json_doc, write_table

    if not np.isfinite(rows).all():
        raise ValueError("refusing to write a non-finite value")
    if fmt == "json":
        write_json_doc(stream, {"alpha": alpha, "columns": list(names), "rows": rounded(rows, decimals)})
        return
    write_table(stream, rows, names, decimals)
