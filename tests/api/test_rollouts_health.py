"""POST /v1/rollouts, /healthz, /readyz and the OpenAPI docs, in-process."""

from __future__ import annotations

import pytest

from api.models import Rollout
from tests.api.conftest import DISC, SEED


@pytest.fixture(scope="module")
def plan_json(service) -> dict:
    return service.post("/v1/plans", json={**SEED, "obstacles": [DISC]}).json()


def test_rollout_follows_the_contract(service, plan_json):
    response = service.post(
        "/v1/rollouts",
        json={
            "plan": plan_json,
            "initial_error": {"x": 0.2, "y": 0.0, "theta": 0.1},
            "obstacles": [DISC],
        },
    )
    assert response.status_code == 200
    rollout = Rollout.model_validate(response.json())
    assert rollout.trajectory.t == rollout.reference.t
    m = rollout.metrics
    assert set(m) >= {
        "max_position_error",
        "rms_position_error",
        "final_position_error",
        "final_heading_error",
        "min_clearance",
    }
    assert m["max_position_error"] >= 0.19 and m["final_position_error"] < 1e-3


def test_only_final_time_and_flat_outputs_are_read(service, plan_json):
    minimal = {"final_time": plan_json["final_time"], "flat_outputs": plan_json["flat_outputs"]}
    full = service.post("/v1/rollouts", json={"plan": plan_json}).json()
    lean = service.post("/v1/rollouts", json={"plan": minimal}).json()
    assert full["metrics"] == lean["metrics"]


@pytest.mark.parametrize(
    "change,field",
    [
        ({"controller": {"epsilon": 0}}, "controller.epsilon"),
        ({"controller": {"gain": -1}}, "controller.gain"),
        ({"dt": 0}, "dt"),
        ({"dt": 5.0}, "dt"),
        ({"dt": 1e-5, "duration": 100}, "duration"),
        ({"dt": 5e-324}, "duration"),
        ({"noise": {"position_std": -1}}, "noise.position_std"),
    ],
)
def test_bad_rollouts_are_422(service, plan_json, change, field):
    response = service.post("/v1/rollouts", json={"plan": plan_json, **change})
    assert response.status_code == 422
    body = response.json()
    assert field in [e["field"] for e in body["errors"]]
    assert response.headers["content-type"].startswith("application/problem+json")


def test_health_and_readiness(service):
    assert service.get("/healthz").json() == {"status": "ok"}
    ready = service.get("/readyz")
    assert ready.status_code == 200 and ready.json()["status"] == "ready"
    assert ready.json()["ready_workers"] == 2


def test_openapi_has_worked_examples(service):
    schema = service.get("/openapi.json").json()
    for path in ("/v1/plans", "/v1/rollouts"):
        body = schema["paths"][path]["post"]["requestBody"]["content"]["application/json"]
        assert body["examples"], path
        assert {"422", "503", "504"} <= set(schema["paths"][path]["post"]["responses"])
    assert "/healthz" in schema["paths"] and "/readyz" in schema["paths"]


def test_examples_in_the_docs_are_valid(service):
    schema = service.get("/openapi.json").json()
    for path in ("/v1/plans", "/v1/rollouts"):
        content = schema["paths"][path]["post"]["requestBody"]["content"]["application/json"]
        for name, example in content["examples"].items():
            response = service.post(path, json=example["value"])
            assert response.status_code == 200, (path, name, response.text)


def test_a_plan_final_time_other_than_its_curves_is_a_422_naming_both(service, plan_json):
    """Issue 14: 7.8 s against flat outputs of 1000 s is refused over HTTP too, each field
    named with the other's value."""
    curve = {**plan_json["flat_outputs"], "final_time": 1000.0}
    plan = {**plan_json, "final_time": 7.8, "flat_outputs": curve}
    response = service.post("/v1/rollouts", json={"plan": plan})
    assert response.status_code == 422
    assert response.headers["content-type"].startswith("application/problem+json")
    errors = {e["field"]: e["message"] for e in response.json()["errors"]}
    assert set(errors) == {"plan.final_time", "plan.flat_outputs.final_time"}
    assert errors["plan.final_time"].startswith("7.8 s disagrees with plan.flat_outputs")
    message = errors["plan.flat_outputs.final_time"]
    assert message.startswith("1000 s disagrees with plan.final_time")
