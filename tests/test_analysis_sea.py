"""Sea-state statistics against long simulations with many wave components.

The prediction integrates the spectrum continuously; the simulator runs the
package's wave exosystem (a finite sum of harmonics, with its own phases,
amplitudes, force map columns and sign flips for negative encounter
frequencies). Three errors separate them, each measured here:

* the simulation against the steady state of that finite sum predicted from
  the exact frequency response at its components (pointwise, ~1e-9);
* the finite sum's variance against the continuous integral over the same band
  (the components' discretisation: 4e-5 with 400 components);
* one run's time-average over a finite window against the finite sum's
  variance: random phases with close frequencies do not average out; its
  spread is estimated by redrawing the phases (about 1.3 % for 100 components
  over 2800 s), and the simulated standard deviations must lie within 3 of
  those spreads.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import ndtr

import auv_symbolic as auv
from auv_symbolic.analysis import ResponseStatistics, frequency_response, response_statistics
from auv_symbolic.examples import liu2022

FORCES = ["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"]
SEA = auv.Jonswap(hs=2.0, tp=8.0)


@pytest.fixture(scope="module")
def nps():
    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    full = auv.linearise(model, op)
    lin = full.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"], disturbances=FORCES)
    waves = auv.wave_exosystem(SEA, n_components=6, seed=7, depth=10.0, speed=1.5)
    law = auv.design_law(auv.delay_free(lin), Q=np.diag([25.0, 100.0, 4.0, 100.0]), R=[[8.0]], exosystem=waves)
    return SimpleNamespace(model=model, op=op, full=full, lin=lin, law=law)


def feedback_only(law, k):
    return SimpleNamespace(K=law.K, K_w=np.zeros((law.K.shape[0], k)), A=law.A, A1=law.A1, tau=law.tau,
                           state_names=law.state_names, input_names=law.input_names, disturbance_names=None,
                           exosystem=None, position_frame="ned")


def component_phasors(lin, law, exo, names, feedforward="none"):
    """Complex amplitude of every signal for every component: (k, N), from the exosystem's own G, H, w0.

    A block ``[[0, w], [-w, 0]]`` with state ``(c, s)`` at t = 0 evolves as ``Re((c - j s) [1, j] e^{j w t})``.
    """
    we = np.array(exo.info["omega_encounter"])
    fr = frequency_response(lin, we, law=law, inputs=list(exo.disturbance_names), outputs=list(names),
                            feedforward=feedforward)
    Y = []
    for j in range(we.size):
        assert exo.G[2 * j, 2 * j + 1] == pytest.approx(we[j])
        d_hat = exo.H[:, 2 * j:2 * j + 2] @ np.array([1.0, 1j]) * (exo.w0[2 * j] - 1j * exo.w0[2 * j + 1])
        Y.append(fr.H[:, :, j] @ d_hat)
    return np.array(Y).T, we


def window_spread(Y, we, t, draws=100, seed=0):
    """Relative spread of one window's std when the phases are redrawn (frequencies and amplitudes kept)."""
    rng = np.random.default_rng(seed)
    amp = np.abs(Y)
    C, S = np.cos(np.outer(we, t)), np.sin(np.outer(we, t))
    stds = []
    for _ in range(draws):
        ph = rng.uniform(0.0, 2 * np.pi, we.size)
        stds.append(((amp * np.cos(ph)) @ C - (amp * np.sin(ph)) @ S).std(axis=1))
    return np.std(stds, axis=0) / np.sqrt(0.5 * np.sum(amp**2, axis=1))


def simulated(traj, law, keep):
    rows = [traj.input_names.index(u) for u in law.input_names]
    return np.vstack([traj.y[:, keep], traj.u[rows][:, keep]])


@pytest.mark.slow
def test_prediction_against_a_long_simulation_with_100_components(nps):
    st = response_statistics(nps.lin, nps.law, SEA)
    N = 100
    exo = auv.wave_exosystem(SEA, n_components=N, seed=1, depth=10.0, speed=1.5)
    traj = auv.simulate(auv.LinearPlant(nps.lin), feedback_only(nps.law, 2 * N), exo, t_end=3000.0, h=0.05)
    keep = traj.t > 200.0     # slowest closed-loop root -0.30: the transient is below 1e-26
    sim = simulated(traj, nps.law, keep)
    Y, we = component_phasors(nps.lin, nps.law, exo, st.names)
    steady = np.real(Y @ np.exp(1j * np.outer(we, traj.t[keep])))
    # 1. the simulation is the predicted steady state of the finite sum
    assert np.max(np.abs(sim - steady).max(axis=1) / steady.std(axis=1)) < 1e-8
    # 2. one window's std against the continuous prediction, within the window's phase spread
    spread = window_spread(Y, we, traj.t[keep][::10])
    rel = sim.std(axis=1) / st.std - 1.0
    assert np.all(np.abs(rel) < 3.0 * spread + 3e-3), (rel, spread)
    assert 0.005 < spread.min() and spread.max() < 0.03


