"""Signalised four-way intersection family: left, straight and right routes on every approach.

Two signal groups (east-west, north-south) alternate with green 12-30 s, yellow 3-4 s and all-red
1.5-2.5 s; left turns are permissive (they yield to oncoming straight and right-turning traffic in
the conflict zones) and walkers cross with the parallel green. 1-2 lanes per direction; with two,
the inner lane carries left + straight and the outer straight + right. Optional curb parking.
The SDC approaches on arm 0 with a random movement. Draws from the generator; never simulates.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.families.junction import (
    RANK,
    ArmLanes,
    JunctionSpec,
    add_arm_lanes,
    add_connector,
    add_crosswalk,
    add_curbs,
    add_lots,
    add_parking,
    add_vehicle_route,
    movement,
)
from alignadv.scenario.synth.network import Network, Placement, SignalHead, SignalPlan, Source

TURN_SHARE = {"left": 0.25, "straight": 0.5, "right": 0.25}
"""Turning movement shares at an urban junction (typical counts: 15-30 % left, 15-30 % right)."""
SDC_GREEN_SHARE: float = 0.7
"""Probability that the SDC's approach gets green early in the log (so most logs cross the junction)."""
SDC_LEAD_S: float = 4.5
"""Seconds of travel between the SDC's start and the point 10-45 m before its stop line."""


def lane_movements(lanes: int, j: int) -> tuple[str, ...]:
    """Movements allowed from inbound lane j (0 = inner) of an approach with `lanes` lanes."""
    if lanes == 1:
        return ("left", "straight", "right")
    return ("left", "straight") if j == 0 else ("straight", "right")


def exit_lane(lanes: int, j: int, kind: str) -> int:
    """Outbound lane a movement from inbound lane j ends in (left -> inner, right -> outer)."""
    return 0 if kind == "left" else (lanes - 1 if kind == "right" else j)


def add_movements(
    net: Network, spec: JunctionSpec, arms: list[ArmLanes], signal_of: dict[tuple[int, int], int],
    stop_sign: set[int], rank_bonus: dict[int, float], rate: float, truck_share: float,
) -> dict[int, list[int]]:  # fmt: skip
    """Connectors, routes, sources and placements for every (arm, lane, movement); routes by arm."""
    by_arm: dict[int, list[int]] = {}
    exits: dict[tuple[int, int], int] = {}
    for k in range(len(spec.arms)):
        for j in range(spec.lanes):
            routes, weights = [], []
            for m in range(len(spec.arms)):
                if m == k or movement(spec, k, m) not in lane_movements(spec.lanes, j):
                    continue
                kind = movement(spec, k, m)
                jt = exit_lane(spec.lanes, j, kind)
                conn = add_connector(net, spec, k, j, m, jt, arms)
                r = add_vehicle_route(net, arms, k, j, conn, m, jt, kind, RANK[kind] + rank_bonus.get(k, 0.0),
                                      signal_of.get((k, j), -1), k in stop_sign)  # fmt: skip
                routes.append(r)
                weights.append(TURN_SHARE[kind])
                exits.setdefault((m, jt), r)
            src = net.add_source(Source(tuple(routes), tuple(weights), rate, truck_share=truck_share))
            stop = net.routes[routes[0]].stop_u
            net.placements.append(Placement(tuple(routes), tuple(weights), 5.0, stop - 1.0, src))
            by_arm.setdefault(k, []).extend(routes)
    for (m, jt), r in exits.items():  # initial traffic already past the junction (kinds as source 0)
        u_exit = net.lane_offset_in_route(r, arms[m].outbound[jt])
        net.placements.append(Placement((r,), (1.0,), u_exit + 8.0, net.route_u_range(r)[1] - 10.0, 0))
    return by_arm


def build(rng: np.random.Generator) -> Network:
    """A signalised four-way intersection."""
    lanes = int(rng.integers(1, 3))
    spec = JunctionSpec(
        arms=(0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi), lanes=lanes, width=float(rng.uniform(3.3, 3.7)),
        limit=float(rng.uniform(11.0, 16.0)), arm_length=float(rng.uniform(150.0, 170.0)),
        crosswalk=float(rng.uniform(3.0, 4.0)), parking=bool(rng.random() < 0.5), corner=float(rng.uniform(5.0, 10.0)),
    )  # fmt: skip
    net = Network(family="intersection")
    arms = add_arm_lanes(net, spec)
    signal_of = {}
    for k in range(4):
        for j in range(lanes):
            signal_of[(k, j)] = len(net.heads)
            net.heads.append(SignalHead(arms[k].inbound[j], group=k % 2))
    green = (float(rng.uniform(12.0, 30.0)), float(rng.uniform(12.0, 30.0)))
    yellow, red = float(rng.uniform(3.0, 4.0)), float(rng.uniform(1.5, 2.5))
    cycle = sum(green) + 2 * (yellow + red)
    # the SDC's group (0) turns green 1-7 s into the run with probability SDC_GREEN_SHARE (it then
    # drives through within the log), else the cycle position is uniform (it may wait at red)
    start = float(rng.uniform(1.0, 7.0))
    offset = (-start) % cycle if rng.random() < SDC_GREEN_SHARE else float(rng.uniform(0.0, cycle))
    net.plan = SignalPlan(green, yellow, red, offset_s=offset)
    rate = float(rng.uniform(0.06, 0.2))
    by_arm = add_movements(net, spec, arms, signal_of, set(), {}, rate, float(rng.uniform(0.0, 0.08)))
    ped_rate = float(rng.uniform(0.0, 0.04))
    for k in range(4):  # a crosswalk across arm k walks with the perpendicular (parallel-moving) group
        add_crosswalk(net, spec, k, ped_rate, signal=signal_of[((k + 1) % 4, 0)])
    add_curbs(net, spec)
    if spec.parking:
        add_parking(net, rng, spec, float(rng.uniform(0.3, 0.9)))
    add_lots(net, rng, spec, int(rng.choice([0, 1, 2, 3], p=[0.3, 0.35, 0.25, 0.1])), float(rng.uniform(0.3, 0.9)))
    lead = float(rng.uniform(10.0, 45.0)) + 0.8 * spec.limit * SDC_LEAD_S
    for r in by_arm[0]:
        stop = net.routes[r].stop_u
        net.sdc_choices.append((r, max(5.0, stop - lead), 1.0))
    net.metadata.update({
        "lanes_per_direction": str(lanes), "speed_limit_mps": f"{spec.limit:.1f}", "control": "signal",
        "green_s": f"{green[0]:.0f}/{green[1]:.0f}", "demand_veh_per_s_lane": f"{rate:.3f}",
    })  # fmt: skip
    return net
