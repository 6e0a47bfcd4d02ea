"""Certification at hostile magnitudes (issue 23): what is certified is densely verified, at any scale.

The verification is independent of toolpath's bounds: every certified piece's Bézier segments are sampled
densely by de Casteljau (tests.geometry_util), the samples are moved to a normalized frame (bounding-box
centre at the origin, diagonal 1: no overflow or underflow whatever the input's scale), and

* 2D: the dense polyline must not cross or touch itself (exact orientation tests);
* 2D and 3D: for non-adjacent segments, the distance between their dense polylines must exceed the two
  sampling errors (a chord of a cubic is within |B''|max / 8n² of its arc), so the curves are apart;
* no cusp: consecutive chords never turn back (their directions make less than 120°).

Random paths come from hypothesis at scales 1e-12 … 1e150, some translated far from the origin.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import run_cli
from tests.geometry_util import bezier_points, polyline_self_intersects
from toolpath.certify import certify
from toolpath.rules import corner_violations
from toolpath.errors import InputError, NotCertifiedError
from toolpath.clearance import check_clearance
from toolpath.obstacles import load_obstacles

PER_SEGMENT = 48


def _normalized(points: np.ndarray, centre: np.ndarray, diag: float) -> np.ndarray:
    return (points - centre) / diag


def _segment_polylines(pieces, centre, diag):
    """Per piece: dense samples (m, n + 1, d) in the normalized frame and each segment's sampling error."""
    out = []
    for c in pieces:
        B = _normalized(c.bezier, centre, diag)          # the frame is affine: Bézier points map exactly
        S = bezier_points(B, PER_SEGMENT)
        second = np.abs(B[:, 2] - 2 * B[:, 1] + B[:, 0]), np.abs(B[:, 3] - 2 * B[:, 2] + B[:, 1])
        acc = 6 * np.sqrt((np.maximum(*second) ** 2).sum(axis=1))        # ≥ max |B''(t)|
        out.append((S, acc / (8 * PER_SEGMENT ** 2) + 1e-12, c.closed))
    return out


def _polyline_distance(A, B) -> float:
    """Smallest distance between the edges of polylines A and B (points (k, d)), brute force."""
    a0, a1, b0, b1 = A[:-1, None], A[1:, None], B[None, :-1], B[None, 1:]
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    aa, ee = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    bb, cc, ff = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    den = aa * ee - bb * bb
    s = np.clip(np.where(den > 1e-30, (bb * ff - cc * ee) / np.where(den > 1e-30, den, 1), 0), 0, 1)
    t = np.clip((bb * s + ff) / ee, 0, 1)
    s = np.clip((bb * t - cc) / aa, 0, 1)
    t = np.clip((bb * s + ff) / ee, 0, 1)
    diff = (a0 + s[..., None] * d1) - (b0 + t[..., None] * d2)
    best = np.sqrt((diff * diff).sum(-1)).min()
    for P, Q in ((A, B), (B, A)):                  # end points against the other's edges: exact minimum
        q0, q1 = Q[:-1], Q[1:]
        d = q1 - q0
        tt = np.clip(((P[:, None] - q0[None]) * d[None]).sum(-1) / (d * d).sum(-1)[None], 0, 1)
        best = min(best, float(np.sqrt(((P[:, None] - (q0[None] + tt[..., None] * d[None])) ** 2)
                                       .sum(-1)).min()))
    return float(best)


def densely_verified(cert) -> None:
    """Assert that the certified curve has no self-intersection and no cusp (independent check)."""
    P = cert.path.points
    lo, hi = P.min(axis=0), P.max(axis=0)
    centre = lo + 0.5 * (hi - lo)                           # no overflow: hi − lo may exceed 1e308 / 2
    diag = float(np.sqrt((((hi - lo) / max(np.abs(hi - lo).max(), 1e-300)) ** 2).sum())
                 * max(np.abs(hi - lo).max(), 1e-300))
    polys = _segment_polylines(cert.pieces, centre, diag)
    flat = [(S[g], err[g]) for S, err, _ in polys for g in range(len(S))]
    m = len(flat)
    wraps = cert.closed                                    # a closed path split at corners still joins
    for S, _, piece_closed in polys:
        chords = np.diff(S, axis=1)
        dots = (chords[:, :-1] * chords[:, 1:]).sum(-1)
        norms = np.sqrt((chords[:, :-1] ** 2).sum(-1) * (chords[:, 1:] ** 2).sum(-1))
        assert (dots > -0.5 * norms).all(), "a cusp: consecutive chords turn back"
    for i in range(m):
        for j in range(i + 2, m):
            if wraps and i == 0 and j == m - 1:
                continue
            Si, ei = flat[i]
            Sj, ej = flat[j]
            if (np.maximum(Si.min(0) - ei, Sj.min(0) - ej) > np.minimum(Si.max(0) + ei, Sj.max(0) + ej)).any():
                continue                                   # bounding boxes apart: cannot meet
            assert _polyline_distance(Si, Sj) > ei + ej, f"segments {i} and {j} meet"
    if P.shape[1] == 2:
        for S, _, piece_closed in polys:
            pts = np.concatenate([S[:, :-1].reshape(-1, 2), S[-1:, -1]])
            assert not polyline_self_intersects(pts[:-1] if piece_closed else pts, piece_closed)


