"""auv_symbolic: symbolic 6-DOF AUV models with state delay, exact
linearisation, optimal disturbance suppression and collocation simulation.

The public names are imported lazily (PEP 562): ``import auv_symbolic`` loads
this file and the exception classes, nothing else (no numpy, scipy or CasADi),
and a name loads only the modules it needs. ``trim``, ``linearise``,
``simulate`` and ``compare`` are the modules of those names, which are
callable: ``auv.trim(model, condition)`` calls ``auv_symbolic.trim.trim``
(see :mod:`auv_symbolic._callable_module`).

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
    "StraightLevel": ".operating_point",
    "SteadyTurn": ".operating_point",
    "Dive": ".operating_point",
    "trim": ".trim",
    "TrimCondition": ".operating_point",
    "reference_trajectory": ".trim",
    "linearise": ".linearise",
    "linearise_many": ".linearise",
    "linearise_arrays": ".jacobians",
    "JacobianBatch": ".jacobians",
    "jacobian_sparsity": ".jacobians",
    "save_linear_model": ".linear.files",
    "load_linear_model": ".linear.files",
    "LinearDelayModel": ".linear.model",
    "DelayFreeModel": ".linear.delay_free",
    "CharacteristicRoots": ".linear.roots",
    "delay_free": ".linear.delay_free",
    "characteristic_roots": ".linear.roots",
    "SuppressionLaw": ".gains",
    "load_law": ".law_files",
    "save_law": ".law_files",
    "design_law": ".gains",
    "Exosystem": ".disturbance",
    "Jonswap": ".disturbance",
    "PiersonMoskowitz": ".disturbance",
    "wave_exosystem": ".disturbance",
    "wave_force_map": ".disturbance",
    "SlenderBody": ".disturbance",
    "UncontrolledRootWarning": ".gains",
    "ExosystemWarning": ".gains",
    "quadratic_cost": ".costs",
    "average_cost": ".costs",
    "LinearPlant": ".simulate",
    "NonlinearPlant": ".simulate",
    "Trajectory": ".simulate",
    "Step": ".simulate",
    "Ramp": ".simulate",
    "Sampled": ".simulate",
    "simulate": ".simulate",
    "Simulator": ".simulate",
    "simulate_ensemble": ".simulate",
    "EnsembleRun": ".simulate",
    "EnsembleResult": ".simulate",
    "compare": ".compare",
    "Comparison": ".compare",
    "frequency_response": ".analysis",
    "FrequencyResponse": ".analysis",
    "loop_margins": ".analysis",
    "LoopMargins": ".analysis",
    "delay_interval": ".analysis",
    "DelayInterval": ".analysis",
    "response_statistics": ".analysis",
    "ResponseStatistics": ".analysis",
    "closed_loop_roots": ".analysis",
    "ClosedLoopRoots": ".analysis",
    "plot_bode": ".plotting.analysis",
    "plot_singular_values": ".plotting.analysis",
    "plot_nyquist": ".plotting.analysis",
    "plot_stability_chart": ".plotting.analysis",
    "plot_rms": ".plotting.analysis",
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
    module = importlib.import_module(module_name, __name__)
    # trim, linearise, simulate, compare: the module itself, which calls its function (_callable_module)
    value = module if module_name == f".{name}" else getattr(module, name)
    globals()[name] = value  # cache: later lookups skip __getattr__
    return value


def __dir__():
    return __all__
