"""End to end: the law designed on the heave-pitch linearisation, checked on the
nonlinear delayed 6-DOF plant (issue: end-to-end), and the one case builder
the demo, the sweep and notebook 03 start from.

Independent checks: the linear-vs-nonlinear difference must scale with the
square of the disturbance amplitude (a property of any smooth plant about an
equilibrium, whatever the code), and with the disturbance off the nonlinear
closed loop must decay (a property of the law, measured on the plant). The
case's law satisfies the delay-free equation (scipy's ``expm``) and the
Riccati equation (eq. 24) written out here for the weights its config names.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla

from auv_symbolic.app.case import CaseConfig, build_case
from auv_symbolic.simulate import collocation_step
from auv_symbolic.app.demo import run_demo
from auv_symbolic.app.report import write_demo_outputs
from auv_symbolic.app.sweep import run_sweep
from auv_symbolic.compare import loglog_slope
from auv_symbolic.errors import ArgumentTypeError, ArgumentValueError, ShapeError


@pytest.mark.parametrize("changes, error, words", [
    (dict(speed="fast"), ArgumentTypeError, "speed must be a finite number"),
    (dict(speed=-1.0), ArgumentValueError, "speed must be a finite positive number"),
    (dict(t_end=float("nan")), ArgumentValueError, "t_end must be a finite number"),
    (dict(tau=0.0), ArgumentValueError, "tau must be a finite delay > 0 s"),
    (dict(step=-0.01), ArgumentValueError, "step must be a finite positive number"),
    (dict(n_components=2.5), ArgumentTypeError, "n_components must be a whole number"),
    (dict(states="w"), ArgumentTypeError, "states must be a sequence"),
    (dict(q_weights=(1.0,)), ShapeError, "1 Q weights for 4 states"),
    (dict(inputs=("delta_s", "delta_r")), ShapeError, "1 R weights for 2 inputs"),
])
def test_case_config_errors_follow_the_builtin_split(changes, error, words):
    with pytest.raises(error, match=words) as info:
        CaseConfig(**changes)
    # wrong types are TypeErrors, wrong values (shapes included) ValueErrors
    assert isinstance(info.value, TypeError if error is ArgumentTypeError else ValueError)
    assert error is ShapeError or not isinstance(info.value, ShapeError)


def test_case_step_is_the_largest_divisor_of_tau_not_above_the_bound():
    # closed forms: 0.2 / 10, 0.15 / 8 (0.15 / 7 > 0.02), 0.1 / 4 (bound 0.03)
    assert collocation_step(0.2, 0.02) == pytest.approx(0.02, rel=1e-15)
    assert CaseConfig(tau=0.15).step == pytest.approx(0.15 / 8, rel=1e-15)
    assert collocation_step(0.1, 0.03) == pytest.approx(0.025, rel=1e-15)
    assert CaseConfig(step=0.01).step == 0.01


def test_case_config_for_vehicle_keeps_given_values_and_ignores_none():
    remus = CaseConfig.for_vehicle("remus100", tau=None, t_end=12.0)
    assert (remus.tau, remus.depth, remus.t_end) == (0.1, 5.0, 12.0)
    assert CaseConfig.for_vehicle("nps_auv2") == CaseConfig()


@pytest.fixture(scope="module")
def nps_case():
    return build_case(CaseConfig(t_end=10.0))


def test_case_builds_the_subsystem_and_law_its_config_names(nps_case):
    cfg, full, lin, law = nps_case.config, nps_case.linear_full, nps_case.linear, nps_case.law
    assert lin.state_names == cfg.states and lin.input_names == cfg.inputs
    assert lin.disturbance_names == ("X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext")
    # the subsystem is the whole linearisation's rows and columns, picked by name here by index
    i = [full.state_names.index(n) for n in cfg.states]
    j = [full.input_names.index(n) for n in cfg.inputs]
    np.testing.assert_array_equal(lin.A0, full.A0[np.ix_(i, i)])
    np.testing.assert_array_equal(lin.A1, full.A1[np.ix_(i, i)])
    np.testing.assert_array_equal(lin.B, full.B[np.ix_(i, j)])
    assert nps_case.op.residual < 1e-10 and lin.tau == cfg.tau
    # A = A0 + expm(-tau A) A1 with scipy's expm
    A = nps_case.delay_free_model.A
    np.testing.assert_allclose(A, lin.A0 + sla.expm(-cfg.tau * A) @ lin.A1, rtol=0, atol=1e-10 * np.abs(A).max())
    # eq. (24) for the config's weights: A^T P + P A - P B R^-1 B^T P + Q = 0, and K = R^-1 B^T P
    Q, R = np.diag(cfg.q_weights), np.diag(cfg.r_weights)
    P = law.P
    care = A.T @ P + P @ A - P @ lin.B @ np.linalg.solve(R, lin.B.T @ P) + Q
    assert np.abs(care).max() < 1e-9 * np.abs(P).max() * np.abs(A).max()
    np.testing.assert_allclose(law.K, np.linalg.solve(R, lin.B.T @ P), rtol=1e-12, atol=0)
    # the sea: one harmonic oscillator (2 states) per wave component
    assert nps_case.waves.n_states == 2 * cfg.n_components
    assert list(nps_case.timings) == ["model", "trim", "linearise and design"]


def test_case_plants_are_the_whole_vehicle(nps_case):
    # the law is checked on all 12 states, not on the subsystem it was designed on
    for plant in (nps_case.linear_plant(), nps_case.nonlinear_plant()):
        assert len(plant.state_names) == 12 and plant.tau == nps_case.config.tau


@pytest.mark.parametrize("args, error", [
    ((dict(speed=1.5), [1.5], [0.2], [1.0]), ArgumentTypeError),
    ((CaseConfig(), [1.5, "x"], [0.2], [1.0]), ArgumentTypeError),
    ((CaseConfig(), [], [0.2], [1.0]), ArgumentValueError),
    ((CaseConfig(), [1.5], [0.2], [-1.0]), ArgumentValueError),
])
def test_sweep_rejects_a_bad_grid_before_any_work(args, error):
    with pytest.raises(error):
        run_sweep(*args, progress=False)


@pytest.fixture(scope="module")
def nps_demo():
    return run_demo(CaseConfig(t_end=30.0, amplitudes=(0.03, 0.1, 0.3, 3.0, 10.0)), progress=False)


@pytest.mark.slow
def test_difference_scales_with_square_of_amplitude(nps_demo):
    sweep = nps_demo.sweep
    small = sweep.amplitudes <= 0.3 + 1e-12  # one decade, 0.03 .. 0.3
    slope = loglog_slope(sweep.amplitudes[small], sweep.max_abs[small])
    assert slope == pytest.approx(2.0, abs=0.2)
    # and the linear response is trustworthy there: a few percent at most
    assert sweep.comparisons[0].max_rel < 0.01
    # at the largest amplitude they part: the fins saturate and the difference is O(1)
    assert sweep.comparisons[-1].max_rel > 0.5
    assert max(sweep.extra["saturated_fraction"][-1].values()) > 0.1
    assert max(sweep.extra["saturated_fraction"][0].values()) == 0.0


@pytest.mark.slow
def test_law_stabilises_nonlinear_delayed_plant_with_disturbance_off(nps_demo):
    decay = nps_demo.decay
    traj = decay["trajectory"]
    dev = np.abs(traj.x_dev[[traj.state_names.index(n) for n in nps_demo.case.config.states]])
    assert np.all(np.isfinite(traj.x))
    assert decay["decay_ratio"] < 1e-3
    # bounded: never more than a few times the initial offset, and decaying over the last half
    assert np.all(dev.max(axis=1) < 5 * np.maximum(dev[:, 0], 1e-3))
    half = traj.t.size // 2
    assert np.all(dev[:, -1] < 0.1 * dev[:, half] + 1e-9)
    # the whole vehicle, not only the subsystem, stays put (nothing else was excited)
    others = [k for k, n in enumerate(traj.state_names) if n not in ("x_n", "y_e", *nps_demo.case.config.states)]
    assert np.max(np.abs(traj.x_dev[others, -1])) < 1e-3


@pytest.mark.slow
def test_design_is_consistent(nps_demo):
    law, dfree = nps_demo.case.law, nps_demo.case.delay_free_model
    assert dfree.residual < 1e-12
    assert np.all(np.real(law.closed_loop_eigenvalues) < 0)
    # the roots the law cannot move: the open-loop characteristic roots that are not eig(A),
    # taken from the demo's own deeper root computation (law.uncontrolled_roots may be empty
    # because the design resolves roots only as deep as its warning needs)
    roots = np.asarray(nps_demo.roots.roots)
    eig_a = np.linalg.eigvals(dfree.A)
    others = [r for r in roots if np.min(np.abs(eig_a - r)) > 1e-6 * (1 + abs(r))]
    assert len(others) >= 2 and np.all(np.real(others) < 0)
    assert nps_demo.roots.certified_real_part < max(np.real(others))
    case = nps_demo.case
    assert case.op.u[list(case.model.input_names).index("n_rpm")] == pytest.approx(795.775 * 1.5, rel=1e-5)
    # eq. (22) against a long simulated average is tested in test_gains; here: finite and positive
    costs = nps_demo.costs
    assert 0.0 < costs["average_index_eq22_analytic"] < np.inf


@pytest.mark.slow
def test_outputs_written(nps_demo, tmp_path):
    written = write_demo_outputs(nps_demo, tmp_path)
    names = {p.name for p in written}
    assert {"responses.png", "roots.png", "amplitude_sweep.png", "results.json", "matrices.npz",
            "report.md"} <= names
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["amplitude_sweep"]["slope"] == pytest.approx(nps_demo.sweep.slope)
    with np.load(tmp_path / "matrices.npz") as data:
        np.testing.assert_array_equal(data["K"], nps_demo.case.law.K)
    report = (tmp_path / "report.md").read_text()
    for figure in ("responses.png", "roots.png", "amplitude_sweep.png"):
        assert f"({figure})" in report


@pytest.mark.slow
def test_remus100_runs_through_the_same_pipeline():
    result = run_demo(CaseConfig.for_vehicle("remus100", t_end=20.0, amplitudes=(0.1, 1.0)), progress=False)
    assert result.case.model.name == "remus100"
    assert result.decay["decay_ratio"] < 1e-2
    assert result.sweep.slope == pytest.approx(2.0, abs=0.2)


@pytest.mark.parametrize("module", ["auv_symbolic.app.case", "auv_symbolic.app.arguments"])
def test_docstring_examples(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0 and result.attempted > 0
