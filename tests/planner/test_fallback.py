"""Where the NLP finds no safe plan for ends at rest, the planner still returns one that meets
every constraint: the best curve slowed to its limits, or the route driven straight with
turns in place. Checked on dense grids, independently of the planner's own assessment."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planner import Plan, Problem, RolloutRequest, fallback, plan, planning, rollout, windows
from planner.fallback import ALONG_ROUTE, SLOWED
from planner.phases import Phases
from planner.polyline import RAMP_ACCEL, RAMP_PEAK_ACCEL, polyline_phases
from planner.result import assess, assess_phases

ROOT = Path(__file__).resolve().parents[2]
#: A 20 m corridor whose discs the single-curve NLP does not get past with the defaults
#: (issue 13); pieces get past them (tests/planner/test_pieces.py).
CLUTTERED = {
    "start": {"x": 0, "y": 5, "theta": 0},
    "goal": {"x": 20, "y": 5, "theta": 0},
    "obstacles": [
        {"x": 7.666, "y": 4.579, "radius": 0.673},
        {"x": 8.804, "y": 4.459, "radius": 0.534},
        {"x": 17.34, "y": 5.284, "radius": 0.811},
        {"x": 4.612, "y": 4.81, "radius": 0.64},
        {"x": 8.471, "y": 5.54, "radius": 0.836},
    ],
    "robot_radius": 0.1,
    "options": {"max_attempts": 1},
}


def ring_of_discs(
    gap: float, count: int = 14, ring: float = 3.0, radius: float = 0.7, robot: float = 0.1
) -> list[dict]:
    """Discs round the origin, neighbours overlapping, but the first and the last, whose
    inflated discs are ``gap`` m apart (negative: they overlap too)."""
    inflated = radius + robot
    opening = 2.0 * math.asin((2.0 * inflated + gap) / (2.0 * ring))
    angles = 0.5 * opening + np.linspace(0.0, 2.0 * math.pi - opening, count)
    return [{"x": ring * math.cos(a), "y": ring * math.sin(a), "radius": radius} for a in angles]


#: A ring of overlapping discs round the start whose one opening is 1 mm wide: far narrower
#: than the NLP's disc margins (1-3 cm), so only the route fallback gets out.
RINGED = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": 6.0, "y": 0.5, "theta": 1.0},
    "obstacles": ring_of_discs(1e-3),
    "robot_radius": 0.1,
    "options": {"max_attempts": 1},
}


def _dense(result, points: int = 40001):
    t = np.linspace(0.0, result.final_time, points)
    return result.phases.sample(t)


def _min_clearance(data: dict, x: np.ndarray, y: np.ndarray) -> float:
    robot = data.get("robot_radius", 0.0)
    return min(
        float(np.min(np.hypot(x - d["x"], y - d["y"]) - d["radius"] - robot))
        for d in data["obstacles"]
    )


@pytest.mark.slow
def test_a_ring_with_a_narrow_opening_gets_a_route_plan_that_is_collision_free():
    result = plan(Problem.from_dict(RINGED))
    assert result.status == "feasible"
    assert result.solver.return_status == ALONG_ROUTE
    assert result.violations == ()
    assert result.curve is None and len(result.phases.items) > 1
    s = _dense(result)
    assert _min_clearance(RINGED, s.x, s.y) >= 0.0
    assert result.assessment.certified_lower_bound >= 0.0
    assert (s.x[0], s.y[0], s.x[-1], s.y[-1]) == (0, 0, 6, 0.5)
    assert s.theta[0] == pytest.approx(0.0, abs=1e-12)
    assert s.theta[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(s.v >= 0.0)
    # The cost is the curve's: straight pieces 1.2 L^2 / T, turns w_omega a^2 / tau.
    effort = 0.0
    for phase in result.phases.items:
        if phase.kind == "drive":
            length = float(np.linalg.norm(phase.curve.points[-1] - phase.curve.points[0]))
            effort += 1.2 * length**2 / phase.duration
        else:
            effort += 0.1 * (phase.theta[-1] - phase.theta[0]) ** 2 / phase.duration
    assert result.cost_effort == pytest.approx(effort, rel=1e-6)
    assert result.cost == pytest.approx(effort + result.final_time, rel=1e-6)


def test_a_plan_that_only_breaks_limits_is_slowed_until_they_hold():
    data = json.loads((ROOT / "examples" / "problem.json").read_text())
    data["limits"] = {"v_max": 0.5, "omega_max": 1.0}
    # One solve for one curve and one for pieces after it: the limits' secant refinement
    # proves them in five (an optimal plan), and pieces in two, so the budget leaves the
    # fallback a plan that breaks them.
    result = plan(Problem.from_dict({**data, "options": {"max_attempts": 1}}))
    assert result.status == "feasible"
    assert result.solver.return_status == SLOWED
    s = _dense(result)
    assert s.v.max() <= 0.5 * (1 + 1e-6)
    assert np.abs(s.omega).max() <= 1.0 * (1 + 1e-6)
    assert _min_clearance(data, s.x, s.y) >= 0.0
    # Barely dearer than the one curve with the speed limit alone, which has one limit
    # less (not the pieces that ride it: the fallback slows one curve).
    one_curve = {"limits": {"v_max": 0.5}, "options": {"ride_limits": "none"}}
    relaxed = plan(Problem.from_dict({**data, **one_curve}))
    assert relaxed.status == "optimal"
    assert result.cost <= 1.01 * relaxed.cost


def test_pieces_give_way_to_the_slowed_curve_where_it_is_cheaper():
    """A safe plan of pieces (here the route plan stands in for one) is kept only if the
    one curve slowed to its limits costs more."""
    data = json.loads((ROOT / "examples" / "problem.json").read_text())
    free = plan(Problem.from_dict(data))
    peak = float(np.max(_dense(free).v))
    limited = Problem.from_dict({**data, "limits": {"v_max": 0.9 * peak}})
    single = replace(free, assessment=assess(limited, free.curve), status="infeasible")
    assert single.violations and {v.constraint for v in single.violations} == {"limits.v_max"}
    dear = fallback.along_route(limited, single)
    assert dear is not None and dear.status == "feasible"
    kept = planning._cheaper_slowed(limited, single, dear)
    assert kept.solver.return_status == SLOWED and kept.cost < dear.cost
    assert kept.final_time == pytest.approx(free.final_time / 0.9, rel=1e-3)
    cheap = replace(dear, cost_effort=0.0, cost_time=0.0)  # a plan of pieces that costs less
    assert planning._cheaper_slowed(limited, single, cheap) is cheap


def test_a_route_plan_over_http_rolls_out_from_its_phases():
    """The Plan JSON of a route plan has null flat outputs and its phases; a rollout reads
    the phases and the robot, started off the plan, converges onto it."""
    document = plan(Problem.from_dict(RINGED)).to_dict()
    assert document["flat_outputs"] is None
    kinds = [p["kind"] for p in document["phases"]]
    assert "turn" in kinds and "drive" in kinds
    request = RolloutRequest.from_dict(
        {
            "plan": json.loads(json.dumps(document)),
            "initial_error": {"x": 0.05, "y": -0.05, "theta": 0.1},
            "controller": {"epsilon": 0.1, "gain": 2.0},
        }
    )
    run = rollout(request)
    assert run.metrics["final_position_error"] < 1e-3
    assert run.metrics["max_position_error"] < 0.25


@pytest.mark.slow
def test_a_walled_goal_is_not_rescued_and_moving_ends_are():
    ring = [
        {"x": 5 + 1.6 * math.cos(a), "y": 5 + 1.6 * math.sin(a), "radius": 0.75}
        for a in np.linspace(0, 2 * math.pi, 10, endpoint=False)
    ]
    walled = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0},
                "goal": {"x": 5, "y": 5},
                "obstacles": ring,
                "options": {"max_attempts": 2},
            }
        )
    )
    # No route is proven: infeasible (never timeout), with the reason and the wall's discs.
    assert walled.status == "infeasible"
    assert walled.solver.return_status not in (ALONG_ROUTE, SLOWED)
    assert walled.infeasible_reason.code == "no_route"
    assert walled.infeasible_reason.obstacles == tuple(range(10))
    moving = {**CLUTTERED, "start": {**CLUTTERED["start"], "v": 0.5}}
    result = plan(Problem.from_dict(moving))
    assert result.status in ("optimal", "feasible") and result.violations == ()


def test_a_route_to_a_goal_10_um_from_a_disc_is_proven_clear():
    """The goal stands 1e-5 m from an inflated disc, so the route keeps only 2.25e-6 m from
    it where it arrives: less than the clearance proof's tolerance, yet proven clear (the
    proof refines until it decides the sign). Found by fuzzing: the plan had come back
    ``infeasible`` (``route_unproven``) though the route is collision-free."""
    data = {
        "start": {"x": 0.9922352545389668, "y": -0.5882140029815802, "theta": 0.5283},
        "goal": {"x": 6.268229720847694, "y": 1.2728004970248916, "theta": 1.2586},
        "obstacles": [
            {"x": 2.0, "y": 0.0, "radius": 0.9167699565494674},
            {"x": 6.0, "y": 0.4416861470239217, "radius": 0.6233159677368851},
            {"x": 1.7865952837074337, "y": 1.1961890614567263, "radius": 0.33456281589975867},
        ],
        "robot_radius": 0.25,
        "limits": {"omega_max": 0.2},
    }
    problem = Problem.from_dict(data)
    goal_gap = _min_clearance(data, np.array([data["goal"]["x"]]), np.array([data["goal"]["y"]]))
    assert 0.9e-5 < goal_gap < 1.1e-5
    route = fallback.find_route(problem)
    phases = polyline_phases(problem, route.polyline)
    judged = assess_phases(problem, phases)
    assert judged.violations == ()
    assert 0.0 <= judged.certified_lower_bound <= goal_gap
    t = np.linspace(0.0, phases.final_time, 200001)
    s = phases.sample(t)
    assert _min_clearance(data, s.x, s.y) >= judged.certified_lower_bound
    assert np.abs(s.omega).max() <= 0.2 * (1 + 1e-9)


#: A start moving at 1 m/s towards a disc 3.4 m ahead, and a goal reached at 0.5 m/s on the
#: way back, under every limit: the fallback for moving ends, checked without the NLP.
MOVING = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 1.0},
    "goal": {"x": -0.5, "y": 0.3, "theta": math.pi, "v": 0.5},
    "obstacles": [{"x": 4.0, "y": 0.0, "radius": 0.5}, {"x": 1.5, "y": 1.4, "radius": 0.6}],
    "robot_radius": 0.1,
    "limits": {
        "a_max": 0.5,
        "omega_max": 1.0,
        "v_max": 1.2,
        "wheel_speed_max": 1.5,
        "track_width": 0.4,
    },
}


@pytest.fixture(scope="module")
def stand_in():
    """A plan whose method, solver record and options the fallback copies."""
    return plan(Problem.from_dict({"start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 0}}))


def _check_meets_everything(data: dict, result) -> None:
    """Ends, limits, clearance and cost on a dense grid, and the joins as the wire reads them."""
    Phases.from_dicts(result.phases.to_dicts(), result.final_time)  # tiling and joins
    t = np.linspace(0.0, result.final_time, 400001)
    s = result.phases.sample(t)
    start, goal, lim = data["start"], data["goal"], data.get("limits", {})
    assert (s.x[0], s.y[0], s.v[0]) == pytest.approx((start["x"], start["y"], start["v"]))
    assert (s.x[-1], s.y[-1], s.v[-1]) == pytest.approx((goal["x"], goal["y"], goal["v"]))
    for theta, end in ((s.theta[0], start), (s.theta[-1], goal)):
        assert abs(math.remainder(theta - end["theta"], 2 * math.pi)) < 1e-9
    assert s.v.min() >= 0.0
    slack = 1 + 1e-6
    if "v_max" in lim:
        assert s.v.max() <= lim["v_max"] * slack
    if "omega_max" in lim:
        assert np.abs(s.omega).max() <= lim["omega_max"] * slack
    if "a_max" in lim:
        assert np.abs(np.diff(s.v) / np.diff(t)).max() <= lim["a_max"] * slack
    if "wheel_speed_max" in lim:
        half = 0.5 * lim["track_width"] * np.abs(s.omega)
        assert (s.v + half).max() <= lim["wheel_speed_max"] * slack
    if data.get("obstacles"):
        assert _min_clearance(data, s.x, s.y) >= 0.0
    effort = np.trapezoid(s.v**2 + 0.1 * s.omega**2, t)
    assert result.cost_effort == pytest.approx(effort, rel=1e-4)


def test_moving_ends_get_ramps_to_rest_and_the_route_between(stand_in):
    problem = Problem.from_dict(MOVING)
    result = fallback.between_ramps(problem, stand_in.solver)
    assert result is not None and result.status == "feasible" and result.violations == ()
    assert result.solver.return_status == ALONG_ROUTE
    _check_meets_everything(MOVING, result)
    first, last = result.phases.items[0], result.phases.items[-1]
    assert first.kind == "drive" and last.kind == "drive"
    # Each ramp is straight along its end's heading, as short as a_max allows: 4/3 v^2 / a.
    for ramp, speed, heading in ((first, 1.0, 0.0), (last, 0.5, math.pi)):
        chord = ramp.curve.points[-1] - ramp.curve.points[0]
        assert np.linalg.norm(chord) == pytest.approx(RAMP_PEAK_ACCEL * speed**2 / 0.5)
        assert abs(math.remainder(math.atan2(chord[1], chord[0]) - heading, 2 * math.pi)) < 1e-12
    assert result.phases.items[1].kind == "turn" and result.phases.items[-2].kind == "turn"


@pytest.mark.slow
def test_between_the_ramps_the_planner_plans_where_it_is_cheaper(stand_in):
    """Given the optimal planner, the stretch between the ramps is its plan at rest at both
    ends where that is safe and costs less than the route; 0-rad turns join it to the
    ramps, and the whole plan meets everything on a dense grid."""
    problem = Problem.from_dict(MOVING)
    route = fallback.between_ramps(problem, stand_in.solver)
    planned = fallback.between_ramps(problem, stand_in.solver, plan)
    assert route is not None and planned is not None
    assert planned.status == "feasible" and planned.violations == ()
    assert planned.options["fallback"] == "ramps"
    assert planned.solver.return_status == fallback.RAMPS_THEN_PLAN
    assert planned.cost < 0.95 * route.cost  # 16.81 against 18.74
    _check_meets_everything(MOVING, planned)
    items = planned.phases.items
    assert [p.kind for p in (items[0], items[1], items[-2], items[-1])] == [
        "drive",
        "turn",
        "turn",
        "drive",
    ]
    for join in (items[1], items[-2]):
        assert join.duration == fallback.MIN_TURN and join.theta[0] == join.theta[-1]


def test_a_moving_end_at_the_wheel_bound_brakes_then_gets_the_planners_plan(
    monkeypatch: pytest.MonkeyPatch,
):
    """A start at the wheel-speed bound: its turn rate must be zero there, which the NLP
    cannot meet, so the plan brakes straight to rest and the optimal planner plans on from
    there: 16.10 on the open exam problem, where the route with its corners cost 19.59. No
    NLP is tried on the problem with the moving start; only the stretch at rest is solved."""
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 0.8},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0, "v": 0.0},
        "limits": {"wheel_speed_max": 0.8, "track_width": 0.3},
    }
    problem = Problem.from_dict(data)
    solved = []
    solved_drives = planning._solved_drives

    def recorded(sub: Problem, *args: object, **kwargs: object) -> Plan:
        solved.append(sub.start.v)
        return solved_drives(sub, *args, **kwargs)

    monkeypatch.setattr(planning, "_solved_drives", recorded)
    result = plan(problem)
    assert result.status == "feasible" and result.options["fallback"] == "ramps"
    assert solved and solved == [0.0] * len(solved)  # the inner plans', at rest
    assert 0 < result.solver.solves <= 10  # those plans' solves, billed to this one
    _check_meets_everything(data, result)
    route = fallback.between_ramps(problem, result.solver)
    assert route is not None and route.options["fallback"] == "route"
    assert result.cost < 0.9 * route.cost


@pytest.mark.parametrize(
    ("extra", "keywords", "status", "code", "proven"),
    [
        ({"final_time_bounds": [0.1, 12.0]}, {"deadline_s": 1e-6}, "timeout", "moving_ends", False),
        (
            {"options": {"max_attempts": 1}, "final_time_bounds": [0.1, 6.0]},
            {},
            "infeasible",
            "route_time",
            True,
        ),
        (
            {"limits": {"wheel_speed_max": 0.8, "track_width": 0.3, "v_max": 0.5}},
            {},
            "infeasible",
            "end_speed",
            True,
        ),
    ],
)
def test_where_the_ramps_at_the_wheel_bound_give_no_plan_the_nlp_still_runs(
    extra: dict, keywords: dict, status: str, code: str, proven: bool
) -> None:
    """The ramps of an end at the wheel bound give no safe plan past a deadline (their route
    does not fit in 12 s, and no time is left to plan between them), within
    the time a 6 s bound leaves (7.07 m at 0.8 m/s is 8.8 s), or at all where the end is
    over v_max: the NLP still gets its first solve (it had asserted that some solve ran),
    and the plan says why."""
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 0.8},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
        "limits": {"wheel_speed_max": 0.8, "track_width": 0.3},
        **extra,
    }
    result = plan(Problem.from_dict(data), **keywords)
    assert result.status == status and result.solver.solves >= 1
    reason = result.infeasible_reason
    assert (reason.code, reason.proven) == (code, proven)


@pytest.mark.parametrize(
    ("share", "at_bound"), [(1.0, True), (1.0 - 1e-7, True), (0.999, False), (0.0, False)]
)
@pytest.mark.parametrize("end", ["start", "goal"])
def test_an_end_is_at_the_wheel_bound_within_the_certificates_tolerance(
    share: float, at_bound: bool, end: str
) -> None:
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
        "limits": {"wheel_speed_max": 0.8, "track_width": 0.3},
    }
    data[end]["v"] = 0.8 * share
    assert fallback.at_wheel_bound(Problem.from_dict(data)) is at_bound
    del data["limits"]  # without a wheel bound no end is at it
    assert fallback.at_wheel_bound(Problem.from_dict(data)) is False


def test_past_its_deadline_the_fallback_does_not_plan_between_the_ramps(
    monkeypatch: pytest.MonkeyPatch,
):
    """With no time left the stretch between the ramps is the route: the planner is not
    asked for a plan that the caller's deadline has no room for."""
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 0.8},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
        "limits": {"wheel_speed_max": 0.8, "track_width": 0.3},
        "options": {"max_wall_time": 1e-4},
    }
    plan_optimal, asked = planning.plan_optimal, []

    def counted(problem, **kwargs):
        asked.append(problem.start.v)
        return plan_optimal(problem, **kwargs)

    monkeypatch.setattr(planning, "plan_optimal", counted)
    result = planning.plan(Problem.from_dict(data))
    assert result.status == "timeout" and result.options["fallback"] == "route"
    assert result.violations == () and asked == [0.8]  # the problem's own call alone


