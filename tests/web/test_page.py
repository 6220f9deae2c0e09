"""The page's files, in-process: served at / and /static without the API key, which /v1 needs."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from api.main import create_app
from api.settings import Settings

KEY = "page-test-key"
SEED = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 5, "y": 5, "theta": 0}}


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    app = create_app(Settings(workers=1, queue=4, warm_slots=(0,), api_key=KEY))
    with TestClient(app) as c:
        yield c


def test_root_is_the_page_and_needs_no_key(client: TestClient):
    response = client.get("/")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    for asset in ("/static/app.js", "/static/style.css", "/static/favicon.svg"):
        assert asset in response.text  # referenced by the page, served below


@pytest.mark.parametrize(
    ("path", "content_type"),
    [
        ("/static/app.js", ("text/javascript", "application/javascript")),
        ("/static/style.css", ("text/css",)),
        ("/static/favicon.svg", ("image/svg+xml",)),
        ("/static/index.html", ("text/html",)),
        ("/favicon.ico", ("image/svg+xml",)),
    ],
)
def test_static_files_are_served_with_their_types(
    client: TestClient, path: str, content_type: tuple[str, ...]
):
    response = client.get(path)
    assert response.status_code == 200
    assert response.headers["content-type"].split(";")[0] in content_type
    assert response.content


def test_unknown_static_file_is_a_problem_json_404(client: TestClient):
    response = client.get("/static/nothing.js")
    assert response.status_code == 404
    assert response.headers["content-type"] == "application/problem+json"


def test_plans_still_need_the_key(client: TestClient):
    assert client.post("/v1/plans", json=SEED).status_code == 401
    response = client.post("/v1/plans", json=SEED, headers={"X-API-Key": KEY})
    assert response.status_code == 200
    assert response.json()["status"] == "optimal"


def test_page_is_not_in_the_openapi_schema(client: TestClient):
    paths = client.get("/openapi.json").json()["paths"]
    assert "/" not in paths and "/favicon.ico" not in paths
