"""Kinematics shared by every vehicle: S(.), H(.), R_zyx, T_zyx, J(eta), and the
body-axis ocean current (Fossen 2021, eqs. 2.18, 2.29, 2.41, 3.42)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..inertia import skew_matrix


def skew(a):
    """S(a) with S(a) b = a x b (Fossen eq. 2.10); works on SX and numpy."""
    if isinstance(a, np.ndarray) or isinstance(a, (list, tuple)):
        return skew_matrix(a)
    return ca.vertcat(
        ca.horzcat(0, -a[2], a[1]),
        ca.horzcat(a[2], 0, -a[0]),
        ca.horzcat(-a[1], a[0], 0),
    )


def cross(a, b):
    """a x b for SX 3-vectors, written out (no temporary matrices)."""
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def rzyx(phi, theta, psi):
    """Rotation BODY -> NED for ZYX Euler angles (Fossen eq. 2.18)."""
    cphi, sphi = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    cpsi, spsi = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        ca.horzcat(spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        ca.horzcat(-sth, cth * sphi, cth * cphi),
    )


def tzyx(phi, theta):
    """Body rates -> Euler-angle rates (Fossen eq. 2.29); singular at theta = +-90 deg.

    tan(theta) is written sin/cos as both references do.
    """
    cphi, sphi = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(
        ca.horzcat(1, sphi * sth / cth, cphi * sth / cth),
        ca.horzcat(0, cphi, -sphi),
        ca.horzcat(0, sphi / cth, cphi / cth),
    )


def eta_dot(eta, nu):
    """eta_dot = J(eta) nu = [R_zyx nu_1; T_zyx nu_2] (Fossen eq. 2.41), absolute nu."""
    return ca.vertcat(rzyx(eta[3], eta[4], eta[5]) @ nu[0:3], tzyx(eta[3], eta[4]) @ nu[3:6])


def body_current(eta, current_ned):
    """nu_c = R_zyx(Theta)^T v_c: the constant NED current in BODY axes (linear part)."""
    return rzyx(eta[3], eta[4], eta[5]).T @ current_ned


def body_current_rate(nu, nu_c):
    """d(nu_c)/dt = -omega x nu_c for a constant, irrotational NED current (README, "Conventions"),
    as a 6-vector (zero angular part).

    Reduces to the references' [v_c r, -u_c r, 0] for a horizontal current with p = q = 0.
    """
    return ca.vertcat(-cross(nu[3:6], nu_c), 0, 0, 0)
