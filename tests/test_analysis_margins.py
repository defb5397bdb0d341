"""Loop margins of the exact delayed loop, against closed forms, python-control and characteristic roots.

References: the scalar loop written out here in closed form; python-control's
``stability_margins`` and ``disk_margins`` (on the delay-free LQR loop that the
matched design reduces to, and on Pade approximants); the package's
single-delay root finder ``auv.characteristic_roots`` on an augmented delay
system; a brute-force structured singular value over a phase grid.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

import auv_symbolic as auv
from auv_symbolic.analysis import LoopMargins, closed_loop_roots, loop_margins
from auv_symbolic.examples import liu2022

FORCES = ["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"]


@pytest.fixture(scope="module")
def scalar():
    """Law designed for x' = 2 x(t - 2) + u (Q = R = 1); the plant's delayed gain is 2.5 instead of 2."""
    design = auv.LinearDelayModel(A0=[[0.0]], A1=[[2.0]], B=[[1.0]], tau=2.0)
    law = auv.design_law(auv.delay_free(design), Q=1.0, R=1.0)
    plant = auv.LinearDelayModel(A0=[[0.0]], A1=[[2.5]], B=[[1.0]], tau=2.0)
    return SimpleNamespace(law=law, plant=plant, a=0.0, b=2.5, b_design=2.0, tau=2.0,
                           A=float(law.A[0, 0]), K=float(law.K[0, 0]))


@pytest.fixture(scope="module")
def nps():
    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    full = auv.linearise(model, op)
    states = ["w", "q", "z_d", "theta"]
    Q = np.diag([25.0, 100.0, 4.0, 100.0])
    lin = full.select(states=states, inputs=["delta_s"], disturbances=FORCES)
    law = auv.design_law(auv.delay_free(lin), Q=Q, R=[[8.0]])
    lin2 = full.select(states=states, inputs=["delta_s", "delta_bp"], disturbances=FORCES)
    law2 = auv.design_law(auv.delay_free(lin2), Q=Q, R=np.diag([8.0, 8.0]))
    return SimpleNamespace(full=full, lin=lin, law=law, lin2=lin2, law2=law2)


def scalar_loop(c, w, gain=1.0):
    """l(j w) = K T(j w) / (j w - a - b e^{-j w tau}), T(s) = 1 + b_d (e^{-A tau} - e^{-s tau}) / (s - A)."""
    s = 1j * np.asarray(w, dtype=float)
    T = 1.0 + c.b_design * (math.exp(-c.A * c.tau) - np.exp(-s * c.tau)) / (s - c.A)
    return gain * c.K * T / (s - c.a - c.b * np.exp(-s * c.tau))


def brackets(f, grid):
    v = f(grid)
    return [brentq(f, grid[k], grid[k + 1], xtol=1e-15) for k in np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)]


def augmented_abscissa(c, gain):
    """Rightmost root of the closed loop with the law's gain scaled, by auv.characteristic_roots.

    ``z = int_{t-tau}^t e^{A (t - tau - h)} b_d x(h) dh`` obeys ``z' = A z + e^{-A tau} b_d x - b_d x(t - tau)``:
    with ``x' = a x + b x(t - tau) - k K (x + z)`` a single-delay system of two states, whose roots are the
    closed loop's and ``s = A`` (the factor ``s - A`` of the augmented characteristic function).
    """
    k = gain * c.K
    A0 = [[c.a - k, -k], [math.exp(-c.A * c.tau) * c.b_design, c.A]]
    A1 = [[c.b, 0.0], [-c.b_design, 0.0]]
    roots = np.asarray(auv.characteristic_roots(auv.LinearDelayModel(A0=A0, A1=A1, B=[[0.0], [0.0]], tau=c.tau),
                                                count=8).roots)
    roots = roots[np.abs(roots - c.A) > 1e-7]
    return float(roots.real.max())


# ---------------------------------------------------------------------------
def test_scalar_margins_agree_with_the_closed_form_loop(scalar):
    m = loop_margins(scalar.plant, scalar.law)
    grid = np.linspace(1e-4, 20.0, 100001)
    # gain crossovers |l| = 1 and negative-real-axis crossings, from the closed form
    gc = brackets(lambda w: np.log(np.abs(scalar_loop(scalar, w))), grid)
    np.testing.assert_allclose(m.gain_crossovers[0], gc, rtol=1e-10)
    pc = [w for w in brackets(lambda w: scalar_loop(scalar, w).imag, grid) if scalar_loop(scalar, w).real < 0]
    ks = [-1.0 / scalar_loop(scalar, w).real for w in pc] + [-1.0 / scalar_loop(scalar, 0.0).real]
    lower = max(k for k in ks if k < 1.0)
    assert m.gain_margin_lower[0] == pytest.approx(lower, rel=1e-10)
    assert m.gain_margin_upper[0] == math.inf and not any(1.0 < k < 1e3 for k in ks)
    pms = [(math.degrees(np.angle(scalar_loop(scalar, w))) + 360.0) % 360.0 - 180.0 for w in gc]
    best = int(np.argmin(np.abs(pms)))
    assert m.phase_margin[0] == pytest.approx(pms[best], abs=1e-8)
    assert m.crossover_frequency[0] == pytest.approx(gc[best], rel=1e-10)
    # the delay margin puts a root on the axis: 1 + l(j w_c) e^{-j w_c dm} = 0 at one crossover
    residual = min(abs(1.0 + scalar_loop(scalar, w) * np.exp(-1j * w * m.delay_margin[0])) for w in gc)
    assert residual < 1e-9


def test_scalar_gain_margin_puts_a_root_on_the_axis(scalar):
    """The package's single-delay root finder on the augmented system: stable just above the lower margin,
    unstable just below, and a root at j omega exactly at it."""
    m = loop_margins(scalar.plant, scalar.law)
    k = float(m.gain_margin_lower[0])
    assert augmented_abscissa(scalar, k * (1 + 1e-3)) < 0.0 < augmented_abscissa(scalar, k * (1 - 1e-3))
    k_roots = brentq(lambda g: augmented_abscissa(scalar, g), k * (1 - 1e-3), k * (1 + 1e-3), xtol=1e-12)
    assert k_roots == pytest.approx(k, rel=1e-8)


def test_scalar_margins_agree_with_python_control_on_pade_approximants(scalar):
    """python-control's polynomial margins of the Pade (order 10) loop equal the exact ones to the Pade error."""
    import control

    num, den = control.pade(scalar.tau, 10)
    r = control.tf(num, den)
    s = control.tf("s")
    L = scalar.K * (1 + scalar.b_design * (math.exp(-scalar.A * scalar.tau) - r) / (s - scalar.A)) / (s - scalar.b * r)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L, returnall=True)
    m = loop_margins(scalar.plant, scalar.law)
    np.testing.assert_allclose(np.sort(wgc), m.gain_crossovers[0], rtol=1e-8)
    assert max(g for g in gm if g < 1) == pytest.approx(m.gain_margin_lower[0], rel=1e-8)
    w = np.linspace(2.40, 2.43, 30001)
    dm = control.disk_margins(L, w, skew=0.0)[0]
    # the peer's grid minimum is an upper bound of the disk margin; ours is refined between grid points
    assert m.disk_margin[0] <= dm * (1 + 1e-9) and m.disk_margin[0] == pytest.approx(dm, rel=1e-6)


