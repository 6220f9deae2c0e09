"""The fast path for problems with no constraints: a damped Newton solve of the same NLP.

Without discs, limits or safeguards the optimal planner's NLP (:mod:`planner.nlp`) has no
constraint function; its only bounds are on T_f and on the rest-end parameters mu, and they
are usually inactive at the optimum. Then the optimum is a point where the gradient of

.. math:: f(x) = \\frac{S(P(x)) + w_\\omega\\, \\Theta(P(x))}{T_f} + w_T T_f

vanishes and the Hessian is positive definite, and a Newton iteration finds it in a handful
of steps at a fraction of Ipopt's overhead.
Here everything is plain numpy, so the fast path needs no CasADi call and no lock:

- the control points are affine in the decision vector, :math:`P = C + G x` (with T_f in x
  through :math:`P_1 = p_0 + T_f v_0 e_0 / n` at a moving end);
- :math:`S = \\int_0^1 |Z'|^2 d\\tau = \\sum_d P_d^T D^T M D P_d` is an exact quadratic
  form (M the Gram matrix of the Bernstein basis of degree n - 1);
- :math:`\\Theta = \\int_0^1 \\Omega^2 d\\tau \\approx \\sum_q w_q g(u_q)` on the NLP's graded
  Gauss nodes, with :math:`u_q = (W, W')(\\tau_q)`, linear in x, and
  :math:`g(u) = c^2 / N^2`, :math:`c = W \\times W'`, :math:`N = |W|^2`. Its Hessian is the
  exact :math:`\\sum_q w_q J_q^T \\nabla^2 g(u_q) J_q` with 4 x 4 blocks, far cheaper than
  the SX Hessian Ipopt evaluates.

The caller accepts a result only when it converged strictly inside the bounds with a positive
definite Hessian (a strict local minimum, every bound multiplier zero); otherwise it solves
with Ipopt from the same starting point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner import bezier, quadrature
from planner.nlp import (
    GAUSS_ORDER,
    Multipliers,
    Nlp,
    SolveResult,
    SolverShape,
    control_points,
    hodograph_bases,
)
from planner.result import NEWTON_CONVERGED

FloatArray = NDArray[np.float64]

#: Converged when the largest gradient component is below this times max(1, |f|).
GRADIENT_TOLERANCE = 1e-9
#: Newton steps before the fast path gives up and leaves the problem to Ipopt. Few on
#: purpose: a solve that needs many tends to end in another local minimum than Ipopt's
#: (docs/tuning.md).
MAX_ITERATIONS = 10
#: Steps cut short by a bound before the fast path gives up (the optimum is on a bound).
MAX_BOUND_HITS = 2
#: Armijo's sufficient-decrease constant.
ARMIJO = 1e-4


@dataclass(frozen=True)
class NewtonResult:
    """The outcome of a fast-path solve.

    Attributes
    ----------
    x : ndarray
        Last iterate (the optimum if ``converged``).
    f : float
        Objective at ``x``.
    iterations : int
        Newton steps taken.
    converged : bool
        Gradient below tolerance, strictly inside the bounds, positive definite Hessian.
    reason : str
        Why it stopped: ``converged``, ``bound``, ``iterations``, ``non_finite``, ``start``
        or ``line_search``.
    """

    x: FloatArray
    f: float
    iterations: int
    converged: bool
    reason: str


@dataclass(frozen=True)
class NewtonObjective:
    """The objective of one unconstrained solver shape, as numpy matrices.

    Attributes
    ----------
    shape : SolverShape
    speed_form : ndarray, shape (n + 1, n + 1)
        :math:`D^T M D`: :math:`\\int |Z'|^2 d\\tau = \\sum_d P_d^T (D^T M D) P_d`.
    node_weights : ndarray, shape (Q,)
        Gauss weights of the turn integral.
    w_basis, dw_basis : ndarray, shape (Q, n + 1)
        W and W' at the Gauss nodes from the control points P.
    stacked_basis : ndarray, shape (2Q, n + 1)
        Both, stacked.
    """

    shape: SolverShape
    speed_form: FloatArray
    node_weights: FloatArray
    w_basis: FloatArray
    dw_basis: FloatArray
    stacked_basis: FloatArray

    def bind(self, params: FloatArray) -> BoundObjective:
        """The objective of one problem, from the solver's parameter vector."""
        return BoundObjective(self, np.asarray(params, dtype=float))


