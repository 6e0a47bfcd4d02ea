"""Guards against the mutants of issue 21: each test fails when one line of the soundness code changes.

The mutants the issue found alive, and what kills each here (or in tests/test_oracles.py):

* non-adjacent pairs from ``j − i ≤ 2``: :func:`test_segments_two_apart_are_tested_by_check`;
* the re-clamp of ``s`` in the segment distance dropped: ``test_segment_distances_equal_an_exact_case_analysis``;
* the regions' end caps dropped: ``test_every_region_contains_the_dense_curve_of_its_segment``;
* ``adjacent_failed`` left out of ``certified``: :func:`test_certified_is_false_for_every_single_finding`;
* the corner threshold at 48°: ``test_corner_rule_at_59_9_and_exactly_pi_over_3_and_60_1_degrees``;
* the piece offset dropped in multi-piece ``--count``: ``test_library_count_over_pieces_against_quadrature``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_cli
from toolpath.certify import Certificate, certify
from toolpath.path import Path


def _clean_certificate(**fields) -> Certificate:
    P = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.5], [3.0, 0.4]])
    cert = Certificate(0.5, False, path=Path(P, 0.5, False))
    for k, v in fields.items():
        setattr(cert, k, v)
    return cert


@pytest.mark.parametrize("field, value", [
    ("local", [1]),
    ("overlap_pairs", np.array([[0, 2]])),
    ("crossing_pairs", np.array([[0, 2]])),
    ("joins_failed", [(0, 1)]),
    ("adjacent_failed", [(1, 2)]),
    ("corner_violations", [(1, 0.5)]),
    ("alpha", 0.49),
])
def test_certified_is_false_for_every_single_finding(field, value):
    assert _clean_certificate().certified
    assert not _clean_certificate(**{field: value}).certified


def test_certified_allows_crossings_only_when_told_and_corners_only_when_split():
    crossing = np.array([[0, 2]])
    assert _clean_certificate(crossing_pairs=crossing, crossings_allowed=True).certified
    assert _clean_certificate(corner_violations=[(1, 0.5)], corners_split=True).certified


def test_segments_two_apart_are_tested_by_check(tmp_path):
    # Issue 21: both angles 70°; segments 0 and 2 cross. `check` must say so (exit 4).
    f = tmp_path / "two_apart.csv"
    f.write_text("x,y\n-10,0\n10,0\n6.58,9.40\n-8.74,-3.46\n")
    proc = run_cli("check", f, "--json")
    assert proc.returncode == 4, proc.stdout + proc.stderr
    report = json.loads(proc.stdout)
    assert not report["certified"] and report["corners"]["violations"] == []


# --- fast end-to-end cases and exact tests against independent computations ----------------------------
def test_clean_closed_and_3d_paths_are_certified():
    from tests.shapes import clean_contour, helix_ramp
    for alpha in (0.5, 0.75, 1.0):
        assert certify(clean_contour(40), alpha=alpha, closed=True).certified, alpha   # the wrap is adjacent
        assert certify(helix_ramp(80), alpha=alpha).certified, alpha
    # A closed triangle with corners of 45°, 45° and 90°: split at the two sharp ones, two pieces.
    c = certify(np.array([[0.0, 0.0], [4.0, 0.0], [2.0, 2.0]]), closed=True, corners="split", overlaps="refine")
    assert c.certified and c.n_pieces == 2 and [w for w, _ in c.corner_violations] == [0, 1]


def _box_corners(a, b, r):
    u = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
    n = np.column_stack([-u[:, 1], u[:, 0]]) * r[:, None]
    return np.stack([a - n, b - n, b + n, a + n], axis=1)                 # (m, 4, 2), counter-clockwise


def _inside_convex(p, poly):
    e = np.roll(poly, -1, axis=0) - poly
    w = p - poly
    return bool(np.all(e[:, 0] * w[:, 1] - e[:, 1] * w[:, 0] >= -1e-12))


def test_regions_overlap_against_polygon_and_capsule_geometry():
    from tests.test_oracles import _segment_distance_oracle
    from toolpath.pairs import regions_overlap
    rng = np.random.default_rng(21)
    for dim in (2, 3):
        k = 600
        a = rng.uniform(0, 10, (2 * k, dim))
        a[k:] = a[:k] + rng.uniform(-2, 2, (k, dim))
        b = a + rng.normal(size=(2 * k, dim)) * rng.uniform(0.2, 4, (2 * k, 1))
        r = rng.uniform(0.05, 1.2, 2 * k)
        pairs = np.column_stack([np.arange(k), np.arange(k, 2 * k)])
        got = regions_overlap(a, b, r, pairs)
        i, j = pairs[:, 0], pairs[:, 1]
        if dim == 3:
            want = _segment_distance_oracle(a[i], b[i], a[j], b[j]) <= r[i] + r[j]
        else:
            C = _box_corners(a, b, r)
            want = np.zeros(k, dtype=bool)
            for q, (x, y) in enumerate(pairs):
                ex = [(C[x, s], C[x, (s + 1) % 4]) for s in range(4)]
                ey = [(C[y, s], C[y, (s + 1) % 4]) for s in range(4)]
                p0, p1, q0, q1 = (np.array(v) for v in zip(*[(e[0], e[1], f[0], f[1]) for e in ex for f in ey]))
                want[q] = (_segment_distance_oracle(p0, p1, q0, q1).min() <= 1e-12
                           or _inside_convex(C[x, 0], C[y]) or _inside_convex(C[y, 0], C[x]))
        assert 0.2 * k < want.sum() < 0.8 * k, want.sum()                  # both answers well represented
        assert np.array_equal(got, want), np.flatnonzero(got != want)[:5]
    # Exactly touching regions overlap (sound: touching counts): 2D boxes side by side and corner to
    # corner, 3D capsules side by side and end to end; apart by a little, they do not.
    pairs = np.array([[0, 1], [1, 2], [0, 3]])
    a = np.array([[0.0, 0.0], [0.0, 3.0], [2.0, 0.0], [3.0, -1.0]])
    b = np.array([[2.0, 0.0], [2.0, 3.0], [0.0, 0.0], [3.0, -4.0]])
    assert regions_overlap(a, b, np.array([1.0, 2.0, 1.0, 1.0]), pairs).tolist() == [True] * 3
    assert regions_overlap(a, b, np.array([1.0, 1.9, 1.0, 0.9]), pairs).tolist() == [False] * 3
    a3 = np.array([[0.0, 0, 0], [0, 3, 0], [2, 0, 0], [5, 0, 0]])
    b3 = np.array([[2.0, 0, 0], [2, 3, 0], [0, 0, 0], [7, 0, 0]])
    assert regions_overlap(a3, b3, np.array([1.0, 2.0, 1.0, 2.0]), pairs).tolist() == [True] * 3
    assert regions_overlap(a3, b3, np.array([1.0, 1.9, 1.0, 1.9]), pairs).tolist() == [False] * 3


def test_candidate_phases_find_every_meeting_pair():
    from toolpath.pairs import (boxes_meet, candidate_pairs, candidate_pairs_of, region_boxes, regions_overlap,
                                sweep_pairs)
    rng = np.random.default_rng(5)
    for dim in (2, 3):
        n = 300
        a = rng.uniform(0, 30, (n, dim))
        b = a + rng.normal(size=(n, dim))
        r = rng.uniform(0.05, 1.5, n)
        lo, hi = region_boxes(a, b, r)
        np.testing.assert_array_equal(lo, np.minimum(a, b) - r[:, None])
        np.testing.assert_array_equal(hi, np.maximum(a, b) + r[:, None])
        ii, jj = np.triu_indices(n, 1)
        meet = np.all((lo[ii] <= hi[jj]) & (lo[jj] <= hi[ii]), axis=1)
        brute = {(int(x), int(y)) for x, y in zip(ii[meet], jj[meet])}
        assert 50 < len(brute) < len(ii) // 4
        sw = sweep_pairs(lo, hi, 10 ** 6, block=64)
        assert sorted(map(tuple, sw.tolist())) == sorted(brute)
        assert sweep_pairs(lo, hi, len(brute) // 4) is None               # too dense: handed on
        keep = sweep_pairs(lo, hi, 10 ** 6, keep=lambda p: p[:, 1] - p[:, 0] > 5)
        assert sorted(map(tuple, keep.tolist())) == sorted(p for p in brute if p[1] - p[0] > 5)
        allp = np.column_stack([ii, jj])
        assert np.array_equal(boxes_meet(a, b, r, allp, chunk=1000), meet)
        centers, radii = 0.5 * (a + b), 0.5 * np.linalg.norm(b - a, axis=1) + r
        # The balls contain the regions: every pair of overlapping regions is a candidate.
        over = regions_overlap(a, b, r, allp)
        exact = {(int(x), int(y)) for x, y in allp[over]}
        assert len(exact) > 30
        cand = {tuple(p) for p in candidate_pairs(centers, radii).tolist()}
        assert exact <= cand
        active = np.array([3, 50, 299])
        of = {tuple(p) for p in candidate_pairs_of(centers, radii, active).tolist()}
        assert {p for p in exact if p[0] in active or p[1] in active} <= of
        assert all(p[0] < p[1] for p in of)


def test_single_precision_boxes_contain_the_double_ones():
    from toolpath.pairs import _outward32
    x = np.random.default_rng(2).normal(size=1000) * 10.0 ** np.random.default_rng(3).integers(-30, 30, 1000)
    lo, hi = _outward32(x, -np.inf), _outward32(x, np.inf)
    assert lo.dtype == np.float32 and np.all(lo.astype(float) <= x) and np.all(hi.astype(float) >= x)
    assert np.all(hi.astype(float) - lo.astype(float) <= 4 * np.spacing(np.abs(x).astype(np.float32)))


def test_changed_segments_after_refinement_include_every_neighbour():
    from toolpath.certify import _changed_after
    todo = np.array([2, 5, 9])                  # edges halved; new numbering: each earlier halving adds 1
    got = _changed_after(todo, 13 + 3, closed=False)
    # Edge e becomes e' = e + (halvings before) and e' + 1; its neighbours e' − 1 and e' + 2 change too.
    want = sorted({x for e, k in zip(todo, range(3)) for x in range(e + k - 1, e + k + 3)})
    assert got.tolist() == want
    assert _changed_after(np.array([0, 12]), 15, closed=True).tolist() == [0, 1, 2, 12, 13, 14]
    assert _changed_after(np.array([0]), 5, closed=False).tolist() == [0, 1, 2]


def test_local_rule_exactly_at_theorem_2s_boundary():
    from toolpath import bounds
    from toolpath.rules import local_violations
    from toolpath.curve import Curve
    # A Bézier form given directly: B1 on B0 (allowed, Theorem 3's case), B1 behind B0 (a violation),
    # B2 on B3 (allowed), B2 beyond B3, B1 at B3 (violations).
    B = np.array([[[0, 0], [0, 0], [2, 1], [3, 0]],
                  [[0, 0], [-0.1, 1], [2, 1], [3, 0]],
                  [[0, 0], [1, 1], [3, 0], [3, 0]],
                  [[0, 0], [1, 1], [3.1, 1], [3, 0]],
                  [[0, 0], [3, 1], [2, 1], [3, 0]],
                  [[0, 0], [1, 1], [0, 1], [3, 0]],
                  [[0, 0], [1, -1], [2, 1], [3, 0]]], dtype=float)
    f = bounds.frame(B)
    assert local_violations(Curve(np.zeros((2, 2)) + [[0, 0], [1, 0]]), f).tolist() == [1, 3, 4, 5]


def test_frame_in_chunks_equals_frame_at_once():
    from toolpath import bounds
    from toolpath.curve import Curve
    from tests.conftest import random_walk
    for dim in (2, 3):
        c = Curve(random_walk(12, dim, 10.0, 8), alpha=0.75)
        whole = bounds.frame(c)
        for chunk in (1, 3, 5):
            part = bounds.frame(c, chunk=chunk)
            for x, y in zip(whole, part):
                np.testing.assert_array_equal(x, y)


def _independent_extents(B):
    """Lateral half-width and axial overshoots of the module docstring, from the Bézier points directly:
    ¾ of the interior points' distances to the line B₀B₃ and of their axial overshoots."""
    E = B[:, 3] - B[:, 0]
    L = np.linalg.norm(E, axis=1)
    u = E / L[:, None]
    x = np.einsum("mkd,md->mk", B[:, 1:3] - B[:, None, 0], u)
    y = np.linalg.norm(B[:, 1:3] - B[:, None, 0] - x[..., None] * u[:, None], axis=2)
    return L, 0.75 * y.max(axis=1), 0.75 * np.maximum(0, -x.min(axis=1)), 0.75 * np.maximum(0, x.max(axis=1) - L)


