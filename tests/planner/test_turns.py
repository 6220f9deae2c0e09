"""Turns in place at a rest start or goal (planner.turns), chosen by the optimal planner."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from benchmarks.reference import multiple_shooting
from benchmarks.scenes import named_scenes
from planner import Problem, guess, plan, turns
from planner.flat import UnicycleTrajectory
from planner.phases import Drive, Turn
from planner.planning import _plan_drives
from planner.result import Plan
from planner.tracking import RolloutRequest, rollout
from tests.planner.test_fallback import ring_of_discs

TURN_AROUND = named_scenes()["turn-around"]
#: The goal straight ahead, to be reached facing back: the goal heading points away from the
#: last leg, so the plan ends with a turn in place.
FACE_BACK = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": 3.0, "y": 0.5, "theta": 3.0},
}


def _without_turns(problem: Problem) -> Plan:
    return _plan_drives(problem, warm_start=None, cache=None, fast_paths=True, deadline_s=None)


def _dense(made: Plan, points: int = 4001) -> UnicycleTrajectory:
    return made.phases.sample(np.linspace(0.0, made.final_time, points))


def _clearance(problem: Problem, traj: UnicycleTrajectory) -> float:
    """Least distance from the path to any inflated disc on the grid, m."""
    return min(
        (
            float(np.min(np.hypot(traj.x - d.x, traj.y - d.y)) - d.radius - problem.robot_radius)
            for d in problem.obstacles
        ),
        default=math.inf,
    )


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
    assert made.status in ("optimal", "feasible") and isinstance(last, Turn)
    assert (last.x, last.y) == (3.0, 0.5) and last.theta[-1] == pytest.approx(3.0)
    assert last.end_time == pytest.approx(made.final_time)
    end = _dense(made)
    assert end.theta[-1] == pytest.approx(3.0) and end.v[-1] == 0.0
    assert made.cost < _without_turns(problem).cost


@pytest.mark.slow
def test_rate_limited_turn_meets_the_limit_everywhere() -> None:
    problem = Problem.from_dict({**TURN_AROUND, "limits": {"omega_max": 1.0}})
    made = plan(problem)
    turn = made.phases.items[0]
    # Safe; optimal only where the angle's search settled inside its interval.
    assert made.status in ("optimal", "feasible") and isinstance(turn, Turn)
    # With the rate bound tighter than sqrt(w_T / w_omega), the turn runs at the bound.
    assert turn.duration == pytest.approx(abs(turn.theta[-1] - turn.theta[0]) / 1.0)
    dense = _dense(made)
    assert np.max(np.abs(dense.omega)) <= 1.0 + 1e-9
    assert made.assessment.limit_ratios["omega_max"] <= 1.0


@pytest.mark.slow
def test_rate_limited_turn_around_settles_on_a_stationary_angle() -> None:
    """Under the turn-rate limit the bracket's far end (the turn onto the leg) is steep, and
    the search approaches the best angle from one side: it must still settle, on an angle
    that is stationary. Drives planned on their own a tenth of a radian either side of it
    cost no less than the plan, beyond the saving a turn must make; the plan without turns
    costs more."""
    problem = Problem.from_dict({**TURN_AROUND, "limits": {"omega_max": 1.0}})
    made = plan(problem)
    assert made.status == "optimal"
    angle = made.options["turns_in_place"][0]
    for step in (-0.1, 0.1):
        turned = angle + step
        sub = turns._drive_problem(problem, turned, 0.0, abs(turned) / 1.0)
        drive = _without_turns(sub)
        assert drive.status == "optimal"
        # The turn at the rate limit costs w_omega turned^2 / d + w_T d with d = |turned|.
        neighbour = drive.cost + (0.1 + 1.0) * abs(turned)
        assert neighbour >= made.cost * (1.0 - turns.MIN_SAVING)
    assert _without_turns(problem).cost > made.cost


def test_a_drive_not_optimal_cold_is_planned_again_warm_and_the_better_kept() -> None:
    """Without a turn-rate limit each turned drive is planned from its own guesses first;
    where that plan is not optimal (here made so for every drive after the first), it is
    planned again from the nearest optimal drive, and the better of the two is the one
    searched on."""
    problem = Problem.from_dict(TURN_AROUND)
    calls: list[tuple[tuple[float, float], bool]] = []

    def planner(sub: Problem, warm: Plan | None, deadline: float | None) -> Plan:
        made = _plan_drives(sub, warm_start=warm, cache=None, fast_paths=True, deadline_s=None)
        if calls and warm is None:  # a cold drive that came out merely feasible
            made = copy.copy(made)
            made.status = "feasible"
        calls.append(((sub.start.theta, sub.goal.theta), warm is not None))
        return made

    made = turns.with_turns(problem, planner, _without_turns(problem), None)
    drives = list(dict.fromkeys(headings for headings, _ in calls))
    assert len(drives) >= 4
    # The first drive once, cold; every other cold, then warm.
    assert calls == [(drives[0], False)] + [(d, w) for d in drives[1:] for w in (False, True)]
    # The warm plans were kept: the search settled as it does unhindered, optimal.
    assert made.status == "optimal"
    assert made.cost == pytest.approx(
        turns.with_turns(
            problem, lambda sub, warm, deadline: _without_turns(sub), _without_turns(problem), None
        ).cost,
        rel=1e-3,
    )


def test_where_no_drive_is_an_nlp_optimum_each_end_tries_only_the_turn_onto_its_leg() -> None:
    """A goal 2 m behind a start at rest, with the same heading: both ends turn. With every
    drive (and the plan without turns) made merely feasible, each end's search plans the
    drive that turns onto the leg and stops there: two drives, not six."""
    problem = Problem.from_dict(
        {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": -2.0, "y": 0.3}}
    )
    start_turn, goal_turn = turns.turn_angles(problem, None)
    assert abs(start_turn) > turns.TURN_FROM and abs(goal_turn) > turns.TURN_FROM
    calls: list[tuple[float, float]] = []

    def planner(sub: Problem, warm: Plan | None, deadline: float | None) -> Plan:
        assert warm is None  # no optimal drive to start from
        calls.append((sub.start.theta, sub.goal.theta))
        made = copy.copy(_without_turns(sub))
        made.status = "feasible"
        return made

    base = copy.copy(_without_turns(problem))
    base.status = "feasible"
    turns.with_turns(problem, planner, base, None)
    np.testing.assert_allclose(calls, [(start_turn, 0.0), (0.0, -goal_turn)], atol=1e-12)


@pytest.mark.slow
def test_under_a_turn_rate_limit_a_drive_whose_warm_plan_fails_is_planned_cold() -> None:
    """Under omega_max, with every warm plan made merely feasible: each is followed by the
    drive from its own guesses, and no drive is left from a neighbour alone."""
    problem = Problem.from_dict({**TURN_AROUND, "limits": {"omega_max": 1.0}})
    calls: list[tuple[tuple[float, float], bool]] = []

    def planner(sub: Problem, warm: Plan | None, deadline: float | None) -> Plan:
        made = _plan_drives(sub, warm_start=warm, cache=None, fast_paths=True, deadline_s=None)
        calls.append(((sub.start.theta, sub.goal.theta), warm is not None))
        if warm is not None:
            made = copy.copy(made)
            made.status = "feasible"
        return made

    base = _without_turns(problem)
    made = turns.with_turns(problem, planner, base, None)
    warm = [i for i, (_, from_neighbour) in enumerate(calls) if from_neighbour]
    # How many depends on which drives converge: the rate-limited search moves with 1e-8
    # changes of a drive (docs/tuning.md), and here a cold drive that is merely feasible
    # can end it after the first.
    assert warm
    for i in warm:  # first for its headings, then from its own guesses
        assert calls[i][0] not in [c[0] for c in calls[:i]]
        assert calls[i + 1] == (calls[i][0], False)
    # No last plan from the own guesses: each cold plan is a drive's first or follows its warm.
    for i, (headings, from_neighbour) in enumerate(calls):
        if not from_neighbour and headings in [c[0] for c in calls[:i]]:
            assert calls[i - 1] == (headings, True)
    assert made.status in ("optimal", "feasible") and made.cost < base.cost


def test_the_drive_from_its_own_guesses_replaces_a_dearer_one_only() -> None:
    """:meth:`_Search.from_own_guesses` keeps the cheaper of the drive it plans and the
    one kept at those turns, and clears the turns from ``warm_only`` either way."""
    problem = Problem.from_dict(TURN_AROUND)
    sub = turns._drive_problem(problem, 1.0, 0.0, 1.0)
    assert sub is not None
    cheap = _without_turns(sub)
    dear = _without_turns(replace(sub, final_time=1.5 * cheap.final_time))
    assert cheap.status == dear.status == "optimal" and cheap.cost < dear.cost
    for kept, planned, expected in ((dear, cheap, cheap), (cheap, dear, cheap)):
        search = turns._Search(problem, lambda s, w, d, p=planned: p, 0.0, None, None, cheap, 1.0)
        search.drives[(1.0, 0.0)] = kept
        search.warm_only.add((1.0, 0.0))
        assert search.from_own_guesses(sub, (1.0, 0.0)) is planned
        assert search.drives[(1.0, 0.0)] is expected and not search.warm_only


@pytest.mark.slow
def test_under_a_turn_rate_limit_drives_start_from_their_neighbour() -> None:
    """Under omega_max a drive within WARM_REACH of an optimal one is planned first from
    the nearest, from its own guesses only where that is not optimal; the drive kept, where
    it came from a neighbour alone, is planned from its own guesses last."""
    problem = Problem.from_dict({**TURN_AROUND, "limits": {"omega_max": 1.0}})
    calls: list[tuple[tuple[float, float], bool, str]] = []

    def planner(sub: Problem, warm: Plan | None, deadline: float | None) -> Plan:
        made = _plan_drives(sub, warm_start=warm, cache=None, fast_paths=True, deadline_s=None)
        calls.append(((sub.start.theta, sub.goal.theta), warm is not None, made.status))
        return made

    made = turns.with_turns(problem, planner, _without_turns(problem), None)
    assert made.status == "optimal" and isinstance(made.phases.items[0], Turn)
    kept = made.options["turns_in_place"]
    headings = (problem.start.theta + kept[0], problem.goal.theta - kept[1])
    *search, last = calls
    optimal: list[tuple[float, float]] = []  # headings, whose steps are the turns' steps
    far = 0  # first plans cold although an optimal drive was known, out of reach
    for index, (at, warm, status) in enumerate(search):
        earlier = [c for c in search[:index] if c[0] == at]
        reach = min((abs(at[0] - o[0]) + abs(at[1] - o[1]) for o in optimal), default=math.inf)
        if not earlier:  # a drive's first plan: from a neighbour where one is near enough
            assert warm == (reach <= turns.WARM_REACH)
        else:  # its second, from the other start, only where the first was not optimal
            assert len(earlier) == 1 and earlier[0][2] != "optimal" and warm != earlier[0][1]
        far += not earlier and math.isfinite(reach) and reach > turns.WARM_REACH
        if status == "optimal":
            optimal.append(at)
    assert sum(warm for _, warm, _ in search) >= 3 and far >= 1
    # The plan kept came from a neighbour alone: its own guesses were tried last.
    assert last[0] == pytest.approx(headings) and not last[1]
    assert [c for c in search if c[0] == last[0]] == [(last[0], True, "optimal")]
    assert made.cost < _without_turns(problem).cost


@pytest.mark.parametrize("final_time", [3.0, 5.0])
def test_fixed_final_time_is_kept(final_time: float) -> None:
    problem = Problem.from_dict({**TURN_AROUND, "final_time": final_time})
    made = plan(problem)
    assert made.status in ("optimal", "feasible") and isinstance(made.phases.items[0], Turn)
    assert made.final_time == pytest.approx(final_time)
    assert made.phases.items[-1].end_time == pytest.approx(final_time)
    end = _dense(made)
    assert (end.x[-1], end.y[-1]) == pytest.approx((-2.0, 1.5), abs=1e-9)
    assert made.cost < _without_turns(problem).cost


@pytest.mark.slow
def test_without_a_time_weight_the_turn_takes_its_share_of_the_longest_time() -> None:
    """w_T = 0: the plan runs to the upper final-time bound, and the price of time is the
    effort over the time, not zero (a zero price would make the turn infinitely long)."""
    problem = Problem.from_dict({**TURN_AROUND, "weights": {"omega": 0.1, "time": 0.0}})
    made = plan(problem)
    base = _without_turns(problem)
    turn = made.phases.items[0]
    assert made.status in ("optimal", "feasible") and isinstance(turn, Turn)
    assert made.final_time == pytest.approx(problem.final_time_bounds[1], rel=1e-6)
    # Its duration balances w_omega angle^2 / d^2 against the price E / T of the plan
    # without turns.
    price = base.cost_effort / base.final_time
    angle = turn.theta[-1] - turn.theta[0]
    assert turn.duration == pytest.approx(abs(angle) * math.sqrt(0.1 / price), rel=1e-9)


@pytest.mark.parametrize("scene", ["seed", "5 discs", "10 discs", "moving start"])
def test_no_turn_where_the_heading_points_along_the_route(scene: str) -> None:
    problem = Problem.from_dict(named_scenes()[scene])
    assert turns.turn_angles(problem, next(guess.graph_routes(problem))) == (0.0, 0.0)
    made = plan(problem)
    assert made.phases.single_curve is not None and "turns_in_place" not in made.options


@pytest.mark.parametrize(
    ("distance", "omega_weight", "threshold"),
    [
        (3.0, 0.1, math.pi / 2),
        (0.3, 0.1, math.pi / 2),
        (0.1, 0.1, 2.0 * math.sqrt(1.2) * 0.1 / math.sqrt(0.1)),
        (0.01, 0.1, 2.0 * math.sqrt(1.2) * 0.01 / math.sqrt(0.1)),
        (0.01, 1.0, 2.0 * math.sqrt(1.2) * 0.01),
        (0.01, 0.0, math.pi / 2),
    ],
)
def test_a_short_trip_tries_turns_from_a_smaller_angle(
    distance: float, omega_weight: float, threshold: float
) -> None:
    """A turn in place costs 2 sqrt(w_omega w_T) |angle|, the curve's turn over D about
    w_omega angle^2 sqrt(w_T) / (D sqrt(1.2)): below about 0.23 m turns are tried from
    2 sqrt(1.2) D / sqrt(w_omega) rad on."""
    problem = Problem.from_dict(
        {
            "start": {"x": 0.0, "y": 0.0},
            "goal": {"x": distance, "y": 0.0},
            "weights": {"omega": omega_weight, "time": 1.0},
        }
    )
    assert turns.turn_threshold(problem) == pytest.approx(threshold, rel=1e-12)


@pytest.mark.slow
def test_a_1_cm_hop_90_degrees_off_its_heading_turns_in_place(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Found by fuzzing: a goal 1 cm away, 90 degrees off the start's heading (and facing
    back). With turns tried only beyond 90 degrees the plan was one curve, 1.7 times the
    cost of turning in place first."""
    data = {
        "start": {"x": -0.6960567275252219, "y": -0.2667962055983022, "theta": -0.5311407112361728},
        "goal": {"x": -0.7011218997832802, "y": -0.27541850401555706, "theta": 1.0396556155587238},
    }
    made = plan(Problem.from_dict(data))
    assert made.status == "optimal" and made.violations == ()
    assert made.phases.items[0].kind == "turn"
    traj = _dense(made)
    assert (traj.x[-1], traj.y[-1]) == pytest.approx((data["goal"]["x"], data["goal"]["y"]))
    assert abs(math.remainder(traj.theta[-1] - data["goal"]["theta"], 2 * math.pi)) < 1e-9
    monkeypatch.setattr(turns, "turn_threshold", lambda problem: turns.TURN_FROM)
    curve = plan(Problem.from_dict(data))
    assert curve.phases.single_curve is not None and made.cost < 0.7 * curve.cost


