"""The interior-point fast path for problems with discs, against Ipopt on the same NLP."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from planner import Problem, bezier, guess, interior, plan, planning
from planner.nlp import Multipliers, Nlp
from planner.optimal import SolverCache, build
from planner.planning import _bounds, _fit, _parameters, _points_of, shape_of
from planner.result import INTERIOR_CONVERGED
from planner.windows import DiscWindows, place_windows

SEED = {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": 5.0, "y": 5.0, "theta": 0.0}}
DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}
#: Problems with discs that the fast path solves and that end in Ipopt's local minimum.
WITH_DISCS = {
    "one disc": {**SEED, "obstacles": [DISC]},
    "three discs": {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "goal": {"x": 10.0, "y": 2.0, "theta": 0.0},
        "obstacles": [
            {"x": 3.0, "y": 0.5, "radius": 0.8},
            {"x": 6.0, "y": 2.5, "radius": 0.6},
            {"x": 8.0, "y": 0.0, "radius": 0.5},
        ],
    },
    "moving start": {
        "start": {"x": 0.0, "y": 0.0, "theta": math.pi / 2, "v": 1.0},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
        "obstacles": [DISC],
    },
    "fixed time": {**SEED, "obstacles": [DISC], "final_time": 7.0},
}


def _nlp(data: dict, straight: bool = False):
    """The first NLP the planner solves for ``data``, with its start point."""
    problem = Problem.from_dict(data)
    shape = shape_of(problem)
    if straight:  # a start that crosses the discs
        s, g = problem.start, problem.goal
        route = np.array([[s.x, s.y], [g.x, g.y]])
    else:
        route = next(iter(guess.iter_routes(problem)))
    x0 = _fit(problem, shape, route)
    windows = place_windows(problem, _points_of(problem, shape, x0), shape.disc_samples)
    params = _parameters(problem, shape, windows.margins, {}, windows.times)
    lbx, ubx = _bounds(problem, shape)
    return problem, shape, params, x0, lbx, ubx


_compiled = functools.cache(build)


def _bound(shape, params, lbx, ubx) -> Nlp:
    """The NLP of one problem, on a solver built once per shape for these tests."""
    return Nlp(_compiled(shape), params, lbx, ubx)


@pytest.mark.parametrize("name", list(WITH_DISCS))
def test_fast_path_gives_ipopts_plan(name, ipopt_only):
    problem = Problem.from_dict(WITH_DISCS[name])
    fast = plan(problem, cache=SolverCache())
    slow = ipopt_only(problem)
    assert fast.solver.return_status == INTERIOR_CONVERGED
    assert slow.solver.return_status == "Solve_Succeeded"
    assert fast.status == slow.status == "optimal"
    assert fast.cost == pytest.approx(slow.cost, rel=1e-7)
    assert fast.final_time == pytest.approx(slow.final_time, rel=1e-5)
    np.testing.assert_allclose(fast.curve.points, slow.curve.points, atol=1e-4)
    assert fast.violations == ()
    assert fast.assessment.certified_lower_bound >= 0.0


@pytest.mark.parametrize(
    ("name", "straight"),
    [("one disc", False), ("three discs", False), ("fixed time", False), ("three discs", True)],
)
def test_solution_meets_the_kkt_conditions_of_the_casadi_nlp(name, straight):
    """Checked with CasADi's own functions of the NLP, from the planner's start and from a
    straight line through the discs (not through the one disc: that start is symmetric, and
    the line search stops there, which the fallback test covers)."""
    _, shape, params, x0, lbx, ubx = _nlp(WITH_DISCS[name], straight)
    solved = interior.solve(_bound(shape, params, lbx, ubx), x0)
    assert solved.converged, solved.status
    compiled = build(shape)
    x = solved.x
    g = np.asarray(compiled.solver.get_function("nlp_g")(x, params)).ravel()
    jac_g = np.asarray(compiled.solver.get_function("nlp_jac_g")(x, params)[1])
    grad_f = np.asarray(compiled.solver.get_function("nlp_grad_f")(x, params)[1]).ravel()
    f = float(compiled.solver.get_function("nlp_f")(x, params))
    assert solved.f == pytest.approx(f, rel=1e-12)
    assert g.min() >= -1e-8  # every disc row holds
    # Stationarity in CasADi's convention: grad f + J^T lam_g + lam_x = 0.
    residual = grad_f + jac_g.T @ solved.multipliers.constraints + solved.multipliers.bounds
    assert np.abs(residual).max() <= 1e-6 * max(1.0, np.abs(grad_f).max())
    # Complementarity: a row with a multiplier is active.
    assert np.abs(solved.multipliers.constraints * g).max() <= 1e-6
    assert np.all(x >= lbx - 1e-12) and np.all(x <= ubx + 1e-12)
    assert np.any(solved.multipliers.constraints < -1e-3)  # a disc is active at the optimum
    if straight:
        start_rows = np.asarray(compiled.solver.get_function("nlp_g")(x0, params)).ravel()
        assert start_rows.min() < 0.0  # it really started inside a disc


def assert_ipopt_warm_started_stops_at_once(nlp: Nlp, solved, rel: float = 1e-9) -> None:
    """Ipopt on ``nlp``'s warm shape, started at a fast solve's point and multipliers, is
    already at the optimum: it ends within 3 iterations at the same objective."""
    warm = build(planning.replace(nlp.shape, warm=True))
    result = warm.solver(
        x0=solved.x,
        p=nlp.params,
        lbx=nlp.lbx,
        ubx=nlp.ubx,
        lbg=0.0,
        ubg=np.inf,
        lam_x0=solved.multipliers.bounds,
        lam_g0=solved.multipliers.constraints,
    )
    stats = warm.solver.stats()
    assert stats["return_status"] == "Solve_Succeeded"
    assert stats["iter_count"] <= 3
    assert float(result["f"]) == pytest.approx(solved.f, rel=rel)


def test_ipopt_warm_started_from_its_multipliers_stops_at_once():
    """The multipliers are CasADi's: Ipopt started from them is already at the optimum."""
    _, shape, params, x0, lbx, ubx = _nlp(WITH_DISCS["one disc"])
    nlp = _bound(shape, params, lbx, ubx)
    solved = interior.solve(nlp, x0)
    assert solved.converged
    assert_ipopt_warm_started_stops_at_once(nlp, solved)


