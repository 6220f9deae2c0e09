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
        seen at piece ends, in distance units, or ``max_depth`` halvings are reached.
    stop_above : float
        Pieces whose bound already exceeds this (m^2) are not refined further: the result is
        then a valid but looser bound, enough when only the smallest over many discs matters.

    Returns
    -------
    float
        Lower bound, m^2.
    """
    n = points.shape[0] - 1
    left, right = bezier.split_matrices(n, 0.5)
    pieces = np.asarray(points, dtype=float)[None]
    upper = np.inf  # smallest true value of f found so far (at piece ends)
    final_lower = np.inf  # bound from pieces that need no more refinement
    for _ in range(max_depth + 1):
        rel = pieces - centre
        gram = np.einsum("pid,pjd->pij", rel, rel) * bezier.product_weights(n)
        coeffs = _antidiagonal_sums(gram)
        lower = coeffs.min(axis=1)
        upper = min(upper, float(coeffs[:, 0].min()), float(coeffs[:, -1].min()))
        root_upper = np.sqrt(upper)
        # A piece is settled when its bound is within tolerance of the best true value.
        settled = (np.sqrt(np.maximum(lower, 0.0)) >= root_upper - tolerance) | (
            lower >= stop_above
        )
        if np.any(settled):
            final_lower = min(final_lower, float(lower[settled].min()))
        pieces = pieces[~settled]
        if pieces.shape[0] == 0:
            return min(final_lower, upper)
        if pieces.shape[0] > 4096:  # keep the worst pieces; the rest bound themselves
            keep = np.argsort(lower[~settled])[:4096]
            final_lower = min(final_lower, float(np.delete(lower[~settled], keep).min()))
            pieces = pieces[keep]
        pieces = np.concatenate(
            [np.einsum("ij,pjd->pid", left, pieces), np.einsum("ij,pjd->pid", right, pieces)]
        )
    rel = pieces - centre
    gram = np.einsum("pid,pjd->pij", rel, rel) * bezier.product_weights(n)
    return min(final_lower, float(_antidiagonal_sums(gram).min()))


def _antidiagonal_sums(gram: FloatArray) -> FloatArray:
    """``out[p, k] = sum_{i + j = k} gram[p, i, j]``, shape (P, 2n + 1)."""
    p, m, _ = gram.shape
    return gram.reshape(p, -1) @ _antidiagonal_matrix(m)


@lru_cache(maxsize=32)
def _antidiagonal_matrix(m: int) -> FloatArray:
    idx = np.add.outer(np.arange(m), np.arange(m)).ravel()
    out = np.zeros((m * m, 2 * m - 1))
    out[np.arange(m * m), idx] = 1.0
    return out


def certified_clearance(
    points: FloatArray,
    centres: Sequence[Sequence[float]] | FloatArray,
    radii: Sequence[float] | FloatArray,
    tolerance: float = 1e-6,
    enough: float = np.inf,
) -> FloatArray:
    """Proven lower bound of each disc's clearance over the whole curve, m; shape (M,).

    A disc whose bound exceeds ``enough`` (m) is not tightened further: pass the smallest
    sampled clearance over all discs to get the overall minimum to ``tolerance`` at a fraction
    of the work.
    """
    out = np.empty(len(radii))
    for i, (centre, radius) in enumerate(zip(centres, radii, strict=True)):
        stop = (radius + enough) ** 2 if np.isfinite(enough) and enough > -radius else np.inf
        d2 = certified_distance_squared(
            points, np.asarray(centre, dtype=float), tolerance, stop_above=stop
        )
        out[i] = np.sqrt(max(d2, 0.0)) - radius
    return out


def sampled_clearance(
    x: FloatArray,
    y: FloatArray,
    centres: Sequence[Sequence[float]] | FloatArray,
    radii: Sequence[float] | FloatArray,
) -> FloatArray:
    """Smallest clearance over the given samples, per disc, m; shape (M,)."""
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    dist = np.hypot(x[None, :] - c[:, 0:1], y[None, :] - c[:, 1:2])
    return (dist - np.asarray(radii, dtype=float)[:, None]).min(axis=1)
