"""Preference alignment of the generator with DPO (paper §4.2, eq. L_DPO; SAGE's schedule).

Preference data: the reference generator G_ψref proposes K candidates for the adversary of every training
base scenario and the privileged experts judge each (`expert.evaluate`). Per scenario:

- solvable and unsolvable candidates both present: pairs (τ_w solvable, τ_l unsolvable) drawn uniformly,
  at most `cap` per scenario (SAGE: 8);
- every candidate solvable: nothing to learn, excluded;
- every candidate unsolvable: pseudo-pairs ranked by route completion, RC(τ_w) > RC(τ_l) + ε (ε = 0.02).

The loss, for a pair (τ_w, τ_l) of the scenario's φ_his and the frozen reference:

    L_DPO = −log σ( β [ (log G_ψ(τ_w|φ) − log G_ref(τ_w|φ)) − (log G_ψ(τ_l|φ) − log G_ref(τ_l|φ)) ] ),  β = 0.05,

log 2 at the start (G_ψ = G_ref) and falling as G_ψ moves probability from τ_l to τ_w. One optimiser step per
scenario (its pairs averaged), AdamW lr 1e-5 (SAGE). `finetune` evaluates held-out scenarios after every
epoch (solvable rate, expert crash rate, min TTC of the candidates) and keeps the best epoch. torch only.
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from alignadv.expert.evaluate import evaluate
from alignadv.generator.features import Features, adversary_of, concat, extract
from alignadv.generator.forecast import forecast
from alignadv.generator.model import Forecaster, as_tensors, log_prob
from alignadv.generator.selection import variant_from_future
from alignadv.scenario.types import Scenario

BETA = 0.05
"""β, the DPO temperature (paper Table 1)."""
EPSILON = 0.02
"""ε, the RC margin of a pseudo-pair (paper Table 1)."""


@dataclass
class Preferences:
    """Pairs over B scenarios: features [B], trajectories (agent frame, m) tau_w / tau_l [P, F, 2], owner int[P]
    (the scenario of each pair), and how the scenarios split into the three cases."""

    features: Features
    tau_w: NDArray[np.float32]
    tau_l: NDArray[np.float32]
    owner: NDArray[np.int64]
    counts: dict[str, int] = field(default_factory=dict)


def adversary_features(scenarios: Sequence[Scenario], model: Forecaster) -> tuple[Features, list[int]]:
    """φ_his of every scenario's adversary candidate (scenarios without one are left out: their indices)."""
    parts, kept = [], []
    for i, s in enumerate(scenarios):
        a = adversary_of(s, model.fcfg)
        if a is not None:
            parts.append(extract(s, np.array([a]), model.fcfg))
            kept.append(i)
    return concat(parts), kept


def judge(scenarios: Sequence[Scenario], model: Forecaster, k: int) -> tuple[Features, NDArray, Any, list[int]]:
    """(features [B], candidate trajectories [B, K, F, 2] agent frame, expert verdicts [B, K], kept indices)."""
    f, kept = adversary_features(scenarios, model)
    fc = forecast(model, f, k)
    world = f.to_world(fc.trajectories)
    subset = [scenarios[i] for i in kept]
    cands = [[variant_from_future(s, int(f.agent_index[b]), world[b, j], f"{s.id}.pref{j:02d}") for j in range(k)]
             for b, s in enumerate(subset)]  # fmt: skip
    return f, fc.trajectories, evaluate(subset, cands), kept


def build_preferences(
    scenarios: Sequence[Scenario], reference: Forecaster, *, k: int = 32, cap: int = 8, epsilon: float = EPSILON,
    seed: int = 0,
) -> Preferences:  # fmt: skip
    """Expert-labelled pairs of the reference generator's candidates (module docstring)."""
    f, traj, verdicts, _ = judge(scenarios, reference, k)
    rng = np.random.default_rng(seed)
    w, lo, owner = [], [], []
    counts = {"scenarios": f.size, "mixed": 0, "all_solvable": 0, "all_unsolvable": 0, "pseudo_pairs": 0, "pairs": 0}
    for b in range(f.size):
        ok = verdicts.solvable[b]
        rc = verdicts.route_completion[b]
        good, bad = np.flatnonzero(ok), np.flatnonzero(~ok)
        if len(good) and len(bad):
            counts["mixed"] += 1
            combos = [(int(i), int(j)) for i in good for j in bad]
            pick = rng.choice(len(combos), size=min(cap, len(combos)), replace=False)
            chosen = [combos[p] for p in pick]
        elif len(good):
            counts["all_solvable"] += 1
            continue
        else:
            counts["all_unsolvable"] += 1
            combos = [(i, j) for i in range(k) for j in range(k) if rc[i] > rc[j] + epsilon]
            if not combos:
                continue
            pick = rng.choice(len(combos), size=min(cap, len(combos)), replace=False)
            chosen = [combos[p] for p in pick]
            counts["pseudo_pairs"] += len(chosen)
        for i, j in chosen:
            w.append(traj[b, i])
            lo.append(traj[b, j])
            owner.append(b)
        counts["pairs"] += len(chosen)
    shape = (0, traj.shape[2], 2)
    return Preferences(
        f, np.asarray(w, np.float32).reshape(-1, *shape[1:]), np.asarray(lo, np.float32).reshape(-1, *shape[1:]),
        np.asarray(owner, np.int64), counts,
    )  # fmt: skip


