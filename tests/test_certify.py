"""Certification rules (§3, §5) on paths with known answers, and end to end against dense sampling."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import random_walk
from tests.geometry_util import dense_polyline, polyline_self_intersects, tally_certified_crossings
from tests.shapes import clean_contour, figure_eight, hairpin, helix_ramp, tight_spiral, smooth_random_path
from toolpath.certify import certify
from toolpath.pairs import candidate_pairs, regions_overlap
from toolpath.rules import corner_violations, hulls_meet_only_at_joint
from toolpath.curve import Curve
from toolpath.errors import NotCertifiedError


def crosses(cert) -> bool:
    pts = dense_polyline([c.bezier for c in cert.pieces])
    closed = len(cert.pieces) == 1 and cert.pieces[0].closed
    if np.array_equal(pts[0], pts[-1]):          # a closed path split at corners: ends meet at a corner
        pts, closed = pts[:-1], True
    return polyline_self_intersects(pts, closed)


def test_clean_contour_and_helix_certified():
    assert certify(clean_contour(), closed=True).certified
    c = certify(helix_ramp())
    assert c.certified and c.max_deviation_bound > 0


def test_hairpin_reported_exactly_at_its_corner():
    P, corner = hairpin(30)
    c = certify(P)
    assert [w for w, _ in c.corner_violations] == [corner]
    assert np.degrees(c.corner_violations[0][1]) == pytest.approx(30.0)
    assert not c.certified
    fixed = certify(P, corners="split", overlaps="refine")
    assert fixed.certified and len(fixed.pieces) == 2
    assert np.allclose(fixed.pieces[0].points[-1], P[corner])
    assert not crosses(fixed)
    with pytest.raises(NotCertifiedError, match=f"waypoint {corner}"):
        certify(P, corners="error")


def test_spiral_overlaps_without_corner_violation_and_refines():
    P = tight_spiral()
    c = certify(P)
    assert not c.corner_violations and len(c.overlap_pairs) and not len(c.crossing_pairs)
    assert not c.certified
    fixed = certify(P, corners="split", overlaps="refine")
    assert fixed.certified and fixed.inserted_points > 0
    kept = np.concatenate(fixed.origin)
    assert set(range(len(P))) <= set(kept[kept >= 0].tolist())
    assert np.allclose(fixed.pieces[0].points[kept >= 0], P)      # every waypoint kept, in order
    assert not crosses(fixed)
    with pytest.raises(NotCertifiedError):
        certify(P, overlaps="error")


def test_figure_eight_reported_and_refused():
    P = figure_eight()
    c = certify(P, closed=True)
    assert not c.certified and len(c.crossing_pairs)
    with pytest.raises(NotCertifiedError, match="crosses itself"):
        certify(P, closed=True, corners="split", overlaps="refine")


def test_closed_path_split_at_single_corner():
    # a teardrop: one sharp vertex in a closed loop becomes one open piece from the corner to itself
    t = np.linspace(-(np.pi - 0.6), np.pi - 0.6, 30)
    P = np.vstack([[[-25.0, 0.0]], np.column_stack([10 * np.cos(t), 10 * np.sin(t)])])
    at, _ = corner_violations(P, True)
    c = certify(P, closed=True, corners="split", overlaps="refine")
    assert 0 in at and c.certified and all(not p.closed for p in c.pieces)
    assert not crosses(c)


def test_sweep_finds_exactly_the_overlapping_pairs_of_brute_force():
    rng = np.random.default_rng(3)
    a = rng.uniform(0, 100, (400, 2))
    b = a + rng.normal(0, 4, (400, 2))
    r = rng.uniform(0, 2, 400)
    i, j = np.triu_indices(400, 1)
    brute = np.column_stack([i, j])
    truth = brute[regions_overlap(a, b, r, brute)]
    from toolpath.curve import edge_lengths
    cand = candidate_pairs(0.5 * (a + b), 0.5 * edge_lengths(b - a) + r)
    found = cand[regions_overlap(a, b, r, cand)]
    assert {tuple(p) for p in truth} == {tuple(p) for p in found}


@pytest.mark.parametrize("dim", [2, 3])
def test_sort_and_sweep_equals_brute_force_box_pairs(dim):
    from toolpath.pairs import region_boxes, sweep_pairs
    rng = np.random.default_rng(dim)
    a = np.cumsum(rng.normal(0, 3, (500, dim)), axis=0)
    b = a + rng.normal(0, 3, (500, dim))
    r = rng.uniform(0, 1, 500)
    lo, hi = region_boxes(a, b, r)
    i, j = np.triu_indices(500, 1)
    meet = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    truth = {(int(p), int(q)) for p, q in zip(i[meet], j[meet])}
    found = sweep_pairs(lo, hi, limit=10**7)
    assert {tuple(map(int, p)) for p in found} == truth
    assert sweep_pairs(lo, hi, limit=10) is None          # too dense: the caller falls back


def test_box_overlap_test_is_sound_against_dense_points():
    # boxes as point clouds: if the exact SAT says apart, no sampled points of the two boxes coincide in area
    rng = np.random.default_rng(5)
    for _ in range(200):
        a = rng.uniform(0, 10, (2, 2))
        b = a + rng.normal(0, 3, (2, 2))
        r = rng.uniform(0.01, 1.5, 2)
        pair = np.array([[0, 1]])
        over = regions_overlap(a, b, r, pair)[0]
        u = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
        v = np.column_stack([-u[:, 1], u[:, 0]])
        s = np.linspace(0, 1, 60)
        w = np.linspace(-1, 1, 60)
        S, W = np.meshgrid(s, w)
        pts0 = a[0] + S.ravel()[:, None] * (b[0] - a[0]) + (W.ravel() * r[0])[:, None] * v[0]
        # is any point of box 0 inside box 1?
        rel = pts0 - a[1]
        L1 = np.linalg.norm(b[1] - a[1])
        inside = ((rel @ u[1] >= 0) & (rel @ u[1] <= L1) & (np.abs(rel @ v[1]) <= r[1])).any()
        if inside:
            assert over


def test_split_corner_hull_test_is_exact_on_known_cases():
    # two straight segments meeting at angle phi: the hulls are the segments, apart unless phi == 0
    def seg(p, q):
        return np.array([p, p + (q - p) / 3, p + 2 * (q - p) / 3, q])
    X = np.zeros(2)
    first = np.array([seg(np.array([5.0, 0.0]), X)] * 2)
    second = np.array([seg(X, np.array([5 * np.cos(0.2), 5 * np.sin(0.2)])),
                       seg(X, np.array([5.0, 0.0]))])
    assert hulls_meet_only_at_joint(first, second).tolist() == [True, False]


def _smooth_random_path(n, seed):
    return smooth_random_path(n, seed)


def _end_to_end(seeds, n):
    def cases():
        for seed in seeds:
            P = _smooth_random_path(n, seed) if seed % 2 else random_walk(n, 2, 8.0, seed)
            yield f"seed {seed}", certify(P).certified, Curve(P).bezier

    return tally_certified_crossings(cases())


def test_every_certified_random_path_is_free_of_crossings():
    certified, uncert, _ = _end_to_end(range(120), 14)
    assert certified >= 10 and uncert >= 10


@pytest.mark.slow
def test_every_certified_random_path_is_free_of_crossings_bulk(capsys):
    certified, uncert, uncert_cross = _end_to_end(range(1000, 2500), 16)
    assert certified >= 100
    with capsys.disabled():
        print(f"\nend to end: {certified} certified (none crossing), {uncert} uncertified of which "
              f"{uncert_cross} really cross ({uncert_cross / max(uncert, 1):.1%})")


def test_refined_random_paths_keep_waypoints_and_do_not_cross():
    for seed in range(30):
        P = _smooth_random_path(14, 100 + seed)
        try:
            c = certify(P, corners="split", overlaps="refine")
        except NotCertifiedError as exc:
            assert "crosses itself" in str(exc)
            continue
        assert c.certified
        kept = [o[o >= 0] for o in c.origin]
        assert np.array_equal(np.unique(np.concatenate(kept)), np.arange(len(P)))
        assert not crosses(c)


def test_alpha_below_half_never_certified_and_other_alpha_checked():
    P = clean_contour()
    assert not certify(P, alpha=0.3, closed=True).certified
    assert "unbounded" in certify(P, alpha=0.3, closed=True).notes[0]
    assert certify(P, alpha=0.75, closed=True).certified


@pytest.mark.parametrize("dim", [2, 3])
def test_hull_separation_agrees_with_a_linear_program(dim):
    """The vectorized split-corner test (candidate normals, then the interior of the dual cone from
    its extreme rays) decides exactly as a linear program asked for a strictly separating plane."""
    from scipy.optimize import linprog
    rng = np.random.default_rng(dim)
    k = 600
    first = rng.normal(size=(k, 4, dim))
    second = rng.normal(size=(k, 4, dim))
    second[:, 0] = first[:, 3]
    fast = hulls_meet_only_at_joint(first, second)
    X = first[:, 3]
    ref = []
    for q in range(k):
        g1 = first[q, :3] - X[q]
        g2 = second[q, 1:] - X[q]
        u1 = g1 / np.linalg.norm(g1, axis=1, keepdims=True)
        u2 = g2 / np.linalg.norm(g2, axis=1, keepdims=True)
        A = np.vstack([np.hstack([u1, np.ones((3, 1))]), np.hstack([-u2, np.ones((3, 1))])])
        c = np.zeros(dim + 1)
        c[-1] = -1.0
        r = linprog(c, A_ub=A, b_ub=np.zeros(6), bounds=[(-1, 1)] * dim + [(None, 1)], method="highs")
        ref.append(r.status == 0 and -r.fun > 1e-9)
    ref = np.array(ref)
    assert 0.05 * k < ref.sum() < 0.95 * k                 # both outcomes are well represented
    assert np.array_equal(fast, ref)


def test_single_precision_boxes_still_contain():
    """The broad phase keeps boxes in float32 rounded outward: never smaller than the float64 box,
    whatever the magnitude (beyond float32's range they become infinite, still containing)."""
    from toolpath.pairs import _outward32
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.normal(size=5000) * 10.0 ** rng.uniform(-300, 150, 5000),
                        [0.0, -0.0, 1e150, -1e150, 3.4e38, -3.4e38, 1e-45, -1e-45]])
    assert (_outward32(x, -np.inf).astype(float) <= x).all()
    assert (_outward32(x, np.inf).astype(float) >= x).all()