def test_matched_design_has_the_margins_of_its_lqr_loop(nps):
    """At the design delay the exact loop is K (s I - A)^-1 B (T(s) Delta(s)^-1 = (s I - A)^-1):
    python-control's margins of that rational loop, and the LQR guarantees (GM [1/2, inf), PM >= 60 deg)."""
    import control

    for model, law in ((liu2022.model(), liu2022.design()), (nps.lin, nps.law)):
        m = loop_margins(model, law)
        L = control.ss(law.A, law.B, law.K, 0.0)
        _, pm, _, _, wgc, _ = control.stability_margins(L, returnall=True)
        wgc = np.atleast_1d(wgc)
        pos = wgc > 1e-6
        np.testing.assert_allclose(m.gain_crossovers[0], np.sort(wgc[pos]), rtol=1e-8)
        pm = np.atleast_1d(pm)[pos]
        assert m.phase_margin[0] == pytest.approx(pm[np.argmin(np.abs(pm))], abs=1e-7)  # the smallest in size
        assert m.phase_margin[0] >= 60.0 and m.gain_margin_upper[0] == math.inf
        assert m.gain_margin_lower[0] <= 0.5
        dm = control.disk_margins(L, np.geomspace(1e-3, 1e3, 20001), skew=0.0)[0]
        assert m.disk_margin[0] <= dm * (1 + 1e-9) and m.disk_margin[0] == pytest.approx(dm, rel=1e-4)
        assert m.disk_margin[0] >= 2.0 / 3.0  # |1 + L| >= 1 for LQR: alpha = 2 |1 + L| / |1 - L| >= 2/3


