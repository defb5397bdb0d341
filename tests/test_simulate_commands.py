"""Commanded inputs and reference manoeuvres (``simulate(..., commands=, reference=)``).

Checked against what does not share the simulator's code path: the closed form of a
linear ODE under a step (``expm``), a scalar delayed loop solved by the method of
steps with scipy's ``solve_ivp``, a reference loop solved by ``solve_ivp``; the
stern-plane steps on NPS AUV II by the order of the linear-nonlinear difference
(second order in the step size), and zero commands against a run without, bit for bit.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import auv_symbolic as auv
from auv_symbolic.compare import loglog_slope
from auv_symbolic.errors import ArgumentTypeError, ArgumentValueError, NameSelectionError, ShapeError
from auv_symbolic.simulate import LinearPlant, NonlinearPlant, SimulationSetupError, simulate
from auv_symbolic.simulate.commands import Ramp, Sampled, Step

HEAVE_PITCH = ("w", "q", "z_d", "theta")


def _law(K, state_names, input_names, A, A1=None, tau=0.0):
    """A law object with the attributes the simulator reads (no memory when A1 = 0)."""
    K = np.atleast_2d(np.asarray(K, dtype=float))
    A = np.asarray(A, dtype=float)
    return SimpleNamespace(K=K, K_w=None, A=A, A1=np.zeros_like(A) if A1 is None else np.asarray(A1, dtype=float),
                           tau=tau, state_names=tuple(state_names), input_names=tuple(input_names),
                           disturbance_names=None, exosystem=None, position_frame="ned")


# --------------------------------------------------------------------------
# the signals
def test_signals_values_and_validation():
    t = np.array([0.0, 1.0, 1.0 + 1e-12, 1.5, 3.0, 9.0])
    assert Step(1.0, 2.0)(t).tolist() == [0.0, 0.0, 0.0, 2.0, 2.0, 2.0]  # switches on just after t0
    assert Ramp(1.0, 3.0, 4.0)(t).tolist() == pytest.approx([0.0, 0.0, 2e-12, 1.0, 4.0, 4.0])
    assert Sampled([0.0, 2.0, 4.0], [0.0, 1.0, 0.0])(np.array([1.0, 3.0, 5.0])).tolist() == [0.5, 0.5, 0.0]
    with pytest.raises(ArgumentValueError, match="t1 > t0"):
        Ramp(2.0, 1.0, 1.0)
    with pytest.raises(ArgumentValueError):
        Step(0.0, float("nan"))
    with pytest.raises(ArgumentValueError, match="strictly increasing"):
        Sampled([0.0, 0.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ArgumentValueError, match="finite"):
        Sampled([0.0, 1.0], [1.0, np.inf])
    with pytest.raises(ShapeError):
        Sampled([0.0, 1.0], [1.0, 2.0, 3.0])


# --------------------------------------------------------------------------
# linear plants against closed forms and independent integrations
A0 = np.array([[-0.5, 1.0], [-2.0, -0.3]])
B = np.array([[0.0], [1.0]])


@pytest.mark.parametrize("fast", [True, False])
def test_step_on_a_linear_ode_matches_its_closed_form(fast):
    # x' = A x + B c(t), c a step of 0.7 at t0 = 0.5: x = A^-1 (expm(A (t - t0)) - I) B 0.7 after t0
    lin = auv.LinearDelayModel(A0=A0, A1=np.zeros((2, 2)), B=B, tau=0.0)
    traj = simulate(LinearPlant(lin), None, t_end=4.0, commands={"u1": Step(0.5, 0.7)}, linear_fast_path=fast)
    dt = np.clip(traj.t - 0.5, 0.0, None)
    exact = np.stack([np.linalg.solve(A0, (scipy.linalg.expm(A0 * s) - np.eye(2)) @ B[:, 0] * 0.7) for s in dt], 1)
    assert np.max(np.abs(traj.x - exact)) < 1e-9
    assert np.array_equal(traj.u[0], np.where(traj.t > 0.5, 0.7, 0.0))


def _method_of_steps(rhs_now, tau, t_end, breaks=()):
    """x' = rhs_now(t, x, x(t - tau)) from a zero history, by solve_ivp interval by interval."""
    pieces, t0, x0 = [], 0.0, np.zeros(1)

    def past(t):
        if t <= 0.0:
            return np.zeros(1)
        for p in pieces:
            if p.t_min <= t <= p.t_max:
                return p(t)
        return pieces[-1](t)

    edges = sorted({*np.arange(tau, t_end + 1e-12, tau), *breaks, t_end})
    for t1 in edges:
        if t1 <= t0 + 1e-12:
            continue
        sol = solve_ivp(lambda t, x: rhs_now(t, x, past(t - tau)), (t0, t1), x0, rtol=1e-12, atol=1e-14,
                        dense_output=True, method="DOP853")
        pieces.append(sol.sol)
        t0, x0 = t1, sol.y[:, -1]
    return lambda t: np.array([past(s)[0] for s in np.atleast_1d(t)])


