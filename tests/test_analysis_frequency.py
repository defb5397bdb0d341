"""Exact frequency responses: the memory term's transform, open and closed loop, Pade, simulation.

Every reference here is computed independently of ``auv_symbolic.analysis``:
the memory transform by adaptive quadrature of its defining integral, the
responses by a per-frequency solve of the defining formula with the law wired
by name in this file, the Pade responses by python-control, the steady states
by the package's collocation simulator.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad_vec

import auv_symbolic as auv
from auv_symbolic.analysis import FrequencyResponse, frequency_response
from auv_symbolic.analysis.memory import MemoryTransfer
from auv_symbolic.examples import liu2022

HEAVE_PITCH = ["w", "q", "z_d", "theta"]
FORCES = ["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"]


@pytest.fixture(scope="module")
def nps():
    """The README's six-line pipeline: NPS AUV II, hydrodynamics delayed 0.2 s, heave-pitch law."""
    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    full = auv.linearise(model, op)
    lin = full.select(states=HEAVE_PITCH, inputs=["delta_s"], disturbances=FORCES)
    waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=6, seed=7, depth=10.0, speed=1.5)
    law = auv.design_law(auv.delay_free(lin), Q=np.diag([25.0, 100.0, 4.0, 100.0]), R=[[8.0]], exosystem=waves)
    return SimpleNamespace(full=full, lin=lin, law=law, waves=waves)


@pytest.fixture(scope="module")
def paper():
    return SimpleNamespace(model=liu2022.model(), law=liu2022.design())


# ---------------------------------------------------------------------------
# independent references
def memory_by_quadrature(A, A1, tau, s):
    """``I + int_0^tau expm(A (r - tau)) e^{-s r} dr A1``: the transform of eq. (19), by adaptive quadrature."""
    M = quad_vec(lambda r: sla.expm(A * (r - tau)) * np.exp(-s * r), 0.0, tau, epsabs=1e-15, epsrel=1e-13)[0]
    return np.eye(A.shape[0]) + M @ A1


def memory_by_gauss(A, A1, tau, s, points=64):
    """The same integral by 64-point Gauss-Legendre (exact to round-off for |s| tau < 40): for many s at once."""
    x, wq = np.polynomial.legendre.leggauss(points)
    r = 0.5 * tau * (x + 1.0)
    kernel = np.stack([sla.expm(A * (rk - tau)) for rk in r])                      # (G, n, n)
    M = np.einsum("g,fg,gij->fij", 0.5 * tau * wq, np.exp(-np.outer(s, r)), kernel)
    return np.eye(A.shape[0]) + M @ A1


def reference_response(model, w, law=None):
    """H(j w) from the defining formula, one frequency at a time; the law wired by name here."""
    n = model.n_states
    if law is not None:
        T_all = memory_by_gauss(np.asarray(law.A), np.asarray(law.A1), law.tau, 1j * np.asarray(w))
    BD = np.hstack([model.B, model.D])
    out = []
    for k, wk in enumerate(w):
        s = 1j * wk
        Delta = s * np.eye(n) - model.A0 - model.A1 * np.exp(-s * model.tau)
        if law is None:
            out.append(model.C @ np.linalg.solve(Delta, BD))
            continue
        si = [model.state_names.index(x) for x in law.state_names]
        ui = [model.input_names.index(u) for u in law.input_names]
        E = np.zeros((len(si), n))
        E[np.arange(len(si)), si] = 1.0
        F = law.K @ T_all[k] @ E
        X = np.linalg.solve(Delta + model.B[:, ui] @ F, BD)
        out.append(np.vstack([model.C @ X, -F @ X]))
    return np.moveaxis(np.array(out), 0, -1)


def relative_error(H, ref):
    """Largest over frequencies of ||H - ref||_F / ||ref||_F."""
    return float(np.max(np.linalg.norm(H - ref, axis=(0, 1)) / np.linalg.norm(ref, axis=(0, 1))))


