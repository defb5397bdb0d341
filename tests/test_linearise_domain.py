"""linearise, linearise_many and linearise_arrays refuse points outside the model's domain
(issue 10, item 2 outside the simulator): the named bound, never NaN Jacobians."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.errors import ModelDomainError
from auv_symbolic.jacobians import linearise_arrays


@pytest.fixture(scope="module")
def nps():
    model = auv.build_model("nps_auv2", delay=auv.StateDelay(0.2, ("hydrodynamics",)))
    return model, auv.trim(model, auv.StraightLevel(speed=1.5))


def _with_state(op, **values):
    x = np.array(op.x)
    for name, value in values.items():
        x[op.state_names.index(name)] = value
    return dataclasses.replace(op, x=x)


def _raw_jacobian_is_nan(model, x, u):
    # the kernel without the check: what linearise returned before (NaN Jacobians)
    from auv_symbolic.jacobians import jacobian_kernel
    return not np.all(np.isfinite(jacobian_kernel(model).single(x, x, u, np.zeros(9))))


def test_linearise_names_the_surge_bound_where_the_jacobian_is_nan(nps):
    model, op = nps
    astern = _with_state(op, u=-0.2)
    assert _raw_jacobian_is_nan(model, astern.x, astern.u)
    with pytest.raises(ModelDomainError, match=r"linearise: surge speed u = -0\.2 m/s left the domain of the "
                                               r"nps_auv2 model \(u >= 0\.0001 m/s while the shaft turns"):
        auv.linearise(model, astern)


def test_linearise_refuses_a_point_inside_the_nan_free_region_but_outside_the_domain(nps):
    model, op = nps
    creeping = _with_state(op, u=5e-5)  # finite Jacobian, but a turning propeller at 0.05 mm/s
    assert not _raw_jacobian_is_nan(model, creeping.x, creeping.u)
    with pytest.raises(ModelDomainError, match="u = 5e-05 m/s"):
        auv.linearise(model, creeping)


def test_linearise_checks_the_pitch_bound(nps):
    model, op = nps
    with pytest.raises(ModelDomainError, match=r"pitch angle \|theta\| = 1\.6 rad"):
        auv.linearise(model, _with_state(op, theta=1.6))


def test_linearise_many_names_the_point(nps):
    model, op = nps
    with pytest.raises(ModelDomainError, match="at point 2 of 3"):
        auv.linearise_many(model, [op, op, _with_state(op, u=-0.1)])


def test_linearise_arrays_checks_the_delayed_state_too(nps):
    model, op = nps
    X, U = np.tile(op.x, (4, 1)), np.tile(op.u, (4, 1))
    XT = X.copy()
    XT[3, op.state_names.index("u")] = -0.3
    with pytest.raises(ModelDomainError, match=r"\(at x_tau\): surge speed u = -0\.3 m/s at point 3 of 4"):
        linearise_arrays(model, X, U, x_tau=XT)
    batch = linearise_arrays(model, X, U)  # inside: as before
    assert np.all(np.isfinite(batch.A0))


def test_points_inside_the_domain_linearise_as_before(nps):
    model, op = nps
    lin = auv.linearise(model, op)
    many = auv.linearise_many(model, [op, op])
    assert np.array_equal(lin.A0, many[1].A0) and np.array_equal(lin.B, many[0].B)
