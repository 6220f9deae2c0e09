"""Limits proven for all t: the certified peaks of v, |omega|, |dv/dt| and the wheel speeds
against dense sampling of the flat map, and the margins a plan reports."""

from __future__ import annotations

import numpy as np
import pytest

from planner import Problem, plan
from planner.curve import BezierCurve, sample_normalised
from planner.limits import (
    PiecePolynomials,
    accel_peak,
    certified_peaks,
    speed_peak,
    turn_rate_peak,
    wheel_peak,
)
from planner.phases import Phases, Turn
from planner.problem import Limits

TAU = np.linspace(0.0, 1.0, 400_001)


def _curves():
    rng = np.random.default_rng(4)
    for case in range(8):
        points = rng.normal(size=(10, 2)) * 2.0
        if case % 2 == 0:  # at rest at both ends
            points[1], points[-2] = points[0], points[-1]
        elif case % 4 == 1:  # at rest at the start only
            points[1] = points[0]
        yield BezierCurve(points, float(rng.uniform(1.0, 6.0)))


@pytest.mark.parametrize("curve", list(_curves()))
def test_certified_peaks_bound_the_sampled_ones_tightly(curve):
    s = sample_normalised(curve, TAU)
    poly = PiecePolynomials.of(curve.points)
    T = curve.final_time
    half_track = 0.3
    wheel = np.maximum(np.abs(s.v + half_track * s.omega), np.abs(s.v - half_track * s.omega))
    for proven, sampled in (
        (speed_peak(poly) / T, s.v.max()),
        (turn_rate_peak(poly) / T, np.abs(s.omega).max()),
        (accel_peak(poly) / T**2, np.abs(s.accel).max()),
        (wheel_peak(poly, half_track) / T, wheel.max()),
    ):
        assert proven >= sampled * (1 - 1e-12)
        # Dense sampling misses the true peak by at most a little: the bound is tight.
        assert proven <= sampled * (1 + 1e-4) + 1e-9


@pytest.mark.slow
def test_a_near_cusp_is_bounded_where_the_turn_rate_peaks_sharply():
    """A cubic that nearly stops mid-way turns at over 100 rad/s in a thin layer there."""
    points = np.array([[0.0, 0.0], [2.002, 0.0], [0.0, 0.003], [2.0, 0.003]])
    s = sample_normalised(BezierCurve(points, 1.0), np.linspace(0.0, 1.0, 2_000_001))
    sampled = np.abs(s.omega).max()
    assert sampled > 100.0
    proven = turn_rate_peak(PiecePolynomials.of(points))
    assert sampled * (1 - 1e-12) <= proven <= sampled * (1 + 1e-5)


def test_a_turn_in_place_at_a_constant_rate_is_exact():
    turn = Turn(0.0, 2.0, 1.0, 1.0, np.array([0.0, 3.0]))
    peaks = certified_peaks(
        Limits(v_max=1.0, omega_max=2.0, a_max=1.0, wheel_speed_max=1.0, track_width=0.5),
        Phases((turn,)),
    )
    assert peaks == {
        "v_max": 0.0,
        "omega_max": pytest.approx(1.5),
        "a_max": 0.0,
        "wheel_speed_max": pytest.approx(0.25 * 1.5),
    }


def test_a_plan_reports_a_certified_margin_per_limit():
    limits = {
        "v_max": 0.8,
        "omega_max": 1.0,
        "a_max": 0.5,
        "wheel_speed_max": 1.0,
        "track_width": 0.4,
    }
    data = {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 5, "y": 5, "theta": 0},
        "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
        "limits": limits,
    }
    result = plan(Problem.from_dict(data))
    assert result.status == "optimal"
    margins = result.to_dict()["limit_margins"]
    assert set(margins) == {"v_max", "omega_max", "a_max", "wheel_speed_max"}
    s = sample_normalised(result.curve, TAU)
    sampled = {
        "v_max": s.v.max(),
        "omega_max": np.abs(s.omega).max(),
        "a_max": np.abs(s.accel).max(),
        "wheel_speed_max": (s.v + 0.2 * np.abs(s.omega)).max(),
    }
    for name, entry in margins.items():
        assert entry["bound"] == limits[name]
        assert entry["margin"] == pytest.approx(entry["bound"] - entry["certified_peak"])
        assert entry["margin"] >= -1e-6 * entry["bound"]  # optimal: every limit proven
        assert entry["certified_peak"] >= sampled[name] * (1 - 1e-12)
    assert plan(Problem.from_dict({**data, "limits": {}})).to_dict()["limit_margins"] == {}
