"""The CasADi build's derivatives as numpy arrays (planner.derivatives), and the interior
point on the NLPs that use them (plans of pieces)."""

from __future__ import annotations

import functools
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from benchmarks.scenes import long_field
from planner import Problem, guess, interior, optimal, pieces
from planner.nlp import Nlp
from planner.planning import SolverChain
from planner.result import INTERIOR_CONVERGED

#: Each module run builds a plan of pieces' NLP (about a second) and a reference Hessian.
pytestmark = pytest.mark.slow


@functools.cache
def _pieces_nlp(
    length: float = 20.0,
    discs: int = 20,
    seed: int = 1,
    omega_weight: float | None = None,
    variant: str = "rest to rest",
) -> tuple[Nlp, np.ndarray]:
    """The first NLP of a plan of pieces on a long field as the planner poses it, and its
    start; ``variant`` "limits" adds limit rows before each piece's floor rows, "moving
    ends" gives both ends a speed."""
    data = long_field(length, discs, seed)
    if omega_weight is not None:
        data["weights"] = {"omega": omega_weight}
    if variant == "limits":
        data["limits"] = {"v_max": 0.8, "omega_max": 0.8, "a_max": 1.0}
    elif variant == "moving ends":
        data["start"]["v"], data["goal"]["v"] = 0.5, 0.3
    elif variant == "no discs":  # every slot unused: the floors alone
        data["obstacles"] = []
    problem = Problem.from_dict(data)
    route = next(guess.iter_routes(problem))
    line = pieces.start_line(problem, route)
    compiled = optimal.build(line.shape)
    params = pieces.parameters(problem, line.shape, line)
    lbx, ubx = pieces.bounds(problem, line.shape, line.route, line.guess_durations)
    assert compiled.derivatives is not None
    lbg, ubg = pieces._row_bounds(
        problem, line.slots, compiled.constraint_count, compiled.derivatives.slot_rows
    )
    return Nlp(compiled, params, lbx, ubx, lbg, ubg), np.clip(line.x, lbx, ubx)


def _symbolic(nlp: Nlp) -> tuple[ca.Function, int]:
    """f, g, their derivatives and the Lagrangian's Hessian, built here from the solver's
    own expressions with CasADi's jacobian and hessian: an independent path to the same
    numbers."""
    solver = nlp.compiled.solver
    size, rows = nlp.lbx.size, nlp.constraint_count
    x = ca.SX.sym("x", size)
    p = ca.SX.sym("p", nlp.params.size)
    lam = ca.SX.sym("lam", rows)
    f = solver.get_function("nlp_f")(x, p)
    g = solver.get_function("nlp_g")(x, p)
    hess, _ = ca.hessian(f + ca.dot(lam, g), x)
    outputs = [f, ca.gradient(f, x), g, ca.jacobian(g, x), hess]
    return ca.Function("reference", [x, p, lam], [ca.densify(o) for o in outputs]), rows


