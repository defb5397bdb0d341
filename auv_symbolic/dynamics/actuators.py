"""Control surfaces and propellers: generalised forces from actuator positions.

The inputs are the actual actuator positions (rad) and shaft speed (rpm); no
saturation or actuator dynamics here (those are plant options). The velocities
come from the :class:`~auv_symbolic.dynamics.hydrodynamics.Flow` the group is
evaluated with (x or x_tau); the actuator values are always u(t).
"""

from __future__ import annotations

import math

import casadi as ca

from ..vehicle import Vehicle
from ..inertia import prime_scales
from .hydrodynamics import Flow, safe_sqrt


# --------------------------------------------------------------------------------------
# propellers
# --------------------------------------------------------------------------------------
class HealeyPropeller:
    """Healey's propeller ratio eta and factor eps (reference §1.6), form ``healey_eta``.

    n = rpm 2 pi / 60 (rad/s); eta = k n / (u + 1e-10) with the ABSOLUTE u;
    Ct = c L^2 eta|eta| / 2, Ct1 = c L^2 / 2;
    eps = -1 + sign(n) sign(u + 1e-10) (sqrt(Ct + 1) - 1) / (sqrt(Ct1 + 1) - 1 + 1e-10);
    X_prop = r2 u_r^2 C_d0 (eta|eta| - 1), K = r3 Kprop u_r^2, N = r3 Nprop u_r^2.
    MSS divides by sign(u + 1e-10); for sign = +-1 the product is the same number
    and it stays finite at u = -1e-10.
    """

    form = "healey_eta"

    def __init__(self, vehicle: Vehicle):
        p = vehicle.section("propulsion")
        d = vehicle.derived
        self.p = p
        self.r = prime_scales(d["rho"], d["length"])
        self.length = d["length"]

    def eta(self, flow: Flow):
        n = flow.inputs["n_rpm"] * (2.0 * math.pi / 60.0)
        return self.p["eta_gain"] * n / (flow.nu[0] + self.p["u_regulariser"])

    def eps(self, flow: Flow):
        p = self.p
        n = flow.inputs["n_rpm"] * (2.0 * math.pi / 60.0)
        eta = self.eta(flow)
        ct = p["thrust_coefficient"] * self.length ** 2 * eta * ca.fabs(eta) / 2.0
        ct1 = p["thrust_coefficient"] * self.length ** 2 / 2.0
        sign = ca.sign(n) * ca.sign(flow.nu[0] + p["u_regulariser"])
        return -1.0 + sign * (ca.sqrt(ct + 1.0) - 1.0) / (math.sqrt(ct1 + 1.0) - 1.0 + p["eps_regulariser"])

    def force(self, flow: Flow):
        p = self.p
        u_r = flow.nu_r[0]
        eta = self.eta(flow)
        x_prop = self.r[2] * u_r ** 2 * p["C_d0"] * (eta * ca.fabs(eta) - 1.0)
        return ca.vertcat(x_prop, 0, 0, self.r[3] * p["Kprop"] * u_r ** 2, 0, self.r[3] * p["Nprop"] * u_r ** 2)


class WageningenPropeller:
    """PVS REMUS propeller (Allen et al. 2000; reference §3.3), form ``wageningen``.

    n = rpm / 60 (rev/s), V_a = w U with the ABSOLUTE U = |nu_1|;
    n > 0: X = rho D^4 (KT0 |n| n + (KTmax - KT0)/Ja_max (V_a / D) |n|), likewise K with
    D^5 and KQ; n <= 0: only the KT0, KQ0 terms. Surge (1 - t) X, roll factor * K.
    """

    form = "wageningen"

    def __init__(self, vehicle: Vehicle):
        self.p = vehicle.section("propulsion")
        self.rho = vehicle.derived["rho"]

    def thrust_torque(self, flow: Flow):
        p = self.p
        dp = p["diameter"]
        n = flow.inputs["n_rpm"] / 60.0
        speed = safe_sqrt(flow.nu[0] ** 2 + flow.nu[1] ** 2 + flow.nu[2] ** 2)
        v_a = p["wake_factor"] * speed
        abs_n = ca.fabs(n)
        x0 = self.rho * dp ** 4 * p["KT_0"] * abs_n * n
        k0 = self.rho * dp ** 5 * p["KQ_0"] * abs_n * n
        x1 = self.rho * dp ** 4 * ((p["KT_max"] - p["KT_0"]) / p["Ja_max"]) * (v_a / dp) * abs_n
        k1 = self.rho * dp ** 5 * ((p["KQ_max"] - p["KQ_0"]) / p["Ja_max"]) * (v_a / dp) * abs_n
        positive = n > 0
        return x0 + ca.if_else(positive, x1, 0), k0 + ca.if_else(positive, k1, 0)

    def force(self, flow: Flow):
        x_prop, k_prop = self.thrust_torque(flow)
        return ca.vertcat((1.0 - self.p["thrust_deduction"]) * x_prop, 0, 0,
                          self.p["roll_torque_factor"] * k_prop, 0, 0)


PROPULSION_FORMS = {"healey_eta": HealeyPropeller, "wageningen": WageningenPropeller}


# --------------------------------------------------------------------------------------
# control surfaces
# --------------------------------------------------------------------------------------
class PolynomialFins:
    """Fin forces given as Healey-Lienard polynomial rows (form ``polynomial``):
    the rows with a fin angle are evaluated by the hydrodynamic strategy."""

    form = "polynomial"

    def __init__(self, vehicle: Vehicle):
        pass

    def force(self, flow: Flow):
        return ca.SX.zeros(6, 1)


class LiftFins:
    """Rudder and stern-plane lift with induced drag (PVS; reference §3.3), form ``lift_fins``.

    X_r = -1/2 rho U_rh^2 A_r CL_dr dr^2, Y_r = -1/2 rho U_rh^2 A_r CL_dr dr,
    X_s = -1/2 rho U_rv^2 A_s CL_ds ds^2, Z_s = -1/2 rho U_rv^2 A_s CL_ds ds,
    U_rh^2 = u_r^2 + v_r^2, U_rv^2 = u_r^2 + w_r^2;
    tau = [X_r + X_s, Y_r, Z_s, 0, -x_s Z_s, x_r Y_r].
    """

    form = "lift_fins"

    def __init__(self, vehicle: Vehicle):
        c = vehicle.section("control_surfaces")
        d = vehicle.derived
        self.rho = d["rho"]
        area = c["fins_per_pair"] * c["fin_area"]
        self.gain_r = 0.5 * self.rho * area * c["CL_delta_r"]
        self.gain_s = 0.5 * self.rho * area * c["CL_delta_s"]
        self.x_r = c["x_rudder_over_length"] * d["length"]
        self.x_s = c["x_stern_over_length"] * d["length"]

    def force(self, flow: Flow):
        u_r, v_r, w_r = flow.nu_r[0], flow.nu_r[1], flow.nu_r[2]
        dr, ds = flow.inputs["delta_r"], flow.inputs["delta_s"]
        u_rh2 = u_r ** 2 + v_r ** 2
        u_rv2 = u_r ** 2 + w_r ** 2
        x_r = -self.gain_r * u_rh2 * dr ** 2
        y_r = -self.gain_r * u_rh2 * dr
        x_s = -self.gain_s * u_rv2 * ds ** 2
        z_s = -self.gain_s * u_rv2 * ds
        return ca.vertcat(x_r + x_s, y_r, z_s, 0, -self.x_s * z_s, self.x_r * y_r)


CONTROL_SURFACE_FORMS = {"polynomial": PolynomialFins, "lift_fins": LiftFins}
