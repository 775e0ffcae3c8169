"""Signalised four-way intersection family: two roads crossing at a right or a skewed angle.

Road A (arms 0 and 2) and road B (arms 1 and 3) have 1-4 lanes per direction each, so narrow streets
meet wide arterials; half the junctions are skewed (the roads cross at 60-120 degrees), the others
within a few degrees of square, and in some road A bends by 10-25 degrees as it crosses. Two signal
groups (road A, road B) alternate with green 12-30 s, yellow 3-4 s and all-red 1.5-2.5 s; left turns
are permissive (they yield to oncoming straight and right-turning traffic in the conflict zones) and
walkers cross with the parallel green. Optional curb parking and lots. A third of the junctions
without curb parking have 1-4 slip lanes (free right turns beside an island, `slip_lanes.py`). The SDC
starts on arm 0 approaching, standing at the stop line or pulling away (`sdc_start.py`); in about one
intersection in seven it drives the U-turn of its arm. Draws from the generator;
never simulates.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.families.common import draw_lane_width, truck_factor
from alignadv.scenario.synth.families.junction import junction_spec
from alignadv.scenario.synth.families.junction_furniture import add_crosswalk, add_curbs, add_lots, add_parking
from alignadv.scenario.synth.families.junction_lanes import add_arm_lanes, add_movements, add_u_turns
from alignadv.scenario.synth.families.sdc_start import add_sdc_choices, draw_mode
from alignadv.scenario.synth.families.slip_lanes import draw_slips
from alignadv.scenario.synth.network import Network, SignalHead, SignalPlan

LANES: tuple[tuple[int, ...], tuple[float, ...]] = ((1, 2, 3, 4), (0.3, 0.35, 0.25, 0.1))
"""Lanes per direction of each road and their probabilities."""
SKEW_SHARE: float = 0.5
"""Share of skewed junctions (roads crossing at 60-120 degrees); the rest are square within SQUARE_SD."""
SKEW_RANGE_DEG: tuple[float, float] = (60.0, 120.0)
"""Degrees between the two roads of a skewed junction (triangular, most likely 90: mild skews are common)."""
SQUARE_SD_DEG: float = 3.0
"""Degrees: standard deviation of a 'square' junction's crossing angle around 90."""
BEND_SHARE: float = 0.3
"""Share of junctions where road A bends as it crosses (its far arm turned by BEND_DEG)."""
BEND_DEG: tuple[float, float] = (10.0, 25.0)
"""Degrees (either way) of such a bend: the straight movement then turns that much."""
U_TURN_SHARE: float = 0.35
"""Probability that an arm's map has a U-turn connector (about 5 % of the connectors, as in WOMD maps)."""
SDC_U_TURN_SHARE: float = 0.16
"""Share of intersections whose SDC drives the U-turn of its arm (about 6 % of all junction logs)."""
SLIP_SHARE: float = 0.35
"""Share of intersections (without curb parking) with slip lanes; each corner then gets one with SLIP_PER_CORNER."""
SLIP_PER_CORNER: float = 0.45
"""Probability that an eligible corner of such a junction gets a slip lane (at least one does: 1-4 per junction)."""
RATE: tuple[float, float] = (0.06, 0.2)
"""Vehicles per second per lane entering each arm."""
QUIET_RATE: tuple[float, float] = (0.04, 0.14)
"""... when the SDC stands at the stop line as the log begins."""
SDC_GREEN_SHARE: float = 0.7
"""Probability that an approaching SDC's light turns green early in the log (so most logs cross)."""


def crossing_angle(rng: np.random.Generator) -> float:
    """Radians between the two roads of a junction: skewed (SKEW_RANGE_DEG) or nearly square."""
    if rng.random() < SKEW_SHARE:
        lo, hi = SKEW_RANGE_DEG
        return float(np.radians(rng.triangular(lo, 0.5 * (lo + hi), hi)))
    return float(np.radians(90.0 + np.clip(rng.normal(0.0, SQUARE_SD_DEG), -8.0, 8.0)))