@pytest.mark.parametrize("alpha", [0.5, 2 / 3, 0.75, 1.0])
def test_segment_extents_tight_and_loose_against_their_formulas(alpha):
    from toolpath import bounds
    from toolpath.curve import Curve
    from tests.conftest import random_walk
    for dim in (2, 3):
        c = Curve(random_walk(30, dim, 40.0, 12), alpha=alpha)
        L, lat, before, after = _independent_extents(c.bezier)
        ext = bounds.segment_extents(c)
        tol = 1e-12 * L
        assert np.all(np.abs(ext.lateral - lat - 1e-9 * L) <= tol)
        assert np.all(np.abs(ext.before - np.where(before > 0, before + 1e-9 * L, 0)) <= tol)
        assert np.all(np.abs(ext.after - np.where(after > 0, after + 1e-9 * L, 0)) <= tol)
        if alpha > 0.5:
            assert (before > 0).any() and (after > 0).any()
        # Loose: Eq. 6 and Eq. 8's suprema times the edge (¼ at α = ½ and 1, ⅛ at α = ⅔; caps 0 at ½,
        # ⅓ at 1), ¾ of the cap.
        c6 = {0.5: 0.25, 2 / 3: 0.125, 1.0: 0.25}.get(alpha, bounds.loose_line_constant(alpha))
        c8 = {0.5: 0.0, 1.0: 1 / 3}.get(alpha, bounds.cap_constant(alpha))
        loose = bounds.segment_extents(c, tight=False)
        np.testing.assert_allclose(loose.lateral, (c6 + 1e-9) * L, rtol=1e-11)
        np.testing.assert_allclose(loose.before, (0.75 * c8 + 1e-9) * L, rtol=1e-11)
        np.testing.assert_allclose(loose.after, (0.75 * c8 + 1e-9) * L, rtol=1e-11)
        assert np.all(ext.lateral <= loose.lateral) and np.all(ext.before <= loose.before + 1e-12)
        # The deviation bound: the smaller of √(lateral² + overshoot²) and the control-hull bound.
        h = bounds.deviation_bounds(c)
        cyl = np.sqrt(ext.lateral ** 2 + np.maximum(ext.before, ext.after) ** 2)
        hull = np.maximum(*(_point_segment_np(c.bezier[:, k], c.bezier[:, 0], c.bezier[:, 3]) for k in (1, 2)))
        np.testing.assert_allclose(h, np.minimum(cyl, hull * (1 + 1e-9) + 1e-9 * L), rtol=1e-9)
        assert (cyl < hull).any()
        np.testing.assert_allclose(bounds.deviation_bounds(c, tight=False),
                                   np.sqrt(loose.lateral ** 2 + loose.before ** 2), rtol=1e-12)


