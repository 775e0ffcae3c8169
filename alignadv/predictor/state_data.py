"""The state data set D_state and the probe-state job (paper §4.3.1): rollouts of several policies, then S_probe.

D_state: every decision state of one deterministic episode per scenario for each policy (`rl.evaluate.
rollout_states`), on the synthesised training split (naturalistic logs; the real files are test data and never
used), with the TTC right after each step. `build_probes` selects S_probe from it (`probes.select_probes`),
writes the artefact (`probes.npz`), a summary (`probes.json`) and a picture (`probes.png`: a t-SNE map of a
sample of D_state with the probes marked, representative and critical apart; the paper shows a UMAP, which is
not installed here, and t-SNE shows the same coverage question).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.predictor.probes import CRIT, PROBE_COUNT, REPRESENTATIVE, ProbeSet, select_probes
from alignadv.scenario.types import Scenario


@dataclass(frozen=True, eq=False)
class StateData:
    """D_state: states float32[N, D], ttc float32[N], policy index int16[N] (into `policies`)."""

    states: NDArray[np.float32]
    ttc: NDArray[np.float32]
    policy: NDArray[np.int16]
    policies: tuple[str, ...]


def collect_states(bundles: Sequence[str | Path], scenarios: Sequence[Scenario], observation: str = "cat"
                   ) -> StateData:  # fmt: skip
    """D_state from one deterministic episode per scenario of each policy bundle."""
    from alignadv.rl.bundle import PolicyBundle
    from alignadv.rl.evaluate import rollout_states

    xs, ts, ps = [], [], []
    for k, path in enumerate(bundles):
        for rec in rollout_states(PolicyBundle.load(path), scenarios, observation=observation):
            xs.append(rec.obs)
            ts.append(rec.ttc)
            ps.append(np.full(len(rec.obs), k, np.int16))
    return StateData(np.concatenate(xs), np.concatenate(ts), np.concatenate(ps), tuple(str(b) for b in bundles))


def build_probes(
    data: StateData,
    out_dir: str | Path,
    m: int = PROBE_COUNT,
    n_rep: int = REPRESENTATIVE,
    seed: int = 0,
    plot_sample: int = 3000,
    meta: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """S_probe from `data` into `out_dir` (probes.npz, probes.json, probes.png); returns the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    probes = select_probes(data.states, data.ttc, m=m, n_rep=n_rep, seed=seed,
                           meta={"policies": list(data.policies), **(meta or {})})  # fmt: skip
    probes.save(out / "probes.npz")
    crit_ttc = probes.ttc[probes.kind == CRIT]
    finite = np.isfinite(data.ttc)
    summary = {
        "m": probes.m, "n_rep": int((probes.kind != CRIT).sum()), "n_crit": len(crit_ttc),
        "d_state": len(data.states), "state_dim": int(data.states.shape[1]), "policies": list(data.policies),
        "states_with_ttc": float(finite.mean()), "crit_ttc_min_s": float(crit_ttc.min()) if len(crit_ttc) else None,
        "crit_ttc_max_s": float(crit_ttc.max()) if len(crit_ttc) else None,
        "d_state_ttc_median_s": float(np.median(data.ttc[finite])) if finite.any() else None,
        "digest": probes.digest, "seed": seed, **(meta or {}),
    }  # fmt: skip
    (out / "probes.json").write_text(json.dumps(summary, indent=2) + "\n")
    _plot(data, probes, out / "probes.png", plot_sample, seed)
    return summary


def _plot(data: StateData, probes: ProbeSet, path: Path, sample: int, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE

    rng = np.random.default_rng(seed)
    pick = rng.choice(len(data.states), size=min(sample, len(data.states)), replace=False)
    both = np.concatenate([data.states[pick], probes.states])
    xy = TSNE(n_components=2, random_state=seed, init="pca", perplexity=30).fit_transform(both)
    cloud, probe_xy = xy[: len(pick)], xy[len(pick) :]
    fig, ax = plt.subplots(figsize=(7, 6), dpi=120)
    ax.scatter(cloud[:, 0], cloud[:, 1], s=3, c="#c8c8c8", label=f"D_state sample ({len(pick)} of {len(data.states)})")
    rep = probes.kind != CRIT
    ax.scatter(probe_xy[rep, 0], probe_xy[rep, 1], s=22, c="#1f77b4", label=f"S_rep: K-Means centroids ({rep.sum()})")
    ax.scatter(probe_xy[~rep, 0], probe_xy[~rep, 1], s=28, c="#d62728", marker="^",
               label=f"S_crit: lowest TTC ({(~rep).sum()})")  # fmt: skip
    ax.set_title(f"{probes.m} probe states over the state space (t-SNE)")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
