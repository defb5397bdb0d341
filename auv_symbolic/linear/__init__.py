"""Linear delay models: the model, its files, the delay-free transformation, characteristic roots.

=================  ==========================================================
module             holds
=================  ==========================================================
``model``          :class:`LinearDelayModel` (``select``, ``to_statespace``, ``to_dict``/``from_dict``)
``files``          :func:`save_linear_model`, :func:`load_linear_model` (numpy, json, scipy.io; no CasADi)
``delay_free``     :class:`DelayFreeModel`, :func:`delay_free` (``A = A0 + expm(-tau A) A1``)
``roots``          :class:`CharacteristicRoots`, :func:`characteristic_roots`, root sorting and matching
=================  ==========================================================

Re-exports only. They are eager: the function ``delay_free`` shares its name
with its submodule, and only an import here, after the submodule is loaded,
keeps ``auv_symbolic.linear.delay_free`` the function (a lazy re-export would
be shadowed by the module as soon as anything imported the submodule first).
"""

from __future__ import annotations

from .delay_free import DelayFreeModel, delay_free, delay_free_residual, fixed_point_contraction
from .files import load_linear_model, save_linear_model
from .model import POSITION_FRAMES, LinearDelayModel
from .roots import (
    CharacteristicRoots,
    characteristic_roots,
    generator_matrix,
    match_roots,
    root_residuals,
    scalar_roots_lambertw,
    sort_roots,
)

__all__ = [
    "LinearDelayModel", "POSITION_FRAMES", "save_linear_model", "load_linear_model", "DelayFreeModel",
    "delay_free", "delay_free_residual", "fixed_point_contraction", "CharacteristicRoots",
    "characteristic_roots", "generator_matrix", "sort_roots", "match_roots", "root_residuals",
    "scalar_roots_lambertw",
]
