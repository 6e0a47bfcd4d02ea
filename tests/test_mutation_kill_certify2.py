"""Kill tests for the mutants of ``toolpath/certify.py``'s ``certify`` and ``_certify`` (``python
tools/mutation.py --file certify.py --function certify --function _certify``, issue 21, stop 27).

Each checks the certifier's contract against something computed here: the policies' spelling, the
refusal of edges near the subnormal range, exact invariance under scaling by powers of two (the frame
argument of :mod:`toolpath.frame`: a path far out must give the bits of the same path at ordinary
magnitudes, scaled back), the corner list against angles computed here, the refinement's bookkeeping
(inserted points, origins, breaks at the corners, rounds) against its definition, and the incremental
re-check of later rounds against a fresh check of the refined polygon.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np
import pytest

from tests.geometry_util import dense_polyline, polyline_self_intersects
from tests.shapes import clean_contour, figure_eight, hairpin, smooth_random_path, tight_spiral
from toolpath import certify as certify_module
from toolpath import passes
from toolpath.certify import CORNER_POLICIES, MAX_INSERT_FACTOR, OVERLAP_POLICIES, REFINE_FLOOR, certify
from toolpath.errors import NotCertifiedError, UsageError
from toolpath.frame import MIN_EDGE, MagnitudeError


def _angles(P, closed):
    """Interior angle (radians) at every vertex, by arccos of the unit edge directions (independent)."""
    n = len(P)
    idx = range(n) if closed else range(1, n - 1)
    out = {}
    for v in idx:
        a, b = P[(v - 1) % n] - P[v], P[(v + 1) % n] - P[v]
        a, b = a / math.hypot(*a), b / math.hypot(*b)           # unit arms first (hypot: no underflow)
        out[v] = float(np.arccos(np.clip(a @ b, -1, 1)))
    return out


def _crosses(cert) -> bool:
    pts = dense_polyline([c.bezier for c in cert.pieces])
    closed = len(cert.pieces) == 1 and cert.pieces[0].closed
    if np.array_equal(pts[0], pts[-1]):
        pts, closed = pts[:-1], True
    return polyline_self_intersects(pts, closed)


def test_policies_are_checked_by_name():
    P = clean_contour(40)
    for bad in ("Split", "refine", "", "warn"):
        if bad in CORNER_POLICIES:
            continue
        with pytest.raises(UsageError, match="corners policy"):
            certify(P, closed=True, corners=bad)
    for bad in ("Refine", "split", ""):
        if bad in OVERLAP_POLICIES:
            continue
        with pytest.raises(UsageError, match="overlaps policy"):
            certify(P, closed=True, overlaps=bad)
    for c in CORNER_POLICIES:
        for o in OVERLAP_POLICIES:
            assert certify(P, closed=True, corners=c, overlaps=o).certified


def test_edges_below_min_edge_are_refused_only_in_a_tiny_frame():
    # A tiny path (frame scaled up by 2^k > 0): an edge below MIN_EDGE names its far waypoint.
    s = 3e-300
    short = 0.05 * MIN_EDGE / 2.0 ** -1000 * 2.0 ** -1000          # 5 % of MIN_EDGE
    P = np.array([[0, 0], [s, 0], [s, short], [0, s]])
    assert np.hypot(*(P[2] - P[1])) < MIN_EDGE < min(np.hypot(*(P[1] - P[0])), np.hypot(*(P[3] - P[2])))
    with pytest.raises(MagnitudeError, match="waypoints 1 and 2 ") as e:
        certify(P)
    assert e.value.index == 2
    # The closing edge of a closed path counts; it does not exist on the open path.
    Q = np.array([[0, 0], [s, 0], [s, s], [short, 0.0]])
    with pytest.raises(MagnitudeError, match="waypoints 3 and 0 ") as e:
        certify(Q, closed=True)
    assert e.value.index == 0
    assert np.hypot(*(Q[3] - Q[0])) < MIN_EDGE
    certify(Q)                                                      # no error: every open edge is long
    # An edge of exactly MIN_EDGE is not below it: accepted.
    E = np.array([[0, 0], [s, 0], [s, MIN_EDGE], [0, s]])
    assert np.hypot(*(E[2] - E[1])) == MIN_EDGE
    certify(E)
    # In an ordinary frame (k = 0) the same short edge is no magnitude problem: no MagnitudeError.
    R = np.array([[0, 0], [1.0, 0], [1.0, short], [0, 1.0]])
    certify(R)


def _scaled_equal(a, b, j):
    """Certificate ``b`` of the points scaled by 2^j equals ``a`` scaled: the frame argument, exactly."""
    assert b.certified == a.certified and b.rounds == a.rounds and b.inserted_points == a.inserted_points
    assert np.array_equal(b.path.points, np.ldexp(a.path.points, j))
    assert np.array_equal(b.point_origin, a.point_origin)
    assert np.array_equal(b.path.breaks, a.path.breaks) and b.path.closed == a.path.closed
    assert b.max_deviation_bound == np.ldexp(a.max_deviation_bound, j)
    assert np.array_equal(b.overlap_pairs, a.overlap_pairs)
    assert b.corner_violations == a.corner_violations


@pytest.mark.parametrize("j", [-900, -600, 400, 440])
def test_far_magnitudes_give_the_ordinary_certificate_scaled_exactly(j):
    P = tight_spiral() / 8                       # largest magnitude in [1/2, 2): its own frame at k = 0
    assert 0.5 <= np.abs(P).max() < 2
    a = certify(P, corners="split", overlaps="refine")
    b = certify(np.ldexp(P, j), corners="split", overlaps="refine")
    assert a.certified and a.inserted_points > 0
    _scaled_equal(a, b, j)
    assert not _crosses(a)                       # (dense sampling at 2^-900 would underflow)
    H, corner = hairpin(30)
    H = H / 64
    a = certify(H, corners="split", overlaps="refine")
    b = certify(np.ldexp(H, j), corners="split", overlaps="refine")
    assert a.corners_split and len(a.pieces) == 2
    _scaled_equal(a, b, j)
    # unchanged path: the certificate's points are the input itself, in its units
    C = clean_contour(40) / 64
    Cj = np.ldexp(C, j)
    b = certify(Cj, closed=True)
    assert b.certified and np.array_equal(b.path.points, Cj) and b.max_deviation_bound > 0


def test_refinement_that_reaches_the_floor_names_the_edge_in_input_units():
    # Two non-adjacent parallel edges 1e-9 apart (1e-10 of the diagonal): refinement halves them until an
    # edge to be halved is at most REFINE_FLOOR of the diagonal, then refuses, naming that edge's length
    # in the input's units. The edges it halved were longer than the floor: the one named is within a
    # factor 2 below it. (At 2^490, 2^-500 and 2^-830 the same, scaled.)
    # (away from the origin: the floor is relative to the extent of the path, not to its position)
    P = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 1.0], [5.0, 1.0], [5.0, 1e-9], [2.0, 1e-9], [2.0, 3.0]])
    P = P + [96.0, -64.0]
    for j in (0, 490, -500, -830):   # 2^490·100 ≈ 3e149: inside the range (1e150); 2^-830: squares underflow
        Pj = np.ldexp(P, j)
        diag = float(np.ldexp(np.linalg.norm(P.max(axis=0) - P.min(axis=0)), j))   # exact scaling: no underflow
        with pytest.raises(NotCertifiedError, match="refinement has reached edges of") as e:
            certify(Pj, overlaps="refine")
        got = float(re.search(r"edges of ([0-9.e+-]+) \(", str(e.value)).group(1))
        assert 0.499 * REFINE_FLOOR * diag <= got <= REFINE_FLOOR * diag * 1.001, (j, got, diag)
        inserted = int(re.search(r"\((\d+) points inserted in (\d+) rounds", str(e.value)).group(1))
        assert inserted > 0
        # and the pairs still overlapping are named (non-adjacent pairs, as the global rule has them)
        named = re.findall(r"segment (\d+) \([^)]*\) and segment (\d+)", str(e.value))
        assert named and all(int(j) - int(i) >= 2 for i, j in named)


def test_alpha_notes_name_the_rule_that_applies():
    P = clean_contour(40)
    assert certify(P, closed=True).notes == []                  # α = ½: the paper's case, nothing to note
    low = certify(P, alpha=0.3, closed=True)
    assert not low.certified and "never certified" in low.notes[0] and len(low.notes) == 1
    # under the ignore policies too: the alpha note is the only one (no empty reason put before it)
    assert certify(P, alpha=0.3, closed=True, corners="ignore", overlaps="ignore").notes == low.notes
    for a in (0.6, 0.75, 1.0):
        c = certify(P, alpha=a, closed=True)
        assert c.certified and len(c.notes) == 1 and "exact hull tests" in c.notes[0]


def _with_corners(n):
    """A polyline of n spikes (each tip a 20° corner) along a line, and the tips' indices."""
    pts, tips = [[0.0, 0.0]], []
    for k in range(n):
        x = 30.0 * k
        pts += [[x + 10, 0.0], [x + 13.5, 20.0], [x + 17, 0.0]]
        tips.append(len(pts) - 2)
    pts.append([30.0 * n + 10, 0.0])
    return np.array(pts), tips