def _point_segment_np(p, a, b):
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
    return np.linalg.norm(p - a - t[:, None] * d, axis=1)


def test_bounding_regions_are_the_edges_moved_out_by_the_caps():
    from toolpath import bounds
    from toolpath.curve import Curve
    from tests.conftest import random_walk
    c = Curve(random_walk(20, 3, 40.0, 2), alpha=1.0)
    ext = bounds.region_extents(c, bounds.segment_extents(c))   # grown by the ends' rounding
    reg = bounds.bounding_regions(c)
    u = c.edges / np.linalg.norm(c.edges, axis=1)[:, None]
    np.testing.assert_allclose(reg.a, c.points[:-1] - ext.before[:, None] * u, atol=1e-12)
    np.testing.assert_allclose(reg.b, c.points[1:] + ext.after[:, None] * u, atol=1e-12)
    np.testing.assert_array_equal(reg.radius, ext.lateral)


def test_deviation_bound_takes_the_hull_where_it_is_smaller():
    from toolpath import bounds
    # B₁ far to the side (y = 1), B₂ far beyond B₃ (overshoot 1): the cylinder form gives ¾·√2 ≈ 1.06,
    # the control hull 1 (both points at distance 1 from the edge).
    B = np.array([[[0.0, 0.0], [1.0, 1.0], [5.0, 0.0], [4.0, 0.0]]])
    f = bounds.frame(B)
    h = bounds.deviation_bounds(None, True, f)
    assert abs(h[0] - 1.0) <= 1e-8
    np.testing.assert_allclose(bounds.hull_bounds(B), [1.0], rtol=1e-8)
    ext = bounds.segment_extents(None, True, f)
    np.testing.assert_allclose([ext.lateral[0], ext.before[0], ext.after[0]], [0.75, 0.0, 0.75], rtol=1e-8)


