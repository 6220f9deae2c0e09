"""The FastAPI application: ``uvicorn api.main:app``.

Configuration comes from ``UNIPLAN_*`` environment variables (:class:`api.settings.Settings`).
The lifespan starts the solver processes and waits until each has built its solvers, so the
first request is as fast as the hundredth.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import swagger_ui_bundle
from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from api import errors
from api.middleware import ApiKeyGate, RequestIdAndBodyLimit
from api.pool import SolverPool
from api.routers import health, page, plans, rollouts
from api.settings import Settings, get_settings
from planner import __version__

DESCRIPTION = """
Optimal, provably collision-free trajectories for unicycle (differential-drive) robots.

All quantities are SI (m, s, rad); every number must be finite. Errors are
`application/problem+json` with one entry per bad field in `errors`.
"""


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app; tests pass their own settings."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # The service's own log lines (solver processes ready, replaced, failed jobs), when
        # nothing else configured logging; importing this module configures nothing.
        logging.basicConfig(
            level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s %(message)s"
        )
        pool = SolverPool(settings.workers, settings.queue, settings.warm_slots)
        await pool.start()
        app.state.pool = pool
        try:
            yield
        finally:
            await pool.close()

    # /docs is served below from local assets; ReDoc has no packaged assets, so it is off.
    app = FastAPI(
        title="uniplan",
        version=__version__,
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = settings
    _serve_docs(app)
    errors.install(app)
    app.include_router(plans.router)
    app.include_router(rollouts.router)
    app.include_router(health.router)
    app.include_router(page.router)
    app.mount("/static", StaticFiles(directory=page.STATIC_DIR), name="static")
    if settings.api_key is not None:
        # Innermost: CORS answers preflights (which carry no key) and adds its headers to
        # the 401; the request id is set outside.
        app.add_middleware(ApiKeyGate, api_key=settings.api_key)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST"],
            allow_headers=["*"],
            expose_headers=["X-Request-ID", "Retry-After"],
        )
    app.add_middleware(
        RequestIdAndBodyLimit,
        max_body_bytes=settings.max_body_bytes,
        body_timeout_s=settings.body_timeout_s,
    )
    return app


def _serve_docs(app: FastAPI) -> None:
    """Swagger UI at /docs with its scripts and styles from the swagger-ui-bundle package:
    FastAPI's default page loads them from a CDN, and offline it is blank."""
    app.mount(
        "/docs/assets",
        StaticFiles(directory=str(swagger_ui_bundle.swagger_ui_path)),
        name="swagger-ui",
    )

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} - Swagger UI",
            swagger_js_url="/docs/assets/swagger-ui-bundle.js",
            swagger_css_url="/docs/assets/swagger-ui.css",
            swagger_favicon_url="/favicon.ico",
        )


app = create_app()
