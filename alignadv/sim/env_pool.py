"""The scenario pool behind the gymnasium environments: scenarios, their batch and their observer.

A `ScenarioPool` holds the M scenarios an environment can reset into, one `ScenarioBatch` over all
of them (row i = scenario i, built once; sub-environments then just point at rows, so a reset
costs no preprocessing) and, unless the observation is off, an `Observer` bound to that batch.
`resolve_scenarios` turns the environment arguments (`scenarios=`, `dataset_dir=`, or nothing) into
the scenario list; with nothing it is the default set, synthesised deterministically once per
process (`default_scenarios`). `dataset_dir` is a dataset folder (`alignadv data import/synth`) or a
folder of ScenarioNet pickles: those are imported once (restricted unpickler, `import_scenarionet`)
into a dataset under `<runs_dir>/cache/scenarionet/<content hash>/` and read from there afterwards
(`dataset_folder`; a file lock makes concurrent first uses import once). This module is part of the
gymnasium adapter layer.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import DatasetError, ScenarioValidationError
from alignadv.scenario.types import AdversarialVariant, Scenario, apply_variant
from alignadv.sim.batch import RowCache, ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.observation import ObsCache, Observer
from alignadv.sim.observation.config import ObservationConfig, observation_preset

_log = logging.getLogger(__name__)
SCENARIONET_CACHE = "scenarionet"
"""Sub-folder of the cache root holding imported ScenarioNet folders, one dataset per content hash."""
IMPORT_HINT = "import it with `alignadv data import --scenarionet DIR --out runs/data/NAME`"

DEFAULT_SET_SIZE = 16
DEFAULT_SET_SEED = 0
"""The default scenario set: `synthesize(16, seed=0)` (alignadv.scenario.synth)."""


class ScenarioSet(tuple[Scenario, ...]):
    """An immutable tuple of Scenarios that `copy.deepcopy` returns as is.

    `gymnasium.make` deep-copies its kwargs; a Scenario holds a read-only mappingproxy that cannot
    be deep-copied, so pass `scenarios=ScenarioSet(list_of_scenarios)` through `make`/`make_vec`.
    """

    def __deepcopy__(self, memo: dict[int, object]) -> ScenarioSet:
        return self


@lru_cache(maxsize=4)
def default_scenarios(n: int = DEFAULT_SET_SIZE, seed: int = DEFAULT_SET_SEED) -> tuple[Scenario, ...]:
    """The bundled default scenario set, synthesised deterministically (cached per process)."""
    from alignadv.scenario.synth.generate import synthesize

    return tuple(synthesize(n, seed=seed))


def resolve_scenarios(
    scenarios: Sequence[Scenario] | None = None, dataset_dir: str | Path | None = None, split: str | None = None
) -> list[Scenario]:
    """The scenario list of an environment: `scenarios`, else the dataset at `dataset_dir`, else the default set."""
    if scenarios is not None and dataset_dir is not None:
        raise ScenarioValidationError("scenarios", "give either scenarios= or dataset_dir=, not both")
    if scenarios is not None:
        out = list(scenarios)
    elif dataset_dir is not None:
        from alignadv.scenario.dataset import load_dataset

        out = load_dataset(dataset_folder(dataset_dir), split=split)
    else:
        out = list(default_scenarios())
    if not out:
        raise ScenarioValidationError("scenarios", "the environment needs at least one scenario")
    ids = [s.id for s in out]
    if len(set(ids)) != len(ids):
        raise ScenarioValidationError("scenarios", "scenario ids must be unique")
    return out


def scenarionet_content_hash(files: Sequence[Path], root: Path) -> str:
    """sha256 over the relative names and bytes of ScenarioNet files (what an import reads)."""
    digest = hashlib.sha256()
    for path in sorted(files):
        digest.update(str(path.relative_to(root)).encode() + b"\0")
        with path.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        digest.update(b"\0")
    return digest.hexdigest()


def dataset_folder(path: str | Path, cache_root: str | Path | None = None) -> Path:
    """The dataset folder behind `path`: itself when it holds a manifest, else the cached import of
    the ScenarioNet pickles under it (`<cache_root>/scenarionet/<hash16>`, imported on first use).

    cache_root defaults to `<runs_dir>/cache` (`alignadv.settings`). Raises DatasetError, saying how
    to import, when `path` is neither a dataset nor a folder of ScenarioNet files.
    """
    from alignadv.scenario.manifest import MANIFEST_NAME
    from alignadv.scenario.scenarionet import check_complete, list_scenario_files

    folder = Path(path)
    if (folder / MANIFEST_NAME).is_file():
        return folder
    if not folder.is_dir():
        raise DatasetError(f"{folder}: no such dataset folder")
    check_complete(folder)
    files, _ = list_scenario_files(folder)
    if not files:
        raise DatasetError(
            f"{folder} is neither an AlignADV dataset (no {MANIFEST_NAME}) nor a folder of ScenarioNet .pkl files; "
            + IMPORT_HINT
        )
    if cache_root is None:
        from alignadv.settings import get_settings, resolve_path

        cache_root = resolve_path(get_settings().runs_dir) / "cache"
    out = Path(cache_root) / SCENARIONET_CACHE / scenarionet_content_hash(files, folder)[:16]
    if not (out / MANIFEST_NAME).is_file():
        _import_into(folder, out)
    return out


def _import_into(src: Path, out: Path) -> None:
    """Import the ScenarioNet folder `src` into the dataset `out` once (a file lock serialises processes)."""
    from filelock import FileLock

    from alignadv.scenario.dataset import write_dataset
    from alignadv.scenario.manifest import MANIFEST_NAME
    from alignadv.scenario.scenarionet import import_scenarionet

    out.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(out) + ".lock"):
        if (out / MANIFEST_NAME).is_file():  # another process imported it while we waited
            return
        result = import_scenarionet(src)
        if not result.scenarios:
            reason = f" (first refused: {result.refused[0][0]}: {result.refused[0][1]})" if result.refused else ""
            raise DatasetError(f"{src}: no importable ScenarioNet scenario{reason}; " + IMPORT_HINT)
        for file, why in result.refused:
            _log.warning("ScenarioNet import of %s: refused %s: %s", src, file, why)
        report = {"importer": "scenarionet", "source_dir": str(src.resolve()), "cached_by": "env", **result.report()}
        write_dataset(out, result.scenarios, name=src.name, report=report, sources=[src])


def resolve_observation(observation: ObservationConfig | str | None) -> ObservationConfig | None:
    """An ObservationConfig from a preset name, a config, or None (observation off)."""
    if observation is None or isinstance(observation, ObservationConfig):
        return observation
    return observation_preset(observation)


class ScenarioPool:
    """M scenarios as one batch (+ observer). `row_of(ids)` maps scenario ids to batch rows."""

    def __init__(
        self,
        scenarios: Sequence[Scenario],
        sim_config: SimConfig,
        obs_config: ObservationConfig | None,
        *,
        row_cache: RowCache | None = None,
        obs_cache: ObsCache | None = None,
    ) -> None:
        self.scenarios = tuple(scenarios)
        self.ids = tuple(s.id for s in self.scenarios)
        self._row = {sid: i for i, sid in enumerate(self.ids)}
        self.row_index: Mapping[str, int] = MappingProxyType(self._row)
        """Scenario id -> batch row (read-only; `sid in pool.row_index` is the membership test)."""
        self.sim_config = sim_config
        self.obs_config = obs_config
        self.batch = ScenarioBatch.from_scenarios(self.scenarios, cache=row_cache)
        self.observer = (
            Observer(obs_config, self.batch, self.scenarios, sim_config=sim_config, cache=obs_cache)
            if obs_config is not None
            else None
        )

        self._showing: dict[int, AdversarialVariant] = {}
        self._logged: dict[int, tuple[NDArray[Any], ...]] = {}
        """Row -> its base's agent logs (xy, heading, vel, valid), saved before the row first shows a variant."""

    @property
    def obs_dim(self) -> int:
        return self.observer.dim if self.observer is not None else 0

    def showing(self, row: int) -> AdversarialVariant | None:
        """The adversarial variant batch row `row` plays now (None: its base scenario as logged)."""
        return self._showing.get(int(row))

    def show(self, row: int, variant: AdversarialVariant | None) -> None:
        """Make batch row `row` play `variant` of its base scenario (None: the base as logged again).

        A variant differs from its base only in the adversary's future (`apply_variant`), so only that row's
        background-agent logs (positions, headings, velocities, validity, valid counts) and the lidar shapes of
        the agents are rewritten, in place: the map, route and observation context stay. Call it only for a row
        no sub-environment is playing (the env checks); the result equals a batch built from the applied
        variant (tested). Raises ScenarioValidationError when the variant does not belong to the row's base."""
        row = int(row)
        base = self.scenarios[row]
        if variant is not None and variant.base_id != base.id:
            raise ScenarioValidationError("variant.base_id", f"'{variant.base_id}' is not row {row}'s base '{base.id}'")
        current = self._showing.get(row)
        if (current.id if current is not None else None) == (variant.id if variant is not None else None):
            return
        b = self.batch
        arrays = (b.agent_xy, b.agent_heading, b.agent_vel, b.agent_valid)
        if row not in self._logged:
            self._logged[row] = tuple(np.array(a[row]) for a in arrays)
        logged = self._logged[row]
        if variant is None:
            rows_data: tuple[NDArray[Any], ...] = logged
        else:
            applied = apply_variant(base, variant).agents
            n = int((b.agent_index[row] >= 0).sum())
            idx = b.agent_index[row, :n]
            t = base.num_frames
            rows_data = tuple(np.array(x) for x in logged)
            sources = (applied.position, applied.heading, applied.velocity, applied.valid)
            for out, src in zip(rows_data, sources, strict=True):
                out[:t, :n] = np.swapaxes(src[idx], 0, 1)
        for a, new in zip(arrays, rows_data, strict=True):
            a.setflags(write=True)
            a[row] = new
            a.setflags(write=False)
        counts = b.agent_valid_count
        counts.setflags(write=True)
        counts[row] = b.agent_valid[row].sum(axis=0, dtype=np.int32)
        counts.setflags(write=False)
        if variant is None:
            self._showing.pop(row, None)
        else:
            self._showing[row] = variant
        if self.observer is not None:
            self.observer.refresh_row(b, row, self.sim_config)

    def row_of(self, ids: Sequence[str]) -> NDArray[np.int32]:
        try:
            return np.array([self._row[i] for i in ids], dtype=np.int32)
        except KeyError as exc:
            raise ScenarioValidationError("scenario_id", f"unknown scenario id {exc.args[0]!r}") from None
