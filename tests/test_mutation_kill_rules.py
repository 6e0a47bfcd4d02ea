"""Kill tests for the mutants of ``toolpath/rules.py`` that the certifier's tests let live
(``python tools/mutation.py --file rules.py``, issue 21): the §5 corner rule, Theorem 2's local rule
and the exact split-corner hull test, each against an independent computation — angles in exact
rationals (``cos θ ≥ ½ ⟺ a·b ≥ 0 ∧ 4(a·b)² ≥ |a|²|b|²``) and in 50-digit arithmetic, Theorem 2's
projections in fractions, and hull separation by a linear program written here.
"""

from __future__ import annotations

from fractions import Fraction

import mpmath
import numpy as np
import pytest

from toolpath.rules import MIN_ANGLE, corner_violations, local_violations, vertex_angles


def _arms(P, v, closed):
    n = len(P)
    return P[(v - 1) % n] - P[v], P[(v + 1) % n] - P[v]


def _at_most_sixty(a, b) -> bool:
    """The angle between a and b is at most π/3, decided exactly on the floats' rational values."""
    a, b = [Fraction(float(x)) for x in a], [Fraction(float(x)) for x in b]
    dot = sum(x * y for x, y in zip(a, b))
    return dot >= 0 and 4 * dot * dot >= sum(x * x for x in a) * sum(y * y for y in b)


def _angle(a, b) -> float:
    """The angle between a and b in 50-digit arithmetic: arccos of the normalized dot product."""
    with mpmath.workdps(50):
        a, b = [mpmath.mpf(float(x)) for x in a], [mpmath.mpf(float(x)) for x in b]
        dot = mpmath.fsum(x * y for x, y in zip(a, b))
        na, nb = mpmath.sqrt(mpmath.fsum(x * x for x in a)), mpmath.sqrt(mpmath.fsum(y * y for y in b))
        return float(mpmath.acos(dot / (na * nb)))


def _turning_path(rng, n, dim, near_sixty):
    """A walk whose interior angles are drawn at random; ``near_sixty`` of them within 1e-8..1e-2
    (relative) of 60° on either side, never within 1e-9 of it (where the rule's 1e-12 margin decides)."""
    ang = rng.uniform(0.05, np.pi - 0.05, n)
    pick = rng.random(n) < near_sixty
    off = 10.0 ** rng.uniform(-8, -2, n) * rng.choice([-1.0, 1.0], n)
    ang[pick] = np.pi / 3 * (1 + off[pick])
    pts = [np.zeros(dim)]
    d = np.zeros(dim)
    d[0] = 1.0
    for k in range(n):
        pts.append(pts[-1] + d * rng.uniform(0.3, 3.0))
        # turn by π − angle about a random axis perpendicular to d (2D: in the plane, random sense)
        if dim == 2:
            t = (np.pi - ang[k]) * rng.choice([-1.0, 1.0])
            c, s = np.cos(t), np.sin(t)
            d = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        else:
            w = np.cross(d, rng.normal(size=3))
            w /= np.linalg.norm(w)
            t = np.pi - ang[k]
            d = np.cos(t) * d + np.sin(t) * w
    return np.array(pts)


def _exact_corners(P, closed):
    n = len(P)
    vs = range(n) if closed else range(1, n - 1)
    return [v for v in vs if _at_most_sixty(*_arms(P, v, closed))]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("closed", [False, True])
def test_corner_violations_equal_the_exact_rule_at_any_magnitude(dim, closed):
    """The vertices reported are exactly those whose angle is at most π/3 (decided in rationals), with
    their angles (50 digits); the same at 2^-600 and 2^400, where the products of four lengths
    underflow or overflow unless the points are scaled into the frame first; in small chunks too."""
    rng = np.random.default_rng(100 + 10 * dim + closed)
    P = _turning_path(rng, 160, dim, 0.4)
    want = _exact_corners(P, closed)
    assert 20 < len(want) < 140                      # both outcomes well represented
    angles = {v: _angle(*_arms(P, v, closed)) for v in want}
    assert all(abs(a - np.pi / 3) > 1e-9 or a < np.pi / 3 for a in angles.values())
    for scale in (0, -600, 400):
        Q = np.ldexp(P, scale)                       # exact: the same angles, the same verdicts
        for chunk in (1 << 18, 7):
            idx, ang = corner_violations(Q, closed, chunk=chunk)
            assert idx.tolist() == want, (scale, chunk, sorted(set(idx.tolist()) ^ set(want))[:5])
            np.testing.assert_allclose(ang, [angles[v] for v in want], rtol=1e-13, atol=1e-15)


