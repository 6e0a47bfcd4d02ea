"""The cutting path of an existing G-code program, read as waypoints.

What is read: the end points of feed moves (G1, and G2/G3 arcs linearized in the XY plane, centre format
only), in the order the program runs them, with the line each came from. Modal motion (a line of axis
words alone), G90/G91 (absolute/incremental), G90.1/G91.1 (arc centres), G20/G21 (units: coordinates are
*kept* in the program's units and ``Waypoints.units`` says which), N numbers, ``( )`` and ``;`` comments,
``%`` delimiters and block delete ``/`` are understood (the words and the rules ``time`` shares come from
:mod:`toolpath.io.gcodewords`). The machine starts at X0 Y0 Z0.

Arcs are held to LinuxCNC's rules, so that what is read is what LinuxCNC would run: a centre-format arc
needs I or J (both in G90.1), a centre apart from its start and end, and its start and end radius must
agree as LinuxCNC's interpreter requires at its strictest INI setting (``CENTER_ARC_RADIUS_TOLERANCE``:
within 0.001 mm / 0.00004 in, or 0.1 % of the radius and at most 100 times that); such a small mismatch
is run, as LinuxCNC runs it, as a spiral. ``P`` full turns on G2/G3 are followed. Subroutines and control
flow (M98, O words) are refused, as is a line longer than LinuxCNC reads (252 characters).

Which moves: the cutting path is the one run of consecutive feed moves between rapids (G0); a plunge or
retract at either end of it (a feed move along Z alone) is not part of the path, but its lower end is
the path's start. A program with several separate runs is refused (which one would be meant?), as is
anything that moves the machine in a way the reader does not follow (G28, G92, G5 splines, R-format
arcs, expressions and parameters, rotary or extruder axes): an InputError names the line.
"""

from __future__ import annotations

import numpy as np

from toolpath.errors import InputError
from toolpath.io.gcodewords import MAX_LINE, Run, Words, program_lines
from toolpath.waypoints import Waypoints

__all__ = ["MAX_LINE", "RADIUS_RELATIVE", "RADIUS_TOLERANCE", "read_gcode"]

# Modal G words that change nothing the reader follows.
_HARMLESS_G = {4, 17, 40, 49, 54, 55, 56, 57, 58, 59, 61, 61.1, 64, 80, 93, 94, 95, 97, 98, 99, 43}
_REFUSED_G = {5: "G5 cubic splines", 5.1: "G5.1 quadratic splines", 5.2: "G5.2 NURBS blocks",
              28: "G28 (go home)", 30: "G30 (go to predefined position)", 53: "G53 (machine coordinates)",
              92: "G92 (coordinate offset)", 92.1: "G92.1", 92.2: "G92.2", 10: "G10 (offsets)",
              18: "G18 (XZ plane)", 19: "G19 (YZ plane)", 2.5: "G2.5", 33: "G33 (threading)",
              38.2: "G38.2 (probing)", 81: "a canned cycle", 82: "a canned cycle", 83: "a canned cycle",
              73: "a canned cycle", 76: "a canned cycle", 7: "G7 (lathe diameter mode)"}
_IGNORED_LETTERS = set("FSTNM")
#: CENTER_ARC_RADIUS_TOLERANCE at the strictest values LinuxCNC's INI accepts, per unit; LinuxCNC refuses
#: an arc whose radii differ by more than 100 times this, or by more than this and 0.1 % of the radius.
RADIUS_TOLERANCE = {"mm": 0.001, "in": 0.00004}
RADIUS_RELATIVE = 0.001
_ARC_STEP = np.pi / 32        # linearized arcs: a chord per 5.6° (deviation ≤ 0.4 % of the radius)


