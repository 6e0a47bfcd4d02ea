"""Issue 23, second sweep: silent wrong answers of certification and of the G-code's geometry.

Everything is checked against computations written here, independent of toolpath's geometry:

* **Exact rules**: the corner rule from the waypoints as fractions (angle > π/3 exactly: a·b < 0 or
  4(a·b)² < |a|²|b|²); the paper's regions (§4: half-width ¾·max lateral offset of B₁, B₂, the edge
  extended by ¾ of the axial overshoots) from the certificate's Bézier points in 80-digit mpmath, boxes
  (2D, separating axes on their corners) and capsules (3D, segment distance by its closed form) tested
  for overlap there; the curve's points in mpmath where a containment is asserted.
* **Dense curves**: de Casteljau samples, their chords tested for crossing with exact orientations.
* **Clearance**: exact distances to an axis-aligned box.
* **G-code**: each printed move read back from its words and sampled (tests.test_hostile_gcode), against
  the curve sampled densely from ``--to bezier``.

The classes attacked: coordinates far from the origin (2^53 + features of a few hundred units, where a
sum of two coordinates loses a unit), edges far below the path's size (1e-160 in a path of size 1),
proven lower bounds of a clearance that is not certified.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import run_cli
from tests.geometry_util import bezier_points
from tests.test_hostile_certify import BOX_F, BOX_V, _obj
from toolpath.certify import certify

mpmath.mp.dps = 80


# --- the independent oracle -------------------------------------------------------------------------

def _fr(v):
    return [Fraction(float(x)) for x in v]


def angle_above_60(before, at, after) -> bool:
    """Exactly: the angle at ``at`` between ``before − at`` and ``after − at`` exceeds π/3."""
    a = [p - q for p, q in zip(_fr(before), _fr(at))]
    b = [p - q for p, q in zip(_fr(after), _fr(at))]
    d = sum(x * y for x, y in zip(a, b))
    return d < 0 or 4 * d * d < sum(x * x for x in a) * sum(x * x for x in b)


def _mp(v):
    return [mpmath.mpf(float(x)) for x in v]


def paper_region(B):
    """The §4 region of one segment (Bézier points B (4, d)): axis ends and half-width, in mpmath."""
    b = [_mp(p) for p in B]
    E = [x - y for x, y in zip(b[3], b[0])]
    L = mpmath.sqrt(sum(x * x for x in E))
    u = [x / L for x in E]
    xs, ys = [], []
    for k in (1, 2):
        D = [x - y for x, y in zip(b[k], b[0])]
        x = sum(p * q for p, q in zip(D, u))
        xs.append(x)
        ys.append(mpmath.sqrt(sum((p - x * q) ** 2 for p, q in zip(D, u))))
    q = mpmath.mpf(3) / 4
    before, after, r = q * max(0, -xs[0], -xs[1]), q * max(0, xs[0] - L, xs[1] - L), q * max(ys)
    return ([p - before * w for p, w in zip(b[0], u)], [p + after * w for p, w in zip(b[3], u)], r)


def _point_segment(p, a, b):
    d = [y - x for x, y in zip(a, b)]
    dd = sum(x * x for x in d)
    t = min(max(sum((x - y) * z for x, y, z in zip(p, a, d)) / dd, 0), 1) if dd > 0 else 0
    return mpmath.sqrt(sum((x - (y + t * z)) ** 2 for x, y, z in zip(p, a, d)))


def segment_distance(a0, a1, b0, b1):
    """Distance of segments [a0, a1], [b0, b1] (mpmath): the four end-point candidates and the interior
    critical point of the squared distance where it lies in [0, 1]²."""
    best = min(_point_segment(a0, b0, b1), _point_segment(a1, b0, b1), _point_segment(b0, a0, a1),
               _point_segment(b1, a0, a1))
    d1 = [y - x for x, y in zip(a0, a1)]
    d2 = [y - x for x, y in zip(b0, b1)]
    r = [x - y for x, y in zip(a0, b0)]
    A, Bq, C = (sum(x * y for x, y in zip(p, q)) for p, q in ((d1, d1), (d1, d2), (d2, d2)))
    D, E = sum(x * y for x, y in zip(d1, r)), sum(x * y for x, y in zip(d2, r))
    den = A * C - Bq * Bq
    if den > 0:
        s, t = (Bq * E - C * D) / den, (A * E - Bq * D) / den
        if 0 <= s <= 1 and 0 <= t <= 1:
            best = min(best, mpmath.sqrt(sum((x + s * y - z - t * w) ** 2
                                             for x, y, z, w in zip(a0, d1, b0, d2))))
    return best


def _corners(region):
    a, b, r = region
    L = mpmath.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2)
    n = [-(b[1] - a[1]) / L * r, (b[0] - a[0]) / L * r]
    return [[a[0] + n[0], a[1] + n[1]], [b[0] + n[0], b[1] + n[1]], [b[0] - n[0], b[1] - n[1]],
            [a[0] - n[0], a[1] - n[1]]]


def regions_overlap(ri, rj) -> bool:
    """Boxes (2D, separating axes of their corners) or capsules (3D) of two regions meet (touching too)."""
    if len(ri[0]) == 3:
        return segment_distance(ri[0], ri[1], rj[0], rj[1]) <= ri[2] + rj[2]
    ci, cj = _corners(ri), _corners(rj)
    for poly in (ci, cj):
        for k in range(4):
            p, q = poly[k], poly[(k + 1) % 4]
            axis = [-(q[1] - p[1]), q[0] - p[0]]
            si = [c[0] * axis[0] + c[1] * axis[1] for c in ci]
            sj = [c[0] * axis[0] + c[1] * axis[1] for c in cj]
            if max(si) < min(sj) or max(sj) < min(si):
                return False
    return True


def _orient(p, q, r) -> int:
    p, q, r = _fr(p), _fr(q), _fr(r)
    v = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    return (v > 0) - (v < 0)


def chords_meet(p, q, r, s) -> bool:
    """Exactly: do the chords [p, q] and [r, s] cross or touch?"""
    o = (_orient(p, q, r), _orient(p, q, s), _orient(r, s, p), _orient(r, s, q))
    if o[0] * o[1] < 0 and o[2] * o[3] < 0:
        return True

    def on(a, b, c):
        return all(min(a[k], b[k]) <= c[k] <= max(a[k], b[k]) for k in range(2))

    return ((o[0] == 0 and on(p, q, r)) or (o[1] == 0 and on(p, q, s)) or (o[2] == 0 and on(r, s, p))
            or (o[3] == 0 and on(r, s, q)))


def violations(cert, per: int = 32) -> list[str]:
    """What is wrong with a certificate that says certified: corners at or below 60° inside a piece,
    overlapping regions of non-adjacent segments, a dense 2D curve that meets itself."""
    out = []
    segs = []
    for c in cert.pieces:
        P = c.points
        n = len(P)
        for v in (range(n) if c.closed else range(1, n - 1)):
            if not angle_above_60(P[(v - 1) % n], P[v], P[(v + 1) % n]):
                out.append(f"corner {v} of a piece at or below 60°")
        segs += list(c.bezier)
    m = len(segs)
    wraps = cert.closed

    def adjacent(i, j):
        return j - i <= 1 or (wraps and i == 0 and j == m - 1)

    regions = [paper_region(B) for B in segs]
    lo = np.array([[float(min(a[k], b[k]) - r) for k in range(len(a))] for a, b, r in regions])
    hi = np.array([[float(max(a[k], b[k]) + r) for k in range(len(a))] for a, b, r in regions])
    slack = 1e-6 * float(np.abs(hi - lo).max())
    for i in range(m):
        for j in range(i + 2, m):
            if adjacent(i, j) or ((lo[i] - slack > hi[j]) | (lo[j] - slack > hi[i])).any():
                continue
            if regions_overlap(regions[i], regions[j]):
                out.append(f"regions of segments {i} and {j} overlap")
    if len(segs[0][0]) == 2:
        B = np.array(segs)
        centre = 0.5 * (B.reshape(-1, 2).min(axis=0) + B.reshape(-1, 2).max(axis=0))
        S = bezier_points(B - centre, per)          # differences: rounded relative to the features
        pts = np.concatenate([S[:, :-1].reshape(-1, 2), S[-1:, -1]])
        a, b = pts[:-1], pts[1:]
        lo2, hi2 = np.minimum(a, b), np.maximum(a, b)
        k = len(a)
        for i in range(k):
            near = np.flatnonzero((lo2[i + 2:] <= hi2[i]).all(axis=1) & (lo2[i] <= hi2[i + 2:]).all(axis=1))
            for j in near + i + 2:
                if wraps and i == 0 and j == k - 1:
                    continue
                if chords_meet(a[i], b[i], a[j], b[j]):
                    out.append(f"the dense curve meets itself (chords {i} and {j})")
                    return out
    return out


def test_the_oracle_sees_an_overlap_and_a_sharp_corner():
    """The checks are not vacuous: a hairpin whose legs' boxes overlap, and a 59.99° corner."""
    P = np.array([[0.0, 0.0], [3, 2], [1, 5], [-2, 3], [0, -1]])
    cert = certify(P, corners="report", overlaps="report")
    assert "regions of segments 0 and 3 overlap" in violations(cert)
    th = math.radians(59.99)
    assert not angle_above_60([1.0, 0.0], [0.0, 0.0], [math.cos(th), math.sin(th)])
    th = math.radians(60.0001)
    assert angle_above_60([1.0, 0.0], [0.0, 0.0], [math.cos(th), math.sin(th)])
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    eight = certify(np.column_stack([np.sin(t), np.sin(t) * np.cos(t)]), 0.5, True, corners="ignore",
                    overlaps="ignore")
    assert any("meets itself" in v for v in violations(eight))