def test_the_plan_between_the_ramps_is_billed_and_fits_the_time_left(
    monkeypatch: pytest.MonkeyPatch,
):
    """The inner plan's solves and iterations are billed to the whole plan; where the ramps and
    their 0-rad joins leave no time, no inner plan is asked for (its bounds would be
    empty)."""
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 0.8},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
        "limits": {"wheel_speed_max": 0.8, "track_width": 0.3},
    }
    plan_optimal, inner = planning.plan_optimal, []

    def recorded(problem, **kwargs):
        made = plan_optimal(problem, **kwargs)
        if problem.start.v == 0.0:
            inner.append(made.solver)
        return made

    monkeypatch.setattr(planning, "plan_optimal", recorded)
    result = planning.plan(Problem.from_dict(data))
    assert result.options["fallback"] == "ramps" and len(inner) == 1
    # The start is at the wheel bound, so the inner plan's are the plan's only solves.
    assert result.solver.solves == inner[0].solves > 0
    assert result.solver.iterations == inner[0].iterations > 0
    problem = Problem.from_dict(data)
    ramp_time = result.phases.items[0].duration
    tight = replace(problem, final_time_bounds=(0.1, ramp_time + 0.5 * fallback.MIN_TURN))
    inner.clear()
    assert fallback.between_ramps(tight, result.solver, planning.plan_optimal) is None or not inner


