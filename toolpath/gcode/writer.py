"""A complete G-code program from motion plans: header, preamble, safe start, path, retract, end.

Every number is printed by :mod:`toolpath.gcode.numfmt` (fixed decimals, no exponent, no ``-0``). The
moves of all pieces are formatted together, column by column, so writing is bulk string work in numpy
rather than one f-string per move. Arc centres are recomputed from the *printed* endpoints: the centre is
projected onto the bisector of the rounded start and end, and of the four roundings of I, J the one with
the smallest radius mismatch is kept; a mismatch beyond :data:`ARC_RADIUS_TOL` is refused.
"""

from __future__ import annotations

import copy
import re
import textwrap
from dataclasses import dataclass, field, replace

import numpy as np

from toolpath.errors import NotCertifiedError, UsageError
from toolpath.gcode import bulk
from toolpath.gcode.dialects import Dialect, get_dialect
from toolpath.gcode.motion import CCW, CW, DWELL, LINE, SPLINE, Motion, printed_centres
from toolpath.gcode.numfmt import (MAX_DECIMALS, REL_ERROR, exact_decimals, format_counts,  # noqa: F401
                                    format_values, integer_digits, quantize)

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
            s.safe_z = DEFAULT_SAFE_Z[s.units]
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


# --- the moves ----------------------------------------------------------------------------------------

@dataclass
class _Table:
    kind: np.ndarray
    q: np.ndarray          # (k+1, 3) printed points as integer counts (row 0: the path's start)
    ij: np.ndarray         # (k, 2) counts
    pq: np.ndarray         # (k, 2) counts
    inv: np.ndarray | None
    stop: np.ndarray       # (k,) exact stop at the end of this move (a corner between pieces)
    t_end: np.ndarray | None = None   # (k,) timed moves: the time each one ends at (for messages)


def _concat(pieces: list[Motion]):
    kinds, ends, centres, ctrls, invs, stops, tends = [], [], [], [], [], [], []
    timed = any(p.inverse_feed is not None for p in pieces)
    prev_end = None
    for p in pieces:
        k = len(p)
        if prev_end is not None and not np.array_equal(p.start, prev_end):
            kinds.append(np.array([LINE], np.int8))          # join pieces that do not meet exactly
            ends.append(p.start[None])
            centres.append(np.full((1, 2), np.nan))
            ctrls.append(np.full((1, 4), np.nan))
            invs.append(np.full(1, np.nan))
            tends.append(np.full(1, np.nan))
            stops.append(np.zeros(1, bool))
        kinds.append(p.kind)
        ends.append(p.end)
        centres.append(p.center if p.center is not None else np.full((k, 2), np.nan))
        ctrls.append(p.ctrl if p.ctrl is not None else np.full((k, 4), np.nan))
        invs.append(p.inverse_feed if p.inverse_feed is not None else np.full(k, np.nan))
        tends.append(p.t_end if p.t_end is not None else np.full(k, np.nan))
        stop = np.zeros(k, bool)
        if k:
            stop[-1] = True
        stops.append(stop)
        prev_end = p.end[-1] if k else p.start
    stop = np.concatenate(stops)
    stop[-1:] = False                                        # the path's own end is followed by a retract
    return (pieces[0].start, np.concatenate(kinds), np.concatenate(ends), np.concatenate(centres),
            np.concatenate(ctrls), np.concatenate(invs) if timed else None, stop,
            np.concatenate(tends) if timed else None)


