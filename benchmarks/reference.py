"""Independent references for the benchmark: dense multiple shooting and python-control.

Neither is part of the library; both exist to judge its numbers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner import Plan, Problem


@dataclass(frozen=True)
class ReferenceResult:
    cost: float
    final_time: float
    status: str
    wall_time_ms: float


def multiple_shooting(problem: Problem, initial: Plan, intervals: int = 150) -> ReferenceResult:
    """Direct multiple shooting of the same continuous problem, started from ``initial``.

    States (x, y, theta, v), inputs (dv/dt, omega) constant on each of N intervals, one RK4
    step per interval with the cost integrand as an extra state, free T_f within the problem's
    bounds. Rest, pose and heading at both ends; discs at every node; v >= 0. Starting from
    the plan keeps it in the plan's homotopy class.
    """
    began = time.perf_counter()
    n = intervals
    step = _rk4_step(problem.weights.omega)

    opti = ca.Opti()
    states = opti.variable(5, n + 1)
    inputs = opti.variable(2, n)
    final_time = opti.variable()
    dt = final_time / n
    for k in range(n):
        opti.subject_to(states[:, k + 1] == step(states[:, k], inputs[:, k], dt))
    traj = initial.phases.sample(np.linspace(0, initial.final_time, n + 1))
    theta_unwrapped = np.unwrap(traj.theta)
    _constrain(opti, problem, states, final_time, theta_unwrapped[-1])
    _limit(opti, problem, states, inputs)
    opti.minimize(states[4, n] + problem.weights.time * final_time)
    opti.set_initial(final_time, initial.final_time)
    opti.set_initial(states[0, :], traj.x)
    opti.set_initial(states[1, :], traj.y)
    opti.set_initial(states[2, :], theta_unwrapped)
    opti.set_initial(states[3, :], traj.v)
    opti.set_initial(inputs[0, :], traj.accel[:-1])
    opti.set_initial(inputs[1, :], traj.omega[:-1])
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000})
    try:
        sol = opti.solve()
        cost, final, status = float(sol.value(opti.f)), float(sol.value(final_time)), "ok"
    except RuntimeError:
        cost, final = float(opti.debug.value(opti.f)), float(opti.debug.value(final_time))
        status = str(opti.stats()["return_status"])
    return ReferenceResult(cost, final, status, 1e3 * (time.perf_counter() - began))


def _rk4_step(w_omega: float) -> ca.Function:
    """One RK4 step ``(state, input, h) -> state`` of the unicycle with its accumulated cost:
    state (x, y, theta, v, cost), input (dv/dt, omega)."""
    s = ca.SX.sym("s", 5)  # x, y, theta, v, accumulated cost
    u = ca.SX.sym("u", 2)  # dv/dt, omega
    h = ca.SX.sym("h")

    def f(state, inp):
        return ca.vertcat(
            state[3] * ca.cos(state[2]),
            state[3] * ca.sin(state[2]),
            inp[1],
            inp[0],
            state[3] ** 2 + w_omega * inp[1] ** 2,
        )

    k1 = f(s, u)
    k2 = f(s + h / 2 * k1, u)
    k3 = f(s + h / 2 * k2, u)
    k4 = f(s + h * k3, u)
    return ca.Function("step", [s, u, h], [s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def _constrain(
    opti: ca.Opti, problem: Problem, states: ca.MX, final_time: ca.MX, final_heading: float
) -> None:
    """Both ends, v >= 0, the discs at every node and the final-time bounds; the goal heading
    is taken with as many turns as ``final_heading``, the plan's unwrapped one."""
    n = states.shape[1] - 1
    st, go = problem.start, problem.goal
    opti.subject_to(states[:, 0] == ca.vertcat(st.x, st.y, st.theta, st.v, 0))
    # Same number of turns as the plan: theta_N = goal theta + 2 pi k.
    turns = round((final_heading - go.theta) / (2 * math.pi))
    opti.subject_to(states[0:4, n] == ca.vertcat(go.x, go.y, go.theta + 2 * math.pi * turns, go.v))
    opti.subject_to(states[3, :] >= 0)
    for d, r in zip(problem.obstacles, problem.inflated_radii, strict=True):
        opti.subject_to((states[0, :] - d.x) ** 2 + (states[1, :] - d.y) ** 2 >= r**2)
    lo, hi = problem.final_time_bounds if problem.final_time is None else (problem.final_time,) * 2
    opti.subject_to(opti.bounded(lo, final_time, hi))


