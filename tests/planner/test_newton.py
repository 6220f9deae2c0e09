"""The Newton fast path for problems without constraints, against Ipopt on the same NLP."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planner import Problem, guess, newton, plan
from planner.newton import (
    minimise,
    newton_objective,
    positive_definite_shift,
    solve_positive_definite,
)
from planner.optimal import SolverCache, build
from planner.planning import _bounds, _fit, _parameters, shape_of
from planner.result import INTERIOR_CONVERGED, NEWTON_CONVERGED

SEED = {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": 5.0, "y": 5.0, "theta": 0.0}}
#: Obstacle-free problems the fast path solves: rest to rest, moving ends, a sideways goal,
#: a fixed final time, other weights.
FAST = {
    "seed": SEED,
    "moving start": {
        "start": {"x": 0.0, "y": 0.0, "theta": math.pi / 2, "v": 1.0},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
    },
    "moving both": {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.3, "v": 0.5},
        "goal": {"x": 4.0, "y": -1.0, "theta": -0.2, "v": 0.8},
    },
    "sideways": {
        "start": {"x": 1.0, "y": -2.0, "theta": 1.0},
        "goal": {"x": 3.0, "y": 4.0, "theta": 2.5},
    },
    "fixed time": {**SEED, "final_time": 6.0},
    "weights": {**SEED, "weights": {"omega": 1.0, "time": 3.0}},
}
#: A turn-around: Newton's first step runs mu_0 into its bound, so the interior-point
#: method (which handles bounds) solves it.
TURN_AROUND = {
    "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": -2.0, "y": 1.5, "theta": math.pi},
}


def _nlp(data: dict):
    problem = Problem.from_dict(data)
    shape = shape_of(problem)
    params = _parameters(problem, shape, np.zeros(0), {}, np.zeros((0, shape.disc_samples)))
    x0 = _fit(problem, shape, next(iter(guess.iter_routes(problem))))
    return problem, shape, params, x0


@pytest.mark.parametrize("name", ["seed", "moving both"])
def test_derivatives_match_casadi(name):
    """f, gradient and Hessian in numpy equal those of the CasADi NLP Ipopt solves."""
    _, shape, params, x0 = _nlp(FAST[name])
    compiled = build(shape)
    objective = newton_objective(shape).bind(params)
    rng = np.random.default_rng(3)
    for x in (x0, x0 + 0.05 * rng.standard_normal(x0.size)):
        value, grad, hess = objective.derivatives(x)
        f_ref = float(compiled.solver.get_function("nlp_f")(x, params))
        g_ref = np.asarray(compiled.solver.get_function("nlp_grad_f")(x, params)[1]).ravel()
        upper = np.asarray(compiled.solver.get_function("nlp_hess_l")(x, params, 1.0, []))
        h_ref = np.triu(upper) + np.triu(upper, 1).T
        assert value == pytest.approx(f_ref, rel=1e-13)
        assert objective.value(x) == pytest.approx(f_ref, rel=1e-13)
        np.testing.assert_allclose(grad, g_ref, rtol=0, atol=1e-12 * np.abs(g_ref).max())
        np.testing.assert_allclose(hess, h_ref, rtol=0, atol=1e-12 * np.abs(h_ref).max())


@pytest.mark.parametrize("name", list(FAST))
def test_fast_path_gives_ipopts_plan(name, ipopt_only):
    problem = Problem.from_dict(FAST[name])
    fast = plan(problem, cache=SolverCache())
    slow = ipopt_only(problem)
    assert fast.solver.return_status == NEWTON_CONVERGED
    assert slow.solver.return_status == "Solve_Succeeded"
    assert fast.status == slow.status == "optimal"
    assert fast.solver.objective == pytest.approx(slow.solver.objective, rel=1e-9)
    assert fast.cost == pytest.approx(slow.cost, rel=1e-9)
    assert fast.final_time == pytest.approx(slow.final_time, rel=1e-6)
    np.testing.assert_allclose(fast.curve.points, slow.curve.points, atol=1e-5)
    assert fast.violations == ()
    bounds = fast.warm.multipliers.bounds
    assert bounds.shape == fast.warm.x.shape and not np.any(bounds)


def test_warm_start_from_a_fast_plan():
    first = plan(Problem.from_dict(SEED))
    moved = Problem.from_dict({**SEED, "goal": {"x": 5.2, "y": 4.9, "theta": 0.1}})
    cold = plan(moved)
    warm = plan(moved, warm_start=first)
    assert warm.solver.return_status == cold.solver.return_status == NEWTON_CONVERGED
    assert warm.status == "optimal"
    assert warm.cost == pytest.approx(cold.cost, rel=1e-9)
    assert warm.solver.iterations < cold.solver.iterations


def test_interior_point_where_newton_runs_into_a_bound(ipopt_only):
    problem, shape, params, x0 = _nlp(TURN_AROUND)
    lbx, ubx = _bounds(problem, shape)
    outcome = minimise(newton_objective(shape).bind(params), x0, lbx, ubx)
    assert not outcome.converged and outcome.reason == "bound"
    problem = Problem.from_dict({**TURN_AROUND, "options": {"turns": "none"}})
    result = plan(problem, cache=SolverCache())
    slow = ipopt_only(problem)
    assert result.solver.return_status == INTERIOR_CONVERGED
    assert slow.solver.return_status == "Solve_Succeeded"
    assert result.status == slow.status == "optimal"
    assert result.cost == pytest.approx(slow.cost, rel=1e-8)
    np.testing.assert_allclose(result.curve.points, slow.curve.points, atol=1e-5)


def test_interior_point_where_the_optimum_is_on_a_bound(ipopt_only):
    # Without a time weight the optimum is at the largest final time: a bound is active.
    problem = Problem.from_dict({**SEED, "weights": {"omega": 0.1, "time": 0.0}})
    result = plan(problem, cache=SolverCache())
    assert result.solver.return_status == INTERIOR_CONVERGED
    assert result.final_time == pytest.approx(Problem.from_dict(SEED).final_time_bounds[1])
    assert result.cost == pytest.approx(ipopt_only(problem).cost, rel=1e-7)


def test_fast_paths_without_safeguards_only():
    """Discs and limits have the numpy model (the interior point solves them); a shape with
    the safeguards has none, and Ipopt solves it."""
    with_disc = {**SEED, "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}]}
    with_limit = {**SEED, "limits": {"v_max": 0.8}}
    for data in (with_disc, with_limit):
        problem = Problem.from_dict(data)
        cache = SolverCache()
        result = plan(problem, cache=cache)
        assert result.solver.return_status == INTERIOR_CONVERGED
        with cache.lease(shape_of(problem)) as compiled:
            assert compiled.newton is not None
    with cache.lease(replace(shape_of(problem), speed_floor=True)) as compiled:
        assert compiled.newton is None


def test_newton_stops_at_its_step_limit():
    problem, shape, params, x0 = _nlp(FAST["sideways"])
    lbx, ubx = _bounds(problem, shape)
    outcome = minimise(newton_objective(shape).bind(params), x0, lbx, ubx, max_iterations=1)
    assert not outcome.converged and outcome.reason == "iterations"
    start = minimise(newton_objective(shape).bind(params), x0, np.full_like(x0, 1e3), ubx)
    assert start.reason == "start" and not start.converged


def _first_shift_one_by_one(matrix, first, growth, attempts):
    """The reference: try 0, first, first g, ... in turn."""
    shift = 0.0
    for _ in range(attempts):
        try:
            np.linalg.cholesky(matrix + shift * np.eye(matrix.shape[0]))
            return shift
        except np.linalg.LinAlgError:
            shift = first if shift == 0.0 else shift * growth
    return None


def test_positive_definite_shift_is_the_first_that_factors():
    rng = np.random.default_rng(3)
    checked = 0
    for size in (3, 8, 15):
        for smallest in (-1e3, -2.0, -1e-3, -1e-9, 0.5):
            for growth, first in ((4.0, 1e-10), (8.0, 1e-6), (100.0, 1e-4)):
                basis, _ = np.linalg.qr(rng.normal(size=(size, size)))
                eigenvalues = np.concatenate([[smallest], rng.uniform(0.1, 50.0, size - 1)])
                matrix = (basis * eigenvalues) @ basis.T
                matrix = 0.5 * (matrix + matrix.T)
                expected = _first_shift_one_by_one(matrix, first, growth, 40)
                assert positive_definite_shift(matrix, first, growth, 40) == expected
                assert (expected == 0.0) == (smallest > 0)
                checked += expected is not None
    assert checked > 30  # most have a shift within 40 tries
    too_few = (np.eye(4) * [-1e3, 1, 1, 1], 1e-10, 4.0, 5)
    assert positive_definite_shift(*too_few) is None
    assert positive_definite_shift(np.full((3, 3), np.nan), 1e-4, 100.0, 40) is None


def test_an_eigenvalue_solve_that_fails_leaves_every_shift_to_try(monkeypatch):
    """LAPACK's symmetric eigenvalue solve can fail to converge (LinAlgError): the shifts
    are then tried one by one, with the same answer as when it succeeds."""
    matrix = np.diag([-2.0, 1.0, 3.0])
    expected = positive_definite_shift(matrix, 1e-4, 4.0, 40)

    def fails(_matrix):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(np.linalg, "eigvalsh", fails)
    assert positive_definite_shift(matrix, 1e-4, 4.0, 40) == expected
    assert expected == _first_shift_one_by_one(matrix, 1e-4, 4.0, 40) and expected > 2.0


def test_a_system_singular_to_lu_is_solved_through_its_cholesky_factor(monkeypatch):
    """A barrier system met on a long field: condition near 1e17, a Cholesky factor, and
    an LU whose pivots call it singular (with this machine's LAPACK). The step comes from
    the factor, to the accuracy the condition allows (the exception was a 500 before)."""
    data = json.loads((Path(__file__).parent / "data" / "singular_to_lu.json").read_text())
    system, rhs = np.array(data["system"]), np.array(data["rhs"])
    np.linalg.cholesky(system)  # a factor exists
    step = solve_positive_definite(system, rhs)
    assert np.linalg.norm(system @ step - rhs) <= 1e-9 * np.linalg.norm(rhs)
    # The factor's path, whichever LAPACK: LU made to fail once on a well-posed system.
    lu = np.linalg.solve
    failed: list[bool] = []

    def fails_first(matrix: np.ndarray, b: np.ndarray) -> np.ndarray:
        if not failed:
            failed.append(True)
            raise np.linalg.LinAlgError("Singular matrix")
        return lu(matrix, b)

    monkeypatch.setattr(np.linalg, "solve", fails_first)
    well_posed = np.array([[4.0, 1.0], [1.0, 3.0]])
    solved = solve_positive_definite(well_posed, np.array([1.0, 2.0]))
    np.testing.assert_allclose(solved, [1 / 11, 7 / 11], rtol=1e-14)
    assert failed == [True]


def test_no_newton_where_the_robot_turns_at_rest(monkeypatch):
    assert guess.turns_at_rest(Problem.from_dict(TURN_AROUND))
    assert not guess.turns_at_rest(Problem.from_dict(SEED))
    moving_back = {**TURN_AROUND, "start": {**TURN_AROUND["start"], "v": 1.0}}
    assert not guess.turns_at_rest(Problem.from_dict(moving_back))  # it loops, moving
    goal_back = {"start": SEED["start"], "goal": {"x": 5.0, "y": 5.0, "theta": 3.5}}
    assert guess.turns_at_rest(Problem.from_dict(goal_back))  # arrives facing back at rest
    calls = []
    real = newton.solve

    def spy(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(newton, "solve", spy)
    # One drive: the drives after a turn in place no longer point away from the goal.
    one_drive = {**TURN_AROUND, "options": {"turns": "none"}}
    turned = plan(Problem.from_dict(one_drive), cache=SolverCache())
    assert turned.status == "optimal" and not calls
    assert turned.solver.return_status == INTERIOR_CONVERGED
    plan(Problem.from_dict(SEED), cache=SolverCache())
    assert calls  # Newton still goes first elsewhere
