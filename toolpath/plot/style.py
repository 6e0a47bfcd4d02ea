"""Colours, labels and limits of the pictures, and matplotlib itself (optional, Agg backend).

Colours follow the paper's Figure 7: green α = 0 (uniform), blue α = ½ (centripetal), red α = 1
(chordal); other α blend between them. Bounding regions (Figure 5) are pale blue; violations are red
(corners, local, clearance) or orange (overlapping pairs), each labelled; refined edges are purple.
"""

from __future__ import annotations

import numpy as np

from toolpath.errors import UsageError

__all__ = ["AXES_RECT", "COLOR_BOUNDS", "COLOR_CENTRIPETAL", "COLOR_CHORDAL", "COLOR_OBSTACLE", "COLOR_OVERLAP",
           "COLOR_POLYGON", "COLOR_REFINED", "COLOR_UNIFORM", "COLOR_VIOLATION", "INSTALL_HINT",
           "MAX_DRAWN_SAMPLES", "MAX_LABELS", "alpha_color", "alpha_label", "parse_alphas", "require_matplotlib"]

INSTALL_HINT = ("plotting needs matplotlib, which is not installed; install it with "
                "\"pip install 'toolpath[plot]'\" (or \"pip install matplotlib\")")

COLOR_UNIFORM = "#2ca02c"
COLOR_CENTRIPETAL = "#1f5fbf"
COLOR_CHORDAL = "#d62728"
COLOR_POLYGON = "#7f7f7f"
COLOR_BOUNDS = "#9ecae1"
COLOR_VIOLATION = "#e31a1c"
COLOR_OVERLAP = "#ff7f00"
COLOR_REFINED = "#7b3294"
COLOR_OBSTACLE = "#8c8c8c"

#: Most sample points drawn for a curve; beyond it fewer points per segment are used.
MAX_DRAWN_SAMPLES = 200_000
#: Where the axes sit in the figure (fractions: left, bottom, width, height); the legend is right of it.
AXES_RECT = (0.07, 0.09, 0.64, 0.81)
#: Most labels written next to violations; the rest are counted in the legend.
MAX_LABELS = 24


def require_matplotlib():
    """Import matplotlib with the Agg backend, or raise :class:`UsageError` saying how to install it."""
    try:
        import matplotlib
        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot  # noqa: F401  (fails on a broken install, too)
    except ImportError:
        raise UsageError(INSTALL_HINT) from None
    return matplotlib


def _rgb(hex_color: str) -> np.ndarray:
    return np.array([int(hex_color[i:i + 2], 16) / 255 for i in (1, 3, 5)])


def alpha_color(alpha: float) -> str:
    """Figure 7's colours: green at 0, blue at ½, red at 1, blended in between."""
    stops = [(0.0, COLOR_UNIFORM), (0.5, COLOR_CENTRIPETAL), (1.0, COLOR_CHORDAL)]
    for (a0, c0), (a1, c1) in zip(stops, stops[1:]):
        if a0 <= alpha <= a1:
            f = (alpha - a0) / (a1 - a0)
            rgb = (1 - f) * _rgb(c0) + f * _rgb(c1)
            return "#" + "".join(f"{int(round(255 * v)):02x}" for v in rgb)
    raise ValueError(f"alpha must lie in [0, 1], got {alpha}")


def alpha_label(alpha: float) -> str:
    name = {0.0: " (uniform)", 0.5: " (centripetal)", 1.0: " (chordal)"}.get(float(alpha), "")
    return f"α = {alpha:g}{name}"


def parse_alphas(text: str) -> list[float]:
    """``"0,0.5,1"`` → ``[0.0, 0.5, 1.0]``; each value in [0, 1], at least one."""
    values = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            value = float(part)
        except ValueError:
            raise UsageError(f"--compare-alpha takes numbers separated by commas, e.g. 0,0.5,1; "
                             f"{part!r} is not a number") from None
        if not 0.0 <= value <= 1.0:
            raise UsageError(f"--compare-alpha values must lie in [0, 1], got {part}")
        if value not in values:
            values.append(value)
    if not values:
        raise UsageError("--compare-alpha needs at least one value, e.g. 0,0.5,1")
    return values
