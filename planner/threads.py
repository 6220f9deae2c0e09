"""One BLAS thread while the planner works.

The planner's linear algebra is small (systems of 15 to 60 unknowns, Jacobians of a few
hundred rows), where OpenBLAS's threads cannot pay for themselves: they only wait for a
core. On a machine whose other cores are busy (a service's other workers, a batch run,
anything else) that wait made a plan of pieces six times slower; docs/tuning.md has the
figures. :func:`single_blas_thread` limits BLAS to one thread for the body through
threadpoolctl, and restores the setting afterwards.

OpenBLAS has one thread pool per process, so threadpoolctl lets one Python thread at a time
set it. Here the first planning call sets the limit and its end restores the setting; a call
in another thread meanwhile changes nothing (it plans under the first call's limit while
that lasts), so overlapping calls can never leave the process at one thread.

CasADi's Ipopt links its own copy of OpenBLAS (MUMPS's BLAS) under a name threadpoolctl
does not know, so it is registered here under that name and limited alike; it is loaded
with Ipopt's plugin, before the first limit is set.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import casadi
import threadpoolctl
from threadpoolctl import OpenBLASController, ThreadpoolController

_lock = threading.Lock()
_controller: ThreadpoolController | None = None
#: The thread whose call holds the limit, how deep its calls are nested, and the limiter.
_owner: threading.Thread | None = None
_depth = 0
_limiter: Any = None


class _CasadiOpenBLAS(OpenBLASController):  # type: ignore[misc]
    """The OpenBLAS that CasADi ships for Ipopt, under its own file name."""

    filename_prefixes = ("libcasadi-tp-openblas",)


threadpoolctl.register(_CasadiOpenBLAS)


def _make_controller() -> ThreadpoolController:
    """A controller of every BLAS loaded, Ipopt's included (inspecting them takes 0.4 ms)."""
    casadi.has_nlpsol("ipopt")  # loads Ipopt's plugin, and its BLAS with it
    return ThreadpoolController()


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the body with BLAS limited to one thread (see the module docstring)."""
    global _controller, _owner, _depth, _limiter
    me = threading.current_thread()
    with _lock:
        mine = _owner is None or _owner is me
        if mine:
            if _depth == 0:
                if _controller is None:
                    _controller = _make_controller()
                _limiter = _controller.limit(limits=1, user_api="blas")
                _limiter.__enter__()  # threadpoolctl's own count of who controls BLAS
            _owner, _depth = me, _depth + 1
    try:
        yield
    finally:
        if mine:
            with _lock:
                _depth -= 1
                if _depth == 0:
                    _limiter.__exit__(None, None, None)
                    _owner = _limiter = None
