"""Turns in place at a rest start or goal (planner.turns), chosen by the optimal planner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.reference import multiple_shooting
from benchmarks.scenes import named_scenes
from planner import Problem, guess, plan, turns
from planner.phases import Drive, Turn
from planner.planning import _plan_drives
from planner.tracking import RolloutRequest, rollout

TURN_AROUND = named_scenes()["turn-around"]
#: The goal straight ahead, to be reached facing back: the goal heading points away from the
#: last leg, so the plan ends with a turn in place.
FACE_BACK = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": 3.0, "y": 0.5, "theta": 3.0},
}


def _without_turns(problem: Problem):  # type: ignore[no-untyped-def]
    return _plan_drives(problem, warm_start=None, cache=None, fast_paths=True, deadline_s=None)


def _dense(made, points: int = 4001):  # type: ignore[no-untyped-def]
    return made.phases.sample(np.linspace(0.0, made.final_time, points))


def test_turn_around_turns_in_place_and_costs_less() -> None:
    problem = Problem.from_dict(TURN_AROUND)
    made = plan(problem)
    first = made.phases.items[0]
    assert made.status == "optimal" and isinstance(first, Turn)
    assert made.to_dict()["flat_outputs"] is None
    assert made.cost < _without_turns(problem).cost - 0.01
    # The turn stands at the start, from the start heading to the drive's heading at rest.
    drive = made.phases.items[1]
    assert isinstance(drive, Drive) and drive.start_time == pytest.approx(first.end_time)
    assert (first.x, first.y) == (0.0, 0.0) and first.theta[0] == pytest.approx(0.0)
    turned = made.options["turns_in_place"][0]
    assert first.theta[-1] == pytest.approx(turned)
    during = first.sample(np.linspace(first.start_time, first.end_time, 101))
    assert np.all(during.v == 0.0) and np.all(during.x == 0.0)
    # Its duration is the cheapest for its angle: |a| sqrt(w_omega / w_T) at a constant rate.
    w = problem.weights
    assert first.duration == pytest.approx(abs(turned) * math.sqrt(w.omega / w.time))
    assert during.omega == pytest.approx(np.full(101, turned / first.duration))


def test_cost_adds_up_from_the_phases() -> None:
    """The plan's cost is the turn's closed-form cost plus the drive's own plan's cost."""
    problem = Problem.from_dict(TURN_AROUND)
    made = plan(problem)
    turn, drive = made.phases.items[0], made.phases.items[1]
    angle = turn.theta[-1] - turn.theta[0]
    w = problem.weights
    turn_cost = w.omega * angle**2 / turn.duration + w.time * turn.duration
    assert turn_cost == pytest.approx(2 * abs(angle) * math.sqrt(w.omega * w.time))
    sub = Problem.from_dict(
        {
            **TURN_AROUND,
            "start": {**TURN_AROUND["start"], "theta": float(turn.theta[-1])},
            "final_time_bounds": [1e-3, 60.0 - turn.duration],
        }
    )
    assert drive.duration + turn.duration == pytest.approx(made.final_time)
    # The reported objective is the whole plan's, as for one curve: within 1e-4 of its cost.
    assert made.solver.objective == pytest.approx(made.cost, rel=1e-4)
    assert made.cost == pytest.approx(turn_cost + _without_turns(sub).cost, rel=1e-6)


def test_goal_turn_ends_the_plan_facing_the_goal_heading() -> None:
    problem = Problem.from_dict(FACE_BACK)
    made = plan(problem)
    last = made.phases.items[-1]
    assert made.status == "optimal" and isinstance(last, Turn)
    assert (last.x, last.y) == (3.0, 0.5) and last.theta[-1] == pytest.approx(3.0)
    assert last.end_time == pytest.approx(made.final_time)
    end = _dense(made)
    assert end.theta[-1] == pytest.approx(3.0) and end.v[-1] == 0.0
    assert made.cost < _without_turns(problem).cost


def test_rate_limited_turn_meets_the_limit_everywhere() -> None:
    problem = Problem.from_dict({**TURN_AROUND, "limits": {"omega_max": 1.0}})
    made = plan(problem)
    turn = made.phases.items[0]
    assert made.status == "optimal" and isinstance(turn, Turn)
    # With the rate bound tighter than sqrt(w_T / w_omega), the turn runs at the bound.
    assert turn.duration == pytest.approx(abs(turn.theta[-1] - turn.theta[0]) / 1.0)
    dense = _dense(made)
    assert np.max(np.abs(dense.omega)) <= 1.0 + 1e-9
    assert made.assessment.limit_ratios["omega_max"] <= 1.0


def test_fixed_final_time_is_kept() -> None:
    problem = Problem.from_dict({**TURN_AROUND, "final_time": 5.0})
    made = plan(problem)
    assert isinstance(made.phases.items[0], Turn)
    assert made.final_time == pytest.approx(5.0)
    assert made.phases.items[-1].end_time == pytest.approx(5.0)


def test_without_a_time_weight_the_turn_takes_its_share_of_the_longest_time() -> None:
    """w_T = 0: the plan runs to the upper final-time bound, and the price of time is the
    effort over the time, not zero (a zero price would make the turn infinitely long)."""
    problem = Problem.from_dict({**TURN_AROUND, "weights": {"omega": 0.1, "time": 0.0}})
    made = plan(problem)
    assert made.status in ("optimal", "feasible")
    assert made.final_time == pytest.approx(problem.final_time_bounds[1], rel=1e-6)
    assert made.cost <= _without_turns(problem).cost * (1 + 1e-9)


@pytest.mark.parametrize("scene", ["seed", "5 discs", "10 discs", "moving start"])
def test_no_turn_where_the_heading_points_along_the_route(scene: str) -> None:
    problem = Problem.from_dict(named_scenes()[scene])
    assert turns.turn_angles(problem, next(guess.graph_routes(problem))) == (0.0, 0.0)
    made = plan(problem)
    assert made.phases.single_curve is not None and "turns_in_place" not in made.options


def test_moving_end_never_turns_in_place() -> None:
    moving = {**TURN_AROUND, "start": {**TURN_AROUND["start"], "v": 0.5}}
    assert turns.turn_angles(Problem.from_dict(moving), None)[0] == 0.0
    assert turns.turn_angles(Problem.from_dict(TURN_AROUND), None)[0] == pytest.approx(
        math.atan2(1.5, -2.0)
    )


def test_rollout_tracks_the_turn_and_the_drive() -> None:
    made = plan(Problem.from_dict(TURN_AROUND))
    run = rollout(RolloutRequest.from_dict({"plan": made.to_dict()}))
    assert run.metrics["final_position_error"] < 1e-3
    assert run.metrics["max_position_error"] < 1e-2


@pytest.mark.slow
@pytest.mark.parametrize("limits", [{}, {"omega_max": 1.0}])
def test_turn_around_within_one_percent_of_the_reference(limits: dict) -> None:
    """The dense multiple-shooting solve of the same continuous problem, which turns in
    place wherever that pays, costs at most 1% less."""
    problem = Problem.from_dict({**TURN_AROUND, "limits": limits})
    made = plan(problem)
    reference = multiple_shooting(problem, made)
    assert reference.cost <= made.cost * (1 + 1e-6)
    assert made.cost <= 1.01 * reference.cost
