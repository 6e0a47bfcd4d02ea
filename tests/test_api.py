"""The library façade (toolpath.smooth / check / read): inputs, errors naming the parameter, and the same
numbers, report and bytes as the command line on the same input and options."""

from __future__ import annotations

import doctest
import io
import json
import re

import numpy as np
import pytest

import toolpath
from tests.conftest import ROOT, SAMPLES, run_cli
from tests.gcode_util import curve_points, densify, interpreted_path, max_distance, rs274

README = ROOT / "README.md"
ZIGZAG = [[0, 0], [10, 0], [12, 4], [20, 6], [25, 1]]


class ArrayLike:
    """Not a sequence, only ``__array__`` (like a pandas frame or a torch tensor)."""

    def __init__(self, data):
        self._data = np.asarray(data, dtype=float)

    def __array__(self, dtype=None, copy=None):
        return self._data if dtype is None else self._data.astype(dtype)


def csv_points(text: str) -> np.ndarray:
    head, _, body = text.partition("\n")
    assert head in ("x,y", "x,y,z"), head
    return np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2)


# --- inputs ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_lists_arrays_and_array_likes_give_the_same_curve(dim):
    P = np.array(ZIGZAG, dtype=float)
    if dim == 3:
        P = np.column_stack([P, np.linspace(0, 2, len(P))])
    given = [P.tolist(), P, P.astype(np.int64) if dim == 2 else P, ArrayLike(P), tuple(map(tuple, P))]
    results = [toolpath.smooth(x, count=50) for x in given]
    for r in results:
        assert r.points.shape == (50, dim)
        np.testing.assert_array_equal(r.points, results[0].points)
        assert r.report == results[0].report
    # The samples lie on the curve: their ends are the first and last waypoints, their spacing equal.
    r = results[0]
    np.testing.assert_allclose(r.points[[0, -1]], P[[0, -1]], atol=1e-12)
    assert [b.shape for b in r.bezier] == [(len(P) - 1, 4, dim)]
    # Each Bézier segment starts and ends at consecutive waypoints (Eq. 2: B0 = P1, B3 = P2).
    np.testing.assert_allclose(r.bezier[0][:, 0], P[:-1], atol=1e-12)
    np.testing.assert_allclose(r.bezier[0][:, 3], P[1:], atol=1e-12)


def test_the_callers_array_is_not_changed():
    P = np.array(ZIGZAG[:3] + ZIGZAG[2:], dtype=float)       # a duplicate to merge
    before = P.copy()
    r = toolpath.smooth(P)
    np.testing.assert_array_equal(P, before)
    assert r.report["merged_duplicates"] == 1 and any("merged 1" in w for w in r.warnings)


@pytest.mark.parametrize("points, words", [
    ([1.0, 2.0, 3.0], "points must be (n, 2) or (n, 3), got shape (3,)"),
    ([[1, 2, 3, 4], [5, 6, 7, 8]], "points must be (n, 2) or (n, 3), got shape (2, 4)"),
    ([[1], [2]], "points must be (n, 2) or (n, 3), got shape (2, 1)"),
    (np.zeros((2, 2, 2)), "points must be (n, 2) or (n, 3), got shape (2, 2, 2)"),
    ([[0, 0], [1]], "points must be an (n, 2) or (n, 3) array of numbers"),
    ([["a", "b"], ["c", "d"]], "points must be an (n, 2) or (n, 3) array of numbers"),
    ("samples/contour.csv", "points must be an (n, 2) or (n, 3) array of numbers, got a str"),
    ([[0, 0], [1, float("nan")]], "points[1, 1] is nan"),
    ([[0, 0], [float("inf"), 1]], "points[1, 0] is inf"),
])
def test_bad_shapes_are_value_errors_naming_points(points, words):
    for call in (toolpath.smooth, toolpath.check):
        with pytest.raises(ValueError) as info:
            call(points)
        assert str(info.value).startswith(words), str(info.value)


def test_too_few_distinct_points_is_an_input_error_naming_points():
    with pytest.raises(ValueError, match=r"^points: fewer than 2 distinct waypoints") as info:
        toolpath.smooth([[1, 1], [1, 1]])
    assert isinstance(info.value, toolpath.InputError)
    with pytest.raises(ValueError, match=r"^points: fewer than 3 distinct waypoints"):
        toolpath.smooth([[0, 0], [1, 0]], closed=True)


# --- every bad parameter: a ValueError whose message names it ------------------------------------------