# ---------------------------------------------------------------------------
# the memory transform
@pytest.mark.parametrize("seed", [0, 1])
def test_memory_transfer_equals_quadrature_of_its_integral(seed):
    rng = np.random.default_rng(seed)
    A, A1, tau = rng.normal(size=(4, 4)), rng.normal(size=(4, 4)), 0.3
    lam = np.linalg.eigvals(A)
    s = np.concatenate([1j * np.array([1e-6, 0.5, 3.0, 40.0]), [0.2 - 0.7j], lam])  # eig(A): removable
    mt = MemoryTransfer(A, A1, tau)
    assert mt.method == "eigen"
    T, dT = mt.T(s, derivative=True)
    ref = memory_by_gauss(A, A1, tau, s)
    x, wq = np.polynomial.legendre.leggauss(64)
    r = 0.5 * tau * (x + 1.0)
    kernel = np.stack([sla.expm(A * (rk - tau)) for rk in r])
    dref = np.einsum("g,fg,gij->fij", -0.5 * tau * wq * r, np.exp(-np.outer(s, r)), kernel) @ A1
    assert np.max(np.linalg.norm(T - ref, axis=(1, 2)) / np.linalg.norm(ref, axis=(1, 2))) < 1e-13
    assert np.max(np.linalg.norm(dT - dref, axis=(1, 2)) / np.linalg.norm(dref, axis=(1, 2))) < 1e-12
    adaptive = memory_by_quadrature(A, A1, tau, lam[0])   # and one point by adaptive quadrature
    assert np.linalg.norm(T[-len(lam)] - adaptive) <= 1e-13 * np.linalg.norm(adaptive)


def test_memory_transfer_of_a_defective_matrix_uses_block_exponentials():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])  # a Jordan block at s = 0
    A1 = np.array([[0.2, 0.0, 0.1], [0.0, -0.3, 0.0], [0.5, 0.0, 0.0]])
    mt = MemoryTransfer(A, A1, 0.4)
    assert mt.method == "block-expm"
    s = np.array([0.0, 1e-8j, 12.0j])
    T = mt.T(s)
    for k, sk in enumerate(s):
        ref = memory_by_quadrature(A, A1, 0.4, sk)
        assert np.linalg.norm(T[k] - ref) <= 1e-13 * np.linalg.norm(ref)


def test_memory_transfer_survives_the_round_off_entries_delay_free_leaves(nps):
    """delay_free used to leave entries of 1e-30 where the heave-pitch A is exactly 0 (eigenvectors from LAPACK
    are then off by 1.5e-3); it keeps those zeros exact now, and a matrix that still holds such entries (here
    the values it used to leave) passes: the decomposition of the cleaned matrix passes the residual test on
    the original one."""
    A = np.array(nps.law.A)
    assert not np.any((np.abs(A) > 0) & (np.abs(A) < 1e-20))
    A[:, 2] += [9.43e-30, -3.63e-30, -3.17e-29, -4.23e-30]   # z_d column
    A[3, 3] += -3.30e-25                                      # theta, theta
    mt = MemoryTransfer(A, nps.law.A1, nps.law.tau)
    assert mt.method == "eigen"
    s = 1j * np.array([1e-5, 0.3, 25.0])
    for k, sk in enumerate(s):
        ref = memory_by_quadrature(A, np.asarray(nps.law.A1), nps.law.tau, sk)
        assert np.linalg.norm(mt.T(s)[k] - ref) <= 1e-13 * np.linalg.norm(ref)


def test_gauss_reference_agrees_with_adaptive_quadrature(paper):
    law = paper.law
    s = 1j * np.array([0.01, 5.0, 100.0])
    G = memory_by_gauss(law.A, law.A1, law.tau, s)
    for k, sk in enumerate(s):
        assert np.abs(G[k] - memory_by_quadrature(law.A, law.A1, law.tau, sk)).max() < 1e-14


