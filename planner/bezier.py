"""Bezier curves in normalised time: the Bernstein basis and its exact operations.

A Bezier curve of degree :math:`n` with control points :math:`P_k \\in \\mathbb{R}^d` is

.. math:: Z(\\tau) = \\sum_{k=0}^{n} P_k B_{k,n}(\\tau), \\qquad
          B_{k,n}(\\tau) = \\binom{n}{k} \\tau^k (1 - \\tau)^{n-k}, \\quad \\tau \\in [0, 1].

Everything here is a plain function of numpy arrays; control points are stored as an array of
shape ``(n + 1, d)``. The functions that build matrices (:func:`basis_matrix`,
:func:`derivative_matrix`) are also what the optimal planner uses to write its NLP, so the
solver and the evaluation of its result share one definition of the curve.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def basis_matrix(degree: int, tau: ArrayLike) -> FloatArray:
    """Bernstein basis values.

    Parameters
    ----------
    degree : int
        Polynomial degree n >= 0.
    tau : array_like, shape (N,)
        Normalised times in [0, 1].

    Returns
    -------
    ndarray, shape (N, n + 1)
        ``B[i, k] = B_{k,n}(tau_i)``, so that ``B @ P`` evaluates the curve.
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    if tau.size >= 32:  # fixed grids (dense checks, quadrature) are evaluated over and over
        return _cached_basis(degree, tau.tobytes())
    return _basis(degree, tau)


@lru_cache(maxsize=256)
def _cached_basis(degree: int, key: bytes) -> FloatArray:
    out = _basis(degree, np.frombuffer(key, dtype=float))
    out.setflags(write=False)
    return out


def _basis(degree: int, tau: FloatArray) -> FloatArray:
    k = np.arange(degree + 1)
    binom = np.array([comb(degree, int(j)) for j in k], dtype=float)
    # tau**0 * 0**0 must be 1 at the ends, which numpy's power gives.
    return binom * tau[:, None] ** k * (1.0 - tau[:, None]) ** (degree - k)


def derivative_matrix(degree: int) -> FloatArray:
    """Linear map from control points to those of the hodograph.

    .. math:: Z'(\\tau) = \\sum_{k=0}^{n-1} Q_k B_{k,n-1}(\\tau), \\qquad Q_k = n (P_{k+1} - P_k).

    Returns
    -------
    ndarray, shape (n, n + 1)
        ``D`` with ``Q = D @ P``. For n = 0 the result has shape (0, 1).
    """
    d = np.zeros((degree, degree + 1))
    for k in range(degree):
        d[k, k] = -degree
        d[k, k + 1] = degree
    return d


def derivative_points(points: ArrayLike, order: int = 1) -> FloatArray:
    """Control points of the ``order``-th tau-derivative, shape (n + 1 - order, d)."""
    q = np.asarray(points, dtype=float)
    for _ in range(order):
        q = derivative_matrix(q.shape[0] - 1) @ q if q.shape[0] > 1 else np.zeros((1, *q.shape[1:]))
    return q


def evaluate(points: ArrayLike, tau: ArrayLike, derivatives: int = 0) -> FloatArray:
    """Evaluate a curve and its tau-derivatives.

    Parameters
    ----------
    points : array_like, shape (n + 1, d)
        Control points.
    tau : array_like, shape (N,)
        Normalised times.
    derivatives : int
        Highest derivative order wanted.

    Returns
    -------
    ndarray, shape (derivatives + 1, N, d)
        ``out[j]`` is the j-th derivative with respect to tau.
    """
    p = np.asarray(points, dtype=float)
    out = []
    q = p
    for _ in range(derivatives + 1):
        out.append(basis_matrix(q.shape[0] - 1, tau) @ q)
        q = derivative_points(q)
    return np.stack(out)


@lru_cache(maxsize=64)
def split_matrices(degree: int, at: float) -> tuple[FloatArray, FloatArray]:
    """De Casteljau subdivision as two linear maps.

    Returns
    -------
    left, right : ndarray, shape (n + 1, n + 1)
        ``left @ P`` are the control points of the piece on [0, at] and ``right @ P`` those of
        the piece on [at, 1], each re-parametrised to [0, 1].
    """
    n = degree
    left = np.zeros((n + 1, n + 1))
    right = np.zeros((n + 1, n + 1))
    # Row j of `left` is B_{.,j}(at) padded: P^left_j = sum_i B_{i,j}(at) P_i.
    for j in range(n + 1):
        left[j, : j + 1] = basis_matrix(j, [at])[0]
        right[n - j, n - j :] = basis_matrix(j, [at])[0]
    left.setflags(write=False)
    right.setflags(write=False)
    return left, right


