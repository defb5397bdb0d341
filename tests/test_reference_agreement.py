"""The package's CasADi model against the independent numpy reference.

``tests/reference_models.py`` is written from the reference facts with its own
hard-coded coefficients and never imports the package's physics; here the
package's ``build_model(load_vehicle(name)).xdot`` must agree with it at
random points of the flight envelope.

Relative error, per point i and state component j::

    err[i, j] = |pkg[i, j] - ref[i, j]| / max(|ref[i, j]|, scale[j])
    scale[j]  = RMS over the sample points of ref[:, j]

so a component that happens to be near zero at one point is measured against
its typical size over the envelope instead of itself.  The bound is 1e-12.
Run ``python -m pytest tests/test_reference_agreement.py -q -s`` to see the
largest observed value per vehicle and the component where it occurs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import auv_symbolic as auv
from tests import reference_models as rm

RTOL = 1e-12
N_POINTS = 60
DEG = math.pi / 180.0

# Envelope per vehicle: (low, high) of each sampled quantity.
ENVELOPE = {
    "nps_auv2": {
        "u": (0.5, 2.0),  # m/s; 1500 rpm caps the steady speed at 1.88 m/s (§1.6)
        "vw": 0.3,  # |v|, |w| <= 0.3 m/s
        "p": 0.3,
        "qr": 0.15,  # rad/s
        "fin": 20.0 * DEG,  # MSS fin limit (§1.1)
        "rpm": (200.0, 1500.0),
        "cur_ne": 0.5,
        "cur_d": 0.1,  # m/s
        "force": 300.0,  # N
        "moment": 300.0,  # N m
        "n_inputs": 5,
    },
    "remus100": {
        "u": (0.5, 2.5),
        "vw": 0.2,
        "p": 0.5,
        "qr": 0.3,
        "fin": 15.0 * DEG,  # PVS fin limit (§3.3)
        "rpm": (200.0, 1525.0),
        "cur_ne": 0.3,
        "cur_d": 0.05,
        "force": 3.0,
        "moment": 0.3,
        "n_inputs": 3,
    },
}


def sample_points(name: str, count: int, seed: int, rpm=None):
    """Seeded random (x, u, w) in the envelope: attitudes within +-30 deg (psi
    anywhere), nonzero 3-D current and nonzero external forces everywhere."""
    env = ENVELOPE[name]
    rng = np.random.default_rng(seed)
    rpm = env["rpm"] if rpm is None else rpm
    X = np.zeros((count, 12))
    X[:, 0:3] = rng.uniform(-50.0, 50.0, (count, 3))
    X[:, 3:5] = rng.uniform(-30 * DEG, 30 * DEG, (count, 2))
    X[:, 5] = rng.uniform(-math.pi, math.pi, count)
    X[:, 6] = rng.uniform(*env["u"], count)
    X[:, 7:9] = rng.uniform(-env["vw"], env["vw"], (count, 2))
    X[:, 9] = rng.uniform(-env["p"], env["p"], count)
    X[:, 10:12] = rng.uniform(-env["qr"], env["qr"], (count, 2))
    n_fins = env["n_inputs"] - 1
    U = np.zeros((count, env["n_inputs"]))
    U[:, :n_fins] = rng.uniform(-env["fin"], env["fin"], (count, n_fins))
    U[:, -1] = rng.uniform(*rpm, count)
    W = np.zeros((count, 9))
    W[:, 0:3] = rng.uniform(-env["force"], env["force"], (count, 3))
    W[:, 3:6] = rng.uniform(-env["moment"], env["moment"], (count, 3))
    W[:, 6:8] = rng.uniform(-env["cur_ne"], env["cur_ne"], (count, 2))
    W[:, 8] = rng.uniform(-env["cur_d"], env["cur_d"], count)
    return X, U, W


def relative_errors(pkg: np.ndarray, ref: np.ndarray) -> np.ndarray:
    scale = np.sqrt(np.mean(ref**2, axis=0))
    return np.abs(pkg - ref) / np.maximum(np.abs(ref), scale)


def report(label: str, err: np.ndarray, state_names) -> float:
    i, j = np.unravel_index(np.argmax(err), err.shape)
    worst = float(err[i, j])
    print(f"\n[{label}] max relative error {worst:.3e} at point {i}, component {state_names[j]}")
    return worst


@pytest.fixture(scope="module")
def models():
    return {name: auv.build_model(auv.load_vehicle(name)) for name in ENVELOPE}


def reference(name: str, params=None):
    return lambda x, u, w: rm.reference_xdot(name, x, u, w, params)


def evaluate(fun, X, U, W):
    return np.array([np.asarray(fun(x, u, w), dtype=float).reshape(-1) for x, u, w in zip(X, U, W)])


@pytest.mark.parametrize("name", list(ENVELOPE))
def test_names_and_order(models, name):
    """The reference's argument order: the README's state order, the contract's inputs."""
    model = models[name]
    assert tuple(model.state_names) == (
        "x_n", "y_e", "z_d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
    )
    inputs = {
        "nps_auv2": ("delta_r", "delta_s", "delta_bp", "delta_bs", "n_rpm"),
        "remus100": ("delta_r", "delta_s", "n_rpm"),
    }[name]
    assert tuple(model.input_names) == inputs
    assert tuple(model.disturbance_names) == (
        "X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext",
        "current_n", "current_e", "current_d",
    )


