"""The library as a notebook uses it, from the README's Library section only: smooth, certify, sample and
write G-code with lists, tuples, ndarrays and array-likes, 2D and 3D, open and closed; and every bad
argument a new user may try is a ``ValueError`` naming the parameter, never an internal error."""

from __future__ import annotations

import doctest
import math
import re

import numpy as np
import pytest

import toolpath
from tests.conftest import ROOT, SAMPLES

README = ROOT / "README.md"
ZIGZAG = [[0, 0], [10, 0], [12, 4], [20, 6], [25, 1]]
_t = np.linspace(0, 2 * np.pi, 8, endpoint=False)
OVAL = np.column_stack([10 * np.cos(_t), 6 * np.sin(_t)])          # a closed loop, every vertex obtuse
HELIX = np.column_stack([5 * np.cos(np.linspace(0, 4, 9)), 5 * np.sin(np.linspace(0, 4, 9)),
                         np.linspace(0, 8, 9)])


class Frame:
    """Not a sequence: only ``__array__`` (a data frame's or a tensor's way)."""

    def __init__(self, data):
        self._data = np.asarray(data, dtype=float)

    def __array__(self, dtype=None, copy=None):
        return self._data if dtype is None else self._data.astype(dtype)


def readme_cells() -> list[doctest.Example]:
    """The ``>>>`` statements of the Library section's python blocks, in order (one notebook session)."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("\n## Library"):]
    section = section[:section.find("\n## ", 1) if "\n## " in section[1:] else len(section)]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks, "the README's Library section shows no python"
    return [e for b in blocks for e in doctest.DocTestParser().get_examples(b)]


def polyline_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point to the polyline ``poly`` (brute force over its segments)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    return np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)


def dense_curve(result, per_segment: int = 200) -> np.ndarray:
    """The curve evaluated by Bernstein's formula from ``result.bezier`` (Eq. 2), not by the library."""
    t = np.linspace(0, 1, per_segment)[:, None, None]
    out = []
    for B in result.bezier:
        b0, b1, b2, b3 = (B[:, k][None] for k in range(4))
        out.append(((1 - t) ** 3 * b0 + 3 * (1 - t) ** 2 * t * b1 + 3 * (1 - t) * t ** 2 * b2
                    + t ** 3 * b3).swapaxes(0, 1).reshape(-1, B.shape[-1]))     # segment by segment
    return np.concatenate(out)


def final_position(program: str) -> dict[str, float]:
    """Where the last cutting move (G1/G2/G3, modal) of a G-code program leaves the tool; comments
    skipped, rapid moves (the retract at the end) not counted."""
    pos: dict[str, float] = {}
    cutting = False
    for line in program.splitlines():
        line = re.sub(r"\(.*?\)|;.*", "", line).upper()
        for g in re.findall(r"\bG0*([0-3])\b", line):
            cutting = g != "0"
        if cutting:
            for axis, value in re.findall(r"([XYZ])\s*(-?\d+(?:\.\d*)?)", line):
                pos[axis] = float(value)
    return pos


# --- the README's cells, run as a notebook runs them -----------------------------------------------

def test_readme_library_cells_run_in_one_session_and_their_errors_name_a_parameter(monkeypatch):
    monkeypatch.chdir(README.parent)
    namespace: dict = {}
    errors = 0
    for cell in readme_cells():
        code = compile(cell.source, "<README cell>", "single" if not cell.exc_msg else "exec")
        if cell.exc_msg is None:
            exec(code, namespace)       # a cell that raises fails the test with that cell's traceback
            continue
        with pytest.raises(ValueError) as info:
            exec(code, namespace)
        errors += 1
        # The message names a keyword of the call that raised it (alpha=2 → "alpha must ...").
        keywords = re.findall(r"(\w+)\s*=", cell.source)
        assert any(str(info.value).startswith(k) for k in keywords), (cell.source, str(info.value))
        assert str(info.value) in cell.exc_msg
    assert errors >= 1 and {"r", "wp", "program"} <= set(namespace)


# --- a new user's session ----------------------------------------------------------------------------

