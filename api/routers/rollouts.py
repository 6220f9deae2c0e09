"""``POST /v1/rollouts``: simulate the robot tracking a plan."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Request
from fastapi.responses import Response

from api.deps import ApiKeyDep, PoolDep, SettingsDep
from api.models import Rollout, RolloutRequest
from api.routers._run import ERROR_RESPONSES, run_job
from planner.tracking import RolloutRequest as PlannerRollout

router = APIRouter(prefix="/v1", tags=["rollouts"])

EXAMPLES: dict[str, Any] = {
    "offset": {
        "summary": "Track the cubic from an offset start",
        "description": "A plan's `final_time` and `flat_outputs` are all a rollout reads; "
        "here the exam's cubic x = y = 15 t^2 - 10 t^3 stretched over 1 s.",
        "value": {
            "plan": {
                "final_time": 1.0,
                "flat_outputs": {
                    "basis": "monomial",
                    "final_time": 1.0,
                    "x": [0, 0, 15, -10],
                    "y": [0, 0, 15, -10],
                },
            },
            "controller": {"epsilon": 0.1, "gain": 2.0},
            "initial_error": {"x": 0.1, "y": -0.1, "theta": 0.2},
            "dt": 0.01,
        },
    },
}


@router.post(
    "/rollouts",
    response_model=Rollout,
    responses=ERROR_RESPONSES,
    summary="Simulate closed-loop tracking of a plan",
    description="Feedback linearization about a point `epsilon` ahead of the axle, RK4 at "
    "`dt`; returns the robot's and the reference's trajectories on one grid and "
    "the tracking metrics (errors of the controlled point P).",
)
async def create_rollout(
    request: Request,
    body: Annotated[RolloutRequest, Body(openapi_examples=EXAMPLES)],
    pool: PoolDep,
    settings: SettingsDep,
    _: ApiKeyDep,
) -> Any:
    payload = body.model_dump(mode="json", exclude={"timeout_s"})
    PlannerRollout.from_dict(payload)  # step budget, dt against the plan, ... before queueing
    # The worker sends the body as JSON bytes in the contract's shape: pass them through
    # (the schema is the response_model, which the fuzz tests check responses against).
    body_json = await run_job(request, pool, settings, "rollout", payload, body.timeout_s)
    return Response(body_json, media_type="application/json")
