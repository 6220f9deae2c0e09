"""The plan that exists whenever a route does: a polyline driven straight, turning at rest.

For a problem whose start and goal are at rest, any collision-free polyline from start to goal
gives a plan that meets every constraint: drive each segment as a straight rest-to-rest
piece, and turn in place at the start, at every corner and at the goal. Each piece is slowed
until its limits hold, which is always possible (the planning notes, section 7): on a
straight piece of length L and duration T with the cubic profile
:math:`z = a + (b - a)(3\\tau^2 - 2\\tau^3)`,

.. math:: v_{max} = 1.5 L / T, \\quad |\\dot v|_{max} = 6 L / T^2, \\quad \\omega = 0,
          \\quad \\int v^2 dt = 1.2 L^2 / T,

and a turn by :math:`\\Delta\\theta` at a constant rate over :math:`\\tau` s costs
:math:`w_\\omega \\Delta\\theta^2 / \\tau + w_T \\tau`, least at
:math:`\\tau = |\\Delta\\theta| \\sqrt{w_\\omega / w_T}`. Each phase takes its cheapest
duration within its limits; the durations are then stretched or shrunk together, never below
a limit, to meet a fixed final time or the final-time bounds.

A moving end gets a straight ramp between its speed and rest along its heading
(:func:`ramp`), and the polyline runs between the ramps' ends at rest.

The optimal planner returns this plan where its NLP found none that is safe.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

from planner.curve import BezierCurve
from planner.phases import Drive, Phase, Phases, Turn
from planner.problem import Problem

FloatArray = NDArray[np.float64]

#: Peak speed and acceleration of the straight profile, over L/T and L/T^2; its effort over
#: L^2/T.
PEAK_SPEED, PEAK_ACCEL, EFFORT = 1.5, 6.0, 1.2
#: Shortest turn, s: a turn with no cost on its rate still takes a little time.
MIN_TURN = 1e-3
#: Segments shorter than this (m) are merged into the corner.
MIN_SEGMENT = 1e-9
#: Peak |dv/dt| of a ramp (:func:`ramp`) over v^2 / L.
RAMP_PEAK_ACCEL = 4.0 / 3.0
#: Peak deceleration (m/s^2) of a ramp where no ``a_max`` is set: a firm stop that a robot
#: can track (without a limit the cost alone would make the ramp as short as it can be).
RAMP_ACCEL = 1.0
#: Shortest ramp, m: far longer than a segment (:data:`MIN_SEGMENT`), far shorter than a
#: robot.
MIN_RAMP = 1e-6
#: Share of the free run along a moving end's heading that its ramp takes at most, unless
#: ``a_max`` needs more; and the share it may never reach.
RAMP_SHARE, RAMP_REACH = 0.5, 0.9


def straight(a: FloatArray, b: FloatArray, duration: float) -> BezierCurve:
    """The straight rest-to-rest piece from a to b: control points (a, a, b, b)."""
    return BezierCurve(np.array([a, a, b, b], dtype=float), duration)


def ramp(
    point: FloatArray, heading: float, speed: float, length: float, *, arriving: bool
) -> BezierCurve:
    """The straight piece between a moving end and rest, ``length`` m along its heading.

    Leaving (``arriving`` False) it starts at ``point`` at ``speed`` (m/s > 0) and stops
    ``length`` m ahead; arriving it starts at rest ``length`` m behind ``point`` and reaches it
    at ``speed``. Leaving, the distance along the heading from ``point`` has the cubic
    Bernstein coefficients :math:`(0, L/2, L, L)`; arriving, the distance still to go has them
    in reverse order. With :math:`T = 3 L / (2 v_0)` and tau from the moving end,

    .. math:: v = v_0 (1 - \\tau^2), \\quad |\\dot v| \\le \\tfrac{4}{3} v_0^2 / L, \\quad
              \\int v^2 dt = \\tfrac{4}{5} L v_0,

    with dv/dt = 0 at the moving end and omega = 0. At rest z'' is not zero, so the heading
    there is defined as for every piece that stops (:mod:`planner.flat`).
    """
    direction = np.array([math.cos(heading), math.sin(heading)])
    offsets = np.array([0.0, 0.5, 1.0, 1.0]) * length
    if arriving:
        offsets = -offsets[::-1]
    points = np.asarray(point, dtype=float) + offsets[:, None] * direction
    return BezierCurve(points, 1.5 * length / speed)


def ramp_length(problem: Problem, speed: float, free_run: float) -> float | None:
    """The length (m) of the ramp between ``speed`` (m/s) and rest: as short as ``a_max``
    allows, or without it as :data:`RAMP_ACCEL` and :data:`RAMP_SHARE` of the free run (m)
    along the heading allow, and at least :data:`MIN_RAMP`; None where that needs
    :data:`RAMP_REACH` of the run or more."""
    a_max = problem.limits.a_max
    if a_max is not None:
        length = RAMP_PEAK_ACCEL * speed**2 / a_max
    else:
        length = min(RAMP_PEAK_ACCEL * speed**2 / RAMP_ACCEL, RAMP_SHARE * free_run)
    # A creeping end's ramp would be shorter than a segment: a longer one brakes gentler.
    length = max(length, MIN_RAMP)
    return length if length < RAMP_REACH * free_run else None


def free_run(point: FloatArray, heading: float, centres: FloatArray, radii: FloatArray) -> float:
    """How far (m) a ray from ``point`` along ``heading`` (rad) runs before it enters a
    disc; inf where it enters none."""
    direction = np.array([math.cos(heading), math.sin(heading)])
    rel = centres - np.asarray(point, dtype=float)
    along = rel @ direction
    # |point + s d - c|^2 = R^2 has roots s = along -+ sqrt(along^2 - |rel|^2 + R^2).
    discriminant = along**2 - np.einsum("ij,ij->i", rel, rel) + radii**2
    entry = along - np.sqrt(np.maximum(discriminant, 0.0))
    hits = (discriminant > 0.0) & (along + np.sqrt(np.maximum(discriminant, 0.0)) > 0.0)
    return float(np.maximum(entry[hits], 0.0).min()) if np.any(hits) else math.inf


def _drive_times(length: float, problem: Problem) -> tuple[float, float]:
    """(shortest duration within the limits, cheapest duration) of a straight piece, s."""
    lim = problem.limits
    shortest = 0.0
    for bound in (lim.v_max, lim.wheel_speed_max):
        if bound is not None:
            shortest = max(shortest, PEAK_SPEED * length / bound)
    if lim.a_max is not None:
        shortest = max(shortest, math.sqrt(PEAK_ACCEL * length / lim.a_max))
    w_time = problem.weights.time
    cheapest = math.sqrt(EFFORT * length**2 / w_time) if w_time > 0 else math.inf
    return shortest, max(shortest, cheapest)


def turn_times(angle: float, problem: Problem) -> tuple[float, float]:
    """(shortest duration within the limits, cheapest duration) of a turn by angle rad, s."""
    lim = problem.limits
    turn = abs(angle)
    shortest = MIN_TURN
    if lim.omega_max is not None:
        shortest = max(shortest, turn / lim.omega_max)
    if lim.wheel_speed_max is not None and lim.track_width is not None:
        shortest = max(shortest, turn * 0.5 * lim.track_width / lim.wheel_speed_max)
    w_time, w_omega = problem.weights.time, problem.weights.omega
    cheapest = turn * math.sqrt(w_omega / w_time) if w_time > 0 else math.inf
    return shortest, max(shortest, cheapest)


def _fit_durations(shortest: FloatArray, cheapest: FloatArray, problem: Problem) -> FloatArray:
    """Durations max(shortest, c * preferred) whose sum meets the problem's final time.

    Without a time weight every preferred duration is infinite: they then follow the
    shortest ones (or 1 s a phase without limits), stretched to the largest final time.
    """
    if np.all(np.isfinite(cheapest)):
        preferred = cheapest
        target = float(preferred.sum())
    else:
        preferred = np.where(shortest > MIN_TURN, shortest, 1.0)
        target = math.inf
    lo, hi = (
        (problem.final_time, problem.final_time)
        if problem.final_time is not None
        else problem.final_time_bounds
    )
    target = min(max(target, lo), hi)
    if shortest.sum() > target * (1 + 1e-12):
        return np.full_like(shortest, np.nan)  # the limits cannot be met in time
    # sum(max(shortest, c preferred)) is increasing in c: bisect for the target.
    low, high = 0.0, target / float(preferred.min())
    for _ in range(200):
        middle = 0.5 * (low + high)
        if np.maximum(shortest, middle * preferred).sum() < target:
            low = middle
        else:
            high = middle
    durations = np.maximum(shortest, high * preferred)
    return durations * (target / durations.sum())


#: A phase of a polyline plan before its duration is fitted: kind ("turn" or "drive"), its
#: shortest and cheapest durations (s), and the stop or segment it belongs to.
Leg = tuple[str, float, float, int]


def _legs(
    problem: Problem, route: FloatArray, ramps: tuple[bool, bool] = (False, False)
) -> tuple[list[FloatArray], list[float], list[Leg]]:
    """The corners of ``route`` (K, 2) without repeats, the unwrapped heading (rad) at each
    stop (start, every corner, goal: the shortest way round), and the phases between.

    At an end that a ramp joins (``ramps``: start, goal) a turn is kept even by 0 rad: a ramp
    and a straight piece meet at rest with different accelerations, which only a turn in
    place between them may do."""
    points = [np.asarray(route[0], dtype=float)]
    for point in np.asarray(route[1:], dtype=float):
        if np.linalg.norm(point - points[-1]) > MIN_SEGMENT:
            points.append(point)
    steps = list(itertools.pairwise(points))
    headings = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in steps]
    stops = [problem.start.theta]
    for heading in [*headings, problem.goal.theta]:
        stops.append(stops[-1] + math.remainder(heading - stops[-1], 2 * math.pi))
    legs: list[Leg] = []
    last = len(stops) - 2
    for k in range(len(stops) - 1):
        angle = stops[k + 1] - stops[k]
        if abs(angle) > 1e-12 or (k == 0 and ramps[0]) or (k == last and ramps[1]):
            legs.append(("turn", *turn_times(angle, problem), k))
        if k < len(steps):
            length = float(np.linalg.norm(steps[k][1] - steps[k][0]))
            legs.append(("drive", *_drive_times(length, problem), k))
    return points, stops, legs


def least_duration(problem: Problem, route: FloatArray) -> float:
    """The shortest time (s) in which ``route`` (K, 2) is driven with a stop at each corner
    within the limits (:func:`polyline_phases`)."""
    return float(sum(leg[1] for leg in _legs(problem, route)[2]))


def polyline_phases(
    problem: Problem,
    route: FloatArray,
    ramps: tuple[bool, bool] = (False, False),
    start_time: float = 0.0,
) -> Phases | None:
    """The straight pieces and turns at rest along ``route`` (K, 2), from start to goal.

    ``ramps`` tells at which ends (start, goal) a ramp joins (:func:`_legs`), and the first
    phase begins at ``start_time`` s. Returns None where the ends move or the limits cannot
    be met within the final time.
    """
    if problem.start.v != 0.0 or problem.goal.v != 0.0:
        return None
    points, stops, legs = _legs(problem, route, ramps)
    if not legs:
        return None
    durations = _fit_durations(
        np.array([leg[1] for leg in legs]), np.array([leg[2] for leg in legs]), problem
    )
    if not np.all(np.isfinite(durations)):
        return None
    items: list[Phase] = []
    clock = start_time
    for (kind, _, _, k), duration in zip(legs, durations, strict=True):
        if kind == "turn":
            x, y = points[k]
            theta = np.array([stops[k], stops[k + 1]])
            items.append(Turn(clock, float(duration), float(x), float(y), theta))
        else:
            items.append(Drive(clock, straight(points[k], points[k + 1], float(duration))))
        clock += float(duration)
    return Phases(tuple(items))
