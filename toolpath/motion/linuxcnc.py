"""LinuxCNC 2.9's trajectory planner (src/emc/tp) as a model, as far as its rules are documented in its code.

What is modelled (tp.c, blendmath.c, tc.c of LinuxCNC 2.9):

- Segments are the program's lines and arcs (G2/G3 are not split). A feed move's speed is at most its
  feed, the axis-limited velocity along it, ``[TRAJ] MAX_LINEAR_VELOCITY`` and ``length / (1.02 T)``
  (one servo period T per segment at least: TP_MIN_SEGMENT_CYCLES). Lines accelerate at the axis-limited
  acceleration along them; arcs at most ``v = sqrt(0.866 a r)`` (BLEND_ACC_RATIO_NORMAL) and tangentially
  ``a sqrt(1 - (v^2 / (r a))^2)``, at least ``a / 2`` (pmCircleActualMaxVel).
- G64 (blending): between two lines the corner is replaced by a tangent blend arc (blendComputeParameters):
  tolerance T = min(P, L_prev / 4, L_next / 4) (P = 0: no limit but those; tcFindBlendTolerance), the
  half-angle θ of the corner, ``d_geom = min(L_prev / 2, L_next / 2, T cos θ / (1 - sin θ))``,
  ``R_geom = d_geom tan θ``, ``v_plan = min(sqrt(a_n R_geom), F · max feed override)``, the radius
  ``R = max(v_plan^2 / a_n, min(s_blend / φ, R_geom))`` and each line trimmed by ``R / tan θ``; the arc
  runs at ``min(v_plan, F)`` with half the acceleration. Nearly collinear joints (the direction change
  needs under ARC_BLEND_KINK_RATIO = 0.1 of the axes' acceleration at speed: tpSetupTangent) are tangent:
  no arc, the speed kept. A reversal within 2° stops.
- What is left of a line between two blend arcs, if the next arc's speed crosses it in under 4 servo
  periods (ARC_BLEND_GAP_CYCLES; blendCheckConsume), is consumed into that arc: it runs at the arc's speed.
- Joints involving a G2/G3 arc that are not tangent get a blend arc as LinuxCNC sets it up
  (blendInit3FromArcArc / LineArc / ArcLine): at most 2/3 of the arc before and 1/3 of the arc after the
  joint, where the corner turns the way an arc does its secant replaces its tangent (θ less φ_max / 4,
  length the half chord ``r sin(φ_max / 4)``), two arcs with θ < π/12 get none; then the line formulas
  above. Only if the plane of the joint's two tangents is the arc's plane (to 1e-6 rad): not next to a
  helical arc (tpCreateArcArcBlend's coplanarity checks).
- Where no blend arc is made, and wherever it is slower, tpChooseBestBlend takes the fastest of a tangent
  joint at the kink velocity (both segments lose ARC_BLEND_KINK_RATIO of their acceleration) and a parabolic
  blend (tpComputeBlendVelocity, valued at half its speed): both segments at half acceleration, the tool
  near the blend speed ``min(sqrt(a L), 2 sqrt(a P / cos θ_acc))`` while the two overlap
  (:mod:`toolpath.motion.linuxcnc_blend`).
- Arcs: emccanon's limits (the plane axes' over the planar length, the helix axis' over the chord, spread
  over the whole length); pmCircleActualMaxVel's tangential share of the segment's acceleration after its
  kink and parabolic reductions.
- Look-ahead: the backward "rising tide" pass over the whole run (LinuxCNC looks 50 segments ahead,
  ARC_BLEND_OPTIMIZATION_DEPTH; at the feeds and segment lengths toolpath writes that horizon does not bind),
  then trapezoids per segment. G61/G61.1, G4, M words, rapids next to feed moves: the machine stops.

Not modelled (say so in a report): the arc blends' projection onto the arcs and its tolerance check
(blendArcArcPostProcess), the servo-period rounding of each segment (about half a period per stop). G5
splines arrive here as the biarcs LinuxCNC makes of them (:mod:`toolpath.motion.splines`).

Measured against LinuxCNC 2.9's own planner (headless, sim/axis/axis_mm.ini's limits, F2000) by
benchmarks/linuxcnc_time.py: G1 programs at 0.01 and 0.002 mm within 1.5 % (0.5-1.5 % fast); planar
``--arcs`` programs within 2 %; the helix's helical ``--arcs`` within 0.1 % (21 % fast before the
parabolic blends were modelled); ``--splines`` (G5) programs within 2 %.
"""