@pytest.mark.slow
def test_moving_end_never_turns_in_place() -> None:
    moving = {**TURN_AROUND, "start": {**TURN_AROUND["start"], "v": 0.5}}
    assert turns.turn_angles(Problem.from_dict(moving), None)[0] == 0.0
    assert all(isinstance(p, Drive) for p in plan(Problem.from_dict(moving)).phases.items)
    assert turns.turn_angles(Problem.from_dict(TURN_AROUND), None)[0] == pytest.approx(
        math.atan2(1.5, -2.0)
    )


@pytest.mark.slow
def test_turns_at_both_ends_are_safe_but_not_claimed_optimal() -> None:
    """Each end's angle is searched with the other's held: a plan that turns at both ends
    is not proven jointly optimal, so it is feasible."""
    problem = Problem.from_dict(
        {"start": {"x": 0, "y": 0, "theta": 3.0}, "goal": {"x": 3, "y": 0, "theta": 3.0}}
    )
    made = plan(problem)
    kinds = [p.kind for p in made.phases.items]
    assert kinds[0] == kinds[-1] == "turn" and made.status == "feasible"
    end = _dense(made)
    assert end.theta[0] == pytest.approx(3.0) and end.theta[-1] == pytest.approx(3.0)
    assert made.cost < _without_turns(problem).cost


