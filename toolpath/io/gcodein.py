"""The cutting path of an existing G-code program, read as waypoints.

What is read: the end points of feed moves (G1, and G2/G3 arcs linearized in the XY plane, centre format
only), in the order the program runs them, with the line each came from. Modal motion (a line of axis
words alone), G90/G91 (absolute/incremental), G90.1/G91.1 (arc centres), G20/G21 (units: coordinates are
*kept* in the program's units and ``Waypoints.units`` says which), N numbers, ``( )`` and ``;`` comments,
``%`` delimiters and block delete ``/`` are understood. The machine starts at X0 Y0 Z0.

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

import re

import numpy as np

from toolpath.errors import InputError
from toolpath.waypoints import Waypoints

__all__ = ["MAX_LINE", "RADIUS_RELATIVE", "RADIUS_TOLERANCE", "read_gcode", "read_words", "strip_comments"]

_WORD = re.compile(r"([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+))")
_COMMENT = re.compile(r"\([^)]*\)")
_O_WORD = re.compile(r"(?:[Nn]\s*\d+\s*)?[Oo]")
# Modal G words that change nothing the reader follows.
_HARMLESS_G = {4, 17, 40, 49, 54, 55, 56, 57, 58, 59, 61, 61.1, 64, 80, 93, 94, 95, 97, 98, 99, 43}
_REFUSED_G = {5: "G5 cubic splines", 5.1: "G5.1 quadratic splines", 5.2: "G5.2 NURBS blocks",
              28: "G28 (go home)", 30: "G30 (go to predefined position)", 53: "G53 (machine coordinates)",
              92: "G92 (coordinate offset)", 92.1: "G92.1", 92.2: "G92.2", 10: "G10 (offsets)",
              18: "G18 (XZ plane)", 19: "G19 (YZ plane)", 2.5: "G2.5", 33: "G33 (threading)",
              38.2: "G38.2 (probing)", 81: "a canned cycle", 82: "a canned cycle", 83: "a canned cycle",
              73: "a canned cycle", 76: "a canned cycle", 7: "G7 (lathe diameter mode)"}
_IGNORED_LETTERS = set("FSTNM")
#: Longest line LinuxCNC's interpreter reads ("Command too long" beyond, checked with rs274).
MAX_LINE = 252
#: CENTER_ARC_RADIUS_TOLERANCE at the strictest values LinuxCNC's INI accepts, per unit; LinuxCNC refuses
#: an arc whose radii differ by more than 100 times this, or by more than this and 0.1 % of the radius.
RADIUS_TOLERANCE = {"mm": 0.001, "in": 0.00004}
RADIUS_RELATIVE = 0.001
_INF = float("inf")
_ARC_STEP = np.pi / 32        # linearized arcs: a chord per 5.6° (deviation ≤ 0.4 % of the radius)


def strip_comments(raw: str, source: str, lineno: int) -> str:
    """The code of one line: ``( … )`` comments and a ``;`` comment to the end removed, a leading ``/``
    (block delete) dropped. A ``;`` inside parentheses is comment text (RS274NGC and Grbl both read it
    so); an unbalanced parenthesis is refused."""
    semi = raw.find(";")
    paren = raw.find("(")
    if 0 <= paren < semi:
        text = _COMMENT.sub(" ", raw).split(";", 1)[0]
    else:
        text = raw if semi < 0 else raw[:semi]
    if "(" in text:
        text = _COMMENT.sub(" ", text)
    if "(" in text or ")" in text:
        raise InputError("unbalanced parenthesis (comments are '( … )' on one line)", source, lineno)
    text = text.strip()
    if text.startswith("/"):
        text = text[1:].strip()
    return text


def read_words(text: str, source: str, lineno: int) -> list[tuple[str, float]]:
    """The (letter, value) words of one line's code; parameters, expressions and stray text refused."""
    if "#" in text or "[" in text or "=" in text:
        raise InputError("parameters and expressions (#, [ ]) are not read; expand them first", source, lineno)
    found = _WORD.findall(text)
    if not _WORD.sub("", text).strip():        # the common case: nothing but words
        words = [(letter.upper(), float(value)) for letter, value in found]
        if len(text) > 308 and any(abs(v) == _INF for _, v in words):   # 309 digits make a double inf
            _refuse_infinite(words, source, lineno)
        return words
    words, pos = [], 0
    for m in _WORD.finditer(text):
        gap = text[pos:m.start()].strip()
        if gap:
            raise InputError(f"cannot read {gap[:30]!r} (expected words like X1.5)", source, lineno)
        words.append((m.group(1).upper(), float(m.group(2))))
        pos = m.end()
    rest = text[pos:].strip()
    if rest:
        raise InputError(f"cannot read {rest[:30]!r} (expected words like X1.5)", source, lineno)
    if len(text) > 308 and any(abs(v) == _INF for _, v in words):
        _refuse_infinite(words, source, lineno)
    return words


def _refuse_infinite(words, source: str, lineno: int) -> None:
    """A number of 309 digits or more is infinite as a double: no machine position, feed or time."""
    letter = next(a for a, v in words if abs(v) == _INF)
    raise InputError(f"the {letter} word's number is beyond the range of a double (±1.8e308)", source, lineno)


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


