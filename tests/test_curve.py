"""The curve against independent computations written here, not in the package (paper §2–3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from tests.conftest import random_walk
from toolpath import Curve


def phantom_extended(P: np.ndarray, closed: bool) -> np.ndarray:
    """Waypoints with the neighbours every segment needs: reflected phantoms, or wrap-around."""
    if closed:
        return np.vstack([P[-1:], P, P[:2]])
    return np.vstack([2 * P[0] - P[1], P, 2 * P[-1] - P[-2]])


def barry_goldman(P4: np.ndarray, s: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The pyramid of the paper's Figure 3: point of the segment s1..s2 at knot values u."""
    P0, P1, P2, P3 = P4
    s0, s1, s2, s3 = s
    u = u[:, None]
    A1 = ((s1 - u) * P0 + (u - s0) * P1) / (s1 - s0)
    A2 = ((s2 - u) * P1 + (u - s1) * P2) / (s2 - s1)
    A3 = ((s3 - u) * P2 + (u - s2) * P3) / (s3 - s2)
    B1 = ((s2 - u) * A1 + (u - s0) * A2) / (s2 - s0)
    B2 = ((s3 - u) * A2 + (u - s1) * A3) / (s3 - s1)
    return ((s2 - u) * B1 + (u - s1) * B2) / (s2 - s1)


def pyramid_reference(P, alpha, closed, t):
    """Every segment evaluated by the pyramid at local parameters t, knots straight from Eq. 1."""
    X = phantom_extended(P, closed)
    out = []
    for i in range(len(X) - 3):
        Q = X[i:i + 4]
        d = np.linalg.norm(np.diff(Q, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(d ** alpha)])
        out.append(barry_goldman(Q, s, s[1] + t * (s[2] - s[1])))
    return np.array(out)


def eq2_reference(P, alpha, closed):
    """Eq. 2 exactly as printed in the paper, segment by segment."""
    X = phantom_extended(P, closed)
    segs = []
    for i in range(len(X) - 3):
        P0, P1, P2, P3 = X[i:i + 4]
        d1, d2, d3 = (np.linalg.norm(b - a) for a, b in ((P0, P1), (P1, P2), (P2, P3)))
        a1, a2, a3 = d1 ** alpha, d2 ** alpha, d3 ** alpha
        B1 = (d1 ** (2 * alpha) * P2 - d2 ** (2 * alpha) * P0
              + (2 * d1 ** (2 * alpha) + 3 * a1 * a2 + d2 ** (2 * alpha)) * P1) / (3 * a1 * (a1 + a2))
        B2 = (d3 ** (2 * alpha) * P1 - d2 ** (2 * alpha) * P3
              + (2 * d3 ** (2 * alpha) + 3 * a3 * a2 + d2 ** (2 * alpha)) * P2) / (3 * a3 * (a3 + a2))
        segs.append([P1, B1, B2, P2])
    return np.array(segs)


def bernstein(B: np.ndarray, t: np.ndarray) -> np.ndarray:
    t = t[:, None]
    return ((1 - t) ** 3 * B[0] + 3 * (1 - t) ** 2 * t * B[1] + 3 * (1 - t) * t ** 2 * B[2]
            + t ** 3 * B[3])


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.5, 2 / 3, 1.0])
@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("dim", [2, 3])
def test_bezier_form_matches_barry_goldman_pyramid(alpha, closed, dim):
    P = random_walk(300, dim, ratio=1000.0, seed=11 + dim)
    curve = Curve(P, alpha=alpha, closed=closed)
    t = np.linspace(0, 1, 9)
    ref = pyramid_reference(P, alpha, closed, t)
    m = curve.n_segments
    got = curve.segment_eval(np.repeat(np.arange(m), len(t)), np.tile(t, m)).reshape(ref.shape)
    # Relative to the size of each segment's neighbourhood (the pyramid's own rounding scale).
    scale = np.abs(ref).max(axis=(1, 2)) + np.linalg.norm(curve.edges, axis=1)
    err = np.abs(got - ref).max(axis=(1, 2)) / scale
    assert err.max() < 1e-12