def test_ramps_meet_a_fixed_final_time(stand_in):
    data = {**MOVING, "final_time": 30.0}
    result = fallback.between_ramps(Problem.from_dict(data), stand_in.solver)
    assert result is not None and result.status == "feasible"
    assert result.final_time == pytest.approx(30.0, rel=1e-12)
    _check_meets_everything(data, result)


def test_without_a_max_a_ramp_stops_at_1_m_s2_or_in_half_the_room_ahead(stand_in):
    """Straight back along the heading, so the zero turns join the ramps to the route."""
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 2.0},
        "goal": {"x": -3.0, "y": 0.0, "theta": 0.0, "v": 0.5},
        "obstacles": [{"x": 2.0, "y": 0.0, "radius": 0.5}],
    }
    result = fallback.between_ramps(Problem.from_dict(data), stand_in.solver)
    assert result is not None and result.status == "feasible"
    _check_meets_everything(data, result)
    kinds = [p.kind for p in result.phases.items]
    assert kinds == ["drive", "turn", "drive", "turn", "drive"]
    stop, launch = result.phases.items[0].curve, result.phases.items[-1].curve
    assert stop.points[-1] == pytest.approx([0.75, 0.0])  # half of the 1.5 m to the disc
    length = RAMP_PEAK_ACCEL * 0.5**2 / RAMP_ACCEL
    assert launch.points[0] == pytest.approx([-3.0 - length, 0.0])
    # The route goes back from the stop past the start; the turns face it and then the goal.
    turn_back, turn_on = result.phases.items[1], result.phases.items[3]
    assert abs(turn_back.theta[-1] - turn_back.theta[0]) == pytest.approx(math.pi)
    assert abs(turn_on.theta[-1] - turn_on.theta[0]) == pytest.approx(math.pi)


