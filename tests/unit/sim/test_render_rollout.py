"""Rollout rendering: a GIF with the ego trace and crashes marked, and env.render() frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgb
from PIL import Image

from alignadv.scenario.types import AgentType
from alignadv.sim.envs import AlignADVScenarioEnv
from alignadv.sim.render_rollout import CRASH_COLOR, record_rollout, render_rollout_gif, rollout_scenario
from tests.unit.scenario.builders import AgentSpec, make_scenario


def _scenario():
    parked = AgentSpec(AgentType.VEHICLE, (12.0, 0.0), (0.0, 0.0))  # in the ego's lane, 22 m ahead at frame 0
    return make_scenario([parked], num_frames=40, current_index=10, traffic_light=False)


def test_rollout_gif_marks_the_crash(tmp_path: Path) -> None:
    s = _scenario()
    r = record_rollout(s, policy=lambda state: np.array([[0.0, 1.0]], np.float32))  # full throttle into it
    assert r.crashes, "the ego should hit the parked car"
    assert np.isfinite(r.trace[r.start]).all() and np.isfinite(r.trace[r.end]).all()
    path = render_rollout_gif(r, tmp_path / "rollout.gif", every=3)
    gif = Image.open(path)
    assert gif.n_frames == len(range(r.start, r.end + 1, 3))
    gif.seek(gif.n_frames - 1)
    last = np.asarray(gif.convert("RGB")).reshape(-1, 3).astype(int)
    crash = np.array([round(c * 255) for c in to_rgb(CRASH_COLOR)])
    assert (np.abs(last - crash).sum(axis=1) < 30).sum() > 20  # crash marker drawn


def test_rollout_scenario_replaces_the_sdc_track() -> None:
    s = _scenario()
    trace = np.full((s.num_frames, 3), np.nan, np.float32)
    trace[3:8] = [[1.0, 2.0, 0.5]] * 5
    moved = rollout_scenario(s, trace)
    assert moved.agents.valid[s.sdc_index].sum() == 5 and moved.current_index == 3
    np.testing.assert_allclose(moved.agents.position[s.sdc_index, 4], [1.0, 2.0])


def test_env_render_rgb_array() -> None:
    env = AlignADVScenarioEnv(scenarios=[_scenario()], render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.1, 0.5], np.float32))
    frame = env.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