@pytest.mark.parametrize("n", [1, 2, 8, 9])
def test_corner_list_and_its_error_message(n):
    P, tips = _with_corners(n)
    ang = _angles(P, False)
    sharp = sorted(v for v, a in ang.items() if a <= np.pi / 3)
    assert sharp == tips
    origin = np.arange(len(P)) + 100
    c = certify(P, origin=origin)
    assert [w for w, _ in c.corner_violations] == [t + 100 for t in tips]
    assert np.allclose([a for _, a in c.corner_violations], [ang[t] for t in tips], rtol=1e-12)
    assert not c.certified and not c.corners_split
    lines = np.arange(len(P)) + 7
    with pytest.raises(NotCertifiedError) as e:
        certify(P, corners="error", lines=lines)
    msg = str(e.value)
    head = f"{n} corner{'s' if n > 1 else ''} at or below 60° "
    assert msg.startswith(head), msg
    named = re.findall(r"waypoint (\d+) \(line (\d+)\) \(([0-9.]+)°\)", msg)
    assert [int(w) for w, _, _ in named] == tips[:8]
    assert [int(l) for _, l, _ in named] == [t + 7 for t in tips[:8]]
    assert [float(d) for _, _, d in named] == [round(np.degrees(ang[t]), 1) for t in tips[:8]]
    assert msg.endswith(f" and {n - 8} more") if n > 8 else "more" not in msg
    # the corners the caller already found are the ones used
    c = certify(P, corners_found=(np.array([tips[0]]), np.array([0.25])))
    assert c.corner_violations == [(tips[0], 0.25)]
    assert certify(P, corners_found=(np.empty(0, dtype=np.intp), np.empty(0)), corners="error").corner_violations == []


