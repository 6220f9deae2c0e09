"""Composite Gauss-Legendre rules on [0, 1], optionally graded towards both ends.

Near an end at rest the heading can swing fast in a thin layer, and a rule with no nodes in it
misses the turn's omega^2 (see the planning notes). Grading packs intervals towards the ends.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@lru_cache(maxsize=64)
def _rule(
    intervals: int, order: int, grading: float, end_decades: int
) -> tuple[FloatArray, FloatArray]:
    # Interval edges u_i = g(i / m) with g(s) = smoothstep-like map of strength `grading`:
    # g(s) = s - grading * sin(2 pi s) / (2 pi), so g'(0) = g'(1) = 1 - grading.
    s = np.linspace(0.0, 1.0, intervals + 1)
    edges = s - grading * np.sin(2.0 * np.pi * s) / (2.0 * np.pi)
    if end_decades > 0:
        # Split the first and last intervals geometrically, down to 10^-end_decades of their
        # width: a layer of any thickness above that at an end gets nodes.
        first = edges[1] * np.logspace(-end_decades, 0, end_decades + 1)
        last = 1.0 - (1.0 - edges[-2]) * np.logspace(0, -end_decades, end_decades + 1)
        edges = np.concatenate([[0.0], first, edges[2:-2], last, [1.0]])
    x, w = np.polynomial.legendre.leggauss(order)
    lo, hi = edges[:-1, None], edges[1:, None]
    nodes = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
    weights = 0.5 * (hi - lo) * w
    nodes, weights = nodes.ravel(), weights.ravel()
    nodes.setflags(write=False)
    weights.setflags(write=False)
    return nodes, weights


def gauss_rule(
    intervals: int, order: int = 4, grading: float = 0.0, end_decades: int = 0
) -> tuple[FloatArray, FloatArray]:
    """Nodes and weights of a composite Gauss-Legendre rule on [0, 1].

    Parameters
    ----------
    intervals : int
        Number of sub-intervals.
    order : int
        Gauss points per sub-interval (exact for polynomials of degree 2 order - 1 on each).
    grading : float in [0, 1)
        0 gives equal intervals; towards 1 the end intervals shrink to (1 - grading) times
        the mean width.
    end_decades : int
        If > 0, the two end intervals are further split at 10^-k of their width for
        k = 1..end_decades (one interval per decade).

    Returns
    -------
    nodes, weights : ndarray, shape (intervals * order,)
        Read-only arrays; ``sum(weights * f(nodes))`` approximates the integral of f on [0, 1].
    """
    return _rule(int(intervals), int(order), float(grading), int(end_decades))


def piecewise_rule(
    breaks: FloatArray, intervals: int, order: int, grading: float, end_decades: int
) -> tuple[FloatArray, FloatArray]:
    """:func:`gauss_rule` on each piece between consecutive ``breaks`` (sorted, from 0 to 1).

    Each piece is graded towards both its ends, so a thin layer at a breakpoint (a speed
    minimum inside the curve, where the heading can swing fast) gets nodes at every scale
    down to 10^-end_decades of the piece, just as a rest end does.
    """
    unit_nodes, unit_weights = gauss_rule(intervals, order, grading, end_decades)
    lo, hi = np.asarray(breaks[:-1])[:, None], np.asarray(breaks[1:])[:, None]
    width = hi - lo
    return (lo + width * unit_nodes).ravel(), (width * unit_weights).ravel()
