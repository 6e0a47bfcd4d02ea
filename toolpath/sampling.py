"""Sampling a path by step, count or chord tolerance (paper §7.2): the samplers and :class:`Sampling`.

* :func:`sample_step`, :func:`step_polyline`: arc lengths 0, S, 2S, … from every piece's start.
* :func:`sample_count`: N points at equal arc-length spacing.
* chord tolerance: :func:`toolpath.chords.tolerance_polyline`.
* :func:`sample_path`: a whole path (a Curve, a :class:`~toolpath.path.Path`, or a list of Curves) by one
  of the three, as the CLI samples it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from toolpath.arclength import ArcLength
from toolpath.arcseries import _EPS, _two_product
from toolpath.chords import _endpoint, rounding_floor, tolerance_polyline
from toolpath.curve import Curve
from toolpath.path import Path
from toolpath.sizes import _check_size, sample_limit, size_refusal

__all__ = ["DEFAULT_TOLERANCE", "Sampling", "default_tolerance", "sample_count", "sample_path", "sample_step",
           "step_polyline"]


@dataclass
class Sampling:
    """What a sampler produced: the polyline ``points`` with all pieces joined, ``bounds`` (start, stop)
    of every piece in it (a piece's last point may be the next one's first: the shared corner),
    ``closed`` per piece, and figures for the report (keys ``length``, ``samples``)."""

    points: np.ndarray = field(repr=False)      # a short repr: the figures, not every point
    bounds: np.ndarray = field(repr=False)
    closed: np.ndarray = field(repr=False)
    length: float
    mode: str = ""
    last_step: float | None = None            # --step: the final, shorter step of the last piece
    last_steps: list = field(default_factory=list, repr=False)
    vertex_optimum: float | None = None        # --tolerance: ∫√(κ/(8E)) ds, the asymptotic optimum
    tolerance: float | None = None

    @property
    def samples(self) -> int:
        """Points of the polyline: a corner shared by two pieces once (what CSV writes)."""
        return len(self.points)

    def written(self, fmt: str = "csv") -> int:
        """Points a writer of ``fmt`` writes: CSV writes the pieces as one polyline (:attr:`samples`); JSON
        and SVG write every piece as its own list, so a corner shared by two pieces is in both."""
        return self.samples if fmt == "csv" else int((self.bounds[:, 1] - self.bounds[:, 0]).sum())

    @property
    def pieces(self) -> list:
        """``[(points, closed), …]`` per piece (views), the writers' input."""
        return [(self.points[a:b], bool(c)) for (a, b), c in zip(self.bounds, self.closed)]


def _shared_bounds(starts: np.ndarray, n: int) -> np.ndarray:
    """(start, stop) of pieces that begin at ``starts`` and end on the next one's first point."""
    stops = np.concatenate([starts[1:] + 1, [n]])
    return np.column_stack([starts, stops])



