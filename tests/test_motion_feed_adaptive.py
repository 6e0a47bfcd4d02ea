"""The default (adaptive) grid of the feed profile: intervals per segment from the segment's parameter
speed (toolpath.motion.feed_passes.adaptive_counts), against the fine uniform grid and against the limits.

The limits are checked densely at 10⁵ times spread evenly over the motion (not at the grid's nodes, which
the checks do not use), from Profile.evaluate and from finite differences of positions taken from the
Curve itself; durations against a grid of 192 per segment and against an independent forward/backward
integration in arc length (tests/test_motion_feed.py's reference_duration).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.test_motion_feed import curve_positions, reference_duration, wiggle
from toolpath.certify import certify
from toolpath.curve import Curve
from toolpath.motion import feed_passes
from toolpath.motion.feed import feed_profile

FINE = 192


def certified(n, dim, seed, scale=1.0):
    return certify(wiggle(n, dim, seed=seed) * scale, 0.5, False, "split", "refine").pieces


def dense_check(p, vmax, amax, feed, samples=100_000):
    """Largest ratios to the limits at ``samples`` evenly spread times: (|v_i|/vmax_i, |a_i|/amax_i,
    |v|/feed) from Profile.evaluate, and (velocity, acceleration) from differences of Curve positions."""
    t = np.linspace(0.0, p.duration, samples)
    _, vel, acc = p.evaluate(t)
    h = t[1] - t[0]
    X = curve_positions(p, t)
    v_fd = np.diff(X, axis=0) / h
    a_fd = np.diff(X, 2, axis=0) / h ** 2
    return (float((np.abs(vel) / vmax).max()), float((np.abs(acc) / amax).max()),
            float(np.linalg.norm(vel, axis=1).max() / feed),
            float((np.abs(v_fd) / vmax).max()), float((np.abs(a_fd) / amax).max()))


# --- the counts -------------------------------------------------------------------------------------
def test_counts_follow_the_parameter_speed():
    """Equal edges on a line: |C'| constant, the fewest intervals; one edge 8x the others: the segments
    next to it (whose parameter speed varies, measured here densely) get more, the rest stay at the least."""
    even = Curve(np.column_stack([np.arange(8.0), np.zeros(8)]))
    assert np.all(feed_passes.adaptive_counts(even) == feed_passes.ADAPTIVE_MIN)
    x = np.array([0, 1, 2, 3, 11, 12, 13, 14, 15.0])
    uneven = Curve(np.column_stack([x, np.zeros_like(x)]))
    counts = feed_passes.adaptive_counts(uneven)
    t = np.linspace(0, 1, 1001)
    rho = []
    for i in range(uneven.n_segments):
        s = np.linalg.norm(uneven.segment_eval(np.full(len(t), i), t, 1), axis=1)
        rho.append(s.max() / s.min())
    rho = np.array(rho)
    assert np.all((counts >= feed_passes.ADAPTIVE_MIN) & (counts <= feed_passes.ADAPTIVE_MAX))
    assert counts[np.argmax(rho)] > feed_passes.ADAPTIVE_MIN
    flat = rho < 1.05
    assert flat.any() and np.all(counts[flat] == feed_passes.ADAPTIVE_MIN)
    order = np.argsort(rho)
    assert np.all(np.diff(counts[order]) >= 0)          # more variation, never fewer intervals


def test_grid_counts_match_the_kernel_and_python_passes():
    """Per-segment counts, a break (graded intervals both sides), 3 axes: the C passes and the Python
    ones give the same profile, and the grid has the counts asked for."""
    if not feed_passes.kernel_available():
        pytest.skip("the C feed kernel is not built")
    c = Curve(wiggle(12, 3, seed=2), breaks=[5])
    kw = dict(feed=9.0, vmax=[10.0, 7.0, 2.0], amax=[40.0, 30.0, 10.0])
    a = feed_profile(c, use_kernel=True, **kw)
    b = feed_profile(c, use_kernel=False, **kw)
    np.testing.assert_allclose(a.w, b.w, rtol=1e-9, atol=1e-12 * a.w.max())
    assert a.duration == pytest.approx(b.duration, rel=1e-9)
    counts = feed_passes.adaptive_counts(c)
    g = a._g
    per_seg = np.bincount(g.seg, minlength=c.n_segments)
    graded = feed_passes.GRADED * ((np.isin(np.arange(c.n_segments), [0, 5])).astype(int)
                                   + (np.isin(np.arange(c.n_segments), [4, c.n_segments - 1])).astype(int))
    np.testing.assert_array_equal(per_seg, counts + graded)
    # the intervals tile every segment exactly: [0, 1] in t, in order
    for i in range(c.n_segments):
        sel = g.seg == i
        assert g.t0[sel][0] == 0.0 and g.t1[sel][-1] == 1.0
        np.testing.assert_array_equal(g.t0[sel][1:], g.t1[sel][:-1])


def test_per_segment_refusals():
    c = Curve(np.array([[0.0, 0.0], [1.0, 0.0]]))
    for bad in (1, 0, feed_passes.MAX_PER_SEGMENT + 1):
        with pytest.raises(ValueError, match="per_segment"):
            feed_profile(c, feed=1.0, vmax=[1, 1], amax=[1, 1], per_segment=bad)


# --- against the fine grid and the limits ---------------------------------------------------------------
@pytest.mark.parametrize("seed", [1, 2])
def test_walk_within_one_percent_of_the_fine_grid_and_limits_everywhere(seed):
    """The benchmark's kind of path (a certified wiggly 2D walk, limits (50, 40) mm/s, (500, 400)
    mm/s²): the default grid's motion is at most 1 % longer than the fine grid's, not shorter (beyond
    its own convergence), and keeps every limit at 10⁵ evenly spread times."""
    pieces = certified(600, 2, seed)
    vmax, amax = np.array([50.0, 40.0]), np.array([500.0, 400.0])
    feed = float(np.linalg.norm(vmax))
    p = feed_profile(pieces, feed=feed, vmax=vmax, amax=amax)
    fine = feed_profile(pieces, feed=feed, vmax=vmax, amax=amax, per_segment=FINE).duration
    assert 0.999 * fine <= p.duration <= 1.01 * fine
    vr, ar, fr, vfd, afd = dense_check(p, vmax, amax, feed)
    assert vr <= 1 + 1e-12 and ar <= 1 + 1e-12 and fr <= 1 + 1e-12
    assert vfd <= 1 + 1e-9 and afd <= 1 + 1e-6      # second differences: rounding ≈ 4ε|x|/h²
    assert ar >= 0.99                                 # and an acceleration limit does bind


def test_not_faster_than_a_classic_fine_integration_3d():
    """3 axes, the default grid: never shorter than an independent integration in arc length on 20000
    points (which checks the limits only at its points, so is at or slightly below the optimum), at
    most 2 % longer; limits at 10⁵ evenly spread times."""
    c = Curve(wiggle(14, 3, seed=11))
    vmax, amax = np.array([12.0, 9.0, 3.0]), np.array([60.0, 45.0, 20.0])
    ref = reference_duration(c, 14.0, vmax, amax)
    p = feed_profile(c, feed=14.0, vmax=vmax, amax=amax)
    assert 0.995 * ref <= p.duration <= 1.02 * ref
    vr, ar, fr, vfd, afd = dense_check(p, vmax, amax, 14.0)
    assert max(vr, ar, fr) <= 1 + 1e-12 and vfd <= 1 + 1e-9 and afd <= 1 + 1e-6


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 30), dim=st.sampled_from([2, 3]), seed=st.integers(0, 10_000),
       feed=st.floats(0.5, 200.0), vscale=st.floats(0.3, 50.0), ascale=st.floats(0.5, 500.0),
       split=st.booleans())
def test_random_paths_default_grid_against_fine_and_limits(n, dim, seed, feed, vscale, ascale, split):
    """Random certified paths and limits: every limit at 10⁵ evenly spread times, never faster than the
    fine grid allows, and at most 15 % slower. Measured over 200 draws of this distribution (lead, stop 26):
    default/fine median 1.0014, 90th percentile 1.010, worst 1.111 (the old uniform 24 intervals: 1.0013,
    1.011, 1.146): on short paths at low acceleration the piecewise-constant σ̈ converges slowly, so 1 % is
    not a bound there (issue 22 note)."""
    pts = wiggle(n, dim, seed=seed) * (1 + seed % 7)
    rng = np.random.default_rng(seed)
    vmax = vscale * rng.uniform(0.5, 2.0, dim)
    amax = ascale * rng.uniform(0.5, 2.0, dim)
    pieces = certify(pts, 0.5, False, "split", "refine").pieces
    if split and n >= 4:
        pieces = Curve(pts, breaks=[n // 2]).pieces()
    p = feed_profile(pieces, feed=feed, vmax=vmax, amax=amax)
    vr, ar, fr, vfd, afd = dense_check(p, vmax, amax, feed)
    assert max(vr, ar, fr) <= 1 + 1e-9
    h = p.duration / (1e5 - 1)
    rounding = 64 * np.finfo(float).eps * (1 + np.abs(pts).max()) / (h * h * amax.min())  # of x'' by differences
    assert vfd <= 1 + 1e-6 and afd <= 1 + 1e-4 + rounding
    fine = feed_profile(pieces, feed=feed, vmax=vmax, amax=amax, per_segment=FINE).duration
    assert 0.999 * fine <= p.duration <= 1.15 * fine
    assert p.duration >= p.length / min(feed, float(np.linalg.norm(vmax))) * (1 - 1e-12)
