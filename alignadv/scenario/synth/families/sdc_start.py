"""Where, how fast and on which movement the SDC starts at a junction.

Real logs often begin right at a junction: the SDC waits at the stop line (red light, stop sign) and
then turns, or has just pulled away and is turning at walking pace. Three start modes:

* approach: 10-45 m plus `SDC_LEAD_S` of travel before the stop line, at 0.3-0.95 of the limit
  (it usually reaches the junction a few seconds into the log);
* stop_line: standing at the stop line, released 0.3-2 s after the log begins (its light turns green,
  or its stop sign is served) - a standstill start followed by the junction movement;
* pull_away: standing at the stop line when the simulation starts and released 1.5-3.5 s before the
  log begins, so the log starts with the SDC entering the junction at low speed.

The family gives the SDC's candidate routes (one approach); the SDC's movement is drawn with
`SDC_TURN_SHARE`, so most junction logs turn. A right turn by a slip lane (no stop line) starts as far
before the point where the slip lane leaves the approach; a standing SDC there is stopped in the queue.
Draws from the generator given; never simulates.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.agents import SDC_SIZE
from alignadv.scenario.synth.network import Network

START_SHARE: dict[str, float] = {"approach": 0.3, "stop_line": 0.4, "pull_away": 0.3}
"""Share of each start mode on a controlled approach (signal or stop sign): seven in ten standing starts,
so most junction turns (5-15 m radius at the corner) begin from a standstill within the first 30 m (a
larger stop_line share costs the rule expert more pull-away collisions, `tests/unit/expert/test_rule.py`)."""
STOP_SIGN_START_SHARE: dict[str, float] = {"approach": 0.2, "stop_line": 0.55, "pull_away": 0.25}
"""... on a stop-sign approach (the minor road of a T-junction), where most real logs stand at the line
before a tight turn and the rule expert copes (its pull-away weakness is at signals)."""
SDC_TURN_SHARE: dict[str, float] = {"left": 0.39, "straight": 0.22, "right": 0.39, "u_turn": 1.0}
"""Share of the SDC's movement at a junction (split evenly among the routes of a movement); a U-turn route
is offered only where the family chose it for the SDC (`intersection.SDC_U_TURN_SHARE`), and then taken."""
SDC_LEAD_S: float = 4.5
"""Seconds of travel between an approaching SDC's start and the point 10-45 m before its stop line."""
STOP_LINE_GAP_M: tuple[float, float] = (0.3, 1.2)
"""Metres between a standing SDC's front bumper and the stop line."""
RELEASE_S: dict[str, tuple[float, float]] = {"stop_line": (0.3, 2.0), "pull_away": (-3.5, -1.5)}
"""Seconds after the first recorded frame at which a standing SDC may go (negative: before it)."""


def _anchor(net: Network, r: int) -> float:
    """Station (m) a start is measured back from: the stop line, or where a slip lane leaves the approach."""
    stop = net.routes[r].stop_u
    return float(stop) if np.isfinite(stop) else net.lane_offset_in_route(r, net.routes[r].lanes[1])


def draw_mode(rng: np.random.Generator, controlled: bool, stop_sign: bool = False) -> str:
    """A start mode; an uncontrolled approach (a major road) is always `approach`."""
    if not controlled:
        return "approach"
    share = STOP_SIGN_START_SHARE if stop_sign else START_SHARE
    names = list(share)
    p = np.array([share[k] for k in names])
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def add_sdc_choices(net: Network, rng: np.random.Generator, routes: list[int], mode: str, limit: float,
                    weight: float = 1.0) -> None:  # fmt: skip
    """Candidate SDC starts on `routes` (one approach) for `mode`, `weight` shared among them by movement.

    Sets the SDC's start speed range (`Network.sdc_speed`) and, for the standing modes, its release time
    (`Network.sdc_release_s`: the family turns it into a green light or a stop-sign hold)."""
    kinds = [net.routes[r].movement for r in routes]
    if "u_turn" in kinds:  # the family chose a U-turn for this SDC
        routes, kinds = [r for r, k in zip(routes, kinds, strict=True) if k == "u_turn"], ["u_turn"]
    share = {k: SDC_TURN_SHARE[k] for k in set(kinds)}
    total = sum(share.values())
    if mode == "approach":
        lead = float(rng.uniform(10.0, 45.0)) + 0.8 * limit * SDC_LEAD_S
    else:
        lead = 0.5 * SDC_SIZE[0] + float(rng.uniform(*STOP_LINE_GAP_M))
        net.sdc_speed = (0.0, 0.0)
        net.sdc_release_s = float(rng.uniform(*RELEASE_S[mode]))
    for r, kind in zip(routes, kinds, strict=True):
        w = weight * share[kind] / total / kinds.count(kind)
        net.sdc_choices.append((r, max(5.0, _anchor(net, r) - lead), w))
    net.metadata["sdc_start"] = mode
