"""Hydrodynamic forces: added mass, the two hydrodynamic strategies, cross-flow drag.

Two named strategies, selected by ``hydrodynamics.form`` in the vehicle file:

* :class:`HealeyLienard` (``"healey_lienard"``, NPS AUV II): constant added mass
  from prime acceleration derivatives and Healey-Lienard polynomials in prime
  coefficients (the polynomial rows live in the vehicle file as data).
* :class:`FossenMCD` (``"fossen_mcd"``, REMUS 100 as in PVS): added mass of a
  prolate spheroid, added-mass Coriolis m2c(M_A) with the Munk moments removed,
  linear damping from the total mass matrix with a speed fade, hull lift/drag.

Cross-flow drag by strip theory (``crossflow.form``): :func:`crossflow_healey_block`
(NPS) and :func:`crossflow_hoerner` (PVS REMUS); the stations come from the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from ..inertia import prime_added_mass, prime_scales, spheroid_added_mass, spheroid_k_factors
from ..vehicle import Vehicle
from ..vehicle_schema import EQUATION_LETTERS, FIN_FACTORS, term_factors


def safe_sqrt(s):
    """sqrt(s) for s >= 0 whose derivative is finite everywhere.

    Equal to sqrt(s) for s > 0; at s = 0 the value is 0 and the derivative is 0
    (CasADi would otherwise form 0 * inf = NaN). Use it only where the true
    Jacobian limit at s = 0 does not depend on d sqrt(s) (the factor it meets
    vanishes there), which is the case in every use below.
    """
    positive = s > 0
    return ca.if_else(positive, ca.sqrt(ca.if_else(positive, s, 1)), 0)




def m2c(matrix: np.ndarray, nu):
    """C(nu) of a 6x6 mass matrix (Fossen eq. 3.46; MSS/PVS ``m2c``), SX.

    C = [[0, -S(M11 n1 + M12 n2)], [-S(M11 n1 + M12 n2), -S(M21 n1 + M22 n2)]],
    after symmetrising M.
    """
    from .kinematics import skew

    m = 0.5 * (np.asarray(matrix, dtype=float) + np.asarray(matrix, dtype=float).T)
    n1, n2 = nu[0:3], nu[3:6]
    a = ca.DM(m[:3, :3]) @ n1 + ca.DM(m[:3, 3:]) @ n2
    b = ca.DM(m[3:, :3]) @ n1 + ca.DM(m[3:, 3:]) @ n2
    top = ca.horzcat(ca.SX.zeros(3, 3), -skew(a))
    bottom = ca.horzcat(-skew(a), -skew(b))
    return ca.vertcat(top, bottom)


@dataclass(frozen=True)
class Flow:
    """The velocities one group of terms is evaluated with (at x or at x_tau).

    ``nu`` absolute BODY velocity, ``nu_c`` body current (3), ``nu_r`` relative
    velocity [nu_1 - nu_c; omega], ``eta`` position/attitude; ``inputs`` maps the
    actuator names (and ``delta_b`` = delta_bp + delta_bs) to SX.
    """

    eta: ca.SX
    nu: ca.SX
    nu_c: ca.SX
    nu_r: ca.SX
    inputs: Mapping[str, ca.SX]

    def factor(self, name: str):
        rel = {"u_r": 0, "v_r": 1, "w_r": 2, "p": 3, "q": 4, "r": 5}
        if name in rel:
            return self.nu_r[rel[name]]
        return self.inputs[name]


# --------------------------------------------------------------------------------------
# added mass M_A (numbers; one definition per form, used by the model and the load checks)
# --------------------------------------------------------------------------------------






# --------------------------------------------------------------------------------------
# Healey-Lienard (NPS AUV II)
# --------------------------------------------------------------------------------------
class HealeyLienard:
    """Prime-coefficient polynomials and constant added mass (reference §1.3-1.5).

    Each row ``{value, term, scale}`` of ``hydrodynamics.coefficients`` adds
    r_scale * value * term to its equation. Rows with ``eps`` belong to the
    ``propulsion`` delay group, rows with a fin angle to ``control_surfaces``,
    all others to ``hydrodynamics``. There is no C_A and no D matrix.
    """

    form = "healey_lienard"

    def __init__(self, vehicle: Vehicle, mass_rb: np.ndarray):
        d = vehicle.derived
        self.r = prime_scales(d["rho"], d["length"])
        self.length = d["length"]
        table = vehicle.section("hydrodynamics")
        self.rows: dict[str, list[tuple[int, float, tuple[str, ...]]]] = {
            "hydrodynamics": [], "control_surfaces": [], "propulsion": []}
        for name, row in table["coefficients"].items():
            factors = term_factors(row["term"])
            # the polynomial rows a delay group owns: eps rows -> propulsion, fin rows -> control surfaces
            if "eps" in factors:
                group = "propulsion"
            elif any(f in FIN_FACTORS for f in factors):
                group = "control_surfaces"
            else:
                group = "hydrodynamics"
            self.rows[group].append((EQUATION_LETTERS.index(name[0]), self.r[row["scale"]] * row["value"], factors))
        self._added_mass = prime_added_mass(vehicle)

    def added_mass(self) -> np.ndarray:
        return self._added_mass.copy()

    def uses_eps(self) -> bool:
        return bool(self.rows["propulsion"])

    def group_force(self, group: str, flow: Flow, eps=None):
        """Sum of the polynomial rows of one delay group, a 6-vector SX."""
        out = [ca.SX(0)] * 6
        for eq, gain, factors in self.rows.get(group, ()):
            term = ca.SX(gain)
            for f in factors:
                term = term * (eps if f == "eps" else flow.factor(f))
            out[eq] = out[eq] + term
        return ca.vertcat(*out)


# --------------------------------------------------------------------------------------
# Fossen M-C-D (REMUS 100, PVS)
# --------------------------------------------------------------------------------------


class FossenMCD:
    """Fossen's M-C-D form as in PVS ``remus100.py`` (reference §3.3, term by term).

    Group ``hydrodynamics``: -C_A(nu_r) nu_r - D(nu_r) nu_r + tau_liftdrag.
    """

    form = "fossen_mcd"

    def __init__(self, vehicle: Vehicle, mass_rb: np.ndarray):
        d = vehicle.derived
        h = vehicle.section("hydrodynamics")
        self.rho, self.length, self.diameter = d["rho"], d["length"], d["diameter"]
        self.b = d["b"]
        k = spheroid_k_factors(d["a"], d["b"])
        self.k_factors = k
        self._added_mass = spheroid_added_mass(vehicle)
        self.zeroed = tuple((int(i) - 1, int(j) - 1) for i, j in h["munk_moment_zeroed"])
        total = mass_rb + self._added_mass
        # W (z_g - z_b) > 0 is a load-time check of this form (vehicle_checks)
        restoring = d["W"] * (d["z_g"] - d["z_b"])
        w4 = math.sqrt(restoring / total[3, 3])
        w5 = math.sqrt(restoring / total[4, 4])
        self.natural_frequencies = (w4, w5)
        self.damping = np.array([
            total[0, 0] / h["T_surge"], total[1, 1] / h["T_sway"], total[2, 2] / h["T_heave"],
            2.0 * h["zeta_roll"] * w4 * total[3, 3], 2.0 * h["zeta_pitch"] * w5 * total[4, 4],
            total[5, 5] / h["T_yaw"],
        ])
        self.fade = float(h["damping_fade"])
        area = h["lift_area_factor"] * self.length * self.diameter
        aspect = self.diameter ** 2 / area
        self.lift = {
            "S": area,
            "CD_0": h["drag_cd0_factor"] * math.pi * self.b ** 2 / area,
            "AR": aspect,
            "CL_alpha": math.pi * aspect / (1.0 + math.sqrt(1.0 + (aspect / 2.0) ** 2)),
            "e": float(h["oswald"]),
        }

    def added_mass(self) -> np.ndarray:
        return self._added_mass.copy()

    def uses_eps(self) -> bool:
        return False

    def added_mass_coriolis(self, nu_r):
        """-C_A(nu_r) nu_r with the listed Munk-moment entries of C_A set to zero."""
        c_a = m2c(self._added_mass, nu_r)
        for i, j in self.zeroed:
            c_a[i, j] = 0
        return -(c_a @ nu_r)

    def damping_force(self, nu_r):
        """-D(nu_r) nu_r: linear damping, D11 and D22 faded by exp(-fade U_r)."""
        s = nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2
        fade = ca.exp(-self.fade * safe_sqrt(s))
        d = self.damping
        gains = [d[0] * fade, d[1] * fade, d[2], d[3], d[4], d[5]]
        return -ca.vertcat(*[gains[i] * nu_r[i] for i in range(6)])

    def lift_drag(self, nu_r):
        """Hull lift and drag (Beard & McLain), linear lift, no pitch moment."""
        u_r, w_r = nu_r[0], nu_r[2]
        speed2 = nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2  # U_r^2
        # atan2(0, 0): substitute u_r = 1 so the derivative stays finite; it meets U_r^2 = 0 there
        alpha = ca.atan2(w_r, ca.if_else(u_r ** 2 + w_r ** 2 > 0, u_r, 1))
        c = self.lift
        cl = c["CL_alpha"] * alpha
        cd = c["CD_0"] + cl ** 2 / (math.pi * c["e"] * c["AR"])
        f_d = 0.5 * self.rho * speed2 * c["S"] * cd
        f_l = 0.5 * self.rho * speed2 * c["S"] * cl
        ca_, sa = ca.cos(alpha), ca.sin(alpha)
        return ca.vertcat(-ca_ * f_d + sa * f_l, 0, -sa * f_d - ca_ * f_l, 0, 0, 0)

    def group_force(self, group: str, flow: Flow, eps=None):
        if group != "hydrodynamics":
            return ca.SX.zeros(6, 1)
        nu_r = flow.nu_r
        return self.added_mass_coriolis(nu_r) + self.damping_force(nu_r) + self.lift_drag(nu_r)


HYDRODYNAMICS_FORMS = {"healey_lienard": HealeyLienard, "fossen_mcd": FossenMCD}


# --------------------------------------------------------------------------------------
# cross-flow drag
# --------------------------------------------------------------------------------------
def strip_stations(length: float, n_stations: int) -> tuple[np.ndarray, float]:
    """Stations x_i = -L/2 + i dx, dx = L/(n - 1), i = 0..n-1, and the weight dx.

    Rectangle rule including both ends, as both references (effective length
    n dx = (1 + 1/(n-1)) L).
    """
    dx = length / (n_stations - 1)
    return np.array([-length / 2.0 + i * dx for i in range(n_stations)]), dx


def crossflow_healey_block(vehicle: Vehicle, flow: Flow):
    """Healey's block-shaped body cross-flow (reference §1.7), pitch sign fixed (§1.8.3).

    Per strip: v_x = v_r + x r, w_x = w_r - x q, d = C_dy H v_x^2 + C_dz B w_x^2,
    U = sqrt(v_x^2 + w_x^2) + reg; dY = -(rho/2) dx d v_x / U,
    dZ = -(rho/2) dx d w_x / U; N = sum x dY, M = -sum x dZ.
    """
    c = vehicle.section("crossflow")
    d = vehicle.derived
    x_i, dx = strip_stations(d["length"], c["n_stations"])
    v_r, w_r, q, r = flow.nu_r[1], flow.nu_r[2], flow.nu_r[4], flow.nu_r[5]
    c_y = c_z = c_m = c_n = 0
    for x in x_i:
        v_x = v_r + float(x) * r
        w_x = w_r - float(x) * q
        s = v_x ** 2 + w_x ** 2
        # d v_x / U is cubic over linear: substituting s = 1 at s = 0 keeps the value (0) and
        # gives the exact zero gradient there instead of 0 * inf = NaN.
        speed = ca.sqrt(ca.if_else(s > 0, s, 1)) + c["speed_regulariser"]
        mag = (c["C_dy"] * c["H_x"] * v_x ** 2 + c["C_dz"] * c["B_x"] * w_x ** 2) / speed
        c_y = c_y + dx * mag * v_x
        c_z = c_z + dx * mag * w_x
        c_m = c_m + dx * mag * w_x * float(x)
        c_n = c_n + dx * mag * v_x * float(x)
    half = d["rho"] / 2.0
    return ca.vertcat(0, -half * c_y, -half * c_z, 0, half * c_m, -half * c_n)


def crossflow_hoerner(vehicle: Vehicle, flow: Flow):
    """PVS cross-flow: Hoerner 2-D coefficient, sway and yaw only (reference §3.3).

    Y = -sum (rho/2) D C_d2D |v_x| v_x dx, N = -sum (rho/2) D C_d2D x |v_x| v_x dx,
    v_x = v_r + x r. Each |s| s is C^1.
    """
    c = vehicle.section("crossflow")
    d = vehicle.derived
    x_i, dx = strip_stations(d["length"], c["n_stations"])
    v_r, r = flow.nu_r[1], flow.nu_r[5]
    gain = 0.5 * d["rho"] * d["diameter"] * c["C_d2D"] * dx
    y = n = 0
    for x in x_i:
        v_x = v_r + float(x) * r
        load = gain * ca.fabs(v_x) * v_x
        y = y - load
        n = n - float(x) * load
    return ca.vertcat(0, y, 0, 0, 0, n)


def crossflow_none(vehicle: Vehicle, flow: Flow):
    return ca.SX.zeros(6, 1)


CROSSFLOW_FORMS = {"healey_block": crossflow_healey_block, "hoerner": crossflow_hoerner, "none": crossflow_none}