# --- far from the origin: sums of coordinates lose whole units ------------------------------------

#: A hairpin at 1.47e16 (coordinates on a grid of 2, features of hundreds): the boxes of segments 3 and 8
#: overlap by less than a unit, and the 2D box test summed the coordinates (a unit lost): certified
#: before the fix (check exit 0), with overlapping regions.
HAIRPIN_BASE = (1.4687067681727956e+16, 1.4687067681727936e+16)
HAIRPIN = [[0, 0], [584, 62], [1166, 90], [1774, 118], [2410, 52], [2900, 348], [3036, 878], [2610, 1302],
           [2004, 236], [1382, 258], [812, 164], [190, 190]]


def hairpin() -> np.ndarray:
    return np.array(HAIRPIN, float) + np.array(HAIRPIN_BASE)      # exact: even integers at 2^53


def test_far_hairpin_is_not_certified():
    P = hairpin()
    assert np.array_equal(P - np.array(HAIRPIN_BASE), np.array(HAIRPIN, float))
    cert = certify(P, corners="report", overlaps="report")
    assert "regions of segments 3 and 8 overlap" in violations(cert)
    assert not cert.certified and [3, 8] in cert.overlap_pairs.tolist()


def test_cli_far_hairpin_exits_4(tmp_path):
    src = tmp_path / "far.csv"
    src.write_text("x,y\n" + "\n".join(f"{x!r},{y!r}" for x, y in hairpin().tolist()) + "\n")
    proc = run_cli("check", src, "--json")
    assert proc.returncode == 4, proc.stdout
    pairs = [[p["segments"][0], p["segments"][1]] if "segments" in p else p
             for p in json.loads(proc.stdout)["overlaps"]["pairs"]]
    assert pairs, proc.stdout
    out = tmp_path / "far.nc"
    proc = run_cli("smooth", src, "--overlaps", "error", "-o", out)
    assert proc.returncode == 4 and not out.exists() and "segment 3" in proc.stderr


