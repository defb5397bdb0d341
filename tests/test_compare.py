"""compare() and amplitude_sweep() on synthetic responses with known differences."""

from types import SimpleNamespace

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.compare import amplitude_sweep, compare, loglog_slope
from auv_symbolic.errors import NameSelectionError


def _traj(t, x, u, names=("a", "b"), inputs=("c",)):
    return SimpleNamespace(t=t, x=x, x_dev=x, u=u, u_dev=u, state_names=names, input_names=inputs)


def test_compare_exact_figures():
    t = np.linspace(0.0, 2.0 * np.pi, 20001)
    lin = _traj(t, np.vstack([np.sin(t), np.cos(t)]), np.zeros((1, t.size)))
    nl = _traj(t, np.vstack([np.sin(t) + 0.01 * np.sin(t), np.cos(t)]), 0.5 * np.ones((1, t.size)))
    cmp = compare(lin, nl)
    a = cmp["a"]
    assert a.amplitude == pytest.approx(1.0, abs=1e-8)
    assert a.max_abs == pytest.approx(0.01, rel=1e-6)
    # RMS of 0.01 sin over a full period is 0.01/sqrt(2)
    assert a.rms_abs == pytest.approx(0.01 / np.sqrt(2.0), rel=1e-6)
    assert cmp["b"].max_abs == 0.0
    assert cmp["c"].max_rel == np.inf  # the linear input never moves, the nonlinear one does
    assert compare(lin, lin)["c"].max_rel == 0.0
    assert cmp.worst.name == "c"


def test_compare_interpolates_other_grid_and_checks_names():
    t = np.linspace(0.0, 1.0, 101)
    t2 = np.linspace(0.0, 1.0, 1001)
    lin = _traj(t, np.vstack([t, t]), np.zeros((1, t.size)))
    nl = _traj(t2, np.vstack([t2, t2]), np.zeros((1, t2.size)))
    assert compare(lin, nl).max_rel == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(NameSelectionError, match="Valid state names"):
        compare(lin, nl, states=["zz"])


def test_amplitude_sweep_recovers_quadratic_slope():
    t = np.linspace(0.0, 1.0, 201)

    def run(a):
        x = a * np.sin(3 * t)
        return _traj(t, np.vstack([x, x]), 0 * t[None]), _traj(t, np.vstack([x + 0.3 * x**2, x]), 0 * t[None])

    sweep = amplitude_sweep(run, np.geomspace(1e-3, 1e-1, 5))
    assert sweep.slope == pytest.approx(2.0, abs=1e-6)
    assert loglog_slope([1, 10], [1, 1000]) == pytest.approx(3.0)


def test_compare_refuses_a_shorter_run_and_an_empty_selection():
    t = np.linspace(0.0, 10.0, 101)
    short = np.linspace(0.0, 1.0, 11)
    lin = _traj(t, np.vstack([t, t]), np.zeros((1, t.size)))
    nl = _traj(short, np.vstack([short, short]), np.zeros((1, short.size)))
    with pytest.raises(auv.ArgumentValueError, match="covers t = \\[0, 1\\] s"):
        compare(lin, nl)  # interpolation would have held x(1) = 1 until t = 10
    with pytest.raises(auv.ArgumentValueError, match="no signal chosen"):
        compare(lin, lin, states=[], inputs=[])


def test_amplitude_sweep_refuses_unordered_amplitudes():
    with pytest.raises(auv.ArgumentValueError, match="increasing"):
        amplitude_sweep(lambda a: None, [0.3, 0.1])