def newton_objective(shape: SolverShape) -> NewtonObjective:
    """Matrices of the unconstrained objective of ``shape`` (the same terms as the NLP)."""
    n = shape.degree
    deriv = bezier.derivative_matrix(n)
    speed_form = deriv.T @ bezier.gram_matrix(n - 1) @ deriv
    nodes, weights = quadrature.gauss_rule(
        shape.quadrature_intervals, GAUSS_ORDER, shape.quadrature_grading
    )
    w_basis, dw_basis = hodograph_bases(shape, np.asarray(nodes))
    return NewtonObjective(
        shape, speed_form, np.array(weights), w_basis, dw_basis, np.vstack([w_basis, dw_basis])
    )


class BoundObjective:
    """f, its gradient and Hessian for one problem (the parameters fixed).

    Parameters
    ----------
    model : NewtonObjective
    params : ndarray
        The solver's parameter vector (:class:`planner.nlp.ParameterLayout`).
    """

    def __init__(self, model: NewtonObjective, params: FloatArray) -> None:
        shape = model.shape
        size = shape.decision.size
        self.size = size
        layout = shape.parameters
        self.w_omega = float(layout.get(params, "w_omega"))
        self.w_time = float(layout.get(params, "w_time"))
        # P is affine in x: evaluate it at x = 0 and at each unit vector (columns).
        steps = np.hstack([np.zeros((size, 1)), np.eye(size)])
        pts = control_points(shape, steps, params)
        stacked = np.stack(np.broadcast_arrays(*pts))  # (n + 1, 2, size + 1)
        offset = stacked[:, :, 0]  # C, (n + 1, 2)
        linear = stacked[:, :, 1:] - offset[:, :, None]  # G, (n + 1, 2, size)
        self.offset, self.linear = offset, linear
        # S(x) = x^T A x + 2 b^T x + s0 with A = sum_d G_d^T K G_d, b = sum_d G_d^T K C_d
        # (as matrix products over the flattened (point, coordinate) rows: einsum is slow here).
        form = model.speed_form
        rows = offset.size
        linear_flat = linear.reshape(rows, size)
        k_linear = (form @ linear.reshape(offset.shape[0], -1)).reshape(rows, size)
        k_offset = form @ offset
        self.speed_a = linear_flat.T @ k_linear
        self.speed_b = k_linear.T @ offset.ravel()
        self.speed_0 = float(offset.ravel() @ k_offset.ravel())
        # u_q = (Wx, Wy, W'x, W'y)(tau_q) = u0_q + J_q x.
        nodes = model.node_weights.size
        basis = model.stacked_basis  # [W; W'] at the nodes from P, (2Q, n + 1)
        self.u0 = (basis @ offset).reshape(2, nodes, 2).transpose(1, 0, 2).reshape(nodes, 4)
        jac = np.ascontiguousarray(
            (basis @ linear.reshape(offset.shape[0], -1))
            .reshape(2, nodes, 2, size)
            .transpose(1, 0, 2, 3)
            .reshape(nodes, 4, size)
        )  # (Q, 4, size)
        self.jac = jac
        self.jac_flat = jac.reshape(4 * nodes, size)
        self.u0_flat = self.u0.ravel()
        self.weights = model.node_weights
        self.turn_weights = self.w_omega * self.weights  # w_omega w_q
        self.twice_speed_a = 2.0 * self.speed_a

    def value(self, x: FloatArray) -> float:
        """f(x); inf where it is not defined (T_f <= 0 or W = 0 at a node)."""
        final_time = x[0]
        if not final_time > 0.0:
            return np.inf
        # The same expressions as derivatives(), so that both give the same f to the last
        # digit (the line searches compare one with the other).
        speed = x @ (self.speed_a @ x + 2.0 * self.speed_b) + self.speed_0
        wx, wy, dwx, dwy = (self.u0_flat + self.jac_flat @ x).reshape(-1, 4).T
        norm2 = wx * wx + wy * wy
        if not norm2.min() > 0.0:  # a node where the curve stops: no heading, no turn rate
            return np.inf
        ratio = (wx * dwy - wy * dwx) * (1.0 / norm2)
        turn = float(self.turn_weights @ (ratio * ratio))
        value = (speed + turn) * (1.0 / final_time) + self.w_time * final_time
        return float(value) if math.isfinite(value) else np.inf

    def derivatives(self, x: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        """f(x), its gradient and its Hessian (exact)."""
        final_time = x[0]
        speed_ax = self.speed_a @ x
        speed = x @ (speed_ax + 2.0 * self.speed_b) + self.speed_0
        u = (self.u0_flat + self.jac_flat @ x).reshape(-1, 4)
        turn, node_grad, node_hess = turn_node_terms(u, self.turn_weights)
        # F = S + w_omega Theta; f = F / T + w_T T with T = x[0]:
        # grad f = grad F / T + (w_T - F / T^2) e0,
        # hess f = hess F / T - (grad F e0^T + e0 grad F^T) / T^2 + 2 F / T^3 e0 e0^T.
        big_f = speed + turn
        grad_f = 2.0 * (speed_ax + self.speed_b) + node_grad.ravel() @ self.jac_flat
        hess_f = self.twice_speed_a + self.jac_flat.T @ (node_hess @ self.jac).reshape(
            -1, self.size
        )
        inv_t = 1.0 / final_time
        value = big_f * inv_t + self.w_time * final_time
        grad = grad_f * inv_t
        grad[0] += self.w_time - big_f * inv_t * inv_t
        hess = hess_f * inv_t
        corner = grad_f * (inv_t * inv_t)
        hess[0, :] -= corner
        hess[:, 0] -= corner
        hess[0, 0] += 2.0 * big_f * inv_t**3
        return float(value), grad, hess


def turn_node_terms(
    u: FloatArray, turn_weights: FloatArray
) -> tuple[float, FloatArray, FloatArray]:
    """The turn term :math:`\\sum_q w_q g(u_q)`, :math:`g = c^2 / N^2`, and its derivatives
    in each node's u.

    Parameters
    ----------
    u : ndarray, shape (Q, 4)
        (Wx, Wy, W'x, W'y) at each Gauss node, m.
    turn_weights : ndarray, shape (Q,)
        :math:`w_\\omega w_q`: the nodes' weights times the turn weight.

    Returns
    -------
    turn : float
    node_grad : ndarray, shape (Q, 4)
        :math:`w_q \\nabla g(u_q)`.
    node_hess : ndarray, shape (Q, 4, 4)
        :math:`w_q \\nabla^2 g(u_q)`.
    """
    wx, wy, dwx, dwy = u.T
    # Per node g = c^2 / N^2 with c = u0 u3 - u1 u2, N = u0^2 + u1^2, and with
    # dc = (u3, -u2, -u1, u0), dN = (2 u0, 2 u1, 0, 0):
    #   dg = a dc + b dN, a = 2c/N^2, b = -2c^2/N^3,
    #   d2g = [dc dN] M [dc dN]^T + a d2c + b d2N,
    #   M = [[2/N^2, -4c/N^3], [-4c/N^3, 6c^2/N^4]].
    cross = wx * dwy - wy * dwx
    inv = 1.0 / (wx * wx + wy * wy)
    ratio = cross * inv  # c / N
    nodes = ratio.size
    twice = 2.0 * turn_weights
    coef = np.empty((nodes, 2))  # (w a, w b) per node
    coef[:, 0] = twice * ratio * inv
    coef[:, 1] = -coef[:, 0] * ratio
    wa, wb = coef.T
    turn = float(turn_weights @ (ratio * ratio))
    du = np.empty((nodes, 2, 4))  # dc and dN per node
    np.multiply(u[:, ::-1], _DC_SIGNS, out=du[:, 0])
    np.multiply(u, _DN_SCALE, out=du[:, 1])
    m = np.empty((nodes, 2, 2))
    m[:, 0, 0] = twice * inv * inv
    m[:, 0, 1] = m[:, 1, 0] = -2.0 * wa * inv
    m[:, 1, 1] = -3.0 * wb * inv
    node_hess = np.swapaxes(du, 1, 2) @ (m @ du) + (coef @ _D2C_D2N).reshape(nodes, 4, 4)
    node_grad = np.einsum("qk,qkd->qd", coef, du)
    return turn, node_grad, node_hess


#: dc = u[::-1] * _DC_SIGNS and dN = u * _DN_SCALE for u = (Wx, Wy, W'x, W'y).
_DC_SIGNS = np.array([1.0, -1.0, -1.0, 1.0])
_DN_SCALE = np.array([2.0, 2.0, 0.0, 0.0])
#: The constant Hessians of c = u0 u3 - u1 u2 and N = u0^2 + u1^2, flattened as two rows:
#: (a, b) @ _D2C_D2N is a d2c + b d2N.
_D2C_D2N = np.array(
    [
        [[0.0, 0, 0, 1], [0, 0, -1, 0], [0, -1, 0, 0], [1, 0, 0, 0]],
        np.diag([2.0, 2.0, 0.0, 0.0]),
    ]
).reshape(2, 16)


def solve(
    nlp: Nlp,
    x0: FloatArray,
    warm: Multipliers | None = None,
    *,
    max_iterations: int = MAX_ITERATIONS,
) -> SolveResult:
    """Damped Newton (:func:`minimise`) on an NLP without constraint rows, from ``x0``.

    ``warm`` is accepted for the common solver contract and unused: Newton has no
    multipliers to start from. On convergence the status is
    :data:`planner.result.NEWTON_CONVERGED` and every multiplier is zero (the optimum is
    strictly inside the bounds); otherwise the status is the reason Newton stopped.
    """
    del warm
    outcome = minimise(nlp.objective, x0, nlp.lbx, nlp.ubx, max_iterations)
    multipliers = Multipliers(np.zeros_like(outcome.x), np.zeros(nlp.constraint_count))
    status = NEWTON_CONVERGED if outcome.converged else outcome.reason
    return SolveResult(
        outcome.x, outcome.f, multipliers, outcome.iterations, status, outcome.converged
    )


def minimise(
    objective: BoundObjective,
    x0: FloatArray,
    lbx: FloatArray,
    ubx: FloatArray,
    max_iterations: int = MAX_ITERATIONS,
) -> NewtonResult:
    """Damped Newton from ``x0``, kept strictly inside ``lbx <= x <= ubx``.

    Variables with equal bounds stay fixed. A step is the Newton direction of the Hessian,
    shifted by :math:`\\lambda I` (Levenberg) until its Cholesky factor exists; it is cut to
    99% of the way to the nearest bound, then halved until Armijo's condition
    :math:`f(x + \\alpha d) \\le f(x) + 10^{-4} \\alpha \\nabla f^T d` holds.

    Parameters
    ----------
    objective : BoundObjective
    x0, lbx, ubx : ndarray, shape (size,)
        Start and bounds (T_f in s, mu in m; infinite where unbounded).
    max_iterations : int
        Newton steps allowed. Few on purpose: a problem that needs many is one where
        Newton and Ipopt may end in different local minima, and it is left to Ipopt.
    """
    x = np.array(x0, dtype=float)
    free = lbx < ubx
    all_free = bool(np.all(free))
    index = np.flatnonzero(free)
    bounded = [int(i) for i in index if np.isfinite(lbx[i]) or np.isfinite(ubx[i])]
    if not (np.all(x[free] > lbx[free]) and np.all(x[free] < ubx[free])):
        return NewtonResult(x, np.inf, 0, False, "start")
    if not np.all(np.isfinite(x)):
        return NewtonResult(x, np.inf, 0, False, "non_finite")
    bound_hits = 0
    for iteration in range(max_iterations + 1):
        value, grad, hess = objective.derivatives(x)
        g, h = (grad, hess) if all_free else (grad[index], hess[np.ix_(index, index)])
        if not (np.isfinite(value) and np.all(np.isfinite(h)) and np.all(np.isfinite(g))):
            return NewtonResult(x, np.inf, iteration, False, "non_finite")
        shifted, shift = _positive_definite(h)
        if np.max(np.abs(g), initial=0.0) <= GRADIENT_TOLERANCE * max(1.0, abs(value)):
            # A strict local minimum only if the Hessian is positive definite as it is.
            return NewtonResult(x, value, iteration, shift == 0.0, "converged")
        if iteration == max_iterations or shifted is None:
            break
        step = np.zeros_like(x)
        step[index] = solve_positive_definite(shifted, -g)
        alpha = _fraction_to_boundary(x, step, lbx, ubx, bounded)
        if alpha < 1.0:
            bound_hits += 1
            if bound_hits > MAX_BOUND_HITS:
                return NewtonResult(x, value, iteration, False, "bound")
        slope = float(g @ step[index])
        trial = _armijo(objective, x, step, alpha, value, slope)
        if trial is None:
            return NewtonResult(x, value, iteration, False, "line_search")
        x = trial
    return NewtonResult(x, value, max_iterations, False, "iterations")


def _fraction_to_boundary(
    x: FloatArray, step: FloatArray, lbx: FloatArray, ubx: FloatArray, bounded: list[int]
) -> float:
    """The longest step fraction, up to 1, that keeps 1% of the distance to any bound."""
    alpha = 1.0
    for i in bounded:
        if step[i] < 0.0 and x[i] + step[i] <= lbx[i]:
            alpha = min(alpha, 0.99 * (lbx[i] - x[i]) / step[i])
        elif step[i] > 0.0 and x[i] + step[i] >= ubx[i]:
            alpha = min(alpha, 0.99 * (ubx[i] - x[i]) / step[i])
    return alpha


def _armijo(
    objective: BoundObjective,
    x: FloatArray,
    step: FloatArray,
    alpha: float,
    value: float,
    slope: float,
) -> FloatArray | None:
    """``x + alpha step`` with alpha halved (40 times at most) until Armijo's condition
    holds; None if it never does."""
    for _ in range(40):
        trial = x + alpha * step
        if objective.value(trial) <= value + ARMIJO * alpha * slope:
            return trial
        alpha *= 0.5
    return None


def _positive_definite(h: FloatArray) -> tuple[FloatArray | None, float]:
    """h + lambda I for the smallest lambda tried (0, then 1e-10 max|h_ii| times 4^k, 60 in
    all) that has a Cholesky factor, and lambda; None (and inf) if none does."""
    scale = max(1.0, float(np.max(np.abs(np.diag(h)), initial=0.0)))
    shift = positive_definite_shift(h, 1e-10 * scale, 4.0, 60)
    if shift is None:
        return None, math.inf
    return (h + shift * np.eye(h.shape[0]) if shift else h), shift


def solve_positive_definite(matrix: FloatArray, rhs: FloatArray) -> FloatArray:
    """``matrix^-1 rhs`` for a matrix that has a Cholesky factor (shape (n, n), rhs (n,)).

    LU first, as it is the faster; where its pivots call the matrix singular, which they can
    at condition numbers near 1e17 (eigenvalues from 1e-5 to 1e13, a barrier term's) while
    a Cholesky factor exists, through that factor: :math:`L y = b`, then :math:`L^T x = y`,
    whose condition is the square root of the matrix's.
    """
    try:
        return np.linalg.solve(matrix, rhs)
    except np.linalg.LinAlgError:
        lower = np.linalg.cholesky(matrix)
        # numpy has no triangular solve (scipy's is not a dependency): LU of each triangle.
        return np.linalg.solve(lower.T, np.linalg.solve(lower, rhs))


def positive_definite_shift(
    matrix: FloatArray, first: float, growth: float, attempts: int
) -> float | None:
    """The first of the shifts 0, first, first g, first g^2, ... (``attempts`` in all) at
    which ``matrix + shift I`` has a Cholesky factor; None if none has.

    The same as trying each in turn, but one symmetric eigenvalue solve skips the shifts
    that leave an eigenvalue clearly negative (below :math:`-10^{-8} \\max |m_{ij}|`, far
    beyond rounding), where no factor exists: each failed factorisation costs numpy an
    exception, and a step on a far-from-convex objective can need twenty of them.
    """
    if attempts < 1 or not np.isfinite(matrix).all():
        return None  # no shift helps (and numpy's Cholesky factor of NaN is NaN, not an error)
    try:
        np.linalg.cholesky(matrix)
        return 0.0
    except np.linalg.LinAlgError:
        pass
    try:
        least = float(np.linalg.eigvalsh(matrix)[0])
    except np.linalg.LinAlgError:  # LAPACK did not converge: try every shift instead
        least = 0.0
    hopeless = -least - 1e-8 * float(np.abs(matrix).max())
    eye = np.eye(matrix.shape[0])
    shift = first
    for _ in range(attempts - 1):
        if shift >= hopeless:
            try:
                np.linalg.cholesky(matrix + shift * eye)
                return shift
            except np.linalg.LinAlgError:
                pass
        shift *= growth
    return None
