"""G-code planned and printed window by window (issue 19: 10⁷ waypoints in 2 GB) is today's program, byte
for byte: the plan's fragments (:func:`toolpath.gcode.pathplan.plan_windows`), the move table built a batch
at a time (:func:`toolpath.gcode.writer.table_of_windows`) and the tolerance placement made a run of
blocks at a time (:func:`toolpath.placement.polyline_runs`) give, with windows, batches and runs of a few
dozen, the program of the pieces as whole Curves (:func:`toolpath.gcode.plan` and :func:`render`), for
lines, arcs and splines in every dialect; the checks on the whole program still refuse before a byte is
written; and the held memory no longer grows with the whole plan's temporaries."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from click.testing import CliRunner

import toolpath.path
import toolpath.placement
from tests.test_gcode_windows import breaks_of, walk
from toolpath.chords import tolerance_polyline
from toolpath.cli import cli
from toolpath.errors import NotCertifiedError, UsageError
from toolpath.gcode import DIALECT_NAMES, GcodeSettings, get_dialect, plan, render, write_program
from toolpath.gcode.movetext import move_table
from toolpath.gcode.pathplan import plan_windows
from toolpath.gcode.writer import table_of_windows
from toolpath.path import Path


class Sink:
    def __init__(self):
        self.parts: list[str] = []

    def write(self, text: str) -> None:
        self.parts.append(text)


def streamed(P, s, breaks=None, closed=False, batch=64) -> str:
    sink = Sink()
    path = Path(P, 0.5, closed, breaks=breaks)
    write_program(sink, table_of_windows(plan_windows(path, s), s, batch=batch), s, chunk=batch)
    return "".join(sink.parts)


def reference(P, s, breaks=None, closed=False) -> str:
    """The independent route: the pieces as whole Curves, planned and printed at once."""
    return render(plan(Path(P, 0.5, closed, breaks=breaks).curve().pieces(), s), s)


def small(monkeypatch, window: int = 64, chunk: int = 100) -> None:
    monkeypatch.setattr(toolpath.path, "WINDOW", window)
    monkeypatch.setattr(toolpath.placement, "_CHUNK", chunk)


MOTIONS = [("lines", 3000, 3), ("lines", 2500, 2), ("arcs", 1500, 3), ("arcs", 1200, 2), ("splines", 900, 3)]


@pytest.mark.parametrize("dialect", DIALECT_NAMES)
@pytest.mark.parametrize("motion,n,dim", MOTIONS)
def test_windows_batches_runs_give_todays_bytes(monkeypatch, dialect, motion, n, dim):
    if motion == "splines" and not get_dialect(dialect).splines:
        pytest.skip("no G5 in this dialect")
    seed = n + dim
    P = walk(seed, n, dim, flat=motion == "splines")
    breaks = breaks_of(seed, n)
    s = GcodeSettings(dialect=dialect, motion=motion, tolerance=0.01, safe_z=5.0,
                      line_numbers=dialect != "grbl")
    want = reference(P, s, breaks)
    assert streamed(P, s, breaks, batch=1 << 16) == want
    small(monkeypatch)
    assert Path(P, 0.5, False, breaks=breaks).n_windows > 10
    for batch in (64, 7):
        assert streamed(P, s, breaks, batch=batch) == want


@pytest.mark.parametrize("motion", ["lines", "arcs"])
def test_closed_and_inches(monkeypatch, motion):
    P = walk(21, 800, 3)
    P = np.vstack([P, P[::-1][1:-1] + np.array([0.0, 8.0, 0.0])])          # out and back: a loop
    s = GcodeSettings(motion=motion, units="in", tolerance=0.0004, safe_z=0.2)
    want = reference(P / 25.4, s, closed=True)
    small(monkeypatch, 16, 64)
    assert streamed(P / 25.4, s, closed=True, batch=50) == want


def test_table_of_fragments_is_move_table_of_the_whole_plan(monkeypatch):
    """A table built from fragments is move_table's of the whole plan, exact stops included: one after
    the move into every corner, none after the path's last move (followed by the retract)."""
    P = walk(5, 600, 2)
    breaks = breaks_of(5, 600)
    s = GcodeSettings(motion="arcs", tolerance=0.01, safe_z=5.0)
    small(monkeypatch, 32, 64)
    t = table_of_windows(plan_windows(Path(P, 0.5, False, breaks=breaks), s), s, batch=5)
    whole = move_table(plan(Path(P, 0.5, False, breaks=breaks).curve().pieces(), s), s.resolved())
    for name in ("kind", "q", "ij", "pq", "stop"):
        assert np.array_equal(getattr(t, name), getattr(whole, name)), name
    assert int(t.stop.sum()) == len(breaks) and not t.stop[-1]