@pytest.mark.slow
def test_a_goal_just_ahead_facing_back_is_a_short_drive_and_a_turn() -> None:
    """The goal 1 cm ahead, to be reached facing back: one drive loops round; the plan
    drives the centimetre and turns in place (its drive planned cold), within
    0.5% of that path's least cost (``2 |dtheta| sqrt(w_omega w_T)`` for the turn and
    ``2 L sqrt(w_T)`` for the straight centimetre, as in
    :func:`benchmarks.ompl_peer.cost_lower_bound`)."""
    problem = Problem.from_dict(
        {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 0.01, "y": 0, "theta": 3.0}}
    )
    made = plan(problem)
    assert isinstance(made.phases.items[-1], Turn)
    assert made.cost < 0.9 * _without_turns(problem).cost
    w = problem.weights
    bound = 2 * 3.0 * math.sqrt(w.omega * w.time) + 2 * 0.01 * math.sqrt(w.time)
    assert made.cost == pytest.approx(bound, rel=5e-3)


def test_a_deadline_cuts_the_search_and_says_so() -> None:
    """With the caller's deadline gone, no drive is planned: the plan without turns comes
    back as it was, with status timeout."""
    problem = Problem.from_dict(TURN_AROUND)
    base = _without_turns(problem)
    calls: list[Problem] = []

    def planner(sub: Problem, warm: Plan | None, deadline: float | None) -> Plan:
        calls.append(sub)
        return _without_turns(sub)

    cut = turns.with_turns(problem, planner, base, None, deadline_s=0.0)
    assert calls == [] and cut is base and cut.status == "timeout"
    bounded = Problem.from_dict({**TURN_AROUND, "options": {"max_wall_time": 1e-9}})
    assert turns.with_turns(bounded, planner, _without_turns(bounded), None).status == "timeout"
    assert calls == []


