"""The capability predictor's offline data set (paper §4.3, issue 16): consecutive checkpoint pairs of TD3 runs.

Scenarios: `n_base` scenarios of the synthesised training split (naturalistic logs; the real files are test data
and never used) and solvable adversarial variants of `n_adv` of them (the recorded fine-tuned generator, CAT
selection against the logged ego prior, the in-process experts as judges) — a library as the curriculum sees it.

Checkpoints: the policy bundles a run exported every `job.policy_every_steps` (`run_dir/policies/step_N`, or
`run_dir/learner/policies` for an `alignadv up` run), in step order; consecutive bundles with identical weights
(the warm-up, before the first update) count once.

Per checkpoint π_i (one file `policies/<run>/<step>.npz`, so a build resumes where it stopped): one deterministic
episode per scenario gives the label y_i = no collision ∧ RC ≥ 0.85 (the expert's solvability rule, the
paper's success), the episode's context (`curriculum.context`: L = 20 states, 3 initial / 5 minimum-TTC / 12
uniform) and the fingerprint f_θi on the probes. For each consecutive pair (π_{i−1}, π_i) of one run the sample
of a scenario is: the context from π_{i−1}'s episode, π_i's actions and the six Q components on it
(`features.context_features`), f_θi, and y_i; plus the three heuristic scores of Table 3 on the same context:
BC-Gap = −mean ‖π_θ(s) − π_E(s)‖ over both experts, Avg-Q = mean of (Q_θ,1 + Q_θ,2) / 2, Min-Q = min of
min(Q_θ,1, Q_θ,2) (higher = success more likely).

`assemble` stacks every pair into one `Samples` (pair index, run, step, scenario index, adversarial flag); the
split is by pairs (`split_pairs`), so a test pair's policy is never seen in training.
"""

from __future__ import annotations

import hashlib
import json
import pickle
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.curriculum.context import CONTEXT_LENGTH, context_frames
from alignadv.predictor.base import PredictorError
from alignadv.predictor.features import context_features
from alignadv.predictor.fingerprint import fingerprint
from alignadv.predictor.probes import ProbeSet
from alignadv.scenario.types import AdversarialVariant, Scenario

LABEL_RC = 0.85
"""y = 1 when the episode has no collision and route completion >= this (the solvability rule)."""
SCENARIOS_FILE = "scenarios.pkl"


@dataclass(frozen=True)
class Checkpoint:
    run: str
    step: int
    path: Path


def checkpoints(run_dir: str | Path, name: str | None = None) -> list[Checkpoint]:
    """The exported policy bundles of one run in step order, identical consecutive weights once (module doc)."""
    root = Path(run_dir)
    folder = next((p for p in (root / "policies", root / "learner" / "policies") if p.is_dir()), None)
    if folder is None:
        raise PredictorError(f"{root} has no policies/ folder (train with --set job.policy_every_steps=N)")
    out: list[Checkpoint] = []
    last = ""
    for p in sorted(folder.glob("step_*")):
        digest = hashlib.sha256((p / "weights.pt").read_bytes()).hexdigest()
        if digest != last:
            out.append(Checkpoint(name or root.name, int(p.name.split("_")[1]), p))
        last = digest
    if len(out) < 2:
        raise PredictorError(f"{folder} has {len(out)} distinct policies; a pair needs two")
    return out


@dataclass(frozen=True, eq=False)
class ScenarioSet:
    """The data set's scenarios: bases first, then applied variants (`is_adv`), with their ids."""

    scenarios: list[Scenario]
    is_adv: NDArray[np.bool_]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def ids(self) -> list[str]:
        return [s.id for s in self.scenarios]


VariantMaker = Callable[[list[Scenario]], list[AdversarialVariant | None]]
"""Scenarios -> the solvable variants it could make of them (None where no candidate was allowed; scenarios
without an adversary may be skipped). The generator's, supplied by the caller: this layer does not import it."""


def build_scenarios(n_base: int, n_adv: int, seed: int, make_variants: VariantMaker,
                    meta: dict[str, Any] | None = None) -> ScenarioSet:  # fmt: skip
    """`n_base` training-split scenarios (a seeded draw) and solvable variants of up to `n_adv` of them, asked of
    `make_variants` 32 bases at a time in a seeded order."""
    from alignadv.scenario.synth.default_set import synth_split, synth_split_ids
    from alignadv.scenario.types import apply_variant

    pool = sorted(synth_split_ids(480, 0)["train"])
    rng = np.random.default_rng(seed)
    chosen = {pool[i] for i in rng.choice(len(pool), size=min(n_base, len(pool)), replace=False)}
    bases = synth_split(480, 0, "train", only=chosen)  # only the drawn ones are synthesised
    variants: list[AdversarialVariant] = []
    picks = [bases[i] for i in rng.permutation(len(bases))]
    tried = 0
    for start in range(0, len(picks), 32):
        if len(variants) >= n_adv:
            break
        batch = picks[start : start + 32]
        tried += len(batch)
        variants += [v for v in make_variants(batch) if v is not None][: n_adv - len(variants)]
    by_id = {s.id: s for s in bases}
    adv = [apply_variant(by_id[v.base_id], v) for v in variants]
    info = {"n_base": len(bases), "n_adv": len(adv), "bases_tried_for_variants": tried, "seed": seed,
            "source": "synthesised default set, 480 seed 0 (train)", **(meta or {})}  # fmt: skip
    return ScenarioSet([*bases, *adv], np.array([False] * len(bases) + [True] * len(adv)), info)


