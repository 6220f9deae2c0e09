"""The planner's budget: counted in solves and iterations, with wall time only a caller's
deadline (issue 14: plans that depended on the machine's load)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import planner
from benchmarks.scenes import long_field, route_exists
from planner import Problem, plan
from planner.optimal import IPOPT_OPTIONS
from planner.problem import PlannerOptions
from tests.conftest import independent_effort

#: A goal walled off by a ring of overlapping discs: every solve is infeasible, so the
#: planner tries every route and refinement it has (many solves) unless something cuts it.
WALLED = {
    "start": {"x": 0, "y": 0},
    "goal": {"x": 5, "y": 5},
    "obstacles": [
        {"x": 5 + 1.6 * math.cos(a), "y": 5 + 1.6 * math.sin(a), "radius": 0.75}
        for a in [2 * math.pi * k / 10 for k in range(10)]
    ],
    "options": {"max_attempts": 4},
}


def _comparable(result: Any) -> dict[str, Any]:
    """A plan's JSON without the two figures that are clock readings."""
    body = result.to_dict()
    for key in ("wall_time_ms", "build_time_ms"):
        body["solver"].pop(key, None)
    return body


@contextmanager
def _busy_cores(count: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``count`` processes spinning in a busy loop, each started before this yields."""
    spin = "import sys; sys.stdout.write('spinning\\n'); sys.stdout.flush()\nwhile True: pass"
    procs = [subprocess.Popen([sys.executable, "-c", spin], stdout=subprocess.PIPE)]
    try:
        procs += [
            subprocess.Popen([sys.executable, "-c", spin], stdout=subprocess.PIPE)
            for _ in range(count - 1)
        ]
        for proc in procs:
            assert proc.stdout is not None and proc.stdout.readline() == b"spinning\n"
        yield procs
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def test_the_default_budget_has_no_clock_in_it():
    assert PlannerOptions().max_wall_time is None
    default = Problem.from_dict({"start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 0}})
    assert default.options == PlannerOptions()
    # Ipopt stops on its iteration cap, never on a clock, in every NLP of the planner.
    assert IPOPT_OPTIONS["ipopt.max_iter"] == 150
    for source in Path(planner.__file__).parent.glob("*.py"):
        text = source.read_text()
        for clock in ("max_wall_time", "max_cpu_time"):
            assert f'"ipopt.{clock}"' not in text, f"{source.name} gives Ipopt {clock}"


def test_a_null_deadline_on_the_wire_is_no_deadline():
    problem = Problem.from_dict({**WALLED, "options": {"max_wall_time": None}})
    assert problem.options.max_wall_time is None
    with pytest.raises(ValueError, match=r"options\.max_wall_time"):
        Problem.from_dict({**WALLED, "options": {"max_wall_time": 0}})


@pytest.mark.slow
def test_a_tiny_max_wall_time_cuts_the_search_with_timeout_and_its_work_reported():
    uncut = plan(Problem.from_dict(WALLED))
    assert uncut.status == "infeasible"  # walled off: the search ran its course
    assert uncut.solver.solves > 1

    cut = plan(Problem.from_dict({**WALLED, "options": {"max_attempts": 4, "max_wall_time": 1e-6}}))
    assert cut.status == "timeout"
    # The first solve always runs; its work is what the plan reports.
    assert cut.solver.solves == 1
    assert 0 < cut.solver.iterations < uncut.solver.iterations
    assert cut.solver.wall_time_ms > 0.0
    assert cut.violations  # the best attempt, its violation stated
    assert cut.to_dict()["status"] == "timeout"


@pytest.mark.slow
def test_a_deadline_from_the_caller_cuts_like_max_wall_time_and_counts_builds():
    # A service's request deadline (planner.plan's deadline_s): builds included, so a
    # deadline that a cold build alone passes still lets the first solve run, then stops.
    cut = plan(Problem.from_dict(WALLED), deadline_s=1e-6)
    assert cut.status == "timeout"
    assert cut.solver.solves == 1
    roomy = plan(Problem.from_dict(WALLED), deadline_s=600.0)
    assert roomy.status == "infeasible"
    assert _comparable(roomy) == _comparable(plan(Problem.from_dict(WALLED)))


def test_a_deadline_the_search_does_not_reach_changes_nothing():
    one_disc = {"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}}
    one_disc["obstacles"] = [{"x": 2.5, "y": 2.5, "radius": 1.0}]
    free = plan(Problem.from_dict(one_disc))
    bounded = plan(Problem.from_dict({**one_disc, "options": {"max_wall_time": 600}}))
    assert free.status == bounded.status == "optimal"
    assert free.to_dict()["phases"] == bounded.to_dict()["phases"]
    assert free.cost == bounded.cost


def _slow_field() -> Problem:
    """A 20 m field of 20 discs (a route confirmed by a grid search) whose plan takes three
    solves: one curve and a line of three pieces stall in the interior point, and a line
    of five pieces converges. Under load each solve takes longer, never more of them."""
    data = long_field(20.0, 20, seed=27)
    assert route_exists(data)
    return Problem.from_dict(data)


@pytest.mark.slow
def test_a_slow_plan_is_the_same_alone_and_beside_two_busy_processes():
    problem = _slow_field()
    alone = plan(problem)
    assert alone.status == "optimal" and alone.solver.solves >= 3  # several solves
    with _busy_cores(2) as spinners:
        loaded = plan(problem)
        assert all(proc.poll() is None for proc in spinners)  # still loading the cores
    assert loaded.status == alone.status
    assert loaded.cost == alone.cost
    assert json.dumps(loaded.to_dict()["phases"]) == json.dumps(alone.to_dict()["phases"])
    assert _comparable(loaded) == _comparable(alone)


def test_a_timed_out_plan_reports_its_own_curves_cost():
    # Issue 14: a plan that timed out reported 109.7, its solver objective 78.3 and its
    # samples 99.8. Issue 14's a_max problem needs three solves (the limit is tightened
    # twice); cut after the first, its best attempt breaks a_max, and its reported cost is
    # still its own curve's integral. A disc 0.75 m ahead of the moving start (0.58 m from
    # the plan) leaves no room for the fallback's ramp to rest within a_max (0.73 m), so the
    # attempt itself comes back.
    data = json.loads((Path(__file__).parent / "data" / "issue14_a_max.json").read_text())
    start = data["start"]
    ahead = np.array([math.cos(start["theta"]), math.sin(start["theta"])]) * 1.05
    data["obstacles"] = [{"x": start["x"] + ahead[0], "y": start["y"] + ahead[1], "radius": 0.3}]
    assert plan(Problem.from_dict(data)).solver.solves == 3
    cut = plan(Problem.from_dict({**data, "options": {"max_wall_time": 1e-6}}))
    assert cut.status == "timeout"
    assert cut.solver.solves == 1
    assert [v.constraint for v in cut.violations] == ["limits.a_max"]
    assert cut.infeasible_reason.code == "moving_ends"
    default_omega_weight = 0.1
    truth = independent_effort(cut.curve, default_omega_weight)
    assert cut.cost_effort == pytest.approx(truth, rel=1e-9)
    assert cut.cost_time == pytest.approx(cut.final_time, rel=1e-12)  # weights.time = 1
    assert cut.cost == pytest.approx(truth + cut.final_time, rel=1e-9)
