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
width; at a moving end at the bound the speed row stands a little inside the curve
(:func:`shift_speed_rows`), which adds a term in :math:`W \\cdot W'`. Each row is a sum of a
term in T and terms in :math:`u_m = (W, W')(\\tau_m)`, and :math:`u_m = u_{0,m} + B_m x` is
affine in x (the control points are). So a row's
derivatives are those of five features of u, the same for every limit,

.. math::
    |W|^2, \\quad |W|, \\quad \\Omega, \\quad W \\cdot W' / |W|, \\quad W \\cdot W',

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

from planner.nlp import SolverShape, hodograph_bases, sample_times

FloatArray = NDArray[np.float64]

#: The features of u = (Wx, Wy, W'x, W'y) that the rows combine, in this order.
FEATURES = ("norm2", "norm", "rate", "along", "dot")
_NORM2, _NORM, _RATE, _ALONG, _DOT = range(len(FEATURES))
_ALL = (_NORM2, _NORM, _RATE, _ALONG, _DOT)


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
        The limit of each block: v_max^2 (m^2/s^2), omega_max (rad/s),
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
        features, grads, second = feature_derivatives(self.hodograph(x), self.features)
        time_value, time_slope, time_curve = self._time_terms(float(x[0]))
        rows = np.einsum("kfm,fm->km", self.coefficients, features) + time_value[:, None]
        row_grads = np.einsum("kfm,fmd->mkd", self.coefficients, grads)  # (M, K, 4)
        jac = np.matmul(row_grads, self.linear).transpose(1, 0, 2).reshape(self.count, -1)
        jac[:, 0] += np.repeat(time_slope, self.offset.shape[0])  # T is x[0]
        return LimitPoint(rows.ravel(), jac, second, time_curve)

    def curvature(self, point: LimitPoint, lam: FloatArray) -> FloatArray:
        """:math:`\\sum_k \\lambda_k \\nabla^2 c_k` in x, shape (size, size), at the
        point of ``point``, for multipliers ``lam`` (count,) of the rows."""
        blocks, instants = self.coefficients.shape[0], self.offset.shape[0]
        lam_km = lam.reshape(blocks, instants)
        weights = np.einsum("km,kfm->fm", lam_km, self.coefficients)
        per_instant = point.second_order.combined(weights)  # (M, 4, 4)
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
    second_order : SecondOrder
        The features' Hessians in u at each instant.
    time_curvature : ndarray, shape (K,)
        The second derivative of each block's term in T.
    """

    values: FloatArray
    jacobian: FloatArray
    second_order: SecondOrder
    time_curvature: FloatArray


def shift_speed_rows(shape: SolverShape, fixed: FloatArray, v_max: float | None) -> None:
    """Set, in the problem-wide parameters ``fixed`` (limits already scaled), how far
    inside the curve the speed row stands at each end: :data:`END_SPEED_SHIFT` of the
    first sample's tau at a moving end whose speed is at the scaled ``v_max`` or above it
    but within the problem's own ``v_max`` (m/s), 0 elsewhere. An end faster than that has
    no plan (``end_speed``), and its row's negative constant ends the solve at once.

    At an end of the plan's own the speed is the given one (rest or ``v``): the row
    :math:`(v_{max} T)^2 - |Z'|^2` is a constant times :math:`T^2` there. Positive, it
    costs nothing; zero, where a moving end drives at the bound, it leaves the interior
    point no interior (its gradient in the curve vanishes), and negative, once the
    planner tightens the bound below the end's speed, no point at all. There the row takes
    :math:`|Z'|^2` at :math:`\\tau + h` instead, to first order,

    .. math:: |Z'|^2 + h \\frac{d |Z'|^2}{d\\tau}
              = (s^2 + 2 h s s') |W|^2 + 2 h s^2\\, W \\cdot W',

    (h < 0 at the goal), which asks an end at the bound not to speed up, and one over a
    tightened bound to slow down to it by :math:`\\tau + h`. The judge proves the speed
    for every t either way. The wheel rows stay at the ends: they hold the end's turn rate,
    which at the wheel bound must be zero, an equality no interior point can meet (the
    planner's fallback takes such an end).
    """
    if not shape.limits[0] or not shape.constraint_samples or v_max is None:
        return
    layout = shape.parameters
    bound = fixed[layout.index("v_max")]
    shift = END_SPEED_SHIFT * float(sample_times(shape)[0])
    for end, sign in (("start", 1.0), ("goal", -1.0)):
        speed = fixed[layout.index(f"v_{end}")]
        at_bound = 0.0 < speed <= v_max and speed >= bound * (1.0 - AT_BOUND)
        fixed[layout.index(f"speed_shift_{end}")] = sign * shift if at_bound else 0.0


def end_instants(instants: int, own_ends: tuple[bool, bool]) -> tuple[FloatArray, FloatArray]:
    """Indicators of the first and of the last of ``instants`` limit instants, each where
    that end is the plan's own (a piece's join is not), for the speed row's shifts."""
    first, last = np.zeros(instants), np.zeros(instants)
    first[0] = 1.0 if own_ends[0] else 0.0
    last[-1] = 1.0 if own_ends[1] else 0.0
    return first, last


#: Where the speed row stands at a moving end at the bound, as a share of the first
#: sample's tau (:func:`shift_speed_rows`).
END_SPEED_SHIFT = 0.5
#: An end's speed counts as at the bound from this far (relative) under it.
AT_BOUND = 1e-9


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
    w_basis, dw_basis = hodograph_bases(shape, tau)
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
    if has_v:  # (v_max T)^2 - |Z'|^2, taken h inside an end (shift_speed_rows)
        first, last = end_instants(s.size, (True, True))
        h = first * layout.get(params, "speed_shift_start")
        h = h + last * layout.get(params, "speed_shift_goal")
        terms = {_NORM2: -(s**2 + 2 * h * s * ds)}
        if np.any(h * s):  # a moving end at the bound
            terms[_DOT] = -2 * h * s**2
        blocks.append((float(layout.get(params, "v_max")) ** 2, 2.0, terms))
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
        _DOT: lambda: wx * dwx + wy * dwy,
    }
    return np.stack([every[f]() for f in used])


