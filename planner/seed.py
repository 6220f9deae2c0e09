"""Exercise 3.3 as the seed builds it: a quartic x(t), a cubic y(t), optimised over (a4, T_f).

.. math::
    z_1(t) = x_0 + a_1 t + a_2 t^2 + a_3 t^3 + a_4 t^4, \\qquad
    z_2(t) = y_0 + b_1 t + b_2 t^2 + b_3 t^3,

with :math:`a_1 = v_0 \\cos\\theta_0`, :math:`b_1 = v_0 \\sin\\theta_0` (zero from rest, as in
the seed). Position and velocity at T_f give four equations, linear in
:math:`(a_2, a_3, b_2, b_3)` once (a4, T_f) are chosen:

.. math::
    \\begin{bmatrix} T^2 & T^3 & 0 & 0 \\\\ 2T & 3T^2 & 0 & 0 \\\\
                     0 & 0 & T^2 & T^3 \\\\ 0 & 0 & 2T & 3T^2 \\end{bmatrix}
    \\begin{bmatrix} a_2 \\\\ a_3 \\\\ b_2 \\\\ b_3 \\end{bmatrix} =
    \\begin{bmatrix} x_f - x_0 - a_1 T - a_4 T^4 \\\\ \\dot x_f - a_1 - 4 a_4 T^3 \\\\
                     y_f - y_0 - b_1 T \\\\ \\dot y_f - b_1 \\end{bmatrix}.

The seed's text writes the first equation as ``a2 T^2 + a3 T^3 + a4 = 5`` and its right-hand
side as ``5 - a4``: both should carry :math:`a_4 T^4`, as here. Then (a4, T_f) minimise
:math:`\\int_0^{T_f} (v^2 + w_\\omega \\omega^2) dt + w_T T_f`; the time term is what the seed
lacks (without it the cost decays like 1/T_f and has no minimiser). Discs (Exercise 3.4) are
imposed at evenly spaced samples and certified afterwards. The parametrisation cannot impose a
heading at rest, so the plan reports its heading error and is then ``infeasible``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner import quadrature
from planner.curve import MonomialCurve
from planner.nlp import slots_for
from planner.optimal import BUILD_LOCK, SolverCache
from planner.problem import Problem
from planner.result import Plan, SolverStats, assess, make_plan, solver_status

_SAMPLES = 100
#: Relative margin on each disc radius in the seed NLP.
SEED_MARGIN = 2e-3
_SLOT_PARAMS = 4
#: Ipopt's iteration cap for the seed's two-variable NLP (Ipopt's own default, stated): its
#: budget is iterations, not seconds, so that a plan does not depend on the machine's load.
SEED_MAX_ITER = 3000


def linear_system(
    final_time: Any, a4: Any, start: Any, goal: Any, start_velocity: Any, goal_velocity: Any
) -> tuple[Any, Any]:
    """The seed's 4x4 system (slips corrected) for :math:`(a_2, a_3, b_2, b_3)`.

    Works on numbers and CasADi symbols. Returns the matrix and the right-hand side.
    """
    t = final_time
    a1, b1 = start_velocity[0], start_velocity[1]
    matrix = [
        [t**2, t**3, 0, 0],
        [2 * t, 3 * t**2, 0, 0],
        [0, 0, t**2, t**3],
        [0, 0, 2 * t, 3 * t**2],
    ]
    rhs = [
        goal[0] - start[0] - a1 * t - a4 * t**4,
        goal_velocity[0] - a1 - 4 * a4 * t**3,
        goal[1] - start[1] - b1 * t,
        goal_velocity[1] - b1,
    ]
    return matrix, rhs


def coefficients(
    final_time: Any, a4: Any, start: Any, goal: Any, start_velocity: Any, goal_velocity: Any
) -> tuple[list[Any], list[Any]]:
    """Monomial coefficients of x (5) and y (4) from (a4, T_f), by the closed-form inverse.

    Each 2x2 block [[T^2, T^3], [2T, 3T^2]] has determinant T^4 and inverse
    [[3T^2, -T^3], [-2T, T^2]] / T^4.
    """
    t = final_time
    _, (r1, r2, r3, r4) = linear_system(t, a4, start, goal, start_velocity, goal_velocity)
    a2 = (3 * r1 - t * r2) / t**2
    a3 = (-2 * r1 + t * r2) / t**3
    b2 = (3 * r3 - t * r4) / t**2
    b3 = (-2 * r3 + t * r4) / t**3
    return ([start[0], start_velocity[0], a2, a3, a4], [start[1], start_velocity[1], b2, b3])


@dataclass(frozen=True)
class SeedShape:
    """Structure of the seed NLP: its number of disc slots."""

    slots: int


@dataclass
class SeedSolver:
    shape: SeedShape
    solver: ca.Function
    build_time: float


def build_seed(shape: SeedShape) -> SeedSolver:
    """Build the two-variable NLP. Decision: (alpha, T) with a4 = alpha D / T^4 for scaling."""
    with BUILD_LOCK:
        return _build_seed(shape)


def _build_seed(shape: SeedShape) -> SeedSolver:
    began = time.perf_counter()
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", 10 + _SLOT_PARAMS * shape.slots)
    start, goal, v0, vf = p[0:2], p[2:4], p[4:6], p[6:8]
    w_omega, w_time = p[8], p[9]
    final_time = x[1]
    distance = ca.norm_2(goal - start)
    a4 = x[0] * distance / final_time**4
    cx, cy = coefficients(final_time, a4, start, goal, v0, vf)

    def poly(c: list[Any], t: Any, order: int) -> Any:
        out = 0
        for k in range(order, len(c)):
            out += math.factorial(k) / math.factorial(k - order) * c[k] * t ** (k - order)
        return out

    nodes, weights = quadrature.gauss_rule(60, 4, 0.9)
    t = ca.DM(np.asarray(nodes)) * final_time
    dx, dy, ddx, ddy = poly(cx, t, 1), poly(cy, t, 1), poly(cx, t, 2), poly(cy, t, 2)
    speed2 = dx**2 + dy**2
    omega = (dx * ddy - ddx * dy) / speed2
    effort = final_time * ca.dot(ca.DM(np.asarray(weights)), speed2 + w_omega * omega**2)
    objective = effort + w_time * final_time
    ts = ca.DM(np.linspace(0, 1, _SAMPLES + 2)[1:-1]) * final_time
    px, py = poly(cx, ts, 0), poly(cy, ts, 0)
    g = []
    for i in range(shape.slots):
        ox, oy, radius, active = (p[10 + _SLOT_PARAMS * i + k] for k in range(4))
        g.append(active * ((px - ox) ** 2 + (py - oy) ** 2 - radius**2))
    nlp = {"x": x, "p": p, "f": objective, "g": ca.vertcat(*g) if g else ca.SX(0, 1)}
    options = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": SEED_MAX_ITER,
        "ipopt.tol": 1e-10,
    }
    solver = ca.nlpsol("seed", "ipopt", nlp, options)
    return SeedSolver(shape, solver, time.perf_counter() - began)


SEED_CACHE = SolverCache(builder=build_seed)


def plan_seed(problem: Problem, cache: SolverCache | None = None) -> Plan:
    """Optimise the seed's (a4, T_f) for a problem; free or fixed final time."""
    began = time.perf_counter()
    cache = SEED_CACHE if cache is None else cache
    inputs = _seed_inputs(problem)
    chosen, iterations = _best_start(problem, cache, inputs)
    if chosen is None:
        raise RuntimeError("the seed solver returned no finite point")
    a4, curve, assessment, stats, result = chosen
    status = solver_status(stats["return_status"], bool(stats["success"]), assessment)
    value = float(result["f"])
    solver = SolverStats(
        iterations=iterations,
        wall_time_ms=1e3 * (time.perf_counter() - began),
        return_status=str(stats["return_status"]),
        objective=value if np.isfinite(value) else None,
    )
    return make_plan(
        problem, "seed", curve, status, solver, {"a4": a4, "samples": _SAMPLES}, assessment
    )


