"""The limit rows of the one-curve NLP in numpy, for the interior-point fast path.

The CasADi build (:func:`planner.optimal._limit_rows`) imposes each limit at the instants
:math:`\\tau_m \\in \\{0, \\tau_1, \\dots, \\tau_N, 1\\}` (:func:`planner.nlp.sample_times`
and both ends), multiplied out by T or :math:`T^2`. With :math:`Z' = s W` (rest ends without
0/0, :mod:`planner.optimal`) the rows are, at each instant,

.. math::
    (v_{max} T)^2 - s^2 |W|^2, \\quad
    \\omega_{max} T \\mp \\Omega, \\quad
    a_{max} T^2 \\mp (s' |W| + s\\, W \\cdot W' / |W|), \\quad
    w_{max} T \\mp (s |W| \\pm b\\, \\Omega),

all :math:`\\ge 0`, with :math:`\\Omega = (W \\times W') / |W|^2` and b half the track
width. Each row is a sum of a term in T and terms in :math:`u_m = (W, W')(\\tau_m)`, and
:math:`u_m = u_{0,m} + B_m x` is affine in x (the control points are). So a row's
derivatives are those of four features of u, the same for every limit,

.. math::
    |W|^2, \\quad |W|, \\quad \\Omega, \\quad W \\cdot W' / |W|,

combined with constant coefficients (:attr:`LimitRows.coefficients`), then chained through
:math:`B_m`: the Jacobian is :math:`\\partial_u c\\, B_m` plus the T column, and the Hessian
:math:`B_m^T \\nabla_u^2 c\\, B_m` plus the T-T entry (no row mixes T and u nonlinearly).
The rows are ordered as in the CasADi build, block by block (one block per kind of row,
one row per instant in each).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner import bezier
from planner.nlp import SolverShape, hodograph_matrix, sample_times

FloatArray = NDArray[np.float64]

#: The features of u = (Wx, Wy, W'x, W'y) that the rows combine, in this order.
FEATURES = ("norm2", "norm", "rate", "along")
_NORM2, _NORM, _RATE, _ALONG = range(len(FEATURES))
_ALL = (_NORM2, _NORM, _RATE, _ALONG)


@dataclass(frozen=True)
class LimitRows:
    """The limit rows of one problem (its parameters fixed), as maps of x.

    Attributes
    ----------
    offset : ndarray, shape (M, 4)
        :math:`u_m` at x = 0: W and W' (m, from the control points) at each instant.
    linear : ndarray, shape (M, 4, size)
        :math:`B_m`: :math:`u_m = u_{0,m} + B_m x`.
    features : tuple of int
        The F features (indices into :data:`FEATURES`) the rows use.
    coefficients : ndarray, shape (K, F, M)
        Row block k at instant m is ``time_coefficient[k] T^time_power[k]`` plus
        ``coefficients[k, f, m]`` times feature ``features[f]``.
    time_coefficient : ndarray, shape (K,)
        The limit of each block times its sign: v_max^2 (m^2/s^2), omega_max (rad/s),
        a_max (m/s^2), wheel_speed_max (m/s), each already scaled by the planner.
    time_power : ndarray, shape (K,)
        2 for the speed and acceleration rows, 1 for the others.
    first_row : int
        Index of the first limit row in the NLP's constraint vector.
    """

    offset: FloatArray
    linear: FloatArray
    features: tuple[int, ...]
    coefficients: FloatArray
    time_coefficient: FloatArray
    time_power: FloatArray
    first_row: int

    @property
    def count(self) -> int:
        """Rows: K blocks of M instants."""
        return self.coefficients.shape[0] * self.offset.shape[0]

    def hodograph(self, x: FloatArray) -> FloatArray:
        """u = (W, W') at each instant, shape (M, 4), at x (shape (size,))."""
        return self.offset + self.linear @ x

    def _time_terms(self, final_time: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Each block's term in T, its first and its second derivative: shape (K,) each."""
        c, p = self.time_coefficient, self.time_power
        return c * final_time**p, c * p * final_time ** (p - 1), c * p * (p - 1)

    def values(self, x: FloatArray) -> FloatArray:
        """The rows at x, block after block: shape (count,)."""
        features = feature_values(self.hodograph(x), self.features)
        rows = np.einsum("kfm,fm->km", self.coefficients, features)
        rows += self._time_terms(float(x[0]))[0][:, None]
        return rows.ravel()

    def derivatives(self, x: FloatArray) -> LimitPoint:
        """The rows at x with their Jacobian (count, size), and what :meth:`curvature`
        needs there."""
        features, grads, hessians = feature_derivatives(self.hodograph(x), self.features)
        time_value, time_slope, time_curve = self._time_terms(float(x[0]))
        rows = np.einsum("kfm,fm->km", self.coefficients, features) + time_value[:, None]
        row_grads = np.einsum("kfm,fmd->kmd", self.coefficients, grads)  # (K, M, 4)
        jac = np.einsum("kmd,mdi->kmi", row_grads, self.linear).reshape(self.count, -1)
        jac[:, 0] += np.repeat(time_slope, self.offset.shape[0])  # T is x[0]
        return LimitPoint(rows.ravel(), jac, hessians, time_curve)

    def curvature(self, point: LimitPoint, lam: FloatArray) -> FloatArray:
        """:math:`\\sum_k \\lambda_k \\nabla^2 c_k` in x, shape (size, size), at the
        point of ``point``, for multipliers ``lam`` (count,) of the rows."""
        blocks, instants = self.coefficients.shape[0], self.offset.shape[0]
        lam_km = lam.reshape(blocks, instants)
        weights = np.einsum("km,kfm->fm", lam_km, self.coefficients)
        per_instant = np.einsum("fm,fmde->mde", weights, point.feature_hessians)  # (M, 4, 4)
        size = self.linear.shape[2]
        flat = self.linear.reshape(4 * instants, size)
        out = flat.T @ (per_instant @ self.linear).reshape(4 * instants, size)
        out[0, 0] += float(lam_km.sum(axis=1) @ point.time_curvature)
        return out


@dataclass(frozen=True)
class LimitPoint:
    """The limit rows at one point, for the step of the interior-point method.

    Attributes
    ----------
    values : ndarray, shape (count,)
    jacobian : ndarray, shape (count, size)
    feature_hessians : ndarray, shape (F, M, 4, 4)
        Of each feature in u at each instant.
    time_curvature : ndarray, shape (K,)
        The second derivative of each block's term in T.
    """

    values: FloatArray
    jacobian: FloatArray
    feature_hessians: FloatArray
    time_curvature: FloatArray


def limit_instants(shape: SolverShape) -> FloatArray:
    """The normalised instants of the limit rows: 0, the constraint samples, 1."""
    return np.concatenate([[0.0], sample_times(shape), [1.0]])


def _ramp(shape: SolverShape, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
    """s(tau) = tau^r0 (1 - tau)^r1 and s'(tau), as :class:`planner.optimal._Hodograph`."""
    r0, r1 = int(shape.rest_start), int(shape.rest_end)
    s = tau**r0 * (1 - tau) ** r1
    ds = r0 * (1 - tau) ** r1 - r1 * tau**r0 if (r0 or r1) else np.zeros_like(tau)
    if r0 and r1:
        ds = 1 - 2 * tau
    return s, ds


def _hodograph_maps(
    shape: SolverShape, tau: FloatArray, offset: FloatArray, linear: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """u = (W, W')(tau) as u0 (M, 4) + B (M, 4, size) x, from the control points' affine
    map P = offset (n + 1, 2) + linear (n + 1, 2, size) x."""
    reduced = hodograph_matrix(shape.degree, shape.rest_start, shape.rest_end)
    w_deg = reduced.shape[0] - 1
    w_basis = bezier.basis_matrix(w_deg, tau) @ reduced
    if w_deg > 0:
        dw_basis = bezier.basis_matrix(w_deg - 1, tau) @ bezier.derivative_matrix(w_deg) @ reduced
    else:
        dw_basis = np.zeros_like(w_basis)
    size = linear.shape[2]
    u0 = np.concatenate([w_basis @ offset, dw_basis @ offset], axis=1)  # (M, 4)
    maps = [basis @ linear.reshape(linear.shape[0], -1) for basis in (w_basis, dw_basis)]
    linear_u = np.concatenate([m.reshape(tau.size, 2, size) for m in maps], axis=1)
    return u0, np.ascontiguousarray(linear_u)


def limit_rows(
    shape: SolverShape,
    params: FloatArray,
    points_offset: FloatArray,
    points_linear: FloatArray,
    first_row: int,
) -> LimitRows:
    """The limit rows of a parameter vector, in the order of the CasADi build.

    Parameters
    ----------
    shape : SolverShape
        Its ``limits`` say which blocks there are.
    params : ndarray, shape (ParameterLayout.size,)
        The limits (already scaled by the planner) and half the track width are read here.
    points_offset, points_linear : ndarray, shapes (n + 1, 2) and (n + 1, 2, size)
        The control points' affine map of x (:class:`planner.newton.BoundObjective`).
    first_row : int
        Where the limit rows begin in the NLP's constraint vector.
    """
    tau = limit_instants(shape)
    s, ds = _ramp(shape, tau)
    offset, linear = _hodograph_maps(shape, tau, points_offset, points_linear)
    blocks = _blocks(shape, params, s, ds)
    used = tuple(sorted({f for _, _, terms in blocks for f in terms}))
    coefficients = np.zeros((len(blocks), len(used), tau.size))
    for k, (_, _, terms) in enumerate(blocks):
        for feature, values in terms.items():
            coefficients[k, used.index(feature)] = values
    return LimitRows(
        offset,
        linear,
        used,
        coefficients,
        np.array([b[0] for b in blocks]),
        np.array([b[1] for b in blocks]),
        first_row,
    )


def _blocks(
    shape: SolverShape, params: FloatArray, s: FloatArray, ds: FloatArray
) -> list[tuple[float, float, dict[int, FloatArray]]]:
    """Each block of rows as (limit, power of T, {feature: coefficient at each instant}),
    in the order of the CasADi build."""
    layout = shape.parameters
    blocks: list[tuple[float, float, dict[int, FloatArray]]] = []
    has_v, has_omega, has_a, has_wheel = shape.limits
    if has_v:  # (v_max T)^2 - s^2 |W|^2
        blocks.append((float(layout.get(params, "v_max")) ** 2, 2.0, {_NORM2: -(s**2)}))
    if has_omega:  # omega_max T -+ Omega
        omega_max = float(layout.get(params, "omega_max"))
        blocks += [(omega_max, 1.0, {_RATE: np.full_like(s, -sign)}) for sign in (1.0, -1.0)]
    if has_a:  # a_max T^2 -+ (s' |W| + s W.W' / |W|)
        a_max = float(layout.get(params, "a_max"))
        blocks += [(a_max, 2.0, {_NORM: -sign * ds, _ALONG: -sign * s}) for sign in (1.0, -1.0)]
    if has_wheel:  # wheel_max T -+ (s |W| +- b Omega)
        wheel_max = float(layout.get(params, "wheel_speed_max"))
        half_track = float(layout.get(params, "half_track"))
        for side in (1.0, -1.0):
            blocks += [
                (
                    wheel_max,
                    1.0,
                    {_NORM: -sign * s, _RATE: np.full_like(s, -sign * side * half_track)},
                )
                for sign in (1.0, -1.0)
            ]
    return blocks


def feature_values(u: FloatArray, used: tuple[int, ...] = _ALL) -> FloatArray:
    """The features ``used`` (indices into :data:`FEATURES`) at each instant, shape
    (len(used), M), from u (M, 4)."""
    wx, wy, dwx, dwy = u.T
    norm2 = wx * wx + wy * wy
    norm = np.sqrt(norm2) if (_NORM in used or _ALONG in used) else norm2
    every = {
        _NORM2: lambda: norm2,
        _NORM: lambda: norm,
        _RATE: lambda: (wx * dwy - wy * dwx) / norm2,
        _ALONG: lambda: (wx * dwx + wy * dwy) / norm,
    }
    return np.stack([every[f]() for f in used])


def feature_derivatives(
    u: FloatArray, used: tuple[int, ...] = _ALL
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The features ``used`` (indices into :data:`FEATURES`), their gradients and Hessians
    in u: shapes (F, M), (F, M, 4), (F, M, 4, 4) for F = len(used).

    With N = |W|^2, r = |W|, c = W x W' and d = W . W', the quotient rules
    :math:`\\nabla(p/q) = \\nabla p / q - p \\nabla q / q^2` and
    :math:`\\nabla^2(p/q) = \\nabla^2 p / q - (\\nabla p \\nabla q^T + \\nabla q
    \\nabla p^T) / q^2 - p \\nabla^2 q / q^2 + 2 p \\nabla q \\nabla q^T / q^3` give
    :math:`\\Omega = c / N` and :math:`d / r`; :math:`r = \\sqrt N` has
    :math:`\\nabla r = \\nabla N / (2r)`, :math:`\\nabla^2 r = \\nabla^2 N / (2r) -
    \\nabla N \\nabla N^T / (4 r^3)`.
    """
    m = u.shape[0]
    wx, wy, dwx, dwy = u.T
    zero = np.zeros(m)
    norm2 = (wx * wx + wy * wy, np.stack([2 * wx, 2 * wy, zero, zero], axis=1), _NORM2_HESSIAN)
    found = {_NORM2: norm2}
    if _NORM in used or _ALONG in used:
        norm = np.sqrt(norm2[0])
        d_norm = norm2[1] / (2 * norm)[:, None]
        h_norm = (
            _NORM2_HESSIAN / (2 * norm)[:, None, None]
            - _outer(d_norm, d_norm) / norm[:, None, None]
        )
        found[_NORM] = (norm, d_norm, h_norm)
    if _RATE in used:
        cross = (wx * dwy - wy * dwx, np.stack([dwy, -dwx, -wy, wx], axis=1), _CROSS_HESSIAN)
        found[_RATE] = _quotient(*cross, *norm2)
    if _ALONG in used:
        dot = (wx * dwx + wy * dwy, np.stack([dwx, dwy, wx, wy], axis=1), _DOT_HESSIAN)
        found[_ALONG] = _quotient(*dot, *found[_NORM])
    picked = [found[f] for f in used]
    values = np.stack([p[0] for p in picked])
    grads = np.stack([p[1] for p in picked])
    hessians = np.stack([np.broadcast_to(p[2], (m, 4, 4)) for p in picked])
    return values, grads, hessians


#: The constant Hessians of |W|^2, W x W' and W . W' in u = (Wx, Wy, W'x, W'y).
_NORM2_HESSIAN = np.diag([2.0, 2.0, 0.0, 0.0])
_CROSS_HESSIAN = np.array([[0.0, 0, 0, 1], [0, 0, -1, 0], [0, -1, 0, 0], [1, 0, 0, 0]])
_DOT_HESSIAN = np.array([[0.0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]])


def _outer(a: FloatArray, b: FloatArray) -> FloatArray:
    """Per-instant outer products a_m b_m^T of (M, 4) arrays: (M, 4, 4)."""
    return a[:, :, None] * b[:, None, :]


def _quotient(
    p: FloatArray,
    dp: FloatArray,
    hp: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    hq: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """p / q with its gradient and Hessian, from those of p and q (M, M x 4, M x 4 x 4)."""
    inv = 1.0 / q
    ratio = p * inv
    grad = (dp - ratio[:, None] * dq) * inv[:, None]
    cross = _outer(dp, dq)
    hess = (
        hp * inv[:, None, None]
        - (cross + np.swapaxes(cross, 1, 2)) * (inv * inv)[:, None, None]
        - hq * (ratio * inv)[:, None, None]
        + 2.0 * _outer(dq, dq) * (ratio * inv * inv)[:, None, None]
    )
    return ratio, grad, hess
