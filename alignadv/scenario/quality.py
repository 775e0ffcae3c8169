"""Data-quality checks of scenario logs: overlapping boxes and physically implausible motion.

Run on every synthesised set (where every count must be zero; the synthesiser rejects a draw that
fails) and on real imported logs (where they are reported as rates: real tracks carry perception
noise, reversing cars and overlapping pedestrian groups). The checks, over consecutive valid frames
(t, t+1) of one agent unless stated otherwise:

* overlap: two valid agent boxes (all types but OTHER, i.e. static cones/barriers) intersect in one
  frame (oriented-box SAT, `alignadv.geometry`), counted per (frame, pair);
* acceleration: d|v|/dt outside [ACCEL_MIN, ACCEL_MAX] for vehicles and cyclists;
* yaw rate: |d heading/dt| above min(YAW_RATE_MAX, KAPPA_MAX * v + YAW_RATE_TOL) for vehicles moving
  at >= YAW_MIN_SPEED (a car cannot turn tighter than ~4 m radius: yaw rate = kappa v);
* heading: |heading - atan2(vy, vx)| above HEADING_TOL for vehicles/cyclists at >= HEADING_MIN_SPEED;
* teleport: a step displacement above MAX_STEP_M (45 m/s for 0.1 s) for any agent;
* velocity mismatch: |displacement / dt - mean velocity| above VEL_TOL + VEL_REL_TOL * speed.

Pure NumPy, vectorised over agents and frames (the overlap test in frame blocks to bound memory);
never modifies or drops data.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.geometry import boxes_overlap, wrap_angle
from alignadv.scenario.types import AgentType, Scenario

ACCEL_MIN: float = -8.0
"""m/s^2: hardest plausible braking (ABS emergency stop on dry asphalt ~ -8 to -9 m/s^2)."""
ACCEL_MAX: float = 4.0
"""m/s^2: strongest plausible acceleration of road vehicles in traffic."""
YAW_RATE_MAX: float = 1.5
"""rad/s: yaw-rate ceiling for vehicles (a tight urban turn at 5 m/s with 4 m radius is 1.25 rad/s)."""
KAPPA_MAX: float = 0.25
"""1/m: tightest path curvature of a vehicle (turning radius 4 m; passenger cars are ~5 m)."""
YAW_RATE_TOL: float = 0.1
"""rad/s: allowance added to kappa_max * v for heading quantisation and noise."""
YAW_MIN_SPEED: float = 0.5
"""m/s: below this mean speed a vehicle's heading change is not judged (standstill)."""
HEADING_TOL: float = 0.35
"""rad (20 degrees): largest heading/velocity-direction difference of a forward-moving vehicle."""
HEADING_MIN_SPEED: float = 2.0
"""m/s: heading consistency is judged only above this speed (velocity direction is noise below)."""
MAX_STEP_M: float = 4.5
"""Metres per 0.1 s frame: 45 m/s (162 km/h), above any vehicle in urban or highway logs."""
VEL_TOL: float = 1.0
"""m/s: allowed difference between displacement/dt and the mean logged velocity ..."""
VEL_REL_TOL: float = 0.1
"""... plus this fraction of the speed."""
_FRAME_BLOCK = 16
"""Frames per block in the overlap test (bounds the [frames, N, N] distance array)."""


