"""A solver process: holds its own warm solvers and answers one job at a time.

Run by :class:`api.pool.SolverPool` with the ``spawn`` start method. Messages on its pipe:
``(job_id, kind, job, seconds)`` in, where ``job`` is a validated :class:`planner.Problem`
(kind ``"plan"``) or :class:`planner.RolloutRequest` (kind ``"rollout"``), planned as it is,
and ``seconds`` is what is left of the request's deadline;
``(job_id, outcome, body)`` out, where ``outcome`` is ``"ok"`` (body: the response's JSON
bytes) or ``"error"`` (body: a short message, never a traceback).
"""

from __future__ import annotations

import json
import logging
import os
import signal
from multiprocessing.connection import Connection
from typing import Any

import pydantic_core

log = logging.getLogger("uniplan.worker")


def encode(body: Any) -> bytes:
    """The response body as JSON bytes, encoded here, off the server's event loop.

    pydantic-core's encoder, for its speed on a plan (docs/tuning.md); it writes the same
    shortest round-trip floats as the standard library's. JSON is strict: a NaN or an
    infinity is a bug, not data, so the standard encoder raises on it instead.
    """
    encoded = pydantic_core.to_json(body)
    if b"NaN" in encoded or b"Infinity" in encoded:
        json.dumps(body, allow_nan=False)  # ValueError if a number is not finite
    return encoded


#: The share of a request's remaining deadline after which a plan starts no new solve: it
#: then answers with status ``timeout`` and its best attempt, leaving the rest of the deadline
#: for the solve under way, the fallbacks and the answer. Past the whole deadline the pool
#: ends the process (504).
SOFT_DEADLINE_SHARE = 0.8


def serve(conn: Connection, warm_slots: tuple[int, ...]) -> None:
    """Warm up, report ready, then answer jobs until the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    from planner.planning import plan, warm_up
    from planner.tracking import rollout

    seconds = warm_up(warm_slots)
    conn.send(("ready", os.getpid(), seconds))
    while True:
        try:
            job_id, kind, job, seconds = conn.recv()
        except (EOFError, OSError):
            return
        try:
            body: Any
            if kind == "plan":
                body = plan(job, deadline_s=SOFT_DEADLINE_SHARE * seconds).to_dict()
            elif kind == "rollout":
                body = rollout(job).to_dict()
            elif kind == "ping":
                body = {"pid": os.getpid()}
            else:
                raise ValueError(f"unknown job kind {kind!r}")
            conn.send((job_id, "ok", encode(body)))
        except Exception as exc:  # reported to the parent, which logs it with the request id
            log.exception("job %s failed", job_id)
            conn.send((job_id, "error", f"{type(exc).__name__}"))
