"""Hostile output paths (issue 23): refused before any work, all outputs or none, no temporary file left.

Every refusal is checked for: its exit code, a message naming the file, a clean stdout, no temporary file
in the directory, every existing file unchanged byte for byte, symlinks still symlinks, the input intact.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, SAMPLES

CONTOUR = SAMPLES / "contour.csv"
FAST = ("--closed", "--count", "5")


def run(*args, cwd, stdin=None, preexec_fn=None, timeout=300):
    env = dict(os.environ)
    env.pop("TOOLPATH_DEBUG", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-m", "toolpath", *map(str, args)], cwd=cwd, env=env,
                          stdin=stdin if stdin is not None else subprocess.DEVNULL,
                          capture_output=True, timeout=timeout, preexec_fn=preexec_fn)
    proc.stdout = proc.stdout.decode("utf-8", "replace")
    proc.stderr = proc.stderr.decode("utf-8", "replace")
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "internal error" not in proc.stderr, proc.stderr
    return proc


def snapshot(directory: Path) -> dict:
    """Every entry of ``directory`` (recursively): a link's target, a file's bytes, or its kind."""
    state = {}
    for p in sorted(directory.rglob("*")):
        st = os.lstat(p)
        if stat.S_ISLNK(st.st_mode):
            state[str(p.relative_to(directory))] = ("link", os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            state[str(p.relative_to(directory))] = ("file", p.read_bytes(), stat.S_IMODE(st.st_mode))
        else:
            state[str(p.relative_to(directory))] = ("other", stat.S_IFMT(st.st_mode))
    return state


def temporaries(directory: Path) -> list[str]:
    return [p.name for p in directory.rglob("*.tmp")]


@pytest.fixture
def work(tmp_path):
    shutil.copy(CONTOUR, tmp_path / "in.csv")
    (tmp_path / "out.csv").write_text("existing output\n")
    (tmp_path / "r.json").write_text('{"existing": "report"}\n')
    return tmp_path


def refused(work, *args, code=2, names, stdin=None, preexec_fn=None):
    """Run; assert the refusal and that nothing in ``work`` changed."""
    before = snapshot(work)
    proc = run(*args, cwd=work, stdin=stdin, preexec_fn=preexec_fn)
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert names in proc.stderr, proc.stderr
    assert proc.stderr.startswith("toolpath: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stdout == ""
    assert snapshot(work) == before
    assert temporaries(work) == []
    return proc


# --- the input is never replaced ---------------------------------------------------------------

def test_output_is_the_input(work):
    proc = refused(work, "smooth", "in.csv", *FAST, "-o", "in.csv", names="in.csv")
    assert "input" in proc.stderr


def test_output_is_the_input_through_a_symlink_a_hard_link_and_another_spelling(work):
    os.symlink("in.csv", work / "link.csv")
    os.link(work / "in.csv", work / "hard.csv")
    (work / "sub").mkdir()
    refused(work, "smooth", "in.csv", *FAST, "-o", "link.csv", names="link.csv")
    refused(work, "smooth", "in.csv", *FAST, "-o", "hard.csv", names="hard.csv")
    refused(work, "smooth", "in.csv", *FAST, "-o", "sub/../in.csv", names="sub/../in.csv")
    refused(work, "smooth", "in.csv", *FAST, "--report", "./in.csv", "-o", "x.csv", names="./in.csv")


def test_output_is_the_file_on_standard_input(work):
    with open(work / "in.csv", "rb") as fh:
        refused(work, "smooth", "-", *FAST, "-o", "in.csv", names="in.csv", stdin=fh)


def test_output_is_a_preamble_or_an_obstacle_mesh(work):
    (work / "pre.nc").write_text("(hello)\n")
    refused(work, "smooth", "in.csv", "--closed", "--preamble", "pre.nc", "-o", "pre.nc", names="pre.nc")
    shutil.copy(SAMPLES / "ompl_slot2d.stl", work / "walls.stl")
    refused(work, "smooth", "in.csv", "--closed", "--obstacles", "walls.stl", "--clearance", "1",
            "--to", "csv", "-o", "walls.stl", names="walls.stl")


# --- two outputs, one file -----------------------------------------------------------------------

def test_report_is_the_output(work):
    proc = refused(work, "smooth", "in.csv", *FAST, "-o", "out.csv", "--report", "out.csv", names="out.csv")
    assert "--report" in proc.stderr and "-o" in proc.stderr
    os.symlink("out.csv", work / "alias.json")
    refused(work, "smooth", "in.csv", *FAST, "-o", "out.csv", "--report", "alias.json", names="alias.json")
    os.link(work / "out.csv", work / "hard.json")
    refused(work, "smooth", "in.csv", *FAST, "-o", "out.csv", "--report", "hard.json", names="hard.json")
    # Both new: the same name twice is refused too (nothing exists to compare inodes with).
    refused(work, "smooth", "in.csv", *FAST, "-o", "new.csv", "--report", "./new.csv", names="new.csv")


def test_report_on_stdout_with_the_curve_on_stdout(work):
    refused(work, "smooth", "in.csv", *FAST, "--report", "-", names="--report -")
    refused(work, "smooth", "in.csv", *FAST, "-o", "-", "--report", "-", names="--report -")


def test_stdout_redirected_to_an_output_or_the_input(work):
    for args, name in ((("-o", "out.csv", "--report", "-"), "out.csv"),
                       (("--report", "r.json"), "r.json")):
        with open(work / name, "ab") as fh:               # `>> FILE`: the file keeps its bytes
            refused(work, "smooth", "in.csv", *FAST, *args, names=name, stdin=None,
                    preexec_fn=lambda fd=fh.fileno(): os.dup2(fd, 1))
    with open(work / "in.csv", "ab") as fh:
        refused(work, "smooth", "in.csv", *FAST, names="redirected to the input in.csv",
                preexec_fn=lambda fd=fh.fileno(): os.dup2(fd, 1))


def test_report_on_stdout_with_the_curve_in_a_file(work):
    proc = run("smooth", "in.csv", *FAST, "-o", "new.csv", "--report", "-", cwd=work)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)                     # stdout is the report alone
    assert report["certified"] is True and report["samples"] == 5
    assert (work / "new.csv").read_text().count("\n") == 6


# --- what a path may not be ----------------------------------------------------------------------

@pytest.mark.parametrize("path, words", [
    ("", "empty"),
    ("newdir/", "newdir/"),
    ("out.csv/", "out.csv/"),
    (".", "directory"),
    ("sub", "directory"),
    ("nodir/x.csv", "nodir"),
    ("in.csv/x.csv", "in.csv/x.csv"),
    ("loop", "symbolic links"),
    ("a" * 300 + ".csv", "too long"),
    ("null", "null: is not a regular file"),
    ("fifo", "fifo: is not a regular file"),
])
def test_paths_refused(work, path, words):
    (work / "sub").mkdir()
    os.symlink("loop", work / "loop")
    os.mkfifo(work / "fifo")
    if path == "null":
        make_null_device(work / "null")
    for option in ("-o", "--report"):
        args = ["-o", "x.csv", "--report", path] if option == "--report" else ["-o", path]
        refused(work, "smooth", "in.csv", *FAST, *args, names=words)


def make_null_device(path: Path) -> None:
    """A private node of the null device (1, 3). Never /dev/null itself: code with the bug this tests
    for, run as root, replaces the device node with a regular file, for every process on the machine."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except (PermissionError, AttributeError):
        pytest.skip("cannot make a device node here (needs root)")


