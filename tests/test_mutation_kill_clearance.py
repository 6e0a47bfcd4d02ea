"""Mutants of the clearance certification (toolpath/obstacles.py) killed against independent geometry.

Written for issue 21 (``tools/mutation.py --file obstacles.py``): each test checks a primitive or a
decision of the clearance proof against a computation that shares no code with it — exact rational
arithmetic (``fractions``) for segment distances, dense sampling and brute force elsewhere.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from tests.test_mutation_guards_clearance import _box_triangles as _box
from toolpath import clearance as cl
from toolpath import distance as dist
from toolpath import obstacles as ob


def _exact_segment_distance(p0, p1, q0, q1) -> float:
    """Distance of two segments in exact rational arithmetic on the given doubles: |p0 + s·u − q0 − t·v|²
    is a convex quadratic on the unit square, so its minimum is at the interior critical point (if
    the lines are not parallel and it lies in the square) or on an edge of the square (an end point of
    one segment against the other, clamped exactly)."""
    p0, p1, q0, q1 = ([Fraction(float(x)) for x in v] for v in (p0, p1, q0, q1))
    u = [b - a for a, b in zip(p0, p1)]
    v = [b - a for a, b in zip(q0, q1)]
    w = [a - b for a, b in zip(p0, q0)]

    def dot(x, y):
        return sum(i * j for i, j in zip(x, y))

    def d2(s, t):
        D = [wi + s * ui - t * vi for wi, ui, vi in zip(w, u, v)]
        return dot(D, D)

    def clamp(x):
        return min(max(x, Fraction(0)), Fraction(1))

    a, b, c, du, dv = dot(u, u), dot(u, v), dot(v, v), dot(u, w), dot(v, w)
    cands = [d2(s, clamp((b * s + dv) / c) if c else Fraction(0)) for s in (Fraction(0), Fraction(1))]
    cands += [d2(clamp((b * t - du) / a) if a else Fraction(0), t) for t in (Fraction(0), Fraction(1))]
    den = a * c - b * b
    if den > 0:
        s, t = (b * dv - c * du) / den, (a * dv - b * du) / den
        if 0 < s < 1 and 0 < t < 1:
            cands.append(d2(s, t))
    return float(min(cands)) ** 0.5


def _skew_near_parallel_pairs(n, seed):
    """Segments of length ~10 crossing over another at tiny angles (sin θ from 1e-3 down to 1e-9) and
    tiny distances, in random orientations: the closest points are interior to both."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        tilt = 10.0 ** -rng.uniform(2, 8)
        gap = rng.uniform(0, 1e-6) if k % 3 else 0.0
        x0 = rng.uniform(-1, 1)
        P = np.array([[x0, gap, -tilt], [10 + x0, gap, tilt]])
        Q = np.array([[0.0, 0, 0], [10, 0, 0]])
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        P, Q = P @ R + 3.0, Q @ R + 3.0
        out.append((P[0], P[1], Q[0], Q[1]))
    return [np.array(x) for x in zip(*out)]


def test_near_parallel_skew_segments_are_not_overestimated():
    p0, p1, q0, q1 = _skew_near_parallel_pairs(120, 5)
    got = np.sqrt(dist.segment_segment_sq(p0, p1, q0, q1))
    want = np.array([_exact_segment_distance(*x) for x in zip(p0, p1, q0, q1)])
    # Obstacles.slack is 1e-12 of the scale: an overestimate beyond it would be unsound.
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert np.all(got < 2e-6) and np.all(want[::3] < 1e-9)
    # The same pairs in the other order, and against an edge of a triangle (segment_triangle_sq).
    np.testing.assert_allclose(np.sqrt(dist.segment_segment_sq(q0, q1, p0, p1)), want, rtol=0, atol=1e-13)
    side = np.cross(q1 - q0, p1 - p0)
    apex = (q0 + q1) / 2 + 5 * np.cross(side, q1 - q0) / np.linalg.norm(np.cross(side, q1 - q0), axis=1)[:, None]
    tri = np.sqrt(dist.segment_triangle_sq(p0, p1, q0, q1, apex))
    assert np.all(tri <= want + 1e-13)


