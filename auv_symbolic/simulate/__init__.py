"""Collocation simulation of delayed closed loops.

``simulate(plant, law, exosystem, w0=, t_end=, history=)`` integrates

    x'(t) = f(x(t), x(t - tau), u(t), d(t)),   u = -K x_tilde - K_w w,   w' = G w,  d = H w

with the s-stage Radau IIA collocation method (order 2s - 1, L-stable) on a
fixed grid ``h = tau / N``: the delayed stage values are stage values N steps
back, so the delay adds no interpolation error. The stage equations are solved
by Newton (frozen, or with the exact CasADi Jacobian); the step is one
``casadi.Function`` per closed-loop structure, built once and kept (every
number that feeds it is an input), iterated with ``mapaccum`` in chunks so a
run is a few calls into compiled code (C when a compiler is there, CasADi's
virtual machine otherwise). The step size is chosen from ``rtol`` with an
error estimate on the result. For a linear plant without saturation the step
is linear and is applied as a precomputed matrix.

The law's memory ``int_{t-tau}^t expm(A (t - tau - h)) A1 x(h) dh`` is a
quadrature over the stored stage values (Radau weights on whole steps, the
collocation polynomials on the two partial steps), NOT an extra ODE: the
ODE form ``I' = A I + expm(-A tau) A1 x - A1 x(t - tau)`` (equivalently the
paper's ``x_tilde' = A x_tilde + B u + D w``) is unstable whenever ``A`` has
an eigenvalue with positive real part, even when the closed loop is stable;
see :mod:`.history`.

Layout (after scipy's ``_ivp``; this module only re-exports):

* :mod:`.base` -- the contract: ``typing.Protocol`` classes for the plant, the
  law and the exosystem (what the simulator reads), ``SimulationSetupError``;
* :mod:`.radau` -- the method: tableau, collocation polynomial, Newton on the stages;
* :mod:`.history` -- past values and the law's memory quadrature;
* :mod:`.plants` -- ``LinearPlant``, ``NonlinearPlant`` (frozen), their options;
* :mod:`.closed_loop` -- law and exosystem wiring by name, the CasADi step;
* :mod:`.runs` -- the step iterated: one matrix (linear) or one compiled call;
* :mod:`.casadi_step` -- the CasADi step, one per loop structure, its numbers as parameters;
* :mod:`.linear_step` -- the linear loop's step as block matrices, O(N) per step;
* :mod:`.runs` -- the CasADi step iterated in chunks (one compiled call each, many runs mapped);
* :mod:`.cache` -- the built steps, reused by every call (``clear_step_cache``, ``step_cache_info``);
* :mod:`.execution`, :mod:`.selection` -- a run at one step; the step chosen from ``rtol`` per run;
* :mod:`.limits`, :mod:`.failures` -- work bounded before it starts; domain exits, actuator warnings;
* :mod:`.commands` -- commanded inputs and references (``Step``, ``Ramp``, ``Sampled``);
* :mod:`.driver` -- ``simulate``, ``Simulator``;
* :mod:`.ensemble` -- ``simulate_ensemble``: many runs at once, per-run trajectories and statistics;
* :mod:`.trajectory` -- the result, ``Trajectory`` (frozen, picklable, dense output).
"""

from __future__ import annotations

from .._callable_module import make_module_callable
from .base import (ActuatorLimitWarning, ExosystemProtocol, LawDelayMismatchWarning, LawProtocol, PlantProtocol,
                   SimulationSetupError)
from .cache import StepCacheInfo, clear_step_cache, step_cache_info
from .commands import Ramp, Sampled, Step
from .driver import (DEFAULT_ATOL, DEFAULT_MAX_STEP, DEFAULT_MAX_STEP_NONLINEAR, DEFAULT_RTOL, Simulator,
                     collocation_step, simulate)
from .ensemble import EnsembleResult, EnsembleRun, simulate_ensemble
from .plants import LinearPlant, NonlinearPlant, TrimTrajectory
from .radau import RadauTableau, radau_iia
from .trajectory import Trajectory

__all__ = ["simulate", "Simulator", "LinearPlant", "NonlinearPlant", "Trajectory", "SimulationSetupError",
           "ActuatorLimitWarning", "LawDelayMismatchWarning", "radau_iia", "RadauTableau", "collocation_step", "DEFAULT_MAX_STEP",
           "DEFAULT_MAX_STEP_NONLINEAR", "DEFAULT_RTOL", "DEFAULT_ATOL", "PlantProtocol", "LawProtocol",
           "ExosystemProtocol", "TrimTrajectory", "clear_step_cache", "step_cache_info", "StepCacheInfo",
           "simulate_ensemble", "EnsembleRun", "EnsembleResult", "Step", "Ramp", "Sampled"]

# `auv_symbolic.simulate` is the module and, called, the function (see _callable_module)
make_module_callable(__name__)