@dataclass(frozen=True)
class _SeedInputs:
    """What every start of the seed NLP shares for one problem."""

    shape: SeedShape
    params: list[float]
    v0: list[float]  # start velocity (x, y), m/s
    vf: list[float]  # goal velocity
    lo: float  # final-time bounds, s (equal for a fixed final time)
    hi: float
    guess_time: float  # s
    distance: float  # start to goal, m


def _seed_inputs(problem: Problem) -> _SeedInputs:
    """The NLP's parameters (ends, weights, a slot a disc), final-time window and guess."""
    s, g = problem.start, problem.goal
    shape = SeedShape(slots_for(len(problem.obstacles)))
    v0 = [s.v * math.cos(s.theta), s.v * math.sin(s.theta)]
    vf = [g.v * math.cos(g.theta), g.v * math.sin(g.theta)]
    params = [s.x, s.y, g.x, g.y, *v0, *vf, problem.weights.omega, problem.weights.time]
    for i in range(shape.slots):
        if i < len(problem.obstacles):
            d = problem.obstacles[i]
            radius = d.radius + problem.robot_radius
            # A small margin absorbs the dip between the 100 samples; certification decides.
            params += [d.x, d.y, radius + SEED_MARGIN * radius, 1.0]
        else:
            params += [0.0, 0.0, 0.0, 0.0]
    lo, hi = problem.final_time_bounds
    if problem.final_time is not None:
        lo = hi = problem.final_time
    distance = math.hypot(g.x - s.x, g.y - s.y)
    guess_time = min(max(1.1 * distance / math.sqrt(max(problem.weights.time, 1e-12)), lo), hi)
    return _SeedInputs(shape, params, v0, vf, lo, hi, guess_time, distance)


