"""Independent oracles for the geometry the certificate rests on (issue 21).

Each test compares toolpath's soundness code with a second computation that shares none of its code:
closest points of two segments by an exact case analysis, curve points by de Casteljau
(``tests/geometry_util``), self-crossings by orientation tests, arc lengths by ``scipy.integrate.quad``.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.shapes import smooth_random_path
from tests.conftest import random_walk
from tests.geometry_util import bezier_points, dense_polyline, polyline_self_intersects, tally_certified_crossings
from toolpath import bounds
from toolpath.certify import certify
from toolpath.rules import corner_violations
from toolpath.curve import Curve

ALPHAS = [0.5, 0.6, 2 / 3, 0.75, 1.0]


# --- segment–segment distance ------------------------------------------------------------------------
def _point_segment(p, a, b):
    """Distance of points p to segments [a, b] (rows), degenerate segments included."""
    d = b - a
    dd = (d * d).sum(axis=1)
    t = np.where(dd > 0, ((p - a) * d).sum(axis=1) / np.where(dd > 0, dd, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * d), axis=1)


def _segment_distance_oracle(a0, a1, b0, b1):
    """Exact distance of two segments by cases: |a0 + s u − (b0 + t v)|² is convex on the unit square, so
    its minimum is either at an interior critical point (the 2×2 normal equations, where the segments are
    not parallel) or on the square's boundary, i.e. the distance of an end point to the other segment."""
    ends = np.stack([_point_segment(a0, b0, b1), _point_segment(a1, b0, b1),
                     _point_segment(b0, a0, a1), _point_segment(b1, a0, a1)]).min(axis=0)
    u, v, w = a1 - a0, b1 - b0, a0 - b0
    uu, vv, uv = (u * u).sum(1), (v * v).sum(1), (u * v).sum(1)
    uw, vw = (u * w).sum(1), (v * w).sum(1)
    det = uu * vv - uv * uv
    ok = det > 0                 # any candidate in the square is a real distance: only the minimum matters
    safe = np.where(ok, det, 1.0)
    s = (uv * vw - vv * uw) / safe
    t = (uu * vw - uv * uw) / safe
    inside = ok & (s > 0) & (s < 1) & (t > 0) & (t < 1)
    inner = np.linalg.norm(w + s[:, None] * u - t[:, None] * v, axis=1)
    return np.where(inside, np.minimum(inner, ends), ends)


def _random_segment_pairs(n, dim, seed):
    rng = np.random.default_rng(seed)
    a0, a1, b0, b1 = (rng.uniform(-5, 5, size=(n, dim)) for _ in range(4))
    k = n // 8
    a1[:k] = a0[:k]                                        # a degenerate (a point)
    b1[k:2 * k] = b0[k:2 * k]                              # b degenerate
    a1[2 * k:3 * k] = a0[2 * k:3 * k]
    b1[2 * k:3 * k] = b0[2 * k:3 * k]                      # both points
    d = a1[3 * k:4 * k] - a0[3 * k:4 * k]                  # parallel, offset
    b0[3 * k:4 * k] = a0[3 * k:4 * k] + rng.uniform(-1, 1, size=(k, dim))
    b1[3 * k:4 * k] = b0[3 * k:4 * k] + d * rng.uniform(-2, 2, size=(k, 1))
    d = a1[4 * k:5 * k] - a0[4 * k:5 * k]                  # collinear
    b0[4 * k:5 * k] = a0[4 * k:5 * k] + d * rng.uniform(-2, 2, size=(k, 1))
    b1[4 * k:5 * k] = a0[4 * k:5 * k] + d * rng.uniform(-2, 2, size=(k, 1))
    return a0, a1, b0, b1


@pytest.mark.parametrize("dim", [2, 3])
def test_segment_distances_equal_an_exact_case_analysis(dim):
    a0, a1, b0, b1 = _random_segment_pairs(4000, dim, 11 + dim)
    got = bounds.segment_distances(a0, a1, b0, b1)
    want = _segment_distance_oracle(a0, a1, b0, b1)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # The pairs are varied enough that every branch matters: many minima are at an end of one segment
    # with the other's closest point inside (the re-clamp), many at interior points of both.
    assert (want < 1e-9).sum() < len(want) // 2


