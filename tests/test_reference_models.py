"""The numpy reference models (tests/reference_models.py) against the figures
the published sources print (MSS npsauv.m, Healey & Lienard 1993, PVS remus100.py; "§x.y" as in
tests/reference_models.py).

These tests do not touch the package: they check that the independent
reference used in test_reference_agreement.py is itself right.  Each expected
number is quoted from the facts with its section; tolerances follow the
number of digits printed there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tests import reference_models as rm

HEAD = rm.nps_parameters("head")
PAPER = rm.nps_parameters("paper")
REMUS = rm.remus_parameters()


def printed(value: float, decimals: int) -> float:
    """Absolute tolerance of a figure printed with ``decimals`` decimals."""
    return 0.5 * 10.0 ** (-decimals) + 1e-12 * abs(value)


def nps_level(speed, params=HEAD):
    """Straight-and-level NPS point: only u nonzero, n = u/0.012 rad/s (§1.6)."""
    x = np.zeros(12)
    x[6] = speed
    n_rpm = speed / 0.012 * 60.0 / (2.0 * math.pi)
    return x, np.array([0.0, 0.0, 0.0, 0.0, n_rpm])


# ---------------------------------------------------------------------------
# shared §4
# ---------------------------------------------------------------------------


def test_rzyx_is_the_zyx_rotation_product():
    rng = np.random.default_rng(4)
    for _ in range(10):
        phi, theta, psi = rng.uniform(-1.0, 1.0, 3)
        c, s = math.cos, math.sin
        Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
        Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
        Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
        np.testing.assert_allclose(rm.rzyx(phi, theta, psi), Rz @ Ry @ Rx, atol=1e-15)
        # T_zyx maps body rates to Euler rates: its inverse is [e1, Rx^T e2, (Ry Rx)^T e3]
        Tinv = np.column_stack([[1, 0, 0], Rx.T @ [0, 1, 0], (Ry @ Rx).T @ [0, 0, 1]])
        np.testing.assert_allclose(rm.tzyx(phi, theta) @ Tinv, np.eye(3), atol=1e-14)


def test_current_rate_reduces_to_reference_form():
    """-omega x nu_c = [v_c r, -u_c r, 0] for a horizontal current and p = q = 0 (§3.2)."""
    x = np.zeros(12)
    x[5] = 0.7
    x[11] = 0.13
    w = np.array([0, 0, 0, 0, 0, 0, 0.4, -0.3, 0.0])
    nu_c, dnu_c = rm._current(x, w)
    np.testing.assert_allclose(nu_c[2], 0.0, atol=1e-16)
    np.testing.assert_allclose(dnu_c, [nu_c[1] * 0.13, -nu_c[0] * 0.13, 0.0], atol=1e-16)


# ---------------------------------------------------------------------------
# NPS AUV II: parameters, M, B_delta (§1.2-1.5, §2)
# ---------------------------------------------------------------------------


def test_nps_scales_and_prime_mass():
    """§1.3: r2..r5 at rho = 1025, L = 5.3; §1.2: m' = 0.071343, m = 5443.425."""
    r2, r3, r4, r5 = rm._nps_scales(HEAD)
    for got, want in [(r2, 14396.12), (r3, 76299.46), (r4, 404387.15), (r5, 2143251.90)]:
        assert got == pytest.approx(want, abs=printed(want, 2))
    assert HEAD["mass"] == pytest.approx(5443.425, abs=printed(5443.425, 3))
    assert HEAD["mass"] / r3 == pytest.approx(0.071343, abs=printed(0.071343, 6))


def test_nps_head_mass_matrix_entries():
    """§1.5: M44, M55, M66 and the couplings outside the (u, v, w, r) block, HEAD set."""
    M = rm.nps_mass_matrix(HEAD)
    expected = {
        (3, 3): 4181.25,
        (4, 4): 50022.28,
        (5, 5): 20874.06,
        (0, 4): 332.05,
        (1, 3): -380.58,
        (2, 4): 2749.83,
        (3, 5): 86.45,
        (3, 4): 13.58,
        (4, 5): 13.58,
    }
    for (i, j), want in expected.items():
        assert M[i, j] == pytest.approx(want, abs=printed(want, 2)), (i, j)
        assert M[j, i] == M[i, j]
    # no parallel-axis term: M44 - M_A44 is I_x itself
    assert rm.nps_rigid_body_mass(HEAD)[3, 3] == 2038.0


