"""One validation: the service's models and the library read one table (planner.schema).

The models' JSON schema carries exactly the table's bounds and defaults, the service and the
library refuse the same bad numbers field by field, and a request is validated once.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from typing import Any

import pytest

import planner.problem
import planner.schema
import planner.tracking
from api import models
from api.routers.rollouts import EXAMPLES
from planner import InvalidProblem, Problem, RolloutRequest
from planner.schema import PROBLEM, REQUIRED, ROLLOUT, Choice, ListOf, Number, Object, Pair, Spec
from tests.api.conftest import SEED

#: A disc far from the seed's path: its fields can be made bad one at a time.
FAR_DISC = {"x": 50.0, "y": 50.0, "radius": 1.0}
#: The exam's cubic over 1 s, the rollout endpoint's documented example.
CUBIC_PLAN = EXAMPLES["offset"]["value"]["plan"]


# --- the JSON schema is the table ----------------------------------------------------------


def _resolve(root: dict[str, Any], prop: dict[str, Any]) -> dict[str, Any]:
    """A property's own schema: references followed, ``null`` branches dropped."""
    if "$ref" in prop:
        return _resolve(root, root["$defs"][prop["$ref"].rsplit("/", 1)[-1]])
    if "anyOf" in prop:
        (branch,) = [p for p in prop["anyOf"] if p.get("type") != "null"]
        return _resolve(root, branch)
    return prop


def _bounds(prop: Mapping[str, Any]) -> dict[str, Any]:
    return {k: prop[k] for k in ("minimum", "exclusiveMinimum", "maximum") if k in prop}


def _table_bounds(spec: Number) -> dict[str, Any]:
    named = {"minimum": spec.ge, "exclusiveMinimum": spec.gt, "maximum": spec.le}
    return {k: v for k, v in named.items() if v is not None}


def _assert_same(root: dict[str, Any], model: dict[str, Any], table: Mapping[str, Spec], at: str):
    model = _resolve(root, model)
    props = model["properties"]
    assert set(table) <= set(props), at
    for key, spec in table.items():
        prop, path = props[key], f"{at}.{key}"
        required = key in model.get("required", [])
        if isinstance(spec, Number):
            own = _resolve(root, prop)
            assert _bounds(own) == _table_bounds(spec), path
            assert own["type"] == ("integer" if spec.integer else "number"), path
            assert required == (spec.default is REQUIRED), path
            assert prop.get("default", REQUIRED) == spec.default, path
        elif isinstance(spec, Object):
            assert required == spec.required, path
            _assert_same(root, prop, spec.table, path)
        elif isinstance(spec, ListOf):
            assert prop["maxItems"] == spec.max_length, path
            _assert_same(root, prop["items"], spec.table, path + ".0")
        elif isinstance(spec, Pair):
            assert prop["default"] == list(spec.default), path
            for item in prop["prefixItems"]:
                assert _bounds(item) == _table_bounds(spec.item), path
        elif isinstance(spec, Choice):
            assert prop["enum"] == list(spec.options) and prop["default"] == spec.default, path


def test_the_plan_schema_is_the_library_table():
    root = models.Problem.model_json_schema()
    _assert_same(root, root, PROBLEM, "problem")
    assert set(root["properties"]) == set(PROBLEM)


def test_the_rollout_schema_is_the_library_table():
    root = models.RolloutRequest.model_json_schema()
    _assert_same(root, root, ROLLOUT, "rollout")
    assert set(root["properties"]) == {*ROLLOUT, "plan"}
    _assert_same(root, root["properties"]["plan"], planner.schema.PLAN_REF, "plan")
    flat_outputs = _resolve(
        root, _resolve(root, root["properties"]["plan"])["properties"]["flat_outputs"]
    )
    _assert_same(root, flat_outputs, planner.schema.FLAT_OUTPUTS, "plan.flat_outputs")
    for key in ("x", "y"):
        assert flat_outputs["properties"][key]["maxItems"] == planner.schema.MAX_COEFFICIENTS


# --- the same bad numbers refused by both --------------------------------------------------