def test_segment_distances_against_dense_sampling_and_in_both_orders():
    a0, a1, b0, b1 = _random_segment_pairs(300, 3, 5)
    s = np.linspace(0, 1, 2001)
    dense = np.array([_point_segment(p0 + s[:, None] * (p1 - p0), np.repeat(q0[None], len(s), 0),
                                     np.repeat(q1[None], len(s), 0)).min()
                      for p0, p1, q0, q1 in zip(a0, a1, b0, b1)])
    got = bounds.segment_distances(a0, a1, b0, b1)
    assert np.all(got <= dense + 1e-12)                     # never an overestimate (soundness)
    assert np.all(got >= dense - 1e-2 * np.linalg.norm(a1 - a0, axis=1) - 1e-12)
    np.testing.assert_allclose(bounds.segment_distances(b0, b1, a0, a1), got, atol=1e-9)
    np.testing.assert_allclose(bounds.segment_distances(a1, a0, b1, b0), got, atol=1e-9)


def test_segment_distance_known_values():
    got = bounds.segment_distances(np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]),
                                   np.array([[1.0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 0]]),
                                   np.array([[0.5, 1, 0], [2, 0, 1], [0, 3, 4], [3, 0, 0]]),
                                   np.array([[0.5, 2, 0], [3, 0, 1], [0, 3, 4], [4, 0, 0]]))
    np.testing.assert_allclose(got, [1.0, np.sqrt(2.0), 5.0, 2.0], atol=1e-15)


# --- every region contains its segment's curve ----------------------------------------------------------
def _paths(dim):
    """Random walks whose edge lengths vary by up to 40×, so that neighbour ratios r (Eq. 7–8) far from 1
    and sharp angles give end caps for α > ½."""
    return [random_walk(40, dim, 40.0, seed) for seed in range(6)] + \
           [random_walk(40, dim, 3.0, 100 + seed) for seed in range(2)]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("tight", [True, False])
def test_every_region_contains_the_dense_curve_of_its_segment(alpha, dim, tight):
    overshoot = 0.0
    for P in _paths(dim):
        for closed in (False, True):
            c = Curve(P, alpha=alpha, closed=closed)
            reg = bounds.bounding_regions(c, tight)
            X = bezier_points(c.bezier, 200)                                   # (m, 201, d)
            L = np.linalg.norm(reg.b - reg.a, axis=1)
            u = (reg.b - reg.a) / L[:, None]
            rel = X - reg.a[:, None, :]
            axial = np.einsum("mkd,md->mk", rel, u)
            lateral = np.linalg.norm(rel - axial[..., None] * u[:, None, :], axis=2)
            eps = 1e-12 * (np.abs(P).max() + 1)
            assert np.all(axial >= -eps) and np.all(axial <= L[:, None] + eps)   # the caps
            assert np.all(lateral <= reg.radius[:, None] + eps)                 # the box / cylinder
            # How far the curve runs beyond its edge's ends (what the caps are for).
            B = c.bezier
            e = B[:, 3] - B[:, 0]
            le = np.linalg.norm(e, axis=1)
            ax0 = np.einsum("mkd,md->mk", X - B[:, None, 0], e / le[:, None])
            overshoot = max(overshoot, float(np.max(np.maximum(-ax0, ax0 - le[:, None]) / le[:, None])))
            # And the deviation bound holds against the distance to the finite edge.
            h = bounds.deviation_bounds(c, tight)
            dist = _point_segment(X.reshape(-1, dim), np.repeat(B[:, 0], X.shape[1], 0),
                                  np.repeat(B[:, 3], X.shape[1], 0)).reshape(X.shape[:2])
            assert np.all(dist.max(axis=1) <= h)
    if alpha > 0.5:
        assert overshoot > 1e-3, "no segment of these paths needs an end cap: the test would be vacuous"
    else:
        assert overshoot <= 1e-12                   # Theorem 3 / Eq. 8: no caps at α = ½