def _table(pieces: list[Motion], s: GcodeSettings) -> _Table:
    start, kind, end, centre, ctrl, inv, stop, t_end = _concat(pieces)
    d = s.decimals
    unit = 10.0 ** -d
    q = quantize(np.vstack([start[None], end]), d)
    keep = (q[1:] != q[:-1]).any(axis=1)
    if inv is not None:
        # A timed move that prints as no move is a hold: it keeps its duration as a dwell (G4 P seconds),
        # so the program still takes the keyframes' time span.
        kind = np.where(keep, kind, DWELL).astype(np.int8)
        keep = np.ones(len(kind), bool)
    if not keep.all():
        # A move that prints as no move at all is dropped (an arc would become a full circle).
        stop_shift = stop.copy()
        kind, end, centre, ctrl, stop = kind[keep], end[keep], centre[keep], ctrl[keep], stop_shift[keep]
        inv = None if inv is None else inv[keep]
        q = np.vstack([q[:1], q[1:][keep]])
    k = len(kind)
    ij = np.zeros((k, 2), np.int64)
    pq = np.zeros((k, 2), np.int64)
    if ((kind == LINE) | (kind == DWELL)).all():
        return _Table(kind, q, ij, pq, inv, stop, t_end)
    S = q[:-1].astype(float) * unit
    E = q[1:].astype(float) * unit
    arc = (kind == CW) | (kind == CCW)
    if arc.any():
        ij[arc] = _arc_offsets(S[arc, :2], E[arc, :2], centre[arc], s)
    spl = kind == SPLINE
    if spl.any():
        if (q[1:][spl, 2] != q[:-1][spl, 2]).any():
            raise UsageError("--splines needs a path at constant Z (G5 has no Z word)")
        ij[spl] = quantize(ctrl[spl, :2] - S[spl, :2], d)
        pq[spl] = quantize(ctrl[spl, 2:] - E[spl, :2], d)
    return _Table(kind, q, ij, pq, inv, stop, t_end)


def _arc_offsets(S, E, C, s: GcodeSettings) -> np.ndarray:
    d = s.decimals
    chosen, mismatch, r_start = printed_centres(S, E, C, d)
    worst = float(mismatch.max())
    if worst > ARC_RADIUS_TOL[s.units]:
        raise UsageError(f"with {d} decimals an arc's start and end radius differ by {worst:.3g} "
                         f"{s.units} (more than {ARC_RADIUS_TOL[s.units]} allowed); use more --decimals")
    if float(r_start.min()) < MIN_ARC_RADIUS[s.units] * 0.5:
        raise UsageError("an arc's radius is too small to print at this precision; use more --decimals")
    return chosen


# --- text ---------------------------------------------------------------------------------------------

def _body(t: _Table, s: GcodeSettings, dialect: Dialect) -> str:
    """The path's lines as one text (each ending in a newline), built column-wise (:mod:`bulk`)."""
    d = s.decimals
    k = len(t.kind)
    if k == 0:
        return ""
    prev, cur = t.q[:-1], t.q[1:]
    changed = cur != prev
    curve_move = (t.kind == CW) | (t.kind == CCW) | (t.kind == SPLINE)
    dwell = t.kind == DWELL
    # G word: arcs and splines always name theirs; G1 only where the motion mode changes (if modal).
    code = np.select([t.kind == CW, t.kind == CCW, t.kind == SPLINE, dwell], [1, 2, 3, 5], 4)
    if dialect.modal_motion:
        after_other = np.concatenate([[True], t.kind[:-1] != LINE])
        code = np.where((t.kind == LINE) & ~after_other, 0, code)
    blocks = [bulk.text_block(["", "G2 ", "G3 ", "G5 ", "G1 ", "G4 "], code),
              bulk.word_block("X", cur[:, 0], d, changed[:, 0] | curve_move),
              bulk.word_block("Y", cur[:, 1], d, changed[:, 1] | curve_move),
              bulk.word_block("Z", cur[:, 2], d, changed[:, 2])]
    if curve_move.any():
        spline = t.kind == SPLINE
        blocks += [bulk.word_block("I", t.ij[:, 0], d, curve_move),
                   bulk.word_block("J", t.ij[:, 1], d, curve_move),
                   bulk.word_block("P", t.pq[:, 0], d, spline),
                   bulk.word_block("Q", t.pq[:, 1], d, spline)]
    if t.inv is not None:
        move = ~dwell
        if move.any():
            fd = _exact_decimals(t.inv[move], max(d, 4), dialect, lambda i: _timed_move(t, move, i))
            blocks.append(bulk.varying_block("F", t.inv, _spread(fd, move), move))
        if dwell.any():
            seconds = 60.0 / t.inv[dwell]
            pd = _exact_decimals(seconds, 0, dialect, lambda i: _timed_move(t, dwell, i, "hold"),
                                 absolute=1e-6)
            blocks.append(bulk.varying_block("P", 60.0 / np.where(dwell, t.inv, 1.0),
                                             _spread(pd, dwell), dwell))
    else:
        first = np.zeros(k, bool)
        first[0] = True
        fd = _exact_decimals([s.feed], d, dialect, lambda i: "--feed")[0]
        blocks.append(bulk.varying_block("F", np.full(k, s.feed), np.full(k, fd), first))
    if dialect.exact_stop and t.stop.any():
        # A zero dwell after the move into a corner: every controller stops exactly there (LinuxCNC has
        # no G9; a dwell drains the motion queue in LinuxCNC, Grbl and Marlin alike).
        blocks.append(bulk.text_block(["", "\nG4 P0"], t.stop.astype(np.intp)))
    return bulk.join_blocks(blocks)


