"""POST /v1/plans in-process: the contract's fields, and errors field by field."""

from __future__ import annotations

import math

import pytest

from api.models import Plan
from tests.api.conftest import DISC, SEED

PROBLEM_JSON = "application/problem+json"


def test_optimal_plan_follows_the_contract(service):
    response = service.post("/v1/plans", json={**SEED, "obstacles": [DISC], "samples": 51})
    assert response.status_code == 200
    assert response.headers["x-request-id"]
    body = response.json()
    plan = Plan.model_validate(body)
    assert plan.method == "optimal" and plan.status == "optimal"
    assert len(plan.trajectory.t) == 51 and plan.trajectory.t[-1] == pytest.approx(plan.final_time)
    assert plan.cost.total == pytest.approx(plan.cost.effort + plan.cost.time)
    assert plan.cost.time == pytest.approx(plan.final_time)  # weights.time = 1
    assert plan.flat_outputs.basis == "bezier"
    assert plan.clearance is not None and plan.clearance.certified_lower_bound >= 0
    assert plan.clearance.certified_lower_bound <= plan.clearance.min_sampled
    assert (
        max(plan.boundary_error.position, plan.boundary_error.heading, plan.boundary_error.speed)
        <= 1e-6
    )
    assert plan.solver is not None and plan.solver.iterations > 0
    assert plan.planner.version == "0.1.0" and plan.planner.options["degree"] == 11
    assert all(-math.pi < th <= math.pi for th in plan.trajectory.theta)


def test_cubic_reports_its_heading_error(service):
    response = service.post("/v1/plans", json={**SEED, "method": "cubic", "final_time": 1.0})
    body = response.json()
    assert response.status_code == 200
    assert body["flat_outputs"] == {
        "basis": "monomial",
        "final_time": 1.0,
        "x": [0.0, 0.0, 15.0, -10.0],
        "y": [0.0, 0.0, 15.0, -10.0],
    }
    assert body["boundary_error"]["heading"] == pytest.approx(math.pi / 4)
    assert body["status"] == "infeasible" and body["solver"] is None
    assert body["clearance"] is None
    reason = body["infeasible_reason"]
    assert (reason["code"], reason["proven"], reason["obstacles"]) == ("closed_form", False, [])
    assert "method cubic" in reason["message"] and "start.theta, goal.theta" in reason["message"]


def test_seed_method(service):
    body = service.post("/v1/plans", json={**SEED, "method": "seed"}).json()
    assert body["method"] == "seed"
    assert body["final_time"] == pytest.approx(math.sqrt(60), rel=1e-6)


def _problem(response) -> dict:
    assert response.headers["content-type"].startswith(PROBLEM_JSON)
    body = response.json()
    assert set(body) >= {"type", "title", "status", "detail", "errors"}
    assert body["status"] == response.status_code
    assert body["request_id"] == response.headers["x-request-id"]
    return body


@pytest.mark.parametrize(
    "change,field,words",
    [
        ({"start": {"x": 0, "y": "nan"}}, "start.y", "valid number"),  # a string is no number
        ({"obstacles": [{"x": 1, "y": 3, "radius": 0}]}, "obstacles.0.radius", "greater than 0"),
        (
            {"obstacles": [{"x": 9, "y": 9, "radius": 1}, {"x": 1, "y": 3, "radius": -2}]},
            "obstacles.1.radius",
            "greater than 0",
        ),
        ({"goal": {"x": 5, "y": 5, "v": -1}}, "goal.v", "greater than or equal to 0"),
        ({"final_time_bounds": [10, 2]}, "final_time_bounds", "inverted"),
        ({"obstacles": [{"x": 0.2, "y": 0, "radius": 0.5}]}, "start", "inside obstacle 0"),
        (
            {"obstacles": [{"x": 5, "y": 5.4, "radius": 0.2}], "robot_radius": 0.3},
            "goal",
            "inside obstacle 0",
        ),
        ({"method": "cubic"}, "final_time", "needs a final_time"),
        ({"goal": {"x": 0, "y": 0, "theta": 0}}, "goal", "nothing to plan"),
        ({"goal": {"x": 0, "y": 0, "theta": 1, "v": 0.5}}, "goal", "turn in place"),
        (
            {"goal": {"x": 0, "y": 0, "theta": 1}, "method": "cubic", "final_time": 2},
            "goal",
            "only the optimal method",
        ),
        ({"limits": {"v_max": 0}}, "limits.v_max", "greater than 0"),
        ({"limits": {"wheel_speed_max": 1}}, "limits.track_width", "together"),
        ({"samples": 1}, "samples", "greater than or equal to 2"),
        ({"colour": "red"}, "colour", "Extra inputs"),
        ({"method": "rrt"}, "method", "optimal"),
        ({"options": {"turns": "sideways"}}, "options.turns", "at_rest"),
        ({"options": {"ride_limits": "always"}}, "options.ride_limits", "pieces"),
        ({"obstacles": [DISC] * 65}, "obstacles", "at most 64"),
    ],
)
def test_invalid_input_is_422_naming_the_field(service, change, field, words):
    response = service.post("/v1/plans", json={**SEED, **change})
    assert response.status_code == 422
    body = _problem(response)
    entry = next(e for e in body["errors"] if e["field"] == field)
    assert words in entry["message"]
    assert field in body["detail"]


def test_one_entry_per_bad_field(service):
    response = service.post(
        "/v1/plans",
        json={
            "start": {"x": "inf", "y": 0},
            "goal": {"x": 5, "y": 5, "v": -1},
            "obstacles": [{"x": 1, "y": 1, "radius": 0}],
        },
    )
    fields = [e["field"] for e in _problem(response)["errors"]]
    assert sorted(fields) == ["goal.v", "obstacles.0.radius", "start.x"]


def test_nan_and_infinity_literals_are_422(service):
    response = service.post(
        "/v1/plans",
        content=b'{"start": {"x": NaN, "y": 0}, "goal": {"x": 1, "y": Infinity}}',
        headers={"content-type": "application/json"},
    )
    assert response.status_code == 422
    fields = {e["field"]: e["message"] for e in _problem(response)["errors"]}
    assert fields == {"start.x": "must be a finite number", "goal.y": "must be a finite number"}


def test_malformed_json_is_422(service):
    response = service.post(
        "/v1/plans", content=b"{not json", headers={"content-type": "application/json"}
    )
    assert response.status_code == 422
    errors = _problem(response)["errors"]
    assert errors[0]["field"] == "body" and "invalid JSON" in errors[0]["message"]


def test_body_too_large_is_413(service):
    response = service.post(
        "/v1/plans", content=b" " * 1_200_000, headers={"content-type": "application/json"}
    )
    assert response.status_code == 413
    body = _problem(response)
    assert "1000000 bytes" in body["detail"]


def test_request_id_is_kept_when_sane(service):
    response = service.post("/v1/plans", json=SEED, headers={"X-Request-ID": "abc-123"})
    assert response.headers["x-request-id"] == "abc-123"
