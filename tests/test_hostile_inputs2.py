"""Hostile inputs, third round (issue 23): what a user feeds in — tables, JSON, keyframes, meshes, G-code
programs for ``smooth`` and ``time`` — is read exactly or refused with exit 2/3 naming the place; never a
lost waypoint, an internal error or a hang."""

from __future__ import annotations

import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.conftest import run_cli
from toolpath.errors import InputError, UsageError
from toolpath.io.gcodein import read_gcode
from toolpath.io.jsonin import read_json
from toolpath.io.table import read_table
from toolpath.keyframes import rate_times
from toolpath.motion.grbl import MAX_ARC_SEGMENTS, arc_segments
from toolpath.motion.program import read_program
from toolpath.obstacles import MAX_MESH_TRIANGLES, load_obstacles


# --- tables ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("first", ["0x0,0x0", "0x1p3,0x2", "1_0,2_0", "\u0663,\u0664", "\uff11,\uff12"])
def test_a_number_like_first_row_is_not_taken_as_a_header(first):
    # "0x0,0x0" was read as a header: the first waypoint vanished, exit 0.
    with pytest.raises(InputError, match="notation not read here") as err:
        read_table(f"{first}\n10,0\n10,10\n20,10\n", "t.csv")
    assert ":1:" in str(err.value)


@pytest.mark.parametrize("first", ["0x1p3,2", "1_0,5", "\u0663,4"])
def test_a_first_row_mixing_notations_is_refused_too(first):
    with pytest.raises(InputError, match=":1:1: "):
        read_table(f"{first}\n10,0\n10,10\n20,10\n", "t.csv")


@pytest.mark.parametrize("header", ["x,y", "a,b", "face,bad", "dead,beef", "X,Y", "1x,2y", "e,f"])
def test_word_headers_still_read(header):
    wp = read_table(f"{header}\n0,0\n10,0\n10,10\n", "t.csv")
    assert wp.points.tolist() == [[0, 0], [10, 0], [10, 10]] and wp.lines.tolist() == [2, 3, 4]


def test_non_ascii_digits_in_a_data_row_are_named():
    with pytest.raises(InputError, match="non-numeric field '\u0663' in column 1") as err:
        read_table("0,0\n\u0663,0\n10,10\n", "t.csv")
    assert ":2:1:" in str(err.value)


@pytest.mark.parametrize("cols", ["0," + "9" * 5000, "0,99999999999999999999", "\u0660,\u0661", "0,-1"])
def test_column_indices_out_of_range_or_not_plain_are_usage_errors(cols):
    with pytest.raises(UsageError, match="--columns"):
        read_table("0,0,0\n1,1,1\n2,0,1\n", "t.csv", columns=cols)


def test_time_column_index_of_5000_digits_is_a_usage_error():
    with pytest.raises(UsageError, match="out of range"):
        read_table("0,0,0\n1,1,1\n", "t.csv", time_column="9" * 5000)


@pytest.mark.parametrize("cols", ["0", "0,1,2,0"])
def test_one_or_four_columns_without_time_are_usage_errors(cols):
    with pytest.raises(UsageError, match="2 or 3 columns"):
        read_table("0,0,0\n1,1,1\n", "t.csv", columns=cols)


def test_one_column_with_a_time_column_is_1d_keyframes():
    wp = read_table("0,5,0\n1,6,1\n", "t.csv", columns="1", time_column="0")
    assert wp.points.tolist() == [[5], [6]] and wp.times.tolist() == [0, 1]


# --- JSON -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, needle", [
    ('{"waypoints": [[0, 0], [1, 1]], "waypoints": [[0, 0], [10, 0], [10, 10]]}', '"waypoints" appears twice'),
    ('[{"x": 0, "x": 5, "y": 0}, {"x": 10, "y": 0}]', '"x" appears twice'),
    ('{"points": [[0, 0], [1, 1]], "waypoints": [[0, 0], [10, 0]]}', 'both "waypoints" and "points"'),
])
def test_json_ambiguous_documents_are_refused(text, needle):
    with pytest.raises(InputError, match=needle):
        read_json(text, "p.json")


