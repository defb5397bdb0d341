"""The mass matrix M = M_RB + M_A of a vehicle, in numbers: its one definition.

M_RB comes from the mass, the CG and the inertia tensor about the CO
(:mod:`.rigid_body`, Fossen eq. 3.44), M_A from the hydrodynamics form
(:data:`.hydrodynamics.ADDED_MASS_FORMS`). :func:`~.model.build_model` builds the
model with it and :mod:`.checks` checks it when a vehicle loads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._arrays import readonly
from ..vehicle import Vehicle
from .hydrodynamics import ADDED_MASS_FORMS
from .kinematics import skew
from .rigid_body import inertia_about_co, mass_matrix_rb

__all__ = ["MassProperties", "mass_properties"]


@dataclass(frozen=True, eq=False)
class MassProperties:
    """The inertia of a vehicle (SI units; DOF order u, v, w, p, q, r).

    Attributes
    ----------
    inertia_o : (3, 3) ndarray
        Inertia tensor about the CO, kg m^2.
    inertia_g : (3, 3) ndarray
        Inertia tensor about the CG, I_G = I_O + m S(r_g)^2 (parallel axes), kg m^2.
    mass_rb : (6, 6) ndarray
        M_RB = [[m I, -m S(r_g)], [m S(r_g), I_O]].
    added_mass : (6, 6) ndarray
        M_A of the hydrodynamics form.
    total : (6, 6) ndarray
        M = M_RB + M_A.
    """

    inertia_o: np.ndarray
    inertia_g: np.ndarray
    mass_rb: np.ndarray
    added_mass: np.ndarray
    total: np.ndarray


def mass_properties(vehicle: Vehicle) -> MassProperties:
    """M_RB, M_A and M of ``vehicle`` (numbers, no CasADi).

    Examples
    --------
    >>> from auv_symbolic import load_vehicle
    >>> round(float(mass_properties(load_vehicle("remus100")).total[0, 0]), 6)
    31.868294
    """
    d = vehicle.derived
    inertia_o = inertia_about_co(d, vehicle.parameters["inertia_about"])
    r_g = np.array([d["x_g"], d["y_g"], d["z_g"]])
    s = skew(r_g)
    mass_rb = mass_matrix_rb(d["mass"], r_g, inertia_o)
    added = ADDED_MASS_FORMS[vehicle.section("hydrodynamics")["form"]](vehicle)
    return MassProperties(inertia_o=readonly(inertia_o), inertia_g=readonly(inertia_o + d["mass"] * s @ s),
                          mass_rb=readonly(mass_rb), added_mass=readonly(added), total=readonly(mass_rb + added))
