"""Limits in the interior-point fast path: the numpy limit rows against the CasADi build
term by term, and plans under each kind of limit against Ipopt alone on the same NLP (the
fallback to Ipopt with limits: tests/planner/test_interior.py)."""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
import pytest

from benchmarks.reference import multiple_shooting
from planner import Problem, guess, interior, limit_rows, plan
from planner.curve import sample_normalised
from planner.nlp import Nlp, has_fast_path
from planner.optimal import SolverCache, build
from planner.planning import _bounds, _fit, _parameters, _points_of, shape_of
from planner.result import INTERIOR_CONVERGED, LIMIT_TOLERANCE
from planner.windows import place_windows
from tests.planner.test_interior import assert_ipopt_warm_started_stops_at_once
from tests.planner.test_nlp import _casadi, _close, _points

SEED = {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": 5.0, "y": 5.0, "theta": 0.0}}
DISC = {"x": 2.5, "y": 2.5, "radius": 1.0}
#: One of each kind of limit, each binding on the exam's problem with its disc.
KINDS = {
    "v": {"v_max": 0.8},
    "omega": {"omega_max": 0.35},
    "dv/dt": {"a_max": 0.5},
    "wheels": {"wheel_speed_max": 0.7, "track_width": 0.3},
}
EVERY_LIMIT = {
    "v_max": 0.8,
    "omega_max": 1.0,
    "a_max": 0.5,
    "wheel_speed_max": 1.0,
    "track_width": 0.4,
}
#: Scenes for the term-by-term check: every end condition, discs, a fixed time.
ROW_SCENES = {
    "rest to rest, every limit": {**SEED, "obstacles": [DISC], "limits": EVERY_LIMIT},
    "moving start, v and wheels": {
        "start": {"x": 0.0, "y": 0.0, "theta": math.pi / 2, "v": 0.5},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
        "limits": {"v_max": 0.9, "wheel_speed_max": 1.0, "track_width": 0.5},
    },
    "moving goal, omega and dv/dt": {
        **SEED,
        "goal": {"x": 4.0, "y": -1.0, "theta": -0.2, "v": 0.6},
        "limits": {"omega_max": 0.8, "a_max": 0.4},
    },
    "moving both at v_max, shifted speed rows": {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.3, "v": 0.8},
        "goal": {"x": 4.0, "y": -1.0, "theta": -0.2, "v": 0.8},
        "limits": {"v_max": 0.8, "a_max": 0.5, "wheel_speed_max": 1.2, "track_width": 0.4},
    },
    "moving both, fixed time, every limit": {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.3, "v": 0.5},
        "goal": {"x": 4.0, "y": -1.0, "theta": -0.2, "v": 0.6},
        "obstacles": [{"x": 2.0, "y": 0.0, "radius": 0.4}],
        "final_time": 9.0,
        "limits": {**EVERY_LIMIT, "omega_max": 0.6, "a_max": 0.3},
    },
}

_compiled = functools.cache(build)


def _nlp(data: dict, limit_scale: dict[str, float] | None = None) -> tuple[Nlp, np.ndarray]:
    """The first NLP the planner solves for ``data`` (limits scaled by ``limit_scale``), and
    its start point."""
    problem = Problem.from_dict(data)
    shape = shape_of(problem)
    x0 = _fit(problem, shape, next(iter(guess.iter_routes(problem))))
    windows = place_windows(problem, _points_of(problem, shape, x0), shape.disc_samples)
    params = _parameters(problem, shape, windows.margins, limit_scale or {}, windows.times)
    return Nlp(_compiled(shape), params, *_bounds(problem, shape)), x0


def _rows(nlp: Nlp) -> limit_rows.LimitRows:
    rows = interior.nlp_limit_rows(
        nlp, nlp.objective, interior.disc_rows(nlp.shape, nlp.params, nlp.objective)
    )
    assert rows is not None
    return rows