@pytest.mark.parametrize("points", [ZIGZAG, HELIX.tolist()], ids=["2d", "3d"])
def test_every_kind_of_array_gives_the_same_certified_curve(points):
    P = np.asarray(points, dtype=float)
    kinds = [points, tuple(map(tuple, points)), P, Frame(P), np.asfortranarray(P), np.repeat(P, 2, axis=0)[::2]]
    if np.array_equal(P.astype(np.int64), P):
        kinds.append(P.astype(np.int64))
    results = [toolpath.smooth(k, step=0.5) for k in kinds]
    for r in results:
        assert r.certified and r.points.shape[1] == P.shape[1]
        np.testing.assert_array_equal(r.points, results[0].points)
    # The curve interpolates the waypoints: segment k of Eq. 2 runs from waypoint k to waypoint k + 1.
    B = np.concatenate(results[0].bezier)
    np.testing.assert_allclose(B[:, 0], P[:-1], atol=1e-12)
    np.testing.assert_allclose(B[:, 3], P[1:], atol=1e-12)


def test_step_spacing_count_spacing_and_tolerance_are_what_they_say():
    P = np.asarray(ZIGZAG, dtype=float)
    dense = dense_curve(toolpath.smooth(P), 2000)
    length = float(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum())     # independent arc length
    # step: consecutive samples 1.5 apart along the curve, the last gap shorter. Where a sample lies along
    # the curve: the arc length at its nearest point of the dense curve (spacing about 0.004).
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    r = toolpath.smooth(P, step=1.5)
    at = arc[np.linalg.norm(r.points[:, None] - dense[None], axis=-1).argmin(axis=1)]
    assert len(r.points) == math.ceil(length / 1.5) + 1
    np.testing.assert_allclose(np.diff(at)[:-1], 1.5, atol=0.01)
    assert 0 < np.diff(at)[-1] <= 1.5 + 0.01 and at[-1] == pytest.approx(length, abs=0.01)
    # count: exactly that many, equally spaced along the curve, both ends included.
    r = toolpath.smooth(P, count=400)
    chords = np.linalg.norm(np.diff(r.points, axis=0), axis=1)
    assert len(r.points) == 400 and np.ptp(chords) < 1e-3 * chords.mean()
    assert abs(chords.sum() - length) < 1e-3 * length and abs(r.report["length"] - length) < 1e-5 * length
    np.testing.assert_allclose(r.points[[0, -1]], P[[0, -1]], atol=1e-12)
    # tolerance: every point of the curve lies within it of the polyline.
    r = toolpath.smooth(P, tolerance=0.01)
    assert polyline_distance(dense, r.points).max() <= 0.01 * (1 + 1e-6)
    assert polyline_distance(dense, r.points[::2]).max() > 0.01 * 0.5      # and it is not far finer


def test_closed_alpha_and_3d():
    r = toolpath.smooth(OVAL, closed=True, count=50)
    assert r.certified and r.report["closed"] is True
    np.testing.assert_allclose(r.points[0], r.points[-1], atol=1e-12)     # the loop comes back
    B = r.bezier[0]
    assert B.shape == (8, 4, 2)                                           # 8 segments: the last closes it
    np.testing.assert_allclose(B[-1, 3], OVAL[0], atol=1e-12)
    uniform, chordal = toolpath.smooth(OVAL, closed=True, alpha=0), toolpath.smooth(OVAL, closed=True, alpha=1)
    assert uniform.report["alpha"] == 0 and chordal.report["alpha"] == 1
    assert not np.allclose(uniform.bezier[0], chordal.bezier[0])          # the knots differ (Eq. 1)
    r3 = toolpath.smooth(HELIX, tolerance=0.005)
    assert r3.points.shape[1] == 3 and r3.certified
    assert polyline_distance(dense_curve(r3, 300), r3.points).max() <= 0.005 * (1 + 1e-6)


@pytest.mark.parametrize("dialect", ["linuxcnc", "grbl", "marlin", "generic"])
def test_to_gcode_in_every_dialect_ends_where_the_path_ends(dialect):
    program = toolpath.smooth(ZIGZAG).to_gcode(dialect=dialect, feed=300)
    end = final_position(program)
    assert (end["X"], end["Y"]) == (25.0, 1.0)
    assert "F300" in program and "G21" in program
    inches = toolpath.smooth(OVAL, closed=True).to_gcode(dialect=dialect, units="in", motion="arcs")
    end = final_position(inches)
    assert "G20" in inches and abs(end["X"] - 10 / 25.4) <= 0.5e-5 and abs(end["Y"]) <= 0.5e-5
    spline = toolpath.smooth(HELIX).to_gcode(dialect=dialect, decimals=3, safe_z=10)
    end = final_position(spline)
    np.testing.assert_allclose([end["X"], end["Y"], end["Z"]], HELIX[-1], atol=0.5e-3)


