"""Theorems 1–3 (§3): the projected derivative of a segment on B₀→B₃."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import random_walk
from toolpath.rules import local_violations
from toolpath.curve import Curve

T = np.linspace(0, 1, 65)


def projected_derivative_min(curve):
    """Min over t of C'(t)·(B₃ − B₀) per segment, from the Bézier derivative (a quadratic Bézier)."""
    B = curve.bezier
    axis = B[:, 3] - B[:, 0]
    q = [3 * ((B[:, k + 1] - B[:, k]) * axis).sum(axis=1) for k in range(3)]   # derivative control points
    t = T[None, :]
    vals = q[0][:, None] * (1 - t) ** 2 + 2 * q[1][:, None] * t * (1 - t) + q[2][:, None] * t ** 2
    return vals.min(axis=1), vals[:, 1:-1].min(axis=1)


# Theorem 1: concrete configurations with a negative projected derivative at the start (θ ≈ 0).
THEOREM1_CASES = [
    (0.0, [[2.0, 0.1], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),      # α < ½: d₂ < d₁, P₀ folded back
    (0.25, [[3.0, 0.3], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
    (1.0, [[0.05, 0.01], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),    # α > ½: d₁ < d₂
    (0.75, [[0.02, 0.001], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
]


@pytest.mark.parametrize("alpha,pts", THEOREM1_CASES)
def test_theorem1_negative_projected_derivative_for_alpha_not_half(alpha, pts):
    P = np.array(pts)
    c = Curve(P, alpha)
    B = c.bezier[1]
    d1, d2 = np.linalg.norm(P[1] - P[0]), np.linalg.norm(P[2] - P[1])
    cos = np.dot(P[0] - P[1], P[2] - P[1]) / (d1 * d2)
    eq3 = (d1 ** (2 * alpha) * d2 - d2 ** (2 * alpha) * d1 * cos) / (3 * d1 ** alpha * (d1 ** alpha + d2 ** alpha))
    assert eq3 < 0                                                  # Eq. 3 is satisfied
    assert np.dot(B[1] - B[0], B[3] - B[0]) < 0
    assert np.dot(c.segment_eval(1, 0.0, 1), B[3] - B[0]) < 0       # the derivative itself
    assert 1 in local_violations(c)
    # at α = ½ the same waypoints are fine
    c2 = Curve(P, 0.5)
    assert projected_derivative_min(c2)[1][1] > 0 and 1 not in local_violations(c2)


def test_theorems2_3_projected_derivative_positive_at_half_1e5():
    n = 0
    for seed, (dim, ratio) in enumerate([(2, 1e3), (3, 1e2), (2, 10.0), (3, 1e4)]):
        c = Curve(random_walk(25001, dim, ratio, seed), 0.5)
        m_all, m_inner = projected_derivative_min(c)
        assert (m_all >= -1e-9 * c.edge_lengths ** 2).all()        # ≥ 0 at the ends (B₁ = B₀ allowed)
        assert (m_inner > 0).all()                                   # > 0 inside
        assert len(local_violations(c)) == 0
        n += c.n_segments
    assert n >= 100000


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.5, 0.7, 1.0])
def test_local_certificate_matches_projected_derivative_bulk(alpha):
    failures = 0
    for seed in range(10):                                           # 10⁶ configurations in chunks
        c = Curve(random_walk(100_001, 2 + seed % 2, 1e3, 99 + seed), alpha)
        m_all, m_inner = projected_derivative_min(c)
        ok = np.ones(c.n_segments, bool)
        ok[local_violations(c)] = False
        failures += int((~ok).sum())
        if alpha == 0.5:
            assert ok.all() and (m_inner > 0).all()
        # Theorem 2: certified segments have a positive projected derivative inside
        assert (m_inner[ok] > 0).all()
    if alpha != 0.5:
        assert failures > 0                                          # Theorem 1: failures exist


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
                min_size=4, max_size=6))
def test_theorem3_interior_points_project_inside_at_half(pts):
    P = np.array(pts)
    if (np.linalg.norm(np.diff(P, axis=0), axis=1) < 1e-6).any():
        return
    c = Curve(P, 0.5)
    B = c.bezier
    axis = B[:, 3] - B[:, 0]
    L2 = (axis ** 2).sum(axis=1)
    x1 = ((B[:, 1] - B[:, 0]) * axis).sum(axis=1) / L2
    x2 = ((B[:, 2] - B[:, 0]) * axis).sum(axis=1) / L2
    assert (x1 >= -1e-9).all() and (x1 < 1).all() and (x2 > 0).all() and (x2 <= 1 + 1e-9).all()
