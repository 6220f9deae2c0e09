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

CasADi's Ipopt links its own copy of OpenBLAS, which threadpoolctl does not recognise; its
threads are left as they are (``OPENBLAS_NUM_THREADS=1`` in the environment limits both).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_controller: ThreadpoolController | None = None
#: The thread whose call holds the limit, how deep its calls are nested, and the limiter.
_owner: threading.Thread | None = None
_depth = 0
_limiter: Any = None


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the body with BLAS limited to one thread (see the module docstring)."""
    global _controller, _owner, _depth, _limiter
    me = threading.current_thread()
    with _lock:
        mine = _owner is None or _owner is me
        if mine:
            if _depth == 0:
                if _controller is None:  # inspects the loaded libraries: once
                    _controller = ThreadpoolController()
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
