"""The path's moves as printed: a table of integer counts (ends, I J, P Q), and its G-code text.

The moves of all pieces are formatted together, column by column, so writing is bulk string work in numpy
rather than one f-string per move (:mod:`toolpath.gcode.bulk`); :class:`Body` does it for a chunk of
moves at a time, so that the whole program's text need never exist at once. Arc centres are recomputed
from the *printed* endpoints: the centre is projected onto the bisector of the rounded start and end, and
of the four roundings of I, J the one with the smallest radius mismatch is kept; a mismatch beyond
:data:`~toolpath.gcode.settings.ARC_RADIUS_TOL` is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toolpath.errors import UsageError
from toolpath.gcode import bulk
from toolpath.gcode.dialects import Dialect
from toolpath.gcode.motion import CCW, CW, DWELL, LINE, SPLINE, Motion, printed_centres
from toolpath.gcode.numfmt import MAX_DECIMALS, REL_ERROR, exact_decimals, format_counts, integer_digits, quantize
from toolpath.gcode.settings import ARC_RADIUS_TOL, MIN_ARC_RADIUS, GcodeSettings

__all__ = ["Body", "MoveTable", "exact_text", "move_table", "printable_decimals"]


@dataclass
class MoveTable:
    """The path's moves as printed: integer counts of 10^-decimals."""

    kind: np.ndarray
    q: np.ndarray          # (k+1, 3) printed points as integer counts (row 0: the path's start)
    ij: np.ndarray         # (k, 2) counts
    pq: np.ndarray         # (k, 2) counts
    inv: np.ndarray | None
    stop: np.ndarray       # (k,) exact stop at the end of this move (a corner between pieces)
    t_end: np.ndarray | None = None   # (k,) timed moves: the time each one ends at (for messages)


def _concat(pieces: list[Motion]):
    """The pieces' moves one after the other (arrays that no piece has are None: no memory for them)."""
    timed = any(p.inverse_feed is not None for p in pieces)
    arcs = any(p.center is not None for p in pieces)
    splines = any(p.ctrl is not None for p in pieces)
    kinds, ends, centres, ctrls, invs, stops, tends = [], [], [], [], [], [], []

    def extras(k, centre=None, ctrl=None, inv=None, t_end=None):
        if arcs:
            centres.append(centre if centre is not None else np.full((k, 2), np.nan))
        if splines:
            ctrls.append(ctrl if ctrl is not None else np.full((k, 4), np.nan))
        if timed:
            invs.append(inv if inv is not None else np.full(k, np.nan))
            tends.append(t_end if t_end is not None else np.full(k, np.nan))

    prev_end = None
    for p in pieces:
        k = len(p)
        if prev_end is not None and not np.array_equal(p.start, prev_end):
            kinds.append(np.array([LINE], np.int8))          # join pieces that do not meet exactly
            ends.append(p.start[None])
            extras(1)
            stops.append(np.zeros(1, bool))
        kinds.append(p.kind)
        ends.append(p.end)
        extras(k, p.center, p.ctrl, p.inverse_feed, p.t_end)
        stop = np.zeros(k, bool)
        if k:
            stop[-1] = True
        stops.append(stop)
        prev_end = p.end[-1] if k else p.start
    stop = np.concatenate(stops)
    stop[-1:] = False                                        # the path's own end is followed by a retract
    return (pieces[0].start, np.concatenate(kinds), np.concatenate(ends),
            np.concatenate(centres) if arcs else None, np.concatenate(ctrls) if splines else None,
            np.concatenate(invs) if timed else None, stop, np.concatenate(tends) if timed else None)


def move_table(pieces: list[Motion], s: GcodeSettings) -> MoveTable:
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
        kind, end, stop = kind[keep], end[keep], stop_shift[keep]
        centre, ctrl, inv = (None if a is None else a[keep] for a in (centre, ctrl, inv))
        q = np.vstack([q[:1], q[1:][keep]])
    k = len(kind)
    if ((kind == LINE) | (kind == DWELL)).all():             # no I J P Q words: zeros of no memory
        none = np.broadcast_to(np.zeros(2, np.int64), (k, 2))
        return MoveTable(kind, q, none, none, inv, stop, t_end)
    ij = np.zeros((k, 2), np.int64)
    pq = np.zeros((k, 2), np.int64)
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
    return MoveTable(kind, q, ij, pq, inv, stop, t_end)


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

