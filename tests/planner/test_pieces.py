"""Plans of several Bezier pieces joined C2 (planner.pieces, PieceLayout, the pieces' NLP)."""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
import pytest

from benchmarks.reference import multiple_shooting
from benchmarks.scenes import long_field, named_scenes
from planner import Plan, Problem, bezier, guess, pieces, plan, turns
from planner import optimal as pieces_optimal
from planner.nlp import PieceLayout, piece_points
from planner.optimal import SolverCache, build
from planner.phases import Drive
from planner.planning import Budget

MOVING = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.4, "v": 0.6},
    "goal": {"x": 9.0, "y": 1.0, "theta": -0.3, "v": 0.5},
    "obstacles": [{"x": 3.0, "y": 0.6, "radius": 0.5}, {"x": 6.0, "y": 0.2, "radius": 0.6}],
}


@pytest.mark.parametrize("rest", [(True, True), (False, True), (True, False), (False, False)])
@pytest.mark.parametrize("count", [2, 3, 6])
def test_layout_covers_every_index_once(rest: tuple[bool, bool], count: int) -> None:
    layout = PieceLayout(7, count, *rest)
    used: list[int] = [*layout.durations, *layout.mu]
    for j in range(count - 1):
        for part in layout.join(j):
            used += list(range(part.start, part.stop))
    for k in range(count):
        for i in layout.free_points(k):
            where = layout.point(k, i)
            used += list(range(where.start, where.stop))
    assert sorted(used) == list(range(layout.size))


def _random_decision(shape, rng: np.random.Generator) -> np.ndarray:  # type: ignore[no-untyped-def]
    x = rng.normal(size=shape.piecewise.size)
    x[: shape.pieces] = rng.uniform(0.5, 3.0, shape.pieces)
    return x


@pytest.mark.parametrize("scene", [long_field(20.0, 20, 1), MOVING])
def test_joins_are_c2_in_time(scene: dict) -> None:
    """Position, velocity dz/dt and acceleration d2z/dt2 agree on both sides of each join,
    computed from each piece's own Bezier derivatives over its own duration."""
    problem = Problem.from_dict(scene)
    shape = pieces.piece_shape(problem, 4, 2)
    rng = np.random.default_rng(3)
    x = _random_decision(shape, rng)
    p = pieces.problem_vector(problem)
    pts = pieces.points_of(shape, x, p)
    for k in range(shape.pieces - 1):
        end = bezier.evaluate(pts[k], [1.0], 2)[:, 0]
        begin = bezier.evaluate(pts[k + 1], [0.0], 2)[:, 0]
        for order in range(3):
            np.testing.assert_allclose(
                end[order] / x[k] ** order, begin[order] / x[k + 1] ** order, atol=1e-10
            )
    # The plan's own ends: position, and the start speed along the start heading.
    s = problem.start
    start = bezier.evaluate(pts[0], [0.0], 1)[:, 0]
    np.testing.assert_allclose(start[0], [s.x, s.y], atol=1e-12)
    np.testing.assert_allclose(
        start[1] / x[0], [s.v * math.cos(s.theta), s.v * math.sin(s.theta)], atol=1e-12
    )


def test_casadi_points_are_the_numpy_points() -> None:
    problem = Problem.from_dict(MOVING)
    shape = pieces.piece_shape(problem, 3, 2)
    compiled = build(shape)
    x = _random_decision(shape, np.random.default_rng(5))
    p = pieces.problem_vector(problem)
    full_p = np.concatenate([p, np.zeros(shape.parameters.size - p.size)])
    symbolic = np.asarray(compiled.points(x, full_p), dtype=float)
    numeric = np.vstack(pieces.points_of(shape, x, full_p))
    np.testing.assert_allclose(symbolic, numeric, atol=1e-12)
    assert len(piece_points(shape, x, full_p)) == 3


