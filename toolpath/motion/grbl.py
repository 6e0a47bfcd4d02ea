"""Grbl 1.1h's motion planner as a model: the cycle time of a program on a Grbl machine.

What Grbl does, and what is modelled (file and function of gnea/grbl 1.1h in brackets):

- Arcs become chords [motion_control.c ``mc_arc``]: ``segments = floor(|θ r / 2| / sqrt(e (2r - e)))`` with
  ``e`` = $12, the end points on the circle, the last chord ending at the target.
- Targets are rounded to whole steps and a block's length and direction come from the steps
  [planner.c ``plan_buffer_line``]; a block of zero steps is dropped.
- A block's nominal speed is its feed, at most ``min_i vmax_i / |u_i|``, and its acceleration
  ``min_i amax_i / |u_i|`` [``limit_value_by_axis_maximum``]. G0 runs at that axis-limited rate; G93 sets
  the feed to ``F · length`` (an arc's chords in G93 run at ``F · segments`` mm/min, as ``mc_arc`` does).
- The entry speed at a junction is at most ``v² = a_j δ sin(θ/2) / (1 - sin(θ/2))`` with δ = $11, θ the
  angle between the blocks' directions by ``cos θ = -u_prev · u`` and ``a_j`` the acceleration along
  ``u - u_prev`` [``plan_buffer_line``]; it is also at most the lower of the two nominal speeds
  [``plan_compute_profile_parameters``]. A block entered from an empty buffer starts at rest.
- Look-ahead [``planner_recalculate``]: the buffer holds BLOCK_BUFFER_SIZE - 1 = 15 blocks and the last
  one ends at rest. A block's profile is fixed when the stepper takes it [stepper.c ``st_prep_buffer``],
  and it is discarded then, so a block's exit speed is planned over itself and the 14 blocks after it
  (the host streams faster than the machine moves). Backward pass from the horizon, forward pass from
  the block's fixed entry speed.
- Each block is a trapezoid (or triangle) between its entry and exit speed at its acceleration
  [``st_prep_buffer``]; its time is exact kinematics.
- G4 P waits for the buffer to empty [``protocol_buffer_synchronize``], then ``ceil(20 P)`` steps of 50 ms
  [nuts_bolts.c ``delay_sec``]; spindle and coolant M words and M0/M1 also empty the buffer (the time a
  pause M0/M1 waits for the operator is not counted).

Vectorized: the look-ahead's backward pass over a window is a sliding minimum over prefix sums, the
forward pass a running minimum (see :func:`_plan`).
"""

from __future__ import annotations

import math

import numpy as np

from toolpath.errors import InputError
from toolpath.motion import program as prog
from toolpath.motion.machine import Machine

__all__ = ["ARC_ANGULAR_TRAVEL_EPSILON", "arc_segments", "BLOCK_BUFFER_SIZE", "blocks", "DWELL_TIME_STEP", "expand",
           "MAX_ARC_SEGMENTS",
           "junction_speed_sqr", "LOOKAHEAD", "MINIMUM_FEED_RATE", "MINIMUM_JUNCTION_SPEED", "simulate", "trapezoid"]

BLOCK_BUFFER_SIZE = 16
LOOKAHEAD = BLOCK_BUFFER_SIZE - 1      # blocks in the buffer when a block is taken, itself included
MINIMUM_FEED_RATE = 1.0 / 60           # mm/s (config.h: 1 mm/min)
MINIMUM_JUNCTION_SPEED = 0.0           # mm/s (config.h)
DWELL_TIME_STEP = 0.050                # s (config.h)
ARC_ANGULAR_TRAVEL_EPSILON = 5e-7      # rad (config.h)
MAX_ARC_SEGMENTS = 65535               # mc_arc's uint16_t segments


