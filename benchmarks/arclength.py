"""Arc-length sampling: cost per sample and spacing error, against `splines` and the evaluation floor.

    python benchmarks/arclength.py                  # n = 10^3, 10^4, 10^5 and the end-to-end CLI comparison
    python benchmarks/arclength.py --baseline REV   # the same, side by side with toolpath/arclength.py of REV
    python benchmarks/arclength.py --numpy-form     # also this tree without its compiled kernel

For every seeded 3D random walk (edge lengths varying 100x) the path is sampled at a step S giving about
10 samples per segment. Columns: "lengths ms", the lengths pass alone (`ArcLength(curve).total`: every
segment length; the constructor is lazy, so timing `ArcLength(curve)` alone would measure nothing), which
`--step` does not need separately: it streams; the cost per sample of `sample_step` (its own lengths
pass included), the floor (Curve.segment_eval at the same number of given parameters), their ratio, and
the max spacing error |C(s_k) - exact point at k·S| / S, the exact point computed independently on a
subset of samples (scipy quad of |C'| per segment + brentq). `splines` (CatmullRom(alpha=0.5) +
UnitSpeedAdapter) is timed on a prefix of the n = 10^3 path only (it costs ~20 ms per sample).

With ``--baseline REV`` the module of revision REV (``git show REV:toolpath/arclength.py``) is loaded
beside the current one and every timing alternates between the two, so that a noisy machine affects
both alike; the end-to-end CLI run uses an export of REV (``git archive``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from conftest import random_walk  # noqa: E402

from toolpath.arclength import ArcLength  # noqa: E402
from toolpath.curve import Curve  # noqa: E402


def interleaved(fs, repeat=3):
    """Best time of every function in ``fs``, the runs alternating between them (noise hits all alike)."""
    times = [[] for _ in fs]
    outs = [None] * len(fs)
    for _ in range(repeat):
        for i, f in enumerate(fs):
            t0 = time.perf_counter()
            outs[i] = f()
            times[i].append(time.perf_counter() - t0)
    return [min(t) for t in times], outs


def reference_cumulative(curve):
    """Cumulative arc lengths by scipy quad (8 pieces per segment), independently of toolpath."""
    c = curve._coef

    def speed(i, t):
        return float(np.linalg.norm(c[1][i] + 2 * c[2][i] * t + 3 * c[3][i] * t * t))

    # quad on the whole [0, 1] can miss digits with a falsely small error estimate: 8 pieces each.
    edges = np.linspace(0, 1, 9)
    seglen = np.array([sum(quad(lambda t: speed(i, t), a, b, epsabs=0, epsrel=1e-13, limit=200)[0]
                           for a, b in zip(edges[:-1], edges[1:])) for i in range(curve.n_segments)])
    cum = [0.0]                                  # Neumaier-compensated prefix sums (plain cumsum
    total, comp = 0.0, 0.0                       # loses ~1e-8 of a step over 10^5 segments)
    for x in seglen:
        y = total + x
        comp += (total - y) + x if abs(total) >= abs(x) else (x - y) + total
        total = y
        cum.append(total + comp)
    return np.array(cum), seglen, speed


def exact_errors(curve, step, pts, picks, ref):
    """|pts[k] − C(exact s = k·S)| / S for k in picks, by quad + brentq, independently of toolpath."""
    c = curve._coef
    cum, seglen, speed = ref
    errs = []
    for k in picks:
        s = k * step
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, curve.n_segments - 1)
        r = s - cum[i]
        g = lambda t: quad(lambda x: speed(i, x), 0, t, epsabs=1e-15, epsrel=1e-13, limit=200)[0] - r  # noqa
        t = brentq(g, 0, 1, xtol=1e-15) if 0 < r < seglen[i] else (0.0 if r <= 0 else 1.0)
        X = ((c[3][i] * t + c[2][i]) * t + c[1][i]) * t + c[0][i]
        errs.append(np.linalg.norm(pts[k] - X) / step)
    return max(errs)


def load_module(src, name):
    """Python source of toolpath/arclength.py as a module of its own (it imports the current toolpath)."""
    import importlib.util
    spec = importlib.util.spec_from_loader(name, loader=None)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod                 # dataclasses look their module up
    exec(compile(src, name, "exec"), mod.__dict__)
    if not hasattr(mod, "sample_step"):          # since the split: the samplers are in toolpath.sampling
        from toolpath.sampling import sample_step
        mod.sample_step = lambda curve, step, arc=None: sample_step(curve, step, arc or mod.ArcLength(curve))
    return mod


def load_baseline(rev):
    """toolpath/arclength.py of git revision ``rev`` as a module."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:toolpath/arclength.py"],
                         check=True, capture_output=True, text=True).stdout
    return load_module(src, f"{rev}:toolpath/arclength.py")


