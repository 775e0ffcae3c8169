"""The `Predictor` interface, its plain inputs and the registry of predictors by name (STYLE habit 3)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Protocol

from alignadv.errors import AlignADVError

Need = Literal["history", "static_score", "policy", "context"]


class PredictorError(AlignADVError, ValueError):
    """A predictor cannot work on its input (unknown name, missing input, bad parameter)."""

    exit_code = 16


@dataclass(frozen=True)
class PredictorInputs:
    """What a predictor may read, as plain data (the caller fills what the predictor `needs`).

    ids:           the scenario ids to predict, in order.
    successes:     id -> success flags of its recorded episodes, oldest first (missing id: never played).
    static_scores: id -> `static_score` (>= 1, higher = busier / closer to conflict).
    policy:        the policy under evaluation (a `PolicyBundle`), for predictors that read it.
    contexts:      id -> its rollout context (`curriculum.context.episode_context` arrays: states float32[L, D],
                   mask bool[L], ...) or None when neither it nor (for a variant) its base was played yet.
    """

    ids: tuple[str, ...]
    successes: Mapping[str, Sequence[bool]] = field(default_factory=dict)
    static_scores: Mapping[str, float] = field(default_factory=dict)
    policy: Any | None = None
    contexts: Mapping[str, Mapping[str, Any] | None] = field(default_factory=dict)


class Predictor(Protocol):
    name: ClassVar[str]
    needs: ClassVar[frozenset[Need]]

    def predict(self, inputs: PredictorInputs) -> dict[str, float]:
        """p̂ in [0, 1] for every id of `inputs.ids`."""
        ...


PREDICTORS: dict[str, Callable[..., Predictor]] = {}
"""Predictors by name; `register` adds one (the baselines at import of the package)."""


def register(cls: type) -> type:
    PREDICTORS[cls.name] = cls  # type: ignore[attr-defined]
    return cls


def make_predictor(name: str, **kwargs: Any) -> Predictor:
    """A predictor by its registered name; unknown names are one PredictorError listing the known ones."""
    try:
        factory = PREDICTORS[name]
    except KeyError:
        raise PredictorError(f"unknown predictor '{name}' (known: {', '.join(sorted(PREDICTORS))})") from None
    return factory(**kwargs)