def test_a_creeping_end_gets_a_ramp_of_a_micron(stand_in):
    """4/3 v^2 / a_max is far below a micron at 1e-5 m/s: the ramp is a micron long
    (braking gentler than a_max allows), not refused."""
    data = {**MOVING, "start": {**MOVING["start"], "v": 1e-5}}
    result = fallback.between_ramps(Problem.from_dict(data), stand_in.solver)
    assert result is not None and result.status == "feasible"
    stop = result.phases.items[0].curve
    assert np.linalg.norm(stop.points[-1] - stop.points[0]) == pytest.approx(1e-6)
    _check_meets_everything(data, result)


def test_a_ramp_that_a_max_cannot_fit_before_a_disc_leaves_the_reason(stand_in):
    """4/3 0.5^2 / 0.2 = 1.67 m to stop, with the disc 1.5 m ahead: no ramp, and the plan
    comes back with the unproven ``moving_ends`` reason (a plan that turns while braking
    may still exist)."""
    moving = Problem.from_dict(
        {
            "start": {"x": 0, "y": 0, "theta": 0, "v": 0.5},
            "goal": {"x": 5, "y": 0},
            "obstacles": [{"x": 2.5, "y": 0, "radius": 1}],
            "limits": {"a_max": 0.2},
        }
    )
    assert fallback.between_ramps(moving, stand_in.solver) is None
    best = replace(stand_in, status="infeasible")
    rescued = fallback.rescue(moving, best)
    assert rescued.status == "infeasible" and rescued.phases is best.phases
    reason = rescued.infeasible_reason
    assert (reason.code, reason.proven) == ("moving_ends", False)
    assert "start (v = 0.5 m/s)" in reason.message and "limits.a_max" in reason.message


