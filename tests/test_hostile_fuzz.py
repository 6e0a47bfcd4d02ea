"""Hostile fuzz of `toolpath smooth` (issue 23, part 6): option values anyone may type and inputs at
magnitudes 1e-12 … 1e150 (and far from the origin) never make it fail as a bug.

For every run: the exit code is 0, 2, 3 or 4; stderr carries no traceback and no "internal error"; no
temporary file is left beside the output; an existing output file is untouched on failure; no output
holds NaN or infinity; and a run that exits 0 with a certified report is verified densely, independently
of toolpath's bounds: the Bézier segments it writes (``--to bezier``) sampled by de Casteljau in a
frame centred and scaled to the path (tests/geometry_util.py), their polyline free of self-intersection
in 2D, its non-adjacent segments apart in 3D.

Runs are in-process (click's CliRunner) under a cap on the address space and an alarm, so a runaway
size or loop fails the example instead of the machine; a few real subprocesses check the same on the
command line itself.
"""

from __future__ import annotations

import contextlib
import json
import re
import resource
import signal
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, event, given, settings, strategies as st

from tests.geometry_util import bezier_points, polyline_self_intersects
from toolpath.cli import cli

NON_FINITE = re.compile(r"\b(nan|inf|infinity)\b", re.I)
SENTINEL = "an existing file that a failed run must leave as it is\n"
#: Address space a run may add (the size refusals read this limit too) and seconds it may take.
MEMORY = 1_500_000_000
SECONDS = 300                 # wall time: 2 cores shared by many jobs make a 10 s run take 100


