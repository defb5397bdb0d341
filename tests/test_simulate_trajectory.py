"""Trajectory: dense output, continuation from a past run, export, counters."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv_symbolic.errors import ArgumentValueError
from auv_symbolic.examples import liu2022
from auv_symbolic.simulate import LinearPlant, simulate

from _closed_forms import method_of_steps

W0 = np.array([10.0, 10.0])


@pytest.fixture(scope="module")
def run():
    law = liu2022.design()
    traj = simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=W0, t_end=4.0, h=0.01)
    ref = method_of_steps(law, liu2022.A0, liu2022.A1, liu2022.B, liu2022.D, liu2022.G, W0, liu2022.TAU, 4.0)
    return law, traj, ref


def test_dense_output_between_grid_points(run):
    _, traj, ref = run
    t = np.linspace(0.0, 4.0, 337)
    # collocation polynomial: O(h^(s+1)) between the nodes
    assert np.max(np.abs(traj(t) - ref(t))) < 1e-8
    assert np.allclose(traj(traj.t), traj.x, atol=1e-14, rtol=0)
    assert traj(1.234).shape == (2,)


def test_dense_output_covers_the_history(run):
    _, traj, _ = run
    assert np.allclose(traj(np.linspace(-0.1, 0.0, 7)), 0.0)
    with pytest.raises(ArgumentValueError, match="dense output covers"):
        traj(5.0)


def test_continuing_from_a_past_trajectory_equals_one_long_run(run):
    law = run[0]
    lin = liu2022.model()
    whole = simulate(LinearPlant(lin), law, liu2022.exosystem(), w0=W0, t_end=4.0, h=0.01)
    first = simulate(LinearPlant(lin), law, liu2022.exosystem(), w0=W0, t_end=2.0, h=0.01)
    second = simulate(LinearPlant(lin), law, liu2022.exosystem(), w0=first.w[:, -1], t_end=2.0, h=0.01,
                      history=first)
    k = first.t.size - 1
    assert np.max(np.abs(second.x - whole.x[:, k:])) < 1e-12
    assert np.max(np.abs(second.u - whole.u[:, k:])) < 1e-12


def test_counters_and_names(run):
    _, traj, _ = run
    c = traj.counters
    assert c["nsteps"] == 400 and c["stages"] == 3 and c["n_delay"] == 10 and c["h"] == 0.01
    assert c["build_time"] > 0 and c["run_time"] > 0 and c["step_reductions"] == 0
    assert traj.state_names == ("x1", "x2") and traj.input_names == ("u",) and traj.output_names == ("y",)
    assert traj.success and traj.x.shape == (2, 401) and traj.u.shape == (1, 401) and traj.y.shape == (1, 401)
    assert np.array_equal(traj.x, traj.x_dev) and np.array_equal(traj.d, traj.w)  # H = I


def test_to_dict_and_npz(run, tmp_path):
    _, traj, _ = run
    d = json.loads(json.dumps(traj.to_dict()))
    assert d["state_names"] == ["x1", "x2"] and len(d["t"]) == 401 and d["counters"]["nsteps"] == 400
    path = traj.to_npz(tmp_path / "run.npz")
    with np.load(path) as data:
        assert np.array_equal(data["x"], traj.x) and list(data["state_names"]) == ["x1", "x2"]
        assert json.loads(str(data["counters_json"]))["stages"] == 3


def test_open_loop_and_exosystem_default_w0():
    lin = liu2022.model()
    traj = simulate(LinearPlant(lin), None, liu2022.exosystem(), t_end=1.0)
    assert np.allclose(traj.w[:, 0], liu2022.exosystem().w0)
    assert traj.x_tilde is None and np.all(traj.u == 0)


def test_auv_simulate_is_the_function_in_every_import_order():
    import auv_symbolic as auv
    import auv_symbolic.simulate  # noqa: F401 - binds the package attribute to the subpackage

    traj = auv.simulate(auv.LinearPlant(liu2022.model()), None, t_end=0.1)
    assert isinstance(traj, auv.Trajectory)
