"""Batched closed-loop driving simulator with MetaDrive ScenarioEnv semantics (paper §4 setup).

NumPy float32, B environments at once, 10 Hz, pure functions on frozen dataclasses (waymax style).
The ego is MetaDrive's Bullet raycast vehicle (or, as an option, a kinematic bicycle) driven by
MetaDrive-order actions [steering, throttle_brake] in [-1, 1]^2, blocked and pushed by vehicles it
hits; background agents replay their logs (an `AdversarialVariant` replaces one agent's future);
route completion, success, out-of-road, reward, cost and termination are ScenarioEnv's
(`shared/reference/METADRIVE_SCENARIOENV.md`, MetaDrive 0.4.3). The core here never computes an
observation (`observation/` and the gym envs build on it) and never imports MetaDrive.

Core API (stable; shapes and units are in each docstring)::

    from alignadv.sim.batch import ScenarioBatch, RowCache, agents_at
    from alignadv.sim.config import SimConfig, VehicleLimits, replay_config
    from alignadv.sim.core import reset, step, replay_step, reset_rows, rollout
    from alignadv.sim.metrics import episode_metrics, to_verdicts
    from alignadv.sim.log_tracking import TrackingController, tracking_errors
    from alignadv.sim.contacts import road_edge_distance

    batch = ScenarioBatch.from_scenarios(scenarios, variants=None, start="first", cache=RowCache())
    state = reset(batch, config)                       # SimState, one environment per batch row
    state, info = step(batch, state, action, config)   # action float32[B, 2]; info: StepInfo
    state, info = replay_step(batch, state, replay_config(config))   # ego on its logged pose
    state = reset_rows(batch, state, mask, rows)       # autoreset some environments (any batch row)
    final, infos = rollout(batch, policy_or_None, config)            # None = replay the log
    m = episode_metrics(final)                         # EpisodeMetrics: crash, oor, success, rc, ...

Pieces:
    config.py    SimConfig (every constant, ScenarioEnv defaults), RaycastVehicle (MetaDrive's DefaultVehicle
                 as a Bullet raycast vehicle) and VehicleLimits (the kinematic model and action mapping).
    batch.py     ScenarioBatch (padded arrays [B, N, T, ...]: agents, ego log, Route, map segments,
                 boundary segments + grid), RowCache, agents_at(batch, rows, frame) -> AgentFrame.
    map_segments.py  lines / road edges as ScenarioEnv builds them; the lane-line contact set.
    state.py     SimState (per-environment state, sticky episode flags, accumulators), StepInfo.
    transition.py  the one state transition: how each SimState field follows from a step (RULES).
    route.py     MetaDrive PointLane reference line, localize(route, xy, rows) -> Localization
                 (long, lat [right +], ref_heading, rc_raw, rc), heading_at, point_at, checkpoints;
                 route_kernel.py its compiled nearest-segment loop.
    geometry.py  the simulator's geometric queries (swept-SAT TTC, point/box-to-segment distances,
                 project_on_polyline) over the shared box maths of `alignadv.geometry`.
    spatial.py   uniform-grid index of static segments (exact lookups).
    dynamics.py  advance(state, action) -> EgoMotion by the raycast vehicle (vehicle.py, numba) or the
                 kinematic bicycle; spawn; the inverse mapping for controllers.
    contacts.py  which agents are present (spawn filter), ego-agent crashes and TTC, line contacts,
                 road_edge_distance; contact_response.py: a hit vehicle blocks and pushes the ego.
    reward.py    ScenarioEnv reward as named terms (REWARD_TERMS) and the cost.
    metrics.py   METRICS registry, episode_metrics, EpisodeMetrics, to_verdicts.
    core.py      reset, step, replay_step, reset_rows, rollout; decoupled.py the ego-first rollout.
    observation/ MetaDrive's observation vector (config: presets and layout; context, raycast, map, nav,
                 cells: its parts); envs.py / env_pool.py the gymnasium envs; sampler.py their reset hook.
    log_tracking.py  TrackingController: follows the logged SDC trajectory through the simulator.

Fidelity against MetaDrive 0.4.3 (`results/sim/README.md`, `docs/simulator.md`): log replay gives the
same steps, end, route completion, crash and out-of-road verdicts on all 17 real files; at identical
poses route completion agrees to 1e-6 and line contacts on every step; the vehicle reproduces
MetaDrive's recorded responses within 0.11 m after 3 s (`benchmarks/bench_vehicle.py`). Speed: the
README's benchmark table (`make bench`, `benchmarks/results/sim.json`).

Time convention: state.t is the log frame the world is shown at. reset puts the ego at its start
frame t0 (ScenarioEnv: 0); step k moves the ego for 0.1 s and evaluates everything at frame t0 + k
(agents at that frame). The episode is truncated on reaching the last logged frame T − 1.
"""