def arc_segments(angular_travel, radius, tolerance):
    """mc_arc's number of chords for an arc of ``angular_travel`` radians and ``radius`` (vectorized).

    ``floor(|θ r / 2| / sqrt(e (2 r - e)))``: half the arc length over half the chord whose sagitta is
    the tolerance ``e``, i.e. chords of length ``2 sqrt(e (2r - e))``; 0 means one straight line.

    Examples
    --------
    >>> int(arc_segments(np.pi / 2, 10.0, 0.002))     # floor(7.854 / 0.2)
    39
    """
    angular_travel, radius = np.asarray(angular_travel, float), np.asarray(radius, float)
    # r < e/2: no chord has sagitta e, mc_arc's count is NaN and the arc one straight line (0 segments).
    half_chord = np.sqrt(np.maximum(tolerance * (2 * radius - tolerance), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.floor(np.abs(0.5 * angular_travel * radius) / half_chord)
    # Counted in a uint16_t (Grbl and Marlin): more than MAX_ARC_SEGMENTS are kept as that + 1, refused
    # by expand (the controller's count would wrap), never allocated.
    return np.where(half_chord > 0, np.minimum(n, MAX_ARC_SEGMENTS + 1), 0).astype(np.int64)


def _arc_points(start, end, centre, plane, cw, turns, tolerance):
    """mc_arc's chord end points (k, 3) after ``start``, the last one ``end``, and the segment count."""
    a0, a1, lin = prog._PLANE_AXES[int(plane)]
    r0 = start[[a0, a1]] - centre[[a0, a1]]
    rt = end[[a0, a1]] - centre[[a0, a1]]
    radius = math.hypot(r0[0], r0[1])
    travel = math.atan2(r0[0] * rt[1] - r0[1] * rt[0], r0[0] * rt[0] + r0[1] * rt[1])
    if cw:
        if travel >= -ARC_ANGULAR_TRAVEL_EPSILON:
            travel -= 2 * math.pi
    elif travel <= ARC_ANGULAR_TRAVEL_EPSILON:
        travel += 2 * math.pi
    travel += (-1 if cw else 1) * 2 * math.pi * turns
    n = int(arc_segments(travel, radius, tolerance))
    if n == 0:
        return end[None, :], 0
    i = np.arange(1, n)
    phi = i * (travel / n)
    c, s = np.cos(phi), np.sin(phi)
    pts = np.empty((n, 3))
    pts[:-1, a0] = centre[a0] + r0[0] * c - r0[1] * s
    pts[:-1, a1] = centre[a1] + r0[0] * s + r0[1] * c
    pts[:-1, lin] = start[lin] + i * ((end[lin] - start[lin]) / n)
    pts[-1] = end
    return pts, n


def expand(moves: prog.Moves, machine: Machine):
    """Grbl's planner blocks of a program: targets (m, 3) in mm, per block the feed (mm/s; 0 for a rapid),
    the G93 flag, whether it follows a buffer drain, its source line, and the dwell time (s) before it.

    Returns a dict of arrays, plus ``end_dwell`` (s, after the last block) and ``syncs`` (how many waits)."""
    tol = machine.arc_tolerance if machine.arc_tolerance else 0.002
    kind = moves.kind
    waits = (kind == prog.DWELL) | (kind == prog.SYNC)
    motion = np.flatnonzero(~waits)
    # G4 P: Grbl waits ceil(20 P) steps of 50 ms (delay_sec); other controllers the time asked
    steps = np.ceil(moves.dwell / DWELL_TIME_STEP - 1e-9) * DWELL_TIME_STEP
    dwell_s = np.where(kind == prog.DWELL, steps if machine.controller == "grbl" else moves.dwell, 0.0)
    cum_wait = np.concatenate([[0], np.cumsum(waits)])
    cum_dwell = np.concatenate([[0.0], np.cumsum(dwell_s)])
    prev_motion = np.concatenate([[0], motion[:-1] + 1])          # waits counted since the previous move
    brk_move = cum_wait[motion] > cum_wait[prev_motion]
    if len(motion):
        brk_move[0] = True
    dwell_move = cum_dwell[motion] - cum_dwell[prev_motion]
    end_dwell = float(cum_dwell[-1] - (cum_dwell[motion[-1] + 1] if len(motion) else 0.0))
    feed = moves.feed[motion] / 60.0
    inverse = moves.inverse[motion].copy()
    feed = np.where(kind[motion] == prog.RAPID, 0.0, feed)
    counts = np.ones(len(motion), dtype=np.int64)
    arcs = {}
    for i in np.flatnonzero((kind[motion] == prog.CW) | (kind[motion] == prog.CCW)):
        k = motion[i]
        pts, n = _arc_points(moves.start[k], moves.end[k], moves.centre[k], moves.plane[k],
                             kind[k] == prog.CW, moves.turns[k], tol)
        if n > MAX_ARC_SEGMENTS:
            raise InputError(f"an arc {machine.controller} would split into more than {MAX_ARC_SEGMENTS:,} "
                             "chords (its count is 16-bit and would wrap)", moves.source, int(moves.line[k]))
        arcs[i] = pts
        counts[i] = len(pts)
        if inverse[i] and n:
            feed[i], inverse[i] = feed[i] * n, False   # mc_arc: "feed_rate *= segments", then mm/min
    total = int(counts.sum())
    first = np.cumsum(counts) - counts
    targets = np.empty((total, 3))
    targets[first] = moves.end[motion]
    for i, pts in arcs.items():
        targets[first[i]:first[i] + counts[i]] = pts
    brk = np.zeros(total, dtype=bool)
    brk[first] = brk_move
    dwell_before = np.zeros(total)
    dwell_before[first] = dwell_move
    return {"targets": targets, "feed": np.repeat(feed, counts), "inverse": np.repeat(inverse, counts),
            "hint": np.repeat(moves.hint[motion], counts), "brk": brk, "line": np.repeat(moves.line[motion], counts),
            "dwell_before": dwell_before,
            "end_dwell": end_dwell, "syncs": int(waits.sum())}


def _lround(x):
    """C's lround: halves away from zero (numpy's round goes to even)."""
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def blocks(moves: prog.Moves, machine: Machine) -> dict:
    """Planner blocks with their geometry and limits (speeds in mm/s, accelerations in mm/s²)."""
    ex = expand(moves, machine)
    spm = machine.steps_per_mm if machine.steps_per_mm is not None else None
    pts = np.vstack([np.zeros((1, 3)), ex["targets"]])
    if spm is not None:
        steps = _lround(pts * spm)
        delta = np.diff(steps, axis=0) / spm
        nonzero = np.any(np.diff(steps, axis=0) != 0, axis=1)
    else:
        delta = np.diff(pts, axis=0)
        nonzero = np.any(delta != 0, axis=1)
    # A dropped block's drain and dwell pass to the next block that moves.
    cum_brk = np.cumsum(ex["brk"])
    cum_dwell = np.cumsum(ex["dwell_before"])
    keep = np.flatnonzero(nonzero)
    prev_brk = np.concatenate([[0], cum_brk[keep][:-1]])
    prev_dwell = np.concatenate([[0.0], cum_dwell[keep][:-1]])
    brk = cum_brk[keep] > prev_brk
    dwell_before = cum_dwell[keep] - prev_dwell
    end_dwell = ex["end_dwell"] + (cum_dwell[-1] - cum_dwell[keep[-1]] if len(keep) else
                                   (cum_dwell[-1] if len(cum_dwell) else 0.0))
    delta = delta[keep]
    length = np.linalg.norm(delta, axis=1)
    unit = delta / length[:, None] if len(keep) else delta
    accel = machine.max_acceleration(unit) if len(keep) else np.zeros(0)
    rapid_rate = machine.max_speed(unit) if len(keep) else np.zeros(0)
    feed = ex["feed"][keep]
    inverse = ex["inverse"][keep]
    rapid = feed == 0
    programmed = np.where(rapid, rapid_rate, np.where(inverse, feed * length, feed))
    nominal = np.maximum(np.minimum(programmed, rapid_rate), MINIMUM_FEED_RATE)
    if machine.block_rate:
        # A profile's block rate (not Grbl's own: a link or a slower controller): a block lasts at least
        # 1 / block_rate, which caps its speed at length * block_rate (the buffer would run dry otherwise).
        nominal = np.minimum(nominal, np.maximum(length * machine.block_rate, MINIMUM_FEED_RATE))
    # A block planned as ``hint`` mm long (Marlin's G5 pieces, see toolpath.motion.splines): the planner
    # works in that block's own scale s = hint / length. Speeds there are s times the tool's: the feed F
    # asks F / s of the tool, the axes' rates allow s times theirs, the set acceleration (the profile's
    # path acceleration, else its largest axis') holds in that scale and the axes' limits in the tool's.
    # Kept here in the tool's units; simulate plans in the blocks' own.
    hint = ex["hint"][keep]
    scale = np.where(hint > 0, hint / np.where(length > 0, length, 1.0), 1.0)
    hinted = hint > 0
    if hinted.any():
        programmed = np.where(hinted, programmed / scale, programmed)
        nominal = np.where(hinted, np.maximum(np.minimum(programmed, rapid_rate), MINIMUM_FEED_RATE / scale),
                           nominal)
        a_set = machine.path_amax if machine.path_amax else float(np.max(machine.amax))
        accel = np.where(hinted, np.minimum(a_set / scale, accel), accel)
    if len(keep):
        brk[0] = True
    return {"length": length, "unit": unit, "accel": accel, "rapid_rate": rapid_rate, "scale": scale,
            "programmed": programmed, "nominal": nominal, "rapid": rapid, "brk": brk,
            "line": ex["line"][keep], "dwell_before": dwell_before, "end_dwell": float(end_dwell),
            "syncs": ex["syncs"]}


def junction_speed_sqr(unit, machine: Machine, accel_cap=None) -> np.ndarray:
    """Grbl's maximum junction speed² (mm²/s²) between consecutive unit directions (m, 3); entry k is the
    junction into block k (entry 0 is 0: nothing before it).

    ``v² = a_j δ s / (1 - s)``, ``s = sin(θ/2) = sqrt((1 - cos θ) / 2)``, ``cos θ = -u_prev · u``
    (θ = π: straight on, no limit; θ = 0: a full reversal, MINIMUM_JUNCTION_SPEED). ``accel_cap`` (m,):
    a_j at most the entered block's acceleration there (Marlin's limit_value_by_axis_maximum of the
    block's acceleration; inf: none).
    """
    m = len(unit)
    out = np.zeros(m)
    if m < 2:
        return out
    prev, cur = unit[:-1], unit[1:]
    cos_theta = -np.einsum("ij,ij->i", prev, cur)
    ju = cur - prev
    norm = np.linalg.norm(ju, axis=1)
    ju = ju / np.where(norm > 0, norm, 1.0)[:, None]
    a_j = machine.max_acceleration(ju)
    if accel_cap is not None:
        a_j = np.minimum(a_j, accel_cap[1:])
    s = np.sqrt(np.clip(0.5 * (1.0 - cos_theta), 0.0, 1.0))
    delta = machine.junction_deviation if machine.junction_deviation is not None else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        v2 = np.maximum(MINIMUM_JUNCTION_SPEED ** 2, a_j * delta * s / (1.0 - s))
    v2 = np.where(cos_theta > 0.999999, MINIMUM_JUNCTION_SPEED ** 2, v2)
    v2 = np.where(cos_theta < -0.999999, np.inf, v2)
    out[1:] = v2
    return out


def _sliding_min(values, starts, stops):
    """min(values[starts[i]:stops[i]]) for windows of at most LOOKAHEAD entries (inf when empty)."""
    n = len(values)
    padded = np.concatenate([values, np.full(LOOKAHEAD, np.inf)])
    win = np.lib.stride_tricks.sliding_window_view(padded, LOOKAHEAD)[:n]
    width = stops - starts
    mask = np.arange(LOOKAHEAD)[None, :] < width[:, None]
    safe = np.minimum(starts, n - 1) if n else starts
    return np.where(mask, win[safe], np.inf).min(axis=1) if n else np.zeros(0)


def _plan(b: dict, lookahead: int | None = LOOKAHEAD):
    """Entry speeds² of every block and the exit speed² of each, as Grbl's planner leaves them.

    With ``c_k = 2 a_k L_k``, ``S`` their prefix sums and ``M_k`` the maximum entry speed², the backward
    pass over the buffer ``[j+1, h]`` (h the last block in the buffer, which ends at rest) gives the
    highest entry of block j+1 as ``min(min_k (M_k + S_k), S_{h+1}) - S_{j+1}``; the forward pass
    ``w_{j+1} = min(E_{j+1}, w_j + c_j)`` is ``C_k + min_{i<=k} (E_i - C_i)`` in a run. ``lookahead=None``
    plans with the whole run in view (to tell what the buffer's size costs).
    """
    m = len(b["length"])
    c = 2.0 * b["accel"] * b["length"]
    nominal = b["nominal"]
    jmax = junction_speed_sqr(b["unit"], b["_machine"], b.get("jcap"))
    prev_nom = np.concatenate([[0.0], nominal[:-1]])
    max_entry = np.minimum(np.minimum(nominal, prev_nom) ** 2, jmax)
    max_entry[b["brk"]] = 0.0
    run_id = np.cumsum(b["brk"]) - 1
    run_starts = np.flatnonzero(b["brk"])
    run_ends = np.concatenate([run_starts[1:], [m]])           # exclusive
    run_end = run_ends[run_id]
    S = np.concatenate([[0.0], np.cumsum(c)])
    idx = np.arange(m)
    # E[k]: the highest entry² of block k that the buffer at the time block k-1 was taken allows.
    nxt = idx[1:]                                              # block j+1 for j = 0..m-2
    if lookahead is None:
        h = run_end[nxt] - 1
    else:
        h = np.minimum(nxt - 1 + lookahead - 1, run_end[nxt] - 1)
    MS = max_entry + S[:-1]
    if lookahead is None:
        # whole run: suffix minima of M_k + S_k within each run
        E_tail = np.empty(m)
        for s0, e0 in zip(run_starts, run_ends):
            seg = MS[s0:e0][::-1]
            E_tail[s0:e0] = np.minimum.accumulate(seg)[::-1]
        best = E_tail[nxt] if m > 1 else np.zeros(0)
    else:
        best = _sliding_min(MS, nxt, h + 1) if m > 1 else np.zeros(0)
    E = np.empty(m)
    E[0] = 0.0
    if m > 1:
        E[1:] = np.minimum(best, S[h + 1]) - S[nxt]
    E[b["brk"]] = 0.0
    E = np.maximum(E, 0.0)
    # Forward pass, one run at a time (a run starts at rest).
    w = np.empty(m)
    for s0, e0 in zip(run_starts, run_ends):
        Cr = S[s0:e0] - S[s0]
        w[s0:e0] = Cr + np.minimum.accumulate(E[s0:e0] - Cr)
    exit_ = np.empty(m)
    exit_[:-1] = w[1:]
    exit_[-1] = 0.0
    exit_[run_ends - 1] = 0.0
    return np.maximum(w, 0.0), np.maximum(exit_, 0.0), E


def trapezoid(length, entry, exit_, nominal, accel):
    """Time (s) and peak speed of blocks run as Grbl's stepper runs them: accelerate from ``entry``, cruise
    at ``nominal`` if there is room, decelerate to ``exit_`` (speeds in mm/s; vectorized).

    The peak is ``min(nominal, sqrt(a L + (u² + w²) / 2))`` (where the accelerating and decelerating
    parabolas meet); time = (peak - u)/a + (peak - w)/a + cruise distance / peak.
    """
    u, w = entry, exit_
    peak = np.minimum(nominal, np.sqrt(accel * length + 0.5 * (u * u + w * w)))
    peak = np.maximum(peak, np.maximum(u, w))           # rounding: never below the ends
    d_acc = (peak * peak - u * u) / (2 * accel)
    d_dec = (peak * peak - w * w) / (2 * accel)
    cruise = np.maximum(length - d_acc - d_dec, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (peak - u) / accel + (peak - w) / accel + np.where(peak > 0, cruise / peak, 0.0)
    return t, peak


def simulate(moves: prog.Moves, machine: Machine) -> dict:
    """Grbl's execution of ``moves`` block by block: per block its line, length, nominal, entry, exit
    and peak speed (mm/s), time (s) and what bound it; plus the dwell total."""
    b = blocks(moves, machine)
    b["_machine"] = machine
    m = len(b["length"])
    if m == 0:
        return {"blocks": b, "time": np.zeros(0), "entry": np.zeros(0), "exit": np.zeros(0),
                "peak": np.zeros(0), "binds": np.zeros(0, dtype="<U16"),
                "dwell": float(b["dwell_before"].sum() + b["end_dwell"])}
    s = b["scale"]
    own = b if np.all(s == 1.0) else dict(b, length=b["length"] * s, nominal=b["nominal"] * s,
                                          accel=b["accel"] * s, jcap=np.where(s != 1.0, b["accel"] * s, np.inf))
    entry2, exit2, _ = _plan(own, LOOKAHEAD)
    entry, exit_ = np.sqrt(entry2), np.sqrt(exit2)
    t, peak = trapezoid(own["length"], entry, exit_, own["nominal"], own["accel"])
    # What bound each block: it reached its programmed feed; an axis's max rate capped it; or it never
    # got there: because of the buffer's short view ahead (with the whole run in view it would be faster),
    # a stop (run start or end), or the junction limits and acceleration.
    full_entry2, full_exit2, _ = _plan(own, None)
    t_full, _ = trapezoid(own["length"], np.sqrt(full_entry2), np.sqrt(full_exit2), own["nominal"], own["accel"])
    reached = peak >= own["nominal"] * (1 - 1e-9)
    entry, exit_, peak = entry / s, exit_ / s, peak / s          # the tool's speeds
    axis_capped = b["programmed"] > b["rapid_rate"] * (1 + 1e-9)
    binds = np.where(reached, np.where(axis_capped & ~b["rapid"], "machine_velocity", "feed"),
                     np.where(t > t_full * (1 + 1e-6), "lookahead", "acceleration"))
    binds = np.where(reached & b["rapid"], "rapid", binds)
    out = {"blocks": b, "time": t, "entry": entry, "exit": exit_, "peak": peak, "binds": binds,
           "dwell": float(b["dwell_before"].sum() + b["end_dwell"])}
    if np.any(s != 1.0):        # the ideal time at the feeds as programmed, not as Marlin takes a G5's
        out["ideal"] = float(np.sum(b["length"] / np.where(b["rapid"], b["rapid_rate"], b["programmed"] * s))
                             + out["dwell"])
    return out
