"""The three sign errors of MSS ``npsauv.m`` HEAD (reference §1.8) and their size.

The model implements the physically correct signs only (no flag). The MSS form
is obtained here by adding the difference terms by hand, so the figures quoted
in models/README.md can be re-measured with

    python tests/test_model_sign_fixes.py
"""

from __future__ import annotations

import numpy as np
import pytest

import auv_symbolic as auv

HEAD = dict(rho=1025.0, g=9.81, mass=53400 / 9.81, buoyancy=53400.0)


def mss_minus_project(vehicle, x, w):
    """Generalised-force differences (MSS HEAD minus project), one 6-vector per fix."""
    d = vehicle.derived
    cf = vehicle.section("crossflow")
    c, s = np.cos, np.sin
    phi, theta, psi = x[3:6]
    R = np.array([[c(psi) * c(theta), -s(psi) * c(phi) + c(psi) * s(theta) * s(phi), s(psi) * s(phi) + c(psi) * c(phi) * s(theta)],
                  [s(psi) * c(theta), c(psi) * c(phi) + s(phi) * s(theta) * s(psi), -c(psi) * s(phi) + s(theta) * s(psi) * c(phi)],
                  [-s(theta), c(theta) * s(phi), c(theta) * c(phi)]])
    ur, vr, wr = x[6:9] - R.T @ w[6:9]
    p, q, r = x[9:12]
    m, xg, yg, zg = d["mass"], d["x_g"], d["y_g"], d["z_g"]
    heave = np.zeros(6)
    heave[2] = -2 * m * (ur * q - vr * p + zg * (p ** 2 + q ** 2) - xg * r * p - yg * r * q)
    gyro = np.zeros(6)
    gyro[4] = -2 * (d["Iz"] - d["Ix"]) * p * r
    L = d["length"]
    n = cf["n_stations"]
    dx = L / (n - 1)
    total = 0.0
    for i in range(n):
        xi = -L / 2 + i * dx
        vx, wx = vr + xi * r, wr - xi * q
        U = np.sqrt(vx ** 2 + wx ** 2) + cf["speed_regulariser"]
        dd = cf["C_dy"] * cf["H_x"] * vx ** 2 + cf["C_dz"] * cf["B_x"] * wx ** 2
        total += dx * xi * dd * wr / U
    crossflow = np.zeros(6)
    crossflow[4] = -d["rho"] * total
    return {"heave_coriolis": heave, "pitch_gyroscopic": gyro, "crossflow_pitch": crossflow}


def envelope(rng, n):
    for _ in range(n):
        x = np.zeros(12)
        x[3:5] = rng.uniform(-0.35, 0.35, 2)
        x[5] = rng.uniform(-np.pi, np.pi)
        x[6] = rng.uniform(0.5, 1.9)
        x[7:9] = rng.uniform(-0.3, 0.3, 2)
        x[9:12] = rng.uniform(-0.15, 0.15, 3)
        u = np.r_[rng.uniform(-0.349, 0.349, 4), rng.uniform(500, 1500)]
        w = np.r_[np.zeros(6), rng.uniform(-0.5, 0.5, 2), 0.0]
        yield x, u, w


def effects(n=2000, seed=0):
    """Largest |change| of (w_dot, q_dot) per fix over random envelope points, HEAD set."""
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(**HEAD)
    model = auv.build_model(vehicle)
    minv = np.linalg.inv(model.mass_matrix())
    out = {k: np.zeros(6) for k in ("heave_coriolis", "pitch_gyroscopic", "crossflow_pitch")}
    wdot = {"fixed": [], "mss": []}
    for x, u, w in envelope(np.random.default_rng(seed), n):
        diffs = mss_minus_project(vehicle, x, w)
        for key, tau in diffs.items():
            out[key] = np.maximum(out[key], np.abs(minv @ tau))
        xd = model.xdot(x, u, w)
        wdot["fixed"].append(abs(xd[8]))
        wdot["mss"].append(abs(xd[8] + (minv @ sum(diffs.values()))[2]))
    return out, {k: float(np.median(v)) for k, v in wdot.items()}


def test_each_fix_changes_the_model_and_only_the_fixed_form_conserves_energy():
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(**HEAD)
    model = auv.build_model(vehicle)
    for x, u, w in envelope(np.random.default_rng(1), 20):
        w = np.zeros(9)
        tau_rb = np.asarray(model.forces(x=x, u=u, w=w)["rigid_body"]).reshape(-1)
        diffs = mss_minus_project(vehicle, x, w)
        nu = x[6:12]
        assert abs(nu @ tau_rb) < 1e-9 * np.abs(tau_rb).max()
        # the MSS heave and pitch-gyroscopic forms do work: power = nu . delta_tau != 0
        assert abs(nu @ (diffs["heave_coriolis"] + diffs["pitch_gyroscopic"])) > 1e-3


def test_sign_fix_effect_sizes_are_of_the_reference_order():
    out, median = effects(n=300, seed=2)
    # reference §1.8: up to 0.105 m/s^2 in w_dot and 5.8e-3 rad/s^2 in q_dot (heave), 4.1e-3 (gyro),
    # 1.9e-3 (cross-flow pitch) over its envelope; ours is a similar envelope
    assert 0.03 < out["heave_coriolis"][2] < 0.3
    assert 1e-3 < out["heave_coriolis"][4] < 2e-2
    assert 1e-3 < out["pitch_gyroscopic"][4] < 1.5e-2
    assert 2e-4 < out["crossflow_pitch"][4] < 1e-2
    assert median["fixed"] < median["mss"]


if __name__ == "__main__":  # pragma: no cover - figures for models/README.md
    out, median = effects()
    names = ["u_dot", "v_dot", "w_dot", "p_dot", "q_dot", "r_dot"]
    for key, value in out.items():
        print(f"{key:18s} " + "  ".join(f"max|d {n}| = {v:.3g}" for n, v in zip(names, value) if v > 0))
    print(f"median |w_dot|: fixed {median['fixed']:.4f}, MSS form {median['mss']:.4f}")
    pytest  # noqa: B018