from __future__ import annotations

import math

import numpy as np

from toolpath.motion import grbl, linuxcnc_blend as lb, program as prog
from toolpath.motion.machine import Machine

__all__ = ["GAP_CYCLES", "KINK_RATIO", "MODEL", "RATIO_NORMAL", "RATIO_TANGENTIAL", "SHARP_CORNER", "simulate",
           "TP_MIN_SEGMENT_CYCLES"]

MODEL = ("LinuxCNC 2.9 trajectory planner (documented rules): blend arcs within G64 P between lines, tangent "
         "joints, arc speed limits, 1.02 servo periods per segment; line-arc blends approximated")
TP_MIN_SEGMENT_CYCLES = 1.02
RATIO_TANGENTIAL = lb.RATIO_TANGENTIAL
RATIO_NORMAL = lb.RATIO_NORMAL
KINK_RATIO = 0.1                 # [TRAJ] ARC_BLEND_KINK_RATIO default
SHARP_CORNER = math.radians(2.0)
GAP_CYCLES = 4                   # [TRAJ] ARC_BLEND_GAP_CYCLES default


def _arc_geometry(s, e, c, plane, cw, turns):
    """Length, start and end unit tangents and radius of a (helical) arc."""
    a0, a1, lin = prog._PLANE_AXES[int(plane)]
    r0 = s[[a0, a1]] - c[[a0, a1]]
    rt = e[[a0, a1]] - c[[a0, a1]]
    radius = math.hypot(*r0)
    travel = math.atan2(r0[0] * rt[1] - r0[1] * rt[0], r0[0] * rt[0] + r0[1] * rt[1])
    if cw:
        travel = travel - 2 * math.pi if travel >= -1e-9 else travel
    else:
        travel = travel + 2 * math.pi if travel <= 1e-9 else travel
    travel += (-1 if cw else 1) * 2 * math.pi * int(turns)
    h = e[lin] - s[lin]
    length = math.hypot(radius * travel, h)
    sign = 1.0 if travel > 0 else -1.0

    def tangent(vec):
        t = np.zeros(3)
        t[a0], t[a1] = -sign * vec[1] * abs(travel) * radius, sign * vec[0] * abs(travel) * radius
        t[lin] = h
        return t / np.linalg.norm(t)
    def planar(t):
        p = t.copy()
        p[lin] = 0.0
        return p / np.linalg.norm(p)
    normal = np.zeros(3)
    normal[lin] = 1.0                    # e_a0 x e_a1 for the plane's axis order: G2/G3 turn about it
    inward = np.zeros(3)
    inward[a0], inward[a1] = -r0 / radius
    t_in, t_out = tangent(r0 / radius), tangent(rt / max(math.hypot(*rt), 1e-300))
    return {"length": length, "t_in": t_in, "t_out": t_out, "radius": radius, "axes": (a0, a1),
            "sweep": abs(travel), "turn_axis": normal * sign, "p_in": planar(t_in), "p_out": planar(t_out),
            "inward": inward, "planar_length": radius * abs(travel)}