@pytest.mark.parametrize("cols", ["-1,0", "0," + "9" * 5000, "\u0660,\u0661", "0,7"])
def test_json_list_indices_are_plain_and_in_range(cols):
    # "-1,0" used Python's negative indexing: the last coordinate, silently.
    with pytest.raises(UsageError, match="indices from 0"):
        read_json("[[0, 0, 1], [10, 0, 1], [10, 10, 1]]", "p.json", columns=cols)


def test_json_list_indices_pick_the_columns():
    wp = read_json("[[0, 5, 1], [10, 6, 1], [10, 7, 2]]", "p.json", columns=" 2 , 0 ")
    assert wp.points.tolist() == [[1, 0], [1, 10], [2, 10]]


@pytest.mark.parametrize("cols", ["a", "a,b,a,b", ","])
def test_json_column_counts_are_usage_errors(cols):
    with pytest.raises(UsageError, match="2 or 3 columns"):
        read_json('[{"a": 0, "b": 0}, {"a": 10, "b": 0}]', "p.json", columns=cols)


@pytest.mark.parametrize("cols, tcol", [(None, "x"), ("a,b", "a")])
def test_json_time_key_among_the_coordinates_is_refused(cols, tcol):
    with pytest.raises(UsageError, match="--time-column names one of the coordinate columns"):
        read_json('[{"a": 0, "b": 0, "x": 0, "y": 0}, {"a": 1, "b": 1, "x": 1, "y": 1}]', "p.json",
                  columns=cols, time_column=tcol)


# --- keyframes --------------------------------------------------------------------------------------
@pytest.mark.parametrize("t1, rate", [(1e-300, 10.0), (1.0, 1e-300), (1.0, 0.5), (1e-9, 1.0)])
def test_rate_keeps_both_keyframe_times(t1, rate):
    # A step longer than the span gave one row, at t1: the first keyframe was lost.
    tau = rate_times(0.0, t1, rate)
    assert tau[0] == 0.0 and tau[-1] == t1 and np.all(np.diff(tau) > 0)


def test_rate_samples_land_on_the_grid_and_the_end():
    tau = rate_times(0.0, 1.0, 3.0)
    assert np.allclose(tau, [0, 1 / 3, 2 / 3, 1]) and tau[-1] == 1.0


def test_rate_times_that_repeat_at_a_large_offset_are_refused():
    # t = 1e15 + k/10: doubles there are 0.125 apart, so two rows had the same time.
    with pytest.raises(ValueError, match="cannot be told apart"):
        rate_times(1e15, 1e15 + 2, 10.0)


def test_rate_over_a_huge_span_names_the_row_count_briefly():
    with pytest.raises(ValueError) as err:
        rate_times(0.0, 1e150, 10.0)
    assert "1e+151 rows" in str(err.value) and len(str(err.value)) < 120


def test_first_keyframe_kept_from_the_command_line(tmp_path):
    src = tmp_path / "k.csv"
    src.write_text("t,x,y\n0,0,0\n1,10,0\n")
    proc = run_cli("smooth", src, "--time-column", "t", "--rate", "1e-300")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["t,x,y", "0.0,0.0,0.0", "1.0,10.0,0.0"]


# --- meshes -----------------------------------------------------------------------------------------
_OBJ = "v 0 0 5\nv 1 0 5\nv 0 1 5\nf 1 2 3\n"


def _stl(tris) -> bytes:
    out = b"\0" * 80 + struct.pack("<I", len(tris))
    for t in tris:
        out += struct.pack("<12fH", 0, 0, 0, *[c for v in t for c in v], 0)
    return out


@pytest.mark.parametrize("name, data, needle", [
    ("m.obj", "v 0 0 5\nv 1 0 5\nv 0 1 5\nf 0 1 2\n", "vertex index 0"),       # read as the last vertex
    ("m.obj", "v 0 0 5\nv 1 0 5\nv 0 1 5\nf 1 2 9\n", "cannot be read as a mesh in OBJ format"),
    ("m.off", "OFF\n3 1 0\n0 0 5\n1 0 5\n", "cannot be read as a mesh in OFF format"),
    ("m.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n", "PLY format"),
    ("m.xyz", "whatever", "XYZ format"),
    ("m.svg", "<svg></svg>", "cannot tell the mesh format"),
    ("mesh", "hello", "cannot tell the mesh format"),
    ("m.stl", "", "empty"),
])
def test_unreadable_meshes_are_named_without_python_words(tmp_path, name, data, needle):
    path = tmp_path / name
    path.write_text(data)
    with pytest.raises(InputError, match=needle) as err:
        load_obstacles([path])
    for word in ("Error", "index 8 is out", "reshape", "KeyError", "pip", "module"):
        assert word not in str(err.value)


