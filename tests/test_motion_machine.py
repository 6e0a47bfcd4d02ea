"""Machine profiles: factory settings, the three file formats, bad files (toolpath.motion.machine)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_cli
from toolpath.errors import InputError, UsageError
from toolpath.motion import load_machine


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_factory_settings_are_the_controllers_defaults():
    g = load_machine("grbl")       # Grbl 1.1h defaults.h DEFAULTS_GENERIC
    assert g.controller == "grbl"
    np.testing.assert_allclose(g.vmax, [500 / 60] * 3)
    np.testing.assert_allclose(g.amax, [10.0] * 3)
    assert g.junction_deviation == 0.010 and g.arc_tolerance == 0.002
    np.testing.assert_allclose(g.steps_per_mm, [250.0] * 3)
    lc = load_machine("linuxcnc")  # sim/axis/axis_mm.ini
    np.testing.assert_allclose(lc.vmax, [30.48] * 3)
    np.testing.assert_allclose(lc.amax, [508.0] * 3)
    assert lc.cycle_time == 0.001
    mar = load_machine("marlin")
    np.testing.assert_allclose(mar.vmax, [300, 300, 5])
    assert "500 mm/min" in g.describe() and "10 mm/s^2" in g.describe()


def test_machine_is_immutable():
    g = load_machine("grbl")
    with pytest.raises(Exception):
        g.vmax[0] = 1.0
    with pytest.raises(Exception):
        g.name = "other"


def test_max_speed_along_a_direction_is_the_tightest_axis():
    g = load_machine("grbl")
    u = np.array([[1, 0, 0], [0.6, 0.8, 0], [1, 1, 1] / np.sqrt(3)])
    # an axis moving at fraction |u_i| of the path speed reaches vmax_i at v = vmax_i / |u_i|
    expected = [500 / 60, (500 / 60) / 0.8, (500 / 60) * np.sqrt(3)]
    np.testing.assert_allclose(g.max_speed(u), expected)
    np.testing.assert_allclose(g.max_acceleration(u), [10, 12.5, 10 * np.sqrt(3)])


def test_grbl_dump_in_mm_per_min_is_converted(tmp_path):
    text = ("Grbl 1.1h ['$' for help]\n$0=10\n$1=25\n$11=0.020\n$12=0.001\n$100=800.000\n$101=800.000\n"
            "$102=400.000\n$110=5000.000\n$111=4000.000\n$112=600.000\n$120=500.000\n$121=400.000\n"
            "$122=50.000\n$130=200.000\nok\n")
    m = load_machine(write(tmp_path, "router.txt", text))
    assert m.controller == "grbl"
    np.testing.assert_allclose(m.vmax, [5000 / 60, 4000 / 60, 10.0])
    np.testing.assert_allclose(m.amax, [500, 400, 50])
    np.testing.assert_allclose(m.steps_per_mm, [800, 800, 400])
    assert m.junction_deviation == 0.020 and m.arc_tolerance == 0.001
    assert "router.txt" in m.source


def test_grbl_09_dump_with_comments(tmp_path):
    m = load_machine(write(tmp_path, "old.txt", "$110=1000.000 (x max rate, mm/min)\n"
                                                 "$120=25.000 (x accel, mm/sec^2)\n"))
    assert m.vmax[0] == pytest.approx(1000 / 60) and m.amax[0] == 25
    assert m.vmax[1] == pytest.approx(500 / 60)          # absent: factory value


def test_grbl_dump_bad_value_names_line(tmp_path):
    path = write(tmp_path, "bad.txt", "$110=500\n$111=fast\n")
    with pytest.raises(InputError) as e:
        load_machine(path)
    assert e.value.line == 2 and "$111" in str(e.value) and path in str(e.value)
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "neg.txt", "$120=-5\n"))
    assert e.value.line == 1 and "more than zero" in str(e.value)
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "junk.txt", "$110=500\nhello there\n"))
    assert e.value.line == 2


INI = """# a LinuxCNC machine
[EMCMOT]
SERVO_PERIOD = 500000
[TRAJ]
COORDINATES = X Y Z
LINEAR_UNITS = inch
MAX_LINEAR_VELOCITY = 2.0
[AXIS_X]
MAX_VELOCITY = 1.5
MAX_ACCELERATION = 20.0
[AXIS_Y]
MAX_VELOCITY = 1.0
MAX_ACCELERATION = 10.0
[JOINT_2]
MAX_VELOCITY = 0.5
MAX_ACCELERATION = 5.0
"""


def test_linuxcnc_ini_axes_joints_and_inches(tmp_path):
    m = load_machine(write(tmp_path, "mill.ini", INI))
    assert m.controller == "linuxcnc"
    np.testing.assert_allclose(m.vmax, np.array([1.5, 1.0, 0.5]) * 25.4)     # Z from [JOINT_2]
    np.testing.assert_allclose(m.amax, np.array([20.0, 10.0, 5.0]) * 25.4)
    assert m.path_vmax == pytest.approx(2.0 * 25.4)
    assert m.cycle_time == pytest.approx(0.0005)


def test_linuxcnc_shipped_sample_if_installed():
    path = "/usr/share/doc/linuxcnc/examples/sample-configs/sim/axis/axis_mm.ini"
    try:
        open(path).close()
    except OSError:
        pytest.skip("LinuxCNC sample configurations not installed")
    m = load_machine(path)
    np.testing.assert_allclose(m.vmax, load_machine("linuxcnc").vmax)
    np.testing.assert_allclose(m.amax, load_machine("linuxcnc").amax)


def test_linuxcnc_ini_errors_name_the_line(tmp_path):
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "a.ini", "[AXIS_X]\nMAX_VELOCITY = 10\nMAX_ACCELERATION = quick\n"))
    assert e.value.line == 3 and "MAX_ACCELERATION" in str(e.value)
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "b.ini", "[TRAJ]\nLINEAR_UNITS = furlong\n"))
    assert e.value.line == 2
    with pytest.raises(InputError, match="no MAX_VELOCITY for axis Y"):
        load_machine(write(tmp_path, "c.ini", "[AXIS_X]\nMAX_VELOCITY = 10\nMAX_ACCELERATION = 100\n"))


def test_toml_profile_with_defaults_from_its_controller(tmp_path):
    text = ('name = "router"\ncontroller = "grbl"\nmax_velocity = [100, 100, 20]\n'
            'max_acceleration = 500\njunction_deviation = 0.02\n')
    m = load_machine(write(tmp_path, "router.toml", text))
    assert m.name == "router" and m.controller == "grbl"
    np.testing.assert_allclose(m.vmax, [100, 100, 20])
    np.testing.assert_allclose(m.amax, [500] * 3)
    assert m.junction_deviation == 0.02
    assert m.arc_tolerance == 0.002                      # Grbl's factory $12
    inch = load_machine(write(tmp_path, "in.toml", 'units = "inch"\nmax_velocity = 1\nmax_acceleration = 2\n'))
    assert inch.controller == "generic"
    np.testing.assert_allclose(inch.vmax, [25.4] * 3)
    np.testing.assert_allclose(inch.amax, [50.8] * 3)


def test_toml_errors_name_the_line(tmp_path):
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "a.toml", 'controller = "grbl"\n\nmax_speed = 3\n'))
    assert e.value.line == 3 and "max_speed" in str(e.value)
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "b.toml", 'controller = "grbl"\nmax_velocity = [1, 2]\n'))
    assert e.value.line == 2 and "3 values" in str(e.value)
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "c.toml", 'controller = "grbl"\njunction_deviation = "small"\n'))
    assert e.value.line == 2
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "d.toml", 'controller = "grbl"\nmax_velocity = [1, 2,\n'))
    assert e.value.line >= 2
    with pytest.raises(InputError, match="generic"):
        load_machine(write(tmp_path, "e.toml", 'max_velocity = 5\n'))
    with pytest.raises(InputError) as e:
        load_machine(write(tmp_path, "f.toml", 'controller = "fanuc"\n'))
    assert e.value.line == 1


def test_unknown_names_and_missing_files_are_usage_errors(tmp_path):
    with pytest.raises(UsageError):
        load_machine("haas")
    with pytest.raises(UsageError):
        load_machine(str(tmp_path / "nothere.toml"))
    with pytest.raises(InputError):
        load_machine(write(tmp_path, "empty.txt", "\n\n"))


def test_cli_time_bad_profile_exits_3_naming_file_and_line(tmp_path):
    prog = write(tmp_path, "p.nc", "G21 G90\nG1 X10 F300\nM2\n")
    bad = write(tmp_path, "m.txt", "$110=500\n$120=abc\n")
    r = run_cli("time", prog, "--machine", bad)
    assert r.returncode == 3
    assert f"{bad}:2" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("time", prog, "--machine", "nonsense")
    assert r.returncode == 2
    r = run_cli("time", prog, "--machine", "grbl", "--json")
    assert r.returncode == 0
    rep = json.loads(r.stdout)
    assert rep["machine"]["controller"] == "grbl"
