"""design_law: CARE and Sylvester, uncontrolled roots, bad inputs, costs (21) and (22)."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
import scipy.linalg as sla

import auv_symbolic as auv
from auv_symbolic.disturbance import harmonic_exosystem_matrix
from auv_symbolic.errors import DesignError, NameSelectionError, ShapeError
from auv_symbolic.examples import liu2022
from auv_symbolic.costs import average_cost, quadratic_cost
from auv_symbolic.gains import ExosystemWarning, UncontrolledRootWarning


@pytest.fixture(scope="module")
def dfree():
    return auv.delay_free(liu2022.model())


@pytest.fixture(scope="module")
def law(dfree):
    return auv.design_law(dfree, Q=liu2022.Q, R=liu2022.R, exosystem=liu2022.exosystem())


def _propagate(M, z0, h, N, block=500):
    """Exact samples z(k h) = expm(M h)^k z0 of z' = M z."""
    E = sla.expm(M * h)
    powers = [np.eye(len(z0))]
    for _ in range(block - 1):
        powers.append(E @ powers[-1])
    powers = np.stack(powers)
    jump = E @ powers[-1]
    out = np.empty((len(z0), N))
    z = np.array(z0, dtype=float)
    i = 0
    while i < N:
        m = min(block, N - i)
        out[:, i:i + m] = (powers[:m] @ z).T
        z = jump @ z
        i += m
    return out


def test_riccati_and_sylvester_residuals(law):
    assert law.care_residual <= 1e-12
    assert law.sylvester_residual <= 1e-12
    A, B, P, P1, G = law.A, law.B, law.P, law.P1, law.exosystem.G
    Acl = A - B @ law.K
    # the stated convention, checked independently of the module's residual helpers
    assert np.abs(Acl.T @ P1 + P1 @ G + P @ law.DH).max() <= 1e-12
    assert np.abs(A.T @ P + P @ A - P @ B @ B.T @ P + np.eye(2)).max() <= 1e-12
    np.testing.assert_allclose(law.K, np.linalg.solve(law.R, B.T @ P), atol=1e-14)
    np.testing.assert_allclose(law.K_w, np.linalg.solve(law.R, B.T @ P1), atol=1e-14)


def test_P_matches_scipy_and_control(law):
    P_scipy = sla.solve_continuous_are(law.A, law.B, law.Q, law.R)
    P_ctrl, _, _ = control.care(law.A, law.B, law.Q, law.R)
    np.testing.assert_allclose(law.P, P_scipy, atol=1e-12)
    np.testing.assert_allclose(law.P, P_ctrl, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(law.P) > 0)


def test_P1_with_control_lyap_convention(law):
    # control.lyap(A, Q, C) solves A X + X Q + C = 0
    P1 = control.lyap((law.A - law.B @ law.K).T, law.exosystem.G, law.P @ law.DH)
    np.testing.assert_allclose(law.P1, P1, atol=1e-12)


def test_closed_loop_and_uncontrolled_roots(law, dfree):
    cl = law.closed_loop_eigenvalues
    np.testing.assert_allclose(np.sort_complex(cl), np.sort_complex(np.linalg.eigvals(law.A - law.B @ law.K)))
    assert np.all(cl.real < 0)
    open_roots = auv.characteristic_roots(dfree.model, count=len(law.open_loop_roots))
    lam = np.linalg.eigvals(law.A)
    for s in law.uncontrolled_roots:
        assert np.min(np.abs(lam - s)) > 1e-6
        assert np.min(np.abs(open_roots.roots - s)) <= 1e-9 * max(1.0, abs(s))
    assert len(law.uncontrolled_roots) == len(law.open_loop_roots) - 2
    assert np.all(law.uncontrolled_roots.real < -20)


def test_uncontrolled_mode_is_invisible_to_the_transformation(dfree, law):
    """x~ of an open-loop mode e^{st} v with s not in eig(A) vanishes (docstring of design_law)."""
    deep = auv.design_law(dfree, Q=liu2022.Q, R=liu2022.R, exosystem=liu2022.exosystem(), root_count=6)
    s = deep.uncontrolled_roots[1]
    assert s.imag != 0.0
    M = s * np.eye(2) - dfree.A0 - dfree.A1 * np.exp(-s * dfree.tau)
    v = np.linalg.svd(M)[2].conj()[-1]
    h = np.linspace(-dfree.tau, 0.0, 4001)
    vals = np.stack([sla.expm(dfree.A * (-dfree.tau - hk)) @ dfree.A1 @ (np.exp(s * hk) * v) for hk in h])
    from scipy.integrate import simpson
    x_tilde0 = v + simpson(vals, x=h, axis=0)
    assert np.linalg.norm(x_tilde0) <= 1e-9