def test_finite_sums_converge_to_the_integral_over_their_band(nps):
    """The variance of the wave exosystem's sum (its own amplitudes, phases and force map) against the
    prediction over the band it draws from (0.1 % to 99.9 % of the energy): 400 components, 5 seeds."""
    N = 400
    sums = []
    for seed in range(5):
        exo = auv.wave_exosystem(SEA, n_components=N, seed=seed, depth=10.0, speed=1.5)
        Y, _ = component_phasors(nps.lin, nps.law, exo, ["z_d", "theta", "delta_s"])
        sums.append(np.sqrt(0.5 * np.sum(np.abs(Y) ** 2, axis=1)))
    edges = exo.info["bin_edges"]
    band = response_statistics(nps.lin, nps.law, SEA, outputs=["z_d", "theta"], frequency_range=(edges[0], edges[-1]))
    np.testing.assert_allclose(np.mean(sums, axis=0), band.std, rtol=2e-4)
    whole = response_statistics(nps.lin, nps.law, SEA, outputs=["z_d", "theta"])
    # the band leaves out 0.2 % of the sea's variance; the responses lose about half of that in std
    assert np.all((band.std < whole.std) & (band.std > whole.std * (1 - 2e-3)))
    assert np.all(whole.quadrature_error < 1e-4)


def test_overtaking_waves_flip_the_phasor_like_the_exosystem(nps):
    """Following seas at 4 m/s: the components above g / U = 2.45 rad/s have a negative encounter frequency;
    the prediction's phasor (1, -j) there matches the exosystem's flipped blocks."""
    kw = dict(depth=10.0, speed=4.0, wave_direction=0.0, heading=0.0)
    N = 400
    exo = auv.wave_exosystem(SEA, n_components=N, seed=3, **kw)
    omega = np.array(exo.info["omega"])
    assert np.any(omega - omega**2 / 9.81 * 4.0 < 0) and np.any(omega - omega**2 / 9.81 * 4.0 > 0)
    Y, _ = component_phasors(nps.lin, nps.law, exo, ["z_d", "theta"])
    edges = exo.info["bin_edges"]
    st = response_statistics(nps.lin, nps.law, SEA, outputs=["z_d", "theta"], frequency_range=(edges[0], edges[-1]),
                             **kw)
    np.testing.assert_allclose(np.sqrt(0.5 * np.sum(np.abs(Y) ** 2, axis=1)), st.std[:2], rtol=2e-3)
    # the same sea ahead: a different answer (the encounter frequencies differ)
    head = response_statistics(nps.lin, nps.law, SEA, outputs=["z_d"], depth=10.0, speed=4.0)
    assert abs(head.std[0] / st.std[0] - 1.0) > 0.05


@pytest.mark.slow
def test_ideal_feedforward_is_the_limit_of_laws_designed_on_the_sea(nps):
    """A law designed on a 40-component sea (its K_w acts on every component) follows the 'ideal' prediction
    at every component; over the sum the ideal response is smaller than the feedback-only one."""
    N = 40
    exo = auv.wave_exosystem(SEA, n_components=N, seed=5, depth=10.0, speed=1.5)
    law_n = auv.design_law(nps.law.delay_free_model, Q=nps.law.Q, R=nps.law.R, exosystem=exo)
    traj = auv.simulate(auv.LinearPlant(nps.lin), law_n, exo, t_end=400.0, h=0.05)
    keep = traj.t > 200.0
    names = list(nps.lin.output_names) + list(nps.law.input_names)
    Y, we = component_phasors(nps.lin, nps.law, exo, names, feedforward="ideal")
    steady = np.real(Y @ np.exp(1j * np.outer(we, traj.t[keep])))
    assert np.max(np.abs(simulated(traj, law_n, keep) - steady).max(axis=1) / steady.std(axis=1)) < 1e-8
    ideal = response_statistics(nps.lin, nps.law, SEA, feedforward="ideal")
    none = response_statistics(nps.lin, nps.law, SEA)
    assert ideal["z_d"] < none["z_d"] and ideal["theta"] < none["theta"]