def _best_start(problem: Problem, cache: SolverCache, inputs: _SeedInputs) -> tuple[Any, int]:
    """The best solve over the starting values of alpha (clear of the discs first, then
    cheapest) as (a4, curve, assessment, stats, result), or None; and the iterations of all."""
    s, g = problem.start, problem.goal
    # Several starting values of alpha = a4 T^4 / D: the symmetric a4 = 0 can sit on a disc
    # placed on the line of symmetry, where the gradient cannot say which side to take.
    best: tuple[float, float] | None = None
    chosen: Any = None
    iterations = 0
    for alpha0 in (0.0, 2.0, -2.0, 5.0, -5.0, 10.0, -10.0):
        with cache.lease(inputs.shape) as compiled:
            result = compiled.solver(
                x0=[alpha0, inputs.guess_time],
                p=inputs.params,
                lbx=[-1e3, inputs.lo],
                ubx=[1e3, inputs.hi],
                lbg=0.0,
                ubg=np.inf,
            )
            stats = compiled.solver.stats()
        iterations += int(stats["iter_count"])
        alpha, final_time = (float(v) for v in np.asarray(result["x"]).ravel())
        if not (np.isfinite(alpha) and np.isfinite(final_time)):
            continue
        a4 = alpha * inputs.distance / final_time**4
        cx, cy = coefficients(final_time, a4, [s.x, s.y], [g.x, g.y], inputs.v0, inputs.vf)
        curve = MonomialCurve(np.array(cx, dtype=float), np.array(cy, dtype=float), final_time)
        assessment = assess(problem, curve)
        intrusion = sum(
            v.amount for v in assessment.violations if v.constraint.startswith("obstacles.")
        )
        clear = intrusion == 0.0
        key = (intrusion, assessment.effort + problem.weights.time * final_time)
        if best is None or key < best:
            best, chosen = key, (a4, curve, assessment, stats, result)
        if clear and not problem.obstacles:
            break  # nothing to go around: the first solve is the answer
    return chosen, iterations
