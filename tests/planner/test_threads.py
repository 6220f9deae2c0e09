"""One BLAS thread while the planner works (planner.threads)."""

from __future__ import annotations

import threading

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from planner import Problem, planning
from planner.threads import single_blas_thread


def _blas_threads() -> set[int]:
    return {info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"}


@pytest.fixture
def two_blas_threads():  # type: ignore[no-untyped-def]
    """BLAS at two threads for the test (whatever the machine's default), restored after."""
    if not _blas_threads():
        pytest.skip("numpy is linked to no BLAS that threadpoolctl knows")
    with threadpool_limits(limits=2, user_api="blas"):
        yield


@pytest.mark.usefixtures("two_blas_threads")
def test_nested_calls_share_one_limit_and_the_outermost_restores_it() -> None:
    with single_blas_thread():
        assert _blas_threads() == {1}
        with single_blas_thread():
            assert _blas_threads() == {1}
        assert _blas_threads() == {1}  # the inner exit leaves the outer's limit
    assert _blas_threads() == {2}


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
    assert _blas_threads() == {2}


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
    assert _blas_threads() == {2}
