"""A whole path — waypoints, α, closed or open, the breaks of its pieces — held as windows of curves.

A :class:`~toolpath.curve.Curve` of 10⁷ segments holds its Bézier points, edges, spans and power basis:
about 2 GB in 3D. A :class:`Path` keeps only the waypoints and builds the curve one *window* of
segments at a time (``Curve(lead=, trail=)``: the real neighbours at the window's ends, so every segment
is the one the whole curve would have), for the passes that can stream — certification
(:mod:`toolpath.certify`), arc-length sampling (:mod:`toolpath.arclength`) and Bézier output
(:mod:`toolpath.io.bezier`). Consumers that need the curve at once (G-code output, pictures) ask for
:meth:`Path.curve`. A path of at most one window is that one curve, so short paths pay nothing.
"""

from __future__ import annotations

import numpy as np

from toolpath.curve import Curve, Pieces

__all__ = ["KEEP", "Path", "WINDOW"]

#: Segments per window: a window's curve and its temporaries stay within some tens of megabytes.
WINDOW = 1 << 16
#: Window curves kept at once (about 20 MB each in 3D).
KEEP = 2


class Path(Pieces):
    """The path through ``points`` (distinct consecutive waypoints) with ``breaks`` (interior vertices
    of an open path where pieces meet at exact-stop corners), built window by window."""

    def __init__(self, points, alpha: float = 0.5, closed: bool = False, breaks=None,
                 window: int | None = None, check: bool = True):
        """``check=False``: build nothing yet (points known to make a valid curve, e.g. a valid path with
        edge midpoints added); otherwise the first window (or the whole curve) is built at once."""
        self.points = np.asarray(points, dtype=float)
        self.alpha = float(alpha)
        self.closed = bool(closed)
        self.breaks = np.unique(np.asarray([] if breaks is None else breaks, dtype=np.intp))
        self.window = int(WINDOW if window is None else window)
        n = len(self.points)
        self.n_segments = n if self.closed else n - 1
        self._whole = None
        self._cached = {}                                   # window index -> its curve, the last KEEP
        if check and self.n_segments <= self.window:   # one window: build (and check) the curve now
            self._whole = Curve(self.points, self.alpha, self.closed, breaks=self.breaks)
        elif check:
            self.window_curve(0)                # the same errors as a whole build, for the first window

    @property
    def dim(self) -> int:
        return self.points.shape[1]

    @property
    def n_windows(self) -> int:
        return -(-self.n_segments // self.window)

    def curve(self) -> Curve:
        """The whole curve at once (built on first use)."""
        if self._whole is None:
            self._whole = Curve(self.points, self.alpha, self.closed, breaks=self.breaks)
        return self._whole

    def window_curve(self, k: int) -> Curve:
        """The curve of window ``k`` (segments ``k·window`` up to the next window). The last ``KEEP``
        asked for are kept: passes run through the windows in order, one after another (certification,
        then sampling), so the two last of one pass are the first two of the next when a path has two."""
        if self.n_windows == 1:
            return self.curve()
        curve = self._cached.pop(k, None)
        if curve is None:
            while len(self._cached) >= KEEP:                # drop the oldest before building
                del self._cached[next(iter(self._cached))]
            curve = self._build(k * self.window, min(self.n_segments, (k + 1) * self.window))
        self._cached[k] = curve                             # the most recent last
        return curve

    def _build(self, s: int, e: int) -> Curve:
        P, n = self.points, len(self.points)
        idx = np.arange(s, e + 1) % n                       # segment i runs from point i to i + 1
        breaks = self.breaks[(self.breaks > s) & (self.breaks < e)] - s
        at_break = set(self.breaks[(self.breaks == s) | (self.breaks == e)].tolist())
        lead = trail = None
        if (s > 0 or self.closed) and s not in at_break:
            lead = P[(s - 1) % n]
        if (e < self.n_segments or self.closed) and e not in at_break:
            trail = P[(e + 1) % n]
        return Curve(P[idx], self.alpha, False, lead=lead, trail=trail, breaks=breaks)

    def segments_curve(self, segs) -> tuple[Curve, np.ndarray]:
        """One curve that holds the segments ``segs`` (sorted, unique) exactly as the whole path has them,
        for passes that need only a few: every run of them with the real waypoint just before and just
        after (where the path has one), the runs joined by throw-away edges between breaks. Returns the
        curve and the local index of every segment of ``segs`` in it. Raises ValueError where a
        throw-away edge would have zero length (a path through the same point twice): build windows."""
        segs = np.asarray(segs, dtype=np.intp)
        P, n, m = self.points, len(self.points), self.n_segments
        cut = np.flatnonzero(np.diff(segs) > 3) + 1                # runs closer than that are merged
        starts, ends = segs[np.r_[0, cut]], segs[np.r_[cut - 1, len(segs) - 1]] + 1
        lead = (starts > 0) | self.closed                         # a real waypoint before the run
        trail = (ends < m) | self.closed                          # ... and after it
        first = starts - lead                                     # the run's first point
        sizes = ends + trail + 1 - first                          # points per run
        offset = np.cumsum(sizes) - sizes                         # where each run begins in the curve
        idx = np.repeat(first - offset, sizes) + np.arange(int(sizes.sum()))
        joins = offset[1:]                                        # a throw-away edge ends at each
        inner = self.breaks[np.searchsorted(self.breaks, starts[0]):]
        run = np.searchsorted(ends, inner, side="left")           # the run whose range holds a corner
        keep = (run < len(ends)) & (inner >= starts[np.minimum(run, len(ends) - 1)])
        corners = offset[run[keep]] + inner[keep] - first[run[keep]]
        breaks = np.unique(np.concatenate([joins - 1, joins, corners]))
        curve = Curve(P[idx % n], self.alpha, False, breaks=breaks)
        r = np.searchsorted(ends, segs, side="right")             # the run of every segment
        return curve, offset[r] + segs - first[r]

    def windows(self):
        """``(first segment, Curve)`` for every window, in order."""
        for k in range(self.n_windows):
            yield k * self.window, self.window_curve(k)

    # --- the parts of the Curve interface that stream ------------------------------------------------
    def coef(self, start: int, stop: int) -> np.ndarray:
        """Power-basis coefficients (4, stop − start, d) of segments ``start..stop−1``."""
        parts = []
        while start < stop:
            k = start // self.window
            end = min(stop, (k + 1) * self.window)
            parts.append(self.window_curve(k).coef(start - k * self.window, end - k * self.window))
            start = end
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)

    def segment_eval(self, seg, t, order: int = 0, out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`Curve.segment_eval` for segments anywhere on the path (grouped by window)."""
        seg = np.asarray(seg, dtype=np.intp)
        t = np.asarray(t, dtype=float)
        if self.n_windows == 1:
            return self.curve().segment_eval(seg, t, order, out)
        seg, t = np.broadcast_arrays(seg, t)
        if out is None:
            out = np.empty(seg.shape + (self.dim,))
        flat_seg, flat_t, flat_out = seg.ravel(), t.ravel(), out.reshape(-1, self.dim)
        w = flat_seg // self.window
        # In window order (samples along the path) every window's points are one slice: no sorting.
        order_ = None if (w[1:] >= w[:-1]).all() else np.argsort(w, kind="stable")
        cuts = np.searchsorted(w if order_ is None else w[order_], np.arange(self.n_windows + 1))
        for k in np.flatnonzero(np.diff(cuts)):
            sel = slice(cuts[k], cuts[k + 1]) if order_ is None else order_[cuts[k]:cuts[k + 1]]
            flat_out[sel] = self.window_curve(int(k)).segment_eval(flat_seg[sel] - k * self.window,
                                                                   flat_t[sel], order)
        return out
