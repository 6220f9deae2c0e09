"""The route search finds a route whenever one exists, and the fallback drives it safely.

Lengths are checked against closed forms, existence against an independent grid flood fill
(scipy's connected-component labelling), clearance on dense samples of the driven phases, and
the reasons of infeasible plans field by field.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from api import models
from planner import Problem, fallback, plan, routes
from planner.fallback import ALONG_ROUTE
from planner.polyline import polyline_phases
from planner.result import Violation, plan_of_phases
from tests.planner.test_fallback import ring_of_discs
from uniplan.cli import main as cli_main

#: Cell of the flood fill, m; fields keep every positive gap above 4 cells and each end 3
#: cells clear, so a cell is free when its centre clears every disc by half a cell.
CELL = 0.05


def _clearance_of_polyline(polyline: np.ndarray, centres, radii, points: int = 2001) -> float:
    """Smallest clearance of a polyline from the discs on ``points`` samples a segment."""
    s = np.linspace(0.0, 1.0, points)[:, None]
    samples = np.concatenate([a + s * (b - a) for a, b in itertools.pairwise(polyline)])
    gaps = np.hypot(samples[:, None, 0] - centres[:, 0], samples[:, None, 1] - centres[:, 1])
    return float((gaps - radii).min())


def _dense_clearance(result, data: dict, points: int = 200001) -> float:
    s = result.phases.sample(np.linspace(0.0, result.final_time, points))
    robot = data.get("robot_radius", 0.0)
    return min(
        float(np.min(np.hypot(s.x - d["x"], s.y - d["y"]) - d["radius"] - robot))
        for d in data["obstacles"]
    )


def _arrays(discs: list[dict], robot: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    centres = np.array([[d["x"], d["y"]] for d in discs])
    return centres, np.array([d["radius"] + robot for d in discs])


def test_around_one_disc_the_route_is_tangent_arc_tangent():
    start, goal = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    centres, radii = np.array([[5.0, 0.0]]), np.array([1.0])
    route = routes.find_route(start, goal, centres, radii)
    assert isinstance(route, routes.Route)
    rho, d = 1.0 + routes.MARGIN, 5.0
    exact = 2 * math.sqrt(d * d - rho * rho) + rho * (math.pi - 2 * math.acos(rho / d))
    assert route.length == pytest.approx(exact, rel=1e-12)
    assert np.array_equal(route.polyline[[0, -1]], [start, goal])
    clearance = _clearance_of_polyline(route.polyline, centres, radii)
    assert clearance >= routes.KEEP_SHARE * routes.MARGIN * (1 - 1e-9)
    # The merged polyline is one corner over the top (or bottom), not a polygon's worth.
    assert route.polyline.shape == (3, 2)


def test_past_overlapping_discs_the_route_rides_their_common_tangent():
    """Two overlapping discs on the line and a third inside one of them: the arcs inside the
    other disc are not edges, so the route is tangent, arc, the outer bitangent, arc, tangent."""
    start, goal = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    centres = np.array([[4.0, 0.0], [6.0, 0.0], [4.2, 0.1]])
    radii = np.array([1.5, 1.5, 0.5])
    route = routes.find_route(start, goal, centres, radii)
    assert isinstance(route, routes.Route)
    rho = 1.5 + routes.MARGIN
    arc = math.pi / 2 - math.acos(rho / 4.0)
    exact = 2 * math.sqrt(16.0 - rho * rho) + 2 * rho * arc + 2.0
    assert route.length == pytest.approx(exact, rel=1e-12)
    assert _clearance_of_polyline(route.polyline, centres, radii) > 0.0


#: A ring of overlapping discs round the start whose only opening is 1e-4 m wide.
TIGHT = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": 6.0, "y": 0.5, "theta": 1.0},
    "obstacles": ring_of_discs(1e-4),
    "robot_radius": 0.1,
    "options": {"max_attempts": 3},
}


def _leaves_through_the_gap(result) -> bool:
    """Whether the plan first crosses the ring's circle between its first and last disc."""
    s = result.phases.sample(np.linspace(0.0, result.final_time, 20001))
    crossing = np.argmax(np.hypot(s.x, s.y) > 3.0)
    return abs(math.atan2(s.y[crossing], s.x[crossing])) < 0.01