def test_split_only_when_asked_and_there_are_corners():
    P = clean_contour(40)
    c = certify(P, closed=True, corners="split")
    assert c.certified and not c.corners_split and c.n_pieces == 1 and c.path.closed
    H, corner = hairpin(30)
    for policy in ("report", "ignore"):
        c = certify(H, corners=policy)
        assert not c.corners_split and not c.certified and c.n_pieces == 1
    c = certify(H, corners="split")
    assert c.corners_split and c.n_pieces == 2 and c.path.breaks.tolist() == [corner]


def _check_bookkeeping(P, closed, cert):
    """The refined certificate against its definition: every waypoint kept in order with its index, the
    inserted ones counted, breaks at corner waypoints, and the verdict equal to a fresh full check of the
    final polygon (no carried regions, no incremental pair list)."""
    o = cert.point_origin
    assert cert.inserted_points == int((o < 0).sum()) and set(o[o < 0].tolist()) <= {-1}
    kept = o[o >= 0]
    pts = cert.path.points
    if cert.corners_split and closed:                     # opened at its first corner: that one repeated
        assert kept[0] == kept[-1] and np.array_equal(pts[0], pts[-1])
        kept, kp = kept[:-1], pts[o >= 0][:-1]
        start = int(kept[0])
        assert kept.tolist() == [(start + i) % len(P) for i in range(len(P))]
        assert np.array_equal(kp, P[kept])
    else:
        assert kept.tolist() == list(range(len(P))) and np.array_equal(pts[o >= 0], P)
    corners = {w for w, _ in cert.corner_violations}
    if cert.corners_split:
        assert {int(o[b]) for b in cert.path.breaks} | ({int(o[0])} if closed else set()) == corners
    fresh = passes.check_once(cert.path, passes.Layout(cert.path, cert.corners_split and closed), cert.alpha,
                              None, None)
    assert np.array_equal(fresh.overlap_pairs, cert.overlap_pairs)
    assert fresh.joins_failed == cert.joins_failed and fresh.adjacent_failed == cert.adjacent_failed
    assert fresh.local == cert.local and fresh.max_deviation_bound == cert.max_deviation_bound


