"""Figures for the linear-against-nonlinear comparison."""

from __future__ import annotations

import textwrap
from typing import Sequence

import numpy as np

from ._figure import new_figure
from .signals import signal_label


def plot_responses(trajectories: dict, states: Sequence[str] | None = None, inputs: Sequence[str] | None = None,
                   title: str | None = None, fig=None):
    """Overlay several responses (deviation coordinates), one panel per signal.

    Axes carry the signal's symbol and unit; angles, angular rates and fin
    deflections are drawn in degrees.

    Parameters
    ----------
    trajectories : dict
        ``label -> Trajectory``; the first one fixes the default signals.
    states, inputs : sequence of str, optional
        Signals to draw (defaults: every state and input of the first trajectory).
    title : str, optional
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (its axes are cleared); a new one otherwise.

    Returns
    -------
    matplotlib.figure.Figure
    """
    first = next(iter(trajectories.values()))
    states = list(first.state_names) if states is None else list(states)
    inputs = list(first.input_names) if inputs is None else list(inputs)
    panels = [("state", s) for s in states] + [("input", u) for u in inputs]
    ncols = 2 if len(panels) > 3 else 1
    nrows = int(np.ceil(len(panels) / ncols))
    if fig is None:
        fig, axes = new_figure(nrows, ncols, figsize=(5.5 * ncols, 2.0 * nrows + 0.6), sharex=True,
                               squeeze=False)
    else:
        fig.clf()
        axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    styles = ["-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3))]
    for k, (kind, name) in enumerate(panels):
        ax = axes.flat[k]
        label, factor = signal_label(name, kind, deviation=True)
        for j, (run_label, traj) in enumerate(trajectories.items()):
            names = traj.state_names if kind == "state" else traj.input_names
            if name not in names:
                continue
            values = getattr(traj, "x_dev" if kind == "state" else "u_dev", None)
            if values is None:
                values = traj.x if kind == "state" else traj.u
            ax.plot(traj.t, factor * np.asarray(values)[list(names).index(name)],
                    linestyle=styles[j % len(styles)], label=run_label, lw=1.4)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for col in range(ncols):  # label the lowest panel in use of each column
        used = [axes[r, col] for r in range(nrows) if r * ncols + col < len(panels)]
        if used:
            used[-1].set_xlabel("t (s)")
            used[-1].tick_params(labelbottom=True)
    axes.flat[0].legend(loc="best", fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def plot_amplitude_sweep(sweep, ax=None, reference_slope: float = 2.0):
    """Linear-nonlinear difference against amplitude, log-log, with a slope-2 guide.

    Amplitudes at which the nonlinear run failed (``sweep.extra["failures"]``)
    are marked at the top of the frame, and their reasons written under it.

    Parameters
    ----------
    sweep : AmplitudeSweep
    ax : matplotlib.axes.Axes, optional
    reference_slope : float
        Slope of the guide line drawn through the first point.

    Returns
    -------
    matplotlib.figure.Figure
    """
    failures = {float(a): str(m) for a, m in dict(sweep.extra.get("failures", {})).items()}
    if ax is None:
        fig, ax = new_figure(figsize=(6.0, 4.4 + 0.5 * len(failures)))
    else:
        fig = ax.figure
    a, e = sweep.amplitudes, sweep.max_abs
    ax.loglog(a, e, "o-", label=f"measured (slope {sweep.slope:.2f} over "
                                  f"{sweep.fit_range[0]:.3g}–{sweep.fit_range[1]:.3g})")
    ax.loglog(a, e[0] * (a / a[0]) ** reference_slope, "k--", lw=0.8, label=f"slope {reference_slope:g}")
    ax.set_xlabel("wave amplitude: scale factor of the wave state $w_0$ (dimensionless)")
    ax.set_ylabel("max |nonlinear − linear| / linear amplitude\nat the smallest scale (dimensionless)")
    ax.grid(True, which="both", alpha=0.3)
    if failures:
        amps = np.array(sorted(failures))
        ax.set_xlim(min(a[0], amps[0]) / 1.5, max(a[-1], amps[-1]) * 1.5)
        ax.plot(amps, np.full(amps.size, 0.97), "X", color="C3", ms=10, transform=ax.get_xaxis_transform(),
                label="nonlinear run failed", clip_on=False)
        reasons = "\n".join(textwrap.fill(f"failed at {x:g}: {failures[x]}", 95, subsequent_indent="    ")
                            for x in amps)
        fig.text(0.01, 0.01, reasons, fontsize=6.5, va="bottom", ha="left", color="C3")
        if ax is fig.axes[0] and len(fig.axes) == 1:  # room under the axes for the reasons
            bottom = (0.12 * (reasons.count("\n") + 1) + 0.08) / fig.get_figheight()
            fig.get_layout_engine().set(rect=(0.0, bottom, 1.0, 1.0 - bottom))
    ax.legend(fontsize="small")
    return fig
