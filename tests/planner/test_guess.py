"""Initial guesses: A* on the visibility graph finds shortest paths, and routes keep clear."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner import Problem, guess, plan
from planner.optimal import SolverCache
from planner.planning import plan_optimal
from uniplan.suites import generate


def _dijkstra_lengths(weights: np.ndarray, source: int) -> np.ndarray:
    """Shortest distances from ``source`` by the textbook O(n^2) Dijkstra (the reference)."""
    n = weights.shape[0]
    dist = np.full(n, np.inf)
    dist[source] = 0.0
    done = np.zeros(n, dtype=bool)
    for _ in range(n):
        open_ = np.where(done, np.inf, dist)
        i = int(np.argmin(open_))
        if not np.isfinite(open_[i]):
            break
        done[i] = True
        dist = np.minimum(dist, dist[i] + weights[i])
    return dist


@pytest.mark.parametrize("seed", range(12))
def test_a_star_path_is_a_shortest_path(seed):
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(-5, 5, size=(40, 2))
    lengths = np.linalg.norm(nodes[:, None] - nodes[None], axis=2)
    # A sparse symmetric graph whose weights are at least the edge lengths (as penalised
    # visibility edges are), so the straight-line heuristic is admissible.
    keep = np.triu(rng.uniform(size=lengths.shape) < 0.15, 1)
    keep |= keep.T
    weights = np.where(keep, lengths * rng.choice([1.0, 4.0, 16.0], size=lengths.shape), np.inf)
    weights = np.minimum(weights, weights.T)
    path = guess._shortest_path(lambda i: weights[i], nodes, 0, 1)
    reference = _dijkstra_lengths(weights, 0)[1]
    if not np.isfinite(reference):
        assert path is None
        return
    assert path[0] == 0 and path[-1] == 1
    total = sum(weights[a, b] for a, b in itertools.pairwise(path))
    assert total == pytest.approx(reference, rel=1e-12)


def test_routes_keep_out_of_the_discs():
    """Every route of the standard suites' disc fields clears every inflated disc."""
    for scenario in generate(["random-dense", "narrow"], seed=5, count=4):
        problem = Problem.from_dict(scenario.problem)
        centres = np.array([[d.x, d.y] for d in problem.obstacles]).reshape(-1, 2)
        radii = np.array(problem.inflated_radii)
        routes = guess.polyline_guesses(problem, count=3)
        assert routes, scenario.id
        for route in routes:
            a, b = route[:-1], route[1:]
            # The segments' own test, checked against a dense sampling of each segment.
            u = np.linspace(0.0, 1.0, 2001)[:, None, None]
            points = a[None] + u * (b - a)[None]  # (2001, S, 2)
            gaps = np.linalg.norm(points[..., None, :] - centres, axis=-1) - radii
            assert gaps.min() > 0.0, scenario.id


def test_an_end_at_rest_first_turns_then_loops():
    behind = {"x": -2.0, "y": 1.5, "theta": np.pi}
    at_rest = Problem.from_dict({"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": behind})
    routes = list(guess.iter_routes(at_rest))
    # At rest the robot turns almost in place: the straight route first, then the loops.
    assert len(routes) == 3
    np.testing.assert_array_equal(routes[0], [[0.0, 0.0], [-2.0, 1.5]])
    for loop in routes[1:]:
        assert loop.shape == (3, 2) and loop[1, 0] > 0.0  # a waypoint ahead of the start
    # For Ipopt (turn_at_rest=False), the loops first and the turn after them.
    loops_first = list(guess.iter_routes(at_rest, turn_at_rest=False))
    assert len(loops_first) == 3
    np.testing.assert_array_equal(loops_first[0], routes[1])
    np.testing.assert_array_equal(loops_first[2], routes[0])
    # Straight back there is no side to turn to: only the loops again.
    straight_back = {"x": -3.0, "y": 0.1, "theta": np.pi}  # 1.9 degrees off
    start = {"x": 0.0, "y": 0.0, "theta": 0.0}
    loops_at_rest = guess.iter_routes(Problem.from_dict({"start": start, "goal": straight_back}))
    assert len(list(loops_at_rest)) == 2
    moving = Problem.from_dict(
        {"start": {"x": 0.0, "y": 0.0, "theta": 0.0, "v": 1.0}, "goal": behind}
    )
    loops = list(guess.iter_routes(moving))
    # Moving, it must loop: a waypoint ahead of the start (x > 0), on either side.
    assert len(loops) == 2
    for route in loops:
        assert route.shape == (3, 2) and route[1, 0] > 0.0
    assert loops[0][1, 1] * loops[1][1, 1] < 0.0