def test_warns_on_uncontrolled_root_in_rhp():
    # x' = 2 x - x(t - 1) + u has two real roots, 2 + W0(-e^-2) = 1.84 and 2 + W-1(-e^-2) = -1.15;
    # the solution A = -1.15 of the matrix equation leaves the unstable root 1.84 to the closed loop
    from auv_symbolic.linear.roots import scalar_roots_lambertw
    lin = auv.LinearDelayModel(A0=[[2.0]], A1=[[-1.0]], B=[[1.0]], tau=1.0)
    s_w0, s_wm1 = (scalar_roots_lambertw(2.0, -1.0, 1.0, branches=[k])[0].real for k in (0, -1))
    dfree = auv.delay_free(lin, start=[[-1.0]])
    assert dfree.A[0, 0] == pytest.approx(s_wm1, abs=1e-12)
    with pytest.warns(UncontrolledRootWarning, match="right half-plane"):
        law = auv.design_law(dfree, Q=[[1.0]], R=[[1.0]])
    assert law.uncontrolled_roots[0] == pytest.approx(s_w0, abs=1e-10)
    assert np.all(law.closed_loop_eigenvalues.real < 0)
    # the other start finds the W0 solution: then nothing is left in the right half-plane
    assert auv.delay_free(lin).A[0, 0] == pytest.approx(s_w0, abs=1e-12)


def test_no_warning_for_the_paper(dfree):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        auv.design_law(dfree, Q=liu2022.Q, R=liu2022.R, exosystem=liu2022.exosystem())


# -- bad input: each raises a specific error ----------------------------------

def _lin(A0, B, A1=None, D=None, tau=0.1):
    return auv.LinearDelayModel(A0=A0, A1=A1, B=B, D=D, tau=tau)


def test_unstabilisable_names_the_eigenvalue():
    lin = _lin([[1.0, 0.0], [0.0, -1.0]], B=[[0.0], [1.0]], A1=np.zeros((2, 2)))
    with pytest.raises(DesignError, match=r"not stabilisable.*1\+0j"):
        auv.design_law(auv.delay_free(lin), Q=np.eye(2), R=1.0)


def test_undetectable_names_the_eigenvalue():
    lin = _lin([[1.0, 0.0], [0.0, -1.0]], B=[[1.0], [1.0]], A1=np.zeros((2, 2)))
    with pytest.raises(DesignError, match=r"not detectable.*1\+0j"):
        auv.design_law(auv.delay_free(lin), Q=np.diag([0.0, 1.0]), R=1.0)


@pytest.mark.parametrize("R", [0.0, -1.0, [[1.0, 2.0], [2.0, 1.0]]])
def test_R_not_positive_definite(R):
    lin = _lin(np.eye(2) * -1.0, B=np.eye(2), A1=0.1 * np.eye(2))
    with pytest.raises(DesignError, match="positive definite"):
        auv.design_law(auv.delay_free(lin), Q=np.eye(2), R=R)


def test_Q_not_semidefinite(dfree):
    with pytest.raises(DesignError, match="semidefinite"):
        auv.design_law(dfree, Q=np.diag([1.0, -1.0]), R=1.0)


def test_singular_sylvester_names_both_eigenvalues(dfree, law):
    lam = law.closed_loop_eigenvalues[0]
    # a real G with eigenvalues -lam, -conj(lam)
    G = np.array([[-lam.real, lam.imag], [-lam.imag, -lam.real]])
    with pytest.warns(ExosystemWarning):
        with pytest.raises(DesignError, match="Sylvester equation .* singular"):
            auv.design_law(dfree, Q=liu2022.Q, R=liu2022.R, exosystem=auv.Exosystem(G=G))


def test_wrong_shapes_and_nonfinite(dfree):
    with pytest.raises(ShapeError):
        auv.design_law(dfree, Q=np.eye(3), R=1.0)
    with pytest.raises(ShapeError):
        auv.design_law(dfree, Q=np.eye(2), R=np.eye(2))
    with pytest.raises(auv.ArgumentValueError, match="non-finite"):
        auv.design_law(dfree, Q=[[1.0, 0.0], [0.0, np.inf]], R=1.0)
    with pytest.raises(ShapeError):
        auv.design_law(dfree, Q=np.eye(2), R=1.0, exosystem=auv.Exosystem(G=np.eye(3) * -1.0))
    with pytest.raises(auv.ArgumentValueError, match="non-finite"):
        auv.Exosystem(G=[[np.nan]])
    with pytest.raises(auv.ArgumentTypeError, match="DelayFreeModel"):
        auv.design_law(liu2022.model(), Q=np.eye(2), R=1.0)  # not a DelayFreeModel


