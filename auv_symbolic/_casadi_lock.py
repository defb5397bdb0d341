"""One thread at a time in CasADi, per process.

CasADi keeps shared, unguarded C++ state (reference counts of SX/MX nodes and
sparsity patterns, the caches of constant nodes and patterns) and its Python
bindings release the GIL inside every call. Two threads of one process that
touch CasADi at the same time, to build a graph, to convert an array, even to
drop the last reference to a Function, corrupt the heap: the process dies with
"malloc(): unaligned fastbin chunk detected", "double free or corruption" or
"Fatal Python error: Aborted" (four threads calling ``simulate``, ``trim``,
``linearise`` and ``build_model`` at once did so in about one run of six).
Locking only the builders is not enough, since destruction happens wherever
the last reference goes or the garbage collector runs.

So every public call that builds or evaluates CasADi objects runs holding
:data:`CASADI_LOCK` (the decorators :func:`casadi_entry` and
:func:`casadi_builder`), and three rules make the objects it creates die under
the lock as well:

* a call's own temporaries die when its frame goes, inside the lock;
* the members of a result that holds CasADi objects (a ``VehicleModel``, a
  ``Simulator``: :func:`casadi_builder`), and the per-model caches, are not
  destroyed when the last reference goes (in whichever thread that is) but
  handed to :func:`defer_destruction`, and freed the next time a thread lets go
  of the lock, still holding it; so are the locals of a call that failed (its
  frames live on in the traceback the caller handles), after the next call;
* automatic garbage collection is off while a thread holds the lock (so no
  collection in another thread frees a CasADi object in a reference cycle
  meanwhile), and every collection that does run, automatic or
  ``gc.collect()``, holds the lock (a ``gc.callbacks`` hook). A thread that must
  stay responsive (a notebook's output thread, a Dask event loop) therefore
  does not wait for a long CasADi call: its automatic collections are just
  late (only an explicit ``gc.collect()`` there waits for the call to end).

Threads of one process therefore run those calls one after another; parallel
speed comes from processes (a ``ProcessPoolExecutor``, Dask workers with one
thread each, or several worker processes). Inside one call CasADi may still
use its own threads (``map`` with ``"thread"``), which it is built for. A
call that hands work to an executor lets go of the lock while it waits for
the results (:func:`results_in_order`), so the executor's threads can take
it; a forked worker process starts with the lock free. The executor tasks
themselves (a sweep cell, a chunk of ``linearise_many``) hold the lock from
start to end and collect their garbage before they let go
(:func:`one_thread_in_casadi`).

What is not covered: CasADi objects a caller takes out of a result and calls
or drops in several threads itself (``model.f``, ``model.domain.function``),
which is CasADi's own contract, and a lock held across ``os.fork()`` by a
thread other than the forking one in a child that goes on to use CasADi.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import os
import threading
import weakref
from concurrent.futures import Future, wait
from threading import get_ident
from typing import Any, Callable, Iterator, Sequence, TypeVar

F = TypeVar("F", bound=Callable)

__all__ = ["CASADI_LOCK", "CasadiLock", "casadi_entry", "casadi_builder", "one_thread_in_casadi",
           "defer_destruction", "collect_garbage_under_lock", "results_in_order"]

#: objects whose destruction waits for a thread that holds the lock (see defer_destruction)
_GRAVEYARD: list = []
#: the locals of a failed call's frames: the caller still holds them (in the traceback), so they join
#: _GRAVEYARD only when the next call takes the lock, and die when that one lets go of it
_AFTER_FAILURE: list = []


class CasadiLock:
    """A re-entrant lock that also keeps CasADi garbage under it (see the module docstring).

    Use it as ``with CASADI_LOCK:``. While a thread holds it, automatic garbage
    collection is off; when the thread lets go of it (its outermost
    ``release``) it first frees whatever :func:`defer_destruction` holds.
    :meth:`released` lets go of it entirely for a wait.
    """

    def __init__(self) -> None:
        self._reset()

    def _reset(self) -> None:
        self._lock = threading.RLock()
        # owner and depth change only in the thread that holds _lock
        self._owner: int | None = None
        self._depth = 0
        self._gc_was_enabled = False

    def depth(self) -> int:
        """How many times the calling thread holds the lock (0: not at all)."""
        return self._depth if self._owner == get_ident() else 0

    def acquire(self, blocking: bool = True, timeout: float = -1) -> bool:
        if not self._lock.acquire(blocking, timeout):
            return False
        me = get_ident()
        if self._owner != me:
            self._owner, self._depth = me, 0
        if self._depth == 0:
            self._gc_was_enabled = gc.isenabled()
            gc.disable()  # no automatic collection in any thread while this one is inside CasADi
            if _AFTER_FAILURE:
                _GRAVEYARD.extend(_AFTER_FAILURE)
                _AFTER_FAILURE.clear()
        self._depth += 1
        return True

    def release(self) -> None:
        if self._owner != get_ident() or self._depth == 0:
            raise RuntimeError("CASADI_LOCK released by a thread that does not hold it")
        try:
            if self._depth == 1:
                _free_graveyard()
        finally:
            self._depth -= 1
            if self._depth == 0:
                self._owner = None
                if self._gc_was_enabled:
                    gc.enable()
            self._lock.release()

    def __enter__(self) -> "CasadiLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    @contextlib.contextmanager
    def released(self) -> Iterator[None]:
        """Let go of the lock entirely (however deep this thread holds it) for the block.

        For waiting on other threads that need it (an executor's tasks); the
        lock is handed over as a whole (depth and the garbage collector's
        state) and taken back as it was.
        """
        depth = self.depth()
        if not depth:
            yield
            return
        gc_was_enabled = self._gc_was_enabled
        self._owner, self._depth = None, 0
        if gc_was_enabled:
            gc.enable()
        for _ in range(depth):
            self._lock.release()
        try:
            yield
        finally:
            for _ in range(depth):
                self._lock.acquire()
            self._owner, self._depth = get_ident(), depth
            self._gc_was_enabled = gc_was_enabled
            gc.disable()


#: the one lock of the process
CASADI_LOCK = CasadiLock()


def _free_graveyard() -> None:
    while _GRAVEYARD:
        _GRAVEYARD.pop()  # the last reference: destruction here, under the lock


def defer_destruction(obj: Any) -> None:
    """Keep ``obj`` alive until a thread lets go of :data:`CASADI_LOCK`, then drop it there.

    For the members of a dead result and the per-model caches: called where
    the last reference went (any thread, the lock held or not), it moves the
    CasADi destructors into the lock.
    """
    if obj is not None:
        _GRAVEYARD.append(obj)


def _keep_members_until_locked(owner: Any) -> None:
    """When ``owner`` dies, its attributes go to :func:`defer_destruction` instead of dying with it."""
    try:
        members = vars(owner)
        finalizer = weakref.finalize(owner, defer_destruction, members)
    except TypeError:  # no __dict__ or no weak references: nothing to keep
        return
    finalizer.atexit = False


# -- every collection under the lock ------------------------------------------------
_COLLECTION = threading.local()


def _collection_phase(phase: str, info: dict) -> None:
    """gc callback: a collection holds the lock from start to stop (it may free CasADi objects)."""
    if phase == "start":
        CASADI_LOCK._lock.acquire()
        _COLLECTION.held = getattr(_COLLECTION, "held", 0) + 1
    elif getattr(_COLLECTION, "held", 0):
        _COLLECTION.held -= 1
        CASADI_LOCK._lock.release()


gc.callbacks.append(_collection_phase)


def _after_fork_in_child() -> None:
    # the child has one thread: a lock held by the parent's other threads would never be released
    enable = CASADI_LOCK._depth > 0 and CASADI_LOCK._gc_was_enabled
    CASADI_LOCK._reset()
    _COLLECTION.__dict__.clear()
    if enable:
        gc.enable()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


# -- decorators -------------------------------------------------------------------
def _keep_failure_locals(exc: BaseException) -> None:
    """A call that fails leaves its frames, and the CasADi objects in them, in the traceback the caller
    handles (outside the lock): their locals wait in _AFTER_FAILURE for the next call's lock."""
    if CASADI_LOCK.depth() != 1:  # the outermost call does it, once
        return
    tb = exc.__traceback__.tb_next if exc.__traceback__ is not None else None  # the wrapper's own frame aside
    while tb is not None:
        _AFTER_FAILURE.append(tb.tb_frame.f_locals)
        tb = tb.tb_next


def casadi_entry(fn: F) -> F:
    """A public call that builds or evaluates CasADi objects: it runs holding :data:`CASADI_LOCK`.

    Examples
    --------
    >>> @casadi_entry
    ... def evaluate(f, x):
    ...     return f(x)
    """
    @functools.wraps(fn)
    def locked(*args, **kwargs):
        with CASADI_LOCK:
            try:
                return fn(*args, **kwargs)
            except BaseException as exc:
                _keep_failure_locals(exc)
                raise
    return locked  # type: ignore[return-value]


def casadi_builder(fn: F) -> F:
    """As :func:`casadi_entry`, for a call whose result holds CasADi objects (for ``__init__``:
    the object it initialises): when that object dies, its members die under the lock."""
    constructs = fn.__name__ == "__init__"

    @functools.wraps(fn)
    def locked(*args, **kwargs):
        with CASADI_LOCK:
            try:
                result = fn(*args, **kwargs)
            except BaseException as exc:
                _keep_failure_locals(exc)
                raise
            _keep_members_until_locked(args[0] if constructs else result)
            return result
    return locked  # type: ignore[return-value]


def one_thread_in_casadi(task: F) -> F:
    """Run an executor task holding :data:`CASADI_LOCK`; collect cyclic garbage before releasing it."""
    @functools.wraps(task)
    def locked(*args, **kwargs):
        with CASADI_LOCK:
            try:
                return task(*args, **kwargs)
            finally:
                gc.collect()  # CasADi objects caught in reference cycles die here, still under the lock
    return locked  # type: ignore[return-value]


def collect_garbage_under_lock() -> None:
    """``gc.collect()`` holding :data:`CASADI_LOCK` (before tasks go to an executor)."""
    with CASADI_LOCK:
        gc.collect()


def results_in_order(futures: Sequence[Future]) -> Iterator[Any]:
    """Each future's result, in order, waiting with :data:`CASADI_LOCK` let go (the
    executor's threads need it). If one raises, the others are cancelled and the
    running ones waited for before the error goes on: in a thread pool they are inside
    CasADi, and the caller must not touch it until they are done."""
    try:
        for fut in futures:
            with CASADI_LOCK.released():
                wait([fut])
            yield fut.result()
    except BaseException:
        for fut in futures:
            fut.cancel()
        with CASADI_LOCK.released():
            wait(futures)
        raise