def _check_radii(start, end, centre, units: str | None, source: str, lineno: int) -> None:
    """LinuxCNC's test of a centre-format arc (rs274: "Zero-radius arc", "Radius to end of arc differs
    from radius to start"), at its strictest tolerance; without G20/G21 the mm one (the stricter)."""
    r0 = float(np.hypot(start[0] - centre[0], start[1] - centre[1]))
    r1 = float(np.hypot(end[0] - centre[0], end[1] - centre[1]))
    tol = RADIUS_TOLERANCE["in" if units == "in" else "mm"]
    if min(r0, r1) <= 1e-9 * max(1.0, float(np.abs(centre).max())):
        raise InputError(f"zero-radius arc: the centre is on its {'start' if r0 <= r1 else 'end'} "
                         "point", source, lineno)
    err = abs(r1 - r0)
    if err > 100 * tol or (err > tol and err > RADIUS_RELATIVE * max(r0, r1)):
        raise InputError(f"the arc's end radius {r1:.6g} differs from its start radius {r0:.6g} by "
                         f"{err:.3g} (LinuxCNC allows {tol:g} or {RADIUS_RELATIVE:.1%} of the radius): "
                         "the centre or the end point is wrong", source, lineno)


def _arc_points(start, end, centre, ccw: bool, turns: int = 1) -> np.ndarray:
    """Chords of a G2/G3 arc as LinuxCNC runs it: ``turns - 1`` full turns more than the short way
    round (a full circle when start and end coincide), radius and Z linear in the angle."""
    a0 = np.arctan2(start[1] - centre[1], start[0] - centre[0])
    a1 = np.arctan2(end[1] - centre[1], end[0] - centre[0])
    sweep = (a1 - a0) % (2 * np.pi) if ccw else -((a0 - a1) % (2 * np.pi))
    if sweep == 0:
        sweep = 2 * np.pi if ccw else -2 * np.pi      # same start and end: a full circle
    sweep += (turns - 1) * (2 * np.pi if ccw else -2 * np.pi)
    n = max(2, int(np.ceil(abs(sweep) / _ARC_STEP)))
    t = np.arange(1, n + 1) / n
    r0 = np.hypot(start[0] - centre[0], start[1] - centre[1])
    r1 = np.hypot(end[0] - centre[0], end[1] - centre[1])
    r = r0 + (r1 - r0) * t
    ang = a0 + sweep * t
    pts = np.column_stack([centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang),
                           start[2] + (end[2] - start[2]) * t])
    pts[-1] = end
    return pts


def _arc(pos, target, seen, arc_absolute: bool, ccw: bool, units, source, lineno) -> np.ndarray:
    """The points of a centre-format G2/G3 move, refused where LinuxCNC would refuse it."""
    if "R" in seen:
        raise InputError("R-format arcs are not read (ambiguous); use I/J centres", source, lineno)
    if "K" in seen:
        raise InputError("K is not used in the XY plane (G17)", source, lineno)
    if "I" not in seen and "J" not in seen:
        raise InputError("an arc with no centre (I, J) words", source, lineno)
    if arc_absolute and ("I" not in seen or "J" not in seen):
        raise InputError(f"{'J' if 'I' in seen else 'I'} word missing in an absolute-centre arc (G90.1)",
                         source, lineno)
    turns = seen.get("P", 1.0)
    if turns != int(turns) or turns < 1:
        raise InputError(f"P{turns:g} on an arc: the number of turns must be a whole number, 1 or more",
                         source, lineno)
    if turns > 1000:
        raise InputError(f"P{turns:g} on an arc: more than 1000 turns is not read", source, lineno)
    off = np.array([seen.get("I", 0.0), seen.get("J", 0.0)])
    centre = off if arc_absolute else pos[:2] + off
    _check_radii(pos, target, centre, units, source, lineno)
    return _arc_points(pos, target, centre, ccw, int(turns))


