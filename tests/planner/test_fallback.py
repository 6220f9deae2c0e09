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

from planner import Problem, RolloutRequest, fallback, plan, planning, rollout
from planner.fallback import ALONG_ROUTE, SLOWED
from planner.polyline import polyline_phases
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
def test_a_walled_goal_or_moving_ends_are_not_rescued():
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
    assert result.solver.return_status not in (ALONG_ROUTE, SLOWED)
    assert result.status == "optimal" or result.infeasible_reason.code == "moving_ends"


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
