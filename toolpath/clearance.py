"""Certification of a curve's clearance from obstacle meshes (paper §4 bounds, then exact subdivision), and
the refinement that halves polygon edges until the curve is certified clear.
"""

from __future__ import annotations

import numpy as np

from toolpath import bounds
from toolpath.certify import certify
from toolpath.distance import frame_of, lift3, point_segment_sq
from toolpath.errors import InputError, NotCertifiedError, UsageError
from toolpath.obstacles import Obstacles
from toolpath.report import input_error, input_lines, input_origin

__all__ = ["MAX_CLEARANCE_ROUNDS", "MAX_DEPTH", "MAX_PIECES", "ClearanceCheck", "certify_with_clearance",
           "check_clearance", "clearance_summary"]

#: Subdivision depth limit of the dense check (a segment is cut into at most 2**MAX_DEPTH pieces).
MAX_DEPTH = 18
#: At most this many sub-pieces are examined at one depth (beyond it the rest stay undecided).
MAX_PIECES = 1 << 21


def _bisect(Q):
    """de Casteljau at t = ½ of cubic Bézier pieces (K, 4, 3) → (2K, 4, 3), halves of piece k at 2k, 2k+1."""
    q0, q1, q2, q3 = Q[:, 0], Q[:, 1], Q[:, 2], Q[:, 3]
    a, b, c = (q0 + q1) / 2, (q1 + q2) / 2, (q2 + q3) / 2
    d, e = (a + b) / 2, (b + c) / 2
    m = (d + e) / 2
    out = np.empty((len(Q), 2, 4, 3))
    out[:, 0] = np.stack([q0, a, d, m], axis=1)
    out[:, 1] = np.stack([m, e, c, q3], axis=1)
    return out.reshape(-1, 4, 3)


def _control_distance(Q) -> np.ndarray:
    """max(dist(Q₁, [Q₀, Q₃]), dist(Q₂, [Q₀, Q₃])) of Bézier pieces (K, 4, 3), in an exactly scaled frame
    where squares would overflow or underflow (:func:`~toolpath.distance.frame_of`): an underflowing
    e = 0 would be unsound."""
    k = frame_of(Q)
    S = np.ldexp(Q, k) if k else Q
    e = np.sqrt(np.maximum(point_segment_sq(S[:, 1], S[:, 0], S[:, 3]),
                           point_segment_sq(S[:, 2], S[:, 0], S[:, 3])))
    return np.ldexp(e, -k) if k else e


class ClearanceCheck:
    """Per-segment outcome of :func:`check_clearance` (segments numbered along the pieces, in order).

    ``edge_distance``: exact distance of polygon edge i to the obstacles (capped at ``C + h_i``: a value
    at the cap means "at least"); ``h``: the §4 deviation bound; ``by_bound``: certified by
    ``edge_distance − h ≥ C``; ``lower``: where ``ok``, a proven lower bound (at least C) of the distance
    of segment i's curve, from distances resolved only up to a cap, so possibly far below the true one;
    where not ``ok``, no lower bound but how close the curve is known to come: the smaller of the
    smallest exact distance measured at a point of it and ``edge_distance + h`` (the curve passes
    within ``h`` of every point of its edge); ``measured``: smallest exact distance found at a point of
    that curve (inf if none was measured); ``ok``: the curve of segment i is certified at least C away;
    ``proven``: a proven lower bound (≥ 0) of the distance of segment i's curve, wherever ``ok`` or not
    (where ``ok`` it is ``lower``; elsewhere the least bound over the pieces it was last cut into).
    """

    def __init__(self, clearance, edge_distance, h, by_bound, lower, measured, ok, proven=None):
        self.clearance = clearance
        self.edge_distance, self.h, self.by_bound = edge_distance, h, by_bound
        self.lower, self.measured, self.ok = lower, measured, ok
        self.proven = np.where(ok, lower, 0.0) if proven is None else proven

    @property
    def certified(self) -> bool:
        return bool(self.ok.all())

    @property
    def failed(self) -> np.ndarray:
        return np.flatnonzero(~self.ok)


