"""Motion: machine profiles, the controllers' planners as models, predicted cycle time.

``load_machine(spec)`` reads a machine profile (a controller's factory settings by name, a Grbl ``$$``
dump, a LinuxCNC INI or a TOML file); ``predict(program_text, machine)`` the predicted cycle time of a
G-code program on it (the report's ``motion`` key).
"""

from toolpath.motion.machine import MACHINE_NAMES, Machine, load_machine


def predict(program_text: str, machine: Machine, source: str = "<input>") -> dict:
    """The ``motion`` report of a G-code program on ``machine`` (see :mod:`toolpath.motion.predict`)."""
    from toolpath.motion.predict import predict as _predict
    return _predict(program_text, machine, source)


__all__ = ["MACHINE_NAMES", "Machine", "load_machine", "predict"]
