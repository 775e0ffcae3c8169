"""The generator server's routes (thin: parse, call `GeneratorService` in a worker thread, answer)."""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, Depends, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

from alignadv.errors import LimitExceededError, ScenarioFormatError
from alignadv.scenario.scenarionet_export import file_name
from alignadv.wire.generator_api import GenerateRequest, GenerateResponse, LibraryStats, UploadFields, VariantBody
from services.common.app import ServiceNotReadyError, error_responses, require_token
from services.generator.service import GeneratorService

router = APIRouter(prefix="/v1")

_UPLOAD_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["file"],
    "properties": {
        "file": {"type": "string", "format": "binary", "description": "One ScenarioNet scenario pickle."},
        **UploadFields.model_json_schema()["properties"],
    },
}
_GENERATE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": GenerateRequest.model_json_schema()},
            "multipart/form-data": {"schema": _UPLOAD_SCHEMA},
        },
    }
}


def service(request: Request) -> GeneratorService:
    svc: GeneratorService | None = getattr(request.app.state, "service", None)
    if svc is None:
        raise ServiceNotReadyError("generator not ready: the model is still loading")
    return svc


@router.post(
    "/generate", response_model=GenerateResponse, dependencies=[Depends(require_token)],
    responses=error_responses(400, 401, 404, 409, 413, 422, 503), openapi_extra=_GENERATE_BODY,
)  # fmt: skip
async def generate(request: Request, svc: GeneratorService = Depends(service)) -> GenerateResponse:
    """K candidates for a library scenario (JSON body) or an uploaded ScenarioNet pickle (multipart), the
    experts' verdicts, CAT's choice against the ego prior; the chosen variant is stored in the library."""
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind == "multipart/form-data":
        data, name, fields = await _upload(request, svc.max_upload_bytes)
        return await run_in_threadpool(svc.generate_upload, data, name, fields)
    if kind not in ("application/json", ""):
        raise ScenarioFormatError("request", f"content type '{kind}': send application/json or multipart/form-data")
    try:
        req = GenerateRequest.model_validate_json(await request.body())
    except ValidationError as exc:
        raise RequestValidationError(exc.errors()) from None
    return await run_in_threadpool(svc.generate, req)


async def _upload(request: Request, limit: int) -> tuple[bytes, str, UploadFields]:
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit + (64 << 10):
        raise LimitExceededError("upload", "request size in bytes", int(declared), "max_upload_bytes", limit)
    form = await request.form(max_files=1, max_fields=8)
    try:
        upload = form.get("file")
        if upload is None or isinstance(upload, str):
            raise ScenarioFormatError("upload", "multipart body has no 'file' part (one ScenarioNet pickle)")
        data = await upload.read(limit + 1)
        if len(data) > limit:
            raise LimitExceededError(upload.filename or "upload", "file size in bytes", len(data),
                                     "max_upload_bytes", limit)  # fmt: skip
        raw = {k: v for k, v in form.items() if k != "file" and isinstance(v, str)}
        try:
            fields = UploadFields.model_validate({k: v for k, v in raw.items() if v != ""})
        except ValidationError as exc:
            raise RequestValidationError(exc.errors()) from None
        return data, upload.filename or "upload.pkl", fields
    finally:
        await form.close()


@router.get("/variants/{variant_id}", response_model=VariantBody, responses={
    **error_responses(404, 422),
    200: {"content": {"application/octet-stream": {}}, "description": "JSON, or the ScenarioNet pickle"},
})  # fmt: skip
def variant(
    variant_id: str,
    format: Literal["json", "scenarionet"] = Query("json", description="json, or scenarionet: the pickle"),
    svc: GeneratorService = Depends(service),
) -> Any:
    """A stored variant: metadata and trajectory (JSON), or applied to its base as a ScenarioNet pickle."""
    if format == "scenarionet":
        data = svc.variant_scenarionet(variant_id)
        headers = {"Content-Disposition": f'attachment; filename="{file_name(variant_id)}"'}
        return Response(data, media_type="application/octet-stream", headers=headers)
    return VariantBody.of(svc.variant(variant_id))


@router.get("/library/stats", response_model=LibraryStats, responses=error_responses(503))
def library_stats(svc: GeneratorService = Depends(service)) -> LibraryStats:
    """Live scenarios per split and the library's counters."""
    return svc.stats()
