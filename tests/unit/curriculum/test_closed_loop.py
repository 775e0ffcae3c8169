"""The learner's reset hook: trigger schedule, rollout contexts, and the closed loop over a library in a real env."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable

import numpy as np
import pytest

from alignadv.curriculum.closed_loop import ClosedLoopConfig, ClosedLoopSampler
from alignadv.curriculum.context import CONTEXT_LENGTH, context_frames
from alignadv.curriculum.library import LibraryError, MemoryLibrary
from alignadv.curriculum.trigger import TriggerSchedule
from alignadv.sim.envs import AlignADVVectorEnv
from tests.unit.scenario.builders import make_scenario
from tests.unit.sim.test_env_variants import braking_lead


def _generator(lib: MemoryLibrary) -> Callable[[str], str]:
    """A variant source in process: each request stores a new braking-lead variant of the base, returns its id."""
    serial = itertools.count()

    def request(base_id: str) -> str:
        v = braking_lead(lib.scenario(base_id), f"{base_id}.adv{next(serial):03d}")  # type: ignore[arg-type]
        lib.add_variant(v)
        return v.id

    return request


def test_trigger_schedule_is_the_papers() -> None:
    t = TriggerSchedule()  # rho_min 0.1, kappa 2, T_max 1e6
    assert t.rho(0) == 1.0 and t.rho(250_000) == pytest.approx(0.55) and t.rho(500_000) == pytest.approx(0.1)
    assert t.rho(2e6) == pytest.approx(0.1) and not t.fires(0, 0.999) and t.fires(500_000, 0.2)
    with pytest.raises(LibraryError, match="rho_min"):
        TriggerSchedule(rho_min=1.5)


def test_context_frames_take_start_danger_and_spread() -> None:
    ttc = np.full(120, np.inf, np.float32)
    ttc[[40, 41, 77, 78, 90]] = [3.0, 2.0, 1.0, 0.5, 4.0]
    f = context_frames(ttc)
    assert len(f) == CONTEXT_LENGTH == len(set(f.tolist())) and list(f[:3]) == [0, 1, 2]
    assert {40, 41, 77, 78, 90} <= set(f.tolist()) and f[-1] == 119 and np.all(np.diff(f) > 0)
    assert list(context_frames(np.full(7, np.inf))) == list(range(7))  # short episodes: every frame


def test_the_closed_loop_over_a_library_in_a_real_env() -> None:
    bases = [make_scenario(scenario_id="s0"), make_scenario(scenario_id="s1", sdc_speed=8.0)]
    lib = MemoryLibrary()
    for s in bases:
        lib.add_base(s, "train")
    lib.set_env_steps(10)
    request = _generator(lib)
    cfg = ClosedLoopConfig(sampler="uniform", trigger=TriggerSchedule(rho_min=0.0, kappa=1.0, t_max=1.0),
                           refresh_s=0.0)  # fmt: skip  # rho = 0 from step 1 on: every episode triggers
    sampler = ClosedLoopSampler(lib, cfg, request_variant=request)
    env = AlignADVVectorEnv(2, scenarios=bases, sampler=sampler, observation="cat")
    env.reset(seed=1)
    played: set[str] = set()
    for _ in range(400):
        _, _, _, _, info = env.step(np.tile(np.array([[0.0, 0.4]], np.float32), (2, 1)))
        played |= set(info["scenario_id"])
        time.sleep(0.001)  # let the generation thread finish a request now and then
    sampler.close()
    counts = lib.counters()
    played_or_missed = counts["variants_played"] + counts["generation_misses"]
    assert counts["triggers"] >= played_or_missed - counts.get("row_conflicts", 0)
    assert counts["generation_misses"] >= 1 and counts["variants_played"] >= 1 and counts["episodes"] >= 3
    adv = sorted(p for p in played if ".adv" in p)
    assert adv and all(len(lib.variants(b)) <= 5 for b in ("s0", "s1"))
    recorded = [sid for sid in lib.ids("train") if lib.outcomes(sid)]
    assert any(".adv" in sid for sid in recorded) or counts["writes_failed"] > 0
    assert lib.ego_prior("s0") or lib.ego_prior("s1")
    ctx = next(lib.context(s) for s in ("s0", "s1", *lib.ids("train")) if lib.context(s) is not None)
    assert ctx["states"].shape == (CONTEXT_LENGTH, env.single_observation_space.shape[0])


def test_a_generator_that_fails_is_counted_not_fatal() -> None:
    lib = MemoryLibrary()
    lib.add_base(make_scenario(scenario_id="s0"), "train")
    lib.set_env_steps(10)

    def down(base_id: str) -> str:
        raise ConnectionError("generator at 127.0.0.1:1 refused the connection")

    cfg = ClosedLoopConfig(sampler="uniform", trigger=TriggerSchedule(rho_min=0.0, kappa=1.0, t_max=1.0))
    sampler = ClosedLoopSampler(lib, cfg, request_variant=down)
    env = AlignADVVectorEnv(1, scenarios=[lib.scenario("s0")], sampler=sampler, observation="cat")  # type: ignore[list-item]
    env.reset(seed=0)
    for _ in range(250):
        env.step(np.array([[0.0, 0.4]], np.float32))
        time.sleep(0.001)
    sampler.close()
    c = lib.counters()
    assert c["generation_errors"] >= 1 and c["generation_misses"] == c["triggers"] and c["episodes"] >= 2


def test_a_variant_evicted_while_it_is_played_plays_to_its_end() -> None:
    lib = MemoryLibrary(capacity=1)  # every new variant evicts the one before: played ones are evicted mid-episode
    lib.add_base(make_scenario(scenario_id="s0"), "train")
    lib.set_env_steps(10)
    request = _generator(lib)
    cfg = ClosedLoopConfig(sampler="uniform", trigger=TriggerSchedule(rho_min=0.0, kappa=1.0, t_max=1.0),
                           refresh_s=0.0)  # fmt: skip
    sampler = ClosedLoopSampler(lib, cfg, request_variant=request)
    env = AlignADVVectorEnv(2, scenarios=[lib.scenario("s0")], sampler=sampler, observation="cat")  # type: ignore[list-item]
    env.reset(seed=2)
    played: set[str] = set()
    for _ in range(400):
        _, _, _, _, info = env.step(np.tile(np.array([[0.0, 0.4]], np.float32), (2, 1)))
        played |= {p for p in info["scenario_id"] if ".adv" in p}
        time.sleep(0.001)
    sampler.close()
    counts = lib.counters()
    assert len(played) >= 2 and counts["variants_played"] >= 2 and counts["episodes"] >= 4
    assert set(sampler._pinned) <= set(info["scenario_id"])  # only the episodes still running hold their variant