@pytest.mark.parametrize("name", list(ROW_SCENES))
def test_limit_rows_value_jacobian_and_curvature_match_casadi(name):
    """c_k, dc_k/dx and sum_k lambda_k d2c_k/dx2 of the limit rows against CasADi's g, its
    Jacobian and the constraint part of its Lagrangian's Hessian, on random points; the
    limits are scaled as the planner's refinement scales them."""
    scale = {"v_max": 0.97, "omega_max": 0.99, "a_max": 0.95, "wheel_speed_max": 0.98}
    nlp, x0 = _nlp(ROW_SCENES[name], scale)
    layout = nlp.shape.parameters
    shifts = [layout.get(nlp.params, f"speed_shift_{end}") for end in ("start", "goal")]
    if "shifted" in name:  # both ends over the scaled v_max: their speed rows stand inside
        assert shifts[0] > 0.0 > shifts[1]
    else:
        assert shifts == [0.0, 0.0]
    rows = _rows(nlp)
    first = rows.first_row
    assert first + rows.count == nlp.constraint_count  # the limit rows close the vector
    rng = np.random.default_rng(3)
    for x in _points(nlp, x0):
        g_ref = np.asarray(_casadi(nlp, "nlp_g", x, nlp.params)).ravel()[first:]
        jac_ref = np.asarray(_casadi(nlp, "nlp_jac_g", x, nlp.params)[1])[first:]
        at = rows.derivatives(x)
        _close(at.values, g_ref)
        _close(rows.values(x), g_ref)
        _close(at.jacobian, jac_ref)
        lam = np.zeros(nlp.constraint_count)
        lam[first:] = rng.uniform(-1.0, 2.0, rows.count)
        upper = np.asarray(_casadi(nlp, "nlp_hess_l", x, nlp.params, 0.0, lam))
        h_ref = np.triu(upper) + np.triu(upper, 1).T
        _close(rows.curvature(at, lam[first:]), h_ref)


def test_feature_derivatives_against_finite_differences():
    """|W|^2, |W|, Omega, W.W'/|W| and W.W' with their gradients and Hessians in u
    (combined from the factored form), against central differences of the values and of
    the gradients."""
    rng = np.random.default_rng(8)
    u = rng.normal(size=(5, 4)) + np.array([2.0, 0.0, 0.0, 0.0])
    values, grads, second = limit_rows.feature_derivatives(u)
    np.testing.assert_allclose(values, limit_rows.feature_values(u), rtol=1e-14)
    features = len(limit_rows.FEATURES)
    # Each feature's Hessians: the factored form combined with a weight 1 on it alone.
    hessians = np.stack(
        [second.combined(np.outer(np.eye(features)[f], np.ones(5))) for f in range(features)]
    )
    step = 1e-5
    for d in range(4):
        e = np.zeros(4)
        e[d] = step
        up, down = limit_rows.feature_values(u + e), limit_rows.feature_values(u - e)
        np.testing.assert_allclose(grads[:, :, d], (up - down) / (2 * step), atol=1e-8)
        g_up = limit_rows.feature_derivatives(u + e)[1]
        g_down = limit_rows.feature_derivatives(u - e)[1]
        np.testing.assert_allclose(hessians[:, :, d], (g_up - g_down) / (2 * step), atol=1e-7)


def test_fast_path_with_limits_but_not_with_safeguards_or_pieces():
    shape = shape_of(Problem.from_dict({**SEED, "limits": EVERY_LIMIT}))
    assert all(shape.limits) and has_fast_path(shape)
    assert not has_fast_path(replace(shape, speed_floor=True))
    assert not has_fast_path(replace(shape, pieces=3))


