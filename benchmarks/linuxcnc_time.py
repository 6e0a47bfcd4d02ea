"""Predicted cycle time (toolpath.motion's LinuxCNC model) against LinuxCNC 2.9's own planner, run headless.

    python benchmarks/linuxcnc_time.py [--quick] [--only NAME] [--keep]

Writes toolpath's own linuxcnc programs (``--dialect linuxcnc --feed 2000``: G1 lines at tolerance 0.01 and
0.002 mm, ``--arcs`` and ``--splines`` (G5; not for the helix) at 0.01) for the shipped contour (closed) and
helix and for the curls and wiggly contour of benchmarks/grbl_time.py, predicts each with
``toolpath.motion.predict(text, load_machine("linuxcnc"))`` and runs them all in one headless LinuxCNC session
(linuxcnc-uspace, the ``linuxcnc`` launcher) whose INI is written here with the limits of the sample
configuration sim/axis/axis_mm.ini, i.e. of ``--machine linuxcnc`` (checked: the INI is read back with
``load_machine`` and must equal the factory profile). Prints program, blocks, measured s, predicted s and
error %.

How it measures: the INI's DISPLAY is this file again (``--display``, run by the system /usr/bin/python3,
which has the ``linuxcnc`` and ``hal`` modules). The display program resets E-stop, turns the machine on,
homes all joints (HOME_SEARCH_VEL = 0: homing is immediate, no switches), then for each program goes to
X0 Y0 Z0 by MDI (the model starts there), sets its HAL pin ``tpbench.index`` to the program's number,
opens the program and runs it (AUTO_RUN) until the interpreter is idle and motion is done. A ``sampler``
on the servo thread records ``motion.current-vel`` and that index every servo period into a FIFO that
``halsampler -t`` empties into a file. The measured time of a program is (last - first sample with
velocity > 0 under its index + 1) servo periods: simulated trajectory time, independent of how fast the
host is, since LinuxCNC's planner advances by the nominal period per servo call. The table also counts
servo periods at zero velocity inside the run (planner stops, or the queue starving) and any FIFO overruns
(samples lost; the figure is then unreliable and flagged).

Running as root: rtapi_app drops to ``RTAPI_UID`` (65534 unless set) and its master's socket is
``RTAPI_FIFO_PATH``, a socket *file* in a world-writable temporary folder (a folder there makes the master
fail: "Waited 3 seconds for master", "insmod for tpmod failed"). Only one LinuxCNC runs per host
(/tmp/linuxcnc.lock): run one benchmark at a time. The session takes about 2 minutes for the 12 programs
(the planner runs in real time). If milltask dies (it did once while another process ran the host out of
memory) the display program notices, stops, and whatever was sampled is still measured. Needs
linuxcnc-uspace and the system python3's ``linuxcnc`` module; the tests do not.

Last run (17 Dec 2026, servo-period times; LinuxCNC's times repeat to the period between runs):

    program              LinuxCNC s   model s before   error    model s now   error
    contour-lines0.01       5.898        5.845         -0.90%      5.845      -0.90%
    contour-lines0.002      5.913        5.858         -0.93%      5.858      -0.93%
    contour-arcs0.01        6.029        5.920         -1.80%      5.948      -1.34%
    helix3d-lines0.01      11.625       11.568         -0.49%     11.568      -0.49%
    helix3d-lines0.002     11.635       11.575         -0.51%     11.575      -0.51%
    helix3d-arcs0.01       15.232       12.000        -21.22%     15.226      -0.04%
    curls-lines0.01         4.792        4.723         -1.44%      4.723      -1.44%
    curls-lines0.002        4.804        4.741         -1.31%      4.741      -1.31%
    curls-arcs0.01          5.247        5.217         -0.57%      5.247      +0.00%
    wiggly-lines0.01        7.393        7.338         -0.75%      7.338      -0.75%
    wiggly-lines0.002       7.438        7.377         -0.82%      7.377      -0.82%
    wiggly-arcs0.01         8.064        7.880         -2.28%      7.910      -1.91%
    contour-splines0.01     5.938        (refused)                 5.945      +0.12%
    curls-splines0.01       5.164        (refused)                 5.062      -1.98%
    wiggly-splines0.01      7.761        (refused)                 7.610      -1.95%

"before": the model without parabolic blends, which took the joints between helical arcs for blend arcs;
LinuxCNC makes none there (tpCreateArcArcBlend: the joint's plane is not the arcs') and blends them
parabolically, slowing to 4-15 mm/s at each joint.

The G5 programs run at 1.11-1.32 x L/F here (curls 1.32 x; the issue's 2.1 x was measured on an older
program). Under a heavy host load milltask has exited mid-session (the display program then stops and says
so, and what was sampled is still measured): run one shape at a time (``--only``) then.

What works: all 15 programs run; LinuxCNC reports no errors; no samples are lost; the measured times
repeat to the servo period between runs (the planner's time does not depend on the host's load).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

SERVO_PERIOD = 0.001
FEED = "2000"

# The sample configuration's limits (sim/axis/axis_mm.ini of LinuxCNC 2.9), homing made immediate, no GUI
# pieces (manual tool change, halui, spindle encoder sim): what the trajectory planner sees is unchanged.
INI = """\
[EMC]
VERSION = 1.1
MACHINE = toolpath-bench
DEBUG = 0

