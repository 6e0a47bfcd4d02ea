"""Time `toolpath check` on certifiable paths of 10^4, 10^5, 10^6 waypoints, beside numpy.loadtxt.

    python benchmarks/certify.py [--sizes 10000,100000,1000000] [--dim 2]

The path is a seeded x-monotone wandering curve (heading 1·sin(phase), phase steps up to 0.3 rad; edge
lengths vary by a factor 3), so it is certifiable as given: every vertex angle is far above 60° and the regions of
non-adjacent segments are apart. Prints one row per size: loadtxt seconds, the whole `toolpath check`
command (a subprocess: start-up, reading, certification) and the in-process certification alone.

    python benchmarks/certify.py --broad-phase [--sizes 10000,100000]

compares the two broad phases of the global rule side by side, alternating, in-process: the compiled grid
(toolpath/_broadphase.c) and the numpy sort-and-sweep with its k-d tree fallback, on the wandering path
(certified as given) and on a rough 3D random walk (edge lengths varying 100x) with corners split and
overlaps refined, as `toolpath smooth` does by default.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def wandering_path(n: int, dim: int = 2, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    heading = 1.0 * np.sin(np.cumsum(rng.uniform(0.0, 0.3, n - 1)))    # |heading| ≤ 1 rad: x-monotone
    lengths = rng.uniform(1.0, 3.0, n - 1)
    steps = np.column_stack([np.cos(heading), np.sin(heading)]) * lengths[:, None]
    if dim == 3:
        steps = np.column_stack([steps, rng.uniform(0.0, 0.5, n - 1)])
    return np.vstack([np.zeros(dim), np.cumsum(steps, axis=0)])


def broad_phase_rows(sizes, repeat: int = 3) -> None:
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
    from conftest import random_walk
    from toolpath import broadphase, certify as certify_module
    if not broadphase.available():
        sys.exit("the compiled broad phase is not built here")
    grid = broadphase.available
    print("| path | n | rounds | grid s | numpy broad phase s | ratio |")
    print("|---|---|---|---|---|---|")
    for n in sizes:
        for name, P, kw in (("wandering, as given", wandering_path(n), {}),
                            ("rough 3D walk, corners split, refined", random_walk(n, 3, 100.0, seed=7),
                             dict(corners="split", overlaps="refine"))):
            times = {True: [], False: []}
            for _ in range(repeat):
                for use_grid in (True, False):
                    broadphase.available = grid if use_grid else (lambda: False)
                    t = time.perf_counter()
                    cert = certify_module.certify(P, 0.5, False, **kw)
                    times[use_grid].append(time.perf_counter() - t)
            broadphase.available = grid
            g, f = min(times[True]), min(times[False])
            print(f"| {name} | {n} | {cert.rounds} | {g:.3f} | {f:.3f} | {f / g:.2f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,100000,1000000")
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    ap.add_argument("--broad-phase", action="store_true", help="the compiled grid against the numpy broad phase")
    args = ap.parse_args()
    if args.broad_phase:
        broad_phase_rows(list(map(int, args.sizes.split(","))))
        return
    from toolpath.certify import certify
    print(f"{'n':>9} {'loadtxt s':>10} {'check s':>9} {'ratio':>6} {'certify s':>10} {'certified':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in map(int, args.sizes.split(",")):
            P = wandering_path(n, args.dim)
            path = os.path.join(tmp, f"path{n}.csv")
            np.savetxt(path, P, delimiter=",", fmt="%.6f",
                       header=",".join("xyz"[: args.dim]), comments="")
            t = time.perf_counter()
            Q = np.loadtxt(path, delimiter=",", skiprows=1)
            t_load = time.perf_counter() - t
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "toolpath", "check", path, "-q"],
                                  capture_output=True, text=True)
            t_check = time.perf_counter() - t
            t = time.perf_counter()
            cert = certify(Q, 0.5, False)
            t_cert = time.perf_counter() - t
            ok = proc.returncode == 0 and cert.certified
            print(f"{n:>9} {t_load:>10.3f} {t_check:>9.3f} {t_check / t_load:>6.1f} {t_cert:>10.3f} "
                  f"{str(ok):>9}", flush=True)
            if proc.returncode not in (0, 4):
                print(proc.stderr, file=sys.stderr)


if __name__ == "__main__":
    main()
