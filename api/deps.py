"""Dependencies shared by the routers."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import APIKeyHeader

from api.middleware import BAD_KEY
from api.pool import SolverPool
from api.settings import Settings

_api_key_header = APIKeyHeader(name="X-API-Key", auto_error=False)


# The dependencies are ``async def``: FastAPI runs a plain ``def`` dependency in a thread
# pool, a hop that costs more than the dependency itself.


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_pool(request: Request) -> SolverPool:
    return request.app.state.pool


SettingsDep = Annotated[Settings, Depends(get_settings)]
PoolDep = Annotated[SolverPool, Depends(get_pool)]


async def require_api_key(
    settings: SettingsDep, given: Annotated[str | None, Depends(_api_key_header)]
) -> None:
    """401 unless the configured key (if any) came in ``X-API-Key``.

    :class:`api.middleware.ApiKeyGate` checks it first, before the body is read; this
    dependency declares the key in the OpenAPI schema and guards a route mounted elsewhere.
    """
    if settings.api_key is None:
        return
    if given is None or not secrets.compare_digest(given.encode(), settings.api_key.encode()):
        raise HTTPException(401, BAD_KEY)


ApiKeyDep = Annotated[None, Depends(require_api_key)]


def deadline(settings: Settings, timeout_s: float | None) -> float:
    """The request's deadline, s: its ``timeout_s`` capped, or the default."""
    if timeout_s is None:
        return settings.deadline_s
    return min(timeout_s, settings.max_timeout_s)
