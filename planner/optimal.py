"""The CasADi/Ipopt encoding of the optimal planner's NLP (:mod:`planner.nlp`).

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

import itertools
import math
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
from planner.derivatives import HessianCallback, PieceDerivatives
from planner.limit_rows import end_instants
from planner.newton import NewtonObjective, newton_objective
from planner.nlp import (
    EDGE_TIMES,
    GAUSS_ORDER,
    Multipliers,
    Nlp,
    SolveResult,
    SolverShape,
    control_points,
    floor_times,
    has_fast_path,
    hodograph_matrix,
    piece_alone,
    piece_points,
    sample_times,
)

FloatArray = NDArray[np.float64]

#: Ipopt's options for every shape; a warm shape adds :data:`WARM_OPTIONS`. A solve is
#: bounded by its iterations (``max_iter``), never by a clock: a wall or CPU time limit here
#: would make a plan depend on the machine's load. The caller's deadline
#: (``options.max_wall_time``) is checked between solves, and the service enforces its own by
#: ending the solver process.
IPOPT_OPTIONS: dict[str, Any] = {
    "print_time": False,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.max_iter": 150,
    "ipopt.tol": 1e-8,
    "ipopt.acceptable_tol": 1e-5,
    "ipopt.mu_strategy": "adaptive",
    # Ipopt relaxes every bound by 1e-8 (bound_relax_factor) while it iterates; the plan's
    # final time must still lie within the caller's bounds, so the result is put back in them.
    "ipopt.honor_original_bounds": "yes",
}
#: Ipopt's warm start from given multipliers, with small pushes off the bounds.
WARM_OPTIONS: dict[str, Any] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.mu_init": 1e-5,
}


def bernstein(degree: int, tau: Any) -> Any:
    """Bernstein basis at symbolic or numeric times: shape (len(tau), degree + 1)."""
    one_minus = 1 - tau
    columns = [comb(degree, k) * tau**k * one_minus ** (degree - k) for k in range(degree + 1)]
    return ca.horzcat(*columns)


@dataclass
class CompiledSolver:
    """One shape's NLP, built: Ipopt's solver (made when first used) and the functions
    that go with it.

    Ipopt's solver is most of a build's time (docs/usage.md), and the fast paths solve most
    NLPs without it, so :attr:`solver` makes it on first use, under
    :data:`BUILD_LOCK`, and adds its seconds to :attr:`build_time`.
    """

    shape: SolverShape
    #: Makes Ipopt's solver (``ca.nlpsol``); dropped once it has.
    make_solver: Callable[[], ca.Function] | None
    points: ca.Function  # (x, p) -> control points, shape (n + 1, 2)
    constraint_count: int
    #: Seconds spent building so far, Ipopt's solver included once it is made.
    build_time: float
    #: The objective as numpy matrices for the fast paths (:mod:`planner.newton`, and
    #: :mod:`planner.interior` with discs), present when the NLP's only constraints are
    #: the discs' clearances.
    newton: NewtonObjective | None = None
    #: The build's own derivatives for :mod:`planner.interior` where there is no numpy
    #: model (plans of pieces).
    derivatives: PieceDerivatives | None = None
    _solver: ca.Function | None = None
    _billed: float = 0.0

    @property
    def solver(self) -> ca.Function:
        """Ipopt's solver of this NLP, made on first use."""
        if self._solver is None:
            assert self.make_solver is not None
            with BUILD_LOCK:  # the clock starts inside: waiting for another build is no build
                began = time.perf_counter()
                self._solver = self.make_solver()
                self.make_solver = None  # frees the symbolic NLP it held
                self.build_time += time.perf_counter() - began
        return self._solver

    def unbilled_build_time(self) -> float:
        """Seconds of :attr:`build_time` not yet charged to a plan, now charged: the plan
        whose solve made a part pays for it."""
        due = self.build_time - self._billed
        self._billed = self.build_time
        return due


#: CasADi's symbolic core is not thread-safe: two threads building at once crash the process.
#: Every build, here and in other modules, holds this lock.
BUILD_LOCK = threading.Lock()


def build(shape: SolverShape) -> CompiledSolver:
    """Build the NLP of one shape (0.1 to 1 s); see the module docstring for the math."""
    with BUILD_LOCK:
        return _build(shape)


