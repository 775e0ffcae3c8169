"""The predictor server's HTTP contract (`POST /v1/predict`): request and response models per direction.

Shared by `services/predictor` and `services.common.http_client.PredictorClient`; `proto/openapi/predictor.json`
is exported from the app and drift-checked. p̂ is a success probability in [0, 1] per scenario id.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class PredictRequest(BaseModel):
    """p̂ for library scenarios: the listed ids (each must be in `split`), or the whole split when null."""

    model_config = ConfigDict(extra="forbid")

    policy: str | None = Field(
        default=None, description="A policy bundle folder on the server (the baselines do not need one)."
    )
    scenario_ids: list[str] | None = Field(default=None, description="Ids of `split`; null: every id of it.")
    split: str = Field(default="train", min_length=1, max_length=200)
    predictor: str = Field(default="history", description="A registered predictor: history, static, ...")


class PredictResponse(BaseModel):
    predictor: str
    p_hat: dict[str, float] = Field(description="Scenario id -> predicted success probability in [0, 1].")
    n: int
    seconds: float