def restricted_points(points: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> FloatArray:
    """Control points of a curve restricted to intervals [lo_k, hi_k] of [0, 1], each
    re-parametrised to [0, 1].

    The curve :math:`Z(\\tau)` on :math:`[lo, hi]` is the Bezier curve
    :math:`S(u) = Z(lo + (hi - lo) u)` of the same degree; de Casteljau's algorithm gives
    its points: the left part of a split at ``hi``, then the right part of that at
    ``lo / hi`` (convex combinations only, so it is as well conditioned as evaluation).
    All intervals are split at once, level by level.

    Parameters
    ----------
    points : array_like, shape (n + 1, d)
    lo, hi : array_like, shape (K,)
        0 <= lo <= hi <= 1 and hi > 0 (an empty interval gives the point Z(lo), n + 1
        times).

    Returns
    -------
    ndarray, shape (K, n + 1, d)
    """
    p = np.asarray(points, dtype=float)
    hi = np.asarray(hi, dtype=float)[:, None, None]
    at = np.asarray(lo, dtype=float)[:, None, None] / hi
    n = p.shape[0] - 1
    q = np.broadcast_to(p, (hi.shape[0], *p.shape))
    left = np.empty(q.shape)
    left[:, 0] = q[:, 0]
    for r in range(1, n + 1):  # the left part at hi: each level's first point
        q = (1.0 - hi) * q[:, :-1] + hi * q[:, 1:]
        left[:, r] = q[:, 0]
    q = left
    right = np.empty(q.shape)
    right[:, n] = q[:, n]
    for r in range(1, n + 1):  # the right part of that at lo / hi: each level's last point
        q = (1.0 - at) * q[:, :-1] + at * q[:, 1:]
        right[:, n - r] = q[:, -1]
    return right


@lru_cache(maxsize=64)
def product_weights(degree: int) -> FloatArray:
    """Weights of the Bernstein product rule.

    For two degree-n polynomials with Bernstein coefficients a and b, the product has degree 2n
    and coefficients

    .. math:: c_k = \\sum_{i + j = k} \\frac{\\binom{n}{i}\\binom{n}{j}}{\\binom{2n}{k}} a_i b_j.

    Returns
    -------
    ndarray, shape (n + 1, n + 1)
        ``W[i, j]``; the coefficient c_k sums ``W[i, j] a_i b_j`` over i + j = k.
    """
    n = degree
    w = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(n + 1):
            w[i, j] = comb(n, i) * comb(n, j) / comb(2 * n, i + j)
    w.setflags(write=False)
    return w


def squared_distance_coefficients(points: FloatArray, centre: FloatArray) -> FloatArray:
    """Bernstein coefficients of :math:`|Z(\\tau) - c|^2`, a polynomial of degree 2n.

    Parameters
    ----------
    points : ndarray, shape (n + 1, 2)
    centre : ndarray, shape (2,)

    Returns
    -------
    ndarray, shape (2n + 1,)
        By the convex-hull property their minimum is a lower bound of the squared distance on
        [0, 1], and the first and last equal its values at the ends.
    """
    n = points.shape[0] - 1
    rel = points - centre
    gram = (rel @ rel.T) * product_weights(n)
    coeffs = np.zeros(2 * n + 1)
    idx = np.add.outer(np.arange(n + 1), np.arange(n + 1))
    np.add.at(coeffs, idx.ravel(), gram.ravel())
    return coeffs


def from_monomial(coefficients: ArrayLike, final_time: float) -> FloatArray:
    """Bezier control points of a polynomial given in monomial form in physical time.

    Parameters
    ----------
    coefficients : array_like, shape (n + 1, d)
        ``z(t) = sum_k coefficients[k] t^k``, t in seconds.
    final_time : float
        T in seconds; the Bezier curve is ``Z(tau) = z(T tau)``.

    Returns
    -------
    ndarray, shape (n + 1, d)
        Uses :math:`\\tau^k = \\sum_{j \\ge k} \\binom{j}{k} / \\binom{n}{k} B_{j,n}(\\tau)`.
    """
    c = np.asarray(coefficients, dtype=float)
    n = c.shape[0] - 1
    scaled = c * (final_time ** np.arange(n + 1))[:, None]
    points = np.zeros_like(scaled)
    for j in range(n + 1):
        for k in range(j + 1):
            points[j] += comb(j, k) / comb(n, k) * scaled[k]
    return points


def gram_matrix(degree: int) -> FloatArray:
    """Integrals of products of Bernstein polynomials over [0, 1], shape (m + 1, m + 1)."""
    m = degree
    return np.array(
        [
            [comb(m, i) * comb(m, j) / ((2 * m + 1) * comb(2 * m, i + j)) for j in range(m + 1)]
            for i in range(m + 1)
        ]
    )


def product(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Bernstein coefficients of the product of two polynomials given by theirs (degrees p
    and q, in any mix):

    .. math:: c_k = \\sum_{i + j = k} \\frac{\\binom{p}{i}\\binom{q}{j}}{\\binom{p+q}{k}} a_i b_j.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    weights = _product_table(a.size - 1, b.size - 1)
    out = np.zeros(a.size + b.size - 1)
    np.add.at(out, _sum_index(a.size, b.size), (weights * np.outer(a, b)).ravel())
    return out


@lru_cache(maxsize=64)
def _product_table(p: int, q: int) -> FloatArray:
    table = np.array(
        [[comb(p, i) * comb(q, j) / comb(p + q, i + j) for j in range(q + 1)] for i in range(p + 1)]
    )
    table.setflags(write=False)
    return table


@lru_cache(maxsize=64)
def _sum_index(rows: int, columns: int) -> NDArray[np.int64]:
    index = np.add.outer(np.arange(rows), np.arange(columns)).ravel()
    index.setflags(write=False)
    return index


@lru_cache(maxsize=64)
def power_matrix(degree: int) -> FloatArray:
    """M with ``M @ b`` the power-basis coefficients (lowest first) of the polynomial whose
    Bernstein coefficients are b: :math:`c_j = \\sum_{k \\le j} \\binom{n}{j}
    \\binom{j}{k} (-1)^{j - k} b_k`."""
    n = degree
    m = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        for k in range(j + 1):
            m[j, k] = comb(n, j) * comb(j, k) * (-1) ** (j - k)
    m.setflags(write=False)
    return m
