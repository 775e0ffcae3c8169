"""The two baselines of the paper's comparison (§5), as predictors of success p̂:

- "history": p̂ = mean success over the last `window` recorded episodes of the scenario (W = 10), the prior
  0.5 for a scenario never played — the history sampler's rule (curriculum.samplers) read as a prediction;
- "static": p̂ = 1 / s from the static complexity score s = `static_score` >= 1 (curriculum.samplers: 1 +
  vehicles near the SDC's path + 10 m / max(closest approach, 2 m), + 1 for a variant). An empty road
  (s = 1) predicts success 1; the mapping is monotone and, unlike 1 − s / max s, does not depend on
  which other ids are in the same request.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from alignadv.predictor.base import Need, PredictorError, PredictorInputs, register


@register
class HistoryPredictor:
    """p̂ = mean success of the last `window` outcomes; `prior` for an unplayed scenario (module docstring)."""

    name: ClassVar[str] = "history"
    needs: ClassVar[frozenset[Need]] = frozenset({"history"})

    def __init__(self, window: int = 10, prior: float = 0.5) -> None:
        if window < 1 or not 0.0 <= prior <= 1.0:
            raise PredictorError(f"history predictor: window >= 1 and prior in [0, 1], got {window}, {prior}")
        self.window, self.prior = window, prior

    def predict(self, inputs: PredictorInputs) -> dict[str, float]:
        out = {}
        for sid in inputs.ids:
            recent = list(inputs.successes.get(sid, ()))[-self.window :]
            out[sid] = float(np.mean(recent)) if recent else self.prior
        return out


@register
class StaticPredictor:
    """p̂ = 1 / static_score (module docstring)."""

    name: ClassVar[str] = "static"
    needs: ClassVar[frozenset[Need]] = frozenset({"static_score"})

    def predict(self, inputs: PredictorInputs) -> dict[str, float]:
        missing = [sid for sid in inputs.ids if sid not in inputs.static_scores]
        if missing:
            raise PredictorError(f"static predictor: no static score for {', '.join(missing[:5])}")
        out = {}
        for sid in inputs.ids:
            score = float(inputs.static_scores[sid])
            if not np.isfinite(score) or score < 1.0:
                raise PredictorError(f"static predictor: {sid} has static score {score}, expected finite >= 1")
            out[sid] = 1.0 / score
        return out
