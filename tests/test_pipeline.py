"""End to end: the law designed on the heave-pitch linearisation, checked on the
nonlinear delayed 6-DOF plant (issue: end-to-end).

Independent checks: the linear-vs-nonlinear difference must scale with the
square of the disturbance amplitude (a property of any smooth plant about an
equilibrium, whatever the code), and with the disturbance off the nonlinear
closed loop must decay (a property of the law, measured on the plant).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv_symbolic.compare import loglog_slope
from auv_symbolic.pipeline import DemoConfig, default_config_for, run_demo, write_demo_outputs


@pytest.fixture(scope="module")
def nps_demo():
    return run_demo(DemoConfig(t_end=30.0, amplitudes=(0.03, 0.1, 0.3, 3.0, 10.0)), progress=False)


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
    dev = np.abs(traj.x_dev[[traj.state_names.index(n) for n in nps_demo.config.states]])
    assert np.all(np.isfinite(traj.x))
    assert decay["decay_ratio"] < 1e-3
    # bounded: never more than a few times the initial offset, and decaying over the last half
    assert np.all(dev.max(axis=1) < 5 * np.maximum(dev[:, 0], 1e-3))
    half = traj.t.size // 2
    assert np.all(dev[:, -1] < 0.1 * dev[:, half] + 1e-9)
    # the whole vehicle, not only the subsystem, stays put (nothing else was excited)
    others = [k for k, n in enumerate(traj.state_names) if n not in ("x_n", "y_e", *nps_demo.config.states)]
    assert np.max(np.abs(traj.x_dev[others, -1])) < 1e-3


@pytest.mark.slow
def test_design_is_consistent(nps_demo):
    law, dfree = nps_demo.law, nps_demo.delay_free_model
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
    assert nps_demo.op.u[list(nps_demo.model.input_names).index("n_rpm")] == pytest.approx(795.775 * 1.5, rel=1e-5)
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
        np.testing.assert_array_equal(data["K"], nps_demo.law.K)
    report = (tmp_path / "report.md").read_text()
    for figure in ("responses.png", "roots.png", "amplitude_sweep.png"):
        assert f"({figure})" in report


@pytest.mark.slow
def test_remus100_runs_through_the_same_pipeline():
    result = run_demo(default_config_for("remus100", t_end=20.0, amplitudes=(0.1, 1.0)), progress=False)
    assert result.model.name == "remus100"
    assert result.decay["decay_ratio"] < 1e-2
    assert result.sweep.slope == pytest.approx(2.0, abs=0.2)
