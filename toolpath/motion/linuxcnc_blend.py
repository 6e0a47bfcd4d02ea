"""How LinuxCNC 2.9 joins two segments under G64: a blend arc, or, where none can be made, a parabolic
blend or a tangent ("kink") joint. Used by :mod:`toolpath.motion.linuxcnc`; the rules are those of
src/emc/tp (tp.c, blendmath.c, tc.c), rewritten here vectorized over all joints.

- :func:`blend_arcs`: the blend arc of blendComputeParameters (between lines; next to G2/G3 arcs as
  blendInit3FromArcArc / LineArc / ArcLine set it up).
- :func:`coplanar`: tpCreateArcArcBlend / LineArcBlend / ArcLineBlend make a blend arc only where the
  plane of the two tangents at the joint (the binormal) is the arc's plane, to 1e-6 rad
  (pmUnitCartsColinear, TP_ANGLE_EPSILON). Helical arcs rise along the normal, so their joints fail it
  unless the kink is exactly in the plane: no blend arc between helical arcs.
- :func:`parabolic_speeds`: where no blend arc is made, tpChooseBestBlend takes the better of a tangent
  joint at the kink velocity and a parabolic blend (tpComputeBlendVelocity), the latter valued at half its
  speed (its segments lose half their acceleration). In a parabolic blend the segment ending decelerates
  toward rest at half its acceleration; once below its blend speed the next segment starts, its speed
  rising as the first one's falls, so the sum (the tool's speed) holds near the blend speed until the
  first segment ends (tpUpdateBlend).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["blend_arcs", "coplanar", "parabolic_speeds", "accel_cos_theta"]

RATIO_TANGENTIAL = 0.5           # BLEND_ACC_RATIO_TANGENTIAL
RATIO_NORMAL = math.sqrt(1 - RATIO_TANGENTIAL ** 2)
TOLERANCE_RATIO = 0.25
ANGLE_EPSILON_SQ = 1e-12         # TP_ANGLE_EPSILON ** 2
MIN_COS_THETA = math.sin(1e-3)   # cos(pi / 2 - TP_MIN_ARC_ANGLE)


def blend_arcs(g: dict, length, theta, t1, t2, req, cap, scale, try_arc) -> dict:
    """Blend arcs at the joints ``try_arc`` (all at once): ``d`` trimmed off both segments, the arc's
    length, its speed ``v`` and acceleration limit ``a_b``, and ``fail`` where two G2/G3 arcs turn too
    sharply for one (theta < pi / 12)."""
    kind, radius, tol, a_max = g["arc"], g["radius"], g["tol"], g["a_max"]
    m = len(theta)
    # Next to a G2/G3 arc (blendInit3FromArcArc / LineArc / ArcLine): at most 2/3 of the arc before the
    # joint and 1/3 of the arc after it may be used, phi_max = min(that angle, theta); where the corner
    # turns the way the arc does ("convex", arcConvexTest) the arc's secant over phi_max / 2 stands in for
    # its tangent, so theta shrinks by phi_max / 4 and the usable length is the half chord
    # r sin(phi_max / 4), else it is r phi_max. Between two arcs theta < pi/12 fails: no blend arc.
    L1, L2 = 0.5 * length[:-1], 0.5 * length[1:]
    fail = np.zeros(m, dtype=bool)
    if m and kind.any():
        sweep, axis_turn = g["sweep"], g["turn_axis"]
        corner = np.cross(t1, t2)
        theta_tan = theta.copy()
        for side, share, rows in ((0, 2.0 / 3.0, slice(None, -1)), (1, 1.0 / 3.0, slice(1, None))):
            is_arc = kind[rows]
            convex = is_arc & (np.einsum("ij,ij->i", corner, axis_turn[rows]) > 0)
            phi_max = np.minimum(sweep[rows] * share, np.where(convex, theta_tan, np.pi / 2))
            r = radius[rows]
            theta = np.where(convex, np.minimum(theta, theta_tan - phi_max / 4), theta)
            lim = np.where(convex, np.sin(phi_max / 4) * r, phi_max * r)
            if side == 0:
                L1 = np.where(is_arc, lim, L1)
            else:
                L2 = np.where(is_arc, lim, L2)
        fail = kind[:-1] & kind[1:] & (theta < np.pi / 12)
        theta = np.clip(theta, 1e-9, np.pi / 2)
    phi = np.pi - 2 * theta
    T1 = np.where(tol[:-1] > 0, np.where(np.isfinite(tol[:-1]), tol[:-1], 0.0), 0.0)
    T2 = np.where(tol[1:] > 0, np.where(np.isfinite(tol[1:]), tol[1:], 0.0), 0.0)
    T1 = np.where(T1 <= 0, TOLERANCE_RATIO * length[:-1], T1)
    T2 = np.where(T2 <= 0, TOLERANCE_RATIO * length[1:], T2)
    Tb = np.minimum.reduce([T1, T2, TOLERANCE_RATIO * length[:-1], TOLERANCE_RATIO * length[1:]]) if m else np.zeros(0)
    a_b = np.minimum(a_max[:-1], a_max[1:])
    a_nb = a_b * RATIO_NORMAL
    with np.errstate(divide="ignore", invalid="ignore"):
        d_tol = np.cos(theta) * Tb / (1 - np.sin(theta))
        d_geom = np.minimum.reduce([L1, L2, d_tol]) if m else np.zeros(0)
        R_geom = np.tan(theta) * d_geom
        v_goal = np.maximum(req[:-1], req[1:]) * scale
        v_goal = np.minimum(v_goal, np.minimum(cap[:-1], cap[1:]))
        v_plan = np.minimum(np.sqrt(a_nb * R_geom), v_goal)
        a_par = 0.5 * a_b
        v_tri = np.sqrt(2 * a_par * d_geom)
        s_blend = np.minimum(v_tri, v_plan) / a_par * v_plan
        R_blend = np.minimum(s_blend / phi, R_geom)
        R_plan = np.maximum(v_plan ** 2 / a_nb, R_blend)
        d_plan = np.where(try_arc & ~fail, R_plan / np.tan(theta), 0.0)
    v_actual = np.minimum(v_plan, np.maximum(req[:-1], req[1:]))
    return {"d": d_plan, "length": R_plan * phi, "v": v_actual, "a_b": a_b, "v_plan": v_plan, "fail": fail}


def coplanar(t1, t2, g: dict) -> np.ndarray:
    """Per joint: can LinuxCNC make a blend arc next to its G2/G3 arc(s)? True where the binormal
    t1 x t2 is parallel or antiparallel to every arc's normal to 1e-6 rad (joints of two lines: True)."""
    kind, normal = g["arc"], g["turn_axis"]
    b = np.cross(t1, t2)
    nb = np.linalg.norm(b, axis=1)
    b = b / np.where(nb > 0, nb, 1.0)[:, None]
    ok = np.ones(len(t1), dtype=bool)
    for arcs, n in ((kind[:-1], normal[:-1]), (kind[1:], normal[1:])):
        d2 = np.minimum(np.sum((b - n) ** 2, axis=1), np.sum((b + n) ** 2, axis=1))
        ok &= ~arcs | ((nb > 0) & (d2 < ANGLE_EPSILON_SQ))
    return ok