def test_memory_transfer_is_the_resolvent_times_the_characteristic_matrix(paper, nps):
    """For the design model, ``(s I - A) T(s) = Delta(s)`` (because ``A0 = A - expm(-tau A) A1``): the law
    sees the delay-free system exactly. A check of the transform through the delay-free equation."""
    for model, law in ((paper.model, paper.law), (nps.lin, nps.law)):
        s = 1j * np.logspace(-3, 2, 50)
        T = MemoryTransfer(law.A, law.A1, law.tau).T(s)
        n = model.n_states
        Delta = s[:, None, None] * np.eye(n) - model.A0 - model.A1 * np.exp(-s * model.tau)[:, None, None]
        lhs = (s[:, None, None] * np.eye(n) - law.A) @ T
        assert np.max(np.linalg.norm(lhs - Delta, axis=(1, 2)) / np.linalg.norm(Delta, axis=(1, 2))) < 1e-12


# ---------------------------------------------------------------------------
# responses against the defining formula, 200 frequencies
@pytest.mark.parametrize("case", ["paper", "nps_heave_pitch", "nps_full_with_heave_pitch_law"])
def test_open_and_closed_loop_match_the_defining_formula(case, paper, nps):
    model, law = {"paper": (paper.model, paper.law), "nps_heave_pitch": (nps.lin, nps.law),
                  "nps_full_with_heave_pitch_law": (nps.full, nps.law)}[case]
    w = np.logspace(-3, 2, 200)
    fr = frequency_response(model, w)
    assert fr.H.shape == (model.n_outputs, model.n_inputs + model.n_disturbances, 200)
    assert relative_error(fr.H, reference_response(model, w)) < 1e-10
    cl = frequency_response(model, w, law=law)
    assert cl.output_names == tuple(model.output_names) + tuple(law.input_names)
    assert cl.input_names == tuple(model.input_names) + tuple(model.disturbance_names)
    assert relative_error(cl.H, reference_response(model, w, law)) < 1e-10


def test_inputs_and_outputs_are_chosen_by_name(paper):
    w = np.array([0.5, 2.0])
    whole = frequency_response(paper.model, w, law=paper.law)
    part = frequency_response(paper.model, w, law=paper.law, inputs=["w2", "u"], outputs=["u"])
    assert part.input_names == ("w2", "u") and part.output_names == ("u",)
    np.testing.assert_array_equal(part.H[0, 0], whole.response("u", "w2"))
    np.testing.assert_array_equal(part.H[0, 1], whole.response("u", "u"))
    np.testing.assert_array_equal(whole.select(outputs=["u"], inputs=["w2", "u"]).H, part.H)


def test_closed_loop_with_matched_delay_is_the_lqr_loop_of_the_delay_free_system(paper):
    """From an input disturbance v, ``u = -K (s I - A + B K)^{-1} B v`` for the design model at its delay:
    python-control on the delay-free (A, B, K) gives the same response."""
    import control

    w = np.logspace(-2, 2, 200)
    law = paper.law
    cl = frequency_response(paper.model, w, law=law, inputs=["u"], outputs=["u"])
    lqr = control.ss(law.A - law.B @ law.K, law.B, -law.K, 0.0)
    ref = np.asarray(control.frequency_response(lqr, w).complex).reshape(-1)
    assert np.max(np.abs(cl.H[0, 0] - ref) / np.abs(ref)) < 1e-12


# ---------------------------------------------------------------------------
# Pade approximants converge to the exact response
PADE_ORDERS = (1, 2, 3, 4, 5, 6, 8)


def pade_errors(model, law=None):
    """Max relative error over omega <= 1/tau of the order-N Pade response (python-control for the open loop)."""
    import control

    w = np.logspace(-2, np.log10(1.0 / model.tau), 200)
    exact = frequency_response(model, w, law=law)
    out = []
    for N in PADE_ORDERS:
        if law is None:
            H = np.asarray(control.frequency_response(model.to_statespace(pade_order=N), w).complex)
            H = H.reshape(exact.H.shape)
        else:
            H = frequency_response(model, w, law=law, pade_order=N).H
        out.append(relative_error(H, exact.H))
    return np.array(out)


