"""The Python client: in-process through httpx.ASGITransport, and against a real server."""

from __future__ import annotations

import subprocess
import sys

import httpx
import pytest

from api.client import (
    AsyncPlannerClient,
    InvalidProblemError,
    OverloadedError,
    PlannerClient,
    PlannerConnectionError,
    UnauthorizedError,
)
from api.main import create_app
from api.models import Plan, Problem
from api.settings import Settings
from tests.api.conftest import DISC, ROOT, SEED, Server


@pytest.mark.anyio
async def test_async_client_in_process():
    app = create_app(Settings(workers=1, warm_slots=(0, 1)))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with AsyncPlannerClient("http://in-process", transport=transport) as client:
            plan = await client.plan(Problem.model_validate({**SEED, "obstacles": [DISC]}))
            assert isinstance(plan, Plan) and plan.status == "optimal"
            rollout = await client.rollout(
                {"plan": plan.model_dump(mode="json"), "initial_error": {"x": 0.1}}
            )
            assert rollout.metrics["final_position_error"] < 1e-3
            assert (await client.health()).status == "ok"
            with pytest.raises(InvalidProblemError) as info:
                await client.plan({**SEED, "obstacles": [{"x": 0.1, "y": 0, "radius": 0.5}]})
            assert info.value.status == 422
            assert [e.field for e in info.value.errors] == ["start"]
            assert info.value.request_id


@pytest.fixture(scope="module")
def keyed_server():
    s = Server(api_key="s3cret", workers="1")
    yield s
    s.stop()


@pytest.mark.service
def test_sync_client_against_a_real_server(keyed_server):
    with PlannerClient(keyed_server.url, api_key="s3cret") as client:
        plan = client.plan({**SEED, "obstacles": [DISC]})
        assert plan.status == "optimal"
        assert plan.clearance is not None and plan.clearance.certified_lower_bound >= 0
        assert client.ready().status == "ready"
        with pytest.raises(InvalidProblemError) as info:
            client.plan({**SEED, "limits": {"v_max": -1}})
        assert info.value.errors[0].field == "limits.v_max"


@pytest.mark.service
def test_wrong_or_missing_key_is_unauthorized(keyed_server):
    for key in (None, "wrong"):
        with (
            PlannerClient(keyed_server.url, api_key=key) as client,
            pytest.raises(UnauthorizedError) as info,
        ):
            client.plan(SEED)
        assert info.value.status == 401
    # Health needs no key.
    with PlannerClient(keyed_server.url) as client:
        assert client.health().status == "ok"


def test_connection_errors_are_retried_then_raised():
    calls = []

    def refuse(request: httpx.Request) -> httpx.Response:
        calls.append(request)
        raise httpx.ConnectError("refused", request=request)

    client = PlannerClient(
        "http://nowhere", retries=2, backoff=0.001, transport=httpx.MockTransport(refuse)
    )
    with pytest.raises(PlannerConnectionError):
        client.plan(SEED)
    assert len(calls) == 3


def test_503_is_retried_honouring_retry_after_and_4xx_is_not():
    replies = iter([503, 503, 200])
    seen = []

    def overloaded(request: httpx.Request) -> httpx.Response:
        status = next(replies)
        seen.append(status)
        if status == 503:
            return httpx.Response(
                503,
                headers={"Retry-After": "0"},
                json={"title": "Service overloaded", "status": 503},
            )
        return httpx.Response(200, json={"status": "ok"})

    client = PlannerClient("http://x", retries=3, transport=httpx.MockTransport(overloaded))
    assert client.health().status == "ok"
    assert seen == [503, 503, 200]

    counted = []

    def invalid(request: httpx.Request) -> httpx.Response:
        counted.append(1)
        return httpx.Response(
            422,
            json={
                "title": "Invalid input",
                "status": 422,
                "errors": [{"field": "start.x", "message": "bad"}],
            },
        )

    client = PlannerClient("http://x", retries=3, transport=httpx.MockTransport(invalid))
    with pytest.raises(InvalidProblemError):
        client.plan(SEED)
    assert counted == [1]

    always = PlannerClient(
        "http://x",
        retries=1,
        backoff=0.0,
        transport=httpx.MockTransport(
            lambda r: httpx.Response(503, json={"status": 503, "title": "Service overloaded"})
        ),
    )
    with pytest.raises(OverloadedError):
        always.plan(SEED)


def test_client_imports_without_fastapi_casadi_or_numpy():
    # The models take their bounds from planner.schema, which is pure Python.
    code = (
        "import sys\n"
        "for name in ('fastapi', 'casadi', 'numpy', 'starlette'):\n"
        "    sys.modules[name] = None\n"
        "import api.client, api.models\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('planner'))\n"
        "assert loaded == ['planner', 'planner.errors', 'planner.schema'], loaded\n"
        "print('ok')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert result.stdout.strip() == "ok", result.stderr