# --- corners at, below and above π/3 ---------------------------------------------------------------------
def _corner(theta, dim=2, scale=1.0, turn=0.0):
    a = np.array([np.cos(turn), np.sin(turn)])
    b = np.array([np.cos(turn + theta), np.sin(turn + theta)])
    P = scale * np.array([3 * a, [0.0, 0.0], 2 * b])
    if dim == 3:
        P = np.column_stack([P, np.zeros(3)]) @ np.linalg.qr(np.arange(1.0, 10.0).reshape(3, 3) ** 1.5)[0]
    return P


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("turn", [0.0, 0.3, 2.0, -1.1])
def test_corner_rule_at_59_9_and_exactly_pi_over_3_and_60_1_degrees(dim, turn):
    for deg, bad in [(50.0, True), (55.0, True), (59.9, True), (60.1, False), (75.0, False)]:
        at, ang = corner_violations(_corner(np.radians(deg), dim, 7.0, turn), False)
        assert (len(at) == 1) == bad, deg
        if bad:
            assert at[0] == 1 and abs(np.degrees(ang[0]) - deg) < 1e-9
        assert certify(_corner(np.radians(deg), dim, 7.0, turn)).certified != bad
    # Exactly π/3 (to rounding) is a violation: the paper's rule is strict, angle > π/3 (§5).
    at, ang = corner_violations(_corner(np.pi / 3, dim, 7.0, turn), False)
    assert list(at) == [1] and abs(ang[0] - np.pi / 3) < 1e-12
    assert not certify(_corner(np.pi / 3, dim, 7.0, turn)).certified


def test_exact_sixty_degree_corner_with_integer_coordinates_is_a_violation():
    # An equilateral triangle's corner: the vectors (2, 0) and (1, √3)·… exactly at π/3 up to rounding of √3.
    P = np.array([[2.0, 0.0], [0.0, 0.0], [1.0, np.sqrt(3.0)]])
    at, _ = corner_violations(P, False)
    assert list(at) == [1]
    # A closed equilateral triangle: all three corners.
    at, _ = corner_violations(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, np.sqrt(3.0)]]), True)
    assert sorted(at) == [0, 1, 2]


# --- certified ⇒ the dense curve really does not cross itself --------------------------------------------
def _smooth_path(n, seed):
    return smooth_random_path(n, seed, turn=1.4, ratio=6.0)


def _embed(P2, seed):
    """A planar path placed in 3D by a random rotation and shift: it can really cross itself, and it
    does exactly where its 2D original does."""
    Q = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]
    return np.column_stack([P2, np.zeros(len(P2))]) @ Q.T + np.array([1.0, -2.0, 3.0]), Q


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [0.5, 0.75, 1.0])
def test_certified_paths_really_do_not_cross(alpha, dim):
    def cases():
        for seed in range(80):
            P2 = _smooth_path(12, seed) if seed % 2 else random_walk(12, 2, 8.0, seed)
            P = P2 if dim == 2 else _embed(P2, seed)[0]
            B = Curve(P, alpha=alpha).bezier
            if dim == 3:                                    # back into the plane (rounding only)
                Q = _embed(P2, seed)[1]
                B = ((B - np.array([1.0, -2.0, 3.0])) @ Q)[..., :2]
            yield f"seed {seed}", certify(P, alpha=alpha).certified, B

    certified, uncertified, uncertified_crossing = tally_certified_crossings(cases())
    # Not vacuous: many paths are certified, and many of the others really cross (a certifier that
    # certified everything would fail above).
    assert certified >= 10 and uncertified_crossing >= 5, (certified, uncertified, uncertified_crossing)


def test_segments_two_apart_that_cross_are_not_certified():
    # Issue 21: both angles 70°, yet segments 0 and 2 cross; a rule skipping pairs j − i = 2 misses it.
    P = np.array([(-10, 0), (10, 0), (6.58, 9.40), (-8.74, -3.46)], dtype=float)
    assert polyline_self_intersects(dense_polyline([Curve(P).bezier], 200))
    assert len(corner_violations(P, False)[0]) == 0
    c = certify(P)
    assert not c.certified
    assert [0, 2] in c.overlap_pairs.tolist() or [0, 2] in c.crossing_pairs.tolist()


# --- production --count / --step over split paths against quad + brentq ----------------------------------
def _bezier_speed(B, t):
    """|B'(t)| of one cubic Bézier (4, d) from its hodograph (3 (B₁ − B₀), …), Bernstein form."""
    d0, d1, d2 = 3 * (B[1] - B[0]), 3 * (B[2] - B[1]), 3 * (B[3] - B[2])
    return float(np.linalg.norm((1 - t) ** 2 * d0 + 2 * t * (1 - t) * d1 + t * t * d2))


