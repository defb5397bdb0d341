"""Exosystems, wave spectra, the harmonic wave exosystem and its force map."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

import auv_symbolic as auv
from auv_symbolic.disturbance import (
    FORCE_CHANNELS,
    SlenderBody,
    harmonic_exosystem_matrix,
    wave_components,
    wave_force_map,
)
from auv_symbolic.errors import ShapeError


@pytest.mark.parametrize("spectrum", [auv.PiersonMoskowitz(hs=2.5), auv.Jonswap(hs=2.5, tp=9.0),
                                      auv.Jonswap(hs=1.0, tp=6.0, gamma=1.0)])
def test_spectrum_integrates_to_hs(spectrum):
    # m0 = int S dw and Hs = 4 sqrt(m0)
    m0 = quad(spectrum, 0.01, 20.0, limit=200)[0]
    assert 4.0 * math.sqrt(m0) == pytest.approx(spectrum.hs, rel=0.03)


def test_spectrum_peaks_at_peak_frequency():
    for s in (auv.PiersonMoskowitz(hs=3.0), auv.Jonswap(hs=3.0, tp=10.0)):
        w = np.linspace(0.2, 3.0, 20001)
        assert w[np.argmax(s(w))] == pytest.approx(s.peak_frequency, abs=2e-3)


def test_jonswap_gamma_one_is_pierson_moskowitz_shape():
    js = auv.Jonswap(hs=2.0, tp=8.0, gamma=1.0)
    w = np.linspace(0.3, 3.0, 50)
    wp = js.peak_frequency
    pm = 5 / 16 * 4.0 * wp**4 * w**-5 * np.exp(-1.25 * (w / wp) ** -4)
    np.testing.assert_allclose(js(w), pm, rtol=1e-12)


def test_components_reproduce_the_spectrum_energy():
    s = auv.Jonswap(hs=2.0, tp=8.0)
    comp = wave_components(s, 200, seed=3)
    # variance of the sum of harmonics: sum L_j^2 / 2 ~ m0
    m0 = quad(s, 0.01, 20.0, limit=200)[0]
    assert np.sum(comp["amplitude"] ** 2) / 2 == pytest.approx(m0, rel=0.03)
    assert np.all(np.diff(comp["omega"]) > 0)
    assert np.all((comp["phase"] >= 0) & (comp["phase"] < 2 * np.pi))


def test_wave_exosystem_structure_and_elevation():
    waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=4, seed=0, channels="elevation")
    assert waves.n_states == 8 and waves.marginally_stable and not waves.asymptotically_stable
    omega = np.array(waves.info["omega"])
    np.testing.assert_allclose(np.sort(np.abs(waves.eigenvalues.imag)), np.sort(np.repeat(omega, 2)))
    # H w(t) is eq. (15): sum L_j cos(-w_j t + eps_j)
    t = np.linspace(0.0, 30.0, 7)
    zeta = (waves.H @ waves.state(t))[0]
    a, eps = np.array(waves.info["amplitude"]), np.array(waves.info["phase"])
    expected = np.sum(a[:, None] * np.cos(-omega[:, None] * t[None, :] + eps[:, None]), axis=0)
    np.testing.assert_allclose(zeta, expected, atol=1e-12)
    assert waves.disturbance_names == ("wave_elevation",)


def test_seed_reproducible():
    a = auv.wave_exosystem(auv.PiersonMoskowitz(hs=2.0), n_components=3, seed=5)
    b = auv.wave_exosystem(auv.PiersonMoskowitz(hs=2.0), n_components=3, seed=5)
    np.testing.assert_array_equal(a.G, b.G)
    np.testing.assert_array_equal(a.w0, b.w0)


def test_force_map_long_wave_limit():
    """For k L -> 0 the force is the Morison inertia force on the whole hull."""
    body = SlenderBody(length=1.0, volume=0.05)
    omega, depth = 0.05, 0.0
    H = wave_force_map(omega, depth, relative_direction=np.pi / 3, body=body)
    m_t = body.rho * body.volume * (1 + body.added_mass_transverse)
    m_a = body.rho * body.volume * (1 + body.added_mass_axial)
    # state (a cos th, a sin th) = (0, 1): horizontal acceleration omega^2 * 1 along the wave direction
    F = H @ np.array([0.0, 1.0])
    assert F[0] == pytest.approx(m_a * omega**2 * np.cos(np.pi / 3), rel=1e-6)
    assert F[1] == pytest.approx(m_t * omega**2 * np.sin(np.pi / 3), rel=1e-6)
    F = H @ np.array([1.0, 0.0])
    assert F[2] == pytest.approx(m_t * omega**2, rel=1e-6)   # downward acceleration at a crest
    assert abs(F[3]) == 0.0


def test_force_map_symmetries_and_decay():
    Hf = wave_force_map(0.8, 5.0, 0.0)
    assert np.allclose(Hf[[1, 3, 5]], 0.0)         # following seas: no sway, roll, yaw
    Hb = wave_force_map(0.8, 5.0, np.pi / 2)
    assert np.allclose(Hb[[0, 4]], 0.0, atol=1e-9)  # beam seas: no surge, no pitch
    deep = wave_force_map(0.8, 25.0, 0.0)
    k = 0.8**2 / 9.81
    np.testing.assert_allclose(deep, Hf * np.exp(-k * 20.0), rtol=1e-12)
    # the pitch moment equals -int xi f_z by an independent quadrature
    body = SlenderBody()
    xi = np.linspace(-body.length / 2, body.length / 2, 20001)
    mt = body.rho * body.volume / body.length * 2.0
    fz = mt * 0.8**2 * np.exp(-k * 5.0) * np.cos(k * xi)   # state (1, 0)
    M = -np.trapezoid(xi * fz, xi)
    assert Hf[4, 0] == pytest.approx(M, abs=1e-6 * abs(Hf[2, 0]))
    fz = mt * 0.8**2 * np.exp(-k * 5.0) * (-np.sin(k * xi))   # state (0, 1)
    assert Hf[4, 1] == pytest.approx(-np.trapezoid(xi * fz, xi), rel=1e-6)


def test_wave_exosystem_forces_plug_into_6dof_names():
    waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=2, seed=1, heading=0.3)
    assert waves.disturbance_names == FORCE_CHANNELS
    D = np.arange(4 * 9, dtype=float).reshape(4, 9)
    names = ("X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext", "current_n", "current_e", "current_d")
    DH = waves.channel_matrix(names, D)
    np.testing.assert_allclose(DH, D[:, :6] @ waves.H)


def test_encounter_frequency():
    s = auv.Jonswap(hs=2.0, tp=8.0)
    head = auv.wave_exosystem(s, n_components=3, seed=2, speed=1.5, heading=0.0, wave_direction=np.pi)
    omega = np.array(head.info["omega"])
    k = omega**2 / 9.81
    np.testing.assert_allclose(head.info["omega_encounter"], omega + k * 1.5)
    # following seas faster than the waves: the encounter frequency changes sign, handled by a flip
    fol = auv.wave_exosystem(s, n_components=3, seed=2, speed=8.0, heading=0.0, wave_direction=0.0)
    we = omega - k * 8.0
    np.testing.assert_allclose(fol.info["omega_encounter"], np.abs(we))
    # the elevation seen by the vehicle is still a cos(th0(t)) with th0 = -w_e t + eps
    t = np.array([0.0, 1.0, 2.5])
    a, eps = np.array(fol.info["amplitude"]), np.array(fol.info["phase"])
    elev = auv.wave_exosystem(s, n_components=3, seed=2, speed=8.0, heading=0.0, wave_direction=0.0,
                              channels="elevation")
    zeta = (elev.H @ elev.state(t))[0]
    expected = np.sum(a[:, None] * np.cos(-we[:, None] * t[None, :] + eps[:, None]), axis=0)
    np.testing.assert_allclose(zeta, expected, atol=1e-12)


def test_harmonic_block():
    G = harmonic_exosystem_matrix([1.0, 2.0])
    assert G.shape == (4, 4)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(G).imag), [-2, -1, 1, 2])


def test_exosystem_validation():
    with pytest.raises(ShapeError):
        auv.Exosystem(G=[[1.0, 2.0]])
    with pytest.raises(ShapeError):
        auv.Exosystem(G=np.eye(2), H=np.eye(3))
    with pytest.raises(ShapeError):
        auv.Exosystem(G=np.eye(2), disturbance_names=["a"])
    with pytest.raises(ShapeError):
        auv.Exosystem(G=np.eye(2), w0=[1.0, 2.0, 3.0])
    with pytest.raises(auv.ArgumentValueError):
        auv.Jonswap(hs=-1.0, tp=8.0)
    with pytest.raises(auv.ArgumentValueError):
        auv.PiersonMoskowitz(hs=float("nan"))
    with pytest.raises(auv.ArgumentValueError):
        auv.wave_exosystem(auv.PiersonMoskowitz(hs=2.0), n_components=0)
    with pytest.raises(auv.ArgumentValueError):
        auv.wave_exosystem(auv.PiersonMoskowitz(hs=2.0), depth=-1.0)


def test_stability_classification():
    assert auv.Exosystem(G=[[-1.0]]).asymptotically_stable
    assert auv.Exosystem(G=[[0.0, 1.0], [-1.0, 0.0]]).marginally_stable
    assert not auv.Exosystem(G=[[0.0, 1.0], [0.0, 0.0]]).marginally_stable   # Jordan block at 0
    assert not auv.Exosystem(G=[[0.1]]).marginally_stable


def test_round_trip_dict():
    waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=2, seed=1)
    back = auv.Exosystem.from_dict(waves.to_dict())
    np.testing.assert_array_equal(back.G, waves.G)
    np.testing.assert_array_equal(back.H, waves.H)
    assert back.disturbance_names == waves.disturbance_names


def test_bad_numbers_are_package_errors_not_raw_python_errors():
    # each escaped as ZeroDivisionError, TypeError or ValueError; now a value error or a type error by cause
    from auv_symbolic.disturbance import Jonswap, SlenderBody, wave_exosystem
    for make, fragment, error in [
            (lambda: SlenderBody(length=0.0), "SlenderBody.length", auv.ArgumentValueError),
            (lambda: SlenderBody(volume=-1.0), "SlenderBody.volume", auv.ArgumentValueError),
            (lambda: SlenderBody(added_mass_axial=-0.1), "added_mass_axial", auv.ArgumentValueError),
            (lambda: Jonswap(hs=2.0, tp=8.0, gamma="a"), "gamma", auv.ArgumentTypeError),
            (lambda: wave_exosystem(Jonswap(hs=2.0, tp=8.0), 2, heading="a"), "heading", auv.ArgumentTypeError),
            (lambda: wave_exosystem(Jonswap(hs=2.0, tp=8.0), 2, depth=None), "depth", auv.ArgumentTypeError)]:
        with pytest.raises(error, match=fragment):
            make()