@pytest.mark.parametrize("gap", [1e-4, 1e-5, 2e-6])
def test_through_a_gap_of_microns_the_route_plan_is_feasible_and_clear(gap):
    """The fallback's own steps (route, polyline phases, the plan's checks) without the NLP.
    Below 1e-5 m the route keeps less from the discs than the clearance proof's tolerance;
    the proof then refines until it decides the sign."""
    data = {**TIGHT, "obstacles": ring_of_discs(gap)}
    problem = Problem.from_dict(data)
    centres, radii = _arrays(data["obstacles"], 0.1)
    gaps = np.hypot(*(centres - np.roll(centres, 1, axis=0)).T) - radii - np.roll(radii, 1)
    assert gaps[0] == pytest.approx(gap, rel=1e-6) and np.all(gaps[1:] < 0)  # one way out
    route = fallback.find_route(problem)
    assert isinstance(route, routes.Route)
    result = plan_of_phases(
        problem, "optimal", polyline_phases(problem, route.polyline), None, None, {}
    )
    assert result.status == "feasible" and result.violations == ()
    assert result.assessment.certified_lower_bound >= 0.0
    assert _dense_clearance(result, data) >= result.assessment.certified_lower_bound
    assert _leaves_through_the_gap(result)


@pytest.mark.slow
def test_through_a_gap_of_a_tenth_of_a_millimetre_the_planner_returns_a_safe_plan():
    result = plan(Problem.from_dict(TIGHT))
    assert result.status == "feasible" and result.violations == ()
    assert result.solver.return_status == ALONG_ROUTE
    assert result.assessment.certified_lower_bound >= 0.0
    assert _dense_clearance(result, TIGHT) >= 0.0
    assert _leaves_through_the_gap(result)


@pytest.mark.parametrize(
    ("start", "goal", "walled"), [((0, 0), (6, 0), "start"), ((6, 0), (0, 0), "goal")]
)
def test_a_closed_ring_walls_in_the_end_inside_it(start, goal, walled):
    centres, radii = _arrays(ring_of_discs(-0.05), 0.1)
    wall = routes.find_route(np.array(start, float), np.array(goal, float), centres, radii)
    assert isinstance(wall, routes.Wall)
    assert (wall.start_enclosed, wall.goal_enclosed) == (walled == "start", walled == "goal")
    assert wall.discs == tuple(range(14))


def test_ends_in_two_pockets_are_both_walled_in():
    first, radii = _arrays(ring_of_discs(-0.05), 0.1)
    centres = np.vstack([first, first + np.array([20.0, 0.0]), [[40.0, 0.0]]])
    radii = np.concatenate([radii, radii, [1.0]])
    wall = routes.find_route(np.array([0.0, 0.0]), np.array([20.0, 0.0]), centres, radii)
    assert isinstance(wall, routes.Wall)
    assert wall.start_enclosed and wall.goal_enclosed
    assert wall.discs == tuple(range(28))  # not the lone disc outside


def _field(seed: int, count: int = 60, size: float = 10.0):
    """A dense random field whose positive gaps exceed 4 cells, and two ends 3 cells clear."""
    rng = np.random.default_rng(seed)
    centres: list[np.ndarray] = []
    radii: list[float] = []
    while len(centres) < count:
        centre, radius = rng.uniform(0.0, size, 2), float(rng.uniform(0.6, 1.5))
        gaps = [np.hypot(*(centre - c)) - radius - r for c, r in zip(centres, radii, strict=True)]
        if all(g < 0 or g > 4 * CELL for g in gaps):
            centres.append(centre)
            radii.append(radius)
    c, r = np.array(centres), np.array(radii)
    ends: list[np.ndarray] = []
    while len(ends) < 2:
        point = rng.uniform(0.0, size, 2)
        if np.min(np.hypot(*(c - point).T) - r) > 3 * CELL:
            ends.append(point)
    return ends[0], ends[1], c, r


