"""Fixed-decimal numbers for G-code, formatted for whole arrays at once.

LinuxCNC reads ``1e3`` as the number 1 followed by an E word, and NaN or infinity is no number at all, so
every value is scaled to an integer count of ``10^-decimals`` units and printed from that integer:
never exponent notation, never ``-0.0000`` (a value that rounds to zero has no sign), always
``decimals`` digits after the point. Formatting goes through ``numpy.strings`` on whole columns, which is
what makes the writer fast (benchmarks/gcode.py).
"""

from __future__ import annotations

import numpy as np

from toolpath.errors import UsageError

__all__ = ["check_writable", "exact_decimals", "format_counts", "format_one", "format_values", "integer_digits",
           "MAX_DECIMALS", "quantize", "REL_ERROR"]

#: Integer counts beyond this cannot be held exactly in a double; refuse rather than print garbage.
_MAX_COUNT = 2.0 ** 52


def check_writable(magnitude: float, decimals: int) -> None:
    """Refuse, before any planning, coordinates that :func:`quantize` could not write."""
    if not magnitude * 10.0 ** decimals < _MAX_COUNT:
        raise UsageError(f"coordinates of magnitude {magnitude:.6g} cannot be written with {decimals} "
                         "decimals; use fewer --decimals")


def quantize(values, decimals: int) -> np.ndarray:
    """``values`` as int64 counts of ``10^-decimals`` (round half to even), refusing NaN/inf/overflow."""
    v = np.asarray(values, dtype=float)
    if not np.isfinite(v).all():
        raise ValueError("refusing to write a non-finite number to G-code")
    with np.errstate(over="ignore"):          # an overflow is an inf, refused just below
        scaled = np.rint(v * 10.0 ** decimals)
    if scaled.size and not np.abs(scaled).max() < _MAX_COUNT:
        raise UsageError(f"a number of magnitude {np.abs(v).max():.6g} cannot be written with "
                         f"{decimals} decimals; use fewer --decimals")
    return scaled.astype(np.int64)


def format_counts(counts: np.ndarray, decimals: int) -> np.ndarray:
    """Strings for integer ``counts`` of ``10^-decimals``: ``-12.3400`` for -123400 at 4 decimals."""
    q = np.asarray(counts, dtype=np.int64)
    a = np.abs(q)
    if decimals == 0:
        text = a.astype(np.str_)
    else:
        unit = 10 ** decimals
        whole = (a // unit).astype(np.str_)
        frac = np.strings.zfill((a % unit).astype(np.str_), decimals)
        text = np.strings.add(np.strings.add(whole, "."), frac)
    return np.where(q < 0, np.strings.add("-", text), text)


def format_values(values, decimals: int) -> np.ndarray:
    """Quantize and format in one step (same shape as ``values``)."""
    return format_counts(quantize(values, decimals), decimals)


def format_one(value: float, decimals: int) -> str:
    return str(format_values(np.array([value]), decimals)[0])


#: Feeds, inverse-time F words and dwells are printed with enough decimals to be within this relative
#: error of the exact value (a G93 move's duration is 1/F: 4 fixed decimals lost 67 % of 6e-5).
REL_ERROR = 1e-6
#: More decimals than this are refused (the number is too small to print: --feed 1e-300).
MAX_DECIMALS = 12


def exact_decimals(values, min_decimals: int, rel: float = REL_ERROR) -> np.ndarray:
    """Per value, the fewest decimals (at least ``min_decimals``) printing it within ``rel`` of itself.

    Rounding to d decimals moves a value by at most ``0.5·10^-d``, hence ``d ≥ log10(0.5 / (rel·|v|))``;
    the result is checked on the rounded values (a decimal more where the logarithm's rounding fell
    short). Values must be positive and finite; the result may exceed :data:`MAX_DECIMALS`.
    """
    v = np.abs(np.asarray(values, dtype=float))
    with np.errstate(divide="ignore"):
        d = np.ceil(np.log10(0.5 / (rel * v)))
    d = np.clip(np.nan_to_num(d, posinf=400.0), min_decimals, 400).astype(np.int64)
    for _ in range(2):
        ok = d <= MAX_DECIMALS
        scale = 10.0 ** np.minimum(d, MAX_DECIMALS)
        err = np.abs(np.rint(v * scale) / scale - v)
        d = np.where(ok & (err > rel * v), d + 1, d)
    return d


def integer_digits(values) -> np.ndarray:
    """Digits before the point of ``|values|`` as printed (at least 1: ``0.5`` has one)."""
    a = np.abs(np.asarray(values, dtype=float))
    return np.maximum(1, np.floor(np.log10(np.maximum(a, 1.0))) + 1).astype(np.int64)