def save_scenarios(sset: ScenarioSet, path: Path) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps({"scenarios": sset.scenarios, "is_adv": sset.is_adv, "meta": sset.meta}))
    tmp.replace(path)


def load_scenarios(path: Path) -> ScenarioSet:
    doc = pickle.loads(path.read_bytes())  # our own build's file (never user input)
    return ScenarioSet(doc["scenarios"], np.asarray(doc["is_adv"], bool), dict(doc["meta"]))


@dataclass(frozen=True, eq=False)
class PolicyRollout:
    """One checkpoint on every scenario: y bool[S], crash bool[S], rc float32[S], f float32[2M], contexts
    (states float16[S, L, D], mask bool[S, L]) for the next checkpoint's pair."""

    y: NDArray[np.bool_]
    crash: NDArray[np.bool_]
    rc: NDArray[np.float32]
    f: NDArray[np.float32]
    states: NDArray[np.float16]
    mask: NDArray[np.bool_]


def roll_out(policy: Any, sset: ScenarioSet, probes: ProbeSet) -> PolicyRollout:
    """One deterministic episode per scenario (labels, contexts) and the fingerprint of `policy`."""
    from alignadv.rl.evaluate import rollout_states

    recs = rollout_states(policy, sset.scenarios)
    crash = np.array([bool(r.metrics["crash"]) for r in recs])
    rc = np.array([float(r.metrics["route_completion"]) for r in recs], np.float32)
    s, d = len(recs), probes.states.shape[1]
    states = np.zeros((s, CONTEXT_LENGTH, d), np.float16)
    mask = np.zeros((s, CONTEXT_LENGTH), bool)
    for i, r in enumerate(recs):
        frames = context_frames(r.ttc)
        n = len(frames)
        states[i, :n], states[i, n:] = r.obs[frames], r.obs[frames[-1]]
        mask[i, :n] = True
    return PolicyRollout(~crash & (rc >= LABEL_RC), crash, rc, fingerprint(policy, probes), states, mask)


def pair_features(policy: Any, experts: Sequence[Any], prev: PolicyRollout) -> dict[str, NDArray[Any]]:
    """The pair's inputs on π_{i−1}'s contexts (module docstring): a, q, u, mask and the heuristic scores."""
    states = prev.states.astype(np.float32)
    feats = context_features(policy, experts, states, prev.mask)
    s, length, d = states.shape
    flat = states.reshape(s * length, d)
    gaps = [np.linalg.norm(feats.actions.reshape(-1, 2) - np.asarray(e.act(flat)), axis=1) for e in experts]
    gap = np.mean(gaps, axis=0).reshape(s, length)
    m = prev.mask
    own = feats.q[..., :2]
    avg_q = np.where(m, own.mean(-1), 0.0).sum(1) / m.sum(1)
    min_q = np.where(m, own.min(-1), np.inf).min(1)
    bc = -np.where(m, gap, 0.0).sum(1) / m.sum(1)
    scores = {"bc_gap": bc, "avg_q": avg_q, "min_q": min_q}
    return {"a": feats.actions, "q": feats.q, "u": feats.u, "mask": m} | {
        k: v.astype(np.float32) for k, v in scores.items()
    }


