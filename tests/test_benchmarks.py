"""The fast-path comparison script runs and reports what the README quotes from it."""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner import Problem, Weights

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_compare_fast_paths_reports_the_same_plans():
    out = subprocess.run(
        [sys.executable, "benchmarks/compare_fast_paths.py", "--fields", "2", "--count", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    scenes = int(re.search(r"^(\d+) scenes$", out, re.M).group(1))
    assert scenes == 6 + 2 + 5 + 5  # named, random fields, the seed suite, one of each other
    fast = re.search(r"statuses, fast paths: \{'optimal': (\d+)\}", out)
    slow = re.search(r"statuses, Ipopt only: \{'optimal': (\d+)\}", out)
    assert fast and slow and int(fast.group(1)) == int(slow.group(1)) == scenes
    same = re.search(r"same cost \(1e-6\): (\d+) of (\d+)", out)
    assert int(same.group(2)) == scenes and int(same.group(1)) >= scenes - 2
    assert re.search(r"time: fast paths [\d.]+ s, Ipopt only [\d.]+ s \([\d.]+x\)", out)


@pytest.mark.slow
def test_long_fields_have_the_asked_density_and_the_grid_search_finds_routes():
    from benchmarks.scenes import long_field, route_exists

    data = long_field(20.0, 40, seed=3)
    width = 2 * data["start"]["y"]
    assert len(data["obstacles"]) == 40
    assert 40 / (20.0 * width) == pytest.approx(0.2)
    assert all(0.3 <= d["radius"] <= 0.9 for d in data["obstacles"])
    open_field = {**data, "obstacles": []}
    assert route_exists(open_field)
    goal = np.array([data["goal"]["x"], data["goal"]["y"]])
    ring = [
        {
            "x": float(goal[0] + 1.6 * np.cos(a)),
            "y": float(goal[1] + 1.6 * np.sin(a)),
            "radius": 0.6,
        }
        for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    ]
    assert not route_exists({**data, "obstacles": ring})  # the goal walled in


# OMPL as the long fields' peer (benchmarks/ompl_peer.py). ompl is in the test extra.

W_OMEGA, W_TIME = 0.3, 2.0  # not the defaults, so that each weight's place is tested


def _small_field() -> Problem:
    from benchmarks.scenes import long_field

    return Problem.from_dict(long_field(10.0, 12, seed=0))


def _clearance(points: np.ndarray, problem: Problem) -> float:
    """Brute force: the least distance from any point to any inflated disc, m."""
    return min(
        float((np.hypot(points[:, 0] - d.x, points[:, 1] - d.y) - d.radius).min())
        - problem.robot_radius
        for d in problem.obstacles
    )


def test_cost_lower_bound_of_an_arc_is_the_best_constant_speed_cost():
    from scipy.optimize import minimize_scalar

    from benchmarks.ompl_peer import cost_lower_bound

    radius, angle = 0.7, 2.0
    length = radius * angle
    phi = np.linspace(0.0, angle, 401)
    poses = np.column_stack(
        [radius * np.sin(phi), radius * (1 - np.cos(phi)), phi]  # left turn from the origin
    )
    bound = cost_lower_bound(poses, Weights(omega=W_OMEGA, time=W_TIME))
    assert bound == pytest.approx(2 * length * np.sqrt(W_TIME * (1 + W_OMEGA / radius**2)), 1e-12)

    # Independently, in time: at speed v the arc takes T = L / v with omega = v / R.
    def cost(v: float) -> float:
        final_time = length / v
        return (v**2 + W_OMEGA * (v / radius) ** 2) * final_time + W_TIME * final_time

    best = minimize_scalar(cost, bounds=(1e-3, 10.0), method="bounded", options={"xatol": 1e-10})
    assert best.fun == pytest.approx(bound, rel=1e-9)


def test_cost_lower_bound_of_a_polyline_counts_its_turns_in_place():
    from benchmarks.ompl_peer import cost_lower_bound, polyline_poses

    weights = Weights(omega=W_OMEGA, time=W_TIME)
    corners = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    poses = polyline_poses(corners, start_heading=0.5, goal_heading=np.pi)
    # Turn -0.5 at the start, +pi/2 at the corner, +pi/2 at the goal; 3 m driven.
    turned = 0.5 + np.pi / 2 + np.pi / 2
    expected = 2 * np.sqrt(W_TIME) * 3.0 + 2 * np.sqrt(W_OMEGA * W_TIME) * turned
    assert cost_lower_bound(poses, weights) == pytest.approx(expected, 1e-12)
    # A turn in place is the limit of ever tighter arcs.
    phi = np.linspace(0.0, 1.5, 101)
    tiny = 1e-6
    arc = np.column_stack([tiny * np.sin(phi), tiny * (1 - np.cos(phi)), phi])
    turn = 2 * np.sqrt(W_OMEGA * W_TIME) * 1.5
    assert cost_lower_bound(arc, weights) == pytest.approx(turn, rel=1e-5)


def test_our_plan_is_priced_by_the_same_bound():
    from benchmarks.ompl_peer import cost_lower_bound, plan_poses
    from planner import plan

    data = {"start": {"x": 0, "y": 5, "theta": 0}, "goal": {"x": 20, "y": 5, "theta": 0}}
    problem = Problem.from_dict(data)
    result = plan(problem)
    poses = plan_poses(result)
    assert poses[0] == pytest.approx([0, 5, 0]) and poses[-1] == pytest.approx([20, 5, 0])
    # A straight 20 m path: 2 sqrt(w_T) per metre; the plan's smooth speed pays a little more.
    bound = cost_lower_bound(poses, problem.weights)
    assert bound == pytest.approx(2 * np.sqrt(problem.weights.time) * 20.0, 1e-9)
    assert bound < result.cost < 1.02 * bound


def test_point_test_agrees_with_brute_force():
    from benchmarks.ompl_peer import _is_clear

    problem = _small_field()
    clear = _is_clear(problem, 0.01)
    rng = np.random.default_rng(5)
    points = rng.uniform([-2.0, -2.0], [12.0, 8.0], size=(20000, 2))
    # Points within 1 mm of a boundary are left out: there rounding may decide.
    centres = np.array([[d.x, d.y] for d in problem.obstacles])
    radii = np.array([d.radius for d in problem.obstacles]) + problem.robot_radius
    gaps = (np.linalg.norm(points[:, None, :] - centres, axis=2) - radii).min(axis=1) - 0.01
    kept = np.abs(gaps) > 1e-3
    assert kept.sum() > 19000 and (gaps[kept] < 0).sum() > 1000
    assert [clear(x, y) for x, y in points[kept]] == list(gaps[kept] > 0)


def test_ompl_paths_are_collision_free_on_a_dense_grid_and_priced_by_the_bound():
    from benchmarks.ompl_peer import TURNING_RADIUS, dense_clearance, densify_polyline, run_peers

    problem = _small_field()
    rrt, bit = run_peers(problem, budgets=(0.2,))
    assert (rrt.planner, bit.planner) == ("RRTConnect", "BIT* 0.2 s")
    assert rrt.solved and rrt.safe and bit.solved and bit.safe
    start, goal = problem.start, problem.goal

    corners = rrt.poses[::2, :2]
    assert corners[0] == pytest.approx([start.x, start.y])
    assert corners[-1] == pytest.approx([goal.x, goal.y])
    fine = np.concatenate(
        [a + np.linspace(0, 1, 20001)[:, None] * (b - a) for a, b in itertools.pairwise(corners)]
    )
    assert _clearance(fine, problem) >= 0 and rrt.clearance >= 0
    lengths = np.hypot(*np.diff(corners, axis=0).T)
    headings = np.concatenate([[start.theta], np.arctan2(*np.diff(corners, axis=0).T[::-1])])
    turns = np.angle(np.exp(1j * np.diff(np.concatenate([headings, [goal.theta]]))))
    w = problem.weights
    expected = (
        2 * np.sqrt(w.time) * lengths.sum() + 2 * np.sqrt(w.omega * w.time) * np.abs(turns).sum()
    )
    assert rrt.cost == pytest.approx(expected, 1e-9)

    # BIT*'s Dubins curve: sampled at most 1 mm apart, both ends' poses, clear at every sample,
    # driven forward (the heading is the direction of travel) and no tighter than its radius.
    steps = np.diff(bit.poses[:, :2], axis=0)
    assert np.hypot(*steps.T).max() <= 1e-3
    assert bit.poses[0] == pytest.approx([start.x, start.y, start.theta], abs=1e-9)
    assert bit.poses[-1] == pytest.approx([goal.x, goal.y, goal.theta], abs=1e-9)
    assert _clearance(bit.poses[:, :2], problem) >= 0
    travel = np.arctan2(steps[:, 1], steps[:, 0])
    mid = (bit.poses[:-1, 2] + bit.poses[1:, 2]) / 2  # unwrap-safe: steps turn by < 0.01 rad
    assert np.abs(np.angle(np.exp(1j * (travel - mid)))).max() < 1e-2
    arcs = np.hypot(*steps.T)
    turning = np.abs(np.angle(np.exp(1j * np.diff(bit.poses[:, 2]))))
    assert (turning <= arcs / TURNING_RADIUS * 1.01 + 1e-9).all()
    # Its bound lies between the straight-path and all-arc prices of its length.
    length = arcs.sum()
    assert 2 * np.sqrt(w.time) * length < bit.cost
    assert bit.cost < 2 * length * np.sqrt(w.time * (1 + w.omega / TURNING_RADIUS**2))

    # The dense check tells a path through a disc from a clear one.
    longest = int(np.argmax(lengths))
    middle = (corners[longest] + corners[longest + 1]) / 2
    blocked = Problem.from_dict(
        {**problem.to_dict(), "obstacles": [{"x": middle[0], "y": middle[1], "radius": 0.2}]}
    )
    assert dense_clearance(densify_polyline(corners), blocked) < 0


def test_comparison_table_puts_their_cost_over_ours(monkeypatch):
    from benchmarks import ompl_peer

    problem = _small_field()
    ours = [ompl_peer.OurRun(safe=True, time_ms=5.0, cost=20.0, path_bound=19.5)]
    lines = ompl_peer.comparison_lines([("small", [problem], ours)], budgets=(0.2,))
    rows = [line[2:-2].split(" | ") for line in lines if line.startswith(("| small", "| all 1"))]
    assert [row[1] for row in rows] == ["uniplan", "RRTConnect", "BIT* 0.2 s"] * 2
    for row in rows:
        assert row[2] == "1/1"  # every planner solved the one field, and safely
        cost, ratio, path_ratio = float(row[6]), float(row[7].split()[0]), row[8].split()
        assert ratio == pytest.approx(cost / 20.0, abs=0.006)  # all printed to 2 decimals
        assert float(path_ratio[0]) == pytest.approx(cost / 19.5, abs=0.006)
        assert path_ratio[1] == f"({path_ratio[0]}-{path_ratio[0]})"  # one field
    assert rows[0][4] == "5.0" and rows[0][7] == "1.00 (1.00-1.00)"
    assert rows[0][8] == "1.03 (1.03-1.03)"  # 20 / 19.5

    monkeypatch.setattr(ompl_peer, "ob", None)
    (line,) = ompl_peer.comparison_lines([("small", [problem], ours)])
    assert "OMPL: not installed" in line and "skipped" in line


def test_ab_speed_reports_how_the_plans_moved():
    """Old against new plans: a cost within 1e-6 relative is the same, others cheaper or
    dearer by their relative change, and a changed status is listed."""
    from benchmarks.ab_speed import _plan_lines

    old = {"a": ("optimal", 10.0), "b": ("feasible", 10.0), "c": ("optimal", 10.0)}
    new = {"a": ("optimal", 10.000001), "b": ("optimal", 9.9), "c": ("optimal", 10.5)}
    lines = _plan_lines(old, new)
    assert lines[0] == "plans: 1 at the same cost, 1 cheaper, 1 dearer"
    assert "  cheaper: b -1.0000% (optimal)" in lines
    assert "  dearer: c +5.0000% (optimal)" in lines
    assert "  status: b: feasible -> optimal" in lines
    assert _plan_lines({"a": ("optimal", 1.0)}, {"a": ("optimal", 1.0)})[-1] == (
        "  no status moved"
    )


def test_record_plans_compares_the_phases_of_plans_without_one_curve():
    """Two plans of phases (no one curve's points) differ by their phases' numbers, and a
    plan whose phases change kind or count is listed as moved."""
    from benchmarks.record_plans import compare

    def recorded(cost, phases):
        return {
            "status": "optimal",
            "cost": cost,
            "final_time": 3.0,
            "points": None,
            "phases": phases,
        }

    turn = {"kind": "turn", "duration": 1.0, "numbers": [0.0, 1.0]}
    drive = {"kind": "drive", "duration": 2.0, "numbers": [0.0, 0.0, 1.0, 1.0]}
    nudged = {**drive, "numbers": [0.0, 0.0, 1.0, 1.25]}
    worst, moved = compare(
        {"a": recorded(5.0, [turn, drive])}, {"a": recorded(5.0, [turn, nudged])}
    )
    assert worst == 0.25 and moved == []
    worst, moved = compare(
        {"a": recorded(5.0, [turn, drive])}, {"a": recorded(4.9, [turn, drive, drive])}
    )
    assert worst == pytest.approx(0.1)
    assert moved == ["a: phases turn drive -> turn drive drive"]


def test_plan_sets_compare_lists_the_moved_plans(tmp_path, capsys):
    """The plan sets' comparison lists each plan whose status or cost moved (beyond 1e-9
    relative), and each group's times and solves."""
    import json

    from benchmarks.plan_sets import compare, problems

    names = problems()
    assert len(names) == 3 + 45 + 324 + 54
    assert names["sweep 12 omega 1"]["limits"] == {"omega_max": 1.0}
    rows = {
        "sweep 0": ("optimal", 4.0, 10.0, 2),
        "sweep 2": ("optimal", 5.0, 20.0, 3),
        "sweep 0 omega 1": ("feasible", 8.0, 1000.0, 20),
    }
    moved = {"sweep 2": ("feasible", 5.5, 30.0, 4), "sweep 0 omega 1": ("feasible", 7.6, 500.0, 9)}
    for path, table in ((tmp_path / "old.jsonl", rows), (tmp_path / "new.jsonl", rows | moved)):
        path.write_text(
            "".join(
                json.dumps({"name": n, "status": s, "cost": c, "ms": ms, "solves": k}) + "\n"
                for n, (s, c, ms, k) in table.items()
            )
        )
    compare(tmp_path / "old.jsonl", tmp_path / "new.jsonl")
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "3 problems in both; 2 plans moved"
    assert any(line.split()[:2] == ["sweep", "2"] and "(+10.0000%)" in line for line in out)
    assert any("(-5.0000%)" in line and "omega" in line for line in out)
    assert (
        "  omega_max 1: 1 problems, time 1000 -> 500 ms (median 1000 -> 500 ms), median ratio "
        "0.50, solves 20 -> 9"
    ) in out
    assert (
        "  no limit: 2 problems, time 30 -> 40 ms (median 15 -> 20 ms), median ratio 1.25, "
        "solves 5 -> 6"
    ) in out


@pytest.mark.slow
def test_the_long_limits_set_is_the_long_fields_under_each_limit_kind():
    from benchmarks.bench_planner import LONG_LIMIT_CASES
    from benchmarks.plan_sets import problems

    long = problems("long-limits")
    assert len(long) == 24 * len(LONG_LIMIT_CASES) == 96
    assert long["30 m / 64 discs / 3, a_max 0.5 m/s^2"]["limits"] == {"a_max": 0.5}
    assert len(long["30 m / 64 discs / 3, a_max 0.5 m/s^2"]["obstacles"]) == 64


@pytest.mark.slow
def test_the_moving_ends_set_moves_one_end_under_each_speed_bound():
    from benchmarks.plan_sets import MOVING_LIMITS, problems
    from planner import Problem

    moving = problems("moving-ends")
    assert len(moving) == 9 * len(MOVING_LIMITS) * 2 * 3 == 216
    at_bound = Problem.from_dict(moving["long2/wheel/goal/1.0"])
    assert at_bound.goal.v == at_bound.limits.wheel_speed_max == 0.8 and at_bound.start.v == 0
    assert len(at_bound.obstacles) == 64 and at_bound.options.max_wall_time == 20.0
    assert Problem.from_dict(moving["open/v+w/start/0.97"]).start.v == pytest.approx(0.776)


@pytest.mark.slow
def test_a_cold_plan_runs_in_a_fresh_process_and_reports_its_builds():
    """The cold-plan benchmark's child process plans the exam's problem from scratch: it
    builds its solvers (a positive build time, less than the whole plan's), and the plan
    is the same one an in-process plan makes."""
    from benchmarks.cold_plans import HERE, _cold
    from benchmarks.scenes import named_scenes
    from planner import plan

    ms, build_ms, status, cost = _cold(HERE, "seed")
    assert 0.0 < build_ms < ms
    here = plan(Problem.from_dict(named_scenes()["seed"]))
    assert status == here.status == "optimal"
    assert cost == pytest.approx(here.cost, rel=1e-9)
