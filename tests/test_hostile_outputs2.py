"""Hostile outputs, options and signals, second round (issue 23 re-audit): what the first round missed.

Each case asserts its exit code, a one-line message in a user's words, no traceback or Python wording,
no temporary file left and, on failure, every file of the directory unchanged byte for byte.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, SAMPLES
from tests import test_hostile_output as first_round
from tests.test_hostile_output import _long_run, refused, run, snapshot, temporaries

FAST = ("--closed", "--count", "5")


work = first_round.work     # the same directory: the input, an existing output and report


def make_device(path, minor: int) -> None:
    """A private character device of the memory driver (3 null, 5 zero, 7 full); never /dev itself."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    except (PermissionError, AttributeError):
        pytest.skip("cannot make a device node here (needs root)")


def shell(command: str, cwd) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("TOOLPATH_DEBUG", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run(["bash", "-c", command.replace("toolpath ", f"{sys.executable} -m toolpath ")],
                          cwd=cwd, env=env, capture_output=True, timeout=120, stdin=subprocess.DEVNULL)
    proc.stderr = proc.stderr.decode("utf-8", "replace")
    for words in ("Traceback", "Exception ignored", "internal error", "Errno"):
        assert words not in proc.stderr, proc.stderr
    return proc


# --- output names the kernel would not resolve as realpath does ------------------------------------

@pytest.mark.parametrize("path, words", [("new/.", "directory"), ("new/..", "directory"),
                                         ("nodir/../x.csv", "nodir/.. does not exist"),
                                         ("in.csv/../x.csv", "a part of the path is not a directory")])
def test_dot_names_are_refused_not_normalized(work, path, words):
    """`-o new/.` used to write a file `new`; `nodir/../x.csv` wrote `x.csv` (open() refuses both)."""
    for args in (("-o", path), ("-o", "x.csv", "--report", path)):
        refused(work, "smooth", "in.csv", *FAST, *args, names=words)
    assert not (work / "new").exists() and not (work / "x.csv").exists()


# --- standard output and standard error that fail --------------------------------------------------

@pytest.mark.parametrize("command", [
    "smooth in.csv --closed --count 5", "smooth in.csv --closed --to gcode", "check in.csv",
    "check in.csv --json", "smooth --help", "--version", "time p.nc --machine grbl",
    "time p.nc --machine grbl --json", "smooth in.csv --closed -o x.csv --report -"])
def test_full_standard_output_is_exit_2(work, command):
    """Used to be a traceback, exit 1 (check, time, --help, --version wrote through click unguarded)."""
    make_device(work / "full", 7)
    (work / "p.nc").write_text("G21 G90\nG1 X10 Y0 F600\nG1 X10 Y10\nM2\n")
    before = snapshot(work)
    proc = shell(f"toolpath {command} > full", work)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == "toolpath: error: standard output: cannot write (no space left on the device)\n"
    assert snapshot(work) == before and temporaries(work) == []


@pytest.mark.parametrize("command, code", [
    ("smooth in.csv --count 5 --step 1 -o x.csv", 2),              # the error message is lost, not the code
    ("smooth in.csv --closed --step 1 -o x.csv", 0),               # the info line
    ("smooth sharp.csv --corners ignore --count 5 -o x.csv", 0),   # a warning
    ("smooth sharp.csv --corners error -o x.csv", 4)])
def test_full_standard_error_keeps_the_exit_code(work, command, code):
    """A failing stderr used to turn every message into exit 1."""
    make_device(work / "full", 7)
    (work / "sharp.csv").write_text("x,y\n0,0\n10,0\n0,1\n")
    proc = shell(f"toolpath {command} 2> full", work)
    assert proc.returncode == code
    assert (work / "x.csv").exists() == (code == 0)
    assert temporaries(work) == []


@pytest.mark.parametrize("command", [
    "smooth in.csv --closed --count 200000", "smooth in.csv --closed --count 200000 --to json",
    "smooth in.csv --closed --to gcode", "check in.csv --json", "smooth --help"])
def test_broken_pipe_is_quiet(work, command):
    proc = shell(f"toolpath {command} | head -c 1 > /dev/null; exit ${{PIPESTATUS[0]}}", work)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert temporaries(work) == []


# --- signals ------------------------------------------------------------------------------------------

def _default_signals():
    for sig in signal.Signals:
        if sig not in (signal.SIGKILL, signal.SIGSTOP):
            try:
                signal.signal(sig, signal.SIG_DFL)
            except (OSError, ValueError):
                pass


@pytest.mark.parametrize("sig", [signal.SIGQUIT] + [pytest.param(s, marks=pytest.mark.slow) for s in (
    signal.SIGUSR1, signal.SIGUSR2, signal.SIGALRM, signal.SIGXCPU, signal.SIGPROF)])
def test_every_terminating_signal_removes_temporaries(work, sig):
    """Only SIGINT/SIGTERM/SIGHUP were handled: SIGQUIT (^\\), SIGXCPU (ulimit -t) ... left the
    temporary files behind."""
    before = snapshot(work)
    proc = _long_run(work, _default_signals)
    deadline = time.monotonic() + 120
    while not list(work.glob(".out.csv.*.tmp")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert err.decode().strip().splitlines()[-1] == (f"toolpath: stopped by {signal.Signals(sig).name}; "
                                                     "no output file was written or changed")
    assert temporaries(work) == []
    after = snapshot(work)
    after.pop("spiral.csv")
    assert after == before


# --- option values -------------------------------------------------------------------------------------

def test_huge_rates_are_refused(work):
    """--rate 1e308 overflowed the row count: OverflowError, exit 1 (trajectory and timed keyframes)."""
    (work / "keys.csv").write_text("t,x,y\n0,0,0\n1,1,0\n2,1,1\n3,2,2\n")
    for args in (("in.csv", "--closed", "--to", "trajectory", "--machine", "grbl", "--rate", "1e308"),
                 ("keys.csv", "--time-column", "t", "--rate", "1e308"),
                 ("keys.csv", "--time-column", "t", "--rate", "1e308", "--to", "gcode")):
        refused(work, "smooth", *args, "-o", "o.csv", names="endless rows, more than 50000000")


# --- --preamble and --postamble -------------------------------------------------------------------------

@pytest.mark.parametrize("data, words", [
    (b"(ok)\nG0 X0\x00\n", "pre.nc:2: --preamble: control character 0x00"),
    (b"\x1b[31m\n", "pre.nc:1: --preamble: control character 0x1b"),
    (b"(a)\n%\n", "pre.nc:2: --preamble: a '%' line"),
    (b"G21\nM2\n", "pre.nc:2: --preamble: 'M2' ends the program"),
    (b"G21 (end: M2) M30\n", "pre.nc:1: --preamble: 'G21 (end: M2) M30' ends the program"),
    (b"m02\n", "pre.nc:1: --preamble: 'm02' ends the program")])
def test_preamble_that_would_break_the_program(work, data, words):
    """Were written as given: M2 in the preamble ended the program before the tool path (rs274 ran no
    move, exit 0); '%' and ESC made LinuxCNC refuse the file."""
    (work / "pre.nc").write_bytes(data)
    refused(work, "smooth", "in.csv", "--closed", "--preamble", "pre.nc", "-o", "out.nc", code=3, names=words)


def test_postamble_may_end_the_program_and_comments_are_not_words(work):
    (work / "post.nc").write_bytes(b"M30\n")
    (work / "pre.nc").write_bytes(b"(no M2 here, M30 neither)\n; M2\n")
    proc = run("smooth", "in.csv", "--closed", "--preamble", "pre.nc", "--postamble", "post.nc", "-o", "p.nc",
               cwd=work)
    assert proc.returncode == 0, proc.stderr
    lines = (work / "p.nc").read_text().splitlines()
    assert "(no M2 here, M30 neither)" in lines and "M30" in lines and lines[-1] == "M2"


def test_preamble_line_ends_are_normalized(work):
    """A file saved with CR line ends used to become one line `(a)\\r(b)\\r` in the program."""
    (work / "pre.nc").write_bytes(b"(a)\r(b)\r\n(c)\r\n")
    proc = run("smooth", "in.csv", "--closed", "--preamble", "pre.nc", "-o", "p.nc", cwd=work)
    assert proc.returncode == 0, proc.stderr
    text = (work / "p.nc").read_bytes()
    assert b"\r" not in text and b"\n(a)\n(b)\n(c)\n" in text


def test_preamble_from_a_process_substitution_is_read_once(work):
    proc = shell("toolpath smooth in.csv --closed --preamble <(echo '(from a pipe)') -o p.nc", work)
    assert proc.returncode == 0, proc.stderr
    assert "(from a pipe)" in (work / "p.nc").read_text().splitlines()


def test_preamble_fifo_nobody_writes_and_endless_device(work, monkeypatch):
    """Both used to hang for ever (the FIFO's open, /dev/zero's read)."""
    os.mkfifo(work / "fifo")
    make_device(work / "zero", 5)
    refused(work, "smooth", "in.csv", "--closed", "--preamble", "zero", "-o", "out.nc",
            names="zero: --preamble is larger than 16 MiB")
    from toolpath.errors import UsageError
    from toolpath.io import optionfile
    monkeypatch.setattr(optionfile, "IDLE_WAIT", 0.3)
    t0 = time.monotonic()
    with pytest.raises(UsageError, match="nothing to read for --preamble in 0.3 s"):
        optionfile.read_option_text(str(work / "fifo"), "--preamble")
    assert time.monotonic() - t0 < 5


# --- --machine files ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name, data, words", [
    ("m.toml", "controller = 'generic'\nmax_velocity = 1e308\nmax_acceleration = 1e308\n",
     "m.toml:2: max_velocity = 1e+308 is outside [1e-06, 1e+07] mm/s"),
    ("m.toml", "controller = 'generic'\nmax_velocity = 1e-320\nmax_acceleration = 1\n", "m.toml:2: max_velocity"),
    ("m.toml", "controller = 'grbl'\narc_tolerance = 1e-300\n", "m.toml:2: arc_tolerance = 1e-300 is outside"),
    ("m.toml", "controller = 'linuxcnc'\npath_velocity = 1e-300\n", "m.toml:2: path_velocity"),
    ("m.toml", "controller = 'linuxcnc'\ncycle_time = 1e308\n", "m.toml:2: cycle_time"),
    ("m.toml", "controller = 'linuxcnc'\nmax_feed_override = 1e308\n", "m.toml:2: max_feed_override"),
    ("m.toml", "controller = 'grbl'\nunits = 'inch'\nmax_velocity = 1e307\n", "m.toml:3: max_velocity"),
    ("m.toml", "controller = 'grbl'\n\nmax_velocity = 1" + "0" * 5000 + "\n", "m.toml:3: an integer of thousands"),
    ("g.txt", "$110=1e308\n", "g.txt:1: $110 (X max rate, mm/min) = 1e+308 is outside [6e-05, 6e+08]"),
    ("g.txt", "$12=1e-300\n", "g.txt:1: $12 (arc tolerance, mm)"),
    ("g.txt", "$11=1e308\n", "g.txt:1: $11 (junction deviation, mm)"),
    ("m.ini", "[EMCMOT]\nSERVO_PERIOD=1e-300\n" + "".join(f"[AXIS_{a}]\nMAX_VELOCITY=1\nMAX_ACCELERATION=1\n"
                                                        for a in "XYZ"), "m.ini:2: [EMCMOT] SERVO_PERIOD"),
    ("m.ini", "[AXIS_X]\nMAX_VELOCITY=1e308\nMAX_ACCELERATION=1\n", "m.ini:2: [AXIS_X] MAX_VELOCITY"),
    ("m.ini", "[TRAJ]\nCOORDINATES=\n[JOINT_0]\nMAX_VELOCITY=1\nMAX_ACCELERATION=1\n",
     "m.ini:2: [TRAJ] COORDINATES = '' names none of X, Y, Z"),
    ("m.ini", "[TRAJ]\nCOORDINATES=A B\n[JOINT_0]\nMAX_VELOCITY=1\nMAX_ACCELERATION=1\n", "names none of X"),
])
def test_machine_settings_out_of_any_real_range(work, name, data, words):
    """Used to overflow (RuntimeWarnings, a silent nonsense time, ZeroDivisionError, 'negative dimensions
    are not allowed', IndexError: exit 1)."""
    (work / name).write_text(data)
    (work / "p.nc").write_text("G21 G90\nG1 X10 Y0 F600\nG1 X10 Y10\nM2\n")
    for args in (("smooth", "in.csv", "--closed", "--machine", name, "-o", "o.nc"),
                 ("smooth", "in.csv", "--closed", "--to", "trajectory", "--rate", "10", "--machine", name,
                  "-o", "o.csv"),
                 ("time", "p.nc", "--machine", name)):
        proc = refused(work, *args, code=3, names=words)
        assert "Warning" not in proc.stderr


