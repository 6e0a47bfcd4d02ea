"""The compiled arc-length kernel, ``toolpath/_arckernel.c``, called through ctypes.

``load(...)`` returns a :class:`Kernel`, or ``None`` where the C file was not compiled at install time
(setuptools builds it as an optional extension; without a C compiler the package installs without it and
:mod:`toolpath.arclength` uses its numpy form of the same algorithm). ``TOOLPATH_NO_KERNEL=1`` forces the
numpy form.
"""

from __future__ import annotations

import ctypes

import numpy as np

from toolpath import compiled

_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double


class _Consts(ctypes.Structure):
    _fields_ = [("nodes", _P), ("panel_rows", _P), ("table_even", _P), ("table_odd", _P), ("kx", _P),
                ("tail", _D), ("min_width", _D), ("max_depth", _I), ("max_panels", _I), ("truncated", _I)]


ABI = 4                               # tp_abi() of the C file this module calls
NODES = 41                            # NN in the C file
TABLE_SHAPES = [(NODES,), (NODES, 4), (NODES, 48), (8,)]        # nodes, panel_rows, table_rows, kx
FOLDED = 32                           # TU in the C file: columns of the folded table maps


def fold(table_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The map ``table_rows`` (values at the symmetric nodes → F series F₀..F₄₁, then F at the 6 inner
    knots) as the C file takes it (see ``Consts``): ``even`` (21 × 32) on the sums u of the values at x
    and −x, ``odd`` (20 × 32) on their differences w (28 and 27 columns used, then zeros). Exact in exact
    arithmetic; the part of a column of one parity on the other fold (rounding, ≤ 1e-15 of the map) is
    dropped, and checked to be no more."""
    M = np.asarray(table_rows, dtype=float)
    h = NODES // 2
    E = np.vstack([0.5 * (M[:h] + M[:h:-1]), M[h:h + 1]])          # (21, 48): rows n < 20, then the middle
    O = 0.5 * (M[:h] - M[:h:-1])                                   # (20, 48)
    nf = 42
    odd_k, even_k = np.arange(1, nf, 2), np.arange(2, nf, 2)
    scale = np.abs(M).max()
    if max(np.abs(O[:, odd_k]).max(), np.abs(E[:, even_k]).max()) > 1e-15 * scale:
        raise ValueError("the F series map is not of the parity the folded tables assume")
    mixed = np.r_[0, nf:M.shape[1]]                                 # F₀ and the knots: both folds
    even = np.hstack([E[:, odd_k], E[:, mixed]])
    odd = np.hstack([O[:, even_k], O[:, mixed]])
    even, odd = (np.hstack([a, np.zeros((len(a), FOLDED - a.shape[1]))]) for a in (even, odd))
    assert even.shape == (h + 1, FOLDED) and odd.shape == (h, FOLDED)
    return np.ascontiguousarray(even), np.ascontiguousarray(odd)


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


class Kernel:
    """The C functions with the constants of :mod:`toolpath.arclength` bound (kept alive here)."""

    def __init__(self, lib, *, nodes, panel_rows, table_rows, kx, tail, min_width, max_depth, max_panels,
                 truncated):
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (nodes, panel_rows, table_rows, kx)]
        if [a.shape for a in arrays] != TABLE_SHAPES:
            raise ValueError("arc-length tables do not match the compiled kernel")
        nodes, panel_rows, table_rows, kx = arrays
        if not np.array_equal(nodes, -nodes[::-1]):
            raise ValueError("the compiled kernel needs nodes symmetric about 0")
        self._arrays = [nodes, panel_rows, *fold(table_rows), kx]
        self._consts = _Consts(*map(_ptr, self._arrays), tail, min_width, max_depth, max_panels, truncated)
        self.max_panels = max_panels
        lib.tp_panels.restype = _I
        lib.tp_panels.argtypes = [_P, _I, _I, _P, _P, _I, _P, _P, _P, _P, _P, _P]
        window = [_P, _I, _I, _P, _P, _I, _P, _P, _P, _P, _P, _P, _P]     # WINDOW_ARGS of the C file
        lib.tp_locate.restype = None
        lib.tp_locate.argtypes = window + [_I, _P, _P, _D, _I, _P, _P]
        lib.tp_step.restype = _I
        lib.tp_step.argtypes = window + [_I, _P, _P, _P, _P, _P, _P, _D, _D, _I, _P, _P, _P, _P]
        self._lib = lib

    def panels(self, dc: np.ndarray, noise: np.ndarray):
        """Adaptive panels of the segments with derivative coefficients ``dc`` (m, 3, dim), C order:
        (segment lengths (m,), panel segment, a, b, length, speeds at the nodes (P, 41)), panels in
        order of segment and a."""
        m, _, dim = dc.shape
        assert dc.flags.c_contiguous and dc.dtype == float and noise.flags.c_contiguous
        cap = 2 * m + 16                      # typically 1.1–1.6 panels per segment; else once more
        while True:
            seglen = np.empty(m)
            pseg = np.empty(cap, dtype=np.int64)
            pa, pb, plen = np.empty(cap), np.empty(cap), np.empty(cap)
            pv = np.empty((cap, NODES))
            n = self._lib.tp_panels(_ptr(dc), m, dim, _ptr(noise), ctypes.byref(self._consts), cap,
                                    _ptr(seglen), _ptr(pseg), _ptr(pa), _ptr(pb), _ptr(plen), _ptr(pv))
            if n <= cap:
                return seglen, pseg[:n], pa[:n], pb[:n], plen[:n], pv[:n]
            cap = n

    def window(self, dc, noise, pseg, pa, pb, plen, phi, plo, pv) -> "_Window":
        """The panels of one window, for :meth:`_Window.locate` and :meth:`_Window.step`."""
        return _Window(self, dc, noise, pseg, pa, pb, plen, phi, plo, pv)


class _Window:
    """One window's panels as the C functions take them (the arrays are kept alive with it)."""

    def __init__(self, kernel, dc, noise, pseg, pa, pb, plen, phi, plo, pv):
        arrays = (dc, noise, pseg, pa, pb, plen, phi, plo, pv)
        assert all(a.flags.c_contiguous for a in arrays) and pseg.dtype == np.int64
        self._lib = kernel._lib
        self._keep = arrays
        m, _, dim = dc.shape
        self._args = (_ptr(dc), m, dim, _ptr(noise), ctypes.byref(kernel._consts), len(pa), _ptr(pseg),
                      _ptr(pa), _ptr(pb), _ptr(plen), _ptr(phi), _ptr(plo), _ptr(pv))

    def locate(self, s, s_lo, atol: float, max_iter: int = 60):
        """Window-relative arc lengths ``s + s_lo`` → (local segment, t); see ``tp_locate``."""
        s = np.ascontiguousarray(s, dtype=float)
        s_lo = np.ascontiguousarray(s_lo, dtype=float)
        seg = np.empty(len(s), dtype=np.int64)
        t = np.empty(len(s))
        self._lib.tp_locate(*self._args, len(s), _ptr(s), _ptr(s_lo), float(atol), max_iter,
                            _ptr(seg), _ptr(t))
        return seg, t

    def step(self, ps_hi, ps_lo, end_hi, end_lo, first_j, count, step: float, atol: float,
             max_iter: int = 60):
        """Samples at arc lengths j·step of the pieces meeting the window; see ``tp_step``: returns
        (local segment, t, piece (index into the arguments), j)."""
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (ps_hi, ps_lo, end_hi, end_lo, first_j)]
        count = np.ascontiguousarray(count, dtype=np.int64)
        cap = int(count.sum())
        seg, piece = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
        t, j = np.empty(cap), np.empty(cap)
        n = self._lib.tp_step(*self._args, len(count), *map(_ptr, arrays), _ptr(count), float(step),
                              float(atol), max_iter, _ptr(seg), _ptr(t), _ptr(piece), _ptr(j))
        return seg[:n], t[:n], piece[:n], j[:n]


def load(**constants) -> Kernel | None:
    """The compiled kernel with ``constants`` bound, or None (not built, or TOOLPATH_NO_KERNEL=1)."""
    lib = compiled.library("_arckernel", "tp_abi", ABI, "the numpy arc-length code")
    return None if lib is None else Kernel(lib, **constants)
