"""The generator server's own configuration (its command-line flags; the shared settings are ServiceSettings)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

FINETUNED = Path("results/generation/finetuned/finetuned.pt")
"""The recorded DPO fine-tuned generator (the default model; resolved against the checkout)."""

Evaluation = Literal["pool", "inprocess"]


@dataclass(frozen=True)
class GeneratorConfig:
    """model: the generator checkpoint; evaluation: verdicts from the evaluator pool (default) or the
    experts in this process (explicit option); eval_timeout_s: how long a request waits for the pool."""

    model: Path = FINETUNED
    evaluation: Evaluation = "pool"
    eval_timeout_s: float = 60.0
    policy_cache: int = 4
    """Policy bundles kept loaded (the `policy` field of requests)."""