@pytest.mark.slow  # a second each: two plans, one of them Ipopt's
@pytest.mark.parametrize("kind", list(KINDS))
def test_fast_path_under_each_limit_gives_ipopts_plan(kind, ipopt_only):
    """Solved by the interior point (its last solve) to Ipopt's cost, the limit binding and
    proven: certified margins >= 0 within the planner's tolerance, and the limit holding
    on a 200001-point grid of the flat map. (The one curve's plan: pieces along it, where
    a limit binds, are the fast paths' alone.)"""
    limits = KINDS[kind]
    one_curve = {"ride_limits": "none"}
    problem = Problem.from_dict(
        {**SEED, "obstacles": [DISC], "limits": limits, "options": one_curve}
    )
    fast = plan(problem, cache=SolverCache())
    slow = ipopt_only(problem)
    assert fast.solver.return_status == INTERIOR_CONVERGED
    assert slow.solver.return_status == "Solve_Succeeded"
    assert fast.status == slow.status == "optimal"
    assert fast.violations == ()
    assert fast.cost == pytest.approx(slow.cost, rel=1e-6)
    assert fast.assessment.certified_lower_bound >= 0.0
    name = next(n for n in limits if n != "track_width")
    entry = fast.to_dict()["limit_margins"][name]
    assert entry["margin"] >= -LIMIT_TOLERANCE * entry["bound"]
    assert entry["margin"] <= 0.01 * entry["bound"]  # the limit binds
    s = sample_normalised(fast.curve, np.linspace(0.0, 1.0, 200_001))
    half = 0.5 * limits.get("track_width", 0.0)
    sampled = {
        "v_max": s.v.max(),
        "omega_max": np.abs(s.omega).max(),
        "a_max": np.abs(s.accel).max(),
        "wheel_speed_max": (np.abs(s.v) + half * np.abs(s.omega)).max(),
    }[name]
    assert sampled <= entry["certified_peak"] * (1 + 1e-12)
    assert sampled <= limits[name] * (1 + LIMIT_TOLERANCE)
    assert sampled >= 0.99 * limits[name]


@pytest.mark.parametrize(
    "name", ["rest to rest, every limit", "moving both, fixed time, every limit"]
)
def test_solution_meets_the_kkt_conditions_of_the_casadi_nlp(name):
    """Stationarity, feasibility and complementarity in CasADi's own functions, multipliers
    in its convention (the fixed T's closing stationarity); a limit row is active."""
    nlp, x0 = _nlp(ROW_SCENES[name])
    solved = interior.solve(nlp, x0)
    assert solved.converged, solved.status
    x, params = solved.x, nlp.params
    g = np.asarray(_casadi(nlp, "nlp_g", x, params)).ravel()
    jac_g = np.asarray(_casadi(nlp, "nlp_jac_g", x, params)[1])
    grad_f = np.asarray(_casadi(nlp, "nlp_grad_f", x, params)[1]).ravel()
    assert solved.f == pytest.approx(float(_casadi(nlp, "nlp_f", x, params)), rel=1e-12)
    assert g.min() >= -1e-8
    residual = grad_f + jac_g.T @ solved.multipliers.constraints + solved.multipliers.bounds
    assert np.abs(residual).max() <= 1e-6 * max(1.0, np.abs(grad_f).max())
    assert np.abs(solved.multipliers.constraints * g).max() <= 1e-6
    # g >= 0 rows: CasADi's multipliers of active lower bounds are <= 0, never of either sign.
    assert solved.multipliers.constraints.max() <= 1e-9
    first = _rows(nlp).first_row
    assert np.any(solved.multipliers.constraints[first:] < -1e-5)  # a limit is active


def test_ipopt_warm_started_from_the_limit_multipliers_stops_at_once():
    """The limit rows' multipliers sit on CasADi's rows: Ipopt started from them is already
    at the optimum."""
    nlp, x0 = _nlp(ROW_SCENES["rest to rest, every limit"])
    solved = interior.solve(nlp, x0)
    assert solved.converged
    assert_ipopt_warm_started_stops_at_once(nlp, solved, rel=1e-8)


def test_the_unconstrained_newton_step_is_not_tried_with_limits(monkeypatch):
    """Newton ignores constraint rows: with limits and no discs the interior point solves."""
    from planner import newton

    def refuse(*args, **kwargs):
        raise AssertionError("Newton was asked to solve an NLP with limit rows")

    monkeypatch.setattr(newton, "solve", refuse)
    problem = Problem.from_dict({**SEED, "limits": KINDS["v"]})
    result = plan(problem, cache=SolverCache())
    assert result.status == "optimal"
    assert result.solver.return_status == INTERIOR_CONVERGED