def _hairpin_family(k: int, base: float, jitter: np.ndarray) -> np.ndarray:
    out = np.array([[0, 0], [300, 40], [600, 55], [900, 37], [1200, 0], [1450, 160], [1500, 420]], float)
    ret = np.array([[1300, 640], [1000, 1200], [700, 1216], [400, 1201], [100, 1180]], float)
    ret[1:, 1] -= k
    return np.round(np.vstack([out, ret]) + jitter) * np.spacing(base) + base


@pytest.mark.parametrize("seed", range(6))
def test_far_hairpins_at_the_edge_of_certification(seed):
    """The return leg moved toward the outgoing one a unit at a time: the last certified position (found
    by bisection) and the three before it are clean by the exact oracle (before the fix, about 1 in 7
    such edges was certified with overlapping boxes)."""
    rng = np.random.default_rng(seed)
    base = 2.0 ** 53 * rng.uniform(1, 1.99)
    jitter = rng.integers(-20, 20, size=(12, 2))

    def ok(k):
        return certify(_hairpin_family(k, base, jitter), corners="report", overlaps="report").certified

    lo, hi = 0, 1200
    assert ok(lo) and not ok(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    for k in range(lo - 3, lo + 1):
        cert = certify(_hairpin_family(k, base, jitter), corners="report", overlaps="report")
        if cert.certified:
            assert not violations(cert, per=8)


def _mp_pairs(rng, dim, n):
    """Segment pairs on the coordinates' grid at 2^45 … 2^60, the last third crossing at a grid point X
    (from X − u to X + 2u and from X − 3v to X + v: the feet at ⅓ and ¾ are not grid points)."""
    base = 2.0 ** rng.integers(45, 60, size=n)
    ulp = base * 2.0 ** -52
    pts = [rng.integers(-50, 50, (n, dim)) * ulp[:, None] + base[:, None] for _ in range(4)]
    k = n // 3
    X = pts[0][:k]
    u, v = (rng.integers(-9, 10, (k, dim)) * ulp[:k, None] for _ in range(2))
    pts[0][:k], pts[1][:k], pts[2][:k], pts[3][:k] = X - u, X + 2 * u, X - 3 * v, X + v
    keep = (pts[0] != pts[1]).any(axis=1) & (pts[2] != pts[3]).any(axis=1)
    return [p[keep] for p in pts], ulp[keep]


@pytest.mark.parametrize("dim", [2, 3])
def test_segment_distances_far_from_the_origin(dim):
    """Exact within rounding of the *local* lengths: the foot a + t·d was formed as a point, off by up
    to a unit of the coordinates (16 where the segments touch, at 2^56)."""
    from toolpath.bounds import segment_distances
    rng = np.random.default_rng(dim)
    (a0, a1, b0, b1), ulp = _mp_pairs(rng, dim, 300)
    got = segment_distances(a0, a1, b0, b1)
    exact = np.array([float(segment_distance(*(_mp(p[k]) for p in (a0, a1, b0, b1)))) for k in range(len(a0))])
    assert (got <= exact + 1e-12 * ulp).all(), np.max((got - exact) / ulp)
    assert (got >= exact - 1e-12 * ulp - 1e-13 * exact).all()
    touching = exact == 0
    assert touching.any() and (got[touching] <= 1e-12 * ulp[touching]).all()


def test_box_overlap_far_from_the_origin():
    """The 2D separating-axis test against the exact one: parallel boxes a grid vector w apart whose
    half-widths add up to their gap plus up to one unit (they meet, exactly); with the certifier's pad
    (SAFETY, one part in 10⁹ of the length) added, never "apart". The centres' sums lost that unit."""
    from toolpath.pairs import regions_overlap as project_overlap
    rng = np.random.default_rng(5)
    rows = []
    for _ in range(300):
        base = 2.0 ** int(rng.integers(50, 60))
        ulp = np.spacing(base)
        ai = base + rng.integers(-50, 50, 2) * ulp
        bi = ai + rng.integers(-50, 50, 2) * ulp
        w = rng.integers(-30, 30, 2) * ulp
        if (ai == bi).all():
            continue
        a, b, ja, jb = _mp(ai), _mp(bi), _mp(ai + w), _mp(bi + w)
        L = mpmath.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2)
        gap = abs(-(b[1] - a[1]) / L * float(w[0]) + (b[0] - a[0]) / L * float(w[1]))
        r = float((gap + rng.uniform(0, 1) * ulp) / 2)
        if regions_overlap((a, b, mpmath.mpf(r)), (ja, jb, mpmath.mpf(r))):
            rows.append((ai, bi, ai + w, bi + w, r))
    assert len(rows) > 200
    A = np.array([[r[0], r[2]] for r in rows]).reshape(-1, 2)
    B = np.array([[r[1], r[3]] for r in rows]).reshape(-1, 2)
    rad = np.repeat([r[4] for r in rows], 2) + 1e-9 * np.linalg.norm(B - A, axis=1)
    pairs = np.arange(len(A)).reshape(-1, 2)
    assert project_overlap(A, B, rad, pairs).all()


