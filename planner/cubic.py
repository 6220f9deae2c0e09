"""The closed-form cubic of Exercise 3.2, generalised to any start, goal and end speeds.

Each flat output is the cubic Hermite polynomial that meets position and velocity at both ends
in a given time T:

.. math::
    z(t) = p_0 + \\dot p_0 t + \\frac{3\\Delta - (2\\dot p_0 + \\dot p_f) T}{T^2} t^2
         + \\frac{-2\\Delta + (\\dot p_0 + \\dot p_f) T}{T^3} t^3,
    \\quad \\Delta = p_f - p_0, \\; \\dot p = v (\\cos\\theta, \\sin\\theta).

For the seed's (0, 0) -> (5, 5) in 1 s from rest to rest this is :math:`15 t^2 - 10 t^3` for
both outputs. It moves along the straight line at heading pi/4, so it does not meet the
required end headings of 0: with both speeds zero the cubic cannot see the heading. The plan's
``boundary_error.heading`` reports that error and its status is then ``infeasible``.
"""

from __future__ import annotations

import math

import numpy as np

from planner.curve import MonomialCurve
from planner.problem import Problem
from planner.result import Plan, make_plan


def hermite_coefficients(
    start: float, start_rate: float, goal: float, goal_rate: float, final_time: float
) -> np.ndarray:
    """Coefficients ``[c0, c1, c2, c3]`` of the cubic meeting value and rate at t = 0 and T."""
    delta = goal - start
    t = final_time
    c2 = (3 * delta - (2 * start_rate + goal_rate) * t) / t**2
    c3 = (-2 * delta + (start_rate + goal_rate) * t) / t**3
    return np.array([start, start_rate, c2, c3])


def cubic_curve(problem: Problem, final_time: float) -> MonomialCurve:
    """The Hermite cubic of a problem for a given final time (s)."""
    s, g = problem.start, problem.goal
    x = hermite_coefficients(s.x, s.v * math.cos(s.theta), g.x, g.v * math.cos(g.theta), final_time)
    y = hermite_coefficients(s.y, s.v * math.sin(s.theta), g.y, g.v * math.sin(g.theta), final_time)
    return MonomialCurve(x, y, final_time)


def plan_cubic(problem: Problem, final_time: float | None = None) -> Plan:
    """Plan with the cubic; ``final_time`` overrides the problem's (which the cubic needs)."""
    final_time = problem.final_time if final_time is None else final_time
    if final_time is None:
        raise ValueError("the cubic needs a final time")
    curve = cubic_curve(problem, final_time)
    return make_plan(problem, "cubic", curve, None, None, {"final_time": final_time})
