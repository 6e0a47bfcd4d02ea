"""The certification report: a plain dict with the stable keys of DESIGN.md, and its human summary.

Stable keys: ``certified``, ``alpha``, ``waypoints``, ``merged_duplicates``, ``segments``, ``pieces``,
``corners`` (``violations``: ``{"waypoint", "line", "angle_deg"}``), ``overlaps`` (``pairs``: ``[i, j]``
segment indices, ``inserted_points``), ``local`` (``violations``), ``max_deviation_bound``, ``length``,
``samples``; ``clearance`` is added by the clearance check when obstacles are given. Other keys are extra.

Waypoint indices are indices of the *input* waypoints (0-based, before duplicates were merged); ``line``
is the 1-based input line (``null`` when unknown). Segments are numbered along the certified pieces in
path order; ``overlaps.details`` names the waypoints at both ends of each (``null``: an inserted point).
"""

from __future__ import annotations

import math

import numpy as np

from toolpath.certify import Certificate
from toolpath.errors import InputError

__all__ = ["DETAIL_LIMIT", "certification_status", "input_error", "input_lines", "input_origin", "make_report",
           "summary_text"]

DETAIL_LIMIT = 200          # at most this many violations are spelled out per kind


def input_lines(prep) -> tuple[int, np.ndarray]:
    """(number of input waypoints, 1-based line of every input waypoint, 0 where unknown or merged)."""
    m = prep.merged
    kept = getattr(m, "kept", None)
    n_kept = len(prep.waypoints)
    if kept is None:
        kept = np.arange(n_kept)
    n_input = n_kept + int(m.merged) + int(m.dropped_closing)
    lines = np.zeros(max(n_input, int(np.max(kept)) + 1 if len(kept) else 0), dtype=np.int64)
    lines[np.asarray(kept)] = prep.waypoints.lines
    return n_input, lines


def input_origin(prep) -> np.ndarray:
    """Input index of every prepared waypoint (what :func:`toolpath.certify.certify` takes as origin)."""
    kept = getattr(prep.merged, "kept", None)
    return np.arange(len(prep.waypoints)) if kept is None else np.asarray(kept, dtype=np.intp)


def input_error(exc: ValueError, prep) -> InputError:
    """The InputError (exit 3) for a curve that cannot be built or certified, naming the line of the
    waypoint when the error says which (:class:`toolpath.frame.MagnitudeError`)."""
    index = getattr(exc, "index", None)
    line = prep.waypoints.line_of(index) if index is not None else None
    return InputError(str(exc), prep.waypoints.source, line)


def _line(lines, w):
    if w is None or w < 0 or w >= len(lines) or not lines[w]:
        return None
    return int(lines[w])


def make_report(cert: Certificate, prep, length: float | None = None, samples: int | None = None) -> dict:
    """The report dict for ``cert`` of the path prepared as ``prep`` (a :class:`pipeline.Prepared`)."""
    n_input, lines = input_lines(prep)

    def seg_detail(g):
        a, b = cert.segment_origin(int(g))
        return {"segment": int(g), "waypoints": [a, b], "lines": [_line(lines, a), _line(lines, b)]}

    corners = [{"waypoint": w, "line": _line(lines, w), "angle_deg": round(math.degrees(x), 6)}
               for w, x in cert.corner_violations]
    pairs = [[int(i), int(j)] for i, j in cert.overlap_pairs]
    report = {
        "certified": bool(cert.certified),
        "alpha": cert.alpha,
        "waypoints": n_input,
        "merged_duplicates": int(prep.merged.merged),
        "segments": cert.n_segments,
        "pieces": cert.n_pieces,
        "closed": cert.closed,
        "corners": {
            "violations": corners,
            "min_angle_deg": 60.0,
            "split": bool(cert.corners_split),
            "joins_not_certified": [[seg_detail(a), seg_detail(b)] for a, b in cert.joins_failed[:DETAIL_LIMIT]],
        },
        "overlaps": {
            "pairs": pairs,
            "inserted_points": int(cert.inserted_points),
            "refinement_rounds": int(cert.rounds),
            "polygon_crossings": [[int(i), int(j)] for i, j in cert.crossing_pairs],
            "details": [[seg_detail(i), seg_detail(j)] for i, j in cert.overlap_pairs[:DETAIL_LIMIT]],
        },
        "local": {"violations": [seg_detail(g) for g in cert.local[:DETAIL_LIMIT]],
                  "count": len(cert.local)},
        "adjacent": {"not_certified": [[seg_detail(a), seg_detail(b)]
                                       for a, b in cert.adjacent_failed[:DETAIL_LIMIT]]},
        "max_deviation_bound": float(cert.max_deviation_bound),
        "length": None if length is None else float(length),
        "samples": None if samples is None else int(samples),
        "notes": list(cert.notes),
    }
    clearance = cert.clearance          # set by toolpath.clearance when obstacles are given
    if clearance is not None:
        report["clearance"] = clearance
        report["certified"] = report["certified"] and bool(clearance["certified"])
    return report


