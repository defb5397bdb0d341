"""The closed loop's two-delay characteristic roots and the interval of plant delays the law tolerates.

References: the design theory (at the design delay the closed-loop spectrum is
eig(A - B K) and the open-loop roots that are not eigenvalues of A, from
``auv.characteristic_roots``); for a scalar plant, the characteristic function
written out here, with its roots found by the argument principle and Newton's
method from a dense grid, and its imaginary-axis crossings from the modulus
condition ``|j w - a + K T(j w)| = |b|``; the collocation simulator's growth
rates just inside and just outside each end of the interval.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

import auv_symbolic as auv
from auv_symbolic.analysis import DelayInterval, closed_loop_roots, delay_interval
from auv_symbolic.examples import liu2022

# these runs put a law on plants of other delays on purpose (the interval's ends)
pytestmark = pytest.mark.filterwarnings("ignore::auv_symbolic.simulate.LawDelayMismatchWarning")

FORCES = ["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"]


@pytest.fixture(scope="module")
def scalar():
    """Law designed for x' = 2 x(t - 2) + u (Q = R = 1): stable for plant delays in (0.611, 2.104) s."""
    design = auv.LinearDelayModel(A0=[[0.0]], A1=[[2.0]], B=[[1.0]], tau=2.0)
    law = auv.design_law(auv.delay_free(design), Q=1.0, R=1.0)
    return SimpleNamespace(model=design, law=law, a=0.0, b=2.0, tau=2.0, A=float(law.A[0, 0]),
                           K=float(law.K[0, 0]))


@pytest.fixture(scope="module")
def nps():
    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    full = auv.linearise(model, op)
    lin = full.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"], disturbances=FORCES)
    law = auv.design_law(auv.delay_free(lin), Q=np.diag([25.0, 100.0, 4.0, 100.0]), R=[[8.0]])
    return SimpleNamespace(full=full, lin=lin, law=law)


def chi(c, s, tau_p):
    """Scalar characteristic function s - a - b e^{-s tau_p} + K T(s), T the law's memory transfer (law delay c.tau)."""
    s = np.asarray(s, dtype=complex)
    T = 1.0 + c.b * (math.exp(-c.A * c.tau) - np.exp(-s * c.tau)) / (s - c.A)
    return s - c.a - c.b * np.exp(-s * tau_p) + c.K * T


def growth_rate(traj, start: float, window: float = 20.0) -> float:
    """Slope of log max|x| over windows from ``start`` (least squares): the decay or growth rate (1/s)."""
    x = np.abs(traj.x).max(axis=0)
    starts = np.arange(start, traj.t[-1] - window + 1e-9, window)
    env = [x[(traj.t >= a) & (traj.t < a + window)].max() for a in starts]
    return float(np.polyfit(starts, np.log(env), 1)[0])


# ---------------------------------------------------------------------------
# characteristic roots with two delays
@pytest.mark.parametrize("case", ["paper", "nps"])
def test_roots_at_the_design_delay_are_the_design_spectrum(case, nps):
    model, law = (liu2022.model(), liu2022.design()) if case == "paper" else (nps.lin, nps.law)
    n = model.n_states
    r = closed_loop_roots(model, law, count=n + 4)
    eig_A = np.linalg.eigvals(law.A)
    ol = np.asarray(auv.characteristic_roots(model, count=2 * n + 8).roots)
    uncontrolled = np.array([s for s in ol if np.min(np.abs(s - eig_A)) > 1e-6 * max(1.0, abs(s))])
    expected = np.concatenate([law.closed_loop_eigenvalues, uncontrolled])
    expected = expected[np.lexsort((-expected.imag, -expected.real))][: r.roots.size]
    np.testing.assert_allclose(r.roots, expected, rtol=1e-9, atol=1e-9)
    assert np.all(r.residuals < 1e-12) and r.stable


