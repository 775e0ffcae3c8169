"""The forecaster's pretraining data and its evaluation against the baselines (issue 14, "Pretraining").

Training samples: every vehicle with a full 1 s history and 8 s future in the training split of the default
synthesised set, plus `extra` further synthesised scenarios from seeds disjoint from the base set's
(`EXTRA_SEED_BASE` + k); validation: the test split. `forecasting_report` scores a model and both baselines
(constant velocity, lane following) at K = 1, 6 and 32 on any named scenario sets (test split, real files).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from alignadv.generator.baselines import constant_velocity, lane_following
from alignadv.generator.config import FeatureConfig
from alignadv.generator.features import Features, concat, training_features
from alignadv.generator.forecast import forecast
from alignadv.generator.metrics import summary
from alignadv.generator.model import Forecaster
from alignadv.scenario.types import Scenario

EXTRA_SEED_BASE = 1000
"""Extra pretraining scenarios come from synthesis seeds 1000, 1001, ... (the base set is seed 0)."""
EXTRA_PER_SEED = 100


def extra_scenarios(n: int, workers: int = 2) -> list[Scenario]:
    """n synthesised scenarios from seeds disjoint from the default set's (EXTRA_PER_SEED per seed)."""
    from alignadv.scenario.synth.generate import synthesize

    out: list[Scenario] = []
    seed = EXTRA_SEED_BASE
    while len(out) < n:
        out += synthesize(min(EXTRA_PER_SEED, n - len(out)), seed=seed, workers=workers)
        seed += 1
    return out


def pretraining_features(
    train: Sequence[Scenario], extra: Sequence[Scenario], cfg: FeatureConfig | None = None
) -> Features:
    """Samples of the training split and the extra scenarios, in that order."""
    cfg = cfg or FeatureConfig()
    return concat([training_features(train, cfg)] + ([training_features(extra, cfg)] if extra else []))


def forecasting_report(model: Forecaster, sets: Mapping[str, Sequence[Scenario]], ks: tuple[int, ...] = (1, 6, 32)
                       ) -> dict[str, Any]:  # fmt: skip
    """{set: {"samples", "model"|"constant_velocity"|"lane_following": {K: minADE / minFDE / miss_rate}}}."""
    out: dict[str, Any] = {}
    kmax = max(ks)
    for name, scenarios in sets.items():
        f = training_features(scenarios, model.fcfg)
        by_id = {s.id: s for s in scenarios}
        preds: dict[str, np.ndarray] = {
            "model": forecast(model, f, min(kmax, model.cfg.k)).trajectories,
            "constant_velocity": constant_velocity(f, kmax),
            "lane_following": lane_following(f, by_id, kmax),
        }
        row: dict[str, Any] = {"scenarios": len(scenarios), "samples": f.size}
        for who, p in preds.items():
            row[who] = {str(k): summary(p, f.future, f.future_valid, min(k, p.shape[1])) for k in ks}
        out[name] = row
    return out
