"""The non-G-code writers stream: ``--to bezier`` window by window, the JSON/CSV/SVG polylines chunk by
chunk, and the bytes are those of one document written at once, whatever the window or chunk."""

from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET

import numpy as np
import orjson
import pytest
from click.testing import CliRunner
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import toolpath.path as path_module
from tests.shapes import write_csv
from toolpath import pipeline
from toolpath.cli import cli
from toolpath.io import polyline, read_waypoints
from toolpath.io.bezier import write_bezier
from toolpath.path import Path


def zigzag(n: int, dim: int, seed: int) -> np.ndarray:
    """Monotone in x (the polygon cannot cross itself), random jumps across: sharp corners here and there
    (split into pieces) and close neighbours (refined)."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.3, 2.0, n))
    rest = np.cumsum(rng.normal(0.0, 0.6, (n, dim - 1)), axis=0)
    jump = rng.random(n) < 0.05                                   # a sharp corner every 20 points or so
    rest[jump] += rng.choice([-4.0, 4.0], (int(jump.sum()), dim - 1))
    return np.column_stack([x, rest])


def star(n: int, dim: int, seed: int, spikes: int) -> np.ndarray:
    """A closed radial contour (never crossing itself) with ``spikes`` inward spikes: sharp corners, so
    a closed path opened at one and split into pieces at the others; no spike: one closed piece."""
    rng = np.random.default_rng(seed)
    t = (np.arange(n) + rng.uniform(-0.3, 0.3, n)) * (2 * np.pi / n)
    r = 40.0 + rng.uniform(-0.05, 0.05, n)
    if spikes:
        r[rng.choice(n, spikes, replace=False)] = 25.0
    P = np.column_stack([r * np.cos(t), r * np.sin(t)])
    return P if dim == 2 else np.column_stack([P, 3.0 * np.sin(2 * t)])


def one_document(pieces, decimals) -> bytes:
    """The Bézier JSON as one orjson document of the whole curve's pieces (the writer before streaming)."""
    doc = {"alpha": pieces[0].alpha,
           "pieces": [{"closed": bool(c.closed), "segments": polyline.rounded(c.bezier, decimals)}
                      for c in pieces]}
    return orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY) + b"\n"


CASES = [("open", 2, 1, []), ("open", 3, 2, []), ("open", 2, 3, ["--decimals", "4"]),
         ("open", 3, 4, ["--decimals", "0"]), ("closed", 2, 0, []), ("closed", 3, 0, ["--decimals", "3"]),
         ("spiked", 2, 3, []), ("spiked", 3, 5, ["--decimals", "6"])]


@pytest.mark.parametrize("kind,dim,seed,extra", CASES)
def test_bezier_does_not_depend_on_the_window(monkeypatch, tmp_path, kind, dim, seed, extra):
    """``smooth --to bezier`` in windows of 64 and 16 segments (pieces ending inside windows and across
    them) writes the bytes of the whole curve's pieces as one document, which read back to its Bézier
    points."""
    P = zigzag(700, dim, seed) if kind == "open" else star(400, dim, seed, 0 if kind == "closed" else 9)
    closed = ["--closed"] if kind != "open" else []
    src = tmp_path / "in.csv"
    write_csv(src, P)
    wp = read_waypoints(str(src))
    cert = pipeline.certify_path(pipeline.prepare(wp, 0.5, bool(closed)))
    assert cert.certified
    decimals = int(extra[1]) if extra else None
    expected = one_document(cert.pieces, decimals)
    if kind == "open" or kind == "spiked":
        assert cert.n_pieces > 3 and cert.n_segments > 4 * 64      # pieces in and across windows
    else:
        assert cert.n_pieces == 1 and cert.path.closed
    doc = json.loads(expected)
    assert [p["closed"] for p in doc["pieces"]] == [kind == "closed"] * cert.n_pieces
    B = np.concatenate([np.array(p["segments"]) for p in doc["pieces"]])
    assert np.allclose(B, cert.curve.bezier, rtol=0, atol=0 if decimals is None else 0.5 * 10.0 ** -decimals + 1e-12)
    outputs = []
    for window in (1 << 16, 64, 16):
        monkeypatch.setattr(path_module, "WINDOW", window)
        out = tmp_path / f"b{window}.json"
        res = CliRunner().invoke(cli, ["smooth", str(src), "-q", "--to", "bezier", "-o", str(out),
                                       *closed, *extra])
        assert res.exit_code == 0, res.output
        outputs.append(out.read_bytes())
    assert outputs[0] == expected
    assert outputs[1] == expected and outputs[2] == expected


