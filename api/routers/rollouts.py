"""``POST /v1/rollouts``: simulate the robot tracking a plan."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Request
from fastapi.responses import Response

from api.body import JsonRoute
from api.deps import ApiKeyDep, PoolDep, SettingsDep
from api.models import Rollout, RolloutRequest
from api.routers._run import ERROR_RESPONSES, discs, run_job
from planner import tracking

router = APIRouter(prefix="/v1", tags=["rollouts"], route_class=JsonRoute)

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
    job = planner_rollout(body)  # before queueing: a 422 costs no solver process
    # The worker sends the body as JSON bytes in the contract's shape: pass them through
    # (the schema is the response_model, which the fuzz tests check responses against).
    body_json = await run_job(request, pool, settings, "rollout", job, body.timeout_s)
    return Response(body_json, media_type="application/json")


def planner_rollout(body: RolloutRequest) -> tracking.RolloutRequest:
    """The planner's rollout request of a request pydantic has validated.

    Its numbers already meet ``planner.schema``, so only what a schema cannot say is checked:
    the plan's curve, dt and the controller's period against the plan and the gain, and the
    step budget.

    Raises
    ------
    planner.InvalidProblem
        Naming each field to change (a 422).
    """
    error = body.initial_error
    return tracking.RolloutRequest.from_valid_fields(
        curve=tracking.curve_of_plan(body.plan.model_dump()),
        controller=tracking.FeedbackLinearization(**body.controller.model_dump()),
        initial_error=(error.x, error.y, error.theta),
        dt=body.dt,
        sample_time=body.sample_time,
        duration=body.duration,
        noise=tracking.Noise(**body.noise.model_dump()),
        v_max=body.limits.v_max,
        omega_max=body.limits.omega_max,
        obstacles=discs(body.obstacles),
        robot_radius=body.robot_radius,
    )