def test_bezier_matches_eq2_as_printed_on_a_long_3d_walk():
    P = random_walk(5000, 3, ratio=100.0, seed=5) + 1000.0
    B = Curve(P).bezier
    ref = eq2_reference(P, 0.5, False)
    assert np.abs(B - ref).max() / np.abs(ref).max() < 1e-12
    # End segments use the reflected phantoms: the first tangent is along the first edge.
    d = B[0, 1] - B[0, 0]
    e = P[1] - P[0]
    assert np.linalg.norm(np.cross(d, e)) < 1e-12 * np.linalg.norm(d) * np.linalg.norm(e)


def test_uniform_alpha_equals_classic_matrix_form():
    P = random_walk(40, 2, ratio=50.0, seed=3)
    curve = Curve(P, alpha=0.0)
    M = 0.5 * np.array([[0, 2, 0, 0], [-1, 0, 1, 0], [2, -5, 4, -1], [-1, 3, -3, 1]])
    X = phantom_extended(P, False)
    t = np.linspace(0, 1, 7)
    T = np.column_stack([np.ones_like(t), t, t ** 2, t ** 3])
    for i in range(curve.n_segments):
        ref = T @ M @ X[i:i + 4]
        assert np.allclose(curve.segment_eval(i, t), ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("closed", [False, True])
def test_interpolates_every_waypoint_and_is_c1_in_the_knot_parameter(closed):
    P = random_walk(200, 3, ratio=1000.0, seed=8)
    curve = Curve(P, alpha=0.5, closed=closed)
    m = curve.n_segments
    starts = curve.segment_eval(np.arange(m), 0.0)
    ends = curve.segment_eval(np.arange(m), 1.0)
    assert np.array_equal(starts, P[:m])
    assert np.allclose(ends, np.roll(P, -1, axis=0)[:m], rtol=0, atol=1e-12 * np.abs(P).max())
    # dC/ds at the end of segment i equals dC/ds at the start of segment i+1 (and across the seam).
    left = curve.knot_derivative(np.arange(m), 1.0)
    right = curve.knot_derivative((np.arange(m) + 1) % m, 0.0)
    pairs = slice(None) if closed else slice(0, m - 1)
    scale = np.linalg.norm(left, axis=1, keepdims=True)
    assert np.all(np.abs(left - right)[pairs] <= 1e-9 * scale[pairs])


def test_derivatives_match_bernstein_and_finite_differences():
    P = random_walk(30, 2, ratio=100.0, seed=2)
    curve = Curve(P)
    t = np.linspace(0, 1, 11)
    for i in range(curve.n_segments):
        B = curve.bezier[i]
        assert np.allclose(curve.segment_eval(i, t), bernstein(B, t), atol=1e-12 * np.abs(B).max())
        dB = 3 * np.diff(B, axis=0)
        d1 = ((1 - t[:, None]) ** 2 * dB[0] + 2 * (1 - t[:, None]) * t[:, None] * dB[1]
              + t[:, None] ** 2 * dB[2])
        assert np.allclose(curve.segment_eval(i, t, 1), d1, atol=1e-11 * np.abs(dB).max())
        ddB = 2 * np.diff(dB, axis=0)
        d2 = (1 - t[:, None]) * ddB[0] + t[:, None] * ddB[1]
        assert np.allclose(curve.segment_eval(i, t, 2), d2, atol=1e-10 * np.abs(ddB).max())


def test_two_and_three_points():
    line = Curve([[0, 0], [3, 4]])
    assert line.n_segments == 1
    pts = line(np.linspace(0, 1, 5))
    assert np.allclose(pts, np.outer(np.linspace(0, 1, 5), [3, 4]))   # straight, uniform speed
    three = Curve([[0, 0], [1, 0], [1, 1]])
    assert three.n_segments == 2 and np.isfinite(three.bezier).all()


def test_far_from_origin_keeps_small_features():
    P = random_walk(50, 2, ratio=100.0, seed=4) * 1e-3
    near = Curve(P).bezier
    far = Curve(P + 1e6).bezier - 1e6
    assert np.abs(far - near).max() < 1e-9


def test_refuses_zero_length_edges_and_bad_arguments():
    with pytest.raises(ValueError, match="coincide"):
        Curve([[0, 0], [1, 1], [1, 1], [2, 0]])
    with pytest.raises(ValueError, match="alpha"):
        Curve([[0, 0], [1, 1]], alpha=1.5)
    with pytest.raises(ValueError, match="at least 3"):
        Curve([[0, 0], [1, 1]], closed=True)
    with pytest.raises(ValueError, match="finite"):
        Curve([[0, 0], [np.nan, 1]])


coords = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(arrays(float, st.tuples(st.integers(4, 12), st.sampled_from([2, 3])), elements=coords),
       st.sampled_from([0.0, 0.5, 1.0]), st.booleans())
def test_property_pyramid_and_interpolation(P, alpha, closed):
    edges = np.linalg.norm(np.diff(np.vstack([P, P[:1]]) if closed else P, axis=0), axis=1)
    scale = np.abs(P).max() + 1.0
    # Edges far below the data's scale make the pyramid itself ill-conditioned; the package merges
    # such near-duplicates before building a curve, so the property is stated for distinct points.
    if edges.min() < 1e-3 * scale:
        return
    curve = Curve(P, alpha=alpha, closed=closed)
    t = np.linspace(0, 1, 5)
    ref = pyramid_reference(P, alpha, closed, t)
    m = curve.n_segments
    got = curve.segment_eval(np.repeat(np.arange(m), 5), np.tile(t, m)).reshape(ref.shape)
    assert np.abs(got - ref).max() <= 1e-9 * scale
    assert np.array_equal(curve.segment_eval(np.arange(m), 0.0), P[:m])


def test_windows_of_a_long_path_reproduce_its_segments():
    P = random_walk(100, 3, ratio=100.0, seed=6)
    whole = Curve(P).bezier
    parts = [Curve(P[0:41], trail=P[41]), Curve(P[40:71], lead=P[39], trail=P[71]),
             Curve(P[70:], lead=P[69])]
    assert np.array_equal(np.concatenate([c.bezier for c in parts]), whole)


def test_breaks_give_exactly_the_separate_pieces():
    """A curve with breaks computes, all at once, the segments of the pieces built one by one."""
    rng = np.random.default_rng(11)
    P = rng.normal(size=(60, 3)) * rng.uniform(0.1, 10, size=(60, 1))
    br = [1, 2, 17, 40, 58]
    whole = Curve(P, 0.5, breaks=br)
    cuts = [0] + br + [len(P) - 1]
    refs = [Curve(P[a:b + 1], 0.5) for a, b in zip(cuts[:-1], cuts[1:])]
    assert np.allclose(whole.bezier, np.concatenate([r.bezier for r in refs]), rtol=1e-13, atol=1e-13)
    prev, nxt = whole.neighbour_edges()
    rp, rn = zip(*(r.neighbour_edges() for r in refs))
    assert np.array_equal(prev, np.concatenate(rp)) and np.array_equal(nxt, np.concatenate(rn))
    for piece, ref in zip(whole.pieces(), refs):
        assert np.array_equal(piece.points, ref.points)
        assert np.allclose(piece.segment_eval([0, piece.n_segments - 1], [0.3, 0.7]),
                           ref.segment_eval([0, ref.n_segments - 1], [0.3, 0.7]), rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError):
        Curve(P, 0.5, breaks=[0])
    with pytest.raises(ValueError):
        Curve(P, 0.5, closed=True, breaks=[3])
