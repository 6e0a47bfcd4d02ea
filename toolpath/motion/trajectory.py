"""Timed trajectories from a feed profile (issue 22, part 6): rows ``t, x, y[, z], vx, vy[, vz], ax, ay[,
az]`` at a fixed rate, for robots that take a trajectory rather than a G-code program (roadmap
smoothing).

The rows are the profile's own motion (:meth:`toolpath.motion.feed.Profile.evaluate`): positions on the
certified curve, velocities and accelerations differentiated exactly from it (no finite differences), so
they are within the limits the profile was planned for everywhere, and so are any finite differences of
the positions (a difference quotient is a mean of the derivative it approximates).
"""

from __future__ import annotations

import numpy as np

__all__ = ["column_names", "MAX_ROWS", "sample_times", "trajectory"]

#: Refuse to make more rows than this (a mistyped rate).
MAX_ROWS = 50_000_000


def sample_times(duration: float, rate: float) -> np.ndarray:
    """0, 1/rate, 2/rate, … up to ``duration``, and ``duration`` itself (both ends included; a last
    sample closer than 1e-9 of a period to the end is moved onto it)."""
    rate = float(rate)
    if not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f"the rate must be a positive number of samples per second, got {rate:g}")
    count = np.floor(float(duration) * rate * (1 + 1e-12)) + 1     # a float: 1e308 Hz overflows to inf
    if not count <= MAX_ROWS:
        rows = int(count) if np.isfinite(count) else "endless"
        raise ValueError(f"a rate of {rate:g} Hz over {duration:g} s gives {rows} rows, more than "
                         f"{MAX_ROWS}")
    n = int(count)
    t = np.arange(n) / rate
    t = t[t <= duration]
    if duration - t[-1] > 1e-9 / rate:
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


def trajectory(profile, rate: float) -> np.ndarray:
    """Rows ``t, x.., vx.., ax..`` (shape (n, 1 + 3d)) of ``profile`` at ``rate`` Hz, both ends included.

    Examples
    --------
    >>> import numpy as np
    >>> from toolpath import Curve
    >>> from toolpath.motion.feed import feed_profile
    >>> p = feed_profile(Curve(np.array([[0.0, 0.0], [10.0, 0.0]])), feed=5, vmax=[10, 10], amax=[10, 10])
    >>> trajectory(p, 2)[:, 0].round(9).tolist()     # the last time is the profile's float duration
    [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    """
    t = sample_times(profile.duration, rate)
    pos, vel, acc = profile.evaluate(t)
    return np.column_stack([t, pos, vel, acc])


def column_names(dim: int) -> list[str]:
    axes = list("xyz")[:dim]
    return ["t"] + axes + [f"v{a}" for a in axes] + [f"a{a}" for a in axes]
