"""G5 cubic splines as the controllers run them: the moves each one's planner actually gets.

A G5 is the cubic Bézier from the current point P0 over the control points C1 = P0 + (I, J) and
C2 = P3 + (P, Q) to the end P3. No controller plans the curve itself:

- **LinuxCNC 2.9** (emccanon.cc ``NURBS_FEED``, ``biarc``, ``arc``): the curve, a NURBS of order 4 with
  four control points (a Bézier), is cut at 16 equal steps of its parameter; each piece becomes a biarc
  (two tangent G2/G3 arcs, or a line where an arc would be straight) between the piece's end points and
  their unit tangents, with equal tangent lengths (r = 1). Those arcs then go to the trajectory planner
  like any other (:mod:`toolpath.motion.linuxcnc`). A piece whose biarc has no solution is taken as a line
  here (LinuxCNC drops it; the next piece starts where the tool is).
- **Marlin 2.1** (planner_bezier.cpp ``cubic_b_spline``): the parameter t advances by a step that starts at
  0.1 and is halved while the curve's midpoint over the step is more than 0.1 mm (sum of the |dx|, |dy|)
  from the chord's midpoint, down to 0.002, or doubled while it is not, up to 0.2; each step is a line.
  Each line goes to the planner with the step in t as its length (``buffer_line``'s ``millimeters``), so
  Marlin plans the parameter, not the path: the feed F becomes F per unit of t, the tool runs at about
  F |B'(t)| (|B'| ~ the curve's length; capped by the axes' rates) and the planner's accelerations shrink
  by the same ratio. The pieces carry that length as their ``hint`` (:func:`toolpath.motion.grbl.blocks`
  plans them in it). Marlin's users report exactly this: G5 runs far faster than its F, fastest mid-curve.
- **Grbl 1.1** has no G5 (error 20); a ``generic`` profile's controller is unknown: refused.
"""

from __future__ import annotations

import numpy as np

from toolpath.errors import InputError
from toolpath.motion import program as prog

__all__ = ["expand", "bezier", "linuxcnc_pieces", "marlin_pieces"]

LINUXCNC_STEPS = 16                   # NURBS_FEED: div = 4 x (number of control points)
MARLIN_MIN_STEP, MARLIN_MAX_STEP, MARLIN_SIGMA = 0.002, 0.1, 0.1


def bezier(p, t):
    """Points (k, 2) of the cubic Bézier with control points ``p`` (4, 2) at parameters ``t`` (k,)."""
    t = np.asarray(t, dtype=float)[:, None]
    s = 1.0 - t
    return s ** 3 * p[0] + 3 * s * s * t * p[1] + 3 * s * t * t * p[2] + t ** 3 * p[3]


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def linuxcnc_pieces(p) -> list[tuple]:
    """LinuxCNC's moves for one G5 with control points ``p`` (4, 2): (kind, end xy, centre xy) each."""
    u = np.arange(LINUXCNC_STEPS + 1) / LINUXCNC_STEPS
    pts = bezier(p, u)
    du = 1e-5                          # nurbs_tangent: a central difference, one-sided at the ends
    tan = _unit(bezier(p, np.minimum(u + du, 1.0)) - bezier(p, np.maximum(u - du, 0.0)))
    out = []
    for k in range(LINUXCNC_STEPS):
        p0, p4, ts, te = pts[k], pts[k + 1], tan[k], tan[k + 1]
        v = p0 - p4
        c = v @ v
        b = 2 * (v @ (ts + te))
        a = 2 * (ts @ te - 1)
        disc = b * b - 4 * a * c
        if c == 0:
            continue
        if abs(a) < 1e-15 or disc < 0:
            out.append((prog.LINE, p4, None))
            continue
        beta1, beta2 = (-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)
        if beta1 > 0 and beta2 > 0:
            out.append((prog.LINE, p4, None))
            continue
        beta = max(beta1, beta2)
        p1, p3 = p0 + beta * ts, p4 - beta * te
        p2 = 0.5 * (p1 + p3)           # (p1 beta + p3 alpha) / (alpha + beta) with alpha = beta
        out.append(_arc(p0, p2, ts))
        out.append(_arc(p2, p4, _unit(p3 - p2)))
    return out


