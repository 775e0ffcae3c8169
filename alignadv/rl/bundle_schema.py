"""The schema of a policy bundle's `bundle.json`, and the checks a bundle passes before it is used.

`read_bundle_doc` validates `bundle.json` strictly (pydantic): format version, an architecture our
networks can rebuild (positive sizes, ReLU/tanh MLPs, at most `MAX_PARAMETERS` parameters, so a
crafted size never allocates gigabytes), Box spaces whose bounds match their shapes and the
architecture's sizes. `check_weights` then bounds `weights.pt` by the size those parameters need
before torch reads it (a 0-byte or oversized file is refused by name), and `finite_problem` refuses
weights holding NaN or ±inf: a policy with non-finite weights acts with NaN and must never be
evaluated as if it worked. Errors are one-line `PolicyBundleError`s naming the folder.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from alignadv.errors import PolicyBundleError

MAX_PARAMETERS = 50_000_000
"""Parameters of actor + twin critics together (200 MB of float32; ours have ~0.2 M)."""
MAX_BUNDLE_JSON_BYTES = 16 << 20

Size = Annotated[int, Field(ge=1, le=1_000_000)]
Hidden = Annotated[list[Annotated[int, Field(ge=1, le=65_536)]], Field(min_length=1, max_length=16)]
Bound = float | Literal["inf", "-inf"]


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, frozen=True)


class Architecture(_Strict):
    """`architecture`: what `alignadv.rl.networks` rebuilds (sizes in units, not bytes)."""

    model_config = ConfigDict(strict=True, frozen=True, extra="forbid")

    obs_dim: Size
    act_dim: Annotated[int, Field(ge=1, le=1024)]
    actor_hiddens: Hidden
    critic_hiddens: Hidden
    hidden_activation: Literal["relu"]
    actor_output: Literal["tanh"]
    critic_input: Literal["concat(obs, action)"]

    def parameters(self) -> int:
        """Weights + biases of the actor and both critics."""

        def mlp(sizes: list[int]) -> int:
            return sum((a + 1) * b for a, b in itertools.pairwise(sizes))

        actor = mlp([self.obs_dim, *self.actor_hiddens, self.act_dim])
        critic = mlp([self.obs_dim + self.act_dim, *self.critic_hiddens, 1])
        return actor + 2 * critic


class BoxSpace(_Strict):
    """A gymnasium Box as JSON: shape, dtype, per-element bounds (±inf as strings)."""

    model_config = ConfigDict(strict=True, frozen=True, extra="forbid")

    type: Literal["Box"]
    shape: Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=1, max_length=4)]
    dtype: Literal["float32", "float64"]
    low: list[Bound]
    high: list[Bound]

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @model_validator(mode="after")
    def _bounds_fit(self) -> BoxSpace:
        if self.size > 1_000_000 or len(self.low) != self.size or len(self.high) != self.size:
            raise ValueError(f"low/high have {len(self.low)}/{len(self.high)} values for shape {self.shape}")
        lows, highs = (float(v) for v in self.low), (float(v) for v in self.high)
        if any(math.isnan(lo) or math.isnan(hi) or lo > hi for lo, hi in zip(lows, highs, strict=True)):
            raise ValueError("a low bound is above its high bound (or NaN)")
        return self


class BundleDoc(_Strict):
    """The whole `bundle.json` (format version 1); `meta` is free-form provenance."""

    format_version: Literal[1]
    architecture: Architecture
    observation_space: BoxSpace
    action_space: BoxSpace
    meta: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _sizes_agree(self) -> BundleDoc:
        arch = self.architecture
        if arch.obs_dim != self.observation_space.size or arch.act_dim != self.action_space.size:
            raise ValueError(
                f"architecture obs_dim/act_dim {arch.obs_dim}/{arch.act_dim} do not match the spaces' "
                f"sizes {self.observation_space.size}/{self.action_space.size}"
            )
        if arch.parameters() > MAX_PARAMETERS:
            raise ValueError(f"{arch.parameters():,} parameters, more than {MAX_PARAMETERS:,}")
        return self


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"]) or "bundle.json"
    msg = str(err["msg"]).removeprefix("Value error, ")
    return f"{loc}: {msg}" + (f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else "")


def read_bundle_doc(folder: Path, name: str) -> BundleDoc:
    """Read and validate `folder/name` (bundle.json); raises PolicyBundleError naming the folder."""
    path = folder / name
    if not path.is_file():
        raise PolicyBundleError(str(folder), f"not a policy bundle (no {name})")
    try:
        if path.stat().st_size > MAX_BUNDLE_JSON_BYTES:
            raise PolicyBundleError(str(folder), f"{name} is larger than {MAX_BUNDLE_JSON_BYTES:,} bytes")
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise PolicyBundleError(str(folder), f"cannot read {name} ({type(exc).__name__})") from None
    if not isinstance(raw, dict):
        raise PolicyBundleError(str(folder), f"{name} holds a {type(raw).__name__}, expected an object")
    if raw.get("format_version") != 1:
        raise PolicyBundleError(str(folder), f"unknown format_version {str(raw.get('format_version'))[:20]}")
    try:
        return BundleDoc.model_validate(raw)
    except ValidationError as exc:
        raise PolicyBundleError(str(folder), f"malformed {name}: {_first_error(exc)}") from None


def check_weights(folder: Path, name: str, arch: Architecture) -> None:
    """Refuse a weights file that is missing, empty, or larger than its parameters can need."""
    path = folder / name
    try:
        size = path.stat().st_size
    except OSError:
        raise PolicyBundleError(str(folder), f"no {name}") from None
    if size == 0:
        raise PolicyBundleError(str(folder), f"{name} is empty (0 bytes): the bundle was not written completely")
    allowed = 8 * arch.parameters() + (1 << 20)  # float64 at most, plus the zip container
    if size > allowed:
        raise PolicyBundleError(
            str(folder), f"{name} has {size:,} bytes, more than its architecture needs ({allowed:,})"
        )


def finite_problem(weights: dict[str, Any]) -> str | None:
    """None when every tensor of every network is finite, else which network and parameter is not."""
    import torch

    for net, state in weights.items():
        for key, tensor in state.items():
            bad = int((~torch.isfinite(tensor)).sum())
            if bad:
                return f"weights of {net!r} hold {bad} non-finite value(s) (first in {key}); refusing this policy"
    return None