@pytest.mark.parametrize("alpha", [0.75, 1.0])
def test_regions_contain_their_curve_far_from_the_origin(alpha):
    """Where a region's end is moved out by an overshoot (α ≠ ½), the moved end is rounded to the
    coordinates' grid: with features of a few units at 2^52 that cut off up to half a unit of the
    curve on about one segment in 18."""
    from toolpath import bounds
    from toolpath.curve import Curve
    rng = np.random.default_rng(int(alpha * 4))
    worst = -np.inf
    for _ in range(60):
        base = 2.0 ** int(rng.integers(52, 56))
        P = np.cumsum(rng.integers(-5, 6, size=(5, 2)), axis=0) * np.spacing(base) + base
        if (np.diff(P, axis=0) == 0).all(axis=1).any():
            continue
        c = Curve(P, alpha)
        reg = bounds.bounding_regions(c)
        for s in range(c.n_segments):
            B = [_mp(p) for p in c.bezier[s]]
            a, b, r = _mp(reg.a[s]), _mp(reg.b[s]), mpmath.mpf(float(reg.radius[s]))
            E = [b[0] - a[0], b[1] - a[1]]
            L = mpmath.sqrt(E[0] ** 2 + E[1] ** 2)
            u = [E[0] / L, E[1] / L]
            for t in np.linspace(0, 1, 17):
                t = mpmath.mpf(float(t))
                p = [(1 - t) ** 3 * B[0][i] + 3 * (1 - t) ** 2 * t * B[1][i] + 3 * (1 - t) * t ** 2 * B[2][i]
                     + t ** 3 * B[3][i] for i in range(2)]
                w = [p[0] - a[0], p[1] - a[1]]
                ax, lat = w[0] * u[0] + w[1] * u[1], abs(-w[0] * u[1] + w[1] * u[0])
                worst = max(worst, float(max(-ax, ax - L, lat - r) / np.spacing(base)))
    assert worst <= 1e-20, worst


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), e=st.integers(53, 60), closed=st.booleans(),
       alpha=st.sampled_from([0.5, 0.5, 0.75, 1.0]))
