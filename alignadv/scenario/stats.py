"""Interaction statistics of a scenario: who could be the adversary, how close traffic gets.

The exact definitions live here because other parts of the system test against them (the
procedural synthesiser asserts that >= 80 % of its scenarios have `vehicles_near_path > 0`), and
CAT-style generation (ANCHORS.md) picks its adversary with `adversary_candidate`.

Definitions (all distances in metres, scenario frame; "future" means frames after `current_index`):

* **SDC future path**: the polyline through the SDC's positions at its valid frames
  `t >= current_index` (consecutive duplicates dropped; a single point if the SDC never moves).
* **path distance of an agent**: the minimum, over the agent's valid frames `t > current_index`,
  of the distance from its centre to the SDC future path (point-to-segment, not point-to-vertex);
  +inf when the agent has no valid future frame. It is a distance to the *path*, not to the SDC
  at the same time: it measures whose route crosses or runs along the ego's.
* **near path**: path distance <= `NEAR_PATH_RADIUS_M` (20 m).
* **adversary candidate**: the first VEHICLE in `objects_of_interest` that is not the SDC and is
  valid at `current_index`; otherwise the non-SDC VEHICLE valid at `current_index` with the smallest
  path distance, ties (equal to the millimetre) broken by the earliest frame attaining it, then by
  the lowest agent index; None if no non-SDC vehicle is valid at `current_index`.

Everything is vectorised over agents and frames (no Python loop over frames). Pure functions,
no I/O.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import AgentType, Scenario

NEAR_PATH_RADIUS_M: float = 20.0
"""Metres: an agent whose future comes this close to the SDC future path counts as interacting."""

TIE_RESOLUTION_M: float = 1e-3
"""Metres: path distances equal after rounding to this resolution are ties (broken by time)."""

_CHUNK_ELEMENTS = 1 << 20
"""Points x segments evaluated per block in `point_polyline_distance` (bounds temporaries to ~8 MB each)."""


# --------------------------------------------------------------------------------------------
# geometry


def point_polyline_distance(points: NDArray[Any], polyline: NDArray[Any]) -> NDArray[np.float64]:
    """Euclidean distance from each point to a polyline.

    points:   float[P, 2], metres.
    polyline: float[K, 2], metres, K >= 1 (a single point is allowed).
    returns:  float64[P], metres; +inf for every point when the polyline is empty.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    line = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    if len(line) == 0:
        return np.full(len(pts), np.inf)
    if len(line) == 1:
        return np.linalg.norm(pts - line[0], axis=1)
    ax, ay = line[:-1, 0], line[:-1, 1]  # segment starts [K-1]
    dx, dy = np.diff(line[:, 0]), np.diff(line[:, 1])  # segment vectors [K-1]
    seg_len2 = dx * dx + dy * dy
    # segments shorter than 1 um are points: 1 / (tiny length^2) would overflow to inf and give NaN
    inv_len2 = np.divide(1.0, seg_len2, out=np.zeros_like(seg_len2), where=seg_len2 > 1e-12)
    out = np.empty(len(pts))
    step = max(1, _CHUNK_ELEMENTS // len(dx))
    for lo in range(0, len(pts), step):  # blocks of points, not frames: bounds the [p, K-1] temporaries
        rx = pts[lo : lo + step, 0:1] - ax  # [p, K-1]
        ry = pts[lo : lo + step, 1:2] - ay
        t = np.clip((rx * dx + ry * dy) * inv_len2, 0.0, 1.0)  # projection onto each segment
        rx -= t * dx
        ry -= t * dy
        out[lo : lo + step] = np.sqrt((rx * rx + ry * ry).min(axis=1))
    return out


def sdc_future_path(s: Scenario) -> NDArray[np.float64]:
    """The SDC future path: float64[K, 2], metres, SDC positions at valid frames t >= current_index.

    Consecutive duplicate points (a standing SDC) are dropped; K >= 1 because the SDC is valid at
    `current_index` by the Scenario contract.
    """
    sdc = s.sdc_index
    valid = s.agents.valid[sdc, s.current_index :]
    path = s.agents.position[sdc, s.current_index :][valid].astype(np.float64)
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-6
    return path[keep]


def future_path_distances(s: Scenario, agent_indices: NDArray[Any] | None = None) -> NDArray[np.float64]:
    """Distance of each agent's future positions to the SDC future path.

    agent_indices: int[M], agents to evaluate (default: all N).
    returns:       float64[M, T - current_index - 1], metres; +inf at frames where the agent is
                   not valid. Column j is frame current_index + 1 + j.
    """
    idx = np.arange(s.num_agents) if agent_indices is None else np.asarray(agent_indices, dtype=np.int64)
    first = s.current_index + 1
    pos = s.agents.position[idx, first:]  # [M, F, 2]
    valid = s.agents.valid[idx, first:]  # [M, F]
    dist = np.full(valid.shape, np.inf)
    dist[valid] = point_polyline_distance(pos[valid], sdc_future_path(s))
    return dist


# --------------------------------------------------------------------------------------------
# adversary candidate


def _other_vehicles(s: Scenario) -> NDArray[np.int64]:
    """Indices int64[V] of the VEHICLE agents other than the SDC."""
    is_vehicle = s.agents.type == AgentType.VEHICLE
    is_vehicle[s.sdc_index] = False
    return np.flatnonzero(is_vehicle)


def _closest_to_path(indices: NDArray[np.int64], dist: NDArray[np.float64]) -> tuple[int, float] | tuple[None, float]:
    """Pick from `indices` (int[V]) with path distances `dist` (float64[V, F]) per the module rule."""
    if len(indices) == 0:
        return None, math.inf
    quantised = np.round(dist / TIE_RESOLUTION_M)  # inf stays inf
    best_q = quantised.min(axis=1) if dist.shape[1] else np.full(len(indices), np.inf)
    first_frame = quantised.argmin(axis=1) if dist.shape[1] else np.zeros(len(indices), dtype=np.int64)
    order = np.lexsort((indices, first_frame, best_q))  # last key is primary
    pick = int(order[0])
    exact = float(dist[pick].min()) if dist.shape[1] else math.inf
    return int(indices[pick]), exact


def adversary_candidate(s: Scenario) -> int | None:
    """Agent index of the adversary candidate (module docstring), or None.

    The first non-SDC VEHICLE of `objects_of_interest` valid at `current_index`; else the non-SDC
    vehicle valid at `current_index` whose future comes closest to the SDC future path.
    """
    return _candidate(s)[0]


def _candidate(
    s: Scenario, vehicles: NDArray[np.int64] | None = None, dist: NDArray[np.float64] | None = None
) -> tuple[int | None, bool]:
    """(candidate index or None, whether it came from objects_of_interest).

    vehicles, dist: optional precomputed `_other_vehicles(s)` and their `future_path_distances`.
    """
    ci, sdc = s.current_index, s.sdc_index
    types, valid = s.agents.type, s.agents.valid
    for i in s.objects_of_interest:
        if i != sdc and types[i] == AgentType.VEHICLE and valid[i, ci]:
            return int(i), True
    if vehicles is None or dist is None:
        vehicles = _other_vehicles(s)
        dist = future_path_distances(s, vehicles)
    alive = valid[vehicles, ci]
    index, _ = _closest_to_path(vehicles[alive], dist[alive])
    return index, False


# --------------------------------------------------------------------------------------------
# per-scenario statistics


@dataclass(frozen=True)
class InteractionStats:
    """Interaction statistics of one scenario (definitions in the module docstring).

    Counts by AgentType include the SDC (a VEHICLE); `num_other` counts OTHER and UNSET.
    Distances are metres and +inf when undefined (no such agent / no common valid frame);
    `to_dict` turns +inf into None for JSON.

    vehicles_near_path:          non-SDC vehicles with path distance <= 20 m.
    min_vehicle_path_distance_m: smallest path distance of any non-SDC vehicle.
    adversary_index / _id:       the adversary candidate (None if none).
    adversary_from_interest:     the candidate came from `objects_of_interest`.
    adversary_path_distance_m:   the candidate's path distance.
    min_sdc_agent_distance_m:    min over frames (both valid) of the SDC-to-agent centre distance,
                                 over every other agent of any type.
    sdc_path_length_m:           summed displacement between consecutive valid SDC frames (whole log).
    sdc_mean_speed_mps / max:    |velocity| of the SDC over its valid frames, m/s.
    duration_s:                  (T - 1) * dt.
    road_family:                 Scenario.road_family (metadata, else "real" / "unknown" for synthetic).
    """

    scenario_id: str
    source: str
    road_family: str
    num_frames: int
    duration_s: float
    num_agents: int
    num_vehicles: int
    num_pedestrians: int
    num_cyclists: int
    num_other: int
    num_lanes: int
    num_traffic_lights: int
    vehicles_near_path: int
    min_vehicle_path_distance_m: float
    adversary_index: int | None
    adversary_id: str | None
    adversary_from_interest: bool
    adversary_path_distance_m: float
    min_sdc_agent_distance_m: float
    sdc_path_length_m: float
    sdc_mean_speed_mps: float
    sdc_max_speed_mps: float

    @property
    def has_vehicle_near_path(self) -> bool:
        """Some non-SDC vehicle comes within 20 m of the SDC future path."""
        return self.vehicles_near_path > 0

    @property
    def candidate_near_path(self) -> bool:
        """The adversary candidate comes within 20 m of the SDC future path."""
        return self.adversary_index is not None and self.adversary_path_distance_m <= NEAR_PATH_RADIUS_M

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: non-finite floats become None."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


def _sdc_kinematics(s: Scenario) -> tuple[float, float, float]:
    """(path length m, mean speed m/s, max speed m/s) of the SDC over its valid frames."""
    valid = s.agents.valid[s.sdc_index]
    pos = s.agents.position[s.sdc_index][valid].astype(np.float64)
    speed = np.linalg.norm(s.agents.velocity[s.sdc_index][valid].astype(np.float64), axis=1)
    length = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()) if len(pos) > 1 else 0.0
    return length, float(speed.mean()), float(speed.max())


