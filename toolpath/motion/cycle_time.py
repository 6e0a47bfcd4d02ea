"""The predicted cycle time of a G-code program on a machine: the report's ``motion`` key.

``predict(program_text, machine)`` reads the program (:mod:`toolpath.motion.program`), turns G5 splines
into the moves the controller makes of them (:mod:`toolpath.motion.splines`), runs the model of the
machine's controller and sums up:

- ``time``: predicted cycle time (s), motion and dwells; ``ideal_time``: the same program at its
  programmed feeds with no acceleration (L/F; rapids at the machine's rapid rate; dwells as dwelt);
- ``min_speed`` / ``max_speed``: the lowest and highest peak speed (mm/min) of the feed blocks (the
  slowest stretch of cutting, and the fastest the tool goes);
- ``peak_block_rate``: the most planner blocks per second over any LOOKAHEAD consecutive blocks (what the
  link and the controller must sustain); ``shortest_block_s``: the shortest block's duration;
- ``binds``: for each limit that set the speed, the time spent under it and where (line ranges):
  ``feed`` (the programmed feed was reached), ``machine_velocity`` (an axis's max rate capped the feed),
  ``acceleration`` (junctions, short blocks, starts and stops: the feed was never reached),
  ``lookahead`` (the planner's buffer saw too little ahead: with the whole path in view it would be
  faster), ``rapid``, ``dwell``;
- ``over_feed``: feeds above what the machine can do along the move (count, lines, the highest feed and
  the machine's limit there), and ``warnings``: sentences for the user.
"""

from __future__ import annotations

import numpy as np

from toolpath.motion import grbl, splines
from toolpath.motion.machine import Machine
from toolpath.motion.program import read_program

__all__ = ["MODEL", "predict", "summarize"]

MODEL = {"grbl": "Grbl 1.1h planner: junction deviation, 15-block look-ahead, per-axis limits, arcs at $12",
         "marlin": "Grbl-derived planner (Marlin's is one): junction deviation, 15-block look-ahead, "
                   "per-axis limits",
         "generic": "Grbl-style planner: junction deviation, 15-block look-ahead, per-axis limits"}


def _ranges(lines: np.ndarray, limit: int = 5) -> list[list[int]]:
    """Consecutive runs of source lines as [first, last] pairs (at most ``limit``)."""
    if len(lines) == 0:
        return []
    lines = np.unique(lines)
    cuts = np.flatnonzero(np.diff(lines) > 1)
    starts = np.concatenate([[0], cuts + 1])
    ends = np.concatenate([cuts, [len(lines) - 1]])
    return [[int(lines[s]), int(lines[e])] for s, e in zip(starts[:limit], ends[:limit])]


def predict(program_text: str, machine: Machine, source: str = "<input>") -> dict:
    """The ``motion`` report of a G-code program on ``machine`` (see the module docstring).

    Examples
    --------
    >>> from toolpath.motion import load_machine
    >>> r = predict("G21 G90\\nG1 X10 F300\\nM2\\n", load_machine("grbl"))
    >>> round(r["time"], 3), round(r["ideal_time"], 3)     # 5 mm/s, 10 mm/s^2: 0.5 s ramps each end
    (2.5, 2.0)
    """
    moves = splines.expand(read_program(program_text, source), machine.controller)
    if machine.controller == "linuxcnc":
        from toolpath.motion import linuxcnc
        sim = linuxcnc.simulate(moves, machine)
        model = linuxcnc.MODEL
    else:
        if machine.controller == "marlin":
            moves.dwell = moves.dwell / 1000.0      # Marlin's G4 P is in milliseconds
        sim = grbl.simulate(moves, machine)
        model = MODEL[machine.controller]
    return summarize(sim, machine, model)


def summarize(sim: dict, machine: Machine, model: str) -> dict:
    b = sim["blocks"]
    t = sim["time"]
    m = len(t)
    feed_blocks = ~b["rapid"]
    dwell = float(sim["dwell"])
    ideal = sim["ideal"] if "ideal" in sim else (
        float(np.sum(b["length"] / np.where(b["rapid"], b["rapid_rate"], b["programmed"]))) + dwell)
    total = float(t.sum()) + dwell
    peaks = sim["peak"]
    window = min(grbl.LOOKAHEAD, m)
    if m:
        csum = np.concatenate([[0.0], np.cumsum(t)])
        span = csum[window:] - csum[:-window]
        rate = float(window / span.min()) if span.min() > 0 else None
    else:
        rate = None
    binds = {}
    for name in ("feed", "machine_velocity", "acceleration", "lookahead", "rapid"):
        sel = sim["binds"] == name
        if sel.any():
            binds[name] = {"time": float(t[sel].sum()), "blocks": int(sel.sum()),
                           "lines": _ranges(b["line"][sel])}
    if dwell > 0:
        binds["dwell"] = {"time": dwell, "blocks": 0, "lines": []}
    scaled = b["scale"] != 1.0 if "scale" in b else np.zeros(m, dtype=bool)
    over = feed_blocks & (b["programmed"] > b["rapid_rate"] * (1 + 1e-9)) & ~scaled
    warnings = []
    if scaled.any():
        where = _ranges(b["line"][scaled], 3)
        lines = ", ".join(f"{a}" if a == z else f"{a}-{z}" for a, z in where)
        warnings.append(f"Marlin plans a G5's pieces by the curve's parameter, not their length (lines {lines}): "
                        f"the tool runs at {peaks[scaled].min() * 60:.0f}-{peaks[scaled].max() * 60:.0f} "
                        "mm/min there, not at the programmed feed")
    over_feed = {"count": int(over.sum())}
    if over.any():
        worst = int(np.argmax(np.where(over, b["programmed"] / b["rapid_rate"], 0)))
        over_feed.update(lines=_ranges(b["line"][over]), max_feed=float(b["programmed"][over].max() * 60),
                         machine_limit=float(b["rapid_rate"][worst] * 60))
        first = over_feed["lines"][0]
        where = f"line {first[0]}" if first[0] == first[1] else f"lines {first[0]}-{first[1]}"
        more = "" if len(over_feed["lines"]) == 1 else " and elsewhere"
        warnings.append(f"feed {b['programmed'][worst] * 60:g} mm/min ({where}{more}) is above what the "
                        f"machine can do along the move ({b['rapid_rate'][worst] * 60:.0f} mm/min): "
                        f"{int(over.sum())} block{' runs' if over.sum() == 1 else 's run'} slower than programmed")
    fb = peaks[feed_blocks]
    return {
        "time": total,
        "ideal_time": ideal,
        "min_speed": float(fb.min() * 60) if fb.size else None,
        "max_speed": float(peaks.max() * 60) if m else None,
        "peak_block_rate": rate,
        "shortest_block_s": float(t.min()) if m else None,
        "blocks": m,
        "length": float(b["length"].sum()),
        "dwell_time": dwell,
        "binds": binds,
        "over_feed": over_feed,
        "warnings": warnings,
        "model": model,
        "machine": machine.as_dict() | {"description": machine.describe()},
    }
