"""The compiled arc-length kernel, ``toolpath/_arckernel.c``, called through ctypes.

``load(...)`` returns a :class:`Kernel`, or ``None`` where the C file was not compiled at install time
(setuptools builds it as an optional extension; without a C compiler the package installs without it and
:mod:`toolpath.arclength` uses its numpy form of the same algorithm). ``TOOLPATH_NO_KERNEL=1`` forces the
numpy form.

The layout of the structures the C file takes (``Consts``, ``Panels``) is checked at load against the
ctypes Structures here (:func:`check_layout`, from the sizes and offsets the library reports): a library
that lays them out otherwise is refused, with a warning, and the numpy form is used, so that a layout
change can never make the C code read the wrong memory.
"""

from __future__ import annotations

import ctypes
import sys
import threading
import warnings

import numpy as np

from toolpath import compiled

__all__ = ["ABI", "Kernel", "check_layout", "fold", "load"]

_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double


class _Consts(ctypes.Structure):
    _fields_ = [("nodes", _P), ("panel_rows", _P), ("table_even", _P), ("table_odd", _P), ("kx", _P),
                ("tail", _D), ("min_width", _D), ("max_depth", _I), ("max_panels", _I), ("truncated", _I),
                ("noise", _D), ("split_lo", _D), ("split_hi", _D), ("panel_rtol", _D), ("tiny", _D),
                ("atol_rounding", _D), ("bracket", _D)]


# The scalars of `Consts` after the tables, in its order: the keywords of Kernel and load.
_SCALARS = [name for name, _ in _Consts._fields_[5:]]


# The arrays of `Panels` in the C file, in the order of its fields, with their lengths in doubles for m
# segments of dimension dim and room for cap panels: the parts of one buffer.
_PARTS = ("dc", "noise", "seglen", "shi", "slo", "pseg", "pa", "pb", "plen", "phi", "plo", "pv")


def _part_lengths(m: int, dim: int, cap: int) -> tuple[int, ...]:
    return (3 * m * dim, m, m, m + 1, m + 1, cap, cap, cap, cap, cap + 1, cap + 1, cap * NODES)


class _Panels(ctypes.Structure):
    _fields_ = [("coef", _P), ("qstride", _I), ("m", _I), ("dim", _I), ("K", _P), ("cap", _I), ("P", _I),
                ("h0", _D), ("l0", _D), ("base", _I)] + [(name, _P) for name in _PARTS]


ABI = 7                               # tp_abi() of the C file this module calls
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


def check_layout(lib, structure: type[ctypes.Structure], which: int) -> str | None:
    """Why ``structure`` is not laid out as the library compiled its struct number ``which`` (0
    ``Consts``, 1 ``Panels``; from ``tp_sizeof``, ``tp_field`` and ``tp_offsetof``), or None when the
    size, the field count and every field's name and offset agree."""
    lib.tp_sizeof.restype = lib.tp_offsetof.restype = _I
    lib.tp_field.restype = ctypes.c_char_p
    lib.tp_sizeof.argtypes = [_I]
    lib.tp_field.argtypes = lib.tp_offsetof.argtypes = [_I, _I]
    name, fields = structure.__name__, structure._fields_
    size = lib.tp_sizeof(which)
    if size != ctypes.sizeof(structure):
        return f"{name} is {ctypes.sizeof(structure)} bytes here, {size} in the library"
    for k, (field, _) in enumerate(fields):
        theirs = lib.tp_field(which, k)
        if theirs is None:
            return f"{name} has {len(fields)} fields here, {k} in the library"
        if theirs.decode() != field:
            return f"{name}.{field} is field {k} here, {theirs.decode()} is in the library"
        offset, ours = lib.tp_offsetof(which, k), getattr(structure, field).offset
        if offset != ours:
            return f"{name}.{field} is at byte {ours} here, {offset} in the library"
    if lib.tp_field(which, len(fields)) is not None:
        return f"{name} has more fields in the library than the {len(fields)} here"
    return None


