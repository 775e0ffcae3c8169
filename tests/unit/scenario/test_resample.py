"""Resampling to 10 Hz: exact frames are copied, in-between frames follow the documented rule."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from alignadv.scenario.resample import resample_to_10hz, target_grid
from alignadv.scenario.scenarionet import read_scenarionet_file
from alignadv.scenario.types import DT


def _straight_tracks(ts: np.ndarray, speed: float = 5.0) -> dict[str, np.ndarray]:
    """One agent driving +x at `speed` m/s with heading 0 on the time stamps `ts` (N = 1)."""
    x = speed * ts
    return {
        "position": np.stack([x, np.zeros_like(x)], axis=-1)[None],
        "heading": np.zeros((1, len(ts))),
        "velocity": np.tile([speed, 0.0], (1, len(ts), 1)),
        "valid": np.ones((1, len(ts)), dtype=bool),
    }


def test_grid_steps_by_dt_from_first_to_last_stamp() -> None:
    grid = target_grid(np.array([0.0, 0.5, 1.0, 1.5, 2.0]))
    np.testing.assert_allclose(grid, np.arange(21) * DT)
    assert len(target_grid(np.array([3.0, 3.05, 3.1]))) == 2  # 20 Hz over 0.1 s -> 2 frames


def test_2hz_track_is_linearly_interpolated() -> None:
    ts = np.arange(9) * 0.5  # 2 Hz over 4 s
    tracks = _straight_tracks(ts)
    out = resample_to_10hz(ts, **tracks)
    assert out.position.shape == (1, 41, 2)
    np.testing.assert_allclose(out.position[0, :, 0], 5.0 * out.ts, atol=1e-9)
    np.testing.assert_allclose(out.velocity[0], np.tile([5.0, 0.0], (41, 1)))
    assert out.valid.all()
    np.testing.assert_array_equal(out.source_index[:6], [0, 0, 0, 0, 0, 1])


def test_20hz_track_keeps_every_other_frame_exactly() -> None:
    rng = np.random.default_rng(0)
    ts = np.arange(81) * 0.05  # 20 Hz over 4 s
    position = rng.normal(size=(3, 81, 2))
    heading = rng.uniform(-np.pi, np.pi, (3, 81))
    velocity = rng.normal(size=(3, 81, 2))
    valid = rng.random((3, 81)) > 0.3
    states = rng.integers(0, 9, (2, 81))
    out = resample_to_10hz(ts, position, heading, velocity, valid, states)
    assert len(out.ts) == 41
    keep = np.arange(0, 81, 2)
    np.testing.assert_array_equal(out.valid, valid[:, keep])
    np.testing.assert_allclose(out.position, np.where(valid[:, keep, None], position[:, keep], 0.0))
    np.testing.assert_allclose(out.heading, np.where(valid[:, keep], heading[:, keep], 0.0), atol=1e-12)
    np.testing.assert_array_equal(out.light_state, states[:, keep])


def test_heading_interpolates_the_short_way_across_pi() -> None:
    ts = np.array([0.0, 0.5])
    heading = np.array([[3.0, -3.0]])  # 0.283 rad apart through +-pi, not 6 rad through 0
    out = resample_to_10hz(ts, np.zeros((1, 2, 2)), heading, np.zeros((1, 2, 2)), np.ones((1, 2), bool))
    step = (2 * np.pi - 6.0) / 5
    expected = (3.0 + step * np.arange(6) + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(out.heading[0], expected, atol=1e-12)
    assert np.all(np.abs(out.heading) <= np.pi)


def test_frame_is_valid_only_between_two_valid_source_frames() -> None:
    ts = np.arange(5) * 0.5
    tracks = _straight_tracks(ts)
    tracks["valid"][0, 2] = False  # source frame at t = 1.0 s missing
    out = resample_to_10hz(ts, **tracks)
    invalid_times = out.ts[~out.valid[0]]
    np.testing.assert_allclose(invalid_times, [0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4])
    assert np.all(out.position[0, ~out.valid[0]] == 0.0)


def test_light_state_holds_the_previous_source_value() -> None:
    ts = np.arange(5) * 0.5
    states = np.array([[6, 6, 5, 4, 4]])  # GO, GO, CAUTION, STOP, STOP
    tracks = _straight_tracks(ts)
    out = resample_to_10hz(ts, **tracks, light_state=states)
    at = {round(float(t), 1): int(s) for t, s in zip(out.ts, out.light_state[0], strict=True)}
    assert at[0.9] == 6 and at[1.0] == 5 and at[1.4] == 5 and at[1.5] == 4


def test_rejects_non_increasing_time() -> None:
    with pytest.raises(ValueError):
        resample_to_10hz(
            np.array([0.0, 0.0]), np.zeros((1, 2, 2)), np.zeros((1, 2)), np.zeros((1, 2, 2)), np.ones((1, 2), bool)
        )


def _sd_file(path: Path, ts: np.ndarray) -> Path:
    """A minimal ScenarioNet file (layout A, one SDC driving +x at 5 m/s, one light) on stamps `ts`."""
    frames = len(ts)
    x = 5.0 * ts
    state = {
        "position": np.stack([x + 100.0, np.full(frames, 50.0), np.zeros(frames)], axis=1).astype(np.float32),
        "heading": np.zeros(frames, np.float32),
        "velocity": np.tile(np.float32([5.0, 0.0]), (frames, 1)),
        "length": np.full(frames, 4.5, np.float32),
        "width": np.full(frames, 2.0, np.float32),
        "height": np.full(frames, 1.5, np.float32),
        "valid": np.ones(frames, bool),
    }
    light_states = ["LANE_STATE_GO"] * (frames // 2) + ["LANE_STATE_STOP"] * (frames - frames // 2)
    sd = {
        "id": "slow",
        "version": "test",
        "length": frames,
        "tracks": {"ego": {"type": "VEHICLE", "state": state, "metadata": {}}},
        "dynamic_map_states": {
            "1": {
                "type": "TRAFFIC_LIGHT",
                "lane": 1,
                "stop_point": np.float32([120, 50, 0]),
                "state": {"object_state": light_states},
            }
        },
        "map_features": {"1": {"type": "LANE_SURFACE_STREET", "polyline": np.float32([[90, 50, 0], [200, 50, 0]])}},
        "metadata": {"dataset": "test", "sdc_id": "ego", "ts": ts, "current_time_index": 2},
    }
    path.write_bytes(pickle.dumps(sd, protocol=4))
    return path


def test_a_2hz_file_imports_at_10hz(tmp_path: Path) -> None:
    ts = np.arange(11) * 0.5  # 5 s at 2 Hz; current_time_index 2 = t 1.0 s
    s = read_scenarionet_file(_sd_file(tmp_path / "sd_slow.pkl", ts))
    assert s.num_frames == 51 and s.dt == DT
    assert s.current_index == 10  # t = 1.0 s is frame 10 on the 10 Hz grid
    assert s.metadata["resampled_from_dt_s"] == "0.5"
    np.testing.assert_allclose(s.agents.position[0, :, 0], 5.0 * (np.arange(51) * DT - 1.0), atol=1e-4)
    assert np.all(s.traffic_lights.state[0, :25] == 6) and np.all(s.traffic_lights.state[0, 30:] == 4)


def test_a_10hz_file_with_jittered_stamps_is_not_resampled(tmp_path: Path) -> None:
    ts = np.arange(30) * 0.1 + np.random.default_rng(1).normal(0, 2e-4, 30)
    ts[0] = 0.0
    s = read_scenarionet_file(_sd_file(tmp_path / "sd_jitter.pkl", np.sort(ts)))
    assert s.num_frames == 30 and "resampled_from_dt_s" not in s.metadata
