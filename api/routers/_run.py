"""Running a job on the solver pool and mapping its failures to HTTP errors."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException, Request

from api import models
from api.deps import deadline
from api.errors import request_id_of
from api.models import ProblemDetails
from api.pool import DeadlineExceeded, Job, JobFailed, Overloaded, SolverPool, WorkerLost
from api.settings import Settings
from planner.problem import Disc

#: Error responses every solving endpoint may give, for the OpenAPI docs.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    status: {
        "description": text,
        "model": ProblemDetails,
        "content": {"application/problem+json": {}},
    }
    for status, text in (
        (401, "Missing or wrong X-API-Key (when a key is configured)."),
        (408, "The body did not arrive within UNIPLAN_BODY_TIMEOUT_S of the headers."),
        (413, "Body too large."),
        (422, "Invalid input; `errors` has one entry per bad field."),
        (500, "Unexpected server error; the body carries the request id, never a traceback."),
        (503, "At capacity, or a solver process died; retry after Retry-After seconds."),
        (504, "The request's deadline passed."),
    )
}


async def run_job(
    request: Request,
    pool: SolverPool,
    settings: Settings,
    kind: str,
    job: Job,
    timeout_s: float | None,
) -> Any:
    """Run a job within the request's deadline; errors become 500 (the job's own error), 503
    (capacity, or solver processes dying under it) or 504."""
    seconds = deadline(settings, timeout_s)
    try:
        return await pool.run(kind, job, seconds)
    except Overloaded:
        raise HTTPException(
            503,
            "all solver processes are busy and the queue is full",
            headers={"Retry-After": str(settings.retry_after_s)},
        ) from None
    except WorkerLost:
        # Two solver processes died under this job (each is replaced): the service, not
        # the request, is at fault for now.
        raise HTTPException(
            503,
            "the solver process died; retry",
            headers={"Retry-After": str(settings.retry_after_s)},
        ) from None
    except DeadlineExceeded:
        raise HTTPException(504, f"no answer within {seconds:g} s") from None
    except JobFailed as exc:
        rid = request_id_of(request)
        raise HTTPException(500, f"solver error ({exc}); quote request id {rid}") from None


def discs(obstacles: list[models.Disc]) -> tuple[Disc, ...]:
    """The planner's discs of validated wire discs."""
    return tuple(Disc(d.x, d.y, d.radius) for d in obstacles)
