"""Issue 23, writer side: the G-code as printed, checked against independent computations.

- Tolerance: every printed move (G1 lines; G2/G3 arcs from their printed I J, radius going from the start
  to the end radius as LinuxCNC runs it, Z linear in the angle; G5 from its printed I J P Q) is sampled
  here and measured against the curve evaluated densely from ``--to bezier`` (both ways), in 3D, next to
  exact-stop corners, for every dialect.
- Envelope: arcs and G5 reaching past a limit between their ends (found here by dense sampling).
- Feeds and G93: F words parsed back; total time = the keyframes' span; holds present as G4 dwells.
- Keyframes: positions against scipy's brentq on the time component of each Bézier segment.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq
from scipy.spatial import cKDTree

from tests.conftest import SAMPLES, run_cli
from tests.gcode_util import need_rs274, rs274, words
from toolpath.keyframes import keyframe_curve, positions, rate_times

RAW3D = SAMPLES / "ompl_window3d_rrtconnect_raw.txt"
_WORD = re.compile(r"([A-Z])([-+]?\d*\.?\d+)")


# --- independent reading of a program ---------------------------------------------------------------

def program_moves(text: str, h: float = 0.002):
    """[(line number, line, points (n, 3) at most ``h`` apart)] of every feed move after the plunge (the
    first G1)."""
    pos, mode, plunged, out = None, None, False, []
    for ln, line in enumerate(text.splitlines(), 1):
        body = re.sub(r"\([^)]*\)", "", line.split(";", 1)[0]).strip()
        w = {m.group(1): float(m.group(2)) for m in _WORD.finditer(body) if m.group(1) != "G"}
        for g in re.findall(r"G(\d+)", body):
            if int(g) in (0, 1, 2, 3, 5):
                mode = int(g)
        if not any(a in w for a in "XYZ"):
            continue
        new = (pos if pos is not None else np.zeros(3)).copy()
        for i, a in enumerate("XYZ"):
            if a in w:
                new[i] = w[a]
        if mode == 1 and not plunged:
            plunged, pos = True, new
            continue
        if plunged and mode in (1, 2, 3, 5):
            s = pos
            if mode == 1:
                n = max(2, int(np.ceil(np.linalg.norm(new - s) / h)) + 1)
                pts = s + (new - s) * np.linspace(0, 1, n)[:, None]
            elif mode in (2, 3):
                c = s[:2] + [w["I"], w["J"]]
                a0 = np.arctan2(s[1] - c[1], s[0] - c[0])
                a1 = np.arctan2(new[1] - c[1], new[0] - c[0])
                sweep = (a1 - a0) % (2 * np.pi) if mode == 3 else -((a0 - a1) % (2 * np.pi))
                r0, r1 = np.hypot(*(s[:2] - c)), np.hypot(*(new[:2] - c))
                n = max(16, int(np.ceil(abs(sweep) * max(r0, r1) / h)) + 1)
                t = np.linspace(0, 1, n)
                r, a = r0 + (r1 - r0) * t, a0 + sweep * t
                pts = np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), s[2] + (new[2] - s[2]) * t])
            else:
                b0, b3 = s[:2], new[:2]
                b1, b2 = b0 + [w["I"], w["J"]], b3 + [w["P"], w["Q"]]
                u = np.linspace(0, 1, 4000)[:, None]
                xy = (1 - u) ** 3 * b0 + 3 * (1 - u) ** 2 * u * b1 + 3 * (1 - u) * u ** 2 * b2 + u ** 3 * b3
                pts = uniform(np.column_stack([xy, np.full(len(u), s[2])]), h)
            out.append((ln, line, pts))
        pos = new
    return out


def bezier_polyline(doc: dict, per_segment: int = 1000, h: float = 0.002) -> np.ndarray:
    """The curve of a ``--to bezier`` document, densely, in 3D, without repeated points."""
    out = []
    u = np.linspace(0, 1, per_segment)[:, None, None]
    for piece in doc["pieces"]:
        B = np.array(piece["segments"], float)
        if B.shape[2] == 2:
            B = np.concatenate([B, np.zeros(B.shape[:2] + (1,))], axis=2)
        P = (1 - u) ** 3 * B[:, 0] + 3 * (1 - u) ** 2 * u * B[:, 1] + 3 * (1 - u) * u ** 2 * B[:, 2] \
            + u ** 3 * B[:, 3]
        out.append(P.transpose(1, 0, 2).reshape(-1, 3))
    P = np.concatenate(out)
    return uniform(P[np.concatenate([[True], (np.diff(P, axis=0) != 0).any(axis=1)])], h)


def uniform(P: np.ndarray, h: float = 0.002) -> np.ndarray:
    """The polyline P with points inserted so that none is farther than ``h`` from the next (so that the
    nearest vertices found below lie on the nearest segments)."""
    d = np.linalg.norm(np.diff(P, axis=0), axis=1)
    n = np.maximum(1, np.ceil(d / h)).astype(int)
    t = np.concatenate([np.arange(k) / k for k in n])
    i = np.repeat(np.arange(len(d)), n)
    return np.vstack([P[i] + (P[i + 1] - P[i]) * t[:, None], P[-1:]])


def distance_to_polyline(A: np.ndarray, B: np.ndarray, k: int = 8) -> np.ndarray:
    """Distance of each point of A to the polyline B: the segments at B's k nearest vertices, exactly
    (B's vertices evenly spaced, see :func:`uniform`)."""
    _, near = cKDTree(B).query(A, k=k)
    best = np.full(len(A), np.inf)
    for lo in np.concatenate([near - 1, near], axis=1).T:
        lo = np.clip(lo, 0, len(B) - 2)
        S, v = B[lo], B[lo + 1] - B[lo]
        vv = np.einsum("ij,ij->i", v, v)
        t = np.clip(np.einsum("ij,ij->i", A - S, v) / np.where(vv > 0, vv, 1), 0, 1)
        best = np.minimum(best, np.linalg.norm(A - (S + t[:, None] * v), axis=1))
    return best


def smooth(*args) -> str:
    proc = run_cli("smooth", *args, "-q", "-o", "-")
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


# --- tolerance after rounding, in 3D, next to corners, every dialect ---------------------------------

SLOW = pytest.mark.slow          # about 10-30 s each on a shared machine
CASES = [(RAW3D, "--arcs", "linuxcnc", "0.05"),
         (SAMPLES / "ompl_window3d_prm_short.txt", "--arcs", "grbl", "0.05"),
         (SAMPLES / "contour.csv", "--splines", "marlin", "0.01")] + [
    pytest.param(*case, marks=SLOW) for case in
    [(RAW3D, "--arcs", d, "0.05") for d in ("grbl", "marlin", "generic")] + [
        (RAW3D, "--arcs", "linuxcnc", "0.1"), (RAW3D, "--arcs", "grbl", "0.1"),
        (RAW3D, "lines", "linuxcnc", "0.05"), (RAW3D, "lines", "grbl", "0.02"),
        (SAMPLES / "helix3d.csv", "--arcs", "linuxcnc", "0.02"),
        (SAMPLES / "ompl_slot2d_prm_raw.txt", "--arcs", "linuxcnc", "0.01"),
        (SAMPLES / "contour.csv", "--splines", "linuxcnc", "0.01"),
        (SAMPLES / "contour.csv", "--arcs", "marlin", "0.01")]]


@pytest.mark.parametrize("src, motion, dialect, tol", CASES)
def test_printed_moves_within_tolerance_of_the_curve(src, motion, dialect, tol):
    """Each printed move (as the controller reads its words) is within the tolerance of the curve, and
    the curve within the tolerance of the program."""
    E = float(tol)
    h = E / 5                             # spacing of the sampled program and curve
    curve = bezier_polyline(json.loads(smooth(src, "--to", "bezier")), h=h)
    text = smooth(src, *([motion] if motion != "lines" else []), "--dialect", dialect, "--tolerance", tol,
                  "--safe-z", "500", "--to", "gcode")
    moves = program_moves(text, h)
    assert moves
    if motion == "--arcs":
        assert any(re.match(r"(N\d+ )?G[23] ", line) for _, line, _ in moves)
    slack = 2e-6                          # the reference polyline's own chord error (1000 per segment)
    worst = max((distance_to_polyline(p, curve).max(), line) for _, line, p in moves)
    assert worst[0] <= E + slack, worst
    program = uniform(np.concatenate([p for _, _, p in moves]), h)
    back = distance_to_polyline(curve, program).max()
    assert back <= E + slack


def test_issue_arc_next_to_exact_stop_corner():
    """The issue's arc (after the G4 P0 of a corner, 0.088 from the curve at --tolerance 0.05) is gone,
    and the move after each corner dwell is within the tolerance."""
    curve = bezier_polyline(json.loads(smooth(RAW3D, "--to", "bezier")))
    text = smooth(RAW3D, "--arcs", "--tolerance", "0.05", "--safe-z", "300", "--to", "gcode")
    assert "G3 X70.6268 Y90.1776 Z28.0480 I-117.4241 J0.8950" not in text
    lines = text.splitlines()
    after_corner = {i + 2 for i, ln in enumerate(lines) if ln == "G4 P0"}     # 1-based next line
    assert len(after_corner) >= 3
    checked = [(distance_to_polyline(p, curve).max(), line) for ln, line, p in program_moves(text)
               if ln in after_corner]
    assert len(checked) == len(after_corner)
    assert max(checked)[0] <= 0.05 + 2e-6, max(checked)


def test_rs274_accepts_3d_arcs_near_corners(tmp_path):
    need_rs274()
    program = tmp_path / "raw3d.ngc"
    program.write_text(smooth(RAW3D, "--arcs", "--tolerance", "0.05", "--safe-z", "300", "--to", "gcode"))
    calls = rs274(program, tmp_path)
    assert any(c == "ARC_FEED" for c, _ in calls)


# --- envelope ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("motion", ["--arcs", "--splines"])
@pytest.mark.parametrize("axis, side", [(0, 1), (1, 0)])
def test_envelope_sees_the_extreme_between_the_ends(motion, axis, side, tmp_path):
    # An octagon turned by 22.5°: on every side of the box the curve bulges past the waypoints.
    src = tmp_path / "octagon.csv"
    ang = np.radians(22.5 + 45.0 * np.arange(8))
    src.write_text("x,y\n" + "\n".join(f"{50 * np.cos(a) + 7:.17g},{50 * np.sin(a) - 3:.17g}" for a in ang) + "\n")
    base = [src, motion, "--closed", "--tolerance", "2", "--to", "gcode", "-q"]
    text = smooth(*base[:-1])
    moves = program_moves(text)
    P = np.concatenate([p for _, _, p in moves])
    ends = np.array([p[-1] for _, _, p in moves])
    extreme = P[:, axis].max() if side else P[:, axis].min()
    # The case the issue is about: the extreme lies inside a curved move, beyond every end point.
    assert abs(extreme - (ends[:, axis].max() if side else ends[:, axis].min())) > 0.01

    def envelope(limit):
        box = [[-1000.0, 1000.0], [-1000.0, 1000.0]]
        box[axis][side] = limit
        return "--envelope=" + ",".join(f"{float(a)!r}:{float(b)!r}" for a, b in box)

    inward = extreme - 0.002 if side else extreme + 0.002
    out = tmp_path / "p.nc"
    proc = run_cli("smooth", *base, envelope(inward), "-o", out)
    assert proc.returncode == 4, proc.stderr
    assert "--envelope" in proc.stderr and not out.exists()
    outward = extreme + 0.001 if side else extreme - 0.001   # sound check: over by <= radius mismatch
    assert run_cli("smooth", *base, envelope(outward), "-o", out).returncode == 0


# --- feeds, G93 durations, holds --------------------------------------------------------------------

def timed_program(tmp_path, rows, *extra):
    src = tmp_path / "keys.csv"
    src.write_text("time,x,y\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    return run_cli("smooth", src, "--time-column", "time", "--to", "gcode", "-o", "-", *extra)


def program_time(text: str) -> tuple[float, int]:
    """Seconds the G93 block takes (each move 1/F minutes, each dwell P seconds), and its dwell count."""
    lines = [re.sub(r"\([^)]*\)", "", ln) for ln in text.splitlines()]
    i93, i94 = lines.index("G93"), lines.index("G94")
    total, dwells = 0.0, 0
    for ln in lines[i93 + 1:i94]:
        w = words(ln)
        if re.match(r"(N\d+ )?G4 ", ln):
            total += w["P"]
            dwells += 1
        else:
            total += 60.0 / w["F"]
    return total, dwells


def test_hold_is_a_dwell_and_time_is_kept(tmp_path):
    """The issue's hold: same position at t=1 and t=5 — a 7 s program, not 3 s."""
    proc = timed_program(tmp_path, [(0, 0, 0), (1, 1, 1), (5, 1, 1), (7, 3, 0)])
    assert proc.returncode == 0, proc.stderr
    total, dwells = program_time(proc.stdout)
    assert dwells == 1 and "G4 P4" in proc.stdout
    assert abs(total - 7.0) <= 7.0 * 1e-6
    need_rs274()
    program = tmp_path / "hold.ngc"
    program.write_text(proc.stdout)
    calls = rs274(program, tmp_path)
    assert [float(a[0]) for c, a in calls if c == "DWELL"] == [4.0]


def test_hold_rows_kept_in_csv(tmp_path):
    src = tmp_path / "keys.csv"
    src.write_text("time,x,y\n0,0,0\n1,1,1\n5,1,1\n7,3,0\n")
    proc = run_cli("smooth", src, "--time-column", "time", "-o", "-")
    rows = np.loadtxt(proc.stdout.splitlines()[1:], delimiter=",")
    np.testing.assert_array_equal(rows[:, 0], [0, 1, 5, 7])
    np.testing.assert_array_equal(rows[1, 1:], rows[2, 1:])


@pytest.mark.parametrize("gaps", [[1e7, 1e7], [6e-5, 1.0], [1e-3, 2e5, 0.37]])
def test_g93_total_time_is_the_keyframe_span(tmp_path, gaps):
    t = np.concatenate([[0.0], np.cumsum(gaps)])
    rows = [(ti, 3 * i, i % 2) for i, ti in enumerate(t)]
    proc = timed_program(tmp_path, rows, "--rate", repr(float(4.0 / t[-1])))
    assert proc.returncode == 0, proc.stderr
    assert not re.search(r"F0\.0+(\s|$)", proc.stdout)
    total, _ = program_time(proc.stdout)
    assert abs(total - t[-1]) <= 1e-6 * t[-1], (total, t[-1])
    # and each move on its own: its duration within 1e-6 relative
    lines = proc.stdout.splitlines()
    Fs = [words(ln)["F"] for ln in lines[lines.index("G93") + 1:lines.index("G94")] if "F" in ln]
    tau = rate_times(t[0], t[-1], 4.0 / t[-1])
    np.testing.assert_allclose(60.0 / np.array(Fs), np.diff(tau), rtol=1e-6)
    need_rs274()
    program = tmp_path / "timed.ngc"
    program.write_text(proc.stdout)
    rs274(program, tmp_path)


def test_g93_refused_where_grbl_cannot_read_the_duration(tmp_path):
    proc = timed_program(tmp_path, [(0, 0, 0), (1e7, 1, 1), (2e7, 3, 1)], "--dialect", "grbl")
    assert proc.returncode == 2
    assert "G93 move 1" in proc.stderr and "t = 10000000 s" in proc.stderr and "8 digits" in proc.stderr


@pytest.mark.parametrize("option, value", [("--feed", "1e-300"), ("--plunge-feed", "1e-300"),
                                           ("--feed", "1e-13")])
def test_unprintable_feeds_refused(option, value, tmp_path):
    out = tmp_path / "p.nc"
    proc = run_cli("smooth", SAMPLES / "contour.csv", option, value, "-o", out)
    assert proc.returncode == 2 and option in proc.stderr and not out.exists()


@pytest.mark.parametrize("feed", [6e-5, 0.123456789, 1234.56789, 7e-7])
def test_feed_printed_within_relative_error(feed):
    text = smooth(SAMPLES / "contour.csv", "--feed", repr(feed), "--plunge-feed", repr(feed), "--to", "gcode")
    Fs = [words(ln)["F"] for ln in text.splitlines() if not ln.startswith("(") and "F" in ln]
    assert len(Fs) == 2
    np.testing.assert_allclose(Fs, feed, rtol=1e-6)


# --- --count/--step and Grbl's line buffer ----------------------------------------------------------

@pytest.mark.parametrize("to", ["gcode", "bezier"])
@pytest.mark.parametrize("opt", [("--count", "5"), ("--step", "1")])
def test_count_and_step_refused_where_they_do_not_apply(to, opt, tmp_path):
    out = tmp_path / ("p.nc" if to == "gcode" else "p.json")
    proc = run_cli("smooth", SAMPLES / "contour.csv", *opt, "--to", to, "-o", out)
    assert proc.returncode == 2 and opt[0] in proc.stderr and not out.exists()


def far_path(tmp_path):
    src = tmp_path / "far.csv"
    src.write_text("x,y,z\n-12345.6789,-12345.6789,-1234.5\n-12340,-12300,-1234\n-12000,-12350,-1233\n"
                   "-12100,-12000,-1234\n")
    return src


def test_grbl_lines_fit_its_line_buffer(tmp_path):
    args = ["--arcs", "--line-numbers", "--tolerance", "1", "--safe-z", "10", "--decimals", "6", "--to", "gcode"]
    lines = smooth(far_path(tmp_path), "--dialect", "grbl", *args).splitlines()
    assert max(map(len, lines)) <= 80
    blocks = [re.sub(r"\([^)]*\)", "", ln).replace(" ", "") for ln in lines]
    assert max(map(len, blocks)) <= 79
    # The same program without a line limit has longer lines: Grbl got those without their spaces.
    other = smooth(far_path(tmp_path), "--dialect", "generic", *args).splitlines()
    long = [ln for ln in other if len(ln) >= 80 and not ln.startswith("(")]
    squeezed = [ln for ln in lines if ln.startswith("N") and " " not in ln]
    assert long and len(squeezed) == len(long)
    assert [ln.split("F")[0] for ln in squeezed] == [ln.replace(" ", "").split("F")[0] for ln in long]


def test_grbl_refuses_a_block_beyond_its_buffer(tmp_path):
    out = tmp_path / "p.nc"
    proc = run_cli("smooth", far_path(tmp_path), "--arcs", "--dialect", "grbl", "--line-numbers", "--tolerance",
                   "1", "--safe-z", "10", "--decimals", "9", "-o", out)
    assert proc.returncode == 2 and "grbl" in proc.stderr and "79" in proc.stderr and not out.exists()


# --- timed keyframes --------------------------------------------------------------------------------

def inverted(curve, tau: np.ndarray) -> np.ndarray:
    """X(T⁻¹(τ)) by brentq on each segment's Bézier time component (independent of the Newton code)."""
    t = curve.points[:, 0]
    B = curve.bezier
    out = []
    for x in tau:
        i = min(int(np.searchsorted(t, x, side="right")) - 1, len(t) - 2)
        b = B[i]

        def point(u):
            return (1 - u) ** 3 * b[0] + 3 * (1 - u) ** 2 * u * b[1] + 3 * (1 - u) * u ** 2 * b[2] + u ** 3 * b[3]

        f0, f1 = point(0.0)[0] - x, point(1.0)[0] - x
        u = 0.0 if f0 >= 0 else 1.0 if f1 <= 0 else brentq(lambda u: point(u)[0] - x, 0.0, 1.0,
                                                          xtol=1e-15, rtol=1e-15)
        out.append(point(u)[1:])
    return np.array(out)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from([0.5, 0.75, 1.0]), st.integers(3, 9),
       st.sampled_from([2, 3]), st.floats(-4, 4))
def test_keyframe_positions_match_an_independent_inversion(seed, alpha, n, dim, log_scale):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.01, 3.0, n)) * 10.0 ** log_scale
    values = rng.uniform(-200, 200, (n, dim))
    curve = keyframe_curve(times, values, alpha)
    tau = rate_times(times[0], times[-1], 400.0 / (times[-1] - times[0]))
    got = positions(curve, tau)
    np.testing.assert_array_equal(got[:, 0], tau)
    err = np.abs(got[:, 1:] - inverted(curve, tau)).max()
    assert err <= 1e-9 * np.ptp(values), err


