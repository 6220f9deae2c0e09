"""The fast path for one curve whose constraints are discs, limits and bounds: a dense
interior-point solve.

Without safeguards, the optimal planner's NLP of one curve (:mod:`planner.nlp`) is

.. math::
    \\min_x f(x) \\quad \\text{s.t.} \\quad
    c_j(x) = |z_j(x) - o_j|^2 - R_j^2 \\ge 0, \\quad c_k(x) \\ge 0, \\quad l \\le x \\le u,

with :math:`z_j(x) = a_j + G_j x` the curve at disc sample j (the control points are affine
in x, so each sample is too), :math:`c_k` the limit rows of :mod:`planner.limit_rows` (the
CasADi build's, with their exact derivatives) and f the objective of :mod:`planner.newton`.
It is small and dense: 15 to 17 variables at the default degree 11, 12 rows a disc, and 42
rows a limit (84 for omega and dv/dt, 168 for the wheels). Ipopt's iteration
is mostly its linear algebra around MUMPS on a tiny system; here an iteration is a few
dense numpy products and the Cholesky factor of a 15 x 15 matrix, several times cheaper
(docs/tuning.md).

The method is the primal-dual barrier method Ipopt implements, in its simplest form: slacks
:math:`s = c(x)` with multipliers :math:`\\lambda`, Newton steps on the perturbed KKT
conditions

.. math::
    \\nabla f - J^T \\lambda = 0, \\quad c - s = 0, \\quad S \\lambda = \\mu e,

reduced to :math:`(W + J^T \\Sigma J)\\, dx = -\\nabla f + J^T(\\mu / s - \\Sigma (c - s))`
with :math:`\\Sigma = \\Lambda S^{-1}` and :math:`W = \\nabla^2 f - \\sum_j \\lambda_j 2
G_j^T G_j - \\sum_k \\lambda_k \\nabla^2 c_k`; :math:`W + J^T \\Sigma J` is shifted by
:math:`\\delta I` until it has a Cholesky factor (Ipopt's inertia correction), steps keep
1% of the way to zero slack or multiplier, Ipopt's filter line search on the infeasibility
:math:`|c - s|_1` and the barrier objective :math:`f - \\mu \\sum \\log s` accepts them,
and :math:`\\mu` falls as :math:`\\min(0.2 \\mu, \\mu^{1.5})` once the barrier problem is
solved to :math:`10 \\mu` (Ipopt's monotone rule). Bounds are rows of c with a constant
Jacobian. The optimality test is Ipopt's scaled KKT error at its tolerance.

The caller accepts only a converged result; otherwise Ipopt solves from the same point. The
planner then certifies the curve independently in either case (:mod:`planner.result`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planner import bezier
from planner.derivatives import PieceDerivatives
from planner.limit_rows import LimitPoint, LimitRows, limit_rows
from planner.newton import BoundObjective, positive_definite_shift, solve_positive_definite
from planner.nlp import Multipliers, Nlp, SolveResult, SolverShape
from planner.result import INTERIOR_CONVERGED

FloatArray = NDArray[np.float64]

#: Converged when the scaled KKT error is below this (Ipopt's ``tol`` in the NLP).
TOLERANCE = 1e-8
#: Iterations before the fast path gives up and leaves the problem to Ipopt: a solve that
#: needs more is cheaper in Ipopt (the values of these constants: docs/tuning.md).
MAX_ITERATIONS = 50
#: The same with limit rows, whose solves are longer: Ipopt's iterations there cost more.
MAX_ITERATIONS_LIMITS = 100
#: Initial barrier parameter, and the one after a warm start. Smaller than Ipopt's 0.1: the
#: guesses start near the optimum's homotopy class, and a large barrier pushes them off it.
MU_INIT = 3e-3
MU_WARM = 1e-4
#: The barrier parameter after a warm start of an NLP with limits: there the next solve
#: only tightens a limit a little (:func:`planner.planning._tightened_scale`), and a small
#: barrier keeps the previous optimum's active set.
MU_WARM_LIMITS = 1e-7
#: Initial barrier parameter without discs (only the bounds of T_f and mu): there a large
#: barrier keeps mu_0 and mu_f, which set the speed next to a rest end, off their lower
#: bounds in the first steps, where a small mu lets the curve head for a near-stop (a cusp
#: that the planner would reject) and the solve ends in Ipopt.
MU_INIT_BOUNDS_ONLY = 1.0
#: Fraction of the way to the boundary a step may go, at least (Ipopt's ``tau_min``).
TAU_MIN = 0.99
#: Armijo's sufficient-decrease constant on the barrier objective.
ARMIJO = 1e-4
#: Halvings of a step before the line search gives up.
FILTER_BACKTRACKS = 30
#: The Hessian shift of one iteration starts from the last one times this, faster than
#: Ipopt's 1/3: on the far-from-convex turn-arounds a slowly decaying shift leaves long
#: runs of over-damped steps.
DELTA_DECREASE = 0.01


@dataclass(frozen=True)
class DiscRows:
    """The disc constraints of one problem: the curve at each sample is affine in x.

    Attributes
    ----------
    offset : ndarray, shape (J, 2)
        :math:`a_j - o_j`: the sample's point at x = 0 minus its disc's centre, m.
    linear : ndarray, shape (J, 2, size)
        :math:`G_j`: the sample's point is :math:`a_j + G_j x`.
    radius2 : ndarray, shape (J,)
        Squared radius (with robot radius and margin) of the sample's disc, m^2.
    rows : ndarray of int, shape (J,)
        Each sample's row in the NLP's constraint vector (inactive slots have none here).
    constraint_count : int
        Rows of the NLP's constraint vector.
    """

    offset: FloatArray
    linear: FloatArray
    radius2: FloatArray
    rows: NDArray[np.int64]
    constraint_count: int


def disc_rows(shape: SolverShape, params: FloatArray, objective: BoundObjective) -> DiscRows:
    """The active discs' samples of a parameter vector, as affine maps of x."""
    centres, radii, active, times = shape.parameters.slot_table(params)
    samples = times.shape[1]
    slots = np.flatnonzero(active)
    tau = times[slots].ravel()
    basis = bezier.basis_matrix(shape.degree, tau)  # (J, n + 1)
    offset = basis @ objective.offset - np.repeat(centres[slots], samples, axis=0)
    linear = np.einsum("jk,kdi->jdi", basis, objective.linear)
    rows = (slots[:, None] * samples + np.arange(samples)).ravel()
    radius2 = np.repeat(radii[slots] ** 2, samples)
    return DiscRows(offset, linear, radius2, rows, shape.slots * samples)


