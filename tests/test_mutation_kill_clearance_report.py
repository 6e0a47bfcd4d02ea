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
        # measured: exact distances at points of the curve (resolved up to 2C + h): never below it
        assert np.all(chk.measured >= np.minimum(true, 2 * C + chk.h) - 1e-9), margin
    assert dense >= 20                                       # most margins are decided densely


def _box_distance(X, lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.linalg.norm(np.maximum(np.maximum(lo - X, X - hi), 0.0), axis=1)


def test_how_close_a_failed_curve_comes_is_never_closer_than_it_comes():
    """Where a segment fails, ``lower`` says how close its curve is known to come (README: no lower
    bound): never below the curve's real distance (mutant 9cc6ceaa reported its edge's distance,
    although the curve bulges away from the block under the edge's middle)."""
    c = Curve(np.array([(-3.0, 0.0, -2.0), (0.0, 0.0, 1.0), (10.0, 0.0, 1.0), (13.0, 0.0, -2.0)]))
    block = ((4.5, -1.0, -3.0), (5.5, 1.0, 0.5))                 # under the middle edge, 0.5 below it
    t = np.linspace(0.0, 1.0, 20001)[:, None]
    B = c.bezier[1]
    X = (1 - t) ** 3 * B[0] + 3 * (1 - t) ** 2 * t * B[1] + 3 * (1 - t) * t ** 2 * B[2] + t ** 3 * B[3]
    true = _box_distance(X, *block).min()
    assert 0.7 < true < 1.3                                      # the curve stays farther than its edge
    C = true + 0.2
    chk = cl.check_clearance([c], ob.Obstacles(_box_triangles(*block)), C)
    assert not chk.ok[1] and abs(chk.edge_distance[1] - 0.5) < 1e-12
    assert true - 1e-9 <= chk.lower[1] <= chk.measured[1]
    # measured, on every segment: exact distances at points of its curve, resolved up to 2C + h
    B = c.bezier
    Xs = ((1 - t) ** 3)[None] * B[:, None, 0] + (3 * (1 - t) ** 2 * t)[None] * B[:, None, 1] \
        + (3 * (1 - t) * t ** 2)[None] * B[:, None, 2] + (t ** 3)[None] * B[:, None, 3]
    each = np.array([_box_distance(x, *block).min() for x in Xs])
    assert each[0] > 2 * C + chk.h[0] and each[2] > 2 * C + chk.h[2]  # the outer ones: beyond the cap
    assert np.all(chk.measured >= np.minimum(each, 2 * C + chk.h) - 1e-9)


def test_measured_distances_are_taken_at_points_of_each_segments_own_curve():
    """A symmetric dip over the floor (its lowest point the middle of segment 1) and a last waypoint
    low over it: every segment's measured distance is the height of a point of its own curve — at
    least its lowest height (resolved up to 2C + h), and segment 1's middle is measured exactly."""
    c = Curve(np.array([(-3.0, 0.0, 4.0), (0.0, 0.0, 1.0), (10.0, 0.0, 1.0), (13.0, 0.0, 4.0),
                        (16.0, 0.0, 0.3)]))
    true, at = _heights(c)
    assert abs(at[1] - 0.5) < 1e-4 and true[2] > 0.9 and abs(true[3] - 0.3) < 1e-12
    for C in (0.2, 0.25):
        chk = cl.check_clearance([c], ob.Obstacles(_box_triangles(*FLOOR)), C)
        assert np.all(chk.measured >= np.minimum(true, 2 * C + chk.h) - 1e-9), C
        assert abs(chk.measured[1] - min(true[1], 2 * C + chk.h[1])) < 1e-9