@pytest.mark.parametrize(
    ("data", "solves"),
    [
        (WITH_DISCS["one disc"], 1),
        ({**WITH_DISCS["one disc"], "limits": {"v_max": 0.8}}, 2),  # the limit rows too
    ],
)
def test_a_failed_fast_solve_falls_back_to_ipopt(ipopt_only, monkeypatch, data, solves):
    # Pieces along a curve that rides v_max take the fast paths only: not this test's.
    problem = Problem.from_dict({**data, "options": {"ride_limits": "none"}})
    slow = ipopt_only(problem)
    real = interior.solve

    def stopped(*args, **kwargs):
        return real(*args, **{**kwargs, "max_iterations": 2})

    monkeypatch.setattr(interior, "solve", stopped)
    result = plan(problem, cache=SolverCache())
    assert result.solver.return_status == "Solve_Succeeded"
    assert result.status == "optimal"
    assert result.cost == pytest.approx(slow.cost, rel=1e-12)
    # Ipopt solved from the same start, and the two fast-path iterations count as well.
    assert result.solver.solves == slow.solver.solves == solves
    assert result.solver.iterations == slow.solver.iterations + 2 * solves


def test_a_warm_start_without_discs_is_a_cold_start():
    """No disc rows means no multipliers to start from: the bounds-only barrier is used."""
    _, shape, params, x0, lbx, ubx = _nlp(
        {"start": SEED["start"], "goal": {"x": -2.0, "y": 1.5, "theta": math.pi}}
    )
    nlp = _bound(shape, params, lbx, ubx)
    rows = interior.disc_rows(shape, params, nlp.objective)
    assert rows.constraint_count == 0
    cold = interior.solve(nlp, x0)
    warm = interior.solve(nlp, x0, Multipliers(np.zeros_like(x0), np.zeros(0)))
    assert cold.converged and warm.converged
    assert warm.iterations == cold.iterations
    np.testing.assert_array_equal(warm.x, cold.x)


def test_iteration_limit_is_reported():
    _, shape, params, x0, lbx, ubx = _nlp(WITH_DISCS["three discs"])
    solved = interior.solve(_bound(shape, params, lbx, ubx), x0, max_iterations=1)
    assert not solved.converged and solved.status == "iterations"
    assert solved.iterations == 1