@pytest.mark.parametrize("fast", [True, False])
def test_commanded_delayed_loop_matches_the_method_of_steps(fast):
    # x' = a x + b x(t - tau) + u,  u = -k x + c(t) (a law without memory): a ramp and a step commanded
    a, b, k, tau = -0.4, 0.3, 1.5, 0.2
    lin = auv.LinearDelayModel(A0=[[a]], A1=[[b]], B=[[1.0]], tau=tau)
    law = _law([[k]], ["x1"], ["u1"], A=[[a + b]], tau=tau)  # A1 = 0: no memory term
    signal = lambda t: Ramp(0.3, 1.1, 0.8)(t) + Step(2.0, -0.5)(t)  # noqa: E731
    traj = simulate(LinearPlant(lin), law, t_end=4.0, commands={"u1": signal}, linear_fast_path=fast)
    exact = _method_of_steps(lambda t, x, xd: a * x + b * xd - k * x + signal(np.array([t])), tau, 4.0,
                             breaks=(0.3, 1.1, 2.0))
    assert np.max(np.abs(traj.x[0] - exact(traj.t))) < 1e-8
    assert np.max(np.abs(traj.u[0] - (-k * traj.x[0] + signal(traj.t)))) < 1e-12


def test_reference_depth_change_on_a_linear_loop_matches_solve_ivp():
    # heave and depth: w' = -w + u, z' = w; the law regulates x - [0, r(t)], u = -K (x - x_ref)
    A = np.array([[-1.0, 0.0], [1.0, 0.0]])
    lin = auv.LinearDelayModel(A0=A, A1=np.zeros((2, 2)), B=[[1.0], [0.0]], tau=0.0,
                               state_names=("w", "z_d"), input_names=("delta_s",))
    K = np.array([[1.2, 0.8]])
    law = _law(K, ["w", "z_d"], ["delta_s"], A=A)
    ramp = Ramp(1.0, 4.0, 2.0)
    traj = simulate(LinearPlant(lin), law, t_end=20.0, reference={"z_d": ramp})
    sol = solve_ivp(lambda t, x: A @ x + np.array([1.0, 0.0]) * float((-K @ (x - [0.0, ramp(t)]))[0]), (0.0, 20.0),
                    np.zeros(2), t_eval=traj.t, rtol=1e-12, atol=1e-14, method="DOP853")
    assert np.max(np.abs(traj.x - sol.y)) < 1e-8
    assert traj.x[1, -1] == pytest.approx(2.0, abs=1e-3)  # the new depth
    # a reference on a state the law's dynamics depend on is no operating point
    with pytest.raises(SimulationSetupError, match="only the position and heading"):
        simulate(LinearPlant(lin), law, t_end=1.0, reference={"w": ramp})