@pytest.mark.parametrize(
    "params, table",
    [
        (
            HEAD,
            {"uu": 6023.30, "vv": 9639.90, "ww": 23755.30, "vr": -485.26, "rv": -485.26, "rr": 20874.06},
        ),
        (
            PAPER,
            {"uu": 6020.27, "vv": 9548.66, "ww": 23319.78, "vr": -473.43, "rv": -473.43, "rr": 20696.32},
        ),
    ],
    ids=["head", "pre2024"],
)
def test_nps_mass_matrix_uvwr_table(params, table):
    """§2: M restricted to (u, v, w, r) for both parameter sets; other entries 0 exactly."""
    M = rm.nps_mass_matrix(params)
    idx = {"u": 0, "v": 1, "w": 2, "r": 5}
    for key, want in table.items():
        got = M[idx[key[0]], idx[key[1]]]
        assert got == pytest.approx(want, abs=printed(want, 2)), key
    block = M[np.ix_([0, 1, 2, 5], [0, 1, 2, 5])]
    nonzero = {(0, 0), (1, 1), (2, 2), (3, 3), (1, 3), (3, 1)}
    for i in range(4):
        for j in range(4):
            if (i, j) not in nonzero:
                assert block[i, j] == 0.0


def test_nps_paper_eq4_within_005_percent():
    """§2: the paper's eq. (4) matches the pre-2024 set within 0.03 % (project bound 0.05 %)."""
    M = rm.nps_mass_matrix(PAPER)
    paper = {(0, 0): 6.021e3, (1, 1): 9.549e3, (2, 2): 2.332e4, (1, 5): -4.734e2,
             (5, 1): -4.735e2, (5, 5): 2.069e4}
    for (i, j), want in paper.items():
        assert abs(M[i, j] / want - 1.0) < 3.1e-4, ((i, j), M[i, j], want)


