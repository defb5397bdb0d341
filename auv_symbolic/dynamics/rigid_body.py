"""Rigid-body mass matrix M_RB and Coriolis-centripetal force, with the CG offset
and the full inertia tensor (Fossen 2021, eqs. 3.44, 3.57-3.60)."""

from __future__ import annotations

from typing import Mapping

import casadi as ca
import numpy as np

from .kinematics import cross, skew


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
    s = skew([d["x_g"], d["y_g"], d["z_g"]])
    return tensor - d["mass"] * s @ s


def mass_matrix_rb(mass: float, r_g, inertia_o: np.ndarray) -> np.ndarray:
    """M_RB = [[m I, -m S(r_g)], [m S(r_g), I_O]] (Fossen eq. 3.44).

    For I_O = I_CG - m S(r_g)^2 this equals H(r_g)^T diag(m, m, m, I_CG) H(r_g).
    """
    s = skew(r_g)
    m_rb = np.zeros((6, 6))
    m_rb[:3, :3] = mass * np.eye(3)
    m_rb[:3, 3:] = -mass * s
    m_rb[3:, :3] = mass * s
    m_rb[3:, 3:] = inertia_o
    return m_rb


def coriolis_force(mass: float, r_g, inertia_o: np.ndarray, nu_r1, omega):
    """Rigid-body Coriolis-centripetal generalised force -C_RB(nu_r) nu_r.

    -[m (w x v + w x (w x r_g)); w x (I_O w) + m r_g x (w x v)] with v = nu_r1 the
    relative linear velocity and w = omega the (absolute) angular velocity
    (Fossen eq. 3.57/3.60). Written once for both vehicles: it equals the NPS
    hand-written rigid-body table of the reference (physically corrected signs)
    and PVS's m2c(M_RB, nu_r) nu_r.
    """
    rg = ca.DM(np.asarray(r_g, dtype=float).reshape(3, 1))
    io = ca.DM(np.asarray(inertia_o, dtype=float))
    w_x_v = cross(omega, nu_r1)
    linear = mass * (w_x_v + cross(omega, cross(omega, rg)))
    angular = cross(omega, io @ omega) + mass * cross(rg, w_x_v)
    return -ca.vertcat(linear, angular)