def _build(shape: SolverShape) -> CompiledSolver:
    if shape.pieces > 1:
        return _build_pieces(shape)
    began = time.perf_counter()
    x = ca.SX.sym("x", shape.decision.size)
    p = ca.SX.sym("p", shape.parameters.size)
    points = ca.horzcat(*control_points(shape, x, p)).T  # (n + 1, 2)
    curve = _Hodograph(shape, points)
    objective = _cost(shape, x, p, points, curve)
    constraints = [
        *(_safeguard_rows(shape, p, curve) if shape.speed_floor else []),
        *_disc_rows(shape, p, points),
        *_limit_rows(shape, x[shape.decision.final_time], p, curve),
    ]
    g = ca.vertcat(*constraints) if constraints else ca.SX(0, 1)
    options = {**IPOPT_OPTIONS, **(WARM_OPTIONS if shape.warm else {})}
    points_fn = ca.Function("points", [x, p], [points])
    newton = newton_objective(shape) if has_fast_path(shape) else None
    return CompiledSolver(
        shape,
        _ipopt("planner", {"x": x, "p": p, "f": objective, "g": g}, options),
        points_fn,
        int(g.shape[0]),
        time.perf_counter() - began,
        newton=newton,
    )


def _ipopt(name: str, nlp: dict[str, Any], options: dict[str, Any]) -> Callable[[], ca.Function]:
    """What makes Ipopt's solver of a symbolic NLP, for :attr:`CompiledSolver.solver`."""
    return lambda: ca.nlpsol(name, "ipopt", nlp, options)


#: Neighbouring pieces' durations differ by at most this factor. Free durations collapsed:
#: the end pieces shrank to their bound and one long middle piece, unable to bend round
#: its discs, crossed them (docs/tuning.md).
PIECE_RATIO = 1.5


def _build_pieces(shape: SolverShape) -> CompiledSolver:
    """The NLP of K pieces (:class:`planner.nlp.PieceLayout`): each piece's terms are those
    of one curve in its own duration T_k; the last constraint row is T_f = sum T_k, bounded
    by the solve's ``lbg``/``ubg`` (:class:`planner.nlp.Nlp`), after two rows per join that
    keep neighbouring durations within :data:`PIECE_RATIO` of each other. The speed floor is a speed
    here: ``w_min`` in m/s, with Z' = s W as for one curve, so that the floor ramps from
    zero at a rest end."""
    began = time.perf_counter()
    params = shape.parameters
    x = ca.SX.sym("x", shape.piecewise.size)
    p = ca.SX.sym("p", params.size)
    durations = [x[k] for k in shape.piecewise.durations]
    objective = params.get(p, "w_time") * sum(durations)
    constraints: list[Any] = []
    kinds: list[str] = []  # of each entry of constraints: "disc", "floor" or "other"
    stacked = []
    for k, pts in enumerate(piece_points(shape, x, p)):
        points = ca.horzcat(*pts).T  # (n + 1, 2)
        stacked.append(points)
        alone = piece_alone(shape, k)
        curve = _Hodograph(shape, points, (alone.rest_start, alone.rest_end))
        speed_integral, turn_integral = _effort(shape, points, curve)
        objective += (speed_integral + params.get(p, "w_omega") * turn_integral) / durations[k]
        discs = _disc_rows(shape, p, points, range(k * shape.slots, (k + 1) * shape.slots))
        limits = _limit_rows(shape, durations[k], p, curve, (k == 0, k == shape.pieces - 1))
        # |W(tau_j)| >= w_min T_k: the piece's speed ramps, never stops.
        floor = [_piece_floor(shape, p, curve, durations[k], k)] if shape.speed_floor else []
        constraints += discs + limits + floor
        kinds += ["disc"] * len(discs) + ["other"] * len(limits) + ["floor"] * len(floor)
    for before, after in itertools.pairwise(durations):  # T_{k+1} / T_k within [1/r, r]
        constraints += [after - before / PIECE_RATIO, PIECE_RATIO * before - after]
    constraints.append(sum(durations))
    kinds += ["other"] * (len(constraints) - len(kinds))
    g = ca.vertcat(*constraints)
    all_points = ca.vertcat(*stacked)
    points_fn = ca.Function("points", [x, p], [all_points])
    row_kinds = np.concatenate(
        [np.full(c.shape[0], kind) for c, kind in zip(constraints, kinds, strict=True)]
    )
    others = [c for c, kind in zip(constraints, kinds, strict=True) if kind == "other"]
    functions = _piece_functions(x, p, ca.vertcat(*others), all_points)
    derivatives = PieceDerivatives(
        x.shape[0], p.shape[0], functions, row_kinds == "disc", row_kinds == "floor", shape
    )
    derivatives.hessian_callback = HessianCallback(derivatives, p.shape[0])
    options = {
        **IPOPT_OPTIONS,
        **(WARM_OPTIONS if shape.warm else {}),
        "hess_lag": derivatives.hessian_callback,
    }
    return CompiledSolver(
        shape,
        _ipopt("pieces", {"x": x, "p": p, "f": objective, "g": g}, options),
        points_fn,
        row_kinds.size,
        time.perf_counter() - began,
        derivatives=derivatives,
    )