def test_corner_violations_in_chunks_equal_all_at_once():
    from tests.conftest import random_walk
    from toolpath.rules import corner_violations, vertex_angles
    P = random_walk(60, 2, 3.0, 4)
    for closed in (False, True):
        at, ang = corner_violations(P, closed)
        assert 5 < len(at) < 50
        v, a = vertex_angles(P, closed)
        assert v.tolist() == (list(range(60)) if closed else list(range(1, 59)))
        assert at.tolist() == v[a <= np.pi / 3].tolist()       # the prefilter drops no violation
        for chunk in (1, 4, 7):
            at2, ang2 = corner_violations(P, closed, chunk=chunk)
            assert at2.tolist() == at.tolist() and np.array_equal(ang2, ang)
    assert vertex_angles(P[:2], False)[0].tolist() == []


def test_layout_of_adjacent_pairs_and_joins():
    from toolpath.passes import Layout
    P = np.column_stack([np.arange(11.0), np.sin(np.arange(11.0))])
    lay = Layout(Path(P, 0.75, False, breaks=np.array([3, 7])), False)
    assert lay.joins.tolist() == [[2, 3], [6, 7]]
    assert lay.inner(0, 10).tolist() == [[g, g + 1] for g in range(9) if g + 1 not in (3, 7)]
    assert lay.inner(4, 8).tolist() == [[4, 5], [5, 6], [7, 8]]
    pairs = np.array([[0, 1], [0, 2], [0, 9], [3, 4], [2, 5]])
    assert lay.non_adjacent(pairs).tolist() == [False, True, True, False, True]
    closed = Layout(Path(P, 0.75, True), False)
    assert closed.m == 11 and closed.joins.tolist() == []
    assert closed.inner(8, 11).tolist() == [[8, 9], [9, 10], [10, 0]]
    assert closed.inner(0, 5).tolist() == [[g, g + 1] for g in range(5)]
    assert closed.non_adjacent(np.array([[0, 10], [0, 9], [1, 10]])).tolist() == [False, True, True]
    split = Layout(Path(P, 0.5, False, breaks=np.array([5])), True)    # a closed path opened at a corner
    assert split.joins.tolist() == [[4, 5], [9, 0]]
    assert split.non_adjacent(np.array([[0, 9], [0, 8]])).tolist() == [False, True]


