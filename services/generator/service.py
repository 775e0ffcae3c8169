"""What a generator request does, over the core: resolve the base, build the ego prior, `generate()`, store.

`GeneratorService` holds the model (loaded once), the library and the verdict source (the evaluator pool's
client, or the in-process experts behind a lock: the numba kernels must not run twice at once in one
process). Its methods are plain blocking calls; the FastAPI routes run them in worker threads. Every request
counts into the library's counters (`generator_requests`, `generator_variants`, `generator_evicted`,
`generator_no_candidate`, `generator_uploads`).
"""

from __future__ import annotations

import dataclasses
import logging
import pickle
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.curriculum.library import LibraryError, ScenarioLibrary
from alignadv.errors import GenerationError
from alignadv.expert.evaluate import ExpertVerdicts, evaluate
from alignadv.generator.generate import Evaluator, Mode, generate
from alignadv.generator.model import Forecaster
from alignadv.generator.train import load_model
from alignadv.scenario.limits import DEFAULT_LIMITS
from alignadv.scenario.scenarionet import read_scenarionet_bytes
from alignadv.scenario.scenarionet_export import PICKLE_PROTOCOL, scenario_to_scenarionet
from alignadv.scenario.types import AdversarialVariant, Scenario, apply_variant
from alignadv.settings import resolve_path
from alignadv.wire.ego_prior import prior_from_trajectories
from alignadv.wire.generator_api import (
    GenerateRequest,
    GenerateResponse,
    GenerateTimings,
    LibraryStats,
    PriorSource,
    SplitStats,
    UploadFields,
    VerdictBody,
)
from services.generator.config import GeneratorConfig

log = logging.getLogger("alignadv.services.generator")
UPLOAD_SPLIT = "uploaded"
KNOWN_SPLITS = ("train", "test", UPLOAD_SPLIT)


