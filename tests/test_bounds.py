"""Distance bounds of §4 (Eq. 5–8) against the densely sampled curve, and the paper's constants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import random_walk
from tests.geometry_util import bezier_points
from toolpath import bounds
from toolpath.curve import Curve


def dense_distances(curve, k=200):
    """Max distance of each segment's sampled curve to its finite edge and to the infinite line."""
    S = bezier_points(curve.bezier, k)                       # de Casteljau, independent of Curve eval
    P0 = curve.bezier[:, 0][:, None]
    E = (curve.bezier[:, 3] - curve.bezier[:, 0])[:, None]
    L2 = (E ** 2).sum(axis=2)
    s = ((S - P0) * E).sum(axis=2) / L2
    line = np.linalg.norm(S - P0 - s[..., None] * E, axis=2).max(axis=1)
    seg = np.linalg.norm(S - P0 - np.clip(s, 0, 1)[..., None] * E, axis=2).max(axis=1)
    return seg, line


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.5, 2 / 3, 0.8, 1.0])
@pytest.mark.parametrize("dim", [2, 3])
def test_deviation_bound_is_sound_and_close(alpha, dim):
    c = Curve(random_walk(3000, dim, 30.0, 7), alpha)
    seg, line = dense_distances(c)
    h = bounds.deviation_bounds(c)
    assert (seg <= h).all()
    assert np.median(seg / h) > 0.4                              # and not uselessly loose
    if alpha >= 0.5:
        assert (seg <= bounds.deviation_bounds(c, tight=False)).all()
    else:
        assert np.isinf(bounds.deviation_bounds(c, tight=False)).all()


@pytest.mark.parametrize("alpha", [0.0, 0.5, 2 / 3, 1.0])
def test_eq5_is_the_distance_of_the_interior_points_and_eq6_bounds_the_curve(alpha):
    c = Curve(random_walk(2000, 3, 50.0, 11), alpha)
    f = bounds.frame(c)
    h1, h2 = bounds.eq5_h(c)
    L = c.edge_lengths
    assert np.allclose(f.y1, h1, atol=1e-12 * L.max()) and np.allclose(f.y2, h2, atol=1e-12 * L.max())
    _, line = dense_distances(c)
    assert (line <= 0.75 * np.maximum(h1, h2) * (1 + 1e-9) + 1e-12).all()     # ¾ factor
    assert (line <= bounds.eq6_bound(c) * (1 + 1e-9)).all()                      # Eq. 6


@pytest.mark.parametrize("alpha", [0.6, 0.75, 1.0])
def test_eq8_bounds_the_end_cap(alpha):
    c = Curve(random_walk(4000, 2, 30.0, 13), alpha)
    f = bounds.frame(c)
    l1, l2 = bounds.eq8_cap(c)
    B = c.bezier
    out1 = f.x1 < 0                                   # Eq. 7: B₁ projects before B₀
    out2 = f.x2 > f.length
    assert out1.sum() > 10                            # the case occurs for α > ½
    assert (np.linalg.norm(B[out1, 1] - B[out1, 0], axis=1) <= l1[out1] * (1 + 1e-9)).all()
    assert (np.linalg.norm(B[out2, 2] - B[out2, 3], axis=1) <= l2[out2] * (1 + 1e-9)).all()
    # and the sampled curve beyond the end point stays within the cap bound of B₀
    S = bezier_points(B[out1], 200)
    E = (B[out1, 3] - B[out1, 0])[:, None]
    s = ((S - B[out1, 0][:, None]) * E).sum(axis=2)
    d = np.linalg.norm(S - B[out1, 0][:, None], axis=2)
    assert (np.where(s < 0, d, 0).max(axis=1) <= l1[out1] * (1 + 1e-9)).all()


def test_constants_of_section_4():
    assert bounds.loose_line_constant(0.5) == 0.25
    assert bounds.loose_line_constant(1.0) == 0.25
    alphas = np.linspace(0.5, 1.0, 501)
    c = np.array([bounds.loose_line_constant(a) for a in alphas])
    assert alphas[np.argmin(c)] == pytest.approx(2 / 3, abs=1e-3)
    assert bounds.loose_line_constant(2 / 3) == pytest.approx(1 / 8, rel=1e-9)
    assert c.min() >= 1 / 8 and c.min() == pytest.approx(1 / 8, rel=1e-5)
    # the supremum of Eq. 6 on a grid of r agrees with the closed form
    r = np.logspace(-8, 8, 200001)
    for a in (0.55, 2 / 3, 0.9):
        assert (r ** (1 - a) / (4 * (1 + r ** a))).max() <= bounds.loose_line_constant(a)
        assert (r ** (1 - a) / (4 * (1 + r ** a))).max() == pytest.approx(bounds.loose_line_constant(a), 1e-6)
    assert bounds.cap_constant(0.5) == 0.0
    rr = r[r <= 1]                                                           # where r² − r⁴ ≥ 0
    l1_alpha1 = np.sqrt(rr * rr - rr ** 4) / (3 * rr * (1 + rr))
    assert l1_alpha1.max() == pytest.approx(1 / 3, rel=1e-6)                 # up to ⅓ at α = 1
    assert np.isinf(bounds.loose_line_constant(0.4)) and np.isinf(bounds.cap_constant(0.4))


def test_gamma_at_most_pi_over_6():
    # §5: tan γ = √r |sin θ| / (3 + 2√r − √r cos θ) at α = ½, over a dense grid of r and θ
    r = np.logspace(-6, 6, 1201)[:, None]
    th = np.linspace(0, np.pi, 1201)[None, :]
    tg = np.sqrt(r) * np.abs(np.sin(th)) / (3 + 2 * np.sqrt(r) - np.sqrt(r) * np.cos(th))
    assert np.arctan(tg).max() <= np.pi / 6 + 1e-12
    assert np.arctan(tg).max() > np.pi / 6 - 1e-3
    # and from actual control points: angle between B1 − B3 and B0 − B3
    c = Curve(random_walk(20000, 2, 100.0, 17), 0.5)
    B = c.bezier
    u, v = B[:, 1] - B[:, 3], B[:, 0] - B[:, 3]
    cosg = (u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    assert np.arccos(np.clip(cosg, -1, 1)).max() <= np.pi / 6 + 1e-9


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-100, 100), st.floats(-100, 100)), min_size=4, max_size=8),
       st.sampled_from([0.5, 0.7, 1.0]))
def test_bound_holds_for_arbitrary_waypoints(pts, alpha):
    P = np.array(pts)
    d = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if (d < 1e-3).any():
        return
    c = Curve(P, alpha)
    seg, _ = dense_distances(c, 300)
    assert (seg <= bounds.deviation_bounds(c)).all()


def test_refine_edges_keeps_every_point():
    P = random_walk(50, 2, 5.0, 1)
    new, mask = bounds.refine_edges(P, [0, 7, 7, 48], closed=False)
    assert np.array_equal(new[~mask], P) and mask.sum() == 3
    assert np.allclose(new[mask], 0.5 * (P[[0, 7, 48]] + P[[1, 8, 49]]))
    new, mask = bounds.refine_edges(P, [49], closed=True)
    assert np.allclose(new[-1], 0.5 * (P[49] + P[0])) and mask[-1]