def accel_cos_theta(g: dict, overall_next, reqvel_next) -> np.ndarray:
    """cos(theta) of the joints' "acceleration directions" (tcGetEnd/StartAccelUnitVector,
    findIntersectionAngle): a line's direction; an arc's planar tangent at its end, and at its start the
    planar tangent weighted by the segment's acceleration plus the inward normal weighted by
    (reqvel / 2)^2 / r. theta is half the supplement of their angle."""
    kind = g["arc"]
    v1 = g["p_out"][:-1]
    w = g["p_in"][1:] * overall_next[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        bend = np.where(kind[1:], (0.5 * reqvel_next) ** 2 / np.where(kind[1:], g["radius"][1:], 1.0), 0.0)
    w = w + g["inward"][1:] * bend[:, None]
    nw = np.linalg.norm(w, axis=1)
    v2 = w / np.where(nw > 0, nw, 1.0)[:, None]
    dot = np.clip(np.einsum("ij,ij->i", v1, v2), -1.0, 1.0)
    return np.cos(0.5 * np.arccos(-dot))


def parabolic_speeds(acc0, acc1, tri0, tri1, len0, len1, target0, target1, tol, cos_theta):
    """tpComputeBlendVelocity: the blend speeds of the segment ending (``v0``) and the one starting.

    ``acc``: tangential accelerations; ``tri``: the lengths their triangle speeds are taken over (half the
    segment while it is not finalized); ``len``: the segments' lengths; ``target``: their target speeds;
    ``tol``: the first segment's G64 P (inf or <= 0: none); ``cos_theta`` from :func:`accel_cos_theta`.

    >>> v0, v1 = parabolic_speeds(*(np.array([x]) for x in (100.0, 100.0, 4.0, 4.0, 4.0, 4.0, 50.0, 50.0,
    ...                                                        np.inf, 0.5)))
    >>> float(v0[0]), float(v1[0])          # the triangle speed sqrt(a L) = 20 binds
    (20.0, 20.0)
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        reach0 = np.minimum(np.sqrt(acc0 * tri0), target0)
        reach1 = np.minimum(np.sqrt(acc1 * tri1), target1)
        # the longest blend time within half of either segment, at most the slower one's ramp time
        t_blend = np.minimum(np.minimum(len0 / reach0, len1 / reach1),
                             np.maximum(reach0 / acc0, reach1 / acc1))
        v0 = np.minimum(reach0, t_blend * acc0)
        v1 = np.minimum(reach1, t_blend * acc1)
        has_tol = (tol > 0) & np.isfinite(tol) & (cos_theta > MIN_COS_THETA)
        cap = np.where(has_tol, 2.0 * np.sqrt(acc0 * np.where(has_tol, tol, 0.0) /
                                              np.where(has_tol, cos_theta, 1.0)), np.inf)
    v0 = np.nan_to_num(np.minimum(v0, cap), nan=0.0)
    v1 = np.nan_to_num(np.minimum(v1, cap), nan=0.0)
    return v0, v1