def test_read_only_file_refused(work):
    (work / "out.csv").chmod(0o444)
    refused(work, "smooth", "in.csv", *FAST, "-o", "out.csv", names="out.csv: is read-only")


def test_a_failing_report_leaves_the_output_untouched(work):
    """Issue 23: the run used to exit 2 after renaming -o into place."""
    refused(work, "smooth", "in.csv", *FAST, "-o", "out.csv", "--report", "nodir/r.json",
            names="nodir/r.json")
    refused(work, "smooth", "in.csv", *FAST, "-o", "nodir/out.csv", "--report", "r.json",
            names="nodir/out.csv")


@pytest.mark.parametrize("fmt", ["csv", "gcode", "bezier"])
def test_a_run_failing_late_changes_no_file(work, fmt):
    """Exit 4 after all the reading and certifying: -o and --report both stay as they were."""
    (work / "sharp.csv").write_text("x,y\n0,0\n10,0\n0,1\n")
    refused(work, "smooth", "sharp.csv", "--corners", "error", "--to", fmt, "-o", "out.csv",
            "--report", "r.json", code=4, names="60")


def test_a_full_disk_while_writing_is_exit_2_and_leaves_nothing(work):
    """Writes beyond RLIMIT_FSIZE fail with EFBIG (Python ignores SIGXFSZ): like a full disk."""
    import resource

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))
    proc = refused(work, "smooth", "in.csv", "--closed", "--count", "500", "-o", "out.csv",
                   names="out.csv: cannot write", preexec_fn=small_files)
    assert "large" in proc.stderr