BAD_SMOOTH = [
    ({"alpha": 2}, "alpha must lie in [0, 1], got 2"),
    ({"alpha": -0.1}, "alpha must lie in [0, 1], got -0.1"),
    ({"alpha": float("nan")}, "alpha must lie in [0, 1], got nan"),
    ({"alpha": "0.5"}, "alpha must be a number, got '0.5'"),
    ({"closed": "yes"}, "closed must be True or False, got 'yes'"),
    ({"corners": "report"}, "corners must be one of 'split', 'error', 'ignore', got 'report'"),
    ({"overlaps": "split"}, "overlaps must be one of 'refine', 'error', 'ignore', got 'split'"),
    ({"step": 0}, "step must be a positive finite number, got 0"),
    ({"step": float("inf")}, "step must be a positive finite number, got inf"),
    ({"count": 1}, "count must be an integer >= 2, got 1"),
    ({"count": 2.5}, "count must be an integer >= 2, got 2.5"),
    ({"tolerance": -1}, "tolerance must be a positive finite number, got -1"),
    ({"step": 1, "count": 5}, "step, count and tolerance exclude each other"),
    ({"merge_tol": -1}, "merge_tol must be a finite number >= 0, got -1"),
    ({"clearance": 1}, "clearance needs obstacles"),
    ({"obstacles": str(SAMPLES / "ompl_slot2d.stl")}, "obstacles need clearance"),
    ({"obstacles": str(SAMPLES / "ompl_slot2d.stl"), "clearance": 0}, "clearance must be a positive"),
    ({"obstacles": 3, "clearance": 1}, "obstacles must be a mesh file name or a list of them"),
]


@pytest.mark.parametrize("kwargs, words", BAD_SMOOTH)
def test_every_bad_parameter_of_smooth_is_a_value_error_naming_it(kwargs, words):
    with pytest.raises(ValueError) as info:
        toolpath.smooth(ZIGZAG, **kwargs)
    assert str(info.value).startswith(words), str(info.value)
    assert "--" not in str(info.value)              # the parameter, not the command line's flag
    if not {"step", "count", "tolerance", "corners", "overlaps", "obstacles"} & set(kwargs) or \
            "clearance" in kwargs:
        with pytest.raises(ValueError, match=re.escape(words)):
            toolpath.check(ZIGZAG, **kwargs)


def test_missing_obstacle_file_is_an_input_error_naming_it(tmp_path):
    with pytest.raises(ValueError, match=r"nope\.stl: obstacle mesh not found"):
        toolpath.smooth(ZIGZAG, obstacles=[str(tmp_path / "nope.stl")], clearance=1)


BAD_GCODE = [
    ({"dialect": "fanuc"}, "dialect must be one of 'linuxcnc', "),
    ({"motion": "nurbs"}, "motion must be one of 'lines', 'arcs', 'splines', got 'nurbs'"),
    ({"units": "cm"}, "units must be one of 'mm', 'in', got 'cm'"),
    ({"decimals": 18}, "decimals must be an integer from 0 to 17, got 18"),
    ({"decimals": 2.0}, "decimals must be an integer from 0 to 17, got 2.0"),
    ({"feed": -300}, "feed must be a positive finite number, got -300"),
    ({"plunge_feed": 0}, "plunge_feed must be a positive finite number, got 0"),
    ({"spindle": float("nan")}, "spindle must be a positive finite number, got nan"),
    ({"tolerance": 0}, "tolerance must be a positive finite number, got 0"),
    ({"safe_z": float("inf")}, "safe_z must be finite, got inf"),
    ({"line_numbers": 1}, "line_numbers must be True or False, got 1"),
    ({"preamble": b"G54"}, "preamble must be text (str), got bytes"),
    ({"envelope": [(0, 1)]}, "envelope must be 2 or 3 (min, max) pairs with min < max"),
    ({"envelope": [(0, 1), (3, 2)]}, "envelope must be 2 or 3 (min, max) pairs with min < max"),
    # Checked deeper in the writer, worded with the parameters' names at the façade's edge:
    ({"tolerance": 1e-5}, "tolerance 1e-05 is not above the print precision"),
    ({"safe_z": -5}, "safe_z -5 lies below the path"),
    ({"motion": "splines", "dialect": "grbl"}, "motion='splines' writes G5, which the grbl dialect"),
]


@pytest.mark.parametrize("kwargs, words", BAD_GCODE)
def test_every_bad_gcode_setting_is_a_value_error_naming_it(kwargs, words):
    r = toolpath.smooth(ZIGZAG)
    with pytest.raises(ValueError) as info:
        r.to_gcode(**kwargs)
    assert str(info.value).startswith(words), str(info.value)
    assert "--" not in str(info.value)


def test_the_command_line_keeps_its_flag_wording():
    proc = run_cli("smooth", "-", "--alpha", "2", input="0,0\n1,0\n2,1\n")
    assert proc.returncode == 2
    assert proc.stderr == "toolpath: error: --alpha must lie in [0, 1], got 2.0\n"


