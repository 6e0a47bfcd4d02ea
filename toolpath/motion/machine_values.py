"""The numbers of a machine profile (:mod:`toolpath.motion.machine`) checked: finite, positive where they
must be, and within what a real machine can have (:data:`RANGES`), each refusal naming file:line."""

from __future__ import annotations

import math

from toolpath.errors import InputError

__all__ = ["RANGES", "in_range", "number", "positive"]


def number(text, path: str, line: int, what: str) -> float:
    """``text`` (a setting's text, or a TOML int or float) as a finite float."""
    try:
        value = float(text)
    except OverflowError:                   # a TOML integer of hundreds of digits
        raise InputError(f"{what}: the integer is too large", path, line) from None
    except ValueError:
        raise InputError(f"{what}: {str(text).strip()[:40]!r} is not a number", path, line) from None
    if not math.isfinite(value):
        raise InputError(f"{what}: {str(text).strip()!r} is not a finite number", path, line)
    return value


def positive(value: float, path: str, line: int, what: str, zero_ok: bool = False) -> float:
    if value < 0 or (value == 0 and not zero_ok):
        need = "zero or more" if zero_ok else "more than zero"
        raise InputError(f"{what} must be {need}, got {value:g}", path, line)
    return value


#: What a real machine's settings can be, in mm and s (Machine's fields). Beyond these a profile is a
#: typo, and its arithmetic overflows or underflows (1e308 mm/s, a 1e-300 mm arc tolerance that would
#: split every arc into more segments than there are atoms); each is refused naming file:line.
RANGES = {"vmax": (1e-6, 1e7), "path_vmax": (1e-6, 1e7), "amax": (1e-6, 1e9), "path_amax": (1e-6, 1e9),
          "jerk": (1e-6, 1e12), "junction_deviation": (0.0, 1e3), "arc_tolerance": (1e-5, 1e3),
          "blend_tolerance": (1e-6, 1e3), "block_rate": (1e-3, 1e7), "steps_per_mm": (1e-3, 1e7),
          "cycle_time": (1e-6, 1.0), "max_feed_override": (1e-2, 1e2)}
_RANGE_UNITS = {"vmax": "mm/s", "path_vmax": "mm/s", "amax": "mm/s^2", "path_amax": "mm/s^2",
                "jerk": "mm/s^3", "junction_deviation": "mm", "arc_tolerance": "mm", "blend_tolerance": "mm",
                "block_rate": "blocks/s", "steps_per_mm": "steps/mm", "cycle_time": "s",
                "max_feed_override": ""}


def in_range(field: str, value: float, path: str, line: int, what: str, scale: float = 1.0) -> float:
    """``value * scale`` (mm and s), refused outside :data:`RANGES` (the message in the file's units)."""
    lo, hi = RANGES[field]
    v = value * scale
    if (v != 0 or lo > 0) and not lo <= v <= hi:
        unit = _RANGE_UNITS[field] if scale == 1.0 else "in the file's units"
        raise InputError(f"{what} = {value:g} is outside [{lo / scale:g}, {hi / scale:g}] {unit}".rstrip(),
                         path, line)
    return v