def test_saturation_fraction_is_the_gaussian_tail(nps):
    st = response_statistics(nps.lin, nps.law, SEA, limits={"delta_s": (-0.08, 0.1)})
    sigma = st["delta_s"]
    assert st.saturation_fraction[0] == pytest.approx(ndtr(-0.08 / sigma) + ndtr(-0.1 / sigma), rel=1e-12)
    sym = response_statistics(nps.lin, nps.law, SEA, limits={"delta_s": 0.1})
    assert sym.saturation_fraction[0] == pytest.approx(2 * ndtr(-0.1 / sigma), rel=1e-12)
    # limits from the vehicle file (absolute, taken about the trim recorded in the linearisation)
    veh = response_statistics(nps.lin, nps.law, SEA, limits=nps.model)
    j = list(nps.model.input_names).index("delta_s")
    trim = float(nps.op.u[j])
    assert veh.limits[0, 1] == pytest.approx(nps.model.input_upper[j] - trim)
    lo, hi = veh.limits[0]
    assert veh.saturation_fraction[0] == pytest.approx(ndtr(lo / sigma) + ndtr(-hi / sigma), rel=1e-12)
    assert veh.saturation_fraction[0] < 1e-3
    none = response_statistics(nps.lin, nps.law, SEA)
    assert math.isnan(none.saturation_fraction[0])


@pytest.mark.slow
def test_saturation_fraction_matches_a_simulation(nps):
    """Time beyond +-1 predicted std in a 2800 s run with 100 components: 0.317 predicted (Gaussian)."""
    sigma = response_statistics(nps.lin, nps.law, SEA)["delta_s"]
    st = response_statistics(nps.lin, nps.law, SEA, limits={"delta_s": sigma})
    assert st.saturation_fraction[0] == pytest.approx(0.3173, abs=1e-4)
    N = 100
    exo = auv.wave_exosystem(SEA, n_components=N, seed=2, depth=10.0, speed=1.5)
    traj = auv.simulate(auv.LinearPlant(nps.lin), feedback_only(nps.law, 2 * N), exo, t_end=3000.0, h=0.05)
    u = traj.u[list(traj.input_names).index("delta_s"), traj.t > 200.0]
    empirical = float(np.mean(np.abs(u) > sigma))
    # about 300 independent samples (correlation time ~ 10 s): binomial spread 0.027
    assert empirical == pytest.approx(st.saturation_fraction[0], abs=0.08)


def test_statistics_result_object(nps):
    st = response_statistics(nps.full, nps.law, SEA, outputs=["z_d", "theta"])
    assert isinstance(st, ResponseStatistics) and st.names == ("z_d", "theta", "delta_s")
    np.testing.assert_array_equal(st.significant, 4 * st.std)
    assert st.conditions["speed"] == 1.5 and st.conditions["depth"] == 10.0   # from the linearisation
    sub = response_statistics(nps.lin, nps.law, SEA, outputs=["z_d", "theta"])
    # the whole vehicle adds the surge the waves' X force drives, which couples back into heave and pitch
    # (z_d std +0.05 %): close to the subsystem's, not equal
    np.testing.assert_allclose(st.std, sub.std, rtol=2e-3)
    assert np.all(st.std != sub.std)
    data = json.loads(json.dumps(st.to_dict()))
    assert data["names"] == ["z_d", "theta", "delta_s"] and data["saturation_fraction"] == [None]
    assert st.density.shape == (3, st.omega.size) and "z_d=" in repr(st)


def test_bad_sea_input(nps):
    with pytest.raises(auv.ArgumentValueError, match="no wave-force channel") as err:
        response_statistics(liu2022.model(), liu2022.design(), SEA, speed=1.0, depth=5.0, heading=0.0)
    assert "Fix" in str(err.value) and "X_ext" in str(err.value)
    with pytest.raises(auv.ArgumentTypeError, match="wave spectrum"):
        response_statistics(nps.lin, nps.law, nps.law.exosystem)
    bare = auv.LinearDelayModel(A0=nps.lin.A0, A1=nps.lin.A1, B=nps.lin.B, D=nps.lin.D, C=nps.lin.C, tau=0.2,
                                state_names=nps.lin.state_names, input_names=nps.lin.input_names,
                                disturbance_names=nps.lin.disturbance_names, output_names=nps.lin.output_names)
    with pytest.raises(auv.ArgumentValueError, match="speed=..., depth=..."):
        response_statistics(bare, nps.law, SEA)
    with pytest.raises(auv.ArgumentValueError, match="bracket the trim"):
        response_statistics(nps.lin, nps.law, SEA, limits={"delta_s": (0.1, 0.2)})
    with pytest.raises(auv.NameSelectionError):
        response_statistics(nps.lin, nps.law, SEA, limits={"delta_r": 0.3})
    with pytest.raises(auv.ArgumentValueError, match="0 < low < high"):
        response_statistics(nps.lin, nps.law, SEA, frequency_range=(2.0, 1.0))
