"""Modules that are also the function they are named after.

``auv.trim(model, condition)``, ``auv.linearise(model, op)``,
``auv.simulate(plant, law, ...)`` and ``auv.compare(a, b)`` are the public API,
and ``auv_symbolic.trim``, ``.linearise``, ``.simulate`` and ``.compare`` are
the modules that define them. A package attribute cannot be both: Python binds
``auv_symbolic.trim`` to the submodule as soon as anyone imports it, replacing
a function of that name. Binding the functions eagerly in ``__init__`` kept
them (a module, once imported, is never rebound) but made ``import
auv_symbolic`` load CasADi and scipy.

So these four modules are callable instead: calling the module calls its
function. ``auv.trim`` is then always the module (``import auv_symbolic.trim``
gives it, ``auv.trim.reference_trajectory`` works) and always trims, and
``import auv_symbolic`` imports none of them until a name is used. The module
reports the function's signature (``inspect.signature(auv.trim)``) and pickles
by name, so ``executor.submit(auv.linearise, model, op)`` works like a function.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import types


class FunctionModule(types.ModuleType):
    """A module whose call is the call of its function of the same name."""

    def __call__(self, *args, **kwargs):
        return getattr(self, self.__name__.rpartition(".")[2])(*args, **kwargs)

    def __reduce__(self):
        return importlib.import_module, (self.__name__,)


def make_module_callable(module_name: str) -> None:
    """Turn the module ``module_name`` (``auv_symbolic.X``) into a :class:`FunctionModule` calling ``X.X``."""
    module = sys.modules[module_name]
    function = getattr(module, module_name.rpartition(".")[2])
    module.__class__ = FunctionModule
    module.__signature__ = inspect.signature(function)
