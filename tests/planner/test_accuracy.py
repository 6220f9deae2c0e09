"""The reported numbers are the curve's own: the cost against scipy's adaptive quadrature,
near-stops inside the curve, and the issue's problems (issue 14, Numbers)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from planner import Problem, plan
from planner.curve import BezierCurve, FlatCurve
from planner.result import COST_TOLERANCE, effort_and_gap, speed_minima, stop_turn

DATA = Path(__file__).parent / "data"


def _v_omega(curve: FlatCurve, t: float) -> tuple[float, float]:
    """v and omega from the flat map on the curve's t-derivatives (no shared helper)."""
    flag = curve.flag(np.array([t]), 2)  # (2, 3, 1): x, y; value, d/dt, d2/dt2
    dx, dy, ddx, ddy = flag[0, 1, 0], flag[1, 1, 0], flag[0, 2, 0], flag[1, 2, 0]
    norm2 = dx * dx + dy * dy
    return math.sqrt(norm2), (dx * ddy - dy * ddx) / norm2 if norm2 > 0 else 0.0


def true_effort(curve: FlatCurve, omega_weight: float) -> float:
    """scipy's adaptive quad of v^2 + w omega^2, split at the speed minima of a fine grid."""
    t_final = curve.final_time
    grid = np.linspace(0.0, t_final, 400_001)
    flag = curve.flag(grid, 1)
    speed = np.hypot(flag[0, 1], flag[1, 1])
    inner = np.nonzero((speed[1:-1] < speed[:-2]) & (speed[1:-1] <= speed[2:]))[0] + 1
    # quad's first Kronrod nodes miss a layer thinner than they are spaced at a breakpoint:
    # add breakpoints at 10^-k of T on both sides of each minimum.
    offsets = t_final * np.logspace(-14, -1, 14)
    around = np.concatenate([[0.0], offsets, -offsets])
    points = sorted({float(p) for i in inner for p in grid[i] + around if 0.0 < p < t_final})

    def integrand(t: float) -> float:
        v, omega = _v_omega(curve, t)
        return v * v + omega_weight * omega * omega

    value, _ = quad(integrand, 0.0, t_final, points=points or None, limit=5000, epsrel=1e-10)
    return value


def _near_cusp(eps: float, at: float) -> BezierCurve:
    """Quadratic with Z'(tau) = (tau - at, eps): it slows to eps and its heading flips by pi."""
    p0 = np.array([0.0, 0.0])
    p1 = p0 + 0.5 * np.array([-at, eps])
    p2 = p1 + 0.5 * np.array([1.0 - at, eps])
    return BezierCurve(np.array([p0, p1, p2]), 1.0)


@pytest.mark.parametrize("eps", [1e-2, 1e-4, 1e-6])
def test_effort_resolves_a_thin_layer_inside_the_curve(eps: float) -> None:
    curve = _near_cusp(eps, 0.37)
    assert speed_minima(curve) == pytest.approx([0.37], abs=1e-12)
    effort, gap = effort_and_gap(curve, 1.0)
    assert gap < COST_TOLERANCE
    assert effort == pytest.approx(true_effort(curve, 1.0), rel=1e-4)
    # the layer's omega^2 dominates: about pi / (2 eps)
    assert effort > 0.9 * math.pi / (2 * eps)


def test_a_near_stop_that_flips_the_heading_is_a_turn_in_place() -> None:
    assert stop_turn(_near_cusp(1e-6, 0.37)) == pytest.approx(math.pi, abs=0.25)
    assert stop_turn(_near_cusp(1e-2, 0.37)) == 0.0  # slows to 1.6% of its peak: a drive


def _issue_problem(name: str) -> dict:
    return json.loads((DATA / name).read_text())


@pytest.mark.slow
def test_issue_14_cost_is_the_curves_own_with_two_quadrature_intervals() -> None:
    data = _issue_problem("issue14_quadrature.json")
    assert data["options"] == {"quadrature_intervals": 2}
    result = plan(Problem.from_dict(data))
    if result.status in ("optimal", "feasible"):
        w = data["weights"]["omega"]
        # Each drive's adaptive quadrature; a turn in place at a constant rate has
        # int omega^2 dt = (theta_1 - theta_0)^2 / d.
        truth = sum(true_effort(d.curve, w) for d in result.phases.drives) + w * sum(
            (t.theta[-1] - t.theta[0]) ** 2 / t.duration for t in result.phases.turns
        )
        assert result.cost_effort == pytest.approx(truth, rel=1e-3)
    else:
        names = {v.constraint for v in result.violations}
        # No default deadline: the plan is not cut by the machine's load, never a timeout.
        assert names & {"cost_accuracy", "forward_motion"}


def test_issue_14_a_max_with_a_moving_start_is_met() -> None:
    """The optimum brakes at a_max right at the moving start; the limit's refinement must
    still reach a plan proven within it in the default budget (it ended 3e-5 over)."""
    data = _issue_problem("issue14_a_max.json")
    result = plan(Problem.from_dict(data))
    assert result.status == "optimal", result.violations
    curve = result.curve
    flag = curve.flag(np.linspace(0.0, curve.final_time, 200_001), 2)
    dx, dy, ddx, ddy = flag[0, 1], flag[1, 1], flag[0, 2], flag[1, 2]
    accel = (dx * ddx + dy * ddy) / np.hypot(dx, dy)
    a_max = data["limits"]["a_max"]
    assert np.abs(accel).max() <= a_max * (1 + 1e-6)
    assert np.abs(accel).max() >= 0.99 * a_max  # it still brakes as hard as allowed
    assert np.hypot(dx[0], dy[0]) == pytest.approx(data["start"]["v"], abs=1e-6)
