"""Machine profiles: what a controller lets the tool do (per-axis speed and acceleration, blending).

A :class:`Machine` is in millimetres and seconds whatever the source's units: ``vmax`` in mm/s and
``amax`` in mm/s² per axis (X, Y, Z). ``load_machine(spec)`` reads it from

- a controller's name, its factory settings: ``grbl`` (Grbl 1.1h ``defaults.h`` DEFAULTS_GENERIC),
  ``linuxcnc`` (LinuxCNC 2.9's ``sim/axis/axis_mm.ini``), ``marlin`` (Marlin 2.1 ``Configuration.h``);
- a Grbl ``$$`` settings dump (``$110=500.000`` lines; rates in mm/min, accelerations in mm/s²);
- a LinuxCNC INI (``[AXIS_X]`` or ``[JOINT_0]`` ``MAX_VELOCITY`` / ``MAX_ACCELERATION`` in machine
  units per second, ``[TRAJ]`` ``LINEAR_UNITS``, ``MAX_LINEAR_VELOCITY``, ``[EMCMOT] SERVO_PERIOD``);
- a TOML file (keys in :data:`TOML_KEYS`, documented in the README's Motion section).

A file's settings that are absent keep the factory value of its controller. Anything unreadable or
impossible (a negative speed, text where a number belongs) is an :class:`InputError` naming file:line.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace

import numpy as np

from toolpath.errors import InputError, UsageError
from toolpath.motion.machine_values import in_range as _in_range
from toolpath.motion.machine_values import number as _number
from toolpath.motion.machine_values import positive as _positive

__all__ = ["AXES", "CONTROLLERS", "FACTORY", "GRBL", "LINUXCNC", "load_machine", "Machine", "MACHINE_NAMES",
           "MARLIN", "TOML_KEYS"]

AXES = ("X", "Y", "Z")
CONTROLLERS = ("grbl", "linuxcnc", "marlin", "generic")
MACHINE_NAMES = ("grbl", "linuxcnc", "marlin")


def _frozen(values) -> np.ndarray:
    a = np.array(values, dtype=float).reshape(3)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Machine:
    """A controller and its limits, in mm and s.

    Parameters
    ----------
    name : what the profile is called (``grbl``, a file name, the TOML's ``name``).
    controller : whose planner runs the program: ``grbl``, ``linuxcnc``, ``marlin`` or ``generic``.
    vmax, amax : per-axis (X, Y, Z) maximum velocity (mm/s) and acceleration (mm/s²).
    jerk : per-axis jerk (mm/s³) where the controller limits it, else None.
    junction_deviation : Grbl/Marlin's cornering parameter ($11, mm), else None.
    arc_tolerance : chord error of the controller's own arc segmentation ($12, mm), else None.
    blend_tolerance : LinuxCNC's path blending ``G64 P`` (mm) when the profile fixes one, else None.
    block_rate : blocks per second the controller can take at most, else None (no limit known).
    source : where the settings came from (a sentence for the program header).
    steps_per_mm : per-axis steps per mm (Grbl plans in whole steps), else None.
    path_vmax, path_amax : limits on the tool's path speed / acceleration whatever the axes
        (LinuxCNC ``[TRAJ] MAX_LINEAR_VELOCITY`` / ``MAX_LINEAR_ACCELERATION``), else None.
    cycle_time : the controller's trajectory period in s (LinuxCNC's servo period), else None.
    max_feed_override : the highest feed override the controller allows (LinuxCNC's ``[DISPLAY]
        MAX_FEED_OVERRIDE``: its blend arcs are sized for it), else None.
    """

    name: str
    controller: str
    vmax: np.ndarray
    amax: np.ndarray
    jerk: np.ndarray | None = None
    junction_deviation: float | None = None
    arc_tolerance: float | None = None
    blend_tolerance: float | None = None
    block_rate: float | None = None
    source: str = ""
    steps_per_mm: np.ndarray | None = None
    path_vmax: float | None = None
    path_amax: float | None = None
    cycle_time: float | None = None
    max_feed_override: float | None = None

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        for key in ("vmax", "amax", "jerk", "steps_per_mm"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _frozen(value))

    def max_speed(self, direction) -> np.ndarray:
        """The fastest path speed (mm/s) along unit direction(s) ``(..., 3)`` that no axis exceeds:
        ``min_i vmax_i / |u_i|`` (and ``path_vmax``). Vectorized over leading dimensions."""
        return self._along(np.asarray(direction, dtype=float), self.vmax, self.path_vmax)

    def max_acceleration(self, direction) -> np.ndarray:
        """The largest path acceleration (mm/s²) along unit direction(s) ``(..., 3)``, as
        :meth:`max_speed` for ``amax``."""
        return self._along(np.asarray(direction, dtype=float), self.amax, self.path_amax)

    @staticmethod
    def _along(u, limit, path_limit):
        u = np.abs(u)
        with np.errstate(divide="ignore"):
            ratio = np.where(u > 1e-12, limit / np.where(u > 1e-12, u, 1.0), np.inf)
        out = ratio.min(axis=-1)
        if path_limit is not None:
            out = np.minimum(out, path_limit)
        return out

    def describe(self) -> str:
        """One line for a program header: the limits this prediction assumed."""
        def axes(values, scale=1.0, fmt="{:g}"):
            vals = [fmt.format(v * scale) for v in values]
            return vals[0] if len(set(vals)) == 1 else "/".join(vals)
        parts = [f"machine {self.name} ({self.controller}): max velocity {axes(self.vmax, 60)} mm/min, "
                 f"acceleration {axes(self.amax)} mm/s^2"]
        if self.junction_deviation is not None:
            parts.append(f"junction deviation {self.junction_deviation:g} mm")
        if self.arc_tolerance is not None:
            parts.append(f"arc tolerance {self.arc_tolerance:g} mm")
        if self.blend_tolerance is not None:
            parts.append(f"blend tolerance {self.blend_tolerance:g} mm")
        if self.path_vmax is not None:
            parts.append(f"path velocity {self.path_vmax * 60:g} mm/min")
        return ", ".join(parts)

    def as_dict(self) -> dict:
        """JSON-ready settings (the report's ``motion.machine``)."""
        out = {"name": self.name, "controller": self.controller, "source": self.source,
               "vmax": self.vmax.tolist(), "amax": self.amax.tolist()}
        for key in ("jerk", "steps_per_mm"):
            value = getattr(self, key)
            out[key] = None if value is None else value.tolist()
        for key in ("junction_deviation", "arc_tolerance", "blend_tolerance", "block_rate", "path_vmax",
                    "path_amax", "cycle_time"):
            out[key] = getattr(self, key)
        return out


# Factory settings. Grbl 1.1h defaults.h, DEFAULTS_GENERIC: $100-102 = 250 steps/mm, $110-112 = 500 mm/min,
# $120-122 = 10 mm/s², $11 = 0.010 mm, $12 = 0.002 mm.
GRBL = Machine("grbl", "grbl", vmax=[500 / 60] * 3, amax=[10.0] * 3, junction_deviation=0.010,
               arc_tolerance=0.002, steps_per_mm=[250.0] * 3,
               source="Grbl 1.1h factory settings ($110-112 = 500 mm/min, $120-122 = 10 mm/s^2, "
                      "$11 = 0.010 mm, $12 = 0.002 mm)")
# LinuxCNC 2.9 sample configuration sim/axis/axis_mm.ini: [AXIS_*] MAX_VELOCITY = 30.48 mm/s,
# MAX_ACCELERATION = 508 mm/s², [TRAJ] MAX_LINEAR_VELOCITY = 53.34 mm/s, [EMCMOT] SERVO_PERIOD = 1 ms,
# [DISPLAY] MAX_FEED_OVERRIDE = 1.2.
LINUXCNC = Machine("linuxcnc", "linuxcnc", vmax=[30.48] * 3, amax=[508.0] * 3, path_vmax=53.34,
                   path_amax=508.0, cycle_time=0.001, max_feed_override=1.2,
                   source="LinuxCNC 2.9 sim/axis/axis_mm.ini (MAX_VELOCITY = 30.48 mm/s, "
                          "MAX_ACCELERATION = 508 mm/s^2, MAX_LINEAR_VELOCITY = 53.34 mm/s, 1 kHz servo)")
# Marlin 2.1 Configuration.h: DEFAULT_MAX_FEEDRATE {300, 300, 5} mm/s, DEFAULT_MAX_ACCELERATION
# {3000, 3000, 100} mm/s², DEFAULT_ACCELERATION 3000 (the path's), JUNCTION_DEVIATION_MM 0.013 (classic jerk
# is off by default), DEFAULT_AXIS_STEPS_PER_UNIT {80, 80, 400}.
MARLIN = Machine("marlin", "marlin", vmax=[300.0, 300.0, 5.0], amax=[3000.0, 3000.0, 100.0],
                 junction_deviation=0.013, path_amax=3000.0, steps_per_mm=[80.0, 80.0, 400.0],
                 source="Marlin 2.1 factory settings (max feedrate 300/300/5 mm/s, max acceleration "
                        "3000/3000/100 mm/s^2, junction deviation 0.013 mm)")
FACTORY = {"grbl": GRBL, "linuxcnc": LINUXCNC, "marlin": MARLIN}


def load_machine(spec: str) -> Machine:
    """The machine named by ``--machine SPEC``: a controller's name or a settings file.

    Examples
    --------
    >>> load_machine("grbl").vmax * 60
    array([500., 500., 500.])
    """
    if spec in FACTORY:
        return FACTORY[spec]
    if spec == "generic":
        raise UsageError("--machine generic needs a file (a TOML with controller = \"generic\")")
    if not os.path.exists(spec):
        raise UsageError(f"--machine {spec!r}: neither a controller ({', '.join(MACHINE_NAMES)}) "
                         f"nor an existing file")
    from toolpath.io.optionfile import read_option_text
    text = read_option_text(spec, "--machine")
    kind = _sniff(spec, text)
    if kind == "grbl":
        return _read_grbl(text, spec)
    if kind == "ini":
        return _read_ini(text, spec)
    return _read_toml(text, spec)


def _sniff(path: str, text: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext == ".toml":
        return "toml"
    if ext == ".ini":
        return "ini"
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("$"):
            return "grbl"
        if line.lower() == "ok" or line.startswith(("Grbl", "[MSG", "[VER", "[OPT", ">")):
            continue                       # the rest of a terminal's $$ answer
        if re.fullmatch(r"\[[A-Za-z_][A-Za-z0-9_]*\]", line) and "=" not in line:
            # INI and TOML both have [sections]; LinuxCNC's are upper case like [TRAJ].
            return "ini" if line[1:-1].isupper() else "toml"
        return "toml"
    raise InputError("empty machine profile (expected a Grbl $$ dump, a LinuxCNC INI or a TOML file)",
                     path, 1)


# Grbl settings the planner uses: number -> (Machine field, axis or None, scale to mm and s, zero allowed).
_GRBL_KEYS = {11: ("junction_deviation", None, 1.0, True), 12: ("arc_tolerance", None, 1.0, False),
              100: ("steps_per_mm", 0, 1.0, False), 101: ("steps_per_mm", 1, 1.0, False),
              102: ("steps_per_mm", 2, 1.0, False),
              110: ("vmax", 0, 1 / 60, False), 111: ("vmax", 1, 1 / 60, False), 112: ("vmax", 2, 1 / 60, False),
              120: ("amax", 0, 1.0, False), 121: ("amax", 1, 1.0, False), 122: ("amax", 2, 1.0, False)}
_GRBL_NAMES = {11: "$11 (junction deviation, mm)", 12: "$12 (arc tolerance, mm)",
               100: "$100 (X steps/mm)", 101: "$101 (Y steps/mm)", 102: "$102 (Z steps/mm)",
               110: "$110 (X max rate, mm/min)", 111: "$111 (Y max rate, mm/min)",
               112: "$112 (Z max rate, mm/min)", 120: "$120 (X acceleration, mm/s^2)",
               121: "$121 (Y acceleration, mm/s^2)", 122: "$122 (Z acceleration, mm/s^2)"}
_GRBL_LINE = re.compile(r"\$(\d+)\s*=\s*([^\s(;]*)\s*(?:\(.*\))?\s*")


def _read_grbl(text: str, path: str) -> Machine:
    """A Grbl ``$$`` dump: ``$N=value`` lines, optionally with Grbl 0.9's ``(comment)``; the terminal's
    ``ok``, ``[MSG:…]`` and banner lines are skipped. Rates $110-112 are mm/min; Grbl reports every
    setting in mm whatever $13 says."""
    fields = {"vmax": list(GRBL.vmax), "amax": list(GRBL.amax), "steps_per_mm": list(GRBL.steps_per_mm),
              "junction_deviation": GRBL.junction_deviation, "arc_tolerance": GRBL.arc_tolerance}
    seen = 0
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith(("#", ";")) or line.lower() == "ok" or line.startswith(
                ("Grbl", "[", "<", ">")):
            continue
        m = _GRBL_LINE.fullmatch(line)
        if not m:
            raise InputError(f"cannot read {line[:40]!r} (a Grbl $$ dump has lines like $110=500.000)",
                             path, lineno)
        number = int(m.group(1))
        if number not in _GRBL_KEYS:
            _number(m.group(2), path, lineno, f"${number}")      # still a number, though not ours
            continue
        key, axis, scale, zero_ok = _GRBL_KEYS[number]
        value = _positive(_number(m.group(2), path, lineno, _GRBL_NAMES[number]) * scale, path, lineno,
                          _GRBL_NAMES[number], zero_ok)
        value = _in_range(key, value / scale, path, lineno, _GRBL_NAMES[number], scale)
        if axis is None:
            fields[key] = value
        else:
            fields[key][axis] = value
        seen += 1
    if not seen:
        raise InputError("no Grbl settings found (expected $110=..., $120=... lines)", path, 1)
    return replace(GRBL, name=os.path.basename(path), source=f"Grbl settings from {path}", **fields)


_INI_SECTION = re.compile(r"\[\s*([^\]]+?)\s*\]")


def _read_ini(text: str, path: str) -> Machine:
    """A LinuxCNC INI: ``[AXIS_L]`` (else ``[JOINT_n]`` in ``[TRAJ] COORDINATES`` order) MAX_VELOCITY and
    MAX_ACCELERATION per axis, ``[TRAJ] LINEAR_UNITS`` (mm or inch), ``MAX_LINEAR_VELOCITY``,
    ``MAX_LINEAR_ACCELERATION``, ``[EMCMOT] SERVO_PERIOD`` (ns)."""
    values: dict[tuple[str, str], tuple[str, int]] = {}
    section = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        m = _INI_SECTION.fullmatch(line)
        if m:
            section = m.group(1).upper()
            continue
        if "=" not in line:
            raise InputError(f"cannot read {line[:40]!r} (an INI has [SECTION] and KEY = VALUE lines)",
                             path, lineno)
        if section is None:
            raise InputError("a setting before the first [SECTION]", path, lineno)
        key, value = (s.strip() for s in line.split("=", 1))
        values.setdefault((section, key.upper()), (value, lineno))   # LinuxCNC takes the first one
    if not any(s.startswith(("AXIS_", "JOINT_", "TRAJ")) for s, _ in values):
        raise InputError("no [AXIS_X], [JOINT_0] or [TRAJ] section: not a LinuxCNC INI", path, 1)

    def get(section, key, field=None, unit_scale=1.0):
        """The setting's value in mm and s (``unit_scale``: to mm and s), checked against RANGES."""
        if (section, key) not in values:
            return None
        text_value, lineno = values[(section, key)]
        what = f"[{section}] {key}"
        value = _positive(_number(text_value, path, lineno, what), path, lineno, what)
        return _in_range(field, value, path, lineno, what, unit_scale) if field else value * unit_scale

    scale = 1.0
    if ("TRAJ", "LINEAR_UNITS") in values:
        units, lineno = values[("TRAJ", "LINEAR_UNITS")]
        u = units.lower()
        if u in ("mm", "metric", "millimeter", "millimeters"):
            scale = 1.0
        elif u in ("inch", "in", "imperial", "inches"):
            scale = 25.4
        else:
            raise InputError(f"[TRAJ] LINEAR_UNITS: {units!r} is not mm or inch", path, lineno)
    coords_text, coords_line = values.get(("TRAJ", "COORDINATES"), ("X Y Z", 0))
    coords = coords_text.upper().replace(",", " ").split()
    if not any(axis in coords for axis in AXES):
        raise InputError(f"[TRAJ] COORDINATES = {coords_text!r} names none of X, Y, Z", path,
                         coords_line or 1)
    vmax, amax = {}, {}
    for axis in AXES:
        v = get(f"AXIS_{axis}", "MAX_VELOCITY", "vmax", scale)
        a = get(f"AXIS_{axis}", "MAX_ACCELERATION", "amax", scale)
        if (v is None or a is None) and axis in coords:
            joint = f"JOINT_{coords.index(axis)}"      # trivkins: joint i drives the i-th coordinate
            v = get(joint, "MAX_VELOCITY", "vmax", scale) if v is None else v
            a = get(joint, "MAX_ACCELERATION", "amax", scale) if a is None else a
        if axis not in coords and (v is None or a is None):
            continue                                   # a machine without this axis: filled below
        if v is None or a is None:
            missing = "MAX_VELOCITY" if v is None else "MAX_ACCELERATION"
            raise InputError(f"no {missing} for axis {axis} (in [AXIS_{axis}] or its [JOINT_n])", path, 1)
        vmax[axis], amax[axis] = v, a
    first = next(axis for axis in AXES if axis in vmax)
    vmax = [vmax.get(axis, vmax[first]) for axis in AXES]   # an axis the machine lacks is never used
    amax = [amax.get(axis, amax[first]) for axis in AXES]
    path_v = get("TRAJ", "MAX_LINEAR_VELOCITY", "path_vmax", scale)
    path_a = get("TRAJ", "MAX_LINEAR_ACCELERATION", "path_amax", scale)
    servo = get("EMCMOT", "SERVO_PERIOD", "cycle_time", 1e-9)
    override = get("DISPLAY", "MAX_FEED_OVERRIDE", "max_feed_override")
    return replace(LINUXCNC, name=os.path.basename(path), source=f"LinuxCNC INI {path}", vmax=vmax, amax=amax,
                   path_vmax=path_v, path_amax=path_a,
                   cycle_time=LINUXCNC.cycle_time if servo is None else servo,
                   max_feed_override=1.0 if override is None else override)


# TOML keys -> (what it is, per axis?, zero allowed?). Units: mm, s.
TOML_KEYS = {
    "name": "what the profile is called",
    "controller": "grbl | linuxcnc | marlin | generic: whose planner, and whose factory settings fill gaps",
    "units": "mm (default) or inch: the unit of every length below",
    "max_velocity": "per-axis maximum velocity, units/s: [x, y, z] or one number for all",
    "max_acceleration": "per-axis maximum acceleration, units/s^2",
    "jerk": "per-axis jerk, units/s^3 (where the controller limits it)",
    "junction_deviation": "Grbl $11 / Marlin junction deviation",
    "arc_tolerance": "Grbl $12: chord error of the controller's arcs",
    "blend_tolerance": "LinuxCNC G64 P: path blending tolerance",
    "block_rate": "blocks per second the controller can take at most",
    "steps_per_mm": "per-axis steps per mm (Grbl plans in whole steps)",
    "path_velocity": "limit on the path speed whatever the axes, units/s",
    "path_acceleration": "limit on the path acceleration whatever the axes, units/s^2",
    "cycle_time": "the controller's trajectory period, s",
    "max_feed_override": "the highest feed override allowed (LinuxCNC sizes blend arcs for it)",
}
_TOML_FIELD = {"max_velocity": "vmax", "max_acceleration": "amax", "path_velocity": "path_vmax",
               "path_acceleration": "path_amax"}
_PER_AXIS = {"max_velocity", "max_acceleration", "jerk", "steps_per_mm"}
_LENGTHS = {"max_velocity", "max_acceleration", "jerk", "junction_deviation", "arc_tolerance",
            "blend_tolerance", "path_velocity", "path_acceleration"}


def _toml_line(text: str, key: str) -> int:
    m = re.search(rf"^[ \t]*{re.escape(key)}[ \t]*=", text, re.MULTILINE)
    return text[: m.start()].count("\n") + 1 if m else 1


def _toml_error(exc, text: str, path: str):
    """The parser's error as an InputError at its line and column."""
    m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
    at_end = "(at end of document)" in str(exc)
    msg = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", str(exc)) or "invalid TOML"
    line = int(m.group(1)) if m else (max(1, len(text.rstrip("\n").splitlines())) if at_end else 1)
    raise InputError(f"not a Grbl $$ dump, a LinuxCNC INI or valid TOML: {msg}"
                     f"{' at the end of the file' if at_end else ''}", path, line,
                     int(m.group(2)) if m else None) from None


def _read_toml(text: str, path: str) -> Machine:
    try:
        import tomllib
    except ImportError:                       # Python 3.10: the same parser, as a package (pyproject)
        import tomli as tomllib
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        _toml_error(exc, text, path)
    except ValueError:                    # int() of thousands of digits, inside the parser
        m = re.search(r"\d{4000,}", text)
        raise InputError("an integer of thousands of digits; not a machine setting", path,
                         text[: m.start()].count("\n") + 1 if m else 1) from None
    if "machine" in data and isinstance(data["machine"], dict) and len(data) == 1:
        data = data["machine"]                     # a [machine] table holding everything is fine too
    for key in data:
        if key not in TOML_KEYS:
            raise InputError(f"unknown key {key!r} (known: {', '.join(TOML_KEYS)})", path, _toml_line(text, key))
    controller = data.get("controller", "generic")
    if controller not in CONTROLLERS:
        raise InputError(f"controller = {controller!r}: choose one of {', '.join(CONTROLLERS)}", path,
                         _toml_line(text, "controller"))
    units = data.get("units", "mm")
    if units not in ("mm", "inch"):
        raise InputError(f"units = {units!r}: mm or inch", path, _toml_line(text, "units"))
    scale = 25.4 if units == "inch" else 1.0
    base = FACTORY.get(controller)
    fields = {}
    for key, value in data.items():
        if key in ("name", "controller", "units"):
            if not isinstance(value, str):
                raise InputError(f"{key} must be a string", path, _toml_line(text, key))
            continue
        line = _toml_line(text, key)
        if key in _PER_AXIS:
            items = value if isinstance(value, list) else [value] * 3
            if len(items) != 3:
                raise InputError(f"{key} needs 3 values [x, y, z] or one number, got {len(items)}", path, line)
            nums = []
            for item in items:
                if isinstance(item, bool) or not isinstance(item, (int, float)):
                    raise InputError(f"{key}: {item!r} is not a number", path, line)
                field = _TOML_FIELD.get(key, key)
                nums.append(_in_range(field, _positive(_number(item, path, line, key), path, line, key),
                                      path, line, key, scale if key in _LENGTHS else 1.0))
            fields[_TOML_FIELD.get(key, key)] = nums
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"{key}: {value!r} is not a number", path, line)
            v = _positive(_number(value, path, line, key), path, line, key,
                          zero_ok=key == "junction_deviation")
            field = _TOML_FIELD.get(key, key)
            fields[field] = _in_range(field, v, path, line, key, scale if key in _LENGTHS else 1.0)
    if base is None:
        for key in ("max_velocity", "max_acceleration"):
            if key not in data:
                raise InputError(f"controller = \"generic\" needs {key} (there are no factory settings "
                                 f"to take it from)", path, 1)
        base = Machine("generic", "generic", vmax=[1.0] * 3, amax=[1.0] * 3)
    name = data.get("name", os.path.basename(path))
    return replace(base, name=name, controller=controller, source=f"machine profile {path}", **fields)
