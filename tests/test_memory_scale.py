"""The compact forms that let 10⁷ waypoints be read and certified in bounded memory give the same numbers
as the whole-array forms they replace: the table reader's grown arrays (against ``numpy.loadtxt``), the
chunked merge, and the certification's regions kept as boxes and overshoots (against the regions of
:func:`toolpath.bounds.bounding_regions` on one whole curve, and brute force over every pair)."""

from __future__ import annotations

import io

import numpy as np
import pytest

import toolpath.io as tio
import toolpath.path as path_module
from tests.conftest import random_walk
from toolpath import bounds, passes
from toolpath.certify import certify
from toolpath.curve import Curve
from toolpath.io import read_waypoints
from toolpath.io.table import read_table
from toolpath.pairs import boxes32, regions_overlap
from toolpath.path import Path
from toolpath.waypoints import _squared_edges, merge_duplicates


def _table(rng, n, width, header, gaps):
    """Text of ``n`` random rows of ``width`` numbers, and the 1-based line of every row."""
    rows = rng.normal(scale=10.0 ** rng.integers(-3, 6), size=(n, width))
    out, lines = [], []
    if header:
        out.append(",".join("xyzt"[:width]))
    for r in rows:
        while gaps and rng.random() < 0.1:
            out.append(rng.choice(["", "# note", "   ", "  # indented note"]))
        out.append(",".join(repr(float(v)) for v in r))
        lines.append(len(out))
    return "\n".join(out) + "\n", rows, np.array(lines)


@pytest.mark.parametrize("seed", range(6))
def test_reader_equals_loadtxt_with_block_boundaries_anywhere(seed):
    """Blocks cut at random line ends (as :class:`TextStream` hands them out) give the rows numpy reads
    from the whole text, in order, each with its own input line."""
    rng = np.random.default_rng(seed)
    width = int(rng.integers(2, 4))
    text, rows, lines = _table(rng, int(rng.integers(1, 3000)), width, header=seed % 2 == 0, gaps=seed > 2)
    ends = np.flatnonzero(np.frombuffer(text.encode(), np.uint8) == 10) + 1
    cuts = np.unique(rng.choice(ends, size=min(len(ends), int(rng.integers(1, 60))), replace=False))
    blocks = [text[a:b] for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(text)]) if b > a]
    assert "".join(blocks) == text
    wp = read_table(iter(blocks), "t.csv")
    data_lines = text.split("\n")
    expected = np.loadtxt(io.StringIO("\n".join(data_lines[k - 1] for k in lines)), delimiter=",", ndmin=2)
    assert wp.points.dtype == np.float64 and wp.points.flags.c_contiguous
    assert np.array_equal(wp.points, expected) and np.array_equal(wp.points, rows)
    assert wp.lines.dtype == np.int64 and np.array_equal(wp.lines, lines)


def test_reader_in_small_chunks_with_a_time_column(tmp_path, monkeypatch):
    """Through the real stream in 512-byte chunks (the arrays grow hundreds of times): the same points,
    times and lines as one read of the whole file."""
    rng = np.random.default_rng(7)
    text, rows, lines = _table(rng, 5000, 4, header=True, gaps=True)
    f = tmp_path / "t.csv"
    f.write_text(text)
    whole = read_waypoints(str(f), time_column="t")
    monkeypatch.setattr(tio, "_CHUNK", 512)
    small = read_waypoints(str(f), time_column="t")
    for wp in (whole, small):
        assert np.array_equal(wp.points, rows[:, :3]) and np.array_equal(wp.times, rows[:, 3])
        assert np.array_equal(wp.lines, lines)


def test_chunked_squared_edges_and_merge():
    rng = np.random.default_rng(3)
    P = np.repeat(rng.normal(size=(500, 3)), rng.integers(1, 4, size=500), axis=0)
    E = np.diff(P, axis=0)
    assert np.array_equal(_squared_edges(P, chunk=7), np.einsum("ij,ij->i", E, E))
    assert len(_squared_edges(P[:1])) == 0
    m = merge_duplicates(P)
    distinct = np.concatenate([[True], (E != 0).any(axis=1)])
    assert np.array_equal(m.waypoints.points, P[distinct]) and m.merged == int((~distinct).sum())


@pytest.mark.parametrize("dim,closed,alpha,scale", [(2, False, 0.5, 1.0), (3, True, 0.5, 1e-4),
                                                    (2, True, 0.75, 1e5), (3, False, 0.9, 1.0)])
def test_regions_rebuilt_exactly_window_by_window(monkeypatch, dim, closed, alpha, scale):
    """The boxes, radii and rebuilt axis ends of a pass in 37-segment windows are bit for bit those of
    :func:`bounds.bounding_regions` on the whole curve; the overlaps are exactly the brute-force
    overlaps of those regions over every non-adjacent pair."""
    monkeypatch.setattr(path_module, "WINDOW", 37)
    P = random_walk(400, dim, 30.0, seed=dim + 3 * closed) * scale
    path = Path(P, alpha, closed)
    assert path.n_windows > 5
    layout = passes.Layout(path, False)
    found = passes.check_once(path, layout, alpha)
    geo = found.geometry
    curve = Curve(P, alpha, closed)
    ext = bounds.segment_extents(curve, True)
    reg = bounds.bounding_regions(curve, True, ext)
    a, b = geo.ends(path.points, np.arange(path.n_segments))
    assert np.array_equal(a, reg.a) and np.array_equal(b, reg.b) and np.array_equal(geo.rad, reg.radius)
    lo, hi = boxes32(reg.a, reg.b, reg.radius)
    assert np.array_equal(geo.lo, lo) and np.array_equal(geo.hi, hi)
    if alpha != 0.5:                                # the overshoots are really exercised
        assert geo.before is not None and (geo.before > 0).any() and (geo.after > 0).any()
    m = path.n_segments
    i, j = np.triu_indices(m, 1)
    every = np.column_stack([i, j])
    every = every[layout.non_adjacent(every)]
    truth = every[regions_overlap(reg.a, reg.b, reg.radius, every)]
    assert np.array_equal(found.overlap_pairs, truth)
    assert len(truth) > 0


@pytest.mark.parametrize("dim,closed,alpha", [(3, False, 0.5), (2, True, 0.75)])
def test_refinement_the_same_in_small_windows(monkeypatch, dim, closed, alpha):
    """Refinement rounds (with carried regions and incremental passes) in 50-segment windows end with
    the same path, pairs and bound as in one window."""
    P = random_walk(500, dim, 30.0, seed=40 + dim)
    out = []
    for window in (1 << 16, 50):
        monkeypatch.setattr(path_module, "WINDOW", window)
        out.append(certify(P, alpha, closed, "split", "ignore" if alpha != 0.5 else "refine"))
    one, many = out
    assert np.array_equal(one.path.points, many.path.points)
    assert np.array_equal(one.overlap_pairs, many.overlap_pairs)
    assert one.local == many.local and one.joins_failed == many.joins_failed
    assert one.adjacent_failed == many.adjacent_failed
    assert one.max_deviation_bound == many.max_deviation_bound and one.rounds == many.rounds
    if alpha == 0.5:
        assert one.inserted_points > 0 and one.certified