def smooth_walk(n: int, dim: int, seed: int, turn_deg: float = 100.0) -> np.ndarray:
    """A random walk whose direction turns by less than ``turn_deg`` per vertex (vertex angles above
    180° − turn_deg, so most corners pass the adjacent rule), edge lengths varying by 10×."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=dim)
    d /= np.linalg.norm(d)
    out = [np.zeros(dim)]
    for _ in range(n - 1):
        out.append(out[-1] + d * math.exp(rng.uniform(0, math.log(10))))
        while True:
            e = d + rng.normal(size=dim) * 1.2
            e /= np.linalg.norm(e)
            if math.degrees(math.acos(np.clip(e @ d, -1, 1))) < turn_deg:
                d = e
                break
    return np.array(out)


SCALES = st.integers(-12, 150).map(lambda e: 10.0 ** e)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10 ** 6), dim=st.sampled_from([2, 3]), n=st.integers(4, 18), scale=SCALES,
       far=st.booleans(), closed=st.booleans(), flat=st.booleans())
def test_certified_is_densely_verified_at_any_scale(seed, dim, n, scale, far, closed, flat):
    P = smooth_walk(n, dim, seed, turn_deg=170.0 if flat else 100.0)
    if flat and dim == 3:
        P[:, 2] *= 1e-3                                  # a thin slab: the curve comes close to itself
    P = P / np.abs(P).max() * scale                    # at most 1e150, the supported magnitude
    if far and scale <= 1e130:
        P = P + 1e12 * scale                             # small features far from the origin
    cert = certify(P, 0.5, closed and n >= 4, corners="report", overlaps="report")
    if cert.certified:
        densely_verified(cert)
    # The verdict is that of the same path scaled by a power of two (certification is scale-free).
    k = int(np.clip(-np.frexp(scale)[1], -440, 1000)) // 2 * 2
    twin = certify(np.ldexp(P, k), 0.5, closed and n >= 4, corners="report", overlaps="report")
    assert twin.certified == cert.certified
    assert [w for w, _ in twin.corner_violations] == [w for w, _ in cert.corner_violations]
    assert twin.overlap_pairs.tolist() == cert.overlap_pairs.tolist()
    assert np.ldexp(twin.max_deviation_bound, -k) == pytest.approx(cert.max_deviation_bound, rel=1e-12)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10 ** 6), dim=st.sampled_from([2, 3]), n=st.integers(4, 12), scale=SCALES)
def test_repaired_path_is_densely_verified_at_any_scale(seed, dim, n, scale):
    """smooth's policies (split corners, refine overlaps): what comes out certified is verified."""
    P = smooth_walk(n, dim, seed, turn_deg=150.0)
    P = P / np.abs(P).max() * scale
    try:
        cert = certify(P, 0.5, False, corners="split", overlaps="refine")
    except NotCertifiedError:
        return                                           # refused: nothing to verify
    assert cert.certified
    densely_verified(cert)
    # Refinement inserted midpoints in the input's units, every input waypoint kept exactly.
    assert np.array_equal(cert.path.points[cert.point_origin >= 0], P[cert.point_origin[cert.point_origin >= 0]])


def test_a_near_crossing_3d_walk_at_1e121_is_not_certified():
    """Certified on main before issue 23's fix (the capsule test overflowed), and the curve meets itself."""
    P = smooth_walk(18, 3, 557190, turn_deg=170.0)
    P[:, 2] *= 1e-3
    P = P / np.abs(P).max() * 1e121
    cert = certify(P, 0.5, False, corners="report", overlaps="report")
    assert not cert.certified and len(cert.overlap_pairs)
    with pytest.raises(AssertionError):
        densely_verified(cert)


