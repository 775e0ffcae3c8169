"""The strict schema of a training-job config file (`alignadv train --config`), checked before Ray starts.

A config file has three sections, each optional: `td3` (`TD3Hyperparams` fields), `env` (`EnvSpec`
fields + `num_envs`, `eval_split`) and `job` (`JobConfig`'s run/results dirs, checkpoint cadence,
refill steps, MLflow, GIFs). `read_job_document` reads YAML (`.yaml`, `.yml`) or TOML (`.toml`) and
validates it with pydantic in strict mode: an unknown section or key, a wrong type (`total_steps:
many`, `gamma: "0.99"`), a value out of range (`batch_size: 0`, `gamma: 1.5`, `.inf`) or a YAML
alias is a `ConfigError` whose one line names the file, the key and what was expected. The schema
holds no defaults: a key left out keeps the dataclass default, so `TD3Hyperparams` stays the one
place of the paper's numbers (a test keeps the field names of both in step). `check_inputs` then
checks what the config points at (the dataset and its splits). No Ray, no torch.

Command-line overrides (`alignadv train --set td3.batch_size=64`, repeatable) are merged into the
document before validation (`apply_overrides`), so they are typed and checked exactly like the
file: the value is read as a YAML scalar or flow list (`64`, `3e-4`, `[64, 64]`, `null`, `cat`) and
an unknown key or bad value is one `ConfigError` line naming the `--set` item.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from alignadv.errors import AlignADVError, ConfigError
from alignadv.sim.observation.config import OBSERVATION_PRESETS

MAX_CONFIG_BYTES = 1 << 20
"""A config file larger than 1 MiB is refused unread."""
SECTIONS = ("td3", "env", "job")

Hidden = Annotated[list[Annotated[int, Field(gt=0, le=65_536)]], Field(min_length=1, max_length=16)]
Rate = Annotated[float, Field(gt=0.0, le=1.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
Steps = Annotated[int, Field(ge=1, le=10**11)]
Name = Annotated[str, Field(min_length=1, max_length=500)]


def _unset() -> Any:
    """A key left out is None and never validated; an explicit `key: null` is validated, and refused
    unless the field's type allows None (`split`, `dataset_dir`, `results_dir`, `tracking_uri`)."""
    return Field(default=None)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class TD3Section(_Section):
    """`td3:`: any subset of `alignadv.rl.config.TD3Hyperparams` (ranges: what TD3 can run with)."""

    actor_hiddens: Hidden = _unset()
    critic_hiddens: Hidden = _unset()
    actor_lr: Rate = _unset()
    critic_lr: Rate = _unset()
    gamma: Annotated[float, Field(ge=0.0, le=1.0)] = _unset()
    tau: Rate = _unset()
    target_noise: NonNegative = _unset()
    target_noise_clip: NonNegative = _unset()
    policy_delay: Annotated[int, Field(ge=1, le=1000)] = _unset()
    exploration_noise: NonNegative = _unset()
    batch_size: Annotated[int, Field(ge=1, le=1_000_000)] = _unset()
    warmup_steps: Annotated[int, Field(ge=0, le=10**11)] = _unset()
    buffer_size: Annotated[int, Field(ge=1, le=10**9)] = _unset()
    updates_per_step: Annotated[float, Field(gt=0.0, le=1000.0)] = _unset()
    eval_every_steps: Steps = _unset()
    total_steps: Steps = _unset()
    seed: Annotated[int, Field(ge=0, lt=2**32)] = _unset()
    extra: dict[str, Any] = _unset()


class EnvSection(_Section):
    """`env:`: `alignadv.rl.env_adapter.EnvSpec` fields plus the job's `num_envs` and `eval_split`."""

    split: Annotated[str, Field(min_length=1, max_length=100)] | None = None
    dataset_dir: Name | None = None
    synth_n: Annotated[int, Field(ge=2, le=1_000_000)] = _unset()
    synth_seed: Annotated[int, Field(ge=0, lt=2**32)] = _unset()
    observation: str = _unset()
    num_envs: Annotated[int, Field(ge=1, le=4096)] = _unset()
    eval_split: Annotated[str, Field(min_length=1, max_length=100)] = _unset()

    @field_validator("observation")
    @classmethod
    def _known_preset(cls, value: str) -> str:
        if value not in OBSERVATION_PRESETS:
            raise ValueError(f"unknown observation preset (presets: {', '.join(OBSERVATION_PRESETS)})")
        return value