def min_sdc_agent_distance(s: Scenario) -> float:
    """Metres: min centre distance between the SDC and any other agent over frames where both are valid."""
    others = np.delete(np.arange(s.num_agents), s.sdc_index)
    if len(others) == 0:
        return math.inf
    delta = s.agents.position[others].astype(np.float64) - s.agents.position[s.sdc_index][None].astype(np.float64)
    both = s.agents.valid[others] & s.agents.valid[s.sdc_index][None]  # [N-1, T]
    if not both.any():
        return math.inf
    return float(np.linalg.norm(delta[both], axis=1).min())


def interaction_stats(s: Scenario) -> InteractionStats:
    """Compute `InteractionStats` for one scenario (vectorised; ~ms for a Waymo log)."""
    types = s.agents.type
    vehicles = _other_vehicles(s)
    dist = future_path_distances(s, vehicles)  # [V, F]
    per_vehicle = dist.min(axis=1, initial=math.inf)  # [V]
    index, from_interest = _candidate(s, vehicles, dist)
    cand_dist = math.inf
    if index is not None:
        cand_dist = float(future_path_distances(s, np.array([index])).min(initial=math.inf))
    length, mean_speed, max_speed = _sdc_kinematics(s)
    return InteractionStats(
        scenario_id=s.id,
        source=s.source,
        road_family=s.road_family,
        num_frames=s.num_frames,
        duration_s=float(s.duration),
        num_agents=s.num_agents,
        num_vehicles=int(np.count_nonzero(types == AgentType.VEHICLE)),
        num_pedestrians=int(np.count_nonzero(types == AgentType.PEDESTRIAN)),
        num_cyclists=int(np.count_nonzero(types == AgentType.CYCLIST)),
        num_other=int(np.count_nonzero(np.isin(types, (AgentType.OTHER, AgentType.UNSET)))),
        num_lanes=len(s.map.lanes),
        num_traffic_lights=len(s.traffic_lights),
        vehicles_near_path=int(np.count_nonzero(per_vehicle <= NEAR_PATH_RADIUS_M)),
        min_vehicle_path_distance_m=float(per_vehicle.min(initial=math.inf)),
        adversary_index=index,
        adversary_id=None if index is None else s.agents.ids[index],
        adversary_from_interest=from_interest,
        adversary_path_distance_m=cand_dist,
        min_sdc_agent_distance_m=min_sdc_agent_distance(s),
        sdc_path_length_m=length,
        sdc_mean_speed_mps=mean_speed,
        sdc_max_speed_mps=max_speed,
    )


