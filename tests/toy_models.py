"""A small CasADi AUV model with the VehicleModel interface (f, names, limits, tau, model_id).

Used by the trim/linearise tests to exercise paths the real vehicles do not
(a delay in the kinematics, a bounded toy) and as a fallback shape reference.
Physics is deliberately simple but has the structure that matters: ZYX
kinematics, relative velocity with an NED current, a propeller in rpm with a
roll torque, fins, restoring moments, and an optional delayed restoring term.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

STATES = ("x_n", "y_e", "z_d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
DISTURBANCES = ("X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext", "current_n", "current_e", "current_d")


def _rzyx(phi, theta, psi):
    cphi, sphi, cth, sth, cpsi, spsi = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta), ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        ca.horzcat(spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        ca.horzcat(-sth, cth * sphi, cth * cphi),
    )


def _tzyx(phi, theta):
    cphi, sphi, cth, sth = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta)
    return ca.vertcat(
        ca.horzcat(1, sphi * sth / cth, cphi * sth / cth),
        ca.horzcat(0, cphi, -sphi),
        ca.horzcat(0, sphi / cth, cphi / cth),
    )


@dataclass(frozen=True, eq=False)
class ToyModel:
    f: ca.Function
    state_names: tuple
    input_names: tuple
    disturbance_names: tuple
    input_lower: np.ndarray
    input_upper: np.ndarray
    tau: float
    model_id: str
    name: str = "toy"
    delay: object = None
    vehicle: object = None
    _mass: np.ndarray = field(default=None, repr=False)

    @property
    def n_states(self):
        return len(self.state_names)

    @property
    def n_inputs(self):
        return len(self.input_names)

    @property
    def n_disturbances(self):
        return len(self.disturbance_names)

    def xdot(self, x, u, w=None, x_tau=None):
        x = np.asarray(x, dtype=float)
        w = np.zeros(self.n_disturbances) if w is None else np.asarray(w, dtype=float)
        x_tau = x if x_tau is None else np.asarray(x_tau, dtype=float)
        return np.asarray(self.f(x, x_tau, np.asarray(u, dtype=float), w)).reshape(-1)

    def mass_matrix(self):
        return np.array(self._mass)


def toy_model(bow_planes: bool = False, tau: float = 0.0, delayed=("restoring",), prop_torque: float = 2.0,
              tag: str = "") -> ToyModel:
    """A toy 12-state AUV. ``bow_planes`` adds delta_bp, delta_bs (5 inputs, NPS layout)."""
    x = ca.SX.sym("x", 12)
    xt = ca.SX.sym("x_tau", 12)
    names = ("delta_r", "delta_s", "delta_bp", "delta_bs", "n_rpm") if bow_planes else ("delta_r", "delta_s", "n_rpm")
    u = ca.SX.sym("u", len(names))
    w = ca.SX.sym("w", 9)
    delay_on = tau > 0.0

    def pick(term):
        return xt if (delay_on and term in delayed) else x

    xk = pick("kinematics")
    xr = pick("restoring")
    phi, theta, psi = x[3], x[4], x[5]
    nu = x[6:12]
    d_r, d_s = u[0], u[1]
    d_b = (u[2] + u[3]) if bow_planes else 0.0
    n = u[-1] / 1000.0
    R = _rzyx(phi, theta, psi)
    nu_c = R.T @ w[6:9]
    ur, vr, wr = nu[0] - nu_c[0], nu[1] - nu_c[1], nu[2] - nu_c[2]
    p, q, r = nu[3], nu[4], nu[5]
    m, W, zg = 50.0, 490.0, 0.02
    Mdiag = np.array([55.0, 80.0, 80.0, 2.0, 10.0, 10.0])
    thrust = 60.0 * n * ca.fabs(n) - 4.0 * n * ur
    X = thrust - 18.0 * ur * ca.fabs(ur) - 3.0 * (d_r ** 2 + d_s ** 2) * ur ** 2 + m * (vr * r - wr * q) + w[0]
    Y = -60.0 * ur * vr - 40.0 * vr * ca.fabs(vr) + 6.0 * ur * r + 25.0 * ur ** 2 * d_r - m * ur * r + w[1]
    Z = -70.0 * ur * wr + 5.0 * ur * q - 30.0 * ur ** 2 * (d_s + 0.3 * d_b) + m * ur * q + w[2]
    K = -3.0 * ur * p - zg * W * ca.cos(xr[4]) * ca.sin(xr[3]) + prop_torque * n * ca.fabs(n) + w[3]
    Mm = -12.0 * ur * q + 8.0 * ur * wr - zg * W * ca.sin(xr[4]) - 20.0 * ur ** 2 * (d_s - 0.2 * d_b) + w[4]
    N = -10.0 * ur * vr - 15.0 * ur * r - 9.0 * ur ** 2 * d_r + w[5]
    tau_vec = ca.vertcat(X, Y, Z, K, Mm, N)
    omega = ca.vertcat(p, q, r)
    dnu_c = -ca.cross(omega, nu_c)
    nu_dot = tau_vec / Mdiag + ca.vertcat(dnu_c, 0, 0, 0)
    eta_dot = ca.vertcat(_rzyx(xk[3], xk[4], xk[5]) @ nu[0:3], _tzyx(xk[3], xk[4]) @ nu[3:6])
    xdot = ca.vertcat(eta_dot, nu_dot)
    f = ca.Function("f", [x, xt, u, w], [xdot], ["x", "x_tau", "u", "w"], ["xdot"])
    lower = np.array([-0.35] * (len(names) - 1) + [0.0])
    upper = np.array([0.35] * (len(names) - 1) + [1500.0])
    model_id = f"toy-{len(names)}-tau{tau}-{'+'.join(delayed) if delay_on else 'none'}-k{prop_torque}{tag}"
    return ToyModel(f=f, state_names=STATES, input_names=names, disturbance_names=DISTURBANCES,
                    input_lower=lower, input_upper=upper, tau=float(tau), model_id=model_id,
                    _mass=np.diag(Mdiag))