def _lines(text):
    """(line number, line) of a program given whole or as blocks of whole lines (``TextStream``)."""
    if isinstance(text, str):
        text = [text.replace("\r\n", "\n").replace("\r", "\n")]
    number = 0
    carry = ""
    for block in text:
        lines = (carry + block).split("\n")
        carry = lines.pop()
        for line in lines:
            number += 1
            yield number, line
    if carry:
        yield number + 1, carry


def read_gcode(text, source: str = "<input>") -> Waypoints:
    """Waypoints from the feed moves of a G-code program (see the module docstring for the rules).

    ``text`` is the whole program, or an iterator of blocks of whole lines (read once)."""
    pos = np.zeros(3)
    absolute, arc_absolute = True, False
    units = None
    motion = None                 # 0, 1, 2, 3
    feed, inverse_time = None, False
    saw_z = False
    runs: list[list] = []         # each: list of (point, line) of consecutive feed moves
    current: list | None = None
    percent, ended = False, False     # an opening "%" (LinuxCNC: the program then ends at the next one)
    for lineno, raw in _lines(text):
        if len(raw) > MAX_LINE:
            raise InputError(f"line longer than {MAX_LINE} characters (LinuxCNC: command too long)",
                             source, lineno)
        text_line = strip_comments(raw, source, lineno)
        if not text_line:
            continue
        if text_line == "%":
            if percent:
                ended = True
                break                 # the closing "%": what follows is not run
            percent = True
            continue
        if _O_WORD.match(text_line):
            raise InputError("O-word subroutines and control flow are not read; expand the program "
                             "first", source, lineno)
        words = read_words(text_line, source, lineno)
        seen: dict[str, float] = {}
        gs: list[float] = []
        ended = False
        for letter, value in words:
            if letter == "G":
                gs.append(round(value, 1))
                continue
            if letter == "M" and value in (2, 30):
                ended = True
            if letter == "M" and value in (98, 99):
                raise InputError(f"subroutine calls and returns (M{value:g}) are not read; expand the "
                                 "program first", source, lineno)
            if letter == "O":
                raise InputError("O-word subroutines and control flow are not read; expand the program "
                                 "first", source, lineno)
            if letter in seen and letter not in "M":
                raise InputError(f"the word {letter} appears twice on one line", source, lineno)
            seen[letter] = value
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
                if units is not None and units != u and runs:
                    raise InputError("the program switches between G20 and G21 after moving; "
                                     "toolpath reads one unit throughout", source, lineno)
                units = u
            elif g in (90, 91):
                absolute = g == 90
            elif g in (90.1, 91.1):
                arc_absolute = g == 90.1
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
        if len(gs) > 1 and (sum(g in (20, 21) for g in gs) > 1 or sum(g in (90, 91) for g in gs) > 1):
            raise InputError("contradictory modal words on one line (G20/G21 or G90/G91)", source, lineno)
        if new_motion is not None:
            motion = new_motion
        for g in gs:
            if g in (93, 94, 95):
                inverse_time = g == 93
        if "F" in seen:
            feed = seen["F"]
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
            if motion is None:
                raise InputError("axis words before any motion mode (G0/G1)", source, lineno)
            target = pos.copy()
            for k, a in enumerate("XYZ"):
                if a in seen:
                    target[k] = seen[a] if absolute else pos[k] + seen[a]
            saw_z |= "Z" in seen
            if motion != 0 and (feed is None or feed <= 0 or (inverse_time and "F" not in seen)):
                raise InputError("a feed move with no feed rate (F) set: LinuxCNC refuses it", source,
                                 lineno)
            if motion == 0:
                current = None
            else:
                if current is None:
                    current = [(pos.copy(), lineno)]
                    runs.append(current)
                if motion == 1:
                    current.append((target, lineno))
                else:
                    for p in _arc(pos, target, seen, arc_absolute, motion == 3, units, source, lineno):
                        current.append((p, lineno))
            pos = target
        if ended:
            break
    if percent and not ended:
        raise InputError("the program opens with '%' but has no closing '%' or M2/M30 (LinuxCNC: file ended "
                         "with no percent sign)", source)
    runs = [_trim(r) for r in runs]
    runs = [r for r in runs if len(r) >= 2]
    if not runs:
        raise InputError("no feed moves (G1/G2/G3) to read as a path", source)
    if len(runs) > 1:
        raise InputError(f"the program has {len(runs)} separate cutting runs (feed moves between rapids, "
                         f"starting at lines {', '.join(str(r[1][1]) for r in runs[:5])}); "
                         "toolpath smooths one path: split the program", source, runs[1][1][1])
    run = runs[0]
    pts = np.array([p for p, _ in run])
    lines = np.array([ln for _, ln in run], dtype=np.int64)
    if not saw_z:
        pts = pts[:, :2]
    warnings = []
    if units == "in":
        warnings.append(f"{source}: coordinates are in inches (G20) and are kept in inches")
    return Waypoints(pts, lines, source, None, ("x", "y", "z")[: pts.shape[1]], warnings, units)


def _trim(run: list) -> list:
    """Drop a plunge at the start and a retract at the end (feed moves along Z alone)."""
    def z_only(a, b):
        return a[0][0] == b[0][0] and a[0][1] == b[0][1] and a[0][2] != b[0][2]
    while len(run) >= 2 and z_only(run[0], run[1]):
        run = run[1:]
    while len(run) >= 2 and z_only(run[-2], run[-1]):
        run = run[:-1]
    return run