# --- what is drawn ---------------------------------------------------------------------------------
@st.composite
def waypoints(draw):
    """2D/3D paths of 2–12 waypoints, features of size 10^e (e in −12 … 150), offset 0 or far away."""
    dim = draw(st.sampled_from([2, 3]))
    n = draw(st.integers(2, 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(["walk", "loop", "zigzag", "collinear", "grid"]))
    if kind == "walk":
        P = np.cumsum(rng.normal(size=(n, dim)), axis=0)
    elif kind == "loop":
        a = np.sort(rng.uniform(0, 2 * np.pi, n))
        P = np.column_stack([np.cos(a), np.sin(a)] + [rng.normal(size=n) * 0.1] * (dim - 2))
    elif kind == "zigzag":
        P = np.column_stack([np.arange(n), (np.arange(n) % 2) * rng.uniform(0.1, 3)]
                            + [np.zeros(n)] * (dim - 2))
    elif kind == "collinear":
        P = np.outer(np.cumsum(rng.uniform(0.1, 1, n)), rng.normal(size=dim))
    else:
        P = rng.integers(0, 4, size=(n, dim)).astype(float)
    scale = 10.0 ** draw(st.integers(-12, 150))
    offset = draw(st.sampled_from([0.0, 0.0, 1e3, -1e6, 1e12, 1e15]))
    return P * scale + offset * max(scale, 1.0), scale


def _number(draw, relative_to: float):
    """A hostile value: relative to the path's size, absolute extremes, or garbage."""
    kind = draw(st.sampled_from(["relative"] * 6 + ["absolute", "garbage"]))
    if kind == "relative":
        return repr(relative_to * 10.0 ** draw(st.integers(-4, 2)) * draw(st.sampled_from([1.0, 0.37])))
    if kind == "absolute":
        return draw(st.sampled_from(["1e-300", "5e-324", "1e-9", "1", "1e300", "1.7976931348623157e308"]))
    return draw(st.sampled_from(["0", "-1", "nan", "inf", "-inf", "x", "1e999", ""]))


@st.composite
def option_sets(draw, scale: float):
    args: list[str] = []
    sampling = draw(st.sampled_from(["default", "step", "count", "tolerance"] * 4 + ["two", "step"]))
    if sampling == "step":
        args += ["--step", _number(draw, scale)]
    elif sampling == "count":
        args += ["--count", draw(st.sampled_from(["2", "3", "17", "1000", "2", "3", "17", "1000", "1", "0",
                                                  "1000000000000", "99999999999999999999", "2.5"]))]
    elif sampling == "tolerance":
        args += ["--tolerance", _number(draw, scale)]
    elif sampling == "two":
        args += ["--count", "5", "--step", repr(scale)]
    # Each option mostly valid, sometimes hostile: most runs get through to the curve.
    if draw(st.booleans()):
        args += ["--alpha", draw(st.sampled_from(["0", "0.25", "0.5", "0.5", "0.5", "0.75", "1", "1"]
                                                 + ["-0.1", "1.5", "nan", "0.5"]))]
    if draw(st.booleans()):
        args += ["--merge-tol", draw(st.sampled_from(["0", "1e-9", "1e-6", "1e-3", "0.1", "0.5"]
                                                     + ["1", "1e300", "-1", "nan", "1e-9"]))]
    if draw(st.booleans()):
        args += ["--decimals", draw(st.sampled_from(["0", "1", "3", "4", "18", "6", "10", "17", "4"]))]
    if draw(st.booleans()):
        args.append("--closed")
    args += ["--corners", draw(st.sampled_from(["split", "error", "ignore"])),
             "--overlaps", draw(st.sampled_from(["refine", "error", "ignore"]))]
    fmt = draw(st.sampled_from(["csv", "json", "svg", "bezier", "gcode"]))
    args += ["--to", fmt]
    if fmt == "gcode":
        args += draw(st.sampled_from([[], ["--arcs"], ["--splines"], ["--arcs", "--splines"]]))
        args += ["--dialect", draw(st.sampled_from(["linuxcnc", "grbl", "marlin", "generic"]))]
    return args, fmt


# --- running one ------------------------------------------------------------------------------------
@contextlib.contextmanager
def bounded():
    """The address space capped at what the process holds now plus MEMORY, and an alarm after SECONDS
    (a runaway example fails with the options that caused it instead of exhausting the machine)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as f:
        used = int(f.read().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (used + MEMORY, hard))

    def alarm(*_):
        raise TimeoutError(f"a run took more than {SECONDS} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(SECONDS)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def write_csv(P: np.ndarray, path: Path) -> None:
    path.write_text(",".join("xyz"[:P.shape[1]]) + "\n"
                    + "".join(",".join(repr(float(v)) for v in p) + "\n" for p in P))


def invoke(args: list[str]):
    with bounded():
        return CliRunner().invoke(cli, args)


def check_run(P: np.ndarray, args: list[str], fmt: str, folder: Path, existing: bool) -> int:
    src = folder / "in.csv"
    write_csv(P, src)
    out = folder / f"out.{'nc' if fmt == 'gcode' else 'json' if fmt == 'bezier' else fmt}"
    report = folder / "report.json"
    for f in (out, report):
        if existing:
            f.write_text(SENTINEL)
        elif f.exists():
            f.unlink()
    result = invoke(["smooth", str(src), "-o", str(out), "--report", str(report), "-q", *args])
    code = result.exit_code
    event(f"exit {code}")
    if code:
        event(re.sub(r"[-+.\d][-+.e\d,]*", "#", result.stderr.strip().splitlines()[-1])[:70])
    assert code in (0, 2, 3, 4), (code, result.stderr[-2000:], repr(result.exception))
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr, result.stderr
    assert "Warning" not in result.stderr, result.stderr               # no numpy wording either
    names = {p.name for p in folder.iterdir()}
    assert names <= {"in.csv", out.name, report.name}, names         # no temporary file left
    if code != 0:
        # A sentence on stderr: ours, or click's own for an option it parses (exit 2).
        assert "toolpath: error:" in result.stderr or (code == 2 and "Error:" in result.stderr), result.stderr
        for f in (out, report):
            assert (f.read_text() == SENTINEL) if existing else not f.exists(), f
        return code
    text, rep_text = out.read_text(), report.read_text()
    assert text != SENTINEL and rep_text != SENTINEL
    for t in (text, rep_text):
        assert not NON_FINITE.search(t), t[:500]
    rep = json.loads(rep_text)
    if fmt in ("json", "bezier"):
        json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in JSON output"))
    if fmt in ("csv", "json", "svg") and rep["samples"] is not None:
        assert written_points(text, fmt) == rep["samples"], (fmt, rep["samples"])
    if rep["certified"]:
        event("certified: checked densely")
        exact = fmt == "bezier" and "--decimals" not in args        # else: written again, unrounded
        bezier = json.loads(text) if exact else bezier_of(src, folder, args)
        assert_no_crossing(bezier, P.shape[1])
    return code


def written_points(text: str, fmt: str) -> int:
    if fmt == "csv":
        return len(text.splitlines()) - 1
    if fmt == "json":
        return sum(len(p["points"]) for p in json.loads(text)["pieces"])
    return sum(len(m.split()) for m in re.findall(r'points="([^"]*)"', text))


def bezier_of(src: Path, folder: Path, args: list[str]) -> dict:
    """The curve of a certified run, written by the same options as ``--to bezier``."""
    keep = []
    it = iter(args)
    for a in it:
        if a in ("--to", "--step", "--count", "--tolerance", "--decimals", "--dialect"):
            next(it)
        elif a not in ("--arcs", "--splines"):
            keep.append(a)
    out = folder / "curve.json"
    result = invoke(["smooth", str(src), "-o", str(out), "-q", "--to", "bezier", *keep])
    assert result.exit_code == 0, result.stderr
    doc = json.loads(out.read_text())
    out.unlink()
    return doc


def assert_no_crossing(doc: dict, dim: int) -> None:
    """The dense de Casteljau points of the certified curve (all pieces, each ending where the next
    begins), centred and scaled to a unit box: in 2D no two non-adjacent edges of their polyline meet
    (orientation tests, tests/geometry_util.py); in 3D no two points of non-adjacent segments are closer
    than 1e-9 of the path's size."""
    pieces = [np.asarray(p["segments"], dtype=float).reshape(-1, 4, dim) for p in doc["pieces"]]
    B = np.concatenate(pieces)
    lo, hi = B.reshape(-1, dim).min(axis=0), B.reshape(-1, dim).max(axis=0)
    centre, size = 0.5 * (lo + hi), float(np.max(hi - lo))
    if not size > 0:
        return
    S = bezier_points((B - centre) / size, 64)                  # (m, 65, d), independent of toolpath
    m = len(S)
    closed = bool(np.array_equal(B[0, 0], B[-1, 3]))            # the last segment ends at the first
    if dim == 2:
        pts = np.concatenate([S[:, :-1].reshape(-1, 2), S[-1:, -1]])
        if closed:
            pts = pts[:-1]
        assert not polyline_self_intersects(pts, closed), "certified, but the curve crosses itself"
        return
    from scipy.spatial import cKDTree
    seg = np.repeat(np.arange(m), S.shape[1])
    pairs = cKDTree(S.reshape(-1, 3)).query_pairs(1e-9, output_type="ndarray")
    if len(pairs):
        gap = np.abs(seg[pairs[:, 0]] - seg[pairs[:, 1]])
        adjacent = (gap <= 1) | (closed & (gap == m - 1))
        assert adjacent.all(), "certified, but two non-adjacent segments meet"


# --- the fuzz ---------------------------------------------------------------------------------------
@st.composite
def cases(draw):
    P, scale = draw(waypoints())
    args, fmt = draw(option_sets(scale))
    return P, args, fmt, draw(st.booleans())


def run_case(case, tmp_path_factory):
    P, args, fmt, existing = case
    check_run(P, args, fmt, tmp_path_factory.mktemp("run"), existing)


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(cases())
def test_hostile_fuzz(tmp_path_factory, case):
    run_case(case, tmp_path_factory)


@pytest.mark.slow
@settings(max_examples=1500, deadline=None, suppress_health_check=list(HealthCheck))
@given(cases())
def test_hostile_fuzz_long(tmp_path_factory, case):
    run_case(case, tmp_path_factory)


# --- a few real subprocesses ------------------------------------------------------------------------
CONTOUR = Path(__file__).resolve().parent.parent / "samples" / "contour.csv"


@pytest.mark.parametrize("args, code, says", [
    (["--step", "1e-9"], 2, "would write at least"),
    (["--count", "1000000000000"], 2, "would write 1,000,000,000,000 points"),
    (["--tolerance", "1e-300"], 2, "below the rounding"),
    (["--step", "nan"], 2, "--step must be a positive number"),
    (["--count", "3", "--to", "json"], 0, ""),
])
def test_subprocess(tmp_path, args, code, says):
    """On the real command line: the exit code, the message, no traceback, no temporary file, and an
    existing output untouched by a refusal."""
    from tests.conftest import run_cli
    out = tmp_path / "out.csv"
    out.write_text(SENTINEL)
    proc = run_cli("smooth", str(CONTOUR), "--closed", "-o", str(out), *args, cwd=tmp_path, timeout=120)
    assert proc.returncode == code, proc.stderr
    assert says in proc.stderr and "Traceback" not in proc.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]
    assert (out.read_text() == SENTINEL) == (code != 0)