def _piece_functions(x: Any, p: Any, others: Any, points: Any) -> dict[str, Any]:
    """The CasADi functions of :class:`planner.derivatives.PieceDerivatives`: the rows other
    than discs and floors with their derivatives and their part of the Lagrangian's Hessian, and the
    control points with their first and second derivatives."""
    lam = ca.SX.sym("lam", others.shape[0])
    weights = ca.SX.sym("w", points.shape[0] * points.shape[1])
    hessian, _ = ca.hessian(ca.dot(lam, others), x)
    point_hessian, _ = ca.hessian(ca.dot(weights, ca.vec(points)), x)
    return {
        "rest": ca.Function("rest", [x, p], [others]),
        "rest_jacobian": ca.Function("rest_jacobian", [x, p], [others, ca.jacobian(others, x)]),
        "rest_hessian": ca.Function("rest_hessian", [x, p, lam], [ca.triu(hessian)]),
        "points": ca.Function(
            "points", [x, p], [ca.densify(points), ca.jacobian(ca.vec(points), x)]
        ),
        "points_hessian": ca.Function("points_hessian", [x, p, weights], [ca.triu(point_hessian)]),
    }


class _Hodograph:
    """Z' = s W with W a Bezier curve (see the module docstring), evaluated symbolically."""

    def __init__(
        self, shape: SolverShape, points: Any, rest: tuple[bool, bool] | None = None
    ) -> None:
        rest_start, rest_end = (shape.rest_start, shape.rest_end) if rest is None else rest
        matrix = hodograph_matrix(shape.degree, rest_start, rest_end)
        self.w_points = ca.mtimes(ca.DM(matrix), points)
        self.w_deg = self.w_points.shape[0] - 1
        self.dw_points = (
            ca.mtimes(ca.DM(bezier.derivative_matrix(self.w_deg)), self.w_points)
            if self.w_deg > 0
            else ca.DM.zeros(1, 2)
        )
        self.r0, self.r1 = int(rest_start), int(rest_end)

    def along(self, tau: FloatArray) -> tuple[Any, Any, Any, FloatArray, FloatArray]:
        """W, W', |W|^2 at tau, plus s(tau) and s'(tau)."""
        r0, r1 = self.r0, self.r1
        w = ca.mtimes(ca.DM(bezier.basis_matrix(self.w_deg, tau)), self.w_points)
        dw = (
            ca.mtimes(ca.DM(bezier.basis_matrix(self.w_deg - 1, tau)), self.dw_points)
            if self.w_deg > 0
            else ca.DM.zeros(len(tau), 2)
        )
        s = tau**r0 * (1 - tau) ** r1
        ds = r0 * (1 - tau) ** r1 - r1 * tau**r0 if (r0 or r1) else np.zeros_like(tau)
        if r0 and r1:
            ds = 1 - 2 * tau
        norm2 = w[:, 0] ** 2 + w[:, 1] ** 2
        return w, dw, norm2, s, ds


def _cost(shape: SolverShape, x: Any, p: Any, points: Any, curve: _Hodograph) -> Any:
    """(1 / T) (int |Z'|^2 dtau + w_omega int Omega^2 dtau) + w_time T.

    The first integral is exact, a quadratic form in the hodograph's control points Q:
    int B_i,m B_j,m dtau = C(m, i) C(m, j) / ((2m + 1) C(2m, i + j)). The second, with
    Omega = (W x W') / |W|^2, is rational: graded Gauss.
    """
    params = shape.parameters
    speed_integral, turn_integral = _effort(shape, points, curve)
    final_time = x[shape.decision.final_time]
    return (speed_integral + params.get(p, "w_omega") * turn_integral) / final_time + params.get(
        p, "w_time"
    ) * final_time


