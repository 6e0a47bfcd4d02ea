"""Windows of a path: the same segments as the whole curve, and the same certificate."""

from __future__ import annotations

import numpy as np
import pytest

import toolpath.path as path_module
from tests.conftest import random_walk
from tests.shapes import hairpin, tight_spiral
from toolpath.certify import certify
from toolpath.errors import NotCertifiedError
from toolpath.curve import Curve
from toolpath.path import Path


@pytest.mark.parametrize("closed", [False, True])
def test_windows_are_the_segments_of_the_whole_curve(closed):
    P = random_walk(3000, 3, 100.0, seed=5)
    br = [] if closed else [1, 511, 512, 1024, 1500, 2998]     # breaks on and beside window edges
    whole = Curve(P, 0.5, closed, breaks=br)
    path = Path(P, 0.5, closed, breaks=br, window=512)
    assert path.n_windows == -(-whole.n_segments // 512)
    B = np.concatenate([c.bezier for _, c in path.windows()])
    assert np.array_equal(B, whole.bezier)
    rng = np.random.default_rng(0)
    seg, t = rng.integers(0, whole.n_segments, 2000), rng.uniform(size=2000)
    for sg in (seg, np.sort(seg)):                                # any order, and along the path
        for order in (0, 1, 2, 3):
            ref = whole.segment_eval(sg, t, order)
            assert np.array_equal(path.segment_eval(sg, t, order), ref)
            for f in (path, whole):                               # written into a given buffer
                buf = np.full((len(sg) + 2, 3), np.nan)
                assert f.segment_eval(sg, t, order, out=buf[1:-1]) is not None
                assert np.array_equal(buf[1:-1], ref) and np.isnan(buf[[0, -1]]).all()
    assert np.array_equal(path.coef(1030, 1100), whole.coef(1030, 1100))


@pytest.mark.parametrize("dim,closed,alpha", [(2, False, 0.5), (3, False, 0.5), (2, True, 0.5),
                                              (3, True, 0.5), (2, False, 0.75), (3, True, 0.75)])
def test_certificate_does_not_depend_on_the_window(monkeypatch, dim, closed, alpha):
    """Certifying window by window (64 segments) finds exactly what one window finds: the same
    corners, overlaps, split-corner joins, adjacent hull failures and refinement."""
    P = random_walk(700, dim, 30.0, seed=dim + 10 * closed)
    results = []
    for window in (1 << 16, 64):
        monkeypatch.setattr(path_module, "WINDOW", window)
        cert = certify(P, alpha, closed, "split", "report")
        results.append(cert)
        assert cert.path.n_windows == -(-cert.n_segments // window)
    one, many = results
    assert np.array_equal(one.path.points, many.path.points)
    assert np.array_equal(one.overlap_pairs, many.overlap_pairs)
    assert one.local == many.local
    assert one.joins_failed == many.joins_failed
    assert one.adjacent_failed == many.adjacent_failed
    assert one.max_deviation_bound == many.max_deviation_bound
    assert len(one.overlap_pairs) > 0                        # the walk really has something to find


def test_refinement_does_not_depend_on_the_window(monkeypatch):
    """A spiral with a hairpin: corners split and overlaps refined the same way in windows of 16."""
    spiral = tight_spiral(turns=6, n=120)
    pin, _ = hairpin(25.0, 12)
    P = np.vstack([spiral, spiral[-1] + 40 + pin])
    out = []
    for window in (1 << 16, 16):
        monkeypatch.setattr(path_module, "WINDOW", window)
        out.append(certify(P, 0.5, False, "split", "refine"))
    one, many = out
    assert one.certified and one.inserted_points > 0 and one.n_pieces > 1
    assert np.array_equal(one.path.points, many.path.points)
    assert np.array_equal(one.path.breaks, many.path.breaks)
    assert (one.inserted_points, one.rounds) == (many.inserted_points, many.rounds)


@pytest.mark.parametrize("seed", range(12))
def test_incremental_rounds_find_what_full_rounds_find(monkeypatch, seed):
    """After a refinement round only pairs with a changed segment are re-tested (global rule and hull
    tests at split corners, or of all adjacent pairs at α ≠ ½): the outcome (points, rounds, inserted
    points, failures) equals re-testing every pair every round. Spirals (seeds 0–7), and rough walks
    split at many corners, one of which fails its hull test at first (8–11; 11 at α = 0.7)."""
    import toolpath.passes as passes
    rng = np.random.default_rng(seed)
    dim = 2 + seed % 2
    alpha = 0.7 if seed == 11 else 0.5
    if seed < 8:
        spiral = tight_spiral(turns=int(rng.integers(4, 8)), n=int(rng.integers(40, 80)),
                              pitch=float(rng.uniform(0.3, 0.8)))
        P = spiral if dim == 2 else np.column_stack([spiral, np.linspace(0, rng.uniform(0, 3), len(spiral))])
        P = P + rng.normal(scale=0.02, size=P.shape)
    else:
        # 3D (2D walks cross themselves); on these a split corner fails its hull test in round 0
        P = random_walk(300, 3, 100.0, seed=100 + (8, 12, 17, 19)[seed - 8])
    real = passes.check_once
    out, patched = [], []
    for incremental in (False, True):                        # every pair every round / changed ones
        with monkeypatch.context() as m:
            if not incremental:
                m.setattr(passes, "check_once", lambda path, layout, alpha, changed=None,
                          carried=None: real(path, layout, alpha, None, None))
            else:
                m.setattr(passes, "INCREMENTAL_SHARE", 1.0)
                real_patch = passes._patch         # None: it could not serve, the windows did
                m.setattr(passes, "_patch", lambda *a: (r := real_patch(*a), r is None or patched.append(1))[0])
            try:
                cert = certify(P, alpha, False, "split", "refine")
                out.append((cert.path.points, cert.rounds, cert.inserted_points, cert.certified,
                            cert.joins_failed, cert.adjacent_failed, cert.overlap_pairs.tolist()))
            except NotCertifiedError as e:
                out.append(str(e))
    if isinstance(out[0], str):
        assert out[0] == out[1]
        return
    assert np.array_equal(out[0][0], out[1][0]) and out[0][1:] == out[1][1:]
    assert out[0][1] >= 1 and out[0][2] > 0                 # refined, then checked incrementally
    if seed >= 8:                # every round after the first computed only the changed segments' regions
        assert len(patched) == out[0][1]
    assert out[0][3] or seed == 11


@pytest.mark.parametrize("args", [["--step", "0.7"], ["--count", "5000"], []])
def test_cli_output_does_not_depend_on_the_window(monkeypatch, tmp_path, args):
    """smooth (default repairs: pieces and refinement) and check give the same bytes when the path is
    processed in windows of 256 segments as in one window."""
    from click.testing import CliRunner

    from tests.shapes import write_csv
    from toolpath.cli import cli
    src = tmp_path / "walk.csv"
    write_csv(src, random_walk(3000, 3, 30.0, seed=8))
    outputs = []
    for window in (1 << 16, 256):
        monkeypatch.setattr(path_module, "WINDOW", window)
        out = tmp_path / f"out{window}.csv"
        res = CliRunner().invoke(cli, ["smooth", str(src), "-q", "-o", str(out), *args])
        assert res.exit_code == 0, res.output
        chk = CliRunner().invoke(cli, ["check", str(src), "--json"])
        assert chk.exit_code == 4                            # a random walk has corners
        outputs.append((out.read_bytes(), chk.output))
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize("seed", range(30))
def test_segments_curve_has_the_paths_segments(seed):
    """The curve of a few segments (runs with one real neighbour each side, throw-away edges between
    breaks) has exactly their Bézier points: open and closed paths, corners inside, at and next to runs,
    runs at both ends and across the wrap."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(8, 200))
    closed = seed % 3 == 0
    P = random_walk(n, 2 + seed % 2, 10.0, seed=seed)
    breaks = [] if closed else np.unique(rng.integers(1, n - 1, int(rng.integers(0, n // 3 + 1))))
    path = Path(P, float(rng.choice([0.5, 0.0, 1.0, 0.3])), closed, breaks=breaks)
    whole = path.curve().bezier
    m = path.n_segments
    picks = [np.unique(rng.integers(0, m, int(rng.integers(1, m + 1)))), np.array([0, m - 1]),
             np.arange(m), np.array([int(rng.integers(m))])]
    for segs in picks:
        curve, local = path.segments_curve(segs)
        assert np.array_equal(curve.bezier[local], whole[segs]), (seed, segs)


@pytest.mark.parametrize("seed, alpha, closed", [(108, 0.5, False), (112, 0.7, False), (7, 0.5, True),
                                                  (3, 0.5, False)])
def test_incremental_pass_equals_a_full_pass(monkeypatch, seed, alpha, closed):
    """Every incremental pass (regions of the changed segments only, the rest carried over and
    renumbered) gives the very regions, deviation bounds, local flags and findings of a full pass over
    the same path."""
    import toolpath.passes as passes
    real = passes.check_once
    compared = []

    def both(path, layout, alpha_, changed=None, carried=None):
        before = len(patched)
        out = real(path, layout, alpha_, changed, carried)
        if carried is not None and changed is not None and len(changed) < 0.2 * path.n_segments:
            assert len(patched) == before + 1                # took the incremental path, no fallback
            full = real(path, layout, alpha_, None, None)
            g, h = out.geometry, full.geometry
            for name in ("lo", "hi", "rad", "dev", "local"):
                assert np.array_equal(getattr(g, name), getattr(h, name))
            assert np.array_equal(np.hstack(g.ends(path.points, np.arange(path.n_segments))),
                                  np.hstack(h.ends(path.points, np.arange(path.n_segments))))
            assert out.local == full.local and np.array_equal(out.overlap_pairs, full.overlap_pairs)
            assert out.max_deviation_bound == full.max_deviation_bound
            assert out.joins_failed == [p for p in full.joins_failed if any(q in set(changed.tolist()) for q in p)]
            compared.append(len(changed))
        return out

    monkeypatch.setattr(passes, "check_once", both)
    real_patch, patched = passes._patch, []         # None: it could not serve, the windows did
    monkeypatch.setattr(passes, "_patch", lambda *a: (r := real_patch(*a), r is None or patched.append(1))[0])
    P = random_walk(300, 3, 100.0, seed=seed)
    if closed:
        P = np.vstack([P, P[0] + [0.3, -0.2, 0.1]])
    try:
        certify(P, alpha, closed, "split", "refine")
    except NotCertifiedError:
        pass
    assert compared                                          # incremental passes ran and were compared


def test_window_curves_kept_are_the_last_two_asked_for(monkeypatch):
    """Window curves are cached two at a time, least recently asked for dropped first; a kept curve is
    the one a fresh build gives."""
    from toolpath import path as path_module
    P = random_walk(300, 3, 30.0, seed=9)
    p = Path(P, 0.5, window=100)
    built = []
    original = path_module.Path._build
    monkeypatch.setattr(path_module.Path, "_build", lambda self, s, e: built.append(s) or original(self, s, e))
    for k in (0, 1, 0, 1, 2, 0, 1):
        curve = p.window_curve(k)
        assert np.array_equal(curve.bezier, original(p, 100 * k, min(p.n_segments, 100 * (k + 1))).bezier)
    # Window 0 was built with the path. 2 dropped 0 (1 had been asked for last), then 0 dropped 1.
    assert built == [100, 200, 0, 100]