def test_refinement_bookkeeping_open_closed_split_and_at_other_alpha():
    cases = [(tight_spiral(), False, 0.5), (tight_spiral(turns=3, n=30), False, 0.75),
             (smooth_random_path(8, 210, turn=3.0, ratio=6), False, 0.5)]     # a failed join, refined
    for seed, closed in ((6, False), (12, False), (26, True), (27, False), (37, False), (49, True), (55, False),
                         (64, False)):
        # refined and split (37, 64: also the edge that starts at a corner, which moves no break)
        cases.append((smooth_random_path(20, seed, turn=2.2, ratio=3), closed, 0.5))
    refined = split = 0
    for P, closed, alpha in cases:
        try:
            c = certify(P, alpha=alpha, closed=closed, corners="split", overlaps="refine")
        except NotCertifiedError:
            continue
        _check_bookkeeping(P, closed, c)
        refined += c.inserted_points > 0
        split += c.corners_split
        assert c.certified and not _crosses(c)
    assert refined >= 9 and split >= 8


def test_max_rounds_is_the_number_of_rounds_allowed():
    P = tight_spiral()
    full = certify(P, overlaps="refine")
    R = full.rounds
    assert full.certified and R >= 2
    assert certify(P, overlaps="refine", max_rounds=R).rounds == R
    report = {tuple(p) for p in certify(P).overlap_pairs.tolist()}
    for r in (R - 1, 0):
        with pytest.raises(NotCertifiedError, match=f"still overlap after {r} refinement rounds") as e:
            certify(P, overlaps="refine", max_rounds=r)
        named = {(int(i), int(j)) for i, j in re.findall(r"segment (\d+) \(waypoint[^)]*\) and segment (\d+)",
                                                        str(e.value))}
        assert named and all(j - i >= 2 for i, j in named)
        if r == 0:                               # before any refinement: the pairs the report lists
            assert named <= report


def test_policies_on_crossing_overlapping_and_local_findings():
    F = figure_eight()
    for policy in ("refine", "error"):
        with pytest.raises(NotCertifiedError, match="touches or crosses itself"):
            certify(F, closed=True, overlaps=policy)
    rep = certify(F, closed=True)
    assert len(rep.crossing_pairs) and not rep.certified and rep.notes == []
    ign = certify(F, closed=True, corners="ignore", overlaps="ignore")
    assert not ign.certified and "; the control polygon crosses itself: segment" in ign.notes[0]
    ok = certify(F, closed=True, overlaps="refine", allow_crossings=True)
    assert ok.crossings_allowed and ok.certified and "crosses itself" in ok.notes[-1]
    assert ok.notes[-1].endswith("exempt from the global rule, clearance is certified")
    noted = {(int(i), int(j)) for i, j in re.findall(r"segments (\d+) and (\d+) \(waypoints", ok.notes[-1])}
    assert noted and noted <= _polygon_crossings(F, True)
    S = tight_spiral()
    with pytest.raises(NotCertifiedError, match="bounding regions of non-adjacent segments overlap") as e:
        certify(S, overlaps="error")
    named = {(int(i), int(j)) for i, j in re.findall(r"segment (\d+) \([^)]*\) and segment (\d+)", str(e.value))}
    assert named and named <= {tuple(p) for p in certify(S).overlap_pairs.tolist()}
    ign = certify(S, corners="ignore", overlaps="ignore")
    assert ign.rounds == 0 and ign.inserted_points == 0 and ign.notes[0].startswith("bounding regions overlap")
    assert certify(S, corners="ignore", overlaps="report").notes == []
    th = np.radians(75)
    L = np.array([[0.15 * np.cos(th), 0.15 * np.sin(th)], [0, 0], [1, 0], [1.6, 0.5]])
    with pytest.raises(NotCertifiedError, match="local rule"):
        certify(L, alpha=1.0, overlaps="error")
    for policy in ("ignore", "refine"):
        c = certify(L, alpha=1.0, corners="ignore", overlaps=policy)
        assert c.local == [1] and not c.certified and c.notes[0].startswith("local rule")
    H, corner = hairpin(30)
    c = certify(H, corners="ignore", overlaps="ignore")
    assert c.notes[0].startswith("1 corner(s) at or below 60° left unsplit")