# --- what is written, and where -----------------------------------------------------------------

def test_writes_through_a_symlink(work):
    expected = run("smooth", "in.csv", *FAST, cwd=work).stdout
    assert expected.startswith("x,y\n")
    (work / "real").mkdir()
    (work / "real" / "target.csv").write_text("old\n")
    os.symlink("real/target.csv", work / "link.csv")
    os.symlink("real/dangling.csv", work / "dangling.csv")
    for name in ("link.csv", "dangling.csv"):
        proc = run("smooth", "in.csv", *FAST, "-o", name, cwd=work)
        assert proc.returncode == 0 and proc.stdout == "", proc.stderr
        assert (work / name).is_symlink()
    assert (work / "real" / "target.csv").read_text() == expected
    assert (work / "real" / "dangling.csv").read_text() == expected
    assert temporaries(work) == []


def test_both_outputs_written_and_mode_kept(work):
    (work / "out.csv").chmod(0o640)
    proc = run("smooth", "in.csv", *FAST, "-o", "out.csv", "--report", "r.json", cwd=work)
    assert proc.returncode == 0 and proc.stdout == "", proc.stderr
    assert (work / "out.csv").read_text() == run("smooth", "in.csv", *FAST, cwd=work).stdout
    assert json.loads((work / "r.json").read_text())["samples"] == 5
    assert stat.S_IMODE(os.stat(work / "out.csv").st_mode) == 0o640
    assert (work / "in.csv").read_bytes() == CONTOUR.read_bytes()
    assert temporaries(work) == []


@pytest.mark.parametrize("name", ["pic.png", "pic.PDF", "pic.jpg", "walls.stl"])
def test_smooth_refuses_formats_it_does_not_write(work, name):
    proc = refused(work, "smooth", "in.csv", *FAST, "-o", name, names=name)
    assert ("toolpath plot" in proc.stderr) if name.startswith("pic") else ("--to" in proc.stderr)
    assert not (work / name).exists()