def test_corner_at_the_wrap_of_a_closed_path_and_not_of_an_open_one():
    # Angles 45°, 116.6°, 54°, 144.5°: a closed path has corners at waypoints 0 and 2, an open one
    # (no angle at its ends) only at 2; rolled, the 45° corner is the last waypoint.
    P = np.array([[0.0, 0.0], [6.0, 0.0], [7.0, 2.0], [1.0, 1.0]])
    for Q, closed_want, open_want in ((P, [0, 2], [2]), (np.roll(P, -1, axis=0), [1, 3], [1])):
        assert _exact_corners(Q, True) == closed_want and _exact_corners(Q, False) == open_want
        assert corner_violations(Q, True)[0].tolist() == closed_want
        assert corner_violations(Q, False)[0].tolist() == open_want


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("closed", [False, True])
def test_vertex_angles_of_chosen_vertices_against_50_digit_arithmetic(dim, closed):
    rng = np.random.default_rng(7 + dim + 2 * closed)
    P = _turning_path(rng, 30, dim, 0.0)
    n = len(P)
    chosen = np.array([n - 2, 3, 1, 17] + ([0, n - 1] if closed else []))
    v, ang = vertex_angles(P, closed, chosen)
    assert v.tolist() == chosen.tolist()
    np.testing.assert_allclose(ang, [_angle(*_arms(P, k, closed)) for k in chosen], rtol=1e-13, atol=1e-15)
    v, ang = vertex_angles(P, closed)                 # by default: every vertex with two edges
    every = list(range(n)) if closed else list(range(1, n - 1))
    assert v.tolist() == every
    np.testing.assert_allclose(ang, [_angle(*_arms(P, k, closed)) for k in every], rtol=1e-13, atol=1e-15)


def test_a_path_of_one_segment_has_no_corner():
    idx, ang = corner_violations(np.array([[0.0, 0.0], [1.0, 0.0]]), False)
    assert idx.tolist() == [] and ang.tolist() == []
    idx, _ = corner_violations(np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]), False)
    assert idx.tolist() == []


def test_min_angle_is_pi_over_3():
    assert MIN_ANGLE == np.pi / 3


# --- Theorem 2's local rule ----------------------------------------------------------------------------
def _theorem2_holds(b) -> bool:
    """Theorem 2's hypothesis in rationals: B₁ and B₂ project inside B₀→B₃ (0 ≤ x₁ < L, 0 < x₂ ≤ L),
    i.e. 0 ≤ (B₁ − B₀)·E < E·E and 0 < (B₂ − B₀)·E ≤ E·E with E = B₃ − B₀."""
    B = [[Fraction(float(x)) for x in p] for p in b]
    E = [y - x for x, y in zip(B[0], B[3])]
    EE = sum(e * e for e in E)
    p1 = sum((y - x) * e for x, y, e in zip(B[0], B[1], E))
    p2 = sum((y - x) * e for x, y, e in zip(B[0], B[2], E))
    return 0 <= p1 < EE and 0 < p2 <= EE


def _local_cases(rng, dim):
    """Bézier segments: random ones whose projections lie clear of the bounds (by 1e-6 of the edge or
    more), and the exact boundary cases B₁ = B₀, B₂ = B₃ (allowed: Theorem 3), B₁ over B₃, B₂ over B₀
    (violations)."""
    m = 400
    B = np.zeros((m, 4, dim))
    L = rng.uniform(0.5, 4.0, m)
    B[:, 3, 0] = L
    t1 = rng.uniform(-0.3, 1.3, m)
    t2 = rng.uniform(-0.3, 1.3, m)
    for t in (t1, t2):                               # keep clear of 0 and 1 (no rounding ties)
        for edge in (0.0, 1.0):
            close = np.abs(t - edge) < 1e-6
            t[close] = edge + 1e-3
    B[:, 1, 0], B[:, 2, 0] = t1 * L, t2 * L
    B[:, 1, 1:], B[:, 2, 1:] = rng.normal(size=(m, dim - 1)), rng.normal(size=(m, dim - 1))
    exact = np.array([[[0, 0], [0, 1], [2, 1], [4, 0]],            # B₁ over B₀: x₁ = 0, allowed
                      [[0, 0], [1, 1], [4, 2], [4, 0]],            # B₂ over B₃: x₂ = L, allowed
                      [[0, 0], [0, 0], [4, 0], [4, 0]],            # B₁ = B₀ and B₂ = B₃
                      [[0, 0], [4, 1], [2, 1], [4, 0]],            # x₁ = L: violation
                      [[0, 0], [1, 1], [0, -1], [4, 0]]], float)   # x₂ = 0: violation
    ex = np.zeros((len(exact), 4, dim))
    ex[..., :2] = exact
    B = np.concatenate([B, ex])
    # A random rotation by an exact permutation and signs (keeps the rationals exact)
    perm = rng.permutation(dim)
    return B[..., perm] * rng.choice([-1.0, 1.0], dim) + rng.integers(-8, 8, dim)


