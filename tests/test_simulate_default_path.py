"""The default path of simulate (issue 13): steps built once per closed-loop structure and reused,
the step size and Newton variant chosen from rtol, the error estimated honestly; the linear loop's
matrices in O(N) per step. Each estimate is checked against a reference that shares no code with
the run (the method of steps with scipy's DOP853, or closed forms)."""

from __future__ import annotations

import gc
import weakref
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import auv_symbolic as auv
from auv_symbolic.examples import liu2022
from auv_symbolic.operating_point import OperatingPoint
from auv_symbolic.simulate import (LinearPlant, NonlinearPlant, Simulator, clear_step_cache, simulate,
                                   step_cache_info)
from auv_symbolic.simulate.cache import MAX_ENTRIES
from auv_symbolic.simulate.closed_loop import loop_setup, wire_exosystem, wire_law
from auv_symbolic.simulate.linear_step import LinearRun
from auv_symbolic.simulate.radau import radau_iia

from _closed_forms import method_of_steps

W0 = np.array([10.0, 10.0])


def _pendulum(tau=0.5, damping=0.3, stiffness=0.0):
    x, xt = ca.SX.sym("x", 2), ca.SX.sym("x_tau", 2)
    u, w = ca.SX.sym("u", 1), ca.SX.sym("w", 1)
    xdot = ca.vertcat(x[1], -ca.sin(xt[0]) - stiffness * ca.sin(x[0]) - damping * x[1] + u + w)
    f = ca.Function("f", [x, xt, u, w], [xdot], ["x", "x_tau", "u", "w"], ["xdot"])
    return SimpleNamespace(f=f, tau=tau, state_names=("theta", "omega"), input_names=("u",),
                           disturbance_names=("w",), model_id="pendulum")


def _pendulum_plant(model):
    op = OperatingPoint(x=[0.0, 0.0], u=[0.0], w=[0.0], xdot=[0.0, 0.0], model_id="pendulum",
                        state_names=model.state_names, input_names=("u",), disturbance_names=("w",))
    return NonlinearPlant(model, op)


def _pendulum_reference(tau, hist, t_grid, t_end=5.0):
    """Method of steps, DOP853 at rtol 1e-13: shares nothing with the collocation run."""
    pieces = []

    def past(t):
        if t <= 0:
            return hist(np.array([t]))[:, 0]
        return pieces[min(int(t / tau), len(pieces) - 1)](t)

    y = hist(np.array([0.0]))[:, 0]
    for j in range(int(round(t_end / tau))):
        sol = solve_ivp(lambda t, x: [x[1], -np.sin(past(t - tau)[0]) - 0.3 * x[1]], (j * tau, (j + 1) * tau), y,
                        method="DOP853", rtol=1e-13, atol=1e-15, dense_output=True)
        pieces.append(sol.sol)
        y = sol.y[:, -1]
    return np.array([past(t) for t in t_grid]).T


HIST = staticmethod(lambda t: np.vstack([np.cos(t), -np.sin(t)]))


# -- the step cache --------------------------------------------------------------------------
def test_a_second_call_with_another_t_end_or_amplitude_builds_nothing():
    plant = _pendulum_plant(_pendulum())
    exo = auv.Exosystem(G=[[0.0, 1.0], [-1.0, 0.0]], H=[[0.5, 0.0]], disturbance_names=("w",))
    first = simulate(plant, None, exo, w0=[1.0, 0.0], t_end=5.0, history=HIST)
    assert first.counters["builds"] >= 1 and first.counters["mode"] in ("jit", "casadi")
    # another t_end, another amplitude, another history, a new plant object of the same model
    again = simulate(_pendulum_plant(plant.model), None, exo, w0=[3.0, 0.0], t_end=7.3,
                     history=lambda t: np.vstack([0.2 + 0 * t, 0 * t]))
    assert again.counters["builds"] == 0 and again.t[-1] >= 7.3
    sim = Simulator(plant, None, exo, t_end=2.0)
    assert sim.builds == 0
    assert sim.run(w0=[0.5, 0.5], t_end=11.0).counters["builds"] == 0
    # the numbers are those of a fresh build
    clear_step_cache()
    fresh = simulate(plant, None, exo, w0=[3.0, 0.0], t_end=7.3, history=lambda t: np.vstack([0.2 + 0 * t, 0 * t]))
    assert fresh.counters["builds"] >= 1
    np.testing.assert_array_equal(fresh.x, again.x)


def test_a_new_law_of_the_same_shape_reuses_the_compiled_step():
    """The law's gains are inputs of the step: another design (other Q) builds nothing."""
    plant = _pendulum_plant(_pendulum())
    lin = auv.LinearDelayModel(A0=[[0.0, 1.0], [0.0, -0.3]], A1=[[0.0, 0.0], [-1.0, 0.0]], B=[[0.0], [1.0]],
                               tau=0.5, state_names=("theta", "omega"), input_names=("u",))
    laws = [auv.design_law(auv.delay_free(lin), Q=np.diag([q, 1.0]), R=[[1.0]]) for q in (1.0, 10.0)]
    a = simulate(plant, laws[0], None, t_end=3.0, history=HIST)
    b = simulate(plant, laws[1], None, t_end=3.0, history=HIST)
    assert b.counters["builds"] <= 1  # the linear law's quadrature weights are numbers; no new step
    assert b.counters["compile_time"] == 0.0
    assert np.max(np.abs(a.x - b.x)) > 1e-3  # and it is another law


