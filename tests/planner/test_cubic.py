import math

import numpy as np
import pytest

from planner import Problem, plan
from planner.cubic import cubic_curve, hermite_coefficients


def test_seed_cubic_is_15t2_minus_10t3(seed_problem_dict):
    result = plan(Problem.from_dict({**seed_problem_dict, "method": "cubic", "final_time": 1.0}))
    np.testing.assert_array_equal(result.curve.x, [0.0, 0.0, 15.0, -10.0])
    np.testing.assert_array_equal(result.curve.y, [0.0, 0.0, 15.0, -10.0])
    d = result.to_dict()
    assert d["flat_outputs"]["basis"] == "monomial"
    assert d["flat_outputs"]["x"] == [0.0, 0.0, 15.0, -10.0]


def test_seed_cubic_reports_its_heading_error(seed_problem_dict):
    result = plan(Problem.from_dict({**seed_problem_dict, "method": "cubic", "final_time": 1.0}))
    # It runs along the diagonal, so both rest headings are pi/4 off the required 0.
    assert result.assessment.boundary_heading == pytest.approx(math.pi / 4, abs=1e-12)
    assert result.assessment.boundary_position == 0.0
    assert result.status == "infeasible"
    names = {v.constraint for v in result.violations}
    assert names == {"start.theta", "goal.theta"}
    assert result.solver is None
    reason = result.infeasible_reason  # the method's, not the problem's: no proof
    assert (reason.code, reason.proven, reason.obstacles) == ("closed_form", False, ())


@pytest.mark.parametrize("method", ["cubic", "seed"])
def test_a_closed_form_through_a_disc_names_it_in_its_reason(
    seed_problem_dict: dict, method: str
) -> None:
    data = {**seed_problem_dict, "method": method, "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1}]}
    if method == "cubic":
        data["final_time"] = 5.0
    result = plan(Problem.from_dict(data))
    assert result.status == "infeasible"
    reason = result.infeasible_reason
    crosses = "obstacles.0" in {v.constraint for v in result.violations}
    assert (reason.code, reason.proven) == ("closed_form", False)
    assert reason.obstacles == ((0,) if crosses else ())
    assert f"method {method}" in reason.message
    open_trip = {"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 0}, "method": method}
    if method == "cubic":
        open_trip["final_time"] = 5.0
    plain = plan(Problem.from_dict(open_trip))  # straight along the headings: nothing broken
    assert plain.status in ("optimal", "feasible") and plain.infeasible_reason is None


def test_seed_cubic_cost_matches_closed_form(seed_problem_dict):
    # Straight line: omega = 0, v = sqrt(2) (30 t - 30 t^2); int_0^1 v^2 dt = 2 * 900 / 30 = 60.
    result = plan(Problem.from_dict({**seed_problem_dict, "method": "cubic", "final_time": 1.0}))
    assert result.cost_effort == pytest.approx(60.0, rel=1e-10)
    assert result.cost_time == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(5))
def test_hermite_meets_positions_and_velocities(seed):
    rng = np.random.default_rng(seed)
    p0, p1 = rng.normal(size=2) * 3
    r0, r1 = rng.normal(size=2)
    final_time = rng.uniform(0.5, 10)
    c = np.polynomial.Polynomial(hermite_coefficients(p0, r0, p1, r1, final_time))
    assert c(0) == pytest.approx(p0)
    assert c(final_time) == pytest.approx(p1)
    assert c.deriv()(0) == pytest.approx(r0)
    assert c.deriv()(final_time) == pytest.approx(r1)


def test_cubic_between_moving_poses_meets_headings():
    problem = Problem.from_dict(
        {
            "start": {"x": 0, "y": 0, "theta": 0.3, "v": 1.0},
            "goal": {"x": 6, "y": 2, "theta": -0.2, "v": 0.7},
            "method": "cubic",
            "final_time": 6.0,
        }
    )
    result = plan(problem)
    assert result.assessment.boundary_heading < 1e-9
    assert result.assessment.boundary_speed < 1e-9
    curve = cubic_curve(problem, 6.0)
    np.testing.assert_allclose(curve.x, result.curve.x)


def test_violations_carry_their_units():
    """The cubic misses the heading at rest by pi/4 (rad) at both ends; a disc in its way is
    crossed by some metres."""
    data = {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 5, "y": 5, "theta": 0},
        "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
        "method": "cubic",
        "final_time": 1.0,
    }
    violations = {
        v["constraint"]: (v["amount"], v["unit"])
        for v in plan(Problem.from_dict(data)).to_dict()["violations"]
    }
    assert violations["start.theta"] == (pytest.approx(math.pi / 4), "rad")
    assert violations["goal.theta"][1] == "rad"
    assert violations["obstacles.0"] == (pytest.approx(1.0, abs=1e-4), "m")