def test_hull_bound_is_inflated_exactly_as_documented():
    from toolpath import bounds
    from toolpath.curve import Curve
    from tests.conftest import random_walk
    # Rounding safety: max(dist(B₁, edge), dist(B₂, edge)) · (1 + SAFETY) + SAFETY · L, nothing more or less.
    c = Curve(random_walk(25, 3, 30.0, 6), alpha=1.0)
    B = c.bezier
    L = np.linalg.norm(B[:, 3] - B[:, 0], axis=1)
    d = np.maximum(_point_segment_np(B[:, 1], B[:, 0], B[:, 3]), _point_segment_np(B[:, 2], B[:, 0], B[:, 3]))
    np.testing.assert_allclose(bounds.hull_bounds(c), d * (1 + 1e-9) + 1e-9 * L, rtol=1e-13)
    np.testing.assert_allclose(bounds.hull_bounds(B), d * (1 + 1e-9) + 1e-9 * L, rtol=1e-13)


@pytest.mark.parametrize("alpha", [0.55, 0.6, 2 / 3, 0.75, 0.9])
def test_section_4_constants_against_an_independent_supremum(alpha):
    """sup over r of Eq. 6 (r^{1−α} / (4 (1 + r^α))) and of Eq. 8 (√(r² − r^{4α}) / (3 r^α (1 + r^α))),
    found by bounded minimisation over log r: the package's constants are at least these (sound) and at
    most a hair above."""
    from scipy.optimize import minimize_scalar
    from toolpath import bounds

    def sup(f):
        grid = np.linspace(-30, 30, 6001)
        k = int(np.argmax(f(np.exp(grid))))
        res = minimize_scalar(lambda x: -f(np.exp(x)), bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 6000)]),
                              method="bounded", options={"xatol": 1e-12})
        return max(-res.fun, float(f(np.exp(grid)).max()))

    eq6 = sup(lambda r: r ** (1 - alpha) / (4 * (1 + r ** alpha)))
    eq8 = sup(lambda r: np.sqrt(np.maximum(0.0, r * r - r ** (4 * alpha))) / (3 * r ** alpha * (1 + r ** alpha)))
    c6, c8 = bounds.loose_line_constant(alpha), bounds.cap_constant(alpha)
    assert eq6 <= c6 <= eq6 * (1 + 1e-9)
    assert eq8 <= c8 <= eq8 * (1 + 1e-5)
    assert eq8 > 0.01


