"""What the façade returns: :class:`Result` (the certified curve, its samples, its G-code) and
:class:`Report` (the certification report, a dict).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from toolpath.arguments import MOTIONS, choice, flag, number, parameter_words, positive
from toolpath.curve import Curve
from toolpath.errors import UsageError

if TYPE_CHECKING:                 # for the hints only: importing them here would load the certifier
    from toolpath.arclength import Sampling
    from toolpath.certify import Certificate
    from toolpath.pipeline import Prepared

__all__ = ["Report", "Result"]


class Report(dict):
    """The certification report: the dict of ``toolpath check --json`` (DESIGN.md's stable keys).

    A plain ``dict`` (``json.dumps(report)`` works) with a short repr; ``str(report)`` is the summary
    ``toolpath check`` prints.

    Examples
    --------
    >>> import toolpath
    >>> rep = toolpath.check([[0, 0], [10, 0], [0, 1]])     # a 5.7 degree vertex at waypoint 1
    >>> rep.certified, rep["segments"], rep["corners"]["violations"]
    (False, 2, [{'waypoint': 1, 'line': None, 'angle_deg': 5.710593}])
    >>> rep
    Report(certified=False, waypoints=3, segments=2, pieces=1, corners=1, overlaps=0, ...)
    """

    @property
    def certified(self) -> bool:
        """Whether every rule of the paper's §3-5 (and the clearance, if asked for) holds."""
        return bool(self["certified"])

    def __repr__(self) -> str:
        return (f"Report(certified={self.get('certified')}, waypoints={self.get('waypoints')}, "
                f"segments={self.get('segments')}, pieces={self.get('pieces')}, "
                f"corners={len(self.get('corners', {}).get('violations', []))}, "
                f"overlaps={len(self.get('overlaps', {}).get('pairs', []))}, ...)")

    def __str__(self) -> str:
        from toolpath.report import summary_text
        return summary_text(self)


class Result:
    """What :func:`smooth` made: the certified curve, its samples and its report.

    Attributes
    ----------
    points : ndarray, shape (m, d)
        The samples of all pieces joined, as ``toolpath smooth`` writes them to CSV.
    pieces : list of ndarray
        The samples of each piece (pieces meet at exact-stop corners, sharing that point).
    bezier : list of ndarray, shape (segments, 4, d)
        Each piece's cubic Bézier control points (the paper's Eq. 2).
    curves : list of Curve
        Each piece as a :class:`~toolpath.curve.Curve`, to evaluate anywhere.
    report : Report
        The dict ``toolpath smooth --report`` writes.
    certified : bool
        ``report["certified"]``.
    length : float
        Arc length of the whole path.
    warnings : list of str
        What the command line would have warned about (merged duplicates, an uncertified curve).

    Examples
    --------
    >>> import toolpath
    >>> r = toolpath.smooth([[0, 0], [10, 0], [12, 4], [20, 6]], step=2.5)
    >>> r
    Result(certified=True, waypoints=4, pieces=1, samples=11, length=22.9997)
    >>> r.points[0].tolist(), r.points[-1].tolist()
    ([0.0, 0.0], [20.0, 6.0])
    >>> [b.shape for b in r.bezier]
    [(3, 4, 2)]
    """

    def __init__(self, prep: Prepared, cert: Certificate, sampling: Sampling, report: dict, warnings: list[str],
                 tolerance: float | None):
        """Made by :func:`toolpath.smooth` (the prepared waypoints, their certificate and samples)."""
        self._prep, self._cert, self._sampling = prep, cert, sampling
        self._tolerance = tolerance
        self.report = Report(report)
        self.warnings = list(warnings)

    @property
    def points(self) -> np.ndarray:
        """The samples of all pieces joined, shape ``(m, d)``."""
        return self._sampling.points

    @property
    def pieces(self) -> list[np.ndarray]:
        """The samples of each piece; consecutive pieces share their corner point."""
        return [p for p, _ in self._sampling.pieces]

    @property
    def bezier(self) -> list[np.ndarray]:
        """Each piece's Bézier control points, shape ``(segments, 4, d)`` (Eq. 2)."""
        return [c.bezier for c in self._cert.pieces]

    @property
    def curves(self) -> list[Curve]:
        """Each piece as a :class:`~toolpath.curve.Curve`, to evaluate anywhere."""
        return list(self._cert.pieces)

    @property
    def certified(self) -> bool:
        """Whether every rule of the paper's §3-5 holds for the curve (``report["certified"]``)."""
        return self.report.certified

    @property
    def length(self) -> float:
        """Arc length of the whole path."""
        return float(self._sampling.length)

    def __repr__(self) -> str:
        return (f"Result(certified={self.certified}, waypoints={self.report['waypoints']}, "
                f"pieces={self.report['pieces']}, samples={len(self.points)}, length={self.length:.6g})")

    def to_gcode(self, *, dialect: str = "linuxcnc", motion: str = "lines", tolerance: float | None = None,
                 units: str | None = None, decimals: int | None = None, feed: float | None = None,
                 plunge_feed: float | None = None, safe_z: float | None = None,
                 spindle: float | None = None, line_numbers: bool = False,
                 envelope: Sequence[Sequence[float]] | None = None, preamble: str | None = None,
                 postamble: str | None = None) -> str:
        """The G-code program of the certified curve: the text ``toolpath smooth -o part.nc`` writes.

        Parameters
        ----------
        dialect : {'linuxcnc', 'grbl', 'marlin', 'generic'}
        motion : {'lines', 'arcs', 'splines'}
            G1 lines, G2/G3 arcs (and G1) within ``tolerance``, or one exact G5 cubic per segment.
        tolerance : float, optional
            Largest distance of the tool from the curve; default the ``tolerance`` given to
            :func:`smooth`, else 0.01 mm (0.0004 in).
        units : {'mm', 'in'}, optional
            Program units (G21/G20); the waypoints are taken as mm unless read from G-code that says.
        decimals : int, optional
            Fixed decimals (default 4 in mm, 5 in inches).
        feed, plunge_feed, safe_z, spindle : float, optional
            Cutting feed and plunge feed (units/min), rapid height, spindle speed (RPM, M3/M5).
        line_numbers : bool
            Number the blocks N1, N2, ...
        envelope : sequence of (min, max), optional
            Machine travel per axis; a program leaving it raises NotCertifiedError.
        preamble, postamble : str, optional
            Lines inserted after the standard preamble / before the program end.

        Returns
        -------
        str
            The program.

        Raises
        ------
        ValueError
            A parameter out of range, naming it (``feed must be a positive number, got -1``).

        Examples
        --------
        >>> import toolpath
        >>> text = toolpath.smooth([[0, 0], [10, 0], [12, 4], [20, 6]]).to_gcode(feed=300)
        >>> [line for line in text.splitlines() if line.startswith("G1 X")]
        ['G1 X0.8029 Y-0.0201 F300.0000']
        """
        from toolpath.gcode import render_curves
        from toolpath.gcode.cli_glue import scale_curves
        from toolpath.gcode.dialects import DIALECT_NAMES
        from toolpath.gcode.writer import GcodeSettings
        from toolpath.report import certification_status
        choice("dialect", dialect, DIALECT_NAMES)
        choice("motion", motion, MOTIONS)
        if units is not None:
            choice("units", units, ("mm", "in"))
        if decimals is not None and (isinstance(decimals, bool) or not isinstance(decimals, numbers.Integral)
                                     or not 0 <= decimals <= 17):
            raise UsageError(f"decimals must be an integer from 0 to 17, got {decimals!r}")
        for name, value in (("tolerance", tolerance), ("feed", feed), ("plunge_feed", plunge_feed),
                            ("spindle", spindle)):
            positive(name, value)
        if safe_z is not None and not math.isfinite(number("safe_z", safe_z)):
            raise UsageError(f"safe_z must be finite, got {safe_z!r}")
        flag("line_numbers", line_numbers)
        for name, text in (("preamble", preamble), ("postamble", postamble)):
            if text is not None and not isinstance(text, str):
                raise UsageError(f"{name} must be text (str), got {type(text).__name__}")
        env = None
        if envelope is not None:
            try:
                env = tuple((float(a), float(b)) for a, b in envelope)
            except (TypeError, ValueError):
                env = ()
            if len(env) not in (2, 3) or not all(a < b and math.isfinite(a) and math.isfinite(b)
                                                 for a, b in env):
                raise UsageError(f"envelope must be 2 or 3 (min, max) pairs with min < max, got {envelope!r}")
        # The header and defaults exactly as toolpath.gcode.cli_glue.settings_from makes them.
        wp, prep = self._prep.waypoints, self._prep
        header = {"input": wp.source, "waypoints": len(wp), "pieces": len(self._cert.pieces),
                  "closed": prep.closed, "alpha": prep.alpha,
                  "certification": certification_status(self._cert)}
        units = units or wp.units or "mm"
        if wp.units is None:
            header["units_note"] = "input assumed in mm" if units == "mm" else "converted from mm input"
        elif units != wp.units:
            header["units_note"] = f"converted from {wp.units}"
        tolerance = self._tolerance if tolerance is None else tolerance
        if tolerance is None:
            tolerance = 0.01 if units == "mm" else 0.0004
            header["defaults"] = ["tolerance"]
        settings = GcodeSettings(dialect=dialect, units=units, decimals=decimals, feed=feed,
                                 plunge_feed=plunge_feed, safe_z=safe_z, line_numbers=bool(line_numbers),
                                 preamble=preamble, postamble=postamble, spindle=spindle,
                                 tolerance=float(tolerance), motion=motion, envelope=env, header=header)
        factor = {("mm", "in"): 1 / 25.4, ("in", "mm"): 25.4}.get((wp.units or "mm", units), 1.0)
        try:
            return render_curves(scale_curves(self._cert.pieces, factor), settings)
        except UsageError as exc:
            raise parameter_words(exc) from None
