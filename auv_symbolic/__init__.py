"""auv_symbolic: symbolic 6-DOF AUV models with state delay, exact
linearisation, optimal disturbance suppression and collocation simulation.

The public names are imported lazily (PEP 562), so ``import auv_symbolic`` is
cheap and a command that needs only the law does not build CasADi models.

Examples
--------
>>> import auv_symbolic as auv
>>> vehicle = auv.load_vehicle("nps_auv2")                        # doctest: +SKIP
>>> model = auv.build_model(vehicle, delay=auv.StateDelay(0.1, ("restoring",)))  # doctest: +SKIP
"""

from __future__ import annotations

import importlib

from .errors import (
    ArgumentTypeError,
    ArgumentValueError,
    AuvSymbolicError,
    DelaySpecError,
    DesignError,
    LinearisationError,
    ModelDomainError,
    ModelFileError,
    NameSelectionError,
    OutputError,
    ShapeError,
    SimulationError,
    TrimError,
    UnknownVehicleError,
)

__version__ = "0.1.0"

# public name -> module that defines it (one entry per line keeps merges trivial)
_LAZY = {
    "Vehicle": ".vehicle",
    "load_vehicle": ".vehicle",
    "available_vehicles": ".vehicle",
    "VehicleModel": ".dynamics.model",
    "StateDelay": ".dynamics.model",
    "DELAY_TERMS": ".dynamics.model",
    "build_model": ".dynamics.model",
    "OperatingPoint": ".operating_point",
    "StraightLevel": ".trim",
    "SteadyTurn": ".trim",
    "Dive": ".trim",
    "trim": ".trim",
    "TrimCondition": ".trim",
    "reference_trajectory": ".trim",
    "linearise": ".linearise",
    "linearise_many": ".linearise",
    "linearise_arrays": ".linearise",
    "JacobianBatch": ".linearise",
    "jacobian_sparsity": ".linearise",
    "save_linear_model": ".linearise",
    "load_linear_model": ".linearise",
    "LinearDelayModel": ".delay",
    "DelayFreeModel": ".delay",
    "CharacteristicRoots": ".delay",
    "delay_free": ".delay",
    "characteristic_roots": ".delay",
    "SuppressionLaw": ".gains",
    "design_law": ".gains",
    "Exosystem": ".disturbance",
    "Jonswap": ".disturbance",
    "PiersonMoskowitz": ".disturbance",
    "wave_exosystem": ".disturbance",
    "wave_force_map": ".disturbance",
    "SlenderBody": ".disturbance",
    "UncontrolledRootWarning": ".gains",
    "ExosystemWarning": ".gains",
    "quadratic_cost": ".gains",
    "average_cost": ".gains",
    "LinearPlant": ".simulate",
    "NonlinearPlant": ".simulate",
    "Trajectory": ".simulate",
    "simulate": ".simulate",
    "Simulator": ".simulate",
    "compare": ".compare",
    "Comparison": ".compare",
    "plot_trajectory": ".plotting.trajectory",
    "plot_eigenvalues": ".plotting.linear",
    "plot_eigenvalues_vs_speed": ".plotting.linear",
    "plot_sparsity": ".plotting.linear",
}

__all__ = sorted(
    [
        *_LAZY,
        "ArgumentTypeError",
        "ArgumentValueError",
        "AuvSymbolicError",
        "DelaySpecError",
        "DesignError",
        "LinearisationError",
        "ModelDomainError",
        "ModelFileError",
        "NameSelectionError",
        "OutputError",
        "ShapeError",
        "SimulationError",
        "TrimError",
        "UnknownVehicleError",
    ]
)


def __getattr__(name: str):
    try:
        module_name = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'auv_symbolic' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module_name, __name__), name)
    globals()[name] = value  # cache: later lookups skip __getattr__
    return value


def __dir__():
    return __all__


# These functions share their name with the module that defines them. Importing
# such a submodule (from anywhere) makes Python bind the package attribute to
# the module, shadowing a lazily loaded function, so they are bound eagerly:
# once the submodule is in sys.modules, the attribute is never rebound.
from .compare import compare  # noqa: E402
from .linearise import linearise  # noqa: E402
from .simulate import simulate  # noqa: E402
from .trim import trim  # noqa: E402