@dataclass(frozen=True)
class QualityReport:
    """Counts of one scenario. `*_samples` are how many were judged, `*_violations` how many failed.

    overlaps: (frame, pair) overlaps; overlap_pairs: distinct pairs; vehicle_overlaps: of those
    frames where both agents are vehicles; worst_*: the most extreme value seen (units as checked).
    """

    scenario_id: str
    source: str
    num_agents: int
    num_frames: int
    overlaps: int
    overlap_pairs: int
    vehicle_overlaps: int
    accel_samples: int
    accel_violations: int
    yaw_samples: int
    yaw_violations: int
    heading_samples: int
    heading_violations: int
    step_samples: int
    teleports: int
    velocity_mismatches: int
    worst_accel_mps2: float
    worst_yaw_rate_radps: float
    worst_step_m: float

    @property
    def ok(self) -> bool:
        """No check failed (what a synthesised scenario must satisfy)."""
        return not any(self.failures().values())

    def failures(self) -> dict[str, int]:
        return {
            "overlaps": self.overlaps,
            "accel_violations": self.accel_violations,
            "yaw_violations": self.yaw_violations,
            "heading_violations": self.heading_violations,
            "teleports": self.teleports,
            "velocity_mismatches": self.velocity_mismatches,
        }

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _pairs_valid(valid: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """bool[N, T-1]: agent valid at t and t+1."""
    return valid[:, :-1] & valid[:, 1:]


def _static(pos: NDArray[np.float64], hd: NDArray[np.float64], valid: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """bool[M]: agents whose pose is identical in all their valid frames (parked cars in synthetic logs)."""
    first = np.argmax(valid, axis=1)
    rows = np.arange(len(pos))
    same = (np.abs(pos - pos[rows, first][:, None]).max(axis=2) == 0.0) & (hd == hd[rows, first][:, None])
    return np.asarray(np.where(valid, same, True).all(axis=1), dtype=bool)


def _block_hits(pos: NDArray[np.float64], hd: NDArray[np.float64], size: NDArray[np.float64], valid: NDArray[np.bool_],
                reach: NDArray[np.float64], rows: NDArray[np.int64]) -> NDArray[np.int64]:  # fmt: skip
    """Overlapping pairs int64[H, 2], one row per (frame, pair): each agent i in `rows` against every
    other agent, each unordered pair once (j > i when j is in `rows` too)."""
    hits: list[NDArray[np.int64]] = []
    in_rows = np.zeros(len(pos), dtype=bool)
    in_rows[rows] = True
    for t0 in range(0, pos.shape[1], _FRAME_BLOCK):
        p, v = pos[:, t0 : t0 + _FRAME_BLOCK], valid[:, t0 : t0 + _FRAME_BLOCK]  # [M, b, 2], [M, b]
        d = np.linalg.norm(p[rows][:, None] - p[None, :], axis=-1)  # [R, M, b]
        near = (d < (reach[rows][:, None] + reach[None, :])[..., None]) & v[rows][:, None] & v[None, :]
        # each unordered pair once: j > i among rows, every j outside rows
        order = rows[:, None] < np.arange(len(pos))[None, :]
        near &= (order | ~in_rows[None, :])[..., None]
        a, j, t = np.nonzero(near)
        i, tt = rows[a], t + t0
        hit = boxes_overlap(pos[i, tt], hd[i, tt], size[i], pos[j, tt], hd[j, tt], size[j])
        hits.append(np.stack([i[hit], j[hit]], axis=1))
    return np.concatenate(hits) if hits else np.zeros((0, 2), dtype=np.int64)


def overlap_counts(s: Scenario) -> tuple[int, int, int]:
    """(frame-pair overlaps, distinct overlapping pairs, vehicle-vehicle frame-pair overlaps).

    Moving agents are tested frame by frame against all others; pairs of static agents (identical
    pose in every valid frame) once, weighted by their common valid frames.
    """
    a = s.agents
    keep = np.flatnonzero((a.type != AgentType.OTHER) & a.valid.any(axis=1))
    if len(keep) < 2:
        return 0, 0, 0
    pos, hd, valid = a.position[keep].astype(np.float64), a.heading[keep].astype(np.float64), a.valid[keep]
    size = a.size[keep, :2].astype(np.float64)
    reach = 0.5 * np.hypot(size[:, 0], size[:, 1])  # [M] half diagonal
    static = _static(pos, hd, valid)
    both = _block_hits(pos, hd, size, valid, reach, np.flatnonzero(~static))
    si = np.flatnonzero(static)
    if len(si) > 1:
        first = np.argmax(valid[si], axis=1)
        ctr, yaw = pos[si, first], hd[si, first]
        i, j = np.triu_indices(len(si), 1)
        common = (valid[si[i]] & valid[si[j]]).sum(axis=1)
        near = (np.linalg.norm(ctr[i] - ctr[j], axis=1) < reach[si[i]] + reach[si[j]]) & (common > 0)
        i, j, common = i[near], j[near], common[near]
        hit = boxes_overlap(ctr[i], yaw[i], size[si[i]], ctr[j], yaw[j], size[si[j]])
        pairs = np.stack([si[i[hit]], si[j[hit]]], axis=1)
        both = np.concatenate([both, np.repeat(pairs, common[hit], axis=0)])
    is_vehicle = a.type[keep] == AgentType.VEHICLE
    veh = int(np.count_nonzero(is_vehicle[both[:, 0]] & is_vehicle[both[:, 1]])) if len(both) else 0
    return len(both), len(np.unique(both, axis=0)) if len(both) else 0, veh


def _kinematics(s: Scenario) -> dict[str, Any]:
    """Acceleration, yaw-rate, heading, teleport and velocity-consistency counts."""
    a, dt = s.agents, s.dt
    pos, vel, hd = a.position.astype(np.float64), a.velocity.astype(np.float64), a.heading.astype(np.float64)
    both = _pairs_valid(a.valid)
    speed = np.linalg.norm(vel, axis=-1)  # [N, T]
    vehicle = (a.type == AgentType.VEHICLE)[:, None]
    rider = vehicle | (a.type == AgentType.CYCLIST)[:, None]
    accel = np.diff(speed, axis=1) / dt
    acc_mask = both & rider
    mean_speed = 0.5 * (speed[:, :-1] + speed[:, 1:])
    yaw = np.abs(wrap_angle(np.diff(hd, axis=1))) / dt
    yaw_mask = both & vehicle & (mean_speed >= YAW_MIN_SPEED)
    yaw_bound = np.minimum(YAW_RATE_MAX, KAPPA_MAX * mean_speed + YAW_RATE_TOL)
    head_mask = a.valid & rider & (speed >= HEADING_MIN_SPEED)
    head_err = np.abs(wrap_angle(hd - np.arctan2(vel[..., 1], vel[..., 0])))
    step = np.linalg.norm(np.diff(pos, axis=1), axis=-1)
    mismatch = np.linalg.norm(np.diff(pos, axis=1) / dt - 0.5 * (vel[:, :-1] + vel[:, 1:]), axis=-1)
    mism_bound = VEL_TOL + VEL_REL_TOL * mean_speed
    return {
        "accel_samples": int(acc_mask.sum()),
        "accel_violations": int((acc_mask & ((accel < ACCEL_MIN) | (accel > ACCEL_MAX))).sum()),
        "yaw_samples": int(yaw_mask.sum()),
        "yaw_violations": int((yaw_mask & (yaw > yaw_bound)).sum()),
        "heading_samples": int(head_mask.sum()),
        "heading_violations": int((head_mask & (head_err > HEADING_TOL)).sum()),
        "step_samples": int(both.sum()),
        "teleports": int((both & (step > MAX_STEP_M)).sum()),
        "velocity_mismatches": int((both & (step <= MAX_STEP_M) & (mismatch > mism_bound)).sum()),
        "worst_accel_mps2": float(np.abs(accel[acc_mask]).max(initial=0.0)),
        "worst_yaw_rate_radps": float(yaw[yaw_mask].max(initial=0.0)),
        "worst_step_m": float(step[both].max(initial=0.0)),
    }


def check_scenario(s: Scenario) -> QualityReport:
    """All checks of the module docstring on one scenario (a few ms for a synthesised log)."""
    overlaps, pairs, vehicle = overlap_counts(s)
    return QualityReport(
        scenario_id=s.id,
        source=s.source,
        num_agents=s.num_agents,
        num_frames=s.num_frames,
        overlaps=overlaps,
        overlap_pairs=pairs,
        vehicle_overlaps=vehicle,
        **_kinematics(s),
    )


def summarize_quality(reports: Iterable[QualityReport]) -> dict[str, Any]:
    """Totals, violation rates (violations / samples; overlaps per 1000 agent-frames) and failing ids."""
    rows = list(reports)
    total = {
        k: sum(getattr(r, k) for r in rows)
        for k in QualityReport.__dataclass_fields__
        if k.endswith(("samples", "violations", "overlaps", "teleports", "mismatches", "pairs"))
    }
    agent_frames = sum(r.num_agents * r.num_frames for r in rows)

    def rate(num: str, den: str) -> float | None:
        return total[num] / total[den] if total[den] else None

    return {
        "num_scenarios": len(rows),
        "num_ok": sum(r.ok for r in rows),
        "totals": total,
        "rates": {
            "overlaps_per_1000_agent_frames": 1000.0 * total["overlaps"] / agent_frames if agent_frames else None,
            "accel": rate("accel_violations", "accel_samples"),
            "yaw_rate": rate("yaw_violations", "yaw_samples"),
            "heading": rate("heading_violations", "heading_samples"),
            "teleport": rate("teleports", "step_samples"),
            "velocity_mismatch": rate("velocity_mismatches", "step_samples"),
        },
        "worst": {
            "accel_mps2": max((r.worst_accel_mps2 for r in rows), default=0.0),
            "yaw_rate_radps": max((r.worst_yaw_rate_radps for r in rows), default=0.0),
            "step_m": max((r.worst_step_m for r in rows), default=0.0),
        },
        "failing": [r.scenario_id for r in rows if not r.ok],
        "bounds": {
            "accel_mps2": [ACCEL_MIN, ACCEL_MAX],
            "yaw_rate_max_radps": YAW_RATE_MAX,
            "kappa_max_per_m": KAPPA_MAX,
            "yaw_rate_tol_radps": YAW_RATE_TOL,
            "heading_tol_rad": HEADING_TOL,
            "max_step_m": MAX_STEP_M,
            "vel_tol_mps": VEL_TOL,
            "vel_rel_tol": VEL_REL_TOL,
        },
    }