def _numbers(table: Mapping[str, Spec]) -> Iterator[tuple[tuple[str | int, ...], Number]]:
    """Every number of a table, with its path (a list's first item stands for all)."""
    for key, spec in table.items():
        if isinstance(spec, Number):
            yield (key,), spec
        elif isinstance(spec, Object):
            yield from (((key, *path), s) for path, s in _numbers(spec.table))
        elif isinstance(spec, ListOf):
            yield from (((key, 0, *path), s) for path, s in _numbers(spec.table))
        elif isinstance(spec, Pair):
            yield from (((key, i), spec.item) for i in (0, 1))


def _bad_values(spec: Number) -> list[float]:
    """Just past each bound, the exclusive bound itself, and a fraction for an integer."""

    def step(bound: float) -> float:
        return 1 if spec.integer else max(1e-3 * abs(bound), 1e-3)

    bad: list[float] = []
    if spec.ge is not None:
        bad.append(spec.ge - step(spec.ge))
    if spec.gt is not None:
        bad.append(spec.gt)
    if spec.le is not None:
        bad.append(spec.le + step(spec.le))
    if spec.integer:
        bad.append(spec.default + 0.5)
    return bad


def _cases(table: Mapping[str, Spec]) -> list[tuple[tuple[str | int, ...], float]]:
    return [(path, value) for path, spec in _numbers(table) for value in _bad_values(spec)]


def _with(base: dict[str, Any], path: tuple[str | int, ...], value: float) -> dict[str, Any]:
    data = copy.deepcopy(base)
    target: Any = data
    for key in path[:-1]:
        target = target.setdefault(key, {}) if isinstance(key, str) else target[key]
    target[path[-1]] = value
    return data


PLAN_BASE = {**SEED, "obstacles": [FAR_DISC], "final_time_bounds": [0.1, 60.0]}
ROLLOUT_BASE = {"plan": CUBIC_PLAN, "obstacles": [FAR_DISC]}
PLAN_CASES = _cases(PROBLEM)
ROLLOUT_CASES = _cases(ROLLOUT)
#: (endpoint, valid request, the library's reader, a bad number's path, the bad number)
BAD = [("/v1/plans", PLAN_BASE, Problem.from_dict, *case) for case in PLAN_CASES] + [
    ("/v1/rollouts", ROLLOUT_BASE, RolloutRequest.from_dict, *case) for case in ROLLOUT_CASES
]


def _case_id(case: tuple[Any, ...]) -> str:
    endpoint, _, _, path, value = case
    return endpoint.rsplit("/", 1)[-1] + ":" + ".".join(map(str, path)) + f"={value:g}"


@pytest.mark.parametrize("endpoint,base,library,path,value", BAD, ids=[_case_id(c) for c in BAD])
def test_the_library_refuses_the_bad_numbers_the_service_refuses(
    service, endpoint, base, library, path, value
):
    data = _with(base, path, value)
    field = ".".join(map(str, path))
    response = service.post(endpoint, json=data)
    assert response.status_code == 422, response.text
    assert field in {e["field"] for e in response.json()["errors"]}
    with pytest.raises(InvalidProblem) as caught:
        library(data)
    assert field in {e.field for e in caught.value.errors}


def test_the_cases_cover_every_number():
    assert {path for path, _ in PLAN_CASES} >= {("start", "x"), ("obstacles", 0, "radius")}
    assert len({path for path, _ in PLAN_CASES}) == len(list(_numbers(PROBLEM)))
    assert len({path for path, _ in ROLLOUT_CASES}) == len(list(_numbers(ROLLOUT)))


def test_the_base_requests_are_valid(service):
    assert service.post("/v1/plans", json=PLAN_BASE).status_code == 200
    assert service.post("/v1/rollouts", json=ROLLOUT_BASE).status_code == 200
    Problem.from_dict(PLAN_BASE)
    RolloutRequest.from_dict(ROLLOUT_BASE)


# --- validated once ------------------------------------------------------------------------


def _refuse(*args: Any, **kwargs: Any) -> Any:
    raise AssertionError("validated a second time")


