"""The cache of built steps: one per closed-loop structure, reused by every call.

:func:`~auv_symbolic.simulate.simulate` and :class:`~auv_symbolic.simulate.Simulator`
take their steps from here. A key holds what fixes a step:

* the plant: a :class:`~.plants.LinearPlant` by its matrices (content), a
  :class:`~.plants.NonlinearPlant` by its model (identity) and trim (content),
  any other plant by identity;
* the loop's :class:`~.closed_loop.LoopStructure` (sizes, index maps, ``h``,
  the delays in steps, the stages), the Newton variant and iteration count,
  and whether the step is compiled to C;
* for the linear step matrix, which bakes the numbers in, also the law's and
  the exosystem's matrices (content).

The law's gains, the sea, the amplitude, the initial state, the history and
``t_end`` are not in the key of a CasADi step (they are its inputs), so none
of them rebuilds anything. The cache is bounded (:data:`MAX_ENTRIES`, least
recently used out first). An entry keeps the objects its key names by
identity alive, so an id in a key can never be reused by another object while
the entry exists; once evicted, nothing refers to them. Thread-safe.
:func:`clear_step_cache` empties it; :func:`step_cache_info` reports it.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["MAX_ENTRIES", "StepCacheInfo", "cached", "clear_step_cache", "step_cache_info", "plant_key",
           "content_key"]

#: entries kept (built steps, step matrices, frozen Newton matrices)
MAX_ENTRIES = 64

_LOCK = threading.RLock()
_ENTRIES: "OrderedDict[tuple, tuple[Any, tuple]]" = OrderedDict()
_COUNTS = {"hits": 0, "misses": 0}


@dataclass(frozen=True)
class StepCacheInfo:
    """What the step cache holds: ``entries`` (of ``max_entries``), ``hits`` and ``misses`` so far,
    and the kinds of the entries (``"casadi"``, ``"linear"``, ``"frozen_matrix"``)."""

    entries: int
    max_entries: int
    hits: int
    misses: int
    kinds: dict

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def cached(key: tuple, build: Callable[[], Any], keep: tuple = ()) -> tuple[Any, bool]:
    """``(value, built)``: the cached value of ``key``, or ``build()`` stored under it.

    ``keep`` are objects the key names by identity; the entry holds them.
    """
    with _LOCK:
        entry = _ENTRIES.get(key)
        if entry is not None:
            _ENTRIES.move_to_end(key)
            _COUNTS["hits"] += 1
            return entry[0], False
        _COUNTS["misses"] += 1
    value = build()
    with _LOCK:
        _ENTRIES[key] = (value, tuple(keep))
        _ENTRIES.move_to_end(key)
        while len(_ENTRIES) > MAX_ENTRIES:
            _ENTRIES.popitem(last=False)
    return value, True


def clear_step_cache() -> None:
    """Forget every built step (the next call builds again; compiled C may come from the
    persistent cache of :mod:`auv_symbolic.compiled`).

    Examples
    --------
    >>> clear_step_cache()
    >>> step_cache_info().entries
    0
    """
    from .closed_loop import clear_memory_weights

    with _LOCK:
        _ENTRIES.clear()
        _COUNTS.update(hits=0, misses=0)
    clear_memory_weights()


def step_cache_info() -> StepCacheInfo:
    """The cache's size, its hit and miss counts, its entries by kind."""
    with _LOCK:
        kinds: dict[str, int] = {}
        for key in _ENTRIES:
            kinds[key[0]] = kinds.get(key[0], 0) + 1
        return StepCacheInfo(len(_ENTRIES), MAX_ENTRIES, _COUNTS["hits"], _COUNTS["misses"], kinds)


def plant_key(plant) -> tuple[tuple, tuple]:
    """``(key, keep)`` of a plant: its own ``cache_key()`` for the package's plants, identity otherwise."""
    from .plants import LinearPlant, NonlinearPlant

    if isinstance(plant, (LinearPlant, NonlinearPlant)):
        return plant.cache_key()
    return ("object", type(plant).__qualname__, id(plant)), (plant,)


def content_key(*arrays) -> tuple:
    """A hashable key of arrays by content (shape, dtype and bytes); None entries stay None."""
    out = []
    for a in arrays:
        if a is None:
            out.append(None)
        else:
            a = np.ascontiguousarray(a)
            out.append((a.shape, a.dtype.str, a.tobytes()))
    return tuple(out)
