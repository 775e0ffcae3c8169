"""sim/transition.py: every SimState field has one rule, and one step folded equals one step applied."""

from __future__ import annotations

import dataclasses

import numpy as np

from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import _evaluate, reset, step
from alignadv.sim.dynamics import advance
from alignadv.sim.state import SimState
from alignadv.sim.transition import RULES, check_rules, fold_states, step_state
from tests.unit.scenario.builders import make_scenario


def test_every_field_has_a_rule() -> None:
    check_rules()
    assert set(RULES.values()) <= {"static", "last", "prev", "any", "sum", "count", "min", "ended", "steps", "trace"}


def test_fold_of_one_step_equals_step_state() -> None:
    b = ScenarioBatch.from_scenarios([make_scenario(scenario_id=f"s{i}", sdc_speed=5.0 + i) for i in range(3)])
    cfg = SimConfig()
    state = reset(b, cfg, record_trace=True)
    for _ in range(4):  # some steps in, with one row finished
        state, _ = step(b, state, np.full((3, 2), 0.3, np.float32), cfg)
    state = dataclasses.replace(state, done=np.array([False, True, False]))
    o = _evaluate(b, state, advance(state, np.full((3, 2), [0.1, 0.4], np.float32), cfg), cfg)
    values = o.values()
    one, folded = step_state(state, values), fold_states(state, values, 1)
    for f in dataclasses.fields(SimState):
        x, y = getattr(one, f.name), getattr(folded, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name
    assert one.steps[1] == state.steps[1] and one.steps[0] == state.steps[0] + 1  # a done row does not change
