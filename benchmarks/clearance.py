"""Clearance certification time: a 10k-waypoint path among 100k triangles (issue 6).

    python benchmarks/clearance.py [--waypoints N] [--spheres K] [--seed S]

Scene (seeded): a 3D random walk of N waypoints (steps 2–8 mm, heading changing smoothly) and K
icospheres of 320 triangles (radius 3–12 mm) placed beside the path, each at a gap of 2.02–4 mm from
the polygon (so the planner's 2 mm clearance holds for every edge, and many edges are near an obstacle).
Measures: building the obstacle index, one certification pass (`check_clearance`), the whole
`smooth`-style certification with refinement (`certify_with_clearance`), and the share of segments
certified by the §4 bound alone. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from toolpath import pipeline
from toolpath.clearance import certify_with_clearance, check_clearance
from toolpath.obstacles import Obstacles
from toolpath.waypoints import Waypoints


def make_scene(n: int, k: int, seed: int, turn: float = 0.7, steps=(2.0, 8.0)):
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(scale=turn, size=(n - 1, 2)), axis=0)
    d = np.column_stack([np.cos(heading[:, 0]) * np.cos(0.3 * np.sin(heading[:, 1])),
                         np.sin(heading[:, 0]) * np.cos(0.3 * np.sin(heading[:, 1])),
                         np.sin(0.3 * np.sin(heading[:, 1]))])
    steps = rng.uniform(*steps, size=n - 1)[:, None] * d
    P = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    # dense samples of the polygon to place spheres at a known gap from it
    t = np.linspace(0, 1, 9)[:-1]
    dense = (P[:-1, None, :] + t[None, :, None] * (P[1:] - P[:-1])[:, None, :]).reshape(-1, 3)
    tree = cKDTree(dense)
    unit = trimesh.creation.icosphere(subdivisions=2)
    tris = []
    while len(tris) < k:
        m = 4 * k
        r = rng.uniform(3.0, 12.0, m)
        gap = rng.uniform(2.02, 4.0, m)
        v = rng.normal(size=(m, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        c = P[rng.integers(len(P), size=m)] + v * (r + gap + 1.0)[:, None]
        # the sampled polygon is within 0.5 mm (half a sample step) of every edge point
        good = tree.query(c)[0] >= r + gap + 0.5
        tris += [unit.vertices[unit.faces] * ri + ci for ri, ci in zip(r[good], c[good])]
    tris = tris[:k]
    return P, np.concatenate(tris)


def terrain_scene(n: int, seed: int):
    """A milled surface: a smooth height field of ~100k triangles, and a raster path 3 mm above it."""
    rng = np.random.default_rng(seed)
    g = 224
    x = np.linspace(0.0, 1000.0, g)
    X, Y = np.meshgrid(x, x, indexing="ij")

    def height(x, y):
        return 20 * np.sin(x / 90.0) * np.cos(y / 130.0) + 8 * np.sin((x + 2 * y) / 60.0)

    Z = height(X, Y)
    V = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    i, j = np.meshgrid(np.arange(g - 1), np.arange(g - 1), indexing="ij")
    a = (i * g + j).ravel()
    faces = np.vstack([np.column_stack([a, a + g, a + 1]), np.column_stack([a + 1, a + g, a + g + 1])])
    T = V[faces]
    passes = 20
    per = n // passes
    rows = []
    for p in range(passes):
        xs = np.linspace(20.0, 980.0, per) + rng.uniform(-0.3, 0.3, per)
        xs = xs if p % 2 == 0 else xs[::-1]
        ys = np.full(per, 25.0 + p * 48.0) + rng.uniform(-0.3, 0.3, per)
        rows.append(np.column_stack([xs, ys, height(xs, ys) + 3.0 + rng.uniform(-0.3, 0.3, per)]))
        if p + 1 < passes:                   # step over to the next pass, following the surface
            ys = np.linspace(ys[-1], ys[-1] + 48.0, 26)[1:-1]
            xs = np.full(len(ys), xs[-1])
            rows.append(np.column_stack([xs, ys, height(xs, ys) + 3.0]))
    return np.vstack(rows), T


def run(name, P, T, clearance):
    from toolpath.certify import certify

    t0 = time.perf_counter()
    obs = Obstacles(T)
    t_index = time.perf_counter() - t0
    wp = Waypoints(P, np.arange(1, len(P) + 1), "<benchmark>")
    prep = pipeline.prepare(wp)
    cert0 = certify(prep.waypoints.points, 0.5, False, "split", "refine")
    t0 = time.perf_counter()
    chk = check_clearance(cert0.pieces, obs, clearance)
    t_pass = time.perf_counter() - t0
    t0 = time.perf_counter()
    cert, summary = certify_with_clearance(prep, obs, clearance)
    t_full = time.perf_counter() - t0
    print(f"| {name} | {len(P):,} | {len(T):,} | {len(chk.ok):,} | {chk.edge_distance.min():.3f} mm | {t_index:.2f} s "
          f"| {t_pass:.2f} s | {t_full:.2f} s ({summary['refinement_rounds']} rounds) "
          f"| {chk.by_bound.mean():.1%} ({int(chk.by_bound.sum()):,}) | {int((~chk.by_bound).sum()):,} "
          f"| {summary['inserted_points']:,} | {summary['certified']} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--waypoints", type=int, default=10_000)
    ap.add_argument("--spheres", type=int, default=313)        # 313 × 320 = 100,160 triangles
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--clearance", type=float, default=2.0)
    args = ap.parse_args()
    print("| scene | waypoints | triangles | segments | min edge distance | index build | one pass "
          "(`check_clearance`) | certify with refinement (incl. §3–5 rules) | by bound alone | checked densely "
          "| points inserted | certified |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    t0 = time.perf_counter()
    scene = make_scene(args.waypoints, args.spheres, args.seed)
    print(f"(scene built in {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    run("spheres beside a 3D walk (steps 2-8 mm)", *scene, args.clearance)
    scene = make_scene(args.waypoints, args.spheres, args.seed, turn=1.5, steps=(5.0, 30.0))
    run("spheres beside a jagged RRT-like walk (steps 5-30 mm)", *scene, args.clearance)
    run("raster 3 mm over a terrain", *terrain_scene(args.waypoints, args.seed), args.clearance)


if __name__ == "__main__":
    main()
