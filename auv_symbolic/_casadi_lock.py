"""One thread at a time in CasADi, per process.

CasADi keeps shared, unguarded C++ state (reference counts of SX/MX nodes and
sparsity patterns, the caches of constant nodes and patterns) and its Python
bindings release the GIL inside every call. Two threads of one process that
touch CasADi at the same time, to build a graph, to convert an array, even to
drop the last reference to a Function, corrupt the heap: the process dies with
"malloc(): unaligned fastbin chunk detected", "double free or corruption" or
"Fatal Python error: Aborted" (a Dask worker with two threads did so in CI).
Locking only the builders is not enough, since destruction happens wherever
the garbage collector runs.

So the package's own tasks that an executor may run in threads (a sweep cell,
a chunk of ``linearise_many``) hold :data:`CASADI_LOCK` from start to end and
collect their garbage before they let go: every CasADi object such a task
creates is born and dies under the lock. The callers that hand tasks to an
executor first collect their own cyclic garbage under the lock
(:func:`collect_garbage_under_lock`): an in-process Dask cluster runs its
event loop in another thread, and a collection started there could otherwise
free an old CasADi object (say, in a traceback's frames) while a task builds.

Threads of one process therefore run those tasks one after another; parallel
speed comes from processes (a ``ProcessPoolExecutor``, Dask workers with one
thread each, or several worker processes). Inside one call CasADi may still
use its own threads (``map`` with ``"thread"``), which it is built for.

The rest of the library is not guarded: calling it from several threads at once
is unsupported, exactly as for CasADi itself.
"""

from __future__ import annotations

import functools
import gc
import threading
from concurrent.futures import Future, wait
from typing import Any, Callable, Iterator, Sequence, TypeVar

F = TypeVar("F", bound=Callable)

#: re-entrant, so a locked task may call another
CASADI_LOCK = threading.RLock()


def collect_garbage_under_lock() -> None:
    """``gc.collect()`` holding :data:`CASADI_LOCK` (before tasks go to an executor)."""
    with CASADI_LOCK:
        gc.collect()


def results_in_order(futures: Sequence[Future]) -> Iterator[Any]:
    """Each future's result, in order. If one raises, the others are cancelled and the
    running ones waited for before the error goes on: in a thread pool they are inside
    CasADi, and the caller must not touch it until they are done."""
    try:
        for fut in futures:
            yield fut.result()
    except BaseException:
        for fut in futures:
            fut.cancel()
        wait(futures)
        raise


def one_thread_in_casadi(task: F) -> F:
    """Run ``task`` holding :data:`CASADI_LOCK`; collect cyclic garbage before releasing it."""
    @functools.wraps(task)
    def locked(*args, **kwargs):
        with CASADI_LOCK:
            try:
                return task(*args, **kwargs)
            finally:
                gc.collect()  # CasADi objects caught in reference cycles die here, still under the lock
    return locked  # type: ignore[return-value]
