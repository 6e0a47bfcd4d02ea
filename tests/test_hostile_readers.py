"""Hostile input to the readers (issue 23): read once from any stream, bounded, strict, named errors.

Expected values are computed here independently: tables by splitting lines with plain Python, arcs
from the canonical commands of LinuxCNC's own interpreter (rs274), never by the readers' code.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from tests.gcode_util import STRICT_INI, densify, max_distance, need_rs274, rs274
from toolpath.errors import InputError
from toolpath.io.gcodein import read_gcode
from toolpath.io.jsonin import read_json
from toolpath.io.table import read_table

ROOT = Path(__file__).resolve().parent.parent
# Reads INPUT with the library in a fresh process (so that a hang is a timeout, not a stuck test).
READ = ("import sys, numpy as np\n"
        "from toolpath.errors import ToolpathError\n"
        "from toolpath.io import read_waypoints\n"
        "try:\n"
        "    wp = read_waypoints(sys.argv[1])\n"
        "except ToolpathError as e:\n"
        "    print(e, file=sys.stderr); sys.exit(e.exit_code)\n"
        "np.savez(sys.argv[2], points=wp.points, lines=wp.lines)\n")


def hostile_table(rows: int, seed: int, crlf: bool = False) -> str:
    """A CSV of ``rows`` rows with blank lines, comments (some indented), white-space-only lines and
    trailing comments scattered through it: several of the reader's blocks long."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(-500, 500, (rows, 2)).round(6)
    out = ["# a hostile table", "x,y"]
    gaps = ["", "# note", "   # indented note", "\t", "  ", " \t # both"]
    for x, y in P.tolist():
        if rng.random() < 0.02:
            out.append(gaps[rng.integers(len(gaps))])
        out.append(f"{x!r},{y!r}" + ("  # trailing" if rng.random() < 0.01 else ""))
    return ("\r\n" if crlf else "\n").join(out) + "\n"


def expected_table(text: str):
    """Points and 1-based lines of a table, by plain string handling (not the reader's)."""
    points, lines = [], []
    for number, line in enumerate(text.replace("\r\n", "\n").split("\n"), start=1):
        body = line.split("#", 1)[0].strip()
        if not body or body == "x,y":
            continue
        points.append([float(f) for f in body.split(",")])
        lines.append(number)
    return np.array(points), np.array(lines)


