"""Timed keyframes (§7.1): knots from times only, exact keyframes, monotone time, refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_cli
from toolpath.keyframes import keyframe_curve, positions


def keyframes(n=12, seed=3):
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.exp(rng.uniform(np.log(0.01), np.log(5.0), n)))   # uneven gaps, 500x
    x = rng.normal(size=(n, 2)) * 100.0                                 # other units entirely
    return t, x


def test_knots_come_from_times_only():
    t, x = keyframes()
    c = keyframe_curve(t, x, 0.5)
    np.testing.assert_allclose(c.spans, np.diff(t) ** 0.5, rtol=0)
    # Scaling the values must not change the time curve T (it would with Euclidean knots).
    c2 = keyframe_curve(t, x * 1000.0, 0.5)
    np.testing.assert_allclose(c.bezier[..., 0], c2.bezier[..., 0], rtol=1e-13)


@pytest.mark.parametrize("alpha", [0.5, 0.75, 1.0])
def test_keyframes_exact_and_time_monotone(alpha):
    t, x = keyframes()
    c = keyframe_curve(t, x, alpha)
    rows = positions(c, t)
    np.testing.assert_array_equal(rows[:, 0], t)
    np.testing.assert_array_equal(rows[:, 1:], x)
    # T(s) is monotone on every segment (α ≥ ½, §7.1): check densely with the curve itself.
    u = np.linspace(0, c.n_segments, 200 * c.n_segments + 1)
    assert np.all(np.diff(c(u)[:, 0]) >= 0)
    # The inverse: at query times τ, the point returned is the curve's point X(s*) where T(s*) = τ. s* comes
    # from an independent inverse (bisection on the de Casteljau time coordinate, all queries at once);
    # T evaluated there must be τ, and the values returned must be X there.
    tau = np.sort(np.random.default_rng(0).uniform(t[0], t[-1], 500))
    got = positions(c, tau)
    np.testing.assert_array_equal(got[:, 0], tau)              # the query column, as documented
    seg = np.minimum(np.searchsorted(t, tau, side="right") - 1, c.n_segments - 1)
    B = c.bezier[seg]                                          # (k, 4, 1 + d)

    def bez(s):
        s = s[:, None]
        return ((1 - s) ** 3 * B[:, 0] + 3 * s * (1 - s) ** 2 * B[:, 1] + 3 * s ** 2 * (1 - s) * B[:, 2]
                + s ** 3 * B[:, 3])

    lo, hi = np.zeros(len(tau)), np.ones(len(tau))
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        below = bez(mid)[:, 0] < tau
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    at = bez(0.5 * (lo + hi))
    np.testing.assert_allclose(at[:, 0], tau, rtol=1e-13, atol=0)       # T(s*) = τ
    np.testing.assert_allclose(got[:, 1:], at[:, 1:], rtol=0, atol=1e-9 * np.abs(x).max())


def test_alpha_one_inverse_is_linear():
    t, x = keyframes()
    c = keyframe_curve(t, x, 1.0)
    u = np.linspace(0, c.n_segments, 1001)
    seg, lt = c.split_parameter(u)
    np.testing.assert_allclose(c(u)[:, 0], t[seg] + lt * np.diff(t)[seg], rtol=1e-12)


def write(tmp_path, t, x, name="k.csv"):
    p = tmp_path / name
    p.write_text("time,x,y\n" + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, (b, c) in zip(t, x)))
    return p


def test_cli_rate_and_keyframe_times(tmp_path):
    t, x = keyframes()
    src = write(tmp_path, t, x)
    proc = run_cli("smooth", src, "--time-column", "time")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "t,x,y"
    rows = np.loadtxt(lines[1:], delimiter=",")
    np.testing.assert_array_equal(rows, np.column_stack([t, x]))
    proc = run_cli("smooth", src, "--time-column", "time", "--rate", "10", "--to", "json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    rows = np.array(doc["rows"])
    assert doc["columns"] == ["t", "x", "y"]
    assert np.all(np.diff(rows[:, 0]) > 0) and rows[0, 0] == t[0] and rows[-1, 0] == t[-1]
    np.testing.assert_allclose(np.diff(rows[:-1, 0]), 0.1, rtol=1e-9)
    np.testing.assert_array_equal(rows[-1, 1:], x[-1])
    assert np.isfinite(rows).all()


def test_cli_times_not_increasing_exit_3_naming_the_line(tmp_path):
    t, x = keyframes(6)
    t[4] = t[3]
    proc = run_cli("smooth", write(tmp_path, t, x), "--time-column", "time")
    assert proc.returncode == 3 and proc.stdout == ""
    assert "k.csv:6:" in proc.stderr and "increase" in proc.stderr   # header is line 1
    t, x = keyframes(6)
    t[2] = t[1] - 1
    proc = run_cli("smooth", write(tmp_path, t, x), "--time-column", "time")
    assert proc.returncode == 3 and "k.csv:4:" in proc.stderr


@pytest.mark.parametrize("alpha", ["0", "0.3", "0.49"])
def test_cli_alpha_below_half_refused_for_timed_input(tmp_path, alpha):
    t, x = keyframes(5)
    proc = run_cli("smooth", write(tmp_path, t, x), "--time-column", "time", "--alpha", alpha)
    assert proc.returncode == 2 and "§7.1" in proc.stderr and "invertible" in proc.stderr


def test_cli_timed_option_conflicts(tmp_path):
    t, x = keyframes(5)
    src = write(tmp_path, t, x)
    for extra in (("--closed",), ("--step", "1"), ("--to", "svg")):
        proc = run_cli("smooth", src, "--time-column", "time", *extra)
        assert proc.returncode == 2, (extra, proc.stderr)
    proc = run_cli("smooth", src, "--rate", "5")
    assert proc.returncode == 2


def test_timed_keyframes_to_gcode_follow_the_times(tmp_path):
    """--time-column to G-code: inverse-time moves whose durations are the sample intervals (rs274 too)."""
    import re

    from tests.gcode_util import rs274
    src = tmp_path / "kf.csv"
    src.write_text("t,x,y\n0,0,0\n1,10,0\n2.5,10,10\n4,0,10\n")
    out = tmp_path / "kf.nc"
    proc = run_cli("smooth", src, "--time-column", "t", "--rate", "4", "-o", out)
    assert proc.returncode == 0, proc.stderr
    lines = out.read_text().splitlines()
    start = lines.index("G93")
    body = "\n".join(lines[start:lines.index("G94", start)])
    feeds = [float(f) for f in re.findall(r"F(\d+\.\d+)", body)]
    assert len(feeds) == 16 and all(abs(f - 60 / 0.25) < 1e-9 for f in feeds)   # 4 Hz over 4 s
    calls = rs274(out, tmp_path)
    assert sum(1 for c, _ in calls if c == "STRAIGHT_FEED") >= 16
