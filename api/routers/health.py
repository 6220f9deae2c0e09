"""Liveness and readiness."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from api.deps import PoolDep
from api.models import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health, summary="Liveness: the process answers")
async def healthz() -> Health:
    return Health(status="ok")


@router.get(
    "/readyz",
    response_model=Health,
    summary="Readiness: solver processes are built and warm",
    responses={503: {"description": "No solver process is warm yet", "model": Health}},
)
async def readyz(pool: PoolDep) -> Health | JSONResponse:
    ready = pool.ready_workers
    if ready == 0:
        return JSONResponse({"status": "starting", "ready_workers": 0}, status_code=503)
    return Health(status="ready", ready_workers=ready, workers=pool.size)  # type: ignore[call-arg]
