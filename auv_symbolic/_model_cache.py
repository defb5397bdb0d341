"""Per-model cache of CasADi Functions derived from ``model.f``.

The Jacobian and trim Functions are built once per model object and dropped
when the model is garbage-collected (a weak reference keyed on the object), so
there is no global mutable state that outlives the model or leaks between two
models that happen to look alike. A model that cannot be weakly referenced is
cached by its ``model_id`` (unique to the vehicle
parameters and delay) in a small bounded table.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from typing import Any, Callable, Hashable

from ._casadi_lock import defer_destruction

_BY_OBJECT: dict[int, tuple[weakref.ref, dict]] = {}
_BY_ID: "OrderedDict[str, dict]" = OrderedDict()
_BY_ID_MAX = 8


def _store_for(model: Any) -> dict | None:
    key = id(model)
    entry = _BY_OBJECT.get(key)
    if entry is not None and entry[0]() is model:
        return entry[1]
    try:
        # the store's CasADi Functions die under the lock, not in whichever thread dropped the model
        ref = weakref.ref(model, lambda _r, k=key: defer_destruction(_BY_OBJECT.pop(k, None)))
    except TypeError:
        model_id = getattr(model, "model_id", None)
        if not model_id:
            return None
        store = _BY_ID.pop(model_id, None) or {}
        _BY_ID[model_id] = store
        while len(_BY_ID) > _BY_ID_MAX:
            _BY_ID.popitem(last=False)
        return store
    store: dict = {}
    _BY_OBJECT[key] = (ref, store)
    return store


def cached(model: Any, key: Hashable, build: Callable[[], Any]) -> Any:
    """``build()`` once per (model, key); later calls return the same object."""
    store = _store_for(model)
    if store is None:
        return build()
    if key not in store:
        store[key] = build()
    return store[key]


def sx_function(model: Any):
    """``model.f`` as an SX Function (MX functions are expanded once)."""
    def build():
        f = model.f
        return f if f.is_a("SXFunction") else f.expand()
    return cached(model, "sx_f", build)
