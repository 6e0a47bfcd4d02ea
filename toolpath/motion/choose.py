"""The fastest program a machine runs within the tolerance (``smooth -o part.nc --machine SPEC``).

With a machine profile the writer does not stop at the first program that keeps the tolerance: it
renders the candidates the user's options allow, predicts each one's cycle time with the machine's
planner model (:func:`toolpath.motion.predict`) and keeps the fastest. Why candidates differ: Grbl's
junction speed at a polyline vertex grows as the chords get finer (about sqrt(a R delta / e) for chord
error e, junction deviation delta), so on curved paths finer chords can run faster although there are more
of them; arcs remove the vertices altogether but are split again at $12 by the firmware; LinuxCNC blends
and looks ahead differently. Measuring beats guessing, and the model is cheap next to a real run.

The candidates: the user's mode (``--arcs``/``--splines``) or, when none is given, G1 lines and G2/G3
arcs; chord tolerances E, E/2 and E/5 of the user's E (never above it, so every candidate keeps the
tolerance the header states). G5 splines are candidates only when asked for (``--splines``): they are timed
as the controller runs them (LinuxCNC: biarcs; Marlin: lines planned by the curve's parameter, see
:mod:`toolpath.motion.splines`), and a machine that cannot run them (Grbl) gets no prediction. They are not
tried otherwise: LinuxCNC runs them slower than lines (measured), and Marlin's pieces stray up to 0.1 mm
from the curve, beyond a certified tolerance.
"""

from __future__ import annotations

import copy
import dataclasses

from toolpath.errors import InputError, UsageError

__all__ = ["candidates", "fastest", "header_lines", "TOLERANCE_FRACTIONS"]

#: Fractions of the user's tolerance tried as chord tolerances.
TOLERANCE_FRACTIONS = (1.0, 0.5, 0.2)


def candidates(settings) -> list:
    """The settings worth rendering: (mode, tolerance) within what the user allowed."""
    modes = [settings.motion] if settings.motion != "lines" else ["lines", "arcs"]
    return [dataclasses.replace(settings, motion=mode, tolerance=settings.tolerance * f,
                                header=copy.deepcopy(settings.header))
            for mode in modes for f in TOLERANCE_FRACTIONS]


def fastest(render, settings, machine, source: str = "<input>") -> tuple[str, dict | None]:
    """(program text, motion report) of the fastest candidate; ``render(settings) -> text``.

    The report is :func:`toolpath.motion.predict`'s for the chosen program, with ``choice``: the mode
    and tolerance chosen and every candidate's predicted time. When no candidate can be timed (G5 on a
    machine without it), the first candidate's program is returned with no report."""
    from toolpath.motion import predict
    timed = []
    first = None
    for s in candidates(settings):
        text = render(s)
        if first is None:
            first = text
        try:
            report = predict(text, machine, source)
        except (InputError, UsageError):        # a program the machine cannot run (G5 on Grbl)
            continue
        timed.append((report["time"], s, text, report))
    if not timed:
        return first, None
    best = min(timed, key=lambda c: c[0])       # min keeps the first of equal times: the coarsest
    _, s, text, report = best
    report["choice"] = {"mode": s.motion, "tolerance": s.tolerance,
                        "alternatives": [{"mode": c[1].motion, "tolerance": c[1].tolerance, "time": c[0]}
                                         for c in timed]}
    return _with_notes(text, s, header_lines(report)), report


def _with_notes(text: str, settings, notes: list[str]) -> str:
    """``text`` with ``notes`` added to its header comments (the header is the program's first lines;
    comments carry no line numbers), so the chosen program need not be rendered again."""
    from toolpath.gcode.writer import header_lines as program_header
    old = "\n".join(program_header(settings)) + "\n"
    noted = dataclasses.replace(settings, header=dict(copy.deepcopy(settings.header), notes=notes))
    if not text.startswith(old):                 # not expected; the program matters more than a comment
        return text
    return "\n".join(program_header(noted)) + "\n" + text[len(old):]


def header_lines(report: dict) -> list[str]:
    """Sentences for the program header: the predicted time, on which machine, and the choice."""
    choice = report.get("choice") or {}
    others = ", ".join(f"{a['mode']} {a['tolerance']:g}: {a['time']:.2f} s"
                       for a in choice.get("alternatives", []))
    lines = [f"predicted cycle time {report['time']:.2f} s (L/F {report['ideal_time']:.2f} s) on "
             f"{report['machine']['description']}, model: {report['model']}"]
    if choice:
        lines.append(f"chosen as fastest: {choice['mode']} at tolerance {choice['tolerance']:g} "
                     f"(candidates {others})")
    return lines