@pytest.mark.slow
def test_no_search_where_no_route_is_proven() -> None:
    """The start walled in by a closed ring of discs, facing away from the goal: the plan is
    proven infeasible (no_route), and no turn is searched."""
    walled = {
        "start": {"x": 0, "y": 0, "theta": math.pi},
        "goal": {"x": 6, "y": 0},
        "obstacles": ring_of_discs(-0.2),
        "robot_radius": 0.1,
    }
    one = plan(Problem.from_dict({**walled, "options": {"turns": "none"}}))
    made = plan(Problem.from_dict(walled))
    assert made.infeasible_reason is not None and made.infeasible_reason.proven
    assert made.status == "infeasible" and made.solver.solves == one.solver.solves


@pytest.mark.parametrize(
    "extra,duration",
    [
        ({}, 2.5 * math.sqrt(0.1)),  # |angle| sqrt(w_omega / w_T)
        ({"limits": {"omega_max": 0.5}}, 2.5 / 0.5),  # at the rate limit
        ({"final_time": 3.0}, 3.0),
        ({"weights": {"omega": 0.1, "time": 0.0}}, 60.0),  # the upper final-time bound
    ],
)
def test_a_goal_at_the_start_is_one_turn_in_place(extra: dict, duration: float) -> None:
    """Same position, another heading: one turn at a constant rate, the shorter way round,
    whose cost is w_omega angle^2 / d + w_T d; the optimum (Cauchy-Schwarz)."""
    problem = Problem.from_dict(
        {
            "start": {"x": 1.0, "y": 2.0, "theta": 0.5},
            "goal": {"x": 1.0, "y": 2.0, "theta": 3.0},
            **extra,
        }
    )
    made = plan(problem)
    (turn,) = made.phases.items
    assert made.status == "optimal" and isinstance(turn, Turn)
    assert made.to_dict()["flat_outputs"] is None
    assert turn.duration == pytest.approx(duration)
    w = problem.weights
    assert made.cost == pytest.approx(w.omega * 2.5**2 / duration + w.time * duration)
    dense = _dense(made)
    assert np.all(dense.v == 0.0) and np.all(dense.x == 1.0) and np.all(dense.y == 2.0)
    assert dense.theta[-1] == pytest.approx(3.0)
    run = rollout(RolloutRequest.from_dict({"plan": made.to_dict()}))
    assert run.metrics["final_position_error"] < 1e-6


