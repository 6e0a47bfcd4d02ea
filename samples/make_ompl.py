"""Real roadmap-planner output: OMPL (PRM, RRTConnect) through narrow passages, 2D and 3D, 2 mm clearance.

Run ``python samples/make_ompl.py [OUTDIR]`` (default: this folder). Writes, for each scene, the obstacles
as a binary STL made with trimesh and one ``printAsMatrix`` text per planner, raw and shortcut
(``PathSimplifier``): ``ompl_<scene>_<planner>_<raw|short>.txt``.

Clearance: the state validity checker demands an exact point–box distance of at least 2 mm (plus 0.01 mm
so that the 6 significant digits of ``printAsMatrix`` cannot eat into it); OMPL's discrete motion validator
checks edges only at its resolution, so every straight edge of the *printed* path is verified afterwards
with toolpath's exact segment–triangle distance against the exported mesh, and a path with an edge closer
than 2 mm is thrown away and planned again with the next seed.

The library is importable as :func:`plan_scene` (the tests plan their own small problems with it).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

CLEARANCE = 2.0
MARGIN = 0.01          # covers the rounding of printAsMatrix (6 significant digits of values < 1000)

# Boxes as (low corner, high corner), mm. 2D scenes are prisms over z in [-10, 10] (a path in z = 0).
SCENES = {
    # A wall across the plate with one slot 8 mm wide: centres must stay in a 4 mm band; two blocks
    # before it force the path to weave.
    "slot2d": dict(dim=2, size=100.0, start=(8.0, 8.0), goal=(92.0, 92.0), boxes=[
        ((45.0, 0.0), (55.0, 46.0)), ((45.0, 54.0), (55.0, 100.0)),
        ((15.0, 20.0), (30.0, 35.0)), ((65.0, 60.0), (80.0, 75.0))]),
    # A wall with a square window 9 mm wide (5 mm free for the centre), and a pillar behind it.
    "window3d": dict(dim=3, size=100.0, start=(10.0, 10.0, 10.0), goal=(90.0, 90.0, 85.0), boxes=[
        ((45.0, 0.0, 0.0), (55.0, 45.5, 100.0)), ((45.0, 54.5, 0.0), (55.0, 100.0, 100.0)),
        ((45.0, 45.5, 0.0), (55.0, 54.5, 45.5)), ((45.0, 45.5, 54.5), (55.0, 54.5, 100.0)),
        ((65.0, 60.0, 0.0), (75.0, 70.0, 80.0))]),
}


def boxes3(scene) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for lo, hi in scene["boxes"]:
        lo, hi = np.array(lo, float), np.array(hi, float)
        if scene["dim"] == 2:
            lo, hi = np.r_[lo, -10.0], np.r_[hi, 10.0]
        out.append((lo, hi))
    return out


def scene_mesh(scene):
    import trimesh

    parts = []
    for lo, hi in boxes3(scene):
        parts.append(trimesh.creation.box(extents=hi - lo,
                                          transform=trimesh.transformations.translation_matrix((lo + hi) / 2)))
    return trimesh.util.concatenate(parts)


@contextlib.contextmanager
def _capture_stdout():
    """printAsMatrix writes to C++ std::cout: redirect file descriptor 1 into a temporary file."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 1)
        box = {}
        try:
            yield box
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            box["text"] = tmp.read().decode()