def nlp_limit_rows(nlp: Nlp, objective: BoundObjective, discs: DiscRows) -> LimitRows | None:
    """The limit rows of ``nlp`` (:mod:`planner.limit_rows`), which follow its disc rows in
    the constraint vector; None without limits."""
    if not any(nlp.shape.limits):
        return None
    rows = limit_rows(
        nlp.shape, nlp.params, objective.offset, objective.linear, discs.constraint_count
    )
    if discs.constraint_count + rows.count != nlp.constraint_count:
        raise ValueError("the NLP has rows besides its discs and limits (safeguards?)")
    return rows


class _Constraints:
    """c(y) >= 0 on the free variables y: the disc rows, the limit rows, then the finite
    bounds.

    The Jacobian lives in the lower rows of one array whose upper rows are the disc samples'
    maps :math:`G_j` (x and y rows interleaved), so that the system matrix's Jacobian terms
    and the discs' curvature are one product (:meth:`system`); the limit rows' curvature is
    added to it (:meth:`planner.limit_rows.LimitRows.curvature`). Each :meth:`jacobian`
    call overwrites that array.
    """

    def __init__(
        self,
        discs: DiscRows,
        limits: LimitRows | None,
        x_full: FloatArray,
        free: _FreeVariables,
        lbx: FloatArray,
        ubx: FloatArray,
    ) -> None:
        fixed = ~free.mask
        offset = discs.offset + np.einsum("jdi,i->jd", discs.linear[:, :, fixed], x_full[fixed])
        self.offset = offset.ravel()  # (2J,): x and y of each sample, interleaved
        self.linear = np.ascontiguousarray(discs.linear[:, :, free.mask])  # (J, 2, size)
        size = self.linear.shape[2]
        self.radius2 = discs.radius2
        self.discs = count = discs.radius2.size
        self.discs_full = discs
        self.limits, self.free = limits, free
        self.limit_count = 0 if limits is None else limits.count
        self.limit_point: LimitPoint | None = None
        # The NLP's row of each row here that is not a bound (discs, then limits).
        limit_rows_in_nlp = [] if limits is None else [limits.first_row + np.arange(limits.count)]
        self.nlp_rows = np.concatenate([discs.rows, *limit_rows_in_nlp]).astype(np.int64)
        self.shaped = count + self.limit_count  # rows that are not bounds
        self.row_signs = np.ones(self.shaped)  # every row is g >= 0
        self.has_limits = limits is not None
        self.bounds = bounds = _BoundRows(lbx, ubx, free)
        self.lower, self.upper = bounds.lower, bounds.upper
        self.rows = self.shaped + bounds.count
        self.eye = np.eye(size)
        self.stacked = np.zeros((2 * count + self.rows, size))
        self.stacked[: 2 * count] = self.linear.reshape(2 * count, size)
        self.stacked[2 * count + self.shaped :] = bounds.jacobian(size)
        self.linear_flat = self.stacked[: 2 * count]
        self.jac = self.stacked[2 * count :]  # a view: rows of dc/dy

    def value(self, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """c(y), and the disc samples' offsets from their centres, shape (J, 2)."""
        offsets = (self.offset + self.linear_flat @ y).reshape(-1, 2)
        disc = np.einsum("jd,jd->j", offsets, offsets) - self.radius2
        bound = self.bounds.values(y)
        if self.limits is None:
            return np.concatenate([disc, bound]), offsets
        limit = self.limits.values(self.free.full(y))
        return np.concatenate([disc, limit, bound]), offsets

    def jacobian(self, y: FloatArray, offsets: FloatArray) -> FloatArray:
        """dc/dy, shape (rows, size), at y, whose disc offsets are ``offsets``: the discs'
        rows are 2 (z_j - o_j)^T G_j."""
        np.einsum("jd,jdi->ji", 2.0 * offsets, self.linear, out=self.jac[: self.discs])
        if self.limits is not None:
            self.limit_point = self.limits.derivatives(self.free.full(y))
            self.jac[self.discs : self.shaped] = self.limit_point.jacobian[:, self.free.index]
        return self.jac

    def system(self, lam: FloatArray, sigma: FloatArray) -> FloatArray:
        """:math:`J^T \\Sigma J - \\sum_j \\lambda_j \\nabla^2 c_j` for the Jacobian last
        computed, with :math:`\\nabla^2 c_j = 2 G_j^T G_j` for a disc row."""
        weights = np.concatenate([np.repeat(-2.0 * lam[: self.discs], 2), sigma])
        out = (self.stacked.T * weights) @ self.stacked
        if self.limits is not None:
            assert self.limit_point is not None
            curvature = self.limits.curvature(self.limit_point, lam[self.discs : self.shaped])
            out -= curvature[self.free.block]
        return out

    def full_jacobian(self, x: FloatArray) -> FloatArray:
        """d(disc and limit rows)/dx in every variable, fixed ones included: (shaped, size)."""
        disc = self.discs_full
        offsets = disc.offset + disc.linear @ x
        jac = 2.0 * np.einsum("jd,jdi->ji", offsets, disc.linear)
        if self.limits is None:
            return jac
        return np.vstack([jac, self.limits.derivatives(x).jacobian])


class _BoundRows:
    """The finite bounds of the free variables as rows :math:`y_i - l_i \\ge 0` (the
    lower bounds, in :attr:`lower`) and :math:`u_i - y_i \\ge 0` (the upper, :attr:`upper`),
    each as ``sign * y[index] + constant``."""

    def __init__(self, lbx: FloatArray, ubx: FloatArray, free: _FreeVariables) -> None:
        lo, hi = lbx[free.mask], ubx[free.mask]
        self.lower = np.flatnonzero(np.isfinite(lo))
        self.upper = np.flatnonzero(np.isfinite(hi))
        self.index = np.concatenate([self.lower, self.upper])
        self.sign = np.concatenate([np.ones(self.lower.size), -np.ones(self.upper.size)])
        self.constant = np.concatenate([-lo[self.lower], hi[self.upper]])
        self.count = self.index.size

    def values(self, y: FloatArray) -> FloatArray:
        return self.sign * y[self.index] + self.constant

    def jacobian(self, size: int) -> FloatArray:
        """The rows' constant Jacobian, shape (count, size)."""
        jac = np.zeros((self.count, size))
        jac[np.arange(self.count), self.index] = self.sign
        return jac


class _FunctionObjective:
    """f and its gradient of a plan of pieces, in numpy from the pieces' efforts
    (:class:`planner.derivatives.PieceDerivatives`).

    Its Hessian comes with the rows' (:meth:`_FunctionRows.system`, one evaluation of the
    Lagrangian's), so :meth:`derivatives` gives a zero matrix in its place.
    """

    def __init__(self, derivatives: PieceDerivatives) -> None:
        self._derivatives = derivatives
        self._zero = np.zeros((derivatives.size, derivatives.size))

    def value(self, x: FloatArray) -> float:
        value = self._derivatives.objective(x)
        return value if math.isfinite(value) else math.inf

    def derivatives(self, x: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        value, grad = self._derivatives.gradient(x)
        return value, grad, self._zero


class _FunctionRows:
    """c(y) >= 0 from the CasADi build's rows g: each finite bound of a row of g is a row
    here, :math:`g_r - l_r` or :math:`u_r - g_r` (sign +1 or -1), rows free on both sides
    are left out; then the finite bounds of the free variables.

    :meth:`system` evaluates the Hessian of the Lagrangian, the objective's included, at
    the point of the last :meth:`jacobian`.
    """

    def __init__(self, nlp: Nlp, derivatives: PieceDerivatives, free: _FreeVariables) -> None:
        count = nlp.constraint_count
        lbg = np.zeros(count) if nlp.lbg is None else nlp.lbg
        ubg = np.full(count, np.inf) if nlp.ubg is None else nlp.ubg
        # A row with equal bounds (a fixed final time of pieces) has no interior: the
        # caller leaves such NLPs to Ipopt (status ``equality``).
        self.equalities = bool(np.any(lbg == ubg))
        lower, upper = np.flatnonzero(np.isfinite(lbg)), np.flatnonzero(np.isfinite(ubg))
        self.nlp_rows = np.concatenate([lower, upper])
        self.row_signs = np.concatenate([np.ones(lower.size), -np.ones(upper.size)])
        self.row_bounds = np.concatenate([lbg[lower], ubg[upper]])
        self.shaped = self.nlp_rows.size
        self.has_limits = any(nlp.shape.limits)
        self.derivatives, self.free = derivatives, free
        self.bounds = bounds = _BoundRows(nlp.lbx, nlp.ubx, free)
        self.lower, self.upper = bounds.lower, bounds.upper
        self.rows = self.shaped + bounds.count
        size = free.index.size
        self.eye = np.eye(size)
        self.jac = np.zeros((self.rows, size))
        self.jac[self.shaped :] = bounds.jacobian(size)
        self._at: FloatArray | None = None  # where the Jacobian was last evaluated

    def _signed(self, g: FloatArray) -> FloatArray:
        return self.row_signs * (g[self.nlp_rows] - self.row_bounds)

    def value(self, y: FloatArray) -> tuple[FloatArray, None]:
        g = self.derivatives.rows(self.free.full(y))
        return np.concatenate([self._signed(g), self.bounds.values(y)]), None

    def jacobian(self, y: FloatArray, _: None) -> FloatArray:
        """dc/dy at y (the array is overwritten by the next call)."""
        self._at = self.free.full(y).copy()
        _, jac = self.derivatives.jacobian(self._at)
        self.jac[: self.shaped] = self.row_signs[:, None] * jac[self.nlp_rows][:, self.free.index]
        return self.jac

    def system(self, lam: FloatArray, sigma: FloatArray) -> FloatArray:
        """:math:`J^T \\Sigma J + \\nabla^2 f - \\sum_i \\lambda_i \\nabla^2 c_i` at the
        last Jacobian's point: with :math:`c_i = \\pm (g_r - b)`, CasADi's multiplier of row
        r is :math:`-\\sum_i \\pm \\lambda_i`."""
        assert self._at is not None
        count = self.derivatives.constraint_count
        lam_g = np.zeros(count)
        np.add.at(lam_g, self.nlp_rows, -self.row_signs * lam[: self.shaped])
        hess = self.derivatives.lagrangian_hessian(self._at, lam_g)
        # J^T Sigma J piece by piece: a row of g bounded on both sides counts twice, with
        # signs that square away; each bound row adds its sigma to one diagonal entry.
        row_sigma = np.bincount(self.nlp_rows, sigma[: self.shaped], minlength=count)
        system = (hess + self.derivatives.weighted_gram(self._at, row_sigma))[self.free.block]
        diagonal = np.bincount(self.bounds.index, sigma[self.shaped :], minlength=system.shape[0])
        system[np.diag_indices_from(system)] += diagonal
        return system

    def full_jacobian(self, x: FloatArray) -> FloatArray:
        """dc/dx of the rows that are not bounds, in every variable: (shaped, size)."""
        _, jac = self.derivatives.jacobian(x)
        return self.row_signs[:, None] * jac[self.nlp_rows]


#: The two encodings the iteration runs on: the numpy one of one curve, or the CasADi
#: build's functions.
_Objective = BoundObjective | _FunctionObjective
_Rows = _Constraints | _FunctionRows


def solve(
    nlp: Nlp,
    x0: FloatArray,
    warm: Multipliers | None = None,
    *,
    max_iterations: int | None = None,
) -> SolveResult:
    """Minimise f subject to the disc rows, limit rows and bounds of ``nlp``, from ``x0``.

    Parameters
    ----------
    nlp : Nlp
        A shape with the numpy encoding (:func:`planner.nlp.has_fast_path`), or one whose
        build carries its derivatives (:attr:`planner.optimal.CompiledSolver.derivatives`).
    x0 : ndarray, shape (size,)
        Start (T_f in s, mu in m). Variables with equal bounds stay fixed. ``x0`` need not
        be feasible.
    warm : Multipliers, optional
        From a previous solve of the same shape (CasADi's sign); the solve then starts
        with a small barrier parameter, as Ipopt's warm start does.
    max_iterations : int, optional
        Iterations before it gives up (status ``iterations``): by default
        :data:`MAX_ITERATIONS`, or :data:`MAX_ITERATIONS_LIMITS` where ``nlp`` has limits.

    Returns
    -------
    SolveResult
        Status :data:`planner.result.INTERIOR_CONVERGED` when the scaled KKT error is below
        :data:`TOLERANCE`; otherwise ``iterations``, ``non_finite``, ``factor``,
        ``line_search``, ``rows`` (no constraint rows at all: nothing for the barrier
        method to do), or ``equality`` (a row with equal bounds, which has no interior).
    """
    x = np.clip(np.array(x0, dtype=float), nlp.lbx, nlp.ubx)
    free = _FreeVariables(x, nlp.lbx < nlp.ubx)
    objective: _Objective
    cons: _Rows
    if nlp.compiled.newton is not None:  # the numpy encoding (one curve)
        objective = nlp.objective
        discs = disc_rows(nlp.shape, nlp.params, objective)
        cons = _Constraints(discs, nlp_limit_rows(nlp, objective, discs), x, free, nlp.lbx, nlp.ubx)
    else:  # the CasADi build's own derivatives (pieces)
        derivatives = nlp.compiled.derivatives
        if derivatives is None:
            raise ValueError("this shape has neither a numpy encoding nor derivatives")
        derivatives.bind(nlp.params)
        objective = _FunctionObjective(derivatives)
        cons = _FunctionRows(nlp, derivatives, free)
        if cons.equalities:
            return _not_started(x, "equality")
    if cons.rows == 0:  # nothing for a barrier to do: Newton's problem
        return _not_started(x, "rows")
    state = _start(cons, free.of(x), None if warm is None else warm.constraints, nlp)
    reason, iteration = "iterations", 0
    if max_iterations is None:
        max_iterations = MAX_ITERATIONS_LIMITS if cons.has_limits else MAX_ITERATIONS
    for iteration in range(max_iterations + 1):
        reason = _iterate(objective, cons, free, state, last=iteration == max_iterations)
        if reason:
            break
    x_out = free.full(state.y).copy() if free.all_free else free.full(state.y)
    converged = reason == "converged"
    multipliers = _multipliers(state, cons, nlp.constraint_count, x_out, converged)
    status = INTERIOR_CONVERGED if converged else reason
    return SolveResult(x_out, float(state.value), multipliers, iteration, status, converged)


def _not_started(x: FloatArray, reason: str) -> SolveResult:
    return SolveResult(x, math.inf, Multipliers(np.zeros_like(x), np.zeros(0)), 0, reason, False)


class _FreeVariables:
    """The variables that move (lbx < ubx): y = x[index], with the fixed ones kept in x."""

    def __init__(self, x: FloatArray, mask: NDArray[np.bool_]) -> None:
        self.x, self.mask = x, mask
        self.index = np.flatnonzero(mask)
        self.all_free = bool(np.all(mask))
        index = self.index
        # The free block of the Hessian: a slice when the free variables are a range (T fixed).
        contiguous = index.size > 0 and index[-1] - index[0] + 1 == index.size
        self.block = (
            np.s_[index[0] : index[-1] + 1, index[0] : index[-1] + 1]
            if contiguous
            else np.ix_(index, index)
        )

    def of(self, x: FloatArray) -> FloatArray:
        return x[self.index].copy()

    def full(self, y: FloatArray) -> FloatArray:
        if self.all_free:
            return y
        out = self.x.copy()
        out[self.index] = y
        return out


@dataclass
class _State:
    """The primal-dual iterate: free variables y, slacks s, multipliers lam, barrier mu, the
    rows c and their Jacobian at y, and the objective with its gradient at the last point."""

    y: FloatArray
    s: FloatArray
    lam: FloatArray
    mu: float
    c: FloatArray
    jac: FloatArray
    value: float = math.inf
    grad_full: FloatArray | None = None
    delta_last: float = 0.0
    filter_: list[tuple[float, float]] = field(default_factory=list)


def _start(cons: _Rows, y: FloatArray, lam_g0: FloatArray | None, nlp: Nlp) -> _State:
    """Slacks at c pushed 1% inside (Ipopt's bound_push), multipliers on the central path;
    a warm start keeps the given disc and limit multipliers where they are larger."""
    c, offsets = cons.value(y)
    jac = cons.jacobian(y, offsets)
    warm = lam_g0 is not None and cons.shaped > 0 and lam_g0.size == nlp.constraint_count
    mu = MU_WARM if warm else (MU_INIT if cons.shaped else MU_INIT_BOUNDS_ONLY)
    if warm and cons.has_limits:
        mu = MU_WARM_LIMITS
    s = np.maximum(c, 1e-2 * np.maximum(1.0, np.abs(c)))
    lam = mu / s
    if warm:
        assert lam_g0 is not None
        given = -cons.row_signs * lam_g0[cons.nlp_rows]
        lam[: cons.shaped] = np.maximum(given, lam[: cons.shaped])
    return _State(y, s, lam, mu, c, jac)


def _iterate(
    objective: _Objective, cons: _Rows, free: _FreeVariables, st: _State, last: bool
) -> str:
    """One interior-point iteration on ``st`` in place; the reason to stop, or ''."""
    st.value, st.grad_full, hess = objective.derivatives(free.full(st.y))
    grad = st.grad_full
    if not free.all_free:
        grad, hess = st.grad_full[free.index], hess[free.block]
    # One sum carries any inf or NaN of value, gradient or rows (maxima, not squares,
    # so that a large finite gradient cannot overflow it).
    if not math.isfinite(st.value + np.abs(grad).max() + np.abs(st.c).max()):
        return "non_finite"
    primal = st.c - st.s
    complementarity = st.s * st.lam
    # Ipopt's scaled KKT error: the dual and complementarity terms over s_d >= 1.
    scale = max(1.0, np.abs(st.lam).sum() / (100.0 * cons.rows))
    dual_error = np.abs(grad - st.lam @ st.jac).max() / scale
    primal_error = np.abs(primal).max()
    if max(dual_error, primal_error, complementarity.max() / scale) <= TOLERANCE:
        return "converged"
    if last:
        return "iterations"
    # Monotone barrier update: once the barrier problem is solved to 10 mu.
    while st.mu > TOLERANCE / 10:
        centring = np.abs(complementarity - st.mu).max() / scale
        if max(dual_error, primal_error, centring) > 10.0 * st.mu:
            break
        st.mu = max(TOLERANCE / 10, min(0.2 * st.mu, st.mu**1.5))
        st.filter_.clear()  # a new barrier problem: Ipopt resets its filter
    return _step(objective, cons, free, st, grad, hess, primal)


def _step(
    objective: _Objective,
    cons: _Rows,
    free: _FreeVariables,
    st: _State,
    grad: FloatArray,
    hess: FloatArray,
    primal: FloatArray,
) -> str:
    """The Newton step on the perturbed KKT conditions, cut to the boundary and accepted
    by the filter line search; the reason to stop, or ''."""
    mu, s, lam = st.mu, st.s, st.lam
    inv_s = 1.0 / s
    sigma = lam * inv_s
    system = hess + cons.system(lam, sigma)
    rhs = (mu * inv_s - sigma * primal) @ st.jac - grad
    step, st.delta_last = _regularised_solve(system, rhs, st.delta_last, cons.eye)
    if step is None:
        return "factor"
    ds = st.jac @ step + primal
    dlam = mu * inv_s - lam - sigma * ds
    tau = max(TAU_MIN, 1.0 - mu)
    alpha = _to_boundary(s, ds, tau)
    alpha_dual = _to_boundary(lam, dlam, tau)
    accepted = _filter_search(
        objective,
        cons,
        free.full,
        st.y,
        s,
        step,
        ds,
        alpha,
        mu,
        st.value,
        grad,
        primal,
        st.filter_,
    )
    if accepted is None:
        return "line_search"
    st.y, st.s, st.c, offsets = accepted
    st.jac = cons.jacobian(st.y, offsets)
    # Keep each multiplier within a factor 1e10 of mu / s (Ipopt's kappa_sigma).
    central = mu / st.s
    st.lam = np.minimum(np.maximum(lam + alpha_dual * dlam, 1e-10 * central), 1e10 * central)
    return ""


def _multipliers(
    st: _State, cons: _Rows, constraint_count: int, x_out: FloatArray, converged: bool
) -> Multipliers:
    """The rows' and bounds' multipliers in CasADi's convention, on the NLP's rows."""
    lam, free = st.lam, cons.free
    lam_g = np.zeros(constraint_count)
    np.add.at(lam_g, cons.nlp_rows, -cons.row_signs * lam[: cons.shaped])
    lam_x = np.zeros_like(x_out)
    bounds = lam[cons.shaped :]
    lam_x[free.index[cons.lower]] -= bounds[: cons.lower.size]
    lam_x[free.index[cons.upper]] += bounds[cons.lower.size :]
    if np.isfinite(st.value) and converged:
        # A fixed variable's multiplier closes stationarity: grad f + J^T lam_g + lam_x = 0.
        fixed = np.flatnonzero(~free.mask)
        if fixed.size:  # grad_full is the gradient at x_out, from the last iteration
            assert st.grad_full is not None
            rows_jac = cons.full_jacobian(x_out)
            lam_x[fixed] = -(st.grad_full - rows_jac.T @ lam[: cons.shaped])[fixed]
    return Multipliers(lam_x, lam_g)


def _filter_search(
    objective: _Objective,
    cons: _Rows,
    full: Callable[[FloatArray], FloatArray],
    y: FloatArray,
    s: FloatArray,
    step: FloatArray,
    ds: FloatArray,
    alpha: float,
    mu: float,
    value: float,
    grad: FloatArray,
    primal: FloatArray,
    filter_: list[tuple[float, float]],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """Ipopt's filter line search on (theta, phi), simplified; the accepted (y, s) with the
    rows and disc offsets there (:meth:`_Constraints.value`).

    :math:`\\theta = |c - s|_1` is the infeasibility and :math:`\\phi = f - \\mu \\sum \\log s`
    the barrier objective. A trial point is accepted when the filter does not dominate it
    and it reduces theta or phi enough; where theta is already small and the step descends on
    phi, it must instead meet Armijo's condition on phi (an "f-type" step, which leaves the
    filter alone). Other accepted steps add the current point's margins to the filter.
    """
    theta = np.abs(primal).sum()
    phi = value - mu * np.log(s).sum()
    slope = grad @ step - mu * (ds / s).sum()  # d phi / d alpha at 0
    theta_min = 1e-4 * max(1.0, theta)
    theta_max = 1e4 * max(1.0, theta)
    switching_slope = (-slope) ** 2.3 if slope < 0.0 else 0.0
    for _ in range(FILTER_BACKTRACKS):
        trial_y, trial_s = y + alpha * step, s + alpha * ds
        trial_f = objective.value(full(trial_y))
        if math.isfinite(trial_f):
            trial_c, offsets = cons.value(trial_y)
            if not np.all(np.isfinite(trial_c)):  # a limit row divides by |W|^2: backtrack
                alpha *= 0.5
                continue
            trial_theta = np.abs(trial_c - trial_s).sum()
            trial_phi = trial_f - mu * np.log(trial_s).sum()
            switching = slope < 0.0 and alpha * switching_slope > theta**1.1
            blocked = trial_theta > theta_max or any(
                trial_theta >= t and trial_phi >= f for t, f in filter_
            )
            if not blocked:
                if theta <= theta_min and switching:
                    if trial_phi <= phi + ARMIJO * alpha * slope:
                        return trial_y, trial_s, trial_c, offsets
                elif trial_theta <= (1 - 1e-5) * theta or trial_phi <= phi - 1e-8 * theta:
                    filter_.append(((1 - 1e-5) * theta, phi - 1e-8 * theta))
                    return trial_y, trial_s, trial_c, offsets
        alpha *= 0.5
    return None


def _to_boundary(value: FloatArray, step: FloatArray, tau: float) -> float:
    """Largest alpha <= 1 with value + alpha step >= (1 - tau) value (value > 0).

    That is alpha <= tau / r for every r = -step / value > 0: the largest r binds.
    """
    fastest = float((step / value).min())
    return 1.0 if fastest >= -tau else -tau / fastest


def _regularised_solve(
    system: FloatArray, rhs: FloatArray, delta_last: float, eye: FloatArray
) -> tuple[FloatArray | None, float]:
    """Solve (system + delta I) d = rhs for the smallest delta tried that makes it positive
    definite: 0 first, then from :data:`DELTA_DECREASE` times the last iteration's delta upwards
    by 8, or from 1e-4 upwards by 100 when the last iteration needed none (Ipopt's sequence,
    with a faster decrease), 40 in all. ``eye`` is the identity of the system's size."""
    if delta_last > 0.0:
        first, growth = max(1e-20, delta_last * DELTA_DECREASE), 8.0
    else:
        first, growth = 1e-4, 100.0
    delta = positive_definite_shift(system, first, growth, 40)
    if delta is None:
        return None, math.inf
    return solve_positive_definite(system + delta * eye if delta else system, rhs), delta
