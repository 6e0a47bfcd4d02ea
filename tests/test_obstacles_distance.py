"""Exact segment–triangle distance and the obstacle index, against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from toolpath.distance import segment_triangle_sq
from toolpath.obstacles import Obstacles, load_obstacles

coord = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord).map(np.array)

SEG_T = np.linspace(0.0, 1.0, 401)
N_TRI = 60
UV = np.array([(i / N_TRI, j / N_TRI) for i in range(N_TRI + 1) for j in range(N_TRI + 1 - i)])


def dense_distance(p0, p1, a, b, c):
    """Minimum over a dense grid of segment points × triangle points (an upper bound on the distance)
    and the grid's covering radius (the distance is at least dense minus that)."""
    seg = p0 + SEG_T[:, None] * (p1 - p0)
    tri = a + UV[:, :1] * (b - a) + UV[:, 1:] * (c - a)
    diff = seg[:, None, :] - tri[None, :, :]
    dmin = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff).min())
    longest = max(np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c))
    cover = np.linalg.norm(p1 - p0) / (2 * (len(SEG_T) - 1)) + longest / N_TRI
    return dmin, cover


def exact(p0, p1, a, b, c):
    return float(np.sqrt(segment_triangle_sq(*(np.atleast_2d(v) for v in (p0, p1, a, b, c)))[0]))


@settings(max_examples=100, deadline=None)
@given(point, point, point, point, point)
def test_segment_triangle_matches_dense_sampling(p0, p1, a, b, c):
    d = exact(p0, p1, a, b, c)
    dense, cover = dense_distance(p0, p1, a, b, c)
    assert d <= dense + 1e-9                  # never above a distance actually attained
    assert dense <= d + cover + 1e-9          # never below the true minimum by more than the grid allows


@settings(max_examples=60, deadline=None)
@given(point, point, point, st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.05, 5.0), point)
def test_segment_near_face_interior(a, b, c, u, v, height, direction):
    """A segment crossing (or hovering over) an interior point of the face: distance 0 (or the height)."""
    n = np.cross(b - a, c - a)
    if np.linalg.norm(n) < 1e-3:
        return
    n = n / np.linalg.norm(n)
    if u + v > 1:
        u, v = 1 - u, 1 - v
    u, v = 0.05 + 0.9 * u, 0.05 + 0.9 * v
    u, v = u * 0.9, v * 0.9
    x = a + u * (b - a) + v * (c - a)
    assert exact(x - height * n, x + height * n, a, b, c) == pytest.approx(0.0, abs=1e-9)
    t = direction - np.dot(direction, n) * n       # parallel to the face, at the given height
    if np.linalg.norm(t) < 1e-6:
        return
    t = 1e-3 * t / np.linalg.norm(t)
    assert exact(x + height * n - t, x + height * n + t, a, b, c) == pytest.approx(height, rel=1e-9, abs=1e-9)


def test_degenerate_cases():
    a, b, c = np.array([0.0, 0, 0]), np.array([4.0, 0, 0]), np.array([0.0, 3, 0])
    p = np.array([1.0, 1, 2])
    assert exact(p, p, a, b, c) == pytest.approx(2.0)                        # a point above the face
    assert exact(np.array([5.0, 0, 0]), np.array([9.0, 0, 0]), a, b, c) == pytest.approx(1.0)
    sliver = (a, b, (a + b) / 2)                                             # zero area: its edges remain
    assert exact(np.array([2.0, 2, 0]), np.array([2.0, 5, 0]), *sliver) == pytest.approx(2.0)
    assert exact(np.array([-1.0, 1, 0]), np.array([1.0, 1, 0]), a, b, c) == pytest.approx(0.0)   # coplanar


