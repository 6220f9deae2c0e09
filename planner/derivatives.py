"""The derivatives of a plan of pieces' NLP as numpy arrays, for the interior point.

Ipopt's CasADi interface compiles the NLP's objective f, its rows g, the gradient of f,
the Jacobian of g and the Hessian of the Lagrangian
:math:`\\nabla^2_{xx} (\\sigma_f f + \\lambda^T g)` as SX functions. The interior-point
fast path (:mod:`planner.interior`) solves plans of pieces (:mod:`planner.pieces`), which
have no numpy encoding of their own, with numpy for the parts that make up most of the
work: the discs' and the speed floors' rows and the pieces' efforts, hence f
(:math:`w_{time} \\sum_k T_k + \\sum_k E_k / T_k`), its gradient and most of the
Hessian; SX functions of the build's expressions give the other rows (limits, the
durations' ratios and sum). Ipopt keeps its own f and gradient and takes the
same numpy Hessian (:class:`HessianCallback`), so the build generates no SX Hessian of the
whole Lagrangian, which took half of it.

The functions are evaluated through CasADi's copy-free buffers, bound once to arrays
owned here; a call copies x in, triggers the function and scatters its nonzeros into
dense arrays. That costs microseconds, where an ordinary call of a CasADi function from
Python costs about 15 us in argument conversion alone.

**Discs, floors and efforts in numpy.** Most rows of a plan of pieces are disc
clearances, :math:`a (|M_j P(x) - o_j|^2 - R_j^2) + 1 - a` at each slot's sample j (M_j
its Bernstein row, P the pieces' control points, a the slot's 0/1 flag); the speed
floors :math:`|B_j P_k(x)|^2 - (w_{min} T_k)^2` (B_j the row of W, the hodograph with its
rest factor taken out: :math:`W_j = B_j P_k`) have the same form with :math:`M_j = B_j`,
:math:`o_j = 0`, and a term in T_k alone that adds :math:`-2 w_{min}^2 T_k e_k` to the
gradient and :math:`-2 w_{min}^2 \\lambda_j e_k e_k^T` to the Hessian
(:class:`_PieceSamples` holds both kinds). They and the efforts
:math:`E_k / T_k` are functions of P(x), whose first and second derivatives come from a
small CasADi function (the points are affine in x but for the duration terms at the
joins). By the chain rule, with :math:`d_j = M_j P(x) - o_j`,

.. math::
    \\nabla g_j = 2 a\\, d_j^T M_j P_x, \\quad
    \\sum_j \\lambda_j \\nabla^2 g_j = 2 \\sum_j \\lambda_j a\\, (M_j P_x)^T (M_j P_x)
    + \\nabla^2_{xx} \\Big( \\sum_m w_m \\cdot P_m(x) \\Big), \\quad
    w_m = 2 \\sum_j \\lambda_j a\\, M_{jm} d_j,

and each effort's Hessian is :math:`P_x^T \\nabla^2_P E_k\\, P_x` plus the same
curvature term with :math:`w_m = \\nabla_{P_m} E_k` (one curve's formulas,
:mod:`planner.newton`). Piece k's points depend on a few of x's entries only (its
duration and coefficients, its joins', and mu at a rest end: :class:`PieceColumns`), so
these products, and the interior point's :math:`J^T \\Sigma J`
(:meth:`PieceDerivatives.weighted_gram`), run piece by piece on those columns and are
scattered into x's. A test holds the whole to CasADi's own derivatives of the NLP.

An instance belongs to one compiled solver and, like it, serves one caller at a time
(:class:`planner.optimal.SolverCache` lends both together).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from planner import bezier, quadrature
from planner.newton import turn_node_terms
from planner.nlp import GAUSS_ORDER, SolverShape, floor_times, hodograph_bases, piece_alone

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


class PieceDerivatives:
    """f, g and their derivatives of a plan of pieces' NLP, as dense arrays: f, the disc
    and floor rows and the efforts in numpy, the rest from CasADi (module docstring).

    Parameters
    ----------
    size : int
        Length of the decision vector x.
    parameter_size : int
        Length of the parameter vector p.
    functions : dict of str to casadi.Function
        ``rest``: (x, p) -> the rows that are neither discs nor floors; ``rest_jacobian``:
        (x, p) -> those rows and their Jacobian; ``rest_hessian``: (x, p, lam) -> the upper
        triangle of :math:`\\nabla^2 (\\lambda^T g_{rest})`; ``points``: (x, p) -> the
        control points P, shape (K (n + 1), 2), and the Jacobian of vec(P) (column-major); and
        ``points_hessian``: (x, p, w) -> the upper triangle of
        :math:`\\nabla^2 \\sum_m w_m \\cdot P_m`.
    disc_rows : ndarray of bool, shape (constraint_count,)
        Which rows of g are disc rows, in slot order, ``disc_samples`` rows a slot.
    floor_rows : ndarray of bool, shape (constraint_count,)
        Which rows of g are the speed floors', piece by piece, at
        :func:`planner.nlp.floor_times`.
    shape : SolverShape
        The plan of pieces' shape (:class:`planner.nlp.PieceLayout`).
    """

    def __init__(
        self,
        size: int,
        parameter_size: int,
        functions: dict[str, Any],
        disc_rows: NDArray[np.bool_],
        floor_rows: NDArray[np.bool_],
        shape: SolverShape,
    ) -> None:
        self.size, self.constraint_count = size, disc_rows.size
        self._x, self._p = np.zeros(size), np.zeros(parameter_size)
        plain = [self._x, self._p]
        self._disc, self._floor = np.flatnonzero(disc_rows), np.flatnonzero(floor_rows)
        self._rest = np.flatnonzero(~disc_rows & ~floor_rows)
        #: Where each slot's disc rows lie in g, shape (K slots, disc_samples): the pieces'
        #: blocks differ in length (an end piece, with one join, has one floor row fewer),
        #: so only the build knows.
        self.slot_rows = self._disc.reshape(-1, shape.disc_samples)
        self._lam = np.zeros(self._rest.size)
        self._rest_g = _Evaluator(functions["rest"], plain)
        rest_jac = functions["rest_jacobian"]
        self._rest_jac = _Evaluator(rest_jac, plain)
        self._rest_jac_index = _dense_index(rest_jac.sparsity_out(1))
        rest_hess = functions["rest_hessian"]
        self._rest_hess = _Evaluator(rest_hess, [*plain, self._lam])
        self._hess_index = _dense_index(rest_hess.sparsity_out(0))
        self._hess_mirror = _dense_index(rest_hess.sparsity_out(0), transpose=True)
        points = functions["points"]
        self._points = _Evaluator(points, plain)
        self._points_shape = (points.size1_out(0), points.size2_out(0))
        self._columns = PieceColumns(points.sparsity_out(1), shape, size)
        self._floor_basis, self._floor_piece = _floor_bases(shape)
        if self._floor_piece.size != self._floor.size:
            raise ValueError("the build's floor rows are not the shape's floor times")
        self._duration_column = self._columns.own_duration()
        self._weights = np.zeros(self._points_shape[0] * self._points_shape[1])
        points_hess = functions["points_hessian"]
        self._points_hess = _Evaluator(points_hess, [*plain, self._weights])
        self._points_hess_index = _dense_index(points_hess.sparsity_out(0))
        self._points_hess_mirror = _dense_index(points_hess.sparsity_out(0), transpose=True)
        self._shape = shape
        self._efforts = _Efforts(shape)
        self._w_omega = self._w_time = self._w_min = 0.0
        #: :meth:`_Efforts.derivatives` at the point of ``_last``, once asked for.
        self._effort_terms: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        self._samples = self._piece_samples(None)
        #: x, P and dP/dx on the pieces' columns at the last point of :meth:`_control_points`.
        self._last: tuple[FloatArray, FloatArray, FloatArray] | None = None
        #: d(M_j P)/dx of the samples there (:meth:`_PieceSamples.point_jacobian`), once
        #: asked for.
        self._sample_jac_at: FloatArray | None = None
        #: The last :meth:`jacobian`'s x, its rest rows' Jacobian (rest, size), and its
        #: samples' rows on their pieces' columns (K, J_max, m), for :meth:`weighted_gram`.
        self._gram_parts: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._bound = False
        #: Ipopt's Hessian of the Lagrangian, kept here as long as the solver that calls it.
        self.hessian_callback: HessianCallback | None = None

    def bind(self, params: FloatArray) -> None:
        """Set the parameter vector p of the following evaluations (nothing to do where it
        is the one bound already: Ipopt's Hessian calls bind on every call)."""
        if self._bound and np.array_equal(self._p, params):
            return
        self._bound = True
        self._p[:] = params
        self._last = None
        shape = self._shape
        self._samples = self._piece_samples(params)
        self._gram_parts = self._effort_terms = None
        self._w_omega = float(shape.parameters.get(params, "w_omega"))
        self._w_time = float(shape.parameters.get(params, "w_time"))
        self._w_min = float(shape.parameters.get(params, "w_min")) if shape.speed_floor else 0.0

    def objective(self, x: FloatArray) -> float:
        """f(x) = w_time sum_k T_k + sum_k E_k / T_k (:class:`_Efforts`)."""
        self._x[:] = x
        durations = x[: self._shape.pieces]  # the T_k lead the decision vector
        efforts = self._efforts.values(self._control_points(), self._w_omega)
        return float(self._w_time * durations.sum() + (efforts / durations).sum())

    def gradient(self, x: FloatArray) -> tuple[float, FloatArray]:
        """f(x) and its gradient, shape (size,):

        .. math:: \\nabla f = \\sum_k \\frac{\\nabla E_k}{T_k}
                  + \\Big(w_{time} - \\frac{E_k}{T_k^2}\\Big) e_k.
        """
        self._x[:] = x
        self._control_points()
        durations = x[: self._shape.pieces]
        efforts, grads, _, _ = self._effort_derivatives()
        grad = self._columns.scatter_sum(grads / durations[:, None])
        grad[: durations.size] += self._w_time - efforts / durations**2
        return float(self._w_time * durations.sum() + (efforts / durations).sum()), grad

    def _control_points(self) -> FloatArray:
        """P at the bound x, shape (K (n + 1), 2); it and dP/dx are kept for the last x, as
        the interior point asks for the Jacobian and then the Hessian at the same point."""
        if self._last is not None and np.array_equal(self._last[0], self._x):
            return self._last[1]
        points, nonzeros = self._points()
        count, dims = self._points_shape
        jac = self._columns.local_jacobian(nonzeros)
        # vec(P) is column-major: all x coordinates, then all y.
        points = points.reshape(dims, count).T.copy()  # not a view of CasADi's buffer
        self._last = (self._x.copy(), points, jac)
        self._effort_terms = self._sample_jac_at = None
        return points

    def _effort_derivatives(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`_Efforts.derivatives` at the last point of :meth:`_control_points` (the
        gradient and the Hessian ask for them at the same point)."""
        if self._effort_terms is None:
            assert self._last is not None
            x, points = self._last[0], self._last[1]
            self._effort_terms = self._efforts.derivatives(
                points, self._point_jac(), x[: self._shape.pieces], self._w_omega
            )
        return self._effort_terms

    def _point_jac(self) -> FloatArray:
        """dP/dx at the last point of :meth:`_control_points` on each piece's columns,
        shape (K, n + 1, 2, m)."""
        assert self._last is not None
        return self._last[2]

    def _piece_samples(self, params: FloatArray | None) -> _PieceSamples:
        """The floors' samples and the active disc samples of ``params`` (none before a
        bind)."""
        shape, floors = self._shape, self._floor.size
        basis, piece, rows = self._floor_basis, self._floor_piece, self._floor
        centres, constants = np.zeros((floors, 2)), np.zeros(floors)
        if params is not None:
            slot_centres, radii, active, times = shape.parameters.slot_table(params)
            if slot_centres.shape[0] != shape.pieces * shape.slots:
                raise ValueError("the parameter layout's slots are not the pieces' slots")
            slots = np.flatnonzero(active)
            samples = times.shape[1]
            basis = np.vstack(
                [basis, *(bezier.basis_matrix(shape.degree, times[k]) for k in slots)]
            )
            piece = np.concatenate([piece, np.repeat(slots // shape.slots, samples)])
            rows = np.concatenate([rows, self.slot_rows[slots].ravel()])
            centres = np.vstack([centres, np.repeat(slot_centres[slots], samples, axis=0)])
            constants = np.concatenate([constants, np.repeat(radii[slots] ** 2, samples)])
        floor = np.arange(rows.size) < floors
        return _PieceSamples(
            basis,
            piece.astype(np.intp),
            rows.astype(np.intp),
            centres,
            constants,
            floor,
            shape.pieces,
        )

    def _sample_jac(self) -> FloatArray:
        """d(M_j P)/dx of the samples at the last point of :meth:`_control_points` on their
        pieces' columns, padded (K, J_max, 2, m); computed only where asked for (the rows
        alone, at a line search's trial points, need none)."""
        if self._sample_jac_at is None:
            self._sample_jac_at = self._samples.point_jacobian(self._point_jac())
        return self._sample_jac_at

    def _sample_values(self, points: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The samples' rows :math:`|d_j|^2 - R_j^2` (discs, :math:`d_j = M_j P - o_j`) and
        :math:`|W_j|^2 - (w_{min} T_k)^2` (floors, :math:`d_j = W_j`), shape (J,), and the
        d_j padded, (K, J_max, 2)."""
        s = self._samples
        offsets = s.offsets(points)
        flat = offsets.reshape(-1, 2)[s.slot]
        values = np.einsum("jd,jd->j", flat, flat) - s.constants
        values[s.floor] -= (self._w_min * x[s.piece[s.floor]]) ** 2
        return values, offsets

    def rows(self, x: FloatArray) -> FloatArray:
        """g(x), shape (constraint_count,)."""
        self._x[:] = x
        g = np.empty(self.constraint_count)
        g[self._rest] = self._rest_g()[0]
        g[self._disc] = 1.0  # an unused slot's row: a (...) + 1 - a with a = 0
        g[self._samples.rows] = self._sample_values(self._control_points(), x)[0]
        return g

    def jacobian(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """g(x) and dg/dx, shape (constraint_count, size), dense."""
        self._x[:] = x
        values, nonzeros = self._rest_jac()
        rest = np.zeros(self._rest.size * self.size)
        rest[self._rest_jac_index] = nonzeros
        rest = rest.reshape(self._rest.size, self.size)
        g = np.empty(self.constraint_count)
        # One dummy column past x takes the padding of the pieces' columns.
        jac = np.zeros((self.constraint_count, self.size + 1))
        g[self._rest], jac[self._rest, : self.size] = values, rest
        s = self._samples
        g[self._disc] = 1.0
        g[s.rows], offsets = self._sample_values(self._control_points(), x)
        # A row's gradient 2 d_j^T d(M_j P)/dx; a floor's less 2 w_min^2 T_k in T_k's column.
        local = 2.0 * np.einsum("kjd,kjdm->kjm", offsets, self._sample_jac())
        floor_pieces = s.piece[s.floor]
        local[floor_pieces, s.slot[s.floor] % s.width, self._duration_column[floor_pieces]] -= (
            2.0 * self._w_min**2 * x[floor_pieces]
        )
        jac[s.rows[:, None], self._columns.columns[s.piece]] = local.reshape(-1, local.shape[2])[
            s.slot
        ]
        self._gram_parts = (self._x.copy(), rest, local)
        return g, jac[:, : self.size]

    def weighted_gram(self, x: FloatArray, weights: FloatArray) -> FloatArray:
        """:math:`J^T \\mathrm{diag}(w) J` of g at x, shape (size, size), from each piece's
        disc and floor rows on its own columns and the other rows dense; ``weights`` has
        one entry per row of g. Cheap at the point of the last :meth:`jacobian`, whose
        parts it reuses."""
        if self._gram_parts is None or not np.array_equal(self._gram_parts[0], x):
            self.jacobian(x)
        assert self._gram_parts is not None
        _, rest, local = self._gram_parts
        gram = (rest.T * weights[self._rest]) @ rest
        s = self._samples
        row_weights = s.padded(weights[s.rows])
        blocks = np.matmul((local * row_weights[:, :, None]).transpose(0, 2, 1), local)
        return gram + self._columns.scatter_blocks(blocks)

    def lagrangian_hessian(
        self, x: FloatArray, lam_g: FloatArray, objective_factor: float = 1.0
    ) -> FloatArray:
        """:math:`\\nabla^2_{xx} (\\sigma f + \\lambda_g^T g)` at x, shape (size, size),
        dense and symmetric (CasADi's sign: ``lam_g`` as Ipopt's multipliers; sigma the
        ``objective_factor``, 0 in Ipopt's restoration phase)."""
        self._x[:] = x
        self._lam[:] = lam_g[self._rest]
        hess = _symmetric(self._rest_hess()[0], self._hess_index, self._hess_mirror, self.size)
        s = self._samples
        _, offsets = self._sample_values(self._control_points(), x)
        lam = lam_g[s.rows]
        padded = s.padded(lam)
        # Each piece's block on its own columns: the samples' Gauss-Newton terms
        # 2 sum_j lam_j (M_j P_x)^T (M_j P_x), then the efforts'.
        sample_jac = self._sample_jac()
        pieces, count, _, width = sample_jac.shape
        stacked = sample_jac.reshape(pieces, 2 * count, width)
        twice = 2.0 * np.repeat(padded, 2, axis=1)[:, :, None]
        blocks = np.matmul((stacked * twice).transpose(0, 2, 1), stacked)
        # A floor's -(w_min T_k)^2 curves in T_k alone.
        diagonal = np.arange(pieces)
        hess[diagonal, diagonal] -= (
            2.0 * self._w_min**2 * np.bincount(s.piece[s.floor], lam[s.floor], minlength=pieces)
        )
        # The points' own curvature, weighted by w_m = 2 sum_j lam_j M_jm d_j for the
        # samples and by dE_k/dP_m / T_k for the efforts.
        weights = 2.0 * np.matmul(s.basis.transpose(0, 2, 1), padded[:, :, None] * offsets)
        weights = weights.reshape(-1, 2)
        weights += self._effort_hessian(x, hess, blocks, objective_factor)
        hess += self._columns.scatter_blocks(blocks)
        self._weights[:] = weights.T.ravel()  # column-major, as vec(P)
        hess += _symmetric(
            self._points_hess()[0], self._points_hess_index, self._points_hess_mirror, self.size
        )
        return hess

    def _effort_hessian(
        self, x: FloatArray, hess: FloatArray, blocks: FloatArray, factor: float
    ) -> FloatArray:
        """Add the Hessian of :math:`\\sum_k E_k(P_k(x)) / T_k` but for the points' own
        curvature to ``hess`` (the terms in the durations) and to ``blocks`` (each piece's
        on its columns, shape (K, m, m)), and return that term's weights
        :math:`\\nabla_P E_k / T_k` (shape of P), all times ``factor``. With
        :math:`g_k = \\nabla_x E_k` and :math:`e_k` the unit vector of :math:`T_k`,

        .. math:: \\nabla^2 \\frac{E_k}{T_k} = \\frac{\\nabla^2 E_k}{T_k}
                  - \\frac{g_k e_k^T + e_k g_k^T}{T_k^2} + \\frac{2 E_k}{T_k^3} e_k e_k^T.
        """
        durations = x[: self._shape.pieces]  # the T_k lead the decision vector
        values, grads, effort_blocks, weights = self._effort_derivatives()
        pieces = durations.size
        scaled = factor * self._columns.scatter_rows(grads) / durations[:, None] ** 2
        hess[:pieces, :] -= scaled
        hess[:, :pieces] -= scaled.T
        hess[np.arange(pieces), np.arange(pieces)] += factor * 2.0 * values / durations**3
        blocks += factor * effort_blocks
        return factor * weights


def _symmetric(
    nonzeros: FloatArray, index: NDArray[np.intp], mirror: NDArray[np.intp], size: int
) -> FloatArray:
    """A dense symmetric matrix from the nonzeros of its upper triangle."""
    out = np.zeros(size * size)
    out[mirror] = nonzeros  # the lower triangle, diagonal included
    out[index] = nonzeros
    return out.reshape(size, size)


class PieceColumns:
    """The variables each piece's control points depend on (its duration and
    coefficients, its joins', and mu at a rest end): a few of x's, so that the products of
    the Hessian and the Jacobian run on each piece's columns and are scattered into x's.

    Attributes
    ----------
    columns : ndarray of int, shape (K, m)
        Piece k's columns of x, padded with ``size`` (a dummy column past x).
    width : int
        m, the most columns of a piece.
    """

    def __init__(self, sparsity: Any, shape: SolverShape, size: int) -> None:
        count = shape.pieces * (shape.degree + 1)
        rows, cols = (np.asarray(i, dtype=np.intp) for i in sparsity.get_triplet())
        # Row r of vec(P) (column-major): point r % count, coordinate r // count.
        point, dim = rows % count, rows // count
        piece = point // (shape.degree + 1)
        own = [np.unique(cols[piece == k]) for k in range(shape.pieces)]
        self.width = max(len(c) for c in own)
        self.columns = np.full((shape.pieces, self.width), size, dtype=np.intp)
        position = np.zeros(rows.size, dtype=np.intp)
        for k, c in enumerate(own):
            self.columns[k, : c.size] = c
            position[piece == k] = np.searchsorted(c, cols[piece == k])
        self._size = size
        self._pieces, self._points = shape.pieces, shape.degree + 1
        self._nonzero_index = (point * 2 + dim) * self.width + position
        stride = size + 1
        self._block_index = (self.columns[:, :, None] * stride + self.columns[:, None, :]).ravel()

    def local_jacobian(self, nonzeros: FloatArray) -> FloatArray:
        """dP/dx from the points Jacobian's nonzeros, on each piece's columns: shape
        (K, n + 1, 2, m)."""
        local = np.zeros(self._pieces * self._points * 2 * self.width)
        local[self._nonzero_index] = nonzeros
        return local.reshape(self._pieces, self._points, 2, self.width)

    def scatter_blocks(self, blocks: FloatArray) -> FloatArray:
        """The sum of each piece's (m, m) block of ``blocks`` (K, m, m) placed on its
        columns: shape (size, size)."""
        stride = self._size + 1
        summed = np.bincount(self._block_index, blocks.ravel(), minlength=stride * stride)
        return summed.reshape(stride, stride)[: self._size, : self._size]

    def own_duration(self) -> NDArray[np.intp]:
        """Where each piece's own duration T_k (x's entry k) sits among its columns, (K,)."""
        position = np.array(
            [min(np.searchsorted(c, k), c.size - 1) for k, c in enumerate(self.columns)]
        )
        if not np.array_equal(
            self.columns[np.arange(self._pieces), position], np.arange(self._pieces)
        ):
            raise ValueError("a piece's control points do not depend on its duration")
        return position

    def scatter_sum(self, local: FloatArray) -> FloatArray:
        """The sum of each piece's row of ``local`` (K, m) on its columns: shape (size,)."""
        summed = np.bincount(self.columns.ravel(), local.ravel(), minlength=self._size + 1)
        return summed[: self._size]

    def scatter_rows(self, local: FloatArray) -> FloatArray:
        """Each piece's row of ``local`` (K, m) on its columns: shape (K, size)."""
        out = np.zeros((self._pieces, self._size + 1))
        out[np.arange(self._pieces)[:, None], self.columns] = local
        return out[:, : self._size]


class _PieceSamples:
    """The rows :math:`|M_j P_k - o_j|^2 - c_j` at samples j of the pieces: the active discs'
    (:math:`c_j = R_j^2`) and the speed floors' (:math:`o_j = 0`, W's rows for M_j, and a
    term :math:`-(w_{min} T_k)^2` of their own), laid out piece by piece in a padded
    (K, J_max) array so that each product runs on every piece at once.

    Attributes
    ----------
    rows, piece : ndarray of int, shape (J,)
        Each sample's row of g, and its piece.
    floor : ndarray of bool, shape (J,)
        Which samples are floors'.
    centres : ndarray, shape (J, 2)
        :math:`o_j`, m.
    constants : ndarray, shape (J,)
        :math:`c_j` but for the floors' duration term, m^2.
    basis : ndarray, shape (K, J_max, n + 1)
        :math:`M_j` on the piece's own control points; zero rows pad.
    slot : ndarray of int, shape (J,)
        Each sample's place in the padded (K J_max) layout.
    """

    def __init__(
        self,
        basis: FloatArray,
        piece: NDArray[np.intp],
        rows: NDArray[np.intp],
        centres: FloatArray,
        constants: FloatArray,
        floor: NDArray[np.bool_],
        pieces: int,
    ) -> None:
        order = np.argsort(piece, kind="stable")
        self.piece, self.rows, self.floor = piece[order], rows[order], floor[order]
        self.centres, self.constants = centres[order], constants[order]
        counts = np.bincount(self.piece, minlength=pieces)
        width = max(int(counts.max(initial=0)), 1)
        starts = np.cumsum(counts) - counts
        self.slot = self.piece * width + np.arange(self.piece.size) - starts[self.piece]
        self.pieces, self.width = pieces, width
        points = basis.shape[1]
        padded = np.zeros((pieces * width, points))
        padded[self.slot] = basis[order]
        self.basis = padded.reshape(pieces, width, points)
        self._centres = self.padded(self.centres)

    def padded(self, values: FloatArray) -> FloatArray:
        """Per-sample ``values`` (J, ...) in the padded layout (K, J_max, ...), zeros
        elsewhere."""
        out = np.zeros((self.pieces * self.width, *values.shape[1:]))
        out[self.slot] = values
        return out.reshape(self.pieces, self.width, *values.shape[1:])

    def offsets(self, points: FloatArray) -> FloatArray:
        """:math:`d_j = M_j P - o_j`, padded (K, J_max, 2) (zero at the padding), from P
        (K (n + 1), 2)."""
        by_piece = points.reshape(self.pieces, -1, 2)
        return np.matmul(self.basis, by_piece) - self._centres

    def point_jacobian(self, point_jac: FloatArray) -> FloatArray:
        """:math:`d(M_j P)/dx` on the samples' pieces' columns, padded (K, J_max, 2, m),
        from dP/dx on the pieces' columns (K, n + 1, 2, m)."""
        pieces, points, _, width = point_jac.shape
        by_point = point_jac.reshape(pieces, points, 2 * width)
        return np.matmul(self.basis, by_point).reshape(pieces, self.width, 2, width)


def _floor_bases(shape: SolverShape) -> tuple[FloatArray, NDArray[np.intp]]:
    """W's rows on each piece's own control points at its floor times
    (:func:`planner.nlp.floor_times`; W the hodograph with the rest factor taken out), shape
    (F, n + 1), and their pieces (F,); none without a speed floor."""
    if not shape.speed_floor:
        return np.zeros((0, shape.degree + 1)), np.zeros(0, dtype=np.intp)
    bases, piece = [], []
    for k in range(shape.pieces):
        w_basis, _ = hodograph_bases(piece_alone(shape, k), floor_times(shape, k))
        bases.append(w_basis)
        piece.append(np.full(w_basis.shape[0], k, dtype=np.intp))
    return np.vstack(bases), np.concatenate(piece)


class _Efforts:
    """The pieces' efforts :math:`E_k = \\int |Z_k'|^2 d\\tau + w_\\omega \\int
    \\Omega_k^2 d\\tau` as the build poses them (:func:`planner.optimal._effort`): an exact
    quadratic form and the graded Gauss rule, each piece with its own rest ends
    (:mod:`planner.newton`'s terms), the pieces' W and W' bases stacked."""

    def __init__(self, shape: SolverShape) -> None:
        n, pieces = shape.degree, shape.pieces
        deriv = bezier.derivative_matrix(n)
        self.speed_form = deriv.T @ bezier.gram_matrix(n - 1) @ deriv
        nodes, weights = quadrature.gauss_rule(
            shape.quadrature_intervals, GAUSS_ORDER, shape.quadrature_grading
        )
        tau = np.asarray(nodes)
        self.nodes, self.pieces, self.count = tau.size, pieces, n + 1
        self.weights = np.tile(np.asarray(weights), pieces)
        # Piece k's rows: W then W' at its nodes, from its own control points, with its
        # own rest ends.
        self.bases = np.stack(
            [np.vstack(hodograph_bases(piece_alone(shape, k), tau)) for k in range(pieces)]
        )  # (K, 2 nodes, n + 1)

    def values(self, points: FloatArray, w_omega: float) -> FloatArray:
        """Each E_k, shape (K,), from P (K (n + 1), 2); to the last digit the values of
        :meth:`derivatives` (the line search compares the two)."""
        by_piece = points.reshape(self.pieces, self.count, 2)
        speed, _ = self._speed(by_piece)
        return speed + self._turn(self._nodes(by_piece), w_omega * self.weights)

    def _speed(self, by_piece: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:math:`\\int |Z_k'|^2 d\\tau = P_k^T K P_k` of each piece, and K P_k."""
        k_points = np.matmul(self.speed_form, by_piece)  # (K, n + 1, 2)
        return np.einsum("kmd,kmd->k", by_piece, k_points), k_points

    def _nodes(self, by_piece: FloatArray) -> FloatArray:
        """(Wx, Wy, W'x, W'y) at each piece's nodes, shape (K nodes, 4)."""
        u = np.matmul(self.bases, by_piece).reshape(self.pieces, 2, self.nodes, 2)
        return u.transpose(0, 2, 1, 3).reshape(self.pieces * self.nodes, 4)

    def _turn(self, u: FloatArray, turn_weights: FloatArray) -> FloatArray:
        """:math:`w_\\omega \\int \\Omega_k^2 d\\tau` of each piece, with
        :math:`\\Omega = (W \\times W') / |W|^2` at the nodes."""
        ratio = (u[:, 0] * u[:, 3] - u[:, 1] * u[:, 2]) / (u[:, 0] ** 2 + u[:, 1] ** 2)
        return (turn_weights * ratio * ratio).reshape(self.pieces, self.nodes).sum(axis=1)

    def derivatives(
        self, points: FloatArray, point_jac: FloatArray, durations: FloatArray, w_omega: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Each E_k, shape (K,); their gradients on each piece's columns, shape (K, m); the
        Hessian of :math:`E_k / T_k` on them but for P's own curvature and for the terms in
        :math:`\\nabla T_k`, shape (K, m, m); and the weights :math:`\\nabla_P E_k / T_k` of
        P's curvature (shape of P), from P (K (n + 1), 2), dP/dx on the pieces' columns
        (K, n + 1, 2, m) and the T_k (s)."""
        pieces, nodes, count = self.pieces, self.nodes, self.count
        width = point_jac.shape[3]
        inverse = 1.0 / durations
        by_piece = points.reshape(pieces, count, 2)
        speed, k_points = self._speed(by_piece)
        u = self._nodes(by_piece)
        turn_weights = w_omega * self.weights
        _, node_grad, node_hess = turn_node_terms(u, turn_weights)
        turn = self._turn(u, turn_weights)
        by_point = point_jac.reshape(pieces, count, 2 * width)
        du = np.matmul(self.bases, by_point).reshape(pieces, 2, nodes, 2, width)
        du = np.ascontiguousarray(du.transpose(0, 2, 1, 3, 4)).reshape(pieces, nodes * 4, width)
        k_jac = np.matmul(self.speed_form, by_point).reshape(pieces, 2 * count, width)
        grad = 2.0 * np.einsum("kmd,kmdw->kw", k_points, point_jac) + np.einsum(
            "kq,kqw->kw", node_grad.reshape(pieces, nodes * 4), du
        )
        stacked_jac = point_jac.reshape(pieces, 2 * count, width)
        hess = 2.0 * np.matmul(stacked_jac.transpose(0, 2, 1), k_jac) * inverse[:, None, None]
        scaled_hess = node_hess * np.repeat(inverse, nodes)[:, None, None]
        curved = np.matmul(scaled_hess, du.reshape(pieces * nodes, 4, width))
        hess += np.matmul(du.transpose(0, 2, 1), curved.reshape(pieces, nodes * 4, width))
        # dE/dP: 2 K P for the speed, and the nodes' gradients through [W; W'] = basis P.
        node_points = node_grad.reshape(pieces, nodes, 2, 2).transpose(0, 2, 1, 3)
        node_points = node_points.reshape(pieces, 2 * nodes, 2)
        grad_points = 2.0 * k_points + np.matmul(self.bases.transpose(0, 2, 1), node_points)
        weights = grad_points.reshape(-1, 2) * np.repeat(inverse, count)[:, None]
        return speed + turn, grad, hess, weights


class HessianCallback(ca.Callback):
    """:meth:`PieceDerivatives.lagrangian_hessian` as the CasADi function Ipopt calls for
    the Hessian of the Lagrangian (``nlpsol``'s ``hess_lag``: x, p, sigma, lam_g -> its
    upper triangle), so that Ipopt's iterations on pieces use the numpy Hessian too and the
    build does not generate the whole SX Hessian. The owner keeps it alive as long as the
    solver."""

    def __init__(self, derivatives: PieceDerivatives, parameter_size: int) -> None:
        ca.Callback.__init__(self)
        self._derivatives = derivatives
        self._sizes = (derivatives.size, parameter_size, 1, derivatives.constraint_count)
        # Sparsity.upper's nonzeros are column-major: column j holds rows 0..j.
        columns, rows = np.tril_indices(derivatives.size)
        self._nonzeros = (rows, columns)
        self._sparsity = ca.Sparsity.upper(derivatives.size)
        self.construct("pieces_hess_lag", {})

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ("x", "p", "lam_f", "lam_g")[i]

    def get_name_out(self, i: int) -> str:
        return "triu_hess_gamma_x_x"

    def get_sparsity_in(self, i: int) -> Any:
        return ca.Sparsity.dense(self._sizes[i], 1)

    def get_sparsity_out(self, i: int) -> Any:
        return self._sparsity

    def eval(self, arg: list[Any]) -> list[Any]:
        x, p, sigma, lam_g = (np.asarray(a, dtype=float).ravel() for a in arg)
        self._derivatives.bind(p)  # the interior point may have bound others since
        hess = self._derivatives.lagrangian_hessian(x, lam_g, float(sigma[0]))
        return [ca.DM(self._sparsity, hess[self._nonzeros])]