def test_the_planner_asks_for_the_turn_only_where_the_fast_paths_solve(monkeypatch):
    asked = []
    real = guess.iter_routes

    def spy(problem, limit=9, *, turn_at_rest=True, graph=None):
        asked.append(turn_at_rest)
        return real(problem, limit, turn_at_rest=turn_at_rest, graph=graph)

    monkeypatch.setattr(guess, "iter_routes", spy)
    start = {"x": 0.0, "y": 0.0, "theta": 0.0}
    # One drive (no turns in place), whose search is what this test is about.
    behind = {
        "start": start,
        "goal": {"x": -2.0, "y": 1.5, "theta": np.pi},
        "options": {"turns": "none"},
    }
    free = plan(Problem.from_dict(behind), cache=SolverCache())
    limited = plan(Problem.from_dict({**behind, "limits": {"v_max": 2.0}}), cache=SolverCache())
    alone = plan_optimal(Problem.from_dict(behind), cache=SolverCache(), fast_paths=False)
    assert asked == [True, True, False]  # the fast paths (limits too) turn at rest; Ipopt loops
    assert free.status == limited.status == alone.status == "optimal"
    assert free.solver.return_status == "Interior_Point_Converged"
    assert limited.solver.return_status == "Interior_Point_Converged"
    assert alone.solver.return_status == "Solve_Succeeded"


@pytest.mark.parametrize("seed", [11, 12])
def test_turn_arounds_at_rest_plan_optimally_from_the_straight_route(seed):
    cache = SolverCache()
    for scenario in generate(["turnaround"], seed=seed, count=6):
        result = plan(Problem.from_dict(scenario.problem), cache=cache)
        assert result.status == "optimal", scenario.id
        assert result.options["guess"] == 0, scenario.id  # the first route did it


@pytest.mark.parametrize("degrees", [0, 5, 10, 20, 45])
def test_goals_behind_a_start_at_rest_are_reached_by_a_loop_without_a_cusp(degrees):
    angle = np.radians(degrees)
    goal = {"x": -3.0 * np.cos(angle), "y": 3.0 * np.sin(angle), "theta": np.pi}
    result = plan(Problem.from_dict({"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": goal}))
    assert result.status == "optimal"
    assert not any(v.constraint == "forward_motion" for v in result.violations)


def test_a_goal_at_rest_reached_straight_back_gets_the_loops_too():
    start = {"x": 0.0, "y": 0.0, "theta": 0.0}  # facing the goal
    goal = {"x": 3.0, "y": 0.05, "theta": np.pi}  # to be reached facing back
    routes = list(guess.iter_routes(Problem.from_dict({"start": start, "goal": goal})))
    assert len(routes) == 2  # a waypoint on either side, before the goal only
    for route in routes:
        assert route.shape == (3, 2)
        assert route[1, 0] > goal["x"]  # it lies beyond the goal, where the path turns back
    assert routes[0][1, 1] * routes[1][1, 1] < 0.0
    sideways = {"x": 3.0, "y": 1.5, "theta": np.pi}  # 0.46 rad off: the turn first
    turns = list(guess.iter_routes(Problem.from_dict({"start": start, "goal": sideways})))
    assert len(turns) == 3 and turns[0].shape == (2, 2)


