"""Fixtures of the planner tests."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from planner import Plan, Problem
from planner.optimal import SolverCache
from planner.planning import plan_optimal


@pytest.fixture
def ipopt_only() -> Callable[[Problem], Plan]:
    """Plan with the numpy fast paths switched off, so that Ipopt solves every NLP."""

    def solve(problem: Problem) -> Plan:
        # with the guesses the planner gives Ipopt (loops where an end at rest points back)
        return plan_optimal(problem, cache=SolverCache(), fast_paths=False)

    return solve
