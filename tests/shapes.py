"""Paths with known answers for the certification tests (2D unless named 3D)."""

from __future__ import annotations

import numpy as np


def clean_contour(n: int = 120) -> np.ndarray:
    """A smooth closed cam-like contour, evenly sampled: certified as given."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([30 * np.cos(t) + 4 * np.cos(3 * t), 20 * np.sin(t)])


def helix_ramp(n: int = 300) -> np.ndarray:
    """3D helical ramp, radius 20, 4 per turn, 4 turns: certified as given."""
    t = np.linspace(0, 8 * np.pi, n)
    return np.column_stack([20 * np.cos(t), 20 * np.sin(t), t / (2 * np.pi) * 4])


def hairpin(deg: float = 30.0, n: int = 10) -> tuple[np.ndarray, int]:
    """Two straight arms of n points each meeting at a corner of ``deg`` degrees; returns (points, corner)."""
    a = np.radians(deg)
    arm = np.linspace(0, 50, n + 1)[1:]
    out = np.column_stack([arm[::-1], np.zeros(n)])
    back = np.column_stack([arm * np.cos(a), arm * np.sin(a)])
    return np.vstack([out, [[0.0, 0.0]], back]), n


def tight_spiral(turns: int = 5, n: int = 40, pitch: float = 0.5) -> np.ndarray:
    """An Archimedean spiral with few points per turn: boxes of adjacent turns overlap, no sharp corner."""
    t = np.linspace(0, 2 * np.pi * turns, n)
    r = 5 + pitch * t / (2 * np.pi)
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def figure_eight(n: int = 42) -> np.ndarray:
    """A closed lemniscate: the polygon crosses itself."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False) + 0.05
    return np.column_stack([np.sin(t), np.sin(t) * np.cos(t)])


def write_csv(path, points) -> None:
    cols = "x,y,z"[: 2 * points.shape[1] - 1]
    np.savetxt(path, points, delimiter=",", header=cols, comments="", fmt="%.12g")


def smooth_random_path(n: int, seed: int, turn: float = 1.3, ratio: float = 5.0) -> np.ndarray:
    """A 2D walk that turns by up to ``turn`` radians a step, edge lengths varying by ``ratio``
    (log-uniform): curvy, sometimes crossing itself."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.uniform(-turn, turn, n - 1))
    lengths = np.exp(rng.uniform(0, np.log(ratio), n - 1))
    steps = np.column_stack([np.cos(heading), np.sin(heading)]) * lengths[:, None]
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])