def test_the_verifier_catches_a_crossing():
    """The dense check is not vacuous: a curve through a crossing polygon (certified by no one) fails."""
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    P = np.column_stack([np.sin(t), np.sin(t) * np.cos(t)])        # a figure eight
    cert = certify(P, 0.5, True, corners="ignore", overlaps="ignore")
    assert not cert.certified
    with pytest.raises(AssertionError):
        densely_verified(cert)


def corner(deg: float, scale: float, dim: int = 2) -> np.ndarray:
    th = math.radians(deg)
    P = np.array([[2.0, 0.0], [0.0, 0.0], [2 * math.cos(th), 2 * math.sin(th)]])
    if dim == 3:
        P = np.column_stack([P, [0.0, 0.0, 0.0]])
    return P * scale


@pytest.mark.parametrize("scale", [1e-300, 1e-160, 1e-12, 1.0, 1e12, 1e80, 1e149])
def test_a_sharp_corner_is_found_at_every_scale(scale):
    at, ang = corner_violations(corner(5.7, scale), False)
    assert at.tolist() == [1] and math.degrees(ang[0]) == pytest.approx(5.7, abs=1e-9)
    cert = certify(corner(5.7, scale), corners="report", overlaps="report")
    assert not cert.certified and [w for w, _ in cert.corner_violations] == [1]


def bow_tie_3d(scale: float) -> np.ndarray:
    """A closed 3D polygon that crosses itself at the origin, every vertex angle above 60°."""
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False) + np.pi / 24     # no vertex at the crossing
    return np.column_stack([np.sin(t), np.sin(t) * np.cos(t), 0.05 * np.cos(t) ** 2]) * scale


@pytest.mark.parametrize("scale", [1.0, 1e80, 1e140, 1e-100])
def test_the_3d_bow_tie_is_refused(scale):
    P = bow_tie_3d(scale)
    assert not len(corner_violations(P, True)[0])
    cert = certify(P, 0.5, True, corners="report", overlaps="report")
    assert not cert.certified and len(cert.crossing_pairs)
    with pytest.raises(NotCertifiedError, match="crosses itself"):
        certify(P, 0.5, True, corners="split", overlaps="refine")


def _csv(path, P):
    path.write_text(("x,y,z\n" if P.shape[1] == 3 else "x,y\n")
                    + "\n".join(",".join(repr(float(v)) for v in p) for p in P) + "\n")
    return path


def test_cli_refuses_the_corner_and_the_bow_tie_at_1e80(tmp_path):
    # The command line reads coordinates up to 1e60 (io: beyond, exit 3); the certifier itself is checked
    # at 1e80 in the library tests above. At 1e55 the CLI runs the scaled certification end to end.
    far = _csv(tmp_path / "far.csv", corner(5.7, 1e80))
    proc = run_cli("check", far, "--json")
    assert proc.returncode == 3 and "far.csv:2" in proc.stderr and "1e+60" in proc.stderr
    src = _csv(tmp_path / "corner.csv", corner(5.7, 1e55))
    proc = run_cli("check", src, "--json")
    assert proc.returncode == 4
    report = json.loads(proc.stdout)
    assert [v["waypoint"] for v in report["corners"]["violations"]] == [1]
    assert report["corners"]["violations"][0]["line"] == 3
    out = tmp_path / "out.csv"
    proc = run_cli("smooth", src, "--corners", "error", "-o", out)
    assert proc.returncode == 4 and not out.exists()
    assert "waypoint 1 (line 3)" in proc.stderr and "5.7°" in proc.stderr
    src = _csv(tmp_path / "bow.csv", bow_tie_3d(1e55))
    proc = run_cli("check", src, "--closed", "--json")
    assert proc.returncode == 4 and json.loads(proc.stdout)["overlaps"]["polygon_crossings"]
    proc = run_cli("smooth", src, "--closed", "-o", out)
    assert proc.returncode == 4 and not out.exists() and "crosses itself" in proc.stderr


def local_only() -> np.ndarray:
    """At α = 1 a short edge before a 75° vertex makes B₁ project before B₀ (Theorem 1, cos θ > r):
    segment 1 breaks the local rule, and nothing else is wrong with the path."""
    th = math.radians(75)
    return np.array([[0.15 * math.cos(th), 0.15 * math.sin(th)], [0, 0], [1, 0], [1.6, 0.5]])