@functools.cache
def _pieces_plan(scene_key: str):  # type: ignore[no-untyped-def]
    scene = {"long": long_field(20.0, 20, 1), "moving": MOVING}[scene_key]
    problem = Problem.from_dict(scene)
    route = next(guess.iter_routes(problem))
    return problem, pieces.plan_pieces(problem, route, SolverCache(), Budget(8, 600.0))


@pytest.mark.slow
@pytest.mark.parametrize("scene_key", ["long", "moving"])
def test_plan_of_pieces_is_safe_and_its_cost_is_its_own(scene_key: str) -> None:
    """An optimal plan of pieces: every disc cleared on a dense grid of every piece, the ends
    met, the solver's objective the accurate cost, and T_f the sum of the durations."""
    problem, made = _pieces_plan(scene_key)
    assert made is not None and made.status == "optimal"
    drives = made.phases.drives
    assert len(drives) >= 2 and made.curve is None
    assert made.phases.final_time == pytest.approx(sum(d.duration for d in drives), rel=1e-12)
    centres = np.array([(d.x, d.y) for d in problem.obstacles])
    radii = np.asarray(problem.inflated_radii)
    for drive in drives:
        z = bezier.evaluate(drive.curve.bezier_points(), np.linspace(0, 1, 4001))[0]
        gap = np.hypot(z[:, None, 0] - centres[:, 0], z[:, None, 1] - centres[:, 1]) - radii
        assert gap.min() >= -1e-9
    assert made.assessment.certified_lower_bound >= 0.0
    assert made.solver.objective == pytest.approx(made.cost, rel=1e-4)
    traj = made.phases.sample(np.array([0.0, made.phases.final_time]))
    assert traj.x[-1] == pytest.approx(problem.goal.x, abs=1e-9)
    assert traj.theta[-1] == pytest.approx(problem.goal.theta, abs=1e-6)
    assert traj.v[0] == pytest.approx(problem.start.v, abs=1e-9)


@pytest.mark.slow
def test_row_bounds_keep_every_given_discs_rows_and_free_the_rest() -> None:
    """Each given disc's sample rows are bounded below by 0, and only the unused slots'
    rows are free. The pieces' blocks of rows differ in length (a rest end has fewer floor
    rows), so each disc's rows are found by value: its clearances computed here from the
    piece's own points at its sample times."""
    problem = Problem.from_dict(long_field(20.0, 40, 1))
    line = pieces.start_line(problem, next(guess.iter_routes(problem)))
    assert line.shape.pieces >= 4
    compiled = build(line.shape)
    assert compiled.derivatives is not None
    params = pieces.parameters(problem, line.shape, line)
    lbg, _ = pieces._row_bounds(
        problem, line.slots, compiled.constraint_count, compiled.derivatives.slot_rows
    )
    g = np.asarray(compiled.solver.get_function("nlp_g")(line.x, params)).ravel()
    centres, radii = problem.disc_centres, np.asarray(problem.inflated_radii)
    samples, given = line.shape.disc_samples, 0
    for k, points in enumerate(pieces.points_of(line.shape, line.x, params)):
        for j, disc in enumerate(line.slots.discs[k]):
            z = bezier.evaluate(points, line.slots.times[k][j])[0]
            radius = radii[disc] + line.slots.margins[k][j]
            expected = np.sum((z - centres[disc]) ** 2, axis=1) - radius**2
            runs = [
                i
                for i in range(g.size - samples + 1)
                if np.allclose(g[i : i + samples], expected, rtol=1e-10, atol=1e-10)
            ]
            assert len(runs) == 1, (k, j)
            assert np.all(lbg[runs[0] : runs[0] + samples] == 0.0), (k, j)
            given += 1
    unused = line.shape.pieces * line.shape.slots - given
    assert np.sum(np.isneginf(lbg)) == samples * unused