def test_library_errors_are_value_errors_and_keep_their_exit_codes():
    assert issubclass(toolpath.UsageError, ValueError) and toolpath.UsageError.exit_code == 2
    assert issubclass(toolpath.InputError, ValueError) and toolpath.InputError.exit_code == 3
    assert not issubclass(toolpath.NotCertifiedError, ValueError)     # not a bad parameter
    with pytest.raises(toolpath.NotCertifiedError):
        toolpath.smooth([[0, 0], [10, 0], [0, 1]], corners="error")


# --- the same as the command line --------------------------------------------------------------------

CASES = [
    (["contour.csv"], {"closed": True}),
    (["helix3d.csv", "--step", "0.5"], {"step": 0.5}),
    (["contour.csv", "--alpha", "1", "--count", "300"], {"alpha": 1.0, "count": 300}),
    (["ompl_slot2d_prm_raw.txt", "--tolerance", "0.05"], {"tolerance": 0.05}),
    (["contour.csv", "--corners", "ignore", "--overlaps", "ignore", "--alpha", "0"],
     {"corners": "ignore", "overlaps": "ignore", "alpha": 0.0}),
]


@pytest.mark.parametrize("args, kwargs", CASES)
def test_report_and_points_equal_the_command_lines(args, kwargs, tmp_path):
    name, options = args[0], args[1:]
    proc = run_cli("smooth", name, *options, "--closed" if kwargs.get("closed") else "--quiet",
                   "--report", tmp_path / "r.json", cwd=SAMPLES)
    assert proc.returncode == 0, proc.stderr
    r = toolpath.smooth(toolpath.read(SAMPLES / name), **kwargs)
    cli_report = json.loads((tmp_path / "r.json").read_text())
    cli_report.pop("motion", None)
    assert r.report == cli_report
    assert r.certified is cli_report["certified"]
    np.testing.assert_array_equal(r.points, csv_points(proc.stdout))   # shortest round-trip: exact
    assert sum(len(p) for p in r.pieces) - (len(r.pieces) - 1) == len(r.points)


def test_check_equals_check_json():
    proc = run_cli("check", "contour.csv", "--alpha", "1", "--json", cwd=SAMPLES)
    rep = toolpath.check(toolpath.read(SAMPLES / "contour.csv"), alpha=1)
    assert proc.returncode == (0 if rep.certified else 4)
    assert rep == json.loads(proc.stdout)
    assert not rep.certified and rep["overlaps"]["pairs"]           # chordal: the §5 global rule fails
    assert str(rep) == run_cli("check", "contour.csv", "--alpha", "1", cwd=SAMPLES).stdout.rstrip("\n")


def test_clearance_report_equals_the_command_lines(tmp_path):
    mesh = SAMPLES / "ompl_slot2d.stl"
    proc = run_cli("smooth", "ompl_slot2d_prm_short.txt", "--obstacles", mesh, "--clearance", "2",
                   "--report", tmp_path / "r.json", cwd=SAMPLES)
    assert proc.returncode == 0, proc.stderr
    r = toolpath.smooth(toolpath.read(SAMPLES / "ompl_slot2d_prm_short.txt"), obstacles=str(mesh),
                        clearance=2)
    assert r.report == json.loads((tmp_path / "r.json").read_text())
    assert r.report["clearance"]["certified"] and r.certified


@pytest.mark.parametrize("options, settings", [
    ([], {}),
    (["--arcs", "--feed", "300", "--decimals", "3"], {"motion": "arcs", "feed": 300, "decimals": 3}),
    (["--dialect", "grbl", "--units", "in", "--line-numbers"], {"dialect": "grbl", "units": "in",
                                                                "line_numbers": True}),
    (["--tolerance", "0.05", "--safe-z", "10", "--spindle", "12000"], {"safe_z": 10, "spindle": 12000}),
])
def test_to_gcode_is_the_command_lines_program(options, settings, tmp_path, monkeypatch):
    out = tmp_path / "part.nc"
    proc = run_cli("smooth", "contour.csv", "--closed", *options, "-o", out, cwd=SAMPLES)
    assert proc.returncode == 0, proc.stderr
    smooth_kw = {"tolerance": 0.05} if "--tolerance" in options else {}
    monkeypatch.chdir(SAMPLES)                   # the header names the input as given: contour.csv
    r = toolpath.smooth(toolpath.read("contour.csv"), closed=True, **smooth_kw)
    assert r.to_gcode(**settings) == out.read_text()