def _segments(moves: prog.Moves, machine: Machine) -> dict:
    """Lines and arcs: length, start/end tangents, radius, acceleration and axis speed limits, flags."""
    kind = moves.kind
    waits = (kind == prog.DWELL) | (kind == prog.SYNC)
    d = moves.end - moves.start
    length = np.linalg.norm(d, axis=1)
    is_arc = (kind == prog.CW) | (kind == prog.CCW)
    keep = ~waits & (is_arc | (length > 1e-12))
    idx = np.flatnonzero(keep)
    cum_wait = np.concatenate([[0], np.cumsum(waits)])
    prev = np.concatenate([[0], idx[:-1] + 1])
    stop_before = cum_wait[idx] > cum_wait[prev]
    if len(idx):
        stop_before[0] = True
    L = length[idx].copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d[idx] / np.where(L > 0, L, 1.0)[:, None]
    t_in, t_out = u.copy(), u.copy()
    radius = np.zeros(len(idx))
    sweep = np.zeros(len(idx))
    turn_axis = np.zeros((len(idx), 3))            # an arc's turning axis (right-hand rule), lines 0
    a_max = machine.max_acceleration(u) if len(idx) else np.zeros(0)
    v_axes = machine.max_speed(u) if len(idx) else np.zeros(0)
    arc_rows = np.flatnonzero(is_arc[idx])
    p_in, p_out, inward = t_in.copy(), t_out.copy(), np.zeros((len(idx), 3))
    v_canon = v_axes.copy()
    for i in arc_rows:                              # arcs are few; each is one segment
        k = idx[i]
        a = _arc_geometry(moves.start[k], moves.end[k], moves.centre[k], moves.plane[k], kind[k] == prog.CW,
                          moves.turns[k])
        L[i], t_in[i], t_out[i], radius[i], sweep[i] = a["length"], a["t_in"], a["t_out"], a["radius"], a["sweep"]
        turn_axis[i], p_in[i], p_out[i], inward[i] = a["turn_axis"], a["p_in"], a["p_out"], a["inward"]
        # emccanon's ARC_FEED: the time the plane axes' limits need over the planar length, or the axes'
        # own over the chord (a helix's third axis), whichever is longer, spread over the whole length;
        # the plane's speed limit includes the normal acceleration's sqrt(0.866 a r) (v_canon)
        plane = list(a["axes"])
        a_plane, v_plane = float(np.min(machine.amax[plane])), float(np.min(machine.vmax[plane]))
        chord = np.abs(moves.end[k] - moves.start[k])
        v_radial = min(math.sqrt(RATIO_NORMAL * a_plane * a["radius"]), v_plane)
        t_axes = float(np.max(chord / machine.vmax))
        a_max[i] = a["length"] / max(float(np.max(chord / machine.amax)), a["planar_length"] / a_plane)
        v_axes[i] = a["length"] / max(t_axes, a["planar_length"] / v_plane)
        v_canon[i] = a["length"] / max(t_axes, a["planar_length"] / v_radial)
    return {"idx": idx, "arc": is_arc[idx], "length": L, "t_in": t_in, "t_out": t_out, "radius": radius,
            "sweep": sweep, "turn_axis": turn_axis, "p_in": p_in, "p_out": p_out, "inward": inward,
            "a_max": a_max, "v_axes": v_axes, "v_canon": v_canon, "rapid": kind[idx] == prog.RAPID,
            "tol": moves.blend[idx], "stop_before": stop_before}