@pytest.mark.parametrize("window", [7, 64, 1000])
@pytest.mark.parametrize("chunk", [1, 3, 1 << 16])
def test_write_bezier_of_a_path_with_breaks_on_window_edges(window, chunk):
    """Breaks on, beside and between window edges, the last piece one segment: any window and chunk gives
    the bytes of the whole curve's pieces."""
    rng = np.random.default_rng(window)
    P = np.column_stack([np.cumsum(rng.uniform(0.5, 1.5, 200)), rng.normal(size=200)])
    breaks = [1, 6, 7, 8, 63, 64, 65, 100, 198]
    path = Path(P, 0.5, False, breaks=breaks, window=window)
    out = io.StringIO()
    write_bezier(out, path, None, chunk)
    assert out.getvalue().encode() == one_document(path.curve().pieces(), None)
    assert len(json.loads(out.getvalue())["pieces"]) == len(breaks) + 1


pieces_st = st.lists(st.tuples(arrays(np.float64, st.tuples(st.integers(0, 30), st.just(3)),
                                      elements=st.floats(-1e6, 1e6)), st.booleans()), min_size=1, max_size=4)


@settings(max_examples=60, deadline=None)
@given(pieces_st, st.sampled_from([None, 0, 3]), st.integers(1, 7))
def test_json_polyline_in_chunks_is_one_document(pieces, decimals, chunk):
    ref = orjson.dumps({"alpha": 0.5, "pieces": [{"closed": c, "points": polyline.rounded(p, decimals)}
                                                 for p, c in pieces]}, option=orjson.OPT_SERIALIZE_NUMPY)
    out = io.StringIO()
    polyline.write_json(out, pieces, 0.5, decimals, chunk)
    assert out.getvalue().encode() == ref + b"\n"


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 30), st.integers(2, 3)), elements=st.floats(-1e6, 1e6)),
       st.sampled_from([None, 2]), st.integers(1, 7))
def test_csv_in_chunks_is_one_chunk(P, decimals, chunk):
    whole, parts = io.StringIO(), io.StringIO()
    polyline.write_polyline_csv(whole, P, decimals, chunk=len(P) + 1)
    polyline.write_polyline_csv(parts, P, decimals, chunk=chunk)
    assert parts.getvalue() == whole.getvalue()
    assert whole.getvalue().count("\n") == len(P) + 1


def test_svg_in_chunks_is_one_chunk_and_draws_the_points():
    rng = np.random.default_rng(3)
    pieces = [(np.cumsum(rng.normal(size=(n, 3)), axis=0), c)
              for n, c in ((50, False), (1, False), (17, True))]
    W = rng.normal(scale=5, size=(11, 3))
    texts = []
    for chunk in (1, 2, 5, 1 << 16):
        out = io.StringIO()
        polyline.write_svg(out, pieces, W, chunk=chunk)
        texts.append(out.getvalue())
    assert texts[1:] == texts[:1] * 3
    root = ET.fromstring(texts[0])
    ns = "{http://www.w3.org/2000/svg}"
    lines = root.findall(f"{ns}polyline") + root.findall(f"{ns}polygon")
    assert [len(e.get("points").split()) for e in list(root)[1:4]] == [50, 1, 17]
    assert [e.tag for e in root][:4] == [f"{ns}{t}" for t in ("rect", "polyline", "polyline", "polygon")]
    drawn = np.array([[float(v) for v in xy.split(",")] for e in lines for xy in e.get("points").split()])
    circles = np.array([[float(c.get("cx")), float(c.get("cy"))] for c in root.findall(f"{ns}circle")])
    # Independently: one scale fits everything drawn into [40, 760], x right and y up.
    allp = np.concatenate([p[:, :2] for p, _ in pieces] + [W[:, :2]])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    s = 720.0 / (hi - lo).max()
    expect = lambda q: np.column_stack([40 + (q[:, 0] - lo[0]) * s, 760 - (q[:, 1] - lo[1]) * s])  # noqa: E731
    assert np.abs(drawn - expect(np.concatenate([p for p, _ in pieces]))).max() <= 5e-4 + 1e-9
    assert np.abs(circles - expect(W)).max() <= 5e-4 + 1e-9


@pytest.mark.parametrize("args", [["--to", "json", "--step", "0.5"], ["--to", "svg", "--count", "900"],
                                  ["--to", "json", "--decimals", "3"], ["--to", "csv", "--step", "0.3"]])
def test_cli_polylines_do_not_depend_on_the_chunk_or_window(monkeypatch, tmp_path, args):
    """Through the command line: chunks of 3 rows and windows of 16 segments, the same bytes."""
    src = tmp_path / "in.csv"
    write_csv(src, zigzag(400, 3, 7))
    outputs = []
    for chunk, window in ((polyline.CHUNK, path_module.WINDOW), (3, 16)):
        monkeypatch.setattr(polyline, "CHUNK", chunk)
        monkeypatch.setattr(path_module, "WINDOW", window)
        out = tmp_path / f"out{chunk}"
        res = CliRunner().invoke(cli, ["smooth", str(src), "-q", "-o", str(out), *args])
        assert res.exit_code == 0, res.output
        outputs.append(out.read_bytes())
    assert len(outputs[0]) > 1000 and outputs[0] == outputs[1]