@pytest.mark.parametrize("motion", ["lines", "arcs", "splines"])
def test_to_gcode_runs_in_rs274_within_the_tolerance(motion, tmp_path):
    P = np.array(ZIGZAG, dtype=float)
    r = toolpath.smooth(P.tolist(), tolerance=0.02)
    program = tmp_path / "part.ngc"
    program.write_text(r.to_gcode(motion=motion))
    path, kinds = interpreted_path(rs274(program, tmp_path))
    assert {"lines": "line", "arcs": "arc", "splines": "nurbs"}[motion] in kinds
    if motion == "splines":
        return                       # rs274 prints G5 as NURBS_FEED without its points
    # Independent: the interpreted moves against the curve densely evaluated, both ways.
    exact = curve_points(r.curves)
    moves = densify(path, 0.001)
    slack = 0.5e-4 * np.sqrt(3)      # half a unit of the 4th decimal in 3 axes
    assert max_distance(moves, exact) <= 0.02 + slack
    assert max_distance(exact, moves) <= 0.02 + slack


# --- reprs, reading, small fixes --------------------------------------------------------------------

def test_reprs_are_short():
    t = np.linspace(0, 6 * np.pi, 2000)
    r = toolpath.smooth(np.column_stack([np.cos(t) * (1 + t), np.sin(t) * (1 + t)]), count=10_000)
    assert re.fullmatch(r"Result\(certified=True, waypoints=2000, pieces=1, samples=10000, "
                        r"length=[\d.]+\)", repr(r))
    assert repr(r.report).startswith("Report(certified=True, waypoints=2000, segments=1999")
    assert len(repr(r._sampling)) < 300 and len(repr(r._cert)) < 400


def test_read_text_path_and_name_agree(tmp_path):
    text = (SAMPLES / "contour.csv").read_text()
    from_text, from_path = toolpath.read(text), toolpath.read(SAMPLES / "contour.csv")
    np.testing.assert_array_equal(from_text.points, from_path.points)
    np.testing.assert_array_equal(np.asarray(from_text), from_path.points)
    assert from_text.lines.tolist() == from_path.lines.tolist()
    assert toolpath.read(str(SAMPLES / "contour.csv")).source == str(SAMPLES / "contour.csv")
    wp = toolpath.read('[[0, 0], [1, 2],\n [3, 3]]', format="json")
    assert wp.points.tolist() == [[0, 0], [1, 2], [3, 3]]
    assert toolpath.read("a b yaw\n0 0 1\n1 2 1\n3 3 1\n", columns=[0, 1]).points.shape == (3, 2)
    with pytest.raises(ValueError, match=r"^<text>:3:2: non-numeric field"):
        toolpath.read("x,y\n0,0\n1,zero\n")
    with pytest.raises(ValueError, match=r"format must be one of 'csv', 'matrix', 'json', 'gcode'"):
        toolpath.read("0,0\n1,1\n", format="xlsx")
    with pytest.raises(ValueError, match=r"missing\.csv"):
        toolpath.read(tmp_path / "missing.csv")


def test_waypoints_and_merge_duplicates_take_plain_arrays():
    P = np.array([[0, 0], [0, 0], [1, 0], [1, 1]], dtype=float)
    wp = toolpath.Waypoints(P)
    assert wp.lines.tolist() == [0, 0, 0, 0]
    m = toolpath.merge_duplicates(P)
    assert m.merged == 1 and m.waypoints.points.tolist() == [[0, 0], [1, 0], [1, 1]]


def test_gcode_settings_resolved_leaves_the_callers_header_alone():
    from toolpath.gcode import GcodeSettings
    header = {"input": "x"}
    s = GcodeSettings(header=header)
    assert set(s.resolved().header["defaults"]) == {"feed", "plunge_feed", "safe_z"}
    assert header == {"input": "x"} and s.header is header


def test_public_names_are_exported_and_documented():
    for name in toolpath.__all__:
        obj = getattr(toolpath, name)
        assert obj.__doc__ and obj.__doc__.strip(), name
    for name in ("smooth", "check", "read", "Result", "Report"):
        doc = getattr(toolpath, name).__doc__
        assert ">>>" in doc, name
    for name in ("smooth", "check", "read"):
        doc = getattr(toolpath, name).__doc__
        assert all(s in doc for s in ("Parameters", "Returns", "Raises", "Examples")), name
    from importlib.resources import files
    assert files("toolpath").joinpath("py.typed").is_file()


def test_readme_library_section_runs_as_a_doctest(monkeypatch):
    text = README.read_text(encoding="utf-8")
    section = text[text.index("\n## Library"):]
    block = "".join(re.findall(r"```python\n(.*?)```", section, re.S))     # one session, as in a notebook
    assert ">>> import numpy as np, toolpath" in block
    monkeypatch.chdir(README.parent)
    test = doctest.DocTestParser().get_doctest(block, {}, "README Library", str(README), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    out = io.StringIO()
    runner.run(test, out=out.write)
    assert runner.failures == 0 and runner.tries >= 8, out.getvalue()