def _flood_fill_joins(start, goal, centres, radii) -> bool:
    """Whether start and goal share a 4-connected component of free cells."""
    lo = min(start.min(), goal.min(), float((centres - radii[:, None]).min())) - 1.0
    hi = max(start.max(), goal.max(), float((centres + radii[:, None]).max())) + 1.0
    axis = np.arange(lo, hi, CELL)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    clear = np.full(x.shape, np.inf)
    for (cx, cy), r in zip(centres, radii, strict=True):
        clear = np.minimum(clear, np.hypot(x - cx, y - cy) - r)
    labels, _ = ndimage.label(clear > 0.5 * CELL)
    (i, j), (k, m) = (np.round((p - lo) / CELL).astype(int) for p in (start, goal))
    return bool(labels[i, j] > 0 and labels[i, j] == labels[k, m])


@pytest.mark.slow
def test_on_random_fields_a_route_is_found_exactly_where_a_flood_fill_joins_the_ends():
    found = []
    for seed in range(24):
        start, goal, centres, radii = _field(seed)
        route = routes.find_route(start, goal, centres, radii)
        joined = _flood_fill_joins(start, goal, centres, radii)
        assert isinstance(route, routes.Route) == joined, seed
        found.append(joined)
        if joined:
            clearance = _clearance_of_polyline(route.polyline, centres, radii, points=401)
            assert clearance >= routes.KEEP_SHARE * route.margins.min() * (1 - 1e-9)
            assert route.length >= float(np.hypot(*(goal - start)))
        else:
            assert route.start_enclosed or route.goal_enclosed
    assert 0 < sum(found) < len(found)  # both answers occur: the test can fail both ways


def test_an_arc_of_many_tiny_corners_merges_to_few():
    """A polyline hugging a disc's boundary (radius 5.01 m) in 400 steps merges to as few
    segments as chords that keep 5 m from the centre allow: each spans at most
    2 acos(5 / 5.01) rad of the half turn."""
    centres, keep = np.array([[0.0, 0.0]]), np.array([5.0])
    angles = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 401)
    dense = 5.01 * np.column_stack([np.cos(angles), np.sin(angles)])
    merged = routes.merge_corners(dense, centres, keep)
    assert np.array_equal(merged[[0, -1]], dense[[0, -1]])
    fewest = math.ceil(math.pi / (2 * math.acos(5.0 / 5.01)))
    assert fewest <= len(merged) - 1 <= fewest + 1
    assert _clearance_of_polyline(merged, centres, keep) >= -1e-12


@pytest.mark.slow
def test_a_walled_in_goal_is_infeasible_and_says_so_on_the_wire(capsys, tmp_path):
    data = {
        "start": {"x": 6.0, "y": 0.0},
        "goal": {"x": 0.0, "y": 0.0},
        "obstacles": ring_of_discs(-0.05),
        "robot_radius": 0.1,
        "options": {"max_attempts": 1},
    }
    result = plan(Problem.from_dict(data))
    assert result.status == "infeasible"
    reason = result.infeasible_reason
    assert (reason.code, reason.proven, reason.obstacles) == ("no_route", True, tuple(range(14)))
    assert "wall in the goal" in reason.message
    document = json.loads(json.dumps(result.to_dict()))
    assert document["infeasible_reason"] == {
        "code": "no_route",
        "message": reason.message,
        "proven": True,
        "obstacles": list(range(14)),
    }
    assert models.Plan.model_validate(document).infeasible_reason.code == "no_route"
    problem_file = tmp_path / "walled.json"
    problem_file.write_text(json.dumps(data))
    assert cli_main(["plan", str(problem_file), "--output", str(tmp_path / "plan.json")]) == 1
    assert reason.message in capsys.readouterr().err


