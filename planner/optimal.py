"""The optimal planner: an NLP over Bezier flat outputs with a free final time.

Each flat output is a Bezier curve of degree n in normalised time :math:`\\tau = t / T_f`:
:math:`z(t) = Z(t / T_f) = \\sum_k P_k B_{k,n}(\\tau)`. The NLP is

.. math::
    \\min_{P, T_f} \\; \\frac{1}{T_f} \\int_0^1 \\left(|Z'|^2 + w_\\omega \\Omega^2\\right) d\\tau
        + w_T T_f
    \\quad \\text{s.t. end conditions, } |Z(\\tau_j) - c_i| \\ge R_i + m_i, \\text{ limits,}

which is :math:`\\int_0^{T_f} (v^2 + w_\\omega \\omega^2) dt + w_T T_f` after the change of
variable, with :math:`v = |Z'| / T_f` and :math:`\\omega = \\Omega / T_f`.

**Rest ends without 0/0.** The hodograph is :math:`Z'(\\tau) = s(\\tau) W(\\tau)` with
:math:`s = \\tau^{r_0} (1 - \\tau)^{r_1}`, where :math:`r_0 = 1` when the start is at rest
(likewise :math:`r_1` for the goal), and W is again a Bezier curve. Then
:math:`\\Omega = (W \\times W') / |W|^2` and
:math:`d|Z'|/d\\tau = s' |W| + s\\, W \\cdot W' / |W|` are regular at rest, so the cost has no
hidden layer at the ends, and the heading at rest is the direction of W there. Heading is
imposed by construction: :math:`P_1 = P_0 + T_f v_0 e_0 / n`, and at rest
:math:`P_2 = P_0 + \\mu_0 e_0` with :math:`\\mu_0 \\ge \\mu_{min} > 0`, so
:math:`W(0) = n (n - 1) \\mu_0 e_0` points along the start heading and stays away from zero.

**No cusps.** A forward plan must not nearly stop inside (0, T_f): there omega^2 blows up in a
layer the quadrature cannot see. A speed floor
:math:`|Z'(\\tau_j)| \\ge w_{min} \\tau_j (1 - \\tau_j)` at the constraint samples keeps W
away from zero; the cost is then smooth and its Gauss quadrature accurate, which the planner
checks against an independent dense quadrature of the final curve.

**Build once, solve many.** Everything about a problem that is a number (poses, weights, disc
centres and radii, limits, margins, and the instants where each disc is checked) is a solver
parameter. Discs go into padded slots
(1, 2, 3, 4, 6, 8, ...), inactive slots switched off by a 0/1 flag, so a new request reuses a cached
solver of its shape. A solver instance is only ever used by one thread at a time: the cache
hands out instances from a pool and builds another when all are busy (two threads in one
CasADi solver crash the process).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from math import comb
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from planner import bezier, quadrature

FloatArray = NDArray[np.float64]

#: Ipopt's wall-time limit per solve, s: a safety net fixed at build time. The planner's own
#: budget (``options.max_wall_time``) is checked between solves, and the service enforces a
#: hard deadline by ending the solver process.
IPOPT_WALL_TIME = 10.0
#: Normalised times next to each end where the robot must still move along the end heading.
EDGE_TIMES = np.array([1e-3, 1e-2, 3e-2])
#: Padded obstacle slot counts; a problem with k discs uses the smallest slot count >= k.
SLOT_SIZES: tuple[int, ...] = (0, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)
#: Gauss points per quadrature interval inside the NLP.
GAUSS_ORDER = 4


def slots_for(count: int) -> int:
    """Padded slot count for ``count`` discs."""
    for size in SLOT_SIZES:
        if size >= count:
            return size
    raise ValueError(f"at most {SLOT_SIZES[-1]} discs")


@dataclass(frozen=True)
class SolverShape:
    """Everything that decides the structure of the NLP; one compiled solver per shape.

    Attributes
    ----------
    degree : int
        Bezier degree n.
    slots : int
        Padded number of disc slots.
    constraint_samples : int
        Evenly spaced interior instants where the speed floor and limits are imposed.
    disc_samples : int
        Instants per disc slot where its clearance is imposed. Their normalised times are
        parameters: the planner places them where the curve comes near that disc.
    quadrature_intervals : int
        Gauss intervals of the cost.
    rest_start, rest_end : bool
        Whether the start or goal speed is zero.
    limits : tuple of bool
        Which of (v, omega, dv/dt, wheel speed) are bounded.
    warm : bool
        Whether Ipopt starts from given multipliers (warm_start_init_point).
    speed_floor : bool
        Whether the safeguards are imposed: the speed floor, and motion along the end headings
        next to each end. The planner solves without them first and adds them only if the
        solver's objective disagrees with the accurate cost of the curve, or the curve
        reverses.
    """

    degree: int
    slots: int
    constraint_samples: int
    disc_samples: int
    quadrature_intervals: int
    rest_start: bool
    rest_end: bool
    limits: tuple[bool, bool, bool, bool]
    warm: bool = False
    speed_floor: bool = True
    quadrature_grading: float = 0.9


def has_fast_path(shape: SolverShape) -> bool:
    """Whether the numpy fast paths (:mod:`planner.newton`, :mod:`planner.interior`) solve
    this shape's NLPs first: no limits and no safeguards, so that the only constraints are
    discs and bounds. Otherwise Ipopt solves every one."""
    return not shape.speed_floor and not any(shape.limits)


def gram_matrix(degree: int) -> FloatArray:
    """Integrals of products of Bernstein polynomials over [0, 1], shape (m + 1, m + 1)."""
    m = degree
    return np.array(
        [
            [comb(m, i) * comb(m, j) / ((2 * m + 1) * comb(2 * m, i + j)) for j in range(m + 1)]
            for i in range(m + 1)
        ]
    )


def free_point_range(shape: SolverShape) -> range:
    """Indices of the control points that are free decision variables."""
    return range(2 + shape.rest_start, shape.degree - 1 - shape.rest_end)


def decision_size(shape: SolverShape) -> int:
    """Length of the decision vector [T_f, mu_0?, mu_1?, free points...]."""
    return 1 + shape.rest_start + shape.rest_end + 2 * len(free_point_range(shape))


def control_points(
    shape: SolverShape,
    decision: Any,
    start: Any,
    goal: Any,
    e_start: Any,
    e_goal: Any,
    v_start: Any,
    v_goal: Any,
) -> list[Any]:
    """Control points P_0..P_n (each a 2-vector) from the decision vector and end conditions.

    Works on numpy arrays and on CasADi symbols alike. The end conditions are built in:

    .. math:: P_0 = p_0,\\; P_1 = p_0 + T_f v_0 e_0 / n,\\; P_n = p_f,\\;
              P_{n-1} = p_f - T_f v_f e_f / n,

    and at a rest end :math:`P_2 = p_0 + \\mu_0 e_0` (:math:`P_{n-2} = p_f - \\mu_f e_f`).
    """
    n = shape.degree
    final_time = decision[0]
    k = 1
    pts: list[Any] = [None] * (n + 1)
    pts[0] = start
    pts[1] = start + final_time * v_start * e_start / n
    pts[n] = goal
    pts[n - 1] = goal - final_time * v_goal * e_goal / n
    if shape.rest_start:
        pts[2] = start + decision[k] * e_start
        k += 1
    if shape.rest_end:
        pts[n - 2] = goal - decision[k] * e_goal
        k += 1
    for i in free_point_range(shape):
        pts[i] = decision[k : k + 2]
        k += 2
    return pts


def reduced_hodograph_matrix(shape: SolverShape) -> FloatArray:
    """Map from control points P (n + 1) to those of W, where Z' = s W.

    .. math:: W_j = Q_{j + r_0} \\binom{m}{j + r_0} / \\binom{m - r_0 - r_1}{j},
              \\quad Q = D P, \\; m = n - 1,

    which follows from :math:`B_{k,m} = \\binom{m}{k} / \\binom{m - r_0 - r_1}{k - r_0}\\,
    s\\, B_{k - r_0, m - r_0 - r_1}`.
    """
    n = shape.degree
    m = n - 1
    r0, r1 = int(shape.rest_start), int(shape.rest_end)
    q = bezier.derivative_matrix(n)
    rows = []
    for j in range(m - r0 - r1 + 1):
        rows.append(q[j + r0] * comb(m, j + r0) / comb(m - r0 - r1, j))
    return np.array(rows)


def sample_times(shape: SolverShape) -> FloatArray:
    """Interior constraint instants tau_j = j / (N + 1), j = 1..N."""
    count = shape.constraint_samples
    return np.arange(1, count + 1) / (count + 1)


# Layout of the parameter vector.
_POSE_PARAMS = 10  # start(2) goal(2) e_start(2) e_goal(2) v_start v_goal
_SCALAR_PARAMS = 3  # w_omega, w_time, w_min
_LIMIT_PARAMS = 5  # v_max, omega_max, a_max, wheel_speed_max, half track width
_SLOT_HEAD = 4  # cx, cy, radius incl. margin, active flag; then the slot's sample times


def slot_size(shape: SolverShape) -> int:
    """Parameters per disc slot: centre, radius with margin, 0/1 flag, sample times."""
    return _SLOT_HEAD + shape.disc_samples


def parameter_size(shape: SolverShape) -> int:
    return _POSE_PARAMS + _SCALAR_PARAMS + _LIMIT_PARAMS + slot_size(shape) * shape.slots


def slot_parameters(
    shape: SolverShape, params: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The disc slots of a parameter vector.

    Returns
    -------
    centres : ndarray, shape (slots, 2)
        Disc centres, m.
    radii : ndarray, shape (slots,)
        Radii with robot radius and margin, m.
    active : ndarray of bool, shape (slots,)
        Whether each slot holds a disc.
    times : ndarray, shape (slots, disc_samples)
        Normalised instants where each slot's clearance is imposed.
    """
    slot0 = _POSE_PARAMS + _SCALAR_PARAMS + _LIMIT_PARAMS
    table = np.asarray(params[slot0:], dtype=float).reshape(shape.slots, slot_size(shape))
    return table[:, 0:2], table[:, 2], table[:, 3] > 0.5, table[:, _SLOT_HEAD:]


