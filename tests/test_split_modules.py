"""Modules small and named for what they do (issue 20): every module of the package (the façade, the
command line, the plotting, the certifier, the samplers, the G-code writer, each split by purpose) under
~450 lines with an ``__all__`` naming only what it defines or re-exports, and no function written twice
across the pieces of a split."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

from tests.conftest import ROOT

PACKAGE = ROOT / "toolpath"
MAX_LINES = 450

#: Every module of the package.
MODULES = sorted(PACKAGE.rglob("*.py"))
#: Groups of modules made from one module: a function or class is defined in one of them only.
SPLITS = {
    "plot": sorted((PACKAGE / "plot").glob("*.py")),
    "api": [PACKAGE / f"{n}.py" for n in ("api", "arguments", "results")],
    "cli": [PACKAGE / f"{n}.py" for n in ("cli", "cli_common", "cli_smooth", "cli_plot", "cli_keyframes")],
    "certify": [PACKAGE / f"{n}.py" for n in ("frame", "rules", "pairs", "passes", "certify")],
    "obstacles": [PACKAGE / f"{n}.py" for n in ("distance", "obstacles", "clearance")],
    "arclength": [PACKAGE / f"{n}.py" for n in ("arcseries", "arcwindow", "arclength", "sampling", "chords",
                                                 "placement", "sizes")],
    "gcode writer": [PACKAGE / "gcode" / f"{n}.py" for n in ("writer", "settings", "movetext", "envelope")],
    "feed": [PACKAGE / "motion" / f"{n}.py" for n in ("feed", "feed_passes")],
}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def defined(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_is_small_and_declares_its_public_names(path):
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{path.name}: {lines} lines"
    module = importlib.import_module(module_name(path))
    names = getattr(module, "__all__", None)
    assert isinstance(names, list), f"{path.name} has no __all__"
    assert len(set(names)) == len(names), "a name listed twice"
    for name in names:
        assert hasattr(module, name), f"{path.name}: __all__ names {name!r}, which it does not have"
    # Every public function and class the module defines is in __all__ (nothing public left out).
    public = {n for n in defined(path) if not n.startswith("_")}
    assert public <= set(names), f"{path.name}: public but not in __all__: {sorted(public - set(names))}"


@pytest.mark.parametrize("group", sorted(SPLITS))
def test_a_split_defines_each_function_once(group):
    seen: dict[str, str] = {}
    for path in SPLITS[group]:
        for name in defined(path):
            assert name not in seen, f"{name} is defined in both {seen[name]} and {path.name}"
            seen[name] = path.name


def test_the_old_modules_are_gone_and_their_names_still_resolve():
    assert not (PACKAGE / "plot.py").exists()      # one copy: the package replaced the module
    from toolpath import plot
    from toolpath.cli import cli
    assert set(cli.commands) >= {"smooth", "check", "plot", "time"}
    for name in ("Scene", "draw", "save", "format_for", "marks_from_certificate", "regions_of", "with_alpha",
                 "parse_alphas", "describe", "require_matplotlib"):
        assert callable(getattr(plot, name)), name
    import toolpath
    assert toolpath.smooth.__module__ == "toolpath.api" and toolpath.Result.__module__ == "toolpath.results"
