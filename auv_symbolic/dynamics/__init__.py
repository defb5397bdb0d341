"""Symbolic 6-DOF dynamics: one set of physics functions for every vehicle.

Modules: :mod:`kinematics` (J(eta), S, body current), :mod:`rigid_body`
(M_RB, rigid-body Coriolis), :mod:`hydrodynamics` (added mass, the
Healey-Lienard and Fossen M-C-D strategies, cross-flow drag), :mod:`restoring`
(g(eta)), :mod:`actuators` (fins, propellers), :mod:`mass` (M = M_RB + M_A in
numbers), :mod:`checks` (the physics checks of a vehicle at load), :mod:`domain`
(where each form's equations hold), :mod:`model` (assembly, delay).
"""

from .domain import DomainBound, ModelDomain, check_domain
from .model import DELAY_TERMS, StateDelay, VehicleModel, build_model

__all__ = ["DELAY_TERMS", "StateDelay", "VehicleModel", "build_model", "ModelDomain", "DomainBound",
           "check_domain"]
