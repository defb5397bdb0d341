"""Physics checks of the symbolic model that would catch a sign flip.

Each check compares against something outside the model's code path: a
hand-written table of the reference, an energy identity, a symmetry, the
paper's mass matrix, finite differences, or the model without delay.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.dynamics import DELAY_TERMS, StateDelay, build_model

VEHICLES = ("nps_auv2", "remus100")
HEAD = dict(rho=1025.0, g=9.81, mass=53400 / 9.81, buoyancy=53400.0)  # MSS HEAD set (reference §1.2)


@pytest.fixture(scope="module")
def models():
    return {name: build_model(name) for name in VEHICLES}


def random_point(model, rng, current=True, external=True):
    """A point of the flight envelope: x, u, w."""
    x = np.zeros(12)
    x[0:3] = rng.uniform(-50, 50, 3)
    x[3:5] = rng.uniform(-0.4, 0.4, 2)
    x[5] = rng.uniform(-np.pi, np.pi)
    x[6] = rng.uniform(0.5, 2.2)
    x[7:9] = rng.uniform(-0.3, 0.3, 2)
    x[9:12] = rng.uniform(-0.2, 0.2, 3)
    lim = np.asarray(model.input_upper)
    u = rng.uniform(-1, 1, model.n_inputs) * lim
    u[-1] = rng.uniform(300, lim[-1])
    w = np.zeros(9)
    if external:
        scale = 0.01 * model.mass_matrix()[0, 0]
        w[0:6] = rng.uniform(-1, 1, 6) * scale
    if current:
        w[6:9] = rng.uniform(-0.5, 0.5, 3) * np.array([1, 1, 0.2])
    return x, u, w


def forces(model, x, u, w, name):
    out = model.forces(x=x, u=u, w=w)
    return np.asarray(out[name], dtype=float).reshape(-1)


def rzyx(phi, theta, psi):
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


def relative_velocity(x, w):
    nu = x[6:12].copy()
    nu[0:3] -= rzyx(*x[3:6]).T @ w[6:9]
    return nu


# --------------------------------------------------------------------------------------
# rigid body
# --------------------------------------------------------------------------------------
def nps_rigid_body_table(m, rg, Ix, Iy, Iz, Ixy, Iyz, Ixz, nu_r):
    """The hand-written NPS rigid-body terms, project column of reference §1.5."""
    xg, yg, zg = rg
    ur, vr, wr, p, q, r = nu_r
    return np.array([
        m * (vr * r - wr * q + xg * (q ** 2 + r ** 2) - yg * p * q - zg * p * r),
        m * (-ur * r + wr * p - xg * p * q + yg * (p ** 2 + r ** 2) - zg * q * r),
        m * (ur * q - vr * p + zg * (p ** 2 + q ** 2) - xg * r * p - yg * r * q),
        -(Iz - Iy) * q * r - Ixy * p * r + Iyz * (q ** 2 - r ** 2) + Ixz * p * q
        - m * (yg * (vr * p - ur * q) - zg * (ur * r - wr * p)),
        (Iz - Ix) * p * r + Ixy * q * r - Iyz * p * q - Ixz * (p ** 2 - r ** 2)
        + m * (xg * (vr * p - ur * q) + zg * (vr * r - wr * q)),
        (Ix - Iy) * p * q + Ixy * (p ** 2 - q ** 2) + Iyz * p * r - Ixz * q * r
        - m * (xg * (ur * r - wr * p) - yg * (wr * q - vr * r)),
    ])


@pytest.mark.parametrize("offsets", [{}, {"x_g": 0.12, "y_g": -0.07, "Iz": 14000.0}])
def test_rigid_body_coriolis_equals_nps_hand_table(offsets):
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(**HEAD, **offsets)
    model = build_model(vehicle)
    d = vehicle.derived
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, u, w = random_point(model, rng)
        expected = nps_rigid_body_table(d["mass"], (d["x_g"], d["y_g"], d["z_g"]), d["Ix"], d["Iy"], d["Iz"],
                                        d["Ixy"], d["Iyz"], d["Ixz"], relative_velocity(x, w))
        got = forces(model, x, u, w, "rigid_body")
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def m2c_numpy(M, nu):
    M = 0.5 * (M + M.T)
    S = lambda a: np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])  # noqa: E731
    a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -S(a)
    C[3:, :3] = -S(a)
    C[3:, 3:] = -S(b)
    return C


def test_remus_rigid_body_coriolis_equals_m2c_of_mrb(models):
    model = models["remus100"]
    m_rb = model.info["mass_rb"]
    # M_RB = H^T diag(m, m, m, I_CG) H (reference §3.3)
    d = model.vehicle.derived
    H = np.eye(6)
    zg = d["z_g"]
    H[:3, 3:] = np.array([[0, -zg, 0], [zg, 0, 0], [0, 0, 0]]).T
    core = np.diag([d["mass"]] * 3 + [d["Ix"], d["Iy"], d["Iz"]])
    np.testing.assert_allclose(m_rb, H.T @ core @ H, rtol=1e-14, atol=1e-14)
    assert m_rb[0, 4] == pytest.approx(0.620588, abs=1e-6)
    rng = np.random.default_rng(2)
    for _ in range(20):
        x, u, w = random_point(model, rng)
        nu_r = relative_velocity(x, w)
        expected = -m2c_numpy(m_rb, nu_r) @ nu_r
        got = forces(model, x, u, w, "rigid_body")
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-13 * np.abs(expected).max())


@pytest.mark.parametrize("name", VEHICLES)
def test_rigid_body_coriolis_does_no_work(name):
    changes = {"x_g": 0.05, "y_g": -0.03}
    model = build_model(auv.load_vehicle(name).with_parameters(**changes))
    rng = np.random.default_rng(3)
    for _ in range(30):
        x, u, w = random_point(model, rng, current=False)
        tau = forces(model, x, u, w, "rigid_body")
        nu = x[6:12]
        assert abs(nu @ tau) <= 1e-12 * np.abs(tau).max() * np.abs(nu).max() * 6


def test_remus_added_mass_coriolis_does_no_work_and_matches_reference_formula(models):
    model = models["remus100"]
    A = np.diag(model.added_mass())
    rng = np.random.default_rng(4)
    from auv_symbolic.dynamics.hydrodynamics import FossenMCD
    fm = FossenMCD(model.vehicle, model.info["mass_rb"])
    for _ in range(20):
        x, u, w = random_point(model, rng, current=False)
        nu = x[6:12]
        ur, vr, wr, p, q, r = nu
        c_a_nu = np.array([0, -A[2] * wr * p, A[1] * vr * p,
                           (A[2] - A[1]) * vr * wr + (A[5] - A[4]) * q * r,
                           (A[3] - A[5]) * p * r, (A[4] - A[3]) * p * q])
        # the closed form of reference §3.3 against the m2c-with-zeroed-entries code
        got = np.asarray(ca.evalf(fm.added_mass_coriolis(ca.DM(nu)))).reshape(-1)
        np.testing.assert_allclose(got, -c_a_nu, rtol=1e-12, atol=1e-15)
        assert abs(nu @ got) < 1e-13


# --------------------------------------------------------------------------------------
# rest, restoring, symmetry
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", VEHICLES)
def test_neutrally_buoyant_vehicle_at_rest_and_level_has_zero_acceleration(models, name):
    model = models[name]
    for psi in (0.0, 1.0, -2.5):
        x = np.zeros(12)
        x[0:3] = [10.0, -4.0, 30.0]
        x[5] = psi
        xdot = model.xdot(x, np.zeros(model.n_inputs))
        np.testing.assert_array_equal(xdot, np.zeros(12))


@pytest.mark.parametrize("name", VEHICLES)
def test_roll_and_pitch_restoring_stabilising_with_cg_below_cb(models, name):
    model = models[name]
    assert model.vehicle.derived["z_g"] > model.vehicle.derived["z_b"]
    u0 = np.zeros(model.n_inputs)
    for angle in (0.05, -0.05, 0.3):
        x = np.zeros(12)
        x[3] = angle
        k = forces(model, x, u0, np.zeros(9), "restoring")[3]
        assert np.sign(k) == -np.sign(angle)
        x = np.zeros(12)
        x[4] = angle
        m_ = forces(model, x, u0, np.zeros(9), "restoring")[4]
        assert np.sign(m_) == -np.sign(angle)
    # the linearised roll-pitch restoring stiffness is negative definite, and the
    # free roll/pitch motion from rest accelerates back towards level
    x = np.zeros(12)
    x[3] = 0.1
    assert model.xdot(x, u0)[9] < 0
    x = np.zeros(12)
    x[4] = 0.1
    assert model.xdot(x, u0)[10] < 0
    # and CB below CG destabilises (the sign is the physics, not a constant); REMUS's
    # damping needs CG below CB (W (z_g - z_b) > 0), so only NPS can be flipped
    if name == "nps_auv2":
        flipped = build_model(model.vehicle.with_parameters(z_b=2 * model.vehicle.derived["z_g"]))
        for k in (3, 4):
            x = np.zeros(12)
            x[k] = 0.1
            assert forces(flipped, x, u0, np.zeros(9), "restoring")[k] > 0


MIRROR_X = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1], dtype=float)  # y_e, phi, psi, v, p, r flip
MIRROR_W = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1], dtype=float)  # Y_ext, K_ext, N_ext, current_e flip


def mirror_u(model):
    # delta_r flips; delta_s, the bow planes (entering only as delta_bp + delta_bs) and n stay
    return np.array([-1.0 if n == "delta_r" else 1.0 for n in model.input_names])


@pytest.mark.parametrize("name", VEHICLES)
def test_mirror_symmetry_maps_the_model_onto_itself(name):
    if name == "nps_auv2":
        # Ixy and Iyz (and so M45, M56) are the only port-starboard asymmetry of NPS AUV II
        vehicle = auv.load_vehicle(name).with_parameters(Ixy=0.0, Iyz=0.0)
    else:
        # the propeller roll torque K_prop/10 has one sense of rotation
        vehicle = auv.load_vehicle(name).with_parameters(**{"propulsion.roll_torque_factor": 0.0})
    model = build_model(vehicle)
    rng = np.random.default_rng(5)
    mu = mirror_u(model)
    for _ in range(20):
        x, u, w = random_point(model, rng)
        lhs = model.xdot(MIRROR_X * x, mu * u, MIRROR_W * w)
        rhs = MIRROR_X * model.xdot(x, u, w)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12 * np.abs(rhs).max())


def test_mirror_symmetry_is_broken_by_the_products_of_inertia():
    model = build_model("nps_auv2")
    rng = np.random.default_rng(6)
    x, u, w = random_point(model, rng)
    lhs = model.xdot(MIRROR_X * x, mirror_u(model) * u, MIRROR_W * w)
    assert np.abs(lhs - MIRROR_X * model.xdot(x, u, w)).max() > 1e-8


# --------------------------------------------------------------------------------------
# mass matrix against the paper's eq. (4) and the reference checks
# --------------------------------------------------------------------------------------
PAPER_EQ4 = {  # Liu et al. 2022, eq. (4), restricted to (u, v, w, r); reference §2
    (0, 0): 6.021e3, (1, 1): 9.549e3, (2, 2): 2.332e4, (1, 5): -4.734e2, (5, 1): -4.735e2, (5, 5): 2.069e4,
}


def test_nps_mass_matrix_matches_paper_eq4(models):
    M = models["nps_auv2"].mass_matrix()
    idx = [0, 1, 2, 5]
    for i, j in itertools.product(idx, idx):
        if (i, j) in PAPER_EQ4:
            assert abs(M[i, j] / PAPER_EQ4[(i, j)] - 1) < 5e-4, (i, j, M[i, j])
        else:
            assert M[i, j] == 0.0
    np.testing.assert_array_equal(M, M.T)


def test_nps_head_mass_matrix_reference_values():
    M = build_model(auv.load_vehicle("nps_auv2").with_parameters(**HEAD)).mass_matrix()
    expected = {(3, 3): 4181.25, (4, 4): 50022.28, (5, 5): 20874.06, (0, 4): 332.05, (1, 3): -380.58,
                (2, 4): 2749.83, (3, 5): 86.45, (3, 4): 13.58, (4, 5): 13.58, (1, 5): -485.26}
    for (i, j), value in expected.items():
        assert M[i, j] == pytest.approx(value, abs=0.006), (i, j)


def test_remus_mass_matrix_reference_values(models):
    M = models["remus100"].mass_matrix()
    np.testing.assert_allclose(np.diag(M), [31.868294, 60.467022, 60.467022, 0.158033, 7.466391, 7.453979],
                               atol=1e-6)
    assert M[0, 4] == M[4, 0] == pytest.approx(0.620588, abs=1e-6)
    assert M[1, 3] == M[3, 1] == pytest.approx(-0.620588, abs=1e-6)
    off = M - np.diag(np.diag(M))
    off[0, 4] = off[4, 0] = off[1, 3] = off[3, 1] = 0
    assert not off.any()
    np.testing.assert_allclose(np.diag(models["remus100"].added_mass()),
                               [0.838909, 29.437637, 29.437637, 0.033605, 3.426210, 3.426210], atol=1e-6)
    np.testing.assert_allclose(models["remus100"].info["damping"],
                               [1.593415, 3.023351, 3.023351, 0.588519, 10.787267, 7.453979], atol=1e-6)


def test_input_limits_are_exposed(models):
    nps, remus = models["nps_auv2"], models["remus100"]
    np.testing.assert_allclose(nps.input_upper, [np.radians(20)] * 4 + [1500])
    np.testing.assert_allclose(nps.input_lower, -nps.input_upper)
    np.testing.assert_allclose(remus.input_upper, [np.radians(15)] * 2 + [1525])
    # not applied inside the model: beyond the limit the response keeps growing
    x = np.zeros(12)
    x[6] = 1.5
    du = [remus.xdot(x, [d, 0, 1000])[7] for d in (0.26, 0.5)]
    assert abs(du[1]) > abs(du[0]) * 1.5


# --------------------------------------------------------------------------------------
# trim figures of the reference
# --------------------------------------------------------------------------------------
def _jacobian(model):
    x = ca.SX.sym("x", 12)
    xt = ca.SX.sym("xt", 12)
    u = ca.SX.sym("u", model.n_inputs)
    w = ca.SX.sym("w", 9)
    out = model.f(x, xt, u, w)
    return ca.Function("jacobians", [x, xt, u, w], [ca.jacobian(out, x), ca.jacobian(out, xt), ca.jacobian(out, u)])


def test_nps_straight_level_trim_and_heave_pitch_linearisation():
    """dwdot/dq = -0.2368 with the heave sign fixed, -0.9286 in the MSS HEAD form (reference §1.8.1)."""
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(**HEAD)
    model = build_model(vehicle)
    speed = 1.5
    x = np.zeros(12)
    x[6] = speed
    u = np.array([0, 0, 0, 0, speed / 0.012 * 60 / (2 * np.pi)])  # eta = 1: n_rpm = 795.775 u
    assert u[-1] == pytest.approx(1193.662, abs=1e-3)
    xdot = model.xdot(x, u)
    assert np.abs(xdot[6:]).max() < 1e-10
    A = np.asarray(_jacobian(model)(x, x, u, np.zeros(9))[0])
    assert A[8, 10] == pytest.approx(-0.2368, abs=5e-5)
    # MSS HEAD adds -m (u_r q - v_r p + ...) instead of +m (...): the difference of the heave
    # generalised force is -2 m (u q - ...), d/dq = -2 m u at this trim, entering through M^-1
    m = vehicle.derived["mass"]
    minv = np.linalg.inv(model.mass_matrix())
    a_mss = A.copy()
    a_mss[6:12, 10] += minv[:, 2] * (-2 * m * speed)
    assert a_mss[8, 10] == pytest.approx(-0.9286, abs=5e-5)
    idx = [8, 10, 4]
    fixed = np.sort_complex(np.linalg.eigvals(A[np.ix_(idx, idx)]))
    mss = np.sort_complex(np.linalg.eigvals(a_mss[np.ix_(idx, idx)]))
    np.testing.assert_allclose(fixed, np.sort_complex([-0.527 + 0.169j, -0.527 - 0.169j, -0.058]), atol=1.5e-3)
    np.testing.assert_allclose(mss, np.sort_complex([-0.519 + 0.468j, -0.519 - 0.468j, -0.037]), atol=1.5e-3)


def test_nps_max_speed_at_rpm_limit():
    """The 1500 rpm limit caps the steady speed at 1.884956 m/s (reference §1.6)."""
    model = build_model("nps_auv2")
    x = np.zeros(12)
    x[6] = 1500 * 2 * np.pi / 60 * 0.012
    assert x[6] == pytest.approx(1.884956, abs=1e-6)
    assert abs(model.xdot(x, [0, 0, 0, 0, 1500])[6]) < 1e-8


def test_remus_steady_speed_at_rpm_limit():
    """2.553646 m/s at 1525 rpm (reference §3.3, PVS)."""
    model = build_model("remus100")
    x = np.zeros(12)
    x[6] = 2.553646
    assert abs(model.xdot(x, [0, 0, 1525])[6]) < 1e-6


def test_remus_rpm_for_straight_level():
    from auv_symbolic.cli.model import straight_level_rpm
    model = build_model("remus100")
    assert straight_level_rpm(model, 1.5) == pytest.approx(896.243, abs=1e-3)


# --------------------------------------------------------------------------------------
# current
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", VEHICLES)
def test_vehicle_drifting_with_the_current_feels_no_force(models, name):
    """Moving exactly with a constant current (nu_r = 0, no rotation, propeller off and
    u = 0 for its absolute-speed terms aside) gives zero acceleration in BODY axes."""
    model = models[name]
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = np.zeros(12)
        x[3:6] = rng.uniform(-0.3, 0.3, 3)
        v_c = rng.uniform(-0.5, 0.5, 3)
        x[6:9] = rzyx(*x[3:6]).T @ v_c
        w = np.r_[np.zeros(6), v_c]
        u = np.zeros(model.n_inputs)
        xdot = model.xdot(x, u, w)
        restoring = np.linalg.solve(model.mass_matrix(), forces(model, x, u, w, "restoring"))
        np.testing.assert_allclose(xdot[6:12], restoring, atol=1e-12)
        np.testing.assert_allclose(xdot[0:3], v_c, atol=1e-14)


def test_current_rate_is_minus_omega_cross_nu_c(models):
    model = models["nps_auv2"]
    rng = np.random.default_rng(8)
    x, u, w = random_point(model, rng)
    nu_c = rzyx(*x[3:6]).T @ w[6:9]
    np.testing.assert_allclose(forces(model, x, u, w, "current_rate")[:3], -np.cross(x[9:12], nu_c), atol=1e-15)


# --------------------------------------------------------------------------------------
# delay invariants
# --------------------------------------------------------------------------------------
def all_subsets():
    return [c for k in range(1, len(DELAY_TERMS) + 1) for c in itertools.combinations(DELAY_TERMS, k)]


@pytest.mark.parametrize("name", VEHICLES)
def test_delayed_model_with_x_tau_equal_x_is_the_undelayed_model(models, name):
    base = models[name]
    rng = np.random.default_rng(9)
    points = [random_point(base, rng) for _ in range(4)]
    X = np.column_stack([p[0] for p in points])
    U = np.column_stack([p[1] for p in points])
    W = np.column_stack([p[2] for p in points])
    ref = np.asarray(base.f.map(len(points))(X, X, U, W))
    vehicle = base.vehicle
    for terms in all_subsets():
        model = build_model(vehicle, StateDelay(0.2, terms))
        got = np.asarray(model.f.map(len(points))(X, X, U, W))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max(), err_msg=str(terms))


@pytest.mark.parametrize("name", VEHICLES)
def test_jacobians_wrt_x_and_x_tau_sum_to_the_undelayed_jacobian(models, name):
    base = models[name]
    j0 = _jacobian(base)
    rng = np.random.default_rng(10)
    subsets = [(t,) for t in DELAY_TERMS] + [DELAY_TERMS, ("restoring", "hydrodynamics", "propulsion")]
    for terms in subsets:
        model = build_model(base.vehicle, StateDelay(0.1, terms))
        jd = _jacobian(model)
        assert model.f.sparsity_jac(1, 0).nnz() > 0, terms  # the named group really moved to x_tau
        for _ in range(3):
            x, u, w = random_point(base, rng)
            a_ref = np.asarray(j0(x, x, u, w)[0])
            a0, a1, b = (np.asarray(m) for m in jd(x, x, u, w))
            np.testing.assert_allclose(a0 + a1, a_ref, rtol=1e-12, atol=1e-12 * np.abs(a_ref).max())
            np.testing.assert_allclose(b, np.asarray(j0(x, x, u, w)[2]), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", VEHICLES)
def test_without_delay_x_tau_has_no_effect(models, name):
    model = models[name]
    assert model.tau == 0.0 and model.delay is None
    assert model.f.sparsity_jac(1, 0).nnz() == 0
    assert model.f.name_in() == ["x", "x_tau", "u", "w"] and model.f.name_out() == ["xdot"]


def test_delay_groups_take_velocities_from_x_tau_but_actuators_from_u():
    model = build_model("remus100", StateDelay(0.1, ("control_surfaces", "propulsion")))
    base = build_model("remus100")
    x = np.zeros(12)
    x[6] = 1.5
    x_tau = x.copy()
    x_tau[6] = 1.2
    u = np.array([0.1, -0.05, 900.0])
    # fin and propeller forces at (x_tau velocities, u(t)) plus the rest at x
    forces_now = base.forces(x=x, u=u, w=np.zeros(9))
    forces_tau = base.forces(x=x_tau, u=u, w=np.zeros(9))
    total = sum(np.asarray(forces_now[k]) for k in ("rigid_body", "hydrodynamics", "crossflow", "restoring"))
    total = total + np.asarray(forces_tau["control_surfaces"]) + np.asarray(forces_tau["propulsion"])
    expected = np.linalg.solve(model.mass_matrix(), total.reshape(-1))
    np.testing.assert_allclose(model.xdot(x, u, x_tau=x_tau)[6:], expected, rtol=1e-12, atol=1e-15)
    assert model.tau == 0.1 and model.model_id != base.model_id


# --------------------------------------------------------------------------------------
# non-smooth points
# --------------------------------------------------------------------------------------
def _central(model, x, u, w, h=1e-8):
    out = np.zeros((12, 12))
    for k in range(12):
        e = np.zeros(12)
        e[k] = h
        out[:, k] = (model.xdot(x + e, u, w) - model.xdot(x - e, u, w)) / (2 * h)
    return out


def _forward(model, x, u, w, sign, h=1e-9):
    out = np.zeros((12, 12))
    f0 = model.xdot(x, u, w)
    for k in range(12):
        e = np.zeros(12)
        e[k] = sign * h
        out[:, k] = (model.xdot(x + e, u, w) - f0) / (sign * h)
    return out


@pytest.mark.parametrize("name", VEHICLES)
def test_jacobian_finite_and_equal_to_its_limit_at_zero_cross_flow(models, name):
    model = models[name]
    jac = _jacobian(model)
    rng = np.random.default_rng(11)
    for k in range(4):
        x, u, w = random_point(model, rng, current=(k % 2 == 1))
        nu_c = rzyx(*x[3:6]).T @ w[6:9]
        x[7:9] = nu_c[1:3]       # v_r = w_r = 0
        x[9:12] = 0.0            # p = q = r = 0
        a = np.asarray(jac(x, x, u, w)[0])
        assert np.isfinite(a).all()
        scale = np.abs(a).max(axis=1, keepdims=True) + 1e-9
        np.testing.assert_allclose(a / scale, _central(model, x, u, w) / scale, atol=2e-6)
        for sign in (1, -1):
            np.testing.assert_allclose(a / scale, _forward(model, x, u, w, sign) / scale, atol=2e-5)
        # the Jacobian is continuous there: close to its value a small step away
        x2 = x.copy()
        x2[7:12] += 1e-9
        a2 = np.asarray(jac(x2, x2, u, w)[0])
        np.testing.assert_allclose(a, a2, rtol=1e-6, atol=1e-6 * np.abs(a).max())


@pytest.mark.parametrize("name", VEHICLES)
def test_jacobian_finite_at_rest(models, name):
    model = models[name]
    jac = _jacobian(model)
    x = np.zeros(12)
    for u in (np.zeros(model.n_inputs), np.r_[np.zeros(model.n_inputs - 1), 500.0]):
        if name == "nps_auv2" and u[-1] != 0:
            continue  # eta = k n / (u + 1e-10) is outside the envelope at u = 0, n != 0
        out = [np.asarray(m) for m in jac(x, x, u, np.zeros(9))]
        assert all(np.isfinite(m).all() for m in out)


def test_nps_fin_moment_gains_match_mss_b_delta():
    """MSS's 0-argument B_delta (reference §1.5), HEAD set: with u_r = 1 m/s and the propeller
    off (eps = -1) the pitch moment per rad of stern plane is r3 (Mds - Mdsn) = -2731.52, per rad of
    each bow plane r3 Mdb2 = 267.048, the yaw moment per rad of rudder r3 Ndr = -991.893."""
    model = build_model(auv.load_vehicle("nps_auv2").with_parameters(**HEAD))
    x = np.zeros(12)
    x[6] = 1.0

    def moment(u):
        out = model.forces(x=x, u=u, w=np.zeros(9))
        return (np.asarray(out["control_surfaces"]) + np.asarray(out["propulsion"])).reshape(-1)

    base = moment(np.zeros(5))
    for k, row, expected in ((1, 4, -2731.52), (2, 4, 267.048), (3, 4, 267.048), (0, 5, -991.893)):
        u = np.zeros(5)
        u[k] = 0.1
        assert (moment(u)[row] - base[row]) / 0.1 == pytest.approx(expected, abs=6e-3)


@pytest.mark.parametrize("name", VEHICLES)
def test_jacobians_finite_over_the_envelope_with_zeroed_velocities_and_inputs(models, name):
    """Every combination of v_r, w_r, p, q, r set to exactly 0, fins and shaft at 0 or not."""
    model = models[name]
    jac = _jacobian(model)
    rng = np.random.default_rng(12)
    for mask in itertools.product((0, 1), repeat=5):
        x, u, w = random_point(model, rng)
        nu_c = rzyx(*x[3:6]).T @ w[6:9]
        for k, keep in zip((7, 8, 9, 10, 11), mask):
            if not keep:
                x[k] = nu_c[k - 6] if k < 9 else 0.0
        if rng.random() < 0.5:
            u[:] = 0.0
        out = [np.asarray(m) for m in jac(x, x, u, w)]
        assert all(np.isfinite(m).all() for m in out), (mask, x, u)