def simulate(moves: prog.Moves, machine: Machine) -> dict:
    """LinuxCNC's execution of ``moves`` (see the module docstring), in the shape of grbl.simulate."""
    T = machine.cycle_time or 0.001
    scale = machine.max_feed_override or 1.0
    g = _segments(moves, machine)
    n = len(g["idx"])
    if n == 0:
        out = _empty()
        out["dwell"] = out["ideal"] = float(np.sum(moves.dwell[moves.kind == prog.DWELL]))
        return out
    kind, length, t_in, t_out = g["arc"], g["length"], g["t_in"], g["t_out"]
    radius, a_max, v_axes, rapid, tol = g["radius"], g["a_max"], g["v_axes"], g["rapid"], g["tol"]
    stop_before = g["stop_before"]
    line_no = moves.line[g["idx"]]
    feed = moves.feed[g["idx"]] / 60.0
    inverse = moves.inverse[g["idx"]]
    cap = v_axes if machine.path_vmax is None else np.minimum(v_axes, machine.path_vmax)
    req = np.where(rapid, cap, np.where(inverse, feed * length, feed))
    # emccanon's limit along the move (ini_maxvel; arcs: with the normal acceleration's share), the
    # requested speed capped by it (reqvel), and the planner's clamp to one servo period (maxvel)
    v_canon = np.minimum(g["v_canon"], cap)
    reqvel = np.minimum(req, v_canon)
    maxvel = np.minimum(v_canon, length / T)

    # Joints j (between segment j and j+1): stop, tangent, or blended.
    m = max(n - 1, 0)
    stop = np.zeros(m, dtype=bool)
    if m:
        stop |= stop_before[1:]
        stop |= rapid[:-1] != rapid[1:]
        stop |= tol[:-1] <= 0            # G61 (0) and G61.1 (-1): exact path / exact stop at the end
    t1, t2 = t_out[:-1], t_in[1:]
    cosang = np.clip(np.einsum("ij,ij->i", t1, t2), -1, 1)
    stop |= cosang < -math.cos(SHARP_CORNER)                                   # reversal
    # tpSetupTangent: acceleration the direction change needs at speed (tcGetMaxTargetVel at the highest
    # feed override), against the axes' limits
    v_target = np.minimum(reqvel * scale, maxvel)
    v_join = np.minimum(v_target[:-1], v_target[1:])
    a_inst = v_join / T + a_max[1:]
    acc_scale = np.max(np.abs(a_inst[:, None] * (t2 - t1)) / machine.amax[None, :], axis=1) if m else np.zeros(0)
    arc_joint = kind[:-1] | kind[1:]
    acc_scale = np.where(arc_joint, acc_scale / RATIO_TANGENTIAL, acc_scale)
    tangent = (acc_scale < KINK_RATIO) & ~stop
    with np.errstate(divide="ignore", invalid="ignore"):
        kink_vel = np.where(tangent, v_join, v_join * KINK_RATIO / np.where(acc_scale > 0, acc_scale, 1))
    try_arc = ~stop & ~tangent

    # Blend arcs (blendComputeParameters), all at once; none next to a G2/G3 arc out of its plane.
    theta = 0.5 * np.arccos(np.clip(-cosang, -1, 1))          # half the angle between the segments
    arcs = lb.blend_arcs(g, length, theta, t1, t2, req, cap, scale, try_arc)
    no_arc = try_arc & (arcs["fail"] | ~lb.coplanar(t1, t2, g))
    blend_ll = try_arc & ~no_arc
    # tpChooseBestBlend: the fastest of a parabolic blend (valued at half its speed), a tangent joint at
    # the kink velocity and the blend arc (too short to hold its speed for 1.02 servo periods, it is slow).
    perf_par = _parabolic_performance(g, length, reqvel, maxvel, scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        arc_v = np.where(blend_ll, np.minimum(arcs["v"], arcs["length"] / (T * TP_MIN_SEGMENT_CYCLES)), 0.0)
    best = np.argmax(np.stack([perf_par, kink_vel, arc_v]), axis=0) if m else np.zeros(0, dtype=int)
    parabolic = try_arc & (best == 0)
    kinked = try_arc & (best == 1)                  # tangent, at the kink velocity
    blend_ll &= best == 2
    d_plan = np.where(blend_ll, arcs["d"], 0.0)

    # Accelerations (tcGetTangentialMaxAccel): a tangent joint lowers both segments' by the kink's share
    # (the larger of its two joints'), a parabolic blend halves them; an arc keeps the tangential share
    # pmCircleActualMaxVel leaves it at maxvel, and its speed is held to sqrt(0.866 a r) of that.
    share = np.where(tangent, acc_scale, np.where(kinked, KINK_RATIO, 0.0))
    reduce = np.maximum(np.concatenate([[0.0], share]), np.concatenate([share, [0.0]]))
    halved = np.concatenate([[False], parabolic]) | np.concatenate([parabolic, [False]])
    overall = a_max * (1 - reduce) * np.where(halved, 0.5, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        a_n = np.where(kind, maxvel ** 2 / np.where(radius > 0, radius, 1.0), 0.0)
        cut = kind & (a_n > RATIO_NORMAL * overall)
        ratio = np.where(kind, np.where(cut, RATIO_TANGENTIAL, np.sqrt(np.clip(1 - (a_n / overall) ** 2, 0, 1))),
                         1.0)
        maxvel = np.where(cut, np.sqrt(RATIO_NORMAL * overall * radius), maxvel)
    acc = overall * ratio
    vmax = np.minimum(reqvel, maxvel)
    # The path as LinuxCNC runs it: trimmed lines and blend arcs, in order.
    trim_start = np.concatenate([[0.0], d_plan])
    trim_end = np.concatenate([d_plan, [0.0]])
    seg_len = np.maximum(length - trim_start - trim_end, 0.0)
    # blendCheckConsume: what is left of the line before a blend arc, if the arc's speed would cross it in
    # under ARC_BLEND_GAP_CYCLES servo periods, becomes the straight start of the blend arc (a line-arc
    # segment run at the arc's speed), not a segment of its own held to length / (1.02 T).
    with np.errstate(divide="ignore", invalid="ignore"):
        consume = blend_ll & (seg_len[:-1] < GAP_CYCLES * T * arcs["v_plan"]) & ~kind[:-1]
    consumed = np.where(consume, seg_len[:-1], 0.0)
    seg_len[:-1] -= consumed
    # Parabolic blends, at the speeds tpComputeBlendVelocity gives the finished segments: the first segment
    # decelerates to v_b at d = v_b^2 / (2 a) before its end, then the tool holds about v_b while the first
    # segment's last d and the next one's first d run together; a blend element of 2 d at v_b.
    v_b = np.zeros(m)
    if parabolic.any():
        cos_theta = lb.accel_cos_theta(g, overall[1:], reqvel[1:])
        v0, v1 = lb.parabolic_speeds(acc[:-1], acc[1:], seg_len[:-1], seg_len[1:], seg_len[:-1], seg_len[1:],
                                     vmax[:-1], vmax[1:], tol[:-1], cos_theta)
        v_b = np.where(parabolic, np.minimum(v0, v1), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            d_par = np.where(parabolic, v_b ** 2 / (2 * acc[:-1]), 0.0)
        d_par = np.minimum(d_par, 0.5 * np.minimum(seg_len[:-1], seg_len[1:]))
        seg_len[:-1] -= d_par
        seg_len[1:] -= d_par
        seg_len = np.maximum(seg_len, 0.0)
    else:
        d_par = np.zeros(m)
    L = np.empty(n + m)
    V = np.empty(n + m)
    A = np.empty(n + m)
    P = np.empty(n + m)                        # the rate programmed (a blend arc: its planned speed)
    C = np.empty(n + m)                        # what the machine allows along it
    line_out = np.empty(n + m, dtype=np.int64)
    L[0::2], V[0::2], A[0::2], P[0::2], C[0::2], line_out[0::2] = seg_len, vmax, acc, req, cap, line_no
    if m:
        L[1::2] = np.where(blend_ll, arcs["length"] + consumed, 2 * d_par)
        V[1::2] = np.where(blend_ll, arcs["v"], np.where(parabolic, v_b, np.inf))
        A[1::2] = np.where(blend_ll, arcs["a_b"] * RATIO_TANGENTIAL, np.where(parabolic, acc[:-1], np.inf))
        P[1::2] = np.where(blend_ll, arcs["v"], np.where(parabolic, v_b, np.inf))
        C[1::2] = np.inf
        line_out[1::2] = line_no[1:]
    rapid_all = np.repeat(rapid, 2)[: n + m]
    # joint limits after each element: between a line and its blend arc the path is tangent
    jlim = np.full(n + m, np.inf)
    if m:
        jlim[0:-1:2] = np.where(blend_ll, np.inf, np.where(stop, 0.0, np.where(parabolic, v_b, kink_vel)))
    jlim[-1] = 0.0
    keep = L > 1e-12
    if not keep.any():
        return _empty()
    jl = _fold_min(jlim, keep)                 # a dropped element's joint folds into the one before
    idx = np.flatnonzero(keep)
    L, V, A, P, C, line_out, rapid_out = L[idx], V[idx], A[idx], P[idx], C[idx], line_out[idx], rapid_all[idx]
    V = np.minimum(V, L / (T * TP_MIN_SEGMENT_CYCLES))          # TP_MIN_SEGMENT_CYCLES
    # exit limit of element i: its joint, and the speeds on both sides
    exit_cap = np.minimum(jl, np.minimum(V, np.concatenate([V[1:], [0.0]])))
    exit_cap[-1] = 0.0
    # Backward pass exit_i^2 <= exit_{i+1}^2 + 2 A_{i+1} L_{i+1}, unrolled with suffix sums:
    # back_i = min_{j>=i} (e_j + S_{j+1}) - S_{i+1}, S_k = sum_{l<k} 2 A_l L_l (stops are zeros in e).
    c = 2 * A * L
    S = np.concatenate([[0.0], np.cumsum(c)])
    e2 = exit_cap ** 2
    back = np.minimum.accumulate((e2 + S[1:])[::-1])[::-1] - S[1:]
    # Forward pass from rest: w_{i+1} = min(back_i, w_i + c_i) = S_{i+1} + min(0, min_{l<=i} (back_l - S_{l+1})).
    w_next = S[1:] + np.minimum(0.0, np.minimum.accumulate(back - S[1:]))
    w = np.maximum(np.concatenate([[0.0], w_next[:-1]]), 0.0)
    entry = np.sqrt(w)
    exit_ = np.sqrt(np.maximum(np.concatenate([w[1:], [0.0]]), 0.0))
    t, peak = grbl.trapezoid(L, entry, exit_, V, A)
    reached = peak >= V * (1 - 1e-9)
    capped = P > C * (1 + 1e-9)
    binds = np.where(reached, np.where(capped & ~rapid_out, "machine_velocity", "feed"), "acceleration")
    binds = np.where(reached & rapid_out, "rapid", binds)
    dwell = float(np.sum(moves.dwell[moves.kind == prog.DWELL]))
    blocks = {"length": L, "rapid": rapid_out, "rapid_rate": C, "programmed": P, "line": line_out, "nominal": V}
    # ideal time: the programmed feed over the programmed lengths (blend arcs are not programmed)
    ideal = float(np.sum(length / np.where(rapid, cap, req))) + dwell
    return {"blocks": blocks, "time": t, "entry": entry, "exit": exit_, "peak": peak, "binds": binds,
            "dwell": dwell, "ideal": ideal}


def _parabolic_performance(g: dict, length, reqvel, maxvel, scale) -> np.ndarray:
    """What tpChooseBestBlend credits a parabolic blend with at each joint, as it plans: half of
    sin(theta) times the mean of the two blend speeds (estimateParabolicBlendPerformance).

    As it plans, both segments have just lost the kink's share of acceleration (tpSetupTangent), the default
    G64 term condition halves it, an arc not yet finalized keeps the tangential share 0.5, and the
    triangle speeds are over half of each segment (either may still be cut short)."""
    kind = g["arc"]
    if len(kind) < 2:
        return np.zeros(0)
    overall = g["a_max"] * (1 - KINK_RATIO) * 0.5
    acc = overall * np.where(kind, RATIO_TANGENTIAL, 1.0)
    target = np.minimum(reqvel * scale, maxvel)
    cos_theta = lb.accel_cos_theta(g, overall[1:], reqvel[1:])
    v0, v1 = lb.parabolic_speeds(acc[:-1], acc[1:], 0.5 * length[:-1], 0.5 * length[1:], length[:-1],
                                 length[1:], target[:-1], target[1:], g["tol"][:-1], cos_theta)
    sin_theta = np.sqrt(np.clip(1 - cos_theta ** 2, 0.0, 1.0))
    return 0.5 * sin_theta * 0.5 * (v0 + v1)


def _fold_min(jlim, keep):
    """For each kept element, the lowest joint limit from it up to the next kept one (the joints of dropped,
    zero-length elements fold into the element before)."""
    idx = np.flatnonzero(keep)
    return np.minimum.reduceat(jlim, idx) if len(idx) else np.zeros(0)


def _empty():
    z = np.zeros(0)
    return {"blocks": {"length": z, "rapid": np.zeros(0, bool), "rapid_rate": z, "programmed": z,
                       "line": np.zeros(0, np.int64), "nominal": z},
            "time": z, "entry": z, "exit": z, "peak": z, "binds": np.zeros(0, dtype="<U16"), "dwell": 0.0,
            "ideal": 0.0}
