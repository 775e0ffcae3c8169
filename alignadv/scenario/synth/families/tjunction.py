"""T-junction family: a two-way major road with a stop-controlled minor road joining from one side.

Minor-road drivers stop at the stop line (full stop, `conflicts.STOP_SIGN_WAIT_S`) and then accept a
gap in the major-road traffic (left turns cross both directions, right turns merge into one); a major
road left turn yields to oncoming traffic; walkers on the minor-arm crosswalk have priority. The SDC
comes from the minor road or along the major road with a random movement. Draws from the generator
given; never simulates.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.families.intersection import SDC_LEAD_S, add_movements
from alignadv.scenario.synth.families.junction import (
    JunctionSpec,
    add_arm_lanes,
    add_crosswalk,
    add_curbs,
    add_lots,
    add_parking,
)
from alignadv.scenario.synth.network import Network

MAJOR_BONUS: float = 2.0
"""Rank added to major-road movements: every major movement outranks every minor one."""


def build(rng: np.random.Generator) -> Network:
    """A T-junction: major arms east (0) and west (1), minor arm south (2) with a stop sign."""
    lanes = int(rng.integers(1, 3))
    spec = JunctionSpec(
        arms=(0.0, np.pi, 1.5 * np.pi), lanes=lanes, width=float(rng.uniform(3.3, 3.7)),
        limit=float(rng.uniform(11.0, 17.0)), arm_length=float(rng.uniform(150.0, 170.0)),
        crosswalk=float(rng.uniform(3.0, 4.0)), parking=bool(rng.random() < 0.5), corner=float(rng.uniform(5.0, 10.0)),
    )  # fmt: skip
    net = Network(family="t_junction")
    arms = add_arm_lanes(net, spec)
    rate = float(rng.uniform(0.06, 0.22))
    by_arm = add_movements(
        net, spec, arms, {}, {2}, {0: MAJOR_BONUS, 1: MAJOR_BONUS}, rate, float(rng.uniform(0.0, 0.08))
    )
    add_crosswalk(net, spec, 2, float(rng.uniform(0.0, 0.03)), signal=-1)
    e, n = np.array([0.0, -1.0]), np.array([1.0, 0.0])
    net.stop_signs.append(spec.r_stop * e + (spec.half + 1.0) * n)
    add_curbs(net, spec)
    if spec.parking:
        add_parking(net, rng, spec, float(rng.uniform(0.3, 0.9)))
    add_lots(net, rng, spec, int(rng.choice([0, 1, 2, 3], p=[0.3, 0.35, 0.25, 0.1])), float(rng.uniform(0.3, 0.9)))
    lead = float(rng.uniform(10.0, 45.0)) + 0.8 * spec.limit * SDC_LEAD_S
    for k, weight in ((2, 0.5), (0, 0.25), (1, 0.25)):
        for r in by_arm[k]:
            net.sdc_choices.append((r, max(5.0, net.routes[r].stop_u - lead), weight / len(by_arm[k])))
    net.metadata.update({
        "lanes_per_direction": str(lanes), "speed_limit_mps": f"{spec.limit:.1f}", "control": "stop_sign",
        "demand_veh_per_s_lane": f"{rate:.3f}",
    })  # fmt: skip
    return net