class JobSection(_Section):
    """`job:`: where a run writes and how often it checkpoints (`alignadv.rl.job.JobConfig`)."""

    run_dir: Name = _unset()
    results_dir: Name | None = None
    checkpoint_every_steps: Steps = _unset()
    policy_every_steps: Annotated[int, Field(ge=0, le=10**9)] = _unset()
    refill_steps: Annotated[int, Field(ge=0, le=10**9)] = _unset()
    tracking_uri: Name | None = None
    experiment: Name = _unset()
    eval_gifs: Annotated[int, Field(ge=0, le=1000)] = _unset()


class JobDocument(_Section):
    """A whole config file: the three sections, nothing else."""

    td3: TD3Section = Field(default_factory=TD3Section)
    env: EnvSection = Field(default_factory=EnvSection)
    job: JobSection = Field(default_factory=JobSection)


def _describe(exc: ValidationError) -> str:
    """The first validation error as 'where: what' (+ how many more)."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"])
    if err["type"] == "extra_forbidden":
        parent = err["loc"][:-1]
        if not parent:
            what = f"unknown section '{loc}' (sections: {', '.join(SECTIONS)})"
        else:
            models: dict[str, type[BaseModel]] = {"td3": TD3Section, "env": EnvSection, "job": JobSection}
            model = models[str(parent[0])]
            what = f"unknown key '{loc}' (keys: {', '.join(model.model_fields)})"
    else:
        got = repr(err.get("input"))
        msg = str(err["msg"]).removeprefix("Value error, ")
        what = f"{loc}: {msg} (got {got if len(got) <= 60 else got[:57] + '...'})"
    more = exc.error_count() - 1
    return what + (f"; and {more} more problem(s)" if more else "")


def _parse_yaml(text: str, where: str) -> Any:
    import yaml

    class NoAliasLoader(yaml.SafeLoader):
        """SafeLoader without anchors/aliases (an alias bomb expands exponentially when validated)."""

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                mark = self.peek_event().start_mark
                raise ConfigError(f"{where}:{mark.line + 1}: YAML aliases (*name) are not allowed in a config")
            return super().compose_node(parent, index)

    try:
        return yaml.load(text, Loader=NoAliasLoader)  # a SafeLoader subclass: no arbitrary objects
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ConfigError(f"{where}{line}: not valid YAML ({' '.join(str(problem).split())})") from None


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")
"""A float YAML 1.1 reads as a string (`3e-4`, `1e5`): read as a number."""


def parse_override(item: str) -> tuple[str, str, Any]:
    """`"td3.batch_size=64"` -> ("td3", "batch_size", 64); raises ConfigError naming the item."""
    where = f"--set {item}"
    name, sep, text = item.partition("=")
    parts = name.strip().split(".")
    if not sep or len(parts) != 2 or not all(parts):
        raise ConfigError(
            f"{where}: expected SECTION.KEY=VALUE, e.g. td3.batch_size=64 (sections: {', '.join(SECTIONS)})"
        )
    section, key = parts
    if section not in SECTIONS:
        raise ConfigError(f"{where}: unknown section '{section}' (sections: {', '.join(SECTIONS)})")
    value = _parse_value(text, where)
    if isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
        value = float(value)
    if isinstance(value, dict):
        raise ConfigError(f"{where}: a value is a scalar or a list, not a mapping")
    return section, key, value


def _parse_value(text: str, where: str) -> Any:
    import yaml

    if not text.strip():
        return ""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ConfigError(f"{where}: the value is not valid YAML ({' '.join(str(problem).split())})") from None


def apply_overrides(doc: dict[str, Any], overrides: Sequence[str]) -> tuple[dict[str, Any], dict[tuple[str, str], str]]:
    """`doc` with every `--set` item applied (later items win) and {(section, key): item} for error messages."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    origin: dict[tuple[str, str], str] = {}
    for item in overrides:
        section, key, value = parse_override(item)
        target = out.setdefault(section, {})
        if not isinstance(target, dict):
            raise ConfigError(f"--set {item}: section '{section}' of the config is not a mapping")
        target[key] = value
        origin[(section, key)] = item
    return out, origin


