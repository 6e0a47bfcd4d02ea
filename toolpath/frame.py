"""The exact frame of certification: waypoints far from ordinary magnitudes are certified scaled by a power
of two (exact), so that no predicate overflows or loses digits to subnormal numbers.

Used by the certifier (:mod:`toolpath.certify`, :mod:`toolpath.rules`) and by the exact distances to
obstacles (:mod:`toolpath.distance`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FRAME_WINDOW", "MIN_EDGE", "MagnitudeError", "frame_exponent", "to_frame"]

#: Coordinates whose largest magnitude lies in [2^-FRAME_WINDOW, 2^FRAME_WINDOW] are certified as given.
#: There every predicate's highest power of a length (the fourth: |a|²|b|² of two edges, the
#: segment-distance determinant, the mesh face normal's square) stays far from overflow (about 1e122 at
#: most) and, for edges down to the default merge tolerance, from underflow.
FRAME_WINDOW = 100
#: Edges shorter than this (input units) are refused: rounding near the subnormal range, absolute and
#: not relative, would exceed the bounds' rounding allowance (``bounds.SAFETY`` of the edge).
MIN_EDGE = 2.0 ** -1000


class MagnitudeError(ValueError):
    """Waypoints that cannot be certified in double precision; ``index``: the offending waypoint."""

    def __init__(self, message: str, index: int):
        super().__init__(message)
        self.index = int(index)


def frame_exponent(points: np.ndarray) -> int:
    """The power of two ``k`` by which the points are certified: 0 when their largest magnitude is within
    the window, else the even ``k`` that brings it into [½, 2).

    Outside the window every predicate runs on ``points · 2^k``. Scaling by a power of two is exact (no
    digit changes, unlike a translation) and even ``k`` keeps ``√`` exact too, so each sum, product,
    quotient and square root — hence each comparison of the certifier, all homogeneous in the lengths —
    is the one of the input, scaled: the proof in that frame is a proof of the input's curve, and no
    predicate overflows (coordinates up to 1e150) or loses digits to subnormal numbers (down to any
    magnitude). Lengths found there are scaled back by ``2^−k``, exactly, into the input's units.
    """
    P = np.asarray(points, dtype=float)
    M = max(float(P.max()), -float(P.min())) if P.size else 0.0     # no |P| temporary: 10⁷ points
    if not (np.isfinite(M) and M > 0) or 2.0 ** -FRAME_WINDOW <= M <= 2.0 ** FRAME_WINDOW:
        return 0
    _, e = np.frexp(M)                              # M in [2^(e−1), 2^e)
    return -(e - (e % 2))                           # even: M · 2^k in [½, 2)


def to_frame(points: np.ndarray, k: int) -> np.ndarray:
    """``points · 2^k``, refusing (:class:`MagnitudeError`) points that this would change: scaled down,
    a coordinate about 10^−300 times smaller than the largest would become subnormal and lose digits."""
    P = np.asarray(points, dtype=float)
    Q = np.ldexp(P, k)
    if k < 0:
        lost = np.ldexp(Q, -k) != P
        if lost.any():
            row, col = map(int, np.argwhere(lost)[0])
            raise MagnitudeError(f"coordinate {col + 1} of waypoint {row}, {P[row, col]:g}, is too small "
                                 f"beside the largest magnitude {float(np.abs(P).max()):g} to be certified "
                                 "in double precision (its digits are below the range of the scaled frame)",
                                 row)
    return Q
