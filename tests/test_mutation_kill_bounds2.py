"""Kill tests for the mutants of ``toolpath/bounds.py``'s ``region_extents`` left open at stop 26 (``python
tools/mutation.py --file bounds.py --function region_extents``, issue 21, stop 27).

``region_extents`` grows a region whose end is moved out by an overshoot by a bound on the rounding of
that moved end (``B₃ + after·axis`` rounded to the coordinates' grid). Which magnitude that bound is taken
from is told apart only by a segment whose two ends differ in magnitude: here one from near 0 to about
1e15 at α ≠ ½, in both directions, so that the far end is moved out once as the segment's end
(``after``) and once as its start (``before``), the near end never. The checks are against computations
made here: the exact end point (50 digits, mpmath) of the region as defined (edge end moved out by the
overshoot along the exact unit axis) must lie within the growth of the rounded one, the growth must
cover the worst rounding of that end's last operation (half an ulp per axis of its coordinates), and it
must not be wildly larger than the rounding (16·√d·ε of the ends' magnitude).
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from toolpath import bounds
from toolpath.curve import Curve

EPS = np.finfo(float).eps
# Segment 1 runs from (0.37, −0.21) to (1e15, 2.5e12); its neighbours turn sharply enough that at
# α = 0.75 and 1 its far end overshoots (by 1.3e11 and 4e12: 1e-4 and 4e-3 of its length), its near end not.
NEAR_TO_FAR = np.array([[-9.7e14, 3.8e14], [0.37, -0.21], [1e15, 2.5e12], [9e13, 2.3e14]])


def _exact_end(a, b, over):
    """``b + over·(b − a)/|b − a|`` in 50-digit arithmetic, from the float inputs as given."""
    with mpmath.workdps(50):
        a = [mpmath.mpf(float(v)) for v in a]
        b = [mpmath.mpf(float(v)) for v in b]
        e = [y - x for x, y in zip(a, b)]
        n = mpmath.sqrt(sum(v * v for v in e))
        return [y + mpmath.mpf(float(over)) * v / n for y, v in zip(b, e)]


def _distance(p, q) -> float:
    with mpmath.workdps(50):
        return float(mpmath.sqrt(sum((mpmath.mpf(float(x)) - y) ** 2 for x, y in zip(p, q))))


@pytest.mark.parametrize("alpha", [0.75, 1.0])
@pytest.mark.parametrize("reverse", [False, True])
def test_growth_of_a_segment_from_near_zero_to_1e15_covers_the_rounding_of_its_moved_end(alpha, reverse):
    P = NEAR_TO_FAR[::-1].copy() if reverse else NEAR_TO_FAR
    c = Curve(P, alpha)
    g = 1                                          # the segment (0.37, −0.21) ↔ (1e15, 2.5e12), either way
    ext = bounds.segment_extents(c)
    reg = bounds.region_extents(c, ext)
    regions = bounds.bounding_regions(c)
    B = c.bezier[g]
    d = P.shape[1]
    if reverse:                                    # the far end is B₀: moved out before it
        assert ext.before[g] > 0 and ext.after[g] == 0
        end, exact = regions.a[g], _exact_end(B[3], B[0], reg.before[g])
        grow = reg.before[g] - ext.before[g]
    else:
        assert ext.after[g] > 0 and ext.before[g] == 0
        end, exact = regions.b[g], _exact_end(B[0], B[3], reg.after[g])
        grow = reg.after[g] - ext.after[g]
    # the half-width grows by the same amount (up to the rounding of the sums)
    assert reg.lateral[g] - ext.lateral[g] == pytest.approx(grow, abs=4 * np.spacing(reg.lateral[g]))
    assert 1e-5 < max(ext.before[g], ext.after[g]) / np.hypot(*(B[3] - B[0])) < 1e-2   # a small overshoot
    far = float(np.abs(end).max())
    assert far > 9e14
    # the rounding the growth must cover: the moved end as computed against the exact one, and the worst
    # case of its last rounding (half an ulp of each coordinate)
    assert _distance(end, exact) <= grow
    assert grow >= 0.5 * np.sqrt(d) * np.spacing(far)
    # and not a margin of another order (false alarms): at most 16·√d·ε of the ends' magnitude
    M = max(np.abs(B[0]).max(), np.abs(B[3]).max())
    assert grow <= 16 * np.sqrt(d) * EPS * M
    # the unmoved segments of this path are left exactly alone
    moved = (ext.before > 0) | (ext.after > 0)
    assert (reg.lateral[~moved] == ext.lateral[~moved]).all()