def read_job_document(path: str | Path, overrides: Sequence[str] = ()) -> JobDocument:
    """Read and validate a config file (with `--set` overrides merged in); raises ConfigError (one
    line naming the file, or the `--set` item that is wrong) on any problem."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path} is a folder, not a config file")
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    if path.suffix not in (".yaml", ".yml", ".toml"):
        raise ConfigError(f"{path}: unknown config type '{path.suffix}' (expected .yaml, .yml or .toml)")
    try:
        if path.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_CONFIG_BYTES:,} bytes")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    if path.suffix == ".toml":
        import tomllib

        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    else:
        doc = _parse_yaml(text, str(path))
    doc = {} if doc is None else doc
    if not isinstance(doc, dict):
        top = type(doc).__name__
        raise ConfigError(f"{path}: expected sections {', '.join(SECTIONS)} at the top level, got a {top}")
    doc = {k: ({} if v is None else v) for k, v in doc.items()}  # an empty `td3:` section is no section
    doc, origin = apply_overrides(doc, overrides)
    try:
        return JobDocument.model_validate(doc)
    except ValidationError as exc:
        loc = tuple(str(p) for p in exc.errors()[0]["loc"][:2])
        item = origin.get((loc[0], loc[1])) if len(loc) == 2 else None
        raise ConfigError(f"{f'--set {item}' if item else path}: {_describe(exc)}") from None


def set_fields(section: BaseModel) -> dict[str, Any]:
    """The keys a section sets (left-out keys keep the dataclass defaults)."""
    return {k: getattr(section, k) for k in section.model_fields_set}


def check_inputs(dataset_dir: str | None, splits: Sequence[str | None], where: str) -> None:
    """The dataset a config names exists and has the splits it uses (synthesised: train / test).

    A folder of ScenarioNet pickles counts as a dataset without splits (`split: null` uses all of
    it; it is imported into the cache when the env is built, `env_pool.dataset_folder`).
    """
    have = dataset_splits(dataset_dir, where)
    for split in splits:
        if split is not None and split not in have:
            source = dataset_dir or "the synthesised default set"
            listed = ", ".join(sorted(have)) if have else "none: use split null / --split all for every scenario"
            raise ConfigError(f"{where}: split '{split}' is not in {source} (splits: {listed})")


def dataset_splits(dataset_dir: str | None, where: str) -> set[str]:
    """The split names of a dataset folder (the synthesised default set: train, test; ScenarioNet: none)."""
    if dataset_dir is None:
        return {"train", "test"}
    from alignadv.scenario.dataset import read_manifest
    from alignadv.scenario.manifest import MANIFEST_NAME

    folder = Path(dataset_dir)
    if not (folder / MANIFEST_NAME).is_file() and folder.is_dir() and any(folder.rglob("*.pkl")):
        return set()
    try:
        return set(read_manifest(dataset_dir).splits)
    except AlignADVError as exc:
        from alignadv.sim.env_pool import IMPORT_HINT

        raise ConfigError(f"{where}: env.dataset_dir: {exc}; {IMPORT_HINT}") from None


def env_spec_from_meta(meta: dict[str, Any], where: str) -> Any:
    """The `EnvSpec` a bundle's `meta.env_spec` records, validated like a config's `env:` section."""
    from alignadv.rl.env_adapter import EnvSpec

    raw = meta.get("env_spec", {})
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: meta.env_spec is a {type(raw).__name__}, expected an object")
    known = set(EnvSpec.__dataclass_fields__)
    try:
        section = EnvSection.model_validate({k: v for k, v in raw.items() if k in known or k not in _JOB_ONLY})
    except ValidationError as exc:
        raise ConfigError(f"{where}: meta.env_spec: {_describe(exc)}") from None
    return EnvSpec(**{k: v for k, v in set_fields(section).items() if k in known})


_JOB_ONLY = ("num_envs", "eval_split", "sampler")
"""env_config keys a bundle may carry that are not EnvSpec fields (ignored)."""