def load_numpy_form():
    """This tree's toolpath/arclength.py without the compiled kernel (its fallback)."""
    mod = load_module((ROOT / "toolpath" / "arclength.py").read_text(), "arclength (numpy form)")
    mod._KERNEL = None
    return mod


def splines_row(P, samples):
    try:
        import splines
    except ImportError:
        return None
    cr = splines.CatmullRom(P, alpha=0.5)
    us = splines.UnitSpeedAdapter(cr)
    s = np.linspace(us.grid[0], us.grid[-1], samples)
    t0 = time.perf_counter()
    us.evaluate(s)
    return (time.perf_counter() - t0) / samples


def step_error_by_ratio(seed: int = 1, per_bin: int = 30, segments: int = 30):
    """The --step error as a function of (length of the segment holding the sample) / S, against a
    30-digit reference independent of toolpath (mpmath quad of |C'| on the float power basis, the
    root of the arc length by mpmath's Newton; in doubles, quad+brentq are only good to ~1e-13 of the
    segment, which at 1/5000 of a segment is already 5e-10·S). One 3D random walk (edges varying 100x)
    at two steps, 1/2000 and 1/20000 of its mean segment; the samples binned by that ratio."""
    import mpmath
    from toolpath.sampling import sample_step
    mpmath.mp.dps = 30
    P = random_walk(segments + 1, 3, 100.0, seed=seed)
    curve = Curve(P, 0.5)
    c = [[[mpmath.mpf(float(v)) for v in row] for row in k] for k in curve._coef]    # (4, m, 3)

    def speed(i, t):
        return mpmath.sqrt(sum((c[1][i][d] + 2 * c[2][i][d] * t + 3 * c[3][i][d] * t * t) ** 2
                               for d in range(3)))

    seglen = [mpmath.quad(lambda t: speed(i, t), [0, 0.25, 0.5, 0.75, 1]) for i in range(curve.n_segments)]
    cum = [mpmath.mpf(0)]
    for x in seglen:
        cum.append(cum[-1] + x)
    mean = float(cum[-1]) / curve.n_segments
    edges = [0, 1000, 2000, 3000, 5000, 10000, 20000, 50000, np.inf]
    worst = {}
    rng = np.random.default_rng(seed)
    for ratio in (2000, 20000):
        S = mean / ratio
        pts = sample_step(curve, S)[0]
        k = np.arange(len(pts) - 1)                       # the multiples (the endpoint left out)
        seg = np.searchsorted(np.array([float(x) for x in cum]), k * S, side="right") - 1
        seg = np.minimum(seg, curve.n_segments - 1)
        r = np.array([float(seglen[i]) for i in seg]) / S
        which = np.digitize(r, edges) - 1
        for b in np.unique(which):
            pick = rng.choice(np.flatnonzero(which == b), min(per_bin, int((which == b).sum())), replace=False)
            for j in pick:
                i, target = int(seg[j]), mpmath.mpf(int(k[j])) * mpmath.mpf(S) - cum[int(seg[j])]
                t = mpmath.findroot(lambda x: mpmath.quad(lambda y: speed(i, y), [0, x]) - target,
                                    float(target / seglen[i]), df=lambda x: speed(i, x)) \
                    if 0 < target < seglen[i] else mpmath.mpf(0 if target <= 0 else 1)
                X = [((c[3][i][d] * t + c[2][i][d]) * t + c[1][i][d]) * t + c[0][i][d] for d in range(3)]
                err = float(mpmath.sqrt(sum((mpmath.mpf(float(pts[j][d])) - X[d]) ** 2 for d in range(3)))) / S
                worst[b] = max(worst.get(b, 0.0), err)
    print("| segment / S | samples checked | max error / S |")
    print("|---|---|---|")
    for b in sorted(worst):
        print(f"| {edges[b]:g} – {edges[b + 1]:g} | up to {per_bin} per step | {worst[b]:.2e} |")


