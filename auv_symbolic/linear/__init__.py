"""Linear delay models: the model, its files, the delay-free transformation, characteristic roots.

=================  ==========================================================
module             holds
=================  ==========================================================
``model``          :class:`LinearDelayModel` (``select``, ``to_statespace``, ``to_dict``/``from_dict``)
``files``          :func:`save_linear_model`, :func:`load_linear_model` (numpy, json, scipy.io; no CasADi)
``delay_free``     :class:`DelayFreeModel`, the function ``delay_free`` (``A = A0 + expm(-tau A) A1``)
``roots``          :class:`CharacteristicRoots`, :func:`characteristic_roots`, root sorting and matching
=================  ==========================================================

Re-exports only, loaded on first use (PEP 562): ``from auv_symbolic.linear
import LinearDelayModel`` loads neither scipy.linalg nor CasADi. The function
``delay_free`` shares its name with its module, so here ``delay_free`` is the
module, always (``auv_symbolic.delay_free`` and
``auv_symbolic.linear.delay_free.delay_free`` are the function).
"""

from __future__ import annotations

import importlib

# public name -> submodule that defines it
_NAMES = {
    "LinearDelayModel": "model",
    "POSITION_FRAMES": "model",
    "save_linear_model": "files",
    "load_linear_model": "files",
    "DelayFreeModel": "delay_free",
    "delay_free_residual": "delay_free",
    "fixed_point_contraction": "delay_free",
    "CharacteristicRoots": "roots",
    "characteristic_roots": "roots",
    "IncompleteRootsWarning": "roots",
    "generator_matrix": "roots",
    "sort_roots": "roots",
    "match_roots": "roots",
    "root_residuals": "roots",
    "scalar_roots_lambertw": "roots",
}
_MODULES = ("model", "files", "delay_free", "roots")

__all__ = sorted([*_NAMES, *_MODULES])


def __getattr__(name: str):
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    try:
        module = importlib.import_module(f"{__name__}.{_NAMES[name]}")
    except KeyError:
        raise AttributeError(f"module 'auv_symbolic.linear' has no attribute {name!r}") from None
    value = getattr(module, name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__():
    return __all__
