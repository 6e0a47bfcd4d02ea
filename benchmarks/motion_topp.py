"""The time-optimal feed profile (toolpath.motion.feed) side by side with TOPP-RA on the same paths and
limits: durations, their ratio, compute times, their ratio, and whether each result violates a limit
when checked densely.

    pip install 'toolpath[bench]'            # toppra
    python benchmarks/motion_topp.py [--sizes 100,1000,10000] [--toppra-grid default,1,4] [--per-segment K]

The paths are certified wiggly x-monotone walks (:func:`walk`, seed per size) in 2D, split at no
corner; both planners get the same curve, TOPP-RA as a path in the curve's knot parameter (the exact
Catmull-Rom segments, not a spline through samples), each piece rest to rest. TOPP-RA's grid has
``--toppra-grid`` points per segment (uniform in the knot parameter; its duration still changes as the
grid is refined), or with ``default`` the grid TOPP-RA chooses itself (``propose_gridpoints``, its default
error 1e-3 and at least 100 points; the table shows "dK", K its points per segment), ours the
library's default grid ("auto": 16 to 96 intervals per segment from the
segment's parameter speed, see toolpath.motion.feed_passes.adaptive_counts) or ``--per-segment`` K;
"vs fine" is our duration over ours at ``--fine`` (192) per segment; "matched" the coarsest grid of
:data:`LADDER` whose duration is within 1 % of TOPP-RA's or shorter (the issue's criterion: as short a
motion, computed how much faster). Limits: vmax (50, 40) mm/s, amax (500, 400) mm/s², no path feed limit
beyond the axes'. Times are CPU seconds of this process (``time.process_time``, all its threads: on a
shared machine wall time mostly measures the others); ours the best of ``--repeat`` runs. "violation"
is the largest ratio |v_i|/vmax_i, |a_i|/amax_i found at 40 samples per grid interval of each (TOPP-RA's
derivatives from its own output trajectory, ParametrizeSpline; ours from Profile.evaluate), then the
same from finite differences of positions at 1 kHz.

Measured at 10^4 waypoints (``--sizes 10000 --toppra-grid 1,4``; 2 cores shared with 5 other jobs, load
average 6.6-7.0 during the run, so CPU times vary by up to 2x between runs; TOPP-RA 0.6.10, seidel solver):

    TOPP-RA grid  T toppra s  ours/seg  T ours s  ratio  vs fine  CPU toppra  CPU ours  speed-up  violation
         1         741.77      auto     535.98   0.7226  1.0089    0.308 s    0.0371 s    8.3x   1.736 / 1.0000
         1         741.77        2      683.94   0.9220  1.2874    0.308 s    0.0062 s   49.6x   1.736 / 1.0000
         4         586.76      auto     535.98   0.9135  1.0089    1.669 s    0.0371 s   45.0x   2.335 / 1.0000
         4         586.76        6      568.80   0.9694  1.0707    1.669 s    0.0113 s  147.3x   2.335 / 1.0000

TOPP-RA on the grid it chooses itself, the way it runs when given no grid (``--sizes 100,10000
--toppra-grid default,1,4`` in one run, load average 5.4):

    waypoints  grid/seg  T toppra s  T ours s  ratio   CPU toppra  CPU ours  speed-up  violation
       100       42       5.3999     5.4157  1.0029    1.125 s    0.0013 s    860x   1.369 / 1.0000
     10000       33     537.7883   535.9779  0.9966   59.317 s    0.0350 s   1695x   1.529 / 1.0000

(ours on its default grid; violation: TOPP-RA's dense / ours; at 1 kHz TOPP-RA's is 1.159 and 1.227)

(in the same run TOPP-RA at 1 point per segment: 0.400 s, 11.4x; at 4: 1.393 s, 39.8x).

(violation: TOPP-RA's / ours. The same durations as before the kernel evaluated each grid node once and the
Python around it was trimmed — the profile is the same bit for bit — and 0.0404 s then: 7.6x.)

At one point per segment TOPP-RA's motion is both longer and over the limits (1.74x): its grid misses
what happens between waypoints. Our cost is in the C passes, about 0.13 us per interval (235 000 at
10^4 waypoints by default; the Python around them is 1.5-3 ms). The default grid is 0.9 % above our
fine grid (the discretization's convergence is first order where acceleration binds, between h and
h^1.5 measured, mostly on accelerating arcs; 24 per segment everywhere: 240 000 intervals, 1.02 %).
TOPP-RA at 16-64 points per segment comes within 0.8 % of our default (ratio 0.9925-1.0038 at 100
and 1000 waypoints), at 90x to 670x our CPU time.

What would not make the default 3x cheaper (issue 22; measured on these walks, excess over a fine grid):
the Bernstein hull is not the loss — the same passes with the limits checked at 33 points per interval
(not sound) are only 1-3 % closer (100 waypoints, 8 and 16 per segment: 3.60 % / 1.45 % against 3.66 % /
1.46 %); σ̇² quadratic per interval (σ̈ linear, a third unknown per interval; prototyped with a general
LP solver per interval) converges faster, 0.89 % at 8 per segment on 1000 waypoints (8 012 intervals,
against 0.87 % for the default's 22 986), but every interval's LP then has 3 unknowns and about 24 rows
instead of 2 and 18: the present kernel made to solve a full 2-unknown LP in both passes (a lower bound
of that cost) takes 1.65x as long per interval (244 against 148 ns), so the gain would be 1.75x at the
very most and likely 1-1.5x; v² instead of σ̇² linear per interval: 25-30 % less excess; intervals
uniform in arc length: worse (4.3 % against 3.7 % at 8 per segment, 100 waypoints); denser toward the
waypoints (t − 0.6 t(1 − t)(1 − 2t)): 15 % less excess at the default counts (1000 waypoints), mixed on
60 random short paths (worst 1.059 against 1.045); the ideal count per segment (from each segment's
measured excess): 18 % fewer intervals at best. In the kernel, division-free or branch-free row loops and
a Newton or envelope walk instead of Seidel's method measured no faster.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from toolpath.curve import Curve  # noqa: E402
from toolpath.motion.feed import feed_profile, kernel_available  # noqa: E402

VMAX = np.array([50.0, 40.0])
AMAX = np.array([500.0, 400.0])
PARAMETRIZER = "ParametrizeSpline"       # TOPP-RA's default output


def walk(n: int, seed: int) -> np.ndarray:
    """An x-monotone wiggly path (so its polygon cannot cross itself): headings within ±75° of +x,
    turning up to ±52° per waypoint, edges 0.5–3 mm."""
    rng = np.random.default_rng(seed)
    heading = np.empty(n - 1)
    h = 0.0
    turns = rng.uniform(-0.9, 0.9, n - 1)
    for k in range(n - 1):
        h = float(np.clip(h + turns[k], -1.3, 1.3))
        heading[k] = h
    steps = np.column_stack([np.cos(heading), np.sin(heading)]) * rng.uniform(0.5, 3.0, n - 1)[:, None]
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])


def certified_pieces(points: np.ndarray):
    from toolpath.certify import certify
    return certify(points, 0.5, False, "split", "refine").pieces


def knot_path(curve: Curve):
    from toppra.interpolator import AbstractGeometricPath

    class KnotPath(AbstractGeometricPath):
        """The Catmull-Rom curve in its knot parameter σ (Eq. 1), derivatives in σ."""

        def __call__(self, ss, order=0):
            scalar = np.ndim(ss) == 0
            ss = np.atleast_1d(np.asarray(ss, dtype=float))
            seg = np.clip(np.searchsorted(curve.knots, ss, side="right") - 1, 0, curve.n_segments - 1)
            t = (ss - curve.knots[seg]) / curve.spans[seg]
            out = curve.segment_eval(seg, t, order) / (curve.spans[seg] ** order)[:, None]
            return out[0] if scalar else out

        @property
        def dof(self):
            return curve.dim

        @property
        def path_interval(self):
            return np.array([0.0, curve.knots[-1]])

    return KnotPath()


def run_toppra(pieces, per_segment: int):
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint
    toppra.setup_logging("WARNING")
    logging.getLogger("toppra").setLevel(logging.ERROR)
    vel = constraint.JointVelocityConstraint(np.column_stack([-VMAX, VMAX]))
    acc = constraint.JointAccelerationConstraint(np.column_stack([-AMAX, AMAX]))
    trajs, total, elapsed = [], 0.0, 0.0
    for c in pieces:
        grid = None                     # per_segment None: TOPP-RA's own grid (propose_gridpoints)
        if per_segment is not None:
            u = np.linspace(0, c.n_segments, c.n_segments * per_segment + 1)
            grid = np.interp(u, np.arange(c.n_segments + 1), c.knots)
            grid[-1] = c.knots[-1]
        t0 = time.process_time()
        inst = algo.TOPPRA([vel, acc], knot_path(c), gridpoints=grid, solver_wrapper="seidel",
                           parametrizer=PARAMETRIZER)
        traj = inst.compute_trajectory(0, 0)
        elapsed += time.process_time() - t0
        if traj is None:
            return None, elapsed, None
        trajs.append((traj, len(inst.gridpoints) - 1))
        total += traj.duration
    return total, elapsed, trajs


def worst(vel, acc):
    return max(float((np.abs(vel) / VMAX).max()), float((np.abs(acc) / AMAX).max()))


def fd_worst(pos, h):
    """Largest limit ratio of the velocity and acceleration from differences of positions at step h."""
    v = np.diff(pos, axis=0) / h
    a = np.diff(pos, 2, axis=0) / (h * h)
    return worst(v, a)


def check_toppra(trajs):
    dense = fd = 0.0
    for traj, n in trajs:
        t = np.linspace(0, traj.duration, 40 * n + 1)
        dense = max(dense, worst(traj(t, 1), traj(t, 2)))
        tk = np.arange(0, traj.duration, 1e-3)
        fd = max(fd, fd_worst(traj(tk), 1e-3))
    return dense, fd


def check_ours(profile, chunk: int = 20_000):
    """(dense, finite-difference) violations, in chunks of intervals (40 samples each) to bound memory."""
    n, dense = profile.n_intervals, 0.0
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        t = np.interp(np.linspace(lo, hi, 40 * (hi - lo) + 1), np.arange(n + 1), profile.times)
        _, vel, acc = profile.evaluate(t)
        dense = max(dense, worst(vel, acc))
    pos, _, _ = profile.evaluate(np.arange(0, profile.duration, 1e-3))
    return dense, fd_worst(pos, 1e-3)


#: Our grids tried for the matched comparison, finest first.
LADDER = (24, 16, 12, 8, 6, 4, 3, 2)


def ours(pieces, per_segment: int | None, repeat: int):
    """(profile, best CPU seconds of ``repeat`` runs)."""
    best, profile = np.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        profile = feed_profile(pieces, feed=float(np.linalg.norm(VMAX)), vmax=VMAX, amax=AMAX,
                               per_segment=per_segment)
        best = min(best, time.process_time() - t0)
    return profile, best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="100,1000,10000")
    ap.add_argument("--toppra-grid", default="4", help="TOPP-RA grid points per segment (comma list; "
                    "'default': TOPP-RA's own choice, propose_gridpoints with its default error 1e-3)")
    ap.add_argument("--per-segment", type=int, default=None,
                    help="our intervals per segment (default: the library's default grid, adaptive)")
    ap.add_argument("--fine", type=int, default=192, help="our fine grid (intervals per segment), for ours/fine")
    ap.add_argument("--repeat", type=int, default=3, help="our timing: best of this many runs")
    args = ap.parse_args(argv)
    try:
        import toppra  # noqa: F401
    except ImportError:
        sys.exit("needs TOPP-RA: pip install 'toolpath[bench]' (or pip install toppra)")
    grids = [None if g == "default" else int(g) for g in str(args.toppra_grid).split(",")]
    label = "auto" if args.per_segment is None else str(args.per_segment)
    print(f"C kernel: {kernel_available()}; TOPP-RA grids {grids}/segment, ours {label} (auto: the default "
          f"grid), fine {args.fine}/segment, and ours matched: the coarsest of {LADDER} whose duration is "
          f"within 1 % of TOPP-RA's or shorter")
    print(f"{'waypoints':>9} {'grid':>4} {'T toppra':>10} {'ours/seg':>8} {'T ours':>10} {'ratio':>7} "
          f"{'vs fine':>7} {'s toppra':>9} {'s ours':>8} {'speedup':>8} {'viol toppra':>13} {'viol ours':>13}")
    for n in map(int, args.sizes.split(",")):
        pieces = certified_pieces(walk(n, seed=n))
        default = ours(pieces, args.per_segment, args.repeat)
        fine = feed_profile(pieces, feed=float(np.linalg.norm(VMAX)), vmax=VMAX, amax=AMAX,
                            per_segment=args.fine).duration
        checked = {}
        for grid in grids:
            duration, elapsed, trajs = run_toppra(pieces, grid)
            if grid is None:
                grid = f"d{sum(n for _, n in trajs) / sum(c.n_segments for c in pieces):.0f}" if trajs else "d"
            if duration is None:
                print(f"{n:>9} {grid:>4} TOPP-RA failed; ours {default[0].duration:.4f} s in {default[1]:.4f} s")
                continue
            theirs = check_toppra(trajs)
            matched = None
            for K in LADDER:
                cand = ours(pieces, K, args.repeat)
                if cand[0].duration <= 1.01 * duration:
                    matched = (str(K), *cand)
                else:
                    break
            rows = [(label, *default)]
            if matched is not None and matched[0] != label:
                rows.append(matched)
            for K, profile, best in rows:
                if K not in checked:
                    checked[K] = check_ours(profile)
                mine = checked[K]
                print(f"{n:>9} {grid:>4} {duration:>10.4f} {K:>8} {profile.duration:>10.4f} "
                      f"{profile.duration / duration:>7.4f} {profile.duration / fine:>7.4f} {elapsed:>9.3f} "
                      f"{best:>8.4f} {elapsed / best:>8.1f} {theirs[0]:>6.4f}/{theirs[1]:.4f} "
                      f"{mine[0]:>6.4f}/{mine[1]:.4f}", flush=True)
    print("ratio: our duration / TOPP-RA's; vs fine: our duration / ours at the fine grid; violation: largest "
          "|v|/vmax, |a|/amax, dense derivatives / finite differences at 1 kHz (> 1: a limit is exceeded)")

if __name__ == "__main__":
    main()
