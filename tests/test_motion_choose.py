"""smooth -o part.nc --machine SPEC: the fastest candidate program, its predicted time in the header and
the report's ``motion`` key (toolpath.motion.choose)."""

from __future__ import annotations

import json
import re

import pytest

from tests.conftest import SAMPLES, run_cli
from toolpath.motion import load_machine, predict


@pytest.mark.parametrize("machine", ["grbl", "linuxcnc"])
def test_the_chosen_program_is_the_fastest_candidate_and_says_so(tmp_path, machine):
    out, rep = tmp_path / "c.nc", tmp_path / "r.json"
    proc = run_cli("smooth", SAMPLES / "contour.csv", "--closed", "-o", out, "--report", rep, "--machine",
                   machine, "--dialect", machine, "--feed", "2000", "-q")
    assert proc.returncode == 0, proc.stderr
    motion = json.loads(rep.read_text())["motion"]
    choice = motion["choice"]
    times = [a["time"] for a in choice["alternatives"]]
    assert len(times) == 6 and motion["time"] == min(times)
    assert {a["mode"] for a in choice["alternatives"]} == {"lines", "arcs"}
    assert max(a["tolerance"] for a in choice["alternatives"]) == pytest.approx(0.01)
    assert choice["tolerance"] <= 0.01
    text = out.read_text()
    # The written program, timed again from the file by the model, is the one that was chosen.
    again = predict(text, load_machine(machine))
    assert again["time"] == pytest.approx(motion["time"], rel=1e-12)
    stated = re.search(r"predicted cycle time ([0-9.]+) s", text.replace("\n", " "))
    assert stated and float(stated.group(1)) == pytest.approx(motion["time"], abs=0.005)
    mode = "G2/G3" if choice["mode"] == "arcs" else "G1"
    assert re.search(rf"tolerance {choice['tolerance']:g} mm", text.replace(")\n(", " "))
    assert (re.search(r"^G[23] ", text, re.M) is not None) == (mode == "G2/G3")


def test_the_users_mode_and_tolerance_bound_the_candidates(tmp_path):
    out, rep = tmp_path / "c.nc", tmp_path / "r.json"
    proc = run_cli("smooth", SAMPLES / "contour.csv", "--closed", "-o", out, "--report", rep, "--machine",
                   "grbl", "--dialect", "grbl", "--arcs", "--tolerance", "0.05", "-q")
    assert proc.returncode == 0, proc.stderr
    alternatives = json.loads(rep.read_text())["motion"]["choice"]["alternatives"]
    assert {a["mode"] for a in alternatives} == {"arcs"}
    assert sorted(a["tolerance"] for a in alternatives) == pytest.approx([0.01, 0.025, 0.05])


def test_machine_with_a_polyline_is_a_usage_error(tmp_path):
    proc = run_cli("smooth", SAMPLES / "contour.csv", "-o", tmp_path / "c.csv", "--machine", "grbl")
    assert proc.returncode == 2 and "--machine" in proc.stderr
    assert not (tmp_path / "c.csv").exists()


def test_an_unknown_machine_is_refused_before_any_work(tmp_path):
    proc = run_cli("smooth", SAMPLES / "contour.csv", "-o", tmp_path / "c.nc", "--machine", "nosuch")
    assert proc.returncode == 2 and "nosuch" in proc.stderr
    assert list(tmp_path.iterdir()) == []