class GeneratorService:
    """The generator shell (module docstring). `evaluator` None: the in-process experts."""

    def __init__(self, library: ScenarioLibrary, model: Forecaster, version: str, evaluator: Evaluator | None = None,
                 config: GeneratorConfig | None = None, max_upload_bytes: int = 20 << 20) -> None:  # fmt: skip
        self.library, self.model, self.version = library, model, version
        self.config = config or GeneratorConfig()
        self.max_upload_bytes = max_upload_bytes
        self._lock = threading.Lock()
        self.evaluator: Evaluator = evaluator or self._inprocess
        self._policies: OrderedDict[str, Any] = OrderedDict()
        self._policy_lock = threading.Lock()

    @classmethod
    def load(cls, library: ScenarioLibrary, config: GeneratorConfig, evaluator: Evaluator | None = None,
             max_upload_bytes: int = 20 << 20) -> GeneratorService:  # fmt: skip
        path = resolve_path(config.model)
        if not path.is_file():
            raise GenerationError(f"{path}: no such model file (pass --model, or run 'alignadv generator finetune "
                                  "--publish')")  # fmt: skip
        return cls(library, load_model(path), path.stem, evaluator, config, max_upload_bytes)

    def _inprocess(self, scenarios: Sequence[Scenario], candidates: Sequence[Sequence[AdversarialVariant]]
                   ) -> ExpertVerdicts:  # fmt: skip
        with self._lock:
            return evaluate(scenarios, candidates)

    # requests ----------------------------------------------------------------------------------
    def generate(self, req: GenerateRequest) -> GenerateResponse:
        """A variant of `req.base_id` (a variant id stands for its base), stored in the library."""
        t0 = time.perf_counter()
        self.library.count("generator_requests")
        item = self.library.scenario(req.base_id)
        if isinstance(item, AdversarialVariant):
            item = self.library.scenario(item.base_id)
        if not isinstance(item, Scenario):  # pragma: no cover - a variant's base is always a Scenario
            raise LibraryError(f"{req.base_id}: its base is not a scenario")
        return self._run(item, req.mode, req.k, req.seed, req.policy, t0, uploaded=False)

    def generate_upload(self, data: bytes, name: str, fields: UploadFields) -> GenerateResponse:
        """`generate` for an uploaded ScenarioNet pickle, first stored as a base of split 'uploaded'."""
        t0 = time.perf_counter()
        self.library.count("generator_requests")
        self.library.count("generator_uploads")
        limits = DEFAULT_LIMITS.model_copy(update={"max_file_bytes": self.max_upload_bytes})
        scenario = read_scenarionet_bytes(data, name, limits)
        self.library.add_base(scenario, UPLOAD_SPLIT)
        return self._run(scenario, fields.mode, fields.k, fields.seed, fields.policy, t0, uploaded=True)

    def _run(self, s: Scenario, mode: Mode, k: int, seed: int, policy: str | None, t0: float, uploaded: bool
             ) -> GenerateResponse:  # fmt: skip
        raw = self.model.cfg.raw_modes
        if not 1 <= k <= raw:
            raise GenerationError(f"K = {k} is out of range (1 ... {raw} raw modes of this model)")
        prior, source = self._prior(s, policy)
        n = self.library.count("generator_variant_ids")
        (g,) = generate([s], self.model, mode, k=k, priors=None if prior is None else {s.id: prior},
                        id_prefix=f"v{n}-", generator_version=self.version, evaluator=self.evaluator)  # fmt: skip
        t1 = time.perf_counter()
        evicted: tuple[str, ...] = ()
        verdict = None
        variant = g.variant
        if variant is not None and g.choice is not None:
            if g.verdicts is not None:
                verdict = _verdict_at(g.verdicts, g.choice.index)
                variant = dataclasses.replace(variant, verdict=verdict)
            evicted = self.library.add_variant(variant)
            self.library.count("generator_variants")
            if evicted:
                self.library.count("generator_evicted", len(evicted))
        elif mode != "replay":
            self.library.count("generator_no_candidate")
        t2 = time.perf_counter()
        if mode == "replay":
            reason = "replay mode: the base is played as logged"
        elif g.choice is not None and variant is None:
            reason = f"no allowed candidate ({g.choice.reason})"
        else:
            reason = g.choice.reason if g.choice is not None else ""
        return GenerateResponse(
            variant_id=None if variant is None else variant.id, base_id=s.id,
            adversary_id=None if g.adversary is None else s.agents.ids[g.adversary],
            score=None if variant is None else variant.score,
            verdict=None if verdict is None else VerdictBody.of(verdict), evicted=list(evicted), reason=reason,
            mode=mode, k=k, seed=seed, prior=source, generator_version=self.version, uploaded=uploaded,
            timings=GenerateTimings(**g.seconds, store=t2 - t1, total=time.perf_counter() - t0),
        )  # fmt: skip

    def _prior(self, s: Scenario, policy: str | None) -> tuple[np.ndarray | None, PriorSource]:
        """The ego prior: the policy's own rollout, else the library's last ego trajectories, else the log."""
        frames = self.model.fcfg.future
        if policy is not None:
            from alignadv.generator.quality import policy_priors

            return policy_priors(self._policy(policy), [s], frames)[s.id], "policy"
        stored = prior_from_trajectories(s, self.library.ego_prior(s.id), frames)
        return (stored, "library") if stored is not None else (None, "log")

    def _policy(self, path: str) -> Any:
        from alignadv.rl.bundle import PolicyBundle

        key = str(resolve_path(Path(path)))
        with self._policy_lock:
            if key in self._policies:
                self._policies.move_to_end(key)
                return self._policies[key]
        bundle = PolicyBundle.load(key)
        with self._policy_lock:
            self._policies[key] = bundle
            while len(self._policies) > self.config.policy_cache:
                self._policies.popitem(last=False)
        return bundle

    # reads -------------------------------------------------------------------------------------
    def variant(self, variant_id: str) -> AdversarialVariant:
        item = self.library.scenario(variant_id)
        if not isinstance(item, AdversarialVariant):
            raise LibraryError(f"{variant_id}: no such variant (it is a base scenario)")
        return item

    def variant_scenarionet(self, variant_id: str) -> bytes:
        """The variant applied to its base as a ScenarioNet pickle (what `--export-scenarionet` writes)."""
        v = self.variant(variant_id)
        base = self.library.scenario(v.base_id)
        assert isinstance(base, Scenario)
        return pickle.dumps(scenario_to_scenarionet(apply_variant(base, v)), protocol=PICKLE_PROTOCOL)

    def stats(self) -> LibraryStats:
        splits = {}
        for split in _splits(self.library):
            bases = len(self.library.bases(split))
            splits[split] = SplitStats(bases=bases, variants=len(self.library.ids(split)) - bases)
        return LibraryStats(size=self.library.size(), splits=splits, counters=self.library.counters())


def _verdict_at(v: ExpertVerdicts, j: int) -> Any:
    """The `Verdict` of candidate j of one scenario's verdicts [K] (as `generate` hands them back)."""
    return ExpertVerdicts(*(np.asarray(getattr(v, f))[None] for f in ExpertVerdicts.__dataclass_fields__)).verdict(0, j)


def _splits(library: ScenarioLibrary) -> list[str]:
    """The library's splits: the `bases:{split}` keys of a Redis library (DESIGN.md layout), else the known ones."""
    client, prefix = getattr(library, "client", None), getattr(library, "prefix", None)
    if client is None or prefix is None:
        return [s for s in KNOWN_SPLITS if library.bases(s)]
    head = f"{prefix}bases:"
    return sorted(k.decode()[len(head) :] for k in client.scan_iter(match=head + "*", count=1000))
