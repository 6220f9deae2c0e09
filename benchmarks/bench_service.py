"""Loopback load benchmark of the HTTP service, with in-process baselines from the same run.

Run: ``python benchmarks/bench_service.py`` (needs ``pip install -e '.[bench]'``).

For 1 and 2 solver processes, and 1-disc and 10-disc problems: p50 and p99 latency and
throughput for 1, 4 and 16 concurrent clients, the median in-process ``plan()`` time measured
in this process, and the HTTP overhead: from one synchronous client (as ``PlannerClient``
is), the median over requests of each request's latency minus the server's own ``plan()``
time for it (``solver.wall_time_ms``), so it holds everything but planning: HTTP,
validation, JSON, the pipe to the solver process, and the client.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.scenes import named_scenes
from planner import Problem, plan
from uniplan.loopback import LoopbackServer


def _in_process_ms(data: dict, repeats: int) -> float:
    problem = Problem.from_dict(data)
    plan(problem)
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        plan(problem)
        times.append(1e3 * (time.perf_counter() - began))
    return statistics.median(times)


async def _load(
    url: str, data: dict, clients: int, requests: int
) -> tuple[list[float], float, int]:
    latencies: list[float] = []
    failures = 0
    queue: asyncio.Queue[int] = asyncio.Queue()
    for i in range(requests):
        queue.put_nowait(i)

    async def client_loop(http: httpx.AsyncClient) -> None:
        nonlocal failures
        while not queue.empty():
            queue.get_nowait()
            began = time.perf_counter()
            response = await http.post("/v1/plans", json=data)
            latencies.append(1e3 * (time.perf_counter() - began))
            failures += response.status_code != 200

    began = time.perf_counter()
    async with httpx.AsyncClient(
        base_url=url, timeout=120, limits=httpx.Limits(max_connections=clients)
    ) as http:
        await http.post("/v1/plans", json=data)  # warm the connection and the shape
        began = time.perf_counter()
        await asyncio.gather(*(client_loop(http) for _ in range(clients)))
    return latencies, requests / (time.perf_counter() - began), failures


def _overhead_ms(url: str, data: dict, requests: int) -> float:
    """Median of latency minus the server's own plan() time, one synchronous client (as
    :class:`api.client.PlannerClient` is), ms."""
    overheads = []
    with httpx.Client(base_url=url, timeout=120) as http:
        http.post("/v1/plans", json=data)
        for _ in range(requests):
            began = time.perf_counter()
            response = http.post("/v1/plans", json=data)
            latency = 1e3 * (time.perf_counter() - began)
            overheads.append(latency - response.json()["solver"]["wall_time_ms"])
    return float(np.median(overheads))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=80, help="requests per measurement")
    args = parser.parse_args()
    scenes = named_scenes()
    problems = {"1 disc": scenes["seed + 1 disc"], "10 discs": scenes["10 discs"]}
    print(
        "| workers | problem | clients | p50 ms | p99 ms | req/s | errors | in-process ms "
        "| p50 - in-process ms | HTTP overhead ms |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for workers in (1, 2):
        with LoopbackServer(workers=str(workers), queue="256", warm_slots="0,1,12") as server:
            for name, data in problems.items():
                baseline = _in_process_ms(data, 20)
                for clients in (1, 4, 16):
                    lat, rate, errors = asyncio.run(_load(server.url, data, clients, args.requests))
                    p50 = float(np.percentile(lat, 50))
                    p99 = float(np.percentile(lat, 99))
                    gap, overhead = "", ""
                    if clients == 1:
                        gap = f"{p50 - baseline:.1f}"
                        overhead = f"{_overhead_ms(server.url, data, args.requests):.1f}"
                    print(
                        f"| {workers} | {name} | {clients} | {p50:.1f} | {p99:.1f} | "
                        f"{rate:.0f} | {errors} | {baseline:.1f} | {gap} | {overhead} |"
                    )
                    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
