"""The figures the demo and the sweep write (``matplotlib.figure.Figure`` objects,
not registered with pyplot; :mod:`.report` saves them)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..disturbance import Jonswap
from ..plotting._figure import new_figure
from ..plotting.compare import plot_amplitude_sweep, plot_responses
from ..plotting.spectra import plot_law_spectrum, plot_wave_spectrum

if TYPE_CHECKING:
    from .demo import DemoResult
    from .sweep import SweepResult


def demo_figures(result: "DemoResult") -> dict[str, Any]:
    """The demo's figures, by file name.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``responses.png`` (linear vs nonlinear vs open loop), ``roots.png``
        (characteristic roots, eig A, eig(A - BK)), ``amplitude_sweep.png``
        (difference against amplitude, log-log), ``waves.png`` (spectrum and
        components) and ``decay.png`` (the loop with the waves off).
    """
    case = result.case
    cfg = case.config
    figs = {
        "responses.png": plot_responses(
            result.trajectories, states=cfg.states, inputs=cfg.inputs,
            title=f"{cfg.vehicle} at {cfg.speed:g} m/s, JONSWAP Hs={cfg.hs:g} m Tp={cfg.tp:g} s: "
                  f"linear vs nonlinear delayed plant (tau={cfg.tau:g} s)"),
        "roots.png": plot_law_spectrum(case.law, title=f"eigenvalues and characteristic roots "
                                                       f"(tau={cfg.tau:g} s, {', '.join(cfg.delay_terms)})"),
        "amplitude_sweep.png": plot_amplitude_sweep(result.sweep),
        "waves.png": plot_wave_spectrum(Jonswap(hs=cfg.hs, tp=cfg.tp), case.waves),
    }
    decay = result.decay.get("trajectory")
    if decay is not None:
        figs["decay.png"] = plot_responses({"nonlinear, disturbance off": decay}, states=cfg.states,
                                           inputs=cfg.inputs, title="nonlinear closed loop, disturbance off: "
                                                                    "decay from an initial offset")
    return figs


def plot_sweep(result: "SweepResult", fig=None):
    """Heatmaps: stability margin over (speed, tau), and the linear-vs-nonlinear error per amplitude.

    Parameters
    ----------
    result : SweepResult
    fig : matplotlib.figure.Figure, optional
        Cleared and drawn into; a new figure when omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = 1 + result.amplitudes.size
    if fig is None:
        fig, axes = new_figure(1, n, figsize=(3.6 * n + 0.6, 3.4), squeeze=False)
    else:
        fig.clf()
        axes = fig.subplots(1, n, squeeze=False)
    axes = axes[0]
    extent_labels = dict(xticks=range(result.taus.size), yticks=range(result.speeds.size))

    def heat(ax, values, title, cmap, log=False):
        from matplotlib.colors import LogNorm
        finite = values[np.isfinite(values)]
        norm = None
        if log and finite.size and np.all(finite > 0):
            norm = LogNorm(vmin=finite.min(), vmax=max(finite.max(), finite.min() * 1.0001))
        im = ax.imshow(values, origin="lower", aspect="auto", cmap=cmap, norm=norm)
        ax.set(**extent_labels)
        ax.set_xticklabels([f"{t:g}" for t in result.taus])
        ax.set_yticklabels([f"{s:g}" for s in result.speeds])
        ax.set_xlabel("tau (s)")
        ax.set_ylabel("speed (m/s)")
        ax.set_title(title, fontsize=9)
        for (i, j), v in np.ndenumerate(values):
            ax.text(j, i, "fail" if not np.isfinite(v) else f"{v:.2g}", ha="center", va="center", fontsize=7,
                    bbox=dict(facecolor="white", alpha=0.7, linewidth=0, pad=1.5))  # readable on any colour
        fig.colorbar(im, ax=ax, shrink=0.85)

    heat(axes[0], result.margin, "rightmost closed-loop root (1/s)", "viridis_r")
    for k, a in enumerate(result.amplitudes):
        heat(axes[k + 1], result.error[:, :, k], f"max rel. nonlinear-linear diff\namplitude {a:g}", "magma_r",
             log=True)
    return fig
