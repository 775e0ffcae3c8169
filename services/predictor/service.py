"""What a predict request does, over the core: resolve the ids, gather what the predictor needs, predict.

The predictors and their rules live in `alignadv.predictor` (a registry); this shell reads their plain inputs
from the library: the success flags of each id's recorded outcomes (one round trip for all ids on Redis), the
static score of each id (`curriculum.samplers.static_score`, cached: library scenarios never change), the
policy bundle when a predictor reads one (loaded once per policy version: folder and weights-file time), the
rollout contexts of the ids (one round trip on Redis; a variant never played reads its base's). Predictor
instances are kept between requests (the capability model loads its model and expert critics once). Counts
`predictor_requests` in the library.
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
        self._predictors: dict[str, Any] = {}
        self._policies: dict[tuple[str, float], Any] = {}

    def predict(self, req: PredictRequest) -> PredictResponse:
        t0 = time.perf_counter()
        predictor = self._predictor(req.predictor)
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
            contexts=self._contexts(ids, req.split) if "context" in predictor.needs else {},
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

    def _predictor(self, name: str) -> Any:
        with self._lock:
            if name not in self._predictors:
                self._predictors[name] = make_predictor(name)
            return self._predictors[name]

    def _contexts(self, ids: tuple[str, ...], split: str) -> dict[str, Any]:
        many = getattr(self.library, "contexts_many", None)
        rows = dict(many(list(ids)) if many is not None else {sid: self.library.context(sid) for sid in ids})
        missing = {sid for sid in ids if rows[sid] is None}
        bases: dict[str, str] = {}
        if missing:
            split_bases = self.library.bases(split)
            per_base = getattr(self.library, "variants_many", None)
            found_variants = per_base(list(split_bases)) if per_base is not None else {
                b: self.library.variants(b) for b in split_bases}  # fmt: skip
            bases = {v: b for b, vs in found_variants.items() for v in vs if v in missing}
        if bases:
            wanted = sorted(set(bases.values()))
            found = dict(many(wanted) if many is not None else {b: self.library.context(b) for b in wanted})
            rows.update({sid: found.get(b) for sid, b in bases.items()})
        return rows

    def _policy(self, req: PredictRequest) -> Any:
        if req.policy is None:
            raise PredictorError(f"predictor '{req.predictor}' needs a policy (a policy bundle folder)")
        from alignadv.predictor.capability import newest_policy
        from alignadv.rl.bundle import PolicyBundle

        folder = newest_policy(req.policy)
        key = (str(folder), (folder / "weights.pt").stat().st_mtime if (folder / "weights.pt").exists() else 0.0)
        with self._lock:
            if key not in self._policies:
                self._policies = {key: PolicyBundle.load(folder)}  # one policy version at a time
            return self._policies[key]
