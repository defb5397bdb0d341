"""One BLAS thread for the simulator's small dense linear algebra, scoped.

The simulator's matrices are small (a few hundred rows): OpenBLAS's threads
cost more in synchronisation than they save, and when other processes load
the cores they cost a great deal: the batched ``expm`` of the memory-integral
weights of a 64-state loop took 8.2 s with numpy's default two threads on a
loaded 2-core machine, 0.65 s with one. :func:`single_blas_thread` limits
the BLAS libraries numpy and scipy loaded to one thread for the duration of a
block and restores the caller's setting afterwards (``threadpoolctl``); the
user's global setting is never changed. Without ``threadpoolctl`` it does
nothing.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Iterator

__all__ = ["single_blas_thread"]

_controller = None
class _Depth(threading.local):
    """Per thread: inside a limited block already? (simulate -> Simulator -> run apply the limit once)"""

    inside = False


_depth = _Depth()


def _get_controller():
    global _controller
    if _controller is None:
        try:
            import scipy.linalg  # noqa: F401 - load scipy's BLAS too, so the controller sees it
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn stacks, not always
            _controller = False
        else:
            _controller = ThreadpoolController()
    return _controller


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """``with single_blas_thread(): ...`` runs the block with one BLAS thread (about 50 us to enter)."""
    controller = _get_controller()
    if not controller or _depth.inside:
        yield
        return
    _depth.inside = True
    try:
        with controller.limit(limits=1, user_api="blas"):
            yield
    finally:
        _depth.inside = False
