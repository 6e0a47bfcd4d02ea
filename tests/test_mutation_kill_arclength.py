"""Kill tests for the mutants of the arc-length inverse and the samplers (issue 21: ``python tools/mutation.py
--file sampling.py --file arclength.py --file arcwindow.py``, run there with ``TOOLPATH_NO_KERNEL=1``).

Every expectation is computed here, independently of the package: arc lengths by ``scipy.integrate.quad``
of ``|C'(t)|`` and their inverse by ``brentq``, curve points by de Casteljau on the Bézier control points,
chord errors by dense sampling, ∫√κ ds by quad. Fast (seconds).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from tests.conftest import random_walk
from tests.test_mutation_guards_arclength import (_casteljau, _lengths, _point_at, _speed, _split_case,
                                                  _sqrt_kappa_integral)
from toolpath import arclength, arcwindow
from toolpath.arclength import ArcLength
from toolpath.curve import Curve
from toolpath.sampling import sample_count, sample_path

# A 2D walk whose ends are *not* reproduced exactly by evaluating the curve at s = 0 and s = total (the
# polynomial form rounds there by a few ulps), and a closed 3D one.
_OPEN = Curve(random_walk(9, 2, 30.0, 3))
_CLOSED = Curve(random_walk(8, 3, 30.0, 4), alpha=0.75, closed=True)


def _end(curve):
    return curve.points[0] if curve.closed else curve.points[-1]


def _distance_to_polyline(X, P):
    """Distance of every point of X to the polyline through P (all chords)."""
    a, d = P[:-1], np.diff(P, axis=0)
    t = np.clip(np.einsum("xkd,kd->xk", X[:, None, :] - a[None], d) / np.einsum("kd,kd->k", d, d), 0, 1)
    return np.linalg.norm(X[:, None, :] - (a[None] + t[..., None] * d[None]), axis=2).min(axis=1)


# --- sample_count / sample_path(count=...) --------------------------------------------------------
@pytest.mark.parametrize("curve", [_OPEN, _CLOSED], ids=["open", "closed"])
def test_count_of_two_is_exactly_the_two_ends_and_fewer_are_refused(curve):
    for pts in (sample_count(curve, 2), sample_path(curve, count=2).points, sample_path([curve], count=2).points):
        assert pts.shape == (2, curve.dim)
        assert np.array_equal(pts[0], curve.points[0]) and np.array_equal(pts[1], _end(curve))
    for n in (1, 0, -3):
        with pytest.raises(ValueError, match="at least 2"):
            sample_count(curve, n)
        with pytest.raises(ValueError, match="at least 2"):
            sample_path(curve, count=n)
        with pytest.raises(ValueError, match="at least 2"):
            sample_path([curve, curve], count=n)


@pytest.mark.parametrize("curve", [_OPEN, _CLOSED], ids=["open", "closed"])
def test_count_ends_are_the_waypoints_themselves(curve):
    # The curve evaluated at arc lengths 0 and total is a few ulps off its ends here; the samplers pin
    # them to the first and last waypoint, bit for bit.
    arc = ArcLength(curve)
    seg, t = arc.locate(np.array([0.0, arc.total]))
    X = np.array([_casteljau(curve.bezier[i], x) for i, x in zip(seg, t)])
    if curve is _OPEN:
        assert not np.array_equal(X[1], _end(curve))       # the case is the one it is meant to be
    for pts in (sample_count(curve, 9), sample_path(curve, count=9).points):
        assert np.array_equal(pts[0], curve.points[0]) and np.array_equal(pts[-1], _end(curve))
    cert = _split_case()
    pts = sample_path(cert.pieces, count=9).points
    assert np.array_equal(pts[0], cert.pieces[0].points[0]) and np.array_equal(pts[-1], _end(cert.pieces[-1]))


def test_counts_beyond_the_sample_limit_are_refused_before_any_work():
    # 10^15 points: refused with the number it would write (a mutant that skips the check runs out of
    # memory at once instead).
    for call in (lambda: sample_count(_OPEN, 10 ** 15), lambda: sample_path(_OPEN, count=10 ** 15),
                 lambda: sample_path([_CLOSED, _CLOSED], count=10 ** 15)):
        with pytest.raises(ValueError, match="would write"):
            call()


def test_the_modes_exclude_each_other():
    for options in (dict(step=1.0, count=5), dict(step=1.0, tolerance=0.1), dict(count=5, tolerance=0.1),
                    dict(step=1.0, count=5, tolerance=0.1)):
        with pytest.raises(ValueError, match="exclude each other"):
            sample_path(_OPEN, **options)


def test_a_count_sample_exactly_at_a_corner_starts_the_next_piece():
    # Two curves of bitwise equal length (integer waypoints, the second translated by an integer): with
    # 2q + 1 samples, sample q falls exactly on the corner, at the start of the second piece: its
    # samples are those at arc lengths in [its start, its end), the last sample the whole path's end.
    P = np.array([[0, 0], [3, 4], [7, 5], [10, 0]], float)
    c1, c2 = Curve(P), Curve(P + [10.0, 0.0])
    L = _lengths(c1.bezier).sum()
    assert ArcLength(c1).total == ArcLength(c2).total
    for q in (1, 2, 3):
        s = sample_path([c1, c2], count=2 * q + 1)
        assert s.bounds.tolist() == [[0, q], [q, 2 * q + 1]]
        want = [_point_at(c1.bezier, _lengths(c1.bezier), k * L / q) for k in range(q)] + \
               [_point_at(c2.bezier, _lengths(c2.bezier), k * L / q) for k in range(q)] + [c2.points[-1]]
        np.testing.assert_allclose(s.points, want, rtol=0, atol=1e-12 * L)
    # Two samples: the first piece holds the start, the second the end. Three curves, three samples (at
    # 0, 1.5 L and 3 L): one in each.
    assert sample_path([c1, c2], count=2).bounds.tolist() == [[0, 1], [1, 2]]
    c3 = Curve(P + [20.0, 0.0])
    s = sample_path([c1, c2, c3], count=3)
    assert s.bounds.tolist() == [[0, 1], [1, 2], [2, 3]]
    np.testing.assert_allclose(s.points, [P[0], _point_at(c2.bezier, _lengths(c2.bezier), L / 2), c3.points[-1]],
                               rtol=0, atol=1e-12 * L)


# --- sample_path(step=...) and sample_path(tolerance=...): the pieces' bounds ------------------------
def _check_piece_bounds(s, corners, shared):
    """Bounds (start, stop) per piece: the piece's first point is its corner, consecutive pieces share
    their corner (``shared``) and the last stop is the end of the polyline."""
    b = s.bounds
    assert b.shape == (len(corners) - 1, 2) and b[0, 0] == 0 and b[-1, 1] == len(s.points)
    if shared:
        assert np.array_equal(b[1:, 0], b[:-1, 1] - 1)
    for (lo, hi), a, z in zip(b, corners[:-1], corners[1:]):
        np.testing.assert_allclose(s.points[lo], a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.points[hi - 1], z, rtol=0, atol=1e-12)


@pytest.mark.parametrize("form", ["pieces", "path", "curve"])
def test_step_bounds_and_every_pieces_last_step_against_quadrature(form):
    cert = _split_case()
    S = 1.3
    s = sample_path({"pieces": cert.pieces, "path": cert.path, "curve": cert.curve}[form], step=S)
    corners = [p.points[0] for p in cert.pieces] + [_end(cert.pieces[-1])]
    _check_piece_bounds(s, corners, shared=True)
    L = np.array([_lengths(p.bezier).sum() for p in cert.pieces])
    want = L - S * (np.ceil(L / S) - 1)
    np.testing.assert_allclose(s.last_steps, want, rtol=0, atol=1e-9)
    assert s.last_step == s.last_steps[-1] and abs(s.length - L.sum()) <= 1e-11 * L.sum()


@pytest.mark.parametrize("form", ["pieces", "path", "curve"])
def test_tolerance_sampling_of_split_paths_against_dense_sampling(form):
    cert = _split_case()
    src = {"pieces": cert.pieces, "path": cert.path, "curve": cert.curve}[form]
    corners = [p.points[0] for p in cert.pieces] + [_end(cert.pieces[-1])]
    P = np.concatenate([p.points for p in cert.pieces])
    diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    kappa = sum(_sqrt_kappa_integral(p.bezier) for p in cert.pieces)
    for tol in (None, 2e-3 * diag):
        s = sample_path(src, tolerance=tol)
        want_tol = 1e-3 * diag if tol is None else tol        # the default: 1e-3 of the waypoints' diagonal
        assert s.tolerance == pytest.approx(want_tol, rel=1e-15)
        _check_piece_bounds(s, corners, shared=True)
        # Every piece's polyline stays within the tolerance of that piece's curve (dense points of its
        # Bézier segments).
        for (lo, hi), p in zip(s.bounds, cert.pieces):
            X = np.array([_casteljau(b, x) for b in p.bezier for x in np.linspace(0, 1, 301)])
            assert _distance_to_polyline(X, s.points[lo:hi]).max() <= want_tol * (1 + 1e-9)
        # ∫√(κ/(8·tol)) ds summed over the pieces (the package's own integral is 4e-4 below quad's).
        assert s.vertex_optimum == pytest.approx(kappa / np.sqrt(8 * want_tol), rel=2e-3)
        assert s.length == pytest.approx(sum(_lengths(p.bezier).sum() for p in cert.pieces), rel=1e-11)


# --- ArcLength.locate ------------------------------------------------------------------------------
def test_locate_on_a_fresh_arclength_and_of_any_shape():
    L = _lengths(_OPEN.bezier)
    s = np.array([[0.3, 7.0, 11.5], [L.sum() * 0.5, 2.0, L.sum()]])
    want = np.array([_point_at(_OPEN.bezier, L, x) for x in s.ravel()]).reshape(2, 3, 2)
    for window in (3, 4096):
        seg, t = ArcLength(_OPEN, window=window).locate(s)          # nothing asked of it before
        assert seg.shape == t.shape == (2, 3)
        got = np.array([_casteljau(_OPEN.bezier[i], x) for i, x in zip(seg.ravel(), t.ravel())]).reshape(2, 3, 2)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * L.sum())
        # A Python number, a list and integers are arc lengths too.
        arc = ArcLength(_OPEN, window=window)
        for x in (7.0, [7.0], np.array([7])):
            seg, t = arc.locate(x)
            assert seg.shape == t.shape == (1,)
            np.testing.assert_allclose(_casteljau(_OPEN.bezier[seg[0]], t[0]), want[0, 1], atol=1e-9 * L.sum())
        seg, t = arc.locate(s, np.zeros(1))                          # a low part broadcast to s
        assert seg.shape == (2, 3)


@pytest.mark.parametrize("window", [3, 4096])
def test_locate_returns_the_segment_whose_arc_length_interval_holds_s(window):
    # s in [cumulative[k], cumulative[k + 1]) is on segment k; at a window's first segment exactly at its
    # start (t = 0), not at the end of the window before.
    arc = ArcLength(_OPEN, window=window)
    cum = arc.cumulative
    starts = np.arange(0, _OPEN.n_segments, window)
    seg, t = arc.locate(cum[starts])
    assert seg.tolist() == starts.tolist() and np.all(t <= 1e-12)
    s = np.random.default_rng(1).uniform(0, arc.total, 200)
    seg, t = arc.locate(s)
    assert np.all(cum[seg] <= s) and np.all(s <= cum[seg + 1])
    # Within the segment, the arc length from its start to t equals s − cumulative[seg] (quad).
    for i, x, y in zip(seg[:20], t[:20], s[:20]):
        r = quad(lambda u, b=_OPEN.bezier[i]: _speed(b, u), 0, x, epsabs=1e-13, epsrel=1e-13)[0]
        assert abs(r - (y - cum[i])) <= 1e-10 * arc.total


# --- the numpy inverse (toolpath.arcwindow._Window), whatever kernel is built --------------------------
_INVERSE_CASES = [(random_walk(9, 2, 30.0, 3), 0.5, False), (random_walk(8, 3, 30.0, 4), 0.5, True),
                  (random_walk(9, 2, 5.0, 5), 1.0, False), (random_walk(7, 3, 5.0, 6), 0.75, False)]


@pytest.fixture
def numpy_inverse(monkeypatch):
    """ArcLength builds the numpy windows (:class:`_Window`), not the compiled ones."""
    monkeypatch.setattr(arclength, "_KERNEL", None)


def _arc_to(b, t):
    """Arc length of the Bézier segment b from 0 to t (quad)."""
    return quad(lambda u: _speed(b, u), 0, t, epsabs=1e-13, epsrel=1e-13, limit=200)[0]


def _case(case):
    """Curve number ``case``, its segment lengths (quad) and their prefix sums."""
    P, alpha, closed = _INVERSE_CASES[case]
    c = Curve(P, alpha=alpha, closed=closed)
    L = _lengths(c.bezier)
    return c, L, np.concatenate([[0.0], np.cumsum(L)])


def _assert_forward(c, cum, s, seg, t, atol):
    """Checked forwards: the arc length (quad) from the start of segment seg to t is s − cum[seg]."""
    got = np.array([_arc_to(c.bezier[i], x) for i, x in zip(seg, t)])
    np.testing.assert_allclose(got, s - cum[seg], rtol=0, atol=atol)


@pytest.mark.parametrize("case", range(len(_INVERSE_CASES)))
def test_inverse_at_any_scale_to_1e_12_of_the_length(case, numpy_inverse):
    # The same curve scaled by powers of two (exact): the inverse's tolerances are relative to the
    # panels, so its samples scale with it. Checked forwards: the arc length (quad, on the unscaled
    # segment) from the start of the segment found to its t is s less the segments before, to within
    # 1e-12 of the length (measured: 5e-14 at every scale).
    P, alpha, closed = _INVERSE_CASES[case]
    c0, L, cum = _case(case)
    s = np.concatenate([np.random.default_rng(case).uniform(0, L.sum(), 12), cum[1:-1], [0.0, L.sum()]])
    for scale in (2.0 ** -500, 2.0 ** -30, 1.0, 2.0 ** 400):
        arc = ArcLength(Curve(P * scale, alpha=alpha, closed=closed), window=3)
        seg, t = arc.locate(s * scale)
        assert np.all((t >= 0) & (t <= 1)) and np.all((seg >= 0) & (seg < c0.n_segments))
        _assert_forward(c0, cum, s, seg, t, 1e-12 * L.sum())


@pytest.mark.parametrize("case", range(len(_INVERSE_CASES)))
def test_inverse_guess_is_close_and_newton_finishes_in_one_full_step_for_most(case, numpy_inverse,
                                                                               monkeypatch):
    # The piecewise cubic guess is within 5e-3 of the solution in the panel's x ∈ [−1, 1] (measured:
    # 2e-3), and after the cheap step and one full Newton step at most 8 % of the samples iterate on
    # (measured: 0 to 4.3 %): counted as the columns the series is evaluated at after the first two
    # evaluations (the cheap step's truncated series, the full step), all samples in each.
    guesses, columns = [], []
    newton, clenshaw = arcwindow._Window._newton, arcwindow._clenshaw_rows

    def recorded_newton(self, p, r, x, *args, **kw):
        g = x.copy()
        out = newton(self, p, r, x, *args, **kw)
        guesses.append((g, out.copy()))
        return out

    def counted(F, x):
        columns.append(np.size(x))
        return clenshaw(F, x)

    monkeypatch.setattr(arcwindow._Window, "_newton", recorded_newton)
    monkeypatch.setattr(arcwindow, "_clenshaw_rows", counted)
    P, alpha, closed = _INVERSE_CASES[case]
    arc = ArcLength(Curve(P, alpha=alpha, closed=closed))
    s = np.random.default_rng(case).uniform(0, arc.total, 2000)
    columns.clear()
    arc.locate(s)
    (g, x), = guesses
    assert np.abs(g - x).max() <= 5e-3
    assert columns[:2] == [2000, 2000] and sum(columns[2:]) <= 0.08 * 2000


def test_inverse_of_more_samples_than_one_block(numpy_inverse):
    # 70 000 samples: more than two of the inverse's blocks of 2^15; every one is where locating it
    # alone puts it, and a spread of them (in every block) is checked forwards against quad.
    c, L, cum = _case(0)
    s = np.random.default_rng(7).uniform(0, L.sum(), 70_000)
    arc = ArcLength(c)
    seg, t = arc.locate(s)
    pick = np.arange(0, len(s), 997)
    seg1, t1 = np.transpose([np.concatenate(arc.locate(s[k:k + 1])) for k in pick])
    assert np.array_equal(seg[pick], seg1) and np.allclose(t[pick], t1, rtol=0, atol=1e-13)
    _assert_forward(c, cum, s[pick], seg[pick], t[pick], 1e-12 * L.sum())


@pytest.mark.parametrize("window", [3, 4096])
def test_arc_lengths_outside_the_curve_are_clipped_to_its_ends(window, numpy_inverse):
    # Below 0: the start; beyond the length: the end (ArcLength.locate's contract), in every window form.
    for P, alpha, closed in _INVERSE_CASES[:3]:
        c = Curve(P, alpha=alpha, closed=closed)
        arc = ArcLength(c, window=window)
        seg, t = arc.locate(np.array([-5.0, -1e-300, arc.total * (1 + 1e-9), arc.total + 5.0]))
        got = np.array([_casteljau(c.bezier[i], x) for i, x in zip(seg, t)])
        L = arc.total
        np.testing.assert_allclose(got[:2], [c.points[0]] * 2, rtol=0, atol=1e-12 * L)
        np.testing.assert_allclose(got[2:], [_end(c)] * 2, rtol=0, atol=1e-12 * L)


def test_inverse_where_the_speed_nearly_vanishes(numpy_inverse):
    # α = 1 (speeds near zero, Theorem 1), 300 samples: every one within 2e-12 of the length (Newton's
    # tolerance is 1e-12 of the panel; measured 1.3e-13). A step accepted as final without the re-check,
    # where the curvature bound does not hold, leaves up to 1.9e-11 here.
    c, L, cum = _case(2)
    s = np.random.default_rng(0).uniform(0, L.sum(), 300)
    seg, t = ArcLength(c, window=3).locate(s)
    _assert_forward(c, cum, s, seg, t, 2e-12 * L.sum())


@pytest.mark.parametrize("case", [0, 2])
@pytest.mark.parametrize("start", ["low", "high", "random"])
def test_newton_converges_from_any_start_in_the_panel(case, start, numpy_inverse):
    # The bracketed Newton iteration (the safety net behind the guess) from the panel's ends or from
    # random points: every sample ends within 2e-12 of the length of its root (checked forwards).
    c, L, cum = _case(case)
    w = ArcLength(c)._build(0)
    w.locate(np.zeros(1), np.zeros(1))                     # the inverse's tables
    s = np.random.default_rng(case).uniform(0, L.sum(), 200)
    p = np.clip(np.searchsorted(w._phi[:-1], s, side="right") - 1, 0, w.n_panels - 1)
    r = np.clip(s - w._phi[p], 0.0, w._plen[p])
    x0 = {"low": -np.ones(len(s)), "high": np.ones(len(s)),
          "random": np.random.default_rng(1).uniform(-1, 1, len(s))}[start]
    x = w._newton(p, r, x0)
    assert np.all(np.abs(x) <= 1)
    seg, t = w._pseg[p], w._pa[p] + 0.5 * (w._pb[p] - w._pa[p]) * (x + 1.0)
    _assert_forward(c, cum, s, seg, t, 2e-12 * L.sum())


@pytest.mark.parametrize("case", [0, 2])
def test_inverse_just_inside_the_ends_of_every_segment(case, numpy_inverse):
    # Just after a segment's start and just before its end (1e-11 to 1e-5 of it), where a Newton step
    # may overshoot the panel's end: within 2e-12 of the length.
    c, L, cum = _case(case)
    d = np.array([1e-11, 1e-9, 1e-7, 1e-5])
    s = np.concatenate([cum[:-1, None] + d * L[:, None], cum[1:, None] - d * L[:, None]]).ravel()
    seg, t = ArcLength(c).locate(s)
    _assert_forward(c, cum, s, seg, t, 2e-12 * L.sum())
