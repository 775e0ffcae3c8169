"""The rule expert's per-step decision as one compiled kernel (numba), one row per loop iteration.

`decide(...)` is π_expert (rule.py docstring: reference speed, intersection limit, red light,
forecast threats, decoupled PID) for B environments at once. It replaces ~1,000 small NumPy calls
per step, which dominated at the batch sizes solvability needs (K = 32 candidates of one scenario),
by one call: the rows are independent (`decide_parallel` spreads them over threads with `prange`),
and each does exactly the work of its own agents. Every formula is the one documented in rule.py;
the forecast threat test runs the exact oriented-box (SAT) test on every (profile, eligible agent,
check) triple whose bounding circles meet, so no overlap is missed (the NumPy formulation it
replaced, kept as the test oracle, is compared step by step in tests/unit/expert/test_kernel.py).
Arithmetic is float64 inside; actions leave as float32. Compiled once per machine (`cache=True`,
a few seconds on first use). The PID memory arrays are updated in place; nothing else is written
but the `out_*` arrays.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from alignadv.sim.route_kernel import segment_at

VEHICLE = 1  # AgentType.VEHICLE (checked in pack_params)
NO_HIT = np.iinfo(np.int32).max

SIM_FIELDS = (
    "dt", "md_length", "md_width", "max_accel", "brake_gain", "max_speed", "max_steer", "wheelbase", "rear", "span",
)  # fmt: skip
"""The kernel's simulator constants (from SimConfig, `pack_params`), next to every scalar ExpertConfig field."""


def _expert_fields() -> tuple[str, ...]:
    from dataclasses import fields

    from alignadv.expert.config import ExpertConfig

    default = ExpertConfig()
    return tuple(f.name for f in fields(ExpertConfig) if isinstance(getattr(default, f.name), int | float))


KernelParams = namedtuple("KernelParams", _expert_fields() + SIM_FIELDS)  # type: ignore[misc]
"""The kernel's constants by name (numba reads namedtuples natively): generated from ExpertConfig, so a new
scalar field reaches the kernel without an index table (tests/unit/expert/test_kernel.py checks the mapping)."""


def pack_params(config, sim) -> tuple[float, ...]:
    """KernelParams of an ExpertConfig and a SimConfig, all floats (the kernel's only constants)."""
    from alignadv.scenario.types import AgentType
    from alignadv.sim.route import ROW_SPAN_M

    assert int(AgentType.VEHICLE) == VEHICLE
    v = sim.vehicle
    names: tuple[str, ...] = KernelParams._fields
    values: dict[str, float] = {n: float(getattr(config, n)) for n in names if n not in SIM_FIELDS}
    values.update(
        dt=sim.dt, md_length=v.metadrive_length, md_width=v.metadrive_width, max_accel=v.max_acceleration,
        brake_gain=v.brake_gain, max_speed=v.max_speed, max_steer=v.max_steering, wheelbase=v.wheelbase,
        rear=v.rear_to_center, span=ROW_SPAN_M,
    )  # fmt: skip
    return KernelParams(**{k: float(x) for k, x in values.items()})


