"""The service under fuzzing, load and a deadline, on a real server on 127.0.0.1."""

from __future__ import annotations

import asyncio
import time

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import ignored_auth, positive_data_acceptance

from api.models import Plan
from tests.api.conftest import DISC, SEED

pytestmark = pytest.mark.service


def test_fuzzing_finds_no_5xx_and_no_schema_breach(server):
    # Generated inputs for every operation: never a 5xx but the documented 503 (capacity) and
    # 504 (a generated timeout_s as short as 0.1 s), and
    # every response matches the schema (status codes, content types, bodies).
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    operations = [result.ok() for result in schema.get_all_operations()]
    assert {op.path for op in operations} >= {"/v1/plans", "/v1/rollouts", "/healthz"}
    for operation in operations:

        @given(case=operation.as_strategy())
        @settings(
            max_examples=30,
            deadline=None,
            suppress_health_check=list(HealthCheck),
            derandomize=True,
            database=None,
        )
        def check(case):
            response = case.call(base_url=server.url, timeout=30)
            assert response.status_code < 500 or response.status_code in (503, 504), (
                response.text,
                case.path,
                case.body,
            )
            # Schema-valid but semantically invalid input (a start inside a disc, the goal at
            # the start) is a documented 422, which the schema cannot express; the API key
            # is optional, this server has none configured; 5xx are judged just above.
            case.validate_response(
                response,
                excluded_checks=[positive_data_acceptance, ignored_auth, not_a_server_error],
            )

        check()


def test_load_gives_valid_plans_or_documented_503(server):
    problems = [
        {**SEED, "obstacles": [DISC]},
        {
            **SEED,
            "obstacles": [{"x": 2.5, "y": 2.0, "radius": 0.8}, {"x": 1.0, "y": 3.5, "radius": 0.5}],
        },
        {**SEED, "method": "cubic", "final_time": 3.0},
        SEED,
    ]

    async def burst() -> list[httpx.Response]:
        limits = httpx.Limits(max_connections=32)
        async with httpx.AsyncClient(base_url=server.url, timeout=60, limits=limits) as client:
            requests = [
                client.post("/v1/plans", json=problems[i % len(problems)]) for i in range(48)
            ]
            return await asyncio.gather(*requests)

    began = time.monotonic()
    responses = asyncio.run(burst())
    assert time.monotonic() - began < 120
    statuses = [r.status_code for r in responses]
    assert set(statuses) <= {200, 503}, statuses
    assert statuses.count(200) >= 6
    for r in responses:
        if r.status_code == 200:
            plan = Plan.model_validate(r.json())
            if plan.clearance is not None and plan.status in ("optimal", "feasible"):
                assert plan.clearance.certified_lower_bound >= 0
        else:
            assert r.headers["retry-after"] == "1"
            assert r.json()["status"] == 503
    assert httpx.get(f"{server.url}/healthz").json() == {"status": "ok"}
    assert httpx.post(f"{server.url}/v1/plans", json=SEED, timeout=60).status_code == 200


def _slow_problem() -> dict:
    # A walled-off goal: every attempt fails, each at Ipopt's iteration cap, many attempts.
    import math

    ring = [
        {"x": 5 + 1.6 * math.cos(a), "y": 5 + 1.6 * math.sin(a), "radius": 0.75}
        for a in [2 * math.pi * k / 12 for k in range(12)]
    ]
    return {
        **SEED,
        "obstacles": ring,
        "options": {
            "max_attempts": 20,
            "degree": 20,
            "disc_samples": 40,
            "quadrature_intervals": 100,
            "constraint_samples": 100,
            "max_wall_time": 600,
        },
    }


def test_deadline_is_enforced_and_the_service_recovers(server):
    began = time.monotonic()
    response = httpx.post(
        f"{server.url}/v1/plans", json={**_slow_problem(), "timeout_s": 1.0}, timeout=60
    )
    elapsed = time.monotonic() - began
    assert response.status_code == 504, response.text
    assert elapsed < 1.0 + 1.5
    body = response.json()
    assert body["status"] == 504 and "1 s" in body["detail"]
    # The next request is served (by the other process while the replacement warms up).
    after = httpx.post(f"{server.url}/v1/plans", json={**SEED, "obstacles": [DISC]}, timeout=60)
    assert after.status_code == 200 and after.json()["status"] == "optimal"
    deadline = time.monotonic() + 60
    while httpx.get(f"{server.url}/readyz").json().get("ready_workers") != 2:
        assert time.monotonic() < deadline, "the replacement never became ready"
        time.sleep(0.2)
