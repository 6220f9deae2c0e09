"""A pool of solver processes with bounded queueing and enforced deadlines.

Why processes: a CasADi solver must never be called from two threads at once, and Ipopt's
linear solver serialises on a process-wide lock, so threads do not scale; and a thread cannot
be stopped, so a hard deadline needs a process that can be ended. Each worker holds its own
warm solvers (built before it reports ready). A job past its deadline gets its worker
terminated; a replacement starts and warms up while the others serve.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import multiprocessing as mp
import threading
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

from api import worker
from planner.problem import Problem
from planner.tracking import RolloutRequest

log = logging.getLogger("uniplan.pool")

#: What a worker plans: a problem or a rollout request, already validated.
Job = Problem | RolloutRequest


class Overloaded(Exception):
    """Every worker is busy and the queue is full."""


class DeadlineExceeded(Exception):
    """The job did not finish before its deadline."""


class JobFailed(Exception):
    """The worker hit an unexpected error (its name only; details are in the logs)."""


class WorkerLost(Exception):
    """The worker died with the job, and so did the one it was retried on."""


class _Died(Exception):
    """The job's worker died (or could not be reached) before it answered."""


@dataclass(eq=False)
class _Worker:
    process: BaseProcess
    conn: Connection
    ready: asyncio.Future[None]
    pending: dict[int, asyncio.Future[tuple[str, Any]]] = field(default_factory=dict)
    started: float = field(default_factory=time.monotonic)