@pytest.mark.parametrize("dim", [2, 3])
def test_local_violations_equal_theorem_2_in_rationals_at_any_scale(dim):
    from toolpath import bounds
    rng = np.random.default_rng(40 + dim)
    B = _local_cases(rng, dim)
    want = [k for k in range(len(B)) if not _theorem2_holds(B[k])]
    assert 50 < len(want) < len(B) - 50
    assert want[-2:] == [len(B) - 2, len(B) - 1] and len(B) - 3 not in want
    for scale in (-60, 0, 50):                        # a power of two: the same rationals, scaled
        Bs = np.ldexp(B, scale)
        assert local_violations(Bs).tolist() == want, scale            # the frame made here
        assert local_violations(Bs, bounds.frame(Bs)).tolist() == want, scale


def test_local_rule_margin_is_relative_to_the_edge():
    """The rule's rounding margin is relative to the edge, so its verdict does not depend on the unit:
    B₁ a hair (1e-13 of the edge) behind B₀ — rounding, not geometry — gets one verdict at every
    scale, and B₁ 1e-9 of the edge behind it is a violation at every scale."""
    base = np.array([[[0.0, 0.0], [-1e-13, 1.0], [2.0, 1.0], [3.0, 0.0]],
                     [[0.0, 0.0], [-3e-9, 1.0], [2.0, 1.0], [3.0, 0.0]],
                     [[0.0, 0.0], [1.0, 1.0], [3.0 + 3e-13, 1.0], [3.0, 0.0]],
                     [[0.0, 0.0], [1.0, 1.0], [3.0 + 3e-9, 1.0], [3.0, 0.0]]])
    verdicts = {tuple(local_violations(np.ldexp(base, k)).tolist()) for k in range(-80, 81, 20)}
    assert len(verdicts) == 1
    (v,) = verdicts
    assert 1 in v and 3 in v


# --- the exact hull test at split corners ----------------------------------------------------------------
def _separable_by_lp(first, second) -> bool:
    """Is there a plane through X = first[3] = second[0] with B₀..B₂ of ``first`` strictly on one side
    and B₁..B₃ of ``second`` strictly on the other? A linear program on the unit generators ĝ (the
    solver's tolerances are absolute): maximize t with n·ĝ₁ + t ≤ 0, −n·ĝ₂ + t ≤ 0, |nᵢ| ≤ 1."""
    from scipy.optimize import linprog
    X = first[3]
    g = np.vstack([first[:3] - X, -(second[1:] - X)])
    w = np.linalg.norm(g, axis=1)
    g = g[w > 0] / w[w > 0, None]                    # a control point at X is the apex: no constraint
    d = len(X)
    A = np.hstack([g, np.ones((len(g), 1))])
    r = linprog(np.r_[np.zeros(d), -1.0], A_ub=A, b_ub=np.zeros(len(g)), bounds=[(-1, 1)] * d + [(None, 1)],
                method="highs")
    return r.status == 0 and -r.fun > 1e-9


def _joint_pairs(rng, k, dim):
    first = rng.normal(size=(k, 4, dim))
    second = rng.normal(size=(k, 4, dim))
    second[:, 0] = first[:, 3]
    return first, second


@pytest.mark.parametrize("dim", [2, 3])
def test_hull_test_against_a_linear_program_at_any_scale(dim):
    """The verdicts equal an independent linear program's, and stay the same when the segments are
    scaled by 2^-600 or 2^-1000 (their squared lengths underflow: the test must rescale them first) or
    2^400; they are accepted as nested lists too."""
    from toolpath.rules import hulls_meet_only_at_joint
    rng = np.random.default_rng(300 + dim)
    first, second = _joint_pairs(rng, 150, dim)
    want = np.array([_separable_by_lp(a, b) for a, b in zip(first, second)])
    assert 10 < want.sum() < len(want) - 10
    for scale in (0, -600, -1000, 400):
        got = hulls_meet_only_at_joint(np.ldexp(first, scale), np.ldexp(second, scale))
        assert np.array_equal(got, want), (scale, np.flatnonzero(got != want)[:5])
    got = hulls_meet_only_at_joint(first[:20].tolist(), second[:20].tolist())
    assert np.array_equal(got, want[:20])


