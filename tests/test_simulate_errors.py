"""Bad input raises a specific error; a diverging run raises SimulationError with the run so far."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.errors import NameSelectionError, ShapeError, SimulationError
from auv_symbolic.examples import liu2022
from auv_symbolic.operating_point import OperatingPoint
from auv_symbolic.simulate import LinearPlant, NonlinearPlant, SimulationSetupError, simulate


@pytest.fixture(scope="module")
def law():
    return liu2022.design()


@pytest.fixture()
def plant():
    return LinearPlant(liu2022.model())


def test_tau_not_a_multiple_of_h(plant, law):
    with pytest.raises(SimulationSetupError, match=r"tau = 0.1 s is not a multiple of the step h = 0.03 s.*h = tau/N"):
        simulate(plant, law, t_end=1.0, h=0.03)


@pytest.mark.filterwarnings("ignore::auv_symbolic.simulate.LawDelayMismatchWarning")  # on purpose
def test_law_tau_not_a_multiple_of_h(law):
    lin = liu2022.model(tau=0.0)
    with pytest.raises(SimulationSetupError, match="law delay tau = 0.1 s"):
        simulate(LinearPlant(lin), law, t_end=1.0, h=0.03)


@pytest.mark.parametrize("t_end", [0.0, -1.0, float("nan"), float("inf")])
def test_t_end_not_positive(plant, law, t_end):
    with pytest.raises(SimulationSetupError, match="t_end must be finite and > 0"):
        simulate(plant, law, t_end=t_end)


@pytest.mark.parametrize("option, value", [
    ("max_step", 0.0), ("max_step", -0.01), ("max_step", float("nan")), ("newton_tol", 0.0),
    ("max_step_reductions", -1), ("newton_iterations", 0)])
def test_bad_numeric_options_are_setup_errors(option, value):
    # max_step = 0 was a ZeroDivisionError; a negative one on an undelayed plant ran with h < 0
    undelayed = LinearPlant(auv.LinearDelayModel(A0=[[-1.0]], B=[[1.0]]))
    with pytest.raises(SimulationSetupError, match=option):
        simulate(undelayed, None, t_end=1.0, **{option: value})
    with pytest.raises(SimulationSetupError, match=option):
        simulate(LinearPlant(liu2022.model()), None, t_end=1.0, **{option: value})


@pytest.mark.parametrize("option, value", [
    ("max_step", "x"), ("newton_tol", "x"), ("max_step_reductions", None), ("newton_iterations", 2.5)])
def test_options_of_the_wrong_type_are_type_errors(option, value):
    undelayed = LinearPlant(auv.LinearDelayModel(A0=[[-1.0]], B=[[1.0]]))
    with pytest.raises(auv.ArgumentTypeError, match=option):
        simulate(undelayed, None, t_end=1.0, **{option: value})


def test_setup_errors_are_simulation_errors_and_value_errors():
    assert issubclass(SimulationSetupError, SimulationError) and issubclass(SimulationSetupError, ValueError)


@pytest.mark.parametrize("history", [np.zeros(3), np.zeros((2, 2)), lambda t: np.zeros((3, t.size))])
def test_history_of_the_wrong_shape(plant, law, history):
    with pytest.raises(ShapeError, match="history"):
        simulate(plant, law, t_end=1.0, history=history)


@pytest.mark.parametrize("history", [np.array([0.0, np.nan]),
                                     lambda t: np.where(t < -0.05, np.nan, 0.0)[None, :].repeat(2, 0)])
def test_nan_in_the_history(plant, law, history):
    with pytest.raises(auv.ArgumentValueError, match="non-finite") as info:
        simulate(plant, law, t_end=1.0, history=history)
    assert not isinstance(info.value, ShapeError)  # a NaN is no shape problem


def test_w0_of_the_wrong_shape(plant, law):
    with pytest.raises(ShapeError, match="w0"):
        simulate(plant, law, w0=[1.0, 2.0, 3.0], t_end=1.0)


def test_law_state_name_not_in_plant(law):
    lin = liu2022.model().with_matrices() if hasattr(liu2022.model(), "with_matrices") else liu2022.model()
    renamed = auv.LinearDelayModel(A0=lin.A0, A1=lin.A1, B=lin.B, D=lin.D, C=lin.C, tau=lin.tau,
                                   state_names=("a", "b"), input_names=lin.input_names,
                                   disturbance_names=lin.disturbance_names)
    with pytest.raises(NameSelectionError, match="law state not in the plant: unknown state name 'x1'"):
        simulate(LinearPlant(renamed), law, t_end=1.0)


def test_law_input_name_not_in_plant(law):
    lin = liu2022.model()
    renamed = auv.LinearDelayModel(A0=lin.A0, A1=lin.A1, B=lin.B, D=lin.D, C=lin.C, tau=lin.tau,
                                   state_names=lin.state_names, input_names=("delta_s",),
                                   disturbance_names=lin.disturbance_names)
    with pytest.raises(NameSelectionError, match="law input not in the plant"):
        simulate(LinearPlant(renamed), law, t_end=1.0)


def test_exosystem_channel_not_in_plant(law):
    exo = auv.Exosystem(G=liu2022.G, disturbance_names=("Z_ext", "M_ext"))
    with pytest.raises(NameSelectionError, match="exosystem channel not in the plant"):
        simulate(LinearPlant(liu2022.model()), law, exo, t_end=1.0)


def test_bad_stages(plant, law):
    with pytest.raises(SimulationError, match="stages"):
        simulate(plant, law, t_end=1.0, stages=0)


def test_diverging_linear_run_raises_with_the_trajectory_so_far():
    lin = auv.LinearDelayModel(A0=[[60.0]], A1=[[1.0]], B=np.zeros((1, 0)), tau=0.1)
    with pytest.raises(SimulationError, match="non-finite state") as info:
        simulate(LinearPlant(lin), None, t_end=20.0, history=[1.0], h=0.05)
    err = info.value
    assert 10.0 < err.t < 13.0            # e^(60 t) overflows near t = 11.8 s
    assert err.trajectory is not None and not err.trajectory.success
    assert err.trajectory.t[-1] <= err.t and np.all(np.isfinite(err.trajectory.x))
    assert err.x.shape == (1,) and np.isfinite(err.x).all()


def _blowup_model():
    """x' = x^2 (+ 0 x_tau): finite-time blow-up at t = 1/x0."""
    x, xt, u, w = ca.SX.sym("x", 1), ca.SX.sym("x_tau", 1), ca.SX.sym("u", 1), ca.SX.sym("w", 1)
    f = ca.Function("f", [x, xt, u, w], [x ** 2 + 0 * xt + u], ["x", "x_tau", "u", "w"], ["xdot"])
    return SimpleNamespace(f=f, tau=0.1, state_names=("x",), input_names=("u",), disturbance_names=("w",),
                           model_id="")


