"""Arc-length inverse and tolerance placement against independent computations (issue 21).

Fast (a few seconds), so that ``tools/mutation.py`` can run them for every mutant of ``arclength.py``
(there with ``TOOLPATH_NO_KERNEL=1``: the numpy form of the inverse; here with whatever is built).
Arc lengths come from ``scipy.integrate.quad`` of ``|C'(t)|``, curve points from de Casteljau.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from tests.conftest import random_walk
from tests.geometry_util import bezier_points
from toolpath.arclength import ArcLength
from toolpath.chords import tolerance_polyline
from toolpath.sampling import sample_count, sample_path, sample_step
from toolpath.certify import certify
from toolpath.curve import Curve


def _speed(b, t):
    d0, d1, d2 = 3 * (b[1] - b[0]), 3 * (b[2] - b[1]), 3 * (b[3] - b[2])
    return float(np.linalg.norm((1 - t) ** 2 * d0 + 2 * t * (1 - t) * d1 + t * t * d2))


def _casteljau(b, t):
    p = list(b)
    while len(p) > 1:
        p = [(1 - t) * x + t * y for x, y in zip(p, p[1:])]
    return p[0]


def _lengths(B):
    return np.array([quad(lambda t, b=b: _speed(b, t), 0, 1, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
                     for b in B])


def _point_at(B, seg_len, s):
    """The point at arc length s of the Bézier chain B (quad + brentq)."""
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(B) - 1))
    r = s - cum[i]
    if r <= 0:
        return B[i][0].copy()
    if r >= seg_len[i]:
        return B[i][3].copy()
    t = brentq(lambda x: quad(lambda y: _speed(B[i], y), 0, x, epsabs=1e-13, epsrel=1e-12)[0] - r, 0, 1,
               xtol=1e-15)
    return _casteljau(B[i], t)


# Speeds varying by 30x within the path; α = 1 also has near-zero speeds (Theorem 1).
_CASES = [(random_walk(9, 2, 30.0, 3), 0.5, False), (random_walk(8, 3, 30.0, 4), 0.5, True),
          (random_walk(9, 2, 5.0, 5), 1.0, False), (random_walk(7, 3, 5.0, 6), 0.75, False)]


@pytest.mark.parametrize("case", range(len(_CASES)))
@pytest.mark.parametrize("window", [3, 4096])
def test_locate_and_points_at_arc_length_against_quadrature(case, window):
    P, alpha, closed = _CASES[case]
    c = Curve(P, alpha=alpha, closed=closed)
    L = _lengths(c.bezier)
    arc = ArcLength(c, window=window)             # window 3: several windows, their offsets matter
    assert abs(arc.total - L.sum()) <= 1e-11 * L.sum()
    np.testing.assert_allclose(arc.segment_lengths, L, rtol=1e-11, atol=0)
    s = np.concatenate([np.random.default_rng(case).uniform(0, L.sum(), 25), np.cumsum(L)[:-1],
                        [0.0, L.sum()]])
    seg, t = arc.locate(s)
    assert np.all((t >= 0) & (t <= 1)) and np.all((seg >= 0) & (seg < c.n_segments))
    want = np.array([_point_at(c.bezier, L, x) for x in s])
    got = np.array([_casteljau(c.bezier[i], x) for i, x in zip(seg, t)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * L.sum())
    np.testing.assert_allclose(arc.points(s), want, rtol=0, atol=1e-9 * L.sum())
    n = 11
    np.testing.assert_allclose(arc.multiples(L.sum() / (n - 1), n)[:-1],
                               [_point_at(c.bezier, L, k * L.sum() / (n - 1)) for k in range(n - 1)],
                               rtol=0, atol=1e-9 * L.sum())


def _split_case():
    P = np.array([[0, 0], [10, 0], [12, 5], [3, 1], [2, 8], [9, 9], [2, 10]], dtype=float)
    cert = certify(P, corners="split", overlaps="refine")
    assert cert.certified and cert.n_pieces == 3
    return cert


@pytest.mark.parametrize("form", ["pieces", "path", "curve"])
def test_count_over_split_paths_against_quadrature(form):
    cert = _split_case()
    Ls = [_lengths(p.bezier) for p in cert.pieces]
    chain = np.concatenate([p.bezier for p in cert.pieces])
    L = np.concatenate(Ls)
    n = 15
    src = {"pieces": cert.pieces, "path": cert.path, "curve": cert.curve}[form]
    s = sample_path(src, count=n)
    want = np.array([_point_at(chain, L, k * L.sum() / (n - 1)) for k in range(n)])
    assert abs(s.length - L.sum()) <= 1e-11 * L.sum()
    np.testing.assert_allclose(s.points, want, rtol=0, atol=1e-9 * L.sum())
    np.testing.assert_allclose(sample_count(cert.curve, n), want, rtol=0, atol=1e-9 * L.sum())
    if form != "curve":
        # Sample k (at arc length k·L/(n − 1)) belongs to the piece holding that length, the last one
        # to the last piece: the bounds split the polyline there.
        first = np.concatenate([[0.0], np.cumsum([x.sum() for x in Ls])])
        which = np.minimum(np.searchsorted(first, np.arange(n) * L.sum() / (n - 1), side="right") - 1, 2)
        which[-1] = 2
        starts = np.searchsorted(which, np.arange(3))
        assert s.bounds.tolist() == np.column_stack([starts, np.append(starts[1:], n)]).tolist()


@pytest.mark.parametrize("form", ["pieces", "path"])
def test_step_over_split_paths_against_quadrature(form):
    cert = _split_case()
    S = 1.3
    s = sample_path(cert.pieces if form == "pieces" else cert.path, step=S)
    want = []
    for p in cert.pieces:
        L = _lengths(p.bezier)
        want += [_point_at(p.bezier, L, j * S) for j in range(int(np.ceil(L.sum() / S)))]
    want.append(cert.pieces[-1].bezier[-1, 3])
    np.testing.assert_allclose(s.points, np.array(want), rtol=0, atol=1e-9 * 100)
    L = _lengths(cert.pieces[-1].bezier).sum()
    assert abs(s.last_step - (L - S * (np.ceil(L / S) - 1))) <= 1e-9
    pts, last = sample_step(cert.pieces[0], S)
    L0 = _lengths(cert.pieces[0].bezier).sum()
    assert len(pts) == int(np.ceil(L0 / S)) + 1 and abs(last - (L0 - S * (np.ceil(L0 / S) - 1))) <= 1e-9


def _chord_error(curve, u, P, per=64):
    """Largest distance of dense curve points between consecutive vertices to their chord."""
    worst = 0.0
    for k in range(len(u) - 1):
        x = np.linspace(u[k], u[k + 1], per + 1)
        X = curve(x)
        a, b = P[k], P[k + 1]
        d = b - a
        t = np.clip(((X - a) @ d) / max(d @ d, 1e-300), 0, 1)
        worst = max(worst, float(np.linalg.norm(X - (a + t[:, None] * d), axis=1).max()))
    return worst


def _sqrt_kappa_integral(B):
    """∫√κ ds over Bézier segments by quad (κ from B' and B'' directly)."""
    def f(t, b):
        d0, d1, d2 = 3 * (b[1] - b[0]), 3 * (b[2] - b[1]), 3 * (b[3] - b[2])
        v = (1 - t) ** 2 * d0 + 2 * t * (1 - t) * d1 + t * t * d2
        a = 2 * ((1 - t) * (d1 - d0) + t * (d2 - d1))
        sp = np.linalg.norm(v)
        cr = np.sqrt(max((v @ v) * (a @ a) - (v @ a) ** 2, 0.0))
        return np.sqrt(cr / sp ** 3) * sp if sp > 0 else 0.0
    return sum(quad(f, 0, 1, args=(b,), limit=200, epsabs=1e-12)[0] for b in B)


@pytest.mark.parametrize("case", range(3))
def test_tolerance_polyline_meets_its_tolerance_and_is_near_the_optimum(case):
    cert = _split_case() if case == 0 else None
    c = cert.curve if case == 0 else Curve(*_CASES[case][:1], alpha=_CASES[case][1], closed=_CASES[case][2])
    diag = float(np.linalg.norm(np.ptp(c.points, axis=0)))
    for tol in (1e-2 * diag, 1e-4 * diag):
        P, u, opt = tolerance_polyline(c, tol)
        assert np.all(np.diff(u) > 0) and u[0] == 0 and u[-1] == c.n_segments
        np.testing.assert_allclose(P, c(u), atol=1e-12 * diag)   # vertices on the curve
        assert set(c.piece_offsets.tolist()) <= set(u.tolist())                 # corners are vertices
        err = _chord_error(c, u, P)
        assert err <= tol * (1 + 1e-9)
        # Independent optimum ∫√(κ/(8 tol)) ds; the polyline is within 25% of it (plus one chord a piece).
        independent = _sqrt_kappa_integral(c.bezier) / np.sqrt(8 * tol)
        assert abs(opt - independent) <= 0.02 * independent + 1
        assert len(P) - 1 <= 1.25 * independent + 2 * c.n_pieces
        assert err >= 0.3 * tol                     # not wastefully dense either


def test_bezier_points_of_the_oracle_match_curve_evaluation():
    # The independent de Casteljau agrees with the package's evaluation at its own parameters.
    c = Curve(random_walk(6, 2, 4.0, 9))
    X = bezier_points(c.bezier, 8)
    u = (np.arange(c.n_segments)[:, None] + np.linspace(0, 1, 9)[None, :]).ravel()
    np.testing.assert_allclose(c(u).reshape(X.shape), X, atol=1e-12)