def test_a_failed_join_is_reported_and_refined():
    P = smooth_random_path(8, 210, turn=3.0, ratio=6)              # one split corner whose hull test fails
    c = certify(P, corners="split")
    assert c.corners_split and c.joins_failed and not len(c.overlap_pairs) and not c.certified
    with pytest.raises(NotCertifiedError, match="adjacent segments are not certified free of crossings") as e:
        certify(P, corners="split", overlaps="error")
    named = [(int(i), int(j)) for i, j in re.findall(r"segment (\d+) \([^)]*\) and segment (\d+)", str(e.value))]
    assert named == [tuple(p) for p in c.joins_failed]
    r = certify(P, corners="split", overlaps="refine")
    assert r.certified and r.inserted_points > 0 and not r.joins_failed
    _check_bookkeeping(P, False, r)


def test_refinement_budget_is_exactly_max_insert_factor_times_n_plus_1000(monkeypatch):
    # 320 waypoints whose regions overlap turn after turn: T midpoints, more than 1000 + n and fewer than
    # the default budget MAX_INSERT_FACTOR · n + 1000. With the factor set (exactly, as a fraction) so that
    # the budget is T the same refinement is allowed; at T − 1 it is refused before exceeding the budget.
    P = tight_spiral(turns=40, n=320)
    n = len(P)
    c = certify(P, overlaps="refine")
    T = c.inserted_points
    assert c.certified and 1000 + n < T < MAX_INSERT_FACTOR * n + 1000
    assert T == int((c.point_origin < 0).sum())
    monkeypatch.setattr(certify_module, "MAX_INSERT_FACTOR", Fraction(T - 1000, n))
    exact = certify(P, overlaps="refine")
    assert exact.certified and exact.inserted_points == T
    monkeypatch.setattr(certify_module, "MAX_INSERT_FACTOR", Fraction(T - 1001, n))
    with pytest.raises(NotCertifiedError, match=r"still overlap after \d+ refinement rounds") as e:
        certify(P, overlaps="refine")
    done = int(re.search(r"\((\d+) points inserted\)", str(e.value)).group(1))
    assert 0 < done <= T - 1


def _polygon_crossings(P, closed):
    """Non-adjacent polygon edge pairs that cross or touch (exact orientation tests on the floats)."""
    n = len(P)
    m = n if closed else n - 1
    E = [(P[i], P[(i + 1) % n]) for i in range(m)]

    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    out = set()
    for i in range(m):
        for j in range(i + 2, m):
            if closed and i == 0 and j == m - 1:
                continue
            (a, b), (c, d) = E[i], E[j]
            if orient(a, b, c) * orient(a, b, d) <= 0 and orient(c, d, a) * orient(c, d, b) <= 0:
                out.add((i, j))
    return out


