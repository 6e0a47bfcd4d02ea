"""G-code settings: units, dialect, feeds, safe Z, tolerance and its split, the program's defaults.

:class:`GcodeSettings` is what every part of the writer reads; :meth:`GcodeSettings.resolved` fills in
the defaults per unit and checks the numbers (UsageError names the option).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from toolpath.errors import UsageError
from toolpath.gcode.dialects import get_dialect

__all__ = ["ARC_RADIUS_TOL", "DEFAULT_DECIMALS", "DEFAULT_FEED", "DEFAULT_PLUNGE", "DEFAULT_SAFE_Z",
           "GcodeSettings", "MIN_ARC_RADIUS", "MOTION_NAMES", "check_motion_supported"]

#: Half of LinuxCNC's strictest [RS274NGC]CENTER_ARC_RADIUS_TOLERANCE (0.001 mm / 0.00004 in is the
#: smallest value the interpreter accepts from an INI file): a written arc passes under any setting.
ARC_RADIUS_TOL = {"mm": 0.0005, "in": 0.00002}
#: LinuxCNC refuses arcs whose radius is below RADIUS_TOLERANCE (0.00127 mm / 0.00005 in).
MIN_ARC_RADIUS = {"mm": 0.01, "in": 0.0004}
DEFAULT_FEED = {"mm": 600.0, "in": 24.0}          # units per minute
DEFAULT_PLUNGE = {"mm": 150.0, "in": 6.0}
DEFAULT_SAFE_Z = {"mm": 5.0, "in": 0.2}
DEFAULT_DECIMALS = {"mm": 4, "in": 5}
MOTION_NAMES = {"lines": "G1 lines", "arcs": "G2/G3 arcs and G1 lines", "splines": "G5 cubic splines",
                "timed": "G93 inverse-time G1 moves (keyframe times)"}


@dataclass
class GcodeSettings:
    dialect: str = "linuxcnc"
    units: str = "mm"
    decimals: int | None = None
    feed: float | None = None
    plunge_feed: float | None = None
    safe_z: float | None = None
    line_numbers: bool = False
    preamble: str | None = None
    postamble: str | None = None
    spindle: float | None = None
    tolerance: float = 0.01
    motion: str = "lines"                     # lines | arcs | splines | timed
    envelope: tuple | None = None             # ((xmin, xmax), (ymin, ymax), (zmin, zmax))
    header: dict = field(default_factory=dict)  # input, alpha, waypoints, pieces, closed, certification

    def resolved(self) -> "GcodeSettings":
        """Defaults filled in per unit; numbers checked (UsageError names the option)."""
        if self.units not in ("mm", "in"):
            raise UsageError(f"--units must be mm or in, got {self.units!r}")
        get_dialect(self.dialect)
        s = GcodeSettings(**{k: getattr(self, k) for k in self.__dataclass_fields__})
        s.header = copy.deepcopy(self.header)     # the defaults are noted on the copy, not the caller's
        s.decimals = DEFAULT_DECIMALS[s.units] if s.decimals is None else s.decimals
        for name, default in (("feed", DEFAULT_FEED), ("plunge_feed", DEFAULT_PLUNGE)):
            value = getattr(s, name)
            if value is None:
                setattr(s, name, default[s.units])
                s.header.setdefault("defaults", []).append(name)
            elif not (0 < value < float("inf")):
                raise UsageError(f"--{name.replace('_', '-')} must be a positive number, got {value}")
        if s.safe_z is None:
            # Left open: the default depends on the path's top (toolpath.gcode.writer.default_safe_z).
            s.header.setdefault("defaults", []).append("safe_z")
        elif not np.isfinite(s.safe_z):
            raise UsageError(f"--safe-z must be finite, got {s.safe_z}")
        if s.spindle is not None and not (0 < s.spindle < float("inf")):
            raise UsageError(f"--spindle must be a positive speed in RPM, got {s.spindle}")
        if not (0 < s.tolerance < float("inf")):
            raise UsageError(f"--tolerance must be a positive number, got {s.tolerance}")
        if s.blend_tolerance is not None and not s.blend_tolerance * 10.0 ** s.decimals < 2.0 ** 52:
            raise UsageError(f"--tolerance {s.tolerance:g} cannot be written as G64 P with {s.decimals} "
                             "decimals")
        return s

    @property
    def blend_tolerance(self) -> float | None:
        """G64 P of a blending controller (LinuxCNC): half the tolerance, or None.

        One deviation budget: the controller may leave the programmed moves by up to P when it blends
        them, and the moves leave the curve by up to their own tolerance, so the two add up. Each gets
        half, and the machine's path stays within ``tolerance`` of the curve (issue 22)."""
        return 0.5 * self.tolerance if get_dialect(self.dialect).blending else None

    @property
    def path_tolerance(self) -> float:
        """What the programmed moves may deviate from the curve: the tolerance less the blending."""
        return self.tolerance - (self.blend_tolerance or 0.0)

    @property
    def print_error(self) -> float:
        """Largest distance a printed point can lie from the exact one (half a unit in 3 axes)."""
        return 0.5 * 10.0 ** -self.decimals * np.sqrt(3.0)


def check_motion_supported(settings: GcodeSettings) -> None:
    d = get_dialect(settings.dialect)
    if settings.motion == "splines" and not d.splines:
        raise UsageError(f"--splines writes G5, which the {d.name} dialect does not have; "
                         "use --dialect linuxcnc or marlin, or --arcs")
    if settings.motion == "timed" and not d.inverse_time:
        raise UsageError(f"timed keyframes need inverse-time feed (G93), which the {d.name} dialect "
                         "does not have")
    if settings.spindle is not None and not d.spindle:
        raise UsageError(f"the {d.name} dialect has no spindle words (M3/M5)")
