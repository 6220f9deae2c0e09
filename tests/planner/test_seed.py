import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from planner import MonomialCurve, Problem, plan
from planner.seed import coefficients, linear_system
from tests.conftest import independent_effort

START, GOAL, REST = [0.0, 0.0], [5.0, 5.0], [0.0, 0.0]


def test_seed_linear_system_with_slips_corrected():
    t, a4 = 2.0, 0.03
    matrix, rhs = linear_system(t, a4, START, GOAL, REST, REST)
    expected = [
        [t**2, t**3, 0, 0],
        [2 * t, 3 * t**2, 0, 0],
        [0, 0, t**2, t**3],
        [0, 0, 2 * t, 3 * t**2],
    ]
    np.testing.assert_allclose(np.array(matrix, dtype=float), expected)
    # The seed's right-hand side is [5 - a4, -4 T^3 a4, 5, 0]; the first entry must carry T^4.
    np.testing.assert_allclose(rhs, [5 - a4 * t**4, -4 * t**3 * a4, 5, 0])


def test_seed_system_reduces_to_the_cubic_at_a4_zero():
    cx, cy = coefficients(1.0, 0.0, START, GOAL, REST, REST)
    np.testing.assert_allclose(cx, [0, 0, 15, -10, 0])
    np.testing.assert_allclose(cy, [0, 0, 15, -10])


@pytest.mark.parametrize("a4,t", [(0.05, 1.5), (-0.2, 3.0), (0.001, 7.0)])
def test_seed_coefficients_solve_the_system(a4, t):
    cx, cy = coefficients(t, a4, START, GOAL, REST, REST)
    matrix, rhs = linear_system(t, a4, START, GOAL, REST, REST)
    unknowns = np.array([cx[2], cx[3], cy[2], cy[3]], dtype=float)
    np.testing.assert_allclose(np.array(matrix, dtype=float) @ unknowns, rhs, atol=1e-12)
    x, y = np.polynomial.Polynomial(cx), np.polynomial.Polynomial(cy)
    assert x(t) == pytest.approx(5) and y(t) == pytest.approx(5)
    assert x.deriv()(t) == pytest.approx(0, abs=1e-9) and y.deriv()(t) == pytest.approx(0, abs=1e-9)


def _seed_cost(a4: float, t: float) -> float:
    cx, cy = coefficients(t, a4, START, GOAL, REST, REST)
    curve = MonomialCurve(np.array(cx, float), np.array(cy, float), t)
    return independent_effort(curve, 0.1) + 1.0 * t


@pytest.mark.slow
def test_seed_optimum_is_a_minimum_of_the_independent_cost(seed_problem_dict):
    result = plan(Problem.from_dict({**seed_problem_dict, "method": "seed"}))
    a4, t = result.options["a4"], result.final_time
    best = _seed_cost(a4, t)
    assert result.cost == pytest.approx(best, rel=1e-6)
    # No better point nearby, along either coordinate or diagonally.
    for da, dt in [(2e-5, 0), (-2e-5, 0), (0, 0.05), (0, -0.05), (2e-5, 0.05), (-2e-5, -0.05)]:
        assert _seed_cost(a4 + da, t + dt) >= best - 1e-9
    # The 1-D minimum over T at this a4 agrees (an independent optimiser).
    line = minimize_scalar(
        lambda tt: _seed_cost(a4, tt), bounds=(2, 15), method="bounded", options={"xatol": 1e-6}
    )
    assert line.x == pytest.approx(t, abs=1e-3)


def test_seed_optimum_of_the_exam_problem_is_the_cubic_stretched(seed_problem_dict):
    # At a4 = 0 the seed curve is the cubic of Exercise 3.2 stretched to T: effort 60 / T
    # (60 at T = 1), so J = 60 / T + T is least at T = sqrt(60) with J = 2 sqrt(60).
    result = plan(Problem.from_dict({**seed_problem_dict, "method": "seed"}))
    assert abs(result.options["a4"]) < 1e-8
    assert result.final_time == pytest.approx(math.sqrt(60), rel=1e-6)
    assert result.cost == pytest.approx(2 * math.sqrt(60), rel=1e-8)


def test_seed_reports_heading_honestly(seed_problem_dict):
    result = plan(Problem.from_dict({**seed_problem_dict, "method": "seed"}))
    # It cannot hold heading 0 at rest: it leaves along atan2(b2, a2).
    a2, b2 = result.curve.x[2], result.curve.y[2]
    assert result.assessment.boundary_heading >= abs(math.atan2(b2, a2)) - 1e-9
    assert result.status == "infeasible"
    assert result.assessment.boundary_position < 1e-9
    assert result.solver is not None and result.solver.return_status == "Solve_Succeeded"


def test_seed_with_fixed_time(seed_problem_dict):
    result = plan(Problem.from_dict({**seed_problem_dict, "method": "seed", "final_time": 4.0}))
    assert result.final_time == pytest.approx(4.0)
    a4 = result.options["a4"]
    line = minimize_scalar(
        lambda a: _seed_cost(a, 4.0),
        bounds=(-2e-4, 2e-4),
        method="bounded",
        options={"xatol": 1e-9},
    )
    assert a4 == pytest.approx(line.x, abs=1e-5)


def test_seed_goes_around_a_disc_on_its_line_of_symmetry(seed_problem_dict):
    # Exercise 3.4: the disc constraint in the seed's own two-variable problem. From a4 = 0 the
    # curve runs through the disc's centre; other starting values find a way around.
    problem = {
        **seed_problem_dict,
        "method": "seed",
        "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
    }
    result = plan(Problem.from_dict(problem))
    assert result.assessment.certified_lower_bound >= 0
    assert {v.constraint for v in result.violations} == {"start.theta", "goal.theta"}
    assert abs(result.options["a4"]) > 1e-3
