"""Restoring forces g(eta) (Fossen 2021, eq. 4.6; MSS/PVS ``gvect``)."""

from __future__ import annotations

import casadi as ca


def restoring_vector(eta, W: float, B: float, r_g, r_b):
    """g(eta) for weight W (N), buoyancy B (N), CG r_g and CB r_b (m, from the CO).

    The dynamics subtract it: nu_dot = M^-1 (... - g(eta)).
    """
    xg, yg, zg = (float(v) for v in r_g)
    xb, yb, zb = (float(v) for v in r_b)
    phi, theta = eta[3], eta[4]
    sth, cth = ca.sin(theta), ca.cos(theta)
    sphi, cphi = ca.sin(phi), ca.cos(phi)
    return ca.vertcat(
        (W - B) * sth,
        -(W - B) * cth * sphi,
        -(W - B) * cth * cphi,
        -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi,
        (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi,
        -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth,
    )