@pytest.mark.parametrize("chunk,window", [(64, 1 << 16), (100, 64), (1000, 16)])
def test_placement_runs_are_the_placement_of_all_vertices(monkeypatch, chunk, window):
    """:func:`toolpath.placement.polyline_runs` re-places and checks a run of blocks at a time: the
    vertices of one run, bit for bit, whatever the runs and the windows."""
    for seed, n, dim, tol in [(31, 3000, 2, 0.001), (32, 4000, 3, 0.01)]:
        P = walk(seed, n, dim)
        br = breaks_of(seed, n)
        X0, u0, o0 = tolerance_polyline(Path(P, 0.5, False, breaks=br), tol)
        assert len(u0) > 5 * chunk
        small(monkeypatch, window, chunk)
        X1, u1, o1 = tolerance_polyline(Path(P, 0.5, False, breaks=br), tol)
        monkeypatch.undo()
        assert o1 == o0 and np.array_equal(u1, u0) and np.array_equal(X1, X0)


def csv_text(P) -> str:
    return "x,y,z\n" + "\n".join(",".join(f"{v:.6f}" for v in row) for row in P) + "\n"


@pytest.mark.parametrize("window", [1 << 16, 64])
@pytest.mark.parametrize("extra,code,message", [
    (["--envelope", "-10:1e6,-3:3,-5:5"], 4, "leaves the --envelope"),       # the path's Y reaches past 3
    (["--arcs", "--envelope", "-10:1e6,-10:10,-5:0.5"], 4, "leaves the --envelope"),
    (["--safe-z", "-0.4"], 2, "lies below the path"),                          # the fail-fast check
    (["--arcs", "--safe-z", "-0.4"], 2, "lies below the path"),
])
def test_whole_program_checks_refuse_before_any_byte(tmp_path, monkeypatch, window, extra, code, message):
    P = walk(41, 3000, 3)
    assert P[:, 1].max() > 3 and P[:, 2].max() > 0.5 and P[:, 2].max() > -0.4 + 0.02
    src = tmp_path / "w.csv"
    src.write_text(csv_text(P))
    out = tmp_path / "x.nc"
    small(monkeypatch, window, 100)
    result = CliRunner().invoke(cli, ["smooth", str(src), "-o", str(out), *extra])
    assert result.exit_code == code, result.output
    assert message in result.output
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["w.csv"]


def test_exact_safe_z_check_on_the_streamed_table_writes_nothing(monkeypatch):
    """A safe Z above every waypoint but below the curve's overshoot passes the fail-fast check and is
    refused by the exact check on the printed moves: nothing reaches the stream."""
    x = 0.3 + np.arange(3000.0)
    P = np.column_stack([x, 2 * np.sin(x / 40), np.sin(x)])   # Z's peaks fall between the waypoints
    s0 = GcodeSettings(tolerance=0.01, safe_z=5.0)
    small(monkeypatch, 64, 100)
    t = table_of_windows(plan_windows(Path(P), s0), s0, batch=64)
    top = float(t.q[:, 2].max()) * 1e-4
    assert top > P[:, 2].max()                       # the curve overshoots its highest waypoint
    s = GcodeSettings(tolerance=0.01, safe_z=0.5 * (top + P[:, 2].max()))
    sink = Sink()
    with pytest.raises(UsageError, match="which reaches Z"):
        write_program(sink, table_of_windows(plan_windows(Path(P), s), s, batch=64), s)
    assert sink.parts == []
    s.safe_z = 5.0
    s.envelope = ((-10.0, 1500.0), (-10.0, 10.0), (-5.0, 5.0))       # left half way, in a late window
    with pytest.raises(NotCertifiedError, match="leaves the --envelope .* on path move"):
        write_program(sink, table_of_windows(plan_windows(Path(P), s), s, batch=64), s)
    assert sink.parts == []


def peak(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("motion", ["lines", "arcs"])
def test_held_memory_is_the_printed_table_not_the_whole_plan(monkeypatch, motion):
    """The streamed table holds some 26 bytes a G1 move (42 an arc) and the window's temporaries; the
    whole route holds every Motion, their concatenation and the table's floating-point temporaries."""
    P = walk(51, 20_000, 3)
    s = GcodeSettings(motion=motion, tolerance=0.01, safe_z=5.0)
    small(monkeypatch, 1024, 4096)
    monkeypatch.setattr(toolpath.placement, "_PARTS", 1024)     # the bound's blocks: a constant here
    path = Path(P)
    moves = len(table_of_windows(plan_windows(path, s), s).kind)
    streamed_peak = peak(lambda: table_of_windows(plan_windows(path, s), s, batch=4096))
    whole_peak = peak(lambda: move_table(plan(path.curve().pieces(), s), s.resolved()))
    # The whole route's peak grows with the moves (hundreds of bytes each); the streamed one by far less.
    assert whole_peak > 150 * moves
    assert streamed_peak < 0.5 * whole_peak, (streamed_peak, whole_peak, moves)
