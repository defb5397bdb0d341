"""Trim: the reference figures of NPS AUV II and REMUS 100, the three
conditions, python-control's find_operating_point as a peer, and every way a
condition can fail (each with a TrimError that names the limit)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.errors import AuvSymbolicError, ShapeError, TrimError
from auv_symbolic.trim import Dive, SteadyTurn, StraightLevel, reference_trajectory, trim

from tests.toy_models import toy_model

FINS_NPS = ("delta_r", "delta_s", "delta_bp", "delta_bs")


@pytest.fixture(scope="module")
def nps():
    return auv.build_model("nps_auv2")


@pytest.fixture(scope="module")
def remus():
    return auv.build_model("remus100")


def _get(op, name):
    names = op.state_names + op.input_names
    values = np.concatenate([op.x, op.u])
    return float(values[names.index(name)])


# -- reference figures --------------------------------------------------------
def test_nps_straight_level_1p5_shaft_speed_and_zero_fins(nps):
    op = trim(nps, StraightLevel(speed=1.5))
    # reference section 1.6: eta = 1 -> n = u / 0.012 rad/s = 795.775 u rpm
    expected = 1.5 / 0.012 * 60.0 / (2.0 * math.pi)
    assert _get(op, "n_rpm") == pytest.approx(expected, rel=1e-9)
    assert _get(op, "n_rpm") == pytest.approx(1193.66, abs=5e-3)
    for fin in FINS_NPS:
        assert abs(_get(op, fin)) <= 1e-9
    assert op.residual <= 1e-10
    assert _get(op, "u") == pytest.approx(1.5, abs=1e-12)
    for name in ("v", "w", "p", "q", "r", "phi", "theta", "psi", "z_d"):
        assert abs(_get(op, name)) <= 1e-9
    assert op.growing_states == ("x_n", "y_e")
    assert op.xdot[op.state_names.index("x_n")] == pytest.approx(1.5, abs=1e-12)
    assert np.all(op.xdot[2:] == 0.0)
    assert op.model_id == nps.model_id
    # the trim residual is the model's own right-hand side
    xdot = nps.xdot(op.x, op.u, op.w)
    assert np.max(np.abs(xdot[2:])) <= 1e-10


def test_python_control_find_operating_point_agrees(nps):
    control = pytest.importorskip("control")
    op = trim(nps, StraightLevel(speed=1.5))
    p = nps.n_inputs
    # output y = u (surge speed), so the speed is a constraint python-control understands
    sys = control.nlsys(lambda t, x, u, params: nps.xdot(x, u), lambda t, x, u, params: x[6:7],
                        states=12, inputs=p, outputs=1, name="nps")
    x0 = np.zeros(12)
    x0[6] = 1.4
    u0 = np.zeros(p)
    u0[-1] = 1000.0
    # free: u, w, theta, n_rpm; constraints: u_dot = w_dot = q_dot = 0 and y = u = 1.5 (square)
    ix = [k for k in range(12) if k not in (4, 6, 8)]
    xeq, ueq = control.find_operating_point(sys, x0, u0, y0=[1.5], ix=ix, iu=list(range(p - 1)), iy=[0],
                                            idx=[6, 8, 10], dx0=np.zeros(12))
    assert ueq[-1] == pytest.approx(op.u[-1], rel=1e-7)
    assert abs(xeq[4]) < 1e-7 and abs(xeq[8]) < 1e-7


def test_remus_straight_level_matches_reference(remus):
    op = trim(remus, StraightLevel(speed=1.5))
    # reference section 3.3 (PVS): n giving u_dot = 0 at u = 1.5 m/s is 896.243 rpm
    assert _get(op, "n_rpm") == pytest.approx(896.243, abs=2e-3)
    assert op.residual <= 1e-10
    assert op.info["solver"].startswith("rootfinder")  # 3 inputs: a square problem
    # the propeller roll torque K_prop/10 is balanced by a small roll angle
    assert 0.0 < abs(_get(op, "phi")) < 0.05


def test_trim_is_deterministic(nps):
    a = trim(nps, SteadyTurn(speed=1.5, yaw_rate=0.04))
    b = trim(nps, SteadyTurn(speed=1.5, yaw_rate=0.04))
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)


# -- conditions ---------------------------------------------------------------
@pytest.mark.parametrize("name", ["nps_auv2", "remus100"])
def test_steady_turn(name, nps, remus):
    model = nps if name == "nps_auv2" else remus
    rate = 0.04
    op = trim(model, SteadyTurn(speed=1.5, yaw_rate=rate, depth=5.0))
    assert op.residual <= 1e-10
    assert op.growing_states == ("x_n", "y_e", "psi")
    ipsi = op.state_names.index("psi")
    assert op.xdot[ipsi] == rate
    xdot = model.xdot(op.x, op.u, op.w)
    assert xdot[ipsi] == pytest.approx(rate, abs=1e-12)
    assert _get(op, "z_d") == 5.0
    # roll and sideslip are solved for, not imposed
    assert abs(_get(op, "phi")) > 1e-4 and abs(_get(op, "v")) > 1e-4
    speed = np.linalg.norm(op.x[6:9])
    assert speed == pytest.approx(1.5, abs=1e-12)
    # the body rates are the heading rate seen in BODY axes
    phi, theta = _get(op, "phi"), _get(op, "theta")
    assert _get(op, "r") == pytest.approx(math.cos(phi) * math.cos(theta) * rate, abs=1e-10)
    assert op.info["turn_radius"] == pytest.approx(np.hypot(*op.xdot[:2]) / rate)


def test_turn_reference_trajectory_is_the_circle(remus):
    op = trim(remus, SteadyTurn(speed=1.5, yaw_rate=0.05))
    t = np.linspace(0.0, 60.0, 7)
    ref = reference_trajectory(op, t)
    # along the circle the model's position rates equal the trajectory's derivative
    h = 1e-4
    for k, tk in enumerate(t):
        x_star = ref[:, k]
        rate_model = remus.xdot(x_star, op.u, op.w)[:2]
        rate_traj = (reference_trajectory(op, tk + h) - reference_trajectory(op, tk - h))[:2] / (2 * h)
        assert np.allclose(rate_model, rate_traj, rtol=0, atol=1e-8)
        # every other state follows op.reference_state exactly
        assert np.allclose(x_star[2:], op.reference_state(tk)[2:], rtol=0, atol=1e-12)
    # the circle has the radius the operating point reports, about a fixed centre
    radius = op.info["turn_radius"]
    ix = op.state_names.index
    heading = op.x[ix("psi")] + 0.05 * t
    vx, vy = op.xdot[0], op.xdot[1]
    course0 = np.arctan2(vy, vx)
    centre = op.x[:2] + radius * np.array([-np.sin(course0), np.cos(course0)])
    assert np.allclose(np.hypot(ref[0] - centre[0], ref[1] - centre[1]), radius, rtol=1e-12)
    assert np.allclose(np.diff(heading), 0.05 * np.diff(t))


@pytest.mark.parametrize("name", ["nps_auv2", "remus100"])
def test_dive(name, nps, remus):
    model = nps if name == "nps_auv2" else remus
    op = trim(model, Dive(speed=1.5, pitch=-0.2))
    assert op.residual <= 1e-10
    assert _get(op, "theta") == -0.2
    iz = op.state_names.index("z_d")
    assert op.growing_states == ("x_n", "y_e", "z_d")
    assert op.xdot[iz] > 0.2  # nose down: going deeper
    assert np.linalg.norm(op.x[6:9]) == pytest.approx(1.5, abs=1e-12)
    assert op.info["flight_path_angle"] < 0.0


def test_straight_level_in_a_current_uses_speed_through_water(remus):
    w = {"current_n": 0.3, "current_e": -0.2}
    op = trim(remus, StraightLevel(speed=1.2, heading=0.3), w=w)
    assert op.residual <= 1e-10
    phi, theta, psi = op.x[3:6]
    from auv_symbolic.trim_equations import rotate_ned_to_body
    import casadi as ca
    nu_c = np.asarray(ca.DM(rotate_ned_to_body(phi, theta, psi, ca.DM([0.3, -0.2, 0.0])))).ravel()
    assert np.linalg.norm(op.x[6:9] - nu_c) == pytest.approx(1.2, abs=1e-12)


def test_delayed_kinematics_turn_uses_the_lagged_heading():
    model = toy_model(tau=0.5, delayed=("kinematics", "restoring"))
    op = trim(model, SteadyTurn(speed=1.2, yaw_rate=0.1))
    assert op.residual <= 1e-10
    x_tau = np.asarray(op.info["x_tau"])
    ipsi = op.state_names.index("psi")
    assert x_tau[ipsi] == pytest.approx(op.x[ipsi] - 0.5 * 0.1, abs=1e-15)
    assert np.array_equal(x_tau[2:5], op.x[2:5]) and np.array_equal(x_tau[6:], op.x[6:])


def test_toy_bow_planes_use_ipopt_square_toy_uses_rootfinder():
    assert trim(toy_model(), StraightLevel(1.0)).info["solver"].startswith("rootfinder")
    op = trim(toy_model(bow_planes=True), Dive(1.0, pitch=-0.1))
    assert op.info["solver"].startswith("ipopt") and op.residual <= 1e-10


# -- bad input: TrimError naming the condition, the residual and the limit -----
@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_speed(speed):
    with pytest.raises(TrimError, match="speed"):
        StraightLevel(speed=speed)


@pytest.mark.parametrize("speed", ["fast", "1.5", None, True])
def test_speed_that_is_no_number_is_a_type_error(speed):
    with pytest.raises(auv.ArgumentTypeError, match="speed"):
        StraightLevel(speed=speed)


def test_zero_yaw_rate_and_steep_pitch_rejected():
    with pytest.raises(TrimError, match="yaw_rate"):
        SteadyTurn(speed=1.0, yaw_rate=0.0)
    with pytest.raises(TrimError, match="pitch"):
        Dive(speed=1.0, pitch=1.5)


def test_nps_speed_out_of_reach_names_limit(nps):
    with pytest.raises(TrimError) as info:
        trim(nps, StraightLevel(speed=2.0))
    msg = str(info.value)
    assert "StraightLevel(speed=2.0" in msg
    assert "residual" in msg
    assert "n_rpm at its upper limit 1500" in msg
    assert "1.88496" in msg  # reference section 1.6: 1.884956 m/s at 1500 rpm, fins at zero


def test_remus_speed_out_of_reach(remus):
    with pytest.raises(TrimError) as info:
        trim(remus, StraightLevel(speed=3.0))
    msg = str(info.value)
    assert "n_rpm" in msg and "1525" in msg
    assert "speed = 2.5536" in msg  # reference section 3.3: 2.553646 m/s at 1525 rpm


def test_turn_rate_beyond_fin_authority(remus):
    with pytest.raises(TrimError) as info:
        trim(remus, SteadyTurn(speed=1.5, yaw_rate=0.5))
    msg = str(info.value)
    assert "SteadyTurn(speed=1.5, yaw_rate=0.5" in msg
    assert "delta_r" in msg and "yaw_rate =" in msg and "residual" in msg


def test_nps_turn_rate_out_of_reach(nps):
    with pytest.raises(TrimError, match=r"yaw_rate = 0\.0"):
        trim(nps, SteadyTurn(speed=1.5, yaw_rate=0.5))


def test_dive_fins_past_limits(remus):
    with pytest.raises(TrimError) as info:
        trim(remus, Dive(speed=1.5, pitch=-1.2))
    msg = str(info.value)
    assert "delta_s" in msg and "limit" in msg and "pitch =" in msg


def test_turn_in_horizontal_current_is_not_a_trim(remus):
    with pytest.raises(TrimError, match="current"):
        trim(remus, SteadyTurn(speed=1.5, yaw_rate=0.05), w={"current_n": 0.2})


def test_bad_condition_and_disturbance(remus):
    with pytest.raises(TrimError):
        trim(remus, {"speed": 1.5})
    with pytest.raises(auv.ArgumentValueError, match="non-finite"):
        trim(remus, StraightLevel(1.5), w=np.full(9, np.nan))
    with pytest.raises(ShapeError):
        trim(remus, StraightLevel(1.5), w=np.zeros(3))
    with pytest.raises(AuvSymbolicError):
        trim(remus, StraightLevel(1.5), w={"current_x": 1.0})
    # these three escaped as raw ValueError / TypeError
    with pytest.raises(auv.ArgumentTypeError, match="trim: w"):
        trim(remus, StraightLevel(1.5), w="abc")
    with pytest.raises(auv.ArgumentTypeError, match="current_n"):
        trim(remus, StraightLevel(1.5), w={"current_n": "x"})
    with pytest.raises(auv.ArgumentTypeError, match="tol"):
        trim(remus, StraightLevel(1.5), tol="a")
    for tol in (float("nan"), -1e-9):  # NaN once ran a needless limit search, then "cannot be trimmed"
        with pytest.raises(auv.ArgumentValueError, match="tol"):
            trim(remus, StraightLevel(1.5), tol=tol)


def test_public_names(remus):
    # ``auv.trim`` is both the function and (after ``import auv_symbolic.trim``)
    # the module; the module is callable so both spellings trim.
    assert auv.StraightLevel is StraightLevel
    assert auv.SteadyTurn is SteadyTurn and auv.Dive is Dive
    a = auv.trim(remus, StraightLevel(1.0))
    assert np.array_equal(a.u, trim(remus, StraightLevel(1.0)).u)


def test_delayed_kinematics_turn_position_rates_use_the_lagged_heading():
    model = toy_model(tau=0.5, delayed=("kinematics", "restoring"))
    op = trim(model, SteadyTurn(speed=1.2, yaw_rate=0.1))
    x_tau = np.asarray(op.info["x_tau"])
    true_rates = model.xdot(op.x, op.u, op.w, x_tau=x_tau)
    assert np.allclose(op.xdot[:2], true_rates[:2], rtol=0, atol=1e-14)
    # the delayed position is the trajectory's position tau seconds earlier
    assert np.allclose(x_tau[:2], op.x[:2] - 0.5 * op.xdot[:2], rtol=0, atol=1e-14)


def test_condition_fields_are_stored_as_floats():
    cond = StraightLevel(speed=np.float32(1.5), depth=2)
    assert type(cond.speed) is float and cond.speed == 1.5 and type(cond.depth) is float
