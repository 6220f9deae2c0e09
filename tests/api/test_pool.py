"""The solver pool under uvloop, the event loop uvicorn picks when it is installed."""

from __future__ import annotations

import asyncio
import json

import uvloop

from api.pool import SolverPool

PROBLEM = {
    "start": {"x": 0, "y": 0, "theta": 0},
    "goal": {"x": 5, "y": 5, "theta": 0},
    "method": "cubic",
    "final_time": 5.0,
    "samples": 10001,  # a response of about 1 MB: many times a pipe's buffer
}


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