def test_check_certifies_as_given_and_names_the_corner():
    assert toolpath.check(ZIGZAG).certified and toolpath.check(HELIX).certified
    rep = toolpath.check([[0, 0], [10, 0], [0, 1], [5, 8]])
    assert not rep.certified and [v["waypoint"] for v in rep["corners"]["violations"]] == [1]
    # The angle at waypoint 1, computed here: between (0,0)-(10,0) and (10,0)-(0,1) seen from the vertex.
    a, b = np.array([-10.0, 0.0]), np.array([-10.0, 1.0])
    angle = math.degrees(math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))
    assert rep["corners"]["violations"][0]["angle_deg"] == pytest.approx(angle, abs=1e-6)
    assert toolpath.smooth([[0, 0], [10, 0], [0, 1], [5, 8]]).report["pieces"] == 2     # smooth splits it


def test_read_a_file_name_a_path_and_text_alike(tmp_path):
    text = "x,y\n0,0\n10,0\n12,4\n20,6\n"
    path = tmp_path / "wp.csv"
    path.write_text(text)
    for wp in (toolpath.read(str(path)), toolpath.read(path), toolpath.read(text)):
        assert wp.points.tolist() == [[0, 0], [10, 0], [12, 4], [20, 6]]
        assert np.asarray(wp).shape == (4, 2)
        assert toolpath.smooth(wp, count=3).points.shape == (3, 2)
    assert toolpath.read("0 0 0\n1 0 1\n2 1 2\n").points.shape == (3, 3)       # a planner's matrix
    assert toolpath.read("[[0, 0], [1, 1],\n [2, 3]]").points[-1].tolist() == [2, 3]   # JSON
    sample = toolpath.read(SAMPLES / "contour.csv")
    assert toolpath.smooth(sample, closed=True).certified


# --- wrong arguments: a ValueError naming the parameter -----------------------------------------------

R = None


def result():
    global R
    if R is None:
        R = toolpath.smooth(ZIGZAG)
    return R