@pytest.mark.slow
def test_pieces_rescue_a_field_one_curve_cannot_follow() -> None:
    """A 30 m field of 64 discs where one curve finds no safe plan (the planner used to
    return the polyline fallback, stopping at each corner: cost 67.8): the plan is now of
    pieces, optimal, certified, and cheaper than the route fallback."""
    problem = Problem.from_dict(long_field(30.0, 64, 1))
    made = plan(problem)
    assert made.status == "optimal", made.options
    assert made.options["pieces"] >= 2 and "fallback" not in made.options
    assert all(isinstance(p, Drive) for p in made.phases.items)
    assert made.assessment.certified_lower_bound >= 0.0
    from planner.fallback import along_route

    route_plan = along_route(problem, made)
    assert route_plan is not None and made.cost < route_plan.cost


@pytest.mark.slow
def test_the_issues_corridor_is_optimal_with_the_default_options() -> None:
    """Issue 13's corridor: infeasible with the defaults when the issue was filed (optimal
    at 40.857 only with 20 attempts); optimal with the defaults now, within 3% of that
    cost, and certified, whether as one curve or in pieces (one curve since the guesses'
    flat-topped time law; pieces before)."""
    from tests.planner.test_fallback import CLUTTERED

    data = {key: value for key, value in CLUTTERED.items() if key != "options"}
    made = plan(Problem.from_dict(data))
    assert made.status == "optimal"
    assert made.assessment.certified_lower_bound >= 0.0
    assert made.cost <= 1.03 * 40.857


def test_near_discs_counts_discs_closer_than_their_radius() -> None:
    """Discs beside a straight 10 m route at clearances 0.5 R, 0.9 R (near) and 1.2 R, 3 R
    (not near), R the inflated radius 0.6 m: two near, two pieces (the least), and pieces
    are not tried first."""
    clearances = [0.3, 0.54, 0.72, 1.8]
    obstacles = [
        {"x": 2.0 + 2.0 * i, "y": 0.6 + c, "radius": 0.5} for i, c in enumerate(clearances)
    ]
    problem = Problem.from_dict(
        {
            "start": {"x": 0, "y": 0},
            "goal": {"x": 10, "y": 0},
            "obstacles": obstacles,
            "robot_radius": 0.1,
        }
    )
    route = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert pieces.near_discs(problem, route) == 2
    assert pieces.piece_count(problem, route) == 2
    assert pieces.order(problem, route) == "curve_first"
    assert pieces.order(problem, None) == "curve_first"


@pytest.mark.parametrize(
    ("near", "expected"),
    [(6, "curve_first"), (7, "quick_curve_first"), (9, "quick_curve_first"), (10, "pieces_first")],
)
def test_the_discs_near_the_route_set_when_pieces_are_tried(near: int, expected: str) -> None:
    """``near`` discs 0.3 m from a straight 40 m route (within their inflated radius 0.6 m),
    and three far off it."""
    near_ones = [{"x": 2.0 + 4.0 * i, "y": 0.9, "radius": 0.5} for i in range(near)]
    far_ones = [{"x": 5.0 * i, "y": 8.0, "radius": 0.5} for i in range(3)]
    problem = Problem.from_dict(
        {
            "start": {"x": 0, "y": 0},
            "goal": {"x": 40, "y": 0},
            "obstacles": near_ones + far_ones,
            "robot_radius": 0.1,
        }
    )
    route = np.array([[0.0, 0.0], [40.0, 0.0]])
    assert pieces.near_discs(problem, route) == near
    assert pieces.order(problem, route) == expected


@pytest.mark.slow
def test_a_curve_that_fails_its_fast_paths_gives_way_to_pieces_at_once() -> None:
    """A 20 m field whose route passes 9 discs: one curve from the route, with the fast paths
    only, crosses a disc it cannot be refined off; pieces follow at once and are optimal,
    in three solves."""
    problem = Problem.from_dict(long_field(20.0, 20, 11))
    assert pieces.order(problem, next(guess.iter_routes(problem))) == "quick_curve_first"
    made = plan(problem)
    assert made.status == "optimal" and made.options["pieces"] >= 2
    assert made.solver.solves <= 3
    assert made.assessment.certified_lower_bound >= 0.0