def feature_derivatives(
    u: FloatArray, used: tuple[int, ...] = _ALL
) -> tuple[FloatArray, FloatArray, SecondOrder]:
    """The features ``used`` (indices into :data:`FEATURES`) at each instant, their
    gradients in u and their Hessians in factored form: shapes (F, M), (F, M, 4), and a
    :class:`SecondOrder`, for F = len(used).

    With N = |W|^2, r = |W|, c = W x W' and d = W . W', whose gradients
    :math:`v = (\\nabla N, \\nabla c, \\nabla d)` are linear in u and whose Hessians
    :math:`C = (\\nabla^2 N, \\nabla^2 c, \\nabla^2 d)` are constant, each feature's
    gradient is :math:`\\sum_p g_p v_p` and its Hessian
    :math:`\\sum_p g_p C_p + \\sum_{pq} b_{pq} v_p v_q^T`, by the chain and quotient rules:

    - N: g = (1, 0, 0), b = 0; d: g = (0, 0, 1), b = 0;
    - r: g = (1/(2r), 0, 0), :math:`b_{NN} = -1/(4r^3)`;
    - :math:`\\Omega = c/N`: g = (-c/N^2, 1/N, 0), :math:`b_{cN} = b_{Nc} = -1/N^2`,
      :math:`b_{NN} = 2c/N^3`;
    - d/r: g = (-d/(2r^3), 0, 1/r), :math:`b_{dN} = b_{Nd} = -1/(2r^3)`,
      :math:`b_{NN} = 3d/(4r^5)`.
    """
    m = u.shape[0]
    wx, wy, dwx, dwy = u.T
    vectors = np.empty((3, m, 4))
    np.multiply(u, _NORM2_GRADIENT, out=vectors[0])
    np.multiply(u[:, ::-1], _CROSS_GRADIENT, out=vectors[1])
    vectors[2] = u[:, _DOT_GRADIENT]
    norm2 = wx * wx + wy * wy
    values = np.empty((len(used), m))
    slopes = np.zeros((len(used), 3, m))  # g, which is also a for every feature but r
    pairs = np.zeros((len(used), 3, 3, m))  # b
    for row, feature in enumerate(used):
        if feature == _NORM2:
            values[row], slopes[row, 0] = norm2, 1.0
            continue
        if feature == _DOT:
            values[row], slopes[row, 2] = wx * dwx + wy * dwy, 1.0
            continue
        if feature == _RATE:
            inv = 1.0 / norm2
            cross = wx * dwy - wy * dwx
            values[row] = cross * inv
            slopes[row, 0], slopes[row, 1] = -cross * inv * inv, inv
            pairs[row, 0, 1] = pairs[row, 1, 0] = -inv * inv
            pairs[row, 0, 0] = 2 * cross * inv**3
            continue
        norm = np.sqrt(norm2)
        inv = 1.0 / norm
        if feature == _NORM:
            values[row], slopes[row, 0] = norm, 0.5 * inv
            pairs[row, 0, 0] = -0.25 * inv**3
            continue
        dot = wx * dwx + wy * dwy
        values[row] = dot * inv
        slopes[row, 0], slopes[row, 2] = -0.5 * dot * inv**3, inv
        pairs[row, 0, 2] = pairs[row, 2, 0] = -0.5 * inv**3
        pairs[row, 0, 0] = 0.75 * dot * inv**5
    grads = np.einsum("fpm,pmd->fmd", slopes, vectors)
    return values, grads, SecondOrder(vectors, slopes, pairs)