def test_lower_gain_margin_at_a_phase_crossover_is_confirmed_by_the_roots():
    """liu2022's law on the paper's plant with a delay of 0.6 s: the lower margin is at a phase crossover
    (omega > 0); scaling the law's gain across it moves a root across the axis at that frequency."""
    law = liu2022.design()
    plant = liu2022.model(tau=0.6)
    m = loop_margins(plant, law)
    k, w = float(m.gain_margin_lower[0]), float(m.gain_margin_lower_frequency[0])
    assert 0.0 < k < 1.0 and w > 0.5

    def scaled(g):
        return SimpleNamespace(K=g * np.asarray(law.K), A=law.A, A1=law.A1, tau=law.tau,
                               state_names=law.state_names, input_names=law.input_names)
    assert closed_loop_roots(plant, scaled(k * 1.001)).stable
    assert not closed_loop_roots(plant, scaled(k * 0.999)).stable
    on_axis = closed_loop_roots(plant, scaled(k)).roots[0]
    assert abs(on_axis.real) < 1e-9 and abs(abs(on_axis.imag) - w) < 1e-8


def mu_lower_bound(M, phases=721):
    """max over unitary diagonal Q of rho(Q M): mu of complex 2x2 diagonal perturbations (equals mu)."""
    best = 0.0
    for ph in np.linspace(0.0, 2 * np.pi, phases):
        Q = np.diag([1.0, np.exp(1j * ph)])
        best = max(best, float(np.abs(np.linalg.eigvals(Q @ M)).max()))
    return best


def test_multiloop_disk_margin_of_a_two_input_law(nps):
    m = loop_margins(nps.lin2, nps.law2)
    assert m.input_names == ("delta_s", "delta_bp")
    assert m.disk_margin_multiloop <= m.disk_margin.min() + 1e-12
    # brute force: mu from a phase grid at the worst frequency and around it
    from auv_symbolic.analysis.margins import loop_transfer
    from auv_symbolic.analysis.loop import wire_law

    wiring = wire_law(nps.lin2, nps.law2)
    w_star = m.disk_margin_multiloop_frequency
    grid = w_star * np.linspace(0.9, 1.1, 81)
    mus = []
    for w in grid:
        L = loop_transfer(wiring, np.array([1j * w]))[0]
        mus.append(mu_lower_bound(np.linalg.inv(np.eye(2) + L) - 0.5 * np.eye(2)))
    assert 1.0 / max(mus) == pytest.approx(m.disk_margin_multiloop, rel=1e-3)
    assert 1.0 / max(mus) >= m.disk_margin_multiloop * (1 - 1e-9)   # the margin is the worst case
    # LQR with R = r I: sigma_min(I + L) >= 1, so ||S|| <= 1, ||S - I/2|| <= 3/2 and alpha >= 2/3
    assert m.disk_margin_multiloop >= 2.0 / 3.0


def test_heave_pitch_law_on_the_full_vehicle(nps):
    """Wired by name on the 12-state model, the loop at delta_s is the same loop (the heave-pitch subsystem
    is decoupled from the rest at straight-level trim), so the margins agree."""
    sub = loop_margins(nps.lin, nps.law)
    full = loop_margins(nps.full, nps.law)
    assert full.phase_margin[0] == pytest.approx(sub.phase_margin[0], abs=1e-3)
    assert full.disk_margin[0] == pytest.approx(sub.disk_margin[0], rel=1e-3)


def test_margins_result_object(scalar):
    m = loop_margins(scalar.plant, scalar.law)
    assert isinstance(m, LoopMargins) and not m.gain_margin_lower.flags.writeable
    data = json.loads(json.dumps(m.to_dict()))
    assert data["gain_margin_upper"] == ["inf"] and data["input_names"] == ["u1"]
    lo, hi = LoopMargins.disk_gain_range(m.disk_margin)
    assert lo[0] < 1.0 < hi[0] and lo[0] * hi[0] == pytest.approx(1.0)
    # the disk's gain range lies inside the loop-at-a-time gain margins
    assert lo[0] >= m.gain_margin_lower[0]
    assert "GM" in repr(m)
    import pickle

    back = pickle.loads(pickle.dumps(m))
    assert not back.gain_crossovers[0].flags.writeable and not back.disk_margin.flags.writeable
    np.testing.assert_array_equal(back.gain_crossovers[0], m.gain_crossovers[0])


def test_bad_margin_input(scalar, nps):
    with pytest.raises(auv.NameSelectionError, match="Fix"):
        loop_margins(scalar.plant, nps.law)
    with pytest.raises(auv.ArgumentValueError):
        loop_margins(scalar.plant, scalar.law, gain_limit=0.0)
    with pytest.raises(auv.ArgumentTypeError):
        loop_margins(auv.delay_free(scalar.plant), scalar.law)
