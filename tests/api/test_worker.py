"""The solver process's JSON encoding: the same numbers as the standard library, strict."""

from __future__ import annotations

import json
import math
import multiprocessing
import signal
import threading
from typing import Any

import pytest

from api import worker
from api.worker import encode
from planner import Problem, RolloutRequest, plan


def test_a_plan_encodes_to_the_same_numbers_as_the_standard_library():
    body = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0, "theta": 0},
                "goal": {"x": 5, "y": 5, "theta": 0},
                "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
            }
        )
    ).to_dict()
    # Shortest round-trip floats: every number parses back to the very same double.
    assert json.loads(encode(body)) == json.loads(json.dumps(body)) == body


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_number_is_refused(bad):
    with pytest.raises(ValueError, match="not JSON compliant"):
        encode({"cost": {"total": bad}, "status": "optimal"})


def test_strings_that_spell_nan_are_fine():
    assert json.loads(encode({"note": "NaN and Infinity are words here"})) == {
        "note": "NaN and Infinity are words here"
    }


def test_the_worker_plans_the_dataclass_it_is_sent_without_parsing_it(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("parsed a second time")

    problem = Problem.from_dict(
        {"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}, "method": "cubic", "final_time": 1}
    )
    monkeypatch.setattr(Problem, "from_dict", classmethod(refuse))
    monkeypatch.setattr(RolloutRequest, "from_dict", classmethod(refuse))
    monkeypatch.setattr(signal, "signal", lambda *args: None)  # serve ignores SIGINT: not here
    parent, child = multiprocessing.Pipe()
    parent.send((7, "plan", problem, 10.0))  # pickled, as the pool sends it
    answers = []

    def read_then_hang_up() -> None:
        answers.extend([parent.recv(), parent.recv()])  # "ready", then the answer
        parent.close()  # serve returns once the pipe closes

    reader = threading.Thread(target=read_then_hang_up)
    reader.start()
    worker.serve(child, ())
    reader.join()
    job_id, outcome, body = answers[1]
    assert (job_id, outcome) == (7, "ok")
    assert json.loads(body) == json.loads(encode(plan(problem).to_dict()))


def _answer(job: tuple[Any, ...], monkeypatch: pytest.MonkeyPatch) -> tuple[Any, ...]:
    """The worker's answer to one job sent as the pool sends it."""
    monkeypatch.setattr(signal, "signal", lambda *args: None)  # serve ignores SIGINT: not here
    parent, child = multiprocessing.Pipe()
    parent.send(job)
    answers = []

    def read_then_hang_up() -> None:
        answers.extend([parent.recv(), parent.recv()])  # "ready", then the answer
        parent.close()

    reader = threading.Thread(target=read_then_hang_up)
    reader.start()
    worker.serve(child, ())
    reader.join()
    return answers[1]


@pytest.mark.slow
def test_the_request_deadline_cuts_the_search_with_timeout_before_the_pool_would(monkeypatch):
    # A walled-off goal: without a deadline, the planner runs solve after solve.
    ring = [
        {"x": 5 + 1.6 * math.cos(a), "y": 5 + 1.6 * math.sin(a), "radius": 0.75}
        for a in [2 * math.pi * k / 10 for k in range(10)]
    ]
    walled = Problem.from_dict(
        {
            "start": {"x": 0, "y": 0},
            "goal": {"x": 5, "y": 5},
            "obstacles": ring,
            "options": {"max_attempts": 3},
        }
    )
    assert plan(walled).solver.solves >= 2  # a safeguarded solve that fails ends the line
    # What is left of the request's deadline comes with the job; the worker plans within
    # SOFT_DEADLINE_SHARE of it, and answers the best attempt as a timeout.
    job_id, outcome, body = _answer((9, "plan", walled, 1e-6), monkeypatch)
    assert (job_id, outcome) == (9, "ok")
    answered = json.loads(body)
    assert answered["status"] == "timeout"
    assert answered["solver"]["solves"] == 1
    assert answered["solver"]["iterations"] > 0
    assert answered["violations"]
    assert 0 < worker.SOFT_DEADLINE_SHARE < 1
