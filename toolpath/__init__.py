"""toolpath: waypoints to smooth, certified centripetal Catmull-Rom tool paths (library API).

The façade (:mod:`toolpath.api`): :func:`smooth` certifies and samples, :func:`check` certifies as
given, :func:`read` reads a file or text; the errors a caller can cause are ``ValueError`` subclasses
naming the parameter.

Examples
--------
>>> import toolpath
>>> r = toolpath.smooth([[0, 0], [10, 0], [12, 4], [20, 6]], count=4)
>>> r.certified, len(r.points), "G1" in r.to_gcode()
(True, 4, True)
"""

from toolpath.api import Report, Result, check, read, smooth
from toolpath.curve import Curve
from toolpath.errors import InputError, NotCertifiedError, ToolpathError, UsageError
from toolpath.io import read_waypoints
from toolpath.waypoints import Waypoints, merge_duplicates

__all__ = ["Curve", "InputError", "NotCertifiedError", "Report", "Result", "ToolpathError", "UsageError",
           "Waypoints", "check", "merge_duplicates", "read", "read_waypoints", "smooth"]
__version__ = "0.1.0"