def test_segment_distances_exact_on_random_and_degenerate_pairs():
    rng = np.random.default_rng(8)
    n = 300
    p0, p1, q0, q1 = (rng.uniform(-4, 4, (n, 3)) for _ in range(4))
    p1[:30] = p0[:30]                                   # points
    q1[30:60] = q0[30:60]
    q0[60:90] = p0[60:90] + rng.uniform(-1, 1, (30, 3))        # parallel (direction scaled by ±2)
    q1[60:90] = q0[60:90] + (p1[60:90] - p0[60:90]) * rng.uniform(-2, 2, (30, 1))
    got = np.sqrt(dist.segment_segment_sq(p0, p1, q0, q1))
    want = np.array([_exact_segment_distance(*x) for x in zip(p0, p1, q0, q1)])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)


# --- certify_with_clearance: its decisions (refine, refuse, give up, inside) ---------------------------
def _box_distance(P, lo, hi):
    """Distance of points to the surface of an axis-aligned box, by its formula (no triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    out = np.maximum(np.maximum(lo - P, P - hi), 0)
    outside = np.sqrt((out ** 2).sum(axis=1))
    inside = np.min(np.concatenate([P - lo, hi - P], axis=1), axis=1)
    return np.where((out > 0).any(axis=1), outside, inside)


def _dense_points(cert, per=400):
    from tests.geometry_util import bezier_points
    pts = [bezier_points(c.bezier, per).reshape(-1, c.dim) for c in cert.pieces]
    P = np.concatenate(pts)
    return np.c_[P, np.zeros(len(P))] if P.shape[1] == 2 else P


def _prep(points, closed=False):
    from toolpath.pipeline import prepare
    from toolpath.waypoints import Waypoints
    return prepare(Waypoints(np.asarray(points, float)), 0.5, closed)


OVERSHOOT = [(0, 0, 0), (10, 0, 0), (10.5, 12, 0), (12, 24, 0)]
BLOCK = ((3, -8, -5), (9.5, -2.05, 5))


def test_refinement_until_clear_against_the_box_formula():
    import pytest

    from toolpath.errors import NotCertifiedError
    C = 2.0
    obs = ob.Obstacles(_box(*BLOCK), ["block"], watertight=[True])
    prep = _prep(OVERSHOOT)
    # As given (check): the plain curve dips below C — the summary says so, nothing is raised.
    cert0, s0 = cl.certify_with_clearance(prep, obs, C, "report", "report", refine=False)
    true0 = _box_distance(_dense_points(cert0), *BLOCK).min()
    assert true0 < C and s0["certified"] is False and s0["segments_not_certified"]
    assert s0["inserted_points"] == 0 and s0["refinement_rounds"] == 0
    assert s0["min_measured"] >= true0 - 1e-9 and s0["min_measured"] < C
    # Refined: clear by the box formula, every waypoint kept in order, the refined segments named.
    cert, s = cl.certify_with_clearance(prep, obs, C)
    true = _box_distance(_dense_points(cert), *BLOCK).min()
    assert s["certified"] is True and true >= C and s["min_lower_bound"] <= true + 1e-9
    assert s["inserted_points"] > 0 and s["refinement_rounds"] >= 1 and s["segments_refined"]
    assert cert.clearance is s and s["inside"] == [] and s["meshes"] == ["block"]
    P = cert.path.points
    kept = [i for i, p in enumerate(P) if any(np.array_equal(p, q) for q in np.asarray(OVERSHOOT, float))]
    assert len(kept) == len(OVERSHOOT) and kept == sorted(kept)
    assert len(P) >= len(OVERSHOOT) + s["inserted_points"]          # (certify may refine overlaps too)
    assert sorted(w for w in cert.point_origin if w >= 0) == [0, 1, 2, 3]
    # No rounds allowed: the same path is refused, naming the segment and the rounds.
    with pytest.raises(NotCertifiedError, match=r"not certified after 0 refinement rounds"):
        cl.certify_with_clearance(prep, obs, C, max_rounds=0)
    # One round more than it needs is as good as many.
    cert2, s2 = cl.certify_with_clearance(prep, obs, C, max_rounds=s["refinement_rounds"])
    assert s2["certified"] and s2["inserted_points"] == s["inserted_points"]
    with pytest.raises(NotCertifiedError):
        cl.certify_with_clearance(prep, obs, C, max_rounds=s["refinement_rounds"] - 1)


def test_edges_too_close_are_refused_and_counted():
    import pytest

    from toolpath.errors import NotCertifiedError, UsageError
    lo, hi = (4, 1.5, -1), (6, 3, 1)
    boxes = [(lo, hi), ((14, 1.7, -1), (16, 3, 1)), ((24, 1.8, -1), (26, 3, 1))]
    T = np.concatenate([_box(*x) for x in boxes])
    pts = [(0, 0, 0), (10, 0, 0), (20, 0.3, 0), (30, 0, 0)]
    # The polygon edges' distances by the box formula on dense edge points: three edges closer than C.
    s = np.linspace(0, 1, 20001)[:, None]
    P = np.asarray(pts, float)
    edge = [min(_box_distance(P[i] + s * (P[i + 1] - P[i]), *x).min() for x in boxes) for i in range(3)]
    assert all(e < 2.0 for e in edge) and int(np.argmin(edge)) == 0
    with pytest.raises(NotCertifiedError) as e:
        cl.certify_with_clearance(_prep(pts), ob.Obstacles(T, ["b"], watertight=[True]), 2.0)
    assert (f"polygon segment 0 from waypoint 0 to waypoint 1 is {min(edge):.6g} from b, closer than the required "
            f"clearance 2 (2 more segments too close)") in str(e.value)
    two = ob.Obstacles(T[:24], ["b", "c"], np.repeat([0, 1], 12), [True, True])
    with pytest.raises(NotCertifiedError, match=r"is 1\.5 from the obstacles, closer .* \(1 more segment too close\)"):
        cl.certify_with_clearance(_prep(pts[:3]), two, 2.0)
    obs = ob.Obstacles(_box(lo, hi), ["b"], watertight=[True])
    with pytest.raises(NotCertifiedError) as e:
        cl.certify_with_clearance(_prep(pts[:2]), obs, 2.0)
    assert str(e.value).endswith("is 1.5 from b, closer than the required clearance 2")
    # Where the edges clear C the same path is certified; below the distance it is too.
    cert, s = cl.certify_with_clearance(_prep(pts[:2]), obs, 1.4)
    assert s["certified"] and s["inserted_points"] == 0 and s["min_edge_distance"] == pytest.approx(1.5)
    assert cl.certify_with_clearance(_prep(pts[:2]), obs, 0.5)[1]["certified"]     # any C > 0 is taken
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(UsageError):
            cl.certify_with_clearance(_prep(pts[:2]), obs, bad)


def test_a_path_inside_a_watertight_box_is_refused_and_reported():
    import pytest

    from toolpath.errors import NotCertifiedError
    lo, hi = (-50, -50, -50), (50, 50, 50)
    pts = [(0, 0, 0), (10, 0, 0), (10, 10, 5)]
    obs = ob.Obstacles(_box(lo, hi), ["big"], watertight=[True])
    assert _box_distance(np.asarray(pts, float), lo, hi).min() > 2          # clear of the surface, inside
    with pytest.raises(NotCertifiedError, match=r"inside obstacle mesh big \(waypoint 0\)"):
        cl.certify_with_clearance(_prep(pts), obs, 2.0)
    cert, s = cl.certify_with_clearance(_prep(pts), obs, 2.0, "report", "report", refine=False)
    assert s["inside"] == [{"mesh": "big", "waypoint": 0, "piece": 0}] and s["certified"] is False
    # The same triangles as an open surface: no inside, clear, certified.
    cert, s = cl.certify_with_clearance(_prep(pts), ob.Obstacles(_box(lo, hi), ["big"]), 2.0)
    assert s["inside"] == [] and s["certified"] is True


def test_thin_triangles_at_small_scales_keep_their_face():
    """Triangles of aspect 1e-7 at sizes 1e-6..1e3 (coordinates in the ordinary frame, not rescaled):
    a segment through an interior point is at distance 0, a point above one at its height — which the
    edges alone (a relative face cut-off gone absolute) would overestimate by a third of the width."""
    rng = np.random.default_rng(12)
    for scale in (1e-6, 1e-3, 1.0, 1e3):
        n = 200
        A = rng.normal(size=(n, 3)) * scale
        B = A + rng.normal(size=(n, 3)) * scale
        u = B - A
        side = np.cross(u, rng.normal(size=(n, 3)))
        side /= np.linalg.norm(side, axis=1)[:, None]
        L = np.linalg.norm(u, axis=1)[:, None]
        C = A + 0.5 * u + 1e-7 * L * side                      # width 1e-7·|AB| at the middle
        X = (A + B + C) / 3                                     # interior: barycentric (⅓, ⅓, ⅓)
        nrm = np.cross(u, side)
        nrm /= np.linalg.norm(nrm, axis=1)[:, None]             # the face normal (side ⊥ u)
        h = 1e-7 * L                                           # as high as the triangle is wide
        through = np.sqrt(dist.segment_triangle_sq(X - h * nrm, X + h * nrm, A, B, C))
        assert np.all(through == 0), scale
        above = np.sqrt(dist.segment_triangle_sq(X + h * nrm, X + h * nrm, A, B, C))
        # (the rounding of C tilts the face by up to ~1e-9 at 1e-6, moving the foot by ~1e-3 of h)
        np.testing.assert_allclose(above, h[:, 0], rtol=1e-2)      # edges alone: √(1 + 1/9)·h


def _point_chord(p, a, b):
    """Distance of points to segments, by the projection clamped to the segment (rows)."""
    d = b - a
    t = np.clip(((p - a) * d).sum(1) / (d * d).sum(1), 0, 1)
    return np.linalg.norm(p - a - t[:, None] * d, axis=1)


def test_control_distance_bounds_the_piece_and_is_the_control_points_distance():
    """e of a Bézier piece is max(dist(Q₁, chord), dist(Q₂, chord)) — at any magnitude (the exactly
    scaled frame where squares would overflow or underflow) — and every point of the piece, by de
    Casteljau, lies within e of its chord (what the dense clearance check rests on)."""
    from tests.geometry_util import bezier_points
    rng = np.random.default_rng(21)
    Q = rng.normal(size=(300, 4, 3))
    Q[:100, 2] = Q[:100, 3] + 0.1 * rng.normal(size=(100, 3))      # Q₂ the far one for some, Q₁ for others
    Q[100:200, 1] = Q[100:200, 0] + 0.1 * rng.normal(size=(100, 3))
    want = np.maximum(_point_chord(Q[:, 1], Q[:, 0], Q[:, 3]), _point_chord(Q[:, 2], Q[:, 0], Q[:, 3]))
    assert (_point_chord(Q[:100, 1], Q[:100, 0], Q[:100, 3]) > want[:100] - 1e-15).all()
    assert (_point_chord(Q[100:200, 2], Q[100:200, 0], Q[100:200, 3]) > want[100:200] - 1e-15).all()
    for scale in (1.0, 2.0 ** 600, 2.0 ** -600, 1e150, 1e-200):
        e = cl._control_distance(Q * scale)
        np.testing.assert_allclose(e, want * scale, rtol=1e-12)
    X = bezier_points(Q, 64)
    d = _point_chord(X.reshape(-1, 3), np.repeat(Q[:, 0], 65, 0), np.repeat(Q[:, 3], 65, 0)).reshape(300, 65)
    assert np.all(d.max(axis=1) <= cl._control_distance(Q) + 1e-12)


def _dense_box_distance(curve, boxes, per=400):
    from tests.geometry_util import bezier_points
    X = bezier_points(dist.lift3(curve.bezier.reshape(-1, curve.dim)).reshape(-1, 4, 3), per)
    d = np.min([_box_distance(X.reshape(-1, 3), *b) for b in boxes], axis=0)
    return d.reshape(X.shape[:2]).min(axis=1)


def test_limits_of_the_dense_check_leave_segments_undecided_never_certified(monkeypatch):
    """With the subdivision depth or the number of pieces cut down, what the check cannot decide is not
    certified: the overshooting segment (its ends ≥ C away, its middle below C by the box formula) and a
    straight run exactly C from a box face (undecidable at any depth) come out not certified."""
    from toolpath.curve import Curve
    C = 2.0
    straight = Curve(np.array([[0.0, 50, 0], [1, 50, 0], [2, 50, 0], [3, 50, 0]]))
    dip = Curve(np.asarray(OVERSHOOT, float))
    boxes = [BLOCK, ((-1, 52, -1), (4, 53, 1))]
    T = np.concatenate([_box(*b) for b in boxes])
    obs = ob.Obstacles(T)
    true = np.concatenate([_dense_box_distance(straight, boxes), _dense_box_distance(dip, boxes)])
    assert np.allclose(true[:3], C) and true[3] < C - 0.05 and np.all(true[4:] > C)
    ends = _box_distance(dist.lift3(dip.bezier[:, [0, 3]].reshape(-1, 3)), *BLOCK)
    assert np.all(ends >= C)                                        # only the middle of segment 3 dips
    monkeypatch.setattr(cl, "MAX_DEPTH", 8)        # (the straight run is cut to the full depth: 2^18 pieces)
    full = cl.check_clearance([straight, dip], obs, C)
    assert not full.ok[3] and np.all(full.ok[4:])
    for depth, pieces in [(0, 1 << 21), (1, 1 << 21), (3, 1 << 21), (8, 3), (8, 4), (8, 7)]:
        monkeypatch.setattr(cl, "MAX_DEPTH", depth)
        monkeypatch.setattr(cl, "MAX_PIECES", pieces)
        chk = cl.check_clearance([straight, dip], obs, C)
        assert np.all(true[chk.ok] >= C - 1e-12), (depth, pieces)   # certified ⇒ really clear
        assert not chk.ok[3] and not chk.certified
        assert chk.failed.tolist() == np.flatnonzero(~chk.ok).tolist()
        assert full.by_bound.any() and np.all(chk.ok[full.by_bound])   # decided by the bound: unaffected
        if pieces == 3:         # the first three pieces (the straight run) fill the limit: 3 and 4 given up
            assert not full.by_bound[4] and full.ok[4] and not chk.ok[4]
        # Lower bounds are proven where certified; elsewhere the smallest distance seen, never above
        # the segment's end points (a measured curve point) nor below the real curve.
        assert np.all(chk.lower[chk.ok] <= true[chk.ok] + 1e-9)
        assert np.all(chk.lower[~chk.ok] >= true[~chk.ok] - 1e-9)
        # measured: the exact distance of (at least) the start and the middle of every segment's curve
        # (de Casteljau at t = 0, ½, 1), the end of the last; resolved up to 2C + h.
        from tests.geometry_util import bezier_points
        B = np.concatenate([dist.lift3(k.bezier.reshape(-1, 3)).reshape(-1, 4, 3) for k in (straight, dip)])
        X = bezier_points(B, 2)
        at = np.min([_box_distance(X[:, j], *b) for b in boxes for j in (0, 1)], axis=0)
        at[-1] = min(at[-1], min(_box_distance(X[-1:, 2], *b)[0] for b in boxes))
        assert np.all(chk.measured <= np.minimum(at, 2 * C + chk.h) + 1e-9)


def test_a_segment_whose_line_but_not_itself_meets_the_face():
    """Both end points above the face (heights 0.5 and 0.8): the line through them meets the triangle,
    the segment does not; its distance is the lower end point's height (the face's plane z = 0)."""
    tri = [np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])]
    for k in (1.0, 3.0, 0.2):                                          # the normal's length k² varies
        A, B, C = (k * t for t in tri)
        P0, P1 = k * np.array([[0.2, 0.2, 0.5]]), k * np.array([[0.3, 0.3, 0.8]])
        np.testing.assert_allclose(np.sqrt(dist.segment_triangle_sq(P0, P1, A, B, C)), [0.5 * k], rtol=1e-12)
        np.testing.assert_allclose(np.sqrt(dist.segment_triangle_sq(P1, P0, A, B, C)), [0.5 * k], rtol=1e-12)


def test_the_bound_certifies_every_segment_whose_edge_is_far_enough():
    """Step 1 of check_clearance: a segment whose polygon edge is at least C + h from the box (by the box
    formula, with a margin) is certified by the bound, at small and at large clearances; its reported
    edge distance is the exact one up to 2C + h."""
    from toolpath import bounds
    from toolpath.curve import Curve
    x = np.linspace(0, 40, 21)
    c = Curve(np.column_stack([x, 0.8 * np.sin(0.4 * x), 0.2 * np.cos(x)]))
    box = ((10, 3, -2), (14, 6, 2))
    obs = ob.Obstacles(_box(*box))
    h = bounds.deviation_bounds(c)
    s = np.linspace(0, 1, 4001)[:, None]
    B = c.bezier
    edge = np.array([_box_distance(B[i, 0] + s * (B[i, 3] - B[i, 0]), *box).min() for i in range(len(B))])
    seen = 0
    for C in (0.3, 1.0, 2.5, 5.0, 12.0):
        chk = cl.check_clearance([c], obs, C)
        far = edge - h >= C + 1e-6
        near = edge - h < C - 1e-6
        assert np.all(chk.by_bound[far]) and not np.any(chk.by_bound[near])
        seen += far.sum() * near.sum() > 0
        exact = edge < 2 * C + h - 1e-6
        np.testing.assert_allclose(chk.edge_distance[exact], edge[exact], rtol=1e-6)
        assert np.all(chk.edge_distance[~exact] >= np.minimum(edge[~exact], 2 * C + h[~exact]) - 1e-6)
    assert seen >= 2


def test_a_curve_starting_too_close_is_not_certified():
    """A straight run (collinear waypoints: the curve is the polygon) starting 1 from a box: not clear at
    C = 1.2 (its first point is 1 away, by the box formula), clear at C = 0.9; neither by the bound."""
    from toolpath.curve import Curve
    c = Curve(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]))
    box = ((-5, -2, -2), (-1, 2, 2))
    obs = ob.Obstacles(_box(*box))
    true = _dense_box_distance(c, [box])
    assert true[0] == 1.0 and np.all(true[1:] >= 2)
    chk = cl.check_clearance([c], obs, 1.2)
    assert not chk.ok[0] and np.all(chk.ok[1:]) and not chk.by_bound[0]
    assert chk.measured[0] == 1.0 and chk.lower[0] == 1.0
    chk = cl.check_clearance([c], obs, 0.9)
    assert chk.certified and chk.lower[0] <= 1.0


def test_lower_bounds_of_a_curve_bulging_toward_the_box_stay_below_it():
    """The overshooting segment bulges toward the box's flat face, past its chord, and is convex there (a
    chord of a piece around its lowest point passes farther from the face than the curve): certified
    densely at C a little below its real distance (box formula, 2000 points per segment), its proven
    lower bound lies between C and that distance — the chord's distance less e, not the chord's."""
    from toolpath.curve import Curve
    c = Curve(np.asarray(OVERSHOOT, float))
    wide = ((3, -8, -5), (14, -2.05, 5))
    true = _dense_box_distance(c, [wide], per=2000)
    for margin in (0.05, 0.01, 0.002):
        C = true[0] - margin
        chk = cl.check_clearance([c], ob.Obstacles(_box(*wide)), C)
        assert chk.ok[0] and not chk.by_bound[0]
        assert np.all(chk.lower[chk.ok] >= C) and np.all(chk.lower[chk.ok] <= true[chk.ok] + 1e-9)
        assert chk.measured[0] >= true[0] - 1e-9
