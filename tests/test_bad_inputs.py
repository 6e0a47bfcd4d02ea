"""The bad-input corpus: every file is refused with exit 3 (bad input, DESIGN.md), names itself, leaves no
trace. Only the entries of ``USAGE_ERRORS`` (a file given with options that cannot go together) exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import SAMPLES, run_cli

CORPUS = Path(__file__).parent / "bad_inputs"
OPTIONS = {k: v for k, v in json.loads((CORPUS / "options.json").read_text()).items()
           if not k.startswith("_")}
FILES = sorted(p.name for p in CORPUS.iterdir() if p.name != "options.json")
#: Corpus entries that are usage errors (exit 2), not bad input: none at present. Add a name here only for
#: a file whose refusal is really about the command line.
USAGE_ERRORS: frozenset[str] = frozenset()


def command_for(name: str, bad: Path) -> list[str]:
    spec = OPTIONS.get(name)
    if spec is None:
        return ["smooth", str(bad)]
    good = str(SAMPLES / "contour.csv")
    return [a.replace("{file}", str(bad)).replace("{good}", good) for a in spec["args"]]


def test_corpus_is_large_enough():
    assert len(FILES) >= 40
    assert USAGE_ERRORS <= set(FILES)


@pytest.mark.parametrize("name", FILES)
def test_refused_cleanly(tmp_path, name):
    bad = CORPUS / name
    out = tmp_path / "out.csv"
    out.write_text("existing output\n")
    proc = run_cli(*command_for(name, bad), "-o", out)
    assert proc.returncode == (2 if name in USAGE_ERRORS else 3), (proc.returncode, proc.stderr)
    assert name in proc.stderr, proc.stderr
    assert proc.stdout == ""
    assert out.read_text() == "existing output\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_a_line_of_ten_million_characters(tmp_path):
    bad = tmp_path / "long_line.csv"
    bad.write_text("x,y\n0,0\n" + "1" * 10_000_000 + ",2,\n3,3\n")
    proc = run_cli("smooth", bad, "-o", tmp_path / "out.csv")
    assert proc.returncode == 3 and "long_line.csv:3" in proc.stderr
    assert len(proc.stderr) < 1000 and not (tmp_path / "out.csv").exists()