def check_clearance(curves, obstacles: Obstacles, clearance: float) -> ClearanceCheck:
    """Certify that every point of the curve pieces is at least ``clearance`` from the obstacles.

    1. **By the bound** (paper §4, Eq. 5–8 via :func:`toolpath.bounds.deviation_bounds`): every point of
       segment i's curve lies within ``h_i`` of polygon edge i, and the distance to a set is 1-Lipschitz,
       so ``dist(edge_i, mesh) ≥ C + h_i`` proves the whole segment clear without sampling.
    2. **Densely, where the bound does not decide**: the segment's Bézier form is bisected (de Casteljau)
       into sub-pieces. A sub-piece lies in the convex hull of its control points ``Q₀..Q₃``, and distance
       to its chord ``[Q₀, Q₃]`` is a convex function, so every point of it is within
       ``e = max(dist(Q₁, chord), dist(Q₂, chord))`` of the chord; again by the Lipschitz property the
       sub-piece is clear when ``dist(chord, mesh) − e ≥ C``. So nothing *between* the examined chords can
       dip below C: the spacing is tied to the remaining margin, since a sub-piece is cut again (e shrinks
       4× per cut) exactly while ``dist(chord) − e < C ≤ dist(chord)``-ish margins leave it undecided. A
       chord end point is a point of the curve: one closer than C proves the segment is not clear.
    Every certified distance gives up a rounding slack (:attr:`Obstacles.slack`).
    """
    C = float(clearance)
    B = np.concatenate([lift3(c.bezier.reshape(-1, c.dim)).reshape(-1, 4, 3) for c in curves])
    h = np.concatenate([bounds.deviation_bounds(c) for c in curves])
    m = len(B)
    slack = obstacles.slack + 1e-12 * float(np.abs(B).max())
    # Resolved up to C beyond the bound (for the report); beyond the cap a distance means "at least".
    cap = 2 * C + h + 2 * slack
    d_edge, _ = obstacles.segment_distance(B[:, 0], B[:, 3], cap)
    by_bound = d_edge - slack - h >= C
    lower = np.where(by_bound, d_edge - slack - h, -np.inf)
    measured = np.full(m, np.inf)
    ok = by_bound.copy()
    todo = np.flatnonzero(~by_bound)
    Q, owner = B[todo], todo
    failed = np.zeros(m, dtype=bool)
    piece_lower = np.full(m, np.inf)
    # A proven lower bound of a failed segment: the pieces cleared so far and the undecided pieces of the
    # last depth examined whole cover its curve, each within its D − slack − e of the obstacles (capped
    # distances are at most the true ones). Before any cut: the whole segment, by the bound.
    undecided_floor = d_edge - slack - h
    for depth in range(MAX_DEPTH + 1):
        if len(Q) == 0:
            break
        keep = ~failed[owner]
        Q, owner = Q[keep], owner[keep]
        if len(Q) == 0:
            break
        whole = np.ones(m, dtype=bool)          # segments whose pieces at this depth are all examined
        if len(Q) > MAX_PIECES:                 # give up on the rest: they stay undecided (not clear)
            failed[np.unique(owner[MAX_PIECES:])] = True
            whole[np.unique(owner[MAX_PIECES:])] = False
            Q, owner = Q[:MAX_PIECES], owner[:MAX_PIECES]
        e = _control_distance(Q)
        D, _ = obstacles.segment_distance(Q[:, 0], Q[:, 3], C + e + 2 * slack)
        clear = D - slack - e >= C
        np.minimum.at(piece_lower, owner[clear], D[clear] - slack - e[clear])
        floor = np.full(m, np.inf)
        np.minimum.at(floor, owner[~clear], D[~clear] - slack - e[~clear])
        seen = np.zeros(m, dtype=bool)
        seen[owner] = True
        now = seen & whole
        undecided_floor[now] = floor[now]
        # Chords closer than C: measure their end points exactly (points of the curve).
        near = np.flatnonzero(~clear & (D < C + slack))
        if len(near):
            ends = np.concatenate([Q[near, 0], Q[near, 3]])
            who = np.concatenate([owner[near], owner[near]])
            pd, _ = obstacles.point_distance(ends, C + 2 * slack)
            np.minimum.at(measured, who, pd)
            # A curve point within the slack of C is in every piece that holds it, whose chord is then
            # never clear (D <= pd < C + slack): its owner fails now, as it would at MAX_DEPTH after
            # 2^18 bisections (a path along a wall at C + 1e-13, or slack above C: minutes of work).
            bad = who[pd < C + slack]
            failed[bad] = True
        undecided = ~clear
        if depth == MAX_DEPTH:
            failed[np.unique(owner[undecided])] = True
            break
        Q, owner = _bisect(Q[undecided]), np.repeat(owner[undecided], 2)
    sampled = np.zeros(m, dtype=bool)
    sampled[todo] = True
    good = sampled & ~failed
    ok[good] = True
    lower[good] = piece_lower[good]
    lower[failed] = np.minimum(measured[failed], d_edge[failed] + h[failed])
    proven = np.where(ok, lower, np.maximum(0.0, np.minimum(piece_lower, undecided_floor)))
    # Measured: exact distances at the start and the middle of every segment's curve (and the end of
    # the last), beside the points the dense check measured; resolved up to 2C + h_i.
    curve_pts = np.concatenate([B[:, 0], (B[:, 0] + 3 * B[:, 1] + 3 * B[:, 2] + B[:, 3]) / 8, B[-1:, 3]])
    who = np.concatenate([np.arange(m), np.arange(m), [m - 1]])
    pd, _ = obstacles.point_distance(curve_pts, 2 * C + h[who])
    np.minimum.at(measured, who, pd)
    return ClearanceCheck(C, d_edge, h, by_bound, lower, measured, ok, proven)


