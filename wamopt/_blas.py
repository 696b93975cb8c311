"""One BLAS thread while the optimiser runs: the one place where wamopt sets thread counts.

Why: the upper level's linear algebra is small (SLSQP's subproblem, products and solves of
a few dozen rows) and runs thousands of times per solve. OpenBLAS spreads such calls over
all cores, and its threads wait for each other whenever another process holds a core —
measured on ``wam4_ball`` on 2 cores shared with other work: a constrained solve took
2.0 s with OpenBLAS's default of 2 threads against 0.26 s with 1 (the same iterations).

:func:`single_blas_thread` limits every loaded BLAS (numpy's and scipy's OpenBLAS) to one
thread for the duration of a block and restores the previous limits after it. Blocks nest
and may run in several threads at once: the limit is set by the first block to enter and
restored by the last to leave (thread counts are per process).

The command line goes further (:func:`use_cli_thread_settings`): its processes start
OpenBLAS with one thread. Each loaded OpenBLAS (numpy's and scipy's) otherwise starts a
thread that spins for about 0.1 s of CPU before it sleeps, taking the second core from the
work and the plot's helper process (:class:`wamopt.plotting.FigureProcess`) for nothing —
no wamopt computation is large enough to gain from a second BLAS thread.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

__all__ = ["single_blas_thread", "use_cli_thread_settings", "with_single_blas_thread"]

_F = TypeVar("_F", bound=Callable[..., Any])

_lock = threading.Lock()
_depth = 0
_limit: Any = None  # the active threadpoolctl limit, restored by the last block to leave


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Context manager: BLAS calls inside the block use one thread (module docstring)."""
    global _depth, _limit
    with _lock:
        if _depth == 0:
            _take_control()
            _limit = _controller().limit(limits=1, user_api="blas")
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                _take_control()  # the last block to leave may run in another thread
                _limit.restore_original_limits()
                _limit = None
                _take_control()


@functools.cache
def _controller() -> Any:
    """threadpoolctl's view of the loaded BLAS libraries, built once (it reads the process's
    library list, about 1 ms — a warm re-solve's budget is 30 ms) at the first block, not at
    import: by then numpy's and scipy's BLAS are loaded; one loaded later is not limited."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _take_control() -> None:
    """Recent threadpoolctl (3.8) lets only one thread at a time set OpenBLAS's (process-wide)
    thread count; the counter above already serialises the blocks, so any thread may."""
    from threadpoolctl import OpenBLASController

    clear = getattr(OpenBLASController, "clear_controlling_thread", None)
    if clear is not None:
        clear(force=True)


def with_single_blas_thread(fn: _F) -> _F:
    """Decorator: run ``fn`` inside :func:`single_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with single_blas_thread():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def use_cli_thread_settings() -> bool:
    """Start OpenBLAS with one thread (module docstring) where the environment does not set
    ``OPENBLAS_NUM_THREADS`` already (a user's own value wins); an environment variable, so
    that spawned sweep workers inherit it. OpenBLAS reads it once, when numpy loads it:
    returns False, changing nothing, if numpy has been imported already."""
    if "numpy" in sys.modules:
        return False
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    return True