[DISPLAY]
DISPLAY = {display}
CYCLE_TIME = 0.100
POSITION_OFFSET = RELATIVE
POSITION_FEEDBACK = ACTUAL
MAX_FEED_OVERRIDE = 1.2
MAX_SPINDLE_OVERRIDE = 1.0
PROGRAM_PREFIX = {folder}

[TASK]
TASK = milltask
CYCLE_TIME = 0.001

[RS274NGC]
PARAMETER_FILE = bench.var

[EMCMOT]
EMCMOT = motmod
COMM_TIMEOUT = 1.0
BASE_PERIOD = 0
SERVO_PERIOD = 1000000

[EMCIO]
EMCIO = io
CYCLE_TIME = 0.100
TOOL_TABLE = bench.tbl

[HAL]
HALFILE = LIB:core_sim.hal
HALFILE = bench.hal

[TRAJ]
COORDINATES = X Y Z
LINEAR_UNITS = mm
ANGULAR_UNITS = degree
DEFAULT_LINEAR_VELOCITY = 30.48
MAX_LINEAR_VELOCITY = 53.34
DEFAULT_LINEAR_ACCELERATION = 508
MAX_LINEAR_ACCELERATION = 508
POSITION_FILE = position_mm.txt

[KINS]
KINEMATICS = trivkins
JOINTS = 3
"""
AXIS = """
[AXIS_{a}]
MAX_VELOCITY = 30.48
MAX_ACCELERATION = 508
MIN_LIMIT = {lo}
MAX_LIMIT = {hi}