def brute(obs, P0, P1):
    T = obs.triangles
    out = np.empty(len(P0))
    for i in range(len(P0)):
        k = len(T)
        out[i] = np.sqrt(segment_triangle_sq(np.repeat(P0[i:i + 1], k, 0), np.repeat(P1[i:i + 1], k, 0),
                                             T[:, 0], T[:, 1], T[:, 2]).min())
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_prefilter_never_misses_a_triangle(seed):
    """The index returns the brute-force minimum over all triangles whenever it is below the radius,
    with triangles of very different sizes (one class per size) and segments of very different lengths."""
    rng = np.random.default_rng(seed)
    parts = [trimesh.creation.icosphere(subdivisions=s, radius=r).apply_translation(rng.uniform(-30, 30, 3))
             for s, r in [(0, 20.0), (1, 2.0), (3, 5.0), (2, 0.5)]]
    parts.append(trimesh.creation.box(extents=(60, 1, 60)))
    mesh = trimesh.util.concatenate(parts)
    obs = Obstacles(mesh.triangles)
    P0 = rng.uniform(-40, 40, (200, 3))
    P1 = P0 + rng.normal(size=(200, 3)) * np.exp(rng.uniform(-3, 4, (200, 1)))
    radius = rng.uniform(0.1, 15.0, 200)
    d, nearest = obs.segment_distance(P0, P1, radius)
    ref = brute(obs, P0, P1)
    below = ref < radius
    assert np.allclose(d[below], ref[below], rtol=1e-12, atol=1e-12)
    assert np.all(d[~below] == radius[~below])
    assert np.all(nearest[below] >= 0)
    assert below.sum() > 20 and (~below).sum() > 20


def test_inside_watertight_and_2d_lift(tmp_path):
    box = trimesh.creation.box(extents=(10, 10, 10))
    path = tmp_path / "box.stl"
    box.export(path)
    obs = load_obstacles([path])
    assert obs.watertight == [True]
    assert obs.inside(np.array([[0.0, 0, 0], [4.0, 4, 4], [6.0, 0, 0], [0.0, 0, 20]]))[:, 0].tolist() == \
        [True, True, False, False]
    # a 2D point lies in z = 0: distance to the box is the planar distance to its footprint
    d, _ = obs.point_distance(np.array([[8.0, 9.0]]), np.array([100.0]))
    assert d[0] == pytest.approx(np.hypot(3, 4))


@pytest.mark.parametrize("content,ext", [("x,y\n1,2\n", ".csv"), ("this is not a mesh\n", ".stl"),
                                         ("", ".obj")])
def test_not_a_mesh_is_bad_input(cli, tmp_path, content, ext):
    mesh = tmp_path / f"junk{ext}"
    mesh.write_text(content)
    path = tmp_path / "p.csv"
    path.write_text("0,0\n10,0\n20,5\n")
    out = tmp_path / "out.csv"
    proc = cli("smooth", path, "--obstacles", mesh, "--clearance", "2", "-o", out)
    assert proc.returncode == 3, proc.stderr
    assert str(mesh) in proc.stderr
    assert not out.exists()


def test_touching_boxes_are_closed_and_inside_is_exact():
    """The window scene's boxes touch: trimesh calls the merged mesh not watertight, but it bounds a
    volume; inside must agree with an independent point-in-box test."""
    from tests.conftest import SAMPLES
    mesh = trimesh.load(SAMPLES / "ompl_window3d.stl")
    obs = load_obstacles([SAMPLES / "ompl_window3d.stl"])
    assert obs.watertight == [True]
    boxes = [(np.array(lo), np.array(hi)) for lo, hi in
             [((45.0, 0.0, 0.0), (55.0, 45.5, 100.0)), ((45.0, 54.5, 0.0), (55.0, 100.0, 100.0)),
              ((45.0, 45.5, 0.0), (55.0, 54.5, 45.5)), ((45.0, 45.5, 54.5), (55.0, 54.5, 100.0)),
              ((65.0, 60.0, 0.0), (75.0, 70.0, 80.0))]]
    assert np.allclose(mesh.bounds, [[45, 0, 0], [75, 100, 100]])
    rng = np.random.default_rng(3)
    P = rng.uniform(0, 100, (300, 3))
    truth = np.array([any(np.all((lo < p) & (p < hi)) for lo, hi in boxes) for p in P])
    margin = np.array([min(np.min(np.abs(np.r_[p - lo, hi - p])) for lo, hi in boxes) for p in P])
    keep = margin > 1e-6
    assert np.array_equal(obs.inside(P[keep])[:, 0], truth[keep])
    assert truth.sum() > 10
