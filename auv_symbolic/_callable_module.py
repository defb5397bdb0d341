"""Make a module callable as its namesake function.

``auv_symbolic.trim`` is both the public function (DESIGN.md) and the module
``auv_symbolic/trim.py``; once the submodule is imported, Python binds the
package attribute ``trim`` to the module, shadowing the lazy function. Giving
the module a ``__call__`` keeps ``auv.trim(model, condition)`` working in every
import order (likewise ``auv.linearise``).
"""

from __future__ import annotations

import sys
import types
from typing import Callable


def make_module_callable(module_name: str, func: Callable) -> None:
    module = sys.modules[module_name]

    class _CallableModule(types.ModuleType):
        def __call__(self, *args, **kwargs):
            return func(*args, **kwargs)

    _CallableModule.__call__.__doc__ = func.__doc__
    module.__class__ = _CallableModule
