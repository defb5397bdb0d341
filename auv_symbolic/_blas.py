"""One BLAS thread for the package's small dense linear algebra, for the length of a call.

numpy's and scipy's OpenBLAS start one thread per core. On the package's
matrices (n = 2 to 64: ``expm``, Riccati, Sylvester, eigenvalue problems) the
threads cost more in synchronisation than they save, and on a machine whose
cores are busy with other processes a call waits for descheduled BLAS
threads: ``delay_free`` of the README's heave-pitch subsystem took 77 ms
under a two-process load against 2.0 ms with one thread, ``design_law``
419 ms against 17 ms.

:data:`one_blas_thread` limits every BLAS library of the process to one thread
while a call runs and restores the previous setting when the outermost call
returns (``threadpoolctl``): the user's own setting is lent, never changed.
It is a context manager and a decorator::

    @one_blas_thread
    def delay_free(...): ...

    with one_blas_thread:
        ...

BLAS has one setting per library and process, so while the limit is held a
user thread running a large product at the same time runs single-threaded
too. Nested and concurrent holders share one limit (a count under a lock):
the first sets it, the last restores it. Without ``threadpoolctl`` (a declared
dependency) it does nothing.
"""

from __future__ import annotations

import os
import threading
from contextlib import ContextDecorator
from typing import Any

__all__ = ["one_blas_thread", "blas_threads"]

_LOCK = threading.Lock()
_STATE: dict[str, Any] = {"holders": 0, "limiter": None, "controller": None}


def _after_fork() -> None:  # a child may inherit the lock held by another thread of the parent
    global _LOCK
    _LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def _controller():
    """threadpoolctl's controller over the BLAS libraries loaded (numpy's and scipy's), or False."""
    if _STATE["controller"] is None:
        try:
            import scipy.linalg  # noqa: F401 - its BLAS is loaded before the libraries are listed
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl is a dependency
            _STATE["controller"] = False
        else:
            _STATE["controller"] = ThreadpoolController()
    return _STATE["controller"]


class _OneBlasThread(ContextDecorator):
    """See the module docstring; the one instance is :data:`one_blas_thread`.

    ``enabled = False`` makes it lend nothing (``auv-symbolic bench design`` measures the
    library's calls with numpy's default BLAS threads that way).
    """

    enabled = True

    def __enter__(self):
        with _LOCK:
            if _STATE["holders"] == 0 and self.enabled:
                controller = _controller()
                if controller:
                    _STATE["limiter"] = controller.limit(limits=1, user_api="blas")
            _STATE["holders"] += 1
        return self

    def __exit__(self, *exc) -> bool:
        with _LOCK:
            _STATE["holders"] -= 1
            if _STATE["holders"] == 0 and _STATE["limiter"] is not None:
                _STATE["limiter"].restore_original_limits()
                _STATE["limiter"] = None
        return False

    def __repr__(self) -> str:
        return "one_blas_thread"


#: limits BLAS to one thread while a call runs (context manager and decorator)
one_blas_thread = _OneBlasThread()


def blas_threads() -> dict[str, int]:
    """The thread count of each BLAS library loaded, by file name (empty without threadpoolctl).

    Examples
    --------
    >>> with one_blas_thread:
    ...     inside = blas_threads()
    >>> all(n == 1 for n in inside.values())
    True
    """
    controller = _controller()
    if not controller:
        return {}
    return {os.path.basename(lib["filepath"]): int(lib["num_threads"]) for lib in controller.info()
            if lib.get("user_api") == "blas"}
