"""simulate_ensemble (issue 11 item 5): N runs equal N separate simulate calls, the statistics are
those of the runs, a local Dask cluster gives the same bits, an ensemble too large for memory is
refused before it starts."""

from __future__ import annotations

import time
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.examples import liu2022
from auv_symbolic.operating_point import OperatingPoint
from auv_symbolic.simulate import (EnsembleRun, LinearPlant, NonlinearPlant, SimulationSetupError, simulate,
                                   simulate_ensemble)


@pytest.fixture(scope="module")
def paper():
    return SimpleNamespace(plant=LinearPlant(liu2022.model()), law=liu2022.design(), exo=liu2022.exosystem())


def _runs(n, seed=0):
    rng = np.random.default_rng(seed)
    return [EnsembleRun(w0=10 * rng.normal(size=2), x0=rng.normal(size=2), label=f"run {k}") for k in range(n)]


def test_linear_runs_equal_separate_simulate_calls(paper):
    runs = _runs(12)
    # one run with a sea of its own: another exosystem of the same size on the same channels
    other = auv.Exosystem(G=[[-0.3, 0.5], [-0.5, 0.0]], H=np.eye(2), disturbance_names=paper.exo.disturbance_names)
    runs[3] = EnsembleRun(w0=[1.0, -2.0], exosystem=other)
    ens = simulate_ensemble(paper.plant, paper.law, runs, exosystem=paper.exo, t_end=10.0, chunk_size=5)
    assert len(ens) == 12 and not ens.failures and ens.counters["chunks"] == 3
    for run, traj in zip(runs, ens.trajectories):
        alone = simulate(paper.plant, paper.law, run.exosystem or paper.exo, w0=run.w0, x0=run.x0, t_end=10.0)
        assert traj.h == alone.h
        for name in ("x", "u", "w", "x_tilde"):
            assert np.max(np.abs(getattr(traj, name) - getattr(alone, name))) <= 1e-12, name
        assert traj.error_estimate == pytest.approx(alone.error_estimate, rel=1e-6)
    assert ens.labels[0] == "run 0"


def test_statistics_are_those_of_the_runs(paper):
    ens = simulate_ensemble(paper.plant, paper.law, _runs(7), exosystem=paper.exo, t_end=5.0)
    X = np.stack([np.vstack([tr.x_dev, tr.u_dev]) for tr in ens.trajectories])  # (R, S, T), one grid here
    assert ens.signal_names == ("x1", "x2", "u") and ens.t.size == X.shape[2]
    np.testing.assert_allclose(ens.mean, X.mean(axis=0), rtol=0, atol=1e-14)
    np.testing.assert_allclose(ens.std, X.std(axis=0, ddof=1), rtol=0, atol=1e-13)
    np.testing.assert_allclose(ens.run_std, X.std(axis=2), rtol=0, atol=1e-13)
    np.testing.assert_array_equal(ens.max, np.abs(X).max(axis=(0, 2)))
    assert ens.std.flags.writeable is False
    d = ens.to_dict()
    assert d["signal_names"] == ["x1", "x2", "u"] and len(d["run_max"]) == 7


def _pendulum():
    x, xt = ca.SX.sym("x", 2), ca.SX.sym("x_tau", 2)
    u, w = ca.SX.sym("u", 1), ca.SX.sym("w", 1)
    f = ca.Function("f", [x, xt, u, w], [ca.vertcat(x[1], -ca.sin(xt[0]) - 0.3 * x[1] + u + w)],
                    ["x", "x_tau", "u", "w"], ["xdot"])
    model = SimpleNamespace(f=f, tau=0.5, state_names=("theta", "omega"), input_names=("u",),
                            disturbance_names=("w",), model_id="pendulum")
    op = OperatingPoint(x=[0.0, 0.0], u=[0.0], w=[0.0], xdot=[0.0, 0.0], model_id="pendulum",
                        state_names=model.state_names, input_names=("u",), disturbance_names=("w",))
    return NonlinearPlant(model, op)


def test_nonlinear_runs_equal_separate_simulate_calls_bit_for_bit():
    plant = _pendulum()
    exo = auv.Exosystem(G=[[0.0, 1.0], [-1.0, 0.0]], H=[[0.5, 0.0]], disturbance_names=("w",))
    runs = [EnsembleRun(w0=[a, 0.0], x0=[0.3 * a, 0.0]) for a in (0.2, 1.0, 2.0, 3.0)]
    # a sea of its own (another frequency and force): the step's parameters differ, not the step
    faster = auv.Exosystem(G=[[0.0, 2.0], [-2.0, 0.0]], H=[[0.8, 0.1]], disturbance_names=("w",))
    runs.append(EnsembleRun(w0=[1.0, 1.0], exosystem=faster))
    ens = simulate_ensemble(plant, None, runs, exosystem=exo, t_end=6.0)
    assert ens.counters["builds"] <= 2  # one structure: the step (and the estimator's step), once
    for run, traj in zip(runs, ens.trajectories):
        alone = simulate(plant, None, run.exosystem or exo, w0=run.w0, x0=run.x0, t_end=6.0)
        assert traj.h == alone.h and traj.counters["newton"] == alone.counters["newton"]
        np.testing.assert_array_equal(traj.x, alone.x)  # the same compiled chunk, mapped: the same bits


