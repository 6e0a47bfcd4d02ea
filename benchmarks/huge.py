"""Huge inputs: time and peak memory of every output mode of `smooth` (and `check`) on a seeded path.

    python benchmarks/huge.py [N] [MODE ...]   # N waypoints (default 100_000; 1e6, 1e7 on request)

MODE picks rows by name (default: all): floor, check, step, tolerance, svg, bezier, lines, arcs,
safe-z. Files go to $TMPDIR and are removed. Each command runs under /usr/bin/time -v; the table gives
elapsed seconds, the child's maximum resident set size, the output's size and the exit code, beside
numpy.loadtxt reading the same file (the bare cost of holding the input). The ``safe-z`` row is a
G-code run refused for a --safe-z below the path (exit 2): the time it takes to say so.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile

import numpy as np


def make_path(n: int, seed: int = 1) -> np.ndarray:
    """A long wiggly 3D path, monotone in x, edges 1–2 units, gentle turns: certifiable (Z in ±2)."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(1.0, 2.0, n))
    y = 3.0 * np.sin(x / 40.0) + 0.2 * np.sin(x / 3.1)
    z = 2.0 * np.cos(x / 55.0)
    return np.column_stack([x, y, z])


def write_csv(path: str, P: np.ndarray, chunk: int = 500_000) -> None:
    with open(path, "w") as fh:
        fh.write("x,y,z\n")
        for i in range(0, len(P), chunk):
            fh.write("\n".join("%.6f,%.6f,%.6f" % tuple(r) for r in P[i:i + chunk].tolist()) + "\n")


def measure(cmd: list[str]) -> tuple[float, float, int]:
    """(elapsed seconds, max RSS in MiB, exit code) of ``cmd`` under /usr/bin/time -v."""
    proc = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True)
    err = proc.stderr
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", err).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", err).group(1)
    parts = [float(p) for p in wall.split(":")]
    seconds = sum(p * 60 ** k for k, p in enumerate(reversed(parts)))
    return seconds, rss / 1024.0, proc.returncode


def rows(src: str, tmp: str) -> list[tuple[str, str, list[str], str | None]]:
    """(mode, label, command, output file) of every row."""
    py = sys.executable
    smooth = [py, "-m", "toolpath", "smooth", src, "-q"]
    out = lambda name: os.path.join(tmp, name)  # noqa: E731
    return [
        ("floor", "numpy.loadtxt (floor)",
         [py, "-c", f"import numpy; numpy.loadtxt({src!r}, delimiter=',', skiprows=1)"], None),
        ("check", "check", [py, "-m", "toolpath", "check", src, "-q"], None),
        ("step", "smooth --step 1", smooth + ["--step", "1", "-o", out("step.csv")], out("step.csv")),
        ("tolerance", "smooth (tolerance csv)", smooth + ["-o", out("tol.csv")], out("tol.csv")),
        ("svg", "smooth -o .svg", smooth + ["-o", out("path.svg")], out("path.svg")),
        ("bezier", "smooth --to bezier", smooth + ["--to", "bezier", "-o", out("b.json")], out("b.json")),
        ("lines", "smooth -o .nc (G1)", smooth + ["-o", out("lines.nc"), "--safe-z", "10"], out("lines.nc")),
        ("arcs", "smooth -o .nc --arcs", smooth + ["-o", out("arcs.nc"), "--safe-z", "10", "--arcs"],
         out("arcs.nc")),
        ("safe-z", "--safe-z 1 (refused)", smooth + ["-o", out("low.nc"), "--safe-z", "1"], None),
    ]


def main() -> None:
    args = sys.argv[1:]
    n = int(float(args.pop(0))) if args and args[0][0].isdigit() else 100_000
    tmp = tempfile.mkdtemp(prefix="toolpath-huge-")
    src = os.path.join(tmp, "huge.csv")
    write_csv(src, make_path(n))
    size_mb = os.path.getsize(src) / 2**20
    print(f"N = {n:,} waypoints, input {size_mb:,.1f} MiB")
    print(f"| {'command':<24} | {'seconds':>8} | {'max RSS MiB':>11} | {'output MiB':>10} | exit |")
    print(f"| {'-' * 24} | {'-' * 8}: | {'-' * 11}: | {'-' * 10}: | ---: |")
    for mode, label, cmd, output in rows(src, tmp):
        if args and mode not in args:
            continue
        seconds, rss, rc = measure(cmd)
        size = f"{os.path.getsize(output) / 2**20:,.2f}" if output and os.path.exists(output) else "-"
        print(f"| {label:<24} | {seconds:>8.1f} | {rss:>11,.0f} | {size:>10} | {rc:>4} |", flush=True)
        if output and os.path.exists(output):
            os.unlink(output)
    for f in os.listdir(tmp):
        os.unlink(os.path.join(tmp, f))
    os.rmdir(tmp)


if __name__ == "__main__":
    main()
