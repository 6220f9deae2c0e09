"""Limits proven for all t: the certified peaks of v, |omega|, |dv/dt| and the wheel speeds
against dense sampling of the flat map, and the margins a plan reports."""

from __future__ import annotations

import numpy as np
import pytest

from planner import Problem, bezier, guess, plan
from planner import limits as limits_module
from planner.curve import BezierCurve, sample_normalised
from planner.limits import (
    PiecePolynomials,
    _level_bound,
    accel_peak,
    certified_peaks,
    speed_peak,
    stretch_factor,
    turn_rate_peak,
    wheel_peak,
)
from planner.phases import Drive, Phases, Turn
from planner.planning import _fit, _points_of, shape_of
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


@pytest.mark.parametrize("slower", [1.0, 50.0, 1000.0])
def test_the_peak_over_pieces_is_the_largest_of_their_own_in_one_branch_and_bound(
    slower: float,
) -> None:
    """Pieces of different degrees of their hodographs (at rest at one end or none) and
    durations: the plan's proven peak is the largest piece's, each piece alone its own
    peak scaled by its duration, and they bound the densely sampled plan. 50 times slower
    (50-300 s a piece) the peaks are small in SI units (dv/dt about 1e-4 m/s^2), where an
    absolute tolerance in SI units would be loose: each piece keeps its own time's."""
    curves = [BezierCurve(c.points, slower * c.final_time) for c in _curves()]
    limits = Limits(v_max=1.0, omega_max=1.0, a_max=1.0, wheel_speed_max=1.0, track_width=0.6)
    phases, clock = [], 0.0
    for curve in curves:
        phases.append(Drive(clock, curve))
        clock += curve.final_time
    peaks = certified_peaks(limits, Phases(tuple(phases)))
    own = {name: [] for name in peaks}
    for curve in curves:
        poly, T = PiecePolynomials.of(curve.points), curve.final_time
        alone = certified_peaks(limits, Phases((Drive(0.0, curve),)))
        mine = {
            "v_max": speed_peak(poly) / T,
            "omega_max": turn_rate_peak(poly) / T,
            "a_max": accel_peak(poly) / T**2,
            "wheel_speed_max": wheel_peak(poly, 0.3) / T,
        }
        s = sample_normalised(curve, TAU)
        sampled = {
            "v_max": s.v.max(),
            "omega_max": np.abs(s.omega).max(),
            "a_max": np.abs(s.accel).max(),
            "wheel_speed_max": (s.v + 0.3 * np.abs(s.omega)).max(),
        }
        for name in peaks:
            assert alone[name] == pytest.approx(mine[name], rel=1e-9)
            assert sampled[name] * (1 - 1e-12) <= alone[name] <= sampled[name] * (1 + 1e-4)
            own[name].append(mine[name])
    for name, peak in peaks.items():
        assert peak == pytest.approx(max(own[name]), rel=1e-6)