@pytest.mark.parametrize("case", ["paper", "nps"])
def test_pade_approximants_converge_to_the_exact_response(case, paper, nps):
    model, law = (paper.model, paper.law) if case == "paper" else (nps.lin, nps.law)
    for errors in (pade_errors(model), pade_errors(model, law)):
        # spectral convergence: each order gains at least a factor 20 until round-off (1e-14) is reached
        for e_lo, e_hi in zip(errors[:-1], errors[1:]):
            assert e_hi < max(e_lo / 20.0, 1e-14)
        assert errors[0] > 1e-3 and errors[-1] < 1e-13


def test_pade_factor_matches_python_control():
    import control

    from auv_symbolic.analysis.loop import pade_factor

    s = 1j * np.array([0.1, 1.0, 7.0])
    for N in (1, 3, 6):
        num, den = control.pade(0.2, N)
        ref = np.polyval(num, s) / np.polyval(den, s)
        np.testing.assert_allclose(pade_factor(s, 0.2, N), ref, rtol=1e-13)


# ---------------------------------------------------------------------------
# the steady state of a long simulation under one harmonic disturbance
def feedback_only(law, k):
    """The law without its feedforward, for an exosystem of k states (duck-typed like SuppressionLaw)."""
    return SimpleNamespace(K=law.K, K_w=np.zeros((law.K.shape[0], k)), A=law.A, A1=law.A1, tau=law.tau,
                           state_names=law.state_names, input_names=law.input_names, disturbance_names=None,
                           exosystem=None, position_frame="ned")


def harmonic(omega, H, channels):
    """``w = (cos wt, -sin wt)`` from w0 = (1, 0): ``w = Re([1, j] e^{j w t})``, ``d = H w``."""
    return auv.Exosystem(G=[[0.0, omega], [-omega, 0.0]], H=H, disturbance_names=channels, w0=[1.0, 0.0])


def steady_state(fr, inputs, d_hat, t):
    """``Re(H(j w) d_hat e^{j w t})`` for every output: (q, len(t))."""
    H = np.stack([fr.response(o, i) for o in fr.output_names for i in inputs]).reshape(
        len(fr.output_names), len(inputs), -1)[:, :, 0]
    return np.real(np.outer(H @ d_hat, np.exp(1j * fr.omega[0] * t)))


def simulated(traj, law):
    """The outputs, then the law's commands, of a simulated run."""
    rows = [traj.input_names.index(name) for name in law.input_names]
    return np.vstack([traj.y, traj.u[rows]])


@pytest.mark.parametrize("omega", [0.7, 3.0])
def test_paper_closed_loop_matches_a_long_simulation(paper, omega):
    exo = harmonic(omega, [[1.0, 0.0]], ("w1",))
    law = paper.law
    traj = auv.simulate(auv.LinearPlant(paper.model), feedback_only(law, 2), exo, t_end=30.0, h=0.01)
    fr = frequency_response(paper.model, [omega], law=law)
    late = traj.t >= 20.0   # the slowest closed-loop root is -2.36: the transient is below 1e-20
    ref = steady_state(fr, ["w1"], np.array([1.0]), traj.t[late])
    err = np.abs(simulated(traj, law)[:, late] - ref).max(axis=1) / np.abs(ref).max(axis=1)
    assert np.all(err < 1e-6), err


def test_paper_measured_feedforward_matches_a_simulation_of_the_law_with_its_feedforward(paper):
    """H = I in the paper: w = d is known and -K_w d acts. Simulated with d = H2 w of another harmonic
    exosystem, the law's feedforward on d is K_w H2 on that exosystem's state."""
    omega = 1.3
    H2 = np.array([[1.0, 0.4], [-0.3, 0.8]])
    exo = harmonic(omega, H2, ("w1", "w2"))
    law = paper.law
    sim_law = SimpleNamespace(**{**vars(feedback_only(law, 2)), "K_w": law.K_w @ np.linalg.inv(law.exosystem.H) @ H2})
    traj = auv.simulate(auv.LinearPlant(paper.model), sim_law, exo, t_end=30.0, h=0.01)
    fr = frequency_response(paper.model, [omega], law=law, feedforward="measured")
    late = traj.t >= 20.0
    ref = steady_state(fr, ["w1", "w2"], H2 @ np.array([1.0, 1j]), traj.t[late])
    err = np.abs(simulated(traj, law)[:, late] - ref).max(axis=1) / np.abs(ref).max(axis=1)
    assert np.all(err < 1e-6), err
    none = frequency_response(paper.model, [omega], law=law, feedforward="none")
    assert np.abs(none.H - fr.H).max() > 1e-3   # the feedforward does act