def test_ini_without_an_x_axis_takes_its_first_axis(work):
    (work / "m.ini").write_text("[TRAJ]\nCOORDINATES=Y\n[JOINT_0]\nMAX_VELOCITY=2\nMAX_ACCELERATION=3\n")
    from toolpath.motion import load_machine
    m = load_machine(str(work / "m.ini"))
    assert m.vmax.tolist() == [2.0, 2.0, 2.0] and m.amax.tolist() == [3.0, 3.0, 3.0]


def test_machine_fifo_nobody_writes_is_refused(work, monkeypatch):
    os.mkfifo(work / "fifo")
    from toolpath.errors import UsageError
    from toolpath.io import optionfile
    from toolpath.motion import load_machine
    monkeypatch.setattr(optionfile, "IDLE_WAIT", 0.3)
    with pytest.raises(UsageError, match="nothing to read for --machine"):
        load_machine(str(work / "fifo"))


def test_factory_profiles_lie_in_the_ranges():
    """The ranges refuse typos, not machines: every factory setting is inside them."""
    from toolpath.motion.machine import FACTORY
    from toolpath.motion.machine_values import RANGES
    for machine in FACTORY.values():
        for field, (lo, hi) in RANGES.items():
            value = getattr(machine, field)
            if value is None:
                continue
            for v in (value.tolist() if hasattr(value, "tolist") else [value]):
                assert lo <= v <= hi or (v == 0 and lo == 0), (machine.name, field, v)


def test_samples_profiles_still_load():
    from toolpath.motion import load_machine
    for path in SAMPLES.parent.glob("samples/*.toml"):
        load_machine(str(path))
