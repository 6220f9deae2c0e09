"""Fixtures of the planner tests."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from planner import Plan, Problem, plan, planning
from planner.optimal import SolverCache


@pytest.fixture
def ipopt_only(monkeypatch: pytest.MonkeyPatch) -> Callable[[Problem], Plan]:
    """Plan with the numpy fast paths switched off, so that Ipopt solves every NLP."""

    def solve(problem: Problem) -> Plan:
        with monkeypatch.context() as patch:
            patch.setattr(planning, "_fast_solve", lambda *args: None)
            # and the guesses the planner gives Ipopt (loops where an end at rest points back)
            patch.setattr(planning, "has_fast_path", lambda shape: False)
            return plan(problem, cache=SolverCache())

    return solve
