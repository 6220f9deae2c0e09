"""Every invalid input raises InvalidProblem (a ValueError) naming the field."""

import math

import pytest

from planner import InvalidProblem, Problem

BASE = {"start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 5, "y": 5, "theta": 0}}


def _with(**changes):
    problem = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    for path, value in changes.items():
        keys = path.split("__")
        target = problem
        for key in keys[:-1]:
            target = target.setdefault(key, {})
        target[keys[-1]] = value
    return problem


CASES = [
    (_with(start__x=math.nan), "start.x", "finite"),
    (_with(goal__y=math.inf), "goal.y", "finite"),
    (_with(start__theta=-math.inf), "start.theta", "finite"),
    (_with(obstacles=[{"x": 1, "y": 1, "radius": 0.0}]), "obstacles.0.radius", "> 0"),
    (
        _with(obstacles=[{"x": 9, "y": 9, "radius": 1}, {"x": 1, "y": 3, "radius": -1}]),
        "obstacles.1.radius",
        "> 0",
    ),
    (_with(obstacles=[{"x": 9, "y": math.nan, "radius": 1}]), "obstacles.0.y", "finite"),
    (_with(final_time_bounds=[10.0, 2.0]), "final_time_bounds", "inverted"),
    (_with(final_time_bounds=[0.0, 2.0]), "final_time_bounds.0", ">= 0.001"),
    (_with(obstacles=[{"x": 0.5, "y": 0, "radius": 1}]), "start", "inside obstacle 0"),
    (
        _with(obstacles=[{"x": 5, "y": 6.2, "radius": 1}], robot_radius=0.3),
        "goal",
        "inside obstacle 0",
    ),
    (_with(limits={"v_max": 0.0}), "limits.v_max", "> 0"),
    (_with(limits={"omega_max": -1.0}), "limits.omega_max", "> 0"),
    (_with(limits={"a_max": math.nan}), "limits.a_max", "finite"),
    (_with(limits={"wheel_speed_max": 1.0}), "limits.track_width", "together"),
    (_with(method="cubic"), "final_time", "needs a final_time"),
    (_with(goal__x=0, goal__y=0), "goal", "nothing to plan"),
    # A turn in place is the optimal method's, both ends at rest (tests/planner/test_turns.py).
    (_with(goal__x=0, goal__y=0, goal__theta=1.0, goal__v=0.5), "goal", "turn in place"),
    (
        _with(goal__x=0, goal__y=0, goal__theta=1.0, method="cubic", final_time=2.0),
        "goal",
        "only the optimal method",
    ),
    (_with(goal__x=0, goal__y=0, goal__theta=1.0, options={"turns": "none"}), "goal", "at_rest"),
    (_with(start__v=-0.5), "start.v", "forward only"),
    (_with(goal__v=-1), "goal.v", "forward only"),
    (_with(method="rrt"), "method", "one of"),
    (_with(samples=1), "samples", "integer in"),
    (_with(samples=10**6), "samples", "integer in"),
    (_with(weights={"omega": -0.1}), "weights.omega", ">= 0"),
    (_with(robot_radius=-0.1), "robot_radius", ">= 0"),
    (_with(start__x="1"), "start.x", "number"),
    (_with(colour="red"), "colour", "unknown field"),
    (_with(options={"degree": 3}), "options.degree", "in [5, 20]"),
    (_with(final_time=-1.0), "final_time", ">= 0.001"),
    (_with(final_time=1e-300, method="cubic"), "final_time", ">= 0.001"),
    (_with(start__theta=1e300), "start.theta", "<= 10000"),
    (_with(start__x=10**400), "start.x", "finite"),
    (_with(obstacles=[{"x": 1e200, "y": 0, "radius": 1}]), "obstacles.0.x", "<= 100000"),
    (_with(options={"disc_samples": 200}), "options.disc_samples", "in [4, 40]"),
    ({"goal": {"x": 1, "y": 1}}, "start", "required"),
    (_with(start__x=1e9), "start.x", "within"),
    (
        _with(obstacles=[{"x": 100.0 * i, "y": 50.0, "radius": 1.0} for i in range(65)]),
        "obstacles",
        "at most 64",
    ),
]


@pytest.mark.parametrize("data,field,words", CASES, ids=[c[1] + ":" + c[2] for c in CASES])
def test_invalid_input_names_the_field(data, field, words):
    with pytest.raises(InvalidProblem) as info:
        Problem.from_dict(data)
    fields = [e.field for e in info.value.errors]
    assert field in fields
    message = next(e.message for e in info.value.errors if e.field == field)
    assert words in message
    assert field in str(info.value)
    assert isinstance(info.value, ValueError)


def test_errors_are_listed_one_per_field():
    data = _with(start__x=math.nan, goal__y=math.inf, limits={"v_max": -1})
    with pytest.raises(InvalidProblem) as info:
        Problem.from_dict(data)
    assert {e.field for e in info.value.errors} == {"start.x", "goal.y", "limits.v_max"}


def test_defaults_follow_the_contract():
    p = Problem.from_dict(BASE)
    assert p.method == "optimal"
    assert p.weights.omega == 0.1 and p.weights.time == 1.0
    assert p.final_time is None and p.final_time_bounds == (0.1, 60.0)
    assert p.samples == 101 and p.obstacles == () and p.robot_radius == 0.0
    assert p.start.v == 0.0 and p.limits.v_max is None


def test_round_trip_through_dict():
    data = _with(obstacles=[{"x": 2, "y": 3, "radius": 0.5}], limits={"v_max": 1.5}, final_time=8.0)
    p = Problem.from_dict(data)
    assert Problem.from_dict({k: v for k, v in p.to_dict().items()}) == p


def test_a_missing_pose_is_one_error_not_three():
    with pytest.raises(InvalidProblem) as caught:
        Problem.from_dict({"goal": {"x": 5, "y": 5}, "obstacles": [{"x": 1, "y": 1, "radius": 0}]})
    # No "start.x: must be finite" for the placeholder; the other field's error still comes.
    assert [(e.field, e.message) for e in caught.value.errors] == [
        ("start", "field required"),
        ("obstacles.0.radius", "must be > 0"),
    ]