# A keyframe set where Newton's last step rounded onto the bracket end and the old code returned the
# bisection midpoint instead: (53.71, 75.99, 124.10) at τ = 0.01519444… where the exact point is
# (50.51, 78.96, 122.85) (found by a random search against :func:`inverted`).
NEWTON_TIMES = [0.0011965612404790272, 0.002666349930684918, 0.0292311276145479, 0.03950238618945518,
                0.04931679669094588, 0.07359312961055559, 0.0834022520386097, 0.10600530140862613]
NEWTON_VALUES = [[-169.99554147704794, 148.48057860149942, 147.35327190582058],
                 [-15.671462854599667, 75.35049028979654, 145.05984650494923],
                 [-43.710649640948475, 84.72413137030378, 101.91656804319626],
                 [-168.7701559877653, -144.73517086908146, 100.13199299425548],
                 [82.25957495239953, -125.89300720792326, 130.69276918227035],
                 [120.36046839295824, -66.90258854993681, -63.88720036387832],
                 [-155.77120266629805, -21.806737610439114, -156.095495968549],
                 [17.36285676871225, 49.83332674843086, 32.776457083476714]]


def test_issue_keyframe_newton_step_onto_the_bracket_end():
    curve = keyframe_curve(NEWTON_TIMES, NEWTON_VALUES, 0.5)
    tau = np.array([0.015194442835921562])
    got = positions(curve, tau)[0, 1:]
    np.testing.assert_allclose(got, inverted(curve, tau)[0], rtol=0, atol=1e-9 * 400)
    np.testing.assert_allclose(got, [50.5115368, 78.9554926, 122.847445], atol=1e-6)


def test_keyframe_times_beyond_1e150_are_bad_input(tmp_path):
    src = tmp_path / "keys.csv"
    src.write_text("time,x,y\n1e150,0,0\n2e150,1,1\n3e150,2,0\n")
    proc = run_cli("smooth", src, "--time-column", "time", "-o", "-")
    assert proc.returncode == 3 and "keys.csv:3" in proc.stderr and "1e+150" in proc.stderr
