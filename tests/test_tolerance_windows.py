"""The default polyline (chord tolerance) of a long path, placed window by window (toolpath.placement):
the same bytes whatever the windows are, every chord within the tolerance, the count near the optimum."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import toolpath.path as path_module
from tests.conftest import random_walk
from tests.shapes import write_csv
from toolpath.chords import _BIG_PATH, tolerance_polyline
from toolpath.cli import cli
from toolpath.curve import Curve
from toolpath.path import Path


def _wiggle(n: int, dim: int, seed: int) -> np.ndarray:
    """A gentle certifiable path (no corners): monotone in x, wiggles in the other coordinates."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(1.0, 2.0, n))
    cols = [x, 3.0 * np.sin(x / 40.0) + 0.2 * np.sin(x / 3.1)]
    if dim == 3:
        cols.append(2.0 * np.cos(x / 55.0))
    return np.column_stack(cols)


def _circle(n: int, dim: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = (np.arange(n) + rng.uniform(-0.3, 0.3, n)) * (2 * np.pi / n)      # even: nothing to refine
    P = np.column_stack([np.cos(a), np.sin(a)]) * 100.0 * (1 + 0.02 * np.sin(7 * a))[:, None]
    return P if dim == 2 else np.column_stack([P, 5 * np.sin(3 * a)])


# (waypoints, dim, kind, extra arguments): open and closed, 2D and 3D, corners split into pieces (3D random
# walks), small paths (one window by construction) and long ones (beyond _BIG_PATH, placed by windows).
CASES = [(100, 3, "walk", []), (1500, 3, "wiggle", []), (2500, 2, "wiggle", []), (3000, 3, "walk", []),
         (5000, 2, "circle", ["--closed"]), (10_000, 3, "wiggle", []), (4000, 3, "walk", ["--tolerance", "0.05"]),
         (6000, 3, "circle", ["--closed", "--tolerance", "0.01"])]


def _points(n, dim, kind, seed):
    if kind == "walk":
        return random_walk(n, dim, 10.0, seed=seed)
    return (_wiggle if kind == "wiggle" else _circle)(n, dim, seed)


@pytest.mark.parametrize("case", range(len(CASES)))
def test_default_polyline_does_not_depend_on_the_window(monkeypatch, tmp_path, case):
    n, dim, kind, extra = CASES[case]
    src = tmp_path / "in.csv"
    write_csv(src, _points(n, dim, kind, seed=case))
    outputs = []
    for window in (1 << 16, 1000, 64, 16):
        monkeypatch.setattr(path_module, "WINDOW", window)
        out = tmp_path / f"out{window}.csv"
        res = CliRunner().invoke(cli, ["smooth", str(src), "-q", "-o", str(out), *extra])
        assert res.exit_code == 0, res.output
        outputs.append(out.read_bytes())
    assert len(set(outputs)) == 1
    assert outputs[0].count(b"\n") > 3


def _chordwise_error(curve: Curve, u: np.ndarray, V: np.ndarray) -> float:
    """Largest distance from the curve of any chord, the curve sampled densely on each chord's span."""
    k = np.maximum(((u[1:] - u[:-1]) * 64).astype(int), 64)
    ch = np.repeat(np.arange(len(k)), k)
    f = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / k[ch]
    X = curve(u[:-1][ch] + f * (u[1:] - u[:-1])[ch])
    A, d = V[:-1][ch], (V[1:] - V[:-1])[ch]
    lam = np.clip(((X - A) * d).sum(1) / np.maximum((d * d).sum(1), 1e-300), 0, 1)
    return float(np.linalg.norm(X - A - lam[:, None] * d, axis=1).max())


def _independent_phi(curve: Curve, nodes: int = 64) -> float:
    """∫√κ ds by a 64-point Gauss–Legendre rule a segment, from the derivatives (not the package's cells)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    t = 0.5 * (x + 1)
    seg = np.repeat(np.arange(curve.n_segments), nodes)
    tt = np.tile(t, curve.n_segments)
    d1, d2 = curve.segment_eval(seg, tt, 1), curve.segment_eval(seg, tt, 2)
    sp = np.linalg.norm(d1, axis=1)
    cross = np.sqrt(np.maximum((d1 * d1).sum(1) * (d2 * d2).sum(1) - ((d1 * d2).sum(1)) ** 2, 0))
    g = np.sqrt(cross / sp)
    return float((g * np.tile(0.5 * w, curve.n_segments)).sum())


@pytest.mark.parametrize("kind,dim,rel", [("wiggle", 3, 1e-3), ("wiggle", 2, 1e-5), ("walk", 3, 1e-3),
                                          ("walk", 2, 1e-4), ("circle", 3, 1e-4)])
def test_long_path_meets_its_tolerance_near_the_optimum(kind, dim, rel):
    P = _points(6000, dim, kind, seed=3)
    closed = kind == "circle"
    c = Curve(P, 0.5, closed)
    assert c.n_segments > _BIG_PATH
    tol = rel * float(np.linalg.norm(np.ptp(P, axis=0)))
    V, u, opt = tolerance_polyline(c, tol)
    assert np.all(np.diff(u) > 0) and u[0] == 0 and u[-1] == c.n_segments
    np.testing.assert_array_equal(V[0], P[0])
    err = _chordwise_error(c, u, V)
    assert err <= tol
    independent = _independent_phi(c) / np.sqrt(8 * tol)
    assert abs(opt - independent) <= 1e-2 * independent + 1        # 8 cells a segment
    # Within 1.1x the asymptotic optimum at the default E on smooth paths; below it, where inflections and
    # rough walks make the asymptotic optimum too low (half the chords fail the estimate), within 1.2x,
    # and 1.45x on rough walks at the default E (measured 1.02, 1.15, 1.37).
    limit = 1.1 if kind != "walk" and rel >= 1e-3 else 1.45 if kind == "walk" and rel >= 1e-3 else 1.2
    assert len(V) <= limit * independent + 2
    if rel <= 1e-4:                  # (at a coarse E the estimate is pessimistic on a gentle path)
        assert err >= 0.3 * tol                          # not wastefully dense


def test_path_and_curve_give_the_same_vertices(monkeypatch):
    """tolerance_polyline takes a Path (read by windows) as well as its Curve, with the same result."""
    P = _wiggle(5000, 3, seed=1)
    c = Curve(P, 0.5)
    V, u, opt = tolerance_polyline(c, 0.02)
    for window in (1 << 16, 333):
        monkeypatch.setattr(path_module, "WINDOW", window)
        W, w, o = tolerance_polyline(Path(P, 0.5), 0.02)
        assert np.array_equal(W, V) and np.array_equal(w, u) and o == opt
