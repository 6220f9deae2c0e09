"""Initial guesses: A* on the visibility graph finds shortest paths, and routes keep clear."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner import Problem, guess
from planner.suites import generate


def _dijkstra_lengths(weights: np.ndarray, source: int) -> np.ndarray:
    """Shortest distances from ``source`` by the textbook O(n^2) Dijkstra (the reference)."""
    n = weights.shape[0]
    dist = np.full(n, np.inf)
    dist[source] = 0.0
    done = np.zeros(n, dtype=bool)
    for _ in range(n):
        open_ = np.where(done, np.inf, dist)
        i = int(np.argmin(open_))
        if not np.isfinite(open_[i]):
            break
        done[i] = True
        dist = np.minimum(dist, dist[i] + weights[i])
    return dist


@pytest.mark.parametrize("seed", range(12))
def test_a_star_path_is_a_shortest_path(seed):
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(-5, 5, size=(40, 2))
    lengths = np.linalg.norm(nodes[:, None] - nodes[None], axis=2)
    # A sparse symmetric graph whose weights are at least the edge lengths (as penalised
    # visibility edges are), so the straight-line heuristic is admissible.
    keep = np.triu(rng.uniform(size=lengths.shape) < 0.15, 1)
    keep |= keep.T
    weights = np.where(keep, lengths * rng.choice([1.0, 4.0, 16.0], size=lengths.shape), np.inf)
    weights = np.minimum(weights, weights.T)
    path = guess._shortest_path(lambda i: weights[i], nodes, 0, 1)
    reference = _dijkstra_lengths(weights, 0)[1]
    if not np.isfinite(reference):
        assert path is None
        return
    assert path[0] == 0 and path[-1] == 1
    total = sum(weights[a, b] for a, b in itertools.pairwise(path))
    assert total == pytest.approx(reference, rel=1e-12)


def test_routes_keep_out_of_the_discs():
    """Every route of the standard suites' disc fields clears every inflated disc."""
    for scenario in generate(["random-dense", "narrow"], seed=5, count=4):
        problem = Problem.from_dict(scenario.problem)
        centres = np.array([[d.x, d.y] for d in problem.obstacles]).reshape(-1, 2)
        radii = np.array(problem.inflated_radii)
        routes = guess.polyline_guesses(problem, count=3)
        assert routes, scenario.id
        for route in routes:
            a, b = route[:-1], route[1:]
            # The segments' own test, checked against a dense sampling of each segment.
            u = np.linspace(0.0, 1.0, 2001)[:, None, None]
            points = a[None] + u * (b - a)[None]  # (2001, S, 2)
            gaps = np.linalg.norm(points[..., None, :] - centres, axis=-1) - radii
            assert gaps.min() > 0.0, scenario.id