def test_a_run_that_fails_is_reported_and_the_others_are_kept():
    x, xt, u, w = ca.SX.sym("x", 1), ca.SX.sym("x_tau", 1), ca.SX.sym("u", 1), ca.SX.sym("w", 1)
    f = ca.Function("f", [x, xt, u, w], [x ** 2 + 0 * xt + u], ["x", "x_tau", "u", "w"], ["xdot"])
    model = SimpleNamespace(f=f, tau=0.1, state_names=("x",), input_names=("u",), disturbance_names=("w",),
                            model_id="")
    op = OperatingPoint(x=[0.0], u=[0.0], w=[0.0], xdot=[0.0], state_names=("x",), input_names=("u",),
                        disturbance_names=("w",))
    runs = [EnsembleRun(x0=[v], history=[v]) for v in (0.1, 2.0, -0.5)]  # x' = x^2 blows up at t = 1/x0
    ens = simulate_ensemble(NonlinearPlant(model, op), None, runs, t_end=1.0, h=0.01)
    assert set(ens.failures) == {1} and "simulation failed at t" in ens.failures[1]
    assert ens.errors[1].trajectory is not None and ens.trajectories[1] is None
    assert ens.trajectories[0].success and np.all(np.isfinite(ens.run_max[[0, 2]]))
    assert np.all(np.isnan(ens.run_max[1]))


def test_an_ensemble_too_large_for_memory_is_refused_before_it_starts(paper):
    one = simulate(paper.plant, paper.law, paper.exo, t_end=100.0, max_memory=1e8)  # one run fits
    assert one.success
    start = time.perf_counter()
    with pytest.raises(SimulationSetupError, match=r"1000 runs of 1e\+04 steps .* need about .* GB, more than the "
                                                   r"100 MB allowed \(max_memory"):
        simulate_ensemble(paper.plant, paper.law, _runs(1000), exosystem=paper.exo, t_end=100.0, max_memory=1e8)
    assert time.perf_counter() - start < 2.0  # estimated, not attempted


def test_bad_runs_are_refused(paper):
    with pytest.raises(auv.ArgumentTypeError, match="sequence of EnsembleRun"):
        simulate_ensemble(paper.plant, paper.law, "runs", t_end=1.0)
    with pytest.raises(auv.ArgumentTypeError, match="has no field"):
        simulate_ensemble(paper.plant, paper.law, [{"w1": [1.0, 2.0]}], t_end=1.0)
    with pytest.raises(SimulationSetupError, match="at least one run"):
        simulate_ensemble(paper.plant, paper.law, [], t_end=1.0)
    wide = auv.Exosystem(G=np.zeros((3, 3)), H=np.ones((2, 3)), disturbance_names=paper.exo.disturbance_names)
    with pytest.raises(auv.ShapeError):
        simulate_ensemble(paper.plant, paper.law, [EnsembleRun(exosystem=wide)], exosystem=paper.exo, t_end=1.0)


@pytest.mark.slow
def test_a_local_dask_cluster_gives_the_same_bits(paper):
    distributed = pytest.importorskip("distributed")
    runs = _runs(9)
    plant = _pendulum()
    exo = auv.Exosystem(G=[[0.0, 1.0], [-1.0, 0.0]], H=[[0.5, 0.0]], disturbance_names=("w",))
    nl_runs = [EnsembleRun(w0=[a, 0.0]) for a in (0.5, 1.0, 1.5)]
    local = simulate_ensemble(paper.plant, paper.law, runs, exosystem=paper.exo, t_end=5.0, chunk_size=4)
    local_nl = simulate_ensemble(plant, None, nl_runs, exosystem=exo, t_end=4.0, chunk_size=2)
    with distributed.Client(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as client:
        remote = simulate_ensemble(paper.plant, paper.law, runs, exosystem=paper.exo, t_end=5.0, chunk_size=4,
                                   executor=client.get_executor())
        remote_nl = simulate_ensemble(plant, None, nl_runs, exosystem=exo, t_end=4.0, chunk_size=2,
                                      executor=client.get_executor())
    for a, b in zip(local.trajectories + local_nl.trajectories, remote.trajectories + remote_nl.trajectories):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(local.std, remote.std)
    assert remote.counters["executor"] != "local"