def bernstein(degree: int, tau: Any) -> Any:
    """Bernstein basis at symbolic or numeric times: shape (len(tau), degree + 1)."""
    one_minus = 1 - tau
    columns = [comb(degree, k) * tau**k * one_minus ** (degree - k) for k in range(degree + 1)]
    return ca.horzcat(*columns)


@dataclass
class CompiledSolver:
    """One built Ipopt solver and the functions that go with it."""

    shape: SolverShape
    solver: ca.Function
    points: ca.Function  # (x, p) -> control points, shape (n + 1, 2)
    constraint_count: int
    build_time: float
    leases: int = 0
    #: The objective as numpy matrices for the fast paths (:mod:`planner.newton`, and
    #: :mod:`planner.interior` with discs), present when the NLP's only constraints are
    #: the discs' clearances.
    newton: Any = None


#: CasADi's symbolic core is not thread-safe: two threads building at once crash the process.
#: Every build, here and in other modules, holds this lock.
BUILD_LOCK = threading.Lock()


def build(shape: SolverShape) -> CompiledSolver:
    """Build the NLP of one shape (0.1 to 1 s); see the module docstring for the math."""
    with BUILD_LOCK:
        return _build(shape)


def _build(shape: SolverShape) -> CompiledSolver:
    began = time.perf_counter()
    n = shape.degree
    x = ca.SX.sym("x", decision_size(shape))
    p = ca.SX.sym("p", parameter_size(shape))
    start, goal, e_start, e_goal = p[0:2], p[2:4], p[4:6], p[6:8]
    v_start, v_goal = p[8], p[9]
    w_omega, w_time, w_min = p[10], p[11], p[12]
    v_max, omega_max, a_max, wheel_max, half_track = (p[13 + i] for i in range(5))
    slot0 = _POSE_PARAMS + _SCALAR_PARAMS + _LIMIT_PARAMS
    final_time = x[0]

    pts = control_points(shape, x, start, goal, e_start, e_goal, v_start, v_goal)
    points = ca.horzcat(*pts).T  # (n + 1, 2)
    w_points = ca.mtimes(ca.DM(reduced_hodograph_matrix(shape)), points)
    w_deg = w_points.shape[0] - 1
    dw_points = (
        ca.mtimes(ca.DM(bezier.derivative_matrix(w_deg)), w_points)
        if w_deg > 0
        else ca.DM.zeros(1, 2)
    )
    r0, r1 = int(shape.rest_start), int(shape.rest_end)

    def along(tau: FloatArray) -> tuple[Any, Any, Any, FloatArray, FloatArray]:
        """W, W', |W|^2 at tau, plus s(tau) and s'(tau)."""
        w = ca.mtimes(ca.DM(bezier.basis_matrix(w_deg, tau)), w_points)
        dw = (
            ca.mtimes(ca.DM(bezier.basis_matrix(w_deg - 1, tau)), dw_points)
            if w_deg > 0
            else ca.DM.zeros(len(tau), 2)
        )
        s = tau**r0 * (1 - tau) ** r1
        ds = r0 * (1 - tau) ** r1 - r1 * tau**r0 if (r0 or r1) else np.zeros_like(tau)
        if r0 and r1:
            ds = 1 - 2 * tau
        norm2 = w[:, 0] ** 2 + w[:, 1] ** 2
        return w, dw, norm2, s, ds

    # Cost: (1 / T) (int |Z'|^2 dtau + w_omega int Omega^2 dtau) + w_time T. The first
    # integral is exact, a quadratic form in the hodograph's control points Q:
    # int B_i,m B_j,m dtau = C(m, i) C(m, j) / ((2m + 1) C(2m, i + j)). The second, with
    # Omega = (W x W') / |W|^2, is rational: graded Gauss.
    hodograph = ca.mtimes(ca.DM(bezier.derivative_matrix(n)), points)
    speed_integral = ca.sum1(ca.sum2(hodograph * ca.mtimes(ca.DM(gram_matrix(n - 1)), hodograph)))
    nodes, weights = quadrature.gauss_rule(
        shape.quadrature_intervals, GAUSS_ORDER, shape.quadrature_grading
    )
    w, dw, norm2, s, _ = along(np.asarray(nodes))
    cross = w[:, 0] * dw[:, 1] - w[:, 1] * dw[:, 0]
    turn_integral = ca.dot(ca.DM(weights), cross**2 / norm2**2)
    objective = (speed_integral + w_omega * turn_integral) / final_time + w_time * final_time

    tau = sample_times(shape)
    w, dw, norm2, s, ds = along(tau)
    constraints = []
    # Speed floor: |Z'|^2 = s^2 |W|^2 >= (w_min tau (1 - tau))^2.
    if shape.speed_floor:
        constraints.append(ca.DM(s**2) * norm2 - (w_min * ca.DM(tau * (1 - tau))) ** 2)
        # No reversal at the ends: just after the start and just before the goal the robot
        # still moves along the end heading, W(tau) . e >= 0 (a cusp there would be a turn in
        # place that the flat cost cannot see: on a straight line omega is zero on both
        # sides of it).
        w_start = along(EDGE_TIMES)[0]
        w_goal = along(1.0 - EDGE_TIMES)[0]
        constraints.append(w_start[:, 0] * e_start[0] + w_start[:, 1] * e_start[1])
        constraints.append(w_goal[:, 0] * e_goal[0] + w_goal[:, 1] * e_goal[1])
    for i in range(shape.slots):
        offset = slot0 + slot_size(shape) * i
        cx, cy, radius, active = (p[offset + k] for k in range(4))
        times = p[offset + _SLOT_HEAD : offset + slot_size(shape)]
        z = ca.mtimes(bernstein(n, times), points)
        # An inactive slot (active = 0) becomes the constant constraint 1 >= 0.
        clearance2 = (z[:, 0] - cx) ** 2 + (z[:, 1] - cy) ** 2 - radius**2
        constraints.append(active * clearance2 + (1 - active))
    has_v, has_omega, has_a, has_wheel = shape.limits
    if any(shape.limits):
        # Limits also at the two ends.
        tau_all = np.concatenate([[0.0], tau, [1.0]])
        w, dw, norm2, s, ds = along(tau_all)
        norm = ca.sqrt(norm2)
        rate = (w[:, 0] * dw[:, 1] - w[:, 1] * dw[:, 0]) / norm2  # Omega = T omega
        if has_v:  # (v_max T)^2 - |Z'|^2 >= 0
            constraints.append((v_max * final_time) ** 2 - ca.DM(s**2) * norm2)
        if has_omega:  # omega_max T -+ Omega >= 0
            constraints.append(omega_max * final_time - rate)
            constraints.append(omega_max * final_time + rate)
        if has_a:  # dv/dt = (s'|W| + s W.W'/|W|) / T^2
            dspeed = ca.DM(ds) * norm + ca.DM(s) * (w[:, 0] * dw[:, 0] + w[:, 1] * dw[:, 1]) / norm
            constraints.append(a_max * final_time**2 - dspeed)
            constraints.append(a_max * final_time**2 + dspeed)
        if has_wheel:  # |v +- omega b / 2| <= wheel_max, times T
            speed = ca.DM(s) * norm
            for sign in (1.0, -1.0):
                rim = speed + sign * half_track * rate
                constraints.append(wheel_max * final_time - rim)
                constraints.append(wheel_max * final_time + rim)
    g = ca.vertcat(*constraints) if constraints else ca.SX(0, 1)

    options: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_wall_time": IPOPT_WALL_TIME,
        "ipopt.max_iter": 150,
        "ipopt.tol": 1e-8,
        "ipopt.acceptable_tol": 1e-5,
        "ipopt.mu_strategy": "adaptive",
    }
    if shape.warm:
        options.update(
            {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.warm_start_bound_push": 1e-9,
                "ipopt.warm_start_slack_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": 1e-9,
                "ipopt.mu_init": 1e-5,
            }
        )
    solver = ca.nlpsol("planner", "ipopt", {"x": x, "p": p, "f": objective, "g": g}, options)
    points_fn = ca.Function("points", [x, p], [points])
    newton = None
    if has_fast_path(shape):
        from planner.newton import newton_objective  # it builds on this module

        newton = newton_objective(shape)
    return CompiledSolver(
        shape, solver, points_fn, int(g.shape[0]), time.perf_counter() - began, newton=newton
    )


