"""Fuzzing the whole pipeline: random paths and options never crash, never print NaN or infinity, and
every G-code program is accepted by LinuxCNC's rs274."""

from __future__ import annotations

import json
import re
from collections import Counter
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, event, given, settings, strategies as st

from tests.gcode_util import STRICT_INI, rs274_present
from toolpath.cli import cli

NON_FINITE = re.compile(r"\b(nan|inf|infinity)\b", re.I)


@st.composite
def paths(draw):
    dim = draw(st.sampled_from([2, 3]))
    n = draw(st.integers(2, 24))
    scale = 10.0 ** draw(st.integers(-3, 6))
    offset = draw(st.sampled_from([0.0, 1e3, -1e6]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["walk", "uneven", "collinear", "reversal", "grid"]))
    if kind == "walk":
        P = np.cumsum(rng.normal(size=(n, dim)), axis=0)
    elif kind == "uneven":
        steps = rng.normal(size=(n, dim)) * np.exp(rng.uniform(-7, 7, size=(n, 1)))
        P = np.cumsum(steps, axis=0)
    elif kind == "collinear":
        P = np.outer(np.cumsum(rng.uniform(0, 1, n)), rng.normal(size=dim))
    elif kind == "reversal":
        P = np.array([[(-1) ** k * (k % 3), k % 2] + [0] * (dim - 2) for k in range(n)], dtype=float)
    else:
        P = rng.integers(0, 3, size=(n, dim)).astype(float)
    if dim == 3 and draw(st.booleans()):
        P[:, 2] = P[0, 2]                        # flat 3D: G5 allowed
    P = P * scale + offset
    if draw(st.booleans()) and n > 2:            # consecutive duplicates
        k = rng.integers(0, n)
        P = np.insert(P, k, P[k], axis=0)
    return P


options = st.fixed_dictionaries({
    "alpha": st.sampled_from(["0", "0.25", "0.5", "0.75", "1"]),
    "closed": st.booleans(),
    "corners": st.sampled_from(["split", "error", "ignore"]),
    "overlaps": st.sampled_from(["refine", "error", "ignore"]),
    "to": st.sampled_from(["csv", "json", "bezier", "gcode", "gcode-arcs", "gcode-splines"]),
    "sampling": st.sampled_from([[], ["--count", "17"], ["--step", "STEP"], ["--tolerance", "TOL"]]),
    "fmt": st.sampled_from(["csv", "json", "matrix"]),
})


def write_input(P: np.ndarray, fmt: str, folder: Path) -> Path:
    if fmt == "json":
        path = folder / "in.json"
        path.write_text(json.dumps({"waypoints": P.tolist()}))
    elif fmt == "matrix":
        path = folder / "in.txt"
        path.write_text("\n".join(" ".join(repr(v) for v in p) for p in P.tolist()) + "\n\n")
    else:
        path = folder / "in.csv"
        path.write_text(",".join("xyz"[: P.shape[1]]) + "\n"
                        + "\n".join(",".join(repr(v) for v in p) for p in P.tolist()) + "\n")
    return path


def rs274_accepts(program: Path, folder: Path) -> str | None:
    ini = folder / "strict.ini"
    ini.write_text(STRICT_INI)
    proc = subprocess.run(["rs274", "-i", str(ini), "-g", str(program)], capture_output=True, text=True,
                          timeout=60)
    noise = [ln for ln in proc.stderr.splitlines() if ln.strip() and ln.strip() != "executing"]
    return None if proc.returncode == 0 and not noise else proc.stderr


#: The share of fuzzed runs that must succeed (exit 0): a pipeline that refused nearly everything would
#: otherwise pass. Measured 35% (53 of 150 examples; 54 exit 4, 28 exit 3, 15 exit 2); the floor leaves room
#: for the draw.
MIN_SUCCESS_SHARE = 0.2


@pytest.mark.slow
def test_fuzz_smooth():
    exits = Counter()

    @settings(max_examples=1500, deadline=None, suppress_health_check=list(HealthCheck))
    @given(paths(), options)
    def fuzz(P, opt):
        exits[smooth_once(P, opt)] += 1

    fuzz()
    total = sum(exits.values())
    assert total >= 100 and exits[0] >= MIN_SUCCESS_SHARE * total, dict(exits)


def smooth_once(P, opt) -> int:
    """One fuzzed `smooth` run, checked; returns its exit code."""
    size = float(np.ptp(P, axis=0).max()) or 1.0
    args = ["--alpha", opt["alpha"], "--corners", opt["corners"], "--overlaps", opt["overlaps"], "-q"]
    if opt["closed"]:
        args.append("--closed")
    sampling = [a.replace("STEP", repr(size / 23)).replace("TOL", repr(size / 500)) for a in opt["sampling"]]
    to = opt["to"]
    if to.startswith("gcode"):
        args += ["--to", "gcode"] + (["--arcs"] if to == "gcode-arcs" else
                                     ["--splines"] if to == "gcode-splines" else [])
        sampling = [s for s in sampling if s not in ("--count", "17")] if "--count" in sampling else sampling
        if "--step" in sampling:
            sampling = []
        suffix = "nc"
    else:
        args += ["--to", to]
        suffix = "json" if to in ("json", "bezier") else "csv"
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        src = write_input(P, opt["fmt"], folder)
        out = folder / f"out.{suffix}"
        result = CliRunner().invoke(cli, ["smooth", str(src), "-o", str(out), *args, *sampling],
                                    catch_exceptions=False)
        assert result.exit_code in (0, 2, 3, 4), result.output
        event(f"exit {result.exit_code}")
        if result.exit_code != 0:
            assert not out.exists()
            assert "toolpath: error:" in result.output
            return result.exit_code
        text = out.read_text()
        assert not NON_FINITE.search(text), text[:500]
        if suffix == "json":
            json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in JSON output"))
        if suffix == "nc" and rs274_present():
            code = re.sub(r"\(.*?\)|;.*", "", text)
            assert not re.search(r"\d[eE][-+]?\d", code), "exponent notation in G-code"
            event("G-code checked by rs274")
            refused = rs274_accepts(out, folder)
            assert refused is None, refused + "\n" + text[:2000]
        return 0
