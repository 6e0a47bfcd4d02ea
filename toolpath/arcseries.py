"""The series behind the arc length (paper §7.2, computed numerically): Gauss–Legendre nodes, Chebyshev
maps and the adaptive panels of the speed, in numpy; and the exact arithmetic the sums use.

* **Panels.** The speed of segment ``i`` in its local parameter is ``v(t) = |C'(t)|``, with
  ``C'(t) = c₁ + 2c₂t + 3c₃t²`` from the power-basis coefficients of the Bézier form (Eq. 2).
  Every segment is cut into *panels*; on each, v is interpolated at the 41 Gauss–Legendre nodes (a
  Chebyshev series of degree 40) and the panel is split until the last coefficients fall below 1e-11
  of the first (or the rounding level of v). The series' exact integral is the arc length on the panel:
  at Gauss nodes it equals the Gauss rule, whose error is about the *square* of that tail, so lengths
  are at the rounding level; the tail bounds the error of the integral *inside* the panel, which only
  the inverse uses (:mod:`toolpath.arcwindow`).
* **Cumulative lengths** over 10⁶ segments: ``np.cumsum`` is sequential, so the rounding error of every
  addition is recovered exactly by TwoSum and summed separately (a vectorized compensated prefix sum);
  prefix sums are kept as an unevaluated pair ``hi + lo`` with error ≈ n·ε²·total.

The tables here are also the compiled kernel's (:mod:`toolpath.arckernel` takes them through its
``Consts``), so there is one copy of every one.
"""

from __future__ import annotations

import numpy as np

__all__ = ["compensated_cumsum", "horner"]

_EPS = np.finfo(float).eps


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
# The tolerances of the panels and of the inverse, one copy: the numpy form uses them from here, the
# compiled kernel receives them in its Consts (toolpath/arckernel.py), so no literal of them is in C.
_NOISE = 64 * _EPS                     # rounding level of the speed per unit of |d₀| + |d₁| + |d₂|
_SPLIT_LO, _SPLIT_HI = 0.1, 0.9        # an unresolved panel is split at its slowest node, within these
_PANEL_RTOL = 1e-12                    # Newton residual tolerance relative to the panel length …
_TINY = 1e-300                         # … plus this, so that it is never 0
_ATOL_ROUNDING = 8 * _EPS              # an absolute tolerance is never below this × the panel length
_BRACKET = 4 * _EPS                    # a Newton bracket this narrow (of x ∈ [−1, 1]) is final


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
        frac = np.clip(0.5 * (_NODES[v[bad].argmin(axis=1)] + 1.0), _SPLIT_LO, _SPLIT_HI)
        mid = ab + (bb - ab) * frac
        local = np.concatenate([local[bad], local[bad]])
        a, b = np.concatenate([ab, mid]), np.concatenate([mid, bb])
    return out


def _two_diff(a: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """``a − b = d + e`` exactly (Knuth's TwoSum)."""
    d = a - b
    bb = a - d
    return d, (a - (d + bb)) + (bb - b)


def horner(coef, x: np.ndarray) -> np.ndarray:
    """``coef[0] + x·(coef[1] + x·(coef[2] + x·coef[3]))`` in that order of operations (a fixed order,
    so that the numpy twin of the kernel and the placement get the very bits they got before)."""
    out = coef[3] * x
    out += coef[2]
    out *= x
    out += coef[1]
    out *= x
    out += coef[0]
    return out