def test_two_delay_roots_agree_with_an_argument_principle_count_and_newton(scalar):
    """Plant delay 1 s, law window 2 s: every root in the box is found, and no other."""
    tau_p = 1.0
    lo, hi, top = -1.5, 0.5, 15.0
    # winding number of chi along the box boundary (upper half; roots come in conjugate pairs)
    edges = [np.linspace(lo, hi, 4001) + 1e-3j, hi + 1j * np.linspace(1e-3, top, 20001),
             np.linspace(hi, lo, 4001) + 1j * top, lo + 1j * np.linspace(top, 1e-3, 20001)]
    path = np.concatenate(edges)
    count = int(round(np.sum(np.diff(np.unwrap(np.angle(chi(scalar, path, tau_p))))) / (2 * np.pi)))
    # Newton from a dense grid of starts, derivative by central differences of the analytic function
    s = (np.linspace(lo, hi, 21)[:, None] + 1j * np.linspace(0.05, top, 151)[None, :]).ravel()
    with np.errstate(all="ignore"):
        for _ in range(60):   # all starts at once
            d = (chi(scalar, s + 1e-6, tau_p) - chi(scalar, s - 1e-6, tau_p)) / 2e-6
            s = s - chi(scalar, s, tau_p) / d
    ok = np.isfinite(s)
    s = s[ok]
    ok = (np.abs(chi(scalar, s, tau_p)) < 1e-11) & (lo < s.real) & (s.real < hi) & (1e-3 < s.imag) & (s.imag < top)
    found = []
    for root in s[ok]:
        if all(abs(root - q) > 1e-8 for q in found):
            found.append(complex(root))
    assert len(found) == count >= 2
    r = closed_loop_roots(scalar.model, scalar.law, plant_tau=tau_p, count=2 * count + 2, right_of=lo)
    ours = np.array([s for s in r.roots if lo < s.real < hi and 1e-3 < s.imag < top])
    assert ours.size == count
    for s in found:
        assert np.min(np.abs(ours - s)) < 1e-10


def test_rightmost_two_delay_root_is_the_simulated_decay_rate():
    """The paper's law (window 0.1 s) on the paper's plant with delay 0.6 s: the free response of the
    collocation simulation decays at the real part of the rightmost root."""
    law = liu2022.design()
    plant = liu2022.model(tau=0.6)
    r = closed_loop_roots(plant, law)
    traj = auv.simulate(auv.LinearPlant(plant), law, liu2022.exosystem(), w0=[0.0, 0.0], t_end=60.0, h=0.01,
                        history=[1.0, 0.0])
    assert growth_rate(traj, 10.0) == pytest.approx(r.spectral_abscissa, rel=0.02)


# ---------------------------------------------------------------------------
# the delay interval
def modulus_crossings(c, w_max=40.0):
    """Crossing delays from ``b e^{-j w tau_p} = j w - a + K T(j w)``: |.| = |b| fixes w, the phase tau_p."""
    w = np.linspace(1e-4, w_max, 400001)

    def P(x):
        s = 1j * np.asarray(x)
        return s - c.a + c.K * (1.0 + c.b * (math.exp(-c.A * c.tau) - np.exp(-s * c.tau)) / (s - c.A))
    g = lambda x: np.abs(P(x)) - abs(c.b)  # noqa: E731
    v = g(w)
    roots = [brentq(g, w[k], w[k + 1], xtol=1e-15) for k in np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)]
    taus = []
    for wk in roots:
        base = (-np.angle(P(wk) / c.b)) % (2 * np.pi) / wk
        taus += [(base + m * 2 * np.pi / wk, wk) for m in range(40)]
    return sorted(taus)


def test_scalar_interval_agrees_with_the_modulus_condition(scalar):
    iv = delay_interval(scalar.model, scalar.law)
    crossings = modulus_crossings(scalar)
    below = max(t for t in crossings if t[0] < scalar.tau)
    above = min(t for t in crossings if t[0] > scalar.tau)
    assert iv.tau_min == pytest.approx(below[0], rel=1e-10) and iv.omega_min == pytest.approx(below[1], rel=1e-10)
    assert iv.tau_max == pytest.approx(above[0], rel=1e-10) and iv.omega_max == pytest.approx(above[1], rel=1e-10)
    assert 0.6 < iv.tau_min < 0.62 and 2.1 < iv.tau_max < 2.11
    assert np.all(iv.crossing_residuals < 1e-13)
    assert iv.abscissa["inside_min"] < 0 < iv.abscissa["outside_min"]
    assert iv.abscissa["inside_max"] < 0 < iv.abscissa["outside_max"]
    # every crossing delay of the closed form is one of the interval's (first few periods)
    mine = iv.crossing_delays(10.0)
    ref = np.array([t for t, _ in crossings if t < 10.0])
    np.testing.assert_allclose(mine, ref, rtol=1e-10)