def test_far_grid_paths_certified_only_when_clean(seed, e, closed, alpha):
    """Walks of a few units on the coordinates' own grid at 2^53 … 2^60 (every rounding is a whole
    unit there): certified ⇒ the exact rules hold and the dense curve does not meet itself."""
    rng = np.random.default_rng(seed)
    base = 2.0 ** e
    steps = rng.integers(-4, 5, size=(int(rng.integers(4, 8)), 2))
    P = np.vstack([np.zeros(2), np.cumsum(steps, axis=0)]) * np.spacing(base) + base
    P = P[np.concatenate([[True], (np.diff(P, axis=0) != 0).any(axis=1)])]
    if len(P) < 4:
        return
    try:
        cert = certify(P, alpha, closed, corners="report", overlaps="report")
    except ValueError:
        return
    if cert.certified:
        assert not violations(cert)


# --- edges far below the path's size ----------------------------------------------------------------

def spiral(tiny: float, first_deg: float, turn_deg: float = 30.0) -> np.ndarray:
    """From the origin outward: a first edge of ``tiny``, a vertex angle of ``first_deg`` after it, then
    edges doubling and turning by ``turn_deg`` up to size 1 (every other corner 150°, boxes apart)."""
    pts = [np.zeros(2), np.array([tiny, 0.0])]
    d, L = math.radians(180 - first_deg), 2 * tiny
    while L < 1:
        pts.append(pts[-1] + L * np.array([math.cos(d), math.sin(d)]))
        d += math.radians(turn_deg)
        L *= 2
    return np.array(pts)