def test_a_turn_the_long_way_is_never_taken() -> None:
    """From 3 rad to -3 rad is 0.28 rad the short way (through pi), not 6 rad."""
    problem = Problem.from_dict(
        {"start": {"x": 0, "y": 0, "theta": 3.0}, "goal": {"x": 0, "y": 0, "theta": -3.0}}
    )
    (turn,) = plan(problem).phases.items
    assert turn.theta[-1] - turn.theta[0] == pytest.approx(2 * math.pi - 6.0)


@pytest.mark.parametrize(
    ("limits", "timing", "least"),
    [
        ({"omega_max": 0.1}, {"final_time": 1.0}, 20.0),  # 2 rad at 0.1 rad/s
        ({"omega_max": 0.1}, {"final_time_bounds": [0.1, 10.0]}, 20.0),
        ({"wheel_speed_max": 0.1, "track_width": 0.5}, {"final_time": 4.0}, 5.0),  # 0.4 rad/s
    ],
)
def test_a_turn_in_place_too_slow_for_the_final_time_says_why(
    limits: dict, timing: dict, least: float
) -> None:
    """No plan turns the heading by 2 rad faster than the turn-rate bound allows (the
    wheels allow 2 w_max / b): ``infeasible`` with a proven ``route_time`` reason."""
    data = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 0, "y": 0, "theta": 2}}
    made = plan(Problem.from_dict({**data, "limits": limits, **timing}))
    assert made.status == "infeasible" and made.violations
    reason = made.infeasible_reason
    assert (reason.code, reason.proven) == ("route_time", True)
    assert f"at least {least:g} s" in reason.message
    allowed = timing.get("final_time", timing.get("final_time_bounds", [0, 0])[1])
    assert f"more than the {allowed:g} s" in reason.message
    fits = plan(Problem.from_dict({**data, "limits": limits, "final_time": 1.01 * least}))
    assert fits.status == "optimal" and fits.infeasible_reason is None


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