[JOINT_{j}]
TYPE = LINEAR
HOME = 0.000
MAX_VELOCITY = 30.48
MAX_ACCELERATION = 508
BACKLASH = 0.000
INPUT_SCALE = 157.48
OUTPUT_SCALE = 1.000
MIN_LIMIT = {lo}
MAX_LIMIT = {hi}
FERROR = 1.27
MIN_FERROR = .254
HOME_OFFSET = 0.0
HOME_SEARCH_VEL = 0
HOME_LATCH_VEL = 0
HOME_SEQUENCE = 0
"""
# A deep FIFO: halsampler competes for 2 cores with milltask and the servo thread.
HAL = """\
loadrt sampler depth=200000 cfg=fs
addf sampler.0 servo-thread
net bench-vel motion.current-vel => sampler.0.pin.0
"""


# ---------------------------------------------------------------------------------------------------------
# The display program (system python3, linuxcnc and hal modules): no toolpath, no numpy.

def display(ini: str) -> int:
    import hal
    import linuxcnc

    folder = os.path.dirname(os.path.abspath(ini))
    with open(os.path.join(folder, "jobs.json")) as fh:
        jobs = json.load(fh)
    log = open(os.path.join(folder, "display.log"), "w")  # noqa: SIM115 -- open for the whole session

    def say(*args):
        print(*args, file=log, flush=True)

    comp = hal.component("tpbench")
    comp.newpin("index", hal.HAL_S32, hal.HAL_OUT)
    comp.ready()
    subprocess.run(["halcmd", "net", "bench-index", "tpbench.index", "sampler.0.pin.1"], check=True)
    sampler = subprocess.Popen(["halsampler", "-t", os.path.join(folder, "samples.txt")])

    s, c = linuxcnc.stat(), linuxcnc.command()
    results = {}
    # milltask's pid: if it dies (it did once, when another process ran the host out of memory) the status
    # buffer goes stale and would look like a program that never ends.
    task = [p for p in os.listdir("/proc") if p.isdigit() and _comm(p) == "milltask"]

    def save():
        with open(os.path.join(folder, "results.json"), "w") as fh:
            json.dump(results, fh)

    def wait(pred, what, limit=60.0):
        t0 = time.time()
        while time.time() - t0 < limit:
            s.poll()
            if pred():
                return
            if task and not os.path.exists(f"/proc/{task[0]}"):
                raise RuntimeError(f"milltask exited while waiting for {what}")
            time.sleep(0.02)
        raise RuntimeError(f"timed out after {limit:g} s waiting for {what}")

    try:
        c.state(linuxcnc.STATE_ESTOP_RESET)
        wait(lambda: s.task_state == linuxcnc.STATE_ESTOP_RESET, "estop reset")
        c.state(linuxcnc.STATE_ON)
        wait(lambda: s.task_state == linuxcnc.STATE_ON, "machine on")
        c.mode(linuxcnc.MODE_MANUAL)
        c.wait_complete()
        c.home(-1)
        wait(lambda: all(s.homed[i] for i in range(3)), "homing")
        say("homed", s.homed[:3])
        for k, job in enumerate(jobs, start=1):
            c.mode(linuxcnc.MODE_MDI)
            c.wait_complete()
            c.mdi("G90 G0 X0 Y0 Z0")
            c.wait_complete()
            wait(lambda: s.interp_state == linuxcnc.INTERP_IDLE and s.inpos, "MDI move")
            time.sleep(0.05)
            comp["index"] = k
            time.sleep(0.05)
            c.mode(linuxcnc.MODE_AUTO)
            c.wait_complete()
            c.program_open(job["file"])
            c.wait_complete()
            t0 = time.time()
            c.auto(linuxcnc.AUTO_RUN, 0)
            wait(lambda t0=t0: s.interp_state != linuxcnc.INTERP_IDLE or time.time() - t0 > 1.0,
                 "program start")
            wait(lambda: s.interp_state == linuxcnc.INTERP_IDLE and s.inpos and s.queue == 0,
                 f"the end of {job['name']}", limit=60.0 + 5 * job["predicted"])
            wall = time.time() - t0
            time.sleep(0.05)
            comp["index"] = 0
            err = linuxcnc.error_channel().poll()
            results[job["name"]] = {"wall": wall, "error": err and err[1]}
            say(job["name"], f"wall {wall:.2f} s", err)
            save()
            time.sleep(0.3)
    except Exception as exc:  # noqa: BLE001 -- reported to the runner; LinuxCNC is shut down regardless
        say("failed:", repr(exc))
        results["_failure"] = repr(exc)
    finally:
        time.sleep(0.5)                         # let halsampler drain the FIFO
        sampler.terminate()
        sampler.wait()
        save()
    return 0


def _comm(pid: str) -> str:
    try:
        with open(f"/proc/{pid}/comm") as fh:
            return fh.read().strip()
    except OSError:
        return ""


# ---------------------------------------------------------------------------------------------------------
# The runner (any python with toolpath and numpy).

def measured_times(samples_file: str, n_jobs: int, period: float) -> dict:
    """Per job index: (measured s, zero-velocity periods inside the run, samples lost)."""
    import numpy as np
    tags, vel, idx, overruns = [], [], [], 0
    with open(samples_file) as fh:
        for raw in fh:
            parts = raw.split()
            if len(parts) != 3:
                overruns += raw.strip() == "overrun"
                continue
            tags.append(int(parts[0]))
            vel.append(float(parts[1]))
            idx.append(int(parts[2]))
    tags, vel, idx = np.array(tags), np.array(vel), np.array(idx)
    out = {}
    for k in range(1, n_jobs + 1):
        sel = np.flatnonzero((idx == k) & (vel > 1e-9))
        if sel.size == 0:
            continue
        span = slice(sel[0], sel[-1] + 1)
        t = tags[span]
        lost = int((t[-1] - t[0] + 1) - t.size)
        zero = int(np.count_nonzero(vel[span] <= 1e-9))
        out[k] = ((t[-1] - t[0] + 1) * period, zero, lost)
    return out


def toolpath_program(csv: str, out: str, extra: list[str]) -> str:
    cmd = [sys.executable, "-m", "toolpath", "smooth", csv, "--dialect", "linuxcnc", "-o", out, "-q", *extra]
    subprocess.run(cmd, check=True, cwd=ROOT, env=os.environ | {"PYTHONPATH": ROOT})
    with open(out) as fh:
        return fh.read()


def write_config(folder: str) -> str:
    wrapper = os.path.join(folder, "bench-display")
    with open(wrapper, "w") as fh:
        fh.write(f"#!/bin/sh\nexec /usr/bin/python3 {os.path.abspath(__file__)} --display \"$@\"\n")
    os.chmod(wrapper, 0o755)
    ini = os.path.join(folder, "bench.ini")
    text = INI.format(display=wrapper, folder=folder)
    for j, (a, lo, hi) in enumerate((("X", -254, 254), ("Y", -254, 254), ("Z", -50.8, 101.6))):
        text += AXIS.format(a=a, j=j, lo=lo, hi=hi)
    with open(ini, "w") as fh:
        fh.write(text)
    with open(os.path.join(folder, "bench.hal"), "w") as fh:
        fh.write(HAL)
    open(os.path.join(folder, "bench.var"), "w").close()
    with open(os.path.join(folder, "bench.tbl"), "w") as fh:
        fh.write("T1 P1 D3.0 Z0 ;\n")
    return ini


def main() -> None:
    sys.path.insert(0, ROOT)
    import numpy as np

    from toolpath.motion import load_machine, predict
    sys.path.insert(0, HERE)
    from grbl_time import curls, wiggly

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="the contour only")
    ap.add_argument("--only", default=None, help="one shape: contour, helix3d, curls, wiggly")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (INI, logs, samples)")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds before LinuxCNC is killed")
    args = ap.parse_args()

    folder = tempfile.mkdtemp(prefix="linuxcnc_time_")
    os.chmod(folder, 0o777)                     # rtapi_app runs as RTAPI_UID and writes its FIFO here
    ini = write_config(folder)
    machine = load_machine("linuxcnc")
    mine = load_machine(ini)
    for key in ("vmax", "amax"):
        assert np.array_equal(getattr(mine, key), getattr(machine, key)), (key, getattr(mine, key))
    for key in ("path_vmax", "path_amax", "cycle_time"):
        assert getattr(mine, key) == getattr(machine, key), (key, getattr(mine, key), getattr(machine, key))

    samples = os.path.join(ROOT, "samples")
    shapes = {"contour": (os.path.join(samples, "contour.csv"), ["--closed"])}
    if not args.quick:
        shapes["helix3d"] = (os.path.join(samples, "helix3d.csv"), [])
        for name, pts in (("curls", curls()), ("wiggly", wiggly())):
            path = os.path.join(folder, f"{name}.csv")
            np.savetxt(path, pts, delimiter=",", header="x,y", comments="", fmt="%.4f")
            shapes[name] = (path, [])
    variants = {"lines0.01": ["--tolerance", "0.01"], "lines0.002": ["--tolerance", "0.002"],
                "arcs0.01": ["--arcs", "--tolerance", "0.01"], "splines0.01": ["--splines", "--tolerance", "0.01"]}
    jobs, predicted = [], {}
    for sname, (csv, opts) in shapes.items():
        if args.only and args.only != sname:
            continue
        for vname, vopts in variants.items():
            if vname.startswith("splines") and sname == "helix3d":
                continue                        # G5 moves in the XY plane only
            name = f"{sname}-{vname}"
            out = os.path.join(folder, f"{name}.ngc")
            text = toolpath_program(csv, out, [*opts, *vopts, "--feed", FEED])
            t0 = time.time()
            predicted[name] = predict(text, machine)
            predicted[name]["_ms"] = (time.time() - t0) * 1000
            jobs.append({"name": name, "file": out, "predicted": float(predicted[name]["time"])})
    with open(os.path.join(folder, "jobs.json"), "w") as fh:
        json.dump(jobs, fh)

    fifo = os.path.join(folder, "rtapi_fifo")   # the master's socket file (not a folder)
    env = os.environ | {"RTAPI_UID": os.environ.get("RTAPI_UID", "65534"), "RTAPI_FIFO_PATH": fifo}
    env.pop("DISPLAY", None)                    # headless: the launcher must not try Tk dialogs
    env.pop("PYTHONPATH", None)                 # the system python3 runs the display
    t0 = time.time()
    with open(os.path.join(folder, "launcher.log"), "w") as log:
        # Its own process group: on a time-out the launcher, rtapi_app, milltask and the display all go.
        proc = subprocess.Popen(["linuxcnc", ini], cwd=folder, env=env, stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            proc.wait(timeout=args.timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()
            print(f"LinuxCNC did not finish within {args.timeout:g} s: killed (see {folder})")
            # rtapi_app and linuxcncsvr leave the launcher's process group; halrun -U stops them
            subprocess.run(["halrun", "-U"], env=env, stdout=log, stderr=subprocess.STDOUT, timeout=60,
                           check=False)
    print(f"LinuxCNC session: {time.time() - t0:.0f} s wall, launcher exit {proc.returncode}, folder {folder}")
    try:
        with open(os.path.join(folder, "results.json")) as fh:
            results = json.load(fh)
    except FileNotFoundError:               # the samples still hold whatever ran
        print(f"the display program wrote no results: see {folder}/launcher.log and display.log")
        results = {}
    if not os.path.exists(os.path.join(folder, "samples.txt")):
        sys.exit(f"no samples: LinuxCNC did not run (see {folder}/launcher.log, /tmp/linuxcnc.debug.*)")
    if "_failure" in results:
        print("display program failed:", results["_failure"])
    measured = measured_times(os.path.join(folder, "samples.txt"), len(jobs), SERVO_PERIOD)

    print(f"{'program':22} {'blocks':>6} {'L/F s':>8} {'model s':>8} {'LinuxCNC s':>10} {'error':>8} "
          f"{'stops':>5} {'wall s':>7}")
    worst = 0.0
    for k, job in enumerate(jobs, start=1):
        rep = predicted[job["name"]]
        res = results.get(job["name"], {})
        if k not in measured:
            print(f"{job['name']:22} not measured {res}")
            continue
        t_meas, zero, lost = measured[k]
        err = rep["time"] / t_meas - 1
        worst = max(worst, abs(err))
        flag = f"  LOST {lost} samples" if lost else ""
        flag += f"  error: {res['error']}" if res.get("error") else ""
        print(f"{job['name']:22} {rep['blocks']:6d} {rep['ideal_time']:8.2f} {rep['time']:8.3f} "
              f"{t_meas:10.3f} {100 * err:+7.2f}% {zero:5d} {res.get('wall', float('nan')):7.2f}{flag}",
              flush=True)
    print(f"worst |error| {100 * worst:.2f}%")
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--display":
        ini = sys.argv[sys.argv.index("-ini") + 1]
        sys.exit(display(ini))
    main()