def _piece_floor(shape: SolverShape, p: Any, curve: _Hodograph, duration: Any, piece: int) -> Any:
    """|W|^2 - (w_min T)^2 >= 0 at the piece's floor times (:func:`planner.nlp.floor_times`)."""
    _, _, norm2, _, _ = curve.along(floor_times(shape, piece))
    return norm2 - (shape.parameters.get(p, "w_min") * duration) ** 2


def _effort(shape: SolverShape, points: Any, curve: _Hodograph) -> tuple[Any, Any]:
    """(int |Z'|^2 dtau, int Omega^2 dtau) of one curve: see :func:`_cost`."""
    n = shape.degree
    hodograph = ca.mtimes(ca.DM(bezier.derivative_matrix(n)), points)
    speed_integral = ca.sum1(
        ca.sum2(hodograph * ca.mtimes(ca.DM(bezier.gram_matrix(n - 1)), hodograph))
    )
    nodes, weights = quadrature.gauss_rule(
        shape.quadrature_intervals, GAUSS_ORDER, shape.quadrature_grading
    )
    w, dw, norm2, _, _ = curve.along(np.asarray(nodes))
    cross = w[:, 0] * dw[:, 1] - w[:, 1] * dw[:, 0]
    return speed_integral, ca.dot(ca.DM(weights), cross**2 / norm2**2)


def _safeguard_rows(shape: SolverShape, p: Any, curve: _Hodograph) -> list[Any]:
    """The speed floor |Z'|^2 = s^2 |W|^2 >= (w_min tau (1 - tau))^2 at the samples, and
    motion along the end headings next to each end, W(tau) . e >= 0 (a cusp there would be
    a turn in place that the flat cost cannot see: on a straight line omega is zero on both
    sides of it)."""
    params = shape.parameters
    tau = sample_times(shape)
    _, _, norm2, s, _ = curve.along(tau)
    w_min = params.get(p, "w_min")
    e_start, e_goal = params.get(p, "e_start"), params.get(p, "e_goal")
    w_start = curve.along(EDGE_TIMES)[0]
    w_goal = curve.along(1.0 - EDGE_TIMES)[0]
    return [
        ca.DM(s**2) * norm2 - (w_min * ca.DM(tau * (1 - tau))) ** 2,
        w_start[:, 0] * e_start[0] + w_start[:, 1] * e_start[1],
        w_goal[:, 0] * e_goal[0] + w_goal[:, 1] * e_goal[1],
    ]


def _disc_rows(shape: SolverShape, p: Any, points: Any, slots: range | None = None) -> list[Any]:
    """|Z(tau_j) - c|^2 - R^2 >= 0 at each slot's sample times (all slots, or ``slots``);
    an inactive slot (flag 0) becomes the constant row 1 >= 0."""
    rows = []
    for i in range(shape.slots) if slots is None else slots:
        cx, cy, radius, active, times = shape.parameters.slot(p, i)
        z = ca.mtimes(bernstein(shape.degree, times), points)
        clearance2 = (z[:, 0] - cx) ** 2 + (z[:, 1] - cy) ** 2 - radius**2
        rows.append(active * clearance2 + (1 - active))
    return rows