def test_a_directory_is_named_as_one(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        load_obstacles([tmp_path])


def test_a_mesh_without_extension_is_sniffed(tmp_path):
    tri = ((0, 0, 5), (1, 0, 5), (0, 1, 5))
    (tmp_path / "binary").write_bytes(_stl([tri]))
    (tmp_path / "text").write_text(_OBJ)
    for name in ("binary", "text"):
        obs = load_obstacles([tmp_path / name])
        assert obs.n_triangles == 1 and sorted(map(tuple, obs.triangles[0].tolist())) == sorted(tri)


def test_a_mesh_from_a_fifo_or_substitution_is_read_once(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("x,y,z\n-20,0,0\n0,-5,0\n20,0,0\n")
    script = (f"{sys.executable} -m toolpath check {path} --obstacles <(printf '{_OBJ}') --clearance 1 --json")
    proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert '"clearance"' in proc.stdout


@pytest.mark.parametrize("device, needle", [("/dev/zero", "larger than"), ("/dev/null", "empty")])
def test_a_device_as_a_mesh_ends_quickly(device, needle):
    start = time.monotonic()
    with pytest.raises(InputError, match=needle):
        load_obstacles([device])
    assert time.monotonic() - start < 30


def test_a_sparse_3_gb_mesh_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.stl"
    with open(path, "wb") as fh:
        fh.truncate(3 << 30)
    with pytest.raises(InputError, match="3,221,225,472 bytes"):
        load_obstacles([path])


def test_too_many_triangles_are_refused(tmp_path):
    n = MAX_MESH_TRIANGLES + 1
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = np.arange(9, dtype=np.float32).reshape(3, 3) + np.arange(n, dtype=np.float32)[:, None, None]
    path = tmp_path / "many.stl"
    path.write_bytes(b"\0" * 80 + struct.pack("<I", n) + rec.tobytes())
    with pytest.raises(InputError, match=f"{n:,} triangles"):
        load_obstacles([path])


@pytest.mark.parametrize("mesh, path", [
    # A wall 1 + 1e-13 from a straight path: every piece sat within the slack of C, 2^18 bisections.
    ("v -10 1.0000000000001 -10\nv 40 1.0000000000001 -10\nv -10 1.0000000000001 10\n"
     "v 40 1.0000000000001 10\nf 1 2 3\nf 2 4 3\n", "x,y,z\n0,0,0\n10,0,0\n20,0,0\n30,0,0\n"),
    # Vertices at 1e13: the rounding slack (10) is above C, nothing could ever be certified.
    ("v 1e13 0 5\nv -1e13 0 5\nv 0 1e13 5\nf 1 2 3\n", "x,y,z\n-20,0,0\n0,-5,0\n20,0,0\n"),
])
def test_clearance_within_the_slack_ends_uncertified_quickly(tmp_path, mesh, path):
    (tmp_path / "m.obj").write_text(mesh)
    (tmp_path / "p.csv").write_text(path)
    start = time.monotonic()
    proc = run_cli("smooth", tmp_path / "p.csv", "--obstacles", tmp_path / "m.obj", "--clearance", "1",
                   "-o", tmp_path / "out.csv")
    assert proc.returncode == 4, proc.stderr
    assert time.monotonic() - start < 50
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.obj", "p.csv"]


# --- G-code programs ----------------------------------------------------------------------------------
def test_the_closing_percent_ends_the_program():
    prog = "%\nG1 X10 F100\nG1 Y10\n%\nG1 X20\nG1 Y30\n"
    assert read_gcode(prog).points.tolist() == [[0, 0], [10, 0], [10, 10]]
    assert read_program(prog).end[:, :2].tolist() == [[10, 0], [10, 10]]


def test_an_unclosed_percent_is_refused_as_linuxcnc_does():
    with pytest.raises(InputError, match="no closing '%'"):
        read_gcode("%\nG1 X10 F100\nG1 Y10\n")
    assert len(read_gcode("%\nG1 X10 F100\nG1 Y10\nM2\n")) == 3


@pytest.mark.parametrize("line", ["G4", "G4 P-1"])
def test_a_dwell_needs_p(line):
    with pytest.raises(InputError, match="G4 needs P") as err:
        read_gcode(f"G1 X10 F100\n{line}\nG1 Y10\n")
    assert ":2" in str(err.value)


def test_a_dwell_with_axis_words_also_moves_when_timed():
    # rs274: DWELL(1) then STRAIGHT_FEED(50, 0, 0); the move was dropped from the timing.
    m = read_program("G1 X10 F100\nG4 P1 X50\n")
    assert m.kind.tolist() == [1, 4, 1] and m.end[-1].tolist() == [50, 0, 0]
    assert read_gcode("G1 X10 F100\nG4 P1 X50\n").points.tolist() == [[0, 0], [10, 0], [50, 0]]


@pytest.mark.parametrize("word", ["X" + "9" * 400, "F" + "9" * 320, "I" + "9" * 310])
def test_a_number_beyond_a_double_is_refused(word):
    with pytest.raises(InputError, match="beyond the range of a double"):
        read_program(f"G2 {word} Y1 J1 F100\n")


@pytest.mark.parametrize("word", ["X1" + "0" * 70, "P1" + "0" * 70])
def test_timed_words_beyond_1e60_are_refused(word):
    with pytest.raises(InputError, match="beyond the magnitude timed"):
        read_program(f"G1 X1 F100\nG2 {word} Y0 I5 J0\n")


def test_arc_turns_are_bounded_when_timed():
    with pytest.raises(InputError, match="more than 1,000,000 turns"):
        read_program("G1 X10 F100\nG2 X0 Y0 I-5 J0 P1000000000\n")


def test_grbl_arc_segments_stay_finite():
    # r < e/2: NaN became a negative count ("negative dimensions"); huge r: tens of millions of chords.
    assert int(arc_segments(np.pi, 1e-9, 0.002)) == 0
    assert int(arc_segments(np.pi, 1e12, 0.002)) == MAX_ARC_SEGMENTS + 1
    assert int(arc_segments(np.pi / 2, 10.0, 0.002)) == 39


@pytest.mark.parametrize("machine", ["grbl", "marlin"])
@pytest.mark.parametrize("program, rc", [
    ("G1 X0 Y0 F100\nG2 X0.000000001 Y0 I0.0000000005 J0\nG1 X20\n", 0),
    ("G1 X0 Y0 F100\nG2 X10 Y0 I5 J1000000000000\nG1 X20\n", 3),
    ("G1 X10 F100\nG2 X0 Y0 I-5 J0 P1000000\nM2\n", 3),
])
def test_time_of_hostile_arcs(tmp_path, machine, program, rc):
    path = tmp_path / "p.nc"
    path.write_text(program)
    start = time.monotonic()
    proc = run_cli("time", path, "--machine", machine)
    assert proc.returncode == rc, proc.stderr
    assert "Traceback" not in proc.stderr and "Warning" not in proc.stderr
    assert time.monotonic() - start < 50
    if rc == 3:
        assert "p.nc:2" in proc.stderr and "16-bit" in proc.stderr


def test_time_from_a_closed_stdin_is_a_usage_error():
    proc = subprocess.run(["bash", "-c", f"{sys.executable} -m toolpath time - --machine grbl <&-"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "standard input" in proc.stderr and "internal" not in proc.stderr


def test_a_mesh_fifo_nobody_writes_to_is_refused_not_waited_on(tmp_path, monkeypatch):
    """The mesh reader read a FIFO with a blocking read: with no writer it waited for ever. It now reads
    through the one bounded reader of option files (toolpath.io.optionfile)."""
    import os
    import time

    from toolpath.io import optionfile
    from toolpath.obstacles import load_obstacles

    fifo = tmp_path / "mesh.stl"
    os.mkfifo(fifo)
    monkeypatch.setattr(optionfile, "IDLE_WAIT", 0.3)
    t0 = time.monotonic()
    with pytest.raises(InputError, match=r"mesh\.stl: nothing to read for --obstacles in 0\.3 s"):
        load_obstacles([str(fifo)])
    assert time.monotonic() - t0 < 5
