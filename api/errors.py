"""problem+json bodies for every error, and the handlers that produce them.

No traceback ever reaches a client: unexpected errors are logged with the request id, which
the body and the ``X-Request-ID`` header both carry.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from planner import InvalidProblem

log = logging.getLogger("uniplan.api")

PROBLEM_JSON = "application/problem+json"
#: Errors listed in a 422; the rest are counted in ``errors_omitted``, so that a body of many
#: bad fields cannot make an answer many times its own size.
MAX_ERRORS = 50
TITLES = {
    400: "Bad request",
    401: "Unauthorized",
    404: "Not found",
    405: "Method not allowed",
    408: "Request timeout",
    413: "Request body too large",
    415: "Unsupported media type",
    422: "Invalid input",
    500: "Internal server error",
    503: "Service overloaded",
    504: "Deadline exceeded",
}


def problem(
    status: int,
    detail: str = "",
    errors: list[dict[str, str]] | None = None,
    request_id: str | None = None,
    headers: dict[str, str] | None = None,
    title: str | None = None,
    extra: dict[str, Any] | None = None,
) -> JSONResponse:
    """A problem+json response; ``extra`` adds fields to the body."""
    body: dict[str, Any] = {
        "type": "about:blank",
        "title": title or TITLES.get(status, "Error"),
        "status": status,
        "detail": detail,
        "errors": errors or [],
        "request_id": request_id,
        **(extra or {}),
    }
    return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON, headers=headers)


def invalid(errors: list[dict[str, str]], request_id: str | None) -> JSONResponse:
    """The 422 of field errors: the first :data:`MAX_ERRORS`, with the count of the rest in
    ``errors_omitted`` and at the end of ``detail``."""
    shown, omitted = errors[:MAX_ERRORS], len(errors) - MAX_ERRORS
    detail = "; ".join(f"{e['field']}: {e['message']}" for e in shown)
    if omitted <= 0:
        return problem(422, detail, shown, request_id)
    detail += f"; and {omitted} more errors"
    return problem(422, detail, shown, request_id, extra={"errors_omitted": omitted})


def request_id_of(request: Request) -> str | None:
    return getattr(request.state, "request_id", None)


def _field(loc: tuple[Any, ...]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        parts = parts[1:]
    return ".".join(parts) or "body"


def field_errors(exc: RequestValidationError) -> list[dict[str, str]]:
    """One entry per bad field, the field as a dotted path (``obstacles.0.radius``)."""
    seen: dict[str, str] = {}
    for error in exc.errors():
        loc = tuple(error.get("loc", ()))
        # Unions report each branch; "float | None" fields end in the type's name.
        if loc and loc[-1] in ("float", "int", "constrained-float"):
            loc = loc[:-1]
        name = _field(loc)
        message = str(error.get("msg", "invalid"))
        if error.get("type") == "json_invalid":  # its loc is a byte offset, not a field
            name = "body"
            message = f"invalid JSON at byte {loc[-1] if loc else '?'}: {message}"
        if error.get("type") == "finite_number":
            message = "must be a finite number"
        seen.setdefault(name, message)
    return [{"field": f, "message": m} for f, m in seen.items()]


def install(app: FastAPI) -> None:
    """Register the handlers that turn every error into problem+json."""

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return invalid(field_errors(exc), request_id_of(request))

    @app.exception_handler(InvalidProblem)
    async def _invalid_problem(request: Request, exc: InvalidProblem) -> JSONResponse:
        errors = [{"field": e.field, "message": e.message} for e in exc.errors]
        if len(errors) > MAX_ERRORS:
            return invalid(errors, request_id_of(request))
        return problem(422, str(exc), errors, request_id_of(request))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return problem(
            exc.status_code,
            str(exc.detail),
            getattr(exc, "field_errors", None),  # api.body.BodyInvalid's
            request_id=request_id_of(request),
            headers=getattr(exc, "headers", None),
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        rid = request_id_of(request)
        log.exception("unhandled error in request %s", rid)
        return problem(500, f"internal error; quote request id {rid}", request_id=rid)
