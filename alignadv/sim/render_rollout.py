"""Render a simulated rollout as a GIF in the scenario renderer's look: ego trace, collisions marked.

A rollout is drawn as its scenario with the SDC's track replaced by the ego's simulated path
(`rollout_scenario`), so the map, agents, colours, legend, clock, framing (an ego-following
window by default, `view="follow"`, or the whole path, `"full"`) and GIF palette are exactly those
of `alignadv.scenario.render` (whose figure, caption, player and GIF writer are reused, not
copied). On top come the ego's full trace so far (the SDC layer's trail), the logged SDC path (the
dashed route) and, from the first collision on, a red marker at each crash position with the
collided agent outlined. A rollout may name its adversary (`highlight`, drawn like the renderer's
adversary candidate) and say what it shows (`caption`: whose rollout, which candidate, the
verdict). `record_rollout` runs a policy (or the log replay) and keeps what is needed. This
module only reads simulator results; it never changes a Scenario or a SimState.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.patches import Polygon
from numpy.typing import NDArray

from alignadv.errors import ScenarioValidationError
from alignadv.scenario import render_style as st
from alignadv.scenario.render import clock_text, draw_scene, play, sdc_follow_views, write_gif
from alignadv.scenario.render_agents import box_corners
from alignadv.scenario.render_view import DEFAULT_FOLLOW_M, View, check_view, compute_view, union_bounds
from alignadv.scenario.types import Agents, Scenario
from alignadv.sim import core
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig, replay_config
from alignadv.sim.state import SimState

CRASH_COLOR = "#ff2d55"
Policy = Callable[[SimState], NDArray[np.floating]]


@dataclass(frozen=True, eq=False)
class Rollout:
    """One simulated episode of scenario `scenario`.

    trace:     float32[T, 3], (x m, y m, heading rad) of the ego per log frame, NaN where not simulated.
    crashes:   list of (frame, agent index in `scenario.agents` or -1) for every step with a crash.
    start, end: first and last simulated frame.
    highlight: agent index of the adversary (drawn and labelled like the adversary candidate), or None.
    caption:   what the picture shows (title line), e.g. "rule expert rollout · candidate 0 · solvable".
    """

    scenario: Scenario
    trace: NDArray[np.float32]
    crashes: tuple[tuple[int, int], ...]
    start: int
    end: int
    highlight: int | None = None
    caption: str | None = None


def record_rollout(s: Scenario, policy: Policy | None = None, config: SimConfig | None = None) -> Rollout:
    """Run `policy(state) -> action [1, 2]` (None: replay the log) on `s` until the episode ends."""
    batch = ScenarioBatch.from_scenarios([s])
    config = config or (replay_config(SimConfig()) if policy is None else SimConfig())
    state = core.reset(batch, config, record_trace=True)
    start, crashes = int(state.t[0]), []
    while not state.done[0]:
        if policy is None:
            state, info = core.replay_step(batch, state, config)
        else:
            state, info = core.step(batch, state, np.asarray(policy(state), np.float32).reshape(1, 2), config)
        if info.crash[0]:
            slot = int(info.collided_agent[0])
            crashes.append((int(state.t[0]), int(batch.agent_index[0, slot]) if slot >= 0 else -1))
    assert state.trace is not None
    return Rollout(s, state.trace[0, : s.num_frames].copy(), tuple(crashes), start, int(state.t[0]))


def rollout_scenario(s: Scenario, trace: NDArray[np.floating]) -> Scenario:
    """`s` with the SDC's track replaced by `trace` float[T, 3] (valid where finite, velocity by differences).

    current_index moves to the first simulated frame when the trace does not cover it.
    """
    trace = np.asarray(trace, dtype=np.float64)
    if trace.shape != (s.num_frames, 3):
        raise ScenarioValidationError("trace", f"expected shape ({s.num_frames}, 3), got {trace.shape}")
    ok = np.all(np.isfinite(trace), axis=1)
    if not ok.any():
        raise ScenarioValidationError("trace", "the trace has no simulated frame")
    a, i = s.agents, s.sdc_index
    position, heading, velocity, valid = (np.array(x) for x in (a.position, a.heading, a.velocity, a.valid))
    xy = np.where(ok[:, None], trace[:, :2], 0.0)
    position[i], heading[i], valid[i] = xy, np.where(ok, (trace[:, 2] + np.pi) % (2 * np.pi) - np.pi, 0.0), ok
    vel = np.zeros_like(xy)
    vel[1:] = np.diff(xy, axis=0) / s.dt
    velocity[i] = np.where((ok & np.roll(ok, 1))[:, None], vel, 0.0)
    agents = Agents(a.ids, a.type, position, heading, velocity, a.size, valid)
    current = s.current_index if ok[s.current_index] else int(np.argmax(ok))  # the SDC must be valid there
    return s.replace(agents=agents, current_index=current)


def _crash_marks(ax: object, s: Scenario, style: st.Style) -> tuple[object, Polygon]:
    """Artists for crash positions (scatter) and the collided agent's outline (polygon)."""
    dots = ax.scatter([], [], s=style.lw(60), marker="X", c=CRASH_COLOR, edgecolors="white", zorder=11)  # type: ignore[attr-defined]
    outline = Polygon(np.zeros((4, 2)), closed=True, fill=False, ec=CRASH_COLOR, lw=style.lw(2.4), zorder=10.5)
    outline.set_visible(False)
    ax.add_patch(outline)  # type: ignore[attr-defined]
    return dots, outline