#: Rounds of clearance refinement (each halves the polygon edges whose curve was not certified).
MAX_CLEARANCE_ROUNDS = 12


def _join_pieces(cert):
    """The whole polygon (points, origin) of a certificate's curve; global segment g is its edge g.

    A closed path split at corners was opened at its first corner (repeated at the end): it comes back
    as the closed polygon starting there (the same loop)."""
    P, O = cert.path.points, cert.point_origin
    if cert.closed and not cert.path.closed:
        P, O = P[:-1], O[:-1]
    return P, O


def _segment_text(cert, g, lines) -> str:
    a, b = cert.segment_origin(int(g))

    def wp(w):
        if w is None:
            return "an inserted point"
        line = lines[w] if 0 <= w < len(lines) and lines[w] else None
        return f"waypoint {w}" + (f" (line {line})" if line else "")

    return f"segment {int(g)} from {wp(a)} to {wp(b)}"


def certify_with_clearance(prep, obstacles: Obstacles, clearance: float, corners: str = "split",
                           overlaps: str = "refine", refine: bool = True,
                           max_rounds: int = MAX_CLEARANCE_ROUNDS):
    """Certify the prepared path (paper §3–5) and its clearance ``C`` from ``obstacles``.

    Where a segment's curve is not certified clear, its polygon edge is halved
    (:func:`toolpath.bounds.refine_edges`: the curve moves toward the planner's validated edge and its
    §4 bound halves) and everything is certified again, up to ``max_rounds``. Raises
    :class:`NotCertifiedError` (exit 4) when a polygon edge itself is closer than C where its curve is
    not clear (no refinement can help), when a waypoint lies inside a watertight obstacle, or when the
    rounds run out. With ``refine=False`` (``toolpath check``) nothing is raised for clearance: the
    outcome is in the returned summary.

    Returns ``(cert, summary)``; the summary is the report's ``clearance`` dict, also set as
    ``cert.clearance``.
    """

    C = float(clearance)
    if not (C > 0 and np.isfinite(C)):
        raise UsageError(f"--clearance must be a positive number, got {clearance}")
    _, lines = input_lines(prep)
    P, O = prep.waypoints.points, input_origin(prep)
    refined, inserted = [], 0
    for round_ in range(max_rounds + 1):
        try:
            cert = certify(P, prep.alpha, prep.closed, corners, overlaps, origin=O,
                           allow_crossings=True, lines=lines)
        except (UsageError, InputError):     # ValueErrors too, but already the user's own message
            raise
        except ValueError as exc:
            raise input_error(exc, prep) from None
        chk = check_clearance([cert.curve], obstacles, C)
        bad = chk.failed
        if len(bad) == 0 or not refine:
            break
        too_close = bad[chk.edge_distance[bad] < C]
        if len(too_close):
            g = int(too_close[np.argmin(chk.edge_distance[too_close])])
            raise NotCertifiedError(
                f"the path is not clear of the obstacles: polygon {_segment_text(cert, g, lines)} is "
                f"{chk.edge_distance[g]:.6g} from "
                f"{obstacles.names[0] if len(obstacles.names) == 1 else 'the obstacles'}"
                f", closer than the required clearance {C:g}"
                + (f" ({len(too_close) - 1} more segment{'s' if len(too_close) > 2 else ''} too close)"
                   if len(too_close) > 1 else ""))
        if round_ == max_rounds:
            g = int(bad[np.argmin(chk.lower[bad])])
            raise NotCertifiedError(
                f"clearance {C:g} not certified after {round_} refinement rounds: "
                f"{_segment_text(cert, g, lines)} (its polygon edge is {chk.edge_distance[g]:.6g} away, "
                f"its curve comes to {chk.lower[g]:.6g}); {len(bad)} segment(s) not certified")
        Pj, Oj = _join_pieces(cert)
        refined.extend(_segment_text(cert, g, lines) for g in bad[:200 - len(refined)])
        P2, mask = bounds.refine_edges(Pj, bad, prep.closed)
        O2 = np.full(len(P2), -1, dtype=np.intp)
        O2[~mask] = Oj
        inserted += int(mask.sum())
        P, O = P2, O2
    summary = clearance_summary(cert, chk, obstacles, inserted, refined, round_)
    cert.clearance = summary
    if refine:
        inside = summary["inside"]
        if inside:
            raise NotCertifiedError(f"the path lies inside obstacle mesh {inside[0]['mesh']} "
                                    f"(waypoint {inside[0]['waypoint']})")
    return cert, summary


