"""The compiled arc-length kernel (toolpath/_arckernel.c) against the numpy form of the same algorithm.

Both are also held to the independent references of tests/test_arclength.py: that module runs on the
kernel wherever it is built, and once more here, in a subprocess, on the numpy form.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import toolpath.arclength as arclength
from tests.conftest import random_walk
from tests.test_arclength import ref_length, ref_point_at
from toolpath import arckernel
from toolpath.arclength import ArcLength
from toolpath.sampling import sample_count, step_polyline
from toolpath.curve import Curve

ROOT = Path(__file__).resolve().parent.parent
KERNEL = arclength._KERNEL
needs_kernel = pytest.mark.skipif(KERNEL is None, reason="the C kernel is not built here")


def test_kernel_is_built_where_a_compiler_is():
    """`pip install` compiles the kernel where there is a C compiler: without it, --step is ~3x slower."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: the numpy form is used")
    assert KERNEL is not None


def both(monkeypatch, f):
    """f() with the numpy form, then with the kernel."""
    with monkeypatch.context() as m:
        m.setattr(arclength, "_KERNEL", None)
        first = f()
    return first, f()


CURVES = {
    "walk 3D, edges 100x": lambda: Curve(random_walk(600, 3, 100.0, seed=3), 0.5),
    "walk 2D, closed": lambda: Curve(random_walk(300, 2, 30.0, seed=4), 0.5, closed=True),
    "hairpins at alpha 0 (cusps)": lambda: Curve(np.array([[0, 0], [1, 0], [0.2, 0], [2, 0], [2, 1.0]]), 0.0),
    "hairpins at alpha 1": lambda: Curve(np.array([[0, 0, 0], [3, 0, 0], [1, 0, 0], [1, 2, 0.5]]), 1.0),
    "walk 3D at alpha 0.2, breaks": lambda: Curve(random_walk(500, 3, 100.0, seed=8), 0.2, breaks=[5, 6, 250]),
}


@needs_kernel
@pytest.mark.parametrize("name", CURVES)
def test_kernel_matches_numpy(monkeypatch, name):
    """Lengths to 1e-14, the inverse at random (unsorted, out-of-range) arc lengths and --step / --count
    samples to 1e-10 of the step: the two forms split panels in another order and sum in another order,
    nothing more."""
    c = CURVES[name]()
    (L0, L1) = both(monkeypatch, lambda: ArcLength(c, window=128).segment_lengths)
    assert np.abs(L0 - L1).max() <= 1e-14 * L0.max()
    total = L0.sum()
    s = np.random.default_rng(1).uniform(-0.1 * total, 1.1 * total, 3000)
    s[:3] = 0.0, total, 0.5 * total
    (a0, a1) = both(monkeypatch, lambda: ArcLength(c, window=128).points(s))
    assert np.isfinite(a1).all() and np.abs(a0 - a1).max() <= 1e-11 * total
    step = total / (7.3 * c.n_segments)
    (p0, p1) = both(monkeypatch, lambda: step_polyline(c, step, ArcLength(c, window=128)))
    assert len(p0[0]) == len(p1[0]) and np.array_equal(p0[1], p1[1])
    assert np.abs(p0[0] - p1[0]).max() <= 1e-10 * step and np.abs(p0[2] - p1[2]).max() <= 1e-10 * step
    (q0, q1) = both(monkeypatch, lambda: sample_count(c, 2 * c.n_segments + 3))
    assert np.abs(q0 - q1).max() <= 1e-10 * total / (2 * c.n_segments + 2)


@needs_kernel
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), dim=st.sampled_from([2, 3]), alpha=st.floats(0.0, 1.0),
       n=st.integers(3, 80), ratio=st.floats(1.0, 300.0), per=st.floats(0.05, 3000.0))
def test_kernel_step_samples_match_numpy(seed, dim, alpha, n, ratio, per):
    """Any walk, any α, steps from 20 segments down to 1/3000 of one: the same sample count and the
    same points to 1e-9 of the step (the bound --step promises against the exact points)."""
    c = Curve(random_walk(n, dim, ratio, seed=seed), alpha)
    arc = ArcLength(c)
    step = arc.total / (per * c.n_segments)
    pts1, _, rem1 = step_polyline(c, step, arc)
    saved = arclength._KERNEL
    arclength._KERNEL = None
    try:
        pts0, _, rem0 = step_polyline(c, step, ArcLength(c))
    finally:
        arclength._KERNEL = saved
    assert np.isfinite(pts1).all()
    assert len(pts0) == len(pts1)
    assert np.abs(pts0 - pts1).max() <= 1e-9 * step and abs(rem0[-1] - rem1[-1]) <= 1e-9 * step


