"""plot_trajectory: the paper's Figs 3-6 layout, overlays, a nonlinear run."""

from __future__ import annotations

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.errors import NameSelectionError, ShapeError
from auv_symbolic.examples import liu2022
from auv_symbolic.io import atomic_savefig
from auv_symbolic.plotting.trajectory import plot_trajectory
from auv_symbolic.simulate import LinearPlant, simulate


@pytest.fixture(scope="module")
def runs():
    law = liu2022.design()
    return [simulate(LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=[v, v], t_end=10.0)
            for v in liu2022.W0_VALUES]


def test_paper_layout_four_panels_five_runs(runs, tmp_path):
    fig = plot_trajectory(runs, labels=[f"w0 = {v:g}" for v in liu2022.W0_VALUES], title="Liu 2022, Figs 3-6")
    assert [a.get_ylabel() for a in fig.axes] == ["$x_{1}$", "$x_{2}$", "$y$", "$u$"]  # mathtext, no units
    assert all(len(a.get_lines()) == 5 for a in fig.axes)
    assert np.allclose(fig.axes[3].get_lines()[3].get_ydata(), runs[3].u[0])
    path = atomic_savefig(fig, tmp_path / "figs3-6.png")
    assert path.stat().st_size > 1000


def test_single_run_with_disturbance_panel(runs):
    fig = plot_trajectory(runs[0])
    assert fig.axes[-1].get_ylabel() == "$d = H w$" and len(fig.axes[-1].get_lines()) == 2


def test_given_axes_and_errors(runs):
    from auv_symbolic.plotting._figure import new_figure

    fig, axes = new_figure(2, 1)
    out = plot_trajectory(runs[:2], states=["x1"], outputs=[], inputs=["u"], ax=axes)
    assert out is fig
    with pytest.raises(ShapeError, match="axes given"):
        plot_trajectory(runs[:2], states=["x1"], outputs=[], inputs=[], ax=axes)
    with pytest.raises(NameSelectionError):
        plot_trajectory(runs[0], states=["x3"])
    with pytest.raises(ShapeError, match="labels"):
        plot_trajectory(runs[:2], labels=["one"])


def test_nonlinear_run_shows_the_law_states_input_and_disturbance():
    from types import SimpleNamespace

    import casadi as ca
    from auv_symbolic.operating_point import OperatingPoint
    from auv_symbolic.simulate import NonlinearPlant

    names = ("a", "b", "c", "d", "e")
    x, xt, u, w = ca.SX.sym("x", 5), ca.SX.sym("xt", 5), ca.SX.sym("u", 1), ca.SX.sym("w", 1)
    f = ca.Function("f", [x, xt, u, w], [-x + 0.1 * xt + ca.vertcat(u, w, 0, 0, 0)], ["x", "x_tau", "u", "w"], ["xdot"])
    model = SimpleNamespace(f=f, tau=0.1, state_names=names, input_names=("u",), disturbance_names=("w",), model_id="")
    op = OperatingPoint(x=np.zeros(5), u=[0.0], w=[0.0], xdot=np.zeros(5))
    law = SimpleNamespace(K=np.array([[1.0, 0.0]]), K_w=np.array([[0.5]]), A=-np.eye(2), A1=0.1 * np.eye(2), tau=0.1,
                          state_names=("a", "b"), input_names=("u",), disturbance_names=None, exosystem=None,
                          position_frame="ned")
    exo = auv.Exosystem(G=[[-0.1]], disturbance_names=("w",))
    traj = simulate(NonlinearPlant(model, op), law, exo, w0=[1.0], t_end=2.0)
    fig = plot_trajectory(traj, deviation=True)
    assert [a.get_ylabel() for a in fig.axes] == [r"$\Delta a$", r"$\Delta b$", r"$\Delta u$", "$d = H w$"]