def _limit(opti: ca.Opti, problem: Problem, states: ca.MX, inputs: ca.MX) -> None:
    """The problem's limits on the states (v at every node) and on the piecewise-constant
    inputs (omega, dv/dt); the wheel speeds |v +- omega b / 2| at each interval's start."""
    lim = problem.limits
    if lim.v_max is not None:
        opti.subject_to(states[3, :] <= lim.v_max)
    if lim.omega_max is not None:
        opti.subject_to(opti.bounded(-lim.omega_max, inputs[1, :], lim.omega_max))
    if lim.a_max is not None:
        opti.subject_to(opti.bounded(-lim.a_max, inputs[0, :], lim.a_max))
    if lim.wheel_speed_max is not None and lim.track_width is not None:
        rim = 0.5 * lim.track_width * inputs[1, :]
        for sign in (1.0, -1.0):
            wheel = states[3, :-1] + sign * rim
            opti.subject_to(opti.bounded(-lim.wheel_speed_max, wheel, lim.wheel_speed_max))


def python_control(
    problem: Problem, final_time: float, points: int = 30, basis_size: int = 10
) -> ReferenceResult:
    """``control.flatsys.point_to_point`` on the same problem with T_f fixed.

    Bezier basis, cost ``v^2 + w omega^2`` at its time points, discs as nonlinear constraints
    at those points, SciPy's SLSQP. Its end flags are (pose, speed) with zero acceleration: it
    cannot hold a heading at rest, so its problem is a looser one.
    """
    import control.flatsys as fs
    from scipy.optimize import NonlinearConstraint

    w_omega = problem.weights.omega

    def forward(x, u, params=None):
        v, omega = u
        c, s = math.cos(x[2]), math.sin(x[2])
        return [np.array([x[0], v * c, -v * omega * s]), np.array([x[1], v * s, v * omega * c])]

    def reverse(zflag, params=None):
        z1, z2 = zflag
        theta = math.atan2(z2[1], z1[1])
        v = math.hypot(z1[1], z2[1])
        omega = (z1[1] * z2[2] - z2[1] * z1[2]) / max(v * v, 1e-12)
        return np.array([z1[0], z2[0], theta]), np.array([v, omega])

    system = fs.FlatSystem(forward, reverse, inputs=2, states=3)
    st, go = problem.start, problem.goal
    constraints = []
    for d, r in zip(problem.obstacles, problem.inflated_radii, strict=True):

        def dist2(x, u, d=d):
            return (x[0] - d.x) ** 2 + (x[1] - d.y) ** 2

        constraints.append((NonlinearConstraint, dist2, r**2, np.inf))
    began = time.perf_counter()
    traj = fs.point_to_point(
        system,
        np.linspace(0, final_time, points),
        [st.x, st.y, st.theta],
        [st.v, 0.0],
        [go.x, go.y, go.theta],
        [go.v, 0.0],
        cost=lambda x, u: u[0] ** 2 + w_omega * u[1] ** 2,
        basis=fs.BezierFamily(basis_size, final_time),
        trajectory_constraints=constraints or None,
    )
    wall = 1e3 * (time.perf_counter() - began)
    # Judge its curve with the same accurate quadrature as ours.
    t = np.linspace(0, final_time, 4001)
    _, u = traj.eval(t)
    v, omega = u
    effort = float(np.trapezoid(v**2 + w_omega * omega**2, t))
    status = "ok" if traj.success else "not converged"
    return ReferenceResult(effort + problem.weights.time * final_time, final_time, status, wall)
