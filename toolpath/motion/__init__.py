"""Motion: machine profiles, the controllers' planners as models, predicted cycle time.

``load_machine(spec)`` reads a machine profile (a controller's factory settings by name, a Grbl ``$$``
dump, a LinuxCNC INI or a TOML file); ``predict(program_text, machine)`` the predicted cycle time of a
G-code program on it (the report's ``motion`` key).
"""

from toolpath.motion.cycle_time import predict
from toolpath.motion.machine import MACHINE_NAMES, Machine, load_machine


__all__ = ["MACHINE_NAMES", "Machine", "load_machine", "predict"]
