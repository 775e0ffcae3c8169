"""The compiled rule-expert kernel against the vectorised NumPy oracle (numpy_rule.py), and serial == parallel."""

from __future__ import annotations

import numpy as np
import pytest

from alignadv.expert.candidates import perturbed_candidates
from alignadv.expert.config import ExpertConfig
from alignadv.expert.context import ExpertContext
from alignadv.expert.rows import candidate_batch
from alignadv.expert.rule import RuleExpert
from alignadv.scenario.synth.generate import synthesize
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import reset, step
from tests.unit.expert import conflicts
from tests.unit.expert.numpy_rule import RuleExpert as OracleExpert


@pytest.fixture(scope="module")
def setup() -> tuple[ScenarioBatch, ExpertContext]:
    cases = [conflicts.cut_in(), conflicts.side_swipe(), conflicts.rear_approach(), conflicts.crossing()]
    scenarios = [s for s, _ in cases] + synthesize(15, seed=5)
    cands = [[v, None] for _, v in cases] + [perturbed_candidates(s, 2, seed=2) for s in scenarios[4:]]
    batch = candidate_batch(scenarios, cands)
    return batch, ExpertContext.build(batch, scenarios, ExpertConfig(), np.repeat(np.arange(len(scenarios)), 2))


def test_kernel_matches_numpy_oracle_along_rollouts(setup: tuple[ScenarioBatch, ExpertContext]) -> None:
    """Same decision mode, target and action (to float32 rounding) on every row at every step of oracle rollouts."""
    batch, ctx = setup
    sim = SimConfig()
    state = reset(batch, sim)
    kernel, oracle = RuleExpert(batch, ctx, sim_config=sim), OracleExpert(batch, ctx, sim_config=sim)
    modes = set()
    for _ in range(int(batch.last_frame.max())):
        got, want = kernel(state), oracle(state)
        np.testing.assert_array_equal(kernel.last_mode, oracle.last_mode)
        np.testing.assert_allclose(kernel.last_target, oracle.last_target, atol=1e-4)
        np.testing.assert_allclose(got, want, atol=2e-5)
        modes |= set(kernel.last_mode.tolist())
        state, _ = step(batch, state, want, sim)
    assert modes >= {0, 1, 2}  # cruise, emergency brake and evasive acceleration all exercised


def test_parallel_kernel_equals_serial(setup: tuple[ScenarioBatch, ExpertContext]) -> None:
    batch, ctx = setup
    sim = SimConfig()
    state = reset(batch, sim)
    serial = RuleExpert(batch, ctx, sim_config=sim, parallel=False)
    parallel = RuleExpert(batch, ctx, sim_config=sim, parallel=True)
    for _ in range(40):
        a, b = serial(state), parallel(state)
        np.testing.assert_array_equal(a, b)
        state, _ = step(batch, state, a, sim)


def test_kernel_params_are_every_scalar_expert_field_by_name() -> None:
    """The kernel's constants are generated from ExpertConfig (no hand-kept index table): every scalar field
    arrives under its own name with its value, and the simulator's constants under theirs."""
    from dataclasses import fields

    from alignadv.expert import rule_kernel
    from alignadv.sim.config import SimConfig
    from alignadv.sim.route import ROW_SPAN_M

    config = ExpertConfig(horizon=24, box_margin=0.4, v_max=15.0, lat_kd=0.03)
    sim = SimConfig()
    p = rule_kernel.pack_params(config, sim)
    scalar = [f.name for f in fields(ExpertConfig) if isinstance(getattr(config, f.name), int | float)]
    assert set(scalar) <= set(p._fields) and len(p._fields) == len(scalar) + len(rule_kernel.SIM_FIELDS)
    for name in scalar:
        assert getattr(p, name) == float(getattr(config, name)), name
    v = sim.vehicle
    assert (p.dt, p.max_accel, p.brake_gain, p.max_steer, p.span) == (
        sim.dt, v.max_acceleration, v.brake_gain, v.max_steering, ROW_SPAN_M
    )  # fmt: skip