def test_nps_heave_pitch_closed_loop_matches_a_long_simulation(nps):
    omega = 0.7
    exo = harmonic(omega, [[1.0, 0.0]], ("Z_ext",))
    traj = auv.simulate(auv.LinearPlant(nps.lin), feedback_only(nps.law, 2), exo, t_end=120.0, h=0.02)
    fr = frequency_response(nps.lin, [omega], law=nps.law)
    late = traj.t >= 100.0  # slowest closed-loop root -0.30: the transient is below 1e-13
    ref = steady_state(fr, ["Z_ext"], np.array([1.0]), traj.t[late])
    err = np.abs(simulated(traj, nps.law)[:, late] - ref).max(axis=1) / np.abs(ref).max(axis=1)
    assert np.all(err < 1e-6), err


def test_heave_pitch_law_on_the_12_state_model_keeps_the_predicted_steady_state(nps):
    """Started on the predicted steady state (history and exosystem consistent), the simulated 12-state loop
    with the heave-pitch law wired by name stays on it: the prediction is a solution of the delayed loop."""
    omega = 0.9
    exo = harmonic(omega, [[0.0, 50.0]], ("M_ext",))   # d = 50 w2 = -50 sin wt: d_hat = 50 j
    fr = frequency_response(nps.full, [omega], law=nps.law)
    X = np.array([fr.response(name, "M_ext")[0] for name in nps.full.state_names]) * 50j

    def history(t):
        return np.real(np.outer(X, np.exp(1j * omega * np.atleast_1d(t))))
    traj = auv.simulate(auv.LinearPlant(nps.full), feedback_only(nps.law, 2), exo, t_end=20.0, h=0.02,
                        history=history)
    ref = steady_state(fr, ["M_ext"], np.array([50j]), traj.t)
    err = np.abs(simulated(traj, nps.law) - ref).max(axis=1) / np.abs(ref).max(axis=1)
    excited = np.abs(ref).max(axis=1) > 1e-12
    assert np.all(err[excited] < 1e-6), err


def test_ideal_feedforward_is_what_the_law_designed_on_that_harmonic_does(nps):
    """``feedforward='ideal'`` = the Sylvester feedforward for a harmonic: design the law on an exosystem of
    that harmonic (K_w then acts on its state) and simulate; the steady state is the ideal response."""
    omega = 0.8
    exo = harmonic(omega, [[1.0, 0.0]], ("Z_ext",))
    law_h = auv.design_law(nps.law.delay_free_model, Q=nps.law.Q, R=nps.law.R, exosystem=exo)
    traj = auv.simulate(auv.LinearPlant(nps.lin), law_h, exo, t_end=120.0, h=0.02)
    late = traj.t >= 100.0
    for law in (law_h, nps.law):   # K_w is not used: the ideal response depends on P, R, K only
        fr = frequency_response(nps.lin, [omega], law=law, feedforward="ideal")
        ref = steady_state(fr, ["Z_ext"], np.array([1.0]), traj.t[late])
        err = np.abs(simulated(traj, nps.law)[:, late] - ref).max(axis=1) / np.abs(ref).max(axis=1)
        assert np.all(err < 1e-6), err
    none = frequency_response(nps.lin, [omega], law=nps.law)
    assert abs(none.response("z_d", "Z_ext")[0]) > 1.05 * abs(fr.response("z_d", "Z_ext")[0])