@pytest.mark.slow
def test_a_quick_curve_left_unfinished_is_solved_again_with_ipopt(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Where the curve's fast paths stop short and pieces give nothing, the route's curve is
    solved again from the start with Ipopt in the chain; the quick look's empty solves are
    not charged."""
    from planner import planning

    problem = Problem.from_dict(long_field(20.0, 20, 27))
    calls: list[tuple[int, bool]] = []
    real = planning._follow

    def spy(problem, attempt, guess_index, bounds, budget, cache, chain):  # type: ignore[no-untyped-def]
        calls.append((guess_index, chain.ipopt))
        return real(problem, attempt, guess_index, bounds, budget, cache, chain)

    monkeypatch.setattr(planning, "_follow", spy)
    monkeypatch.setattr(planning.pieces, "plan_pieces", lambda *args, **kwargs: None)
    made = plan(problem)
    assert calls[:2] == [(0, False), (0, True)]
    assert made.solver.return_status != planning.FAST_PATHS_ONLY


@pytest.mark.slow
def test_a_quick_curve_that_is_optimal_is_the_plan_in_one_solve() -> None:
    """A 20 m field whose route passes 9 discs, where the curve's fast paths find the
    optimum: no pieces, no Ipopt, one solve."""
    problem = Problem.from_dict(long_field(20.0, 20, 5))
    assert pieces.order(problem, next(guess.iter_routes(problem))) == "quick_curve_first"
    made = plan(problem)
    assert made.status == "optimal" and "pieces" not in made.options
    assert made.solver.solves == 1 and made.solver.return_status == "Interior_Point_Converged"


def test_more_pieces_grow_by_half_within_the_counts() -> None:
    assert pieces.more_pieces(3) == (5, 8)
    assert pieces.more_pieces(4) == (6, 10)
    assert pieces.more_pieces(12) == (16,)
    assert pieces.more_pieces(16) == ()


@pytest.mark.slow
def test_a_line_that_stalls_gives_way_to_more_pieces_before_ipopt(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A 20 m field whose route passes 9 discs: its line of three pieces stalls in the
    interior point; five pieces are optimal there, with Ipopt never run, and cheaper than
    the best single curve the planner finds there (46.564)."""
    problem = Problem.from_dict(long_field(20.0, 20, 27))
    route = next(guess.iter_routes(problem))
    assert pieces.piece_count(problem, route) == 3

    def no_ipopt(*args: object, **kwargs: object) -> None:
        raise AssertionError("Ipopt ran")

    monkeypatch.setattr(pieces_optimal, "solve", no_ipopt)
    made = pieces.plan_pieces(problem, route, SolverCache(), Budget(problem.options.max_attempts))
    assert made is not None and made.status == "optimal"
    assert made.options["pieces"] == 5
    assert made.assessment.certified_lower_bound >= 0.0
    assert made.cost < 46.5


@pytest.mark.parametrize(
    "limits",
    [
        {"v_max": 0.8, "omega_max": 0.8},
        {"a_max": 0.5},
        {"wheel_speed_max": 1.0, "track_width": 0.4},
    ],
)
def test_pieces_under_limits_are_the_interior_points_and_hold_them_everywhere(
    limits: dict,
) -> None:
    """A long field under limits plans in pieces on the interior point (Ipopt only its
    fallback); on a dense grid of the whole plan every limit holds and every disc is
    cleared, and each certified peak bounds the grid's peak."""
    from planner.result import INTERIOR_CONVERGED

    problem = Problem.from_dict({**long_field(20.0, 20, 0), "limits": limits})
    made = plan(problem, cache=SolverCache())
    assert made.status == "optimal" and len(made.phases.drives) >= 2
    assert made.solver.return_status == INTERIOR_CONVERGED
    # Its limits start under their bounds (pieces.FIRST_LIMIT_SCALE): the first solve holds
    # them between its samples too, with no second solve to tighten them.
    assert made.solver.solves == 1
    bounded = [name for name in limits if name != "track_width"]
    assert made.options["limit_scale"] == dict.fromkeys(bounded, pieces.FIRST_LIMIT_SCALE)
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    track = limits.get("track_width", 0.0)
    peaks = {
        "v_max": traj.v.max(),
        "omega_max": np.abs(traj.omega).max(),
        "a_max": np.abs(traj.accel).max(),
        "wheel_speed_max": (np.abs(traj.v) + 0.5 * track * np.abs(traj.omega)).max(),
    }
    for name, bound in limits.items():
        if name == "track_width":
            continue
        certified = made.assessment.limit_margins[name]["certified_peak"]
        assert peaks[name] <= bound * (1 + 1e-6)
        assert certified >= peaks[name] - 1e-9
    centres = np.array([(d.x, d.y) for d in problem.obstacles])
    gap = np.hypot(traj.x[:, None] - centres[:, 0], traj.y[:, None] - centres[:, 1])
    assert (gap - np.asarray(problem.inflated_radii)).min() >= -1e-9


@pytest.mark.slow
@pytest.mark.parametrize("speed", [0.79, 0.8], ids=["near", "at"])
def test_a_moving_end_at_or_near_the_speed_limit_gets_an_optimal_plan(
    monkeypatch: pytest.MonkeyPatch, speed: float
) -> None:
    """A start at or just under v_max on a long field: the speed row at the start stands
    a little inside the curve (limit_rows.shift_speed_rows). At the bound the row had
    no interior, and a tightening under the end's speed left no point at all: the plan
    took 30 solves and 45 s and fell back to the route (cost 52.4 against 49.7). The first
    solve's scale is the end's speed over the bound (at 0.98 it came out 0.5% dearer),
    and later tightenings may go below it."""
    data = {**long_field(20.0, 20, 0), "limits": {"v_max": 0.8}}
    data["start"] = {**data["start"], "v": speed}
    problem = Problem.from_dict(data)
    assert pieces.first_limit_scales(problem) == {"v_max": speed / 0.8}
    assert pieces.end_speed_floor(problem, "v_max") == 0.0
    made = plan(problem, cache=SolverCache())
    assert made.status == "optimal" and made.violations == ()
    assert "fallback" not in made.options and made.solver.solves <= 4
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    assert traj.v[0] == pytest.approx(speed) and traj.v.max() <= 0.8 * (1 + 1e-6)
    assert made.assessment.limit_margins["v_max"]["certified_peak"] >= traj.v.max() - 1e-12
    monkeypatch.setattr(pieces, "first_limit_scales", lambda problem: {})
    unscaled = plan(problem, cache=SolverCache())
    assert unscaled.status == "optimal" and made.cost <= 1.005 * unscaled.cost


@pytest.mark.slow
def test_a_goal_that_arrives_moving_on_a_long_field_is_guessed_cruising() -> None:
    """A goal reached at 0.97 v_max on a 30 m, 40-disc field (a route of 30.9 m). The
    line's guess ramps up from rest and cruises on to the goal (the cruising time law,
    whose peak 7/6 L / T meets v_max: 45 s, where u = tau^2 peaks at 2 L / T and guesses
    the time window's 60 s for a trip of 40 s), and its plan is optimal in a few solves
    (docs/benchmarks.md has the figures before and after)."""
    data = {**long_field(30.0, 40, 0), "limits": {"v_max": 0.8}}
    data["goal"] = {**data["goal"], "v": 0.97 * 0.8}
    problem = Problem.from_dict(data)
    line = pieces.start_line(problem, next(guess.iter_routes(problem)))
    assert line.x[: line.shape.pieces].sum() == pytest.approx(45.0, abs=1.0)  # was 60 s
    made = plan(problem, cache=SolverCache())
    assert made.status == "optimal" and made.violations == ()
    assert "fallback" not in made.options and made.solver.solves <= 3
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    assert traj.v[-1] == pytest.approx(0.97 * 0.8) and traj.v.max() <= 0.8 * (1 + 1e-6)
    centres = np.array([(d.x, d.y) for d in problem.obstacles])
    gap = np.hypot(traj.x[:, None] - centres[:, 0], traj.y[:, None] - centres[:, 1])
    assert (gap - np.asarray(problem.inflated_radii)).min() >= -1e-9


def _one_curve_plan(problem: Problem) -> Plan:
    """The plan without pieces along its curve (``options.ride_limits`` "none")."""
    options = replace(problem.options, ride_limits="none")
    return plan(replace(problem, options=options), cache=SolverCache())


@pytest.mark.slow
@pytest.mark.parametrize(
    "limits", [{"v_max": 0.8}, {"wheel_speed_max": 0.7, "track_width": 0.3}], ids=["v", "wheels"]
)
def test_a_curve_that_rides_a_limit_becomes_pieces_within_1_percent_of_the_optimum(
    limits: dict,
) -> None:
    """The exam's problem with its disc: one curve touches the bound and stays 2-3% above
    the dense multiple-shooting optimum, which rides it; the pieces fitted to the curve
    come within 1%, optimal, with every limit and the disc holding on a dense grid."""
    problem = Problem.from_dict({**named_scenes()["seed + 1 disc"], "limits": limits})
    curve = _one_curve_plan(problem)
    made = plan(problem, cache=SolverCache())
    assert curve.status == "optimal" and curve.curve is not None
    assert made.status == "optimal" and made.options["pieces"] == pieces.LIMIT_PIECES
    assert made.solver.solves > curve.solver.solves  # the pieces' solves are billed
    reference = multiple_shooting(problem, made)
    assert reference.status == "ok"
    assert curve.cost > 1.015 * reference.cost
    assert reference.cost * (1 - 1e-3) <= made.cost <= 1.01 * reference.cost
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    half = 0.5 * limits.get("track_width", 0.0)
    name = next(n for n in limits if n != "track_width")
    peak = (np.abs(traj.v) + half * np.abs(traj.omega)).max()
    assert peak <= limits[name] * (1 + 1e-6)
    assert peak >= 0.99 * limits[name]  # it rides the bound
    disc = problem.obstacles[0]
    gap = np.hypot(traj.x - disc.x, traj.y - disc.y) - problem.inflated_radii[0]
    assert gap.min() >= -1e-9
    assert made.assessment.certified_lower_bound >= 0.0


def test_an_acceleration_bound_keeps_the_one_curve(monkeypatch: pytest.MonkeyPatch) -> None:
    """dv/dt binds at the ends of a drive, not over a stretch: the check runs on the curve,
    finds no ridden limit, and no pieces are tried."""
    problem = Problem.from_dict({**named_scenes()["seed + 1 disc"], "limits": {"a_max": 0.5}})
    tried: list[int] = []
    checked: list[bool] = []
    real_along, real_rides = pieces.along_curve, pieces.rides_limits

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        tried.append(1)
        return real_along(*args, **kwargs)

    def rides(*args, **kwargs):  # type: ignore[no-untyped-def]
        checked.append(real_rides(*args, **kwargs))
        return checked[-1]

    monkeypatch.setattr(pieces, "along_curve", counted)
    monkeypatch.setattr(pieces, "rides_limits", rides)
    made = plan(problem, cache=SolverCache())
    assert made.status == "optimal" and made.curve is not None
    assert made.assessment.limit_margins["a_max"]["margin"] <= 0.01 * 0.5  # it binds
    assert checked == [False] and tried == []


def test_a_fixed_final_time_keeps_the_one_curve() -> None:
    """With T_f fixed the pieces' time row is an equality, which the interior point does not
    take: the plan is the one curve's, in its solves."""
    data = {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 5, "y": 1, "theta": 0},
        "limits": {"wheel_speed_max": 0.8, "track_width": 0.3},
        "final_time": 7.5,
    }
    made = plan(Problem.from_dict(data), cache=SolverCache())
    one = _one_curve_plan(Problem.from_dict(data))
    rim = made.assessment.limit_margins["wheel_speed_max"]
    assert made.status == "optimal" and made.curve is not None
    assert rim["margin"] <= 0.01 * rim["bound"]  # the wheel limit binds
    assert made.solver.solves == one.solver.solves
    assert made.cost == one.cost