def build(rng: np.random.Generator) -> Network:
    """A signalised four-way intersection."""
    la, lb = (int(rng.choice(LANES[0], p=LANES[1])) for _ in range(2))
    alpha = crossing_angle(rng)
    bend = float(np.radians(rng.uniform(*BEND_DEG)) * rng.choice([-1.0, 1.0])) if rng.random() < BEND_SHARE else 0.0
    spec = junction_spec(
        arms=(0.0, alpha, np.pi + bend, np.pi + alpha), lanes=(la, lb, la, lb), width=draw_lane_width(rng),
        limit=float(rng.uniform(9.0, 15.0)), arm_length=float(rng.uniform(120.0, 150.0)),
        crosswalk=float(rng.uniform(3.0, 4.0)), parking=bool(rng.random() < 0.4), corner=float(rng.uniform(5.0, 12.0)),
    )  # fmt: skip
    net = Network(family="intersection")
    slips = draw_slips(rng, spec, SLIP_SHARE, SLIP_PER_CORNER)
    arms = add_arm_lanes(net, spec, slips)
    signal_of = {}
    for k in range(4):
        for j in range(spec.lanes[k]):
            signal_of[(k, j)] = len(net.heads)
            net.heads.append(SignalHead(arms[k].inbound[j], group=k % 2))
    green = (float(rng.uniform(12.0, 30.0)), float(rng.uniform(12.0, 30.0)))
    yellow, red = float(rng.uniform(3.0, 4.0)), float(rng.uniform(1.5, 2.5))
    cycle = sum(green) + 2 * (yellow + red)
    net.plan = SignalPlan(green, yellow, red, offset_s=float(rng.uniform(0.0, cycle)))
    mode = draw_mode(rng, controlled=True)
    # an SDC standing at the stop line meets lighter traffic (else a left turn rarely gets a gap in the log)
    rate = float(rng.uniform(*(QUIET_RATE if mode != "approach" else RATE)))
    trucks = float(rng.uniform(0.0, 0.08)) * truck_factor(spec.width)
    by_arm = add_movements(net, spec, arms, signal_of, set(), {}, rate, trucks, slips)
    u_turn = rng.random() < SDC_U_TURN_SHARE
    u_routes = add_u_turns(net, rng, spec, arms, U_TURN_SHARE, {0: signal_of[(0, 0)]} if u_turn else None)
    ped_rate = float(rng.uniform(0.0, 0.04))
    for k in range(4):  # a crosswalk across arm k walks with the perpendicular (parallel-moving) group
        add_crosswalk(net, spec, k, ped_rate, signal_of[((k + 1) % 4, 0)], slips)
    add_curbs(net, spec, slips)
    if spec.parking:
        add_parking(net, rng, spec, float(rng.uniform(0.3, 0.9)))
    add_lots(net, rng, spec, int(rng.choice([0, 1, 2, 3], p=[0.3, 0.35, 0.25, 0.1])), float(rng.uniform(0.3, 0.9)),
             slips)  # fmt: skip
    add_sdc_choices(net, rng, by_arm[0] + list(u_routes.values()), mode, spec.limit)
    if mode == "approach" and rng.random() < SDC_GREEN_SHARE:
        net.sdc_release_s = float(rng.uniform(-3.0, 3.0))  # its light turns green around the log start
    net.metadata.update({
        "lanes_per_direction": f"{la}/{lb}", "speed_limit_mps": f"{spec.limit:.1f}", "control": "signal",
        "green_s": f"{green[0]:.0f}/{green[1]:.0f}", "demand_veh_per_s_lane": f"{rate:.3f}",
        "crossing_angle_deg": f"{np.degrees(alpha):.0f}", "bend_deg": f"{np.degrees(bend):.0f}",
        "lane_width_m": f"{spec.width:.2f}", "slip_lanes": str(len(slips)),
    })  # fmt: skip
    return net
