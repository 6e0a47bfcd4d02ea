"""Predicted cycle time (toolpath.motion's Grbl model) against Grbl 1.1h itself (host-compiled simulator).

    python benchmarks/grbl_time.py [--quick] [--only NAME]

Builds the simulator with ../shared/controllers/build_grbl_sim.sh (or $GRBL_SIM_DIR), writes toolpath's own
grbl programs (G1 lines at tolerance 0.01 and 0.002 mm, --arcs) for the shipped contour, helix and a 3D
OMPL path, and for curls, a wiggly contour and a zigzag with exact-stop corners (G4 P0), runs each on factory
settings and on a fast machine ($110-112 = 5000 mm/min, $120-122 =
500 mm/s^2), and prints predicted against simulated time. The simulated time is from the first step to the
last (step log every 5 ms). Needs the simulator; the tests do not.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from toolpath.motion import load_machine, predict  # noqa: E402
from toolpath.motion.machine import GRBL  # noqa: E402
from dataclasses import replace  # noqa: E402

REPORT_STEP = 0.005
FAST = {"$110": 5000, "$111": 5000, "$112": 5000, "$120": 500, "$121": 500, "$122": 500}


def sim_dir() -> str:
    if os.environ.get("GRBL_SIM_DIR"):
        return os.environ["GRBL_SIM_DIR"]
    script = os.path.join(ROOT, "..", "..", "shared", "controllers", "build_grbl_sim.sh")
    if not os.path.exists(script):
        script = "/work/shared/controllers/build_grbl_sim.sh"
    return subprocess.run(["bash", script], check=True, capture_output=True, text=True).stdout.strip()


def simulate(program: str, settings: dict | None, exe: str) -> float:
    """Seconds from the first step to the last, as Grbl's simulator runs ``program``."""
    with tempfile.TemporaryDirectory() as tmp:    # its own EEPROM file: settings do not leak between runs
        head = "".join(f"{k}={v}\n" for k, v in (settings or {}).items())
        # Padding after the end: the simulator quits at the first idle moment after it has read EOF, and
        # a G4 P0 within the last 128 bytes (the RX buffer) would otherwise end the run early.
        body = head + program + "(pad)\n" * 60
        with open(os.path.join(tmp, "in.nc"), "w") as fh:
            fh.write(body)
        with open(os.path.join(tmp, "in.nc")) as fin:
            subprocess.run([exe, "-t", "0", "-n", "-r", str(REPORT_STEP), "-b", "block.out", "-s", "step.out",
                            "-g", "resp.out"], stdin=fin, cwd=tmp, check=True, env=os.environ | {"SIM_LOCKSTEP": "1"},
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=1800)
        times, pos = [], []
        with open(os.path.join(tmp, "step.out")) as fh:
            for raw in fh:
                if raw.startswith("#"):
                    continue
                parts = raw.replace(",", " ").split()
                times.append(float(parts[0]))
                pos.append(tuple(int(p) for p in parts[1:4]))
        with open(os.path.join(tmp, "resp.out")) as fh:
            errors = [ln for ln in fh if ln.startswith("error") and not ln.startswith("error:7")]
        if errors:
            raise RuntimeError(f"Grbl refused the program: {errors[:3]}")
    times = np.array(times)
    pos = np.array(pos)
    moving = np.flatnonzero(np.any(pos[1:] != pos[:-1], axis=1))
    return float(times[moving[-1] + 1] - times[0])


def curls(n: int = 8, seed: int = 3) -> np.ndarray:
    """A serpentine of tight U-turns, radii 0.5-2 mm, joined by 3 mm legs (no self-crossing)."""
    rng = np.random.default_rng(seed)
    pts, x, up = [np.array([[0.0, 0.0]])], 0.0, True
    for _ in range(n):
        r = rng.uniform(0.5, 2.0)
        y0, y1 = (0.0, 3.0) if up else (3.0, 0.0)
        t = np.linspace(np.pi, 0, 7) if up else np.linspace(-np.pi, 0, 7)
        pts.append(np.array([[x, y1]]))
        pts.append(np.column_stack([x + r + r * np.cos(t), y1 + r * np.sin(t)])[1:])
        x += 2 * r
        pts.append(np.array([[x, y0]]))
        up = not up
    return np.vstack(pts)