def _arc(p0, p1, d):
    """emccanon's ``arc``: from p0 to p1 leaving along d; a line when the arc would be straight."""
    x, y = p1 - p0
    den = 2 * (y * d[0] - x * d[1])
    if abs(den) <= 1e-6:
        return (prog.LINE, p1, None)
    r = -(x * x + y * y) / den
    centre = p0 + np.array([d[1] * r, -d[0] * r])
    return (prog.CCW if r < 0 else prog.CW, p1, centre)


def marlin_pieces(p) -> list[tuple]:
    """Marlin's lines for one G5: (end xy, step in t) each (see the module docstring)."""
    def at(t):
        return bezier(p, [t])[0]
    out = []
    t, step, here = 0.0, MARLIN_MAX_STEP, p[0]
    while t < 1.0:
        new_t = min(t + step, 1.0)
        new = at(new_t)
        reduced = False
        while new_t - t >= MARLIN_MIN_STEP:
            mid_t = 0.5 * (t + new_t)
            mid = at(mid_t)
            if np.sum(np.abs(mid - 0.5 * (here + new))) <= MARLIN_SIGMA:
                break
            new_t, new, reduced = mid_t, mid, True
        if not reduced:
            while new_t - t <= MARLIN_MAX_STEP:
                cand_t = t + 2 * (new_t - t)
                if cand_t >= 1.0:
                    break
                cand = at(cand_t)
                if np.sum(np.abs(new - 0.5 * (here + cand))) > MARLIN_SIGMA:
                    break
                new_t, new = cand_t, cand
        step, t, here = new_t - t, new_t, new
        out.append((new, step))
    return out


def expand(moves: prog.Moves, controller: str) -> prog.Moves:
    """``moves`` with every G5 replaced by the moves ``controller`` makes of it (see the module docstring)."""
    rows = np.flatnonzero(moves.kind == prog.SPLINE)
    if len(rows) == 0:
        return moves
    if controller not in ("linuxcnc", "marlin"):
        what = "Grbl 1.1 has no G5 (error 20)" if controller == "grbl" else \
            "how this controller runs G5 is not known (LinuxCNC and Marlin profiles time it)"
        raise InputError(f"a G5 spline cannot be timed: {what}", moves.source, int(moves.line[rows[0]]))
    counts = np.ones(len(moves), dtype=np.int64)
    pieces = {}
    for i in rows:
        p = np.vstack([moves.start[i, :2], moves.control[i, :2], moves.control[i, 2:], moves.end[i, :2]])
        pieces[i] = linuxcnc_pieces(p) if controller == "linuxcnc" else marlin_pieces(p)
        counts[i] = len(pieces[i])
    src = np.repeat(np.arange(len(moves)), counts)
    fields = {f: getattr(moves, f)[src].copy() for f in ("kind", "start", "end", "centre", "plane", "turns",
                                                          "feed", "inverse", "dwell", "blend", "line",
                                                          "control", "hint")}
    first = np.cumsum(counts) - counts
    for i, piece in pieces.items():
        z = moves.start[i, 2]
        at = first[i]
        prev = moves.start[i].copy()
        total = 0.0
        for k, item in enumerate(piece):
            if controller == "linuxcnc":
                kind, xy, centre = item
                hint = 0.0
            else:
                (xy, hint), kind, centre = item, prog.LINE, None
            end = np.array([xy[0], xy[1], z])
            fields["kind"][at + k] = kind
            fields["start"][at + k] = prev
            fields["end"][at + k] = end
            fields["centre"][at + k] = prev if centre is None else np.array([centre[0], centre[1], z])
            fields["hint"][at + k] = hint
            total += float(np.linalg.norm(end - prev))
            prev = end
        if moves.inverse[i] and counts[i]:
            # G93: the whole G5 in 1/F minutes; its pieces at the one feed that takes (mm/min)
            fields["feed"][at:at + counts[i]] = moves.feed[i] * total
            fields["inverse"][at:at + counts[i]] = False
    fields["end"][first[rows] + counts[rows] - 1] = moves.end[rows]     # exactly the programmed end
    return prog.Moves(**fields, source=moves.source)