@pytest.mark.slow
def test_a_piece_within_reach_of_every_disc_has_no_slot_to_spare() -> None:
    """64 small discs in a cluster the route skirts (the most a problem may have): the
    pieces along the curve are each given all of them, with no slot to spare, and the plan
    is proven clear of every one."""
    angles = np.linspace(0.0, 20.0, 64)
    discs = [
        {"x": 3.0 + 0.05 * k * math.cos(a), "y": 0.3 + 0.05 * k * math.sin(a), "radius": 0.01}
        for k, a in enumerate(angles)
    ]
    data = {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 6, "y": 0, "theta": 0},
        "obstacles": discs,
        "limits": {"v_max": 0.5},
    }
    made = plan(Problem.from_dict(data), cache=SolverCache())
    assert made.status == "optimal"
    assert made.assessment.certified_lower_bound >= 0.0
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 20001))
    centres = np.array([(d["x"], d["y"]) for d in discs])
    gap = np.hypot(traj.x[:, None] - centres[:, 0], traj.y[:, None] - centres[:, 1]) - 0.01
    assert gap.min() >= 0.0


@pytest.mark.slow
def test_a_turned_plan_keeps_its_turn_and_rides_the_limit_in_pieces() -> None:
    """A goal behind the start under v_max: the turn in place at the start is kept, and
    the drive after it becomes pieces, cheaper, the plan's phases tiling [0, T_f]."""
    data = {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "goal": {"x": -2.1765, "y": 1.7793, "theta": math.pi},
        "limits": {"v_max": 0.8},
    }
    problem = Problem.from_dict(data)
    curve = _one_curve_plan(problem)
    made = plan(problem, cache=SolverCache())
    kinds = [p.kind for p in made.phases.items]
    assert made.status == "optimal"
    assert kinds[0] == "turn" and kinds[1:] == ["drive"] * pieces.LIMIT_PIECES
    assert made.options["turns_in_place"] == curve.options["turns_in_place"]
    turn, before = made.phases.items[0], curve.phases.items[0]
    assert (turn.duration, turn.x, turn.y) == (before.duration, before.x, before.y)
    np.testing.assert_array_equal(turn.theta, before.theta)
    assert made.cost < curve.cost
    clock = 0.0
    for phase in made.phases.items:
        assert phase.start_time == pytest.approx(clock, abs=1e-12)
        clock += phase.duration
    assert clock == pytest.approx(made.final_time, rel=1e-12)
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    assert traj.v.max() <= 0.8 * (1 + 1e-6)
    end = traj.x[-1], traj.y[-1], traj.theta[-1]
    assert end == pytest.approx((-2.1765, 1.7793, math.pi), abs=1e-9)