def hairpins(seed, n=30):
    """Collinear back-and-forth waypoints: the speed vanishes where the curve turns, often near a
    segment's end."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.choice([-1.0, 1.0], n) * rng.uniform(0.1, 3.0, n))
    return Curve(np.column_stack([x, np.zeros(n)]), 0.5)


@needs_kernel
def test_fine_steps_through_turning_points(monkeypatch):
    """1800 samples per segment of collinear hairpins: a Newton step from near a panel end where the
    speed vanishes used to be clipped onto the bracket's ends and go back and forth between them, and
    the sample ended at the segment's end (up to 0.07·S off; in both forms, seeds 1, 10, 11, 34, 40, 49
    here). Steps now stay strictly inside the bracket or bisect; the forms agree, and samples in the
    last 2% of segments match quad + brentq."""
    for seed in range(60):
        c = hairpins(seed)
        step = ArcLength(c).total / (1800 * c.n_segments)
        (p0, p1) = both(monkeypatch, lambda: step_polyline(c, step, ArcLength(c))[0])
        assert len(p0) == len(p1) and np.abs(p0 - p1).max() <= 1e-9 * step, seed
        if seed in (1, 11, 34):
            ref = np.array([ref_length(B) for B in c.bezier])
            cum = np.concatenate([[0.0], np.cumsum(ref)])
            k = np.arange(len(p1) - 1)
            seg = np.searchsorted(cum, k * step, side="right") - 1
            gap = cum[np.minimum(seg + 1, c.n_segments)] - k * step
            near_end = k[gap < 0.02 * ref[np.minimum(seg, c.n_segments - 1)]]
            for j in near_end[::max(1, len(near_end) // 25)]:
                assert np.linalg.norm(p1[j] - ref_point_at(c, cum, j * step)) <= 1e-9 * step, (seed, j)


@needs_kernel
def test_window_buffers_are_reused_only_when_nothing_refers_to_them():
    """A freed window's buffers go to the next window of the thread, but never while a view of them
    (its segment lengths, say) is alive: what a caller kept keeps its values."""
    c1, c2 = (np.asarray(Curve(random_walk(200, 3, 50.0, seed=s), 0.5).coef(0, 199)) for s in (1, 2))
    w = KERNEL.window(c1)
    kept, expected = w.segment_lengths, w.segment_lengths.copy()
    first = id(w._buf)                           # (ids: a reference would itself block the reuse)
    del w
    w2 = KERNEL.window(c2)                       # the first buffers are still referred to: fresh ones
    assert id(w2._buf) != first and np.array_equal(kept, expected)
    del kept, w2
    w3 = KERNEL.window(c1)                       # now the freed buffers are taken again
    assert np.array_equal(w3.segment_lengths, expected)
    reused = id(w3._buf)
    del w3
    w4 = KERNEL.window(c2[:, :50])               # a smaller window fits in them
    assert id(w4._buf) == reused
    assert id(KERNEL.window(c2)._buf) != reused  # (w4 still holds them)


@needs_kernel
def test_stale_library_falls_back_to_numpy(monkeypatch):
    """A library of another ABI (an editable install not rebuilt after a change of the C file) is refused
    with a warning, never called."""
    monkeypatch.setattr(arckernel, "ABI", arckernel.ABI + 1)
    with pytest.warns(UserWarning, match="out of date"):
        assert arckernel.load() is None
    monkeypatch.setattr(arckernel, "ABI", arckernel.ABI - 1)
    monkeypatch.setattr(arckernel.ctypes, "CDLL", lambda path: object())   # older than tp_abi itself
    with pytest.warns(UserWarning, match="out of date"):
        assert arckernel.load() is None


def test_no_kernel_variable_forces_numpy(monkeypatch):
    monkeypatch.setenv("TOOLPATH_NO_KERNEL", "1")
    assert arckernel.load() is None


@pytest.mark.slow
@needs_kernel
def test_arclength_suite_on_the_numpy_form():
    """tests/test_arclength.py, which checks against quad and brentq, passes on the numpy form too."""
    env = dict(os.environ, TOOLPATH_NO_KERNEL="1")
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(ROOT / "tests" / "test_arclength.py")],
                          cwd=ROOT, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]


def test_folded_tables_are_the_full_map():
    """The C file's halved map (sums and differences of the values at x and −x, arckernel.fold) gives the
    F series and the knot values of the full map, for any values: to the rounding of the products."""
    M = np.hstack([arclength._VALUES_TO_F, arclength._VALUES_TO_KF[:, 1:-1]])
    even, odd = arckernel.fold(M)
    h = arckernel.NODES // 2
    for v in np.random.default_rng(2).uniform(0.0, 5.0, (20, arckernel.NODES)):
        u = np.r_[v[:h] + v[:h:-1], v[h]]
        w = v[:h] - v[:h:-1]
        ou, ow = u @ even, w @ odd
        F = np.empty(42)
        F[1::2], F[2::2], F[0] = ou[:21], ow[:20], ou[21] + ow[20]
        knots = ou[22:28] + ow[21:27]
        full = v @ M
        assert np.abs(np.r_[F, knots] - full).max() <= 1e-14 * np.abs(v).sum()
        assert not ou[28:].any() and not ow[27:].any()