def test_newton_failure_after_step_reductions_raises():
    model = _blowup_model()
    op = OperatingPoint(x=[0.0], u=[0.0], w=[0.0], xdot=[0.0], state_names=("x",), input_names=("u",),
                        disturbance_names=("w",))
    with pytest.raises(SimulationError, match="simulation failed at t") as info:
        simulate(NonlinearPlant(model, op), None, t_end=2.0, x0=[1.0], history=[1.0], h=0.01)
    err = info.value
    assert err.t <= 1.0 and err.trajectory is not None
    assert err.trajectory.counters["h"] == pytest.approx(0.01 / 4)  # two step reductions
    # the step chosen from the tolerance: every candidate down to h_1 / 2^MAX_REFINEMENTS failed
    from auv_symbolic.simulate.driver import MAX_REFINEMENTS

    with pytest.raises(SimulationError, match="simulation failed at t") as info:
        simulate(NonlinearPlant(model, op), None, t_end=2.0, x0=[1.0], history=[1.0])
    tried = info.value.trajectory.counters["h_tried"]
    assert info.value.t <= 1.0 and tried == pytest.approx([0.1 / 2 ** j for j in range(MAX_REFINEMENTS + 1)])


def test_scalar_only_history_function_is_called_point_by_point(plant, law):
    import math

    vec = simulate(plant, law, t_end=0.5, history=lambda t: np.vstack([np.sin(t), np.cos(t)]))
    pointwise = simulate(plant, law, t_end=0.5, history=lambda t: [math.sin(t), math.cos(t)])
    assert np.array_equal(vec.x, pointwise.x)


def test_history_function_that_raises(plant, law):
    def bad(t):
        raise ValueError("no data before the run")

    with pytest.raises(auv.ArgumentValueError, match="history function failed at t = -0.1 s") as info:
        simulate(plant, law, t_end=0.5, history=bad)
    assert not isinstance(info.value, ShapeError)


def test_casadi_evaluation_failure_becomes_simulation_error_with_the_run_so_far():
    """A nonlinear run driven far outside the envelope (NPS-sized wave forces on the
    31 kg REMUS 100) makes CasADi's compiled run fail inside a linear solve; the
    user gets a SimulationError with the time, the state and the trajectory so far."""
    import auv_symbolic as auv
    from auv_symbolic.errors import SimulationError

    model = auv.build_model("remus100")
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=5.0))
    waves = auv.wave_exosystem(auv.Jonswap(hs=1.0, tp=6.0), n_components=6, seed=7, depth=5.0, speed=1.5)
    with pytest.raises(SimulationError) as info:
        auv.simulate(auv.NonlinearPlant(model, op), None, waves, t_end=40.0, h=0.02)  # chunked run
    err = info.value
    assert err.t is not None and 0.0 < err.t < 40.0
    assert err.trajectory is not None and err.trajectory.t[-1] <= err.t + 1e-12
    assert np.all(np.isfinite(err.trajectory.x))


def test_unnamed_exosystem_must_cover_every_plant_channel():
    """An exosystem without channel names is not silently mapped onto the first channels."""
    import auv_symbolic as auv

    lin = liu2022.model().with_matrices(D=np.hstack([liu2022.D, liu2022.D[:, :1]]), disturbance_names=None)
    with pytest.raises(ShapeError, match="unnamed disturbance channels"):
        simulate(LinearPlant(lin), None, auv.Exosystem(G=liu2022.G), w0=[1.0, 1.0], t_end=0.5)
