"""The optimal planner, judged by independent computations."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from planner import Problem, plan
from planner.curve import sample
from planner.optimal import SolverCache
from tests.conftest import independent_effort, power_polynomials

#: Dense multiple shooting (N = 150) optimum of the continuous problem, from the planning notes.
REFERENCE_FREE = 14.555
REFERENCE_ONE_DISC = 15.205
DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}


def _dense_clearance(result, problem: Problem, points: int = 20_001) -> float:
    x, y = power_polynomials(result.curve)
    t = np.linspace(0, result.final_time, points)
    xs, ys = x(t), y(t)
    return min(
        math.hypot(0, 0) + np.min(np.hypot(xs - d.x, ys - d.y)) - r
        for d, r in zip(problem.obstacles, problem.inflated_radii, strict=False)
    )


def _heading_at_rest(result) -> tuple[float, float]:
    """Rest headings from the power polynomials: along z''(0) leaving, along -z''(T) arriving."""
    x, y = power_polynomials(result.curve)
    t_end = result.final_time
    return (
        math.atan2(y.deriv(2)(0.0), x.deriv(2)(0.0)),
        math.atan2(-y.deriv(2)(t_end), -x.deriv(2)(t_end)),
    )


def test_seed_problem(seed_problem_dict):
    problem = Problem.from_dict(seed_problem_dict)
    result = plan(problem)
    assert result.status == "optimal"
    a = result.assessment
    assert a.boundary_position <= 1e-6 and a.boundary_heading <= 1e-6 and a.boundary_speed <= 1e-6
    start_heading, goal_heading = _heading_at_rest(result)
    assert abs(start_heading) < 1e-6 and abs(goal_heading) < 1e-6
    x, y = power_polynomials(result.curve)
    assert abs(x.deriv()(0)) + abs(y.deriv()(0)) < 1e-9  # at rest at both ends
    assert abs(x.deriv()(result.final_time)) + abs(y.deriv()(result.final_time)) < 1e-9
    assert (x(result.final_time), y(result.final_time)) == pytest.approx((5, 5), abs=1e-9)
    # Its cost is the true integral of its curve, and within 2% of the continuous optimum.
    assert result.cost_effort == pytest.approx(independent_effort(result.curve, 0.1), rel=1e-8)
    assert result.cost_time == pytest.approx(result.final_time)
    assert REFERENCE_FREE * 0.999 <= result.cost <= REFERENCE_FREE * 1.02
    assert result.solver.objective == pytest.approx(result.cost, rel=1e-4)
    assert result.to_dict()["clearance"] is None


def test_seed_problem_with_one_disc(seed_problem_dict):
    problem = Problem.from_dict({**seed_problem_dict, "obstacles": [DISC]})
    result = plan(problem)
    assert result.status == "optimal"
    assert result.assessment.certified_lower_bound >= 0.0
    assert _dense_clearance(result, problem) >= result.assessment.certified_lower_bound - 1e-12
    assert REFERENCE_ONE_DISC * 0.999 <= result.cost <= REFERENCE_ONE_DISC * 1.02
    assert result.cost_effort == pytest.approx(independent_effort(result.curve, 0.1), rel=1e-8)
    d = result.to_dict()
    assert d["clearance"]["certified_lower_bound"] <= d["clearance"]["min_sampled"]
    assert d["flat_outputs"]["basis"] == "bezier" and len(d["flat_outputs"]["x"]) == 12


def _scenes() -> list[dict]:
    return [
        {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 5, "y": 5, "theta": 0}},
        {
            "start": {"x": 0, "y": 0, "theta": 0},
            "goal": {"x": 5, "y": 5, "theta": 0},
            "obstacles": [DISC],
        },
        {"start": {"x": 0, "y": 0, "theta": 1.0, "v": 1.0}, "goal": {"x": 5, "y": 2, "theta": 0}},
        {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": -2, "y": 1, "theta": math.pi}},
        {
            "start": {"x": 1, "y": -1, "theta": 2.0, "v": 0.5},
            "goal": {"x": 4, "y": 3, "theta": 0.5, "v": 0.8},
        },
    ]


@pytest.mark.parametrize("index", range(5))
def test_integrating_the_inputs_reproduces_the_plan(index):
    # One curve (test_turns.py rolls out plans that turn in place).
    problem = Problem.from_dict({**_scenes()[index], "options": {"turns": "none"}})
    result = plan(problem)
    assert result.status == "optimal"
    curve = result.curve
    initial = sample(curve, [0.0])

    def rhs(t, state):
        u = sample(curve, [min(max(t, 0.0), curve.final_time)])
        return [u.v[0] * math.cos(state[2]), u.v[0] * math.sin(state[2]), u.omega[0]]

    times = np.linspace(0, curve.final_time, 41)
    sol = solve_ivp(
        rhs,
        (0, curve.final_time),
        [initial.x[0], initial.y[0], initial.theta[0]],
        t_eval=times,
        rtol=1e-10,
        atol=1e-10,
        method="DOP853",
    )
    planned = sample(curve, times)
    np.testing.assert_allclose(sol.y[0], planned.x, atol=1e-6)
    np.testing.assert_allclose(sol.y[1], planned.y, atol=1e-6)
    heading_error = np.angle(np.exp(1j * (sol.y[2] - planned.theta)))
    np.testing.assert_allclose(heading_error, 0, atol=1e-6)


def _random_scene(rng: np.random.Generator, discs: int) -> dict:
    goal = np.array([10.0, rng.uniform(-3, 3)])
    obstacles = []
    while len(obstacles) < discs:
        c = rng.uniform([1.0, -4.0], [9.0, 4.0])
        r = rng.uniform(0.3, 1.0)
        if np.hypot(*c) > r + 0.5 and np.hypot(*(c - goal)) > r + 0.5:
            obstacles.append({"x": float(c[0]), "y": float(c[1]), "radius": float(r)})
    return {
        "start": {"x": 0, "y": 0, "theta": float(rng.uniform(-1, 1))},
        "goal": {"x": float(goal[0]), "y": float(goal[1]), "theta": float(rng.uniform(-1, 1))},
        "obstacles": obstacles,
        "robot_radius": 0.1,
    }


@pytest.mark.slow
def test_random_scenes_are_collision_free_where_claimed():
    rng = np.random.default_rng(2026)
    claimed = 0
    for k in range(10):
        problem = Problem.from_dict(_random_scene(rng, 3 + k % 6))
        result = plan(problem)
        if result.status in ("optimal", "feasible"):
            claimed += 1
            dense = _dense_clearance(result, problem)
            assert dense >= 0.0, (k, dense)
            assert 0.0 <= result.assessment.certified_lower_bound <= dense + 1e-9
            assert result.assessment.boundary_heading <= 1e-6
            assert result.cost_effort == pytest.approx(
                independent_effort(result.curve, 0.1), rel=1e-6
            )
        else:
            assert result.violations, "a plan that is not proven must say what fails"
    assert claimed >= 9


LIMITS = [
    {"v_max": 0.8},
    {"omega_max": 0.5},
    {"a_max": 0.4},
    {"wheel_speed_max": 0.7, "track_width": 0.5},
    {"v_max": 1.0, "omega_max": 0.8, "a_max": 0.6},
]


def _rates(drive) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """v, omega and dv/dt of a drive phase on 20 000 inner points, from its power basis."""
    x, y = power_polynomials(drive.curve)
    t = np.linspace(0, drive.duration, 20_001)[1:-1]
    dx, dy, ddx, ddy = x.deriv()(t), y.deriv()(t), x.deriv(2)(t), y.deriv(2)(t)
    v = np.hypot(dx, dy)
    return v, (dx * ddy - ddx * dy) / v**2, (dx * ddx + dy * ddy) / v


@pytest.mark.slow  # 0.5-1 s each: the speed, rate and wheel rows ride their limit in pieces
@pytest.mark.parametrize("limits", LIMITS, ids=[",".join(x) for x in LIMITS])
def test_limits_hold_on_a_dense_grid(seed_problem_dict, limits):
    problem = Problem.from_dict({**seed_problem_dict, "obstacles": [DISC], "limits": limits})
    result = plan(problem)
    assert result.status == "optimal"
    # Every drive piece (one curve, or the pieces of a plan that rides a limit) expanded
    # in the power basis, each on its own dense grid without its ends (at rest, omega is 0/0).
    drives = [p for p in result.phases.items if p.kind == "drive"]
    rates = [_rates(drive) for drive in drives]
    v, omega, accel = (np.concatenate([r[i] for r in rates]) for i in range(3))
    tol = 1 + 1e-6
    if "v_max" in limits:
        assert v.max() <= limits["v_max"] * tol
    if "omega_max" in limits:
        assert np.abs(omega).max() <= limits["omega_max"] * tol
    if "a_max" in limits:
        assert np.abs(accel).max() <= limits["a_max"] * tol
    if "wheel_speed_max" in limits:
        half = limits["track_width"] / 2
        rim = np.maximum(np.abs(v + omega * half), np.abs(v - omega * half))
        assert rim.max() <= limits["wheel_speed_max"] * tol
    assert result.assessment.certified_lower_bound >= 0


def test_optimal_is_no_worse_than_a_feasible_cubic():
    # Moving ends along the line's direction: here the cubic can meet every constraint.
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(6):
        goal = rng.uniform([4, -2], [8, 2])
        heading = math.atan2(goal[1], goal[0])
        base = {
            "start": {"x": 0, "y": 0, "theta": heading, "v": float(rng.uniform(0.5, 1.5))},
            "goal": {
                "x": float(goal[0]),
                "y": float(goal[1]),
                "theta": heading,
                "v": float(rng.uniform(0.5, 1.5)),
            },
        }
        optimal = plan(Problem.from_dict(base))
        assert optimal.status == "optimal"
        for final_time in (optimal.final_time, 0.7 * optimal.final_time, 1.5 * optimal.final_time):
            cubic = plan(Problem.from_dict({**base, "method": "cubic", "final_time": final_time}))
            if cubic.status == "feasible":
                compared += 1
                assert optimal.cost <= cubic.cost + 1e-9
    assert compared >= 6


def test_fixed_and_bounded_final_time(seed_problem_dict):
    fixed = plan(Problem.from_dict({**seed_problem_dict, "final_time": 4.0}))
    assert fixed.status == "optimal" and fixed.final_time == pytest.approx(4.0, abs=1e-12)
    bounded = plan(Problem.from_dict({**seed_problem_dict, "final_time_bounds": [1.0, 3.0]}))
    # The free optimum is near 7.4 s, so the bound is active.
    assert bounded.status == "optimal" and bounded.final_time == pytest.approx(3.0, abs=1e-6)
    assert fixed.cost > plan(Problem.from_dict(seed_problem_dict)).cost


def test_a_final_time_on_its_lower_bound_stays_within_it():
    """Found by fuzzing: a 1 cm hop whose optimum wants less than the 0.1 s lower bound came
    back with T_f 1e-8 s below it (Ipopt relaxes bounds by 1e-8 while it iterates)."""
    hop = {
        "start": {"x": 2.419150198819361, "y": -1.636562321028295, "theta": -2.903760111649416},
        "goal": {"x": 2.409458910681945, "y": -1.6390278705081418, "theta": -2.8924688075126292},
        "final_time_bounds": [0.1, 60.0],
    }
    result = plan(Problem.from_dict(hop))
    assert result.status == "optimal" and result.solver.return_status == "Solve_Succeeded"
    assert result.final_time >= 0.1 and result.final_time == pytest.approx(0.1, abs=1e-9)


@pytest.mark.slow
def test_walled_off_goal_is_reported_not_faked():
    ring = [
        {"x": 5 + 1.6 * math.cos(a), "y": 5 + 1.6 * math.sin(a), "radius": 0.75}
        for a in np.linspace(0, 2 * math.pi, 10, endpoint=False)
    ]
    problem = Problem.from_dict(
        {"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}, "obstacles": ring}
    )
    result = plan(problem)
    assert result.status in ("infeasible", "failed", "timeout")
    assert any(v.constraint.startswith("obstacles.") for v in result.violations)
    assert result.assessment.certified_lower_bound < 0


def test_sparse_samples_are_refined_until_proven(seed_problem_dict):
    problem = Problem.from_dict(
        {**seed_problem_dict, "obstacles": [DISC], "options": {"constraint_samples": 6}}
    )
    result = plan(problem)
    assert result.status == "optimal"
    assert result.assessment.certified_lower_bound >= 0
    assert _dense_clearance(result, problem) >= 0
    assert max(result.options["margins"]) > 0


def test_cache_reuses_solvers_across_problems():
    cache = SolverCache()
    rng = np.random.default_rng(5)
    first = Problem.from_dict(_random_scene(rng, 5))
    second = Problem.from_dict(_random_scene(rng, 6))  # same padded slot count (6)
    plan(first, cache=cache)
    builds = cache.builds
    result = plan(second, cache=cache)
    assert cache.builds == builds
    assert result.solver.build_time_ms == 0.0


@pytest.mark.slow
def test_threads_never_share_a_solver():
    problems = [Problem.from_dict(s) for s in _scenes()[:4]]
    expected = [plan(p).cost for p in problems]
    cache = SolverCache()
    results: dict[int, float] = {}
    errors: list[BaseException] = []

    def work(i: int) -> None:
        try:
            for _ in range(3):
                results[i] = plan(problems[i], cache=cache).cost
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for i, cost in enumerate(expected):
        assert results[i] == pytest.approx(cost, rel=1e-9)


def test_warm_start_from_a_nearby_plan(seed_problem_dict):
    # Moved along the diagonal, the disc leaves both sides equally good, so cold and warm
    # solves agree on the cost whichever side each takes (a warm start keeps its side).
    first = plan(Problem.from_dict({**seed_problem_dict, "obstacles": [DISC]}))
    # 5 cm along each axis: far enough to need a new solve, near enough for the last plan
    # to help (at 10 cm each the cold guess converges as quickly, in 7 iterations).
    moved = {**DISC, "x": 2.55, "y": 2.55}
    moved = Problem.from_dict({**seed_problem_dict, "obstacles": [moved]})
    cold = plan(moved)
    warm = plan(moved, warm_start=first)
    assert warm.status == "optimal"
    # Same optimum up to the disc margins, which each keeps from its own sample placement.
    assert warm.cost == pytest.approx(cold.cost, rel=1e-3)
    assert warm.solver.iterations < cold.solver.iterations


def _reverses(result) -> bool:
    """Whether the heading flips between dense neighbours without the turn rate to do it."""
    t = np.linspace(0, result.final_time, 20_001)
    traj = sample(result.curve, t)
    turned = np.angle(np.exp(1j * np.diff(traj.theta)))
    integrated = 0.5 * (t[1] - t[0]) * (traj.omega[1:] + traj.omega[:-1])
    return bool(np.max(np.abs(np.angle(np.exp(1j * (turned - integrated))))) > 0.3)


def test_turning_back_is_a_loop_not_a_hidden_turn_in_place():
    # The goal lies behind the start heading, on its line: the straight answer would creep
    # forward, stop and drive back, a turn in place the flat cost cannot see.
    problem = Problem.from_dict(
        {
            "start": {"x": 0, "y": 0, "theta": 0},
            "goal": {"x": -3, "y": 0, "theta": math.pi},
            "options": {"turns": "none"},
        }
    )
    result = plan(problem)
    assert result.status == "optimal"
    assert not _reverses(result)
    assert result.cost_effort == pytest.approx(independent_effort(result.curve, 0.1), rel=1e-6)


def test_a_reversing_cubic_is_reported():
    cubic = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0, "v": 1},
                "goal": {"x": 1, "y": 0, "v": 1},
                "method": "cubic",
                "final_time": 10.0,
            }
        )
    )
    assert _reverses(cubic)
    assert cubic.status == "infeasible"
    assert "forward_motion" in {v.constraint for v in cubic.violations}


def test_tiny_discs_get_sane_margins(seed_problem_dict):
    free = plan(Problem.from_dict(seed_problem_dict))
    for radius in (1e-3, 1e-6):
        problem = Problem.from_dict(
            {**seed_problem_dict, "obstacles": [{"x": 2.5, "y": 2.4, "radius": radius}]}
        )
        result = plan(problem)
        assert result.status == "optimal"
        assert max(result.options["margins"]) < 0.5
        assert result.cost < 1.05 * free.cost
        assert _dense_clearance(result, problem) >= 0


def test_warm_start_across_disc_counts_in_one_slot():
    rng = np.random.default_rng(11)
    five = Problem.from_dict(_random_scene(rng, 5))
    six = Problem.from_dict(
        {
            **five.to_dict(),
            "obstacles": [
                *[{"x": d.x, "y": d.y, "radius": d.radius} for d in five.obstacles],
                {"x": 5.0, "y": 8.0, "radius": 0.5},
            ],
        }
    )
    first = plan(five)
    result = plan(six, warm_start=first)
    assert result.status in ("optimal", "feasible")
    assert result.assessment.certified_lower_bound >= 0


def test_time_budget_stops_new_solves():
    ring = [
        {"x": 5 + 1.6 * math.cos(a), "y": 5 + 1.6 * math.sin(a), "radius": 0.75}
        for a in np.linspace(0, 2 * math.pi, 10, endpoint=False)
    ]
    result = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0},
                "goal": {"x": 5, "y": 5},
                "obstacles": ring,
                "options": {"max_wall_time": 0.01, "max_attempts": 20},
            }
        )
    )
    assert result.solver.solves == 1
    assert result.status == "timeout"
    assert result.violations


@pytest.mark.parametrize(
    ("status", "guarded", "goes_on"),
    [
        ("Solve_Succeeded", False, True),
        ("Maximum_Iterations_Exceeded", False, True),
        ("Solve_Succeeded", True, True),
        ("Maximum_Iterations_Exceeded", True, False),
    ],
)
def test_safeguards_go_on_until_a_guarded_solve_fails(status, guarded, goes_on):
    """A curve that reverses gets the safeguards and twice the quadrature nodes, and is
    solved again; but where the safeguards were on and the solve still did not converge,
    more nodes do not help and the line ends (under a turn-rate limit such solves ran to
    Ipopt's cap twice more)."""
    from types import SimpleNamespace

    from planner import planning
    from planner.nlp import Multipliers, SolveResult
    from planner.result import Violation

    problem = Problem.from_dict({"start": {"x": 0, "y": 0}, "goal": {"x": 2, "y": 1}})
    shape = planning.replace(planning.shape_of(problem), speed_floor=guarded)
    x = np.zeros(shape.decision.size)
    windows = planning.place_windows(problem, np.zeros((12, 2)), 12)
    attempt = planning._Attempt(x, None, windows, shape, {})
    assessment = SimpleNamespace(
        violations=(Violation("forward_motion", 3.0),), per_disc_certified=np.zeros(0)
    )
    judged = SimpleNamespace(status="infeasible", assessment=assessment, fooled=False, points=None)
    solved = SolveResult(x + 1.0, 1.0, Multipliers(x, np.zeros(0)), 150, status, False)
    assert planning._refine(problem, attempt, solved, judged) is goes_on
    assert attempt.shape.speed_floor is (guarded or goes_on)
    doubled = 2 * shape.quadrature_intervals
    assert attempt.shape.quadrature_intervals == (
        doubled if goes_on else shape.quadrature_intervals
    )
    assert np.array_equal(attempt.x0, solved.x if goes_on else x)


def test_ipopt_is_made_only_for_a_plan_that_runs_it(seed_problem_dict):
    """Ipopt's solver, most of a build, is made on first use: the fast paths solve the
    exam's problem without it. The plan that first runs Ipopt pays its build, once; a
    warm-up makes it for everyone and bills no plan."""
    from planner.optimal import build
    from planner.planning import plan_optimal, warm_up
    from planner.result import INTERIOR_CONVERGED, NEWTON_CONVERGED

    built = []

    def record(shape):
        built.append(build(shape))
        return built[-1]

    problem = Problem.from_dict(seed_problem_dict)
    cache = SolverCache(builder=record)
    fast = plan(problem, cache=cache)
    assert fast.solver.return_status in (NEWTON_CONVERGED, INTERIOR_CONVERGED)
    assert built and all(c._solver is None for c in built)
    symbolic = sum(c.build_time for c in built)
    assert fast.solver.build_time_ms == pytest.approx(1e3 * symbolic)

    alone = plan_optimal(problem, cache=cache, fast_paths=False)
    assert alone.status == "optimal" and alone.cost == pytest.approx(fast.cost, rel=1e-6)
    made = sum(c.build_time for c in built)
    assert made > symbolic and any(c._solver is not None for c in built)
    assert alone.solver.build_time_ms == pytest.approx(1e3 * (made - symbolic))
    assert plan_optimal(problem, cache=cache, fast_paths=False).solver.build_time_ms == 0.0

    warmed = SolverCache()
    warm_up((0,), cache=warmed)
    assert plan_optimal(problem, cache=warmed, fast_paths=False).solver.build_time_ms == 0.0
    # A warm-up after a plan makes Ipopt's solver in the instances that plan left without.
    later = SolverCache()
    plan(problem, cache=later)
    later.warm_up(later.shapes())
    assert plan_optimal(problem, cache=later, fast_paths=False).solver.build_time_ms == 0.0


#: A goal 2 microns from a disc (docking beside it), from a fuzz of novel scenes.
DOCKED = {
    "start": {"x": 0.0, "y": 0.0, "theta": -0.2732220154753704},
    "goal": {"x": 3.4405055934429405, "y": 4.339338380499014, "theta": -0.7450266158998895},
    "obstacles": [{"x": 3.7471940773425985, "y": 4.056464385725028, "radius": 0.2172215888298549}],
    "robot_radius": 0.2,
}


def test_a_window_at_an_end_keeps_its_margin_under_the_ends_clearance() -> None:
    """A disc's window that reaches the goal has a sample at the goal, whose row is the
    goal's own clearance (2e-6 m here): its margin is at most half of that, so that the
    NLP has a feasible point."""
    from planner import windows

    problem = Problem.from_dict(DOCKED)
    centres = problem.disc_centres
    radii = np.asarray(problem.inflated_radii)
    goal = np.array([DOCKED["goal"]["x"], DOCKED["goal"]["y"]])
    end_gap = float(np.hypot(*(goal - centres[0])) - radii[0])
    assert 0.0 < end_gap < 1e-5
    line = np.linspace([0.0, 0.0], goal, 12)  # a straight guess ending at the goal
    placed = windows.disc_windows(centres, radii, line, 12)
    assert placed.times[0, -1] == 1.0 and 0.0 < placed.margins[0] <= 0.5 * end_gap
    # Without the cap it would have been the chord's margin sqrt(R^2 + l^2 / 4) - R, with
    # l = 1.2 |Z'| (hi - lo) / 11 on this straight line of constant |Z'| = its length.
    lo, hi = placed.times[0, 0], placed.times[0, -1]
    chord = 1.2 * float(np.linalg.norm(goal)) * (hi - lo) / 11
    assert math.sqrt(radii[0] ** 2 + chord**2 / 4) - radii[0] > 10 * end_gap


def test_a_goal_microns_from_a_disc_gets_an_optimal_plan() -> None:
    """It was `feasible` (the NLP had no feasible point: the margin of the disc's window
    exceeded the goal's own clearance) at 12.73; now `optimal`, clear on a dense grid."""
    problem = Problem.from_dict(DOCKED)
    result = plan(problem, cache=SolverCache())
    assert result.status == "optimal" and result.violations == ()
    assert _dense_clearance(result, problem) >= -1e-9
    assert result.cost < 12.5
