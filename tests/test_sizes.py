"""Sizes predicted before they are allocated (issue 23, part 4): refusals with the number, before the
work; tolerances at the rounding of the coordinates; the report's samples equal the points written."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import quad

from toolpath import pipeline, sizes
from toolpath.chords import tolerance_polyline
from toolpath.sampling import sample_path, step_polyline
from toolpath.cli import cli
from toolpath.curve import Curve

from tests.conftest import SAMPLES

CONTOUR = str(SAMPLES / "contour.csv")


def contour_polygon_length() -> float:
    P = np.loadtxt(CONTOUR, delimiter=",", skiprows=2)
    return float(np.linalg.norm(np.diff(np.vstack([P, P[:1]]), axis=0), axis=1).sum())


def quad_length(curve: Curve) -> float:
    """Arc length by scipy quad on the power basis, independently of toolpath's panels."""
    _, c1, c2, c3 = curve._coef
    return sum(quad(lambda t: np.linalg.norm(c1[i] + 2 * c2[i] * t + 3 * c3[i] * t * t), 0, 1,
                    epsabs=0, epsrel=1e-12)[0] for i in range(curve.n_segments))


def smooth(*args):
    return CliRunner().invoke(cli, ["smooth", CONTOUR, "--closed", *args])


@pytest.fixture
def no_certification(monkeypatch):
    """Certifying fails the test: a refusal must come before it."""
    def fail(*a, **k):
        raise AssertionError("certification was reached")
    monkeypatch.setattr(pipeline, "certify_and_sample", fail)
    monkeypatch.setattr(pipeline, "certify_path", fail)


def test_count_refused_at_once_with_its_number(no_certification, tmp_path):
    r = smooth("--count", "1000000000000", "-o", str(tmp_path / "o.csv"))
    assert r.exit_code == 2, r.output
    assert "a count of 1000000000000 would write 1,000,000,000,000 points" in r.stderr
    assert not (tmp_path / "o.csv").exists()


def test_step_refused_at_once_from_the_polygon(no_certification, monkeypatch):
    monkeypatch.setattr(sizes, "_memory_available", lambda: float("inf"))    # the 10⁹ rule alone
    r = smooth("--step", "1e-9")
    assert r.exit_code == 2, r.output
    n = int(re.search(r"at least ([\d,]+) points", r.stderr).group(1).replace(",", ""))
    assert n == int(contour_polygon_length() / 1e-9)
    assert "more than the 1,000,000,000 a run may write" in r.stderr
    assert smooth("--step", "1e-300").exit_code == 2                  # (1e302 points: no overflow)


def test_memory_limit_named(no_certification, monkeypatch):
    monkeypatch.setattr(sizes, "_memory_available", lambda: 32e6)      # 32 MB: 10⁶ 2D points
    r = smooth("--count", "1000001")
    assert r.exit_code == 2 and "that fit in the memory available" in r.stderr, r.stderr


def test_memory_reads_the_address_space_limit():
    import resource
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    free = sizes._memory_available()
    with open("/proc/self/statm") as f:
        used = int(f.read().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (used + 100_000_000, hard))
    try:
        assert sizes._memory_available() <= 100_000_000 < free
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def test_step_window_counted_from_its_length(monkeypatch):
    """The curve through the corners of a square is 5% longer than the square: a step the polygon lets through is
    refused by the window's length, before its samples, with the exact count."""
    monkeypatch.setattr(sizes, "MAX_SAMPLES", 1000)
    curve = Curve(np.array([[1.0, 0], [0, 1], [-1, 0], [0, -1]]), 0.5, closed=True)
    polygon, L = 4 * np.sqrt(2), quad_length(curve)
    S = polygon / 970                                                  # 970 by the polygon, 1019 by arc
    assert L / S > 1000
    with pytest.raises(ValueError, match=f"would write {int(np.floor(L / S)) + 2:,} points"):
        step_polyline(curve, S)
    pts, _, _ = step_polyline(curve, L / 990)                         # under the limit: written
    assert len(pts) in (991, 992)


def test_tolerance_refused_from_its_optimum(monkeypatch):
    monkeypatch.setattr(sizes, "MAX_SAMPLES", 200)
    curve = Curve(np.loadtxt(CONTOUR, delimiter=",", skiprows=2), 0.5, closed=True)
    with pytest.raises(ValueError, match="a tolerance of 1e-06 would write"):
        tolerance_polyline(curve, 1e-6)
    assert len(tolerance_polyline(curve, 0.1)[0]) < 200


def test_tolerance_below_rounding_refused_and_default_raised():
    """Small features 10¹⁵ from the origin: the default 1e-3 × diagonal (0.12) is below the rounding
    of the coordinates (4ε·10¹⁵ ≈ 0.9): it used to split chords without end (100× the optimum at half a
    unit in the last place, memory exhausted below). The default is raised to the floor; below it,
    refused."""
    P = 1e15 + np.array([[0.0, 0], [80, 0], [80, 60], [0, 60], [-40, 30]])
    curve = Curve(P, 0.5)
    floor = 4 * np.finfo(float).eps * 1e15
    with pytest.raises(ValueError, match="below the rounding"):
        tolerance_polyline(curve, 0.5 * floor)
    s = sample_path(curve)
    assert s.tolerance == pytest.approx(floor) and 1e-3 * 100 < s.tolerance
    assert s.samples <= 3 * s.vertex_optimum + 10


def test_report_samples_are_the_points_written(tmp_path):
    """A path split at its corners: CSV writes a shared corner once, JSON and SVG once per piece."""
    src = tmp_path / "zig.csv"
    src.write_text("x,y\n0,0\n10,0\n0,3\n10,6\n0,9\n")
    counted = {}
    for fmt in ("csv", "json", "svg"):
        out, rep = tmp_path / f"o.{fmt}", tmp_path / "r.json"
        r = CliRunner().invoke(cli, ["smooth", str(src), "--step", "0.25", "-o", str(out), "--report", str(rep)])
        assert r.exit_code == 0, r.output
        text = out.read_text()
        if fmt == "csv":
            written = len(text.splitlines()) - 1
        elif fmt == "json":
            written = sum(len(p["points"]) for p in json.loads(text)["pieces"])
        else:
            written = sum(len(m.split()) for m in re.findall(r'points="([^"]*)"', text))
        report = json.loads(rep.read_text())
        assert report["pieces"] == 4 and report["samples"] == written
        assert f"{written} samples" in r.stderr
        counted[fmt] = written
    assert counted["json"] == counted["svg"] == counted["csv"] + 3          # 3 corners shared


def test_svg_of_one_point_is_finite(tmp_path):
    out = tmp_path / "o.svg"
    r = smooth("--count", "2", "-o", str(out))                # a closed path: both samples are one point
    assert r.exit_code == 0, r.output
    nums = [float(v) for v in re.findall(r'(?:cx|cy)="([^"]+)"', out.read_text())]
    assert nums and all(0 <= v <= 800 for v in nums)