def _limit_rows(
    shape: SolverShape,
    final_time: Any,
    p: Any,
    curve: _Hodograph,
    own_ends: tuple[bool, bool] = (True, True),
) -> list[Any]:
    """The limits at the samples and at both ends of a curve of duration ``final_time``,
    each multiplied out by T (or T^2). ``own_ends`` says which ends are the plan's own
    (a piece's join is not): there the speed row may stand a little inside the curve, to
    first order (:func:`planner.limit_rows.shift_speed_rows`)."""
    has_v, has_omega, has_a, has_wheel = shape.limits
    if not any(shape.limits):
        return []
    params = shape.parameters
    tau_all = np.concatenate([[0.0], sample_times(shape), [1.0]])
    w, dw, norm2, s, ds = curve.along(tau_all)
    norm = ca.sqrt(norm2)
    rate = (w[:, 0] * dw[:, 1] - w[:, 1] * dw[:, 0]) / norm2  # Omega = T omega
    rows = []
    if has_v:  # (v_max T)^2 - |Z'|^2 >= 0, |Z'|^2 taken h inside the plan's own ends
        first, last = (ca.DM(e) for e in end_instants(tau_all.size, own_ends))
        h = first * params.get(p, "speed_shift_start") + last * params.get(p, "speed_shift_goal")
        dot = w[:, 0] * dw[:, 0] + w[:, 1] * dw[:, 1]
        speed2 = (ca.DM(s**2) + 2 * h * ca.DM(s * ds)) * norm2 + 2 * h * ca.DM(s**2) * dot
        rows.append((params.get(p, "v_max") * final_time) ** 2 - speed2)
    if has_omega:  # omega_max T -+ Omega >= 0
        omega_max = params.get(p, "omega_max")
        rows += [omega_max * final_time - rate, omega_max * final_time + rate]
    if has_a:  # dv/dt = (s'|W| + s W.W'/|W|) / T^2
        a_max = params.get(p, "a_max")
        dspeed = ca.DM(ds) * norm + ca.DM(s) * (w[:, 0] * dw[:, 0] + w[:, 1] * dw[:, 1]) / norm
        rows += [a_max * final_time**2 - dspeed, a_max * final_time**2 + dspeed]
    if has_wheel:  # |v +- omega b / 2| <= wheel_max, times T
        wheel_max, half_track = params.get(p, "wheel_speed_max"), params.get(p, "half_track")
        speed = ca.DM(s) * norm
        for sign in (1.0, -1.0):
            rim = speed + sign * half_track * rate
            rows += [wheel_max * final_time - rim, wheel_max * final_time + rim]
    return rows


def solve(nlp: Nlp, x0: FloatArray, warm: Multipliers | None = None) -> SolveResult:
    """Ipopt on the CasADi encoding of ``nlp``, from ``x0``.

    ``warm`` multipliers are passed on when they fit the constraint rows (a warm shape's
    solver then starts from them). A NaN in Ipopt's answer is reported as
    ``Invalid_Number_Detected`` with ``x0`` as the iterate, so that the planner judges a
    real curve.
    """
    compiled = nlp.compiled
    kwargs: dict[str, Any] = {
        "x0": x0,
        "p": nlp.params,
        "lbx": nlp.lbx,
        "ubx": nlp.ubx,
        "lbg": 0.0 if nlp.lbg is None else nlp.lbg,
        "ubg": np.inf if nlp.ubg is None else nlp.ubg,
    }
    if warm is not None and warm.constraints.size == compiled.constraint_count:
        kwargs["lam_x0"], kwargs["lam_g0"] = warm.bounds, warm.constraints
    result = compiled.solver(**kwargs)
    stats = compiled.solver.stats()
    x = np.asarray(result["x"], dtype=float).ravel()
    multipliers = Multipliers(
        np.asarray(result["lam_x"], dtype=float).ravel(),
        np.asarray(result["lam_g"], dtype=float).ravel(),
    )
    iterations = int(stats.get("iter_count", 0))
    if not np.all(np.isfinite(x)):
        return SolveResult(x0, math.nan, multipliers, iterations, "Invalid_Number_Detected", False)
    return SolveResult(
        x,
        float(result["f"]),
        multipliers,
        iterations,
        str(stats["return_status"]),
        bool(stats["success"]),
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
        try:
            yield compiled
        finally:
            with self._lock:
                self._idle.setdefault(shape, []).append(compiled)
                while len(self._idle) > self.max_shapes:
                    self._idle.popitem(last=False)

    def warm_up(self, shapes: list[Any]) -> float:
        """Build an instance of each shape not yet cached, Ipopt's solver included (also in
        a cached one that has not made it); returns the seconds spent."""
        began = time.perf_counter()
        for shape in shapes:
            with self.lease(shape) as compiled:
                _ = compiled.solver  # made on first use: make it now
                if isinstance(compiled, CompiledSolver):
                    compiled.unbilled_build_time()  # a warm-up's builds are no plan's
        return time.perf_counter() - began

    def shapes(self) -> list[Any]:
        with self._lock:
            return list(self._idle)


#: The process-wide cache used by :func:`planner.plan` unless another is passed.
DEFAULT_CACHE = SolverCache()