@njit(cache=True, inline="always")
def _wrap(a: float) -> float:
    """Radians to [-pi, pi) (scenario.types.wrap_angle)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _route_point(rw, s, seg_start, seg_dir, seg_cum, seg_heading, count, flat_end, nseg, span):
    """(x, y, heading) on the reference line of route row `rw` at arclength s (context.route_points)."""
    idx = segment_at(flat_end, count, rw, nseg, span, s)
    along = np.float32(s) - seg_cum[rw, idx]
    return (
        seg_start[rw, idx, 0] + along * seg_dir[rw, idx, 0],
        seg_start[rw, idx, 1] + along * seg_dir[rw, idx, 1],
        seg_heading[rw, idx],
    )


@njit(cache=True, inline="always")
def _sat(dx, dy, c1, s1, hl1, hw1, c2, s2, hl2, hw2):
    """Oriented boxes overlap (geometry.sat_overlap): (dx, dy) = centre2 − centre1."""
    ac = abs(c1 * c2 + s1 * s2)
    as_ = abs(c1 * s2 - s1 * c2)
    if abs(dx * c1 + dy * s1) >= hl1 + hl2 * ac + hw2 * as_:
        return False
    if abs(dy * c1 - dx * s1) >= hw1 + hl2 * as_ + hw2 * ac:
        return False
    if abs(dx * c2 + dy * s2) >= hl2 + hl1 * ac + hw1 * as_:
        return False
    return not abs(dy * c2 - dx * s2) >= hw2 + hl1 * as_ + hw1 * ac


@njit(cache=True, inline="always")
def _arc(x, y, heading, v, kappa, a, tau, v_top):
    """Constant-curvature bicycle forecast at time tau under acceleration a (forecast.arc_forecast)."""
    v_cap = max(v_top, v)
    if a > 0:
        t_sat = (v_cap - v) / max(a, 1e-6)
    elif a < 0:
        t_sat = v / max(-a, 1e-6)
    else:
        t_sat = math.inf
    t1 = min(tau, t_sat)
    dist = v * t1 + 0.5 * a * t1 * t1 + (v_cap * (tau - t1) if a > 0 else 0.0)
    dpsi = kappa * dist
    half = 0.5 * dpsi
    chord = dist * (math.sin(half) / half if half != 0.0 else 1.0)
    direction = heading + half
    return x + chord * math.cos(direction), y + chord * math.sin(direction), heading + dpsi


@njit(cache=True)
def _threat(
    rw,
    t,
    last,
    x,
    y,
    heading,
    v,
    kappa,
    a,
    eligible_b,
    agent_xy,
    agent_heading,
    agent_valid,
    agent_half,
    agent_radius,
    hl,
    hw,
    p,
):
    """(first check with an overlap or NO_HIT, agent slot or −1) of one ego profile (forecast.detect_threats)."""
    stride = int(p.check_stride)
    checks = int(p.horizon) // stride
    n = agent_valid.shape[2]
    ego_r = math.hypot(hl, hw)
    best, who = NO_HIT, -1
    for c in range(checks):
        if c >= best:
            break
        tau = (c + 1) * stride * p.dt
        fx, fy, fh = _arc(x, y, heading, v, kappa, a, tau, p.max_speed)
        ce, se = math.cos(fh), math.sin(fh)
        step = t + (c + 1) * stride
        if step > last:
            break
        f = min(step, last)
        for m in range(n):
            if not eligible_b[m] or not agent_valid[rw, f, m]:
                continue
            dx = agent_xy[rw, f, m, 0] - fx
            dy = agent_xy[rw, f, m, 1] - fy
            reach = ego_r + agent_radius[rw, m]
            if dx * dx + dy * dy >= reach * reach:
                continue
            ah = agent_heading[rw, f, m]
            if _sat(dx, dy, ce, se, hl, hw, math.cos(ah), math.sin(ah), agent_half[rw, m, 0], agent_half[rw, m, 1]):
                return c, m
    return best, who


@njit(cache=True)
def _flow_speed(rw, f, x, y, agent_xy, agent_vel, agent_valid, agent_type, radius, q, buf):
    """q-th percentile (linear, as np.percentile) of nearby valid vehicle speeds at frame f; NaN if none."""
    n = agent_valid.shape[2]
    count = 0
    for m in range(n):
        near = math.hypot(agent_xy[rw, f, m, 0] - x, agent_xy[rw, f, m, 1] - y) < radius
        if agent_valid[rw, f, m] and agent_type[rw, m] == VEHICLE and near:
            buf[count] = math.hypot(agent_vel[rw, f, m, 0], agent_vel[rw, f, m, 1])
            count += 1
    if count == 0:
        return math.nan
    vals = np.sort(buf[:count])
    pos = (q / 100.0) * (count - 1)
    lo = int(math.floor(pos))  # noqa: RUF046 (an int in numba too)
    hi = min(lo + 1, count - 1)
    frac = pos - lo
    return vals[lo] * (1.0 - frac) + (vals[hi] * frac if frac > 0 else 0.0)


def _decide(
    rows,
    t,
    steps,
    ego_xy,
    heading,
    speed,
    steering,
    route_long,
    eligible,
    agent_xy,
    agent_heading,
    agent_vel,
    agent_valid,
    agent_half,
    agent_radius,
    agent_type,
    last_frame,
    seg_start,
    seg_dir,
    seg_cum,
    seg_heading,
    route_count,
    flat_end,
    log_long,
    light_long,
    light_red,
    speed_int,
    heading_int,
    last_alpha,
    stopping,
    p,
    out_action,
    out_target,
    out_mode,
):
    """π_expert for every environment b (module docstring); writes out_action [B, 2], out_target, out_mode."""
    nseg = seg_cum.shape[1]
    dt = p.dt
    stride = int(p.check_stride)
    lead = int(round(p.pace_lead / dt))  # noqa: RUF046
    n_curve = int(math.floor((p.curve_lookahead + 1e-3) / p.curve_spacing)) + 1  # noqa: RUF046
    hl = 0.5 * p.md_length + p.box_margin
    hw = 0.5 * p.md_width + p.box_margin
    ratio = p.rear / p.wheelbase
    for b in prange(len(rows)):
        rw = rows[b]
        last = last_frame[rw]
        tb = t[b]
        f0 = min(tb, last)
        x, y, h, v = float(ego_xy[b, 0]), float(ego_xy[b, 1]), float(heading[b]), float(speed[b])
        if steps[b] == 0:
            speed_int[b], heading_int[b], last_alpha[b], stopping[b] = 0.0, 0.0, 0.0, False
        # ---- threats: keep-speed and full-throttle forecasts at the current curvature
        tan_d = math.tan(steering[b] * p.max_steer)
        tan_b = ratio * tan_d
        kappa = tan_d / (p.wheelbase * math.sqrt(1.0 + tan_b * tan_b))
        elig = eligible[b]
        first0, agent0 = _threat(
            rw, tb, last, x, y, h, v, kappa, 0.0, elig,
            agent_xy, agent_heading, agent_valid, agent_half, agent_radius, hl, hw, p,
        )  # fmt: skip
        brake = evade = False
        if first0 != NO_HIT and (first0 + 1) * stride * dt <= p.emergency_time:
            m = agent0
            cs, sn = math.cos(h), math.sin(h)
            x_rel = (agent_xy[rw, f0, m, 0] - x) * cs + (agent_xy[rw, f0, m, 1] - y) * sn
            ahead = min(tb + stride, last)
            vx = (agent_xy[rw, ahead, m, 0] - agent_xy[rw, f0, m, 0]) / (stride * dt)
            vy = (agent_xy[rw, ahead, m, 1] - agent_xy[rw, f0, m, 1]) / (stride * dt)
            v_rel = vx * cs + vy * sn - v
            rear = agent_valid[rw, f0, m] and x_rel < -hl and v_rel > p.rear_closing_speed
            brake = not rear
            if rear:  # is the path ahead clear under full throttle (nobody, or only the same rear agent)?
                first1, agent1 = _threat(
                    rw, tb, last, x, y, h, v, kappa, p.max_accel, elig,
                    agent_xy, agent_heading, agent_valid, agent_half, agent_radius, hl, hw, p,
                )  # fmt: skip
                evade = first1 == NO_HIT or agent1 == agent0
        # ---- red light ahead on the route
        red = math.inf
        for s in range(light_long.shape[1]):
            gap = light_long[rw, s] - route_long[b] - 0.5 * p.md_length - p.stop_margin
            if not light_red[rw, tb, s] or not (gap > -p.stop_margin) or not (gap < p.light_lookahead):
                continue
            if v * v / (2.0 * max(gap, 1e-3)) <= p.max_stop_deceleration or stopping[b]:
                red = min(red, math.sqrt(2.0 * p.stop_deceleration * max(gap, 0.0)))
        stopping[b] = red < math.inf
        # ---- reference speed: max(v_dyn, v_pace), the intersection limit, v_max
        buf = np.empty(agent_valid.shape[2], np.float64)
        v_dyn = _flow_speed(
            rw, f0, x, y, agent_xy, agent_vel, agent_valid, agent_type, p.perception_radius, p.flow_percentile, buf
        )
        future = min(tb + lead, last)
        v_pace = max(log_long[rw, future] - route_long[b], 0.0) / p.pace_lead
        v_ref = v_pace if math.isnan(v_dyn) else max(v_dyn, v_pace)
        px0 = py0 = dx0 = dy0 = 0.0
        turn = False
        for j in range(n_curve):
            qx, qy, _ = _route_point(
                rw,
                route_long[b] + j * p.curve_spacing,
                seg_start,
                seg_dir,
                seg_cum,
                seg_heading,
                route_count,
                flat_end,
                nseg,
                p.span,
            )
            if j > 0:
                ddx, ddy = qx - px0, qy - py0
                norm = max(math.hypot(ddx, ddy), 1e-6)
                ddx, ddy = ddx / norm, ddy / norm
                if j > 1 and ddx * dx0 + ddy * dy0 < p.curve_cos:
                    turn = True
                dx0, dy0 = ddx, ddy
            px0, py0 = qx, qy
        if turn:
            v_ref = min(v_ref, p.intersection_speed)
        target = min(min(v_ref, p.v_max), red)
        if evade:
            target, mode = p.v_max, 2
        elif brake:
            target, mode = 0.0, 1
        else:
            mode = 3 if red < math.inf else 0
        out_target[b], out_mode[b] = target, mode
        # ---- longitudinal PID -> acceleration
        err = target - v
        speed_int[b] = min(max(speed_int[b] + err * dt, -p.long_integral_limit), p.long_integral_limit)
        accel = p.long_kp * err + p.long_ki * speed_int[b]
        if target <= 0.05:
            accel = min(accel, -1.0)
        accel = min(max(accel, -p.max_brake), p.max_accel)
        # ---- lateral PID on the heading error to the look-ahead point -> steering
        look = max(p.min_lookahead, v * p.lookahead_time)
        qx, qy, _ = _route_point(
            rw, route_long[b] + look, seg_start, seg_dir, seg_cum, seg_heading, route_count, flat_end, nseg, p.span
        )
        rx, ry = qx - x, qy - y
        dist = max(math.hypot(rx, ry), 1.0)
        alpha = _wrap(math.atan2(ry, rx) - h)
        heading_int[b] = min(max(heading_int[b] + alpha * dt, -p.lat_integral_limit), p.lat_integral_limit)
        d_alpha = 0.0 if steps[b] == 0 else (alpha - last_alpha[b]) / dt
        last_alpha[b] = alpha
        k_cmd = p.lat_kp * 2.0 * math.sin(alpha) / dist
        lr_k = min(max(p.rear * k_cmd, -0.99), 0.99)
        steer = math.atan(k_cmd * p.wheelbase / math.sqrt(1.0 - lr_k * lr_k)) / p.max_steer
        steer = min(max(steer, -1.0), 1.0)
        steer += (p.lat_ki * heading_int[b] + p.lat_kd * d_alpha) / p.max_steer
        out_action[b, 0] = min(max(steer, -1.0), 1.0)
        # throttle_for_acceleration
        if accel >= 0:
            out_action[b, 1] = min(max(accel / p.max_accel, 1e-6), 1.0)
        else:
            out_action[b, 1] = min(max(accel / p.brake_gain, -1.0), -1e-7)


decide = njit(cache=True)(_decide)
"""π_expert on one thread (the rows in order)."""
decide_parallel = njit(cache=True, parallel=True)(_decide)
"""π_expert with the rows spread over numba's threads: worth it from a few hundred rows on an idle machine;
on a loaded one the threads' barrier waits cost more than the work (benchmarks/bench_expert.py)."""
