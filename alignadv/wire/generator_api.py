"""The generator server's HTTP contract (`POST /v1/generate`, `GET /v1/variants/{id}`, `GET /v1/library/stats`).

Request and response models per direction (pydantic), and the conversion of core types (`AdversarialVariant`,
`Verdict`) to their JSON form. The server (`services/generator`) and its client
(`services.common.http_client.GeneratorClient`) share these; `proto/openapi/generator.json` is exported from
the app built on them and drift-checked by a test. Times are seconds; positions metres in the scenario frame;
an infinite min TTC (never closing) is `null` in JSON (JSON has no infinity).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from alignadv.scenario.types import AdversarialVariant, Verdict

GenerateMode = Literal["replay", "vanilla", "solvable"]
PriorSource = Literal["policy", "library", "log", "none"]


class GenerateRequest(BaseModel):
    """`POST /v1/generate` with a JSON body: perturb a library scenario (a variant id means its base)."""

    model_config = ConfigDict(extra="forbid")

    base_id: str = Field(min_length=1, max_length=200, description="A base scenario id of the library.")
    mode: GenerateMode = Field(default="solvable", description="replay | vanilla (every candidate) | solvable.")
    k: int = Field(default=32, ge=1, description="Candidates K (1 ... the model's raw modes).")
    seed: int = Field(default=0, ge=0, description="Recorded with the request (generation is deterministic).")
    policy: str | None = Field(
        default=None, description="A policy bundle folder on the server: its own rollout is the ego prior."
    )


class UploadFields(BaseModel):
    """The form fields of a multipart `POST /v1/generate` (next to the `file` part: one ScenarioNet pickle)."""

    model_config = ConfigDict(extra="forbid")

    mode: GenerateMode = "solvable"
    k: int = Field(default=32, ge=1)
    seed: int = Field(default=0, ge=0)
    policy: str | None = None


class VerdictBody(BaseModel):
    """The experts' verdict on the chosen variant (I_col, I_rc, min TTC in s or null = never closing, solvable)."""

    collision: bool
    route_completion: float
    min_ttc: float | None
    solvable: bool

    @classmethod
    def of(cls, v: Verdict) -> VerdictBody:
        ttc = float(v.min_ttc)
        return cls(collision=v.collision, route_completion=float(v.route_completion),
                   min_ttc=ttc if math.isfinite(ttc) else None, solvable=v.solvable)  # fmt: skip


class GenerateTimings(BaseModel):
    """Seconds per stage of one request: the core's stages, the library write, the whole request."""

    features: float = 0.0
    forecast: float = 0.0
    variants: float = 0.0
    verdicts: float = 0.0
    select: float = 0.0
    store: float = 0.0
    total: float = 0.0


class GenerateResponse(BaseModel):
    """The chosen variant (stored in the library), or `variant_id: null` with the reason (replay, none allowed)."""

    variant_id: str | None
    base_id: str
    adversary_id: str | None
    score: float | None
    verdict: VerdictBody | None
    evicted: list[str] = Field(description="Variants of the base the insert evicted (oldest beyond N_max).")
    reason: str = Field(description="Why this candidate (CAT: 'collision' / 'nearest') or why none.")
    mode: GenerateMode
    k: int
    seed: int
    prior: PriorSource = Field(description="Where the ego prior came from: policy rollout, library, logged path.")
    generator_version: str
    uploaded: bool = False
    timings: GenerateTimings


class VariantBody(BaseModel):
    """`GET /v1/variants/{id}`: a stored variant, its trajectory as lists (F frames from `start_index`)."""

    id: str
    base_id: str
    adversary_id: str
    start_index: int
    score: float
    verdict: VerdictBody | None
    generator_version: str
    sequence: int
    position: list[list[float]] = Field(description="float[F, 2], metres, scenario frame.")
    heading: list[float] = Field(description="float[F], radians.")
    velocity: list[list[float]] = Field(description="float[F, 2], m/s.")

    @classmethod
    def of(cls, v: AdversarialVariant) -> VariantBody:
        return cls(
            id=v.id, base_id=v.base_id, adversary_id=v.adversary_id, start_index=v.start_index, score=v.score,
            verdict=None if v.verdict is None else VerdictBody.of(v.verdict), generator_version=v.generator_version,
            sequence=v.sequence, position=v.position.tolist(), heading=v.heading.tolist(),
            velocity=v.velocity.tolist(),
        )  # fmt: skip


class SplitStats(BaseModel):
    bases: int
    variants: int


class LibraryStats(BaseModel):
    """`GET /v1/library/stats`: live scenarios, per split, and the library's counters."""

    size: int
    splits: dict[str, SplitStats]
    counters: dict[str, int]