def test_commands_reuse_the_built_step():
    lin = auv.LinearDelayModel(A0=[[-0.4]], A1=[[0.3]], B=[[1.0]], tau=0.2)
    law = _law([[1.5]], ["x1"], ["u1"], A=[[-0.1]], tau=0.2)
    first = simulate(LinearPlant(lin), law, t_end=2.0, commands={"u1": Step(0.5, 1.0)}, linear_fast_path=False,
                     jit=False)
    again = simulate(LinearPlant(lin), law, t_end=3.0, commands={"u1": lambda t: 0.2 * np.sin(t)},
                     linear_fast_path=False, jit=False)
    assert first.counters["h"] == again.counters["h"]
    assert again.counters["builds"] == 0  # new signal values, the same step


# --------------------------------------------------------------------------
# bad commands: a specific error that names the fix
@pytest.fixture(scope="module")
def small():
    lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1, input_names=("delta_s",))
    return LinearPlant(lin)


def test_bad_commands_name_the_fix(small):
    with pytest.raises(NameSelectionError, match="Did you mean 'delta_s'"):
        simulate(small, None, t_end=1.0, commands={"delta_S": Step(0.0, 1.0)})
    with pytest.raises(ArgumentValueError, match="finite"):
        simulate(small, None, t_end=1.0, commands={"delta_s": lambda t: np.where(t > 0.5, np.nan, 0.0)})
    with pytest.raises(SimulationSetupError, match=r"cover t = \[0, 0.5\] s, the run needs \[0, 1\] s"):
        simulate(small, None, t_end=1.0, commands={"delta_s": Sampled([0.0, 0.5], [0.0, 1.0])})
    with pytest.raises(ShapeError, match="vectorised"):
        simulate(small, None, t_end=1.0, commands={"delta_s": lambda t: 1.0})
    with pytest.raises(ArgumentValueError, match="vectorised"):
        simulate(small, None, t_end=1.0, commands={"delta_s": lambda t: float(t)})
    with pytest.raises(ArgumentTypeError, match="Step, Ramp, Sampled or a callable"):
        simulate(small, None, t_end=1.0, commands={"delta_s": 0.1})
    with pytest.raises(ArgumentTypeError, match="mapping"):
        simulate(small, None, t_end=1.0, commands=[Step(0.0, 1.0)])
    with pytest.raises(SimulationSetupError, match="no law"):
        simulate(small, None, t_end=1.0, reference={"z_d": Step(0.0, 1.0)})
    # a Sampled signal that covers the run is fine (and interpolated)
    traj = simulate(small, None, t_end=1.0, commands={"delta_s": Sampled([0.0, 1.0], [0.0, 1.0])})
    assert np.allclose(traj.u[0], traj.t)


# --------------------------------------------------------------------------
# NPS AUV II: the demo's heave-pitch law
@pytest.fixture(scope="module")
def case():
    from auv_symbolic.app.case import CaseConfig, build_case

    return build_case(CaseConfig(t_end=10.0))


@pytest.mark.parametrize("which", ["linear", "nonlinear"])
def test_zero_commands_reproduce_the_run_without_bit_for_bit(case, which):
    plant = case.linear_plant() if which == "linear" else case.nonlinear_plant()
    w0 = case.waves.w0
    plain = simulate(plant, case.law, case.waves, w0=w0, t_end=4.0)
    zero = simulate(plant, case.law, case.waves, w0=w0, t_end=4.0,
                    commands={"delta_s": Step(1.0, 0.0), "delta_r": lambda t: 0.0 * t},
                    reference={"z_d": Ramp(0.0, 1.0, 0.0)})
    for name in ("t", "x", "u", "w", "x_tilde"):
        assert np.array_equal(getattr(plain, name), getattr(zero, name)), name
    assert plain.error_estimate == zero.error_estimate