class SolverPool:
    """``await pool.run("plan", problem, timeout)``; see the module docstring.

    Parameters
    ----------
    workers : int
        Solver processes.
    queue : int
        Requests allowed to wait for a free worker; one more gets :class:`Overloaded`.
    warm_slots : tuple of int
        Disc slot counts each worker builds solvers for before it serves.
    """

    def __init__(self, workers: int, queue: int, warm_slots: tuple[int, ...]) -> None:
        self.size = workers
        self.queue_limit = queue
        self.warm_slots = warm_slots
        self._context = mp.get_context("spawn")
        self._idle: asyncio.Queue[_Worker] = asyncio.Queue()
        self._all: set[_Worker] = set()
        self._waiting = 0
        self._ids = itertools.count()
        self._closed = False
        self.replaced = 0

    # -- lifecycle ------------------------------------------------------------------------

    async def start(self) -> None:
        """Start every worker and wait until all are warm."""
        workers = [self._spawn() for _ in range(self.size)]
        await asyncio.gather(*(w.ready for w in workers))

    async def close(self) -> None:
        self._closed = True
        for w in list(self._all):
            self._stop(w)

    @property
    def ready_workers(self) -> int:
        return sum(1 for w in self._all if w.ready.done() and not w.ready.exception())

    @property
    def busy(self) -> int:
        return len(self._all) - self._idle.qsize()

    def _spawn(self) -> _Worker:
        loop = asyncio.get_running_loop()
        parent, child = self._context.Pipe()
        process = self._context.Process(
            target=worker.serve,
            args=(child, self.warm_slots),
            daemon=True,
            name="uniplan-solver",
        )
        process.start()
        child.close()
        w = _Worker(process, parent, loop.create_future())
        self._all.add(w)
        threading.Thread(
            target=self._read, args=(w, loop), daemon=True, name=f"uniplan-reader-{process.pid}"
        ).start()
        return w

    def _read(self, w: _Worker, loop: asyncio.AbstractEventLoop) -> None:
        """Read a worker's messages, in a thread of its own, and hand each to the loop.

        Blocking reads in a thread: the event loop never waits on a pipe (a worker stopped
        mid-message cannot freeze it), and the pipe stays blocking whatever the loop does
        with fds it watches (uvloop makes them non-blocking, and a half-read answer was
        once taken for a dead worker). The thread alone closes the pipe, once the worker
        has gone, so its fd cannot be reused under a read in progress.
        """
        while True:
            try:
                message = w.conn.recv()
            except (EOFError, OSError):
                message = None
            if message is None:
                w.conn.close()
            try:
                loop.call_soon_threadsafe(self._on_message, w, message)
            except RuntimeError:  # the loop has closed: the pool is gone
                return
            if message is None:
                return

    def _stop(self, w: _Worker) -> None:
        """End a worker; its reader thread sees the pipe close and closes its end."""
        if w.process.is_alive():
            w.process.terminate()
            w.process.join(timeout=2)
            if w.process.is_alive():
                w.process.kill()
        self._all.discard(w)
        for future in w.pending.values():
            if not future.done():
                future.set_exception(_Died())

    def _on_message(self, w: _Worker, message: Any) -> None:
        if message is None:  # the pipe closed
            if w in self._all:  # not stopped by us: it died
                self._on_death(w)
            return
        if w not in self._all:
            return  # a late answer from a worker already stopped
        if message[0] == "ready":
            log.info("solver process %s ready after %.1f s of warm-up", message[1], message[2])
            if not w.ready.done():
                w.ready.set_result(None)
            self._idle.put_nowait(w)
            return
        job_id, outcome, body = message
        future = w.pending.pop(job_id, None)
        if future is not None and not future.done():
            future.set_result((outcome, body))

    def _on_death(self, w: _Worker) -> None:
        log.error("solver process %s died", w.process.pid)
        self._stop(w)
        if not w.ready.done():
            w.ready.set_exception(JobFailed("solver process died during warm-up"))
        if not self._closed:
            self._replace()

    def _replace(self) -> None:
        self.replaced += 1
        self._spawn()  # joins the idle queue once warm

    # -- jobs -----------------------------------------------------------------------------

    async def run(self, kind: str, job: Job, timeout: float) -> Any:
        """Run a job on a free worker within ``timeout`` seconds (waiting included).

        ``job`` is a validated problem (kind ``"plan"``) or rollout request (``"rollout"``),
        pickled to the worker, which plans it as it is. A job whose worker dies under it is
        run once more on another (a worker may die of its own, and a request sent just then
        is not to blame); if that one dies too, :class:`WorkerLost`.
        """
        deadline = time.monotonic() + timeout
        try:
            return await self._run_once(kind, job, timeout)
        except _Died:
            log.warning("retrying a %s job: its solver process died", kind)
        try:
            return await self._run_once(kind, job, max(0.0, deadline - time.monotonic()))
        except _Died:
            raise WorkerLost() from None

    async def _run_once(self, kind: str, job: Job, timeout: float) -> Any:
        """One try of :meth:`run`; :class:`_Died` if the worker died first."""
        if self._idle.empty() and self._waiting >= self.queue_limit:
            raise Overloaded()
        deadline = time.monotonic() + timeout
        self._waiting += 1
        try:
            w = await asyncio.wait_for(self._idle.get(), timeout)
        except TimeoutError as exc:
            raise DeadlineExceeded() from exc
        finally:
            self._waiting -= 1
        if w in self._all and not w.process.is_alive():  # dead, its reader not told yet
            self._on_death(w)
        if w not in self._all:  # stopped while idle
            return await self._run_once(kind, job, max(0.0, deadline - time.monotonic()))
        if deadline - time.monotonic() <= 0:  # spent waiting: give the worker back unharmed
            self._idle.put_nowait(w)
            raise DeadlineExceeded()
        job_id = next(self._ids)
        future: asyncio.Future[tuple[str, Any]] = asyncio.get_running_loop().create_future()
        w.pending[job_id] = future
        try:
            w.conn.send((job_id, kind, job, deadline - time.monotonic()))
            outcome, body = await asyncio.wait_for(future, max(0.0, deadline - time.monotonic()))
        except TimeoutError as exc:
            log.warning(
                "job %s passed its deadline: replacing solver process %s", job_id, w.process.pid
            )
            self._stop(w)
            self._replace()
            raise DeadlineExceeded() from exc
        except (OSError, EOFError) as exc:  # the pipe broke: the worker is gone
            if w in self._all:
                self._on_death(w)
            raise _Died() from exc
        finally:
            w.pending.pop(job_id, None)
        if w in self._all:
            self._idle.put_nowait(w)
        if outcome == "ok":
            return body
        raise JobFailed(str(body))
