"""The machine's travel (``--envelope``): a program whose moves would leave it is refused.

The travel is a box, hence convex: straight moves are checked at their printed ends, arcs and G5 curves
at their exact extremes in X and Y as well (:func:`arc_extremes`, :func:`bezier_extremes`).
"""

from __future__ import annotations

import numpy as np

from toolpath.errors import NotCertifiedError
from toolpath.gcode.motion import CCW, CW, SPLINE
from toolpath.gcode.movetext import MoveTable
from toolpath.gcode.settings import GcodeSettings

__all__ = ["arc_extremes", "bezier_extremes", "check_envelope"]


_AXES = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


def arc_extremes(S, E, C, ccw):
    """(k, 4, 3) points and (k, 4) fractions: where each arc S → E about C crosses the angles 0, π/2, π,
    3π/2 (its extremes in X and Y), at the larger of its two radii; the end E (fraction 1) elsewhere.

    The controller runs the radius from |S − C| to |E − C| (LinuxCNC), or the start radius then a step
    (Grbl): every point lies within the larger radius of C, so the point at that radius on the crossing
    direction bounds the coordinate (a sound check; it may exceed the true extreme by the radius
    mismatch, at most 0.0005 mm). Z is linear in the angle: its extremes are the ends.
    """
    a0 = np.arctan2(S[:, 1] - C[:, 1], S[:, 0] - C[:, 0])
    a1 = np.arctan2(E[:, 1] - C[:, 1], E[:, 0] - C[:, 0])
    sign = np.where(ccw, 1.0, -1.0)
    sweep = ((a1 - a0) * sign) % (2 * np.pi)
    sweep = np.where(sweep == 0, 2 * np.pi, sweep)          # as a controller reads equal angles
    rr = np.maximum(np.hypot(*(S[:, :2] - C).T), np.hypot(*(E[:, :2] - C).T))
    theta = ((np.arange(4) * (np.pi / 2))[None] - a0[:, None]) * sign[:, None] % (2 * np.pi)
    inside = theta < sweep[:, None]
    lam = np.where(inside, theta / sweep[:, None], 1.0)
    xy = C[:, None] + rr[:, None, None] * _AXES[None]
    z = S[:, 2:3] + (E[:, 2:3] - S[:, 2:3]) * lam
    pts = np.where(inside[:, :, None], np.concatenate([xy, z[:, :, None]], axis=2), E[:, None])
    return pts, lam


def bezier_extremes(B):
    """(k, 4, 2) points and (k, 4) parameters: the cubic Béziers ``B`` (k, 4, 2) where dX/du or dY/du
    vanish inside (0, 1) (the roots of the derivative's quadratic, two per axis); the end elsewhere."""
    d0, d1, d2 = B[:, 1] - B[:, 0], B[:, 2] - B[:, 1], B[:, 3] - B[:, 2]    # B'(u)/3 in Bernstein form
    a, b, c = d0 - 2 * d1 + d2, 2 * (d1 - d0), d0                          # a u² + b u + c, per axis
    disc = b * b - 4 * a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        # q = -(b + sign(b)√disc)/2; roots q/a and c/q (no cancellation); a = 0: the linear root -c/b.
        q = -0.5 * (b + np.where(b >= 0, 1.0, -1.0) * sq)
        r1 = np.where(a != 0, q / a, -c / b)
        r2 = np.where(q != 0, c / q, np.nan)
    roots = np.concatenate([r1, r2], axis=1)                                # (k, 4): x, y, x, y
    ok = np.isfinite(roots) & (roots > 0) & (roots < 1) & np.tile(disc >= 0, 2)
    u = np.where(ok, roots, 1.0)[:, :, None]
    P = ((1 - u) ** 3 * B[:, None, 0] + 3 * (1 - u) ** 2 * u * B[:, None, 1]
         + 3 * (1 - u) * u ** 2 * B[:, None, 2] + u ** 3 * B[:, None, 3])
    return P, u[:, :, 0]


def check_envelope(pieces_table: MoveTable, first_path: int, s: GcodeSettings) -> None:
    """Refuse a program whose moves leave ``s.envelope`` (NotCertifiedError names the first point).

    The travel is a box, hence convex: a straight move stays inside when its ends do, so lines are
    checked at their printed end points only; arcs and G5 curves at their exact extremes in X and Y
    (:func:`arc_extremes`, :func:`bezier_extremes`) besides their ends (Z is linear along an arc and
    constant along a G5).
    """
    if s.envelope is None:
        return
    t = pieces_table
    unit = 10.0 ** -s.decimals
    lo = np.array([b[0] for b in s.envelope], float)
    hi = np.array([b[1] for b in s.envelope], float)
    dims = len(lo)

    def outside(pts):                       # (..., 3) → (...,) bool
        return ((pts[..., :dims] < lo - 1e-12) | (pts[..., :dims] > hi + 1e-12)).any(axis=-1)

    P = t.q.astype(float) * unit
    k = len(t.kind)
    S, E = P[:-1], P[1:]
    # Candidates in program order: rapid to safe Z, plunge, path moves 1..k, final retract.
    start = P[0]
    rapid = np.array([[start[0], start[1], s.safe_z], start])
    bad_move = outside(E)
    first_point = E.copy()
    curved = np.flatnonzero((t.kind == CW) | (t.kind == CCW) | (t.kind == SPLINE))
    if len(curved):
        # Each curved move's extremes, exactly, as up to 4 candidate points (the end stands in for none).
        arc = t.kind[curved] != SPLINE
        pts = np.repeat(E[curved][:, None], 4, axis=1)
        lam = np.ones((len(curved), 4))
        ia = curved[arc]
        if len(ia):
            pts[arc], lam[arc] = arc_extremes(S[ia], E[ia], S[ia, :2] + t.ij[ia] * unit, t.kind[ia] == CCW)
        isp = curved[~arc]
        if len(isp):
            b0, b3 = S[isp, :2], E[isp, :2]
            B = np.stack([b0, b0 + t.ij[isp] * unit, b3 + t.pq[isp] * unit, b3], axis=1)
            pts[~arc, :, :2], lam[~arc] = bezier_extremes(B)
        order = np.argsort(lam, axis=1, kind="stable")      # first candidate along the move first
        pts = np.take_along_axis(pts, order[:, :, None], axis=1)
        out = outside(pts)
        hit = out.any(axis=1)
        bad_move[curved[hit]] = True
        first_point[curved[hit]] = pts[hit, out[hit].argmax(axis=1)]
    retract = np.array([E[-1, 0], E[-1, 1], s.safe_z]) if k else rapid[0]
    if outside(rapid).any():
        p, where = rapid[int(outside(rapid).argmax())], "the start's rapid or plunge"
    elif bad_move.any():
        j = int(bad_move.argmax())
        p, where = first_point[j], f"path move {j + 1} (about program line {first_path + j + 1})"
    elif outside(retract):
        p, where = retract, "the final retract"
    else:
        return
    box = ", ".join(f"{a}∈[{lo[i]:g}, {hi[i]:g}]" for i, a in enumerate("xyz"[:dims]))
    raise NotCertifiedError(f"the program leaves the --envelope ({box}) at X{p[0]:.{s.decimals}f} "
                            f"Y{p[1]:.{s.decimals}f} Z{p[2]:.{s.decimals}f}, on {where}")