def test_open_loop_commands_hold_inputs_at_trim_plus_command(case):
    op = case.op
    signal = lambda t: 0.01 * np.sin(t) * (t > 1.0)  # noqa: E731
    traj = simulate(NonlinearPlant(case.model, op), None, t_end=3.0,
                    commands={"delta_s": Step(1.0, np.radians(3.0)), "delta_r": signal})
    k, r = traj.input_names.index("delta_s"), traj.input_names.index("delta_r")
    assert np.array_equal(traj.u[k] - op.u[k], np.where(traj.t > 1.0, np.radians(3.0), 0.0))
    assert np.max(np.abs(traj.u[r] - op.u[r] - signal(traj.t))) < 1e-15
    assert np.max(np.abs(traj.x_dev[:, traj.t <= 1.0])) < 1e-12  # at trim until the step
    assert traj.x_dev[traj.state_names.index("q"), -1] != 0.0


def _step_differences(case, degrees, t_end=10.0):
    """max over the heave-pitch states of |nonlinear - linear| / (linear amplitude per degree)."""
    law, m = case.law, case.law.exosystem.n_states
    out = []
    for deg in degrees:
        cmd = {"delta_s": Step(1.0, np.radians(deg))}
        lin = simulate(case.linear_plant(), law, None, w0=np.zeros(m), t_end=t_end, commands=cmd)
        nl = simulate(case.nonlinear_plant(), law, None, w0=np.zeros(m), t_end=t_end, commands=cmd)
        cmp = auv.compare(lin, nl, states=HEAVE_PITCH, inputs=[])
        out.append(max(s.max_abs / s.amplitude * deg for s in cmp.signals))
    return np.array(out)


def test_stern_plane_step_difference_is_second_order_in_the_step(case):
    degrees = (0.5, 1.0, 2.0, 5.0)
    diff = _step_differences(case, degrees)
    assert abs(loglog_slope(degrees[:2], diff[:2]) - 2.0) < 0.1   # the small-step limit: second order
    assert 1.7 < loglog_slope(degrees[2:], diff[2:]) < 2.6        # 2-5 deg: second order, a cubic part growing
    assert diff[0] < 1e-4                                          # and small: 0.5 deg, relative 1e-4


def test_five_metre_depth_change_reaches_the_new_depth_on_the_nonlinear_plant(case):
    # 5 m deeper over a 10 s ramp at 1.5 m/s, the law on the nonlinear delayed plant, fins saturating at 20 deg
    law = case.law
    traj = simulate(case.nonlinear_plant(), law, None, w0=np.zeros(law.exosystem.n_states), t_end=60.0,
                    reference={"z_d": Ramp(1.0, 11.0, 5.0)})
    z = traj.x_dev[traj.state_names.index("z_d")]
    assert np.max(np.abs(z[traj.t >= 40.0] - 5.0)) < 0.01   # within 1 cm from t = 40 s on
    assert np.max(z) < 5.0 + 0.01                            # no overshoot beyond 1 cm
    assert traj.state("z_d")[-1] == pytest.approx(case.op.x[2] + 5.0, abs=0.01)


def test_heading_change_with_a_lateral_law_reaches_the_new_heading():
    # a yaw law on [v, r, psi] through the rudder; reference psi: 20 deg over 5 s, nonlinear plant saturating
    model = auv.build_model("nps_auv2", delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    lin = auv.linearise(model, op)
    sub = lin.select(states=["v", "r", "psi"], inputs=["delta_r"], disturbances=["Y_ext", "N_ext"])
    law = auv.design_law(auv.delay_free(sub), Q=np.diag([1.0, 10.0, 10.0]), R=[[10.0]])
    turn = {"psi": Ramp(1.0, 6.0, np.radians(20.0))}
    nl = simulate(NonlinearPlant(model, op, saturation=True), law, None, t_end=40.0, reference=turn)
    j = nl.state_names.index("psi")
    assert np.degrees(nl.x_dev[j, -1]) == pytest.approx(20.0, abs=0.1)
    lt = simulate(LinearPlant(lin), law, None, t_end=40.0, reference=turn)
    assert np.degrees(abs(lt.x_dev[j, -1] - nl.x_dev[j, -1])) < 0.05