class Body:
    """The path's lines (each ending in a newline), built column-wise for moves ``a..b`` at a time.

    Everything that could refuse the program (feeds, inverse times and dwells that cannot be printed
    within their precision) is decided on construction, for all moves: the first chunk is written only
    once every check passed. The chunks' texts, one after the other, are the text of all moves at once
    (each line depends only on its move and the move before it)."""

    def __init__(self, t: MoveTable, s: GcodeSettings, dialect: Dialect):
        self.t, self.s, self.dialect = t, s, dialect
        d = s.decimals
        dwell = t.kind == DWELL
        self.feed_decimals = self.dwell_decimals = None
        if t.inv is not None:
            move = ~dwell
            if move.any():
                fd = printable_decimals(t.inv[move], max(d, 4), dialect, lambda i: _timed_move(t, move, i))
                self.feed_decimals = _spread(fd, move)
            if dwell.any():
                seconds = 60.0 / t.inv[dwell]
                pd = printable_decimals(seconds, 0, dialect, lambda i: _timed_move(t, dwell, i, "hold"),
                                        absolute=1e-6)
                self.dwell_decimals = _spread(pd, dwell)
        else:
            self.feed_decimals = printable_decimals([s.feed], d, dialect, lambda i: "--feed")[0]

    def __len__(self) -> int:
        return len(self.t.kind)

    def line_count(self) -> int:
        """Lines of the whole body: one per move, and a dwell after every exact stop."""
        return len(self) + (int(self.t.stop.sum()) if self.dialect.exact_stop else 0)

    def text(self, a: int = 0, b: int | None = None) -> str:
        """The lines of moves ``a`` to ``b − 1`` (all by default)."""
        t, d, dialect = self.t, self.s.decimals, self.dialect
        b = len(self) if b is None else min(b, len(self))
        if a >= b:
            return ""
        kind = t.kind[a:b]
        prev, cur = t.q[a:b], t.q[a + 1:b + 1]
        changed = cur != prev
        curve_move = (kind == CW) | (kind == CCW) | (kind == SPLINE)
        dwell = kind == DWELL
        # G word: arcs and splines always name theirs; G1 only where the motion mode changes (if modal).
        code = np.select([kind == CW, kind == CCW, kind == SPLINE, dwell], [1, 2, 3, 5], 4)
        if dialect.modal_motion:
            after_other = np.concatenate([[a == 0 or t.kind[a - 1] != LINE], kind[:-1] != LINE])
            code = np.where((kind == LINE) & ~after_other, 0, code)
        blocks = [bulk.text_block(["", "G2 ", "G3 ", "G5 ", "G1 ", "G4 "], code),
                  bulk.word_block("X", cur[:, 0], d, changed[:, 0] | curve_move),
                  bulk.word_block("Y", cur[:, 1], d, changed[:, 1] | curve_move),
                  bulk.word_block("Z", cur[:, 2], d, changed[:, 2])]
        if curve_move.any():
            spline = kind == SPLINE
            blocks += [bulk.word_block("I", t.ij[a:b, 0], d, curve_move),
                       bulk.word_block("J", t.ij[a:b, 1], d, curve_move),
                       bulk.word_block("P", t.pq[a:b, 0], d, spline),
                       bulk.word_block("Q", t.pq[a:b, 1], d, spline)]
        if t.inv is not None:
            inv = t.inv[a:b]
            if self.feed_decimals is not None:
                blocks.append(bulk.varying_block("F", inv, self.feed_decimals[a:b], ~dwell))
            if self.dwell_decimals is not None:
                blocks.append(bulk.varying_block("P", 60.0 / np.where(dwell, inv, 1.0),
                                                 self.dwell_decimals[a:b], dwell))
        else:
            first = np.zeros(b - a, bool)
            first[0] = a == 0
            blocks.append(bulk.varying_block("F", np.full(b - a, self.s.feed),
                                             np.full(b - a, self.feed_decimals), first))
        if dialect.exact_stop and t.stop[a:b].any():
            # A zero dwell after the move into a corner: every controller stops exactly there (LinuxCNC
            # has no G9; a dwell drains the motion queue in LinuxCNC, Grbl and Marlin alike).
            blocks.append(bulk.text_block(["", "\nG4 P0"], t.stop[a:b].astype(np.intp)))
        return bulk.join_blocks(blocks)


def _spread(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.zeros(len(mask), np.int64)
    out[mask] = values
    return out


def _timed_move(t: MoveTable, mask: np.ndarray, i: int, what: str = "move") -> str:
    j = int(np.flatnonzero(mask)[i])
    when = f" ending at t = {t.t_end[j]:.9g} s" if t.t_end is not None and np.isfinite(t.t_end[j]) else ""
    return f"the G93 {what} {j + 1}{when} ({60.0 / t.inv[j]:.6g} s)"


def printable_decimals(values, min_decimals: int, dialect: Dialect, name, absolute: float | None = None):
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


def exact_text(value: float, min_decimals: int, dialect: Dialect, option: str) -> str:
    d = int(printable_decimals([value], min_decimals, dialect, lambda i: option)[0])
    return str(format_counts(np.rint(np.array([value]) * 10.0 ** d).astype(np.int64), d)[0])
