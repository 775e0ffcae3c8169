"""One split of the synthesised default set, synthesised on demand (what `alignadv data synth` would write).

`synth_split_ids(n, seed)` gives the train / test ids exactly as `alignadv data synth --n n --seed seed` splits
them; `synth_split(n, seed, split)` synthesises only that split's scenarios, in id order. The environments,
the generator's jobs and the evaluations read the default set through these, so none needs a dataset folder.
"""

from __future__ import annotations

from alignadv.scenario.synth.config import SynthConfig
from alignadv.scenario.synth.generate import family_schedule, scenario_id, synthesize_indices
from alignadv.scenario.synth.splits import split_sizes, stratified_split
from alignadv.scenario.types import Scenario


def synth_split_ids(n: int, seed: int) -> dict[str, list[str]]:
    """{"train": ids, "test": ids} exactly as `alignadv data synth --n n --seed seed` splits them."""
    schedule = family_schedule(n, dict(SynthConfig(n=n, seed=seed).family_weights), seed)
    ids = [scenario_id(seed, i, f) for i, f in enumerate(schedule)]
    return stratified_split(ids, schedule, split_sizes(n)[1], seed)


def synth_split(n: int, seed: int, split: str | None, only: set[str] | None = None) -> list[Scenario]:
    """The scenarios of one split of `synthesize(n, seed)` (only those are synthesised; with `only`, only those
    ids of it), in id order."""
    cfg = SynthConfig(n=n, seed=seed)
    schedule = family_schedule(n, dict(cfg.family_weights), seed)
    wanted = set(synth_split_ids(n, seed)[split]) if split is not None else None
    if only is not None:
        wanted = (wanted if wanted is not None else set(only)) & set(only)
    tasks = [(i, f) for i, f in enumerate(schedule) if wanted is None or scenario_id(seed, i, f) in wanted]
    return [x.scenario for x in sorted(synthesize_indices(tasks, cfg), key=lambda x: x.scenario.id)]


__all__ = ["synth_split", "synth_split_ids"]
