"""What a predict request does, over the core: resolve the ids, gather what the predictor needs, predict.

The predictors and their rules live in `alignadv.predictor` (a registry); this shell reads their plain inputs
from the library: the success flags of each id's recorded outcomes (one round trip for all ids on Redis), the
static score of each id (`curriculum.samplers.static_score`, cached: library scenarios never change), the
policy bundle when a predictor rolls one out. Counts `predictor_requests` in the library.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from alignadv.curriculum.library import LibraryError, Outcome, ScenarioLibrary
from alignadv.curriculum.samplers import static_score
from alignadv.predictor import PredictorError, PredictorInputs, make_predictor
from alignadv.scenario.types import AdversarialVariant, Scenario
from alignadv.wire.predictor_api import PredictRequest, PredictResponse


class PredictorService:
    """The predictor shell (module docstring)."""

    def __init__(self, library: ScenarioLibrary) -> None:
        self.library = library
        self._scores: dict[str, float] = {}
        self._lock = threading.Lock()

    def predict(self, req: PredictRequest) -> PredictResponse:
        t0 = time.perf_counter()
        predictor = make_predictor(req.predictor)
        self.library.count("predictor_requests")
        split_ids = self.library.ids(req.split)
        if req.scenario_ids is None:
            ids = split_ids
        else:
            known = set(split_ids)
            unknown = [sid for sid in req.scenario_ids if sid not in known]
            if unknown:
                shown = ", ".join(unknown[:5]) + (f" (+{len(unknown) - 5} more)" if len(unknown) > 5 else "")
                raise LibraryError(f"no such scenario in split '{req.split}' of the library: {shown}")
            ids = tuple(dict.fromkeys(req.scenario_ids))
        inputs = PredictorInputs(
            ids=tuple(ids),
            successes=self._successes(ids) if "history" in predictor.needs else {},
            static_scores=self._static_scores(ids) if "static_score" in predictor.needs else {},
            policy=self._policy(req) if "policy" in predictor.needs else None,
        )
        p_hat = predictor.predict(inputs)
        return PredictResponse(predictor=req.predictor, p_hat=p_hat, n=len(p_hat), seconds=time.perf_counter() - t0)

    def _successes(self, ids: tuple[str, ...]) -> dict[str, list[bool]]:
        many = getattr(self.library, "outcomes_many", None)
        rows: dict[str, tuple[Outcome, ...]] = (
            many(list(ids)) if many is not None else {sid: self.library.outcomes(sid) for sid in ids}
        )
        return {sid: [o.success for o in out] for sid, out in rows.items()}

    def _static_scores(self, ids: tuple[str, ...]) -> dict[str, float]:
        out = {}
        for sid in ids:
            with self._lock:
                cached = self._scores.get(sid)
            if cached is None:
                item = self.library.scenario(sid)
                base = None
                if isinstance(item, AdversarialVariant):
                    found = self.library.scenario(item.base_id)
                    base = found if isinstance(found, Scenario) else None
                cached = static_score(item, base)
                with self._lock:
                    self._scores[sid] = cached
            out[sid] = cached
        return out

    def _policy(self, req: PredictRequest) -> Any:
        if req.policy is None:
            raise PredictorError(f"predictor '{req.predictor}' needs a policy (a policy bundle folder)")
        from alignadv.rl.bundle import PolicyBundle

        return PolicyBundle.load(req.policy)
