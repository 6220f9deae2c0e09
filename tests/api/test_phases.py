"""Plans as phases over HTTP: every plan carries them, a route plan is nothing else, and a
rollout reads them, refusing broken ones with a 422 that names the phase and field."""

from __future__ import annotations

import copy
import itertools

import pytest

from api.models import Plan
from tests.api.conftest import DISC, SEED
from tests.planner.test_fallback import RINGED


@pytest.fixture(scope="module")
def route_plan(service) -> dict:
    response = service.post("/v1/plans", json=RINGED)
    assert response.status_code == 200
    return response.json()


def test_a_plan_of_one_piece_has_it_as_its_one_phase(service):
    body = service.post("/v1/plans", json={**SEED, "obstacles": [DISC]}).json()
    Plan.model_validate(body)
    (phase,) = body["phases"]
    flat = body["flat_outputs"]
    assert phase == {
        "kind": "drive",
        "start_time": 0.0,
        "end_time": body["final_time"],
        "basis": flat["basis"],
        "x": flat["x"],
        "y": flat["y"],
    }


def test_a_turn_around_turns_in_place_first(service):
    """The start heading points away from the goal: the plan turns at rest, then drives;
    with ``options.turns`` ``none`` it is one drive."""
    turn_around = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": -2, "y": 1.5, "theta": 3}}
    body = service.post("/v1/plans", json=turn_around).json()
    Plan.model_validate(body)
    assert body["status"] == "optimal" and body["flat_outputs"] is None
    turn, drive = body["phases"]
    assert turn["kind"] == "turn" and (turn["x"], turn["y"], turn["start_time"]) == (0, 0, 0)
    assert drive["kind"] == "drive" and drive["start_time"] == turn["end_time"]
    assert drive["end_time"] == pytest.approx(body["final_time"])
    one = service.post("/v1/plans", json={**turn_around, "options": {"turns": "none"}}).json()
    assert [p["kind"] for p in one["phases"]] == ["drive"] and one["flat_outputs"] is not None
    assert body["cost"]["total"] < one["cost"]["total"]


@pytest.mark.slow  # two plans of pieces' solver builds
def test_a_plan_that_rides_v_max_is_six_drive_pieces_unless_asked_for_one_curve(service):
    """Under a speed limit that binds, the plan is six drive phases joined end to end, no
    flat outputs, and cheaper than with ``options.ride_limits`` ``none``, which keeps one
    curve; both hold the limit by their certified margins."""
    limited = {**SEED, "obstacles": [DISC], "limits": {"v_max": 0.8}}
    body = service.post("/v1/plans", json=limited).json()
    Plan.model_validate(body)
    assert body["status"] == "optimal" and body["flat_outputs"] is None
    drives = body["phases"]
    assert [p["kind"] for p in drives] == ["drive"] * 6
    for before, after in itertools.pairwise(drives):
        assert after["start_time"] == before["end_time"]
    assert drives[-1]["end_time"] == pytest.approx(body["final_time"], rel=1e-12)
    one = service.post("/v1/plans", json={**limited, "options": {"ride_limits": "none"}}).json()
    assert one["status"] == "optimal" and one["flat_outputs"] is not None
    assert [p["kind"] for p in one["phases"]] == ["drive"]
    assert body["cost"]["total"] < one["cost"]["total"]
    for made in (body, one):
        margin = made["limit_margins"]["v_max"]
        assert margin["bound"] == 0.8 and margin["margin"] >= -0.8e-6


def test_a_route_plan_is_its_phases(route_plan):
    Plan.model_validate(route_plan)
    assert route_plan["status"] == "feasible"
    assert route_plan["flat_outputs"] is None
    phases = route_plan["phases"]
    assert phases[0]["start_time"] == 0.0
    assert phases[-1]["end_time"] == pytest.approx(route_plan["final_time"], rel=1e-12)
    for before, after in itertools.pairwise(phases):
        assert after["start_time"] == pytest.approx(before["end_time"], rel=1e-12)
    assert {p["kind"] for p in phases} == {"drive", "turn"}


def test_a_rollout_tracks_a_route_plan(service, route_plan):
    response = service.post(
        "/v1/rollouts",
        json={"plan": route_plan, "initial_error": {"x": 0.05, "y": 0.0, "theta": 0.0}},
    )
    assert response.status_code == 200
    metrics = response.json()["metrics"]
    assert metrics["final_position_error"] < 1e-3


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda p: p["phases"][1]["x"].__setitem__(0, 3.0), "plan.phases.1"),
        (
            lambda p: p["phases"][2].update(start_time=p["phases"][2]["start_time"] - 0.01),
            "plan.phases.2.start_time",
        ),
        (lambda p: p.update(phases=[]), "plan.phases"),
        (lambda p: p.pop("phases"), "plan.flat_outputs"),
    ],
)
def test_broken_phases_get_a_422_naming_the_field(service, route_plan, edit, field):
    plan = copy.deepcopy(route_plan)
    edit(plan)
    response = service.post("/v1/rollouts", json={"plan": plan})
    assert response.status_code == 422
    body = response.json()
    assert body["status"] == 422
    assert [e["field"] for e in body["errors"]] == [field]