def _save_npz(path: Path, **arrays: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


def build_run(ckpts: Sequence[Checkpoint], sset: ScenarioSet, probes: ProbeSet, experts: Sequence[Any],
              out: Path) -> Iterator[tuple[Checkpoint, bool]]:  # fmt: skip
    """Roll out the checkpoints of one run in order and write each one's file with its pair; yields
    (checkpoint, built) after each (built False: its file was there, so a stopped build resumes)."""
    from alignadv.rl.bundle import PolicyBundle

    prev: PolicyRollout | None = None
    for c in ckpts:
        path = rollout_path(out, c)
        if path.exists():
            prev = load_rollout(path)
            yield c, False
            continue
        policy = PolicyBundle.load(c.path)
        cur = roll_out(policy, sset, probes)
        pair = pair_features(policy, experts, prev) if prev is not None else {}
        _save_npz(path, y=cur.y, crash=cur.crash, rc=cur.rc, f=cur.f, states=cur.states, mask=cur.mask,
                  step=c.step, has_pair=prev is not None, **{f"pair_{k}": v for k, v in pair.items()})  # fmt: skip
        prev = cur
        yield c, True


def rollout_path(out: Path, c: Checkpoint) -> Path:
    return out / "policies" / c.run / f"step_{c.step:08d}.npz"


def load_rollout(path: Path) -> PolicyRollout:
    z = np.load(path)
    return PolicyRollout(z["y"], z["crash"], z["rc"], z["f"], z["states"], z["mask"])


@dataclass(frozen=True, eq=False)
class Samples:
    """Every pair's samples stacked: f [N, 2M], a [N, L, 2], q [N, L, 6], u [N, 24], mask [N, L], y [N];
    heuristic scores [N]; prev_y [N] (π_{i−1}'s own outcome in that scenario: a reference, not a model input);
    pair int32[N] (index into `pairs`), scenario int32[N], is_adv bool[N]."""

    f: NDArray[np.float32]
    a: NDArray[np.float32]
    q: NDArray[np.float32]
    u: NDArray[np.float32]
    mask: NDArray[np.bool_]
    y: NDArray[np.bool_]
    bc_gap: NDArray[np.float32]
    avg_q: NDArray[np.float32]
    min_q: NDArray[np.float32]
    prev_y: NDArray[np.bool_]
    pair: NDArray[np.int32]
    scenario: NDArray[np.int32]
    is_adv: NDArray[np.bool_]
    pairs: list[dict[str, Any]]

    def take(self, idx: NDArray[np.int64]) -> Samples:
        return Samples(**{n: getattr(self, n)[idx] for n in SAMPLE_FIELDS}, pairs=self.pairs)


SAMPLE_FIELDS = ("f", "a", "q", "u", "mask", "y", "bc_gap", "avg_q", "min_q", "prev_y", "pair", "scenario", "is_adv")


def assemble(out: Path, sset: ScenarioSet) -> Samples:
    """Stack the pairs of every run under `out/policies` (module docstring)."""
    parts: dict[str, list[NDArray[Any]]] = {k: [] for k in SAMPLE_FIELDS}
    pairs: list[dict[str, Any]] = []
    s = len(sset.scenarios)
    for run in sorted(p for p in (out / "policies").iterdir() if p.is_dir()):
        prev_step, prev_y = None, None
        for path in sorted(run.glob("step_*.npz")):
            z = np.load(path)
            if bool(z["has_pair"]) and prev_y is not None:
                k = len(pairs)
                pairs.append({"run": run.name, "step": int(z["step"]), "prev_step": prev_step,
                              "success_rate": float(z["y"].mean())})  # fmt: skip
                parts["f"].append(np.repeat(z["f"][None], s, 0))
                for name in ("a", "q", "u", "mask", "bc_gap", "avg_q", "min_q"):
                    parts[name].append(z[f"pair_{name}"])
                parts["y"].append(z["y"])
                parts["prev_y"].append(prev_y)
                parts["pair"].append(np.full(s, k, np.int32))
                parts["scenario"].append(np.arange(s, dtype=np.int32))
                parts["is_adv"].append(sset.is_adv)
            prev_step, prev_y = int(z["step"]), z["y"]
    if not pairs:
        raise PredictorError(f"{out} holds no checkpoint pairs yet (run the build first)")
    return Samples(**{k: np.concatenate(v) for k, v in parts.items()}, pairs=pairs)


def policy_table(out: Path) -> list[dict[str, Any]]:
    """Every checkpoint's fingerprint and mean success over the scenario set (the fingerprint MAE study)."""
    rows = []
    for run in sorted(p for p in (out / "policies").iterdir() if p.is_dir()):
        for path in sorted(run.glob("step_*.npz")):
            z = np.load(path)
            rows.append({"run": run.name, "step": int(z["step"]), "f": z["f"], "success_rate": float(z["y"].mean()),
                         "crash_rate": float(z["crash"].mean())})  # fmt: skip
    return rows


def split_pairs(n_pairs: int, seed: int, val: float = 0.15, test: float = 0.2) -> dict[str, NDArray[np.int64]]:
    """Pair indices for train / val / test (a seeded permutation; disjoint, every pair in one split)."""
    if n_pairs < 3:
        raise PredictorError(f"a train / val / test split needs at least 3 pairs, got {n_pairs}")
    order = np.random.default_rng(seed).permutation(n_pairs)
    n_test, n_val = max(1, round(test * n_pairs)), max(1, round(val * n_pairs))
    return {"test": np.sort(order[:n_test]), "val": np.sort(order[n_test : n_test + n_val]),
            "train": np.sort(order[n_test + n_val :])}  # fmt: skip


def summary(samples: Samples, sset: ScenarioSet) -> dict[str, Any]:
    """Size and class balance of the assembled data set."""
    by_run: dict[str, int] = {}
    for p in samples.pairs:
        by_run[p["run"]] = by_run.get(p["run"], 0) + 1
    return {
        "pairs": len(samples.pairs), "pairs_per_run": by_run, "samples": len(samples.y),
        "scenarios": len(sset.scenarios), "adversarial_scenarios": int(sset.is_adv.sum()),
        "positive_rate": float(samples.y.mean()), "positive_rate_base": float(samples.y[~samples.is_adv].mean()),
        "positive_rate_adv": float(samples.y[samples.is_adv].mean()) if samples.is_adv.any() else None,
        "scenario_set": sset.meta,
    }  # fmt: skip


def write_json(path: Path, doc: Any) -> None:
    """Write `doc` as JSON atomically (beside, then renamed), creating the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=2, default=float) + "\n")
    tmp.replace(path)