def test_slow_pieces_keep_the_peaks_relative_tolerance(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rest-to-rest curves of 10-300 s have small peaks in SI units (dv/dt down to about
    1e-4 m/s^2): each stays within 1e-7 relative (TOLERANCE) of the same branch and bound
    run to 1e-13, where an absolute 1e-7 in SI units let dv/dt's read 9e-5 high."""
    rng = np.random.default_rng(7)
    limits = Limits(v_max=1.0, omega_max=1.0, a_max=1.0, wheel_speed_max=1.0, track_width=0.6)
    plans = []
    for _ in range(80):
        points = rng.normal(size=(int(rng.integers(4, 10)) + 1, 2)) * 3.0
        points[1], points[-2] = points[0], points[-1]
        curve = BezierCurve(points, float(10 ** rng.uniform(1.0, 2.5)))
        plans.append(Phases((Drive(0.0, curve),)))
    peaks = [certified_peaks(limits, phases) for phases in plans]
    monkeypatch.setattr(limits_module, "TOLERANCE", 1e-13)
    monkeypatch.setattr(limits_module, "MAX_PIECES", 1 << 16)
    for phases, peak in zip(plans, peaks, strict=True):
        reference = certified_peaks(limits, phases)
        for name, value in peak.items():
            assert reference[name] * (1 - 1e-12) <= value <= reference[name] * (1 + 2e-7)


def test_the_level_bound_of_a_ratio_closes_quadratically_with_the_interval():
    """Where a ratio p / N rises with N, on an interval of width h the level bound exceeds
    the ratio's largest value by O(h^2), the bound of separate extremes (max p / min N) by
    O(h): where a quantity rides its limit along a stretch, every interval there stays open
    until its gap is below the tolerance, so the order decides how many there are."""
    numerator = np.array([1.0, 2.0, 3.0])  # 1 + 2 tau
    norm2 = np.array([1.0, 1.5, 2.0])  # 1 + tau
    gaps = {}
    for width in (1 / 16, 1 / 256):
        a, b = 0.5 - width / 2, 0.5 + width / 2
        largest = (1 + 2 * b) / (1 + b)  # the ratio rises: its largest value is at b
        on = [_restricted(c, a, b) for c in (numerator, norm2)]
        level = np.array([on[0][0] / on[1][0]])
        by_level = _level_bound(on[0][None], on[1][None], level)[0]
        apart = on[0].max() / on[1].min()
        assert by_level >= largest * (1 - 1e-12) and apart >= largest * (1 - 1e-12)
        gaps[width] = (by_level - largest, apart - largest)
    # 16 times narrower: the level bound's gap shrinks 256-fold, the other about 16-fold.
    assert gaps[1 / 16][0] / gaps[1 / 256][0] == pytest.approx(256, rel=0.1)
    assert gaps[1 / 16][1] / gaps[1 / 256][1] == pytest.approx(16, rel=0.1)


def _values(c: np.ndarray, tau: np.ndarray) -> np.ndarray:
    return bezier.basis_matrix(c.size - 1, tau) @ c


def _restricted(c: np.ndarray, a: float, b: float) -> np.ndarray:
    """Bernstein coefficients of the polynomial on [a, b], re-parametrised to [0, 1]."""
    left = bezier.split_matrices(c.size - 1, b)[0] @ c
    return bezier.split_matrices(c.size - 1, a / b)[1] @ left


def test_the_stretch_that_meets_every_limit():
    assert stretch_factor({"v_max": 2.0, "a_max": 9.0, "omega_max": 0.5}) == pytest.approx(3.0)
    assert stretch_factor({"wheel_speed_max": 1.25}) == pytest.approx(1.25)
    assert stretch_factor({"v_max": 0.5}) == pytest.approx(0.5)  # room to spare
    assert stretch_factor({}) == 0.0


GUESS_SCENE = {
    "start": {"x": 0, "y": 0, "theta": 0},
    "goal": {"x": 8, "y": 3, "theta": 0},
    "obstacles": [{"x": 4, "y": 1.5, "radius": 0.8}],
}


def _first_guesses(limits: dict, scene: dict = GUESS_SCENE) -> tuple[float, float, BezierCurve]:
    """The first guess's final time without limits and with them, and the latter's curve."""
    free = Problem.from_dict(scene)
    bound = Problem.from_dict({**scene, "limits": limits})
    shape = shape_of(bound)
    route = next(iter(guess.iter_routes(bound)))
    x_free, x_bound = _fit(free, shape_of(free), route), _fit(bound, shape, route)
    curve = BezierCurve(_points_of(bound, shape, x_bound), float(x_bound[0]))
    return float(x_free[0]), float(x_bound[0]), curve


@pytest.mark.parametrize(
    ("limits", "along"),
    [
        ({"v_max": 0.8}, Limits(v_max=0.8)),
        ({"a_max": 0.5}, Limits(a_max=0.5)),
        # v cannot exceed the wheel speed bound: the guess is slowed to it.
        ({"wheel_speed_max": 0.7, "track_width": 0.3}, Limits(v_max=0.7)),
        ({"v_max": 0.8, "a_max": 0.05}, Limits(v_max=0.8, a_max=0.05)),
    ],
)
def test_the_first_guess_is_slowed_until_its_speed_meets_the_limits(limits, along):
    free_time, bound_time, curve = _first_guesses(limits)
    ratios = {
        name: peak / getattr(along, name)
        for name, peak in certified_peaks(along, Phases.of(curve)).items()
    }
    # The free guess breaks the limit; the slowed one meets the tightest, exactly.
    assert bound_time > free_time
    assert max(ratios.values()) == pytest.approx(1.0, rel=1e-6)


def test_the_first_guess_is_not_slowed_for_the_turn_rate():
    """Its final time is its time law's (the cubic, under a turn-rate limit), unstretched
    though the guess turns faster than the limit."""
    _, bound_time, curve = _first_guesses({"omega_max": 0.1})
    assert certified_peaks(Limits(omega_max=0.1), Phases.of(curve))["omega_max"] > 0.1
    bound = Problem.from_dict({**GUESS_SCENE, "limits": {"omega_max": 0.1}})
    assert guess.law_power(bound) == guess.TURNING_LAW_POWER
    route = next(iter(guess.iter_routes(bound)))
    assert bound_time == guess.guess_time(bound, guess.path_length(route))


@pytest.mark.parametrize("v_start", [0.5, 1.2])
def test_the_first_guess_is_not_slowed_with_a_moving_end(v_start):
    """A moving end keeps its speed however long the trip: a uniform stretch no longer
    scales the whole profile (at 1.2 m/s the start alone breaks v_max)."""
    moving = {**GUESS_SCENE, "start": {**GUESS_SCENE["start"], "v": v_start}}
    free_time, bound_time, curve = _first_guesses({"v_max": 0.8}, moving)
    assert certified_peaks(Limits(v_max=0.8), Phases.of(curve))["v_max"] > 0.8
    assert bound_time == free_time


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


@pytest.mark.slow  # about a second: every limit, so the drive rides them in pieces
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
    s = result.phases.sample(TAU * result.final_time)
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
