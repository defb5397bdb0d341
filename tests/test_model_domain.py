"""The domain of each vehicle form and the checks of ``xdot`` (issue 10, item 2, the model layer).

The bounds are derived from the equations in ``auv_symbolic/dynamics/domain.py``;
here they are checked against the unchecked CasADi right-hand side ``model.f``
(NaN exactly where the derivation says), against the regulariser-free closed
form of the NPS AUV II thrust, and the reproducers of the issue raise
``ModelDomainError`` naming the bound instead of returning NaN.
"""

from __future__ import annotations

import doctest
import importlib
import math
import pickle

import casadi as ca
import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.dynamics import check_domain
from auv_symbolic.errors import ArgumentValueError, ModelDomainError

TRIM_RPM = 1193.662073  # NPS AUV II straight-level shaft speed at 1.5 m/s (models/README.md)
K, C, L, REG = 0.012, 0.008, 5.3, 1e-10  # eta_gain, thrust_coefficient, length, u_regulariser of nps_auv2.toml
ETA_REV = math.sqrt(2.0 / (C * L ** 2))


@pytest.fixture(scope="module")
def nps():
    return auv.build_model("nps_auv2")


@pytest.fixture(scope="module")
def remus():
    return auv.build_model("remus100")


def state(u=0.0, **kw):
    x = np.zeros(12)
    x[6] = u
    names = ("x_n", "y_e", "z_d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
    for k, v in kw.items():
        x[names.index(k)] = v
    return x


def raw_f(model, x, u, w=None):
    """The model's CasADi right-hand side without any check."""
    w = np.zeros(9) if w is None else w
    return np.array(model.f(x, x, u, w)).ravel()


def nps_input(n):
    return np.array([0.0, 0.0, 0.0, 0.0, n])


# -- the NPS AUV II propeller form: where it is NaN, and why ------------------------------
def test_nan_region_of_the_propeller_is_exactly_the_derived_interval(nps):
    """f is NaN for -k n / eta_rev < u < 0 with n > 0 (sqrt(Ct + 1) of Ct < -1), finite elsewhere."""
    edge = K * TRIM_RPM * 2 * math.pi / 60 / ETA_REV           # 0.5028 m/s
    assert edge == pytest.approx(0.5028, abs=1e-4)
    for u in np.r_[np.linspace(-1.0, -1e-3, 400), -1e-6, -1e-9]:
        is_nan = not np.all(np.isfinite(raw_f(nps, state(u), nps_input(TRIM_RPM))))
        if -edge + 1e-6 < u < -REG:
            assert is_nan, u
        elif u < -edge - 1e-6:
            assert not is_nan, u
        with pytest.raises(ModelDomainError, match="surge speed u"):
            nps.xdot(state(u), nps_input(TRIM_RPM))


def test_issue_reproducer_zero_acceleration_at_rest_with_the_propeller_turning(nps):
    """At u = 0 the thrust r2 u_r^2 C_d0 eta|eta| is 0 * finite: u_dot = 0 exactly; xdot refuses it."""
    assert raw_f(nps, state(0.0), nps_input(TRIM_RPM))[6] == 0.0
    with pytest.raises(ModelDomainError) as exc_info:
        nps.xdot(state(0.0), nps_input(TRIM_RPM))
    message = str(exc_info.value)
    assert "surge speed u = 0 m/s left the domain of the nps_auv2 model (u >= 0.0001 m/s" in message
    assert "Fix:" in message


@pytest.mark.parametrize("u,rel", [(1e-4, 2.1e-6), (1e-3, 2.1e-7), (0.5, 1e-9), (1.0, 1e-9)])
def test_inside_the_domain_the_thrust_is_the_regulariser_free_limit(nps, u, rel):
    """u_dot = (M^-1)_uu r2 C_d0 (k^2 n^2 - u^2) at v = w = p = q = r = 0, fins 0 (closed form, no eps rows)."""
    n = TRIM_RPM * 2 * math.pi / 60
    r2 = 1000.0 / 2 * L ** 2
    gain = np.linalg.inv(nps.mass_matrix())[0, 0] * r2 * 0.00385
    expected = gain * (K ** 2 * n ** 2 - u ** 2)
    got = nps.xdot(state(u), nps_input(TRIM_RPM))[6]
    assert abs(got - expected) <= rel * gain * K ** 2 * n ** 2  # relative to the bollard thrust


def test_the_form_holds_at_any_surge_with_the_shaft_stopped(nps):
    for u in (0.0, -0.3, -1.5, 1e-12):
        assert np.all(np.isfinite(nps.xdot(state(u, theta=0.1), np.zeros(5))))


def test_reverse_shaft_bound_is_where_sqrt_ct_plus_1_turns_nan(nps):
    limit = -ETA_REV * (1.5 + REG) / K * 60 / (2 * math.pi)          # -3561 rpm at 1.5 m/s
    assert limit == pytest.approx(-3561.03, abs=0.01)
    assert np.all(np.isfinite(raw_f(nps, state(1.5), nps_input(limit + 1.0))))
    assert not np.all(np.isfinite(raw_f(nps, state(1.5), nps_input(limit - 1.0))))
    nps.xdot(state(1.5), nps_input(limit + 1.0))
    with pytest.raises(ModelDomainError, match=r"shaft speed n_rpm = -3562 rpm .* \(n_rpm >= -3561 rpm"):
        nps.xdot(state(1.5), nps_input(limit - 1.0))


# -- every model ------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["nps_auv2", "remus100"])
def test_pitch_of_90_degrees_is_outside(name, nps, remus):
    model = nps if name == "nps_auv2" else remus
    u = np.r_[np.zeros(model.n_inputs - 1), 1000.0]
    model.xdot(state(1.5, theta=1.5), u)
    with pytest.raises(ModelDomainError, match=r"pitch angle \|theta\| = 1.6 rad \(91.67 deg\)"):
        model.xdot(state(1.5, theta=1.6), u)


@pytest.mark.parametrize("name,x,u", [
    ("nps_auv2", state(1.5), nps_input(1e200)),                   # issue: n_rpm = 1e200
    ("remus100", state(1.5), [0.0, 0.0, 1e200]),
    ("remus100", np.r_[np.zeros(6), np.full(6, 1e308)], [0.0, 0.0, 1000.0]),   # issue: states of 1e308
    ("nps_auv2", np.r_[np.zeros(6), np.full(6, 1e308)], nps_input(1000.0)),
    ("remus100", np.full(12, 1e308), [0.0, 0.0, 1000.0]),
])
def test_non_finite_right_hand_side_is_an_error(name, x, u, nps, remus):
    model = nps if name == "nps_auv2" else remus
    assert not np.all(np.isfinite(raw_f(model, np.asarray(x, float), np.asarray(u, float))))
    with pytest.raises(ModelDomainError) as exc_info:
        model.xdot(x, u)
    message = str(exc_info.value)
    assert ("not finite" in message or "left the domain" in message) and "Fix:" in message


def test_remus_forms_are_finite_for_every_state_in_the_pitch_bound(remus):
    """The REMUS 100 forms have no enforced bound but the pitch: finite over a wide random box (astern too)."""
    rng = np.random.default_rng(7)
    X = np.zeros((12, 2000))
    X[3] = rng.uniform(-np.pi, np.pi, 2000)
    X[4] = rng.uniform(-1.5, 1.5, 2000)
    X[6:9] = rng.uniform(-3, 3, (3, 2000))
    X[9:12] = rng.uniform(-2, 2, (3, 2000))
    U = np.vstack([rng.uniform(-0.5, 0.5, (2, 2000)), rng.uniform(-3000, 3000, (1, 2000))])
    W = np.vstack([np.zeros((6, 2000)), rng.uniform(-2, 2, (3, 2000))])
    out = remus.xdot(X, U, W)
    assert np.all(np.isfinite(out))
    assert remus.domain.violation(X, U, W) is None


def test_batched_points_name_the_first_one_outside(nps):
    X = np.tile(state(1.5)[:, None], (1, 5))
    X[6] = [1.5, 1.4, -0.1, 1.0, -0.3]
    with pytest.raises(ModelDomainError, match="u = -0.1 m/s at point 2 of 5"):
        nps.xdot(X, nps_input(TRIM_RPM))


def test_the_delayed_state_is_checked_too(nps):
    with pytest.raises(ModelDomainError, match=r"\(at x_tau\).*surge speed u = -0.2"):
        nps.xdot(state(1.5), nps_input(TRIM_RPM), x_tau=state(-0.2))


def test_validity_bound_relative_surge_is_checked_on_request(nps, remus):
    w = np.zeros(9)
    w[6] = 0.5                       # 0.5 m/s current from behind, the vehicle at 0.2 m/s
    x = state(0.2)
    nps.xdot(x, nps_input(300.0), w)  # finite: not an enforced bound
    check_domain(nps, x, nps_input(300.0), w)
    for model, u in ((nps, nps_input(300.0)), (remus, [0.0, 0.0, 300.0])):
        with pytest.raises(ModelDomainError, match=r"relative surge speed u_r = -0.3 m/s"):
            check_domain(model, x, u, w, validity=True, what="linearise")


def test_domain_error_is_an_argument_value_error():
    assert issubclass(ModelDomainError, ArgumentValueError) and issubclass(ModelDomainError, ValueError)


# -- what the simulator will call --------------------------------------------------------
def test_margin_function_on_symbols_and_numbers(nps):
    fn = nps.domain.function
    assert fn.name_in() == ["x", "u", "w"] and fn.name_out() == ["margin", "value", "limit"]
    x, u, w = ca.MX.sym("x", 12), ca.MX.sym("u", 5), ca.MX.sym("w", 9)
    margin = fn(x, u, w)[0]                    # embeds in a step built from MX
    g = ca.Function("g", [x, u, w], [ca.mmin(margin)])
    inside = float(g(state(1.5), nps_input(TRIM_RPM), np.zeros(9)))
    outside = float(g(state(-0.1), nps_input(TRIM_RPM), np.zeros(9)))
    assert inside > 0 > outside
    # the documented way: the 0/1 expression built into a step Function
    step = ca.Function("step", [x, u, w], [nps.domain.inside(x, u, w)])
    assert float(step(state(1.5), nps_input(TRIM_RPM), np.zeros(9))) == 1.0
    assert float(step(state(-0.1), nps_input(TRIM_RPM), np.zeros(9))) == 0.0
    assert float(step(state(-0.1), nps_input(0.0), np.zeros(9))) == 1.0       # shaft stopped
    assert float(nps.domain.inside(state(1.5, theta=1.6), nps_input(TRIM_RPM), np.zeros(9))) == 0.0
    m, value, limit = nps.domain.evaluate(np.c_[state(1.5), state(-0.1)], nps_input(TRIM_RPM))
    assert m.shape == (len(nps.domain.bounds), 2) and value[1, 1] == -0.1 and limit[1, 1] == pytest.approx(1e-4)
    assert nps.domain.closed == (False, True, True, True)
    assert [b.enforced for b in nps.domain.bounds] == [True, True, True, False]


def test_domain_travels_with_the_model_and_has_a_dict(nps):
    again = pickle.loads(pickle.dumps(nps))
    assert [b.symbol for b in again.domain.bounds] == ["|theta|", "u", "n_rpm", "u_r"]
    assert nps.domain.to_dict()["bounds"][1]["condition"] == "while the shaft turns"


def test_module_examples():
    for name in ("auv_symbolic.dynamics.domain", "auv_symbolic.dynamics.model"):
        result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
        assert result.failed == 0, name
