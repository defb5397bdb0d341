"""Time histories of simulated runs: states, outputs, inputs, disturbance.

For the paper's 2-state example the default layout is that of its
Figs 3-6 (x1, x2, y, u, one panel each, stacked over a shared time axis),
with several runs (e.g. the exosystem initial values -10, -2, 1, 10, 30)
overlaid in each panel.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._names import indices_of
from ..errors import ArgumentValueError, ShapeError
from ._figure import new_figure
from .signals import DISTURBANCES, signal_label


def _disturbance_label(runs) -> str:
    """``d = H w`` with the units of the channels that move (N, N m for the wave forces)."""
    units = []
    for r in runs:
        for c, name in enumerate(r.disturbance_names):
            unit = DISTURBANCES.get(name, ("", "", 1.0))[1]
            if unit and unit not in units and np.any(r.d[c] != 0):
                units.append(unit)
    return "$d = H w$" + (f" ({', '.join(units)})" if units else "")


def _as_list(trajectories):
    if hasattr(trajectories, "t") and hasattr(trajectories, "x"):
        return [trajectories]
    out = list(trajectories)
    if not out:
        raise ShapeError("plot_trajectory needs at least one Trajectory")
    return out


def plot_trajectory(trajectories, *, states: Sequence[str] | None = None, outputs: Sequence[str] | None = None,
                    inputs: Sequence[str] | None = None, disturbance: bool | None = None,
                    deviation: bool = False, labels: Sequence[str] | None = None, ax=None,
                    title: str | None = None, figsize=None):
    """Plot one run or overlay several, one panel per signal.

    Axes carry the signal's symbol and unit; angles, angular rates and fin
    deflections are drawn in degrees (deg, deg/s), everything else in SI units
    (see :func:`~auv_symbolic.plotting.signals.signal_label`).

    Parameters
    ----------
    trajectories : Trajectory or sequence of Trajectory
        Runs on the same plant (the names of the first one are used).
    states : sequence of str, optional
        States to show; default: the law's states if the run had a law and the
        plant has more than 4 states, else all states.
    outputs : sequence of str, optional
        Outputs to show; default: all outputs that are not also shown states
        (``y`` for the paper example; none when the outputs are the states);
        ``[]`` for none.
    inputs : sequence of str, optional
        Inputs to show; default: those that move in any run.
    disturbance : bool, optional
        Add a panel with the plant disturbance channels ``d = H w`` (default:
        True when any run has a nonzero disturbance and more than one run is
        not overlaid; False for the paper layout of several runs).
    deviation : bool
        Plot deviations from the reference trajectory (nonlinear plants).
    labels : sequence of str, optional
        Legend entry per run (e.g. ``"w0 = 10"``).
    ax : sequence of matplotlib Axes, optional
        Axes to draw into, one per panel; a new figure otherwise.
    title : str, optional
    figsize : (float, float), optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from auv_symbolic.examples import liu2022
    >>> import auv_symbolic as auv
    >>> law = liu2022.design()
    >>> runs = [auv.simulate(auv.LinearPlant(liu2022.model()), law, liu2022.exosystem(), w0=[v, v], t_end=10.0)
    ...         for v in liu2022.W0_VALUES]
    >>> fig = plot_trajectory(runs, labels=[f"w0 = {v:g}" for v in liu2022.W0_VALUES])
    >>> len(fig.axes)
    4
    """
    runs = _as_list(trajectories)
    first = runs[0]
    if labels is not None and len(labels) != len(runs):
        raise ShapeError(f"{len(labels)} labels for {len(runs)} trajectories")
    if states is None:
        if first.law_state_names and len(first.state_names) > 4:
            states = list(first.law_state_names)
        else:
            states = list(first.state_names)
    s_idx = indices_of(states, first.state_names, "state")
    if outputs is None:
        same = tuple(first.output_names) == tuple(first.state_names)  # y = x (nonlinear plants)
        outputs = [] if same else [n for n in first.output_names if n not in states]
    o_idx = indices_of(outputs, first.output_names, "output")
    if inputs is None:
        moving = np.zeros(len(first.input_names), dtype=bool)
        for r in runs:
            moving |= np.ptp(r.u, axis=1) > 0 if r.u.shape[1] else False
        inputs = [n for n, mv in zip(first.input_names, moving) if mv]
    i_idx = indices_of(inputs, first.input_names, "input")
    if disturbance is None:
        disturbance = len(runs) == 1 and any(np.any(r.d != 0) for r in runs)
    panels = ([("state", k, n) for k, n in zip(s_idx, states)] + [("output", k, n) for k, n in zip(o_idx, outputs)]
              + [("input", k, n) for k, n in zip(i_idx, inputs)] + ([("disturbance", None, "d")] if disturbance else []))
    if not panels:
        raise ArgumentValueError("nothing to plot: no states, outputs, inputs or disturbance selected")
    if ax is None:
        fig, axes = new_figure(len(panels), 1, figsize=figsize or (7.0, 1.9 * len(panels) + 0.6), sharex=True,
                               squeeze=False)
        axes = list(axes[:, 0])
    else:
        axes = list(np.atleast_1d(ax))
        if len(axes) != len(panels):
            raise ShapeError(f"{len(axes)} axes given for {len(panels)} panels")
        fig = axes[0].figure
    for a, (kind, k, name) in zip(axes, panels):
        label, factor = signal_label(name, None if kind == "disturbance" else kind,
                                     deviation=deviation and kind in ("state", "input"))
        for j, r in enumerate(runs):
            lab = labels[j] if labels is not None else (None if len(runs) == 1 else f"run {j + 1}")
            if kind == "state":
                a.plot(r.t, factor * (r.x_dev if deviation else r.x)[k], label=lab)
            elif kind == "output":
                a.plot(r.t, factor * r.y[k], label=lab)
            elif kind == "input":
                a.plot(r.t, factor * (r.u_dev if deviation else r.u)[k], label=lab)
            else:
                for c, cname in enumerate(r.disturbance_names):
                    if np.any(r.d[c] != 0):
                        a.plot(r.t, r.d[c], label=cname if len(runs) == 1 else f"{cname} ({lab})")
        a.set_ylabel(_disturbance_label(runs) if kind == "disturbance" else label)
        a.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    if len(runs) > 1 and labels is not None:
        axes[0].legend(loc="best", fontsize="small")
    if disturbance and axes[-1].get_legend_handles_labels()[0]:
        axes[-1].legend(loc="best", fontsize="small")
    if title:
        fig.suptitle(title)
    return fig