def test_local_rule_only_under_error_policies_exits_4_without_output(tmp_path):
    src = _csv(tmp_path / "local.csv", local_only())
    proc = run_cli("check", src, "--alpha", "1", "--json")
    report = json.loads(proc.stdout)
    assert proc.returncode == 4 and [v["segment"] for v in report["local"]["violations"]] == [1]
    assert not report["corners"]["violations"] and not report["overlaps"]["pairs"]
    out = tmp_path / "out.csv"
    proc = run_cli("smooth", src, "--alpha", "1", "--corners", "error", "--overlaps", "error", "-o", out)
    assert proc.returncode == 4 and not out.exists()
    assert "local rule (Theorem 2)" in proc.stderr
    assert "segment 1 from waypoint 1 (line 3) to waypoint 2 (line 4)" in proc.stderr
    proc = run_cli("smooth", src, "--alpha", "1", "--overlaps", "error", "-o", out, "--to", "gcode")
    assert proc.returncode == 4 and not out.exists()
    proc = run_cli("plot", src, "--alpha", "1", "--overlaps", "error", "-o", tmp_path / "p.svg")
    assert proc.returncode == 4 and not (tmp_path / "p.svg").exists()


def test_local_rule_warning_names_the_violation(tmp_path):
    src = _csv(tmp_path / "local.csv", local_only())
    out = tmp_path / "out.csv"
    proc = run_cli("smooth", src, "--alpha", "1", "--overlaps", "ignore", "-o", out)
    assert proc.returncode == 0 and out.exists()
    warning = [line for line in proc.stderr.splitlines() if "not certified" in line]
    assert warning and "local rule (Theorem 2)" in warning[0] and "segment 1" in warning[0]
    # the unrelated note (the hull tests of α ≠ ½) comes after the reason
    assert warning[0].index("local rule") < warning[0].index("alpha 1 != 1/2")


def test_scaling_refuses_digits_it_would_lose():
    P = np.array([[1e150, 0.0], [1e150, 1e149], [2e149, 1e-170]])
    with pytest.raises(ValueError, match="too small"):
        certify(P)


def test_cli_digits_the_scaling_would_lose_exit_3_naming_the_line(tmp_path):
    src = tmp_path / "lost.csv"
    src.write_text("x,y\n1e55,0\n1e55,1e54\n2e54,1e-275\n")
    for cmd in (("check", src), ("smooth", src, "-o", tmp_path / "o.csv"),
                ("smooth", src, "-o", tmp_path / "o.nc")):
        proc = run_cli(*cmd)
        assert proc.returncode == 3 and "lost.csv:4" in proc.stderr, proc.stderr
    assert not (tmp_path / "o.csv").exists() and not (tmp_path / "o.nc").exists()


def test_tiny_path_is_certified_in_input_units():
    P = smooth_walk(10, 3, 7) * 1e-250
    cert = certify(P, corners="report", overlaps="report")
    ref = certify(smooth_walk(10, 3, 7), corners="report", overlaps="report")
    assert cert.certified == ref.certified
    assert cert.max_deviation_bound == pytest.approx(ref.max_deviation_bound * 1e-250, rel=1e-9)
    assert cert.path.points is P                           # the input itself: nothing was rescaled
    assert np.allclose(cert.curve.bezier, ref.curve.bezier * 1e-250, rtol=0, atol=1e-258)


def _obj(path, V, F):
    path.write_text("".join("v %r %r %r\n" % tuple(map(float, v)) for v in V)
                    + "".join("f %d %d %d\n" % tuple(int(i) + 1 for i in f) for f in F))
    return path


BOX_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
BOX_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


@pytest.mark.parametrize("bad", ["1e300", "-1e151", "nan", "inf"])
def test_hostile_mesh_is_refused_naming_the_file(tmp_path, bad):
    V = BOX_V.copy()
    V[0, 0] = float(bad)
    mesh = _obj(tmp_path / "hostile.obj", V, BOX_F)
    with pytest.raises(InputError) as info:
        load_obstacles([mesh])
    assert info.value.exit_code == 3 and info.value.source == str(mesh)


