"""The CasADi build's own derivatives of an NLP, evaluated into numpy arrays.

Ipopt's CasADi interface compiles the NLP's objective f, its rows g, the gradient of f,
the Jacobian of g and the Hessian of the Lagrangian
:math:`\\nabla^2_{xx} (\\sigma_f f + \\lambda^T g)` as SX functions. The interior-point
fast path (:mod:`planner.interior`) uses the same functions where the NLP has no numpy
encoding of its own (plans of pieces, :mod:`planner.pieces`): then both solvers see the same
derivatives to the last digit, and a second encoding has nothing to drift from.

The functions are evaluated through CasADi's copy-free buffers, bound once to arrays
owned here; a call copies x in, triggers the function and scatters its nonzeros into
dense arrays. That costs microseconds, where an ordinary call of a CasADi function from
Python costs about 15 us in argument conversion alone.

An instance belongs to one compiled solver and, like it, serves one caller at a time
(:class:`planner.optimal.SolverCache` lends both together).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class _Evaluator:
    """One CasADi function, its inputs and outputs bound to arrays of this object."""

    def __init__(self, function: Any, inputs: list[FloatArray]) -> None:
        self._buffer, self._trigger = function.buffer()
        self._inputs = inputs  # kept alive: the buffer points into them
        for index, array in enumerate(inputs):
            self._buffer.set_arg(index, memoryview(array))
        self.outputs = [np.zeros(function.sparsity_out(i).nnz()) for i in range(function.n_out())]
        for index, array in enumerate(self.outputs):
            self._buffer.set_res(index, memoryview(array))

    def __call__(self) -> list[FloatArray]:
        self._trigger()
        return self.outputs


def _dense_index(sparsity: Any, transpose: bool = False) -> NDArray[np.intp]:
    """Where each nonzero of ``sparsity`` sits in the row-major flattening of its matrix
    (of its transpose with ``transpose``)."""
    rows, columns = (np.asarray(i, dtype=np.intp) for i in sparsity.get_triplet())
    if transpose:
        rows, columns = columns, rows
    return rows * sparsity.size2() + columns


class NlpDerivatives:
    """f, g and their derivatives of one compiled Ipopt solver, as numpy arrays.

    Parameters
    ----------
    solver : casadi.Function
        The ``nlpsol`` of the NLP.
    size : int
        Length of the decision vector x.
    parameter_size : int
        Length of the parameter vector p.
    constraint_count : int
        Rows of g.
    """

    def __init__(self, solver: Any, size: int, parameter_size: int, constraint_count: int) -> None:
        self.size, self.constraint_count = size, constraint_count
        self._x, self._p = np.zeros(size), np.zeros(parameter_size)
        self._sigma, self._lam = np.ones(1), np.zeros(constraint_count)
        plain = [self._x, self._p]
        self._f = _Evaluator(solver.get_function("nlp_f"), plain)
        self._g = _Evaluator(solver.get_function("nlp_g"), plain)
        self._grad = _Evaluator(solver.get_function("nlp_grad_f"), plain)
        jac = solver.get_function("nlp_jac_g")
        self._jac = _Evaluator(jac, plain)
        self._jac_index = _dense_index(jac.sparsity_out(1))
        hess = solver.get_function("nlp_hess_l")
        self._hess = _Evaluator(hess, [*plain, self._sigma, self._lam])
        self._hess_index = _dense_index(hess.sparsity_out(0))  # the upper triangle
        self._hess_mirror = _dense_index(hess.sparsity_out(0), transpose=True)

    def bind(self, params: FloatArray) -> None:
        """Set the parameter vector p of the following evaluations."""
        self._p[:] = params

    def objective(self, x: FloatArray) -> float:
        """f(x)."""
        self._x[:] = x
        return float(self._f()[0][0])

    def gradient(self, x: FloatArray) -> tuple[float, FloatArray]:
        """f(x) and its gradient, shape (size,)."""
        self._x[:] = x
        value, grad = self._grad()
        return float(value[0]), grad.copy()

    def rows(self, x: FloatArray) -> FloatArray:
        """g(x), shape (constraint_count,)."""
        self._x[:] = x
        return self._g()[0].copy()

    def jacobian(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """g(x) and dg/dx, shape (constraint_count, size), dense."""
        self._x[:] = x
        values, nonzeros = self._jac()
        jac = np.zeros(self.constraint_count * self.size)
        jac[self._jac_index] = nonzeros
        return values.copy(), jac.reshape(self.constraint_count, self.size)

    def lagrangian_hessian(self, x: FloatArray, lam_g: FloatArray) -> FloatArray:
        """:math:`\\nabla^2_{xx} (f + \\lambda_g^T g)` at x, shape (size, size), dense and
        symmetric (CasADi's sign: ``lam_g`` as Ipopt's multipliers)."""
        self._x[:] = x
        self._lam[:] = lam_g
        (nonzeros,) = self._hess()
        hess = np.zeros(self.size * self.size)
        hess[self._hess_mirror] = nonzeros  # the lower triangle, diagonal included
        hess[self._hess_index] = nonzeros
        return hess.reshape(self.size, self.size)
