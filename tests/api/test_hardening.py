"""The service against hostile input: authentication first, bounded error bodies, chunked and
deeply nested bodies, dead solver processes, offline docs and slow clients."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from api.main import create_app
from api.pool import WorkerLost
from api.settings import Settings
from tests.api.conftest import SEED

KEY = "s3cret"
MALFORMED = [b"{not json", b'{"start": {"x": true}, "colour": "red"}', b"[]"]


def _problem_body(response, status: int) -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    body = response.json()
    assert body["status"] == status
    assert body["request_id"] == response.headers["x-request-id"]
    return body


@pytest.fixture(scope="module")
def keyed() -> Iterator[TestClient]:
    app = create_app(Settings(workers=1, queue=4, warm_slots=(0,), api_key=KEY))
    with TestClient(app) as client:
        yield client


@pytest.mark.parametrize("endpoint", ["/v1/plans", "/v1/rollouts"])
@pytest.mark.parametrize("content", MALFORMED)
@pytest.mark.parametrize("key", [None, "wrong"])
def test_a_bad_key_is_401_before_the_body_is_read(keyed, endpoint, content, key):
    headers = {"content-type": "application/json"} | ({"X-API-Key": key} if key else {})
    body = _problem_body(keyed.post(endpoint, content=content, headers=headers), 401)
    assert body["title"] == "Unauthorized"
    assert body["detail"] == "missing or wrong X-API-Key"
    assert body["errors"] == []


@pytest.mark.parametrize("endpoint", ["/v1/plans", "/v1/rollouts"])
def test_with_the_key_a_malformed_body_is_still_422(keyed, endpoint):
    headers = {"content-type": "application/json", "X-API-Key": KEY}
    body = _problem_body(keyed.post(endpoint, content=b"{not json", headers=headers), 422)
    assert body["errors"][0]["field"] == "body"


def test_with_the_key_a_plan_is_served_and_health_needs_none(keyed):
    plan = keyed.post(
        "/v1/plans", json={**SEED, "method": "cubic", "final_time": 2.0}, headers={"X-API-Key": KEY}
    )
    assert plan.status_code == 200 and plan.json()["method"] == "cubic"
    assert keyed.get("/healthz").json() == {"status": "ok"}
    assert keyed.get("/openapi.json").status_code == 200


# --- the error list is capped ----------------------------------------------------------------


@pytest.fixture(scope="module")
def open_app() -> Iterator[TestClient]:
    app = create_app(Settings(workers=1, queue=4, warm_slots=(0,)))
    with TestClient(app) as client:
        yield client


def test_thousands_of_unknown_fields_give_the_first_50_and_a_count(open_app):
    extra = {f"field{i}": i for i in range(30_000)}
    response = open_app.post("/v1/plans", json={**SEED, **extra})
    body = _problem_body(response, 422)
    assert len(response.content) < 20_000
    assert [e["field"] for e in body["errors"]] == [f"field{i}" for i in range(50)]
    assert {e["message"] for e in body["errors"]} == {"Extra inputs are not permitted"}
    assert body["errors_omitted"] == 29_950
    assert body["detail"].startswith("field0: Extra inputs are not permitted; field1: ")
    assert body["detail"].endswith("; and 29950 more errors")


def test_fifty_errors_are_all_listed_with_no_count(open_app):
    extra = {f"field{i}": i for i in range(49)}
    response = open_app.post("/v1/plans", json={**SEED, **extra, "samples": True})
    body = _problem_body(response, 422)
    assert len(body["errors"]) == 50 and "errors_omitted" not in body
    assert "samples" in {e["field"] for e in body["errors"]}
    assert "more errors" not in body["detail"]


# --- chunked bodies ---------------------------------------------------------------------------


def _chunks(data: bytes, size: int = 64 * 1024) -> Iterator[bytes]:
    """A body without Content-Length: httpx sends it with chunked transfer encoding."""
    for i in range(0, len(data), size):
        yield data[i : i + size]


@pytest.mark.parametrize("endpoint", ["/v1/plans", "/v1/rollouts"])
def test_a_chunked_body_past_the_limit_is_413(open_app, endpoint):
    data = b'{"start": {"x": 0, "y": 0}, "pad": "' + b"x" * 1_200_000 + b'"}'
    response = open_app.post(
        endpoint, content=_chunks(data), headers={"content-type": "application/json"}
    )
    assert "content-length" not in response.request.headers
    body = _problem_body(response, 413)
    assert body["title"] == "Request body too large"
    assert body["detail"] == "the body exceeds 1000000 bytes"
    assert body["errors"] == []


def test_a_chunked_body_within_the_limit_is_served(open_app):
    data = json.dumps({**SEED, "method": "cubic", "final_time": 2.0}).encode()
    response = open_app.post(
        "/v1/plans", content=_chunks(data, 7), headers={"content-type": "application/json"}
    )
    assert "content-length" not in response.request.headers
    assert response.status_code == 200, response.text
    assert response.json()["method"] == "cubic"


# --- bodies the JSON parser refuses -----------------------------------------------------------

JSON = {"content-type": "application/json"}
DEEP = b"[" * 6000 + b"]" * 6000


@pytest.mark.parametrize(
    "endpoint,content",
    [
        (
            "/v1/plans",
            b'{"start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 1}, "obstacles": ' + DEEP + b"}",
        ),
        ("/v1/rollouts", b'{"plan": ' + b'{"a": ' * 6000 + b"1" + b"}" * 6000 + b"}"),
        ("/v1/plans", DEEP),
    ],
)
def test_deep_nesting_is_422_not_an_undocumented_400(open_app, endpoint, content):
    body = _problem_body(open_app.post(endpoint, content=content, headers=JSON), 422)
    assert body["title"] == "Invalid input"
    assert body["errors"] == [{"field": "body", "message": "JSON nested too deeply"}]
    assert body["detail"] == "body: JSON nested too deeply"


@pytest.mark.parametrize(
    "endpoint,template,field",
    [
        ("/v1/plans", '{"start": {"x": %s, "y": 0}, "goal": {"x": 1, "y": 1}}', "start.x"),
        (
            "/v1/plans",
            '{"start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 1}, "samples": %s}',
            "samples",
        ),
        (
            "/v1/rollouts",
            '{"plan": {"final_time": 1, "flat_outputs": {"basis": "monomial", '
            '"final_time": 1, "x": [-%s], "y": [1]}}}',
            "plan.flat_outputs.x.0",
        ),
    ],
)
@pytest.mark.parametrize("digits", [4000, 5000, 100_000])
def test_huge_integers_are_422_naming_the_field(open_app, endpoint, template, field, digits):
    content = (template % ("9" * digits)).encode()
    body = _problem_body(open_app.post(endpoint, content=content, headers=JSON), 422)
    assert field in {e["field"] for e in body["errors"]}, body


def test_the_openapi_lists_every_status_the_solving_endpoints_give(open_app):
    paths = open_app.get("/openapi.json").json()["paths"]
    for path in ("/v1/plans", "/v1/rollouts"):
        assert set(paths[path]["post"]["responses"]) == {
            "200",
            "401",
            "408",
            "413",
            "422",
            "500",
            "503",
            "504",
        }


# --- a dead solver process is never a 500 ------------------------------------------------------


class _LostPool:
    async def run(self, kind: str, job: object, timeout: float) -> bytes:
        raise WorkerLost()


def test_a_lost_worker_is_503_with_retry_after(open_app, monkeypatch):
    monkeypatch.setattr(open_app.app.state, "pool", _LostPool())
    response = open_app.post("/v1/plans", json={**SEED, "method": "cubic", "final_time": 2.0})
    body = _problem_body(response, 503)
    assert response.headers["retry-after"] == "1"
    assert body["title"] == "Service overloaded"
    assert body["detail"] == "the solver process died; retry"
    assert body["errors"] == []


# --- /docs works offline ----------------------------------------------------------------------


def test_docs_load_only_local_assets_and_each_is_served(open_app):
    page = open_app.get("/docs")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert "http://" not in page.text and "https://" not in page.text
    assets = re.findall(r"""(?:src|href)=['"]([^'"]+)['"]""", page.text)
    assert {a.rsplit("/", 1)[-1] for a in assets} >= {
        "swagger-ui-bundle.js",
        "swagger-ui.css",
        "favicon.ico",
    }
    for asset in assets:
        assert asset.startswith("/"), asset
        served = open_app.get(asset)
        assert served.status_code == 200, asset
        assert len(served.content) > 0, asset
    bundle = open_app.get(next(a for a in assets if a.endswith("swagger-ui-bundle.js")))
    assert "javascript" in bundle.headers["content-type"] and len(bundle.content) > 100_000
    assert "'/openapi.json'" in page.text or '"/openapi.json"' in page.text
