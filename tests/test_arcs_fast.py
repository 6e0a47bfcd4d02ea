"""--arcs at speed (issue 19 part 3): the compiled greedy fit (toolpath/_arcfit.c) takes the numpy
reference's decisions move for move, the dense samples of all pieces at once are those of piece by
piece, the programs still run within the tolerance in LinuxCNC's interpreter, and on a rough 3D walk
--arcs costs at most twice the G1 program."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.conftest import SAMPLES, run_cli
from tests.gcode_util import need_rs274, rs274
from tests.test_gcode_rs274 import bernstein, check_both_ways
from toolpath import pipeline
from toolpath.curve import Curve
from toolpath.gcode import GcodeSettings, arcfit, plan, render_curves
from toolpath.gcode.motion import CCW, CW, LINE, as3d, dense_points
from toolpath.waypoints import Waypoints


def walk(n: int, dim: int, seed: int) -> np.ndarray:
    """A rough random walk (many corners, many short arcs and lines); in 2D going on in X, so that it
    does not cross itself (a plane walk would, and is not certifiable)."""
    steps = np.random.default_rng(seed).normal(size=(n, dim))
    if dim == 2:
        steps[:, 0] = np.abs(steps[:, 0]) + 0.3
    return np.cumsum(steps, axis=0)


def pieces_of(P: np.ndarray) -> list[Curve]:
    return pipeline.certify_path(pipeline.prepare(Waypoints(P))).pieces


def fits(pieces, tol=0.005, decimals=4):
    return arcfit.plan_arcs_pieces(pieces, tol, rmin=0.01, decimals=decimals, radius_tol=0.0005)


def same_moves(a, b) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x.start, y.start) and np.array_equal(x.kind, y.kind) and np.array_equal(x.end, y.end)
        and np.array_equal(x.center, y.center, equal_nan=True) for x, y in zip(a, b))


@pytest.mark.parametrize("dim,seed,n", [(3, 1, 60), (3, 2, 90), (2, 3, 60), (2, 4, 90)])
def test_kernel_takes_the_reference_decisions(monkeypatch, dim, seed, n):
    if not arcfit.kernel_available():
        pytest.skip("the arc-fit kernel is not built")
    pieces = pieces_of(walk(n, dim, seed))
    assert len(pieces) > 1                                   # corners: several pieces at once
    fast = fits(pieces)
    monkeypatch.setattr(arcfit, "_LIB", None)
    slow = fits(pieces)
    assert same_moves(fast, slow)
    kinds = np.concatenate([m.kind for m in fast])
    assert ((kinds == CW) | (kinds == CCW)).sum() > 10       # arcs were fitted, not only lines


def test_kernel_on_smooth_closed_and_helical(monkeypatch):
    if not arcfit.kernel_available():
        pytest.skip("the arc-fit kernel is not built")
    t = np.linspace(0, 6 * np.pi, 90)
    cases = [[Curve(np.column_stack([np.cos(t[:-1] / 3), np.sin(t[:-1] / 3)]) * 20, closed=True)],
             [Curve(np.column_stack([10 * np.cos(t), 10 * np.sin(t), t]))]]
    for pieces in cases:
        fast = fits(pieces, 0.002)
        monkeypatch.setattr(arcfit, "_LIB", None)
        slow = fits(pieces, 0.002)
        monkeypatch.undo()
        assert same_moves(fast, slow)
        arcs = int((fast[0].kind != LINE).sum())             # a circle and a helix: mostly arcs (half
        assert arcs >= 2 and arcs >= len(fast[0]) - 2         # turns at most; lines at the ends)


def test_dense_samples_of_all_pieces_at_once_are_those_piece_by_piece():
    pieces = pieces_of(walk(300, 3, 5))
    D, starts = arcfit.dense_pieces(pieces, 0.0003)
    assert len(starts) == len(pieces) + 1
    for p, c in enumerate(pieces):
        assert np.array_equal(D[starts[p]:starts[p + 1]], as3d(dense_points(c, 0.0003)))


def test_rough_walk_runs_within_the_tolerance_in_rs274(tmp_path):
    need_rs274()
    pieces = pieces_of(walk(150, 3, 7) * 3)
    s = GcodeSettings(motion="arcs", tolerance=0.02, safe_z=1e4)
    program = tmp_path / "walk.ngc"
    program.write_text(render_curves(pieces, s))
    reference = bernstein(np.concatenate([c.bezier for c in pieces]))
    kinds = check_both_ways(rs274(program, tmp_path), reference, s.path_tolerance, 4)
    assert kinds.count("arc") > 20


def _best(f, repeat=3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def test_arcs_cost_at_most_twice_lines_on_a_rough_3d_walk():
    if not arcfit.kernel_available():
        pytest.skip("the arc-fit kernel is not built")
    pieces = pieces_of(walk(3000, 3, 11))
    arcs, lines = GcodeSettings(motion="arcs", safe_z=1e5), GcodeSettings(motion="lines", safe_z=1e5)
    plan(pieces, arcs)                                       # warm up both
    plan(pieces, lines)
    t_arcs = _best(lambda: render_curves(pieces, arcs))
    t_lines = _best(lambda: render_curves(pieces, lines))
    assert t_arcs <= 2.0 * t_lines, (t_arcs, t_lines)


def test_the_numpy_form_writes_the_same_program(monkeypatch, tmp_path):
    """The command line without the kernel (TOOLPATH_NO_KERNEL=1) writes the same bytes."""
    if not arcfit.kernel_available():
        pytest.skip("the arc-fit kernel is not built")
    args = ["smooth", SAMPLES / "ompl_window3d_prm_raw.txt", "--safe-z", "300", "--arcs", "--tolerance",
            "0.05", "-q"]
    assert run_cli(*args, "-o", tmp_path / "c.nc").returncode == 0
    monkeypatch.setenv("TOOLPATH_NO_KERNEL", "1")
    assert run_cli(*args, "-o", tmp_path / "numpy.nc").returncode == 0
    fast, slow = (tmp_path / "c.nc").read_bytes(), (tmp_path / "numpy.nc").read_bytes()
    assert fast == slow and fast.count(b"G2") + fast.count(b"G3") > 10


def test_a_stale_kernel_is_not_used(monkeypatch):
    from toolpath import compiled
    if arcfit.kernel_available():
        with pytest.warns(UserWarning, match="out of date"):
            assert compiled.library("_arcfit", "tp_arcfit_abi", arcfit.ABI + 1, "x") is None
    monkeypatch.setenv("TOOLPATH_NO_KERNEL", "1")
    assert compiled.library("_arcfit", "tp_arcfit_abi", arcfit.ABI, "x") is None
