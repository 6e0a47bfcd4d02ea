"""The default safe Z: 5 mm (0.2 in) over the program's highest point, so a 3D path that rises above
Z 5 is written (it was refused), and a rapid never passes closer than the clearance over the path.
The printed Z words are read back and compared with the rapids' height."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from tests.conftest import SAMPLES, run_cli
from toolpath.curve import Curve
from toolpath.gcode import GcodeSettings, render_curves

HELIX = np.loadtxt(SAMPLES / "helix3d.csv", delimiter=";", skiprows=1)
RISING = np.array([[0, 0, 10], [10, 0, 12], [20, 5, 11], [30, 0, 10]], float)


def printed(text: str):
    """(rapid Z values, every other printed Z) of a program, read back from its words."""
    rapid, cut = [], []
    z = None
    for line in text.splitlines():
        code = re.sub(r"\([^)]*\)", "", line.split(";", 1)[0]).split()
        if not code:
            continue
        m = [w for w in code if w.startswith("Z")]
        if m:
            z = float(m[0][1:])
        if z is not None and code[0] in ("G0", "G00"):
            rapid.append(z)
        elif z is not None and (code[0] in ("G1", "G2", "G3", "G5") or code[0][0] in "XYZIJ"):
            cut.append(z)
    return rapid, cut


@pytest.mark.parametrize("points, top_waypoint", [(RISING, 12.0), (HELIX, None)])
def test_rapids_clear_the_printed_top_by_the_default_clearance(tmp_path, points, top_waypoint):
    src = tmp_path / "p.csv"
    np.savetxt(src, points, delimiter=",")
    out = tmp_path / "p.nc"
    r = run_cli("smooth", src, "-o", out)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    rapid, cut = printed(text)
    top = max(cut)
    assert top >= points[:, 2].max() - 0.01
    # Every rapid is at one safe Z, a whole mm, at least 5 mm over every printed cutting Z, and 5 mm over
    # the top of the curve's Bézier hull rounded up.
    assert len(set(rapid)) == 1
    safe = rapid[0]
    assert safe == round(safe) and safe - top >= 5.0
    hull = Curve(points, 0.5, False).bezier[..., 2].max()
    assert safe == 5.0 + math.ceil(max(hull, 0.0))
    assert f"safe Z {safe:g} mm" in text
    assert ("over the path's" in text) == (hull > 0)             # the header says why it is not 5


def test_flat_and_low_paths_keep_safe_z_5():
    pts = np.array([[0, 0], [10, 0], [20, 5], [30, 0]], float)
    text = render_curves([Curve(pts, 0.5, False)], GcodeSettings())
    rapid, cut = printed(text)
    assert set(rapid) == {5.0} and max(cut) == 0.0
    flat = np.column_stack([pts, np.zeros(4)])                  # 3D, cut at Z 0: as a 2D path
    rapid, cut = printed(render_curves([Curve(flat, 0.5, False)], GcodeSettings()))
    assert set(rapid) == {5.0} and max(cut) == 0.0
    low = np.column_stack([pts, [-2.0, -1.0, -3.0, -2.0]])
    rapid, cut = printed(render_curves([Curve(low, 0.5, False)], GcodeSettings()))
    assert set(rapid) == {5.0} and max(cut) < 0


def test_inch_programs_round_to_a_tenth():
    text = render_curves([Curve(RISING / 25.4, 0.5, False)], GcodeSettings(units="in"))
    rapid, cut = printed(text)
    top = max(cut)
    hull = Curve(RISING / 25.4, 0.5, False).bezier[..., 2].max()
    assert len(set(rapid)) == 1 and rapid[0] - top >= 0.2 - 1e-12
    assert round(rapid[0] * 10, 9) == round(rapid[0] * 10)            # a tenth of an inch
    assert rapid[0] == pytest.approx(0.2 + math.ceil(hull * 10) / 10, abs=1e-12)


def test_an_explicit_safe_z_is_kept_and_one_below_the_path_refused(tmp_path):
    src = tmp_path / "p.csv"
    np.savetxt(src, RISING, delimiter=",")
    out = tmp_path / "p.nc"
    r = run_cli("smooth", src, "-o", out, "--safe-z", "30")
    assert r.returncode == 0, r.stderr
    assert set(printed(out.read_text())[0]) == {30.0}
    out.unlink()
    r = run_cli("smooth", src, "-o", out, "--safe-z", "5")
    assert r.returncode == 2 and "below the path" in r.stderr and not out.exists()