@pytest.mark.parametrize("tiny", [1e-100, 1e-158, 1e-160, 1e-161, 1e-170, 1e-250, 1e-300])
@pytest.mark.parametrize("deg", [59.9, 59.999])
def test_a_sharp_corner_between_tiny_edges_is_found(tiny, deg):
    """Edges of 1e-161 in a path of size 1: |a|²|b|² is subnormal and the angle was off by 0.1°; a spiral
    with a 59.9° corner there was certified."""
    from toolpath.rules import corner_violations
    P = spiral(tiny, deg)
    assert not angle_above_60(P[0], P[1], P[2])
    at, ang = corner_violations(P, False)
    assert 1 in at.tolist()
    assert math.degrees(ang[at.tolist().index(1)]) == pytest.approx(deg, abs=1e-6)
    cert = certify(P, corners="report", overlaps="report")
    assert not cert.certified and 1 in [w for w, _ in cert.corner_violations]


@pytest.mark.parametrize("tiny", [1e-160, 1e-200, 1e-300])
def test_a_wide_corner_between_tiny_edges_passes(tiny):
    """... and the same spiral at 60.001° is certified (no false alarm from a flushed angle), with
    regions the exact oracle finds apart."""
    from toolpath.rules import corner_violations
    P = spiral(tiny, 60.001)
    assert angle_above_60(P[0], P[1], P[2])
    assert 1 not in corner_violations(P, False)[0].tolist()
    cert = certify(P, corners="report", overlaps="report")
    assert cert.certified


# --- clearance: the proven lower bound -------------------------------------------------------------

#: Above the box, dipping to 0.51 of it near t = ¼ of segment 1 (not at a point the check measures).
DIP = np.array([[-6.0, 0, 3.0], [-3.0, 0, 1.2], [3.0, 0, 3.0], [6.0, 0, 3.2]])


def _box_distance(points):
    return np.sqrt((np.maximum(np.abs(points) - 1, 0) ** 2).sum(axis=-1))


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
@pytest.mark.parametrize("C", [0.5, 1.0, 2.0, 2.5, 4.0])
def test_clearance_lower_bound_is_a_lower_bound(tmp_path, scale, C):
    """Where the clearance is not certified the report's min_lower_bound was the smallest *measured*
    distance (0.91, the curve coming to 0.51; 1.26 at C = 2.5, above a measured 0.91)."""
    from toolpath.clearance import check_clearance
    from toolpath.obstacles import load_obstacles
    obs = load_obstacles([_obj(tmp_path / "box.obj", BOX_V * scale, BOX_F)])
    cert = certify(DIP * scale, corners="report", overlaps="report")
    chk = check_clearance([cert.curve], obs, C * scale)
    true = _box_distance(bezier_points(cert.curve.bezier / scale, 4000).reshape(-1, 3)).min()
    assert 0.51 < true < 0.52
    assert chk.certified == (C < true)
    assert (chk.proven >= 0).all() and (chk.proven[chk.ok] >= C * scale).all()
    assert chk.proven.min() / scale <= true * (1 + 1e-9)
    assert chk.measured.min() / scale >= true * (1 - 1e-9)