def test_to_overrides_the_extension(work):
    proc = run("smooth", "in.csv", *FAST, "--to", "csv", "-o", "pic.png", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert (work / "pic.png").read_text().startswith("x,y\n")


def test_timed_keyframes_go_through_the_same_checks(work):
    (work / "keys.csv").write_text("t,x,y\n0,0,0\n1,1,0\n2,1,1\n3,2,2\n")
    refused(work, "smooth", "keys.csv", "--time-column", "t", "-o", "keys.csv", names="keys.csv")
    refused(work, "smooth", "keys.csv", "--time-column", "t", "-o", "out.csv", "--report", "r.json",
            names="--report")
    proc = run("smooth", "keys.csv", "--time-column", "t", "-o", "out.csv", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert (work / "out.csv").read_text().splitlines()[:2] == ["t,x,y", "0.0,0.0,0.0"]


# --- text options and standard streams ---------------------------------------------------------

@pytest.mark.parametrize("option", ["--preamble", "--postamble"])
def test_latin1_preamble_is_bad_input_naming_file_and_line(work, option):
    (work / "extra.nc").write_bytes(b"(ok)\n(caf\xe9)\n")
    refused(work, "smooth", "in.csv", "--closed", option, "extra.nc", "-o", "out.nc",
            code=3, names="extra.nc:2")
    assert not (work / "out.nc").exists()


@pytest.mark.parametrize("command", [("smooth", "-", *FAST, "-o", "x.csv"), ("check", "-"),
                                     ("plot", "-", "-o", "x.png")])
def test_closed_stdin_with_input_from_stdin(work, command):
    refused(work, *command, names="INPUT -: standard input is closed", preexec_fn=lambda: os.close(0))


def test_closed_stdout(work):
    # The curve bound for standard output: refused; bound for a file: written as usual.
    proc = run("smooth", "in.csv", *FAST, cwd=work, preexec_fn=lambda: os.close(1))
    assert proc.returncode == 2 and "standard output is closed" in proc.stderr, proc.stderr
    proc = run("smooth", "in.csv", *FAST, "-o", "new.csv", cwd=work, preexec_fn=lambda: os.close(1))
    assert proc.returncode == 0, proc.stderr
    assert (work / "new.csv").read_text().startswith("x,y\n")
    assert temporaries(work) == []


# --- plot ----------------------------------------------------------------------------------------

def test_plot_outputs_checked_like_smooth(work):
    pytest.importorskip("matplotlib")
    refused(work, "plot", "in.csv", "--closed", "-o", "in.csv", "--to", "png", names="in.csv")
    os.mkfifo(work / "fifo")
    refused(work, "plot", "in.csv", "--closed", "-o", "fifo", "--to", "png", names="fifo")
    refused(work, "plot", "in.csv", "--closed", "-o", "nodir/p.png", names="nodir")


def test_plot_title_and_file_name_are_text_not_mathtext(work):
    pytest.importorskip("matplotlib")
    title = r"cost $\frac{a$ ^_"
    proc = run("plot", "in.csv", "--closed", "--title", title, "-o", "t.svg", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert title in (work / "t.svg").read_text()          # written as given (svg.fonttype none)
    shutil.copy(CONTOUR, work / "a$b^$c.csv")
    proc = run("plot", "a$b^$c.csv", "--closed", "-o", "n.svg", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert "a$b^$c.csv" in (work / "n.svg").read_text()


# --- signals -------------------------------------------------------------------------------------

def _long_run(work: Path, preexec_fn=None):
    """smooth on a long spiral at a fine step (a 35 MB CSV): seconds of work after the outputs exist."""
    import numpy as np
    t = np.linspace(0, 40 * np.pi, 20000)
    r = 10 + t
    np.savetxt(work / "spiral.csv", np.column_stack([r * np.cos(t), r * np.sin(t)]), delimiter=",",
               header="x,y", comments="")
    env = dict(os.environ)
    env.pop("TOOLPATH_DEBUG", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, "-m", "toolpath", "smooth", "spiral.csv", "--step", "0.01",
                             "-o", "out.csv", "--report", "r.json"], cwd=work, env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=preexec_fn)


def _wait_for_temporary(work: Path, proc, min_size: int = 0, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        found = [p for p in work.glob(".out.csv.*.tmp") if p.stat().st_size >= min_size]
        if found:
            return
        time.sleep(0.005)
    raise AssertionError("no temporary file appeared")


def _default_signals():
    # A test runner started in the background may have SIGINT ignored; a user's shell does not.
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


@pytest.mark.parametrize("sig, min_size", [(signal.SIGTERM, 1 << 20), (signal.SIGHUP, 0),
                                           (signal.SIGINT, 0)])
def test_signal_removes_temporaries_and_exits_128_plus_signal(work, sig, min_size):
    """SIGTERM in the middle of writing (1 MB of the temporary file written), the others earlier."""
    before = snapshot(work)
    proc = _long_run(work, _default_signals)
    before["spiral.csv"] = ("file", (work / "spiral.csv").read_bytes(),
                            stat.S_IMODE(os.stat(work / "spiral.csv").st_mode))
    _wait_for_temporary(work, proc, min_size)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    err = err.decode()
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert 128 + signal.SIGINT == 130
    assert err.strip().splitlines()[-1] == (f"toolpath: stopped by {signal.Signals(sig).name}; "
                                            "no output file was written or changed"), err
    assert "Traceback" not in err and out == b""
    assert temporaries(work) == []
    assert snapshot(work) == before


def test_an_ignored_hangup_stays_ignored(work):
    """nohup: SIGHUP ignored at start is not turned into a stop."""
    def ignore_hup():
        _default_signals()
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    proc = _long_run(work, ignore_hup)
    _wait_for_temporary(work, proc)
    proc.send_signal(signal.SIGHUP)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()
    assert json.loads((work / "r.json").read_text())["samples"] > 900_000
    assert temporaries(work) == []


# --- the library ---------------------------------------------------------------------------------

def test_outputs_all_or_nothing(tmp_path):
    from toolpath.errors import UsageError
    from toolpath.io.output import Outputs, atomic_output
    (tmp_path / "a.csv").write_text("old a\n")
    with pytest.raises(ZeroDivisionError):
        with Outputs() as outs:
            a, b = outs.add(str(tmp_path / "a.csv"), "-o"), outs.add(str(tmp_path / "b.json"), "--report")
            with atomic_output(a) as s:
                s.write("new a\n")
            with atomic_output(b) as s:
                s.write("{}\n")
            1 / 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]
    assert (tmp_path / "a.csv").read_text() == "old a\n"
    with Outputs([("INPUT", str(tmp_path / "a.csv"))]) as outs:
        with pytest.raises(UsageError, match="is the input"):
            outs.add(str(tmp_path / "a.csv"), "-o")
        with atomic_output(outs.add(str(tmp_path / "b.json"), "--report")) as s:
            s.write("{}\n")
    assert (tmp_path / "b.json").read_text() == "{}\n"
    with atomic_output(str(tmp_path / "a.csv")) as s:
        s.write("plain path\n")
    assert (tmp_path / "a.csv").read_text() == "plain path\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.json"]
