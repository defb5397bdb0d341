"""NonlinearPlant: the full delayed 6-DOF NPS AUV II model under a heave-pitch law wired by name,
and a small CasADi model against an independent method-of-steps solution."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import auv_symbolic as auv
from auv_symbolic.operating_point import OperatingPoint
from auv_symbolic.simulate import LinearPlant, NonlinearPlant, simulate

HEAVE_PITCH = ["w", "q", "z_d", "theta"]


@pytest.fixture(scope="module")
def nps():
    model = auv.build_model("nps_auv2", delay=auv.StateDelay(tau=0.1, terms=("restoring",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5))
    lin = auv.linearise(model, op)
    sub = lin.select(states=HEAVE_PITCH, inputs=["delta_s"], disturbances=["Z_ext", "M_ext"])
    exo = auv.Exosystem(G=[[0.0, 1.0], [-0.25, 0.0]], H=[[200.0, 0.0], [0.0, 50.0]],
                        disturbance_names=("Z_ext", "M_ext"))
    law = auv.design_law(auv.delay_free(sub), Q=np.diag([1.0, 1.0, 1.0, 10.0]), R=10.0 * np.eye(1), exosystem=exo)
    return SimpleNamespace(model=model, op=op, lin=lin, sub=sub, exo=exo, law=law)


def test_trim_point_is_the_paper_straight_level_run(nps):
    assert nps.op.u[nps.model.input_names.index("n_rpm")] == pytest.approx(1193.66, abs=0.01)
    assert np.allclose(nps.op.u[:4], 0.0, atol=1e-12)


def test_open_loop_at_trim_stays_on_the_trim_trajectory(nps):
    traj = simulate(NonlinearPlant(nps.model, nps.op), None, t_end=20.0, h=0.1)
    assert np.max(np.abs(traj.x_dev)) < 1e-12
    assert traj.state("x_n")[-1] == pytest.approx(1.5 * 20.0, rel=1e-12)  # the growing state
    assert np.allclose(traj.u, nps.op.u[:, None])


def test_heave_pitch_law_by_name_on_the_12_state_model(nps):
    plant = NonlinearPlant(nps.model, nps.op)
    traj = simulate(plant, nps.law, nps.exo, w0=[1.0, 0.0], t_end=60.0, h=0.1)
    assert traj.x.shape == (12, traj.t.size) and traj.x_tilde.shape == (4, traj.t.size)
    # inputs outside the law stay at trim, the law's input moves
    for name in ("delta_r", "delta_bp", "delta_bs", "n_rpm"):
        assert np.all(traj.input(name) == nps.op.u[nps.model.input_names.index(name)])
    assert np.ptp(traj.input("delta_s")) > 1e-4
    # the disturbance enters Z_ext and M_ext only
    d = dict(zip(traj.disturbance_names, traj.d))
    assert np.allclose(d["Z_ext"], 200.0 * traj.w[0]) and np.allclose(d["M_ext"], 50.0 * traj.w[1])
    assert all(np.all(d[k] == 0) for k in d if k not in ("Z_ext", "M_ext"))
    # the linearised loop agrees to first order; the mismatch is second order in the amplitude
    lin_traj = simulate(LinearPlant(nps.sub), nps.law, nps.exo, w0=[1.0, 0.0], t_end=60.0, h=0.1)
    idx = [traj.state_names.index(n) for n in HEAVE_PITCH]
    mism1 = np.max(np.abs(traj.x_dev[idx] - lin_traj.x))
    assert mism1 < 2e-3 * np.max(np.abs(lin_traj.x))
    half = simulate(plant, nps.law, nps.exo, w0=[0.5, 0.0], t_end=60.0, h=0.1)
    mism2 = np.max(np.abs(half.x_dev[idx] - 0.5 * lin_traj.x))
    assert 3.0 < mism1 / mism2 < 5.0


def test_nonlinear_auv_loop_converges(nps):
    # The NPS AUV II right-hand side is only C^1 (cross-flow drag |v| v, sqrt of the speed): the
    # heave velocity crosses zero every half period, so the fixed-step order drops from 5 to ~3.5.
    plant = NonlinearPlant(nps.model, nps.op)
    ref = simulate(plant, nps.law, nps.exo, w0=[20.0, 0.0], t_end=20.0, h=0.1 / 16)
    errs = []
    for N in (1, 2, 4):
        tr = simulate(plant, nps.law, nps.exo, w0=[20.0, 0.0], t_end=20.0, h=0.1 / N)
        errs.append(np.max(np.abs(tr.x_dev[:, ::N] - ref.x_dev[:, ::16])))
    assert errs[0] < 1e-8 and errs[0] / errs[1] > 8 and errs[1] / errs[2] > 8, errs
    assert tr.counters["newton_residual_max"] < 1e-12


def test_saturation_and_actuator_dynamics(nps):
    lim = 0.002
    plant = NonlinearPlant(nps.model, nps.op, saturation={"delta_s": (-lim, lim)})
    traj = simulate(plant, nps.law, nps.exo, w0=[20.0, 0.0], t_end=30.0, h=0.1)
    ds = traj.input("delta_s")
    assert np.max(np.abs(ds)) <= lim + 1e-15 and np.sum(np.abs(np.abs(ds) - lim) < 1e-12) > 10
    free = simulate(NonlinearPlant(nps.model, nps.op), nps.law, nps.exo, w0=[20.0, 0.0], t_end=30.0, h=0.1)
    assert np.max(np.abs(free.input("delta_s"))) > 2 * lim
    T = 0.5
    slow = simulate(NonlinearPlant(nps.model, nps.op, actuator_time_constant={"delta_s": T}), nps.law, nps.exo,
                    w0=[1.0, 0.0], t_end=30.0, h=0.1)
    assert slow.input("delta_s")[0] == nps.op.u[1]  # the actuator starts at trim
    assert not np.allclose(slow.input("delta_s"), free.input("delta_s") / 20.0)


def test_linear_plant_actuator_lag_matches_augmented_closed_form():
    # x' = -x + a, a' = (u_cmd - a)/T, u_cmd = -k x  (no delay): linear ODE with a closed form
    lin = auv.LinearDelayModel(A0=[[-1.0]], B=[[1.0]], tau=0.0)
    k, T = 2.0, 0.3
    law = SimpleNamespace(K=np.array([[k]]), K_w=None, A=np.array([[-1.0]]), A1=np.zeros((1, 1)), tau=0.0,
                          state_names=None, input_names=None, disturbance_names=None, exosystem=None,
                          position_frame="ned")
    traj = simulate(LinearPlant(lin, actuator_time_constant=T), law, t_end=5.0, h=0.01, x0=[1.0])
    from scipy.linalg import expm
    M = np.array([[-1.0, 1.0], [-k / T, -1.0 / T]])
    exact = np.array([expm(M * t) @ [1.0, 0.0] for t in traj.t]).T
    assert np.max(np.abs(traj.x[0] - exact[0])) < 1e-10
    assert np.max(np.abs(traj.u[0] - exact[1])) < 1e-10


def _pendulum(tau):
    x, xt = ca.SX.sym("x", 2), ca.SX.sym("x_tau", 2)
    u, w = ca.SX.sym("u", 1), ca.SX.sym("w", 1)
    xdot = ca.vertcat(x[1], -ca.sin(xt[0]) - 0.3 * x[1] + u + w)
    f = ca.Function("f", [x, xt, u, w], [xdot], ["x", "x_tau", "u", "w"], ["xdot"])
    return SimpleNamespace(f=f, tau=tau, state_names=("theta", "omega"), input_names=("u",),
                           disturbance_names=("w",), model_id="pendulum")


def _pendulum_run(N, stages=3):
    tau = 0.5
    model = _pendulum(tau)
    op = OperatingPoint(x=[0.0, 0.0], u=[0.0], w=[0.0], xdot=[0.0, 0.0], model_id="pendulum",
                        state_names=model.state_names, input_names=("u",), disturbance_names=("w",))
    hist = lambda t: np.vstack([np.cos(t), -np.sin(t)])  # noqa: E731
    return simulate(NonlinearPlant(model, op), None, t_end=5.0, h=tau / N, history=hist, stages=stages)


@pytest.mark.parametrize("s", [1, 2, 3])
def test_measured_order_smooth_nonlinear_model(s):
    ref = _pendulum_run(128)
    errs = []
    for N in (2, 4, 8, 16):
        tr = _pendulum_run(N, s)
        errs.append(np.max(np.abs(tr.x - ref.x[:, ::128 // N])))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios >= 0.875 * 2 ** (2 * s - 1)), (errs, ratios)


def test_small_casadi_model_against_method_of_steps():
    tau = 0.5
    model = _pendulum(tau)
    op = OperatingPoint(x=[0.0, 0.0], u=[0.0], w=[0.0], xdot=[0.0, 0.0], model_id="pendulum",
                        state_names=model.state_names, input_names=("u",), disturbance_names=("w",))
    hist = lambda t: np.vstack([np.cos(t), -np.sin(t)])  # noqa: E731
    traj = simulate(NonlinearPlant(model, op), None, t_end=5.0, h=tau / 50, history=hist)
    pieces = []

    def past(t):
        if t <= 0:
            return hist(np.array([t]))[:, 0]
        return pieces[min(int(t / tau), len(pieces) - 1)](t)

    y = np.array([1.0, 0.0])
    for j in range(10):
        sol = solve_ivp(lambda t, x: [x[1], -np.sin(past(t - tau)[0]) - 0.3 * x[1]], (j * tau, (j + 1) * tau), y,
                        method="DOP853", rtol=1e-13, atol=1e-15, dense_output=True)
        pieces.append(sol.sol)
        y = sol.y[:, -1]
    ref = np.array([past(t) for t in traj.t]).T
    assert np.max(np.abs(traj.x - ref)) < 1e-10


def test_continuing_a_nonlinear_run_from_its_trajectory(nps):
    plant = NonlinearPlant(nps.model, nps.op)
    whole = simulate(plant, nps.law, nps.exo, w0=[5.0, 0.0], t_end=20.0, h=0.05)
    first = simulate(plant, nps.law, nps.exo, w0=[5.0, 0.0], t_end=10.0, h=0.05)
    second = simulate(plant, nps.law, nps.exo, w0=first.w[:, -1], t_end=10.0, h=0.05, history=first)
    k = first.t.size - 1
    # deviation coordinates continue; positions restart at the operating point
    assert np.max(np.abs(second.x_dev - whole.x_dev[:, k:])) < 1e-12
    assert second.state("x_n")[0] == pytest.approx(first.x_dev[0, -1], abs=1e-15)


@pytest.mark.parametrize("newton", ["simplified", "frozen"])
def test_newton_variants_agree_with_exact_newton(nps, newton):
    plant = NonlinearPlant(nps.model, nps.op)
    exact = simulate(plant, nps.law, nps.exo, w0=[20.0, 0.0], t_end=30.0, h=0.1)
    other = simulate(plant, nps.law, nps.exo, w0=[20.0, 0.0], t_end=30.0, h=0.1, newton=newton)
    assert other.counters["newton"] == newton and other.counters["newton_residual_max"] < 1e-11
    assert np.max(np.abs(other.x_dev - exact.x_dev)) < 1e-10


def test_steady_turn_stays_on_the_circle(nps):
    from auv_symbolic.trim import reference_trajectory

    op = auv.trim(nps.model, auv.SteadyTurn(speed=1.5, yaw_rate=0.05))
    plant = NonlinearPlant(nps.model, op)
    t = np.linspace(0.0, 60.0, 13)
    assert np.allclose(plant.reference(t), reference_trajectory(op, t), atol=1e-12, rtol=0)
    traj = simulate(plant, None, t_end=60.0, h=0.1)
    assert np.max(np.abs(traj.x_dev)) < 1e-12  # positions included: the reference is the circle
    assert traj.state("psi")[-1] == pytest.approx(op.x[5] + 0.05 * 60.0, abs=1e-12)


def test_default_history_is_the_trim_trajectory_in_a_turn():
    """With no history given, the past is the trim trajectory itself: a delayed-kinematics
    model in a steady turn stays exactly on its circle (no drift from a constant past)."""
    import auv_symbolic as auv

    model = auv.build_model("remus100", delay=auv.StateDelay(0.2, ("kinematics",)))
    op = auv.trim(model, auv.SteadyTurn(speed=1.5, yaw_rate=0.05, depth=5.0))
    traj = auv.simulate(auv.NonlinearPlant(model, op), None, None, t_end=5.0, h=0.02)
    assert np.max(np.abs(traj.x_dev)) < 1e-9


def test_path_frame_law_on_positions_is_rejected_by_the_nonlinear_plant():
    """x_n, y_e deviations in the turning path frame are not the nonlinear plant's NED ones."""
    import auv_symbolic as auv
    from auv_symbolic.simulate import SimulationSetupError

    model = auv.build_model("remus100")
    op = auv.trim(model, auv.SteadyTurn(speed=1.5, yaw_rate=0.05, depth=5.0))
    states = ["y_e", "psi", "v", "r"]
    for frame, fails in (("path", True), ("ned", False)):
        lin = auv.linearise(model, op, position_frame=frame).select(states=states, inputs=["delta_r"],
                                                                    disturbances=[])
        law = auv.design_law(auv.delay_free(lin), Q=np.eye(4), R=[[1.0]])
        if fails:
            with pytest.raises(SimulationSetupError, match="position_frame='path'"):
                auv.simulate(auv.NonlinearPlant(model, op), law, None, t_end=0.2, h=0.02)
        else:
            auv.simulate(auv.NonlinearPlant(model, op), law, None, t_end=0.2, h=0.02)