def test_unknown_exosystem_channel_name(dfree):
    exo = auv.Exosystem(G=[[-1.0]], H=[[1.0]], disturbance_names=["Z_ext"])
    with pytest.raises(NameSelectionError):
        auv.design_law(dfree, Q=np.eye(2), R=1.0, exosystem=exo)


def test_exosystem_by_name_selects_D_columns(dfree):
    exo = auv.Exosystem(G=[[-1.0]], H=[[2.0]], disturbance_names=["w2"])
    law = auv.design_law(dfree, Q=np.eye(2), R=1.0, exosystem=exo)
    np.testing.assert_allclose(law.DH, 2.0 * liu2022.D[:, [1]])
    assert law.disturbance_names == ("w2",)


# -- costs ----------------------------------------------------------------------

def test_cost_21_analytic_equals_integrated(law, dfree):
    x0 = np.array([0.5, -1.0])
    x_tilde0 = dfree.initial_transformed_state(x0)
    w0 = np.array([1.0, 1.0])
    J = law.cost(x_tilde0, w0)
    h, T = 0.005, 200.0
    N = int(round(T / h)) + 1
    Z = _propagate(law.augmented_matrix(), np.concatenate([x_tilde0, w0]), h, N)
    t = np.arange(N) * h
    u = law.control(Z[:2], Z[2:])
    J_num = quadratic_cost(t, Z[:2], u, law.Q, law.R)
    assert abs(J_num - J) <= 1e-8 * max(1.0, J)


def test_cost_22_analytic_equals_long_average(dfree):
    waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=3, seed=1, depth=10.0)
    # the paper's 2-state plant driven through its two columns by the heave force and pitch moment
    exo = auv.Exosystem(G=waves.G, H=1e-3 * waves.H[[2, 4]], disturbance_names=["w1", "w2"], w0=waves.w0)
    assert exo.marginally_stable and not exo.asymptotically_stable
    law = auv.design_law(dfree, Q=liu2022.Q, R=liu2022.R, exosystem=exo)
    J = law.average_cost()
    h, T, skip = 0.05, 20000.0, 100.0  # the window error of a quasi-periodic average falls like 1/T
    N = int(round(T / h)) + 1
    Z = _propagate(law.augmented_matrix(), np.concatenate([np.zeros(2), exo.w0]), h, N)
    t = np.arange(N) * h
    s = int(round(skip / h))
    u = law.control(Z[:2], Z[2:])
    J_num = average_cost(t[s:], Z[:2, s:], u[:, s:], law.Q, law.R)
    assert abs(J_num - J) <= 1e-4 * J
    with pytest.raises(DesignError):
        law.cost(np.zeros(2))  # (21) diverges for a harmonic exosystem


def test_average_cost_of_asymptotically_stable_exosystem_is_zero(law):
    assert law.average_cost([1.0, 1.0]) == pytest.approx(0.0, abs=1e-14)


def test_trajectory_cost_bad_input():
    t = np.linspace(0, 1, 5)
    with pytest.raises(ShapeError):
        quadratic_cost(t, np.ones((2, 4)), np.ones((1, 5)), np.eye(2), np.eye(1))
    with pytest.raises(auv.ArgumentValueError, match="increasing"):
        quadratic_cost(t[::-1], np.ones((2, 5)), np.ones((1, 5)), np.eye(2), np.eye(1))
    with pytest.raises(auv.ArgumentValueError, match="simpson"):
        quadratic_cost(t, np.ones((2, 5)), np.ones((1, 5)), np.eye(2), np.eye(1), method="euler")
    with pytest.raises(auv.ArgumentValueError, match="finite"):
        quadratic_cost(t, np.full((2, 5), np.nan), np.ones((1, 5)), np.eye(2), np.eye(1))


def test_law_to_dict_and_names(law):
    d = law.to_dict()
    assert d["state_names"] == ["x1", "x2"] and d["input_names"] == ["u"]
    assert d["sign_convention"].startswith("u = -K x_tilde - K_w w")
    import json
    from auv_symbolic.io import to_jsonable
    json.dumps(to_jsonable(d))
    assert law.exosystem_state_names == ("w1", "w2")
    assert law.delay_free_model.residual <= 1e-12