@pytest.mark.parametrize("name", list(ENVELOPE))
def test_mass_matrix_agrees(models, name):
    ref = rm.nps_mass_matrix(rm.nps_parameters("paper")) if name == "nps_auv2" else rm.remus_parameters()["M"]
    got = np.asarray(models[name].mass_matrix(), dtype=float)
    assert got.shape == (6, 6)
    err = np.abs(got - ref).max() / np.abs(ref).max()
    print(f"\n[{name} mass matrix] max |dM| / max |M| = {err:.3e}")
    assert err <= RTOL


@pytest.mark.parametrize("name", list(ENVELOPE))
def test_xdot_agrees_with_reference(models, name):
    model = models[name]
    X, U, W = sample_points(name, N_POINTS, seed=2026 if name == "nps_auv2" else 100)
    ref = evaluate(reference(name), X, U, W)
    pkg = evaluate(model.xdot, X, U, W)
    err = relative_errors(pkg, ref)
    worst = report(name, err, model.state_names)
    assert worst <= RTOL


def test_nps_head_parameter_set_agrees():
    """MSS HEAD set (rho = 1025, g = 9.81, W = B = 53 400 N, m = W/g) through with_parameters."""
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(
        rho=1025.0, g=9.81, mass=53400 / 9.81, buoyancy=53400.0
    )
    model = auv.build_model(vehicle)
    params = rm.nps_parameters("head")
    ref_M = rm.nps_mass_matrix(params)
    assert np.abs(model.mass_matrix() - ref_M).max() <= RTOL * np.abs(ref_M).max()
    X, U, W = sample_points("nps_auv2", N_POINTS, seed=7)
    ref = evaluate(reference("nps_auv2", params), X, U, W)
    pkg = evaluate(model.xdot, X, U, W)
    worst = report("nps_auv2 HEAD set", relative_errors(pkg, ref), model.state_names)
    assert worst <= RTOL


@pytest.mark.parametrize("name", list(ENVELOPE))
def test_reverse_propeller_agrees(models, name):
    """Negative shaft speed: NPS sign(n) = -1 in eps (|n| kept small enough that
    eta > -2.98, §1.6); REMUS the n <= 0 branch with the KT0, KQ0 terms only."""
    rpm = (-600.0, -50.0) if name == "nps_auv2" else (-1525.0, -50.0)
    X, U, W = sample_points(name, 20, seed=31, rpm=rpm)
    X[:, 6] = np.maximum(X[:, 6], 0.8)
    ref = evaluate(reference(name), X, U, W)
    pkg = evaluate(models[name].xdot, X, U, W)
    worst = report(f"{name} reverse rpm", relative_errors(pkg, ref), models[name].state_names)
    assert worst <= RTOL


