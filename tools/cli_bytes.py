"""The CLI's bytes on the shipped samples: run a fixed list of commands, print one SHA-256 per output.

Run ``python tools/cli_bytes.py > before.txt`` on one commit and again on another, then ``diff`` the two:
a refactoring must leave every line the same (issue 20: "the CLI's bytes unchanged on the shipped
samples"). Each line is ``<sha256 of stdout+files>  <exit code>  <command>``; outputs go to a temporary
directory; the header line of G-code programs that names the version is kept (it does not change within
a version).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
S = "samples"

COMMANDS = [
    f"smooth {S}/contour.csv --closed",
    f"smooth {S}/contour.csv --closed --count 50",
    f"smooth {S}/contour.csv --closed --step 0.5 --decimals 4",
    f"smooth {S}/contour.csv --closed --tolerance 0.001",
    f"smooth {S}/contour.csv --closed --alpha 1 --overlaps refine",
    f"smooth {S}/contour.csv --closed -o out.nc",
    f"smooth {S}/contour.csv --closed -o out.nc --dialect grbl",
    f"smooth {S}/contour.csv --closed -o out.nc --dialect marlin --splines",
    f"smooth {S}/contour.csv --closed -o out.nc --arcs --tolerance 0.01",
    f"smooth {S}/contour.csv --closed -o out.nc --splines",
    f"smooth {S}/contour.csv --closed --to bezier -o out.json",
    f"smooth {S}/contour.csv --closed -o out.svg",
    f"smooth {S}/contour.csv --closed -o out.json --report rep.json",
    f"smooth {S}/helix3d.csv",
    f"smooth {S}/helix3d.csv --step 0.25",
    f"smooth {S}/helix3d.csv -o out.nc --arcs --safe-z 40",
    f"smooth {S}/helix3d.csv -o out.nc --safe-z 40 --dialect grbl",
    f"smooth {S}/helix3d.csv --to bezier -o out.json",
    f"smooth {S}/ompl_slot2d_prm_raw.txt -o out.nc",
    f"smooth {S}/ompl_slot2d_rrtconnect_short.txt --count 200",
    f"smooth {S}/ompl_window3d_rrtconnect_raw.txt -o out.nc --safe-z 300 --arcs --tolerance 0.05",
    f"smooth {S}/ompl_window3d_prm_short.txt --obstacles {S}/ompl_window3d.stl --clearance 2 --report rep.json",
    f"smooth {S}/ompl_slot2d_prm_short.txt --obstacles {S}/ompl_slot2d.stl --clearance 2 -o out.nc",
    f"smooth {S}/ompl_slot2d_prm_short.txt -o out.nc --machine grbl --report rep.json",
    f"smooth {S}/ompl_slot2d_prm_short.txt -o out.nc --machine linuxcnc",
    f"smooth {S}/ompl_slot2d_prm_short.txt --to trajectory --machine grbl --rate 50",
    f"check {S}/contour.csv --closed",
    f"check {S}/contour.csv --closed --alpha 1 --json",
    f"check {S}/helix3d.csv --json",
    f"check {S}/ompl_window3d_prm_raw.txt --obstacles {S}/ompl_window3d.stl --clearance 2 --json",
    f"smooth {S}/contour.csv --closed -o prog.nc --dialect grbl",
    "time prog.nc --machine grbl",
    "time prog.nc --machine linuxcnc --json",
]


def run(command: str, work: Path) -> str:
    for name in ("out.nc", "out.json", "out.svg", "rep.json"):
        (work / name).unlink(missing_ok=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-m", "toolpath", *shlex.split(command)], cwd=work, env=env,
                          capture_output=True, timeout=600)
    digest = hashlib.sha256(proc.stdout)
    for name in ("out.nc", "out.json", "out.svg", "rep.json", "prog.nc"):
        if (work / name).exists():
            digest.update(name.encode() + b"\0" + (work / name).read_bytes())
    return f"{digest.hexdigest()[:16]}  {proc.returncode}  {command}"


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / S).symlink_to(ROOT / S)
        for command in COMMANDS:
            print(run(command, work), flush=True)


if __name__ == "__main__":
    main()
