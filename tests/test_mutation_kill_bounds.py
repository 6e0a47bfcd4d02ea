"""bounds.segment_distances against exact rational arithmetic on near-parallel skew segments (issue 21).

Known defect, found by the oracle of tests/test_mutation_kill_clearance.py and not fixed here (bounds.py is
being split): the a·c − b² form overestimates near-parallel crossing 3D segments by ~1e-8 of their length,
above the 2·SAFETY·L the two capsule radii of certify's 3D overlap test carry. Strict xfail: it fails
loudly once fixed, so that the marker is removed.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.test_mutation_kill_clearance import _exact_segment_distance, _skew_near_parallel_pairs
from toolpath import bounds


@pytest.mark.xfail(strict=True, reason="near-parallel 3D segment distances overestimated (~1e-8 of L)")
def test_near_parallel_skew_segments_within_the_capsule_padding():
    p0, p1, q0, q1 = _skew_near_parallel_pairs(120, 5)
    got = bounds.segment_distances(p0, p1, q0, q1)
    want = np.array([_exact_segment_distance(*x) for x in zip(p0, p1, q0, q1)])
    L = np.linalg.norm(p1 - p0, axis=1)
    assert np.all(got - want <= 2 * bounds.SAFETY * L)