def test_disc_rows_follow_the_parameter_layout():
    """The affine maps reproduce the curve at each sample, and only active slots have rows."""
    _, shape, params, x0, _, _ = _nlp(WITH_DISCS["three discs"])
    assert shape.slots == 3
    objective = _compiled(shape).newton.bind(params)
    rows = interior.disc_rows(shape, params, objective)
    assert rows.constraint_count == 3 * shape.disc_samples
    compiled = build(shape)
    g = np.asarray(compiled.solver.get_function("nlp_g")(x0, params)).ravel()
    offset = rows.offset + np.einsum("jdi,i->jd", rows.linear, x0)
    mine = np.sum(offset**2, axis=1) - rows.radius2
    np.testing.assert_allclose(mine, g[rows.rows], rtol=1e-12, atol=1e-12)
    # Five discs use the 6-slot solver: the padded slot has rows in the NLP, none here.
    five = {**WITH_DISCS["three discs"]}
    five["obstacles"] = five["obstacles"] + [
        {"x": 4.5, "y": -2.5, "radius": 0.5},
        {"x": 6.0, "y": 5.0, "radius": 0.5},
    ]
    _, shape5, params5, *_ = _nlp(five)
    assert shape5.slots == 6
    rows5 = interior.disc_rows(shape5, params5, _compiled(shape5).newton.bind(params5))
    assert rows5.radius2.size == 5 * shape5.disc_samples
    assert rows5.constraint_count == 6 * shape5.disc_samples
    assert rows5.rows.max() < 5 * shape5.disc_samples


def test_warm_start_with_discs_takes_fewer_iterations():
    data = WITH_DISCS["three discs"]
    first = plan(Problem.from_dict(data))
    moved = Problem.from_dict({**data, "goal": {"x": 10.15, "y": 1.9, "theta": 0.0}})
    cold = plan(moved)
    warm = plan(moved, warm_start=first)
    assert warm.solver.return_status == cold.solver.return_status == INTERIOR_CONVERGED
    assert warm.status == cold.status == "optimal"
    assert warm.solver.iterations < cold.solver.iterations
    # The same side of every disc; the margins, which the warm plan inherits, differ a little.
    assert warm.cost == pytest.approx(cold.cost, rel=1e-4)
    assert warm.assessment.certified_lower_bound >= 0.0


def test_rows_jacobian_and_system_against_direct_formulas():
    """c, dc/dy and J^T Sigma J - sum_j lambda_j 2 G_j^T G_j, checked by finite differences
    and explicit sums; the Jacobian must follow the last point it was asked for."""
    _, shape, params, x0, lbx, ubx = _nlp({**WITH_DISCS["three discs"], "final_time": 9.0})
    lbx, ubx = lbx.copy(), ubx.copy()
    lbx[0] = ubx[0] = 9.0  # T fixed: the rows are functions of the free variables only
    objective = _compiled(shape).newton.bind(params)
    rows = interior.disc_rows(shape, params, objective)
    x = np.clip(x0, lbx, ubx)
    free = lbx < ubx
    cons = interior._Constraints(rows, None, x, interior._FreeVariables(x, free), lbx, ubx)
    rng = np.random.default_rng(5)
    y0 = x[free] + 0.05 * rng.normal(size=free.sum())
    y1 = y0 + 0.05 * rng.normal(size=y0.size)
    _, offsets1 = cons.value(y1)
    jac_at_y1 = cons.jacobian(y1, offsets1).copy()
    c0, offsets0 = cons.value(y0)
    jac = cons.jacobian(y0, offsets0)  # the same array, now at y0
    full = x.copy()
    full[free] = y0
    disc = np.sum((rows.offset + rows.linear @ full) ** 2, axis=1) - rows.radius2
    lo, hi = lbx[free], ubx[free]
    bounds = [y0[i] - lo[i] for i in np.flatnonzero(np.isfinite(lo))]
    bounds += [hi[i] - y0[i] for i in np.flatnonzero(np.isfinite(hi))]
    np.testing.assert_allclose(c0, np.concatenate([disc, bounds]), rtol=1e-12, atol=1e-12)
    step = 1e-6
    numeric = np.column_stack(
        [
            (cons.value(y0 + step * e)[0] - cons.value(y0 - step * e)[0]) / (2 * step)
            for e in np.eye(y0.size)
        ]
    )
    np.testing.assert_allclose(jac, numeric, rtol=1e-6, atol=1e-7)
    assert not np.allclose(jac, jac_at_y1)  # it moved with the point
    lam = rng.uniform(0.1, 2.0, c0.size)
    sigma = rng.uniform(0.1, 2.0, c0.size)
    linear = rows.linear[:, :, free]
    disc_lam = lam[: rows.radius2.size]
    curvature = sum(2.0 * m * g.T @ g for m, g in zip(disc_lam, linear, strict=True))
    expected = jac.T @ np.diag(sigma) @ jac - curvature
    np.testing.assert_allclose(cons.system(lam, sigma), expected, rtol=1e-12, atol=1e-10)