class _ArcOracle:
    """Arc length of Bézier pieces by adaptive quadrature, inverted by brentq: nothing of toolpath."""

    def __init__(self, pieces):
        from scipy.integrate import quad
        self.pieces = [np.asarray(p, dtype=float) for p in pieces]
        self.seg_len = [np.array([quad(lambda t, b=b: _bezier_speed(b, t), 0, 1, epsabs=1e-13,
                                       epsrel=1e-13, limit=200)[0] for b in p]) for p in self.pieces]
        self.lengths = np.array([x.sum() for x in self.seg_len])

    def point(self, k, s):
        """Point of piece k at arc length s from its start."""
        from scipy.integrate import quad
        from scipy.optimize import brentq
        cum = np.concatenate([[0.0], np.cumsum(self.seg_len[k])])
        i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(self.seg_len[k]) - 1))
        b, r = self.pieces[k][i], s - cum[i]
        if r <= 0:
            t = 0.0
        elif r >= self.seg_len[k][i]:
            t = 1.0
        else:
            t = brentq(lambda x: quad(lambda y: _bezier_speed(b, y), 0, x, epsabs=1e-13, epsrel=1e-12)[0] - r,
                       0, 1, xtol=1e-15)
        return _de_casteljau(b, t)

    def at(self, s):
        """Point at arc length s along all pieces in turn."""
        first = np.concatenate([[0.0], np.cumsum(self.lengths)])
        k = int(np.clip(np.searchsorted(first, s, side="right") - 1, 0, len(self.pieces) - 1))
        return self.point(k, s - first[k])


def _de_casteljau(b, t):
    p = [b[0], b[1], b[2], b[3]]
    while len(p) > 1:
        p = [(1 - t) * x + t * y for x, y in zip(p, p[1:])]
    return p[0]


_SPLIT = "x,y\n0,0\n10,0\n12,5\n3,1\n2,8\n9,9\n2,10\n"                # two corners under 60°: 3 pieces


def _cli_rows(*args):
    import os
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "toolpath", *args], input=_SPLIT.encode(), capture_output=True,
                          env=dict(os.environ), timeout=120)
    assert proc.returncode == 0, proc.stderr.decode()
    return np.loadtxt(proc.stdout.decode().splitlines()[1:], delimiter=",", ndmin=2)


def _cli_pieces():
    import json
    import os
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "toolpath", "smooth", "-", "--to", "bezier"], input=_SPLIT.encode(),
                          capture_output=True, env=dict(os.environ), timeout=120)
    assert proc.returncode == 0, proc.stderr.decode()
    return [p["segments"] for p in json.loads(proc.stdout)["pieces"]]


def test_cli_count_over_a_split_path_against_quadrature():
    oracle = _ArcOracle(_cli_pieces())
    assert len(oracle.pieces) == 3
    n = 23
    got = _cli_rows("smooth", "-", "--count", str(n))
    total = oracle.lengths.sum()
    want = np.array([oracle.at(k * total / (n - 1)) for k in range(n)])
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * total)


def test_cli_step_over_a_split_path_against_quadrature():
    oracle = _ArcOracle(_cli_pieces())
    S = 1.7
    got = _cli_rows("smooth", "-", "--step", str(S))
    want = []
    for k, L in enumerate(oracle.lengths):          # every piece from its own start (an exact stop)
        want += [oracle.point(k, j * S) for j in range(int(np.ceil(L / S)))]
    want.append(oracle.point(len(oracle.lengths) - 1, oracle.lengths[-1]))
    want = np.array(want)
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * oracle.lengths.sum())


@pytest.mark.parametrize("as_list", [True, False])
def test_library_count_over_pieces_against_quadrature(as_list):
    from toolpath.sampling import sample_path
    P = np.loadtxt(_SPLIT.splitlines()[1:], delimiter=",")
    cert = certify(P, corners="split", overlaps="refine")
    assert cert.certified and cert.n_pieces == 3
    oracle = _ArcOracle([c.bezier for c in cert.pieces])
    n = 17
    s = sample_path(cert.pieces if as_list else cert.path, count=n)
    total = oracle.lengths.sum()
    assert abs(s.length - total) <= 1e-10 * total
    want = np.array([oracle.at(k * total / (n - 1)) for k in range(n)])
    np.testing.assert_allclose(s.points, want, rtol=0, atol=1e-8 * total)
