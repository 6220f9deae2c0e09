"""Closed-loop tracking (Exercise 4), against the closed-form behaviour of the loop."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from planner import InvalidProblem, Problem, plan
from planner.tracking import (
    MAX_STEPS,
    FeedbackLinearization,
    ReferencePoint,
    RolloutRequest,
    rollout,
)


@pytest.fixture(scope="module")
def seed_plan() -> dict:
    problem = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 5, "y": 5, "theta": 0}}
    result = plan(Problem.from_dict(problem))
    assert result.status == "optimal"
    return result.to_dict()


@pytest.mark.parametrize("seed", range(5))
def test_closed_loop_equations_of_exercise_4_3(seed):
    rng = np.random.default_rng(seed)
    theta = float(rng.normal())
    vpx, vpy = rng.normal(size=2)
    law = FeedbackLinearization(epsilon=float(rng.uniform(0.05, 0.5)), gain=1.0)
    v, omega = law.linearize(theta, vpx, vpy)
    c, s = math.cos(theta), math.sin(theta)
    # The unicycle driven by the law ...
    xdot, ydot, thetadot = v * c, v * s, omega
    # ... is the seed's closed loop:
    assert xdot == pytest.approx(vpx * c**2 + vpy * s * c)
    assert ydot == pytest.approx(vpx * c * s + vpy * s**2)
    assert thetadot == pytest.approx((vpy * c - vpx * s) / law.epsilon)
    # and P moves with exactly the commanded velocity (two integrators).
    eps = law.epsilon
    assert xdot - eps * thetadot * s == pytest.approx(vpx)
    assert ydot + eps * thetadot * c == pytest.approx(vpy)


def test_simulated_derivatives_follow_the_closed_loop(seed_plan):
    # Finite differences of a simulated run match x' = v cos theta etc. with the applied input.
    run = rollout(
        RolloutRequest.from_dict(
            {"plan": seed_plan, "dt": 0.001, "initial_error": {"x": 0.2, "y": -0.1}}
        )
    )
    dt = np.diff(run.t)
    mid_theta = run.state[2, :-1] + 0.5 * np.diff(np.unwrap(run.state[2]))
    xdot = np.diff(run.state[0]) / dt
    ydot = np.diff(run.state[1]) / dt
    v = run.inputs[0, :-1]
    k = slice(0, 200)  # the transient, where the controller works hardest
    np.testing.assert_allclose(xdot[k], (v * np.cos(mid_theta))[k], atol=1e-2)
    np.testing.assert_allclose(ydot[k], (v * np.sin(mid_theta))[k], atol=1e-2)


def test_no_error_in_none_out(seed_plan):
    run = rollout(RolloutRequest.from_dict({"plan": seed_plan}))
    assert run.metrics["max_position_error"] < 1e-6
    assert run.metrics["final_wheel_position_error"] < 1e-6
    assert run.metrics["saturated_fraction"] == 0.0
    # The reference is the plan itself, evaluated from its exact flat outputs.
    assert run.reference[0, 0] == 0.0 and run.reference[0, -1] == pytest.approx(5.0)


@pytest.mark.parametrize("gain", [0.5, 2.0, 5.0])
def test_p_error_decays_exponentially(seed_plan, gain):
    eps = 0.2
    e0 = (0.3, -0.2, 0.25)
    run = rollout(
        RolloutRequest.from_dict(
            {
                "plan": seed_plan,
                "controller": {"epsilon": eps, "gain": gain},
                "initial_error": {"x": e0[0], "y": e0[1], "theta": e0[2]},
                "dt": 0.005,
            }
        )
    )
    # e(0) is the offset of P: the wheel offset plus eps times the heading change.
    theta_ref = run.reference[2, 0]
    e_x = e0[0] + eps * (math.cos(theta_ref + e0[2]) - math.cos(theta_ref))
    e_y = e0[1] + eps * (math.sin(theta_ref + e0[2]) - math.sin(theta_ref))
    initial = math.hypot(e_x, e_y)
    assert run.p_error[0] == pytest.approx(initial, rel=1e-12)
    for when in (0.2, 0.5, 1.0, 2.0):
        i = int(np.argmin(np.abs(run.t - when / gain)))
        expected = initial * math.exp(-gain * run.t[i])
        assert run.p_error[i] == pytest.approx(expected, rel=1e-5)


def test_saturation_is_respected_and_reported(seed_plan):
    run = rollout(
        RolloutRequest.from_dict(
            {
                "plan": seed_plan,
                "initial_error": {"x": -0.5, "y": 0.4, "theta": 0.5},
                "controller": {"epsilon": 0.1, "gain": 4.0},
                "limits": {"v_max": 0.9, "omega_max": 1.0},
            }
        )
    )
    assert np.abs(run.inputs[0]).max() <= 0.9 + 1e-12
    assert np.abs(run.inputs[1]).max() <= 1.0 + 1e-12
    assert run.metrics["saturated_fraction"] > 0.0
    assert run.metrics["max_abs_omega"] == pytest.approx(1.0)
    assert run.saturated.any()


def test_digital_control_error_shrinks_with_the_period(seed_plan):
    errors = []
    periods = [0.08, 0.04, 0.02]
    for period in periods:
        run = rollout(
            RolloutRequest.from_dict({"plan": seed_plan, "dt": 0.001, "sample_time": period})
        )
        errors.append(run.metrics["max_position_error"])
    assert all(np.isfinite(errors)) and max(errors) < 0.2
    orders = [math.log(errors[i] / errors[i + 1], 2) for i in range(2)]
    # A zero-order hold leaves an error of first order in the period.
    assert all(0.7 < order < 1.3 for order in orders), orders


def test_noise_is_reproducible_from_its_seed(seed_plan):
    request = {"plan": seed_plan, "noise": {"position_std": 0.01, "heading_std": 0.01, "seed": 7}}
    first = rollout(RolloutRequest.from_dict(request))
    again = rollout(RolloutRequest.from_dict(request))
    other = rollout(RolloutRequest.from_dict({**request, "noise": {**request["noise"], "seed": 8}}))
    np.testing.assert_array_equal(first.state, again.state)
    assert not np.array_equal(first.state, other.state)
    assert first.metrics["max_position_error"] > 1e-4


def test_duration_defaults_past_the_plan_and_holds_the_goal(seed_plan):
    run = rollout(RolloutRequest.from_dict({"plan": seed_plan, "controller": {"gain": 2.0}}))
    assert run.t[-1] == pytest.approx(seed_plan["final_time"] + 2.5, abs=0.01)
    assert np.all(run.reference[0, run.t > seed_plan["final_time"]] == pytest.approx(5.0))
    assert seed_plan["final_time"] in run.t  # no RK4 step straddles the plan's end


@pytest.mark.parametrize("method", ["cubic", "seed"])
def test_any_method_can_be_tracked(method):
    problem = {
        "start": {"x": 0, "y": 0},
        "goal": {"x": 5, "y": 5},
        "method": method,
        "final_time": 8.0,
    }
    plan_json = plan(Problem.from_dict(problem)).to_dict()
    assert plan_json["flat_outputs"]["basis"] == "monomial"
    run = rollout(RolloutRequest.from_dict({"plan": plan_json, "initial_error": {"x": 0.1}}))
    assert run.metrics["final_position_error"] < 1e-3


def test_tracked_path_clearance_is_reported(seed_plan):
    disc = {"x": 2.5, "y": 2.5, "radius": 1.0}
    planned = plan(
        Problem.from_dict(
            {"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}, "obstacles": [disc]}
        )
    )
    ideal = rollout(RolloutRequest.from_dict({"plan": planned.to_dict(), "obstacles": [disc]}))
    assert ideal.metrics["min_clearance"] == pytest.approx(planned.assessment.min_sampled, abs=2e-3)
    # Start offset towards the disc, with a slow loop: the tracked path passes closer.
    mid = planned.trajectory()
    side = 1.0 if mid["y"][50] > mid["x"][50] else -1.0  # +1: the plan passes above the disc
    off = rollout(
        RolloutRequest.from_dict(
            {
                "plan": planned.to_dict(),
                "obstacles": [disc],
                "controller": {"gain": 0.3},
                "initial_error": {"x": 0.8 * side, "y": -0.8 * side},
            }
        )
    )
    assert off.metrics["min_clearance"] < ideal.metrics["min_clearance"]


class _Stop:
    def __call__(self, x: float, y: float, theta: float, ref: ReferencePoint):
        return 0.0, 0.0


def test_controller_can_be_swapped(seed_plan):
    request = RolloutRequest.from_dict({"plan": seed_plan, "duration": 1.0})
    run = rollout(request, controller=_Stop())
    assert np.all(run.state[0] == 0.0) and np.all(run.inputs == 0.0)


BAD = [
    ({"controller": {"epsilon": 0.0}}, "controller.epsilon"),
    ({"controller": {"epsilon": -0.1}}, "controller.epsilon"),
    ({"controller": {"gain": -1.0}}, "controller.gain"),
    ({"dt": 0.0}, "dt"),
    ({"dt": -0.01}, "dt"),
    ({"dt": 5.0}, "dt"),
    ({"dt": math.nan}, "dt"),
    ({"initial_error": {"x": math.inf}}, "initial_error.x"),
    ({"sample_time": 0.001, "dt": 0.01}, "sample_time"),
    ({"duration": -1.0}, "duration"),
    ({"duration": 1e7}, "duration"),
    ({"noise": {"position_std": -0.1}}, "noise.position_std"),
    ({"limits": {"v_max": 0.0}}, "limits.v_max"),
    ({"obstacles": [{"x": 0, "y": 0, "radius": -1}]}, "obstacles.0.radius"),
    (
        {"plan": {"final_time": 1.0, "flat_outputs": {"basis": "spline", "x": [0], "y": [0]}}},
        "plan.flat_outputs",
    ),
    ({"plan": None}, "plan.flat_outputs"),
    ({"colour": 1}, "colour"),
]


@pytest.mark.parametrize("change,field", BAD, ids=[b[1] + str(i) for i, b in enumerate(BAD)])
def test_bad_rollout_input_names_the_field(seed_plan, change, field):
    with pytest.raises(InvalidProblem) as info:
        RolloutRequest.from_dict({"plan": seed_plan, **change})
    assert field in [e.field for e in info.value.errors]
    assert field in str(info.value)


def test_step_budget_is_documented_in_the_message(seed_plan):
    with pytest.raises(InvalidProblem, match=str(MAX_STEPS)):
        RolloutRequest.from_dict({"plan": seed_plan, "dt": 0.0001, "duration": 100.0})


def test_headings_are_wrapped():
    result = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0, "theta": math.pi / 2},
                "goal": {"x": -5, "y": 0, "theta": -math.pi / 2},
            }
        )
    )
    body = rollout(RolloutRequest.from_dict({"plan": result.to_dict()})).to_dict()
    for part in ("trajectory", "reference"):
        assert all(-math.pi < th <= math.pi + 1e-12 for th in body[part]["theta"])


@pytest.mark.parametrize(
    "plan_json,words",
    [
        (
            {
                "final_time": 1,
                "flat_outputs": {
                    "basis": "bezier",
                    "final_time": 1,
                    "x": [0.0] * 65,
                    "y": [0.0] * 65,
                },
            },
            "at most 64",
        ),
        (
            {
                "final_time": 1,
                "flat_outputs": {
                    "basis": "monomial",
                    "final_time": 1,
                    "x": [0, 0, 1e300],
                    "y": [0],
                },
            },
            "leaves",
        ),
    ],
)
def test_unreasonable_curves_are_refused(plan_json, words):
    with pytest.raises(InvalidProblem, match=words):
        RolloutRequest.from_dict({"plan": plan_json})


def test_gain_beyond_the_integrators_stability_is_refused(seed_plan):
    with pytest.raises(InvalidProblem) as info:
        RolloutRequest.from_dict({"plan": seed_plan, "controller": {"gain": 1000}})
    assert info.value.field == "controller.gain"
    with pytest.raises(InvalidProblem) as info:
        RolloutRequest.from_dict(
            {"plan": seed_plan, "controller": {"gain": 50}, "dt": 0.001, "sample_time": 0.1}
        )
    assert info.value.field == "sample_time"


def test_a_plan_final_time_other_than_its_curves_is_refused(seed_plan):
    # 7.8 s against a curve of 1000 s: which one the rollout would follow is a guess.
    curve = {**seed_plan["flat_outputs"], "final_time": 1000.0}
    with pytest.raises(InvalidProblem) as info:
        RolloutRequest.from_dict({"plan": {**seed_plan, "final_time": 7.8, "flat_outputs": curve}})
    errors = {e.field: e.message for e in info.value.errors}
    assert set(errors) == {"plan.final_time", "plan.flat_outputs.final_time"}
    assert errors["plan.final_time"].startswith(
        "7.8 s disagrees with plan.flat_outputs.final_time (1000 s)"
    )
    assert errors["plan.flat_outputs.final_time"].startswith(
        "1000 s disagrees with plan.final_time (7.8 s)"
    )
    # Rounding (a plan written with fewer digits) is within the tolerance.
    final_time = seed_plan["final_time"]
    close = {**seed_plan, "final_time": final_time * (1 + 1e-9)}
    assert RolloutRequest.from_dict({"plan": close}).curve.final_time == pytest.approx(final_time)


@pytest.mark.parametrize("epsilon", [1e-9, 1e-300, 1e-3])
def test_an_epsilon_that_makes_the_heading_stiff_is_refused(seed_plan, epsilon):
    # omega = (v_Py cos - v_Px sin) / epsilon: the heading settles at a rate K + |v| / epsilon,
    # which RK4 at dt follows only up to about 2.8 / dt. Past it the error grows (|omega| 2e9).
    with pytest.raises(InvalidProblem) as info:
        RolloutRequest.from_dict({"plan": seed_plan, "controller": {"epsilon": epsilon}})
    assert [e.field for e in info.value.errors] == ["controller.epsilon"]
    message = info.value.errors[0].message
    assert message.startswith(f"epsilon = {epsilon:.3g} m is too small for dt = 0.01 s")
    assert "K + |v| / epsilon" in message and "at most 2 (RK4 is stable to about 2.8)" in message
    # The least epsilon it names is accepted, and the loop it gives converges.
    least = float(re.search(r"epsilon >= ([0-9.e+-]+) m", message).group(1))
    run = rollout(
        RolloutRequest.from_dict(
            {"plan": seed_plan, "controller": {"epsilon": least}, "initial_error": {"x": 0.1}}
        )
    )
    assert run.metrics["final_position_error"] < 1e-6
    assert run.metrics["max_abs_omega"] < 100


def test_a_held_command_refuses_an_epsilon_too_small_for_its_period(seed_plan):
    # A zero-order hold over sample_time is stable only while rate x sample_time < 2.
    with pytest.raises(InvalidProblem) as info:
        RolloutRequest.from_dict(
            {
                "plan": seed_plan,
                "controller": {"epsilon": 0.01},
                "dt": 0.001,
                "sample_time": 0.05,
            }
        )
    assert [e.field for e in info.value.errors] == ["controller.epsilon"]
    assert "sample_time = 0.05 s" in info.value.errors[0].message