# ---------------------------------------------------------------------------
# the result object
def test_frequency_response_helpers(paper):
    w = np.logspace(-2, 2, 400)
    fr = frequency_response(paper.model, w, law=paper.law)
    assert isinstance(fr, FrequencyResponse) and not fr.H.flags.writeable
    np.testing.assert_allclose(fr.magnitude(), np.abs(fr.H))
    np.testing.assert_allclose(fr.magnitude_db(), 20 * np.log10(np.abs(fr.H)))
    ph = fr.phase()
    # unwrapped: continuous along frequency and equal to the angle modulo 360 deg
    assert np.max(np.abs(np.diff(ph, axis=-1))) < 30.0
    np.testing.assert_allclose(np.exp(1j * np.radians(ph)), np.exp(1j * np.angle(fr.H)), atol=1e-12)
    sv = fr.singular_values()
    assert sv.shape == (2, 400) and np.all(sv[0] >= sv[1])
    np.testing.assert_allclose(sv[0], np.linalg.norm(fr.H, 2, axis=(0, 1)), rtol=1e-12)
    data = json.loads(json.dumps(fr.to_dict()))
    np.testing.assert_array_equal(np.array(data["H_real"]) + 1j * np.array(data["H_imag"]), fr.H)
    assert "closed loop" in repr(fr)


# ---------------------------------------------------------------------------
# bad input: a specific error that names the fix
@pytest.mark.parametrize("omega, words", [([1.0, np.nan], "finite"), ([np.inf], "finite"), ([0.0, 1.0], "> 0"),
                                          ([-1.0], "> 0"), ([], "empty")])
def test_bad_frequencies(paper, omega, words):
    with pytest.raises(auv.ArgumentValueError, match=words) as err:
        frequency_response(paper.model, omega)
    assert "Fix" in str(err.value)


def test_non_numeric_frequencies(paper):
    with pytest.raises(auv.ArgumentTypeError):
        frequency_response(paper.model, "fast")


def test_a_law_whose_names_the_model_lacks(paper, nps):
    with pytest.raises(auv.NameSelectionError, match="the law does not fit the model") as err:
        frequency_response(paper.model, [1.0], law=nps.law)
    assert "'w'" in str(err.value) and "Fix" in str(err.value)


def test_unknown_input_or_output_names(paper):
    with pytest.raises(auv.NameSelectionError, match="Did you mean 'w1'"):
        frequency_response(paper.model, [1.0], inputs=["w11"])
    with pytest.raises(auv.NameSelectionError):
        frequency_response(paper.model, [1.0], outputs=["z"])


def test_feedforward_that_the_law_cannot_have(paper, nps):
    with pytest.raises(auv.ArgumentValueError, match="square and invertible") as err:
        frequency_response(nps.lin, [1.0], law=nps.law, feedforward="measured")
    assert "feedforward='none'" in str(err.value)
    with pytest.raises(auv.ArgumentValueError, match="feedforward must be one of"):
        frequency_response(paper.model, [1.0], law=paper.law, feedforward="all")
    with pytest.raises(auv.ArgumentValueError, match="needs a law"):
        frequency_response(paper.model, [1.0], feedforward="ideal")


def test_not_a_linear_model(paper):
    with pytest.raises(auv.ArgumentTypeError, match="pass its .model"):
        frequency_response(auv.delay_free(paper.model), [1.0])
    with pytest.raises(auv.ArgumentTypeError, match="SuppressionLaw"):
        frequency_response(paper.model, [1.0], law=object())
    with pytest.raises(auv.ArgumentValueError):
        frequency_response(paper.model, [1.0], pade_order=0)


@pytest.mark.parametrize("module", ["auv_symbolic.analysis.frequency", "auv_symbolic.analysis.memory",
                                    "auv_symbolic.analysis.loop", "auv_symbolic.analysis.roots",
                                    "auv_symbolic.analysis.margins", "auv_symbolic.analysis.interval",
                                    "auv_symbolic.analysis.sea"])
def test_docstring_examples(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