@pytest.mark.parametrize("variant", ["rest to rest", "limits", "moving ends", "no discs"])
def test_derivatives_are_casadis_own_on_random_points(variant: str) -> None:
    nlp, x0 = _pieces_nlp(variant=variant)
    derivatives = nlp.compiled.derivatives
    assert derivatives is not None
    derivatives.bind(nlp.params)
    reference, rows = _symbolic(nlp)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = x0 + 0.05 * rng.normal(size=x0.size) * np.maximum(1.0, np.abs(x0))
        lam = rng.normal(size=rows)
        f, grad, g, jac, hess = (np.asarray(v, dtype=float) for v in reference(x, nlp.params, lam))
        assert derivatives.objective(x) == pytest.approx(f.item(), rel=1e-12)
        value, gradient = derivatives.gradient(x)
        assert value == pytest.approx(f.item(), rel=1e-12)
        np.testing.assert_allclose(gradient, grad.ravel(), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(derivatives.rows(x), g.ravel(), rtol=1e-12, atol=1e-12)
        values, jacobian = derivatives.jacobian(x)
        np.testing.assert_allclose(values, g.ravel(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(jacobian, jac, rtol=1e-10, atol=1e-10)
        # The interior point's J^T diag(w) J, assembled piece by piece, against CasADi's J.
        weights = rng.uniform(0.0, 5.0, size=rows)
        gram = (jac.T * weights) @ jac
        np.testing.assert_allclose(
            derivatives.weighted_gram(x, weights), gram, rtol=1e-9, atol=1e-9 * np.abs(gram).max()
        )
        lagrangian = derivatives.lagrangian_hessian(x, lam)
        np.testing.assert_allclose(lagrangian, lagrangian.T, atol=0.0)
        np.testing.assert_allclose(lagrangian, hess, rtol=1e-9, atol=1e-9 * np.abs(hess).max())


def test_the_objective_alone_is_the_gradients_value_to_the_last_digit() -> None:
    # The line search compares a trial point's f (objective) with the iterate's (gradient).
    nlp, x0 = _pieces_nlp(omega_weight=10.0)
    derivatives = nlp.compiled.derivatives
    assert derivatives is not None
    derivatives.bind(nlp.params)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = x0 + 0.05 * rng.normal(size=x0.size) * np.maximum(1.0, np.abs(x0))
        assert derivatives.objective(x) == derivatives.gradient(x)[0]


def test_the_interior_points_system_is_the_dense_formula_with_fixed_and_two_sided_rows() -> None:
    nlp, x0 = _pieces_nlp()
    lbg, ubg = nlp.lbg.copy(), nlp.ubg.copy()
    lbg[-1], ubg[-1] = 0.5, 100.0  # T_f = sum T_k bounded on both sides: two rows
    lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
    fixed = [nlp.lbx.size // 2, nlp.lbx.size - 3]
    lbx[fixed] = ubx[fixed] = x0[fixed]
    nlp = replace(nlp, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    derivatives = nlp.compiled.derivatives
    assert derivatives is not None
    derivatives.bind(nlp.params)
    free = interior._FreeVariables(x0.copy(), lbx < ubx)
    rows = interior._FunctionRows(nlp, derivatives, free)
    assert rows.nlp_rows.size > np.unique(rows.nlp_rows).size  # a row counted twice
    rng = np.random.default_rng(5)
    y = free.of(x0) + 0.01 * rng.normal(size=free.index.size)
    jac = rows.jacobian(y, None).copy()  # every row of c, bounds included
    lam = rng.uniform(0.1, 2.0, size=rows.rows)
    sigma = rng.uniform(0.1, 5.0, size=rows.rows)
    lam_g = np.zeros(nlp.constraint_count)
    np.add.at(lam_g, rows.nlp_rows, -rows.row_signs * lam[: rows.shaped])
    x = free.full(y)
    dense = derivatives.lagrangian_hessian(x, lam_g)[free.block] + (jac.T * sigma) @ jac
    system = rows.system(lam, sigma)
    np.testing.assert_allclose(system, dense, rtol=1e-12, atol=1e-12 * np.abs(dense).max())


def test_interior_point_on_pieces_meets_kkt_and_matches_ipopt() -> None:
    """From the same start the numpy interior point and Ipopt end at the same optimum of
    this pieces' NLP (on others they can end in neighbouring local optima, 0.3-0.5% apart);
    at the interior point's, every row holds and the Lagrangian's gradient vanishes with
    multipliers of the right sign and complementary to their rows."""
    nlp, x0 = _pieces_nlp(seed=2)
    ours = interior.solve(nlp, x0)
    assert ours.status == INTERIOR_CONVERGED and ours.converged
    ipopt = optimal.solve(nlp, x0)
    assert ipopt.converged
    assert ours.f == pytest.approx(ipopt.f, rel=1e-7)
    np.testing.assert_allclose(ours.x, ipopt.x, rtol=1e-4, atol=1e-4)
    derivatives = nlp.compiled.derivatives
    assert derivatives is not None
    derivatives.bind(nlp.params)
    g, jac = derivatives.jacobian(ours.x)
    assert nlp.lbg is not None and nlp.ubg is not None
    assert np.all(g >= nlp.lbg - 1e-8) and np.all(g <= nlp.ubg + 1e-8)
    assert np.all(ours.x >= nlp.lbx - 1e-10) and np.all(ours.x <= nlp.ubx + 1e-10)
    _, grad = derivatives.gradient(ours.x)
    lam_g, lam_x = ours.multipliers.constraints, ours.multipliers.bounds
    # CasADi's sign: grad f + J^T lam_g + lam_x = 0, lam_g <= 0 on a row at its lower bound.
    residual = grad + jac.T @ lam_g + lam_x
    assert np.abs(residual).max() < 1e-6 * max(1.0, np.abs(grad).max())
    free_rows = ~np.isfinite(nlp.lbg) & ~np.isfinite(nlp.ubg)
    assert np.all(lam_g[free_rows] == 0.0)
    lower_only = np.isfinite(nlp.lbg) & ~np.isfinite(nlp.ubg)
    assert np.all(lam_g[lower_only] <= 1e-12)
    slack = g[lower_only] - nlp.lbg[lower_only]
    assert np.abs(slack * lam_g[lower_only]).max() < 1e-6


def test_an_upper_bound_row_holds_with_ipopts_multiplier() -> None:
    """A time window that ends before the free optimum's T_f: the row T_f = sum T_k ends on
    its upper bound, with a positive multiplier (CasADi's sign) close to Ipopt's, and the
    Lagrangian's gradient vanishes."""
    nlp, x0 = _pieces_nlp(seed=0)
    pieces_count = nlp.shape.pieces
    free_time = interior.solve(nlp, x0).x[:pieces_count].sum()
    assert nlp.ubg is not None
    ubg = nlp.ubg.copy()
    ubg[-1] = 0.9 * free_time
    capped = replace(nlp, ubg=ubg)
    ours, ipopt = interior.solve(capped, x0), optimal.solve(capped, x0)
    assert ours.converged and ipopt.converged
    assert ours.x[:pieces_count].sum() == pytest.approx(ubg[-1], rel=1e-7)
    lam_row, ipopt_row = ours.multipliers.constraints[-1], ipopt.multipliers.constraints[-1]
    assert lam_row > 0.0 and lam_row == pytest.approx(ipopt_row, rel=0.05)
    derivatives = capped.compiled.derivatives
    assert derivatives is not None
    derivatives.bind(capped.params)
    _, jac = derivatives.jacobian(ours.x)
    _, grad = derivatives.gradient(ours.x)
    residual = grad + jac.T @ ours.multipliers.constraints + ours.multipliers.bounds
    assert np.abs(residual).max() < 1e-6 * max(1.0, np.abs(grad).max())
    warm = interior.solve(capped, ours.x, ours.multipliers)  # an upper row's warm start
    assert warm.converged and warm.f == pytest.approx(ours.f, rel=1e-9)


def test_warm_start_from_its_own_optimum_converges_at_once() -> None:
    """Its multipliers, passed back with a warm shape (Ipopt's sign), restart the barrier
    small: a few iterations to the same optimum."""
    nlp, x0 = _pieces_nlp()
    cold = interior.solve(nlp, x0)
    warm = interior.solve(nlp, cold.x, cold.multipliers)
    assert warm.converged and warm.f == pytest.approx(cold.f, rel=1e-9)
    assert warm.iterations < cold.iterations / 2


def test_equality_rows_are_left_to_ipopt() -> None:
    """A fixed final time makes T_f = sum T_k an equality row, which has no interior: the
    interior point does not start, and the planner's chain hands the NLP to Ipopt."""
    nlp, x0 = _pieces_nlp()
    assert nlp.lbg is not None and nlp.ubg is not None
    lbg, ubg = nlp.lbg.copy(), nlp.ubg.copy()
    lbg[-1] = ubg[-1] = 1.2 * x0[: nlp.shape.pieces].sum()  # the last row is T_f
    pinned = replace(nlp, lbg=lbg, ubg=ubg)
    solved = interior.solve(pinned, x0)
    assert (solved.status, solved.iterations, solved.converged) == ("equality", 0, False)
    chained = SolverChain().solve(pinned, x0, None)
    assert chained.converged and chained.status == "Solve_Succeeded"
    total = chained.x[: nlp.shape.pieces].sum()
    assert total == pytest.approx(lbg[-1], rel=1e-8)


def test_a_stalled_warm_solve_of_pieces_is_retried_cold_before_ipopt(monkeypatch) -> None:
    """Where a warm start of pieces stalls (new windows or margins from the last optimum's
    small barrier), the chain solves again cold with the interior point, and Ipopt takes
    over only if that fails too."""
    nlp, x0 = _pieces_nlp()
    cold = interior.solve(nlp, x0)
    real_solve = interior.solve
    calls: list[bool] = []

    def stalls_when_warm(nlp_, x, warm=None, **kwargs):
        calls.append(warm is not None)
        if warm is not None:
            return replace(real_solve(nlp_, x, warm, max_iterations=2), converged=False)
        return real_solve(nlp_, x, warm, **kwargs)

    def no_ipopt(*args, **kwargs):
        raise AssertionError("Ipopt ran where the cold interior point converges")

    monkeypatch.setattr(interior, "solve", stalls_when_warm)
    monkeypatch.setattr(optimal, "solve", no_ipopt)
    chained = SolverChain().solve(nlp, x0, cold.multipliers)
    assert calls == [True, False]
    assert chained.status == INTERIOR_CONVERGED and chained.converged
    assert chained.f == pytest.approx(cold.f, rel=1e-9)
    assert chained.iterations == 2 + cold.iterations  # the stalled solve's count too


def test_ipopts_hessian_callback_is_the_lagrangians_with_its_objective_factor() -> None:
    """The function Ipopt calls for the Hessian (``hess_lag``) gives the upper triangle of
    sigma * hess f + sum lam_g hess g, against CasADi's own, for sigma 1 and for sigma 0
    (Ipopt's restoration phase), on parameters other than the ones last bound."""
    nlp, x0 = _pieces_nlp()
    derivatives = nlp.compiled.derivatives
    assert derivatives is not None and derivatives.hessian_callback is not None
    derivatives.bind(np.zeros_like(nlp.params))  # the callback must bind its own p
    solver = nlp.compiled.solver
    size, rows = nlp.lbx.size, nlp.constraint_count
    x, p = ca.SX.sym("x", size), ca.SX.sym("p", nlp.params.size)
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", rows)
    f, g = solver.get_function("nlp_f")(x, p), solver.get_function("nlp_g")(x, p)
    hess, _ = ca.hessian(sigma * f + ca.dot(lam, g), x)
    reference = ca.Function("reference", [x, p, sigma, lam], [ca.densify(hess)])
    rng = np.random.default_rng(3)
    for factor in (1.0, 0.0):
        point = x0 + 0.05 * rng.normal(size=x0.size) * np.maximum(1.0, np.abs(x0))
        multipliers = rng.normal(size=rows)
        expected = np.triu(np.asarray(reference(point, nlp.params, factor, multipliers)))
        upper = derivatives.hessian_callback(point, nlp.params, factor, multipliers)
        got = np.asarray(ca.densify(upper))
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
