"""Accuracy of the collocation simulator against closed forms; measured orders."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl
from scipy.integrate import solve_ivp

import auv_symbolic as auv
from auv_symbolic.examples import liu2022
from auv_symbolic.simulate import LinearPlant, radau_iia, simulate

from _closed_forms import closed_form_xtilde, make_law, method_of_steps

W0 = np.array([10.0, 10.0])


# -- the tableau ----------------------------------------------------------------
@pytest.mark.parametrize("s", [1, 2, 3])
def test_radau_tableau_is_collocation_of_order_2s_minus_1(s):
    tab = radau_iia(s)
    assert tab.c[-1] == 1.0 and np.allclose(tab.b, tab.A[-1])
    # B(2s-1): sum b c^(k-1) = 1/k;  C(s): sum_j a_ij c_j^(k-1) = c_i^k / k
    for k in range(1, 2 * s):
        assert abs(tab.b @ tab.c ** (k - 1) - 1.0 / k) < 1e-14
    for k in range(1, s + 1):
        assert np.allclose(tab.A @ tab.c ** (k - 1), tab.c ** k / k, atol=1e-14)
    # L-stability: R(z) = 1 + z b^T (I - z A)^-1 1 -> 0 as z -> -inf
    z = -1e8
    R = 1 + z * tab.b @ np.linalg.solve(np.eye(s) - z * tab.A, np.ones(s))
    assert abs(R) < 1e-6


def test_radau3_nodes_are_the_textbook_ones():
    c = radau_iia(3).c
    assert np.allclose(c, [(4 - 6 ** 0.5) / 10, (4 + 6 ** 0.5) / 10, 1.0], atol=1e-15)


# -- a scalar DDE worked by hand ----------------------------------------------------
# x'(t) = x(t - 1), x(t) = e^t on [-1, 0]. Method of steps:
#   [0, 1]: x = 1 + e^(t-1) - e^-1
#   [1, 2]: x = (2 - e^-1) + (1 - e^-1)(t - 1) + e^(t-2) - e^-1
SCALAR = auv.LinearDelayModel(A0=[[0.0]], A1=[[1.0]], B=np.zeros((1, 0)), tau=1.0)


def scalar_exact(t):
    e = np.exp(-1.0)
    return np.where(t <= 1.0, 1.0 + np.exp(t - 1.0) - e, (2.0 - e) + (1.0 - e) * (t - 1.0) + np.exp(t - 2.0) - e)


def scalar_error(stages, N):
    traj = simulate(LinearPlant(SCALAR), None, t_end=2.0, h=1.0 / N, stages=stages,
                    history=lambda t: np.exp(t)[None, :])
    return np.max(np.abs(traj.x[0] - scalar_exact(traj.t)))


def test_scalar_dde_matches_method_of_steps_to_1e_12():
    assert scalar_error(3, 64) <= 1e-12


@pytest.mark.parametrize("s", [1, 2, 3])
def test_measured_order_scalar_dde(s):
    errs = np.array([scalar_error(s, N) for N in (2, 4, 8, 16)])
    ratios = errs[:-1] / errs[1:]
    want = 2.0 ** (2 * s - 1)
    assert np.all(ratios >= 0.875 * want), (errs, ratios)  # >= 28x for s = 3
    assert np.all(ratios <= 1.25 * want), (errs, ratios)


# -- the paper's closed loop ----------------------------------------------------------
@pytest.fixture(scope="module")
def paper():
    law = liu2022.design()
    ref = method_of_steps(law, liu2022.A0, liu2022.A1, liu2022.B, liu2022.D, liu2022.G, W0, liu2022.TAU, 10.0)
    return law, ref


def test_paper_law_matches_scipy_construction(paper):
    law, _ = paper
    mine = make_law()
    assert np.allclose(law.K, mine.K, atol=1e-10) and np.allclose(law.K_w, mine.K_w, atol=1e-10)


def test_paper_closed_loop_matches_closed_forms_at_default_settings(paper):
    law, ref = paper
    traj = simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=W0, t_end=10.0)
    xt, w = closed_form_xtilde(law, liu2022.B, liu2022.D, liu2022.G, W0, traj.t)
    u = -law.K @ xt - law.K_w @ w
    assert np.max(np.abs(traj.w - w)) <= 1e-12
    assert np.max(np.abs(traj.x_tilde - xt)) <= 1e-9
    assert np.max(np.abs(traj.u - u)) <= 1e-9
    assert np.max(np.abs(traj.x - ref(traj.t))) <= 1e-9
    assert np.allclose(traj.y, liu2022.C @ traj.x)


def test_paper_closed_loop_compiled_path_agrees_with_linear_path(paper):
    law, _ = paper
    lin = liu2022.model()
    fast = simulate(LinearPlant(lin), law, liu2022.exosystem(), w0=W0, t_end=2.0)
    slow = simulate(LinearPlant(lin), law, liu2022.exosystem(), w0=W0, t_end=2.0, linear_fast_path=False)
    assert fast.counters["mode"] == "linear" and slow.counters["mode"] in ("casadi", "jit")
    assert np.max(np.abs(fast.x - slow.x)) <= 1e-13
    assert np.max(np.abs(fast.u - slow.u)) <= 1e-13
    assert slow.counters["newton_residual_max"] <= 1e-12


@pytest.mark.parametrize("s", [1, 2, 3])
def test_measured_order_paper_closed_loop(paper, s):
    law, ref = paper
    sim_errs = []
    # s = 3 stays above the reference's ~1e-12 floor; s = 1, 2 start one halving later (asymptotic regime)
    hs = (0.1, 0.05, 0.025, 0.0125) if s == 3 else (0.05, 0.025, 0.0125, 0.00625)
    for h in hs:
        traj = simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=W0, t_end=10.0, h=h, stages=s)
        k = int(round(0.1 / h))
        sim_errs.append(np.max(np.abs(traj.x[:, ::k] - ref(traj.t[::k]))))
    errs = np.array(sim_errs)
    ratios = errs[:-1] / errs[1:]
    want = 2.0 ** (2 * s - 1)
    assert np.all(ratios >= 0.875 * want), (errs, ratios)


# -- the tau -> 0 limit -----------------------------------------------------------
def test_tau_zero_agrees_with_solve_ivp_radau():
    A0, A1, B, D, G = liu2022.A0, liu2022.A1, liu2022.B, liu2022.D, liu2022.G
    law = make_law(tau=0.0)
    lin = auv.LinearDelayModel(A0=A0, A1=A1, B=B, D=D, tau=0.0)
    traj = simulate(LinearPlant(lin), law, law.exosystem, w0=W0, t_end=10.0, h=0.01)
    Acl = A0 + A1 - B @ law.K
    M = np.block([[Acl, D - B @ law.K_w], [np.zeros((2, 2)), G]])
    sol = solve_ivp(lambda t, z: M @ z, (0, 10.0), np.r_[0.0, 0.0, W0], method="Radau",
                    rtol=1e-12, atol=1e-14, t_eval=traj.t, jac=M)
    assert np.max(np.abs(traj.x - sol.y[:2])) <= 1e-9
    # and the closed form
    exact = np.array([sl.expm(M * t) @ np.r_[0.0, 0.0, W0] for t in traj.t]).T
    assert np.max(np.abs(traj.x - exact[:2])) <= 1e-11


def test_small_tau_approaches_the_undelayed_loop():
    law0 = make_law(tau=0.0)
    lin0 = auv.LinearDelayModel(A0=liu2022.A0, A1=liu2022.A1, B=liu2022.B, D=liu2022.D, tau=0.0)
    base = simulate(LinearPlant(lin0), law0, law0.exosystem, w0=W0, t_end=5.0, h=1e-3)
    diffs = []
    for tau in (4e-3, 2e-3, 1e-3):
        law = make_law(tau=tau)
        lin = auv.LinearDelayModel(A0=liu2022.A0, A1=liu2022.A1, B=liu2022.B, D=liu2022.D, tau=tau)
        traj = simulate(LinearPlant(lin), law, law.exosystem, w0=W0, t_end=5.0, h=1e-3)
        diffs.append(np.max(np.abs(traj.x - base.x)))
    assert diffs[0] > diffs[1] > diffs[2] and diffs[2] < 1e-2  # O(tau)


# -- the law's memory quadrature, checked by adaptive quadrature of the dense output ---------
@pytest.mark.filterwarnings("ignore::auv_symbolic.simulate.LawDelayMismatchWarning")  # on purpose
@pytest.mark.parametrize("plant_tau", [0.1, 0.2])
def test_x_tilde_equals_the_integral_of_the_dense_output(plant_tau):
    from scipy.integrate import quad_vec

    law = liu2022.design()  # designed for tau = 0.1
    lin = liu2022.model(tau=plant_tau)
    hist = lambda t: np.vstack([np.sin(3 * t), np.cos(t)])  # noqa: E731
    traj = simulate(LinearPlant(lin), law, liu2022.exosystem(), w0=W0, t_end=1.0, h=0.01, history=hist)
    assert traj.counters["n_delay"] == round(plant_tau / 0.01) and traj.counters["n_law_delay"] == 10
    for k in (0, 3, 37, 100):
        t = traj.t[k]
        integrand = lambda s: sl.expm(law.A * (t - law.tau - s)) @ law.A1 @ traj(s)  # noqa: E731
        I, _ = quad_vec(integrand, t - law.tau, t, epsabs=1e-13, points=[0.0] if t - law.tau < 0 < t else None)
        assert np.max(np.abs(traj.x_tilde[:, k] - (traj.x[:, k] + I))) < 1e-9


def test_jit_compiled_run_agrees(paper):
    import shutil

    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("CasADi JIT needs a C compiler")
    law, _ = paper
    fast = simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=W0, t_end=2.0)
    jit = simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=W0, t_end=2.0, jit=True,
                   linear_fast_path=False, newton="frozen", newton_iterations=1)
    assert jit.counters["mode"] == "jit" and jit.counters["compile_time"] > 0
    assert np.max(np.abs(fast.x - jit.x)) <= 1e-13


# -- why the memory term is a quadrature, not an extra ODE ---------------------------------
def test_quadrature_stays_on_the_solution_where_the_ode_form_diverges():
    """Delay-free A > 0 (unstable), closed loop stable. The ODE form of the memory term,
    I' = A I + expm(-A tau) A1 x - A1 x(t - tau), carries the extra mode e^(A t): its
    round-off grows until x leaves the solution; the quadrature has no such mode."""
    a0, a1, b, tau = np.array([[0.5]]), np.array([[0.5]]), np.array([[1.0]]), 0.1
    law = make_law(A0=a0, A1=a1, B=b, D=np.zeros((1, 1)), tau=tau, G=np.array([[-1.0]]))
    A, K = law.A, law.K
    assert A[0, 0] > 0.9 and (A - b @ K)[0, 0] < -0.5
    lin = auv.LinearDelayModel(A0=a0, A1=a1, B=b, D=np.zeros((1, 1)), tau=tau)
    t_end = 40.0
    traj = simulate(LinearPlant(lin), law, None, t_end=t_end, x0=[1.0], history=[0.0])
    # x_tilde' = (A - B K) x_tilde from x_tilde(0) = x(0) + I(0) = 1: decays
    assert np.max(np.abs(traj.x_tilde[0] - np.exp((A - b @ K)[0, 0] * traj.t))) < 1e-9
    assert abs(traj.x[0, -1]) < 1e-9
    # the same loop with I as an ODE state (method of steps, tight tolerance)
    E = (sl.expm(-A * tau) @ a1)[0, 0]
    pieces, y = [], np.array([1.0, 0.0])
    past = lambda t: 0.0 if t <= 0 else pieces[min(int(t / tau), len(pieces) - 1)](t)[0]  # noqa: E731
    for j in range(int(t_end / tau)):
        def rhs(t, z):
            xd = past(t - tau)
            u = -K[0, 0] * (z[0] + z[1])
            return [a0[0, 0] * z[0] + a1[0, 0] * xd + b[0, 0] * u, A[0, 0] * z[1] + E * z[0] - a1[0, 0] * xd]
        sol = solve_ivp(rhs, (j * tau, (j + 1) * tau), y, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
        pieces.append(sol.sol)
        y = sol.y[:, -1]
    assert abs(y[0]) > 1e3 * abs(traj.x[0, -1]) and abs(y[0]) > 1e-6