# --------------------------------------------------------------------------------------------
# aggregate


def _mean(values: list[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def _pct(flags: list[bool]) -> float | None:
    return 100.0 * sum(flags) / len(flags) if flags else None


def summarize(scenarios: Iterable[Scenario | InteractionStats]) -> dict[str, Any]:
    """Aggregate statistics of a scenario set (Scenarios or precomputed InteractionStats).

    Returns a JSON-ready dict: `num_scenarios`; `road_families` and `sources` (name -> count);
    means of agent counts, frames, duration (s), SDC path length (m) and speed (m/s); percentages
    (0-100) of scenarios with a vehicle near the SDC path (`pct_vehicle_near_path`), with a
    candidate (`pct_with_candidate`) and with the candidate near the path (`pct_candidate_near_path`).
    Means skip +inf values; every mean/percentage is None for an empty set.
    """
    rows = [x if isinstance(x, InteractionStats) else interaction_stats(x) for x in scenarios]
    mean = {
        f"mean_{key}": _mean([float(getattr(r, attr)) for r in rows])
        for key, attr in (
            ("agents", "num_agents"),
            ("vehicles", "num_vehicles"),
            ("pedestrians", "num_pedestrians"),
            ("cyclists", "num_cyclists"),
            ("other", "num_other"),
            ("lanes", "num_lanes"),
            ("traffic_lights", "num_traffic_lights"),
            ("frames", "num_frames"),
            ("duration_s", "duration_s"),
            ("vehicles_near_path", "vehicles_near_path"),
            ("candidate_path_distance_m", "adversary_path_distance_m"),
            ("min_sdc_agent_distance_m", "min_sdc_agent_distance_m"),
            ("sdc_path_length_m", "sdc_path_length_m"),
            ("sdc_mean_speed_mps", "sdc_mean_speed_mps"),
        )
    }
    return {
        "num_scenarios": len(rows),
        "near_path_radius_m": NEAR_PATH_RADIUS_M,
        "road_families": dict(sorted(Counter(r.road_family for r in rows).items())),
        "sources": dict(sorted(Counter(r.source for r in rows).items())),
        "total_agents": sum(r.num_agents for r in rows),
        "total_duration_s": float(sum(r.duration_s for r in rows)),
        **mean,
        "pct_vehicle_near_path": _pct([r.has_vehicle_near_path for r in rows]),
        "pct_with_candidate": _pct([r.adversary_index is not None for r in rows]),
        "pct_candidate_near_path": _pct([r.candidate_near_path for r in rows]),
        "pct_candidate_from_interest": _pct([r.adversary_from_interest for r in rows]),
    }