def corners() -> np.ndarray:
    """A zigzag whose turns are sharper than 60 degrees (split into exact-stop pieces: G4 P0 between them),
    with gentle bends in between."""
    return np.array([[0, 0], [3, 0.4], [6, 0], [2, 3], [5, 3.5], [8, 3], [4, 6], [7, 6.4], [10, 6]], float)


def wiggly(length: float = 120.0, n: int = 60) -> np.ndarray:
    """A wiggly contour: a sine of varying amplitude and wavelength along x."""
    x = np.linspace(0, length, n)
    return np.column_stack([x, 3 * np.sin(x / 4.0) + 1.5 * np.sin(x / 1.7)])


def toolpath_program(csv: str, out: str, extra: list[str]) -> str:
    cmd = [sys.executable, "-m", "toolpath", "smooth", csv, "--dialect", "grbl", "-o", out, "-q", *extra]
    subprocess.run(cmd, check=True, cwd=ROOT, env=os.environ | {"PYTHONPATH": ROOT})
    with open(out) as fh:
        return fh.read()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="factory settings and one shape only")
    ap.add_argument("--only", default=None)
    args = ap.parse_args()
    exe = os.path.join(sim_dir(), "grbl_sim.exe")
    tmp = tempfile.mkdtemp(prefix="grbl_time_")
    samples = os.path.join(ROOT, "samples")
    shapes = {"contour": (os.path.join(samples, "contour.csv"), ["--closed"])}
    if not args.quick:
        shapes["helix3d"] = (os.path.join(samples, "helix3d.csv"), [])
        shapes["window3d"] = (os.path.join(samples, "ompl_window3d_prm_short.txt"), ["--safe-z", "100"])
    for name, pts in (("curls", curls()), ("wiggly", wiggly()), ("corners", corners())):
        path = os.path.join(tmp, f"{name}.csv")
        np.savetxt(path, pts, delimiter=",", header="x,y", comments="", fmt="%.4f")
        shapes[name] = (path, [])
    variants = {"lines 0.01": ["--tolerance", "0.01"], "lines 0.002": ["--tolerance", "0.002"],
                "arcs 0.01": ["--arcs", "--tolerance", "0.01"]}
    machines = {"factory F2000": (None, load_machine("grbl"), "2000"),
                "fast F5000": (FAST, replace(GRBL, vmax=[5000 / 60] * 3, amax=[500.0] * 3), "5000")}
    if args.quick:
        machines = {"factory F2000": machines["factory F2000"]}
    print(f"{'shape':8} {'program':12} {'machine':14} {'blocks':>6} {'L/F s':>8} {'model s':>8} "
          f"{'Grbl s':>8} {'error':>7}")
    worst = 0.0
    for sname, (csv, opts) in shapes.items():
        if args.only and args.only != sname:
            continue
        for vname, vopts in variants.items():
            for mname, (settings, machine, feed) in machines.items():
                prog = toolpath_program(csv, os.path.join(tmp, f"{sname}.nc"), [*opts, *vopts, "--feed", feed])
                t0 = time.time()
                rep = predict(prog, machine)
                t_model = time.time() - t0
                t_sim = simulate(prog, settings, exe)
                err = rep["time"] / t_sim - 1
                worst = max(worst, abs(err))
                print(f"{sname:8} {vname:12} {mname:14} {rep['blocks']:6d} {rep['ideal_time']:8.2f} "
                      f"{rep['time']:8.2f} {t_sim:8.2f} {100 * err:+6.2f}%  (model {t_model * 1000:.0f} ms)",
                      flush=True)
    print(f"worst |error| {100 * worst:.2f}%")


if __name__ == "__main__":
    main()