def test_cli_check_reports_a_proven_lower_bound(tmp_path):
    mesh = _obj(tmp_path / "box.obj", BOX_V, BOX_F)
    src = tmp_path / "dip.csv"
    src.write_text("x,y,z\n" + "\n".join(",".join(repr(float(v)) for v in p) for p in DIP) + "\n")
    for C in ("1", "2.5"):
        proc = run_cli("check", src, "--obstacles", mesh, "--clearance", C, "--json")
        assert proc.returncode == 4
        cl = json.loads(proc.stdout)["clearance"]
        assert not cl["certified"]
        assert 0 <= cl["min_lower_bound"] <= 0.5136 <= cl["min_measured"]
    proc = run_cli("check", src, "--obstacles", mesh, "--clearance", "0.5", "--json")
    cl = json.loads(proc.stdout)["clearance"]
    assert proc.returncode == 0 and 0.5 <= cl["min_lower_bound"] <= 0.5137 <= cl["min_measured"]


@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-160, 1e-140, 1.0, 1e140, 2e149])
@pytest.mark.parametrize("alpha", [0.5, 0.75, 1.0])
def test_deviation_bounds_hold_at_every_scale(scale, alpha):
    """bounds.deviation_bounds (library, and the clearance check's first step) squared its terms: below
    about 1e-154 they underflowed (1e-200: every bound 0; 1e-160: 0.1352 where the curve reaches 0.1356),
    above 1e154 they overflowed to inf. Against the curve's exact distance to its edge (mpmath)."""
    from toolpath import bounds
    from toolpath.curve import Curve
    P = np.array([[0, 0], [1, 0.3], [2, -0.2], [3, 0.5], [4, 0.1], [4.5, 1.2]]) * scale
    c = Curve(P, alpha)
    h = bounds.deviation_bounds(c)
    ref = bounds.deviation_bounds(Curve(P / scale, alpha))
    assert np.isfinite(h).all()
    np.testing.assert_allclose(h / scale, ref, rtol=1e-12)
    for k in range(c.n_segments):
        B = [_mp(p) for p in c.bezier[k]]
        far = max(_point_segment([(1 - t) ** 3 * B[0][i] + 3 * (1 - t) ** 2 * t * B[1][i]
                                  + 3 * (1 - t) * t ** 2 * B[2][i] + t ** 3 * B[3][i] for i in range(2)],
                                 _mp(c.points[k]), _mp(c.points[k + 1]))
                  for t in (mpmath.mpf(j) / 32 for j in range(33)))
        assert far <= mpmath.mpf(float(h[k])), (k, float(far / scale), h[k] / scale)


@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-160, 1e-100])
def test_clearance_at_tiny_scales_is_not_certified_by_a_flushed_bound(tmp_path, scale):
    """The dip comes to 0.514 of the box: 0.6 must not be certified at any scale (at 1e-200 the bound
    was 0 and every segment was "certified by the bound")."""
    from toolpath.clearance import check_clearance
    from toolpath.obstacles import load_obstacles
    obs = load_obstacles([_obj(tmp_path / "box.obj", BOX_V * scale, BOX_F)])
    cert = certify(DIP * scale, corners="report", overlaps="report")
    chk = check_clearance([cert.curve], obs, 0.6 * scale)
    assert not chk.certified and chk.proven.min() / scale <= 0.5137
    assert check_clearance([cert.curve], obs, 0.5 * scale).certified


# --- G-code: options that would be ignored, moves far from the origin, nearly straight arcs --------

@pytest.mark.parametrize("option", [["--envelope=0:1,0:1"], ["--units", "in"], ["--arcs"], ["--dialect", "grbl"],
                                    ["--safe-z", "50", "--feed", "100"]])
@pytest.mark.parametrize("to", ["csv", "bezier"])
def test_gcode_options_with_another_output_are_refused(tmp_path, option, to):
    """They were silently ignored: --envelope=0:1,0:1 -o out.csv exited 0 with the contour far outside."""
    from tests.conftest import SAMPLES
    out = tmp_path / f"out.{'json' if to == 'bezier' else to}"
    proc = run_cli("smooth", SAMPLES / "contour.csv", "--closed", *option, "--to", to, "-o", out)
    assert proc.returncode == 2 and not out.exists()
    assert option[0].split("=")[0] in proc.stderr and "G-code output" in proc.stderr


