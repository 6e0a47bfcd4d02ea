"""Helpers for the G-code tests: run LinuxCNC's rs274, rebuild the interpreted path, measure distances.

The rebuilt path and the distances are computed here from rs274's canonical commands and from the curve's
own evaluation, independently of the writer's planning code.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

# The strictest arc-radius tolerances rs274 accepts from an INI file (smaller values are "invalid").
STRICT_INI = "[RS274NGC]\nCENTER_ARC_RADIUS_TOLERANCE_MM = 0.001\nCENTER_ARC_RADIUS_TOLERANCE_INCH = 0.00004\n"
_CALL = re.compile(r"^\s*\d+\s+N\S*\s+([A-Z_]+)\((.*)\)\s*$")


class RS274Missing(UserWarning):
    """rs274 is not installed: the G-code interpreter checks did not run."""


_MISSING = ("LinuxCNC's rs274 is not installed: the G-code interpreter checks did NOT run "
            "(bash tools/install-test-deps.sh installs it)")


def rs274_present() -> bool:
    """Whether rs274 is on PATH. Missing, it is said loudly (a warning in pytest's summary), and where the
    environment variable CI is set (a CI run must check the G-code) the test fails."""
    if shutil.which("rs274") is not None:
        return True
    if os.environ.get("CI"):
        pytest.fail(_MISSING + "; CI is set, so this is a failure")
    warnings.warn(_MISSING, RS274Missing, stacklevel=2)
    return False


def need_rs274() -> str:
    """rs274's path, or skip the test (loudly; a failure where CI is set: :func:`rs274_present`)."""
    if not rs274_present():
        pytest.skip(_MISSING)
    return shutil.which("rs274")


def rs274(program: Path, tmp_path: Path) -> list[tuple[str, list[str]]]:
    """Canonical commands of ``program`` interpreted with the strict INI; fails on any interpreter error."""
    exe = need_rs274()
    ini = tmp_path / "strict.ini"
    ini.write_text(STRICT_INI)
    proc = subprocess.run([exe, "-i", str(ini), "-g", str(program)], capture_output=True, text=True,
                          timeout=120)
    noise = [ln for ln in proc.stderr.splitlines() if ln.strip() and ln.strip() != "executing"]
    assert proc.returncode == 0 and not noise, f"rs274 refused {program.name}:\n{proc.stderr}"
    calls = []
    for line in proc.stdout.splitlines():
        m = _CALL.match(line)
        if m:
            calls.append((m.group(1), [a.strip() for a in m.group(2).split(",")]))
    names = [c for c, _ in calls]
    assert "PROGRAM_END" in names or "PROGRAM_STOP" in names, "no program end reached"
    return calls


def interpreted_path(calls, arc_step: float = 0.002) -> tuple[np.ndarray, list[str]]:
    """Dense points of the feed moves after the plunge (the first feed move), and the kinds seen.

    ARC_FEED(end1, end2, centre1, centre2, rotation, end3, ...) in the XY plane: rotation > 0 is
    counter-clockwise; the radius goes linearly from start to end (how LinuxCNC runs a spiral arc).
    """
    pos = None
    pts, kinds = [], []
    feeds = 0
    for name, a in calls:
        if name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED"):
            p = np.array([float(v) for v in a[:3]])
            if name == "STRAIGHT_FEED":
                feeds += 1
                if feeds > 1:
                    pts.append(p[None])
                    kinds.append("line")
                elif feeds == 1:
                    pts.append(p[None])
            pos = p
        elif name == "ARC_FEED":
            e1, e2, c1, c2 = (float(v) for v in a[:4])
            rot = int(a[4])
            e3 = float(a[5])
            s = pos
            a0 = np.arctan2(s[1] - c2, s[0] - c1)
            a1 = np.arctan2(e2 - c2, e1 - c1)
            if rot > 0:
                sweep = (a1 - a0) % (2 * np.pi) + 2 * np.pi * (rot - 1)
            else:
                sweep = -((a0 - a1) % (2 * np.pi)) - 2 * np.pi * (-rot - 1)
            r0 = np.hypot(s[0] - c1, s[1] - c2)
            r1 = np.hypot(e1 - c1, e2 - c2)
            n = max(8, int(np.ceil(abs(sweep) * max(r0, r1) / arc_step)))
            t = np.linspace(0, 1, n + 1)[1:]
            r = r0 + (r1 - r0) * t
            ang = a0 + sweep * t
            pts.append(np.column_stack([c1 + r * np.cos(ang), c2 + r * np.sin(ang),
                                        s[2] + (e3 - s[2]) * t]))
            kinds.append("arc")
            pos = np.array([e1, e2, e3])
        elif name == "NURBS_FEED":
            kinds.append("nurbs")
    return (np.concatenate(pts) if pts else np.zeros((0, 3))), kinds


def densify(P: np.ndarray, step: float) -> np.ndarray:
    """Insert points so that no two consecutive points are farther apart than ``step``."""
    d = np.linalg.norm(np.diff(P, axis=0), axis=1)
    n = np.maximum(1, np.ceil(d / step)).astype(int)
    t = np.concatenate([np.arange(k) / k for k in n])
    i = np.repeat(np.arange(len(d)), n)
    return np.vstack([P[i] + (P[i + 1] - P[i]) * t[:, None], P[-1:]])


def curve_points(curves, per_segment: int = 400) -> np.ndarray:
    out = []
    for c in curves:
        u = np.linspace(0, c.n_segments, c.n_segments * per_segment + 1)
        P = c(u)
        if P.shape[1] == 2:
            P = np.column_stack([P, np.zeros(len(P))])
        out.append(P)
    return np.concatenate(out)


def max_distance(A: np.ndarray, B: np.ndarray) -> float:
    """max over points of A of the distance to the polyline B (exact on B's nearest segments)."""
    tree = cKDTree(B)
    _, k = tree.query(A)
    best = np.full(len(A), np.inf)
    for lo in (k - 1, k):
        lo = np.clip(lo, 0, len(B) - 2)
        S, E = B[lo], B[lo + 1]
        v = E - S
        vv = np.einsum("ij,ij->i", v, v)
        t = np.clip(np.einsum("ij,ij->i", A - S, v) / np.where(vv > 0, vv, 1), 0, 1)
        d = np.linalg.norm(A - (S + t[:, None] * v), axis=1)
        best = np.minimum(best, d)
    return float(best.max())


def words(line: str) -> dict:
    body = re.sub(r"\([^)]*\)", "", line.split(";", 1)[0])
    return {m.group(1): float(m.group(2)) for m in re.finditer(r"([A-Z])([-+]?\d*\.?\d+)", body)}
