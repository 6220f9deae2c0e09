"""The batch runner: many scenarios, several methods, on local processes, Dask or a service.

Each (scenario, method) pair is one *task*; its outcome is one *record*, a JSON object
written as a line of the output file as soon as the task finishes:

==========================  ==========================================================
``suite``, ``scenario``     the scenario's suite and id
``method``                  ``optimal``, ``seed`` or ``cubic``
``status``                  a Plan status, or ``invalid`` (the problem was refused),
                            ``error`` (the planner raised) or ``timeout`` (the service's
                            deadline passed)
``cost``, ``cost_effort``   total and effort part of the plan's cost (null without a plan)
``final_time``              s
``certified_clearance``     the proven clearance bound, m; null without obstacles
``iterations``              Ipopt iterations (null for the closed-form cubic)
``wall_time_ms``            the task's wall time as the runner saw it, ms
``solve_ms``                the planner's own ``solver.wall_time_ms``, ms
``build_ms``                of which building a solver (the first plan of its shape in
                            each worker process), ms
``cubic_cost``              the closed-form cubic's cost at the plan's final time
``worker``                  where it ran (``host:pid``, Dask worker address, or the URL)
``error``                   the message, for ``invalid`` and ``error``
``flat_outputs``            the plan's exact curve, so plots need no re-solve (null for a
                            plan of several pieces or with turns in place)
``phases``                  the plan's phases (drive pieces and turns in place)
``pieces``, ``turns``       how many drive pieces and turns in place the plan has
``problem``                 the scenario's Problem JSON, so a record stands alone
``problem_sha256``          digest of the problem, to resume safely
==========================  ==========================================================

The same suite gives the same status, cost and final time on every backend: each task is a
fresh ``plan()`` call with no warm start, and only wall times and workers differ.

Resuming: records already in the output file are skipped, matched by (scenario, method) and
the problem's digest; a torn last line (a run killed mid-write) is dropped, and a whole
last record without its newline gets one before the next is appended. ``Ctrl-C`` stops
scheduling, keeps every record that finished, and leaves the file ready to resume. A run
locks its output file, so a second runner on the same file refuses instead of running
every task again.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import hashlib
import json
import logging
import math
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Generator, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np

from uniplan.suites import SUITES, Scenario

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]

METHODS = ("optimal", "seed", "cubic")
STOP_GRACE_S = 30.0  # how long a stopped run waits for its running tasks, s
SUCCESS = ("optimal", "feasible")
Record = dict[str, Any]


@dataclass(frozen=True)
class Task:
    """One scenario planned with one method."""

    suite: str
    scenario: str
    method: str
    problem: dict[str, Any]

    @property
    def key(self) -> tuple[str, str]:
        return self.scenario, self.method


def problem_digest(problem: dict[str, Any]) -> str:
    """SHA-256 of the problem's canonical JSON (sorted keys, no spaces)."""
    canonical = json.dumps(problem, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def tasks_for(scenarios: Iterable[Scenario], methods: Sequence[str]) -> list[Task]:
    """Every scenario with every method, in file order; a method named twice runs once."""
    unique = list(dict.fromkeys(methods))
    return [Task(s.suite, s.id, m, s.problem) for s in scenarios for m in unique]


def _record(
    task: Task,
    worker: str,
    wall_time_ms: float,
    plan: dict[str, Any] | None = None,
    cubic: dict[str, Any] | None = None,
    status: str | None = None,
    error: str | None = None,
) -> Record:
    clearance = (plan or {}).get("clearance")
    solver = (plan or {}).get("solver")
    return {
        "suite": task.suite,
        "scenario": task.scenario,
        "method": task.method,
        "status": status or (plan or {}).get("status", "error"),
        "cost": None if plan is None else plan["cost"]["total"],
        "cost_effort": None if plan is None else plan["cost"]["effort"],
        "final_time": None if plan is None else plan["final_time"],
        "certified_clearance": None if not clearance else clearance["certified_lower_bound"],
        "iterations": None if not solver else solver["iterations"],
        "wall_time_ms": wall_time_ms,
        "solve_ms": None if not solver else solver["wall_time_ms"],
        "build_ms": None if not solver else solver.get("build_time_ms"),
        "cubic_cost": None if cubic is None else cubic["cost"]["total"],
        "worker": worker,
        "error": error,
        "flat_outputs": None if plan is None else plan["flat_outputs"],
        "phases": None if plan is None else plan.get("phases"),
        "pieces": None if plan is None else _count(plan, "drive"),
        "turns": None if plan is None else _count(plan, "turn"),
        "problem": task.problem,
        "problem_sha256": problem_digest(task.problem),
    }


def plan_of(record: Record) -> dict[str, Any]:
    """The parts of a Plan JSON that a record keeps (enough to draw the curve)."""
    clearance = record.get("certified_clearance")
    return {
        "method": record["method"],
        "status": record["status"],
        "final_time": record["final_time"],
        "cost": {"total": record["cost"], "effort": record.get("cost_effort")},
        "flat_outputs": record["flat_outputs"],
        "phases": record.get("phases"),
        "clearance": None if clearance is None else {"certified_lower_bound": clearance},
    }


def _count(plan: dict[str, Any], kind: str) -> int:
    """Phases of one kind in a Plan JSON: drive pieces, or turns in place."""
    return sum(1 for phase in plan.get("phases") or [] if phase.get("kind") == kind)


def _with_method(problem: dict[str, Any], method: str) -> dict[str, Any]:
    # The trajectory samples are not recorded: keep them few.
    return {**problem, "method": method, "samples": 2}


def _cubic_at(problem: dict[str, Any], final_time: float) -> dict[str, Any]:
    """The cubic baseline's problem at a plan's final time."""
    return {**_with_method(problem, "cubic"), "final_time": final_time}


def run_task(task: Task, worker: str | None = None) -> Record:
    """Plan one task in this process and return its record; never raises.

    The cubic baseline is planned at the plan's final time for the cost ratio.
    """
    from planner import InvalidProblem, Problem, plan

    worker = worker or f"{socket.gethostname()}:{os.getpid()}"
    began = time.perf_counter()
    try:
        result = plan(Problem.from_dict(_with_method(task.problem, task.method)))
        elapsed = 1e3 * (time.perf_counter() - began)
    except InvalidProblem as exc:
        message = "; ".join(f"{e.field}: {e.message}" for e in exc.errors)
        return _record(task, worker, _ms(began), status="invalid", error=message)
    except Exception as exc:  # a broken scenario is recorded; the batch goes on
        return _record(
            task, worker, _ms(began), status="error", error=f"{type(exc).__name__}: {exc}"
        )
    try:  # the yardstick: if it fails, the plan is still recorded, with no cubic cost
        cubic = plan(Problem.from_dict(_cubic_at(task.problem, result.final_time))).to_dict()
    except Exception:
        cubic = None
    return _record(task, worker, elapsed, result.to_dict(), cubic)


def _ms(began: float) -> float:
    return 1e3 * (time.perf_counter() - began)


# --- backends ------------------------------------------------------------------------------


class Backend(Protocol):
    """Runs tasks and yields their records as they finish (in any order).

    Closing the iterator early (the runner does on ``Ctrl-C``) cancels the tasks not yet
    started; a backend whose running tasks can still finish puts their records in
    ``finished_after_stop``.
    """

    finished_after_stop: list[Record]

    def run(self, tasks: Sequence[Task]) -> Generator[Record, None, None]: ...


def _worker_init() -> None:
    # Ctrl-C goes to the parent, which stops scheduling and lets running tasks finish.
    # Solvers are built on first use and kept for the life of the process.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()


#: prctl(2) option: the signal the kernel sends this process when its parent dies.
PR_SET_PDEATHSIG = 1
PARENT_POLL_S = 1.0  # how often a worker without prctl checks its parent, s


def _die_with_parent() -> None:
    """End this worker when its runner dies, even by SIGKILL, which gives the runner no
    chance to stop its pool: a busy worker would otherwise solve on, holding its memory.

    On Linux the kernel does it (``PR_SET_PDEATHSIG``; it fires when the thread that spawned
    the worker ends, which for the pool is the runner's thread, alive for the whole batch).
    Elsewhere a daemon thread polls the parent's pid.
    """
    parent = multiprocessing.parent_process()
    expected = parent.pid if parent is not None else os.getppid()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
        if armed:
            if os.getppid() != expected:  # the runner died before the signal was armed
                os._exit(1)
            return
    threading.Thread(target=_watch_parent, args=(expected,), daemon=True).start()


def _watch_parent(expected: int) -> None:
    """Exit the process once its parent is no longer ``expected`` (it died; we were
    reparented)."""
    while os.getppid() == expected:
        time.sleep(PARENT_POLL_S)
    os._exit(1)  # not sys.exit: this is not the main thread, and nothing is left to flush


class ProcessBackend:
    """A pool of local processes, one per core by default, each building its solvers once."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.finished_after_stop: list[Record] = []

    def run(self, tasks: Sequence[Task]) -> Generator[Record, None, None]:
        context = multiprocessing.get_context("spawn")  # CasADi and fork do not mix
        executor = concurrent.futures.ProcessPoolExecutor(
            self.workers, mp_context=context, initializer=_worker_init
        )
        try:
            futures = [executor.submit(run_task, task) for task in tasks]
            yield from _stream(futures, self.finished_after_stop)
        finally:
            executor.shutdown(wait=False, cancel_futures=True)


def _stream(
    futures: list[concurrent.futures.Future[Record]], finished_after_stop: list[Record]
) -> Generator[Record, None, None]:
    """Records of futures as they complete; when stopped, cancel what has not started and
    wait (a bounded time) for what is running, collecting it in ``finished_after_stop``."""
    yielded: set[concurrent.futures.Future[Record]] = set()
    try:
        for future in concurrent.futures.as_completed(futures):
            yielded.add(future)
            yield future.result()
    except (KeyboardInterrupt, GeneratorExit):
        for future in futures:
            future.cancel()
        running = [f for f in futures if f not in yielded and not f.cancelled()]
        done, _ = concurrent.futures.wait(running, timeout=STOP_GRACE_S)
        finished_after_stop.extend(f.result() for f in done if f.exception() is None)
        raise


def _run_on_dask_worker(task: Task) -> Record:
    from distributed import get_worker

    return run_task(task, worker=get_worker().address)


class DaskBackend:
    """Tasks on a ``dask.distributed`` cluster: ``"tcp://host:port"``, or ``"local"`` for a
    ``LocalCluster`` of one single-threaded worker process per core."""

    def __init__(self, scheduler: str) -> None:
        self.scheduler = scheduler
        self.finished_after_stop: list[Record] = []

    def run(self, tasks: Sequence[Task]) -> Generator[Record, None, None]:
        from distributed import Client, LocalCluster, as_completed

        cluster = None
        if self.scheduler == "local":
            # Worker processes inherit an ignored SIGINT, so Ctrl-C reaches only this process,
            # which stops the batch cleanly, instead of every worker raising in its threads.
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                cluster = LocalCluster(
                    n_workers=os.cpu_count() or 1,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,  # not a warning per task cancelled by Ctrl-C
                )
            finally:
                signal.signal(signal.SIGINT, previous)
        client = Client(cluster if cluster is not None else self.scheduler)
        futures = client.map(_run_on_dask_worker, list(tasks), pure=False)
        yielded = set()
        try:
            for future in as_completed(futures):
                yielded.add(future.key)
                yield future.result()
        except (KeyboardInterrupt, GeneratorExit):
            # Keep what already finished; the rest is cancelled (running tasks included: Dask
            # does not report which are running) and runs again on resume.
            self.finished_after_stop.extend(
                f.result() for f in futures if f.key not in yielded and f.status == "finished"
            )
            client.cancel(futures)
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


#: How much longer than a request's deadline the client waits for the service's answer, s:
#: the service's own 504 (recorded as ``timeout``) should arrive before the client gives up.
CLIENT_GRACE_S = 10.0


class ServiceBackend:
    """Tasks sent to a running service through :class:`api.client.PlannerClient`.

    ``request_timeout`` (s) is sent as each request's ``timeout_s``, the service's deadline
    for it (which the service caps at its ``UNIPLAN_MAX_TIMEOUT_S``); the client then waits
    that long plus :data:`CLIENT_GRACE_S`. Without it the service's default deadline applies
    and the client waits ``timeout``.
    """

    def __init__(
        self,
        url: str,
        jobs: int = 2,
        api_key: str | None = None,
        timeout: float = 60.0,
        request_timeout: float | None = None,
    ) -> None:
        self.url, self.jobs, self.api_key = url, jobs, api_key
        self.request_timeout = request_timeout
        self.timeout = timeout if request_timeout is None else request_timeout + CLIENT_GRACE_S
        self.finished_after_stop: list[Record] = []

    def _body(self, problem: dict[str, Any]) -> dict[str, Any]:
        # The deadline goes in the request only: the record's problem (and digest) stay
        # the scenario's, so a rerun with another --timeout still resumes.
        if self.request_timeout is None:
            return problem
        return {**problem, "timeout_s": self.request_timeout}

    def _run_one(self, client: Any, task: Task) -> Record:
        from api.client import (
            DeadlineExceededError,
            InvalidProblemError,
            PlannerError,
            ServerError,
        )

        began = time.perf_counter()
        try:
            body = self._body(_with_method(task.problem, task.method))
            plan = client.plan(body).model_dump(mode="json")
            elapsed = _ms(began)
        except InvalidProblemError as exc:
            message = "; ".join(f"{e.field}: {e.message}" for e in exc.errors) or str(exc)
            return _record(task, self.url, _ms(began), status="invalid", error=message)
        except DeadlineExceededError as exc:
            return _record(task, self.url, _ms(began), status="timeout", error=str(exc))
        except ServerError as exc:  # the planner broke down on this scenario, in the service
            return _record(task, self.url, _ms(began), status="error", error=str(exc))
        except PlannerError as exc:
            # Unreachable, unauthorised or overloaded: a fact about the service, not about
            # the scenario. Nothing is recorded; the batch stops and a rerun resumes.
            raise ServiceUnavailable(f"{self.url}: {exc}") from exc
        try:
            cubic = client.plan(self._body(_cubic_at(task.problem, plan["final_time"])))
            cubic_json = cubic.model_dump(mode="json")
        except PlannerError:
            cubic_json = None
        return _record(task, self.url, elapsed, plan, cubic_json)

    def run(self, tasks: Sequence[Task]) -> Generator[Record, None, None]:
        from api.client import PlannerClient

        client = PlannerClient(self.url, api_key=self.api_key, timeout=self.timeout)
        executor = concurrent.futures.ThreadPoolExecutor(self.jobs)
        try:
            futures = [executor.submit(self._run_one, client, task) for task in tasks]
            yield from _stream(futures, self.finished_after_stop)
        finally:
            executor.shutdown(wait=True, cancel_futures=True)
            client.close()


# --- the output file -----------------------------------------------------------------------


class ServiceUnavailable(RuntimeError):
    """The service backend cannot reach, or may not use, the service: the batch stops."""


class RecordsMismatch(ValueError):
    """The output file holds records of other problems under the same scenario ids."""


class RecordsFileError(ValueError):
    """A records file with a line that is not a record; the message names the line."""


class OutputInUse(RuntimeError):
    """Another runner holds the records file: two runners would each run every task."""


def _lock(handle: IO[str], path: Path) -> None:
    """Take the records file for this runner, for as long as ``handle`` is open.

    An advisory ``flock`` on the file itself: it goes with the open file, so a runner that
    dies (even by SIGKILL) releases it, and no stale lock file is left to clean up.

    Raises
    ------
    OutputInUse
        If another runner holds it.
    """
    if fcntl is None:  # not POSIX: no lock, as before
        return
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise OutputInUse(
            f"{path} is in use by another runner; wait for it to finish, or write to another file"
        ) from None


#: Fields every record has (the summary and the resume read them).
RECORD_KEYS = ("suite", "scenario", "method", "status", "wall_time_ms")


def _as_record(line: bytes) -> Record | None:
    try:
        record = json.loads(line)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    if not isinstance(record, dict) or any(key not in record for key in RECORD_KEYS):
        return None
    return record


def read_records(path: Path, repair: bool = False) -> list[Record]:
    """Records of a JSON Lines file.

    Only the last line can be torn (a run killed while writing it): one without a newline
    that is not a record is dropped, and cut from the file when ``repair`` is true (the runner
    does so before it appends). A last line without a newline that is a whole record is kept,
    and ``repair`` gives it its newline, so that the next record starts a line of its own.
    Blank lines are skipped.

    Raises
    ------
    RecordsFileError
        On any other line that is not a record (not JSON, or missing a field of
        :data:`RECORD_KEYS`), naming it; nothing is cut.
    """
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.splitlines(keepends=True)
    records: list[Record] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        record = _as_record(line)
        if record is not None:
            records.append(record)
            if repair and number == len(lines) and not line.endswith(b"\n"):
                with path.open("ab") as handle:
                    handle.write(b"\n")
            continue
        if number == len(lines) and not line.endswith(b"\n"):  # torn
            if repair:
                with path.open("r+b") as handle:
                    handle.truncate(len(data) - len(line))
            break
        raise RecordsFileError(
            f"{path}:{number}: not a record (a JSON object with {', '.join(RECORD_KEYS)})"
        )
    return records


def pending_tasks(tasks: Sequence[Task], done: Sequence[Record]) -> list[Task]:
    """Tasks with no record yet.

    Raises
    ------
    RecordsMismatch
        If a record has a task's key but another problem's digest.
    """
    finished = {(r["scenario"], r["method"]): r.get("problem_sha256") for r in done}
    todo = []
    for task in tasks:
        if task.key not in finished:
            todo.append(task)
        elif finished[task.key] != problem_digest(task.problem):
            raise RecordsMismatch(
                f"the output already holds {task.scenario!r} ({task.method}) for another "
                "problem; write to another file"
            )
    return todo


@dataclass
class BatchOutcome:
    """What a run did: records written now, tasks skipped as already done, and whether it
    was interrupted; ``records`` is the file's content afterwards (those read, then those
    written), so a caller need not read it again."""

    written: list[Record]
    skipped: int
    interrupted: bool
    records: list[Record]


def run_batch(
    tasks: Sequence[Task],
    output: Path,
    backend: Backend,
    progress: bool = True,
    on_record: Callable[[Record], None] | None = None,
) -> BatchOutcome:
    """Run the tasks that ``output`` has no record of, appending a line per finished task.

    Each line is flushed and synced as soon as its task finishes, so a crash or ``Ctrl-C``
    loses at most the tasks still running. The file is locked for the run.

    Raises
    ------
    OutputInUse
        If another runner is writing to ``output``.
    RecordsFileError, RecordsMismatch
        See :func:`read_records` and :func:`pending_tasks`.
    """
    with output.open("a") as handle:
        _lock(handle, output)  # before reading: what is done must not change under us
        done = read_records(output, repair=True)
        todo = pending_tasks(tasks, done)
        written: list[Record] = []
        interrupted = False
        bar = _progress(len(todo), progress)

        def keep(record: Record) -> None:
            handle.write(json.dumps(record, separators=(",", ":")) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
            written.append(record)
            if bar is not None:
                bar.update(1)
            if on_record is not None:
                on_record(record)

        records = backend.run(todo)
        try:
            for record in records:
                keep(record)
        except KeyboardInterrupt:
            interrupted = True
            records.close()  # cancels what has not started; running tasks may still finish
            for record in backend.finished_after_stop:
                keep(record)
        finally:
            if bar is not None:
                bar.close()
    return BatchOutcome(written, len(tasks) - len(todo), interrupted, done + written)


def _progress(total: int, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # the bar is an optional extra
        return None
    return tqdm(total=total, unit="plan", smoothing=0.1)


# --- the summary ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SummaryRow:
    """Statistics of one (suite, method) group.

    ``success`` is the share of ``optimal`` and ``feasible`` records; times are over every
    record that reached the planner (not ``invalid``), ms, and ``warm_median_ms`` the median
    of those less each record's solver builds (``build_ms``); ``cost_ratio`` is the median of
    cost / cubic cost over every record with a plan, whatever its status (the cubic itself
    ignores discs and heading at rest, so it is a yardstick, not a rival).
    """

    suite: str
    method: str
    count: int
    success: float
    median_ms: float | None
    p95_ms: float | None
    warm_median_ms: float | None
    cost_ratio: float | None
    statuses: dict[str, int]


def _group_order(suite: str, method: str) -> tuple[bool, int, str, int]:
    known = list(SUITES)
    rank = known.index(suite) if suite in known else len(known)
    return suite == "all", rank, suite, METHODS.index(method) if method in METHODS else 9


def record_order(record: Record) -> tuple[tuple[bool, int, str, int], str]:
    """Sort key of records: suites in :data:`~uniplan.suites.SUITES` order, methods in
    :data:`METHODS` order, then scenario id."""
    return _group_order(record["suite"], record["method"]), record["scenario"]


def summarise(records: Iterable[Record]) -> list[SummaryRow]:
    """One row per (suite, method), suites in :data:`~uniplan.suites.SUITES` order, then one
    ``all`` row per method."""
    groups: dict[tuple[str, str], list[Record]] = {}
    for record in records:
        groups.setdefault((record["suite"], record["method"]), []).append(record)
        groups.setdefault(("all", record["method"]), []).append(record)
    ordered = sorted(groups.items(), key=lambda item: _group_order(*item[0]))
    return [_row(suite, method, group) for (suite, method), group in ordered]


def _row(suite: str, method: str, records: list[Record]) -> SummaryRow:
    reached = [r for r in records if r["status"] != "invalid"]
    times = [r["wall_time_ms"] for r in reached]
    warm = [r["wall_time_ms"] - (r.get("build_ms") or 0.0) for r in reached]
    ratios = [
        r["cost"] / r["cubic_cost"]
        for r in records
        if r["cost"] is not None and r.get("cubic_cost") and r["cubic_cost"] > 0
    ]
    statuses: dict[str, int] = {}
    for r in records:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return SummaryRow(
        suite=suite,
        method=method,
        count=len(records),
        success=sum(r["status"] in SUCCESS for r in records) / len(records),
        median_ms=float(np.median(times)) if times else None,
        p95_ms=float(np.percentile(times, 95)) if times else None,
        warm_median_ms=float(np.median(warm)) if warm else None,
        cost_ratio=float(np.median(ratios)) if ratios else None,
        statuses=statuses,
    )


def _fmt(value: float | None, pattern: str) -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, pattern)


def summary_table(rows: Sequence[SummaryRow]) -> str:
    """The summary as a Markdown table."""
    lines = [
        "| suite | method | scenarios | success | median ms | p95 ms | median ms without builds "
        "| cost / cubic | statuses |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(row.statuses.items()))
        lines.append(
            f"| {row.suite} | {row.method} | {row.count} | {row.success:.0%} | "
            f"{_fmt(row.median_ms, '.1f')} | {_fmt(row.p95_ms, '.1f')} | "
            f"{_fmt(row.warm_median_ms, '.1f')} | "
            f"{_fmt(row.cost_ratio, '.3f')} | {statuses} |"
        )
    return "\n".join(lines)
