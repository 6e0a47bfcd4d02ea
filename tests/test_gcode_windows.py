"""G-code planned from a Path window by window (issue 19) is the program of one window, byte for byte:
lines, --arcs (the greedy fit carried over window edges), --splines, in the grbl and linuxcnc dialects,
in mm and converted to inches; and the same as the program planned from the pieces as whole Curves."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import toolpath.path
from toolpath.cli import cli
from toolpath.gcode import GcodeSettings, plan, plan_path, render
from toolpath.gcode.arcfit import dense_pieces
from toolpath.gcode.arcwin import window_samples
from toolpath.gcode.cli_glue import scale_curves
from toolpath.gcode.pathplan import scale_path
from toolpath.path import Path


def walk(seed: int, n: int, dim: int, flat: bool = False) -> np.ndarray:
    """A smooth-ish random walk (distinct consecutive points), Z within ±1 (constant when ``flat``)."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.5, 2.0, n))
    cols = [x, 3 * np.sin(x / 3) + rng.normal(0, 0.3, n)]
    if dim == 3:
        cols.append(np.full(n, 0.5) if flat else np.cos(x / 5) + rng.normal(0, 0.05, n))
    return np.column_stack(cols)


def breaks_of(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed + 1000)
    return np.sort(rng.choice(np.arange(5, n - 5), size=min(6, n // 40), replace=False))


def program(path: Path, s: GcodeSettings, factor: float = 1.0) -> str:
    return render(plan_path(scale_path(path, factor), s), s)


CASES = [  # (seed, waypoints, dim, motion, dialect)
    (1, 100, 2, "lines", "linuxcnc"), (2, 3000, 3, "lines", "grbl"), (3, 5000, 2, "lines", "linuxcnc"),
    (4, 400, 3, "arcs", "linuxcnc"), (5, 2500, 2, "arcs", "grbl"), (6, 1500, 3, "arcs", "grbl"),
    (7, 300, 2, "splines", "linuxcnc"), (8, 2000, 3, "splines", "linuxcnc"),
]


@pytest.mark.parametrize("seed,n,dim,motion,dialect", CASES)
@pytest.mark.parametrize("units", ["mm", "in"])
@pytest.mark.parametrize("window", [64, 16])
@pytest.mark.parametrize("with_breaks", [False, True])
def test_windows_give_one_windows_bytes(monkeypatch, seed, n, dim, motion, dialect, units, window, with_breaks):
    P = walk(seed, n, dim, flat=motion == "splines")
    breaks = breaks_of(seed, n) if with_breaks else None
    factor = 1 / 25.4 if units == "in" else 1.0
    s = GcodeSettings(dialect=dialect, units=units, motion=motion, tolerance=0.01 if units == "mm" else 0.0004,
                      safe_z=5.0 if units == "mm" else 0.2)
    whole = Path(P, 0.5, False, breaks=breaks)
    assert whole.n_windows == 1
    # The independent route: the pieces as whole Curves, scaled as Curves (toolpath.gcode.plan).
    reference = render(plan(scale_curves(whole.curve().pieces(), factor), s), s)
    assert program(whole, s, factor) == reference
    monkeypatch.setattr(toolpath.path, "WINDOW", window)
    windowed = Path(P, 0.5, False, breaks=breaks)
    assert windowed.n_windows == -(-(n - 1) // window) > 1
    assert program(windowed, s, factor) == reference


@pytest.mark.parametrize("window", [64, 16])
@pytest.mark.parametrize("seed,dim", [(11, 2), (12, 3)])
def test_closed_paths(monkeypatch, window, seed, dim):
    P = walk(seed, 600, dim)
    P = np.vstack([P, P[::-1][1:-1] + np.array([0.0, 8.0, 0.0][:dim])])     # out and back: a loop
    for motion in ("lines", "arcs"):
        s = GcodeSettings(motion=motion, safe_z=5.0)
        reference = render(plan(Path(P, 0.5, True).curve().pieces(), s), s)
        monkeypatch.setattr(toolpath.path, "WINDOW", window)
        got = program(Path(P, 0.5, True), s)
        assert got == reference


@pytest.mark.parametrize("seed,dim", [(21, 2), (22, 3)])
def test_window_samples_are_dense_pieces(monkeypatch, seed, dim):
    """The arc fit's dense samples made window by window are those of all pieces at once, bit for bit."""
    P = walk(seed, 1200, dim)
    breaks = breaks_of(seed, 1200)
    D, starts = dense_pieces(Path(P, 0.5, False, breaks=breaks).curve().pieces(), 0.01 / 16)
    monkeypatch.setattr(toolpath.path, "WINDOW", 64)
    path = Path(P, 0.5, False, breaks=breaks)
    parts = [window_samples(path, k, 0.01 / 16) for k in range(path.n_windows)]
    Dw = np.vstack([p[0] for p in parts])
    pid = np.concatenate([p[1] for p in parts])
    assert np.array_equal(Dw, D)
    assert np.array_equal(np.searchsorted(pid, np.arange(path.n_pieces + 1)), starts)


@pytest.mark.parametrize("extra", [[], ["--arcs"], ["--units", "in"], ["--arcs", "--units", "in"],
                                   ["--dialect", "grbl"]])
def test_cli_windows(monkeypatch, tmp_path, extra):
    """``smooth -o x.nc`` in-process: windows of 64 segments write the bytes of one window."""
    P = walk(31, 900, 3)
    src = tmp_path / "in.csv"
    np.savetxt(src, P, delimiter=",", fmt="%.6f")
    outs = []
    for window in (1 << 16, 64):
        monkeypatch.setattr(toolpath.path, "WINDOW", window)
        out = tmp_path / f"out{window}.nc"
        result = CliRunner().invoke(cli, ["smooth", str(src), "-q", "-o", str(out), "--safe-z", "10", *extra],
                                    catch_exceptions=False)
        assert result.exit_code == 0, result.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1] and outs[0].count(b"\n") > 300
