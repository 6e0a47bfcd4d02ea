"""The G-code writer at scale (issue 19): the program written a chunk of moves at a time is the program
rendered as one string, byte for byte, and never whole in memory; nothing is written when a check
fails; a --safe-z below the path is refused before any heavy work, and only where the exact check
after planning would refuse it too."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import toolpath.gcode as gcode
from tests.conftest import run_cli
from toolpath.curve import Curve
from toolpath.errors import UsageError
from toolpath.gcode import (DIALECT_NAMES, GcodeSettings, get_dialect, plan, plan_timed, render, render_curves,
                            write_program)
from toolpath.gcode.writer import check_safe_z_reach


class Sink:
    """A stream that keeps what is written to it, write by write."""

    def __init__(self):
        self.parts: list[str] = []

    def write(self, text: str) -> None:
        self.parts.append(text)

    @property
    def text(self) -> str:
        return "".join(self.parts)


def wiggly(rng, n: int, dim: int) -> np.ndarray:
    x = np.cumsum(rng.uniform(0.5, 2.0, n))
    cols = [x, 3 * np.sin(x / 3) + rng.normal(0, 0.3, n)]
    if dim == 3:
        cols.append(np.cos(x / 5) + rng.normal(0, 0.1, n))
    return np.column_stack(cols)


def pieces_of(rng, P: np.ndarray) -> list[Curve]:
    """Pieces meeting at corners (shared end points), and now and then a gap (a joining line)."""
    cuts = np.sort(rng.choice(np.arange(3, len(P) - 3), size=rng.integers(0, 3), replace=False))
    bounds = [0, *cuts.tolist(), len(P) - 1]
    out = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        Q = P[a:b + 1].copy()
        if out and rng.random() < 0.3:
            Q[0] += 0.5                                    # does not meet the piece before
        out.append(Curve(Q))
    return out


def random_program(rng):
    """(motion plans, settings) of a random program: motion, dialect, numbering, decimals, spindle."""
    motion = rng.choice(["lines", "arcs", "splines", "timed"])
    dim = 2 if motion == "splines" else int(rng.integers(2, 4))
    able = [d for d in DIALECT_NAMES if (motion != "splines" or get_dialect(d).splines)
            and (motion != "timed" or get_dialect(d).inverse_time)]
    s = GcodeSettings(dialect=str(rng.choice(able)),
                      decimals=int(rng.integers(3, 6)), line_numbers=bool(rng.random() < 0.5),
                      spindle=12000.0 if rng.random() < 0.3 else None, safe_z=50.0,
                      tolerance=float(rng.choice([0.01, 0.03])), motion=str(motion))
    P = wiggly(rng, int(rng.integers(12, 40)), dim)
    if motion == "timed":
        P = np.vstack([P[:5], P[4:5], P[4:5], P[5:]])      # a hold: moves that print as none (G4)
        times = np.cumsum(rng.uniform(0.05, 1.0, len(P)))
        return [plan_timed(times, P)], s
    return plan(pieces_of(rng, P), s), s


@pytest.mark.parametrize("seed", range(40))
def test_chunks_make_the_bytes_of_one_string(seed):
    rng = np.random.default_rng(seed)
    pieces, s = random_program(rng)
    try:
        whole = render(pieces, s)
    except UsageError as exc:                              # e.g. G5 in Grbl: refused alike, nothing written
        for chunk in (1, 3):
            sink = Sink()
            with pytest.raises(UsageError) as info:
                write_program(sink, pieces, s, chunk=chunk)
            assert str(info.value) == str(exc) and sink.parts == []
        return
    moves = sum(len(p) for p in pieces)
    for chunk in (1, 2, 3, 7, 10_000):
        sink = Sink()
        write_program(sink, pieces, s, chunk=chunk)
        assert sink.text == whole, (chunk, s)
        if chunk == 1:                                     # head, a write per move, tail
            assert len(sink.parts) > min(10, moves)


def test_a_refused_line_far_into_the_path_writes_nothing_and_names_its_line():
    """Grbl's line limit is checked for every chunk before the first one is written."""
    t = np.linspace(0, 4 * np.pi, 40)
    near = np.column_stack([30 * np.cos(t), 30 * np.sin(t), 5 + t])
    far = near + [1e5, 1e5, 0]                             # 8 decimals: these arcs need 81 characters
    s = GcodeSettings(dialect="grbl", motion="arcs", decimals=8, safe_z=1e3, tolerance=0.01)
    pieces = plan([Curve(np.vstack([near, far]))], s)
    with pytest.raises(UsageError) as whole:
        render(pieces, s)
    assert "program line" in str(whole.value)
    line = int(str(whole.value).split("program line ")[1].split()[0])
    assert line > 30                                       # not in the head, not in the first chunks
    for chunk in (1, 4, 9):
        sink = Sink()
        with pytest.raises(UsageError) as info:
            write_program(sink, pieces, s, chunk=chunk)
        assert str(info.value) == str(whole.value)
        assert sink.parts == []


