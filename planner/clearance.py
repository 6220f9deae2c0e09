"""Clearance of a Bezier curve from discs: dense samples and a proven lower bound.

For a curve :math:`Z(\\tau)` of degree n and a disc centre c, :math:`f(\\tau) = |Z(\\tau) - c|^2`
is a polynomial of degree 2n with Bernstein coefficients given by the product rule
(:func:`planner.bezier.squared_distance_coefficients`). By the convex-hull property,
:math:`\\min_k f_k \\le f(\\tau)` for all tau in [0, 1]. Subdividing the curve (de Casteljau)
makes the bound converge quadratically to the true minimum, so a branch and bound over pieces
gives a certificate that holds for every t in [0, T], not only at samples:

.. math:: \\text{clearance}(t) = |z(t) - c| - R \\ge \\sqrt{\\max(0, \\min_k f_k)} - R.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from planner import bezier

FloatArray = NDArray[np.float64]


def certified_distance_squared(
    points: FloatArray,
    centre: FloatArray,
    tolerance: float = 1e-6,
    max_depth: int = 24,
    stop_above: float = np.inf,
    radius: float = 0.0,
) -> float:
    """Proven lower bound of :math:`\\min_\\tau |Z(\\tau) - c|^2`.

    Parameters
    ----------
    points : ndarray, shape (n + 1, 2)
        Control points, m.
    centre : ndarray, shape (2,)
        m.
    tolerance : float
        The bound is refined until it is within ``tolerance`` (m) of the smallest distance
        seen at piece ends, in distance units, and it decides whether the curve keeps out of
        the disc of ``radius`` (m) about c; or until ``max_depth`` halvings are reached.
    stop_above : float
        Pieces whose bound already exceeds this (m^2) are not refined further: the result is
        then a valid but looser bound, enough when only the smallest over many discs matters.
    radius : float
        The disc's radius, m: a bound within ``tolerance`` but below ``radius^2`` is refined
        until it clears it or a point of the curve is seen inside (0: no disc).

    Returns
    -------
    float
        Lower bound, m^2.
    """
    pieces = np.asarray(points, dtype=float)[None]
    upper = np.inf  # smallest true value of f found so far (at piece ends)
    final_lower = np.inf  # bound from pieces that need no more refinement
    for _ in range(max_depth + 1):
        coeffs = _squared_distance_coefficients(pieces - centre)
        lower = coeffs.min(axis=1)
        upper = min(upper, float(coeffs[:, 0].min()), float(coeffs[:, -1].min()))
        root_upper = np.sqrt(upper)
        # A piece is settled when its bound is within tolerance of the best true value and
        # decides the sign of f - R^2 (see certified_clearance).
        close = np.sqrt(np.maximum(lower, 0.0)) >= root_upper - tolerance
        decided = (np.maximum(lower, 0.0) >= radius**2) | (upper < radius**2)
        settled = (close & decided) | (lower >= stop_above)
        if np.any(settled):
            final_lower = min(final_lower, float(lower[settled].min()))
        pieces = pieces[~settled]
        if pieces.shape[0] == 0:
            return min(final_lower, upper)
        if pieces.shape[0] > 4096:  # keep the worst pieces; the rest bound themselves
            keep = np.argsort(lower[~settled])[:4096]
            final_lower = min(final_lower, float(np.delete(lower[~settled], keep).min()))
            pieces = pieces[keep]
        pieces = _halves(pieces)
    return min(final_lower, float(_squared_distance_coefficients(pieces - centre).min()))


def _squared_distance_coefficients(rel: FloatArray) -> FloatArray:
    """Bernstein coefficients of :math:`|Z(\\tau) - c|^2` for many pieces at once.

    ``rel`` holds each piece's control points minus its centre, shape (P, n + 1, 2); the
    result is (P, 2n + 1): :math:`f_k = \\sum_{i + j = k} W_{ij}\\, r_i \\cdot r_j`
    (:func:`planner.bezier.product_weights`), as one product of the Gram matrices with a
    fixed (n + 1)^2 x (2n + 1) matrix.
    """
    p, m, _ = rel.shape
    return (rel @ rel.transpose(0, 2, 1)).reshape(p, -1) @ _product_matrix(m - 1)


@lru_cache(maxsize=32)
def _product_matrix(degree: int) -> FloatArray:
    """``out[i (n + 1) + j, i + j] = W_ij``: the weighted antidiagonal sums."""
    m = degree + 1
    idx = np.add.outer(np.arange(m), np.arange(m)).ravel()
    out = np.zeros((m * m, 2 * m - 1))
    out[np.arange(m * m), idx] = bezier.product_weights(degree).ravel()
    out.setflags(write=False)
    return out


@lru_cache(maxsize=32)
def _halving_matrix(degree: int) -> FloatArray:
    """The two de Casteljau halves stacked, shape (2n + 2, n + 1)."""
    left, right = bezier.split_matrices(degree, 0.5)
    out = np.vstack([left, right])
    out.setflags(write=False)
    return out


def _halves(pieces: FloatArray) -> FloatArray:
    """Both halves of each piece, (P, n + 1, 2) -> (2P, n + 1, 2): those of piece p at 2p
    and 2p + 1."""
    p, m, d = pieces.shape
    return (_halving_matrix(m - 1) @ pieces).reshape(2 * p, m, d)


def certified_clearance(
    points: FloatArray,
    centres: Sequence[Sequence[float]] | FloatArray,
    radii: Sequence[float] | FloatArray,
    tolerance: float = 1e-6,
    enough: float = np.inf,
    max_depth: int = 24,
) -> FloatArray:
    """Proven lower bound of each disc's clearance over the whole curve, m; shape (M,).

    The branch and bound of :func:`certified_distance_squared`, run for every disc at once:
    each piece carries the index of the disc it is measured against, so a level of the
    subdivision is one batch of array operations for all discs. A disc whose bound exceeds
    ``enough`` (m) is not tightened further: pass the smallest sampled clearance over all
    discs to get the overall minimum to ``tolerance`` at a fraction of the work. Within
    ``tolerance`` of zero the sign is still decided: a curve that keeps 1e-7 m from a disc
    is proven clear at a tolerance of 1e-5 m.
    """
    centre = np.asarray(centres, dtype=float).reshape(-1, 2)
    radius = np.asarray(radii, dtype=float).reshape(-1)
    count = radius.size
    if count == 0:
        return np.zeros(0)
    points = np.asarray(points, dtype=float)
    if np.isfinite(enough):
        stop = np.where(enough > -radius, (radius + enough) ** 2, np.inf)
    else:
        stop = np.full(count, np.inf)
    radius_squared = radius**2
    pieces = np.broadcast_to(points, (count, *points.shape))
    owner = np.arange(count)
    upper = np.full(count, np.inf)  # smallest true value of f per disc (at piece ends)
    final = np.full(count, np.inf)  # bound from the pieces that need no more refinement
    for depth in range(max_depth + 1):
        coeffs = _squared_distance_coefficients(pieces - centre[owner][:, None, :])
        lower = coeffs.min(axis=1)
        np.minimum.at(upper, owner, np.minimum(coeffs[:, 0], coeffs[:, -1]))
        if depth == max_depth:
            np.minimum.at(final, owner, lower)
            break
        # A piece is settled when its bound is within tolerance of its disc's best true value
        # and decides the sign of the clearance: it proves the piece clear (f >= R^2), or the
        # curve is seen inside the disc (min f at piece ends < R^2). A bound that is within
        # tolerance but negative while every seen point is clear is refined further.
        close = np.sqrt(np.maximum(lower, 0.0)) >= np.sqrt(upper[owner]) - tolerance
        floor = radius_squared[owner]
        decided = (np.maximum(lower, 0.0) >= floor) | (upper[owner] < floor)
        settled = (close & decided) | (lower >= stop[owner])
        np.minimum.at(final, owner[settled], lower[settled])
        pieces, owner, lower = pieces[~settled], owner[~settled], lower[~settled]
        if pieces.shape[0] == 0:
            break
        if pieces.shape[0] > 4096 * count:  # keep the worst pieces; the rest bound themselves
            keep = np.argsort(lower)[: 4096 * count]
            dropped = np.ones(lower.size, dtype=bool)
            dropped[keep] = False
            np.minimum.at(final, owner[dropped], lower[dropped])
            pieces, owner = pieces[keep], owner[keep]
        pieces = _halves(pieces)
        owner = np.repeat(owner, 2)
    return np.sqrt(np.maximum(np.minimum(final, upper), 0.0)) - radius


def sampled_clearance(
    x: FloatArray,
    y: FloatArray,
    centres: Sequence[Sequence[float]] | FloatArray,
    radii: Sequence[float] | FloatArray,
) -> FloatArray:
    """Smallest clearance over the given samples, per disc, m; shape (M,)."""
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    dx, dy = x[None, :] - c[:, 0:1], y[None, :] - c[:, 1:2]
    # The smallest distance is the root of the smallest square: one sqrt per disc.
    return np.sqrt((dx * dx + dy * dy).min(axis=1)) - np.asarray(radii, dtype=float)


def least_sampled_clearance(
    x: FloatArray,
    y: FloatArray,
    centres: Sequence[Sequence[float]] | FloatArray,
    radii: Sequence[float] | FloatArray,
    stride: int = 16,
) -> float:
    """The smallest clearance over all samples and discs, m: ``sampled_clearance(...).min()``
    to the last digit, at a fraction of its cost where there are many discs.

    Every ``stride``-th sample is measured first. Each sample lies within h of the nearest
    of those (h measured), so a disc whose coarse clearance exceeds the coarse minimum by
    more than h cannot hold the minimum, and only the others are measured on every sample.
    """
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    r = np.asarray(radii, dtype=float)
    count = x.size
    if c.shape[0] == 0:
        return math.inf
    if count <= 2 * stride:
        return float(sampled_clearance(x, y, c, r).min())
    coarse_index = np.arange(0, count, stride)
    coarse = sampled_clearance(x[coarse_index], y[coarse_index], c, r)
    # Each sample's distance to the nearest coarse sample on either side.
    before = (np.arange(count) // stride) * stride
    after = np.minimum(before + stride, coarse_index[-1])
    reach = np.minimum(np.hypot(x - x[before], y - y[before]), np.hypot(x - x[after], y - y[after]))
    h = float(reach.max())
    if not math.isfinite(h):  # a sample that is not a number: measure every sample
        return float(sampled_clearance(x, y, c, r).min())
    kept = coarse - h <= coarse.min()
    return float(sampled_clearance(x, y, c[kept], r[kept]).min())
