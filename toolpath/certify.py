"""Certify a Catmull-Rom path: local, adjacent and global rules of the paper (§3, §5), with repairs.

Paper: Yuksel, Schaefer & Keyser, *Parameterization and applications of Catmull-Rom curves*.

* **The rules**: local (Theorems 1–3) and adjacent (§5: corners above π/3, the exact hull test at split
  corners and for α ≠ ½) in :mod:`toolpath.rules`; global (§4–5: the bounding regions of non-adjacent
  segments must not overlap) in :mod:`toolpath.pairs`; one pass of them over the whole path, window by
  window, in :mod:`toolpath.passes`. Corner violations are split (exact-stop corner), refused, or ignored.
* **Repairs** (``overlaps="refine"``): the offending polygon edges are subdivided at their midpoints (every
  waypoint stays) and everything is re-checked, up to a limit. Once few segments change per round, a round
  recomputes only their regions (the others are carried over, renumbered) and re-tests only the pairs
  that involve them. Polygon edges that themselves touch or cross cannot be repaired and raise
  :class:`NotCertifiedError` naming the pair.
* **Magnitudes**: coordinates far from ordinary magnitudes are certified in an exactly scaled frame
  (:mod:`toolpath.frame`).

For α < ½ the deviation from the polygon is unbounded in general (§4), so the result is never certified.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toolpath import bounds, passes
from toolpath.curve import Curve, check_coordinates, edge_lengths
from toolpath.errors import NotCertifiedError, UsageError
from toolpath.frame import MIN_EDGE, MagnitudeError, frame_exponent, to_frame
from toolpath.path import Path
from toolpath.rules import corner_violations

__all__ = ["CORNER_POLICIES", "MAX_INSERT_FACTOR", "MAX_ROUNDS", "OVERLAP_POLICIES", "REFINE_FLOOR",
           "Certificate", "certify"]

CORNER_POLICIES = ("split", "error", "ignore", "report")
OVERLAP_POLICIES = ("refine", "error", "ignore", "report")
MAX_ROUNDS = 40                  # refinement rounds before giving up
MAX_INSERT_FACTOR = 8            # ... or when more than this many times the waypoints were inserted

#: Refinement stops (exit 4) before an edge gets shorter than this fraction of the path's diagonal: a
#: midpoint would soon coincide with an end point, and no finer polygon can separate the regions anyway.
REFINE_FLOOR = 1e-9


@dataclass
class Certificate:
    """What the certifier found and did. ``path`` is the whole certified path (:class:`Path`; ``curve``
    builds it as one :class:`Curve` whose ``breaks`` split it into the pieces); segments are numbered
    along it. ``point_origin`` of a point is its index among the *input* waypoints (−1: inserted)."""

    alpha: float
    closed: bool
    path: Path | None = field(default=None, repr=False)
    point_origin: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.intp), repr=False)
    corner_violations: list = field(default_factory=list, repr=False)   # [(input waypoint, angle rad)]
    corners_split: bool = False
    local: list = field(default_factory=list, repr=False)               # [global segment]
    overlap_pairs: np.ndarray = field(default_factory=lambda: np.empty((0, 2), dtype=np.intp), repr=False)
    crossing_pairs: np.ndarray = field(default_factory=lambda: np.empty((0, 2), dtype=np.intp), repr=False)
    joins_failed: list = field(default_factory=list, repr=False)        # [(global seg a, global seg b)]
    adjacent_failed: list = field(default_factory=list, repr=False)     # α ≠ ½: adjacent pairs failing the hull test
    inserted_points: int = 0
    rounds: int = 0
    max_deviation_bound: float = 0.0
    notes: list = field(default_factory=list)
    crossings_allowed: bool = False     # the polygon crosses itself and the caller allows it
    #: With obstacles: the report's ``clearance`` dict (:func:`toolpath.clearance.certify_with_clearance`).
    clearance: dict | None = field(default=None, repr=False)

    @property
    def curve(self) -> Curve:
        return self.path.curve()

    @property
    def pieces(self) -> list:
        """The pieces as Curves of their own (views of ``curve``, made on first use)."""
        cached = self.__dict__.get("_pieces")
        if cached is None or cached[0] is not self.curve:
            cached = (self.curve, self.curve.pieces())
            self.__dict__["_pieces"] = cached
        return cached[1]

    @property
    def origin(self) -> list:
        """Per piece, the input waypoint index of every point (−1: inserted)."""
        off = self.path.piece_offsets
        return [self.point_origin[s:e + 1] for s, e in zip(off[:-1], off[1:])] if not self.path.closed \
            else [self.point_origin]

    @property
    def n_segments(self) -> int:
        return self.path.n_segments

    @property
    def n_pieces(self) -> int:
        return self.path.n_pieces

    @property
    def certified(self) -> bool:
        return (self.alpha >= 0.5 and not self.local and len(self.overlap_pairs) == 0
                and (len(self.crossing_pairs) == 0 or self.crossings_allowed) and not self.joins_failed
                and not self.adjacent_failed and (self.corners_split or not self.corner_violations))

    def segment_origin(self, g: int) -> tuple:
        """Input waypoint indices (None when inserted) at both ends of global segment ``g``."""
        o = self.point_origin
        a, b = int(o[g]), int(o[(g + 1) % len(o)])
        return (a if a >= 0 else None, b if b >= 0 else None)


def _opened(points, origin, closed, at):
    """The path split at the vertex positions ``at`` (sorted) as one curve's ``(points, origin, closed,
    breaks)``: an open path keeps its points with breaks at ``at``; a closed one is opened at its first
    corner (that point repeated at the end) with breaks at the others."""
    if len(at) == 0:
        return points, origin, closed, np.empty(0, dtype=np.intp)
    if not closed:
        return points, origin, False, np.asarray(at, dtype=np.intp)
    k = (at[0] + np.arange(len(points) + 1)) % len(points)
    return points[k], origin[k], False, np.asarray(at[1:], dtype=np.intp) - at[0]


def _changed_after(todo: np.ndarray, m_new: int, closed: bool) -> np.ndarray:
    """Segments (new numbering) whose curve changes when the edges ``todo`` (sorted) are halved: both
    halves, and the segment on each side (its neighbour edge changed)."""
    ne = todo + np.arange(len(todo))                 # first half of edge e in the new numbering
    near = (ne[:, None] + np.arange(-1, 3)[None, :]).ravel()
    near = near % m_new if closed else near[(near >= 0) & (near < m_new)]
    return np.unique(near)


def _near_crossing(pairs: np.ndarray, crossing: np.ndarray) -> np.ndarray:
    """Pairs (i, j) with i and j each within one segment of the two sides of a crossing pair."""
    if not len(pairs) or not len(crossing):
        return np.zeros(len(pairs), dtype=bool)
    near = np.zeros(len(pairs), dtype=bool)
    for ci, cj in crossing:
        near |= (np.abs(pairs[:, 0] - ci) <= 1) & (np.abs(pairs[:, 1] - cj) <= 1)
        near |= (np.abs(pairs[:, 0] - cj) <= 1) & (np.abs(pairs[:, 1] - ci) <= 1)
    return near


def _pair_text(cert, pairs, wp=None, limit=5) -> str:
    parts = []
    for i, j in pairs[:limit]:
        wi, wj = cert.segment_origin(int(i)), cert.segment_origin(int(j))
        if wp is None:
            parts.append(f"segments {i} and {j} (waypoints {_wp(wi)} and {_wp(wj)})")
        else:                           # as `check` names them: waypoints with their input lines
            parts.append(f"segment {i} ({' to '.join(map(wp, wi))}) and segment {j} ({' to '.join(map(wp, wj))})")
    more = f" and {len(pairs) - limit} more" if len(pairs) > limit else ""
    return ", ".join(parts) + more


def _wp(pair) -> str:
    return "–".join("new" if w is None else str(w) for w in pair)


def certify(points, alpha: float = 0.5, closed: bool = False, corners: str = "report",
            overlaps: str = "report", origin=None, max_rounds: int = MAX_ROUNDS,
            allow_crossings: bool = False, corners_found=None, lines=None) -> Certificate:
    """Certify the path through ``points`` (distinct consecutive waypoints), applying the policies.

    ``corners``: ``split`` (pieces meeting at exact-stop corners), ``error`` (raise), ``ignore`` (go on,
    uncertified), ``report`` (record only; what ``toolpath check`` does). ``overlaps``: ``refine``
    (subdivide offending edges and re-check, up to ``max_rounds``), ``error``, ``ignore``, ``report``.
    ``origin``: input index of every point (default ``0..n−1``). Raises :class:`NotCertifiedError` when a
    policy says ``error``, when refinement cannot help (the polygon touches itself) or gives up.

    ``allow_crossings`` (paths among obstacles): where the polygon itself crosses or touches a
    non-adjacent edge — a roadmap planner's path may cross its own earlier part, which no robot minds —
    the curve must cross there too. Such pairs are then not an error: they are kept in
    ``crossing_pairs`` and reported, the overlaps within one segment of them are left alone (refining
    cannot separate them), and the certificate covers every other rule and pair. ``corners_found``: what
    :func:`corner_violations` returns for these points, when the caller has it already. ``lines``: the
    input line of every input waypoint (0: unknown), for the messages.

    The local rule (Theorem 2; only α ≠ ½ can fail it) follows ``overlaps``: ``error`` raises, the other
    policies go on, uncertified (no refinement is attempted for it). An uncertified result of the
    ``ignore``/``refine`` policies carries a first note naming what was not certified.

    Coordinates far from ordinary magnitudes are certified in an exactly scaled frame
    (:func:`frame_exponent`); the certificate's path and lengths are in the input's units.
    """
    if corners not in CORNER_POLICIES:
        raise UsageError(f"corners policy must be one of {', '.join(CORNER_POLICIES)}, got {corners!r}")
    if overlaps not in OVERLAP_POLICIES:
        raise UsageError(f"overlaps policy must be one of {', '.join(OVERLAP_POLICIES)}, got {overlaps!r}")
    P = np.asarray(points, dtype=float)
    check_coordinates(P)                   # before the frame's scaling hides a magnitude beyond 1e150
    k = frame_exponent(P)
    if k > 0:                              # tiny: the output curve's rounding is absolute near 1e-308
        L = edge_lengths(np.diff(np.vstack([P, P[:1]]) if closed else P, axis=0))
        short = np.flatnonzero(L < MIN_EDGE)
        if len(short):
            i = int(short[0])
            raise MagnitudeError(f"waypoints {i} and {(i + 1) % len(P)} are {L[i]:g} apart, below "
                                 f"{MIN_EDGE:.3g}: too close to the range of subnormal numbers to be "
                                 "certified in double precision", (i + 1) % len(P))
    if k:
        Q = to_frame(P, k)
        cert = _certify(Q, alpha, closed, corners, overlaps, origin, max_rounds, allow_crossings,
                        corners_found, lines, k)
        # Back to the input's units, exactly (powers of two): an unchanged path is the input itself.
        path = cert.path
        points_out = P if path.points is Q else np.ldexp(path.points, -k)
        cert.path = Path(points_out, path.alpha, path.closed, breaks=path.breaks, check=False)
        cert.max_deviation_bound = float(np.ldexp(cert.max_deviation_bound, -k))
        return cert
    return _certify(P, alpha, closed, corners, overlaps, origin, max_rounds, allow_crossings,
                    corners_found, lines, 0)


def _certify(P, alpha, closed, corners, overlaps, origin, max_rounds, allow_crossings, corners_found,
             lines, k) -> Certificate:
    """:func:`certify` on points ``P`` in the frame ``2^k`` (lengths in messages are scaled back)."""
    origin = np.arange(len(P)) if origin is None else np.asarray(origin, dtype=np.intp)
    wp = _waypoint_namer(lines)
    cert = Certificate(float(alpha), bool(closed))
    shown = np.format_float_positional(float(alpha), trim="-")    # 0.9999999, not {:g}'s "1"
    if alpha < 0.5:
        cert.notes.append(f"alpha {shown} < 1/2: the distance of the curve to its polygon is unbounded in "
                          "general (paper §4) and segments may cusp (Theorem 1); never certified")
    elif alpha != 0.5:
        cert.notes.append(f"alpha {shown} != 1/2: the adjacent rule is checked with exact hull tests, "
                          "since the paper's pi/3 angle is proven for alpha = 1/2 only")
    at, ang = corner_violations(P, closed) if corners_found is None else corners_found
    cert.corner_violations = [(int(origin[v]), float(x)) for v, x in zip(at, ang)]
    if len(at) and corners == "error":
        raise NotCertifiedError(f"{len(at)} corner{'s' if len(at) > 1 else ''} at or below 60° (adjacent "
                                "rule, §5): " +
                                ", ".join(f"{wp(origin[v])} ({np.degrees(x):.1f}°)"
                                          for v, x in list(zip(at, ang))[:8]) +
                                ("" if len(at) <= 8 else f" and {len(at) - 8} more"))
    split = corners == "split" and len(at) > 0
    P, origin, open_closed, breaks = _opened(P, origin, closed, at if split else [])
    cert.corners_split = split
    budget = MAX_INSERT_FACTOR * len(P) + 1000
    scale = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))) if len(P) else 0.0
    changed = carried = None
    for round_ in range(max_rounds + 1):
        path = Path(P, alpha, open_closed, breaks=breaks, check=round_ == 0)   # later: midpoints added
        layout = passes.Layout(path, split and closed)
        cert.path, cert.point_origin = path, origin
        found = passes.check_once(path, layout, alpha, None if allow_crossings else changed,
                                  None if allow_crossings else carried)
        over, crossing = found.overlap_pairs, found.crossing_pairs
        joins_failed, adjacent_failed = found.joins_failed, found.adjacent_failed
        cert.local, cert.overlap_pairs, cert.crossing_pairs = found.local, over, crossing
        cert.joins_failed, cert.adjacent_failed = joins_failed, adjacent_failed
        cert.max_deviation_bound = found.max_deviation_bound
        cert.rounds = round_
        if len(crossing) and overlaps in ("refine", "error") and not allow_crossings:
            raise NotCertifiedError("the control polygon touches or crosses itself, so no refinement can "
                                    "separate the curve: " + _pair_text(cert, crossing, wp))
        if allow_crossings and len(crossing):
            cert.crossings_allowed = True
            over = over[~_near_crossing(over, crossing)]
            cert.overlap_pairs = over
        todo = [over.ravel()]
        todo += [np.array(p) for p in joins_failed] + [np.array(p) for p in adjacent_failed]
        todo = np.unique(np.concatenate(todo)).astype(np.intp)
        if len(todo) == 0 or overlaps != "refine":
            break
        if round_ == max_rounds or cert.inserted_points + len(todo) > budget:
            raise NotCertifiedError(f"bounding regions still overlap after {round_} refinement rounds "
                                    f"({cert.inserted_points} points inserted): " + _pair_text(cert, over, wp))
        lengths = edge_lengths(P[(todo + 1) % len(P)] - P[todo])
        if lengths.min() <= REFINE_FLOOR * scale:
            raise NotCertifiedError(
                f"bounding regions still overlap where refinement has reached edges of "
                f"{np.ldexp(lengths.min(), -k):.3g} ({cert.inserted_points} points inserted in {round_} "
                "rounds): " + _pair_text(cert, over if len(over) else np.array(joins_failed + adjacent_failed),
                                         wp))
        n_new = len(P) + len(todo)                      # one midpoint per halved edge
        m_new = n_new if open_closed else n_new - 1
        changed = _changed_after(todo, m_new, open_closed)
        carried = found.geometry.after_refine(todo, m_new, changed)      # the unchanged segments' regions
        del found
        P, mask = bounds.refine_edges(P, todo, open_closed)
        new_origin = np.full(len(P), -1, dtype=np.intp)
        new_origin[~mask] = origin
        origin = new_origin
        breaks = breaks + np.searchsorted(todo, breaks, side="left")   # edges before a break shift it
        cert.inserted_points += int(mask.sum())
    if cert.crossings_allowed:
        cert.notes.append("the path crosses itself (" + _pair_text(cert, cert.crossing_pairs) + "); the "
                          "curve crosses there too. Allowed for a path among obstacles: those pairs are "
                          "exempt from the global rule, clearance is certified")
    if cert.local and overlaps == "error":
        raise NotCertifiedError(_local_text(cert, wp))
    if len(cert.overlap_pairs) and overlaps == "error":
        raise NotCertifiedError("bounding regions of non-adjacent segments overlap (paper §5 global rule): "
                                + _pair_text(cert, cert.overlap_pairs, wp))
    if (cert.joins_failed or cert.adjacent_failed) and overlaps == "error":
        raise NotCertifiedError("adjacent segments are not certified free of crossings: "
                                + _pair_text(cert, np.array(cert.joins_failed + cert.adjacent_failed), wp))
    if not cert.certified and "report" not in (corners, overlaps):
        reasons = _reasons(cert, wp)
        if reasons:                     # first: the CLI's warning and the G-code header quote the notes
            cert.notes.insert(0, "; ".join(reasons))
    return cert


def _waypoint_namer(lines):
    """``wp(w)``: "waypoint w (line N)" for input waypoint ``w`` ("an inserted point" for −1 / None)."""
    def wp(w) -> str:
        if w is None or w < 0:
            return "an inserted point"
        line = int(lines[w]) if lines is not None and w < len(lines) and lines[w] else 0
        return f"waypoint {w}" + (f" (line {line})" if line else "")
    return wp


def _segment_text(cert, g: int, wp) -> str:
    a, b = cert.segment_origin(int(g))
    return f"segment {int(g)} from {wp(a)} to {wp(b)}"


def _local_text(cert, wp, limit: int = 5) -> str:
    more = f" and {len(cert.local) - limit} more" if len(cert.local) > limit else ""
    return ("local rule (Theorem 2) fails: interior Bézier points project outside B0→B3, so the curve may "
            "cusp or loop, on " + ", ".join(_segment_text(cert, g, wp) for g in cert.local[:limit]) + more)


def _reasons(cert, wp) -> list:
    """What keeps ``cert`` from being certified, one phrase per rule (the CLI's warning quotes them)."""
    out = []
    if cert.local:
        out.append(_local_text(cert, wp))
    if cert.corner_violations and not cert.corners_split:
        out.append(f"{len(cert.corner_violations)} corner(s) at or below 60° left unsplit (adjacent rule, "
                   "§5): " + ", ".join(f"{wp(w)} ({np.degrees(x):.1f}°)" for w, x in cert.corner_violations[:5]))
    if len(cert.overlap_pairs):
        out.append("bounding regions overlap (global rule, §5): " + _pair_text(cert, cert.overlap_pairs, wp))
    if len(cert.crossing_pairs) and not cert.crossings_allowed:
        out.append("the control polygon crosses itself: " + _pair_text(cert, cert.crossing_pairs, wp))
    failed = cert.joins_failed + cert.adjacent_failed
    if failed:
        out.append("adjacent segments not certified apart (hull test): " + _pair_text(cert, np.array(failed), wp))
    return out
