"""The motion of any G-code program, as a list of moves a planner model can run.

Understood: G0 (rapid), G1, G2/G3 arcs (centre I/J/K in G91.1 offsets or G90.1 absolute, or radius R) in the
plane G17/G18/G19, helical arcs, G5 cubic splines (XY plane, I J the first control point from the start,
P Q the second from the end; I J left out after a G5 mirror its P Q, as LinuxCNC does), G4 P dwells
(seconds), G20/G21 units (everything is converted to mm),
G90/G91, G93/G94 feed modes, G61/G61.1/G64 [P Q] path modes, modal motion (axis words alone), N numbers,
``( )`` and ``;`` comments, ``%`` (opened, the program ends at the next one, or at M2/M30; neither is refused,
as LinuxCNC does), block delete ``/`` (the words, and the rules shared with the waypoint reader, are
:mod:`toolpath.io.gcodewords`'s), and the M words M0-M9 and M30 (those that switch the
spindle, coolant or pause make every controller we model wait for the machine to stop). Work offsets
(G54-G59) are taken as one common origin: what is timed is distance, and offsets do not change it.

Refused with an :class:`InputError` naming the line (a time for them would be a guess): G28/G30 (the machine
goes to a stored position), G53, G92 offsets, G5.1/G5.2 splines, canned cycles, G95 feed per revolution, G33, probing,
parameters and expressions, rotary axes (A/B/C) and extruders (E).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toolpath.errors import InputError
from toolpath.io.gcodewords import Run, Words, program_lines

__all__ = ["KIND_NAMES", "MAX_TURNS", "MAX_WORD", "MM_PER_INCH", "Moves", "read_program"]

RAPID, LINE, CW, CCW, DWELL, SYNC, SPLINE = 0, 1, 2, 3, 4, 5, 6
KIND_NAMES = {RAPID: "rapid", LINE: "line", CW: "arc", CCW: "arc", DWELL: "dwell", SYNC: "stop",
              SPLINE: "spline"}
MM_PER_INCH = 25.4
#: Largest axis, centre or radius word timed (as the waypoint readers' bound: lengths squared stay finite).
MAX_WORD = 1e60
#: Most full turns (P) of one arc timed.
MAX_TURNS = 1_000_000

_HARMLESS_G = {17, 18, 19, 20, 21, 40, 49, 54, 55, 56, 57, 58, 59, 59.1, 59.2, 59.3, 61, 61.1, 64, 80, 90,
               91, 90.1, 91.1, 93, 94, 43.1, 97, 98, 99, 8, 7}
_REFUSED_G = {28: "G28 (go to a stored position)", 28.1: "G28.1", 30: "G30 (go to a stored position)",
              30.1: "G30.1", 53: "G53 (machine coordinates)", 92: "G92 (coordinate offset)",
              92.1: "G92.1", 92.2: "G92.2", 92.3: "G92.3", 10: "G10 (offsets)",
              5.1: "G5.1 quadratic splines", 5.2: "G5.2 NURBS blocks", 2.5: "G2.5", 33: "G33 (threading)",
              33.1: "G33.1 (tapping)", 38.2: "G38.2 (probing)", 38.3: "G38.3 (probing)",
              38.4: "G38.4 (probing)", 38.5: "G38.5 (probing)", 95: "G95 (feed per revolution)",
              96: "G96 (constant surface speed)", 41: "G41 (cutter compensation)",
              42: "G42 (cutter compensation)", 41.1: "G41.1", 42.1: "G42.1", 43: "G43 (tool length offset)",
              76: "G76 (threading cycle)"}
_CANNED = {73, 81, 82, 83, 84, 85, 86, 87, 88, 89}
_SYNC_M = {0, 1, 3, 4, 5, 6, 7, 8, 9, 60}     # pause, spindle, tool change, coolant: the machine stops first
_END_M = {2, 30}
_IGNORED_LETTERS = set("FSTNHDLQ")


@dataclass
class Moves:
    """A program's moves in mm, one row each, in the order they run.

    ``kind``: RAPID, LINE, CW, CCW, DWELL, SYNC. ``start``/``end`` (n, 3). For arcs ``centre`` (n, 3) (the
    plane's two coordinates; the third is unused), ``plane`` (n,) 17/18/19, ``turns`` (n,) extra full
    turns (LinuxCNC's P word; 0 otherwise). ``feed`` (n,) in mm/min, or in 1/min when ``inverse`` (G93).
    ``dwell`` (n,) seconds. ``blend`` (n,) the G64 P tolerance in force (mm; 0 = G61 exact path,
    -1 = G61.1 exact stop, inf = G64 without P). ``line`` (n,) the 1-based line number.
    ``control`` (n, 4): a SPLINE's two control points (x1, y1, x2, y2; zeros otherwise). ``hint`` (n,):
    the length a controller's planner takes a move to have instead of its own (Marlin's G5 pieces: see
    :mod:`toolpath.motion.splines`); 0 = its own.
    """

    kind: np.ndarray
    start: np.ndarray
    end: np.ndarray
    centre: np.ndarray
    plane: np.ndarray
    turns: np.ndarray
    feed: np.ndarray
    inverse: np.ndarray
    dwell: np.ndarray
    blend: np.ndarray
    line: np.ndarray
    control: np.ndarray
    hint: np.ndarray
    source: str = "<input>"

    def __len__(self) -> int:
        return len(self.kind)


_PLANE_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
_OFFSET_LETTER = {0: "I", 1: "J", 2: "K"}


def read_program(text, source: str = "<input>") -> Moves:
    """The moves of a G-code program (see the module docstring for what is understood).

    ``text`` is the whole program, or an iterator of blocks of whole lines (read once).

    Examples
    --------
    >>> m = read_program("G21 G90\\nG1 X10 F600\\nG4 P0.5\\nM2\\n")
    >>> m.kind.tolist(), m.end[0].tolist(), float(m.feed[0]), float(m.dwell[1])
    ([1, 4], [10.0, 0.0, 0.0], 600.0, 0.5)
    """
    state = _Program(source)
    for item in program_lines(text, source):
        if isinstance(item, Run):
            state.stretch(item)
        elif state.line(item):
            break
    state.flush()
    n = sum(len(c["kind"]) for c in state.chunks)
    fields = {k: np.concatenate([c[k] for c in state.chunks]) if state.chunks else _EMPTY[k].copy()
              for k in _EMPTY}
    return Moves(**fields, hint=np.zeros(n), source=source)


class _Program:
    """The modal state of a program being read, and its moves so far (rows, packed in chunks)."""

    def __init__(self, source: str):
        self.source = source
        self.pos = [0.0, 0.0, 0.0]      # a list: per-line numpy calls would dominate a long program
        self.scale = 1.0                # G21 mm; G20 inch
        self.absolute, self.arc_absolute = True, False
        self.motion: int | None = None
        self.plane = 17
        self.feed = None                # mm/min (G94) or 1/min (G93), as programmed in the current units
        self.inverse = False
        self.blend = math.inf
        self.mirror = None              # after a G5: the next G5's first control point if it gives no I J
        self.rows: list[tuple] = []
        self.chunks: list[dict] = []

    def flush(self) -> None:
        if self.rows:
            self.chunks.append(_pack(self.rows))
            self.rows = []

    def stretch(self, run: Run) -> None:
        """Lines of moves alone: G0/G1 (G94) moves in G90 at once, else line by line."""
        motion = Run.modal(run.g, self.motion)
        feed = Run.modal(run.f, self.feed)
        line = motion == LINE
        if not self.absolute or self.inverse or not ((motion == RAPID) | line).all() \
                or (line & np.isnan(feed)).any() or (run.f <= 0).any() or (np.abs(run.xyz) > MAX_WORD).any():
            for words in run.words():
                self.line(words)
            return
        ends = run.positions(self.pos, self.scale)
        starts = np.vstack([np.array(self.pos, dtype=float)[None], ends[:-1]])
        moved = (ends != starts).any(axis=1)
        self.flush()
        k = int(moved.sum())
        self.chunks.append(dict(kind=motion[moved].astype(np.int8), start=starts[moved], end=ends[moved],
                                centre=starts[moved], plane=np.full(k, self.plane, np.int16),
                                turns=np.zeros(k, np.int64), feed=np.where(line, feed * self.scale, 0.0)[moved],
                                inverse=np.zeros(k, bool), dwell=np.zeros(k), blend=np.full(k, self.blend),
                                line=run.lines[moved], control=np.zeros((k, 4))))
        self.motion = int(motion[-1])
        self.feed = None if np.isnan(feed[-1]) else float(feed[-1])
        self.mirror = None
        self.pos = ends[-1].tolist()

    def line(self, w: Words) -> bool:
        """Follow one line; True at the program's end (M2/M30)."""
        source, lineno, gs, ms = self.source, w.line, w.gs, w.ms
        seen = w.seen
        for letter, value in seen.items() if max(map(abs, seen.values()), default=0.0) > MAX_WORD else ():
            if letter in "XYZIJKRPQ" and abs(value) > MAX_WORD:
                raise InputError(f"{letter}{value:g}: beyond the magnitude timed ({MAX_WORD:g}; its squares "
                                 "would overflow)", source, lineno)
        new_motion, dwell_here = None, False
        for g in gs:
            g = int(g) if g == int(g) else g
            if g in (0, 1, 2, 3, 5):
                code = SPLINE if g == 5 else g
                if new_motion is not None and new_motion != code:
                    raise InputError(f"two motion modes (G{g} and another) on one line contradict each other",
                                     source, lineno)
                new_motion = code
            elif g == 4:
                dwell_here = True
            elif g in (20, 21):
                self.scale = MM_PER_INCH if g == 20 else 1.0
            elif g in (90, 91):
                self.absolute = g == 90
            elif g in (90.1, 91.1):
                self.arc_absolute = g == 90.1
            elif g in (17, 18, 19):
                self.plane = g
            elif g in (93, 94):
                if (g == 93) != self.inverse:
                    self.feed = None      # a new feed mode needs a new F (G93 every block anyway)
                self.inverse = g == 93
            elif g == 61:
                self.blend = 0.0
            elif g == 61.1:
                self.blend = -1.0
            elif g == 64:
                self.blend = seen["P"] * self.scale if "P" in seen else math.inf
            elif g == 80:
                self.motion = None
            elif g in _HARMLESS_G:
                pass
            elif g in _REFUSED_G:
                raise InputError(f"{_REFUSED_G[g]} is not modelled; toolpath times G0/G1/G2/G3 moves and "
                                 "G4 dwells", source, lineno)
            elif g in _CANNED:
                raise InputError(f"G{g:g} (a canned cycle) is not modelled; expand it into moves first",
                                 source, lineno)
            else:
                raise InputError(f"unsupported G{g:g}", source, lineno)
        for letter in seen:
            if letter not in "XYZIJKRPFSTNHDLQ":
                raise InputError(f"the word {letter} (an axis or parameter toolpath cannot follow) is not "
                                 "supported", source, lineno)
        for m in ms:
            if m not in _SYNC_M and m not in _END_M and m not in (48, 49, 50, 51, 52, 53, 62, 63, 64, 65):
                raise InputError(f"M{m:g} is not modelled", source, lineno)
        if "F" in seen:
            if not seen["F"] > 0:
                raise InputError(f"F{seen['F']:g}: a feed must be more than zero", source, lineno)
            self.feed = seen["F"]
        pos, plane, blend = self.pos, self.plane, self.blend
        if any(m in _SYNC_M for m in ms):
            self.rows.append((SYNC, pos, pos, None, plane, 0, 0.0, False, 0.0, blend, lineno, None))
        if dwell_here:
            if "P" not in seen or seen["P"] < 0:
                raise InputError("G4 needs P (dwell seconds, zero or more)", source, lineno)
            self.rows.append((DWELL, pos, pos, None, plane, 0, 0.0, False, seen["P"], blend, lineno, None))
        if new_motion is not None:
            self.motion = new_motion
        motion = self.motion
        axes = [k for k, a in enumerate("XYZ") if a in seen]
        spline_words = motion == SPLINE and any(k in seen for k in "IJPQ")
        if axes or (spline_words and not dwell_here):   # G4 P1 X5: the dwell, then the move (rs274)
            self._move(motion, axes, seen, lineno)
        elif motion in (CW, CCW) and any(k in seen for k in "IJKR") and not dwell_here:
            raise InputError("an arc without end point words", source, lineno)
        return any(m in _END_M for m in ms)

    def _move(self, motion, axes, seen, lineno: int) -> None:
        source, pos, scale, inverse = self.source, self.pos, self.scale, self.inverse
        if motion is None:
            raise InputError("axis words with no motion mode (G0/G1/G2/G3) in force", source, lineno)
        target = list(pos)
        for k in axes:
            v = seen["XYZ"[k]] * scale
            target[k] = v if self.absolute else pos[k] + v
        if motion != RAPID:
            if self.feed is None:
                what = "G93 needs F on every move" if inverse else "a feed move with no feed rate (F)"
                raise InputError(what, source, lineno)
            f = self.feed if inverse else self.feed * scale
        else:
            f = 0.0
        centre, turns, control = None, 0, None
        if motion in (CW, CCW):
            centre, turns = _arc_centre(pos, target, seen, self.plane, scale, self.arc_absolute, motion, source,
                                        lineno)
        elif motion == SPLINE:
            control = _spline_controls(pos, target, seen, self.plane, scale, self.mirror, source, lineno)
            self.mirror = (-seen["P"] * scale, -seen["Q"] * scale)
        if motion in (CW, CCW, SPLINE) or target != pos:
            self.rows.append((motion, pos, target, centre, self.plane, turns, f, inverse and motion != RAPID, 0.0,
                              self.blend, lineno, control))
        if motion != SPLINE:
            self.mirror = None
        self.pos = target
        if inverse:
            self.feed = None          # G93: F is for this block only


def _arc_centre(pos, target, seen, plane, scale, arc_absolute, motion, source, lineno):
    pos, target = np.asarray(pos, dtype=float), np.asarray(target, dtype=float)
    a0, a1, _ = _PLANE_AXES[plane]
    turns = 0
    if "P" in seen:
        p = seen["P"]
        if p != int(p) or p < 1:
            raise InputError(f"P{p:g} on an arc must be a whole number of turns, 1 or more", source, lineno)
        if p > MAX_TURNS:
            raise InputError(f"P{p:g} on an arc: more than {MAX_TURNS:,} turns is not timed", source, lineno)
        turns = int(p) - 1
    if "R" in seen:
        # Radius format, as Grbl's gcode.c and the NIST RS274 interpreter solve it: the centre on the
        # perpendicular bisector of start-end, h_x2_div_d = -sqrt(4 r^2 - d^2) / d; R < 0 the long way round.
        r = seen["R"] * scale
        x, y = target[a0] - pos[a0], target[a1] - pos[a1]
        d2 = x * x + y * y
        if d2 == 0:
            raise InputError("an R-format arc with the same start and end (use I/J/K)", source, lineno)
        h = 4 * r * r - d2
        if h < -1e-9 * max(1.0, d2):
            raise InputError(f"R{seen['R']:g} is too small for the distance to the end point", source, lineno)
        h_x2_div_d = -math.sqrt(max(h, 0.0)) / math.sqrt(d2)
        if motion == CCW:
            h_x2_div_d = -h_x2_div_d
        if r < 0:
            h_x2_div_d = -h_x2_div_d
        centre = pos.copy()
        centre[a0] = pos[a0] + 0.5 * (x - y * h_x2_div_d)
        centre[a1] = pos[a1] + 0.5 * (y + x * h_x2_div_d)
        return centre, turns
    if not any(_OFFSET_LETTER[a] in seen for a in (a0, a1)):
        raise InputError("an arc needs a centre (I, J, K words of its plane) or R", source, lineno)
    centre = pos.copy()
    for a in (a0, a1):
        v = seen.get(_OFFSET_LETTER[a], 0.0) * scale
        centre[a] = v if arc_absolute else pos[a] + v
    r0 = math.hypot(pos[a0] - centre[a0], pos[a1] - centre[a1])
    r1 = math.hypot(target[a0] - centre[a0], target[a1] - centre[a1])
    if r0 == 0:
        raise InputError("an arc of radius zero", source, lineno)
    # Grbl's rule (gcode.c, error 33): start and end radii may differ by 0.005 mm or 0.1 %, whichever is more.
    if abs(r1 - r0) > 0.005 and abs(r1 - r0) > 0.001 * r0:
        raise InputError(f"the arc's end is {abs(r1 - r0):.4f} mm off its circle (start radius {r0:.4f} mm, "
                         f"end radius {r1:.4f} mm)", source, lineno)
    return centre, turns


def _spline_controls(pos, target, seen, plane, scale, mirror, source, lineno):
    """A G5's control points (x1, y1, x2, y2) in mm, by LinuxCNC's rules (interp_convert.cc
    convert_spline): XY plane only, no Z move, I J both or neither (neither: the previous G5's -P -Q),
    P Q both."""
    if plane != 17:
        raise InputError("G5 splines must be in the XY plane (G17)", source, lineno)
    if "Z" in seen:
        raise InputError("a G5 spline may not have a Z word (it moves in the XY plane)", source, lineno)
    if ("I" in seen) != ("J" in seen):
        raise InputError("G5 needs both I and J, or neither", source, lineno)
    if "I" in seen:
        first = (seen["I"] * scale, seen["J"] * scale)
    elif mirror is not None:
        first = mirror
    else:
        raise InputError("G5 needs I and J (the first control point) unless it follows another G5", source,
                         lineno)
    if "P" not in seen or "Q" not in seen:
        raise InputError("G5 needs both P and Q (the second control point)", source, lineno)
    return (pos[0] + first[0], pos[1] + first[1], target[0] + seen["P"] * scale, target[1] + seen["Q"] * scale)


_EMPTY = dict(kind=np.zeros(0, np.int8), start=np.zeros((0, 3)), end=np.zeros((0, 3)), centre=np.zeros((0, 3)),
              plane=np.zeros(0, np.int16), turns=np.zeros(0, np.int64), feed=np.zeros(0), inverse=np.zeros(0, bool),
              dwell=np.zeros(0), blend=np.zeros(0), line=np.zeros(0, np.int64), control=np.zeros((0, 4)))


def _pack(rows: list[tuple]) -> dict:
    """Moves' fields (but ``hint``) from rows read line by line."""
    n = len(rows)
    return dict(kind=np.array([r[0] for r in rows], dtype=np.int8),
                start=np.array([r[1] for r in rows], dtype=float).reshape(n, 3),
                end=np.array([r[2] for r in rows], dtype=float).reshape(n, 3),
                centre=np.array([r[3] if r[3] is not None else r[1] for r in rows], dtype=float).reshape(n, 3),
                plane=np.array([r[4] for r in rows], dtype=np.int16),
                turns=np.array([r[5] for r in rows], dtype=np.int64),
                feed=np.array([r[6] for r in rows], dtype=float),
                inverse=np.array([r[7] for r in rows], dtype=bool),
                dwell=np.array([r[8] for r in rows], dtype=float),
                blend=np.array([r[9] for r in rows], dtype=float),
                line=np.array([r[10] for r in rows], dtype=np.int64),
                control=np.array([r[11] if r[11] is not None else (0.0,) * 4 for r in rows],
                                 dtype=float).reshape(n, 4))