def _update_crashes(dots: object, outline: Polygon, r: Rollout, frame: int) -> None:
    hits = [(f, k) for f, k in r.crashes if f <= frame]
    xy = np.array([r.trace[f, :2] for f, _ in hits]).reshape(-1, 2)
    dots.set_offsets(xy)  # type: ignore[attr-defined]
    agent = next((k for f, k in reversed(hits) if k >= 0 and r.scenario.agents.valid[k, frame]), -1)
    outline.set_visible(agent >= 0)
    if agent >= 0:
        a = r.scenario.agents
        corners = box_corners(
            a.position[agent, frame][None], a.heading[agent, frame][None], a.size[agent, :1], a.size[agent, 1:2]
        )
        outline.set_xy(corners[0])


def render_rollout_gif(
    r: Rollout, path_gif: Path | str, fps: int = 10, every: int = 1, view: str = "follow",
    size_m: float = DEFAULT_FOLLOW_M,
) -> Path:  # fmt: skip
    """Animate rollout `r` (frames start..end) to a GIF with the scenario renderer's look; returns the path.

    view "follow" (default): a `size_m` window that moves with the ego; "full": one view of its whole path.
    """
    if fps < 1 or every < 1:
        raise ScenarioValidationError("render_rollout_gif", f"fps and every must be >= 1 (got {fps}, {every})")
    check_view(view, size_m)
    s = rollout_scenario(r.scenario, r.trace)
    views: list[View] | None = None
    if view == "follow":
        views = sdc_follow_views(s, size_m)
        first, bounds = views[r.start], union_bounds(views[r.start : r.end + 1])
    else:
        path = r.trace[np.all(np.isfinite(r.trace), axis=1), :2]
        first = compute_view(path, np.vstack([r.scenario.route, path]), max_half=135.0)
        bounds = first.bounds
    fig, canvas, layer, clock = draw_scene(
        s, r.highlight, first, st.GIF_STYLE, trace=True, map_bounds=bounds, caption=r.caption
    )
    dots, outline = _crash_marks(fig.axes[0], s, st.GIF_STYLE)

    def update(frame: int) -> None:
        layer.update(frame)
        _update_crashes(dots, outline, r, frame)
        crashed = sum(f <= frame for f, _ in r.crashes)
        clock.set_text(clock_text(s, frame) + (f"   crashes: {crashed}" if crashed else ""))

    moving = [*layer.artists, clock, dots, outline]
    images = play(fig, canvas, moving, range(r.start, r.end + 1, every), update, views)
    return write_gif(images, Path(path_gif), fps)


def render_state_frame(
    s: Scenario, state: SimState, env: int = 0, view: str = "follow", size_m: float = DEFAULT_FOLLOW_M
) -> NDArray[np.uint8]:
    """One RGB frame (uint8[H, W, 3]) of environment `env` of `state` (needs `record_trace=True`).

    view "follow" (default): a `size_m` window ahead of the ego; "full": its path so far.
    """
    if state.trace is None:
        raise ScenarioValidationError("state.trace", "render needs a state reset with record_trace=True")
    check_view(view, size_m)
    frame = int(state.t[env])
    r = Rollout(s, state.trace[env, : s.num_frames], (), frame, frame)
    sc = rollout_scenario(s, r.trace)
    path = r.trace[np.all(np.isfinite(r.trace), axis=1), :2]
    shown = sdc_follow_views(sc, size_m)[frame] if view == "follow" else compute_view(path[-1:], path)
    _, canvas, layer, clock = draw_scene(sc, None, shown, st.GIF_STYLE, trace=True, caption="simulated episode")
    layer.update(frame)
    clock.set_text(clock_text(sc, frame))
    canvas.draw()
    return np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[..., :3])
