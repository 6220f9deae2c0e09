"""``POST /v1/plans``: plan a trajectory (methods optimal, cubic, seed)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Request
from fastapi.responses import Response

from api.body import JsonRoute
from api.deps import ApiKeyDep, PoolDep, SettingsDep
from api.models import Plan, Problem
from api.routers._run import ERROR_RESPONSES, discs, run_job
from planner import problem as planner

router = APIRouter(prefix="/v1", tags=["plans"], route_class=JsonRoute)

EXAMPLES: dict[str, Any] = {
    "seed": {
        "summary": "The exam's problem around one disc",
        "description": "From (0, 0, 0) at rest to (5, 5, 0) at rest, a disc of radius 1 m "
        "in the way; free final time, default weights.",
        "value": {
            "start": {"x": 0, "y": 0, "theta": 0},
            "goal": {"x": 5, "y": 5, "theta": 0},
            "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
        },
    },
    "cubic": {
        "summary": "The closed-form cubic (needs final_time)",
        "value": {
            "start": {"x": 0, "y": 0},
            "goal": {"x": 5, "y": 5},
            "method": "cubic",
            "final_time": 1.0,
        },
    },
    "limits": {
        "summary": "Speed, turn-rate and wheel limits, moving start",
        "value": {
            "start": {"x": 0, "y": 0, "theta": 1.57, "v": 0.5},
            "goal": {"x": 4, "y": 1, "theta": 0},
            "robot_radius": 0.2,
            "limits": {"v_max": 0.8, "omega_max": 1.0, "wheel_speed_max": 1.0, "track_width": 0.4},
        },
    },
}


@router.post(
    "/plans",
    response_model=Plan,
    responses=ERROR_RESPONSES,
    summary="Plan a trajectory",
    description="Returns the plan with its status, cost, exact flat outputs, a sampled "
    "trajectory, dense and proven clearance, end errors and solver statistics. "
    "A plan that could not be made safe has status `infeasible` and lists its "
    "violations.",
)
async def create_plan(
    request: Request,
    problem: Annotated[Problem, Body(openapi_examples=EXAMPLES)],
    pool: PoolDep,
    settings: SettingsDep,
    _: ApiKeyDep,
) -> Any:
    job = planner_problem(problem)  # before queueing: a 422 costs no solver process
    # The worker sends the body as JSON bytes in the contract's shape: pass them through
    # (the schema is the response_model, which the fuzz tests check responses against).
    body_json = await run_job(request, pool, settings, "plan", job, problem.timeout_s)
    return Response(body_json, media_type="application/json")


def planner_problem(problem: Problem) -> planner.Problem:
    """The planner's problem of a request pydantic has validated.

    Its numbers already meet ``planner.schema`` (the models' bounds are its), so only what a
    schema cannot say is checked: conflicting fields and the geometry.

    Raises
    ------
    planner.InvalidProblem
        Naming each field in conflict (a 422).
    """
    return planner.Problem.from_valid_fields(
        start=planner.Pose(**problem.start.model_dump()),
        goal=planner.Pose(**problem.goal.model_dump()),
        obstacles=discs(problem.obstacles),
        robot_radius=problem.robot_radius,
        method=problem.method,
        weights=planner.Weights(**problem.weights.model_dump()),
        final_time=problem.final_time,
        final_time_bounds=problem.final_time_bounds,
        limits=planner.Limits(**problem.limits.model_dump()),
        samples=problem.samples,
        options=planner.PlannerOptions(**problem.options.model_dump()),
    )
