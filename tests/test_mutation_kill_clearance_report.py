"""The clearance report's proven lower bound is a true lower bound (issue 21, mutant
``clearance.py:check_clearance:f03cc23d``: the densely proven bound without its ``− e`` overstates it).

A curve dips toward a box's top face with its lowest points at parameters no bisection hits (not
dyadic), so the chords of the pieces around them pass farther from the face than the curve: the
distance of every point is its height above the face, sampled densely here (20001 points per
segment), and the lower bound of every certified segment must not exceed it.
"""

from __future__ import annotations

import numpy as np

from tests.test_mutation_guards_clearance import _box_triangles
from toolpath import clearance as cl
from toolpath import obstacles as ob
from toolpath.curve import Curve

WAYPOINTS = [(0.0, 0.0, 3.0), (4.0, 0.5, 1.2), (8.0, -0.3, 1.6), (12.0, 0.0, 3.0), (15.0, 1.0, 1.9)]
FLOOR = ((-100.0, -100.0, -10.0), (100.0, 100.0, 0.0))       # its top face z = 0 under the whole curve


def _heights(curve, per=20001):
    t = np.linspace(0.0, 1.0, per)[:, None]
    B = curve.bezier
    z = ((1 - t) ** 3 * B[:, 0, 2] + 3 * (1 - t) ** 2 * t * B[:, 1, 2] + 3 * (1 - t) * t ** 2 * B[:, 2, 2]
         + t ** 3 * B[:, 3, 2])
    return z.min(axis=0), t[z.argmin(axis=0), 0]


def test_proven_lower_bounds_do_not_exceed_the_real_distance():
    c = Curve(np.array(WAYPOINTS))
    true, at = _heights(c)
    # Distance to the box = height above its top face (every point is over the face and above it).
    assert np.all(true > 0.5)
    k = int(true.argmin())                                   # the lowest point lies between the cuts
    assert 0.05 < at[k] < 0.95 and abs(at[k] * 1024 - round(at[k] * 1024)) > 1e-3, at
    obs = ob.Obstacles(_box_triangles(*FLOOR))
    dense = 0
    for margin in np.geomspace(0.002, 0.3, 40):      # where the cuts fall relative to the margin varies
        C = float(true.min()) - margin
        chk = cl.check_clearance([c], obs, C)
        assert chk.certified, margin
        dense += not chk.by_bound[k]
        assert np.all(chk.lower >= C)
        assert np.all(chk.lower <= true + 1e-9), (margin, (chk.lower - true).max())
    assert dense >= 20                                       # most margins are decided densely