def plan(scene, planner: str, seed: int, simplify: bool, time_limit: float = 2.0, se3: bool = False):
    """Plan once; returns the printAsMatrix text or None when no exact solution was found."""
    from ompl import base as ob, geometric as og, util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    dim, size, boxes = scene["dim"], scene["size"], boxes3(scene)
    if se3:
        space = ob.SE3StateSpace()
    else:
        space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(3 if se3 else dim)
    bounds.setLow(0.0)
    bounds.setHigh(size)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    # OMPL checks a motion at states at most resolution × extent apart (in SE(3) the position moves no
    # more than the full metric). Between two checked states at distance ≥ T from a box corner, the
    # straight edge keeps at least sqrt(T² − (spacing/2)²): T is raised by that dip, so that verification
    # (exact, below) rarely has to throw a path away.
    spacing = 1.5 if se3 else 0.15                   # mm between checked states of a motion
    base = CLEARANCE + MARGIN
    threshold = float(base + (base - np.sqrt(base ** 2 - (spacing / 2) ** 2)))

    # The checker runs in Python for every state OMPL tests: plain floats, squared distances, no numpy
    # per call (about 6x faster, which is what lets PRM find the 3D window within its time limit).
    flat = [(tuple(map(float, lo)), tuple(map(float, hi))) for lo, hi in boxes]
    t2 = threshold * threshold

    def valid(s):
        if se3:
            x, y, z = s.getX(), s.getY(), s.getZ()
        else:
            x, y, z = s[0], s[1], (s[2] if dim == 3 else 0.0)
        for (lx, ly, lz), (hx, hy, hz) in flat:
            dx = lx - x if x < lx else (x - hx if x > hx else 0.0)
            dy = ly - y if y < ly else (y - hy if y > hy else 0.0)
            dz = lz - z if z < lz else (z - hz if z > hz else 0.0)
            if dx * dx + dy * dy + dz * dz < t2:
                return False
        return True

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(spacing / space.getMaximumExtent())

    def state(xyz):
        s = space.allocState()
        if se3:
            s.setXYZ(*map(float, xyz))
            s.rotation().setIdentity()
        else:
            for i, v in enumerate(xyz):
                s[i] = float(v)
        return s

    ss.setStartAndGoalStates(state(scene["start"]), state(scene["goal"]))
    ss.setPlanner(og.PRM(si) if planner == "prm" else og.RRTConnect(si))
    ss.solve(time_limit)
    if not ss.haveExactSolutionPath():
        return None
    if simplify:
        ss.simplifySolution(1.0)
    path = ss.getSolutionPath()
    with _capture_stdout() as out:
        path.printAsMatrix()
    return out["text"]


def edge_clearance(text: str, mesh) -> float:
    """Smallest exact distance of the printed path's straight edges to the mesh."""
    from toolpath.obstacles import Obstacles

    rows = np.array([[float(v) for v in line.split()] for line in text.splitlines() if line.strip()])
    P = rows[:, :3] if rows.shape[1] >= 3 else np.c_[rows, np.zeros(len(rows))]
    obs = Obstacles(np.asarray(mesh.triangles))
    d, _ = obs.segment_distance(P[:-1], P[1:], np.full(len(P) - 1, 10 * CLEARANCE))
    return float(d.min())


def plan_scene(scene, planner, simplify, seed=1, tries=20, se3=False, time_limit=2.0):
    """Plan until the printed path's edges verifiably clear the mesh by 2 mm; returns (text, seed, dmin)."""
    mesh = scene_mesh(scene)
    for s in range(seed, seed + tries):
        text = plan(scene, planner, s, simplify, time_limit, se3)
        if text is None:
            continue
        dmin = edge_clearance(text, mesh)
        if dmin >= CLEARANCE:
            return text, s, dmin
    raise RuntimeError(f"no verified path for {planner} after {tries} seeds")


def main(outdir: Path) -> None:
    outdir.mkdir(parents=True, exist_ok=True)
    for name, scene in SCENES.items():
        scene_mesh(scene).export(outdir / f"ompl_{name}.stl")
        for planner in ("prm", "rrtconnect"):
            for simplify in (False, True):
                se3 = scene["dim"] == 3 and planner == "rrtconnect"   # SE(3): 7-column rows
                text, seed, dmin = plan_scene(scene, planner, simplify, se3=se3, time_limit=10.0)
                fname = f"ompl_{name}_{planner}_{'short' if simplify else 'raw'}.txt"
                (outdir / fname).write_text(text)
                rows = len([ln for ln in text.splitlines() if ln.strip()])
                print(f"{fname}: {rows} states, seed {seed}, min edge clearance {dmin:.4f} mm"
                      f"{' (SE3)' if se3 else ''}", file=sys.stderr)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent)