def read_in_subprocess(arg: str, tmp_path: Path, shell_prefix: str | None = None, timeout=120):
    out = tmp_path / "read.npz"
    script = tmp_path / "read.py"
    script.write_text(READ)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if shell_prefix is None:
        cmd = [sys.executable, str(script), arg, str(out)]
    else:                                   # bash, for <(...) and pipes
        cmd = ["bash", "-c", f"{shell_prefix} '{sys.executable}' '{script}' {arg} '{out}'"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    assert "Traceback" not in proc.stderr, proc.stderr
    data = np.load(out) if proc.returncode == 0 else None
    return proc, data


# --- 1. read once: pipes, FIFOs, <(...) -----------------------------------------------------------

@pytest.fixture(scope="module")
def big_table(tmp_path_factory):
    path = tmp_path_factory.mktemp("tables") / "big.csv"
    text = hostile_table(120_000, seed=23)
    path.write_text(text)
    assert path.stat().st_size > 2.5 * (1 << 20)         # three of the reader's 1 MiB blocks at least
    return path, text


def test_big_regular_file_rows_and_lines(big_table, tmp_path):
    path, text = big_table
    proc, data = read_in_subprocess(str(path), tmp_path)
    assert proc.returncode == 0, proc.stderr
    P, lines = expected_table(text)
    assert np.array_equal(data["points"], P)
    assert np.array_equal(data["lines"], lines)


def test_big_table_through_a_named_fifo(big_table, tmp_path):
    path, text = big_table
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)

    def writer():
        with open(fifo, "w") as fh:                       # blocks until the reader opens it
            for k in range(0, len(text), 65536):
                fh.write(text[k:k + 65536])

    threading.Thread(target=writer, daemon=True).start()
    proc, data = read_in_subprocess(str(fifo), tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    P, lines = expected_table(text)
    assert np.array_equal(data["points"], P) and np.array_equal(data["lines"], lines)


@pytest.mark.parametrize("how", ["substitution", "stdin"])
def test_big_table_through_bash(big_table, tmp_path, how):
    path, text = big_table
    if how == "substitution":
        proc, data = read_in_subprocess(f"<(cat '{path}')", tmp_path, shell_prefix="")
    else:
        proc, data = read_in_subprocess("-", tmp_path, shell_prefix=f"cat '{path}' |")
    assert proc.returncode == 0, proc.stderr
    P, lines = expected_table(text)
    assert np.array_equal(data["points"], P) and np.array_equal(data["lines"], lines)


def test_small_table_through_substitution_is_not_empty(tmp_path):
    src = tmp_path / "small.csv"
    src.write_text("0,0\n1,0\n1,1\n")
    proc, data = read_in_subprocess(f"<(cat '{src}')", tmp_path, shell_prefix="")
    assert proc.returncode == 0, proc.stderr
    assert data["points"].tolist() == [[0, 0], [1, 0], [1, 1]]


@pytest.mark.parametrize("name, text, reader", [
    ("prog.nc", "G21 G90\nG0 X0 Y0\nG1 X10 Y0 F100\nG3 X10 Y10 I0 J5\nG1 X0 Y10\nM2\n", read_gcode),
    ("pts.json", '{"waypoints": [[0, 0],\n [1, 2], [3, 1]]}', read_json),
])
def test_gcode_and_json_through_a_substitution(tmp_path, name, text, reader):
    """No extension on /dev/fd/N: the format comes from the content, read from the one stream."""
    src = tmp_path / name
    src.write_text(text)
    proc, data = read_in_subprocess(f"<(cat '{src}')", tmp_path, shell_prefix="")
    assert proc.returncode == 0, proc.stderr
    wp = reader(text, name)
    assert np.array_equal(data["points"], wp.points) and np.array_equal(data["lines"], wp.lines)


def test_crlf_split_across_blocks(tmp_path):
    text = hostile_table(90_000, seed=5, crlf=True)
    src = tmp_path / "crlf.csv"
    src.write_bytes(text.encode())
    proc, data = read_in_subprocess(str(src), tmp_path)
    assert proc.returncode == 0, proc.stderr
    P, lines = expected_table(text)
    assert np.array_equal(data["points"], P) and np.array_equal(data["lines"], lines)


# --- 1. bounded: binary, endless lines, named lines deep in a file --------------------------------

@pytest.mark.parametrize("device, needle", [("/dev/zero", "NUL byte"), ("/dev/urandom", "")])
def test_devices_end_quickly(device, needle, tmp_path):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    proc = run_cli("smooth", device, "-o", tmp_path / "o.csv", timeout=60)
    assert proc.returncode == 3 and f"{device}:" in proc.stderr and needle in proc.stderr, proc.stderr
    assert not (tmp_path / "o.csv").exists()


def _limit_memory():
    import resource
    resource.setrlimit(resource.RLIMIT_DATA, (1 << 30, 1 << 30))     # 1 GiB of heap


def test_endless_line_from_a_pipe_in_bounded_memory(tmp_path):
    """An endless line ("1,1,1,..." with no newline, from yes | tr): refused at 1 MiB, under 1 GiB."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = f"yes 1, | tr -d '\\n' | '{sys.executable}' -m toolpath smooth - -o '{tmp_path / 'o.csv'}'"
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, env=env, timeout=60,
                          preexec_fn=_limit_memory)
    assert proc.returncode == 3, proc.stderr
    assert "<stdin>:1: line longer than 1,048,576 characters" in proc.stderr, proc.stderr


def test_endless_json_from_a_pipe_is_capped(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = (f"(echo '['; yes '[1, 1],') | '{sys.executable}' -m toolpath smooth - --input-format json "
           f"-o '{tmp_path / 'o.csv'}'")
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, env=env, timeout=120,
                          preexec_fn=_limit_memory)
    assert proc.returncode == 3 and "<stdin>: JSON input larger than 32 MiB" in proc.stderr, proc.stderr


@pytest.mark.parametrize("bad, needle", [(b"\x00", "NUL byte"), (b"\xff", "not UTF-8 text (byte 0xff)"),
                                         (b"1,2,3", "ragged row: 3 fields"), (b"1,4O", "'4O'"),
                                         (b"1,1_0", "'1_0'")])
def test_bad_row_deep_in_a_big_file_is_named(tmp_path, bad, needle):
    rows = [b"x,y"] + [b"%d,%d" % (k, k % 7) for k in range(150_000)]
    rows[100_000] = b"5," + bad if bad in (b"\x00", b"\xff") else bad
    src = tmp_path / "deep.csv"
    src.write_bytes(b"\n".join(rows) + b"\n")
    proc, _ = read_in_subprocess(str(src), tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert "deep.csv:100001:" in proc.stderr and needle in proc.stderr, proc.stderr
    for numpy_words in ("float64", "usecols", "at row", "could not convert"):
        assert numpy_words not in proc.stderr, proc.stderr


def test_width_change_at_a_later_block_is_a_ragged_row(tmp_path):
    rows = ["%d,%d" % (k, k) for k in range(100_000)] + ["%d,%d,1" % (k, k) for k in range(100_000)]
    src = tmp_path / "widen.csv"
    src.write_text("\n".join(rows) + "\n")
    proc, _ = read_in_subprocess(str(src), tmp_path)
    assert proc.returncode == 3 and "widen.csv:100001: ragged row: 3 fields" in proc.stderr, proc.stderr


def test_indented_comments_and_blank_lines_with_a_delimiter():
    wp = read_table("x,y\n0,0\n   # indented\n \t \n1,2\n\u00a0\n2,0\n", "t.csv")
    assert wp.points.tolist() == [[0, 0], [1, 2], [2, 0]] and wp.lines.tolist() == [2, 5, 7]


# --- 2. a header only when no field is a number --------------------------------------------------

@pytest.mark.parametrize("text, column, field", [("0,1O\n1,2\n2,0\n", 2, "'1O'"),
                                                ("x,1\n1,2\n2,0\n", 1, "'x'"),
                                                ("1 2 z\n1 2 3\n", 3, "'z'")])
def test_mixed_first_row_is_refused(text, column, field):
    with pytest.raises(InputError) as err:
        read_table(text, "m.csv")
    assert err.value.line == 1 and err.value.column == column and field in err.value.message


def test_header_rows_still_read():
    assert read_table("x,y\n0,1\n2,3\n", "h.csv").points.tolist() == [[0, 1], [2, 3]]
    wp = read_table(",x,y\n0,1.5,2\n1,3,4\n", "pandas.csv")          # pandas' unnamed index column
    assert wp.points.tolist() == [[1.5, 2], [3, 4]] and wp.lines.tolist() == [2, 3]


def test_mixed_first_row_from_the_command_line(tmp_path):
    src = tmp_path / "typo.csv"
    src.write_text("0,1O\n1,2\n2,0\n3,3\n")
    proc = run_cli("smooth", src, "-o", tmp_path / "o.csv")
    assert proc.returncode == 3 and f"{src}:1:2:" in proc.stderr and "1O" in proc.stderr


# --- 3. JSON ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, line, needle", [
    ("[[0, 0],\n [" + "1" * 5000 + ", 2]]", 2, "beyond ±1.8e308"),
    ("[[0, 0],\n [1e400, 2]]", 2, "beyond ±1.8e308"),
    ("[[0, 0],\n\n [1, -1e999]]", 3, "coordinate 2 is infinite"),
    ('{"waypoints": [[0, 0],\n [1, Infinity]]}', 2, "infinite"),
    ("[[0, 0],\n [1, NaN]]", 2, "NaN"),
    ("[[0, 0],\n [1, " + "[" * 500 + "]" * 500 + "]]", 2, "a list, not a number"),
    ("[[0, 0],\n" + "[" * 100_000 + "]" * 100_000 + "]", 2, "nested too deeply"),
    ("[[0, 0], [1, true]]", 1, "true, not a number"),
    ('[[0, 0], [1, "2"]]', 1, '"2", not a number'),
])
def test_hostile_json(text, line, needle):
    with pytest.raises(InputError) as err:
        wp = read_json(text, "h.json")
        from toolpath.waypoints import check_values
        check_values(wp)
    assert err.value.source == "h.json" and err.value.line == line and needle in err.value.message, \
        str(err.value)


def test_json_numbers_and_ints_read_exactly():
    wp = read_json("[[0, 1], [2.5, -3e2], [12345678901234567890, 1e-320]]", "n.json")
    assert wp.points.tolist() == [[0, 1], [2.5, -300], [1.2345678901234567e19, 1e-320]]


def test_huge_json_int_from_the_command_line(tmp_path):
    src = tmp_path / "big_int.json"
    src.write_text("[[0, 0], [1, 1],\n [" + "9" * 5000 + ", 0]]")
    proc = run_cli("smooth", src, "-o", tmp_path / "o.csv")
    assert proc.returncode == 3 and f"{src}:2:" in proc.stderr and "beyond" in proc.stderr


# --- 4. G-code as strict as LinuxCNC, with rs274 as the oracle ------------------------------------

def rs274_verdict(text: str, tmp_path: Path) -> tuple[bool, str]:
    exe = need_rs274()
    program = tmp_path / "verdict.ngc"
    program.write_text(text)
    ini = tmp_path / "strict.ini"
    ini.write_text(STRICT_INI)
    proc = subprocess.run([exe, "-i", str(ini), "-g", str(program)], capture_output=True, text=True,
                          timeout=60, input="")
    noise = [ln for ln in proc.stderr.splitlines() if ln.strip() and ln.strip() != "executing"]
    return proc.returncode == 0 and not noise, "\n".join(noise)


def rs274_path(calls, step: float = 0.01) -> np.ndarray:
    """Dense feed path from rs274's canonical calls, and the largest arc radius.
    ARC_FEED(e1, e2, c1, c2, rotation, e3, ...):
    |rotation| turns counting the first (a full circle when start = end), radius and Z linear."""
    pos, out, rmax = None, [], 0.0
    for name, a in calls:
        if name == "STRAIGHT_TRAVERSE":
            pos = np.array([float(v) for v in a[:3]])
        elif name == "STRAIGHT_FEED":
            end = np.array([float(v) for v in a[:3]])
            out.append(np.linspace(pos, end, 50))
            pos = end
        elif name == "ARC_FEED":
            e1, e2, c1, c2 = (float(v) for v in a[:4])
            rot, e3 = int(a[4]), float(a[5])
            a0 = math.atan2(pos[1] - c2, pos[0] - c1)
            a1 = math.atan2(e2 - c2, e1 - c1)
            base = (a1 - a0) % (2 * math.pi) if rot > 0 else (a0 - a1) % (2 * math.pi)
            base = base or 2 * math.pi
            sweep = math.copysign(base + 2 * math.pi * (abs(rot) - 1), rot)
            r0, r1 = math.hypot(pos[0] - c1, pos[1] - c2), math.hypot(e1 - c1, e2 - c2)
            rmax = max(rmax, r0, r1)
            t = np.linspace(0, 1, max(50, int(abs(sweep) * max(r0, r1) / step)))
            r, ang = r0 + (r1 - r0) * t, a0 + sweep * t
            out.append(np.column_stack([c1 + r * np.cos(ang), c2 + r * np.sin(ang),
                                        pos[2] + (e3 - pos[2]) * t]))
            pos = np.array([e1, e2, e3])
    return np.concatenate(out), rmax


def polyline_length(P: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


ACCEPTED = {
    "arcs-and-turns": """G21 G90 G17 F100
G0 X10 Y0 Z0
G3 X-10 Y0 I-10 J0
G2 X-5 Y-5 I5 J0
G1 X0 Y-5
G3 X0 Y-5 I0 J2 P2
G2 X4 Y-5 Z-1 I2 J0 P3
M2
""",
    "absolute-centres-incremental-moves": """G21 G90 G17 F100
G0 X0 Y0 Z-1
G90.1
G3 X4 Y0 I2 J0
G2 X8 Y0 I6 J0.0005
G91.1 G91
G1 X1 Y1
G3 X2 Y0 I1 J0
G90
G3 X20 Y1 I4.5 J0
M2
""",
    "spiral-within-tolerance": """G21 G90 G17 F100
G0 X10 Y0 Z0
G3 X-10.0009 Y0 I-10 J0
G3 X10 Y0 I10.0009 J0
G2 X2010.08 Y0 I1000 J0
G2 X10 Y0 I-1000.08 J0
M2
""",
    "full-circle-helix": """G21 G90 G17
G0 X5 Y0 Z0
G1 Z-0.5 F50
G2 X5 Y0 Z-2.5 I-5 J0 P4 F200
G1 X6 Y0
M30
""",
}


@pytest.mark.parametrize("name", sorted(ACCEPTED))
def test_accepted_programs_run_as_rs274_runs_them(name, tmp_path):
    need_rs274()
    text = ACCEPTED[name]
    wp = read_gcode(text, f"{name}.ngc")
    program = tmp_path / f"{name}.ngc"
    program.write_text(text)
    path, radius = rs274_path(rs274(program, tmp_path))
    path = path[np.flatnonzero(np.abs(np.diff(path[:, :2], axis=0)).sum(1) > 0)[0]:]  # from the plunge's end
    ours = wp.points if wp.points.shape[1] == 3 else np.column_stack([wp.points, np.zeros(len(wp))])
    # rs274 prints 4 decimals (centres, ends): its path is within 2e-4 of the exact one, and so of the
    # reader's vertices; the reader's chords (5.6° each) leave an arc by r (1 - cos 2.8125°); ours densified,
    # so that the nearest vertex finds the nearest segment.
    assert max_distance(ours, path) <= 2e-4
    assert max_distance(path, densify(ours, 0.01)) <= (1 - math.cos(math.pi / 64)) * radius + 2e-4
    # Turns are not points: the lengths agree (a chord is shorter than its arc by < 0.04 %).
    assert polyline_length(ours) == pytest.approx(polyline_length(path), rel=1e-3)


REFUSED = [
    ("G3 X-10.3 Y0 I-10 J0", "differs from its start radius", True),
    ("G3 X9.5 Y0.5011 I-0.5 J0", "differs from its start radius", True),         # > 0.001 and > 0.1 %
    ("G3 X-1989.8 Y0 I-1000 J0", "differs from its start radius", True),         # 0.2 > 100 x 0.001
    ("G3 X-10 Y0", "no centre (I, J)", True),
    ("G3 X-10 Y0 I0 J0", "zero-radius", True),
    ("G3 X-10 Y0 J0", "zero-radius", True),
    ("G90.1 G3 X-10 Y0 I0", "J word missing", True),
    ("G3 X-10 Y0 I-10 P0", "P0", True),
    ("G3 X-10 Y0 I-10 P1.5", "P1.5", True),
    ("G3 X-10 Y0 I-10 K1", "K is not used", True),
    ("G1 X11 I1", "the word I with no G-code", True),
    ("G1 X11 P3", "the word P with no G-code", True),
    ("G1 X11 L2", "the word L with no G-code", True),
    ("G1 X11 H1", "the word H with no G-code", True),
    ("G1 X11 D1", "the word D with no G-code", True),
    ("G1 X11 (" + "c" * 250 + ")", "longer than 252", True),
    ("G3 X-10 Y0 I-10 J0\nI-10", "without end point words", False),              # rs274: a full circle
    ("M98 P100", "M98", True),
    ("O100 call", "O-word", True),
]


@pytest.mark.parametrize("body, needle, linuxcnc_refuses", REFUSED, ids=[r[1][:20] for r in REFUSED])
def test_refused_programs_name_the_line(body, needle, linuxcnc_refuses, tmp_path):
    text = "G21 G90 G17\nG0 X0 Y0\nG1 X10 Y0 F100\n" + body + "\nM2\n"
    bad_line = 3 + len(body.splitlines())
    with pytest.raises(InputError) as err:
        read_gcode(text, "bad.ngc")
    assert err.value.line == bad_line and needle in err.value.message, str(err.value)
    if linuxcnc_refuses and os.path.exists("/usr/bin/rs274"):
        ok, why = rs274_verdict(text, tmp_path)
        assert not ok, f"rs274 accepts what the reader refuses: {body!r}"


def test_feed_moves_need_a_feed_rate(tmp_path):
    text = "G21 G90\nG0 X0 Y0\nG1 X10 Y0\nG1 X10 Y10\nM2\n"
    with pytest.raises(InputError) as err:
        read_gcode(text, "nofeed.ngc")
    assert err.value.line == 3 and "feed rate" in err.value.message
    if os.path.exists("/usr/bin/rs274"):
        assert not rs274_verdict(text, tmp_path)[0]


def test_random_arcs_accepted_exactly_when_rs274_accepts(tmp_path):
    """Arcs whose end radius is off by 1e-5 .. 3 (radius 0.3 .. 3000): the reader's verdict is rs274's
    (strict INI) wherever the mismatch is not within 1e-6 of a threshold."""
    need_rs274()
    rng = np.random.default_rng(2026)
    checked = agreed_refusals = 0
    for k in range(40):
        r0 = float(np.exp(rng.uniform(np.log(0.3), np.log(3000))))
        err = float(np.exp(rng.uniform(np.log(1e-5), np.log(3)))) * rng.choice([-1, 1])
        a1 = rng.uniform(0.3, 6.0)
        start = np.array([r0, 0.0])
        end = (r0 + err) * np.array([math.cos(a1), math.sin(a1)])
        text = (f"G21 G90 G17 F100\nG0 X{start[0]:.6f} Y0\n"
                f"G3 X{end[0]:.6f} Y{end[1]:.6f} I{-start[0]:.6f} J0\nM2\n")
        # The radii as printed (the reader and rs274 both see these decimals).
        ps = float(f"{start[0]:.6f}")
        e = np.array([float(f"{end[0]:.6f}"), float(f"{end[1]:.6f}")])
        d = abs(math.hypot(*e) - ps)
        rel = d / max(ps, math.hypot(*e))
        if min(abs(d - 0.001), abs(d - 0.1), abs(rel - 0.001) * ps) < 1e-6:
            continue
        try:
            read_gcode(text, "arc.ngc")
            ours = True
        except InputError as exc:
            assert exc.line == 3, str(exc)
            ours = False
        theirs, why = rs274_verdict(text, tmp_path)
        assert ours == theirs, (text, why)
        checked += 1
        agreed_refusals += not ours
    assert checked >= 35 and 5 <= agreed_refusals <= checked - 5      # both verdicts well represented