@dataclass(frozen=True)
class SecondOrder:
    """The features' Hessians in u, factored (:func:`feature_derivatives`).

    Attributes
    ----------
    vectors : ndarray, shape (3, M, 4)
        :math:`v_p`: the gradients of N, c and d at each instant.
    slopes : ndarray, shape (F, 3, M)
        :math:`g_p` of each feature: the coefficients of :math:`v_p` in its gradient and of
        :math:`C_p` in its Hessian.
    pairs : ndarray, shape (F, 3, 3, M)
        :math:`b_{pq}` of each feature.
    """

    vectors: FloatArray
    slopes: FloatArray
    pairs: FloatArray

    def combined(self, weights: FloatArray) -> FloatArray:
        """:math:`\\sum_f w_{f,m} \\nabla^2 \\text{feature}_f` at each instant m, shape
        (M, 4, 4), for ``weights`` (F, M)."""
        constant = np.einsum("fm,fpm->mp", weights, self.slopes) @ _HESSIANS.reshape(3, 16)
        if not self.pairs.any():  # |W|^2 and W.W' alone: constant Hessians
            return constant.reshape(-1, 4, 4)
        pair = np.einsum("fm,fpqm->mpq", weights, self.pairs)  # (M, 3, 3)
        v = np.ascontiguousarray(self.vectors.transpose(1, 0, 2))  # (M, 3, 4)
        return constant.reshape(-1, 4, 4) + np.swapaxes(v, 1, 2) @ (pair @ v)


#: The gradients of |W|^2, W x W' and W . W' in u = (Wx, Wy, W'x, W'y): u * _NORM2_GRADIENT,
#: u[::-1] * _CROSS_GRADIENT and u[_DOT_GRADIENT].
_NORM2_GRADIENT = np.array([2.0, 2.0, 0.0, 0.0])
_CROSS_GRADIENT = np.array([1.0, -1.0, -1.0, 1.0])
_DOT_GRADIENT = np.array([2, 3, 0, 1])
#: Their constant Hessians.
_HESSIANS = np.array(
    [
        np.diag([2.0, 2.0, 0.0, 0.0]),
        [[0.0, 0, 0, 1], [0, 0, -1, 0], [0, -1, 0, 0], [1, 0, 0, 0]],
        [[0.0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]],
    ]
)