def _walk_csv(tmp_path, offset: float, dim: int = 2, seed: int = 0) -> tuple:
    from tests.test_hostile_certify import smooth_walk
    P = smooth_walk(8, dim, seed)                  # certified as given (no corner, no overlap)
    P = P / np.abs(P).max() * 20 + offset
    if dim == 3:
        P[:, 2] -= offset + 30
    src = tmp_path / "walk.csv"
    src.write_text(("x,y,z\n" if dim == 3 else "x,y\n")
                   + "\n".join(",".join(repr(float(v)) for v in p) for p in P) + "\n")
    return src, P


def _program_error(src, motion, dialect, E, *extra):
    """(worst distance of a printed move from the curve, of the curve from the program) / E."""
    from tests.test_hostile_gcode import bezier_polyline, distance_to_polyline, program_moves, uniform
    bez = run_cli("smooth", src, "--to", "bezier", "-q", "-o", "-")
    assert bez.returncode == 0, bez.stderr
    prog = run_cli("smooth", src, *([motion] if motion else []), "--dialect", dialect, "--tolerance", repr(E),
                   "--safe-z", "5", "--to", "gcode", "-q", "-o", "-", *extra)
    assert prog.returncode == 0, prog.stderr
    h = E / 5
    curve = bezier_polyline(json.loads(bez.stdout), h=h)
    moves = program_moves(prog.stdout, h)
    worst = max(distance_to_polyline(p, curve).max() for _, _, p in moves)
    back = distance_to_polyline(curve, uniform(np.concatenate([p for _, _, p in moves]), h)).max()
    return worst / E, back / E, prog.stdout


FAR = [(1e9, "--arcs", "linuxcnc", 2), (1e11, "", "grbl", 2)] + [
    pytest.param(*case, marks=pytest.mark.slow) for case in
    [(1e11, "--arcs", "linuxcnc", 3), (1e11, "--arcs", "grbl", 2), (1e10, "--splines", "linuxcnc", 2),
     (1e11, "--splines", "marlin", 2), (1e9, "", "linuxcnc", 3), (1e6, "--arcs", "marlin", 3)]]


@pytest.mark.parametrize("offset, motion, dialect, dim", FAR)
def test_programs_far_from_the_origin_keep_the_tolerance(tmp_path, offset, motion, dialect, dim):
    """Every printed move within E of the curve (LinuxCNC: within E/2, the header's split with G64 P)
    and the curve within E of the program, 1e6 … 1e11 from the origin (measured 0.45–0.98 E)."""
    src, _ = _walk_csv(tmp_path, offset, dim)
    worst, back, text = _program_error(src, motion, dialect, 0.01)
    share = 0.5 if dialect == "linuxcnc" else 1.0
    assert worst <= share + 1e-4 and back <= share + 1e-4, (worst, back)
    if motion == "--arcs":
        assert "G2 " in text or "G3 " in text


@pytest.mark.parametrize("bow", [0.01, 0.1, 1.0])
def test_nearly_straight_arcs_keep_the_tolerance_and_rs274_runs_them(tmp_path, bow):
    """Arcs of radius up to 1.3e4 on a 100 mm path: within E/2 (LinuxCNC) and accepted by rs274 with its
    strictest arc tolerance."""
    from tests.gcode_util import need_rs274, rs274
    x = np.linspace(0, 100, 12)
    src = tmp_path / "bow.csv"
    src.write_text("x,y\n" + "\n".join(f"{float(a)!r},{float(bow * np.sin(a / 100 * np.pi))!r}" for a in x) + "\n")
    worst, back, text = _program_error(src, "--arcs", "linuxcnc", 0.01)
    assert worst <= 0.5 + 1e-4 and back <= 0.5 + 1e-4
    need_rs274()
    program = tmp_path / "bow.ngc"
    program.write_text(text)
    rs274(program, tmp_path)