def _ptr(a: np.ndarray) -> int:
    """The address of a contiguous array's data: through the buffer protocol where the array is writable
    and not empty (0.3 µs), else by ``a.ctypes`` (1 µs)."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(a))
    except (TypeError, ValueError, BufferError):
        return a.ctypes.data


class Kernel:
    """The C functions with the constants of :mod:`toolpath.arclength` bound (kept alive here)."""

    def __init__(self, lib, *, nodes, panel_rows, table_rows, kx, max_panels, **scalars):
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (nodes, panel_rows, table_rows, kx)]
        if [a.shape for a in arrays] != TABLE_SHAPES:
            raise ValueError("arc-length tables do not match the compiled kernel")
        nodes, panel_rows, table_rows, kx = arrays
        if not np.array_equal(nodes, -nodes[::-1]):
            raise ValueError("the compiled kernel needs nodes symmetric about 0")
        self._arrays = [nodes, panel_rows, *fold(table_rows), kx]
        scalars["max_panels"] = max_panels
        if sorted(scalars) != sorted(_SCALARS):
            raise ValueError(f"the compiled kernel takes the constants {', '.join(_SCALARS)}")
        self._consts = _Consts(*map(_ptr, self._arrays), *(scalars[name] for name in _SCALARS))
        self._consts_at = ctypes.addressof(self._consts)
        self.max_panels = max_panels
        lib.tp_panels.restype = _I
        lib.tp_panels.argtypes = [_P]
        lib.tp_locate.restype = None
        lib.tp_locate.argtypes = [_P, _I, _P, _P, _D, _I, _P, _P]
        lib.tp_step.restype = _I
        lib.tp_step.argtypes = [_P, _I, _P, _D, _D, _D, _D, _I, _I, _P, _P, _P, _P]
        self._lib = lib
        self._spare = threading.local()       # per thread: the work buffers of the last window freed

    def buffers(self, n_buf: int, n_pv: int) -> tuple[np.ndarray, np.ndarray]:
        """Work buffers of a window (at least n_buf and n_pv doubles): those of the last window freed on
        this thread where they are large enough and nothing else refers to them (no view of them is
        alive), else fresh ones. Fresh buffers of a 4096-segment window are megabytes that glibc may
        map anew for every window, and the first touch of every page is a fault: at 10⁴ segments
        that was 1,100 faults and 40% of the time of the lengths pass."""
        spare = self._spare
        pair = getattr(spare, "pair", None)
        spare.pair = None
        if pair is not None:
            buf, pv = pair
            del pair
            # Referred to by buf/pv here and by getrefcount's argument only: no view is alive.
            if (len(buf) >= n_buf and len(pv) >= n_pv and sys.getrefcount(buf) == 2
                    and sys.getrefcount(pv) == 2):
                return buf, pv
        return np.empty(n_buf), np.empty(n_pv)

    def window(self, coef: np.ndarray, h0: float = 0.0, l0: float = 0.0, base: int = 0) -> "_Window":
        """The adaptive panels of the segments with power basis ``coef`` (4, m, dim) (a view of a curve's:
        each coefficient's (m, dim) block C-contiguous), for :meth:`_Window.locate` and :meth:`_Window.step`:
        the prefix sums of their lengths start at ``h0 + l0``, and ``base`` is the index of the first
        segment in the path (the segments the window returns are the path's)."""
        _, m, dim = coef.shape
        if coef.dtype != float or coef.strides[1:] != (8 * dim, 8) or coef.strides[0] % 8:
            coef = np.ascontiguousarray(coef, dtype=float)
        cap = 2 * m + 16                      # typically 1.1–1.6 panels per segment; else once more
        while True:
            w = _Window(self, coef, cap, h0, l0, base)
            if w.n_panels <= cap:
                return w
            cap = w.n_panels


class _Window:
    """One window's segments and panels, in one buffer laid out as `Panels` of the C file (kept alive
    here with the coefficients): ``segment_lengths`` (m,), ``prefix`` (their compensated prefix sums from
    h0 + l0, a pair of (m+1,)), ``n_panels``."""

    def __init__(self, kernel, coef, cap, h0, l0, base):
        _, m, dim = coef.shape
        lengths = _part_lengths(m, dim, cap)
        offsets = np.cumsum((0,) + lengths[:-1]).tolist()
        # The speeds at the nodes apart: one buffer of both made glibc map fresh pages for every
        # window (its size is at the adaptive mmap threshold), which cost more than the panels.
        self._kernel = kernel
        self._buf, self._pv = buf, pv = kernel.buffers(offsets[-1], lengths[-1])
        at = _ptr(buf)
        self._coef = coef
        self._panels = _Panels(_ptr(coef), coef.strides[0] // 8, m, dim, kernel._consts_at, cap, 0, h0, l0,
                               base, *(at + 8 * o for o in offsets[:-1]), _ptr(pv))
        self._at = ctypes.addressof(self._panels)
        self._lib = kernel._lib
        self.n_panels = int(self._lib.tp_panels(self._at))
        o = offsets[_PARTS.index("seglen"):]
        self.segment_lengths = buf[o[0]:o[0] + m]
        self.prefix = buf[o[1]:o[1] + m + 1], buf[o[2]:o[2] + m + 1]

    def __del__(self):
        # The buffers go to the next window of this thread (Kernel.buffers checks that no view of them
        # outlived this window).
        if not hasattr(self, "_pv"):                 # __init__ failed before it had them
            return
        spare = self._kernel._spare
        old = getattr(spare, "pair", None)
        if old is None or len(old[1]) <= len(self._pv):
            spare.pair = self._buf, self._pv

    def locate(self, s, s_lo, atol: float, max_iter: int = 60):
        """Window-relative arc lengths ``s + s_lo`` → (segment of the path, t); see ``tp_locate``."""
        s = np.ascontiguousarray(s, dtype=float)
        s_lo = np.ascontiguousarray(s_lo, dtype=float)
        n = len(s)
        out = np.empty(2 * n)
        at = _ptr(out)
        self._lib.tp_locate(self._at, n, _ptr(s), _ptr(s_lo), float(atol), max_iter, at, at + 8 * n)
        return out[:n].view(np.int64), out[n:]

    def step(self, bounds, start_hi: float, start_lo: float, next_j, step: float, atol: float,
             max_iter: int = 60):
        """Samples at arc lengths j·step of the pieces meeting the window (see ``tp_step``: ``bounds`` the
        pieces' first segments in the window and the end, int64; ``next_j`` float, advanced in place):
        returns (segment of the path, t) per sample and, per piece, the distance from its last multiple
        to its end in the window."""
        k = len(bounds) - 1
        # A piece holds at most (its part of the window) / step + 1 samples: the cap cannot be reached.
        span = (self.prefix[0][-1] - self.prefix[0][0]) + (self.prefix[1][-1] - self.prefix[1][0])
        cap = int(span / step) + 2 * k + 2
        out = np.empty(2 * cap + k)
        at = _ptr(out)
        n = self._lib.tp_step(self._at, k, _ptr(bounds), start_hi, start_lo, float(step), float(atol),
                              max_iter, cap, _ptr(next_j), at + 16 * cap, at, at + 8 * cap)
        if n < 0:
            raise RuntimeError("arc-length kernel: more samples in a window than its length allows")
        return out[:n].view(np.int64), out[cap:cap + n], out[2 * cap:]


def load(**constants) -> Kernel | None:
    """The compiled kernel with ``constants`` bound, or None (not built, TOOLPATH_NO_KERNEL=1, or its
    structures laid out otherwise than here: then with a warning)."""
    lib = compiled.library("_arckernel", "tp_abi", ABI, "the numpy arc-length code")
    if lib is None:
        return None
    problem = check_layout(lib, _Consts, 0) or check_layout(lib, _Panels, 1)
    if problem:
        warnings.warn(f"toolpath: the compiled arc-length kernel does not match toolpath/arckernel.py "
                      f"({problem}); using the numpy arc-length code")
        return None
    return Kernel(lib, **constants)