def certification_status(cert) -> str:
    """One phrase for the G-code header (``toolpath smooth -o part.nc`` and :meth:`toolpath.Result.to_gcode`)."""
    if cert is None:
        return "not checked"
    return "certified (paper §3-5 rules hold)" if cert.certified else \
        "NOT certified: " + "; ".join(cert.notes or ["a rule was ignored"])


def summary_text(report: dict) -> str:
    """The human summary ``toolpath check`` prints: the verdict, then every violation, one per line."""
    out = []
    verdict = "certified" if report["certified"] else "NOT certified"
    out.append(f"{verdict}: {report['waypoints']} waypoints, {report['segments']} segments, "
               f"{report['pieces']} piece{'s' if report['pieces'] != 1 else ''}, alpha {report['alpha']:g}, "
               f"max deviation bound {report['max_deviation_bound']:.6g}")
    if report["merged_duplicates"]:
        out.append(f"  merged {report['merged_duplicates']} duplicate waypoints")

    def at(w, line):
        return f"waypoint {w}" + (f" (line {line})" if line else "")

    for v in report["corners"]["violations"]:
        out.append(f"  corner: {at(v['waypoint'], v['line'])} angle {v['angle_deg']:.2f}° ≤ 60° "
                   "(adjacent rule, §5)")
    for v in report["local"]["violations"]:
        out.append(f"  local: segment {v['segment']} from {at(v['waypoints'][0], v['lines'][0])} to "
                   f"{at(v['waypoints'][1], v['lines'][1])}: interior Bézier points project outside "
                   "(Theorem 2)")
    crossing = {tuple(p) for p in report["overlaps"]["polygon_crossings"]}
    for a, b in report["overlaps"]["details"]:
        kind = "polygon crosses itself" if (a["segment"], b["segment"]) in crossing else "regions overlap"
        out.append(f"  overlap ({kind}): segment {a['segment']} ({at(a['waypoints'][0], a['lines'][0])} to "
                   f"{at(a['waypoints'][1], a['lines'][1])}) and segment {b['segment']} "
                   f"({at(b['waypoints'][0], b['lines'][0])} to {at(b['waypoints'][1], b['lines'][1])})")
    shown = len(report["overlaps"]["details"])
    if len(report["overlaps"]["pairs"]) > shown:
        out.append(f"  ... and {len(report['overlaps']['pairs']) - shown} more overlapping pairs")
    if report["local"]["count"] > len(report["local"]["violations"]):
        out.append(f"  ... and {report['local']['count'] - len(report['local']['violations'])} more local "
                   "violations")
    for a, b in report["corners"]["joins_not_certified"]:
        out.append(f"  split corner: segments {a['segment']} and {b['segment']} not certified apart")
    for a, b in report["adjacent"]["not_certified"]:
        out.append(f"  adjacent: segments {a['segment']} and {b['segment']} not certified apart (hull test)")
    cl = report.get("clearance")
    if cl is not None:
        out.append(f"  clearance {cl['required']:g}: {'certified' if cl['certified'] else 'NOT certified'}, "
                   f"{cl['certified_by_bound']['count']} of {report['segments']} segments by the §4 bound, "
                   f"closest measured {cl['min_measured']:.6g}, closest edge {cl['min_edge_distance']:.6g}")
        for g in cl["segments_not_certified"]:
            out.append(f"  clearance: segment {g} not certified clear")
        for v in cl["inside"]:
            out.append(f"  clearance: the path is inside {v['mesh']} (waypoint {v['waypoint']})")
    for note in report["notes"]:
        out.append(f"  note: {note}")
    return "\n".join(out)
