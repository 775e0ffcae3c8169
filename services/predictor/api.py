"""The predictor server's routes (thin: validate, call `PredictorService` in a worker thread, answer)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Request

from alignadv.wire.predictor_api import PredictRequest, PredictResponse
from services.common.app import ServiceNotReadyError, error_responses, require_token
from services.predictor.service import PredictorService

router = APIRouter(prefix="/v1")


def service(request: Request) -> PredictorService:
    svc: PredictorService | None = getattr(request.app.state, "service", None)
    if svc is None:
        raise ServiceNotReadyError("predictor not ready: starting")
    return svc


@router.post("/predict", response_model=PredictResponse, dependencies=[Depends(require_token)],
             responses=error_responses(401, 404, 422, 503))  # fmt: skip
def predict(req: PredictRequest, svc: PredictorService = Depends(service)) -> PredictResponse:
    """p̂ (success probability) per scenario id of a library split, from a registered predictor."""
    return svc.predict(req)