def clearance_summary(cert, chk: ClearanceCheck, obstacles: Obstacles, inserted=0, refined=(),
                      rounds=0) -> dict:
    """The report's ``clearance`` dict (see README, "Clearance among obstacles")."""
    # Inside a watertight mesh: a curve certified C > 0 away from every surface never crosses one, so
    # one point per piece decides for the whole piece (and pieces are joined at their corners).
    probes = np.array([c.points[0] for c in cert.pieces[:16]])
    inside = []
    flags = obstacles.inside(probes)
    for k, row in enumerate(flags):
        for j in np.flatnonzero(row):
            w = cert.origin[k][0]
            inside.append({"mesh": obstacles.names[j], "waypoint": int(w) if w >= 0 else None,
                           "piece": k})
    certified = chk.certified and not inside
    m = len(chk.ok)
    return {
        "required": chk.clearance,
        "certified": bool(certified),
        "min_measured": float(np.min(chk.measured)),
        "min_lower_bound": float(np.min(chk.proven)),
        "certified_by_bound": {"count": int(chk.by_bound.sum()), "share": float(chk.by_bound.mean()) if m else 1.0},
        "segments_checked_densely": int((~chk.by_bound).sum()),
        "segments_not_certified": [int(g) for g in chk.failed[:200]],
        "segments_refined": list(refined)[:200],
        "inserted_points": int(inserted),
        "refinement_rounds": int(rounds),
        "min_edge_distance": float(np.min(chk.edge_distance)),
        "inside": inside,
        "meshes": list(obstacles.names),
        "triangles": int(obstacles.n_triangles),
        "watertight": [bool(w) for w in obstacles.watertight],
    }
