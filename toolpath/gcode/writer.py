"""A complete G-code program from motion plans: header, preamble, safe start, path, retract, end.

Every number is printed by :mod:`toolpath.gcode.numfmt` (fixed decimals, no exponent, no ``-0``); the
path's moves by :mod:`toolpath.gcode.movetext`, column by column. Every check (safe Z, envelope, line
numbers, printable feeds) is done before the first line is written; :func:`write_program` then writes
the path a chunk of moves at a time, so the program's text never exists whole in memory (the chunks
make the same bytes as :func:`render`'s one string). A plan made window by window
(:func:`toolpath.gcode.pathplan.plan_windows`) is printed into the move table a batch at a time
(:func:`table_of_windows`): only the moves' printed counts are held whole, so that the checks on the
whole program (safe Z, envelope, line numbers) are still made before the first line is written.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
import textwrap
from dataclasses import replace

import numpy as np

from toolpath.errors import UsageError
from toolpath.gcode.dialects import Dialect, get_dialect
from toolpath.gcode.envelope import check_envelope
from toolpath.gcode.motion import CCW, CW, LINE, SPLINE, Motion
from toolpath.gcode.movetext import Body, MoveTable, exact_text, move_table
from toolpath.gcode.numfmt import format_counts, format_values, quantize
from toolpath.gcode.settings import DEFAULT_SAFE_Z, MOTION_NAMES, GcodeSettings, check_motion_supported

__all__ = ["CHUNK_MOVES", "GcodeSettings", "check_safe_z_reach", "default_safe_z",
           "with_default_safe_z", "fit_line_limit", "header_lines", "render",
           "table_of_windows", "write_program"]

#: Moves per chunk of text in :func:`write_program` (a few MB of text at a time).
CHUNK_MOVES = 50_000


def _num(v: float, s: GcodeSettings) -> str:
    return str(format_values(np.array([v]), s.decimals)[0])


def _header(s: GcodeSettings, dialect: Dialect) -> list[str]:
    h = s.header
    from toolpath import __version__
    defaults = set(h.get("defaults", []))
    notes = {"safe_z": h.get("safe_z_note")}

    def tag(name):
        if name not in defaults:
            return ""
        return f" (default: {notes[name]})" if notes.get(name) else " (default)"
    u = s.units
    cert = h.get("certification")
    if cert is None:
        cert_text = "not checked"
    elif isinstance(cert, dict):
        ok = cert.get("certified")
        cert_text = ("certified" if ok else "NOT certified") if ok is not None else "see report"
        if cert.get("max_deviation_bound") is not None:
            cert_text += f", deviation bound {cert['max_deviation_bound']:.4g} {u}"
    else:
        cert_text = str(cert)
    lines = [
        f"made by toolpath {__version__}: centripetal Catmull-Rom tool path "
        "(Yuksel, Schaefer & Keyser)",
        f"input: {h.get('input', '<input>')}"
        + (f", {h['waypoints']} waypoints" if "waypoints" in h else "")
        + (f", {h['pieces']} piece(s)" if "pieces" in h else "")
        + (", closed" if h.get("closed") else ""),
        f"alpha {h.get('alpha', 0.5):g}, tolerance {s.tolerance:g} {u}{tag('tolerance')} (plus print precision "
        f"{10.0 ** -s.decimals:g}), motion: {MOTION_NAMES.get(s.motion, s.motion)}",
        f"units {u}" + (f" ({h['units_note']})" if h.get("units_note") else "")
        + f", dialect {dialect.name}",
        f"feed {s.feed:g} {u}/min{tag('feed')}, plunge {s.plunge_feed:g} {u}/min{tag('plunge_feed')}, "
        f"safe Z {s.safe_z:g} {u}{tag('safe_z')}",
        f"certification: {cert_text}",
    ] + list(h.get("notes", ()))                # e.g. the predicted cycle time (toolpath.motion.choose)
    if dialect.blending:
        lines.append(f"tolerance {s.tolerance:g} {u} split: moves within {s.path_tolerance:g} of the "
                     f"curve, G64 P{s.blend_tolerance:g} blending, so the machine stays within "
                     f"{s.tolerance:g}")
    out = []
    for text in lines:
        # Within the controller's line limit (Grbl: 80), the comment's two parentheses included.
        width = 100 if dialect.max_line is None else dialect.max_line - 2
        out += [dialect.comment_line(t) for t in textwrap.wrap(text, width)]
    return out


def header_lines(s: GcodeSettings) -> list[str]:
    """The program's header comments, as the program's first lines (``s`` is left as it was)."""
    return _header(replace(s, header=copy.deepcopy(s.header)).resolved(), get_dialect(s.dialect))


def _preamble(s: GcodeSettings, dialect: Dialect) -> list[str]:
    units = "G21" if s.units == "mm" else "G20"
    words = (["G17"] if dialect.plane_word else []) + [units]
    if dialect.name == "linuxcnc":
        words += ["G40", "G80"]
    words += ["G90"] + (["G94"] if dialect.feed_mode_word else [])
    out = [" ".join(words)]
    if dialect.blending:
        out.append(f"G64 P{_num(s.blend_tolerance, s)}")
    return out


def _user_lines(text: str | None) -> list[str]:
    return [] if not text else text.rstrip("\n").split("\n")


def check_safe_z_reach(z_reached: float, settings: GcodeSettings) -> None:
    """Refuse a ``--safe-z`` below the path before any planning (fail fast, issue 19).

    The curve interpolates the waypoints, so it reaches at least ``z_reached`` (the highest waypoint, in
    the program's units; 0 for a 2D path, cut at Z = 0); every point of the curve lies within the
    tolerance of the printed moves, whose highest point is a printed end (lines and helical arcs are
    linear in Z, G5 moves flat). So the program's top is at least ``z_reached − tolerance``, less half a
    print unit: a safe Z below that is refused here, as the exact check after planning would. Above it,
    the exact check after planning decides."""
    s = settings.resolved()
    if s.safe_z is None:                      # the default clears the path's top (default_safe_z)
        return
    if s.safe_z < z_reached - s.tolerance - 10.0 ** -s.decimals:
        raise UsageError(f"--safe-z {s.safe_z:g} lies below the path (its waypoints reach Z "
                         f"{z_reached:g}); the rapid moves would cut")


def default_safe_z(top: float, units: str) -> float:
    """The safe Z when none is given: the default clearance (5 mm, 0.2 in) above the program's highest
    point ``top`` rounded up to a whole mm (a tenth of an inch), and never below that clearance itself
    (a 2D path is cut at Z = 0: safe Z 5 mm). A fixed Z 5 would refuse every 3D path that rises above it,
    and pass rapids 0.1 mm over one whose top is at 4.9.

    >>> default_safe_z(12.0271, "mm"), default_safe_z(-3.0, "mm"), default_safe_z(0.33, "in")
    (18.0, 5.0, 0.6)"""
    step = 1.0 if units == "mm" else 0.1
    return round(DEFAULT_SAFE_Z[units] + math.ceil(max(top, 0.0) / step - 1e-9) * step, 6)


def with_default_safe_z(settings: GcodeSettings, top: float) -> GcodeSettings:
    """``settings`` with the default safe Z (:func:`default_safe_z`) for a program whose highest point is
    at most ``top``, noted in the header; unchanged when a safe Z is given. From a curve, ``top`` is its
    highest Bézier control point: the printed moves' ends are curve points rounded to the print unit and
    Z is linear along lines and helical arcs (G5 moves are flat), so no printed Z exceeds the whole
    number of mm (tenth of an inch) at or above it."""
    if settings.safe_z is not None:
        return settings
    header = copy.deepcopy(settings.header)
    header.setdefault("defaults", []).append("safe_z")
    if top > 0:
        header["safe_z_note"] = f"{DEFAULT_SAFE_Z[settings.units]:g} {settings.units} over the path's top"
    return replace(settings, safe_z=default_safe_z(top, settings.units), header=header)


def table_of_windows(windows, settings: GcodeSettings, batch: int = CHUNK_MOVES) -> MoveTable:
    """The printed moves (:func:`~toolpath.gcode.movetext.move_table`) of a plan made window by window
    (an iterable of lists of :class:`~toolpath.gcode.motion.Fragment`), formed ``batch`` moves at a time:
    the same table as ``move_table`` of the whole plan, without the whole plan or its floating-point
    temporaries (at 10⁷ moves: 26 bytes a G1 move are kept, 42 an arc).

    Every move's printed counts depend only on its own numbers, and whether it prints as no move (and
    is dropped) on the move before it: a batch is ``move_table`` of one Motion that starts at the end
    of the batch before. What ``move_table`` decides from the pieces as a whole is decided here: a
    joining line before a piece that does not start where the one before ended, the exact stop after
    each piece's last move (not after the path's), kept or dropped with its move."""
    s = settings.resolved()
    d = s.decimals
    parts = []                       # per batch: (kind, q rows after the first, ij, pq, stop)
    pending: list = []               # (Motion, stop) of the batch being gathered
    start = prev_end = None          # the batch's start; the end of the last move (exact)
    last_kept = False                # whether the path's last move so far prints (is not dropped)

    def flush():
        nonlocal start, last_kept
        ms = [m for m, _ in pending]
        arcs, splines = (any(getattr(m, a) is not None for m in ms) for a in ("center", "ctrl"))
        end = np.concatenate([m.end for m in ms])
        motion = Motion(start, np.concatenate([m.kind for m in ms]), end,
                        center=np.concatenate([_or_nan(m.center, len(m), 2) for m in ms]) if arcs else None,
                        ctrl=np.concatenate([_or_nan(m.ctrl, len(m), 4) for m in ms]) if splines else None)
        t = move_table([motion], s)
        q = quantize(np.vstack([start[None], end]), d)          # as move_table does: which moves drop
        keep = (q[1:] != q[:-1]).any(axis=1)
        if not parts:
            parts.append((None, t.q[:1], None, None, None))
        parts.append((t.kind, t.q[1:], t.ij, t.pq, np.concatenate([st for _, st in pending])[keep]))
        pending.clear()
        start, last_kept = end[-1], bool(keep[-1])

    size = 0
    for window in windows:
        for f in window:
            m, k = f.motion, len(f.motion)
            if start is None:
                start = prev_end = m.start
            if f.first and not np.array_equal(m.start, prev_end):
                # A piece that does not start where the path is: a joining line (move_table's).
                pending.append((Motion(m.start, np.array([LINE], np.int8), m.start[None]), np.zeros(1, bool)))
                size += 1
            if k:
                stop = np.zeros(k, bool)
                stop[-1] = f.last
                pending.append((m, stop))
                size += k
                prev_end = m.end[-1]
            elif f.first:
                prev_end = m.start
            if size >= batch:
                flush()
                size = 0
    if pending:
        flush()
    if start is None:
        raise ValueError("a program needs at least one piece")
    if not parts:
        parts.append((None, quantize(start[None], d), None, None, None))
    kind = np.concatenate([p[0] for p in parts[1:]] or [np.zeros(0, np.int8)])
    q = np.concatenate([p[1] for p in parts])
    stop = np.concatenate([p[4] for p in parts[1:]] or [np.zeros(0, bool)])
    if last_kept:
        stop[-1] = False                 # the path's own end is followed by a retract, not a dwell
    del parts[0]
    k = len(kind)
    none = np.broadcast_to(np.zeros(2, np.int64), (k, 2))   # no I J (P Q) words: zeros of no memory
    arcs = ((kind == CW) | (kind == CCW) | (kind == SPLINE)).any()
    ij = np.concatenate([p[2] for p in parts]) if arcs else none
    pq = np.concatenate([p[3] for p in parts]) if (kind == SPLINE).any() else none
    return MoveTable(kind, q, ij, pq, None, stop)


def _or_nan(a, k: int, width: int) -> np.ndarray:
    return a if a is not None else np.full((k, width), np.nan)


def _program(pieces: list[Motion] | MoveTable, settings: GcodeSettings):
    """(settings, dialect, head lines, Body, tail lines), every check done (nothing is written yet).
    ``pieces``: the motion plans, or their printed moves already (:func:`table_of_windows`)."""
    s = settings.resolved()
    dialect = get_dialect(s.dialect)
    check_motion_supported(s)
    t = pieces if isinstance(pieces, MoveTable) else move_table(pieces, s)
    top = float(t.q[:, 2].max()) * 10.0 ** -s.decimals
    s = with_default_safe_z(s, top)           # pieces given without their curve: the printed top
    if s.safe_z < top:
        raise UsageError(f"--safe-z {s.safe_z:g} lies below the path (which reaches Z {top:g}); the "
                         "rapid moves would cut")
    head = _header(s, dialect) + _preamble(s, dialect) + _user_lines(s.preamble)
    if s.spindle is not None:
        head.append(f"M3 S{exact_text(s.spindle, 0, dialect, '--spindle')}")
    p0 = format_counts(t.q[0], s.decimals)
    plunge = exact_text(s.plunge_feed, s.decimals, dialect, '--plunge-feed')
    head += [f"G0 Z{_num(s.safe_z, s)}", f"G0 X{p0[0]} Y{p0[1]}", f"G1 Z{p0[2]} F{plunge}"]
    timed = t.inv is not None
    if timed:
        head.append("G93")
    tail = ["G94"] if timed else []
    tail.append(f"G0 Z{_num(s.safe_z, s)}")
    if s.spindle is not None:
        tail.append("M5")
    tail += _user_lines(s.postamble)
    tail.append(dialect.program_end or dialect.comment_line("end of program"))
    body = Body(t, s, dialect)
    check_envelope(t, len(head), s)
    if s.line_numbers and dialect.max_line_number is not None:
        count = _code_lines(head, dialect) + body.line_count() + _code_lines(tail, dialect)
        if count > dialect.max_line_number:
            raise UsageError(f"--line-numbers: {count} lines exceed the {dialect.name} limit "
                             f"N{dialect.max_line_number}")
    return s, dialect, head, body, tail


def _is_code(lines, dialect: Dialect) -> np.ndarray:
    return ~np.strings.startswith(np.array(lines, dtype=np.str_), "(" if dialect.comment == "paren" else ";")


def _code_lines(lines: list[str], dialect: Dialect) -> int:
    return int(_is_code(lines, dialect).sum()) if lines else 0


def _numbered(lines: list[str], dialect: Dialect, before: int) -> tuple[list[str], int]:
    """``lines`` with N words on the code lines, numbered on from ``before``; and the new count."""
    arr = np.array(lines, dtype=np.str_)
    is_code = _is_code(arr, dialect)
    numbers = before + np.cumsum(is_code)
    prefix = np.strings.add(np.strings.add("N", numbers.astype(np.str_)), " ")
    return np.where(is_code, np.strings.add(prefix, arr), arr).tolist(), before + int(is_code.sum())


def _texts(program, chunk: int | None):
    """The texts of a checked program: the head, the path ``chunk`` moves at a time (None: at once),
    the tail, each made as it is asked for; their concatenation is the program. Each is fitted to the
    dialect's line limit as it is made (:func:`fit_line_limit`)."""
    s, dialect, head, body, tail = program
    step = max(1, len(body)) if chunk is None else int(chunk)
    if step < 1:
        raise ValueError(f"chunk must be a positive number of moves, got {chunk}")
    path = (body.text(a, a + step) for a in range(0, len(body), step))
    lines = numbers = 0
    for text in itertools.chain(["\n".join(head) + "\n"], path, ["\n".join(tail) + "\n"]):
        if s.line_numbers:
            numbered, numbers = _numbered(text.rstrip("\n").split("\n"), dialect, numbers)
            text = "\n".join(numbered) + "\n"
        yield fit_line_limit(text, dialect, lines)
        lines += text.count("\n")


