"""G-code writer: lines/second against a plain f-string writer, program sizes, end-to-end time.

    python benchmarks/gcode.py [--lines 1000000] [--n 1000000] [--tolerance 0.01]

1. Writer throughput: the same G1 moves (3D, 4 decimals, modal axis words) rendered by toolpath's
   writer (numpy.strings on whole columns) and by a plain per-line f-string loop doing the same job
   (rounding, dropping unchanged axes and -0); both outputs are compared for equality first.
2. Program size at the same tolerance on the samples: G1 lines vs G2/G3 arcs vs G5 splines.
3. End to end: ``toolpath smooth`` (a subprocess, start-up included) of 10^6 waypoints to G-code.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from toolpath.curve import Curve  # noqa: E402
from toolpath.gcode import GcodeSettings, Motion, render_curves  # noqa: E402
from toolpath.gcode.motion import LINE  # noqa: E402
from toolpath.gcode.movetext import Body, move_table  # noqa: E402
from toolpath.gcode.dialects import get_dialect  # noqa: E402


def fstring_body(points: np.ndarray, feed: float) -> str:
    """The obvious writer: one f-string per move, same words as toolpath's (modal, unchanged axes out)."""
    out = []
    prev = [f"{v:.4f}" for v in points[0]]
    prev = ["0.0000" if p in ("-0.0000",) else p for p in prev]
    first = True
    for p in points[1:]:
        cur = [f"{v:.4f}" for v in p]
        cur = ["0.0000" if c == "-0.0000" else c for c in cur]
        words = [f"{a}{c}" for a, c, q in zip("XYZ", cur, prev) if c != q]
        if not words:
            continue
        line = ("G1 " if first else "") + " ".join(words) + (f" F{feed:.4f}" if first else "")
        first = False
        out.append(line)
        prev = cur
    return "\n".join(out) + "\n"


def wandering(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    heading = np.sin(np.cumsum(rng.uniform(0.0, 0.3, n - 1)))
    lengths = rng.uniform(1.0, 3.0, n - 1)
    steps = np.column_stack([np.cos(heading), np.sin(heading), rng.uniform(-0.2, 0.2, n - 1)])
    return np.vstack([np.zeros(3), np.cumsum(steps * lengths[:, None], axis=0)])


def throughput(k: int, repeat: int = 3) -> None:
    P = wandering(k, seed=1)
    s = GcodeSettings().resolved()
    motion = Motion(P[0], np.full(k - 1, LINE, np.int8), P[1:])
    t_ours = t_plain = float("inf")
    for _ in range(repeat):                 # best of `repeat`: the machine may be busy with other work
        t0 = time.perf_counter()
        ours = Body(move_table([motion], s), s, get_dialect("linuxcnc")).text()
        t_ours = min(t_ours, time.perf_counter() - t0)
        t0 = time.perf_counter()
        plain = fstring_body(P, s.feed)
        t_plain = min(t_plain, time.perf_counter() - t0)
    assert ours == plain, "the two writers disagree"
    n = ours.count("\n")
    print(f"| writer (same run, same text, best of {repeat}) | lines | toolpath lines/s | f-string lines/s "
          "| speed-up |")
    print("| --- | --- | --- | --- | --- |")
    print(f"| G1, 3D, 4 decimals | {n:,} | {n / t_ours:,.0f} | {n / t_plain:,.0f} | "
          f"{t_plain / t_ours:.1f}x |")


def sizes(tol: float) -> None:
    contour = np.loadtxt(ROOT / "samples/contour.csv", delimiter=",", skiprows=2)
    helix = np.loadtxt(ROOT / "samples/helix3d.csv", delimiter=";", skiprows=1)
    print(f"\n| sample (tolerance {tol}) | G1 lines | G2/G3 arcs | G5 splines |")
    print("| --- | --- | --- | --- |")
    for name, pts, closed in (("contour.csv --closed", contour, True), ("helix3d.csv", helix, False)):
        row = []
        for motion in ("lines", "arcs", "splines"):
            try:
                text = render_curves([Curve(pts, 0.5, closed)], GcodeSettings(motion=motion, tolerance=tol))
                moves = sum(1 for ln in text.splitlines() if ln and ln[0] in "GXYZ" and not
                            ln.startswith(("G0", "G17", "G64")))
                row.append(f"{len(text):,} B, {moves} moves")
            except Exception as exc:  # G5 on the non-planar helix
                row.append(f"refused ({type(exc).__name__})")
        print(f"| {name} | " + " | ".join(row) + " |")


def end_to_end(n: int, tol: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "big.csv")
        P = wandering(n, seed=2)[:, :2]
        np.savetxt(src, P, delimiter=",", fmt="%.6f", header="x,y", comments="")
        out = os.path.join(tmp, "big.nc")
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "toolpath", "smooth", src, "-o", out, "-q"],
                              capture_output=True, text=True)
        dt = time.perf_counter() - t0
        if proc.returncode != 0:
            print(f"\nend to end failed: {proc.stderr.strip()}")
            return
        lines = sum(1 for _ in open(out))
        print(f"\n| end to end | {n:,} waypoints → {lines:,} lines ({os.path.getsize(out) / 1e6:.1f} MB) | "
              f"{dt:.1f} s |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=1_000_000)
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--tolerance", type=float, default=0.01)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    throughput(args.lines, args.repeat)
    sizes(args.tolerance)
    end_to_end(args.n, args.tolerance)


if __name__ == "__main__":
    main()