def step_polyline(curve: Curve, step: float, arc: ArcLength | None = None):
    """Every piece of ``curve`` sampled at arc lengths 0, S, 2S, … from its own start (its corner is an
    exact stop), then its endpoint: returns ``(points, starts, last_steps)`` with the pieces joined
    (piece k is ``points[starts[k]:starts[k + 1] + 1]``, its corner shared) and each piece's final step.

    The last step (from the last multiple of S to the end) is in (0, S]; when the length is a multiple of
    S to within max(1e-12·S, 8ε·length) the last multiple *is* the endpoint.
    """
    if not (step > 0 and np.isfinite(step)):
        raise ValueError(f"step must be a positive finite number, got {step}")
    problem = size_refusal(curve.points, curve.closed, step=step)    # at once, from the waypoints
    if problem:
        raise ValueError(problem)
    arc = arc or ArcLength(curve)
    off = curve.piece_offsets
    m = curve.n_segments
    limit = sample_limit(curve.dim)
    # The samples' points, evaluated window by window into one buffer (while the window is at hand: a
    # Path keeps the curve of one window only), sized from the samples per segment so far, with a row
    # to spare for the endpoint: no chunks to join (fresh memory costs more here than the arithmetic).
    pts, n = np.empty((1, curve.dim)), 0
    for sg, t in arc.step_windows(step):
        need = n + len(sg) + 1
        if need > len(pts):
            reached = int(sg[-1]) + 1
            rows = need if reached == m else max(need, min(int(need * 1.02 * m / reached) + 16, limit + 1))
            pts = _grown(pts, n, rows)
        curve.segment_eval(sg, t, out=pts[n:n + len(sg)])
        n += len(sg)
    count, rem = arc.step_counts, arc.step_rems          # per piece: multiples placed, distance to the end
    last = np.maximum(count - 1, 0)
    on_end = (rem <= np.maximum(1e-12 * step, 8 * _EPS * (last * step + rem))) & (last > 0)
    rem = rem + step * on_end
    # Samples come piece by piece with j = 0, 1, … (step_windows): piece k holds [first, first + count).
    # A last multiple that is the piece's end itself is dropped (the next piece's start, or the
    # endpoint, takes its place): the rows after it move up, run by run.
    starts = count.cumsum() - count
    drop = []
    if on_end.any():
        drop = (starts + last)[on_end].tolist()
        for k, (a, b) in enumerate(zip(drop, drop[1:] + [n])):
            pts[a - k:b - k - 1] = pts[a + 1:b]
        starts -= on_end.cumsum() - on_end
    pts = pts[:n + 1 - len(drop)]                            # (the buffer may hold a few rows more)
    pts[starts] = curve.points[off[:-1]]                     # corners and the start exactly
    pts[-1] = _endpoint(curve)
    return pts, starts, rem


def _grown(pts: np.ndarray, n: int, rows: int) -> np.ndarray:
    """A buffer of ``rows`` rows holding the first ``n`` of ``pts``."""
    out = np.empty((rows, pts.shape[1]))
    out[:n] = pts[:n]
    return out


def sample_step(curve: Curve, step: float, arc: ArcLength | None = None) -> tuple[np.ndarray, float]:
    """Points at arc lengths 0, S, 2S, … from the start, then the endpoint: returns (points, last step)
    (see :func:`step_polyline`; a curve with breaks restarts the spacing at every corner)."""
    pts, _, rem = step_polyline(curve, step, arc)
    return pts, float(rem[-1])


def sample_count(curve: Curve, n: int, arc: ArcLength | None = None) -> np.ndarray:
    """``n ≥ 2`` points at equal arc-length spacing, both ends included."""
    if n < 2:
        raise ValueError("count must be at least 2")
    _check_size(float(n), curve.dim, f"a count of {n}")
    arc = arc or ArcLength(curve)
    step = arc.total / (n - 1)
    pts = arc.multiples(step, n)
    pts[0], pts[-1] = curve.points[0], _endpoint(curve)
    return pts


#: Default chord tolerance of polyline output, relative to the waypoints' bounding-box diagonal.
DEFAULT_TOLERANCE = 1e-3


def default_tolerance(curves) -> float:
    """``DEFAULT_TOLERANCE`` × the diagonal of the bounding box of all waypoints of all pieces, or the
    :func:`rounding_floor` of the coordinates where that is larger (small features far from the origin:
    below it no chord can be certified)."""
    P = np.concatenate([c.points for c in curves])
    diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    return max(DEFAULT_TOLERANCE * diag, rounding_floor(P))


