"""Issue 20, arc-length side: the split of the old arclength.py, one keyword-only ``sample_path``,
keyframes without CLI wording, and the compiled kernel's constants and struct layout from one source."""

from __future__ import annotations

import ast
import ctypes
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import toolpath.arclength as arclength
from tests.conftest import random_walk, run_cli
from toolpath import arckernel, arcseries, keyframes, pipeline, sampling
from toolpath.curve import Curve

ROOT = Path(__file__).resolve().parent.parent
SPLIT = ["arcseries", "arcwindow", "arclength", "sampling", "chords", "sizes", "arckernel", "keyframes",
         "cli_keyframes"]
needs_kernel = pytest.mark.skipif(arclength._KERNEL is None, reason="the C kernel is not built here")


@pytest.mark.parametrize("name", SPLIT)
def test_split_modules_are_small_and_declare_all(name):
    path = ROOT / "toolpath" / f"{name}.py"
    text = path.read_text()
    assert len(text.splitlines()) <= 450
    tree = ast.parse(text)
    assert any(isinstance(node, (ast.Assign, ast.AnnAssign)) and "__all__" in ast.unparse(node)
               for node in tree.body), f"{name}.py has no __all__"


def test_one_sample_path_and_it_is_keyword_only():
    curve = Curve(random_walk(20, 2, 1.0, seed=4), 0.5)
    assert pipeline.sample_path is sampling.sample_path
    with pytest.raises(TypeError):
        sampling.sample_path(curve, 0.5)          # positional step or count: refused, never swapped
    by_step = sampling.sample_path(curve, step=0.25)
    by_count = sampling.sample_path(curve, count=7)
    assert by_step.mode == "step" and by_count.mode == "count" and by_count.samples == 7
    # The spacing of a step is the step (independent of the sampler's bookkeeping: chords ≤ arcs).
    chords = np.linalg.norm(np.diff(by_step.points, axis=0), axis=1)
    assert np.all(chords[:-1] <= 0.25 + 1e-12) and chords[:-1].min() > 0.2


def test_keyframes_library_names_parameters_not_flags():
    source = (ROOT / "toolpath" / "keyframes.py").read_text()
    assert "click" not in source and "UsageError" not in source and '"--' not in source
    with pytest.raises(ValueError, match=r"^alpha 0.3 < 0.5 is refused") as exc:
        keyframes.keyframe_curve([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 0.3)
    assert type(exc.value) is ValueError
    with pytest.raises(ValueError, match=r"^rate must be a positive number, got 0"):
        keyframes.rate_times(0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match=r"^rate 1e\+12 over 4 time units gives \d+ rows, more than 50000000$"):
        keyframes.rate_times(0.0, 4.0, 1e12)


def test_the_cli_words_keyframe_errors_with_flags(tmp_path):
    src = tmp_path / "k.csv"
    src.write_text("time,x,y\n0,0,0\n1,2,1\n2.5,3,4\n4,1,5\n")
    proc = run_cli("smooth", str(src), "--time-column", "time", "--alpha", "0.3")
    assert proc.returncode == 2
    assert proc.stderr.startswith("toolpath: error: --alpha 0.3 < 0.5 is refused for timed keyframes")
    proc = run_cli("smooth", str(src), "--time-column", "time", "--rate", "-2")
    assert proc.returncode == 2 and "toolpath: error: --rate must be a positive number, got -2" in proc.stderr


# --- the compiled kernel: constants from one place, layout checked ---------------------------------

@needs_kernel
def test_kernel_constants_are_the_python_ones():
    """Every scalar the C file uses comes from arcseries through Consts (none is a literal there)."""
    consts = arclength._KERNEL._consts
    expect = dict(tail=arcseries._TAIL, min_width=arcseries._MIN_WIDTH, max_depth=arcseries._MAX_DEPTH,
                  max_panels=arcseries._MAX_PANELS, truncated=arcseries._TRUNCATED, noise=arcseries._NOISE,
                  split_lo=arcseries._SPLIT_LO, split_hi=arcseries._SPLIT_HI,
                  panel_rtol=arcseries._PANEL_RTOL, tiny=arcseries._TINY,
                  atol_rounding=arcseries._ATOL_ROUNDING, bracket=arcseries._BRACKET)
    assert {name for name, _ in type(consts)._fields_[5:]} == set(expect)
    for name, value in expect.items():
        assert getattr(consts, name) == value, name
    assert arcseries._NOISE == 64 * np.finfo(float).eps and arcseries._BRACKET == 4 * np.finfo(float).eps
    code = re.sub(r"/\*.*?\*/", "", (ROOT / "toolpath" / "_arckernel.c").read_text(), flags=re.S)
    for literal in ("EPS", "2.220446049250313e-16", "1e-12", "1e-300", "0.1", "0.9", "64.0"):
        assert literal not in code, literal


@needs_kernel
def test_the_kernel_reads_the_noise_factor_from_consts():
    """A noise floor far above every coefficient accepts every first panel: one panel per segment;
    the default splits this curve (the factor is read from Consts, not compiled in)."""
    curve = Curve(random_walk(60, 2, 1.0, seed=9), 0.5)
    coef = curve.coef(0, curve.n_segments)
    loud = arckernel.load(**dict(arclength._KERNEL_CONSTANTS, noise=1e200))
    assert loud.window(coef).n_panels == curve.n_segments
    assert arclength._KERNEL.window(coef).n_panels > curve.n_segments


def _library():
    from toolpath import compiled
    lib = compiled.library("_arckernel", "tp_abi", arckernel.ABI, "the numpy arc-length code")
    if lib is None:
        pytest.skip("the C kernel is not built here")
    return lib


def test_layout_check_accepts_the_real_structures():
    lib = _library()
    assert arckernel.check_layout(lib, arckernel._Consts, 0) is None
    assert arckernel.check_layout(lib, arckernel._Panels, 1) is None


def _wrong(name, fields, **extra):
    return type(name, (ctypes.Structure,), {"_fields_": fields, **extra})


def test_layout_check_refuses_structures_laid_out_otherwise():
    lib = _library()
    good = list(arckernel._Consts._fields_)
    short = _wrong("Consts", good[:-1])                                   # a field missing
    assert "bytes" in arckernel.check_layout(lib, short, 0)
    narrow = _wrong("Consts", [(n, ctypes.c_int32 if n == "max_depth" else t) for n, t in good]
                    + [("pad", ctypes.c_int32)], _pack_=4)               # same size, fields shifted
    assert ctypes.sizeof(narrow) == ctypes.sizeof(arckernel._Consts)
    assert "Consts.max_panels is at byte" in arckernel.check_layout(lib, narrow, 0)
    swapped = _wrong("Consts", good[:5] + [good[6], good[5]] + good[7:])  # same offsets, names swapped
    assert "Consts.min_width is field 5 here, tail" in arckernel.check_layout(lib, swapped, 0)
    panels = list(arckernel._Panels._fields_)
    assert "bytes" in arckernel.check_layout(lib, _wrong("Panels", panels + [("extra", ctypes.c_int64)]), 1)
    assert "Panels" in arckernel.check_layout(lib, arckernel._Panels, 0)      # another struct


def test_load_refuses_a_kernel_of_another_layout(monkeypatch):
    _library()
    good = list(arckernel._Consts._fields_)
    monkeypatch.setattr(arckernel, "_Consts", _wrong("_Consts", good[:-1]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert arckernel.load(**arclength._KERNEL_CONSTANTS) is None
    assert any("does not match" in str(w.message) and "numpy" in str(w.message) for w in caught)