def test_loops_through_a_disc_are_not_offered():
    # A start at rest facing away from the goal, with discs where the loops' waypoints fall.
    problem = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "goal": {"x": -2.0134, "y": 5.0452, "theta": -2.3624},
        "obstacles": [
            {"x": 2.5601, "y": 2.7641, "radius": 0.5636},
            {"x": 2.7462, "y": -2.1457, "radius": 0.5766},
        ],
    }
    p = Problem.from_dict(problem)
    centres = np.array([[d.x, d.y] for d in p.obstacles])
    radii = np.array(p.inflated_radii)
    for turn_at_rest in (True, False):
        routes = list(guess.iter_routes(p, turn_at_rest=turn_at_rest))
        assert routes
        for route in routes:  # every segment keeps out of every disc
            for a, b in itertools.pairwise(route):
                u = np.linspace(0.0, 1.0, 2001)[:, None]
                points = a + u * (b - a)
                gaps = np.linalg.norm(points[:, None, :] - centres[None], axis=2) - radii
                assert gaps.min() > 0.0
    # Ipopt alone (from the loops first) and the fast path reach the same plan.
    free = plan(p, cache=SolverCache())
    alone = plan_optimal(p, cache=SolverCache(), fast_paths=False)
    assert free.status == alone.status == "optimal"
    assert alone.solver.return_status == "Solve_Succeeded"
    assert alone.cost == pytest.approx(free.cost, rel=1e-3)


def test_a_giant_disc_under_the_trip_is_hugged() -> None:
    """Issue 14: a disc of radius 1e4 m standing 1 m into a 400 m trip. The route over it
    must hug the bump: cost within 3% of the bound min_T (D^2 / T + w_T T) (Cauchy-Schwarz,
    the path being no shorter than D, omega^2 >= 0), not climb a polygon vertex 1.4 km up."""
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "goal": {"x": 400.0, "y": 0.0, "theta": 0.0},
        "obstacles": [{"x": 200.0, "y": -1e4 + 1.0, "radius": 1e4}],
    }
    problem = Problem.from_dict(data)
    result = plan(problem, cache=SolverCache())
    assert result.status == "optimal", result.violations
    trajectory = result.trajectory()
    top = 1.0 + problem.robot_radius
    assert trajectory["y"].max() < top + 1.0
    distance, w_time = 400.0, problem.weights.time
    times = np.linspace(*problem.final_time_bounds, 100_001)
    bound = float(np.min(distance**2 / times + w_time * times))
    assert bound <= result.cost <= 1.03 * bound


@pytest.mark.parametrize("power", [2, 4, 6])
def test_the_time_law_is_flat_topped_from_rest_to_rest(power):
    """u runs from 0 to 1 with u' = (p + 1)/p (1 - |2 tau - 1|^p) (by central differences
    inside), which is zero at both ends and peaks mid-way at law_peak_speed; p = 2 is the
    cubic exactly. With an end that moves the laws are tau^2, 1 - (1 - tau)^2 and tau."""
    tau = np.linspace(0.0, 1.0, 2001)
    u = guess.time_law(tau, True, True, power)
    assert u[0] == pytest.approx(0.0, abs=1e-15) and u[-1] == pytest.approx(1.0, abs=1e-15)
    slope = np.gradient(u, tau)
    expected = (power + 1) / power * (1.0 - np.abs(2.0 * tau - 1.0) ** power)
    np.testing.assert_allclose(slope[1:-1], expected[1:-1], atol=1e-5)
    assert np.all(np.diff(u) > 0.0)
    assert guess.law_peak_speed(True, True, power) == pytest.approx(expected.max())
    if power == 2:
        np.testing.assert_array_equal(u, 3 * tau**2 - 2 * tau**3)
    for rest_start, rest_end, law, peak in (
        (True, False, tau**2, 2.0),
        (False, True, 1 - (1 - tau) ** 2, 2.0),
        (False, False, tau, 1.0),
    ):
        np.testing.assert_allclose(guess.time_law(tau, rest_start, rest_end, power), law)
        assert guess.law_peak_speed(rest_start, rest_end, power) == peak


