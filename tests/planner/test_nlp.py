"""The NLP written once: its named layouts, and the numpy encoding of the fast paths checked
against the CasADi encoding Ipopt solves, term by term on random points."""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np
import pytest

from planner import Problem, guess, interior
from planner.nlp import (
    PROBLEM_PARAMETER_SIZE,
    PROBLEM_PARAMETERS,
    DecisionLayout,
    Nlp,
    ParameterLayout,
    control_points,
)
from planner.optimal import build
from planner.planning import _bounds, _fit, _parameters, _points_of, shape_of
from planner.windows import place_windows

SEED = {"start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "goal": {"x": 5.0, "y": 5.0, "theta": 0.0}}
#: One scene per kind of end condition, with and without discs.
SCENES = {
    "rest to rest": SEED,
    "moving start": {
        "start": {"x": 0.0, "y": 0.0, "theta": math.pi / 2, "v": 1.0},
        "goal": {"x": 5.0, "y": 5.0, "theta": 0.0},
    },
    "moving goal": {**SEED, "goal": {"x": 4.0, "y": -1.0, "theta": -0.2, "v": 0.8}},
    "moving both": {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.3, "v": 0.5},
        "goal": {"x": 4.0, "y": -1.0, "theta": -0.2, "v": 0.8},
    },
    "two discs": {
        **SEED,
        "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}, {"x": 4.0, "y": 1.0, "radius": 0.5}],
        "robot_radius": 0.1,
        "weights": {"omega": 0.7, "time": 2.0},
    },
    "five discs, fixed time": {
        "start": {"x": 0.0, "y": 0.0, "theta": 0.2, "v": 0.3},
        "goal": {"x": 10.0, "y": 2.0, "theta": 0.0},
        "obstacles": [{"x": 2.0 + 1.6 * i, "y": (-1) ** i * 1.2, "radius": 0.4} for i in range(5)],
        "final_time": 9.0,
    },
}

_compiled = functools.cache(build)


def _nlp(data: dict) -> tuple[Nlp, np.ndarray]:
    """The first NLP the planner solves for ``data``, and its start point."""
    problem = Problem.from_dict(data)
    shape = shape_of(problem)
    x0 = _fit(problem, shape, next(iter(guess.iter_routes(problem))))
    windows = place_windows(problem, _points_of(problem, shape, x0), shape.disc_samples)
    params = _parameters(problem, shape, windows.margins, {}, windows.times)
    return Nlp(_compiled(shape), params, *_bounds(problem, shape)), x0


def _points(nlp: Nlp, x0: np.ndarray) -> list[np.ndarray]:
    """x0 and random points around it (T_f kept positive)."""
    rng = np.random.default_rng(11)
    out = [x0]
    for scale in (0.02, 0.1, 0.3):
        x = x0 + scale * np.abs(x0).max() * rng.standard_normal(x0.size)
        x[0] = abs(x[0]) + 0.5
        out.append(x)
    return out


def _casadi(nlp: Nlp, name: str, *args):
    return nlp.compiled.solver.get_function(name)(*args)


def _close(mine: np.ndarray, reference: np.ndarray, tolerance: float = 1e-10) -> None:
    """Equal to ``tolerance`` relative to the reference's largest entry."""
    scale = max(1.0, float(np.abs(reference).max()))
    np.testing.assert_allclose(mine, reference, rtol=0, atol=tolerance * scale)


@pytest.mark.parametrize("name", list(SCENES))
def test_objective_value_gradient_and_hessian_match_casadi(name):
    nlp, x0 = _nlp(SCENES[name])
    objective = nlp.objective
    for x in _points(nlp, x0):
        value, grad, hess = objective.derivatives(x)
        f_ref = float(_casadi(nlp, "nlp_f", x, nlp.params))
        g_ref = np.asarray(_casadi(nlp, "nlp_grad_f", x, nlp.params)[1]).ravel()
        no_rows = np.zeros(nlp.constraint_count)
        upper = np.asarray(_casadi(nlp, "nlp_hess_l", x, nlp.params, 1.0, no_rows))
        h_ref = np.triu(upper) + np.triu(upper, 1).T
        assert value == pytest.approx(f_ref, rel=1e-10)
        assert objective.value(x) == pytest.approx(f_ref, rel=1e-10)
        _close(grad, g_ref)
        _close(hess, h_ref)


