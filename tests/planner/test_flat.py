import math

import numpy as np
import pytest

from planner import flat
from planner.curve import (
    BezierCurve,
    PiecewiseHodograph,
    sample_normalised,
)
from planner.quadrature import piecewise_rule


def test_forward_then_reverse_is_identity():
    rng = np.random.default_rng(3)
    n = 50
    x, y = rng.normal(size=(2, n))
    theta = rng.uniform(-math.pi, math.pi, n)
    v = rng.uniform(0.1, 2.0, n)
    omega = rng.normal(size=n)
    accel = rng.normal(size=n)
    back = flat.reverse(flat.forward(x, y, theta, v, omega, accel))
    np.testing.assert_allclose(back.x, x)
    np.testing.assert_allclose(back.y, y)
    np.testing.assert_allclose(np.cos(back.theta), np.cos(theta), atol=1e-12)
    np.testing.assert_allclose(np.sin(back.theta), np.sin(theta), atol=1e-12)
    np.testing.assert_allclose(back.v, v)
    np.testing.assert_allclose(back.omega, omega, atol=1e-12)
    np.testing.assert_allclose(back.accel, accel, atol=1e-12)


def test_forward_refuses_reverse_motion():
    with pytest.raises(ValueError, match="forward"):
        flat.forward(0, 0, 0, -1.0, 0)


def test_speed_and_omega_use_the_squares():
    # The seed's formulas omit the squares: v = sqrt(z1' + z2') is wrong for z' = (3, 4).
    zflag = np.zeros((2, 3, 1))
    zflag[0, 1], zflag[1, 1] = 3.0, 4.0
    zflag[0, 2], zflag[1, 2] = -4.0, 3.0  # perpendicular acceleration of size 5
    traj = flat.reverse(zflag)
    assert traj.v[0] == pytest.approx(5.0)
    assert traj.omega[0] == pytest.approx((3 * 3 - (-4) * 4) / 25)  # = 1 rad/s
    assert traj.theta[0] == pytest.approx(math.atan2(4, 3))


def _flag_of_polynomial(a, b, t, end=None):
    """Flag of z(t) = a t^2 / 2 + b t^3 / 6 (leaving rest at 0) or the mirrored arrival."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if end is None:
        z = a * t**2 / 2 + b * t**3 / 6
        d1 = a * t + b * t**2 / 2
        d2 = a + b * t
    else:  # z(t) = a s^2 / 2 + b s^3 / 6 with s = end - t: arrives at rest at t = end
        s = end - t
        z = a * s**2 / 2 + b * s**3 / 6
        d1 = -(a * s + b * s**2 / 2)
        d2 = a + b * s
        b = -b
    return np.stack([np.array([[z[i]], [d1[i]], [d2[i]], [b[i]]]) for i in range(2)])


def test_rest_limits_leaving_rest():
    a, b = [0.8, 0.3], [-0.5, 1.1]
    at_rest = flat.reverse(_flag_of_polynomial(a, b, 0.0), side="after")
    expected_omega = (a[0] * b[1] - a[1] * b[0]) / (2 * (a[0] ** 2 + a[1] ** 2))
    assert at_rest.theta[0] == pytest.approx(math.atan2(a[1], a[0]))
    assert at_rest.omega[0] == pytest.approx(expected_omega)
    assert at_rest.v[0] == 0.0
    assert np.isfinite(at_rest.omega[0])
    # The limit agrees with the plain formula just after the start.
    near = flat.reverse(_flag_of_polynomial(a, b, 1e-5))
    assert near.theta[0] == pytest.approx(at_rest.theta[0], abs=1e-4)
    assert near.omega[0] == pytest.approx(at_rest.omega[0], rel=1e-3)


def test_rest_limits_arriving_at_rest():
    a, b = [0.8, 0.3], [-0.5, 1.1]
    end = 2.0
    at_rest = flat.reverse(_flag_of_polynomial(a, b, end, end=end), side="before")
    # Arriving, the robot decelerates: its heading is that of -z''(T).
    assert at_rest.theta[0] == pytest.approx(math.atan2(-a[1], -a[0]))
    near = flat.reverse(_flag_of_polynomial(a, b, end - 1e-5, end=end))
    assert near.theta[0] == pytest.approx(at_rest.theta[0], abs=1e-4)
    assert near.omega[0] == pytest.approx(at_rest.omega[0], rel=1e-3)
    assert at_rest.accel[0] == pytest.approx(-math.hypot(*a))


def test_wrap_angle_range():
    angles = flat.wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, 0.1, -7.0]))
    assert np.all(angles > -math.pi) and np.all(angles <= math.pi)
    assert angles[0] == pytest.approx(math.pi) and angles[1] == pytest.approx(math.pi)


@pytest.mark.parametrize(
    "points",
    [
        [[0, 0], [0, 0], [1, 0], [2, 1], [3, 3], [3, 3]],  # rest to rest: factored at both ends
        [[0, 0], [0, 0], [1, 0.5], [2, -0.5], [4, 1]],  # rest start, moving goal
        [[0, 0], [1, 0.5], [2, -0.5], [4, 1]],  # moving ends
        [[0, 0], [1, 1]],  # a straight line: W of degree 0
        [[1.0, 2.0]],  # a point
    ],
)
def test_piecewise_hodograph_matches_the_curve_at_the_rules_nodes(points):
    """v and omega interval by interval on one unit grid are the curve's at the rule's
    nodes lo + h u, to rounding: the graded ends' nodes 1e-10 of an interval off a break,
    an interval of 1e-10 and an empty one (two equal breaks, as two minima that merge)
    included."""
    curve = BezierCurve(np.array(points, dtype=float), 2.5)
    breaks = np.array([0.0, 0.31, 0.31, 0.31 + 1e-10, 0.64, 1.0])
    unit, _ = piecewise_rule(np.array([0.0, 1.0]), 4, 8, 0.95, 10)
    nodes, _ = piecewise_rule(breaks, 4, 8, 0.95, 10)
    v, omega = PiecewiseHodograph.of(curve, breaks).speed_and_turn_rate(unit)
    direct = sample_normalised(curve, nodes)
    assert v.shape == omega.shape == nodes.shape
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(omega))
    np.testing.assert_allclose(v, direct.v, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(omega, direct.omega, rtol=1e-10, atol=1e-12)
