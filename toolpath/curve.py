"""Catmull-Rom curves of any α in [0, 1], held in cubic Bézier form (paper §2–3).

Paper: Yuksel, Schaefer & Keyser, *Parameterization and applications of Catmull-Rom curves*
(``shared/seed/000_a32e442f64b085d3.txt``).

A :class:`Curve` is one *piece*: a chain of segments through distinct consecutive waypoints, open or
closed. Every segment is a genuine four-point Catmull-Rom segment: an open piece gets phantom points by
reflection, ``P₋₁ = 2P₀ − P₁`` and ``Pₙ = 2Pₙ₋₁ − Pₙ₋₂``, so the theorems of the paper apply to the end
segments too; a closed piece wraps around.
"""

from __future__ import annotations

import functools
import numbers

import numpy as np

__all__ = ["Curve", "MAX_COORDINATE", "Pieces", "check_coordinates", "edge_lengths", "join_pieces"]

#: Coordinates beyond this magnitude are refused: squared lengths of edges must not overflow.
MAX_COORDINATE = 1e150


#: Below this length a row's squares may be subnormal (fewer digits) or 0: such rows are recomputed scaled.
_TINY_LENGTH = 2.0 ** -450


def edge_lengths(vectors: np.ndarray) -> np.ndarray:
    """Euclidean lengths of the rows of ``vectors`` (shape ``(m, d)``).

    Rows so short that their squares underflow (below about 1e-135) are scaled by a power of two first,
    which is exact: a waypoint 1e-200 from the next is that far, not coincident. Coordinates are at
    most 1e150 (:data:`MAX_COORDINATE`), so the squares of the others never overflow."""
    out = np.sqrt(np.einsum("ij,ij->i", vectors, vectors))
    if len(out) and out.min() < _TINY_LENGTH:
        rows = np.flatnonzero(out < _TINY_LENGTH)
        v = np.asarray(vectors, dtype=float)[rows]
        big = np.abs(v).max(axis=1)
        _, e = np.frexp(np.where(big > 0, big, 1.0))
        w = np.ldexp(v, -e[:, None])                              # largest component in [½, 1)
        out[rows] = np.ldexp(np.sqrt(np.einsum("ij,ij->i", w, w)), e)
    return out


def _combine(E: np.ndarray, own: np.ndarray, other: np.ndarray, outer: np.ndarray, shift: int):
    """(own·Eᵢ + other·Eᵢ₋ₛₕᵢfₜ) / 3 per row, with ``outer`` as the neighbour beyond the end, in place."""
    out = E * own[:, None]
    if shift == 1:
        out[1:] += other[1:, None] * E[:-1]
        out[0] += other[0] * outer
    else:
        out[:-1] += other[:-1, None] * E[1:]
        out[-1] += other[-1] * outer
    out /= 3.0
    return out


class Pieces:
    """Pieces of a path with ``breaks`` (interior vertices where pieces meet) and ``n_segments``."""

    @property
    def piece_offsets(self) -> np.ndarray:
        """First segment of every piece and the segment count at the end: ``[0, b₁, …, m]``."""
        return np.concatenate([[0], self.breaks, [self.n_segments]]).astype(np.intp)

    @property
    def n_pieces(self) -> int:
        return len(self.breaks) + 1

    def __repr__(self) -> str:
        """One line, however many points (a notebook prints it)."""
        pieces = f", pieces={self.n_pieces}" if len(self.breaks) else ""
        return (f"{type(self).__name__}(segments={self.n_segments}, dim={self.dim}, alpha={self.alpha:g}, "
                f"closed={self.closed}{pieces})")


def check_coordinates(P: np.ndarray) -> None:
    """A ValueError unless ``P`` is an (n, d) array of finite numbers within ±:data:`MAX_COORDINATE`.
    (The certifier checks its input with it before scaling it to a power-of-two frame, which would
    hide the magnitude from the curve's own check.)"""
    if P.ndim != 2 or P.shape[1] < 1:
        raise ValueError(f"points must have shape (n, d), got {P.shape}")
    if len(P) and (not np.isfinite(P).all() or np.abs(P).max() > MAX_COORDINATE):
        raise ValueError(f"coordinates must be finite and within ±{MAX_COORDINATE:g}")