class _Cut:
    """One run of consecutive feed moves: its points and their lines, gathered one by one or a
    stretch at a time."""

    def __init__(self, start: np.ndarray, line: int):
        self._points, self._lines = [start.reshape(1, 3)], [np.array([line], dtype=np.int64)]
        self._p: list = []
        self._l: list = []

    def add(self, point, line: int) -> None:
        self._p.append(point)
        self._l.append(line)

    def extend(self, points: np.ndarray, lines: np.ndarray) -> None:
        self._flush()
        self._points.append(points)
        self._lines.append(lines)

    def _flush(self) -> None:
        if self._p:
            self._points.append(np.array(self._p, dtype=float).reshape(-1, 3))
            self._lines.append(np.array(self._l, dtype=np.int64))
            self._p, self._l = [], []

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        self._flush()
        return _trim(np.concatenate(self._points), np.concatenate(self._lines))


class _Reader:
    """The modal state of a program read as waypoints, and its cutting runs so far."""

    def __init__(self, source: str):
        self.source = source
        self.pos = np.zeros(3)
        self.absolute, self.arc_absolute = True, False
        self.units = None
        self.motion = None                 # 0, 1, 2, 3
        self.feed, self.inverse_time = None, False
        self.saw_z = False
        self.runs: list[_Cut] = []         # each: the consecutive feed moves between rapids
        self.current: _Cut | None = None

    def stretch(self, run: Run) -> None:
        """Lines of moves alone: G0/G1 moves in G90 with a feed in force at once, else line by line."""
        motion = Run.modal(run.g, self.motion)
        feed = Run.modal(run.f, self.feed)
        cut = motion == 1
        if not self.absolute or self.inverse_time or not ((motion == 0) | cut).all() or (cut & ~(feed > 0)).any():
            for words in run.words():
                self.line(words)
            return
        targets = run.positions(self.pos)
        self.saw_z |= bool((run.xyz[:, 2] == run.xyz[:, 2]).any())
        # Each stretch of consecutive G1 lines extends the cut in progress or starts one where the
        # machine is (after a G0: its end), as line by line.
        edges = np.flatnonzero(np.diff(np.concatenate([[0], cut.view(np.int8), [0]])))
        for s, e in zip(edges[::2].tolist(), edges[1::2].tolist()):
            if s > 0 or self.current is None:
                self.current = _Cut((targets[s - 1] if s > 0 else self.pos).copy(), int(run.lines[s]))
                self.runs.append(self.current)
            self.current.extend(targets[s:e], run.lines[s:e])
        if not cut[-1]:
            self.current = None
        self.motion = int(motion[-1])
        self.feed = None if np.isnan(feed[-1]) else float(feed[-1])
        self.pos = targets[-1].copy()

    def line(self, w: Words) -> bool:
        """Follow one line; True at the program's end (M2/M30)."""
        source, lineno, gs, seen = self.source, w.line, w.gs, w.seen
        new_motion = None
        for g in gs:
            g = int(g) if g == int(g) else g
            if g in (0, 1, 2, 3):
                if new_motion is not None and new_motion != g:
                    raise InputError(f"G{new_motion} and G{g} on one line contradict each other",
                                     source, lineno)
                new_motion = g
            elif g in (20, 21):
                u = "in" if g == 20 else "mm"
                if self.units is not None and self.units != u and self.runs:
                    raise InputError("the program switches between G20 and G21 after moving; "
                                     "toolpath reads one unit throughout", source, lineno)
                self.units = u
            elif g in (90, 91):
                self.absolute = g == 90
            elif g in (90.1, 91.1):
                self.arc_absolute = g == 90.1
            elif g in _HARMLESS_G:
                pass
            elif g in _REFUSED_G:
                raise InputError(f"{_REFUSED_G[g]} is not read; toolpath reads G0/G1 moves and "
                                 "centre-format G2/G3 arcs", source, lineno)
            else:
                raise InputError(f"unsupported G{g:g}", source, lineno)
        if 4 in gs and not seen.get("P", -1) >= 0:
            raise InputError("G4 needs P (the dwell in seconds, zero or more): LinuxCNC refuses it", source,
                             lineno)
        if new_motion is not None:
            self.motion = new_motion
        motion = self.motion
        for g in gs:
            if g in (93, 94, 95):
                self.inverse_time = g == 93
        if "F" in seen:
            self.feed = seen["F"]
        axes = [a for a in "XYZ" if a in seen]
        arc = motion in (2, 3) and bool(axes)
        if motion in (2, 3) and not axes and any(w in seen for w in "IJP"):
            raise InputError("an arc without end point words (X, Y) is not read", source, lineno)
        for letter in seen:
            if letter in "XYZ" or letter in _IGNORED_LETTERS:
                continue
            if letter in "IJKR" and arc:
                continue
            if letter == "P" and (arc or 4 in gs or 64 in gs):
                continue                              # arc turns, dwell, path blending tolerance
            if letter == "H" and 43 in gs:
                continue                              # tool length offset
            if letter in "IJKRPLHD":
                raise InputError(f"the word {letter} with no G-code that uses it (LinuxCNC refuses it)",
                                 source, lineno)
            raise InputError(f"the word {letter} (axis or parameter toolpath cannot follow) is not "
                             "supported", source, lineno)
        if axes:
            self._move(motion, seen, source, lineno)
        return any(m in (2, 30) for m in w.ms)

    def _move(self, motion, seen, source: str, lineno: int) -> None:
        if motion is None:
            raise InputError("axis words before any motion mode (G0/G1)", source, lineno)
        pos = self.pos
        target = pos.copy()
        for k, a in enumerate("XYZ"):
            if a in seen:
                target[k] = seen[a] if self.absolute else pos[k] + seen[a]
        self.saw_z |= "Z" in seen
        feed = self.feed
        if motion != 0 and (feed is None or feed <= 0 or (self.inverse_time and "F" not in seen)):
            raise InputError("a feed move with no feed rate (F) set: LinuxCNC refuses it", source,
                             lineno)
        if motion == 0:
            self.current = None
        else:
            if self.current is None:
                self.current = _Cut(pos.copy(), lineno)
                self.runs.append(self.current)
            if motion == 1:
                self.current.add(target, lineno)
            else:
                for p in _arc(pos, target, seen, self.arc_absolute, motion == 3, self.units, source, lineno):
                    self.current.add(p, lineno)
        self.pos = target


