"""The library's stored ego trajectories as the generator's ego prior (storage format -> core format).

The library keeps the last 5 ego trajectories of a base (`ScenarioLibrary.ego_prior`), each float32[T, 2 or 3]
(x m, y m[, heading rad]) indexed by the scenario's log frame from 0, as `rl.evaluate.rollout_traces` records
them (NaN where not simulated). The CAT score wants float64[M, F, 3] poses over the F frames after
`current_index`; a trajectory without a heading column gets the heading of its motion (NaN while standing,
which the score treats as "not covered").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import Scenario


def prior_from_trajectories(s: Scenario, trajectories: Sequence[NDArray[np.floating]], frames: int
                            ) -> NDArray[np.float64] | None:  # fmt: skip
    """float64[M, F, 3] over frames current_index + 1 ... + F of `s`; None when there is no trajectory."""
    if not trajectories:
        return None
    c = s.current_index
    out = np.full((len(trajectories), frames, 3), np.nan)
    for m, traj in enumerate(trajectories):
        t = np.asarray(traj, np.float64)
        seg = t[c + 1 : c + 1 + frames]
        n = len(seg)
        out[m, :n, :2] = seg[:, :2]
        if t.shape[1] >= 3:
            out[m, :n, 2] = seg[:, 2]
        else:
            d = np.diff(t[c : c + 1 + frames, :2], axis=0)[:n]
            moving = np.hypot(d[:, 0], d[:, 1]) > 1e-3
            out[m, :n, 2] = np.where(moving, np.arctan2(d[:, 1], d[:, 0]), np.nan)
    return out
