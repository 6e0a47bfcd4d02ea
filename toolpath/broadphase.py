"""The compiled broad phase of the global rule, ``toolpath/_broadphase.c``: every pair of axis-aligned
boxes that meet, by a hierarchical grid (the C file proves that no pair is missed). Where it was not
built, :mod:`toolpath.pairs` uses its numpy sort-and-sweep and k-d tree instead (``available()``)."""

from __future__ import annotations

import ctypes

import numpy as np

from toolpath import compiled

__all__ = ["ABI", "BRUTE", "available", "box_pairs"]

ABI = 1                                # bp_abi() of the C file

_LIB = compiled.library("_broadphase", "bp_abi", ABI, "the numpy broad phase")
if _LIB is not None:
    _LIB.bp_pairs.restype = ctypes.c_int64
    _LIB.bp_pairs.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64,
                              ctypes.c_void_p, ctypes.c_int64, ctypes.POINTER(ctypes.POINTER(ctypes.c_int64))]
    _LIB.bp_free.restype = None
    _LIB.bp_free.argtypes = [ctypes.POINTER(ctypes.c_int64)]


def available() -> bool:
    return _LIB is not None


#: Up to this many active boxes are tested against every box, without a grid (a few ms at 10⁵ boxes).
BRUTE = 64


def box_pairs(lo: np.ndarray, hi: np.ndarray, active: np.ndarray | None = None, brute: int = BRUTE) -> np.ndarray:
    """All pairs ``i < j`` (rows of an (k, 2) array, in no particular order) whose boxes ``[lo, hi]``
    (m × d single precision, d ≤ 3) meet in every axis, touching included; with ``active`` (m booleans)
    only the pairs with an active box (up to ``brute`` of them are tested against every box)."""
    lo = np.ascontiguousarray(lo, dtype=np.float32)
    hi = np.ascontiguousarray(hi, dtype=np.float32)
    m, d = lo.shape
    flags = None if active is None else np.ascontiguousarray(active, dtype=np.uint8)
    out = ctypes.POINTER(ctypes.c_int64)()
    n = _LIB.bp_pairs(lo.ctypes.data, hi.ctypes.data, m, d, None if flags is None else flags.ctypes.data,
                      int(brute), ctypes.byref(out))
    if n < 0:
        raise MemoryError("the broad phase ran out of memory")
    try:
        return np.ctypeslib.as_array(out, shape=(n, 2)).copy() if n else np.empty((0, 2), dtype=np.int64)
    finally:
        _LIB.bp_free(out)