def test_a_request_is_validated_once(service, monkeypatch):
    # pydantic checked the numbers: the router neither parses the body again nor re-reads the
    # numbers against the table; the worker gets the dataclass (see test_worker).
    monkeypatch.setattr(planner.problem.Problem, "from_dict", classmethod(_refuse))
    monkeypatch.setattr(planner.tracking.RolloutRequest, "from_dict", classmethod(_refuse))
    monkeypatch.setattr(planner.schema, "read", _refuse)
    plan = service.post("/v1/plans", json={**SEED, "method": "cubic", "final_time": 1.0})
    assert plan.status_code == 200, plan.text
    rollout = service.post("/v1/rollouts", json={"plan": plan.json()})
    assert rollout.status_code == 200, rollout.text
    # What a schema cannot say is still checked, once, by the library.
    inside = service.post("/v1/plans", json={**SEED, "obstacles": [{"x": 0, "y": 0, "radius": 1}]})
    assert inside.status_code == 422 and inside.json()["errors"][0]["field"] == "start"


def test_direct_construction_refuses_bad_numbers_by_the_same_table():
    start, goal = planner.Pose(0.0, 0.0), planner.Pose(5.0, 5.0)
    with pytest.raises(InvalidProblem) as caught:
        Problem(start=start, goal=goal, obstacles=(planner.Disc(9.0, 9.0, 0.0),), samples=1)
    assert {e.field for e in caught.value.errors} == {"obstacles.0.radius", "samples"}
    with pytest.raises(InvalidProblem) as caught:
        Problem(start=planner.Pose(0.0, 0.0, v=True), goal=goal)
    assert caught.value.field == "start.v"


# --- numbers are strict ---------------------------------------------------------------------

#: Every number of both requests, with a JSON bool and a numeric string in its place.
NOT_NUMBERS = [
    (endpoint, base, library, path, value)
    for endpoint, base, library, table in (
        ("/v1/plans", PLAN_BASE, Problem.from_dict, PROBLEM),
        ("/v1/rollouts", ROLLOUT_BASE, RolloutRequest.from_dict, ROLLOUT),
    )
    for path, _ in _numbers(table)
    for value in (True, False, "1.5", "2")
]


@pytest.mark.parametrize(
    "endpoint,base,library,path,value",
    NOT_NUMBERS,
    ids=[f"{c[0].rsplit('/', 1)[-1]}:{'.'.join(map(str, c[3]))}={c[4]!r}" for c in NOT_NUMBERS],
)
def test_bools_and_strings_are_not_numbers(service, endpoint, base, library, path, value):
    data = _with(base, path, value)
    field = ".".join(map(str, path))
    response = service.post(endpoint, json=data)
    assert response.status_code == 422, response.text
    body = response.json()
    assert response.headers["content-type"] == "application/problem+json"
    assert body["status"] == 422 and body["title"] == "Invalid input"
    (entry,) = [e for e in body["errors"] if e["field"] == field]
    assert entry["message"] in ("Input should be a valid number", "Input should be a valid integer")
    assert field in body["detail"]
    with pytest.raises(InvalidProblem) as caught:
        library(data)
    assert field in {e.field for e in caught.value.errors}


def test_json_integers_stay_numbers_and_arrays_stay_pairs(service):
    data = {
        "start": {"x": 0, "y": 0, "theta": 0, "v": 0},
        "goal": {"x": 5, "y": 5, "theta": 0},
        "method": "cubic",
        "final_time": 3,
        "final_time_bounds": [1, 30],
        "samples": 11.0,  # an integral float is an integer, as the library reads it
        "limits": {"v_max": 100},
    }
    problem = models.Problem.model_validate_json(__import__("json").dumps(data))
    assert problem.final_time_bounds == (1.0, 30.0) and problem.samples == 11
    assert isinstance(problem.start.x, float) and isinstance(problem.final_time, float)
    response = service.post("/v1/plans", json=data)
    assert response.status_code == 200, response.text
    assert response.json()["final_time"] == 3.0
    assert len(response.json()["trajectory"]["t"]) == 11
