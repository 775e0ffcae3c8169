"""The paper's privileged rule-based expert π_expert (appendix "Rule-based expert policy"), batched.

Per step, for B environments at once: (1) reference speed v_ref = max(v_dyn, v_pace), v_dyn the
75th percentile of the speeds of valid vehicles within the perception radius, v_pace the speed that
regains the logged SDC's progress along the route within `pace_lead` (our addition, module
config); (2) capped by the intersection speed limit when consecutive waypoint directions of the
reference path ahead turn sharply (dot product below cos 15°); (3) a red light on the route ahead
sets the target to 0 (reached at the stop line through a sqrt(2 a d) ramp); (4) the forecast
of the ego on the kinematic bicycle against the agents' privileged futures over H:
a frontal or lateral threat sets v_target = 0 (emergency brake); a rear threat closing faster than
`rear_closing_speed` with a clear path ahead under full throttle sets v_target = v_max (evasive
acceleration); (5) decoupled PID: longitudinal on the speed error -> acceleration, lateral on the
heading error α to a look-ahead point on the reference path at L_d ∝ speed (pure-pursuit
proportional term) -> curvature; both are inverted through the simulator's documented action
mapping (`dynamics.throttle_for_acceleration`, `steering_for_curvature`) into [steer, throttle]
in [-1, 1]². The PID memory is per environment and resets when an episode starts (steps == 0).
The decision runs as one compiled kernel per step (rule_kernel.py, numba), rows in parallel; the
vectorised NumPy formulation it replaced is kept as the test oracle (tests/unit/expert/numpy_rule.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.expert import rule_kernel
from alignadv.expert.config import ExpertConfig
from alignadv.expert.context import ExpertContext
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.state import SimState

F32 = np.float32
PARALLEL_MIN_ROWS = 512
"""Rows from which `RuleExpert` runs the kernel on all of numba's threads by default."""


@dataclass
class _Memory:
    """PID memory per environment: speed-error integral (m), heading-error integral (rad·s), last α (rad),
    and whether the ego committed to stop at a red light on the last step (no dilemma-zone re-check then)."""

    speed_int: NDArray[np.float32]
    heading_int: NDArray[np.float32]
    last_alpha: NDArray[np.float32]
    stopping: NDArray[np.bool_]


class RuleExpert:
    """π_expert bound to one batch: `expert(state) -> action float32[B, 2]` (a simulator Policy).

    Exposes the last step's decision for tests and rendering: `last_target` (m/s), `last_mode`
    (int8[B]: 0 cruise, 1 brake threat, 2 evasive acceleration, 3 red light).
    It reads from `state` only the ego pose, speed, last steering, route arclength, frame, step count
    and eligibility (never the episode flags), so it may drive `sim.decoupled.rollout`.
    """

    def __init__(
        self,
        batch: ScenarioBatch,
        context: ExpertContext,
        config: ExpertConfig | None = None,
        sim_config: SimConfig | None = None,
        parallel: bool | None = None,
    ) -> None:
        """parallel: spread rows over numba's threads (None: from PARALLEL_MIN_ROWS rows on)."""
        self.batch, self.context, self.parallel = batch, context, parallel
        self.config = config or ExpertConfig()
        self.sim = sim_config or SimConfig()
        self.memory: _Memory | None = None
        self.last_target = np.zeros(0, F32)
        self.last_mode = np.zeros(0, np.int8)
        self._params = rule_kernel.pack_params(self.config, self.sim)
        c = np.ascontiguousarray
        bt, r, ctx = batch, batch.route, context
        self._static = (
            c(bt.agent_xy),
            c(bt.agent_heading),
            c(bt.agent_vel),
            c(bt.agent_valid),
            c(bt.agent_half),
            c(bt.agent_radius),
            c(bt.agent_type),
            c(bt.last_frame),
            c(r.seg_start),
            c(r.seg_dir),
            c(r.seg_cum),
            c(r.seg_heading),
            c(r.count),
            c(r.flat_end),
            c(ctx.log_long),
            c(ctx.light_long),
            c(ctx.light_red),
        )

    def __call__(self, state: SimState) -> NDArray[np.float32]:
        b = len(state.row)
        if self.memory is None or len(self.memory.speed_int) != b:
            self.memory = _Memory(np.zeros(b, F32), np.zeros(b, F32), np.zeros(b, F32), np.zeros(b, bool))
        m, s, c = self.memory, self._static, np.ascontiguousarray
        action = np.empty((b, 2), F32)
        self.last_target, self.last_mode = np.empty(b, F32), np.empty(b, np.int8)
        parallel = b >= PARALLEL_MIN_ROWS if self.parallel is None else self.parallel
        (rule_kernel.decide_parallel if parallel else rule_kernel.decide)(
            c(state.row), c(state.t), c(state.steps), c(state.ego_xy), c(state.heading), c(state.speed),
            c(state.steering), c(state.route_long), c(state.eligible),
            *s,
            m.speed_int, m.heading_int, m.last_alpha, m.stopping,
            self._params, action, self.last_target, self.last_mode,
        )  # fmt: skip
        return action