def test_nps_b_delta_at_x0():
    """§1.5: B_delta from the 0-argument call, at x = 0 where eps = -1.

    B_delta holds the pitch and yaw fin coefficients multiplying u_r^2 delta.
    With x = 0 except u = 1 m/s and n = 0 (eta = 0, eps = -1), pitch and yaw
    moments are linear in the fin angles and u_r^2 = 1, so unit fin steps give
    the entries directly.
    """
    x = np.zeros(12)
    x[6] = 1.0
    base = rm.nps_forces(x, np.zeros(5), None, HEAD)
    assert base["eps"] == -1.0
    B = np.zeros((2, 4))
    for j in range(4):
        inp = np.zeros(5)
        inp[j] = 1.0
        diff = rm.nps_forces(x, inp, None, HEAD)["total"] - base["total"]
        B[:, j] = diff[[4, 5]]
    expected = np.array([[0.0, -2731.52, 267.048, 267.048], [-991.893, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(B, expected, rtol=0, atol=6e-3)
    assert B[0, 0] == 0.0 and B[1, 1] == 0.0 and B[1, 2] == 0.0 and B[1, 3] == 0.0
    # at propeller trim (eps = 0) the pitch/stern entry would be r3 Mds = -3128.28
    r3 = rm._nps_scales(HEAD)[1]
    assert r3 * rm.NPS_COEF["Mds"] == pytest.approx(-3128.28, abs=printed(3128.28, 2))


# ---------------------------------------------------------------------------
# NPS propeller and straight-and-level trim (§1.6)
# ---------------------------------------------------------------------------


def test_nps_propeller_constants_and_regularisers():
    """§1.6: Ct1 = 0.11236, sqrt(Ct1+1)-1 = 0.0546848; at u = 1.5, n = u/0.012 rad/s:
    eta = 1 - 6.7e-11 and eps = -1.96e-9 with the regularisers, n = 1193.662 rpm."""
    L = HEAD["L"]
    Ct1 = 0.008 * L**2 / 2.0
    assert Ct1 == pytest.approx(0.11236, abs=1e-12)
    assert math.sqrt(Ct1 + 1.0) - 1.0 == pytest.approx(0.0546848, abs=printed(0.0546848, 7))
    x, inp = nps_level(1.5)
    assert inp[4] == pytest.approx(1193.662, abs=printed(1193.662, 3))
    assert inp[4] / 1.5 == pytest.approx(795.775, abs=printed(795.775, 3))
    _, eps, eta = rm.nps_propeller(1.5, 1.5, inp[4], HEAD)
    assert 1.0 - eta == pytest.approx(6.7e-11, abs=0.05e-11)
    assert eps == pytest.approx(-1.96e-9, abs=0.005e-9)


@pytest.mark.parametrize("params", [HEAD, PAPER], ids=["head", "paper"])
@pytest.mark.parametrize("speed", [0.5, 1.0, 1.5, 1.8])
def test_nps_straight_level_trim(params, speed):
    """§1.6: n_rpm = 795.775 u gives eta = 1, X_prop = 0, eps = 0 up to the regularisers,
    and with delta = 0, theta = 0 every acceleration vanishes (W = B, CG below CB)."""
    x, inp = nps_level(speed, params)
    xd = rm.nps_xdot(x, inp, None, params)
    assert xd[0] == speed
    # |u_dot| from the eps/eta regularisers alone: r2 C_d0 u^2 * 2 * 6.7e-11 / M11 ~ 1e-12
    assert abs(xd[6]) < 1e-11
    np.testing.assert_allclose(xd[7:], 0.0, atol=1e-11)
    np.testing.assert_allclose(xd[1:6], 0.0, atol=0)


def test_nps_speed_cap_at_1500_rpm():
    """§1.6: the 1500 rpm limit caps the steady speed at 1.884956 m/s."""
    x = np.zeros(12)

    def udot(speed):
        x[6] = speed
        return rm.nps_xdot(x, [0, 0, 0, 0, 1500.0], None, HEAD)[6]

    u_max = brentq(udot, 0.5, 3.0, xtol=1e-14)
    assert u_max == pytest.approx(1.884956, abs=printed(1.884956, 6))


# ---------------------------------------------------------------------------
# NPS linearisation at straight-and-level u = 1.5 m/s (§1.8 item 1)
# ---------------------------------------------------------------------------


def _nps_jacobian(params, **variant):
    x0, inp = nps_level(1.5, params)
    return rm.fd_jacobian(lambda x: rm.nps_xdot(x, inp, None, params, **variant), x0)


def test_nps_dwdot_dq_fixed_and_mss():
    """§1.8: dw_dot/dq = -0.2368 with the heave sign fixed, -0.9286 as MSS HEAD writes it."""
    assert _nps_jacobian(HEAD)[8, 10] == pytest.approx(-0.2368, abs=printed(0.2368, 4))
    flipped = _nps_jacobian(HEAD, mss_heave_sign=True)[8, 10]
    assert flipped == pytest.approx(-0.9286, abs=printed(0.9286, 4))


def test_nps_heave_q_force_contributions():
    """§1.8: r3 Zq' u = -16 023 and m u = 8 165 (N per rad/s) at u = 1.5."""
    r3 = rm._nps_scales(HEAD)[1]
    assert r3 * rm.NPS_COEF["Zq"] * 1.5 == pytest.approx(-16023, abs=0.5)
    assert HEAD["mass"] * 1.5 == pytest.approx(8165, abs=0.5)
    # and these are the heave-force q-derivatives of the two code paths
    x0, inp = nps_level(1.5, HEAD)

    def Z(x, **v):
        return rm.nps_forces(x, inp, None, HEAD, **v)["total"][2]

    h = 1e-6
    e = np.zeros(12)
    e[10] = h
    dZdq = (Z(x0 + e) - Z(x0 - e)) / (2 * h)
    dZdq_mss = (Z(x0 + e, mss_heave_sign=True) - Z(x0 - e, mss_heave_sign=True)) / (2 * h)
    eps_part = r3 * rm.NPS_COEF["Zqn"] * 1.5 * rm.nps_propeller(1.5, 1.5, inp[4], HEAD)[1]
    assert dZdq == pytest.approx(-16022.89 + 8165.14 + eps_part, abs=0.02)
    assert dZdq_mss == pytest.approx(-16022.89 - 8165.14 + eps_part, abs=0.02)


@pytest.mark.parametrize(
    "variant, expected",
    [
        ({}, (-0.527 + 0.169j, -0.527 - 0.169j, -0.058)),
        ({"mss_heave_sign": True}, (-0.519 + 0.468j, -0.519 - 0.468j, -0.037)),
    ],
    ids=["fixed", "mss_head"],
)
def test_nps_vertical_plane_eigenvalues(variant, expected):
    """§1.8: eigenvalues of the (w, q, theta) block of the 12-state Jacobian at
    straight-and-level u = 1.5 m/s, HEAD parameter set (rho = 1025, m = W/g),
    n = u/0.012 rad/s, all fins 0.  Rows and columns w, q, theta of A, i.e. the
    u, z_d couplings dropped (including u changes only the extra real root
    -0.0276 and leaves these three unchanged to 1e-4)."""
    J = _nps_jacobian(HEAD, **variant)
    idx = [8, 10, 4]
    eig = np.linalg.eigvals(J[np.ix_(idx, idx)])
    eig = sorted(eig, key=lambda z: (round(z.real, 3), z.imag))
    want = sorted(expected, key=lambda z: (round(complex(z).real, 3), complex(z).imag))
    for got, ref in zip(eig, want):
        assert abs(got.real - complex(ref).real) <= 5e-4
        assert abs(got.imag - complex(ref).imag) <= 5e-4


# ---------------------------------------------------------------------------
# NPS internal consistency of the reference (its two formulations agree)
# ---------------------------------------------------------------------------


def test_nps_rigid_body_table_equals_vector_form():
    """§1.5 cross-check: the six table terms are -[m(w x nu_r1 + w x (w x r_G));
    w x (I_O w) + m r_G x (w x nu_r1)], also with nonzero x_G, y_G, z_G and
    unequal inertias (so every term is exercised), and they do no work."""
    rng = np.random.default_rng(11)
    p = rm.nps_parameters("head", x_G=0.07, y_G=-0.03, I_y=12000.0, I_xy=-21.0, I_yz=9.0, I_xz=-4.0)
    I_O = rm.nps_rigid_body_mass(p)[3:, 3:]
    r_G = np.array([p["x_G"], p["y_G"], p["z_G"]])
    for _ in range(20):
        nu_r = rng.normal(size=6)
        om, v1 = nu_r[3:], nu_r[:3]
        vec = -np.concatenate(
            [
                p["mass"] * (np.cross(om, v1) + np.cross(om, np.cross(om, r_G))),
                np.cross(om, I_O @ om) + p["mass"] * np.cross(r_G, np.cross(om, v1)),
            ]
        )
        table = rm._nps_rigid_body(nu_r, p)
        np.testing.assert_allclose(table, vec, rtol=0, atol=1e-9 * np.abs(vec).max())
        assert abs(table @ nu_r) <= 1e-9 * np.abs(table).max() * np.abs(nu_r).max()


def test_nps_neutral_at_rest_level_and_drifting():
    """W = B, CG below CB: at rest and level, and drifting with a 3-D current at
    zero relative velocity and omega = 0, the accelerations are zero (n = 0 so
    the propeller term r2 C_d0 (eta|eta| - 1) u_r^2 vanishes with u_r = 0)."""
    x = np.zeros(12)
    np.testing.assert_array_equal(rm.nps_xdot(x, np.zeros(5), None, PAPER)[6:], 0.0)
    x[3:6] = [0.0, 0.0, 0.8]
    v_c = np.array([0.3, -0.2, 0.05])
    x[6:9] = rm.rzyx(*x[3:6]).T @ v_c
    w = np.concatenate([np.zeros(6), v_c])
    xd = rm.nps_xdot(x, np.zeros(5), w, PAPER)
    np.testing.assert_allclose(xd[6:], 0.0, atol=1e-12)
    np.testing.assert_allclose(xd[:3], v_c, atol=1e-15)


# ---------------------------------------------------------------------------
# REMUS 100 (PVS) figures of §3.3
# ---------------------------------------------------------------------------


def test_remus_mass_inertia_and_k_factors():
    p = REMUS
    assert p["mass"] == pytest.approx(31.029385, abs=printed(31.029385, 6))
    assert p["mass"] == pytest.approx(31.0294, abs=printed(31.0294, 4))
    assert p["I_x"] == pytest.approx(0.112016, abs=printed(0.112016, 6))
    assert p["I_y"] == pytest.approx(4.027769, abs=printed(4.027769, 6))
    assert p["W"] == pytest.approx(304.398, abs=printed(304.398, 3))
    for key, want in [
        ("e_spheroid", 0.99292419),
        ("alpha0", 0.05264848),
        ("beta0", 0.97367576),
        ("k1", 0.02703594),
        ("k2", 0.94870190),
        ("k_prime", 0.85064706),
    ]:
        assert p[key] == pytest.approx(want, abs=printed(want, 8)), key


def test_remus_mass_matrices():
    p = REMUS
    np.testing.assert_allclose(
        np.diag(p["M_RB"]), [31.029385, 31.029385, 31.029385, 0.124428, 4.040181, 4.027769],
        rtol=0, atol=5e-7,
    )
    np.testing.assert_allclose(
        np.diag(p["M_A"]), [0.838909, 29.437637, 29.437637, 0.033605, 3.426210, 3.426210],
        rtol=0, atol=5e-7,
    )
    M = p["M"]
    np.testing.assert_allclose(
        np.diag(M), [31.868294, 60.467022, 60.467022, 0.158033, 7.466391, 7.453979],
        rtol=0, atol=5e-7,
    )
    for Mx in (p["M_RB"], M):
        assert Mx[0, 4] == pytest.approx(0.620588, abs=5e-7) and Mx[4, 0] == Mx[0, 4]
        assert Mx[1, 3] == pytest.approx(-0.620588, abs=5e-7) and Mx[3, 1] == Mx[1, 3]
        off = Mx - np.diag(np.diag(Mx))
        off[0, 4] = off[4, 0] = off[1, 3] = off[3, 1] = 0.0
        np.testing.assert_array_equal(off, 0.0)


def test_remus_damping_before_fade_and_natural_frequencies():
    p = REMUS
    assert p["omega4"] == pytest.approx(6.206727, abs=5e-7)
    assert p["omega5"] == pytest.approx(0.902985, abs=5e-7)
    np.testing.assert_allclose(
        np.diag(p["D_lin"]), [1.593415, 3.023351, 3.023351, 0.588519, 10.787267, 7.453979],
        rtol=0, atol=5e-7,
    )


def test_remus_hull_lift_drag_constants_and_cd2d():
    p = REMUS
    assert p["S_hull"] == pytest.approx(0.2128, abs=1e-15)
    assert p["CD_0"] == pytest.approx(0.055960, abs=5e-7)
    assert p["AR"] == pytest.approx(0.169643, abs=5e-7)
    assert p["CL_alpha"] == pytest.approx(0.265997, abs=5e-7)
    assert 1.2108 - 0.1272 * 0.0067 / 0.0652 == rm.REMUS_CD2D
    assert (1.19773 - rm.REMUS_CD2D) / rm.REMUS_CD2D == pytest.approx(9.7e-7, abs=0.05e-7)


def test_remus_coriolis_closed_forms_equal_m2c():
    """C_RB nu_r (closed form) = m2c(M_RB, nu_r) nu_r, and C_A nu_r (components) =
    m2c(M_A, nu_r) with the eight entries zeroed, times nu_r (§3.3)."""

    def m2c(M, nu):
        M = 0.5 * (M + M.T)
        a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
        b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
        C = np.zeros((6, 6))
        C[:3, 3:] = -rm.skew(a)
        C[3:, :3] = -rm.skew(a)
        C[3:, 3:] = -rm.skew(b)
        return C

    rng = np.random.default_rng(5)
    for _ in range(20):
        nu = rng.normal(size=6)
        np.testing.assert_allclose(
            rm._remus_crb_times_nu(nu, REMUS), m2c(REMUS["M_RB"], nu) @ nu, rtol=0, atol=1e-13
        )
        CA = m2c(REMUS["M_A"], nu)
        for i, j in [(1, 5), (5, 1), (3, 5), (5, 3), (1, 6), (6, 1), (2, 6), (6, 2)]:
            CA[i - 1, j - 1] = 0.0
        np.testing.assert_allclose(rm._remus_ca_times_nu(nu, REMUS), CA @ nu, rtol=0, atol=1e-13)


def _remus_udot(speed, n_rpm):
    """u_dot on straight-and-level flight: only u nonzero, fins 0.  There
    M^-1 couples u only with q (M15), and the pitch moment is 0 (alpha = 0,
    no fin, no cross-flow, theta = 0), so u_dot = 0 exactly when the surge
    force (1 - t) X_prop - D11 e^(-3u) u - F_D vanishes.  (The propeller roll
    torque K_prop/10 is not zero there, but it drives p and v only.)"""
    x = np.zeros(12)
    x[6] = speed
    return rm.remus_xdot(x, [0.0, 0.0, n_rpm], None, REMUS)[6]


def test_remus_steady_speed_at_1525_rpm():
    u_ss = brentq(lambda s: _remus_udot(s, 1525.0), 0.5, 4.0, xtol=1e-14)
    assert u_ss == pytest.approx(2.553646, abs=printed(2.553646, 6))


def test_remus_rpm_for_zero_udot_at_1p5():
    n = brentq(lambda n_rpm: _remus_udot(1.5, n_rpm), 100.0, 1525.0, xtol=1e-12)
    assert n == pytest.approx(896.243, abs=printed(896.243, 3))


def test_remus_level_point_only_roll_and_sway_from_propeller_torque():
    """At the steady-speed point the only nonzero accelerations are the roll
    (and, through M24, sway) response to K_prop/10."""
    x = np.zeros(12)
    x[6] = 1.5
    parts = rm.remus_forces(x, [0.0, 0.0, 896.243], None, REMUS)
    tot = parts["total"]
    np.testing.assert_array_equal(tot[[1, 2, 4, 5]], 0.0)
    assert tot[3] == parts["K_prop"] / 10.0 > 0


def test_remus_neutral_at_rest_and_drifting():
    x = np.zeros(12)
    np.testing.assert_array_equal(rm.remus_xdot(x, np.zeros(3), None, REMUS)[6:], 0.0)
    x[5] = -1.1
    v_c = np.array([0.2, 0.4, -0.05])
    x[6:9] = rm.rzyx(*x[3:6]).T @ v_c
    # n = 0: the propeller gives no thrust; nu_r = 0 removes every other term
    xd = rm.remus_xdot(x, np.zeros(3), np.concatenate([np.zeros(6), v_c]), REMUS)
    np.testing.assert_allclose(xd[6:], 0.0, atol=1e-14)


def test_remus_restoring_is_stabilising():
    """CG below CB: a positive roll or pitch gives a negative restoring moment."""
    for k, i in [(3, 9), (4, 10)]:
        x = np.zeros(12)
        x[k] = 0.2
        assert rm.remus_xdot(x, np.zeros(3), None, REMUS)[i] < 0
        assert rm.nps_xdot(x, np.zeros(5), None, PAPER)[i] < 0


# ---------------------------------------------------------------------------
# mirror symmetry about the x-z plane (a check on the reference's signs)
# ---------------------------------------------------------------------------

_MIRROR_X = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1], dtype=float)
_MIRROR_W = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1], dtype=float)