def test_pieces_along_a_curve_past_the_deadline_make_the_plan_a_timeout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Where no time is left for them, the one curve is returned as a search cut short."""
    problem = Problem.from_dict({**named_scenes()["seed + 1 disc"], "limits": {"v_max": 0.8}})
    monkeypatch.setattr(turns, "wall_left", lambda problem, stats: 0.0)
    made = plan(problem, cache=SolverCache())
    assert made.status == "timeout" and made.curve is not None
    assert made.violations == ()


def test_a_line_without_ipopt_builds_no_warm_shape() -> None:
    """The pieces along a curve solve twice, the second time warm, on the interior point
    alone: a warm shape differs from the cold one only in Ipopt's options, so one build
    of the pieces serves both (the warm solve's multipliers go to the interior point)."""
    problem = Problem.from_dict({**named_scenes()["seed + 1 disc"], "limits": {"v_max": 0.8}})
    cache = SolverCache()
    made = plan(problem, cache=cache)
    assert made.status == "optimal" and made.options["pieces"] == pieces.LIMIT_PIECES
    assert made.solver.solves >= 4  # the one curve's two, then the pieces' two
    shapes = [shape for shape in cache.shapes() if shape.pieces > 1]
    assert len(shapes) == 1 and not shapes[0].warm


def _guess_without_cruise(monkeypatch: pytest.MonkeyPatch) -> None:
    """Lines of pieces guessed with the single curves' time law (no cruise)."""
    time_law, peak_speed = guess.time_law, guess.law_peak_speed
    monkeypatch.setattr(
        guess, "time_law", lambda tau, a, b, p, cruise=False: time_law(tau, a, b, p)
    )
    monkeypatch.setattr(guess, "law_peak_speed", lambda a, b, p, cruise=False: peak_speed(a, b, p))


@pytest.mark.slow
def test_a_line_far_over_a_limit_gives_way_to_more_pieces(monkeypatch: pytest.MonkeyPatch) -> None:
    """A start at 0.97 v_max on a 64-disc field: the first line's 4 pieces overshoot v_max
    by 6.3% between their samples. Tightened by 1.5 times that, the line's plan cruised at
    0.887 v_max (49.67); past RESAMPLE_EXCESS the line goes on to more pieces instead,
    which need only a few percent and cost 13% less. The line is guessed as it was before
    its time law cruised (u = 1 - (1 - tau)^2 from the moving start), whose 4 pieces now
    overshoot by less than RESAMPLE_EXCESS."""
    data = {**long_field(20.0, 64, 0), "limits": {"v_max": 0.8}}
    data["start"] = {**data["start"], "v": 0.97 * 0.8}
    problem = Problem.from_dict(data)
    _guess_without_cruise(monkeypatch)
    made = plan(problem, cache=SolverCache())
    assert made.status == "optimal" and made.violations == ()
    assert made.options["pieces"] > 4 and made.options["limit_scale"]["v_max"] > 0.95
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    assert traj.v.max() <= 0.8 * (1 + 1e-6)
    monkeypatch.setattr(pieces, "RESAMPLE_EXCESS", math.inf)
    tightened = plan(problem, cache=SolverCache())
    assert tightened.status == "optimal" and tightened.options["pieces"] == 4
    assert made.cost < 0.9 * tightened.cost


@pytest.mark.slow
def test_a_paused_line_resumes_where_more_pieces_give_no_plan(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The same start at 0.97 v_max: where the lines of more pieces give nothing, the
    paused 4-piece line goes on from its tightened bound with the interior point, before
    Ipopt takes the first line's NLPs, and ends optimal (guessed as in the test before)."""
    data = {**long_field(20.0, 64, 0), "limits": {"v_max": 0.8}}
    data["start"] = {**data["start"], "v": 0.97 * 0.8}
    problem = Problem.from_dict(data)
    _guess_without_cruise(monkeypatch)
    plan_line = pieces._plan_line
    seen: list[tuple[int, bool]] = []

    def fewer_pieces_only(problem, line, cache, budget, chain):
        seen.append((line.shape.pieces, chain.ipopt))
        return None if line.shape.pieces > 4 else plan_line(problem, line, cache, budget, chain)

    monkeypatch.setattr(pieces, "_plan_line", fewer_pieces_only)
    made = plan(problem, cache=SolverCache())
    assert seen[:4] == [(4, False), (6, False), (10, False), (4, False)]
    assert made.status == "optimal" and made.options["pieces"] == 4
    assert made.options["limit_scale"]["v_max"] < 0.9  # tightened by 1.5 times 6.3%
    assert made.solver.return_status == "Interior_Point_Converged"
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    assert traj.v.max() <= 0.8 * (1 + 1e-6)