def test_fixed_variables_multiplier_when_converged_at_once(monkeypatch):
    """Starting at the solution, the solve stops at iteration 0 and the fixed T's multiplier
    still closes stationarity: grad f + J^T lam_g + lam_x = 0 in that component."""
    data = {**WITH_DISCS["one disc"], "final_time": 7.0}
    _, shape, params, x0, lbx, ubx = _nlp(data)
    nlp = _bound(shape, params, lbx, ubx)
    objective = nlp.objective
    rows = interior.disc_rows(shape, params, objective)
    solved = interior.solve(nlp, x0)
    assert solved.converged
    monkeypatch.setattr(interior, "TOLERANCE", 1e3)  # everything counts as converged now
    again = interior.solve(nlp, solved.x)
    assert again.converged and again.iterations == 0
    _, grad, _ = objective.derivatives(again.x)
    offsets = rows.offset + rows.linear @ again.x
    disc_jac = 2.0 * np.einsum("jd,jdi->ji", offsets, rows.linear)
    lam = again.multipliers
    stationarity = grad - disc_jac.T @ (-lam.constraints[rows.rows]) + lam.bounds
    assert abs(stationarity[0]) < 1e-12 * max(1.0, abs(grad[0]))


def _windows_one_disc_at_a_time(problem, points, count, only=None, previous=None):
    """The reference: each disc's window and margin by the rule of place_windows, in a loop."""
    grid = np.linspace(0.0, 1.0, 401)
    z, dz = bezier.evaluate(points, grid, 1)
    speed = np.linalg.norm(dz, axis=1)
    times, margins = [], []
    for i, (d, radius) in enumerate(zip(problem.obstacles, problem.inflated_radii, strict=True)):
        if only is not None and not only[i]:
            times.append(previous.times[i])
            margins.append(previous.margins[i])
            continue
        gap = np.hypot(z[:, 0] - d.x, z[:, 1] - d.y) - radius
        near = gap < max(0.5 * radius, 0.1)
        lo = hi = grid[np.argmin(gap)]
        if near.any():
            lo, hi = grid[near].min(), grid[near].max()
        pad = 0.1 * (hi - lo) + 0.03
        lo, hi = max(0.0, lo - pad), min(1.0, hi + pad)
        inside = (grid >= lo) & (grid <= hi)
        chord = 1.2 * speed[inside].max() * (hi - lo) / (count - 1)
        margin = math.sqrt(radius**2 + chord**2 / 4) - radius
        times.append(np.linspace(lo, hi, count))
        margins.append(max(margin, previous.margins[i]) if previous is not None else margin)
    return np.array(times), np.array(margins)


def test_windows_follow_the_curve_per_disc_and_keep_the_others():
    problem, shape, _, x0, _, _ = _nlp(WITH_DISCS["three discs"])
    points = _points_of(problem, shape, x0)
    count = shape.disc_samples
    fresh = place_windows(problem, points, count)
    times, margins = _windows_one_disc_at_a_time(problem, points, count)
    np.testing.assert_allclose(fresh.times, times, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fresh.margins, margins, rtol=1e-12)
    # Re-place only disc 1 of an older placement with larger margins: the others keep theirs.
    older = DiscWindows(fresh.times[::-1].copy(), fresh.margins + 0.05)
    only = np.array([False, True, False])
    again = place_windows(problem, points, count, only=only, previous=older)
    times, margins = _windows_one_disc_at_a_time(problem, points, count, only, older)
    np.testing.assert_allclose(again.times, times, rtol=0, atol=1e-15)
    np.testing.assert_allclose(again.margins, margins, rtol=1e-12)
    np.testing.assert_array_equal(again.times[[0, 2]], older.times[[0, 2]])
    assert again.margins[1] == pytest.approx(older.margins[1])  # never below the old margin


class _Falling:
    """An objective that falls along the step everywhere: -x_0."""

    def value(self, x: np.ndarray) -> float:
        return -float(x[0])


class _RowsUndefinedFar:
    """One row, c = 1 - y_0, undefined (NaN) past y_0 = 0.75, as a limit row is where the
    curve's hodograph vanishes."""

    def value(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        row = np.array([1.0 - y[0]]) if y[0] <= 0.75 else np.array([np.nan])
        return row, np.zeros((0, 2))


def test_the_line_search_backtracks_from_undefined_rows():
    """The full step lands where a row is NaN, while the objective is finite and falls: the
    search must backtrack to a point whose rows are defined (half the step here), not accept
    a NaN infeasibility that no filter comparison can refuse."""
    y, s = np.zeros(1), np.array([2.0])
    accepted = interior._filter_search(
        _Falling(),  # type: ignore[arg-type]
        _RowsUndefinedFar(),  # type: ignore[arg-type]
        lambda v: v,
        y,
        s,
        np.ones(1),
        np.zeros(1),
        1.0,
        0.1,
        0.0,
        np.array([-1.0]),
        np.array([1.0 - 2.0]),
        [],
    )
    assert accepted is not None
    trial_y, _, trial_c, _ = accepted
    assert trial_y[0] == 0.5 and np.all(np.isfinite(trial_c))