def _mirror_defect(fun, inp_mirror, seed):
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(20):
        x = rng.uniform(-0.3, 0.3, 12)
        x[6] = rng.uniform(0.5, 2.0)
        inp = np.array(rng.uniform(-0.3, 0.3, inp_mirror(None)))
        inp[-1] = rng.uniform(300.0, 1500.0)
        w = rng.uniform(-0.3, 0.3, 9) * np.r_[100 * np.ones(6), np.ones(3)]
        a = fun(x, inp, w)
        b = _MIRROR_X * fun(_MIRROR_X * x, inp_mirror(inp), _MIRROR_W * w)
        worst = max(worst, np.abs(a - b).max() / np.abs(a).max())
    return worst


def _nps_inp_mirror(inp):
    if inp is None:
        return 5
    # rudder changes sign; port and starboard bow planes swap
    return np.array([-inp[0], inp[1], inp[3], inp[2], inp[4]])


def _remus_inp_mirror(inp):
    if inp is None:
        return 3
    return np.array([-inp[0], inp[1], inp[2]])


def test_remus_reference_is_mirror_symmetric_except_propeller_torque():
    """The propeller roll torque K_prop/10 does not change sign under the
    mirror; removing its acceleration M^-1 [0, 0, 0, K_prop/10, 0, 0] leaves an
    exactly mirror-symmetric model."""

    def without_torque(x, u, w):
        K = rm.remus_forces(x, u, w, REMUS)["K_prop"] / 10.0
        acc = np.linalg.solve(REMUS["M"], np.array([0, 0, 0, K, 0, 0]))
        return rm.remus_xdot(x, u, w, REMUS) - np.r_[np.zeros(6), acc]

    assert _mirror_defect(without_torque, _remus_inp_mirror, 8) < 1e-14
    assert _mirror_defect(lambda x, u, w: rm.remus_xdot(x, u, w, REMUS), _remus_inp_mirror, 8) > 1e-3