def _spread(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.zeros(len(mask), np.int64)
    out[mask] = values
    return out


def _timed_move(t: _Table, mask: np.ndarray, i: int, what: str = "move") -> str:
    j = int(np.flatnonzero(mask)[i])
    when = f" ending at t = {t.t_end[j]:.9g} s" if t.t_end is not None and np.isfinite(t.t_end[j]) else ""
    return f"the G93 {what} {j + 1}{when} ({60.0 / t.inv[j]:.6g} s)"


def _exact_decimals(values, min_decimals: int, dialect: Dialect, name, absolute: float | None = None):
    """Decimals printing each of ``values`` (feeds, inverse times, dwells) within :data:`REL_ERROR` of
    itself (or within ``absolute``, if given, where that is looser), at least ``min_decimals`` where the
    dialect has room; UsageError naming ``name(i)`` for a value that cannot be printed so.

    Grbl reads at most 8 digits of a number (``MAX_INT_DIGITS`` in its read_float, leading zeros
    included) and drops the rest: there the needed digits must fit in 8.
    """
    v = np.abs(np.asarray(values, dtype=float))
    need = exact_decimals(v, 0)
    if absolute is not None:
        need = np.minimum(need, exact_decimals(absolute / REL_ERROR * np.ones_like(v), 0))
    whole = integer_digits(v)
    room = (dialect.max_digits - whole) if dialect.max_digits else np.full(len(v), MAX_DECIMALS)
    room = np.minimum(room, MAX_DECIMALS)
    small = need > room
    big = np.rint(v * 10.0 ** np.minimum(need, MAX_DECIMALS)) >= 2.0 ** 52
    bad = small | big
    if bad.any():
        i = int(bad.argmax())
        if big[i]:
            why = "is too large to print"
        elif dialect.max_digits and need[i] + whole[i] > dialect.max_digits:
            why = (f"needs {need[i] + whole[i]} digits to print within {REL_ERROR:g} of itself, and "
                   f"{dialect.name} reads at most {dialect.max_digits} digits of a number")
        else:
            why = (f"needs more than {MAX_DECIMALS} decimals to print within {REL_ERROR:g} of itself "
                   "(it would print as 0 or lose its precision)")
        raise UsageError(f"{name(i)}: {v[i]:.6g} {why}")
    return np.maximum(need, np.minimum(min_decimals, room))


def _exact_text(value: float, min_decimals: int, dialect: Dialect, option: str) -> str:
    d = int(_exact_decimals([value], min_decimals, dialect, lambda i: option)[0])
    return str(format_counts(np.rint(np.array([value]) * 10.0 ** d).astype(np.int64), d)[0])


def _num(v: float, s: GcodeSettings) -> str:
    return str(format_values(np.array([v]), s.decimals)[0])


def _header(s: GcodeSettings, dialect: Dialect) -> list[str]:
    h = s.header
    from toolpath import __version__
    defaults = set(h.get("defaults", []))
    tag = lambda name: " (default)" if name in defaults else ""  # noqa: E731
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
    import copy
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


def program_parts(pieces: list[Motion], settings: GcodeSettings):
    """(head lines, path text, tail lines, table): the program around and including the path."""
    s = settings
    dialect = get_dialect(s.dialect)
    check_motion_supported(s)
    t = _table(pieces, s)
    top = float(t.q[:, 2].max()) * 10.0 ** -s.decimals
    if s.safe_z < top:
        raise UsageError(f"--safe-z {s.safe_z:g} lies below the path (which reaches Z {top:g}); the "
                         "rapid moves would cut")
    head = _header(s, dialect) + _preamble(s, dialect) + _user_lines(s.preamble)
    if s.spindle is not None:
        head.append(f"M3 S{_exact_text(s.spindle, 0, dialect, '--spindle')}")
    p0 = format_counts(t.q[0], s.decimals)
    plunge = _exact_text(s.plunge_feed, s.decimals, dialect, '--plunge-feed')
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
    return head, _body(t, s, dialect), tail, t


def _numbered(lines: list[str], dialect: Dialect) -> list[str]:
    comment = "(" if dialect.comment == "paren" else ";"
    arr = np.array(lines, dtype=np.str_)
    is_code = ~np.strings.startswith(arr, comment)
    count = int(is_code.sum())
    if dialect.max_line_number is not None and count > dialect.max_line_number:
        raise UsageError(f"--line-numbers: {count} lines exceed the {dialect.name} limit "
                         f"N{dialect.max_line_number}")
    numbers = np.cumsum(is_code)
    prefix = np.strings.add(np.strings.add("N", numbers.astype(np.str_)), " ")
    return np.where(is_code, np.strings.add(prefix, arr), arr).tolist()


_AXES = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


def _arc_extremes(S, E, C, ccw):
    """(k, 4, 3) points and (k, 4) fractions: where each arc S → E about C crosses the angles 0, π/2, π,
    3π/2 (its extremes in X and Y), at the larger of its two radii; the end E (fraction 1) elsewhere.

    The controller runs the radius from |S − C| to |E − C| (LinuxCNC), or the start radius then a step
    (Grbl): every point lies within the larger radius of C, so the point at that radius on the crossing
    direction bounds the coordinate (a sound check; it may exceed the true extreme by the radius
    mismatch, at most 0.0005 mm). Z is linear in the angle: its extremes are the ends.
    """
    a0 = np.arctan2(S[:, 1] - C[:, 1], S[:, 0] - C[:, 0])
    a1 = np.arctan2(E[:, 1] - C[:, 1], E[:, 0] - C[:, 0])
    sign = np.where(ccw, 1.0, -1.0)
    sweep = ((a1 - a0) * sign) % (2 * np.pi)
    sweep = np.where(sweep == 0, 2 * np.pi, sweep)          # as a controller reads equal angles
    rr = np.maximum(np.hypot(*(S[:, :2] - C).T), np.hypot(*(E[:, :2] - C).T))
    theta = ((np.arange(4) * (np.pi / 2))[None] - a0[:, None]) * sign[:, None] % (2 * np.pi)
    inside = theta < sweep[:, None]
    lam = np.where(inside, theta / sweep[:, None], 1.0)
    xy = C[:, None] + rr[:, None, None] * _AXES[None]
    z = S[:, 2:3] + (E[:, 2:3] - S[:, 2:3]) * lam
    pts = np.where(inside[:, :, None], np.concatenate([xy, z[:, :, None]], axis=2), E[:, None])
    return pts, lam


def _bezier_extremes(B):
    """(k, 4, 2) points and (k, 4) parameters: the cubic Béziers ``B`` (k, 4, 2) where dX/du or dY/du
    vanish inside (0, 1) (the roots of the derivative's quadratic, two per axis); the end elsewhere."""
    d0, d1, d2 = B[:, 1] - B[:, 0], B[:, 2] - B[:, 1], B[:, 3] - B[:, 2]    # B'(u)/3 in Bernstein form
    a, b, c = d0 - 2 * d1 + d2, 2 * (d1 - d0), d0                          # a u² + b u + c, per axis
    disc = b * b - 4 * a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        # q = -(b + sign(b)√disc)/2; roots q/a and c/q (no cancellation); a = 0: the linear root -c/b.
        q = -0.5 * (b + np.where(b >= 0, 1.0, -1.0) * sq)
        r1 = np.where(a != 0, q / a, -c / b)
        r2 = np.where(q != 0, c / q, np.nan)
    roots = np.concatenate([r1, r2], axis=1)                                # (k, 4): x, y, x, y
    ok = np.isfinite(roots) & (roots > 0) & (roots < 1) & np.tile(disc >= 0, 2)
    u = np.where(ok, roots, 1.0)[:, :, None]
    P = ((1 - u) ** 3 * B[:, None, 0] + 3 * (1 - u) ** 2 * u * B[:, None, 1]
         + 3 * (1 - u) * u ** 2 * B[:, None, 2] + u ** 3 * B[:, None, 3])
    return P, u[:, :, 0]


def check_envelope(pieces_table: _Table, first_path: int, s: GcodeSettings) -> None:
    """Refuse a program whose moves leave ``s.envelope`` (NotCertifiedError names the first point).

    The travel is a box, hence convex: a straight move stays inside when its ends do, so lines are
    checked at their printed end points only; arcs and G5 curves at their exact extremes in X and Y
    (:func:`_arc_extremes`, :func:`_bezier_extremes`) besides their ends (Z is linear along an arc and
    constant along a G5).
    """
    if s.envelope is None:
        return
    t = pieces_table
    unit = 10.0 ** -s.decimals
    lo = np.array([b[0] for b in s.envelope], float)
    hi = np.array([b[1] for b in s.envelope], float)
    dims = len(lo)

    def outside(pts):                       # (..., 3) → (...,) bool
        return ((pts[..., :dims] < lo - 1e-12) | (pts[..., :dims] > hi + 1e-12)).any(axis=-1)

    P = t.q.astype(float) * unit
    k = len(t.kind)
    S, E = P[:-1], P[1:]
    # Candidates in program order: rapid to safe Z, plunge, path moves 1..k, final retract.
    start = P[0]
    rapid = np.array([[start[0], start[1], s.safe_z], start])
    bad_move = outside(E)
    first_point = E.copy()
    curved = np.flatnonzero((t.kind == CW) | (t.kind == CCW) | (t.kind == SPLINE))
    if len(curved):
        # Each curved move's extremes, exactly, as up to 4 candidate points (the end stands in for none).
        arc = t.kind[curved] != SPLINE
        pts = np.repeat(E[curved][:, None], 4, axis=1)
        lam = np.ones((len(curved), 4))
        ia = curved[arc]
        if len(ia):
            pts[arc], lam[arc] = _arc_extremes(S[ia], E[ia], S[ia, :2] + t.ij[ia] * unit, t.kind[ia] == CCW)
        isp = curved[~arc]
        if len(isp):
            b0, b3 = S[isp, :2], E[isp, :2]
            B = np.stack([b0, b0 + t.ij[isp] * unit, b3 + t.pq[isp] * unit, b3], axis=1)
            pts[~arc, :, :2], lam[~arc] = _bezier_extremes(B)
        order = np.argsort(lam, axis=1, kind="stable")      # first candidate along the move first
        pts = np.take_along_axis(pts, order[:, :, None], axis=1)
        out = outside(pts)
        hit = out.any(axis=1)
        bad_move[curved[hit]] = True
        first_point[curved[hit]] = pts[hit, out[hit].argmax(axis=1)]
    retract = np.array([E[-1, 0], E[-1, 1], s.safe_z]) if k else rapid[0]
    if outside(rapid).any():
        p, where = rapid[int(outside(rapid).argmax())], "the start's rapid or plunge"
    elif bad_move.any():
        j = int(bad_move.argmax())
        p, where = first_point[j], f"path move {j + 1} (about program line {first_path + j + 1})"
    elif outside(retract):
        p, where = retract, "the final retract"
    else:
        return
    box = ", ".join(f"{a}∈[{lo[i]:g}, {hi[i]:g}]" for i, a in enumerate("xyz"[:dims]))
    raise NotCertifiedError(f"the program leaves the --envelope ({box}) at X{p[0]:.{s.decimals}f} "
                            f"Y{p[1]:.{s.decimals}f} Z{p[2]:.{s.decimals}f}, on {where}")


def fit_line_limit(text: str, dialect: Dialect) -> str:
    """``text`` within the dialect's line limit, or UsageError naming the first line that cannot be.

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
            raise UsageError(f"program line {n + 1} has {len(block)} characters even without spaces, "
                             f"more than the {limit - 1} a {dialect.name} block can hold "
                             f"({line[:40]}...); use fewer --decimals, no --line-numbers or a shorter "
                             "--preamble/--postamble line")
    return "\n".join(lines)


def render(pieces: list[Motion], settings: GcodeSettings) -> str:
    """The whole program as text (checked against the envelope before anything is returned)."""
    s = settings.resolved()
    dialect = get_dialect(s.dialect)
    head, body, tail, table = program_parts(pieces, s)
    check_envelope(table, len(head), s)
    text = "\n".join(head) + "\n" + body + "\n".join(tail) + "\n"
    if s.line_numbers:
        text = "\n".join(_numbered(text.rstrip("\n").split("\n"), dialect)) + "\n"
    return fit_line_limit(text, dialect)


def write_program(stream, pieces: list[Motion], settings: GcodeSettings) -> None:
    stream.write(render(pieces, settings))