def test_cli_hostile_mesh_exits_3_naming_the_file(tmp_path):
    V = BOX_V.copy()
    V[0, 0] = 1e300
    mesh = _obj(tmp_path / "hostile.obj", V, BOX_F)
    src = _csv(tmp_path / "p.csv", np.array([[3.0, 0, 0], [4, 1, 0], [5, 1, 1]]))
    for cmd in (("check", src), ("smooth", src, "-o", tmp_path / "o.csv")):
        proc = run_cli(*cmd, "--obstacles", mesh, "--clearance", "0.5")
        assert proc.returncode == 3 and "hostile.obj" in proc.stderr, proc.stderr
    assert not (tmp_path / "o.csv").exists()


def _box_distance(points):
    """Exact distance of points outside the box [−1, 1]³ to it (independent of toolpath)."""
    return np.sqrt((np.maximum(np.abs(points) - 1, 0) ** 2).sum(axis=-1))


@pytest.mark.parametrize("scale", [1e-140, 1e-12, 1.0, 1e12, 1e80, 1e140])
def test_clearance_and_inside_are_sound_at_every_scale(tmp_path, scale):
    """trimesh's vertex merging collapses meshes below ~1e-8 and above ~1e11 into a point: the file's
    own triangles are used. A path about 2 from a box of half-width 1 is certified 0.9 clear, with a
    proven lower bound below the curve's real distance; one inside the box is not certified."""
    obs = load_obstacles([_obj(tmp_path / "box.obj", BOX_V * scale, BOX_F)])
    assert obs.watertight == [True] and np.array_equal(obs.triangles, (BOX_V * scale)[BOX_F])
    outside = np.array([[3.0, -0.5, 0], [3.0, 0.5, 0.2], [3.2, 1.0, 0.4]]) * scale
    cert = certify(outside, corners="report", overlaps="report")
    chk = check_clearance([cert.curve], obs, 0.9 * scale)
    true_min = _box_distance(bezier_points(cert.curve.bezier / scale, 2000)).min()
    assert chk.certified and 0.9 <= chk.lower.min() / scale <= true_min * (1 + 1e-9)
    # measured: exact distances at curve points, resolved up to 2C (a larger one reads as its cap)
    assert min(true_min, 1.8) - 1e-9 <= chk.measured.min() / scale <= 2.0 * (1 + 1e-12)
    assert not check_clearance([cert.curve], obs, 2.5 * scale).certified
    inside = np.array([[0.0, -0.1, 0], [0.1, 0.1, 0.1], [0.2, 0.1, 0]]) * scale
    assert obs.inside(inside).all()
    assert not obs.inside(outside).any()


def test_cli_inside_a_huge_box_is_not_certified(tmp_path):
    mesh = _obj(tmp_path / "box.obj", BOX_V * 1e55, BOX_F)
    inside = _csv(tmp_path / "in.csv", np.array([[0.0, -0.1, 0], [0.1, 0.1, 0.1], [0.2, 0.1, 0]]) * 1e55)
    proc = run_cli("check", inside, "--obstacles", mesh, "--clearance", "1e54", "--json")
    assert proc.returncode == 4 and json.loads(proc.stdout)["clearance"]["inside"]


@pytest.mark.parametrize("scale", [1e-100, 1e-200, 1e-300])
def test_tiny_segments_inside_an_ordinary_frame(scale):
    """Edges far below the path's magnitude (merge tolerance 0) are not scaled by the frame: the segment
    distance and the joint hull test rescale such rows themselves (their fourth powers underflow)."""
    from toolpath.bounds import segment_distances
    from toolpath.rules import hulls_meet_only_at_joint
    rng = np.random.default_rng(0)
    a0, a1, b0, b1 = (rng.normal(size=(50, 3)) for _ in range(4))
    # independent: the closest points of two segments by a fine grid search, at scale 1
    s = np.linspace(0, 1, 401)
    grid = (a0[:, None, None] + s[None, :, None, None] * (a1 - a0)[:, None, None]
            - b0[:, None, None] - s[None, None, :, None] * (b1 - b0)[:, None, None])
    brute = np.sqrt((grid ** 2).sum(-1)).reshape(50, -1).min(axis=1)
    tiny = segment_distances(a0 * scale, a1 * scale, b0 * scale, b1 * scale) / scale
    assert (tiny <= brute * (1 + 1e-12)).all() and (tiny >= brute - 1e-2).all()
    B1, B2 = rng.normal(size=(20, 4, 3)), rng.normal(size=(20, 4, 3))
    B2[:, 0] = B1[:, 3]
    ok = hulls_meet_only_at_joint(B1, B2)
    assert 0 < ok.sum() < len(ok)
    assert (hulls_meet_only_at_joint(B1 * scale, B2 * scale) == ok).all()