@pytest.mark.slow
def test_a_goal_5_cm_behind_a_fast_moving_start_gets_a_plan():
    """Found by fuzzing: no discs, no limits, and the NLP does not turn the robot round in
    5 cm at 2 m/s; the answer was ``infeasible`` (``moving_ends``)."""
    data = {
        "start": {"x": -0.37, "y": 0.75, "theta": -1.45, "v": 2.0},
        "goal": {"x": -0.38, "y": 0.80, "theta": -1.54, "v": 1.0},
    }
    result = plan(Problem.from_dict(data))
    assert result.status in ("optimal", "feasible") and result.violations == ()
    _check_meets_everything(data, result)


def test_a_merely_feasible_plan_gives_way_to_a_cheaper_route_plan(stand_in):
    """A safe plan that no solver proved the best (here a stand-in priced dear, and one
    slowed to its limits) is replaced by the route's plan where that is cheaper, for ends at
    rest and for moving ends; an optimal plan, a cheaper one, or a route plan is kept."""
    slowed = {**stand_in.options, "fallback": "slowed"}
    for data, kind in ((RINGED, "ends at rest"), (MOVING, "moving ends")):
        problem = Problem.from_dict(data)
        for dear in (
            replace(stand_in, status="feasible", cost_effort=1e6),
            replace(stand_in, status="feasible", cost_effort=1e6, options=slowed),
        ):
            driven = fallback.no_dearer_than_route(problem, dear)
            assert driven.solver.return_status == ALONG_ROUTE, kind
            assert driven.status == "feasible" and driven.options["fallback"] == "route"
            assert driven.cost < 1e6 and driven.violations == ()
            # The plan's options are the problem's, none of the stand-in's own.
            assert driven.options == {**vars(problem.options), "fallback": "route"}
        for kept in (
            replace(stand_in, status="optimal", cost_effort=1e6),
            replace(stand_in, status="feasible", cost_effort=0.0, cost_time=0.0),
            replace(driven, cost_effort=1e6),
        ):
            assert fallback.no_dearer_than_route(problem, kept) is kept, kind