@pytest.mark.parametrize("name", ["two discs", "five discs, fixed time"])
def test_disc_rows_value_jacobian_and_curvature_match_casadi(name):
    """The interior point's rows c_j = |a_j + G_j x - o_j|^2 - R_j^2, their Jacobian
    2 (z_j - o_j)^T G_j and their Hessians 2 G_j^T G_j against CasADi's g, its Jacobian and
    the constraint part of its Lagrangian's Hessian; inactive slots have no rows here."""
    nlp, x0 = _nlp(SCENES[name])
    rows = interior.disc_rows(nlp.shape, nlp.params, nlp.objective)
    rng = np.random.default_rng(5)
    for x in _points(nlp, x0):
        offsets = rows.offset + rows.linear @ x
        value = np.sum(offsets**2, axis=1) - rows.radius2
        jacobian = 2.0 * np.einsum("jd,jdi->ji", offsets, rows.linear)
        g_ref = np.asarray(_casadi(nlp, "nlp_g", x, nlp.params)).ravel()
        jac_ref = np.asarray(_casadi(nlp, "nlp_jac_g", x, nlp.params)[1])
        _close(value, g_ref[rows.rows])
        _close(jacobian, jac_ref[rows.rows])
        lam = np.zeros(nlp.constraint_count)
        lam[rows.rows] = rng.uniform(0.1, 2.0, rows.rows.size)
        upper = np.asarray(_casadi(nlp, "nlp_hess_l", x, nlp.params, 0.0, lam))
        h_ref = np.triu(upper) + np.triu(upper, 1).T
        curvature = 2.0 * np.einsum("j,jdi,jdk->ik", lam[rows.rows], rows.linear, rows.linear)
        _close(curvature, h_ref)
    # Every other row of CasADi's g is an idle slot's constant 1 >= 0.
    others = np.setdiff1d(np.arange(nlp.constraint_count), rows.rows)
    np.testing.assert_array_equal(np.asarray(_casadi(nlp, "nlp_g", x0, nlp.params))[others], 1.0)


def test_parameter_layout_packs_and_reads_by_name():
    layout = ParameterLayout(slots=3, disc_samples=4)
    assert layout.size == PROBLEM_PARAMETER_SIZE + 3 * (4 + 4)
    values = np.arange(PROBLEM_PARAMETER_SIZE, dtype=float)
    centres = np.array([[1.0, 2.0], [3.0, 4.0]])
    radii = np.array([0.5, 0.7])
    times = np.array([[0.1, 0.2, 0.3, 0.4], [0.5, 0.6, 0.7, 0.8]])
    p = layout.pack(values, centres, radii, times)
    first = 0
    for name, length in PROBLEM_PARAMETERS:  # fields in order, each where the layout says
        np.testing.assert_array_equal(layout.get(p, name), values[first : first + length])
        first += length
    table_centres, table_radii, active, table_times = layout.slot_table(p)
    np.testing.assert_array_equal(table_centres[:2], centres)
    np.testing.assert_array_equal(table_radii[:2], radii)
    np.testing.assert_array_equal(active, [True, True, False])
    np.testing.assert_array_equal(table_times[:2], times)
    np.testing.assert_array_equal(table_times[2], np.linspace(0.0, 1.0, 4))  # idle slot
    assert table_radii[2] == 0.0
    # The same fields read from a CasADi symbol are the same elements.
    symbol = ca.SX.sym("p", layout.size)
    read = ca.Function("read", [symbol], [layout.get(symbol, "e_goal"), layout.slot(symbol, 1)[2]])
    e_goal, radius = read(p)
    np.testing.assert_array_equal(np.asarray(e_goal).ravel(), layout.get(p, "e_goal"))
    assert float(radius) == radii[1]


@pytest.mark.parametrize(("rest_start", "rest_end"), [(True, True), (True, False), (False, False)])
def test_decision_layout_builds_the_end_conditions(rest_start, rest_end):
    """P_0, P_1, P_{n-1}, P_n from the ends, P_2 and P_{n-2} from mu at a rest end, and the
    free points in x where the layout says."""
    degree = 9
    layout = DecisionLayout(degree, rest_start, rest_end)
    problem = Problem.from_dict(
        {
            "start": {"x": 1.0, "y": 2.0, "theta": 0.3, "v": 0.0 if rest_start else 0.7},
            "goal": {"x": 6.0, "y": -1.0, "theta": -1.2, "v": 0.0 if rest_end else 0.4},
            "options": {"degree": degree},
        }
    )
    shape = shape_of(problem)
    assert shape.decision == layout
    x = np.random.default_rng(2).normal(size=layout.size)
    x[layout.final_time] = 4.0
    p = _parameters(problem, shape, np.zeros(0), {}, np.zeros((0, shape.disc_samples)))
    pts = np.array(control_points(shape, x, p), dtype=float)
    start, goal = np.array([1.0, 2.0]), np.array([6.0, -1.0])
    e0, e1 = np.array([math.cos(0.3), math.sin(0.3)]), np.array([math.cos(-1.2), math.sin(-1.2)])
    v0, v1 = problem.start.v, problem.goal.v
    np.testing.assert_allclose(pts[0], start)
    np.testing.assert_allclose(pts[1], start + 4.0 * v0 * e0 / degree)
    np.testing.assert_allclose(pts[-1], goal)
    np.testing.assert_allclose(pts[-2], goal - 4.0 * v1 * e1 / degree)
    if rest_start:
        np.testing.assert_allclose(pts[2], start + x[layout.mu_start] * e0)
    if rest_end:
        np.testing.assert_allclose(pts[-3], goal - x[layout.mu_goal] * e1)
    for i in layout.free_points:
        np.testing.assert_array_equal(pts[i], x[layout.point(i)])
    assert list(layout.mu) == [k for k in (layout.mu_start, layout.mu_goal) if k is not None]