def test_the_cache_is_bounded_clearable_and_keeps_what_its_keys_name_alive():
    clear_step_cache()
    for k in range(MAX_ENTRIES + 10):  # plants by content: each a different matrix
        lin = auv.LinearDelayModel(A0=[[-1.0 - k]], B=[[1.0]], tau=0.0)
        simulate(LinearPlant(lin), None, t_end=0.05, history=[1.0])
    assert step_cache_info().entries == MAX_ENTRIES
    model = _pendulum()
    ref = weakref.ref(model.f)
    simulate(_pendulum_plant(model), None, t_end=0.5, history=HIST)
    del model
    gc.collect()
    assert ref() is not None  # a key names the model's Function by identity: its entry holds it
    clear_step_cache()
    gc.collect()
    assert step_cache_info().entries == 0 and ref() is None


# -- the step and the error estimate ------------------------------------------------------------
@pytest.fixture(scope="module")
def paper():
    law = liu2022.design()
    ref = method_of_steps(law, liu2022.A0, liu2022.A1, liu2022.B, liu2022.D, liu2022.G, W0, liu2022.TAU, 10.0)
    return law, ref


@pytest.mark.parametrize("rtol", [1e-6, 1e-8, 1e-10])
def test_paper_loop_error_estimate_bounds_the_error_and_meets_rtol(paper, rtol):
    law, ref = paper
    traj = simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=W0, t_end=10.0, rtol=rtol,
                    max_step=0.1)
    error = np.max(np.abs(traj.x - ref(traj.t)))
    tol = traj.counters["error_tolerance"]
    assert traj.error_estimate <= tol == pytest.approx(rtol * np.max(np.abs(traj.x_dev)) + 1e-12)
    assert error <= traj.error_estimate  # honest: never below the error it estimates
    assert traj.counters["error_estimate_h"] == pytest.approx(2 * traj.h)


def test_default_paper_loop_keeps_the_old_grid_and_accuracy(paper):
    law, ref = paper
    traj = simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=W0, t_end=10.0)
    assert traj.h == pytest.approx(0.01) and traj.counters["mode"] == "linear"
    assert np.max(np.abs(traj.x - ref(traj.t))) <= 1e-11 <= traj.error_estimate


def test_nonlinear_error_estimate_is_honest_against_the_method_of_steps():
    plant = _pendulum_plant(_pendulum())
    traj = simulate(plant, None, t_end=5.0, history=HIST)
    ref = _pendulum_reference(0.5, HIST, traj.t)
    error = np.max(np.abs(traj.x - ref))
    assert error <= traj.error_estimate <= traj.counters["error_tolerance"]
    assert traj.counters["h"] <= 0.1 and traj.counters["newton"] == "frozen"


def test_a_given_step_is_kept_and_its_error_estimated_from_2h_or_h_over_2():
    plant = _pendulum_plant(_pendulum())
    for N, other in ((10, 0.1), (5, 0.05)):  # tau / 10: 2 h divides tau; tau / 5: it does not, h / 2 then
        traj = simulate(plant, None, t_end=5.0, history=HIST, h=0.5 / N)
        ref = _pendulum_reference(0.5, HIST, traj.t)
        assert traj.h == pytest.approx(0.5 / N) and traj.counters["error_estimate_h"] == pytest.approx(other)
        assert np.max(np.abs(traj.x - ref)) <= traj.error_estimate


def test_frozen_newton_falls_back_to_exact_where_it_does_not_converge():
    """Far from the reference (theta ~ 2.5 rad: sin far from linear, a stiff undelayed term) at a
    coarse step the frozen Jacobian does not contract; the run is repeated with exact Newton and
    matches a run made so."""
    plant = _pendulum_plant(_pendulum(damping=0.05, stiffness=20.0))
    hist = lambda t: np.vstack([2.5 + 0 * t, 0 * t])  # noqa: E731
    auto = simulate(plant, None, t_end=3.0, history=hist, h=0.5, estimate_error=False)
    exact = simulate(plant, None, t_end=3.0, history=hist, h=0.5, newton="exact", estimate_error=False)
    assert auto.counters["newton_tried"] == ["frozen", "exact"] and auto.counters["newton"] == "exact"
    np.testing.assert_array_equal(auto.x, exact.x)


# -- the linear step in O(N) -------------------------------------------------------------------
def test_linear_propagator_equals_one_step_at_a_time():
    law = liu2022.design()
    plant = LinearPlant(liu2022.model())
    lw, ew = wire_law(plant, law), wire_exosystem(plant, law, liu2022.exosystem())
    tab = radau_iia(3)
    st, vals = loop_setup(plant, lw, ew, tab, 0.01, 10, 10)
    run = LinearRun.build(plant, st, vals, tab)
    assert run.chunk > 1
    one = LinearRun(run.structure, run.layout, run.M_first, run.M_z, run.M_first[:, run.cols], run.cols, 1)
    rng = np.random.default_rng(0)
    window = rng.normal(size=(st.n_window, run.layout.size))
    jump = rng.normal(size=st.n_z)
    many, single = run.blocks(window, jump, 700), one.blocks(window, jump, 700)
    assert np.max(np.abs(many - single)) <= 1e-13 * np.max(np.abs(single))
    # a step reads only the window entries it needs: the delayed block and the law's states
    assert run.cols.size < 0.6 * st.n_window * run.layout.size