@dataclass
class SolverCache:
    """Compiled solvers by shape, each instance lent to one caller at a time.

    ``with cache.lease(shape) as compiled:`` gives exclusive use of an instance; concurrent
    callers of the same shape get separate instances, built on demand. At most
    ``max_shapes`` shapes are kept; the least recently used are dropped beyond that.
    """

    builder: Callable[[Any], Any] = field(default=lambda shape: build(shape))
    max_shapes: int = 64
    _idle: OrderedDict[Any, list[Any]] = field(default_factory=OrderedDict)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    builds: int = 0

    @contextmanager
    def lease(self, shape: Any) -> Iterator[Any]:
        with self._lock:
            pool = self._idle.setdefault(shape, [])
            self._idle.move_to_end(shape)
            compiled = pool.pop() if pool else None
        if compiled is None:
            compiled = self.builder(shape)
            with self._lock:
                self.builds += 1
        compiled.leases += 1  # only this caller holds it now
        try:
            yield compiled
        finally:
            with self._lock:
                self._idle.setdefault(shape, []).append(compiled)
                while len(self._idle) > self.max_shapes:
                    self._idle.popitem(last=False)

    def warm_up(self, shapes: list[Any]) -> float:
        """Build one instance of each shape not yet cached; returns the seconds spent."""
        began = time.perf_counter()
        for shape in shapes:
            with self._lock:
                present = bool(self._idle.get(shape))
            if not present:
                with self.lease(shape):
                    pass
        return time.perf_counter() - began

    def shapes(self) -> list[Any]:
        with self._lock:
            return list(self._idle)


#: The process-wide cache used by :func:`planner.plan` unless another is passed.
DEFAULT_CACHE = SolverCache()