def test_interior_rows_and_system_with_limits_and_a_fixed_time():
    """The interior point's rows on its free variables (T fixed): c and dc/dy against the
    limit rows on the full x and central differences, and its system matrix against
    J^T Sigma J minus the discs' and the limits' curvature, written out."""
    nlp, x0 = _nlp(ROW_SCENES["moving both, fixed time, every limit"])
    assert nlp.lbx[0] == nlp.ubx[0] == 9.0
    discs = interior.disc_rows(nlp.shape, nlp.params, nlp.objective)
    rows = _rows(nlp)
    x = np.clip(x0, nlp.lbx, nlp.ubx)
    free = interior._FreeVariables(x, nlp.lbx < nlp.ubx)
    cons = interior._Constraints(discs, rows, x, free, nlp.lbx, nlp.ubx)
    rng = np.random.default_rng(2)
    y = free.of(x) + 0.02 * rng.normal(size=free.index.size)
    c, offsets = cons.value(y)
    jac = cons.jacobian(y, offsets).copy()
    full = free.full(y).copy()
    limits = slice(cons.discs, cons.shaped)
    np.testing.assert_allclose(c[limits], rows.values(full), rtol=1e-13, atol=1e-12)
    step = 1e-6
    numeric = np.column_stack(
        [
            (cons.value(y + step * e)[0] - cons.value(y - step * e)[0]) / (2 * step)
            for e in np.eye(y.size)
        ]
    )
    np.testing.assert_allclose(jac, numeric, rtol=1e-6, atol=1e-6 * np.abs(jac).max())
    lam = rng.uniform(0.1, 2.0, c.size)
    sigma = rng.uniform(0.1, 2.0, c.size)
    linear = discs.linear[:, :, free.index]
    disc_curvature = sum(2.0 * m * g.T @ g for m, g in zip(lam[: cons.discs], linear, strict=True))
    limit_curvature = rows.curvature(rows.derivatives(full), lam[limits])
    expected = (
        jac.T @ np.diag(sigma) @ jac
        - disc_curvature
        - limit_curvature[np.ix_(free.index, free.index)]
    )
    np.testing.assert_allclose(cons.system(lam, sigma), expected, rtol=1e-12, atol=1e-9)


#: A moving end driving at v_max, on the open exam problem and with its disc.
AT_THE_BOUND = {
    "open, start": {"start": {**SEED["start"], "v": 0.8}, "goal": SEED["goal"]},
    "open, goal": {"start": SEED["start"], "goal": {**SEED["goal"], "v": 0.8}},
    "disc, start": {**SEED, "start": {**SEED["start"], "v": 0.8}, "obstacles": [DISC]},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(AT_THE_BOUND))
def test_a_moving_end_at_v_max_gets_an_optimal_plan_near_the_reference(name):
    """An end that moves at v_max: its speed row at the end was the constant 0, so no
    interior point existed, and the first tightening of v_max left none at all; the plan
    fell back to the route (19.59 on the open problem, 32% above the optimum). With the
    row shifted inside the curve (limit_rows.shift_speed_rows) the plan is the NLP's,
    within 1% of the dense multiple-shooting reference, its speed at the end the given one
    and under v_max on a dense grid."""
    problem = Problem.from_dict({**AT_THE_BOUND[name], "limits": {"v_max": 0.8}})
    made = plan(problem, cache=SolverCache())
    assert made.status == "optimal" and made.violations == ()
    assert "fallback" not in made.options
    traj = made.phases.sample(np.linspace(0.0, made.final_time, 40001))
    moving = 0 if "start" in name else -1
    assert traj.v[moving] == pytest.approx(0.8, rel=1e-9)
    assert traj.v.max() <= 0.8 * (1 + LIMIT_TOLERANCE)
    reference = multiple_shooting(problem, made)
    assert reference.status == "ok"
    assert reference.cost * (1 - 1e-3) <= made.cost <= 1.01 * reference.cost


def test_an_end_faster_than_v_max_keeps_its_row_at_the_end():
    """Over the problem's own v_max no plan exists (end_speed): the speed row stays at the
    end, whose negative constant ends the solve at once, instead of standing inside."""
    over = {**AT_THE_BOUND["open, start"], "limits": {"v_max": 0.8}}
    over["start"] = {**over["start"], "v": 0.9}
    nlp, _ = _nlp(over)
    layout = nlp.shape.parameters
    assert layout.get(nlp.params, "speed_shift_start") == 0.0
    at = {**AT_THE_BOUND["open, start"], "limits": {"v_max": 0.8}}
    nlp, _ = _nlp(at)
    assert nlp.shape.parameters.get(nlp.params, "speed_shift_start") > 0.0