@pytest.mark.parametrize("tau_p, stable", [(0.60, False), (0.64, True), (2.08, True), (2.12, False)])
def test_scalar_interval_ends_confirmed_by_simulation(scalar, tau_p, stable):
    """Just inside each end the simulated loop decays, just outside it grows, at the rightmost root's rate."""
    plant = auv.LinearDelayModel(A0=[[0.0]], A1=[[2.0]], B=[[1.0]], tau=tau_p)
    traj = auv.simulate(auv.LinearPlant(plant), scalar.law, None, t_end=200.0, h=0.04, history=[1.0])
    rate = growth_rate(traj, 20.0)
    assert (rate < 0) == stable
    assert delay_interval(scalar.model, scalar.law).contains(tau_p) == stable
    assert rate == pytest.approx(closed_loop_roots(plant, scalar.law).spectral_abscissa, rel=0.05)


def test_paper_interval_confirmed_by_simulation():
    """The paper's law tolerates plant delays from 0 to 0.9565 s: decay at 0.94 s, growth at 0.98 s, and decay
    with no delay at all (the lower end is 0: there is no 'outside' there)."""
    law = liu2022.design()
    iv = delay_interval(liu2022.model(), law)
    assert iv.tau_min == 0.0 and 0.95 < iv.tau_max < 0.96 and math.isnan(iv.omega_min)
    rates = {}
    for tau_p, t_end, window in ((0.0, 8.0, 1.5), (0.94, 200.0, 20.0), (0.98, 200.0, 20.0)):
        traj = auv.simulate(auv.LinearPlant(liu2022.model(tau=tau_p)), law, liu2022.exosystem(), w0=[0.0, 0.0],
                            t_end=t_end, h=0.02, history=[1.0, 0.0])
        rates[tau_p] = growth_rate(traj, 1.0 if tau_p == 0.0 else 20.0, window)
    assert rates[0.0] < -1.0 and rates[0.94] < 0.0 < rates[0.98]
    assert iv.contains(0.0) and iv.contains(0.94) and not iv.contains(0.98)


def test_unstable_at_the_design_delay_is_a_design_error():
    law = liu2022.design()
    paper = liu2022.model()
    plant = auv.LinearDelayModel(A0=paper.A0 + 3.0 * np.eye(2), A1=paper.A1, B=paper.B, tau=paper.tau,
                                 state_names=paper.state_names, input_names=paper.input_names)
    with pytest.raises(auv.DesignError, match="unstable at the design delay") as err:
        delay_interval(plant, law)
    assert "rightmost root" in str(err.value) and "Fix" in str(err.value)


def test_full_vehicle_interval_with_the_heave_pitch_law(nps):
    """On the 12-state model the positions nothing reads are set aside (their roots at 0 do not move), and the
    interval is shorter than the subsystem's: a lateral mode the law does not touch crosses first."""
    sub = delay_interval(nps.lin, nps.law)
    full = delay_interval(nps.full, nps.law)
    assert full.structural_zero_states == ("x_n", "y_e", "psi")
    assert sub.tau_min == 0.0 and full.tau_min == 0.0
    assert 0.2 < full.tau_max < sub.tau_max
    assert full.abscissa["inside_max"] < 0 < full.abscissa["outside_max"]
    assert sub.abscissa["inside_max"] < 0 < sub.abscissa["outside_max"]


def test_a_plant_without_delayed_terms_tolerates_every_delay(scalar):
    plant = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.0]], B=[[1.0]], tau=2.0)
    iv = delay_interval(plant, scalar.law)
    assert iv.tau_min == 0.0 and iv.tau_max == math.inf and iv.crossing_frequencies.size == 0


def test_interval_result_object(scalar):
    iv = delay_interval(scalar.model, scalar.law)
    assert isinstance(iv, DelayInterval) and not iv.crossing_frequencies.flags.writeable
    data = json.loads(json.dumps(iv.to_dict()))
    assert data["tau_min"] == pytest.approx(iv.tau_min) and data["units"].startswith("tau in s")
    assert "tau_max" in repr(iv)


def test_bad_interval_input(scalar, nps):
    with pytest.raises(auv.NameSelectionError):
        delay_interval(scalar.model, nps.law)
    with pytest.raises(auv.ArgumentTypeError):
        delay_interval(scalar.law, scalar.law)
    with pytest.raises(auv.ArgumentValueError):
        closed_loop_roots(scalar.model, scalar.law, plant_tau=-1.0)