def test_nps_reference_mirror_symmetry_broken_only_by_products_of_inertia():
    """NPS AUV II is mirror symmetric except for I_xy and I_yz (-13.58 each,
    §1.2), which couple the lateral and longitudinal planes."""
    sym = rm.nps_parameters("paper", I_xy=0.0, I_yz=0.0)
    assert _mirror_defect(lambda x, u, w: rm.nps_xdot(x, u, w, sym), _nps_inp_mirror, 9) < 1e-13
    tabulated = _mirror_defect(lambda x, u, w: rm.nps_xdot(x, u, w, PAPER), _nps_inp_mirror, 9)
    assert 1e-6 < tabulated < 1e-2


# ---------------------------------------------------------------------------
# §2 comparison with the paper's eq. (4), as printed
# ---------------------------------------------------------------------------

_PAPER_EQ4 = {"uu": 6.021e3, "vv": 9.549e3, "ww": 2.332e4, "vr": -4.734e2, "rv": -4.735e2, "rr": 2.069e4}
_IDX = {"u": 0, "v": 1, "w": 2, "r": 5}


@pytest.mark.parametrize(
    "params, percent",
    [
        (HEAD, {"uu": 0.038, "vv": 0.952, "ww": 1.867, "vr": 2.506, "rv": 2.485, "rr": 0.890}),
        (PAPER, {"uu": -0.012, "vv": -0.004, "ww": -0.001, "vr": 0.006, "rv": -0.015, "rr": 0.031}),
    ],
    ids=["head", "pre2024"],
)
def test_nps_relative_differences_to_paper(params, percent):
    """§2 'rel. diff' columns: (set - paper)/paper in %, printed to 3 decimals."""
    M = rm.nps_mass_matrix(params)
    for key, want in percent.items():
        got = 100.0 * (M[_IDX[key[0]], _IDX[key[1]]] / _PAPER_EQ4[key] - 1.0)
        assert got == pytest.approx(want, abs=printed(want, 3)), key


def test_nps_paper_diagonal_implied_mass_and_iz():
    """§2: with rho = 1000 the paper's diagonal implies m = 5455.3, 5454.9, 5454.8 kg
    and I_z = 13 580.7 kg m^2 (subtracting the added mass of the pre-2024 set)."""
    MA = rm.nps_added_mass(PAPER)
    assert _PAPER_EQ4["uu"] - MA[0, 0] == pytest.approx(5455.3, abs=0.05)
    assert _PAPER_EQ4["vv"] - MA[1, 1] == pytest.approx(5454.9, abs=0.05)
    assert _PAPER_EQ4["ww"] - MA[2, 2] == pytest.approx(5454.8, abs=0.05)
    assert _PAPER_EQ4["rr"] - MA[5, 5] == pytest.approx(13580.7, abs=0.05)
