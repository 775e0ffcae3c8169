"""Canonical conflicts with known answers (conflicts.py): each verdict, and that each conflict is real."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from alignadv.expert.config import ExpertConfig
from alignadv.expert.context import ExpertContext
from alignadv.expert.evaluate import evaluate, run_rule_expert
from alignadv.expert.rule import RuleExpert
from alignadv.scenario.types import AdversarialVariant, LightState, Scenario, apply_variant
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import reset, rollout, step
from alignadv.sim.log_tracking import TrackingController
from alignadv.sim.metrics import episode_metrics
from alignadv.sim.state import SimState
from tests.unit.expert import conflicts


def _log_follower_crashes(s: Scenario, v: AdversarialVariant) -> bool:
    """The conflict is real: a driver that just follows the logged SDC path and speed collides."""
    batch = ScenarioBatch.from_scenarios([apply_variant(s, v)])
    tracker = TrackingController()
    final, _ = rollout(batch, lambda st: tracker(batch, st))
    return bool(episode_metrics(final).crash[0])


def _modes(s: Scenario) -> set[int]:
    """Decision modes (RuleExpert.last_mode) the rule expert goes through on `s`."""
    batch = ScenarioBatch.from_scenarios([s])
    expert = RuleExpert(batch, ExpertContext.build(batch, [s], ExpertConfig()))
    state, seen = reset(batch), set()
    while not state.done[0]:
        action = expert(state)
        seen.add(int(expert.last_mode[0]))
        state, _ = step(batch, state, action)
    return seen


@pytest.mark.parametrize(
    ("build", "solvable", "mode"),
    [
        (conflicts.cut_in, True, 1),  # brakes
        (conflicts.side_swipe, False, None),  # no braking avoids it
        (conflicts.rear_approach, True, 2),  # evasive acceleration
        (conflicts.crossing, True, 1),  # yields
    ],
)
def test_conflict_verdicts(build, solvable: bool, mode: int | None) -> None:  # type: ignore[no-untyped-def]
    s, v = build()
    assert _log_follower_crashes(s, v)
    verdict = evaluate([s], [[v]]).verdict(0, 0)
    assert verdict.solvable is solvable
    assert verdict.collision is (not solvable)
    rule = evaluate([s], [[v]], ensemble=False).verdict(0, 0)
    assert rule.solvable is solvable  # the rule expert alone already gets these right
    if mode is not None:
        assert mode in _modes(apply_variant(s, v))


def _run_to_end(s: Scenario) -> SimState:
    sim = replace(SimConfig(), success_done=False)  # run to the log end so a stop is observable
    batch = ScenarioBatch.from_scenarios([s])
    return run_rule_expert(batch, ExpertContext.build(batch, [s], ExpertConfig()), sim_config=sim, record_trace=True)


def _front(final: SimState) -> float:
    assert final.trace is not None
    return float(np.nanmax(final.trace[0, :, 0])) + 0.5 * SimConfig().vehicle.metadrive_length


@pytest.mark.parametrize("log_stops", [True, False])
def test_red_light_stops_before_the_line(log_stops: bool) -> None:
    """Stops before the line without collision, whether or not the logged SDC did (the pace says go when it didn't)."""
    s = conflicts.red_light(log_stops=log_stops)
    final = _run_to_end(s)
    assert not final.crash[0]
    assert _front(final) < 40.0  # never past the stop point
    assert final.speed[0] < 0.1  # standing at the end
    assert 3 in _modes(s)
    verdict = evaluate([s], [[None]]).verdict(0, 0)
    assert not verdict.collision
    if log_stops:
        assert verdict.solvable


def test_green_light_is_driven_through() -> None:
    """Control: the same log with the light GO the whole time is driven past the line."""
    final = _run_to_end(conflicts.red_light(log_stops=False, light=LightState.GO))
    assert not final.crash[0] and _front(final) > 60.0