def sample_path(curves, *, step: float | None = None, count: int | None = None,
                tolerance: float | None = None) -> Sampling:
    """Sample a path — a Curve or :class:`~toolpath.path.Path` whose breaks split it into pieces
    meeting at corners, or a list of Curves each ending where the next begins — by one of the three
    modes (all three stream a Path window by window; ``tolerance`` of at most ``_BIG_PATH`` segments
    builds its curve, which is small).

    * ``step``: every piece from its own start (its corner is an exact stop, so it is a sample) at
      spacing S, its endpoint included; ``last_steps`` holds each piece's final, shorter step.
    * ``count``: N points at equal spacing over the *whole* path by arc length, both ends included
      (a corner is a sample only if it falls on the spacing).
    * ``tolerance`` (the default, :func:`default_tolerance`, when none is given): every piece by
      :func:`sample_tolerance`; ``vertex_optimum`` sums the pieces' optima.
    """
    given = [x is not None for x in (step, count, tolerance)]
    if sum(given) > 1:
        raise ValueError("step, count and tolerance exclude each other")
    curves = [curves] if isinstance(curves, (Curve, Path)) else list(curves)
    arcs = [ArcLength(c) for c in curves]
    if step is not None:
        parts = [step_polyline(c, step, a) for c, a in zip(curves, arcs)]
        rems = np.concatenate([r for _, _, r in parts])
        result = _joined(curves, [(p, b) for p, b, _ in parts], shared=True)
        return Sampling(*result, float(sum(a.total for a in arcs)), "step", float(rems[-1]), rems.tolist())
    if count is not None:                   # refused before the lengths pass
        if count < 2:
            raise ValueError("count must be at least 2")
        _check_size(float(count), curves[0].dim, f"a count of {count}")
    length = float(sum(a.total for a in arcs))
    if count is not None:
        spacing = length / (count - 1)
        first = np.concatenate([[0.0], np.cumsum([a.total for a in arcs])])
        k = np.arange(count, dtype=float)
        which = np.clip(np.searchsorted(first, k * spacing, side="right") - 1, 0, len(curves) - 1)
        which[-1] = len(curves) - 1
        parts = []
        for i, (c, a) in enumerate(zip(curves, arcs)):
            kk = k[which == i]
            if len(curves) == 1:
                hi, lo = _two_product(kk, spacing)
            else:
                hi, lo = kk * spacing - first[i], np.zeros(len(kk))
            seg, t = a.locate(hi, lo)
            pts = c.segment_eval(seg, t)
            off = c.piece_offsets
            starts = np.searchsorted(seg, off[:-1], side="left")   # samples of a piece lie on its segments
            parts.append((pts, starts))
        pts, bounds, closed = _joined(curves, parts, shared=False)
        if len(pts):
            pts[0], pts[-1] = curves[0].points[0], _endpoint(curves[-1])
        return Sampling(pts, bounds, closed, length, "count")
    tol = default_tolerance(curves) if tolerance is None else tolerance
    parts, optimum = [], 0.0
    for c in curves:
        pts, u, opt = tolerance_polyline(c, tol)
        parts.append((pts, np.searchsorted(u, c.piece_offsets[:-1])))
        optimum += opt
    result = _joined(curves, parts, shared=True)
    return Sampling(*result, length, "tolerance", vertex_optimum=optimum, tolerance=tol)


def _joined(curves, parts, shared: bool):
    """One polyline from per-curve ``(points, piece starts)``: (points, bounds, closed per piece).

    ``shared``: a piece ends on the next piece's first point (step and tolerance modes); otherwise the
    pieces' samples follow each other (count mode). A curve's first point that repeats the previous
    curve's last one is written once."""
    pts, bounds, closed, n = [], [], [], 0
    for c, (p, starts) in zip(curves, parts):
        skip = 1 if pts and len(p) and len(pts[-1]) and np.array_equal(p[0], pts[-1][-1]) else 0
        b = _shared_bounds(starts, len(p)) if shared else \
            np.column_stack([starts, np.concatenate([starts[1:], [len(p)]])])
        b = b + (n - skip)
        pts.append(p[skip:])
        bounds.append(b)
        closed.append(np.full(len(b), c.closed and not len(c.breaks)))
        n += len(p) - skip
    cat = np.concatenate
    return (cat(pts) if pts else np.zeros((0, 2)), cat(bounds).astype(np.intp), cat(closed))