@pytest.mark.parametrize("power", [2, 6])
def test_with_one_end_at_rest_a_cruising_law_ramps_there_and_cruises_to_the_moving_end(power):
    """The law of a line of pieces, u' = (p + 1)/p (1 - (1 - tau)^p) from rest (mirrored to
    rest): zero at the rest end,
    flat at its peak (p + 1)/p towards the moving end, and with the rest-to-rest profile's
    integral of u'^2, the energy that :func:`planner.guess.guess_time` takes."""
    tau = np.linspace(0.0, 1.0, 200_001)
    ramp = (power + 1) / power * (1.0 - (1.0 - tau) ** power)
    both = np.gradient(guess.time_law(tau, True, True, power, cruise=True), tau)
    for rest_start, expected in ((True, ramp), (False, ramp[::-1])):
        u = guess.time_law(tau, rest_start, not rest_start, power, cruise=True)
        assert u[0] == pytest.approx(0.0, abs=1e-15) and u[-1] == pytest.approx(1.0, abs=1e-15)
        slope = np.gradient(u, tau)
        np.testing.assert_allclose(slope[1:-1], expected[1:-1], atol=1e-5)
        assert abs(slope[0 if rest_start else -1]) < 1e-4  # at rest there
        peak = guess.law_peak_speed(rest_start, not rest_start, power, cruise=True)
        assert peak == pytest.approx((power + 1) / power)
        assert slope[-1 if rest_start else 0] == pytest.approx(peak, rel=1e-4)
        energy = np.sum((slope[1:] ** 2 + slope[:-1] ** 2) / 2 * np.diff(tau))
        assert energy == pytest.approx(
            np.sum((both[1:] ** 2 + both[:-1] ** 2) / 2 * np.diff(tau)), rel=1e-6
        )


def test_the_guess_time_minimises_its_own_laws_cost():
    """T = sqrt(E / w_T) with E = L^2 int u'^2, the minimiser of E / T + w_T T: 1.2 L^2 for the
    cubic (where the robot turns at a rest end), 1.077 L^2 for the flat-topped law; the
    time window clips it."""
    ahead = Problem.from_dict({"start": {"x": 0, "y": 0}, "goal": {"x": 4, "y": 0}})
    behind = Problem.from_dict(
        {"start": {"x": 0, "y": 0, "theta": np.pi}, "goal": {"x": 4, "y": 0}}
    )
    tau = np.linspace(0.0, 1.0, 200_001)
    for problem, power in ((ahead, guess.TIME_LAW_POWER), (behind, guess.TURNING_LAW_POWER)):
        assert guess.law_power(problem) == power
        slope = np.gradient(guess.time_law(tau, True, True, power), tau)
        energy = float(np.sum((slope[1:] ** 2 + slope[:-1] ** 2) / 2 * np.diff(tau)))
        weight = problem.weights.time
        assert guess.guess_time(problem, 4.0) == pytest.approx(4.0 * np.sqrt(energy / weight), 1e-6)
    assert guess.guess_time(ahead, 4.0) == pytest.approx(
        4.0 * np.sqrt(1.0769230769 / ahead.weights.time)
    )
    tight = Problem.from_dict(
        {"start": {"x": 0, "y": 0}, "goal": {"x": 4, "y": 0}, "final_time_bounds": [0.1, 1.0]}
    )
    assert guess.guess_time(tight, 4.0) == 1.0
    limited = Problem.from_dict(
        {"start": {"x": 0, "y": 0}, "goal": {"x": 4, "y": 0}, "limits": {"omega_max": 1.0}}
    )
    assert guess.law_power(limited) == guess.TURNING_LAW_POWER


def test_the_segment_test_is_the_distance_to_each_disc():
    """Against the distance from each centre to the segment by a dense sample of it: clear
    where every disc is farther than its radius (pairs within 1e-3 m of touching, which
    the sample cannot decide, are left out)."""
    rng = np.random.default_rng(3)
    start = rng.uniform(0.0, 10.0, 2)
    ends = rng.uniform(0.0, 10.0, (300, 2))
    centres = rng.uniform(0.0, 10.0, (12, 2))
    radii = rng.uniform(0.2, 1.0, 12)
    clear = guess._segments_clear(start, ends, centres, radii)
    s = np.linspace(0.0, 1.0, 2001)[:, None, None]  # 7 mm apart at most: 3e-5 m off
    along = start + s * (ends - start)  # (samples, S, 2)
    gap = np.linalg.norm(along[:, :, None, :] - centres, axis=3).min(axis=0) - radii  # (S, M)
    decided = np.all(np.abs(gap) > 1e-3, axis=1)
    assert decided.sum() > 50 and 0 < clear[decided].sum() < decided.sum()
    np.testing.assert_array_equal(clear[decided], np.all(gap > 0.0, axis=1)[decided])
