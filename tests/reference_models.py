"""Independent pure-numpy reference models of NPS AUV II and REMUS 100.

Written from the published sources of the two vehicles only (MSS ``npsauv.m``
and Healey & Lienard 1993 for NPS AUV II, PythonVehicleSimulator ``remus100.py``
for REMUS 100; "§x.y" below are the sections of the table of facts drawn from
them that the project started from) and the conventions of the README.  Every coefficient is
hard-coded here from the reference tables; nothing is read from the package's
TOML files and nothing of the package's physics is imported, so a typo or a
sign error on either side shows up as a disagreement in
``tests/test_reference_agreement.py``.

The code is deliberately plain: scalar component formulas, explicit loops over
the strips, ``np.linalg.solve`` for M^-1.  It is slow and that is fine.

Conventions (README, "Conventions"):

* state  x = [x_n, y_e, z_d, phi, theta, psi, u, v, w, p, q, r]
* inputs NPS   [delta_r, delta_s, delta_bp, delta_bs, n_rpm]  (rad, rpm)
         REMUS [delta_r, delta_s, n_rpm]
  actual actuator positions; no saturation, no actuator states.
* disturbance w = [X_ext, Y_ext, Z_ext, K_ext, M_ext, N_ext,
                   current_n, current_e, current_d]
  The external generalised forces (body axes) are added to the force sum
  before M^-1.  The current is a constant NED velocity v_c; its body-axis
  value nu_c = R_zyx^T v_c (linear part only), nu_r = nu - nu_c enters the
  hydrodynamic, control, propeller and cross-flow terms (and, for NPS, the
  hand-written rigid-body terms, §1.1), and d(nu_c)/dt = -omega x nu_c is
  added to nu_dot.  The kinematics use the absolute nu.
"""

from __future__ import annotations

import math

import numpy as np

# ---------------------------------------------------------------------------
# §4 shared definitions
# ---------------------------------------------------------------------------


def rzyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_zyx(phi, theta, psi), BODY to NED, entry by entry as tabulated in §4."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def tzyx(phi: float, theta: float) -> np.ndarray:
    """T_zyx(phi, theta), body rates to Euler-angle rates (§4)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    return np.array(
        [
            [1.0, sphi * sth / cth, cphi * sth / cth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def skew(a) -> np.ndarray:
    """S(a) with S(a) x = a x x (§4)."""
    a1, a2, a3 = a
    return np.array([[0.0, -a3, a2], [a3, 0.0, -a1], [-a2, a1, 0.0]])


def cross(a, b) -> np.ndarray:
    """a x b written out (not np.cross, to stay a separate code path)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def gvect(W, B, theta, phi, r_g, r_b) -> np.ndarray:
    """Restoring vector g(eta) of §4 (MSS/PVS gvect); the dynamics subtract it."""
    xg, yg, zg = r_g
    xb, yb, zb = r_b
    sth, cth = math.sin(theta), math.cos(theta)
    sphi, cphi = math.sin(phi), math.cos(phi)
    return np.array(
        [
            (W - B) * sth,
            -(W - B) * cth * sphi,
            -(W - B) * cth * cphi,
            -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi,
            (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi,
            -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth,
        ]
    )


def _split(x, inp, w, n_inputs):
    x = np.asarray(x, dtype=float).reshape(-1)
    inp = np.asarray(inp, dtype=float).reshape(-1)
    if x.shape != (12,):
        raise ValueError(f"x must have 12 entries, got {x.shape}")
    if inp.shape != (n_inputs,):
        raise ValueError(f"u must have {n_inputs} entries, got {inp.shape}")
    if w is None:
        w = np.zeros(9)
    w = np.asarray(w, dtype=float).reshape(-1)
    if w.shape != (9,):
        raise ValueError(f"w must have 9 entries, got {w.shape}")
    return x, inp, w


def _current(x, w):
    """Body-axis current nu_c = R^T v_c and its rate -omega x nu_c (README, "Conventions")."""
    phi, theta, psi = x[3], x[4], x[5]
    R = rzyx(phi, theta, psi)
    v_c = w[6:9]
    nu_c = R.T @ v_c
    omega = x[9:12]
    dnu_c = -cross(omega, nu_c)
    return nu_c, dnu_c


def _kinematics(x) -> np.ndarray:
    """eta_dot = [R_zyx nu1; T_zyx nu2] with the absolute nu (§1.1, §3.2, §4)."""
    phi, theta, psi = x[3], x[4], x[5]
    return np.concatenate([rzyx(phi, theta, psi) @ x[6:9], tzyx(phi, theta) @ x[9:12]])


# ---------------------------------------------------------------------------
# §1 NPS AUV II (Healey-Lienard hybrid form of MSS npsauv.m, project fixes §1.8)
# ---------------------------------------------------------------------------

# §1.2 physical parameters that do not change between the parameter sets.
_NPS_GEOMETRY = {
    "L": 5.3,
    "x_G": 0.0,
    "y_G": 0.0,
    "z_G": 0.061,
    "x_B": 0.0,
    "y_B": 0.0,
    "z_B": 0.0,
    "I_x": 2038.0,
    "I_y": 13587.0,
    "I_z": 13587.0,
    # signed products of inertia as tabulated; the tensor entries are +13.58
    "I_xy": -13.58,
    "I_yz": -13.58,
    "I_xz": -13.58,
    "C_dy": 0.5,
    "C_dz": 0.6,
    "H_x": 0.53,
    "B_x": 0.53,
    "C_d0": 0.00385,
}

# §1.4 nondimensional coefficients (HEAD = pre-2024 values).
NPS_COEF = {
    # Surge X (§1.4 X table); rigid-body notes are implemented in _nps_rigid_body
    "Xudot": -7.6e-3,
    "Xvv": 5.3e-2,
    "Xww": 1.7e-1,
    "Xvr": 2.0e-2,
    "Xwq": -2.0e-1,
    "Xvp": -3.0e-3,
    "Xqq": -1.5e-2,
    "Xrr": 4.0e-3,
    "Xpr": 7.5e-4,
    "Xpp": 7.0e-3,
    "Xrdr": -1.0e-3,
    "Xqds": 2.5e-2,
    "Xqdb2": -1.3e-3,
    "Xvdr": 1.7e-3,
    "Xwds": 4.6e-2,
    "Xwdb2": 0.5e-2,
    "Xdsds": -1.0e-2,
    "Xdrdr": -1.0e-2,
    "Xqdsn": 2.0e-3,
    "Xwdsn": 3.5e-3,
    "Xdsdsn": -1.6e-3,
    # Sway Y
    "Yvdot": -5.5e-2,
    "Ypdot": 1.2e-4,
    "Yrdot": 1.2e-3,
    "Yv": -1.0e-1,
    "Yvw": 6.8e-2,
    "Yp": 3.0e-3,
    "Yr": 3.0e-2,
    "Yvq": 2.4e-2,
    "Ywp": 2.3e-1,
    "Ywr": -1.9e-2,
    "Ypq": 4.0e-3,
    "Yqr": -6.5e-3,
    "Ydr": 2.7e-2,
    # Heave Z
    "Zwdot": -2.4e-1,
    "Zqdot": -6.8e-3,
    "Zw": -3.0e-1,
    "Zvv": -6.8e-2,
    "Zq": -1.4e-1,
    "Zvp": -4.8e-2,
    "Zvr": 4.5e-2,
    "Zpp": 1.3e-4,
    "Zpr": 6.7e-3,
    "Zrr": -7.4e-3,
    "Zds": -7.3e-2,
    "Zdb2": -1.3e-2,
    "Zqn": -2.9e-3,
    "Zwn": -5.1e-3,
    "Zdsn": -1.0e-2,
    # Roll K
    "Kpdot": -1.0e-3,
    "Kvdot": 1.2e-4,
    "Krdot": -3.4e-5,
    "Kv": 3.1e-3,
    "Kvw": -1.9e-1,
    "Kp": -1.1e-2,
    "Kr": -8.4e-4,
    "Kvq": -5.1e-3,
    "Kwp": -1.3e-4,
    "Kwr": 1.4e-2,
    "Kpq": -6.9e-5,
    "Kqr": 1.7e-2,
    "Kpn": -5.7e-4,
    "Kprop": 0.0,
    "Kdb2": 0.0,
    # Pitch M
    "Mqdot": -1.7e-2,
    "Mwdot": -6.8e-3,
    "Muw": 1.0e-1,
    "Mvv": -2.6e-2,
    "Muq": -6.8e-2,
    "Mvp": 1.2e-3,
    "Mvr": 1.7e-2,
    "Mpp": 5.3e-5,
    "Mpr": 5.0e-3,
    "Mrr": 2.9e-3,
    "Mds": -4.1e-2,
    "Mdb2": 3.5e-3,
    "Mqn": -1.6e-3,
    "Mwn": -2.9e-3,
    "Mdsn": -5.2e-3,
    # Yaw N
    "Nrdot": -3.4e-3,
    "Nvdot": 1.2e-3,
    "Npdot": -3.4e-5,
    "Nv": -7.4e-3,
    "Nvw": -2.7e-2,
    "Np": -8.4e-4,
    "Nr": -1.6e-2,
    "Nvq": -1.0e-2,
    "Nwp": -1.7e-2,
    "Nwr": 7.4e-3,
    "Npq": -2.1e-2,
    "Nqr": 2.7e-3,
    "Ndr": -1.3e-2,
    "Nprop": 0.0,
}


def nps_parameters(which: str = "paper", **changes) -> dict:
    """Physical parameters of NPS AUV II.

    ``"paper"`` (default): the pre-2024 set the paper's eq. (4) was built from
    (§1.9): rho = 1000, mass = 5454.54 kg, g = 9.8, W = m g, B = W.
    ``"head"``: MSS HEAD (§1.2): rho = 1025, g = 9.81, W = B = 53 400 N,
    m = W/g.  ``changes`` override single entries (e.g. for a local variant).
    """
    p = dict(_NPS_GEOMETRY)
    if which == "paper":
        p.update(rho=1000.0, g=9.8, mass=5454.54)
        p["W"] = p["mass"] * p["g"]
        p["B"] = p["W"]
    elif which == "head":
        p.update(rho=1025.0, g=9.81, mass=53400.0 / 9.81)
        # W = m g as a package computing weight from mass does; B = 53 400 N
        p["W"] = p["mass"] * p["g"]
        p["B"] = 53400.0
    else:
        raise ValueError(f"unknown NPS parameter set {which!r}; use 'paper' or 'head'")
    p.update(changes)
    return p


def _nps_scales(p):
    """r_k = (rho/2) L^k, k = 2..5 (§1.3)."""
    half_rho = 0.5 * p["rho"]
    L = p["L"]
    return half_rho * L**2, half_rho * L**3, half_rho * L**4, half_rho * L**5


def nps_added_mass(p: dict) -> np.ndarray:
    """M_A = -r3 T A' T, T = diag(1,1,1,L,L,L) (§1.3), written entry by entry."""
    c = NPS_COEF
    r2, r3, r4, r5 = _nps_scales(p)
    MA = np.zeros((6, 6))
    MA[0, 0] = -r3 * c["Xudot"]
    MA[1, 1] = -r3 * c["Yvdot"]
    MA[1, 3] = -r4 * c["Ypdot"]
    MA[1, 5] = -r4 * c["Yrdot"]
    MA[2, 2] = -r3 * c["Zwdot"]
    MA[2, 4] = -r4 * c["Zqdot"]
    MA[3, 1] = -r4 * c["Kvdot"]
    MA[3, 3] = -r5 * c["Kpdot"]
    MA[3, 5] = -r5 * c["Krdot"]
    MA[4, 2] = -r4 * c["Mwdot"]
    MA[4, 4] = -r5 * c["Mqdot"]
    MA[5, 1] = -r4 * c["Nvdot"]
    MA[5, 3] = -r5 * c["Npdot"]
    MA[5, 5] = -r5 * c["Nrdot"]
    return MA


def nps_rigid_body_mass(p: dict) -> np.ndarray:
    """M_RB = [m I3, -m S(r_bg); m S(r_bg), I_g], I_g the tabulated tensor about the CO (§1.5)."""
    m = p["mass"]
    r_g = np.array([p["x_G"], p["y_G"], p["z_G"]])
    Ig = np.array(
        [
            [p["I_x"], -p["I_xy"], -p["I_xz"]],
            [-p["I_xy"], p["I_y"], -p["I_yz"]],
            [-p["I_xz"], -p["I_yz"], p["I_z"]],
        ]
    )
    MRB = np.zeros((6, 6))
    MRB[:3, :3] = m * np.eye(3)
    MRB[:3, 3:] = -m * skew(r_g)
    MRB[3:, :3] = m * skew(r_g)
    MRB[3:, 3:] = Ig
    return MRB


def nps_mass_matrix(p: dict | None = None) -> np.ndarray:
    """Constant M = M_RB + M_A of NPS AUV II (§1.5)."""
    p = nps_parameters() if p is None else p
    return nps_rigid_body_mass(p) + nps_added_mass(p)


def nps_propeller(u_abs: float, u_r: float, n_rpm: float, p: dict):
    """(X_prop, epsilon, eta) of §1.6; eta with the absolute u, force with u_r^2."""
    r2 = _nps_scales(p)[0]
    L = p["L"]
    n = n_rpm * 2.0 * math.pi / 60.0  # rpm -> rad/s (§1.1)
    eta = 0.012 * n / (u_abs + 1e-10)
    Ct = 0.008 * L**2 * eta * abs(eta) / 2.0
    Ct1 = 0.008 * L**2 / 2.0
    eps = -1.0 + (np.sign(n) / np.sign(u_abs + 1e-10)) * (math.sqrt(Ct + 1.0) - 1.0) / (
        math.sqrt(Ct1 + 1.0) - 1.0 + 1e-10
    )
    X_prop = r2 * u_r**2 * p["C_d0"] * (eta * abs(eta) - 1.0)
    return X_prop, float(eps), eta


def _nps_coefficient_forces(nu_r, inp, eps, p):
    """tau_coef: every non-acceleration row of §1.4 except X_prop (added separately)."""
    c = NPS_COEF
    r2, r3, r4, r5 = _nps_scales(p)
    ur, vr, wr, P, Q, R = nu_r
    dr, ds, dbp, dbs = inp[0], inp[1], inp[2], inp[3]
    db = dbp + dbs  # the "db2" coefficients multiply (dbp + dbs), not halved again (§1.4)

    X = (
        r2 * (c["Xvv"] * vr**2 + c["Xww"] * wr**2)
        + r3 * (c["Xvr"] * vr * R + c["Xwq"] * wr * Q + c["Xvp"] * vr * P)
        + r4 * (c["Xqq"] * Q**2 + c["Xrr"] * R**2 + c["Xpr"] * P * R + c["Xpp"] * P**2)
        + r3 * (c["Xrdr"] * ur * R * dr + c["Xqds"] * ur * Q * ds + c["Xqdb2"] * ur * Q * db)
        + r2
        * (
            c["Xvdr"] * ur * vr * dr
            + c["Xwds"] * ur * wr * ds
            + c["Xwdb2"] * ur * wr * db
            + c["Xdsds"] * ur**2 * ds**2
            + c["Xdrdr"] * ur**2 * dr**2
        )
        + r3 * c["Xqdsn"] * ur * Q * ds * eps
        + r2 * (c["Xwdsn"] * ur * wr * ds * eps + c["Xdsdsn"] * ur**2 * ds**2 * eps)
    )
    Y = (
        r2 * (c["Yv"] * ur * vr + c["Yvw"] * vr * wr)
        + r3
        * (
            c["Yp"] * ur * P
            + c["Yr"] * ur * R
            + c["Yvq"] * vr * Q
            + c["Ywp"] * wr * P
            + c["Ywr"] * wr * R
        )
        + r4 * (c["Ypq"] * P * Q + c["Yqr"] * Q * R)
        + r2 * c["Ydr"] * ur**2 * dr
    )
    Z = (
        r2 * (c["Zw"] * ur * wr + c["Zvv"] * vr**2)
        + r3 * (c["Zq"] * ur * Q + c["Zvp"] * vr * P + c["Zvr"] * vr * R)
        + r4 * (c["Zpp"] * P**2 + c["Zpr"] * P * R + c["Zrr"] * R**2)
        + r2 * (c["Zds"] * ur**2 * ds + c["Zdb2"] * ur**2 * db)
        + r3 * c["Zqn"] * ur * Q * eps
        + r2 * (c["Zwn"] * ur * wr * eps + c["Zdsn"] * ur**2 * ds * eps)
    )
    K = (
        r3 * (c["Kv"] * ur * vr + c["Kvw"] * vr * wr)
        + r4
        * (
            c["Kp"] * ur * P
            + c["Kr"] * ur * R
            + c["Kvq"] * vr * Q
            + c["Kwp"] * wr * P
            + c["Kwr"] * wr * R
        )
        + r5 * (c["Kpq"] * P * Q + c["Kqr"] * Q * R)
        + r4 * c["Kpn"] * ur * P * eps
        # Project: Kprop with u_r^2 (MSS writes u_r^3; Kprop = 0 anyway), §1.4
        + r3 * c["Kprop"] * ur**2
        + r3 * c["Kdb2"] * ur**2 * db
    )
    M = (
        r3 * (c["Muw"] * ur * wr + c["Mvv"] * vr**2)
        + r4 * (c["Muq"] * ur * Q + c["Mvp"] * vr * P + c["Mvr"] * vr * R)
        + r5 * (c["Mpp"] * P**2 + c["Mpr"] * P * R + c["Mrr"] * R**2)
        + r3 * (c["Mds"] * ur**2 * ds + c["Mdb2"] * ur**2 * db)
        + r4 * c["Mqn"] * ur * Q * eps
        + r3 * (c["Mwn"] * ur * wr * eps + c["Mdsn"] * ur**2 * ds * eps)
    )
    N = (
        r3 * (c["Nv"] * ur * vr + c["Nvw"] * vr * wr)
        + r4
        * (
            c["Np"] * ur * P
            + c["Nr"] * ur * R
            + c["Nvq"] * vr * Q
            + c["Nwp"] * wr * P
            + c["Nwr"] * wr * R
        )
        + r5 * (c["Npq"] * P * Q + c["Nqr"] * Q * R)
        + r3 * c["Ndr"] * ur**2 * dr
        + r3 * c["Nprop"] * ur**2
    )
    return np.array([X, Y, Z, K, M, N])


def _nps_rigid_body(nu_r, p, *, mss_heave_sign=False, mss_pitch_gyro_sign=False):
    """Hand-written rigid-body terms, Project column of the §1.5 table.

    Relative u_r, v_r, w_r, absolute p, q, r; I_xy etc. the signed products of
    inertia as tabulated.  The two flags give MSS HEAD's wrong signs (§1.8 items
    1 and 2) for local variants only.
    """
    m = p["mass"]
    xG, yG, zG = p["x_G"], p["y_G"], p["z_G"]
    Ix, Iy, Iz = p["I_x"], p["I_y"], p["I_z"]
    Ixy, Iyz, Ixz = p["I_xy"], p["I_yz"], p["I_xz"]
    ur, vr, wr, P, Q, R = nu_r
    X = m * (vr * R - wr * Q + xG * (Q**2 + R**2) - yG * P * Q - zG * P * R)
    Y = m * (-ur * R + wr * P - xG * P * Q + yG * (P**2 + R**2) - zG * Q * R)
    Z = m * (ur * Q - vr * P + zG * (P**2 + Q**2) - xG * R * P - yG * R * Q)
    if mss_heave_sign:
        Z = -Z
    K = (
        -(Iz - Iy) * Q * R
        - Ixy * P * R
        + Iyz * (Q**2 - R**2)
        + Ixz * P * Q
        - m * (yG * (vr * P - ur * Q) - zG * (ur * R - wr * P))
    )
    gyro = (Iz - Ix) * P * R
    if mss_pitch_gyro_sign:
        gyro = -gyro
    M = (
        gyro
        + Ixy * Q * R
        - Iyz * P * Q
        - Ixz * (P**2 - R**2)
        + m * (xG * (vr * P - ur * Q) + zG * (vr * R - wr * Q))
    )
    N = (
        (Ix - Iy) * P * Q
        + Ixy * (P**2 - Q**2)
        + Iyz * P * R
        - Ixz * Q * R
        - m * (xG * (ur * R - wr * P) - yG * (wr * Q - vr * R))
    )
    return np.array([X, Y, Z, K, M, N])


def _nps_crossflow(nu_r, p, *, mss_pitch_crossflow=False):
    """Strip-theory cross-flow drag of §1.7 with the project's pitch-moment fix.

    11 stations x_i = -L/2 + i L/10, each weighted by dx = L/10.
    """
    L = p["L"]
    half_rho = 0.5 * p["rho"]
    _, vr, wr, _, Q, R = nu_r
    dx = L / 10.0
    Cy = Cz = Cn = 0.0
    Mcf = 0.0
    for i in range(11):
        xi = -L / 2.0 + i * L / 10.0
        v_x = vr + xi * R
        w_x = wr - xi * Q
        U_cf = math.sqrt(v_x**2 + w_x**2) + 1e-6
        d = p["C_dy"] * p["H_x"] * v_x**2 + p["C_dz"] * p["B_x"] * w_x**2
        Cy += dx * d * v_x / U_cf
        Cz += dx * d * w_x / U_cf
        Cn += dx * d * v_x * xi / U_cf
        if mss_pitch_crossflow:
            Mcf += -half_rho * dx * d * (wr + xi * Q) * xi / U_cf
        else:
            # dZ = -(rho/2) dx d w_x / U_cf per strip and M = -sum x dZ (§1.8 item 3)
            Mcf += half_rho * dx * xi * d * (wr - xi * Q) / U_cf
    return np.array([0.0, -half_rho * Cy, -half_rho * Cz, 0.0, Mcf, -half_rho * Cn])


def nps_forces(x, inp, w=None, p: dict | None = None, **variant) -> dict:
    """The parts of the NPS force sum of §1.5 at one point (for tests).

    Returns a dict with nu_r, nu_c, dnu_c, eps, eta, coef (tau_coef without
    X_prop), prop ([X_prop, 0, ...]), rb, cf, g (restoring, to be subtracted),
    ext and total = coef + prop + rb + cf - g + ext.
    """
    p = nps_parameters() if p is None else p
    x, inp, w = _split(x, inp, w, 5)
    nu_c, dnu_c = _current(x, w)
    nu_r = x[6:12].copy()
    nu_r[:3] -= nu_c
    X_prop, eps, eta = nps_propeller(x[6], nu_r[0], inp[4], p)
    coef = _nps_coefficient_forces(nu_r, inp, eps, p)
    prop = np.array([X_prop, 0, 0, 0, 0, 0.0])
    rb = _nps_rigid_body(
        nu_r,
        p,
        mss_heave_sign=variant.get("mss_heave_sign", False),
        mss_pitch_gyro_sign=variant.get("mss_pitch_gyro_sign", False),
    )
    cf = _nps_crossflow(nu_r, p, mss_pitch_crossflow=variant.get("mss_pitch_crossflow", False))
    g = gvect(
        p["W"],
        p["B"],
        x[4],
        x[3],
        (p["x_G"], p["y_G"], p["z_G"]),
        (p["x_B"], p["y_B"], p["z_B"]),
    )
    ext = w[:6].copy()
    total = coef + prop + rb + cf - g + ext
    return {
        "nu_r": nu_r,
        "nu_c": nu_c,
        "dnu_c": dnu_c,
        "eps": eps,
        "eta": eta,
        "coef": coef,
        "prop": prop,
        "rb": rb,
        "cf": cf,
        "g": g,
        "ext": ext,
        "total": total,
    }


def nps_xdot(x, inp, w=None, p: dict | None = None, **variant) -> np.ndarray:
    """xdot of NPS AUV II (12 states, the README's state order).

    ``variant`` flags (all False by default; True gives MSS HEAD's form, for
    local checks only): mss_heave_sign, mss_pitch_gyro_sign, mss_pitch_crossflow.
    """
    p = nps_parameters() if p is None else p
    x, inp, w = _split(x, inp, w, 5)
    parts = nps_forces(x, inp, w, p, **variant)
    nu_dot = np.linalg.solve(nps_mass_matrix(p), parts["total"])
    nu_dot[:3] += parts["dnu_c"]
    return np.concatenate([_kinematics(x), nu_dot])


# ---------------------------------------------------------------------------
# §3.2-3.3 REMUS 100 as in PythonVehicleSimulator (the PVS form, term by term)
# ---------------------------------------------------------------------------

# Hoerner 2-D coefficient at B/(2T) = 0.5, linear interpolation between
# (0.4933, 1.2108) and (0.5585, 1.0836): use the exact value (§3.3).
REMUS_CD2D = 1.1977288343558283


def remus_parameters(**changes) -> dict:
    """Parameters and derived constants of the PVS REMUS 100 (§3.3)."""
    p = {
        "rho": 1026.0,
        "g": 9.81,
        "L": 1.6,
        "D": 0.19,
        "r_g": (0.0, 0.0, 0.02),
        "r_b": (0.0, 0.0, 0.0),
        "T1": 20.0,
        "T2": 20.0,
        "T6": 1.0,
        "zeta4": 0.3,
        "zeta5": 0.8,
        "e_oswald": 0.7,
        "S_fin": 0.00665,
        "CL_delta_r": 0.5,
        "CL_delta_s": 0.7,
        "D_prop": 0.14,
        "t_prop": 0.1,
        "Va_factor": 0.944,
        "Ja_max": 0.6632,
        "KT_0": 0.4566,
        "KQ_0": 0.0700,
        "KT_max": 0.1798,
        "KQ_max": 0.0312,
        "Cd_2D": REMUS_CD2D,
    }
    p.update(changes)
    L, D, rho = p["L"], p["D"], p["rho"]
    a, b = L / 2.0, D / 2.0
    p["a"], p["b"] = a, b
    m = 4.0 / 3.0 * math.pi * rho * a * b**2
    p["mass"] = m
    p["I_x"] = 0.4 * m * b**2  # about the CG
    p["I_y"] = 0.2 * m * (a**2 + b**2)
    p["I_z"] = p["I_y"]
    p["W"] = m * p["g"]
    p["B"] = p["W"]
    # Lamb's k-factors of the prolate spheroid (Imlay 1961), §3.3
    e = math.sqrt(1.0 - (b / a) ** 2)
    lg = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (0.5 * lg - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * lg
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    kp = e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    p.update(e_spheroid=e, alpha0=alpha0, beta0=beta0, k1=k1, k2=k2, k_prime=kp)
    # M_RB = H^T diag(m, m, m, Ix, Iy, Iz) H with H(r) = [[I3, S(r)^T], [0, I3]]
    H = np.eye(6)
    H[:3, 3:] = skew(p["r_g"]).T
    MRB = H.T @ np.diag([m, m, m, p["I_x"], p["I_y"], p["I_z"]]) @ H
    MA = np.diag([m * k1, m * k2, m * k2, 0.3 * p["I_x"], kp * p["I_y"], kp * p["I_y"]])
    Mtot = MRB + MA
    p["M_RB"], p["M_A"], p["M"] = MRB, MA, Mtot
    zg_minus_zb = p["r_g"][2] - p["r_b"][2]
    w4 = math.sqrt(p["W"] * zg_minus_zb / Mtot[3, 3])
    w5 = math.sqrt(p["W"] * zg_minus_zb / Mtot[4, 4])
    p["omega4"], p["omega5"] = w4, w5
    p["D_lin"] = np.diag(
        [
            Mtot[0, 0] / p["T1"],
            Mtot[1, 1] / p["T2"],
            Mtot[2, 2] / p["T2"],
            2.0 * p["zeta4"] * w4 * Mtot[3, 3],
            2.0 * p["zeta5"] * w5 * Mtot[4, 4],
            Mtot[5, 5] / p["T6"],
        ]
    )
    # hull lift/drag (Beard & McLain), §3.3
    p["S_hull"] = 0.7 * L * D
    p["CD_0"] = 0.42 * math.pi * b**2 / p["S_hull"]
    p["AR"] = D**2 / p["S_hull"]
    p["CL_alpha"] = math.pi * p["AR"] / (1.0 + math.sqrt(1.0 + (p["AR"] / 2.0) ** 2))
    p["A_r"] = 2.0 * p["S_fin"]
    p["A_s"] = 2.0 * p["S_fin"]
    p["x_r"] = -a
    p["x_s"] = -a
    return p


def _remus_crb_times_nu(nu_r, p):
    """C_RB(nu_r) nu_r in closed form (§3.3): equals m2c(M_RB, nu_r) nu_r."""
    m = p["mass"]
    r_g = np.array(p["r_g"])
    v1 = nu_r[:3]
    om = nu_r[3:]
    I_O = np.diag([p["I_x"], p["I_y"], p["I_z"]]) - m * skew(r_g) @ skew(r_g)
    lin = m * (cross(om, v1) + cross(om, cross(om, r_g)))
    ang = cross(om, I_O @ om) + m * cross(r_g, cross(om, v1))
    return np.concatenate([lin, ang])


def _remus_ca_times_nu(nu_r, p):
    """C_A(nu_r) nu_r with the eight Munk entries zeroed, component by component (§3.3)."""
    A11, A22, A33, A44, A55, A66 = np.diag(p["M_A"])
    ur, vr, wr, P, Q, R = nu_r
    return np.array(
        [
            0.0,
            -A33 * wr * P,
            A22 * vr * P,
            (A33 - A22) * vr * wr + (A66 - A55) * Q * R,
            (A44 - A66) * P * R,
            (A55 - A44) * P * Q,
        ]
    )


def remus_forces(x, inp, w=None, p: dict | None = None) -> dict:
    """Parts of the PVS REMUS 100 force sum at one point (for tests).

    total = tau + tau_liftdrag + tau_cf - C_RB nu_r - C_A nu_r - D nu_r - g + ext.
    """
    p = remus_parameters() if p is None else p
    x, inp, w = _split(x, inp, w, 3)
    nu_c, dnu_c = _current(x, w)
    nu_r = x[6:12].copy()
    nu_r[:3] -= nu_c
    ur, vr, wr, P, Q, R = nu_r
    rho = p["rho"]
    dr, ds, n_rpm = inp

    U_abs = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2)
    U_r = math.sqrt(ur**2 + vr**2 + wr**2)
    U_rh = math.sqrt(ur**2 + vr**2)
    U_rv = math.sqrt(ur**2 + wr**2)

    # linear damping, D11 and D22 faded by exp(-3 U_r) (§3.3)
    Dm = p["D_lin"].copy()
    fade = math.exp(-3.0 * U_r)
    Dm[0, 0] *= fade
    Dm[1, 1] *= fade
    damping = -(Dm @ nu_r)

    # hull lift and drag
    alpha = math.atan2(wr, ur)
    CL = p["CL_alpha"] * alpha
    CD = p["CD_0"] + CL**2 / (math.pi * p["e_oswald"] * p["AR"])
    F_D = 0.5 * rho * U_r**2 * p["S_hull"] * CD
    F_L = 0.5 * rho * U_r**2 * p["S_hull"] * CL
    liftdrag = np.array(
        [
            -math.cos(alpha) * F_D + math.sin(alpha) * F_L,
            0.0,
            -math.sin(alpha) * F_D - math.cos(alpha) * F_L,
            0.0,
            0.0,
            0.0,
        ]
    )

    # cross-flow drag, 21 stations of width L/20, sway and yaw only
    L, Dh = p["L"], p["D"]
    Ycf = 0.0
    Ncf = 0.0
    for i in range(21):
        xi = -L / 2.0 + i * L / 20.0
        s = vr + xi * R
        Ycf -= 0.5 * rho * Dh * p["Cd_2D"] * abs(s) * s * L / 20.0
        Ncf -= 0.5 * rho * Dh * p["Cd_2D"] * xi * abs(s) * s * L / 20.0
    crossflow = np.array([0.0, Ycf, 0.0, 0.0, 0.0, Ncf])

    # fins
    X_r = -0.5 * rho * U_rh**2 * p["A_r"] * p["CL_delta_r"] * dr**2
    X_s = -0.5 * rho * U_rv**2 * p["A_s"] * p["CL_delta_s"] * ds**2
    Y_r = -0.5 * rho * U_rh**2 * p["A_r"] * p["CL_delta_r"] * dr
    Z_s = -0.5 * rho * U_rv**2 * p["A_s"] * p["CL_delta_s"] * ds

    # propeller (Allen et al. 2000), n in rev/s, V_a with the absolute U
    n = n_rpm / 60.0
    Dp = p["D_prop"]
    Va = p["Va_factor"] * U_abs
    if n > 0.0:
        X_prop = rho * Dp**4 * (
            p["KT_0"] * abs(n) * n + (p["KT_max"] - p["KT_0"]) / p["Ja_max"] * (Va / Dp) * abs(n)
        )
        K_prop = rho * Dp**5 * (
            p["KQ_0"] * abs(n) * n + (p["KQ_max"] - p["KQ_0"]) / p["Ja_max"] * (Va / Dp) * abs(n)
        )
    else:
        X_prop = rho * Dp**4 * p["KT_0"] * abs(n) * n
        K_prop = rho * Dp**5 * p["KQ_0"] * abs(n) * n

    tau = np.array(
        [
            (1.0 - p["t_prop"]) * X_prop + X_r + X_s,
            Y_r,
            Z_s,
            K_prop / 10.0,
            -p["x_s"] * Z_s,
            p["x_r"] * Y_r,
        ]
    )
    crb = _remus_crb_times_nu(nu_r, p)
    ca = _remus_ca_times_nu(nu_r, p)
    g = gvect(p["W"], p["B"], x[4], x[3], p["r_g"], p["r_b"])
    ext = w[:6].copy()
    total = tau + liftdrag + crossflow - crb - ca + damping - g + ext
    return {
        "nu_r": nu_r,
        "nu_c": nu_c,
        "dnu_c": dnu_c,
        "tau": tau,
        "X_prop": X_prop,
        "K_prop": K_prop,
        "liftdrag": liftdrag,
        "crossflow": crossflow,
        "crb": crb,
        "ca": ca,
        "damping": damping,
        "g": g,
        "ext": ext,
        "total": total,
    }


def remus_xdot(x, inp, w=None, p: dict | None = None) -> np.ndarray:
    """xdot of the PVS REMUS 100 (12 states, the README's state order)."""
    p = remus_parameters() if p is None else p
    x, inp, w = _split(x, inp, w, 3)
    parts = remus_forces(x, inp, w, p)
    nu_dot = np.linalg.solve(p["M"], parts["total"])
    nu_dot[:3] += parts["dnu_c"]
    return np.concatenate([_kinematics(x), nu_dot])


def reference_xdot(name: str, x, inp, w=None, p: dict | None = None) -> np.ndarray:
    """Dispatch by vehicle name ("nps_auv2" or "remus100")."""
    if name == "nps_auv2":
        return nps_xdot(x, inp, w, p)
    if name == "remus100":
        return remus_xdot(x, inp, w, p)
    raise ValueError(f"no reference model for {name!r}")


def fd_jacobian(f, x0, h=1e-6):
    """Central finite differences of ``f`` at ``x0``, relative step ``h`` (a test helper)."""
    x0 = np.asarray(x0, dtype=float)
    f0 = f(x0)
    J = np.zeros((f0.size, x0.size))
    for j in range(x0.size):
        step = h * max(1.0, abs(x0[j]))
        e = np.zeros_like(x0)
        e[j] = step
        J[:, j] = (f(x0 + e) - f(x0 - e)) / (2.0 * step)
    return J