@pytest.mark.parametrize("dim", [2, 3])
def test_hull_test_with_control_points_at_the_joint(dim):
    """Theorem 3's boundary case at a split corner: B₂ = B₃ on the first segment or B₁ = B₀ on the
    second (a control point at X, a zero generator: the apex, no constraint), against the program."""
    from toolpath.rules import hulls_meet_only_at_joint
    rng = np.random.default_rng(310 + dim)
    first, second = _joint_pairs(rng, 120, dim)
    first[:60, 2] = first[:60, 3]
    second[40:100, 1] = second[40:100, 0]
    want = np.array([_separable_by_lp(a, b) for a, b in zip(first, second)])
    assert 10 < want[:60].sum() < 50 and 10 < want[40:100].sum() < 50
    assert np.array_equal(hulls_meet_only_at_joint(first, second), want)


def _bezier_points(B, t):
    t = np.asarray(t)[:, None]
    return (1 - t) ** 3 * B[0] + 3 * (1 - t) ** 2 * t * B[1] + 3 * (1 - t) * t ** 2 * B[2] + t ** 3 * B[3]


def test_a_tiny_segment_whose_curve_crosses_its_neighbour_is_not_cleared():
    from toolpath.rules import hulls_meet_only_at_joint
    second = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.1], [3.0, 0.0]])
    for s in (1e-6, 1e-11, 1e-13):
        first = np.array([[-1.0, -1.0], [1.0, 3.0], [1.0, -1.0], [0.0, 0.0]]) * s
        # Independent: the first curve goes above the x axis and comes back below it at x ≈ 0.56·s > 0,
        # where the second curve runs (its y is 0.3t²(1 − t) ≥ 0, below 1e-12·x): the curves cross.
        p = _bezier_points(first, np.linspace(0, 1, 2001))
        last_up = np.flatnonzero(p[:, 1] > 0)[-1]
        assert p[last_up, 0] > 0.5 * s and p[last_up + 1, 1] < 0 and p[last_up + 1, 0] > 0.5 * s
        assert not _separable_by_lp(first, second)
        assert not hulls_meet_only_at_joint(first[None], second[None])[0], s


def test_hull_test_of_planar_corners_in_3d_equals_the_planar_test():
    """A planar path placed in 3D: every generator of a corner lies in one plane, so they do not span
    the space and the test takes its linear-program branch. A plane through X separates the two cones
    in 3D iff a line does in their plane (restrict the plane; extend the line by the normal), so the
    verdicts must be those of the 2D program on the planar coordinates."""
    from toolpath.rules import hulls_meet_only_at_joint
    rng = np.random.default_rng(320)
    first2, second2 = _joint_pairs(rng, 80, 2)
    want = np.array([_separable_by_lp(a, b) for a, b in zip(first2, second2)])
    assert 10 < want.sum() < 70
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    lift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]) @ R          # the plane's two axes in 3D
    first, second = first2 @ lift + 0.7, second2 @ lift + 0.7
    second[:, 0] = first[:, 3]
    assert np.array_equal(hulls_meet_only_at_joint(first, second), want)


def _simple_normals_separate(first, second):
    """Do the two simple normals (the bisector of the polygon's arms, and the difference of the unit
    generators' sums) separate the pair? Rows where neither does need the exact search."""
    def unit(g):
        return g / np.linalg.norm(g, axis=2, keepdims=True)
    X = first[:, 3]
    u1, u2 = unit(first[:, :3] - X[:, None]), unit(second[:, 1:] - X[:, None])
    out = np.zeros(len(X), dtype=bool)
    for n in (u2[:, 2] - u1[:, 0], u2.sum(axis=1) - u1.sum(axis=1)):
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        out |= ((np.einsum("kjd,kd->kj", u1, n) < -1e-12).all(axis=1)
                & (np.einsum("kjd,kd->kj", u2, n) > 1e-12).all(axis=1))
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_hull_test_where_the_simple_normals_miss(dim):
    """The pairs whose cones the two simple normals do not separate: the interior of the dual cone
    (or the program) must decide them, separable ones included, as the independent program does."""
    from toolpath.rules import hulls_meet_only_at_joint
    rng = np.random.default_rng(330 + dim)
    first, second = _joint_pairs(rng, 4000, dim)
    hard = ~_simple_normals_separate(first, second)
    first, second = first[hard][:150], second[hard][:150]
    want = np.array([_separable_by_lp(a, b) for a, b in zip(first, second)])
    assert want.sum() >= 5, want.sum()                           # separable, but not by the simple normals
    assert np.array_equal(hulls_meet_only_at_joint(first, second), want)