#: Found by fuzzing: ends 1e-2 and 1e-4 m from discs, where the NLP's best plan is safe but
#: not optimal (its last solve ended ``Infeasible_Problem_Detected``).
NEAR_DISCS = {
    "start": {"x": 1.8301989221692667, "y": 0.4482764074801031, "theta": -1.210897440370885},
    "goal": {"x": 6.0293222857876705, "y": 1.8553774898233457, "theta": -1.598374951312618},
    "obstacles": [
        {"x": 2.0, "y": 0.0, "radius": 0.36935805358390106},
        {"x": 6.0, "y": 0.79242196043119, "radius": 0.9632598891763651},
        {"x": 2.045671624933118, "y": -0.3579599908548792, "radius": 0.24710368497273474},
    ],
    "robot_radius": 0.1,
}


@pytest.mark.slow
def test_a_dear_nlp_plan_gives_way_to_the_route(monkeypatch: pytest.MonkeyPatch) -> None:
    """The NLP's best plan is safe but not proven the best, and costs a third more than
    the route's plan: the route's plan is returned. The start is 1 cm from a disc; the
    NLP's windows are placed as before a window at an end kept its margin under the end's
    clearance (with that, the NLP's plan is optimal and cheaper than the route's)."""
    problem = Problem.from_dict(NEAR_DISCS)
    optimal = plan(problem)
    disc_windows = windows.disc_windows

    def chord_margins(*args: object, **kwargs: object) -> windows.DiscWindows:
        return disc_windows(*args, **{**kwargs, "fixed_ends": (False, False)})

    monkeypatch.setattr(windows, "disc_windows", chord_margins)
    result = plan(problem)
    assert result.status == "feasible" and result.solver.return_status == ALONG_ROUTE
    _check_meets_everything(
        {
            **NEAR_DISCS,
            "start": {**NEAR_DISCS["start"], "v": 0.0},
            "goal": {**NEAR_DISCS["goal"], "v": 0.0},
        },
        result,
    )
    monkeypatch.setattr(fallback, "no_dearer_than_route", lambda problem, best: best)
    alone = plan(problem)
    assert alone.status == "feasible" and alone.solver.return_status != ALONG_ROUTE
    assert result.cost < 0.8 * alone.cost
    assert optimal.status == "optimal" and optimal.cost < result.cost