def test_a_crossing_polygon_is_refused_naming_its_crossing_edges():
    F = figure_eight()
    crossing = _polygon_crossings(F, True)
    assert crossing
    with pytest.raises(NotCertifiedError) as e:
        certify(F, closed=True, overlaps="refine")
    named = {(int(i), int(j)) for i, j in re.findall(r"segment (\d+) \(waypoint \d+ to waypoint \d+\) and "
                                                    r"segment (\d+)", str(e.value))}
    assert named and named <= crossing


def test_invalid_paths_are_refused_by_the_curve_checks_before_any_rule():
    # The first round builds (checks) the path: its errors are the Curve's, whatever the rules would do.
    with pytest.raises(ValueError, match="needs at least 2 distinct waypoints, got 1"):
        certify(np.array([[0.0, 0.0]]))
    with pytest.raises(ValueError, match="needs at least 3 distinct waypoints, got 2"):
        certify(np.array([[0.0, 0.0], [1.0, 0.0]]), closed=True)
    with pytest.raises(ValueError, match="waypoints 1 and 2 coincide"):
        certify(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 1.0]]))


def test_an_open_split_path_whose_ends_cross_is_refused_naming_them():
    # The first and last edges of an open path are not adjacent, even with a split corner between them:
    # their crossing is a crossing of the polygon (kills treating the open path as wrapping around).
    P = np.array([[0, -2.0], [0, 2], [3, 4], [6, 6], [9, 4], [9.2, 0.5], [7, 3], [4, 0.5], [2, 0.3], [-2, 0.2]])
    crossing = _polygon_crossings(P, False)
    assert (0, len(P) - 2) in crossing
    c = certify(P, corners="split")
    assert c.corners_split and not c.certified
    with pytest.raises(NotCertifiedError, match="touches or crosses itself") as e:
        certify(P, corners="split", overlaps="refine")
    named = {(int(i), int(j)) for i, j in re.findall(r"segment (\d+) \([^)]*\) and segment (\d+)", str(e.value))}
    assert named and named <= crossing


def test_a_right_angle_between_tiny_axis_aligned_edges_in_an_ordinary_frame():
    # Edges of 2^-600 along the axes beside a unit edge (frame k = 0): each arm must be scaled by its own
    # largest component (a component of 0 is no scale), else |a × b| = 2^-1200 underflows to 0 and the
    # right angle reads as 0° (rules._power_scaled).
    t = 2.0 ** -600
    P = np.array([[-1.0, 0.0], [0.0, 0.0], [t, 0.0], [t, t], [t, 1.0]])
    ang = _angles(P, False)
    assert ang[2] == pytest.approx(np.pi / 2) and min(ang.values()) > np.pi / 3
    c = certify(P)
    assert c.corner_violations == []


@pytest.mark.parametrize("points, words", [
    ([], "shape"),
    ([[0.0, 0.0], [1e151, 0.0], [2e151, 1.0]], "within"),       # the frame's scaling would hide it
    ([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]], "finite"),
])
def test_certify_refuses_what_no_curve_can_be_built_on(points, words):
    # Before: [] raised IndexError, and coordinates beyond 1e150 were certified, their certificate's
    # curve then failing on first use.
    with pytest.raises(ValueError, match=words):
        certify(points, 0.5, False, "split", "refine")


def test_alpha_note_shows_alpha_as_given():
    # {:g} printed 0.9999999 as "1": the note then named a different curve than the one certified.
    notes = certify(clean_contour(40), alpha=0.9999999, closed=True, overlaps="ignore").notes
    assert any(n.startswith("alpha 0.9999999 != 1/2") for n in notes), notes


def test_refinement_refuses_at_once_when_an_overlapping_edge_is_already_at_the_floor():
    # The floor is tested on the edges to be halved: here the path's last edge, 1e-11 long (1e-12 of the
    # diagonal, below REFINE_FLOOR), lies 1e-9 over segment 0 before any point is inserted. (Testing the
    # edge before it, 1 long, went on refining.)
    P = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 1.0], [5.0, 1.0], [5.0, 1e-9], [4.99999999999, 1e-9]])
    with pytest.raises(NotCertifiedError, match=r"reached edges of 1e-11 \(0 points inserted in 0 rounds\)"):
        certify(P, overlaps="refine")
