"""Plans as phases (drive pieces and turns in place), and the polyline plan with turns at its
corners, checked on dense grids and against closed forms."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.integrate import quad

from planner import InvalidProblem, Problem
from planner.curve import BezierCurve
from planner.phases import Drive, Phases, Turn
from planner.polyline import polyline_phases, straight
from tests.conftest import de_casteljau

ROUTE = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 3.0]])
LIMITED = {
    "start": {"x": 0.0, "y": 0.0, "theta": 1.0},
    "goal": {"x": 4.0, "y": 3.0, "theta": -2.0},
    "limits": {"v_max": 0.5, "omega_max": 1.0, "a_max": 0.4},
}


def _dense(phases: Phases, points: int = 20001):
    t = np.linspace(0.0, phases.final_time, points)
    return t, phases.sample(t)


def test_polyline_plan_drives_the_route_and_turns_only_at_rest():
    phases = polyline_phases(Problem.from_dict(LIMITED), ROUTE)
    assert [p.kind for p in phases.items] == ["turn", "drive", "turn", "drive", "turn"]
    t, s = _dense(phases)
    # Ends: the start and goal poses.
    assert (s.x[0], s.y[0]) == (0.0, 0.0) and (s.x[-1], s.y[-1]) == (4.0, 3.0)
    assert s.theta[0] == pytest.approx(1.0) and s.theta[-1] == pytest.approx(-2.0)
    # On the route: every sample lies on one of the two segments.
    on_first = (np.abs(s.y) < 1e-12) & (s.x >= -1e-12) & (s.x <= 2 + 1e-12)
    on_second = np.abs((s.x - 2.0) * 3.0 - s.y * 2.0) < 1e-9
    assert np.all(on_first | on_second)
    # Turning only where the robot stands still, driving only along the segment's heading.
    turning = np.abs(s.omega) > 0
    assert np.all(s.v[turning] == 0.0)
    for drive in phases.drives:
        inside = (t > drive.start_time) & (t < drive.end_time)
        a, b = drive.curve.points[0], drive.curve.points[-1]
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        np.testing.assert_allclose(s.theta[inside], heading, atol=1e-12)
        np.testing.assert_allclose(s.omega[inside], 0.0, atol=1e-12)


def test_polyline_plan_meets_its_limits_on_a_dense_grid():
    limits = LIMITED["limits"]
    phases = polyline_phases(Problem.from_dict(LIMITED), ROUTE)
    _, s = _dense(phases)
    assert s.v.max() <= limits["v_max"] * (1 + 1e-9)
    assert np.abs(s.omega).max() <= limits["omega_max"] * (1 + 1e-9)
    assert np.abs(s.accel).max() <= limits["a_max"] * (1 + 1e-9)
    wheels = {**LIMITED, "limits": {"wheel_speed_max": 0.3, "track_width": 0.5}}
    _, s = _dense(polyline_phases(Problem.from_dict(wheels), ROUTE))
    rim = np.maximum(np.abs(s.v + 0.25 * s.omega), np.abs(s.v - 0.25 * s.omega))
    assert rim.max() <= 0.3 * (1 + 1e-9)


def test_each_phase_takes_its_cheapest_duration_without_limits():
    """Straight piece: 1.2 L^2 / T + w_T T is least at T = L sqrt(1.2 / w_T); a turn by a:
    w_omega a^2 / tau + w_T tau is least at tau = |a| sqrt(w_omega / w_T)."""
    data = {**LIMITED, "limits": {}, "weights": {"omega": 0.4, "time": 2.0}}
    phases = polyline_phases(Problem.from_dict(data), ROUTE)
    drive = phases.drives[1]
    length = math.hypot(2.0, 3.0)
    assert drive.duration == pytest.approx(length * math.sqrt(1.2 / 2.0), rel=1e-9)
    first = phases.turns[0]
    angle = abs(first.theta[-1] - first.theta[0])
    assert angle == pytest.approx(1.0)  # from the start heading to the first segment's
    assert first.duration == pytest.approx(angle * math.sqrt(0.4 / 2.0), rel=1e-9)


def test_fixed_final_time_and_time_bounds_are_met():
    fixed = {**LIMITED, "final_time": 40.0}
    assert polyline_phases(Problem.from_dict(fixed), ROUTE).final_time == pytest.approx(40.0)
    too_short = {**LIMITED, "final_time": 5.0}  # v_max 0.5 m/s alone needs 1.5 L / v_max
    assert polyline_phases(Problem.from_dict(too_short), ROUTE) is None
    no_time_weight = {**LIMITED, "weights": {"omega": 0.1, "time": 0.0}}
    phases = polyline_phases(Problem.from_dict(no_time_weight), ROUTE)
    assert phases.final_time == pytest.approx(60.0)  # the upper bound: slower is cheaper
    moving = {**LIMITED, "start": {**LIMITED["start"], "v": 0.2}}
    assert polyline_phases(Problem.from_dict(moving), ROUTE) is None


def test_straight_piece_and_turn_costs_against_quadrature():
    piece = straight(np.array([1.0, 2.0]), np.array([4.0, 6.0]), 3.0)
    v2 = quad(lambda t: Phases.of(piece).sample(np.array([t])).v[0] ** 2, 0.0, 3.0)[0]
    assert v2 == pytest.approx(1.2 * 25.0 / 3.0, rel=1e-9)
    turn = Turn(0.0, 2.0, 0.0, 0.0, np.array([0.3, -0.5, 1.7, 2.0]))
    w2 = quad(lambda t: turn.sample(np.array([t])).omega[0] ** 2, 0.0, 2.0)[0]
    assert turn.turn_integral() == pytest.approx(w2, rel=1e-9)


def test_phases_round_trip_through_their_json():
    phases = polyline_phases(Problem.from_dict(LIMITED), ROUTE)
    back = Phases.from_dicts(phases.to_dicts(), phases.final_time)
    t = np.linspace(0.0, phases.final_time, 997)
    a, b = phases.sample(t), back.sample(t)
    for name in ("x", "y", "theta", "v", "omega"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-12)


def _broken(edit) -> list[tuple[str, str]]:
    phases = polyline_phases(Problem.from_dict(LIMITED), ROUTE)
    data = copy.deepcopy(phases.to_dicts())
    edit(data)
    with pytest.raises(InvalidProblem) as caught:
        Phases.from_dicts(data, phases.final_time)
    return [(e.field, e.message) for e in caught.value.errors]


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (lambda d: d.clear(), "plan.phases", "non-empty list"),
        (lambda d: d[0].update(kind="fly"), "plan.phases.0.kind", '"drive" or "turn"'),
        (lambda d: d[1].update(end_time=d[1]["start_time"]), "plan.phases.1.end_time", "> start"),
        (
            lambda d: d[2].update(start_time=d[2]["start_time"] + 0.1),
            "plan.phases.2.start_time",
            "tile",
        ),
        (lambda d: d[0].update(start_time=0.2), "plan.phases.0.start_time", "start at 0"),
        (
            lambda d: d[-1].update(end_time=d[-1]["end_time"] + 1),
            "plan.phases.4.end_time",
            "final_time",
        ),
        (lambda d: d[1]["x"].__setitem__(3, 2.5), "plan.phases.2", "start where"),
        (lambda d: d[2]["theta"].__setitem__(0, 0.5), "plan.phases.2", "heading"),
        (lambda d: d[2].update(theta=[]), "plan.phases.2.theta", "list of 1 to"),
        (lambda d: d[2].update(x=math.nan), "plan.phases.2.x", "finite"),
        (lambda d: d[2].update(x=True), "plan.phases.2.x", "number"),
        (lambda d: d[1].update(basis="spline"), "plan.phases.1", "basis"),
    ],
)
def test_broken_phases_name_their_field(edit, field, words):
    errors = _broken(edit)
    assert len(errors) == 1
    assert errors[0][0] == field
    assert words in errors[0][1]


def test_a_turn_must_meet_a_drive_at_rest_and_drives_join_c2():
    moving = BezierCurve(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), 1.0)  # v > 0 at the end
    turn = Turn(1.0, 1.0, 2.0, 0.0, np.array([0.0, 1.0]))
    data = Phases((Drive(0.0, moving), turn)).to_dicts()
    with pytest.raises(InvalidProblem, match="at rest"):
        Phases.from_dicts(data, 2.0)
    # Two drives whose velocities differ at the join.
    second = BezierCurve(np.array([[2.0, 0.0], [2.0, 1.0], [2.0, 2.0]]), 1.0)
    data = Phases((Drive(0.0, moving), Drive(1.0, second))).to_dicts()
    with pytest.raises(InvalidProblem, match="continuous velocity"):
        Phases.from_dicts(data, 2.0)


def test_each_phase_samples_on_its_own_unit_grid():
    """A phase at normalised times tau, against de Casteljau's evaluation of its own
    polynomials (the judge samples each phase on one cached tau grid): a curved drive's
    position, speed |Z'| / T and heading, a turn's heading and rate theta' / d."""
    tau = np.linspace(0.0, 1.0, 41)
    points = np.array([[0.0, 0.0], [1.0, 0.2], [1.5, 1.4], [3.0, 1.0], [4.0, 2.5]])
    drive = Drive(2.0, BezierCurve(points, 3.0))
    s = drive.sample_normalised(tau)
    position = np.array([de_casteljau(points, t) for t in tau])
    velocity = np.array([de_casteljau(4.0 * np.diff(points, axis=0), t) for t in tau]) / 3.0
    np.testing.assert_allclose(np.column_stack([s.x, s.y]), position, atol=1e-12)
    np.testing.assert_allclose(s.v, np.hypot(velocity[:, 0], velocity[:, 1]), atol=1e-12)
    np.testing.assert_allclose(s.theta, np.arctan2(velocity[:, 1], velocity[:, 0]), atol=1e-12)
    theta = np.array([0.5, 0.5, 1.7, 2.0])
    turn = Turn(5.0, 2.0, 4.0, 2.5, theta)
    s = turn.sample_normalised(tau)
    rate = np.array([de_casteljau(3.0 * np.diff(theta), t) for t in tau]) / 2.0
    np.testing.assert_allclose(s.theta, [de_casteljau(theta, t) for t in tau], atol=1e-12)
    np.testing.assert_allclose(s.omega, rate, atol=1e-12)
    assert np.all(s.x == 4.0) and np.all(s.y == 2.5) and np.all(s.v == 0.0)