def test_section_4_constants_at_the_special_alphas_exactly():
    from toolpath import bounds
    assert bounds.cap_constant(0.5) == 0.0 and bounds.cap_constant(1.0) == 1 / 3
    assert bounds.loose_line_constant(0.5) == 0.25 and bounds.loose_line_constant(1.0) == 0.25
    assert bounds.loose_line_constant(0.49) == bounds.cap_constant(0.49) == float("inf")


@pytest.mark.parametrize("scale", [1e-7, 1e6])
def test_segment_distances_at_any_scale_and_from_lists(scale):
    from tests.test_oracles import _random_segment_pairs, _segment_distance_oracle
    from toolpath import bounds
    a0, a1, b0, b1 = (x * scale for x in _random_segment_pairs(800, 3, 31))
    np.testing.assert_allclose(bounds.segment_distances(a0, a1, b0, b1), _segment_distance_oracle(a0, a1, b0, b1),
                               rtol=0, atol=1e-9 * scale)
    got = bounds.segment_distances(a0[:5].tolist(), a1[:5].tolist(), b0[:5].tolist(), b1[:5].tolist())
    np.testing.assert_allclose(got, _segment_distance_oracle(a0[:5], a1[:5], b0[:5], b1[:5]), atol=1e-9 * scale)


def test_nearly_parallel_crossing_segments_are_as_close_as_they_are():
    # 3D segments at an angle of 8e-8 rad whose projections cross: the distance is the offset h = 1e-9,
    # not the ~4e-8 between their first end points (what a parallel fallback gives).
    from toolpath import bounds
    k, h = 0.8e-7, 1e-9
    d = bounds.segment_distances(np.array([[0, 0, 0.0]]), np.array([[1, 0, 0.0]]),
                                 np.array([[0, -k / 2, h]]), np.array([[1, k / 2, h]]))
    assert d[0] <= h + 1e-10          # rounding of s (~3e-11 here) stays far below SAFETY = 1e-9 of the length
