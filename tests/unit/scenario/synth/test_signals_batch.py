"""Signal plans alternate groups with clearance; batched simulation equals one scenario at a time."""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.batch import simulate
from alignadv.scenario.synth.config import SynthConfig
from alignadv.scenario.synth.generate import prepare
from alignadv.scenario.synth.network import SignalHead, SignalPlan
from alignadv.scenario.synth.signals import group_phase, head_states
from alignadv.scenario.types import DT, LightState


def test_groups_alternate_with_yellow_and_all_red() -> None:
    plan = SignalPlan(green_s=(20.0, 15.0), yellow_s=3.0, all_red_s=2.0, offset_s=7.0)
    times = DT * np.arange(900)
    states, green_left = head_states(plan, [SignalHead(0, 0), SignalHead(1, 1)], times)
    assert not ((states[0] != LightState.STOP) & (states[1] != LightState.STOP)).any()  # never both moving
    for k, green in enumerate(plan.green_s):
        edges = np.flatnonzero(np.diff((states[k] == LightState.GO).astype(int)))
        starts, ends = edges[(states[k, edges + 1] == LightState.GO)], edges[(states[k, edges] == LightState.GO)]
        whole = [e - s for s in starts for e in ends if e > s][:1]  # a complete green after its start
        assert whole and np.isclose(whole[0] * DT, green, atol=0.11)
    assert np.count_nonzero(states == LightState.CAUTION) > 0
    assert (green_left[states == LightState.GO] > 0).all() and (green_left[states != LightState.GO] == 0).all()
    group, phase, left = group_phase(plan, np.array([0.0]))
    assert (group[0], phase[0]) == (0, 0) and np.isclose(left[0], 13.0)


def test_batched_run_equals_single_runs() -> None:
    cfg = SynthConfig(n=3)
    drafts = [prepare(i, fam, 0, cfg) for i, fam in enumerate(("intersection", "merge", "t_junction"))]
    together = simulate([d.job for d in drafts], 40, 91)
    for d, log in zip(drafts, together, strict=True):
        (alone,) = simulate([prepare(d.index, d.family, 0, cfg).job], 40, 91)
        for name in ("active", "route", "u", "v", "lc_on", "lights"):
            np.testing.assert_array_equal(getattr(log, name), getattr(alone, name), err_msg=name)
