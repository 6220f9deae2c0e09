"""One BLAS thread while the planner works (planner.threads)."""

from __future__ import annotations

import threading

import pytest
from threadpoolctl import threadpool_info

from planner import Problem, planning
from planner.threads import single_blas_thread


def _blas_threads() -> set[int]:
    return {info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"}


@pytest.fixture
def two_blas_threads():  # type: ignore[no-untyped-def]
    """BLAS at its default of several threads (one a core), as a planning process has it.
    Set by no one, so that no thread holds threadpoolctl's control of OpenBLAS."""
    default = _blas_threads()
    if not default or min(default) < 2:
        pytest.skip("BLAS runs one thread here: nothing for the limit to change")
    yield
    assert _blas_threads() == default


def test_ipopts_own_openblas_is_limited_too() -> None:
    """CasADi's Ipopt links its own OpenBLAS (MUMPS's BLAS): it is found and limited with
    numpy's."""
    with single_blas_thread():
        inside = {i["prefix"]: i["num_threads"] for i in threadpool_info()}
    assert "libcasadi-tp-openblas" in inside
    assert set(inside.values()) == {1}


@pytest.mark.usefixtures("two_blas_threads")
def test_nested_calls_share_one_limit_and_the_outermost_restores_it() -> None:
    with single_blas_thread():
        assert _blas_threads() == {1}
        with single_blas_thread():
            assert _blas_threads() == {1}
        assert _blas_threads() == {1}  # the inner exit leaves the outer's limit
    assert min(_blas_threads()) >= 2


@pytest.mark.usefixtures("two_blas_threads")
def test_a_second_thread_neither_fails_nor_lifts_the_first_threads_limit() -> None:
    """OpenBLAS has one pool per process: a planning call in another thread while one runs
    plans under the first call's limit and leaves it in place when it ends."""
    seen: list[set[int]] = []

    def second() -> None:
        with single_blas_thread():
            seen.append(_blas_threads())

    with single_blas_thread():
        other = threading.Thread(target=second)
        other.start()
        other.join(10.0)
        assert seen == [{1}]
        assert _blas_threads() == {1}
    assert min(_blas_threads()) >= 2


@pytest.mark.usefixtures("two_blas_threads")
def test_a_call_that_outlasts_the_first_leaves_the_setting_as_it_was() -> None:
    """A second thread's call that begins inside the first and ends after it changes
    nothing: the process is back at its own setting once both have ended."""
    inside, release = threading.Event(), threading.Event()

    def second() -> None:
        with single_blas_thread():
            inside.set()
            release.wait(10.0)

    def first() -> None:
        with single_blas_thread():
            other.start()
            assert inside.wait(10.0)

    other = threading.Thread(target=second)
    leader = threading.Thread(target=first)
    leader.start()
    leader.join(10.0)
    release.set()
    other.join(10.0)
    assert min(_blas_threads()) >= 2


@pytest.mark.usefixtures("two_blas_threads")
def test_plan_runs_with_one_blas_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[set[int]] = []
    real = planning.plan_cubic

    def spy(problem: Problem):  # type: ignore[no-untyped-def]
        seen.append(_blas_threads())
        return real(problem)

    monkeypatch.setattr(planning, "plan_cubic", spy)
    problem = Problem.from_dict(
        {"start": {"x": 0, "y": 0}, "goal": {"x": 2, "y": 1}, "method": "cubic", "final_time": 4}
    )
    made = planning.plan(problem)
    assert made.method == "cubic" and seen == [{1}]
    assert min(_blas_threads()) >= 2
