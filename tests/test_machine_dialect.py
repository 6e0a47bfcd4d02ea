"""--machine chooses the program's dialect unless --dialect is given (a Grbl machine fed a LinuxCNC
program would stop at its first G64 P)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.conftest import run_cli

SAMPLE = str(Path(__file__).resolve().parents[1] / "samples" / "contour.csv")


def _words(text: str) -> set[str]:
    code = "\n".join(re.sub(r"\([^)]*\)|;.*", "", line) for line in text.splitlines())
    return set(re.findall(r"\b([GM]\d+(?:\.\d+)?)", code))


@pytest.mark.parametrize("controller", ["grbl", "marlin", "linuxcnc"])
def test_machine_sets_the_dialect(tmp_path, controller):
    out = tmp_path / "p.nc"
    r = run_cli("smooth", SAMPLE, "--closed", "--machine", controller, "-o", str(out))
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert re.search(rf"(?m)^[(;].*\bdialect {controller}\b", text), text[:600]
    assert "--dialect" not in r.stderr
    same = tmp_path / "q.nc"
    r2 = run_cli("smooth", SAMPLE, "--closed", "--machine", controller, "--dialect", controller, "-o", str(same))
    assert r2.returncode == 0 and same.read_bytes() == out.read_bytes()
    if controller != "linuxcnc":
        assert "G64" not in _words(text)       # Grbl and Marlin have no path blending word


def test_an_explicit_other_dialect_is_kept_with_a_warning(tmp_path):
    out = tmp_path / "p.nc"
    r = run_cli("smooth", SAMPLE, "--closed", "--machine", "grbl", "--dialect", "linuxcnc", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert re.search(r"(?m)^[(;].*\bdialect linuxcnc\b", out.read_text()) and "G64" in _words(out.read_text())
    assert "--dialect linuxcnc on a grbl machine" in r.stderr