def tolerance_ratio(sizes=(1000, 3000), rels=(1e-3, 1e-4, 1e-5)):
    """Vertices of the tolerance polyline over the asymptotic optimum ∫√(κ/(8E)) ds, the integral taken
    independently of toolpath (scipy quad per segment of √(|C'×C''|/|C'|) from the power basis). Seeded
    random walks (edges varying 10x) of ``sizes`` segments, 2D and 3D, E = rel × the bounding-box
    diagonal (1e-3: the default); paths over 2,000 segments are placed in one pass."""
    from toolpath.chords import tolerance_polyline
    print("| segments | dim | E / diagonal | vertices | optimum | vertices per segment | ratio |")
    print("|---|---|---|---|---|---|---|")
    for m in sizes:
        for dim in (2, 3):
            P = random_walk(m + 1, dim, 10.0, seed=m + dim)
            curve = Curve(P, 0.5)
            _, c1, c2, c3 = curve._coef

            def g(t, i):
                d1 = c1[i] + 2 * c2[i] * t + 3 * c3[i] * t * t
                d2 = 2 * c2[i] + 6 * c3[i] * t
                a, b, ab = d1 @ d1, d2 @ d2, d1 @ d2
                return np.sqrt(np.sqrt(max(a * b - ab * ab, 0.0)) / np.sqrt(a)) if a > 0 else 0.0

            phi = sum(quad(g, 0, 1, args=(i,), epsabs=0, epsrel=1e-9, limit=100)[0] for i in range(m))
            diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
            for rel in rels:
                tol = rel * diag
                n = len(tolerance_polyline(curve, tol)[0]) - 1           # chords
                opt = phi / np.sqrt(8 * tol)
                print(f"| {m} | {dim} | {rel:g} | {n + 1} | {opt:.0f} | {n / m:.1f} | {n / opt:.3f} |", flush=True)


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", metavar="REV", help="compare with toolpath/arclength.py of this revision")
    ap.add_argument("--sizes", default="1000,10000,100000", help="waypoint counts (comma separated)")
    ap.add_argument("--no-end-to-end", action="store_true")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of each (best taken; default 5)")
    ap.add_argument("--numpy-form", action="store_true",
                    help="also time this tree without its compiled kernel (the numpy fallback)")
    ap.add_argument("--step-error", action="store_true",
                    help="only the --step error by (segment length)/S, against a 30-digit reference")
    ap.add_argument("--tolerance-ratio", action="store_true",
                    help="only the tolerance polyline's vertices over an independent optimum")
    args = ap.parse_args(argv)
    if args.tolerance_ratio:
        return tolerance_ratio()
    if args.step_error:
        return step_error_by_ratio()
    import types

    import toolpath.arclength as arclength
    from toolpath.sampling import sample_step
    current = types.SimpleNamespace(ArcLength=arclength.ArcLength, sample_step=sample_step,
                                    _KERNEL=arclength._KERNEL)
    versions = [("this tree", current)]
    if args.numpy_form and current._KERNEL is not None:
        versions.append(("numpy form", load_numpy_form()))
    if args.baseline:
        versions.insert(0, (f"baseline {args.baseline}", load_baseline(args.baseline)))
    print("| n waypoints | version | samples | lengths ms | toolpath µs/sample | floor µs/sample | ratio | "
          "max spacing error / S | splines µs/sample |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in map(int, args.sizes.split(",")):
        P = random_walk(n, 3, 100.0, seed=n)
        curve = Curve(P, 0.5)
        step = ArcLength(curve).total / (10 * curve.n_segments)
        N = len(current.sample_step(curve, step)[0])
        rng = np.random.default_rng(0)
        u = np.sort(rng.uniform(0, curve.n_segments, N))
        seg, t = curve.split_parameter(u)
        # All timings alternate in one loop: the lengths pass (the constructor is lazy: `.total` makes it
        # compute every segment length), sample_step of every version, and the floor.
        k = len(versions)
        times, outs = interleaved([lambda m=m: m.ArcLength(curve).total for _, m in versions]
                                  + [lambda m=m: m.sample_step(curve, step) for _, m in versions]
                                  + [lambda: curve.segment_eval(seg, t)], repeat=args.repeat)
        builds, costs, floor, outs = times[:k], times[k:2 * k], times[-1], outs[k:2 * k]
        picks = np.unique(np.concatenate([[0, 1, N - 2], rng.integers(0, N - 1, 200)]))
        ref = reference_cumulative(curve)
        for (name, _), build, cost, (pts, _) in zip(versions, builds, costs, outs):
            err = exact_errors(curve, step, pts, picks, ref)
            sp = ""
            if n == 10**3 and name == "this tree":
                r = splines_row(P[:31], 50)
                sp = f"{r * 1e6:.0f} (30 segments, 50 samples)" if r else "not installed"
            print(f"| {n} | {name} | {len(pts)} | {build * 1e3:.1f} | {cost / len(pts) * 1e6:.3f} | "
                  f"{floor / N * 1e6:.3f} | {cost / floor:.2f} | {err:.1e} | {sp} |", flush=True)
    if not args.no_end_to_end:
        end_to_end(args.baseline, repeat=args.repeat)


TRIVIAL = """
import sys, numpy as np
from toolpath.io import read_waypoints
from toolpath.io.output import atomic_output
from toolpath.io.polyline import write_csv
from toolpath.curve import Curve
wp = read_waypoints(sys.argv[1])
c = Curve(wp.points, 0.5)
pts = c(np.linspace(0, c.n_segments, int(sys.argv[3])))
with atomic_output(sys.argv[2]) as f:
    write_csv(f, [(pts, False)])
"""

# The same with numpy's own reader and writer, as a script of one's own would do it.
TRIVIAL_NUMPY = """
import sys, numpy as np
from toolpath.curve import Curve
P = np.loadtxt(sys.argv[1], delimiter=",", skiprows=1)
c = Curve(P, 0.5)
pts = c(np.linspace(0, c.n_segments, int(sys.argv[3])))
np.savetxt(sys.argv[2], pts, delimiter=",", header="x,y,z", comments="")
"""


def end_to_end(baseline=None, repeat=3):
    """`toolpath smooth --step` on a 100k-waypoint walk into ~10^6 points, against the trivial pipelines,
    all alternating in one run. With `--corners ignore --overlaps ignore` the path is smoothed as given
    (what the step accuracy is checked on), and sampled on a second thread while it is certified (two
    cores; the trivial pipelines use one); with the default repairs this walk gets 24,980 corners split
    and 12 rounds of refinement, and is sampled after them."""
    P = random_walk(100_000, 3, 100.0, seed=7)
    curve = Curve(P, 0.5)
    step = ArcLength(curve).total / 1_000_000
    with tempfile.TemporaryDirectory() as d:
        src = os.path.join(d, "walk.csv")
        np.savetxt(src, P, delimiter=",", header="x,y,z", comments="")
        scripts = {}
        for name, text in (("trivial", TRIVIAL), ("trivial numpy", TRIVIAL_NUMPY)):
            scripts[name] = os.path.join(d, name.replace(" ", "_") + ".py")
            Path(scripts[name]).write_text(text)
        trees = [("this tree", str(ROOT))]
        if baseline:
            export = os.path.join(d, "baseline")
            os.mkdir(export)
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", baseline, "toolpath"],
                                     check=True, capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", export], input=archive, check=True)
            trees.insert(0, (f"baseline {baseline}", export))

        # Bytecode is cached (outside the trees) as an installed package has it: without, every run
        # compiles toolpath's modules again (~0.05 s for the CLI's), which an install does once.
        cache = os.path.join(d, "pycache")

        def run(args, tree):
            # cwd outside any tree: `python -m` puts the cwd first on sys.path, ahead of PYTHONPATH.
            env = dict(os.environ, PYTHONPATH=tree, PYTHONPYCACHEPREFIX=cache)
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, *args], check=True, env=env, capture_output=True, cwd=d)
            return time.perf_counter() - t0

        smooth = ["-m", "toolpath", "smooth", src, "-o", os.path.join(d, "a.csv"), "-q", "--step", repr(step)]
        runs = {}
        for name, tree in trees:                         # once untimed: the bytecode cache is filled
            run(smooth + ["--corners", "ignore", "--overlaps", "ignore"], tree)
        for name, script in scripts.items():
            run([script, src, os.path.join(d, "b.csv"), "10"], str(ROOT))
        for _ in range(repeat):
            for name, tree in trees:
                runs.setdefault((name, "ignore"), []).append(
                    run(smooth + ["--corners", "ignore", "--overlaps", "ignore"], tree))
                rows = sum(1 for _ in open(os.path.join(d, "a.csv"))) - 1
                runs.setdefault((name, "default repairs"), []).append(run(smooth, tree))
            for name, script in scripts.items():
                runs.setdefault((name, ""), []).append(run([script, src, os.path.join(d, "b.csv"), str(rows)],
                                                           str(ROOT)))
    base, base_np = min(runs[("trivial", "")]), min(runs[("trivial numpy", "")])
    print(f"\nend to end, 100k waypoints -> {rows} points (best of {repeat}, alternating; smooth with the "
          f"rules ignored samples on a second thread while it certifies):\n")
    print("| pipeline | s | ratio to trivial (toolpath's reader and writer) "
          "| ratio to trivial (numpy loadtxt/savetxt) |")
    print("|---|---|---|---|")
    print(f"| trivial: read, evaluate at uniform parameters, write | {base:.2f} | 1 | {base / base_np:.2f} |")
    print(f"| trivial with numpy's reader and writer | {base_np:.2f} | {base_np / base:.2f} | 1 |")
    for name, _ in trees:
        for policy, flags in (("ignore", "--corners ignore --overlaps ignore"), ("default repairs", "defaults")):
            t = min(runs[(name, policy)])
            print(f"| toolpath smooth --step ({name}, {flags}) | {t:.2f} | {t / base:.2f} | {t / base_np:.2f} |")


if __name__ == "__main__":
    main()