@pytest.mark.parametrize("name", list(ENVELOPE))
def test_delayed_model_on_the_diagonal_agrees(name):
    """build_model(vehicle, delay=StateDelay(0.1, terms=...)): f(x, x, u, w) equals
    the reference, with every delay term at once and with each term alone."""
    vehicle = auv.load_vehicle(name)
    terms_all = tuple(auv.DELAY_TERMS)
    X, U, W = sample_points(name, 20, seed=55)
    ref = evaluate(reference(name), X, U, W)
    for terms in [terms_all] + [(t,) for t in terms_all]:
        model = auv.build_model(vehicle, delay=auv.StateDelay(0.1, terms=terms))
        assert model.tau == 0.1
        f = model.f
        pkg = evaluate(lambda x, u, w: np.asarray(f(x, x, u, w)), X, U, W)
        worst = report(f"{name} delayed {terms}", relative_errors(pkg, ref), model.state_names)
        assert worst <= RTOL, terms
        pkg_xdot = evaluate(lambda x, u, w: model.xdot(x, u, w, x_tau=x), X, U, W)
        assert relative_errors(pkg_xdot, ref).max() <= RTOL, terms


# ---------------------------------------------------------------------------
# Jacobians: the package's exact (CasADi) Jacobian against central finite
# differences of the reference
# ---------------------------------------------------------------------------


def exact_jacobian(model):
    import casadi as ca

    xs = ca.SX.sym("x", 12)
    us = ca.SX.sym("u", model.n_inputs)
    ws = ca.SX.sym("w", 9)
    J = ca.jacobian(model.f(xs, xs, us, ws), xs)
    fun = ca.Function("J_pkg", [xs, us, ws], [J])
    return lambda x, u, w: np.array(fun(x, u, w), dtype=float)


def level_point(name: str):
    """Straight-and-level u = 1.5 m/s: NPS n = u/0.012 rad/s (§1.6), REMUS 896.243 rpm (§3.3)."""
    x = np.zeros(12)
    x[6] = 1.5
    if name == "nps_auv2":
        return x, np.array([0.0, 0.0, 0.0, 0.0, 1.5 / 0.012 * 60.0 / (2.0 * math.pi)])
    return x, np.array([0.0, 0.0, 896.243])


@pytest.mark.parametrize("name", list(ENVELOPE))
def test_exact_jacobian_agrees_with_reference_differences(models, name):
    """At the level point (v = w = q = r = 0, where the cross-flow |.| and sqrt
    sit at their non-smooth points) and at 5 random envelope points:
    |J_pkg - J_fd| <= 1e-6 * max(|J_fd|, max of |J_fd| over its row).

    At the level point the central difference of the strip terms |s| s at
    s = 0 is off by exactly h times the strip constant (measured: REMUS
    dv_dot/dv error 4.6e-6 relative at h = 1e-6, linear in h), so there the
    step is h = 1e-8; elsewhere h = 1e-6."""
    model = models[name]
    jac = exact_jacobian(model)
    X, U, W = sample_points(name, 5, seed=77)
    x0, u0 = level_point(name)
    points = [(x0, u0, np.zeros(9))] + list(zip(X, U, W))
    ref = reference(name)
    for k, (x, u, w) in enumerate(points):
        Jp = jac(x, u, w)
        assert np.isfinite(Jp).all(), k
        Jf = rm.fd_jacobian(lambda xx: ref(xx, u, w), x, h=1e-8 if k == 0 else 1e-6)
        scale = np.maximum(np.abs(Jf), np.abs(Jf).max(axis=1, keepdims=True))
        scale[scale == 0.0] = 1.0
        worst = (np.abs(Jp - Jf) / scale).max()
        assert worst <= 1e-6, (k, worst)


def test_nps_head_linearisation_figures_from_package():
    """§1.8 item 1 on the package's exact Jacobian, HEAD set: dw_dot/dq = -0.2368
    and (w, q, theta) eigenvalues -0.527 +- 0.169i, -0.058."""
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(
        rho=1025.0, g=9.81, mass=53400 / 9.81, buoyancy=53400.0
    )
    model = auv.build_model(vehicle)
    x0, u0 = level_point("nps_auv2")
    J = exact_jacobian(model)(x0, u0, np.zeros(9))
    assert J[8, 10] == pytest.approx(-0.2368, abs=5e-5)
    idx = [8, 10, 4]
    eig = np.sort_complex(np.linalg.eigvals(J[np.ix_(idx, idx)]))
    want = np.sort_complex(np.array([-0.527 - 0.169j, -0.527 + 0.169j, -0.058 + 0j]))
    np.testing.assert_allclose(eig, want, rtol=0, atol=5e-4)


