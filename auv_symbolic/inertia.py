"""The inertia of a vehicle in numbers: M_RB, M_A and M = M_RB + M_A, their one definition.

Derived from the parameters alone (numpy, no CasADi), so the vehicle's load-time
physics checks (:mod:`auv_symbolic.vehicle_checks`) and the symbolic model
(:func:`auv_symbolic.dynamics.model.build_model`) use the same matrices:

* M_RB = [[m I, -m S(r_g)], [m S(r_g), I_O]] with the full inertia tensor about
  the CO (Fossen 2021, eqs. 3.37, 3.44);
* M_A by ``hydrodynamics.form``: the Healey-Lienard prime acceleration
  derivatives (NPS AUV II) or Lamb's k-factors of a prolate spheroid (REMUS 100
  as in PythonVehicleSimulator);
* the prime scales r_k = (rho / 2) L^k of the Healey-Lienard coefficients.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

import numpy as np

from ._arrays import readonly
from .vehicle_schema import ACCELERATION_LETTERS, EQUATION_LETTERS

if TYPE_CHECKING:
    from .vehicle import Vehicle

__all__ = ["MassProperties", "mass_properties", "skew_matrix", "inertia_tensor", "inertia_about_co",
           "mass_matrix_rb", "prime_scales", "prime_added_mass", "spheroid_added_mass", "spheroid_k_factors",
           "ADDED_MASS_FORMS"]


def skew_matrix(a) -> np.ndarray:
    """S(a) with S(a) b = a x b (Fossen eq. 2.10), a numpy (3, 3) array."""
    a1, a2, a3 = (float(v) for v in np.asarray(a, dtype=float).reshape(3))
    return np.array([[0.0, -a3, a2], [a3, 0.0, -a1], [-a2, a1, 0.0]])


def inertia_tensor(Ix: float, Iy: float, Iz: float, Ixy: float, Iyz: float, Ixz: float) -> np.ndarray:
    """[[Ix, -Ixy, -Ixz], [-Ixy, Iy, -Iyz], [-Ixz, -Iyz, Iz]] from the signed products."""
    return np.array([[Ix, -Ixy, -Ixz], [-Ixy, Iy, -Iyz], [-Ixz, -Iyz, Iz]], dtype=float)


def inertia_about_co(derived: Mapping[str, float], about: str) -> np.ndarray:
    """Inertia tensor about the CO, I_O.

    ``about = "CO"``: the tabulated tensor is taken about the CO as it stands
    (NPS AUV II in MSS: no parallel-axis term). ``about = "CG"``: parallel-axis
    theorem I_O = I_CG - m S(r_g)^2 (Fossen eq. 3.37), as PVS's H^T M H does.
    """
    d = derived
    tensor = inertia_tensor(d["Ix"], d["Iy"], d["Iz"], d["Ixy"], d["Iyz"], d["Ixz"])
    if about == "CO":
        return tensor
    s = skew_matrix([d["x_g"], d["y_g"], d["z_g"]])
    return tensor - d["mass"] * s @ s


def mass_matrix_rb(mass: float, r_g, inertia_o: np.ndarray) -> np.ndarray:
    """M_RB = [[m I, -m S(r_g)], [m S(r_g), I_O]] (Fossen eq. 3.44).

    For I_O = I_CG - m S(r_g)^2 this equals H(r_g)^T diag(m, m, m, I_CG) H(r_g).
    """
    s = skew_matrix(r_g)
    m_rb = np.zeros((6, 6))
    m_rb[:3, :3] = mass * np.eye(3)
    m_rb[:3, 3:] = -mass * s
    m_rb[3:, :3] = mass * s
    m_rb[3:, 3:] = inertia_o
    return m_rb


def prime_scales(rho: float, length: float) -> dict[int, float]:
    """r_k = (rho / 2) L^k, k = 2..5 (reference §1.3)."""
    return {k: rho / 2.0 * length ** k for k in range(1, 6)}


def prime_added_mass(vehicle: Vehicle) -> np.ndarray:
    """Healey-Lienard M_A = -r3 T A' T, T = diag(1, 1, 1, L, L, L) (reference §1.3), (6, 6).

    A' holds the prime acceleration derivatives of ``hydrodynamics.added_mass``
    (``Xudot`` at row X, column u); entries not in the file are 0.
    """
    d = vehicle.derived
    length = d["length"]
    a_prime = np.zeros((6, 6))
    for key, value in vehicle.section("hydrodynamics")["added_mass"].items():
        a_prime[EQUATION_LETTERS.index(key[0]), ACCELERATION_LETTERS.index(key[1])] = value
    t = np.array([1.0, 1.0, 1.0, length, length, length])
    # elementwise (T_i T_j) A'_ij keeps M_A exactly symmetric when A' is (Yrdot = Nvdot, ...)
    return -prime_scales(d["rho"], length)[3] * (np.outer(t, t) * a_prime)


def spheroid_k_factors(a: float, b: float) -> dict[str, float]:
    """Lamb's k-factors of a prolate spheroid with semi-axes a > b (Imlay 1961)."""
    e = math.sqrt(1.0 - (b / a) ** 2)
    log = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e ** 2) / e ** 3 * (0.5 * log - e)
    beta0 = 1.0 / e ** 2 - (1.0 - e ** 2) / (2.0 * e ** 3) * log
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    kp = e ** 4 * (beta0 - alpha0) / ((2.0 - e ** 2) * (2.0 * e ** 2 - (2.0 - e ** 2) * (beta0 - alpha0)))
    return {"e": e, "alpha0": alpha0, "beta0": beta0, "k1": k1, "k2": k2, "k_prime": kp}


def spheroid_added_mass(vehicle: Vehicle) -> np.ndarray:
    """Fossen-MCD (PVS) M_A = diag(m k1, m k2, m k2, f Ix, k' Iy, k' Iy), (6, 6).

    Lamb's k-factors of the prolate spheroid (:func:`spheroid_k_factors`), f the
    ``roll_added_inertia_factor``; Ix, Iy are the CG values 0.4 m b^2 and
    0.2 m (a^2 + b^2) of the file (not M_RB(4,4), M_RB(5,5)), as PVS.
    """
    d = vehicle.derived
    k = spheroid_k_factors(d["a"], d["b"])
    m = d["mass"]
    factor = vehicle.section("hydrodynamics")["roll_added_inertia_factor"]
    return np.diag([m * k["k1"], m * k["k2"], m * k["k2"], factor * d["Ix"], k["k_prime"] * d["Iy"],
                    k["k_prime"] * d["Iy"]])


#: M_A by ``hydrodynamics.form``
ADDED_MASS_FORMS = {"healey_lienard": prime_added_mass, "fossen_mcd": spheroid_added_mass}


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
    s = skew_matrix(r_g)
    mass_rb = mass_matrix_rb(d["mass"], r_g, inertia_o)
    added = ADDED_MASS_FORMS[vehicle.section("hydrodynamics")["form"]](vehicle)
    return MassProperties(inertia_o=readonly(inertia_o), inertia_g=readonly(inertia_o + d["mass"] * s @ s),
                          mass_rb=readonly(mass_rb), added_mass=readonly(added), total=readonly(mass_rb + added))
