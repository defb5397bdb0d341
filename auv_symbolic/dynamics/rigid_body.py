"""Rigid-body mass matrix M_RB and Coriolis-centripetal force, with the CG offset
and the full inertia tensor (Fossen 2021, eqs. 3.44, 3.57-3.60)."""

from __future__ import annotations


import casadi as ca
import numpy as np

from .kinematics import cross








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