BAD = [
    # (call, the parameter its message starts with)
    (lambda: toolpath.smooth([[0, 0, 0, 0], [1, 1, 1, 1]]), "points"),
    (lambda: toolpath.smooth([[0], [1]]), "points"),
    (lambda: toolpath.smooth(np.zeros((2, 2, 2))), "points"),
    (lambda: toolpath.smooth([[0, 0], [1]]), "points"),
    (lambda: toolpath.smooth([]), "points"),
    (lambda: toolpath.smooth(None), "points"),
    (lambda: toolpath.smooth([[0, 0], [1, None]]), "points[1, 1]"),
    (lambda: toolpath.smooth([[0, 0], [1, float("nan")]]), "points[1, 1]"),
    (lambda: toolpath.smooth(np.array([[0, 0], [1, 1j]])), "points"),
    (lambda: toolpath.smooth([["0", "1"], ["2", "3"]]), "points"),
    (lambda: toolpath.smooth(Frame([[0, 0, 0, 0]])), "points"),
    (lambda: toolpath.smooth(toolpath.Waypoints(np.zeros((3, 4)))), "points"),
    (lambda: toolpath.smooth([[1, 1], [1, 1]]), "points"),
    (lambda: toolpath.smooth(ZIGZAG, alpha=2), "alpha"),
    (lambda: toolpath.smooth(ZIGZAG, alpha=None), "alpha"),
    (lambda: toolpath.smooth(ZIGZAG, step=-1), "step"),
    (lambda: toolpath.smooth(ZIGZAG, step="1"), "step"),
    (lambda: toolpath.smooth(ZIGZAG, step=1e-12), "a step"),       # too many points: worded for step
    (lambda: toolpath.smooth(ZIGZAG, count=0), "count"),
    (lambda: toolpath.smooth(ZIGZAG, count=10 ** 13), "a count"),
    (lambda: toolpath.smooth(ZIGZAG, tolerance=0), "tolerance"),
    (lambda: toolpath.smooth(ZIGZAG, tolerance=1e-300), "tolerance"),
    (lambda: toolpath.smooth(ZIGZAG, corners="auto"), "corners"),
    (lambda: toolpath.smooth(ZIGZAG, overlaps=None), "overlaps"),
    (lambda: toolpath.smooth(ZIGZAG, closed="no"), "closed"),
    (lambda: toolpath.smooth(ZIGZAG, merge_tol=-1), "merge_tol"),
    (lambda: toolpath.smooth(ZIGZAG, clearance=1), "clearance"),
    (lambda: toolpath.check(ZIGZAG, alpha=-0.5), "alpha"),
    (lambda: toolpath.check([[0, 0], [np.inf, 1]]), "points[1, 0]"),
    (lambda: toolpath.check([[0, 0], [1, 0]], closed=True), "points"),
    (lambda: result().to_gcode(dialect="fanuc"), "dialect"),
    (lambda: result().to_gcode(motion="circles"), "motion"),
    (lambda: result().to_gcode(units="cm"), "units"),
    (lambda: result().to_gcode(decimals=-1), "decimals"),
    (lambda: result().to_gcode(feed=0), "feed"),
    (lambda: result().to_gcode(plunge_feed=-3), "plunge_feed"),
    (lambda: result().to_gcode(spindle=float("nan")), "spindle"),
    (lambda: result().to_gcode(safe_z=float("inf")), "safe_z"),
    (lambda: result().to_gcode(safe_z=-5), "safe_z"),
    (lambda: result().to_gcode(tolerance=1e-12), "tolerance"),
    (lambda: result().to_gcode(envelope=[(1, 0), (0, 1)]), "envelope"),
    (lambda: result().to_gcode(preamble=3), "preamble"),
    (lambda: result().to_gcode(line_numbers="yes"), "line_numbers"),
    (lambda: toolpath.read(""), "source"),
    (lambda: toolpath.read(5), "source"),
    (lambda: toolpath.read("0,0\n1,1\n", format="xlsx"), "format"),
    (lambda: toolpath.read(str(SAMPLES / "contour.csv"), columns="q"), "columns"),
    (lambda: toolpath.read(str(SAMPLES / "contour.csv"), columns=[0, 7]), "columns"),
    (lambda: toolpath.Curve(np.array(ZIGZAG, float), alpha=2), "alpha"),
    (lambda: toolpath.Curve(ZIGZAG, alpha="centripetal"), "alpha"),
    (lambda: toolpath.Curve([["a", "b"]]), "points"),
    (lambda: toolpath.Curve(np.array(ZIGZAG, float))(np.array([0.5, np.nan])), "u"),
    (lambda: toolpath.Curve(np.array(ZIGZAG, float)).segment_eval([0, 9], [0.5, 0.5]), "seg"),
    (lambda: toolpath.Curve(np.array(ZIGZAG, float)).segment_eval(0, 0.5, order=4), "order"),
]


@pytest.mark.parametrize("call, parameter", BAD, ids=[f"{i}-{p}" for i, (_, p) in enumerate(BAD)])
def test_a_bad_argument_is_a_value_error_naming_it(call, parameter):
    with pytest.raises(Exception) as info:
        call()
    assert isinstance(info.value, ValueError), f"{type(info.value).__name__}: {info.value}"
    message = str(info.value)
    assert message.startswith(parameter), message
    # Worded for a person calling the library: no flags, no numpy or Python internals.
    assert not re.search(r"(?<![\w-])--[a-z]|ndarray|numpy|dtype|Traceback|object has no", message), message


def test_notebook_errors_keep_the_callers_data(tmp_path):
    P = np.array(ZIGZAG, dtype=float)
    before = P.copy()
    with pytest.raises(ValueError):
        toolpath.smooth(P, alpha=2)
    r = toolpath.smooth(P, count=5)
    r.points[0] = 99                        # the caller's copy: the waypoints stay as given
    np.testing.assert_array_equal(P, before)
    assert len(repr(toolpath.smooth(P, count=100_000))) < 120       # a notebook cell prints one line
