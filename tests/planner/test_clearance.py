"""The smallest sampled clearance of a plan, pruned by a coarse pass (planner.clearance)."""

from __future__ import annotations

import numpy as np
import pytest

from planner import clearance


@pytest.mark.parametrize("seed", range(6))
def test_least_sampled_clearance_is_the_brute_force_minimum(seed: int) -> None:
    """The coarse pass only prunes: the result is the minimum over every sample and disc,
    on curves sampled unevenly, with discs tied for the minimum too."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 1.0, 1000 + 37 * seed)) ** (1 + seed % 3)
    x, y = 20.0 * t, np.sin(6.0 * t) + 0.1 * rng.normal(size=t.size)
    centres = np.column_stack([rng.uniform(-1.0, 21.0, 64), rng.uniform(-2.0, 2.0, 64)])
    radii = rng.uniform(0.1, 0.9, 64)
    if seed % 2:  # two discs at the same place
        centres[1], radii[1] = centres[0], radii[0]
    brute = np.min(
        np.hypot(x[:, None] - centres[:, 0], y[:, None] - centres[:, 1]) - radii[None, :]
    )
    got = clearance.least_sampled_clearance(x, y, centres, radii)
    assert got == pytest.approx(float(brute), abs=1e-12)
    assert got == float(clearance.sampled_clearance(x, y, centres, radii).min())


def test_a_sample_that_is_not_a_number_gives_the_brute_force_answer() -> None:
    x, y = np.linspace(0.0, 10.0, 500), np.zeros(500)
    x[123] = np.nan
    centres, radii = np.array([[5.0, 1.0], [2.0, -1.0]]), np.array([0.5, 0.2])
    brute = clearance.sampled_clearance(x, y, centres, radii).min()
    got = clearance.least_sampled_clearance(x, y, centres, radii)
    assert np.isnan(brute) and np.isnan(got)  # as before: the assessment sees the NaN
