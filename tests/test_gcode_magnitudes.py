"""G-code at hostile magnitudes: refused at once, before any planning, naming the cause (issue 23; found by
tests/test_hostile_fuzz.py: --arcs on coordinates near 1e26 ran for over 300 s)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.conftest import SAMPLES, run_cli


def _write(path, P):
    path.write_text("x,y\n" + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in P))


@pytest.mark.parametrize("motion", [[], ["--arcs"], ["--splines"]])
def test_coordinates_too_large_for_the_decimals_are_refused_at_once(tmp_path, motion):
    src = tmp_path / "g26.csv"
    _write(src, [(1.25730221e26, -1.32104863e26), (7.66152872e26, -2.72047461e25)])
    start = time.monotonic()
    proc = run_cli("smooth", src, "-o", tmp_path / "g.nc", *motion, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "cannot be written with 4 decimals" in proc.stderr
    assert time.monotonic() - start < 60
    assert not (tmp_path / "g.nc").exists()


def test_arcs_below_the_coordinates_rounding_are_refused_with_the_smallest_tolerance(tmp_path):
    P = np.loadtxt(SAMPLES / "contour.csv", delimiter=",", comments="#", skiprows=2) + 4e11
    src = tmp_path / "far.csv"
    _write(src, P)
    proc = run_cli("smooth", src, "--closed", "-o", tmp_path / "g.nc", "--arcs", timeout=120)
    assert proc.returncode == 2 and "--tolerance 0.01 is below what --arcs can fit" in proc.stderr
    least = float(proc.stderr.split("at least ")[1].split(")")[0])
    ok = run_cli("smooth", src, "--closed", "-o", tmp_path / "g.nc", "--arcs", "--tolerance",
                 f"{least * 1.01:.4g}", timeout=600)
    assert ok.returncode == 0, ok.stderr


def test_a_tolerance_too_large_for_g64_p_names_the_option(tmp_path):
    proc = run_cli("smooth", SAMPLES / "contour.csv", "-o", tmp_path / "g.nc", "--tolerance",
                   "1.7976931348623157e308")
    assert proc.returncode == 2 and "--tolerance 1.79769e+308 cannot be written as G64 P" in proc.stderr
    assert "Warning" not in proc.stderr
