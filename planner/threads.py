"""One BLAS thread while the planner works.

The planner's linear algebra is small (systems of 15 to 60 unknowns, Jacobians of a few
hundred rows), where OpenBLAS's threads cannot pay for themselves: they only wait for a
core. On a machine whose other cores are busy (a service's other workers, a batch run,
anything else) that wait made a plan of pieces six times slower; docs/tuning.md has the
figures. :func:`single_blas_thread` limits BLAS to one thread for the body through
threadpoolctl, and restores the setting afterwards.

OpenBLAS has one thread pool per process, so threadpoolctl lets one Python thread at a time
set it: a call in another thread while one is running leaves the setting alone, and plans
with whatever the first call set until that call ends.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_controller: ThreadpoolController | None = None


def _blas() -> ThreadpoolController:
    """The process's thread-pool controller, made once (it inspects the loaded libraries)."""
    global _controller
    with _lock:
        if _controller is None:
            _controller = ThreadpoolController()
        return _controller


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the body with BLAS limited to one thread."""
    with _blas().limit(limits=1, user_api="blas"):
        yield