def test_a_goal_faster_than_the_speed_limit_is_infeasible_with_its_reason():
    result = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0},
                "goal": {"x": 5, "y": 0, "theta": 0, "v": 1.0},
                "limits": {"v_max": 0.5},
            }
        )
    )
    assert result.status == "infeasible"
    reason = result.infeasible_reason
    assert (reason.code, reason.proven) == ("end_speed", True)
    assert reason.message == "goal.v 1 m/s is above limits.v_max 0.5 m/s"


@pytest.mark.slow
def test_a_route_too_long_for_the_final_time_says_so():
    result = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0},
                "goal": {"x": 5, "y": 0},
                "obstacles": [{"x": 2.5, "y": 0, "radius": 1}],
                "limits": {"v_max": 0.5},
                "final_time": 8.0,
            }
        )
    )
    assert result.status == "infeasible"
    reason = result.infeasible_reason
    assert (reason.code, reason.proven) == ("route_time", True)  # 5 m at 0.5 m/s is 10 s
    assert "more than the 8 s" in reason.message


@pytest.mark.slow
@pytest.mark.parametrize("end", ["start", "goal"])
def test_a_moving_end_with_no_time_for_the_straight_line_is_proven_infeasible(end: str) -> None:
    """5 m at 1 m/s takes 5 s whatever the ends' speeds: with 4 s the reason is a proven
    ``route_time``, not the unproven ``moving_ends`` of a fallback that did not fit."""
    data = {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 5, "y": 0, "theta": 0},
        "limits": {"v_max": 1.0},
        "final_time": 4.0,
    }
    data[end]["v"] = 0.5
    result = plan(Problem.from_dict(data))
    assert result.status == "infeasible"
    reason = result.infeasible_reason
    assert (reason.code, reason.proven) == ("route_time", True)
    assert "5 m away, 5 s at 1 m/s, more than the 4 s" in reason.message
    roomy = plan(Problem.from_dict({**data, "final_time": 6.0}))
    assert roomy.status in ("optimal", "feasible") and roomy.infeasible_reason is None


@pytest.mark.slow
def test_through_a_gap_of_ten_microns_the_planner_returns_the_route_plan():
    """1e-5 m is the clearance proof's tolerance; the plan along the route is still proven."""
    data = {**TIGHT, "obstacles": ring_of_discs(1e-5), "options": {"max_attempts": 1}}
    result = plan(Problem.from_dict(data))
    assert result.status == "feasible" and result.violations == ()
    assert result.solver.return_status == ALONG_ROUTE
    assert result.assessment.certified_lower_bound >= 0.0
    assert _dense_clearance(result, data) >= 0.0
    assert _leaves_through_the_gap(result)


def test_a_route_plan_left_unproven_says_where_it_is_tightest():
    """``route_unproven`` is left for a proof that runs out of depth: the message names the
    constraint, the route and the least clearance the route keeps."""
    problem = Problem.from_dict({**TIGHT, "obstacles": ring_of_discs(1e-5)})
    route = fallback.find_route(problem)
    driven = plan_of_phases(
        problem, "optimal", polyline_phases(problem, route.polyline), None, None, {}
    )
    broken = replace(
        driven, assessment=replace(driven.assessment, violations=(Violation("obstacles.0", 1e-9),))
    )
    reason = fallback.unproven_route_reason(route, broken)
    assert (reason.code, reason.proven) == ("route_unproven", False)
    assert f"({route.length:.3f} m)" in reason.message and "(obstacles.0)" in reason.message
    kept = routes.KEEP_SHARE * float(route.margins.min())
    assert 1e-6 < kept < 5e-6 and f"{kept:.2g} m" in reason.message