def fit_line_limit(text: str, dialect: Dialect, first_line: int = 0) -> str:
    """``text`` within the dialect's line limit, or UsageError naming the first line that cannot be
    (``text`` begins at program line ``first_line + 1``).

    Grbl (``LINE_BUFFER_SIZE`` 80) keeps at most 79 characters of a block after dropping spaces and
    comments, and flags a longer block as an error (line overflow); senders count the raw line. A
    longer line loses its spaces (a G-code word needs none); a block still longer is refused.
    """
    limit = dialect.max_line
    if limit is None:
        return text
    lines = text.split("\n")
    if max(map(len, lines)) < limit:
        return text
    comment = "(" if dialect.comment == "paren" else ";"
    for n, line in enumerate(lines):
        if len(line) < limit:
            continue
        if not line.startswith(comment):
            line = lines[n] = line.replace(" ", "")
        block = re.sub(r"\([^)]*\)", "", line.split(";", 1)[0])
        if len(line) > limit or len(block) > limit - 1:
            raise UsageError(f"program line {first_line + n + 1} has {len(block)} characters even without spaces, "
                             f"more than the {limit - 1} a {dialect.name} block can hold "
                             f"({line[:40]}...); use fewer --decimals, no --line-numbers or a shorter "
                             "--preamble/--postamble line")
    return "\n".join(lines)


def render(pieces: list[Motion], settings: GcodeSettings) -> str:
    """The whole program as one text (every check done before anything is returned)."""
    return "".join(_texts(_program(pieces, settings), None))


def write_program(stream, pieces: list[Motion], settings: GcodeSettings, chunk: int = CHUNK_MOVES) -> None:
    """Write the program to ``stream`` ``chunk`` moves at a time: the same bytes as :func:`render`, with
    at most one chunk's text in memory. Nothing is written unless every check passes: where the dialect
    limits the length of a line (Grbl) the texts are made once to check them, then again to write."""
    program = _program(pieces, settings)
    if program[1].max_line is not None:
        for _ in _texts(program, chunk):
            pass
    for text in _texts(program, chunk):
        stream.write(text)
