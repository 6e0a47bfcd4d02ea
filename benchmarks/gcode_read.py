"""G-code reading: microseconds per line of both readers (``read_gcode`` for smooth/check, ``read_program``
for time) on a long program, in the two shapes programs come in.

    python benchmarks/gcode_read.py [--lines 300000] [--repeat 3]

- ``modal``: lines of axis words alone after one ``G1 ... F``, as toolpath and most CAM write them
  (``X12.3456 Y-1.2345 Z0.5000``): read a stretch at a time by the tokenizer.
- ``words``: every line ``N.. G1 X.. Y.. Z.. F..``: also read a stretch at a time.
- ``commented``: every line ``G1 X.. Y.. Z.. (c)``: read line by line (a comment is not a move's word).

The path is benchmarks/huge.py's make_path (a long wiggly 3D path), printed with 4 decimals. Best of
``--repeat`` runs each, in CPU seconds of this process (the machine may be shared).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from huge import make_path  # noqa: E402
from toolpath.io.gcodein import read_gcode  # noqa: E402
from toolpath.motion.program import read_program  # noqa: E402


def program(n: int, shape: str) -> str:
    P = make_path(n)
    head = "G21 G90 G17\nG0 X0 Y0 Z5\nG1 Z2 F150\n"
    if shape == "modal":
        body = "G1 " + "\n".join("X%.4f Y%.4f Z%.4f" % tuple(r) for r in P.tolist())
    elif shape == "words":
        body = "\n".join("N%d G1 X%.4f Y%.4f Z%.4f F600" % (k, *r) for k, r in enumerate(P.tolist()))
    else:
        body = "\n".join("G1 X%.4f Y%.4f Z%.4f (c)" % tuple(r) for r in P.tolist())
    return head + body + "\nG0 Z5\nM2\n"


def best(fn, text: str, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn(text, "bench.nc")
        times.append(time.process_time() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=300_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"{'shape':8} {'reader':14} {'lines':>9} {'seconds':>8} {'us/line':>8}")
    for shape in ("modal", "words", "commented"):
        text = program(args.lines, shape)
        lines = text.count("\n")
        for name, fn in (("read_gcode", read_gcode), ("read_program", read_program)):
            s = best(fn, text, args.repeat)
            print(f"{shape:8} {name:14} {lines:9d} {s:8.2f} {s / lines * 1e6:8.2f}")


if __name__ == "__main__":
    main()
