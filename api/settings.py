"""Service configuration from environment variables (prefix ``UNIPLAN_``)."""

from __future__ import annotations

import os
from functools import lru_cache
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


def _split(value: object) -> object:
    """``"a, b"`` -> ``("a", "b")``; other values pass through."""
    if isinstance(value, str):
        return tuple(part.strip() for part in value.split(",") if part.strip())
    return value


class Settings(BaseSettings):
    """Every field is read from ``UNIPLAN_<NAME>``, e.g. ``UNIPLAN_WORKERS=2``.

    Attributes
    ----------
    host, port : str, int
        Where ``uniplan serve`` / uvicorn listens.
    workers : int
        Solver processes (default: one per core).
    queue : int
        Requests that may wait for a free solver process; beyond, 503 with Retry-After.
    deadline_s : float
        Default deadline of a request, s; a request's ``timeout_s`` may ask for another, up
        to ``max_timeout_s``. Past it the answer is 504 and the solver process is replaced.
    max_timeout_s : float
    max_body_bytes : int
        Larger bodies get 413.
    body_timeout_s : float
        A request body must arrive within this many seconds of its headers, else 408.
    keep_alive_s : int
        uvicorn's ``timeout_keep_alive``: an idle kept-alive connection is closed after
        this many seconds.
    limit_concurrency : int or None
        uvicorn's ``limit_concurrency``: past this many open connections (or tasks) uvicorn
        itself answers 503 (plain text, not problem+json); None for no limit.
    http : {"auto", "h11", "httptools"}
        uvicorn's HTTP protocol; ``auto`` is httptools where it is installed (it is, with
        uvicorn's ``standard`` extra), which buffers headers of any size.
    max_header_bytes : int
        uvicorn's ``h11_max_incomplete_event_size``: with ``http`` h11, a request line and
        headers longer than this are refused (400) and the connection closed.
    api_key : str or None
        When set, requests must carry it in ``X-API-Key`` (else 401).
    cors_origins : tuple of str
        Origins allowed by CORS; empty for none.
    warm_slots : tuple of int
        Disc slot counts whose solvers each process builds before serving.
    retry_after_s : int
        Value of the Retry-After header on 503.
    """

    model_config = SettingsConfigDict(env_prefix="UNIPLAN_")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=1, le=65535)
    workers: int = Field(default_factory=lambda: max(1, os.cpu_count() or 1), ge=1, le=64)
    queue: int = Field(16, ge=0, le=10_000)
    deadline_s: float = Field(10.0, gt=0, le=3600)
    max_timeout_s: float = Field(60.0, gt=0, le=3600)
    max_body_bytes: int = Field(1_000_000, ge=1024)
    body_timeout_s: float = Field(10.0, gt=0, le=3600)
    keep_alive_s: int = Field(5, ge=1, le=3600)
    limit_concurrency: int | None = Field(None, ge=1)
    http: Literal["auto", "h11", "httptools"] = "auto"
    max_header_bytes: int = Field(16 * 1024, ge=1024, le=1 << 24)
    api_key: str | None = None
    cors_origins: Annotated[tuple[str, ...], NoDecode] = ()
    warm_slots: Annotated[tuple[int, ...], NoDecode] = (0, 1, 2, 3, 4, 6, 8, 12, 16)
    retry_after_s: int = Field(1, ge=0)

    @field_validator("cors_origins", "warm_slots", mode="before")
    @classmethod
    def _comma_separated(cls, value: object) -> object:
        return _split(value)

    def uvicorn_options(self) -> dict[str, Any]:
        """The keyword arguments of ``uvicorn.run`` these settings give."""
        return {
            "host": self.host,
            "port": self.port,
            "timeout_keep_alive": self.keep_alive_s,
            "limit_concurrency": self.limit_concurrency,
            "http": self.http,
            "h11_max_incomplete_event_size": self.max_header_bytes,
        }


@lru_cache
def get_settings() -> Settings:
    return Settings()