def test_n12_design_with_4_state_exosystem():
    rng = np.random.default_rng(7)
    n = 12
    lin = auv.LinearDelayModel(A0=rng.normal(size=(n, n)) - 2 * np.eye(n), A1=0.3 * rng.normal(size=(n, n)),
                               B=rng.normal(size=(n, 3)), D=rng.normal(size=(n, 4)), tau=0.1)
    exo = auv.Exosystem(G=harmonic_exosystem_matrix([0.6, 1.1]))
    law = auv.design_law(auv.delay_free(lin), Q=np.eye(n), R=np.eye(3), exosystem=exo)
    assert law.care_residual <= 1e-12 and law.sylvester_residual <= 1e-12
    assert law.K.shape == (3, 12) and law.K_w.shape == (3, 4)


@pytest.mark.parametrize("margin", [1e-3, 0.5, 20.0])
def test_default_roots_are_certified_right_of_the_margin(dfree, margin):
    """design_law resolves the roots only as deep as the warning needs, and lists all of them there."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        law = auv.design_law(dfree, Q=liu2022.Q, R=liu2022.R, exosystem=liu2022.exosystem(),
                             stability_margin=margin)
    r = law.open_loop_roots
    assert r.certified_real_part <= -margin or r.complete
    deep = auv.characteristic_roots(dfree.model, count=20, n_nodes=60)
    lam = np.linalg.eigvals(law.A)
    want = [s for s in deep.roots[: len(r)] if np.min(np.abs(lam - s)) > 1e-6]
    np.testing.assert_allclose(law.uncontrolled_roots, want, atol=1e-9)
    for s in deep.roots[deep.roots.real > r.certified_real_part + 1e-9]:
        assert np.min(np.abs(r.roots - s)) <= 1e-9 * max(1.0, abs(s))


def test_n12_default_roots_use_a_coarse_certified_discretisation():
    from auv_symbolic.bench.design import bench_model

    lin, exo = bench_model(12)
    dfree = auv.delay_free(lin)
    law = auv.design_law(dfree, Q=np.eye(12), R=np.eye(3), exosystem=exo)
    r = law.open_loop_roots
    full = auv.characteristic_roots(lin, count=13)
    assert r.n_nodes < full.n_nodes and r.certified_real_part <= -1e-3
    # the same roots as the refined call, all of them right of the coarse certificate
    np.testing.assert_allclose(r.roots, full.roots[full.roots.real > r.certified_real_part], atol=1e-9)
    assert np.all(law.eigenvalue_root_index >= 0)


def test_non_numeric_weight_is_a_type_error():
    with pytest.raises(auv.ArgumentTypeError, match="R must be a numeric matrix"):
        auv.design_law(auv.delay_free(liu2022.model()), Q=1.0, R="a", exosystem=liu2022.exosystem())


def test_every_array_of_the_law_and_its_roots_is_read_only(law):
    # eigenvalue_root_index was once a writeable copy made by .astype(int)
    arrays = {k: v for k, v in vars(law).items() if isinstance(v, np.ndarray)}
    arrays.update({f"open_loop_roots.{k}": v for k, v in vars(law.open_loop_roots).items()
                   if isinstance(v, np.ndarray)})
    assert "eigenvalue_root_index" in arrays and "open_loop_roots.roots" in arrays
    assert [k for k, v in arrays.items() if v.flags.writeable] == []
    assert law.eigenvalue_root_index.dtype.kind == "i"


def test_bad_root_options_are_package_errors_and_no_exosystem_costs_nothing(dfree):
    for options, error in (({"root_count": "x"}, auv.ArgumentTypeError), ({"root_count": 0}, auv.ArgumentValueError),
                           ({"stability_margin": "x"}, auv.ArgumentTypeError),
                           ({"stability_margin": -1.0}, auv.ArgumentValueError)):
        with pytest.raises(error, match=next(iter(options))):
            auv.design_law(dfree, Q=np.eye(2), R=np.eye(1), **options)
    # without an exosystem the average index (22) is zero (it raised LinAlgError)
    assert auv.design_law(dfree, Q=np.eye(2), R=np.eye(1)).average_cost() == 0.0


@pytest.mark.parametrize("protocol", [2, 5])
def test_unpickled_results_stay_read_only_with_their_dtypes(law, protocol):
    import pickle
    back = pickle.loads(pickle.dumps(law, protocol=protocol))
    # DelayFreeModel, CharacteristicRoots, SuppressionLaw and Exosystem came back writeable
    for obj in (back, back.delay_free_model, back.open_loop_roots, back.exosystem):
        arrays = {k: v for k, v in vars(obj).items() if isinstance(v, np.ndarray)}
        assert arrays and not [k for k, v in arrays.items() if v.flags.writeable], type(obj).__name__
    assert back.open_loop_roots.roots.dtype.kind == "c" and back.eigenvalue_root_index.dtype.kind == "i"
    np.testing.assert_array_equal(back.open_loop_roots.roots, law.open_loop_roots.roots)