def dpo_loss(
    policy: Forecaster, reference: Forecaster, x: dict[str, torch.Tensor], tau_w: torch.Tensor, tau_l: torch.Tensor,
    beta: float = BETA,
) -> tuple[torch.Tensor, torch.Tensor]:  # fmt: skip
    """(mean L_DPO, mean reward margin β[Δw − Δl]) over pairs whose φ_his rows are `x` (one row per pair)."""
    mu, scale, logits = policy(x)
    with torch.no_grad():
        rmu, rscale, rlogits = reference(x)
    lw = log_prob(mu, scale, logits, tau_w) - log_prob(rmu, rscale, rlogits, tau_w)
    ll = log_prob(mu, scale, logits, tau_l) - log_prob(rmu, rscale, rlogits, tau_l)
    margin = beta * (lw - ll)
    return -torch.nn.functional.logsigmoid(margin).mean(), margin.detach().mean()


def heldout_stats(model: Forecaster, scenarios: Sequence[Scenario], k: int) -> dict[str, float]:
    """Solvable rate, expert crash rate and mean min TTC (finite ones) over all K candidates of `scenarios`."""
    _, _, v, _ = judge(scenarios, model, k)
    ttc = v.min_ttc[np.isfinite(v.min_ttc)]
    return {
        "solvable_rate": float(v.solvable.mean()),
        "expert_crash_rate": float(v.collision.mean()),
        "min_ttc_s": float(ttc.mean()) if len(ttc) else float("nan"),
        "candidates": int(v.solvable.size),
    }


def finetune(
    reference: Forecaster, prefs: Preferences, heldout: Sequence[Scenario], *, epochs: int = 20, lr: float = 1e-5,
    beta: float = BETA, k: int = 32, seed: int = 0, log: Callable[[dict[str, Any]], None] = lambda r: None,
    checkpoint: Path | str | None = None,
) -> tuple[Forecaster, list[dict[str, Any]]]:  # fmt: skip
    """DPO against the frozen `reference`; (the best epoch's model by held-out solvable rate, per-epoch history).

    checkpoint: a file written after every epoch (model, optimiser, history, best epoch); when it exists the
    run continues from it, so a killed fine-tuning resumes where it stopped (same result as uninterrupted)."""
    torch.manual_seed(seed)
    policy = copy.deepcopy(reference)
    ref = copy.deepcopy(reference).eval()
    for p in ref.parameters():
        p.requires_grad_(False)
    opt = torch.optim.AdamW(policy.parameters(), lr=lr)
    rows = np.unique(prefs.owner)
    ckpt = Path(checkpoint) if checkpoint is not None else None
    history: list[dict[str, Any]]
    if ckpt is not None and ckpt.exists():
        doc = torch.load(ckpt, map_location="cpu", weights_only=False)
        policy.load_state_dict(doc["model"])
        opt.load_state_dict(doc["optimizer"])
        history, best_state, best_score = doc["history"], doc["best_state"], doc["best_score"]
        best_epoch = int(doc["best_epoch"])
    else:
        start = heldout_stats(policy, heldout, k) if heldout else {}
        history = [{"epoch": 0, **{f"heldout/{a}": b for a, b in start.items()}}]
        best_state, best_score = copy.deepcopy(policy.state_dict()), start.get("solvable_rate", -1.0)
        best_epoch = 0
        log(history[0])
    for epoch in range(len(history), epochs + 1):
        policy.train()
        order = np.random.default_rng([seed, epoch]).permutation(rows)
        t0, total, margins = time.perf_counter(), 0.0, 0.0
        for b in order:
            pairs = np.flatnonzero(prefs.owner == b)
            x = as_tensors(prefs.features.take(np.full(len(pairs), b)))
            loss, margin = dpo_loss(policy, ref, x, torch.as_tensor(prefs.tau_w[pairs]),
                                    torch.as_tensor(prefs.tau_l[pairs]), beta)  # fmt: skip
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach())
            margins += float(margin)
        n = max(len(rows), 1)
        record: dict[str, Any] = {
            "epoch": epoch, "loss": total / n, "reward_margin": margins / n, "train_s": time.perf_counter() - t0,
        }  # fmt: skip
        if heldout:
            stats = heldout_stats(policy, heldout, k)
            record.update({f"heldout/{a}": b for a, b in stats.items()})
            if stats["solvable_rate"] > best_score:
                best_score, best_state = stats["solvable_rate"], copy.deepcopy(policy.state_dict())
                best_epoch = epoch
        record["best_epoch"] = best_epoch
        history.append(record)
        if ckpt is not None:
            tmp = ckpt.with_name(ckpt.name + ".tmp")
            torch.save({"model": policy.state_dict(), "optimizer": opt.state_dict(), "history": history,
                        "best_state": best_state, "best_score": best_score, "best_epoch": best_epoch}, tmp)  # fmt: skip
            os.replace(tmp, ckpt)
        log(record)
    policy.load_state_dict(best_state)
    return policy.eval(), history
