"""The compiled broad phase (toolpath/_broadphase.c) against brute force, and certification with it
against certification with the numpy broad phase (sort and sweep, k-d tree)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import random_walk
from tests.shapes import clean_contour, figure_eight, helix_ramp, tight_spiral
from toolpath import broadphase
from toolpath.certify import certify
from toolpath.errors import NotCertifiedError

needs_grid = pytest.mark.skipif(not broadphase.available(), reason="the C broad phase is not built here")


def brute(lo, hi, active=None) -> set:
    m = len(lo)
    i, j = np.triu_indices(m, 1)
    lo, hi = lo.astype(float), hi.astype(float)
    ok = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)      # closed intervals: touching meets
    if active is not None:
        ok &= active[i] | active[j]
    return set(zip(i[ok].tolist(), j[ok].tolist()))


def found(lo, hi, active=None, brute=0) -> set:
    """The grid's pairs (``brute`` = 0: the grid even for a few active boxes), checked for form."""
    pairs = broadphase.box_pairs(lo, hi, active, brute)
    assert pairs.shape[1] == 2 and (pairs[:, 0] < pairs[:, 1]).all()
    got = set(map(tuple, pairs.tolist()))
    assert len(got) == len(pairs), "a pair reported twice"
    return got


def test_grid_is_built_where_a_compiler_is():
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: the numpy broad phase is used")
    assert broadphase.available()


@needs_grid
@settings(max_examples=250, deadline=None)
@given(st.integers(0, 120), st.integers(1, 3), st.integers(0, 2**32 - 1), st.floats(-4, 4),
       st.sampled_from(["none", "some", "all"]), st.booleans())
def test_grid_finds_exactly_the_pairs_of_brute_force(m, dim, seed, log_scale, active_mode, snap):
    """Boxes of heavy-tailed sizes (a few cover everything), on a coarse lattice where `snap` (so that
    boxes touch, coincide and sit on cell boundaries), degenerate (points) and infinite ones included."""
    rng = np.random.default_rng(seed)
    scale = 10.0 ** log_scale
    c = rng.normal(size=(m, dim)) * scale * 10
    e = np.abs(rng.standard_cauchy(size=(m, dim))) * scale * rng.uniform(0, 1)
    if snap:
        c, e = np.round(c / scale) * scale, np.round(e / scale) * scale
    lo, hi = (c - e).astype(np.float32), (c + e).astype(np.float32)
    if m > 3:
        k = rng.integers(m)
        lo[k] = hi[k] = hi[rng.integers(m)]                        # a point box on another's corner
        lo[2], hi[2] = hi[2], lo[2]                                # inverted (never made by callers)
        lo[0, 0] = -np.inf if seed % 3 == 0 else lo[0, 0]          # overflow to infinity
        hi[1, -1] = np.inf if seed % 5 == 0 else hi[1, -1]
    active = {"none": None, "some": rng.random(m) < 0.2, "all": np.ones(m, dtype=bool)}[active_mode]
    assert found(lo, hi, active) == brute(lo, hi, active)
    if active is not None:                                      # a few active boxes against all
        assert found(lo, hi, active, brute=m) == brute(lo, hi, active)


@needs_grid
@pytest.mark.parametrize("dim", [2, 3])
def test_grid_on_a_dense_walk_and_a_far_offset(dim):
    """A random walk that doubles back (where the sweep gives up), then the same boxes 1e7 away from the
    origin with cells far finer than the offset, and a path that spans 10^9 of its cell size."""
    P = random_walk(1500, dim, 100.0, seed=dim)
    a, b = P[:-1], P[1:]
    r = 0.1 * np.linalg.norm(b - a, axis=1)
    lo, hi = (np.minimum(a, b) - r[:, None]).astype(np.float32), (np.maximum(a, b) + r[:, None]).astype(np.float32)
    assert found(lo, hi) == brute(lo, hi)
    active = np.zeros(len(lo), dtype=bool)
    active[::37] = True
    assert found(lo, hi, active) == brute(lo, hi, active)
    assert found(lo, hi, active, broadphase.BRUTE) == brute(lo, hi, active)
    far = (lo.astype(float) + 1e7).astype(np.float32), (hi.astype(float) + 1e7).astype(np.float32)
    assert found(*far) == brute(*far)
    wide_lo, wide_hi = lo.copy(), hi.copy()
    wide_lo[0], wide_hi[0] = -1e9, -1e9 + 1                   # one far-away box stretches the range
    assert found(wide_lo, wide_hi) == brute(wide_lo, wide_hi)


SHAPES = {
    "rough walk 3D (corners split, refined)": (lambda: random_walk(3000, 3, 100.0, seed=11), False, "split"),
    "rough walk 2D (corners split, refined)": (lambda: random_walk(2000, 2, 30.0, seed=12), False, "split"),
    "tight spiral": (lambda: tight_spiral(turns=12, n=200), False, "split"),
    "clean contour": (lambda: clean_contour(), True, "split"),
    "helix": (lambda: helix_ramp(), False, "split"),
    "figure eight (crossing, reported)": (lambda: figure_eight(), True, "report"),
}


@needs_grid
@pytest.mark.parametrize("name", SHAPES)
def test_certification_is_the_same_with_either_broad_phase(monkeypatch, name):
    """Same overlaps, crossings, rounds, inserted points and final path, whichever broad phase runs
    (the grid, or the sweep with its k-d fallback and k-d incremental rounds)."""
    make, closed, corners = SHAPES[name]
    P = make()
    overlaps = "refine" if corners == "split" else "report"

    def run():
        try:
            c = certify(P, 0.5, closed, corners=corners, overlaps=overlaps)
        except NotCertifiedError as e:            # the same refusal, naming the same pairs
            return (None, None, None, str(e))
        return (c.rounds, c.inserted_points, c.path.points.copy(), c.overlap_pairs.tolist(),
                c.crossing_pairs.tolist(), c.joins_failed, c.certified)

    grid = run()
    with monkeypatch.context() as m:
        m.setattr(broadphase, "available", lambda: False)
        numpy_form = run()
    assert grid[:2] == numpy_form[:2]
    assert (grid[2] is None) == (numpy_form[2] is None)
    assert grid[2] is None or np.array_equal(grid[2], numpy_form[2])
    assert grid[3:] == numpy_form[3:]
    if "3D" in name:
        assert grid[0] >= 2                  # refinement rounds ran, so the incremental path was taken


def test_no_kernel_variable_and_stale_builds_fall_back(monkeypatch):
    """The grid loads through the same guard as the arc-length kernel: TOOLPATH_NO_KERNEL, or a library
    of another ABI, gives None (a stale one with a warning), and certify then runs the numpy form."""
    from toolpath import compiled
    if broadphase.available():
        with pytest.warns(UserWarning, match="out of date"):
            assert compiled.library("_broadphase", "bp_abi", broadphase.ABI + 1, "x") is None
    monkeypatch.setenv("TOOLPATH_NO_KERNEL", "1")
    assert compiled.library("_broadphase", "bp_abi", broadphase.ABI, "x") is None
