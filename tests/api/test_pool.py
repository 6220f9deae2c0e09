"""The solver pool under uvloop, the event loop uvicorn picks when it is installed."""

from __future__ import annotations

import asyncio
import json
import math
import os
import signal

import pytest
import uvloop

from api.pool import SolverPool, WorkerLost
from planner import Problem

PROBLEM = Problem.from_dict(
    {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 5, "y": 5, "theta": 0},
        "method": "cubic",
        "final_time": 5.0,
        "samples": 10001,  # a response of about 1 MB: many times a pipe's buffer
    }
)

# A walled-off goal with heavy options: seconds of solving, so a 1 s deadline passes first.
SLOW = Problem.from_dict(
    {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 5, "y": 5, "theta": 0},
        "obstacles": [
            {"x": 5 + 1.6 * math.cos(a), "y": 5 + 1.6 * math.sin(a), "radius": 0.75}
            for a in [2 * math.pi * k / 12 for k in range(12)]
        ],
        "options": {"max_attempts": 20, "degree": 20, "disc_samples": 40, "max_wall_time": 600},
    }
)


@pytest.mark.slow
def test_large_answers_under_uvloop_leave_every_worker_alive():
    # uvloop makes the fds it watches non-blocking; a half-read answer used to be taken for
    # a dead worker (a 500 for the request, and a replacement process).
    async def main() -> tuple[int, int, list[int]]:
        pool = SolverPool(2, 8, (0,))
        await pool.start()
        try:
            bodies = await asyncio.gather(*(pool.run("plan", PROBLEM, 60) for _ in range(12)))
        finally:
            await pool.close()
        return pool.replaced, len(bodies), [len(json.loads(b)["trajectory"]["t"]) for b in bodies]

    replaced, answered, lengths = uvloop.run(main())
    assert replaced == 0
    assert answered == 12 and set(lengths) == {10001}


@pytest.mark.slow
def test_a_stopped_worker_is_replaced_at_the_deadline_and_the_loop_stays_free():
    # SIGSTOP freezes the worker mid-job; the deadline must still fire (the loop never waits
    # on a pipe), the frozen process be ended, and its replacement serve.
    async def main() -> tuple[str, int, bool]:
        pool = SolverPool(1, 8, (0,))
        await pool.start()
        try:
            (frozen,) = tuple(pool._all)
            job = asyncio.ensure_future(pool.run("plan", SLOW, 1.0))
            await asyncio.sleep(0.2)
            os.kill(frozen.process.pid, signal.SIGSTOP)
            ticks = 0
            while not job.done():  # the loop keeps running other work meanwhile
                ticks += 1
                await asyncio.sleep(0.05)
            outcome = type(job.exception()).__name__
            body = await pool.run("plan", PROBLEM, 60)  # waits for the replacement to warm
            served = json.loads(body)["status"] in ("feasible", "infeasible", "optimal")
            return outcome, ticks, served and not frozen.process.is_alive()
        finally:
            await pool.close()

    outcome, ticks, served = asyncio.run(main())
    assert outcome == "DeadlineExceeded"
    assert ticks >= 10  # about 0.8 s of 50 ms ticks while the worker was frozen
    assert served


def _head_of_queue(pool: SolverPool):
    """The idle worker the next job goes to."""
    return pool._idle._queue[0]


@pytest.mark.slow
def test_a_job_on_a_worker_that_dies_is_retried_once_on_a_live_one():
    # The job is in the worker's pipe when it dies (SIGSTOP holds it there, then SIGKILL):
    # what a request sent just after a solver process died meets.
    async def main() -> tuple[int, str, int]:
        pool = SolverPool(2, 8, (0,))
        await pool.start()
        try:
            doomed = _head_of_queue(pool)
            os.kill(doomed.process.pid, signal.SIGSTOP)
            job = asyncio.ensure_future(pool.run("plan", PROBLEM, 60))
            await asyncio.sleep(0.3)
            assert doomed.pending and not job.done()
            os.kill(doomed.process.pid, signal.SIGKILL)
            body = await job
            return (
                pool.replaced,
                json.loads(body)["method"],
                len(json.loads(body)["trajectory"]["t"]),
            )
        finally:
            await pool.close()

    replaced, method, samples = asyncio.run(main())
    assert (replaced, method, samples) == (1, "cubic", 10001)


@pytest.mark.slow
def test_a_job_whose_retry_dies_too_is_worker_lost_not_job_failed():
    async def main() -> tuple[str, int]:
        pool = SolverPool(2, 8, (0,))
        await pool.start()
        try:
            workers = list(pool._idle._queue)
            for w in workers:
                os.kill(w.process.pid, signal.SIGSTOP)
            job = asyncio.ensure_future(pool.run("plan", PROBLEM, 60))
            for w in workers:  # the first holds the job, then the retry's
                await asyncio.sleep(0.3)
                assert w.pending and not job.done()
                os.kill(w.process.pid, signal.SIGKILL)
            with pytest.raises(WorkerLost):
                await job
            return type(job.exception()).__name__, pool.replaced
        finally:
            await pool.close()

    name, replaced = asyncio.run(main())
    assert (name, replaced) == ("WorkerLost", 2)