class Curve(Pieces):
    """A Catmull-Rom piece through ``points`` (shape ``(n, d)``) with parameter exponent ``alpha``.

    Knots (Eq. 1): ``s₀ = 0``, ``sᵢ₊₁ = sᵢ + |Pᵢ₊₁ − Pᵢ|^α``; α = 0 is uniform, ½ centripetal, 1 chordal.

    Bézier form (Eq. 2): for the segment from ``P₁`` to ``P₂`` with neighbours ``P₀`` and ``P₃`` and
    knot spans ``aⱼ = dⱼ^α`` (``dⱼ = |Pⱼ − Pⱼ₋₁|``)::

        B₀ = P₁
        B₁ = (a₁² P₂ − a₂² P₀ + (2a₁² + 3a₁a₂ + a₂²) P₁) / (3a₁(a₁ + a₂))
        B₂ = (a₃² P₁ − a₂² P₃ + (2a₃² + 3a₃a₂ + a₂²) P₂) / (3a₃(a₃ + a₂))
        B₃ = P₂

    Subtracting ``P₁`` (resp. ``P₂``) gives the form computed here, which involves only edge vectors and
    ratios of spans, so it loses no digits far from the origin and cannot overflow on squares::

        B₁ − B₀ = (w E + (1 − w)²/w E₋) / 3,  w = a₁/(a₁ + a₂)
        B₃ − B₂ = (u E + (1 − u)²/u E₊) / 3,  u = a₃/(a₃ + a₂)

    with ``E = P₂ − P₁``, ``E₋ = P₁ − P₀``, ``E₊ = P₃ − P₂``. All segments are computed at once.

    Segment ``i`` runs from waypoint ``i`` to waypoint ``i + 1`` (``0`` after the last one when
    closed); its local parameter ``t`` in [0, 1] maps to knots ``sᵢ + t·aᵢ``.

    Examples
    --------
    >>> import numpy as np
    >>> c = Curve(np.array([[0, 0], [1, 0], [1.2, 0.4], [3, 2]]), alpha=0.5)
    >>> c.n_segments, c.bezier.shape
    (3, (3, 4, 2))
    >>> c(np.array([0.0, 3.0])).tolist()           # the curve interpolates the waypoints
    [[0.0, 0.0], [3.0, 2.0]]
    >>> c
    Curve(segments=3, dim=2, alpha=0.5, closed=False)
    """

    def __init__(self, points, alpha: float = 0.5, closed: bool = False, lead=None, trail=None,
                 spans=None, breaks=None):
        """``lead``/``trail``: the real waypoints just before the first and after the last point, for a
        curve that is a window of a longer open path; without them the ends use phantom points.
        ``spans`` (positive, one per edge) replaces the knot spans dᵢ^α of Eq. 1: timed keyframes
        (tᵢ, xᵢ) mix units, so their spans are |tᵢ₊₁ − tᵢ|^α (§7.1, :mod:`toolpath.keyframes`).
        ``breaks`` (interior vertex indices of an open curve): the path is split there into *pieces*
        that meet at exact-stop corners; each side of a break uses the phantom point of a piece end,
        so the segments are exactly those of separate pieces (:meth:`pieces`), computed all at once."""
        try:
            P = np.array(points, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("points must be an (n, d) array of numbers") from None
        check_coordinates(P)
        if isinstance(alpha, (bool, str)) or not isinstance(alpha, numbers.Real):
            raise ValueError(f"alpha must be a number, got {alpha!r}")
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha must lie in [0, 1], got {alpha}")
        n = len(P)
        if n < (3 if closed else 2):
            raise ValueError(f"a {'closed' if closed else 'open'} curve needs at least "
                             f"{3 if closed else 2} distinct waypoints, got {n}")
        E = np.diff(P, axis=0)
        if closed:
            E = np.vstack([E, P[:1] - P[-1:]])
        lengths = edge_lengths(E)
        zero = np.flatnonzero(lengths == 0)
        if len(zero):
            i = int(zero[0])
            raise ValueError(f"waypoints {i} and {(i + 1) % n} coincide (zero-length edge); "
                             "merge duplicates before building a curve")
        self.points = P
        self.alpha = float(alpha)
        self.closed = bool(closed)
        self.breaks = np.unique(np.asarray([] if breaks is None else breaks, dtype=np.intp))
        if len(self.breaks) and (closed or self.breaks[0] < 1 or self.breaks[-1] > n - 2):
            raise ValueError("breaks must be interior vertices (1..n-2) of an open curve")
        self.edges = E
        self.edge_lengths = lengths
        self._lead_edge = self._outer_edge(P[0] - np.asarray(lead, float), "lead") if lead is not None else None
        self._trail_edge = (self._outer_edge(np.asarray(trail, float) - P[-1], "trail")
                            if trail is not None else None)
        self.spans = lengths ** self.alpha           # Eq. 1: a_i = d_i^α (1 for α = 0)
        if spans is not None:
            if lead is not None or trail is not None:
                raise ValueError("spans cannot be combined with lead/trail")
            self.spans = np.array(spans, dtype=float)
            if self.spans.shape != lengths.shape or not (np.isfinite(self.spans).all()
                                                         and (self.spans > 0).all()):
                raise ValueError(f"spans must be {len(lengths)} positive finite numbers")
        self.knots = np.concatenate([[0.0], np.cumsum(self.spans)])
        self.bezier = self._bezier()
        if not np.isfinite(self.bezier).all():
            raise ValueError("the Bézier form is not finite: edge lengths differ beyond the range of "
                             "double precision")

    @functools.cached_property
    def _coef(self) -> np.ndarray:
        """Power-basis coefficients (4, m, d): c0 + c1 t + c2 t² + c3 t³, built from the control-point
        differences so that no large absolute coordinate enters a difference. Computed on first use:
        certification needs only the Bézier points."""
        D0, D2 = self._d0, self._d2
        D1 = self.edges - D0 - D2
        coef = np.empty((4,) + D0.shape)
        coef[0] = self.bezier[:, 0]
        np.multiply(D0, 3.0, out=coef[1])
        np.subtract(D1, D0, out=coef[2])
        coef[2] *= 3.0
        np.subtract(D2, D1, out=coef[3])
        coef[3] -= D1
        coef[3] += D0
        return coef

    # --- construction -------------------------------------------------------------------------
    def _outer_edge(self, edge: np.ndarray, name: str) -> np.ndarray:
        if self.closed or edge.shape != (self.points.shape[1],) or not np.any(edge):
            raise ValueError(f"{name} must be a point of the same dimension, distinct from the end, "
                             "on an open curve")
        return edge

    def _outer_edges(self):
        """The edge before the first segment and after the last: wrap-around when closed, the real
        neighbours of a window (lead/trail), else the reflected phantoms P₀ − P₋₁ = P₁ − P₀ (and the same
        at the end), which repeat the first (last) edge."""
        E = self.edges
        if self.closed:
            return E[-1], E[0]
        head = E[0] if self._lead_edge is None else self._lead_edge
        tail = E[-1] if self._trail_edge is None else self._trail_edge
        return head, tail

    def neighbour_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """For every segment the edge before it and the edge after it (see :meth:`_outer_edges`)."""
        head, tail = self._outer_edges()
        E = self.edges
        prev, nxt = np.concatenate([head[None], E[:-1]]), np.concatenate([E[1:], tail[None]])
        v = self.breaks                  # a piece end: the reflected phantom repeats the segment's own edge
        prev[v], nxt[v - 1] = E[v], E[v - 1]
        return prev, nxt

    def _bezier(self) -> np.ndarray:
        """Eq. 2 for all segments at once, in the span-ratio form of the class docstring."""
        E, a = self.edges, self.spans
        head, tail = self._outer_edges()
        if self._lead_edge is None and self._trail_edge is None or self.closed:
            a_head, a_tail = (a[-1], a[0]) if self.closed else (a[0], a[-1])
        else:
            # The same array power as the spans of the whole path: a scalar's ``x ** α`` is libm's pow,
            # the array's at α = ½ is sqrt, and the two differ by an ulp on some lengths (a window's
            # segment would then not be the whole curve's).
            outer = edge_lengths(np.stack([head, tail])) ** self.alpha
            a_head = a[0] if self._lead_edge is None else outer[0]
            a_tail = a[-1] if self._trail_edge is None else outer[1]
        a_prev = np.concatenate([[a_head], a[:-1]])
        a_next = np.concatenate([a[1:], [a_tail]])
        v = self.breaks
        a_prev[v], a_next[v - 1] = a[v], a[v - 1]      # piece ends: phantom spans repeat the own span
        w = a_prev / (a_prev + a)                      # w = a₁/(a₁ + a₂)
        u = a_next / (a_next + a)                      # u = a₃/(a₃ + a₂)
        D0 = _combine(E, w, (1 - w) ** 2 / w, head, shift=1)   # B₁ − B₀ = (w E + (1−w)²/w E₋)/3
        D2 = _combine(E, u, (1 - u) ** 2 / u, tail, shift=-1)  # B₃ − B₂ = (u E + (1−u)²/u E₊)/3
        # At a break E₋ (E₊) is the phantom edge, E itself, and w = u = ½: B₁ − B₀ = E/3 (B₃ − B₂ = E/3).
        D0[v] = E[v] / 3.0
        D2[v - 1] = E[v - 1] / 3.0
        self._d0, self._d2 = D0, D2
        m = len(E)
        B = np.empty((m, 4, self.dim))
        B[:, 0] = self.points[:m]
        B[:, 3] = np.roll(self.points, -1, axis=0)[:m] if self.closed else self.points[1:]
        np.add(B[:, 0], D0, out=B[:, 1])
        np.subtract(B[:, 3], D2, out=B[:, 2])
        return B

    # --- shape --------------------------------------------------------------------------------
    @property
    def n_segments(self) -> int:
        return len(self.edges)

    def pieces(self) -> list["Curve"]:
        """The pieces between breaks as Curves of their own: views of this curve's arrays (nothing is
        recomputed; each equals ``Curve(points[b:e + 1], alpha)``)."""
        if not len(self.breaks):
            return [self]
        out = []
        off = self.piece_offsets
        coef = self.__dict__.get("_coef")
        for s, e in zip(off[:-1], off[1:]):
            c = object.__new__(Curve)
            c.points, c.alpha, c.closed = self.points[s:e + 1], self.alpha, False
            c.breaks = self.breaks[:0]
            c.edges, c.edge_lengths, c.spans = self.edges[s:e], self.edge_lengths[s:e], self.spans[s:e]
            c._lead_edge = c._trail_edge = None
            c.knots = self.knots[s:e + 1] - self.knots[s]
            c.bezier, c._d0, c._d2 = self.bezier[s:e], self._d0[s:e], self._d2[s:e]
            if coef is not None:
                c._coef = coef[:, s:e]
            out.append(c)
        return out

    @property
    def dim(self) -> int:
        return self.points.shape[1]

    # --- evaluation ---------------------------------------------------------------------------
    def segment_eval(self, seg, t, order: int = 0, out: np.ndarray | None = None) -> np.ndarray:
        """Point (order 0) or derivative d^k/dt^k (order 1, 2, 3) of segment ``seg`` at local ``t``.

        ``seg`` (integers) and ``t`` broadcast against each other; the result has shape
        ``broadcast + (d,)``. Derivatives are with respect to the local parameter; divide by
        ``spans[seg]**order`` for derivatives in the knot parameter ``s``. Given ``out`` (that shape),
        the result is written there and ``out`` returned.
        """
        seg = np.asarray(seg, dtype=np.intp)
        t = np.asarray(t, dtype=float)
        seg, t = np.broadcast_arrays(seg, t)
        t = t[..., None]
        C = self._coef
        try:
            return self._segment_eval(C, seg, t, order, out)
        except IndexError:                   # numpy's words for a segment index out of range
            n = self.n_segments
            bad = seg[(seg < -n) | (seg >= n)]
            raise ValueError(f"seg must lie in 0..{n - 1} (the segments of the curve), "
                             f"got {int(bad.flat[0]) if bad.size else seg}") from None

    def _segment_eval(self, C, seg, t, order, out):
        if order == 0:
            # Horner in place, one coefficient gathered at a time: two arrays of the size of the
            # result live at once, not six (fresh memory costs more here than the arithmetic).
            out = np.multiply(C[3][seg], t, out=out)
            out += C[2][seg]
            out *= t
            out += C[1][seg]
            out *= t
            out += C[0][seg]
            return out
        c1, c2, c3 = (C[k][seg] for k in (1, 2, 3))
        if order == 1:
            r = (3 * c3 * t + 2 * c2) * t + c1
        elif order == 2:
            r = 6 * c3 * t + 2 * c2
        elif order == 3:
            r = np.broadcast_to(6 * c3, t.shape[:-1] + (self.dim,)).copy()
        else:
            raise ValueError("order must be 0, 1, 2 or 3")
        if out is None:
            return r
        out[...] = r
        return out

    def coef(self, start: int, stop: int) -> np.ndarray:
        """Power-basis coefficients (4, stop − start, d) of segments ``start..stop−1``."""
        return self._coef[:, start:stop]

    def split_parameter(self, u) -> tuple[np.ndarray, np.ndarray]:
        """Global parameter ``u`` in [0, n_segments] → (segment index, local t in [0, 1])."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, float(self.n_segments))
        if not np.isfinite(u).all():
            raise ValueError("u must be finite (a global parameter in [0, n_segments])")
        seg = np.minimum(np.floor(u).astype(np.intp), self.n_segments - 1)
        return seg, u - seg

    def __call__(self, u, order: int = 0) -> np.ndarray:
        """Evaluate at global parameter ``u`` (segment index + local t); derivatives in local t."""
        seg, t = self.split_parameter(u)
        return self.segment_eval(seg, t, order)

    def knot_derivative(self, seg, t, order: int = 1) -> np.ndarray:
        """Derivative with respect to the knot parameter s of Eq. 1 (continuous at joints: C¹)."""
        seg = np.asarray(seg, dtype=np.intp)
        return self.segment_eval(seg, t, order) / (self.spans[seg] ** order)[..., None]

    def sample_parameter(self, count: int) -> np.ndarray:
        """``count`` points at uniform global parameter, both ends included."""
        if count < 2:
            raise ValueError("count must be at least 2")
        return self(np.linspace(0.0, self.n_segments, count))


def join_pieces(pieces) -> Curve | None:
    """One Curve with breaks through open ``pieces`` that each begin where the one before ends (same α):
    the same segments, computed at once. None when they do not join so (closed, other α, a gap)."""
    if not pieces or any(c.closed for c in pieces) or len({c.alpha for c in pieces}) != 1:
        return None
    for prev, nxt in zip(pieces[:-1], pieces[1:]):
        if not np.array_equal(prev.points[-1], nxt.points[0]):
            return None
    if len(pieces) == 1:
        return pieces[0]
    points = np.concatenate([pieces[0].points] + [c.points[1:] for c in pieces[1:]])
    breaks = np.cumsum([c.n_segments for c in pieces[:-1]])
    return Curve(points, pieces[0].alpha, breaks=breaks)

