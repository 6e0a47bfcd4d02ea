"""How the feed profile's duration converges with its grid (toolpath.motion.feed), and the C passes' shared
node data (toolpath/_feedkernel.c evaluates every grid node once) against the Python passes.

The discretized problem — σ̇² linear in σ on every interval, the limits on the Bernstein hull of each
interval — is solved exactly by the passes, so refining a grid by halving every interval can only
shorten the motion (a motion of the coarse grid is one of the fine grid's: on each half the polynomials
are the same, and the hull of a half lies within the hull of the whole); and where an acceleration
limit binds the discretization is first order, so doubling the intervals at least about halves the
excess over a much finer grid. Measured on the benchmark's kind of walk (1000 waypoints, excess over
384 per segment): 4.29 % at 8, 1.69 % at 16, 0.71 % at 32, 0.31 % at 64 per segment (ratios 2.3-2.5).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.test_motion_feed import wiggle
from toolpath.certify import certify
from toolpath.curve import Curve
from toolpath.motion import feed_passes
from toolpath.motion.feed import feed_profile

VMAX, AMAX = np.array([50.0, 40.0]), np.array([500.0, 400.0])
KW = dict(feed=float(np.linalg.norm(VMAX)), vmax=VMAX, amax=AMAX)


@pytest.mark.parametrize("seed", [3, 8])
def test_halving_every_interval_never_lengthens_the_motion(seed):
    """Uniform grids K, 2K, 4K, 8K (the graded intervals at the stops nest too: their edges are
    2^-j/K): each duration at most the coarser one's (to rounding), on a certified walk with stops."""
    pieces = certify(wiggle(60, 2, seed=seed), 0.5, False, "split", "refine").pieces
    durations = [feed_profile(pieces, per_segment=K, **KW).duration for K in (3, 6, 12, 24)]
    assert all(fine <= coarse * (1 + 1e-12) for coarse, fine in zip(durations, durations[1:]))
    assert durations[-1] < durations[0] * 0.99            # and refining does gain, the test can fail


def test_first_order_where_acceleration_binds():
    """Excess over 384 per segment at K = 8, 16, 32 on a certified walk whose acceleration limits bind:
    each doubling at least about halves it (ratio > 1.8; measured 2.3-2.5)."""
    pieces = certify(wiggle(120, 2, seed=5), 0.5, False, "split", "refine").pieces
    best = feed_profile(pieces, per_segment=384, **KW).duration
    excess = [feed_profile(pieces, per_segment=K, **KW).duration / best - 1 for K in (8, 16, 32)]
    assert excess[0] > 0.01                                 # far from converged at 8: a real test
    assert excess[1] < excess[0] / 1.8 and excess[2] < excess[1] / 1.8


@pytest.mark.parametrize("K", [3, 5, 7, 10, 11])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_shared_nodes_kernel_against_python(K, dim):
    """Grids whose neighbouring intervals meet at a t that is not bitwise the same ((K − 1)/K against
    1 − 1/K next to a graded end), several parts (pieces that do not join: the kernel writes each part's
    σ̇² into the one array, the parts sharing a stop node), 1 to 3 axes: the C passes give the Python
    passes' profile."""
    if not feed_passes.kernel_available():
        pytest.skip("the C feed kernel is not built")
    pts = wiggle(16, max(dim, 2), seed=K + dim)[:, :dim] if dim > 1 else \
        np.column_stack([np.cumsum(np.random.default_rng(K).uniform(0.5, 3.0, 16))])
    apart = [Curve(pts[:7]), Curve(pts[7:] + 0.5)]           # a gap: two parts
    vmax, amax = np.array([10.0, 7.0, 2.0])[:dim], np.array([40.0, 30.0, 10.0])[:dim]
    for curves in (Curve(pts, breaks=[5, 11]), apart):
        kw = dict(feed=9.0, vmax=vmax, amax=amax, per_segment=K)
        a = feed_profile(curves, use_kernel=True, **kw)
        b = feed_profile(curves, use_kernel=False, **kw)
        assert a.n_intervals == b.n_intervals
        np.testing.assert_allclose(a.w, b.w, rtol=1e-9, atol=1e-12 * a.w.max())
        # (where the motion all but stops inside a piece one pass may give σ̇² = 0 and the other 1e-14:
        # both right to rounding, and the time near such a node goes as 1/√w)
        assert a.duration == pytest.approx(b.duration, rel=1e-7)
        assert a.w[0] == 0.0 and a.w[-1] == 0.0 and np.all(a.w >= 0)