def read_gcode(text, source: str = "<input>") -> Waypoints:
    """Waypoints from the feed moves of a G-code program (see the module docstring for the rules).

    ``text`` is the whole program, or an iterator of blocks of whole lines (read once)."""
    reader = _Reader(source)
    for item in program_lines(text, source, MAX_LINE):
        if isinstance(item, Run):
            reader.stretch(item)
        elif reader.line(item):
            break
    runs = [r.arrays() for r in reader.runs]
    runs = [r for r in runs if len(r[0]) >= 2]
    if not runs:
        raise InputError("no feed moves (G1/G2/G3) to read as a path", source)
    if len(runs) > 1:
        raise InputError(f"the program has {len(runs)} separate cutting runs (feed moves between rapids, "
                         f"starting at lines {', '.join(str(r[1][1]) for r in runs[:5])}); "
                         "toolpath smooths one path: split the program", source, int(runs[1][1][1]))
    pts, lines = runs[0]
    if not reader.saw_z:
        pts = pts[:, :2]
    warnings = []
    if reader.units == "in":
        warnings.append(f"{source}: coordinates are in inches (G20) and are kept in inches")
    return Waypoints(pts, lines, source, None, ("x", "y", "z")[: pts.shape[1]], warnings, reader.units)


def _trim(points: np.ndarray, lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop a plunge at the start and a retract at the end (feed moves along Z alone)."""
    d = np.diff(points, axis=0)
    z_only = (d[:, 0] == 0) & (d[:, 1] == 0) & (d[:, 2] != 0)      # z_only[i]: points i to i + 1
    head = len(z_only) if z_only.all() else int(np.argmin(z_only))
    z_only = z_only[head:]
    tail = len(z_only) if z_only.all() else int(np.argmin(z_only[::-1]))
    keep = slice(head, len(points) - tail)
    return points[keep], lines[keep]