def test_the_program_text_never_exists_whole():
    rng = np.random.default_rng(3)
    s = GcodeSettings(safe_z=100, tolerance=0.002)
    pieces = plan([Curve(wiggly(rng, 4000, 3))], s)
    moves = sum(len(p) for p in pieces)
    assert moves > 20_000
    tracemalloc.start()
    text = render(pieces, s)
    whole_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    tracemalloc.start()
    sink = Sink()
    write_program(sink, pieces, s, chunk=1000)
    chunked_peak = tracemalloc.get_traced_memory()[1] - sum(map(len, sink.parts))   # less what we kept
    tracemalloc.stop()
    assert sink.text == text
    assert max(map(len, sink.parts)) < len(text) / 10
    assert chunked_peak < 0.6 * whole_peak, (chunked_peak, whole_peak)


# --- fail fast: --safe-z ------------------------------------------------------------------------------

def zigzag3d(n: int = 41) -> str:
    """Sharp corners (refused by --corners error) and a top at Z = 7."""
    P = np.column_stack([np.arange(n) * 2.0, np.where(np.arange(n) % 2, 5.0, 0.0),
                         7 * np.sin(np.arange(n) / (n - 1) * np.pi)])
    return "x,y,z\n" + "\n".join(",".join(f"{v:.6f}" for v in p) for p in P) + "\n"


def test_safe_z_below_the_waypoints_is_refused_before_certification(tmp_path):
    out = tmp_path / "z.nc"
    proc = run_cli("smooth", "-", "-o", out, "--corners", "error", "--safe-z", "10", input=zigzag3d())
    assert proc.returncode == 4                            # certification runs and refuses the corners
    proc = run_cli("smooth", "-", "-o", out, "--corners", "error", "--safe-z", "6", input=zigzag3d())
    assert proc.returncode == 2, proc.stderr               # refused first, from the waypoints alone
    assert "--safe-z 6 lies below the path (its waypoints reach Z 7)" in proc.stderr
    assert not out.exists()


def test_safe_z_in_inches_is_compared_in_inches(tmp_path):
    out = tmp_path / "z.nc"
    # Z 7 mm = 0.2756 in: 0.25 in is below, 0.3 in clears it (curve, tolerance and all).
    proc = run_cli("smooth", "-", "-o", out, "--units", "in", "--safe-z", "0.25", input=zigzag3d())
    assert proc.returncode == 2 and "its waypoints reach Z 0.275591" in proc.stderr, proc.stderr
    proc = run_cli("smooth", "-", "-o", out, "--units", "in", "--safe-z", "0.3", "-q", input=zigzag3d())
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("motion", ["lines", "arcs"])
@pytest.mark.parametrize("dim", [2, 3])
def test_refused_early_only_where_the_exact_check_refuses(monkeypatch, motion, dim):
    """Just below the early bound (the highest waypoint less the tolerance and a print unit) the
    program's printed top must still be above --safe-z: the exact check, run with the early one
    switched off, refuses every safe Z the early check refuses."""
    rng = np.random.default_rng(dim)
    early = exact = 0
    for trial in range(6):
        curves = [Curve(wiggly(rng, 25, dim) * rng.uniform(0.5, 4))]
        top = float(curves[0].points[:, 2].max()) if dim == 3 else 0.0
        tol = float(rng.choice([0.01, 0.05, 0.2]))
        for below in (1e-9, 1e-6, 1e-3, tol / 2):
            s = GcodeSettings(motion=motion, tolerance=tol, safe_z=top - tol - 1e-4 - below,
                              dialect="generic")           # no blending: the moves get all of tol
            with pytest.raises(UsageError, match="its waypoints reach Z"):
                check_safe_z_reach(top, s)
            early += 1
            with monkeypatch.context() as m:
                m.setattr(gcode, "check_safe_z_reach", lambda z, s: None)
                with pytest.raises(UsageError, match="which reaches Z"):
                    render_curves(curves, s)
            exact += 1
        ok = GcodeSettings(motion=motion, tolerance=tol, safe_z=top - tol - 1e-4 + 1e-9)
        check_safe_z_reach(top, ok)                        # undecided here: left to the exact check
    assert early == exact == 24