# ---------------------------------------------------------------------------
# Power of the comparison: at these sample points a 1e-6 relative change of
# any single coefficient or parameter of the reference moves xdot by far more
# than the 1e-12 bound, so an error of that size in the package is caught.
# ---------------------------------------------------------------------------

DETECTABLE = 1e-9  # smallest measured effect is ~2e-9 (NPS Zpp, Mpp)


def _effect(fun, ref, X, U, W):
    return relative_errors(evaluate(fun, X, U, W), ref).max()


def test_every_nps_coefficient_and_parameter_is_visible(monkeypatch):
    X, U, W = sample_points("nps_auv2", N_POINTS, seed=2026)
    p = rm.nps_parameters("paper")
    ref = evaluate(lambda x, u, w: rm.nps_xdot(x, u, w, p), X, U, W)
    weak = {}
    for key, value in rm.NPS_COEF.items():
        monkeypatch.setitem(rm.NPS_COEF, key, value * (1 + 1e-6) if value else 1e-6)
        weak[key] = _effect(lambda x, u, w: rm.nps_xdot(x, u, w, p), ref, X, U, W)
        monkeypatch.setitem(rm.NPS_COEF, key, value)
    for key in ["rho", "mass", "W", "B", "L", "z_G", "I_x", "I_y", "I_z", "I_xy", "I_yz", "I_xz",
                "C_dy", "C_dz", "H_x", "B_x", "C_d0"]:
        q = dict(p)
        q[key] = q[key] * (1 + 1e-6)
        weak[key] = _effect(lambda x, u, w: rm.nps_xdot(x, u, w, q), ref, X, U, W)
    for flag in ["mss_heave_sign", "mss_pitch_gyro_sign", "mss_pitch_crossflow"]:
        weak[flag] = _effect(lambda x, u, w: rm.nps_xdot(x, u, w, p, **{flag: True}), ref, X, U, W)
        assert weak[flag] > 1e-2, flag
    low = {k: v for k, v in weak.items() if v < DETECTABLE}
    assert not low, low


def test_every_remus_parameter_is_visible():
    X, U, W = sample_points("remus100", N_POINTS, seed=100)
    p = rm.remus_parameters()
    ref = evaluate(lambda x, u, w: rm.remus_xdot(x, u, w, p), X, U, W)
    weak = {}
    keys = ["rho", "g", "L", "D", "T1", "T2", "T6", "zeta4", "zeta5", "e_oswald", "S_fin",
            "CL_delta_r", "CL_delta_s", "D_prop", "t_prop", "Va_factor", "Ja_max", "KT_0", "KQ_0",
            "KT_max", "KQ_max", "Cd_2D"]
    for key in keys:
        q = rm.remus_parameters(**{key: p[key] * (1 + 1e-6)})
        weak[key] = _effect(lambda x, u, w: rm.remus_xdot(x, u, w, q), ref, X, U, W)
    q = rm.remus_parameters(r_g=(0.0, 0.0, 0.02 * (1 + 1e-6)))
    weak["z_g"] = _effect(lambda x, u, w: rm.remus_xdot(x, u, w, q), ref, X, U, W)
    # the rounded Hoerner coefficient 1.19773 of §3.3 is caught as well
    q = rm.remus_parameters(Cd_2D=1.19773)
    assert _effect(lambda x, u, w: rm.remus_xdot(x, u, w, q), ref, X, U, W) > 1e-8
    low = {k: v for k, v in weak.items() if v < DETECTABLE}
    assert not low, low


@pytest.mark.parametrize(
    "name, lower, upper",
    [
        # §1.1: fins +-20 deg = 0.349066 rad, shaft +-1500 rpm
        ("nps_auv2", [-20 * DEG] * 4 + [-1500.0], [20 * DEG] * 4 + [1500.0]),
        # §3.2: PVS fins +-15 deg = 0.261799 rad, shaft +-1525 rpm
        ("remus100", [-15 * DEG] * 2 + [-1525.0], [15 * DEG] * 2 + [1525.0]),
    ],
)
def test_actuator_limits(models, name, lower, upper):
    np.testing.assert_allclose(models[name].input_lower, lower, rtol=1e-12, atol=0)
    np.testing.assert_allclose(models[name].input_upper, upper, rtol=1e-12, atol=0)
