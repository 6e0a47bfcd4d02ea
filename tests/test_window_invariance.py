"""A path processed in windows of segments (``toolpath.path.WINDOW``) gives the bytes of one window, in every
mode (issue 19): ``--step``, ``--count``, the default tolerance polyline, G-code lines and ``--arcs``,
``--to bezier`` and ``check --json``, on open and closed paths, 2D and 3D, corners split into pieces and
edges refined.

The windows' curves are the whole curve's to the last bit (their lead/trail edges give the very spans of
the whole path): the cause of the differences once seen at windows of 16 and 64 was a scalar ``x ** ½``
(libm's pow) for a window's outer spans where the whole path's spans are an array's ``x ** ½`` (sqrt),
an ulp apart on about one length in two thousand.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path as Path_

import numpy as np
import pytest
from click.testing import CliRunner

import toolpath.path as path_module
from tests.conftest import random_walk
from tests.shapes import hairpin, tight_spiral
from toolpath.cli import cli
from toolpath.curve import Curve, edge_lengths
from toolpath.path import Path

WINDOWS = (1 << 16, 1000, 64, 16)


# --- the windows' curves are the whole curve's ---------------------------------------------------------
@pytest.mark.parametrize("seed", range(40))
def test_window_curves_are_the_whole_curve_to_the_bit(seed):
    """In windows down to one segment (every edge then an outer edge of some window), each window's
    Bézier points and power basis are the whole curve's: open and closed, with breaks, at several α."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 400))
    closed = seed % 2 == 0
    P = random_walk(n, 2 + seed % 3 // 2, 10.0, seed) * rng.uniform(0.01, 100.0)
    alpha = float(rng.choice([0.5, 0.5, 0.3, 0.75, 1.0, 0.0]))
    breaks = [] if closed else np.unique(rng.integers(1, n - 1, int(rng.integers(0, n // 10 + 1))))
    whole = Curve(P, alpha, closed, breaks=breaks)
    for window in (1, 2, 3, 7, 16, 64):
        path = Path(P, alpha, closed, breaks=breaks, window=window)
        B = np.concatenate([c.bezier for _, c in path.windows()])
        assert np.array_equal(B, whole.bezier), (seed, window)
        assert np.array_equal(path.coef(0, path.n_segments), whole.coef(0, whole.n_segments)), (seed, window)


def _first_control_leg(E_prev: np.ndarray, E: np.ndarray, a_prev: float, a: float) -> np.ndarray:
    """B₁ − B₀ of the segment along ``E`` after the edge ``E_prev`` (Eq. 2 in span-ratio form:
    (w E + (1 − w)²/w E₋)/3 with w = a₁/(a₁ + a₂)), written out here."""
    w = a_prev / (a_prev + a)
    return (w * E + (1 - w) ** 2 / w * E_prev) / 3.0


@functools.lru_cache(maxsize=None)
def _pow_mismatch_contour(n: int = 40, at: int = 16) -> np.ndarray:
    """A closed 2D contour whose edge ``at − 1`` (the lead edge of the window that starts at segment
    ``at``) has a length where libm's ``pow(x, ½)`` is not ``sqrt(x)``, by enough that segment ``at``'s
    first control leg B₁ − B₀ differs between the two spans: waypoint ``at − 1`` is the origin, so that
    edge is waypoint ``at`` itself, nudged until its length is such a one."""
    t = np.arange(n) * (2 * np.pi / n)
    P = np.column_stack([30 * np.cos(t) + 4 * np.cos(3 * t), 20 * np.sin(t)])
    P -= P[at - 1]
    base = P[at].copy()
    for j in range(1, 1_000_000):
        P[at] = base * (1.0 + j * 2.0 ** -40)
        E_prev, E = P[at] - P[at - 1], P[at + 1] - P[at]
        L_prev, L = (math.hypot(*v) for v in (E_prev, E))
        if L_prev != float(edge_lengths(E_prev[None])[0]) or L != float(edge_lengths(E[None])[0]):
            continue                                          # (lengths as the curve has them)
        legs = [_first_control_leg(E_prev, E, a_prev, math.sqrt(L))
                for a_prev in (math.pow(L_prev, 0.5), math.sqrt(L_prev))]
        if not np.array_equal(*legs):
            return P
    raise AssertionError("no length found")                  # pragma: no cover


def pow_mismatch_contour(n: int = 40) -> np.ndarray:
    return _pow_mismatch_contour(n).copy()


def test_a_window_edge_where_pow_is_not_sqrt():
    """The edge before a window's first segment has a length whose pow(x, ½) ≠ sqrt(x): that window's
    segment is still the whole curve's (before the fix its power basis was an ulp off)."""
    P = pow_mismatch_contour()
    L = edge_lengths(np.diff(np.vstack([P, P[:1]]), axis=0))
    assert math.pow(L[15], 0.5) != math.sqrt(L[15])          # the case is really there
    whole = Curve(P, 0.5, True)
    assert np.array_equal(whole.spans, np.sqrt(L))            # the whole path's spans: sqrt
    path = Path(P, 0.5, True, window=16)
    assert np.array_equal(path.coef(0, 40), whole.coef(0, 40))
    assert np.array_equal(path.window_curve(1).coef(0, 1), whole.coef(16, 17))


# --- the CLI's bytes --------------------------------------------------------------------------------------
def _write(path, P) -> None:
    """CSV with every digit (``%.17g`` round-trips), so the CLI's waypoints are these very numbers."""
    cols = "x,y,z"[: 2 * P.shape[1] - 1]
    np.savetxt(path, P, delimiter=",", header=cols, comments="", fmt="%.17g")


def _contour(rng, n, dim, spikes=0):
    """A closed radial contour (the polygon never crosses itself), unevenly spaced; ``spikes`` waypoints
    pulled inward make sharp corners (the closed path opened at one and split into pieces)."""
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = 30 + 4 * np.sin(3 * t + rng.uniform(0, 6)) + rng.normal(scale=0.2, size=n)
    if spikes:
        r[rng.choice(n, spikes, replace=False)] = 18.0
    P = np.column_stack([r * np.cos(t), r * np.sin(t)])
    return P if dim == 2 else np.column_stack([P, 3 * np.sin(2 * t) + rng.normal(scale=0.1, size=n)])


def _coil(rng, n):
    """A closed 3D coil wound around a torus with few waypoints a turn: neighbouring turns' bounding
    regions overlap, so edges are refined."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    wind, r = int(rng.integers(8, 40)), rng.uniform(2, 5)
    ring = 30 + r * np.cos(wind * t)
    return np.column_stack([ring * np.cos(t), ring * np.sin(t), r * np.sin(wind * t)])


def _notched(rng, n):
    """A closed 2D circle with deep narrow notches: refined where the notch's sides come close."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = np.full(n, 30.0)
    for c in rng.choice(n, int(rng.integers(1, 6)), replace=False):
        r[(c + np.arange(-1, 2)) % n] -= [8, 20, 8]
    P = np.column_stack([r * np.cos(t), r * np.sin(t)])
    return P + rng.normal(scale=0.05, size=P.shape)


def _spiral_pin(rng):
    """An open spiral followed by a hairpin: refined and split at the hairpin's corner."""
    spiral = tight_spiral(turns=int(rng.integers(4, 7)), n=int(rng.integers(60, 120)))
    pin, _ = hairpin(25.0, int(rng.integers(8, 16)))
    return np.vstack([spiral, spiral[-1] + 40 + pin])


def corpus_path(k: int):
    """Path ``k`` of the seeded corpus: (waypoints, closed)."""
    rng = np.random.default_rng(9000 + k)
    kind = k % 8
    n = int(rng.integers(30, 300))
    if kind in (0, 1):
        return _contour(rng, n, 2 + kind), True
    if kind == 2:
        return _contour(rng, n, 2 + k % 3 // 2, spikes=int(rng.integers(1, 6))), True
    if kind == 3:
        return _coil(rng, max(n, 120)), True
    if kind == 4:
        return _notched(rng, n), True
    if kind == 5:
        return random_walk(n, 3, 10.0, seed=k), bool(k % 2)    # corners split into pieces
    if kind == 6:
        return _spiral_pin(rng), False
    return _contour(rng, n, 3, spikes=int(rng.integers(0, 3))), False


MODES = {"step": ["--step", "0.37"], "count": ["--count", "613"], "tolerance": [],
         "gcode": ["-o", "{out}.nc", "--safe-z", "100"], "arcs": ["-o", "{out}.nc", "--arcs", "--safe-z", "100"],
         "bezier": ["--to", "bezier"], "check": None}


def outputs(src, tmp_path, mode, closed, monkeypatch, windows=WINDOWS):
    """(exit code, bytes written or the messages) of ``mode`` on ``src`` at every window size."""
    out = []
    for window in windows:
        monkeypatch.setattr(path_module, "WINDOW", window)
        loop = ["--closed"] if closed else []
        if MODES[mode] is None:
            res = CliRunner().invoke(cli, ["check", str(src), "--json", *loop])
            out.append((res.exit_code, res.output))
            continue
        dest = tmp_path / f"out{window}"
        args = [a.format(out=dest) for a in MODES[mode]]
        if "-o" not in args:
            args = ["-o", f"{dest}.txt", *args]
        res = CliRunner().invoke(cli, ["smooth", str(src), "-q", *loop, *args])
        written = Path_(args[args.index("-o") + 1])
        out.append((0, written.read_bytes()) if res.exit_code == 0 else (res.exit_code, res.output))
    return out


def _assert_invariant(out, what):
    assert all(o == out[0] for o in out[1:]), (what, [o[0] for o in out])


# Every path in two modes (all seven modes 10+ times over the 40 paths), check --json on every fifth.
FAST = [(k, mode) for k in range(40) for mode in {list(MODES)[k % 7], list(MODES)[(3 * k + 2) % 7]}]
FAST += [(k, "check") for k in range(0, 40, 5)]


def test_the_corpus_has_pieces_and_refinement():
    """The fast corpus holds closed and open paths, 2D and 3D, split into pieces and refined."""
    from toolpath.certify import certify
    kinds = []
    for k in range(40):
        P, closed = corpus_path(k)
        cert = certify(P, 0.5, closed, "split", "refine")
        kinds.append((closed, P.shape[1], cert.n_pieces > 1, cert.inserted_points > 0))
    for closed, dim, split, refined in [(True, 2, True, None), (True, 3, True, None), (True, 2, None, True),
                                        (True, 3, None, True), (False, 3, True, None), (False, 2, True, True),
                                        (True, 2, False, False), (True, 3, False, False)]:
        assert any(k[:2] == (closed, dim) and split in (None, k[2]) and refined in (None, k[3])
                   for k in kinds), (closed, dim, split, refined)


@pytest.mark.parametrize("k, mode", sorted(set(FAST)))
def test_cli_bytes_do_not_depend_on_the_window(monkeypatch, tmp_path, k, mode):
    P, closed = corpus_path(k)
    src = tmp_path / "in.csv"
    _write(src, P)
    out = outputs(src, tmp_path, mode, closed, monkeypatch)
    if mode != "check":
        assert out[0][0] == 0, out[0][1]                     # the corpus is made of paths that smooth
        assert len(out[0][1]) > 200
    _assert_invariant(out, (k, mode))


@pytest.mark.parametrize("n, args", [(40, ["--step", "0.37"]), (40, ["--count", "613"]),
                                     (2500, ["--tolerance", "1e-6"])])
def test_cli_bytes_at_a_window_edge_where_pow_is_not_sqrt(monkeypatch, tmp_path, n, args):
    """The contour whose lead edge of window 1 (windows of 16) has a length where pow(x, ½) ≠ sqrt(x):
    the samples of that window's first segment are the same in windows of 16 as in one (the tolerance
    polyline is placed window by window beyond 2,000 segments)."""
    src = tmp_path / "in.csv"
    _write(src, pow_mismatch_contour(n))
    monkeypatch.setitem(MODES, "given", args)
    out = outputs(src, tmp_path, "given", True, monkeypatch, (1 << 16, 16))
    assert out[0][0] == 0, out[0][1]
    _assert_invariant(out, args)


@pytest.mark.slow
@pytest.mark.parametrize("k", range(40, 100))
def test_cli_bytes_do_not_depend_on_the_window_every_mode(monkeypatch, tmp_path, k):
    """Every mode on 60 more paths of the corpus, and long paths (beyond 2,000 segments: the tolerance
    polyline placed window by window) every tenth."""
    P, closed = corpus_path(k)
    if k % 10 == 0:
        rng = np.random.default_rng(k)
        P, closed = (_contour(rng, 2500, 2 + k % 20 // 10), True) if k % 20 else (_coil(rng, 3000), True)
    src = tmp_path / "in.csv"
    _write(src, P)
    for mode in MODES:
        out = outputs(src, tmp_path, mode, closed, monkeypatch)
        assert mode == "check" or out[0][0] == 0, out[0][1]
        _assert_invariant(out, (k, mode))
