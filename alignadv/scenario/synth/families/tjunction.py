"""T-junction family: a two-way major road with a stop-controlled minor road joining from one side.

The minor road joins square or skewed (60-120 degrees to the major road, like the intersection's
skew); the major road has 1-3 lanes per direction, the minor 1-2. Minor-road drivers stop at the stop
line (full stop, `agents.STOP_SIGN_WAIT_S`) and then accept a gap in the major-road traffic (left
turns cross both directions, right turns merge into one); a major-road left turn yields to oncoming
traffic; walkers on the minor-arm crosswalk have priority. The SDC comes from the minor road (often
standing at the stop sign when the log begins, `sdc_start.py`) or along the major road. Some
T-junctions have slip lanes at their right-turn corners (`slip_lanes.py`). Draws from
the generator given; never simulates.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.families.common import draw_lane_width, truck_factor
from alignadv.scenario.synth.families.intersection import crossing_angle
from alignadv.scenario.synth.families.junction import junction_spec, normal, unit
from alignadv.scenario.synth.families.junction_furniture import add_crosswalk, add_curbs, add_lots, add_parking
from alignadv.scenario.synth.families.junction_lanes import add_arm_lanes, add_movements
from alignadv.scenario.synth.families.sdc_start import add_sdc_choices, draw_mode
from alignadv.scenario.synth.families.slip_lanes import draw_slips
from alignadv.scenario.synth.network import Network

MAJOR_BONUS: float = 2.0
"""Rank added to major-road movements: every major movement outranks every minor one."""
SDC_ARM_SHARE: tuple[float, float, float] = (0.15, 0.15, 0.7)
"""Where the SDC comes from: major arm east, major arm west, the minor road."""
SLIP_SHARE: float = 0.3
"""Share of T-junctions (without curb parking) with slip lanes (at the one or two right-turn corners)."""
RATE: tuple[float, float] = (0.06, 0.22)
"""Vehicles per second per lane entering each arm."""
QUIET_RATE: tuple[float, float] = (0.03, 0.1)
"""... when the SDC stands at the stop sign as the log begins."""


def build(rng: np.random.Generator) -> Network:
    """A T-junction: major arms east (0) and west (1), minor arm (2) south of it with a stop sign."""
    major, minor = int(rng.choice([1, 2, 3], p=[0.4, 0.4, 0.2])), int(rng.choice([1, 2], p=[0.7, 0.3]))
    minor_angle = np.pi + crossing_angle(rng)  # 90 degrees: due south
    spec = junction_spec(
        arms=(0.0, np.pi, minor_angle), lanes=(major, major, minor), width=draw_lane_width(rng),
        limit=float(rng.uniform(9.0, 15.0)), arm_length=float(rng.uniform(120.0, 150.0)),
        crosswalk=float(rng.uniform(3.0, 4.0)), parking=bool(rng.random() < 0.4), corner=float(rng.uniform(5.0, 12.0)),
    )  # fmt: skip
    net = Network(family="t_junction")
    slips = draw_slips(rng, spec, SLIP_SHARE, 0.5)
    arms = add_arm_lanes(net, spec, slips)
    arm = int(rng.choice(3, p=np.asarray(SDC_ARM_SHARE)))
    mode = draw_mode(rng, controlled=arm == 2, stop_sign=True)
    # an SDC standing at the stop sign meets a quieter major road (else it rarely gets a gap in the log)
    rate = float(rng.uniform(*(QUIET_RATE if mode != "approach" else RATE)))
    trucks = float(rng.uniform(0.0, 0.08)) * truck_factor(spec.width)
    by_arm = add_movements(net, spec, arms, {}, {2}, {0: MAJOR_BONUS, 1: MAJOR_BONUS}, rate, trucks, slips)
    add_crosswalk(net, spec, 2, float(rng.uniform(0.0, 0.03)), -1, slips)
    net.stop_signs.append(spec.r_stop[2] * unit(minor_angle) + (spec.half(2) + 1.0) * normal(minor_angle))
    add_curbs(net, spec, slips)
    if spec.parking:
        add_parking(net, rng, spec, float(rng.uniform(0.3, 0.9)))
    add_lots(net, rng, spec, int(rng.choice([0, 1, 2, 3], p=[0.3, 0.35, 0.25, 0.1])), float(rng.uniform(0.3, 0.9)),
             slips)  # fmt: skip
    add_sdc_choices(net, rng, by_arm[arm], mode, spec.limit)
    net.metadata.update({
        "lanes_per_direction": f"{major}/{minor}", "speed_limit_mps": f"{spec.limit:.1f}", "control": "stop_sign",
        "demand_veh_per_s_lane": f"{rate:.3f}", "crossing_angle_deg": f"{np.degrees(minor_angle - np.pi):.0f}",
        "lane_width_m": f"{spec.width:.2f}", "slip_lanes": str(len(slips)),
    })  # fmt: skip
    return net
