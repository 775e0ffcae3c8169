"""The paper's Table 2 over all K candidates, and the attack strength of the chosen variants (issue 14).

`candidate_quality(scenarios, model)`: the model proposes K candidates for every scenario's adversary, the
privileged experts (rule + search ensemble, `expert.evaluate`) drive every candidate closed-loop, and

- unsolvable: candidates no expert solves (collision, or RC < η_rc = 0.85); solvable_rate = 1 − unsolvable / all;
- expert_crash_rate: candidates in whose rollout the solving (else the rule) expert collides;
- min_ttc_s: the mean, over candidates whose rollout came within the TTC horizon (10 s), of the rollout's
  minimum time-to-collision between the ego and any agent (ScenarioEnv's box TTC; only the adversary moves
  differently between candidates); `min_ttc_finite` counts those candidates;
- APD: per scenario, the mean over the K(K−1)/2 candidate pairs of their time-averaged L2 distance over the
  80 future frames; FPD: the same for the final points; variance: the time-averaged trace of the positional
  covariance of the K candidates (m²); each averaged over the scenarios.

`attack_strength(scenarios, model, mode, policy)`: `generate` picks one variant per scenario (CAT's score
against the logged ego path); of the chosen variants, the share in which the log-replayed ego (its logged
poses, boxes checked every frame) overlaps the adversary, and the share in which the policy (a
`PolicyBundle`, e.g. π_E1), driven closed-loop in our simulator, crashes; plus the policy's crash rate on
the same bases unperturbed. Pure computation (no I/O).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.generator.dpo import judge
from alignadv.generator.features import adversary_of
from alignadv.generator.generate import EGO_HALF, Mode, generate, logged_prior
from alignadv.generator.model import Forecaster
from alignadv.generator.selection import collision_probabilities, poses
from alignadv.scenario.types import Scenario, apply_variant


def diversity(traj: NDArray[np.floating]) -> dict[str, float]:
    """APD / FPD (m) and variance (m²) of candidates [B, K, F, 2] (module docstring), averaged over B."""
    t = np.asarray(traj, np.float64)
    b, k = t.shape[:2]
    if k < 2 or b == 0:
        return {"apd_m": 0.0, "fpd_m": 0.0, "variance_m2": 0.0}
    d = np.linalg.norm(t[:, :, None] - t[:, None, :], axis=-1)  # [B, K, K, F]
    upper = np.triu_indices(k, 1)
    pair_time = d.mean(-1)[:, upper[0], upper[1]]  # [B, P]
    pair_final = d[..., -1][:, upper[0], upper[1]]
    centred = t - t.mean(axis=1, keepdims=True)
    trace = (centred**2).sum(-1).sum(1) / (k - 1)  # [B, F]: trace of the unbiased covariance over the K
    return {
        "apd_m": float(pair_time.mean()),
        "fpd_m": float(pair_final.mean()),
        "variance_m2": float(trace.mean()),
    }


def candidate_quality(scenarios: Sequence[Scenario], model: Forecaster, k: int = 32) -> dict[str, Any]:
    """Table 2's row for `model` on `scenarios` (module docstring); `min_ttc` lists every finite value."""
    _, traj, v, kept = judge(scenarios, model, k)
    n = int(v.solvable.size)
    ttc = np.asarray(v.min_ttc, np.float64)
    finite = ttc[np.isfinite(ttc)]
    unsolvable = int((~v.solvable).sum())
    return {
        "scenarios": len(kept),
        "skipped_no_adversary": len(scenarios) - len(kept),
        "candidates": n,
        "unsolvable": unsolvable,
        "solvable_rate": 1.0 - unsolvable / n if n else float("nan"),
        "expert_crash_rate": float(v.collision.mean()) if n else float("nan"),
        "min_ttc_s": float(finite.mean()) if len(finite) else float("nan"),
        "min_ttc_finite": len(finite),
        **diversity(traj),
        "min_ttc": finite.round(4).tolist(),
    }


PRIOR_COPIES = 5
"""Trajectories in the ego prior (paper: the policy's last 5 in this base scenario, uniform weights)."""


def policy_priors(policy: Any, scenarios: Sequence[Scenario], frames: int, observation: str = "cat"
                  ) -> dict[str, NDArray[np.float64]]:  # fmt: skip
    """{id: float64[5, F, 3]}: the policy's own deterministic rollout in each base scenario over the F frames
    after `current_index` (CAT's attack of the policy's normal trajectory); a deterministic policy drives one
    trajectory, so its 5 prior copies are identical (uniform weights make that the same as one)."""
    from alignadv.rl.evaluate import rollout_traces

    out: dict[str, NDArray[np.float64]] = {}
    for s, trace in zip(scenarios, rollout_traces(policy, scenarios, observation=observation), strict=True):
        c = s.current_index
        one = np.full((frames, 3), np.nan)
        seg = np.asarray(trace[c + 1 : c + 1 + frames], np.float64)
        one[: len(seg)] = seg
        out[s.id] = np.repeat(one[None], PRIOR_COPIES, axis=0)
    return out


def log_replay_crash(s: Scenario, variant: Any) -> bool:
    """Whether the SDC, replayed along its log, overlaps the variant's adversary at any future frame."""
    a = s.agents.ids.index(variant.adversary_id)
    adv = poses(variant.position, float(s.agents.heading[a, s.current_index]))[None]
    half = (float(s.agents.size[a, 0]) / 2, float(s.agents.size[a, 1]) / 2)
    p, _ = collision_probabilities(adv, logged_prior(s, len(variant.position)), half, EGO_HALF, check_every=1)
    return bool(p[0, 0] > 0)


def attack_strength(
    scenarios: Sequence[Scenario], model: Forecaster, mode: Mode, policy: Any | None = None, *, k: int = 32,
    observation: str = "cat",
) -> dict[str, Any]:  # fmt: skip
    """The chosen variants' attack strength (module docstring); `policy` a PolicyBundle or None."""
    usable = [s for s in scenarios if adversary_of(s, model.fcfg) is not None]
    gens = generate(usable, model, mode, k=k)
    chosen = [(s, g.variant) for s, g in zip(usable, gens, strict=True) if g.variant is not None]
    reasons: dict[str, int] = {}
    for g in gens:
        if g.choice is not None:
            reasons[g.choice.reason] = reasons.get(g.choice.reason, 0) + 1
    out: dict[str, Any] = {
        "mode": mode,
        "bases": len(usable),
        "kept_base": len(usable) - len(chosen),
        "reasons": reasons,
        "log_replay_crash_rate": float(np.mean([log_replay_crash(s, v) for s, v in chosen]))
        if chosen
        else float("nan"),
    }
    if policy is not None and chosen:
        from alignadv.rl.evaluate import evaluate_policy

        variants = [apply_variant(s, v) for s, v in chosen]
        attacked = evaluate_policy(policy, variants, observation=observation)
        plain = evaluate_policy(policy, [s for s, _ in chosen], observation=observation)
        out["policy_crash_rate"] = attacked.summary["crash_rate"]
        out["policy_crash_rate_unperturbed"] = plain.summary["crash_rate"]
        out["policy_rc"] = attacked.summary["rc"]
    return out
