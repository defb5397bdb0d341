"""The figures the demo and the sweep write (:class:`~auv_symbolic.plotting.InlineFigure`
objects, not registered with pyplot; :mod:`.report` saves them). Axes carry
units, angles and fins are in degrees, failed runs are marked with their reason."""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.patches import Rectangle

from ..disturbance import Jonswap
from ..plotting import new_figure
from ..plotting.compare import plot_amplitude_sweep, plot_responses
from ..plotting.spectra import plot_law_spectrum, plot_wave_spectrum
from .manoeuvres import manoeuvre_figures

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
        components), ``decay.png`` (the loop with the waves off), and with the manoeuvres
        ``manoeuvres.png`` (stern-plane steps and depth changes, :mod:`.manoeuvres`).
    """
    case = result.case
    cfg = case.config
    figs = {
        "responses.png": plot_responses(
            result.trajectories, states=cfg.states, inputs=cfg.inputs,
            title=f"{cfg.vehicle} at {cfg.speed:g} m/s, JONSWAP Hs = {cfg.hs:g} m, Tp = {cfg.tp:g} s: "
                  f"linear vs nonlinear delayed plant (tau = {cfg.tau:g} s), deviations from the trim"),
        "roots.png": plot_law_spectrum(case.law, roots=result.roots,
                                       title=f"characteristic roots, eig A and eig(A - BK) "
                                             f"(tau = {cfg.tau:g} s on {', '.join(cfg.delay_terms)})"),
        "amplitude_sweep.png": plot_amplitude_sweep(result.sweep),
        "waves.png": plot_wave_spectrum(Jonswap(hs=cfg.hs, tp=cfg.tp), case.waves),
    }
    decay = result.decay.get("trajectory")
    if decay is not None:
        figs["decay.png"] = plot_responses({"nonlinear, disturbance off": decay}, states=cfg.states,
                                           inputs=cfg.inputs, title="nonlinear closed loop, disturbance off: "
                                                                    "decay from an initial offset")
    if result.manoeuvres is not None:
        figs.update(manoeuvre_figures(result.manoeuvres))
    return figs


def plot_sweep(result: "SweepResult", fig=None):
    """Heatmaps: stability margin over (speed, tau), and the linear-vs-nonlinear error per amplitude.

    The error panels share one logarithmic colour scale (they are compared
    with each other); a failed cell is hatched and says ``fail``, and the
    reasons are listed under the panels.

    Parameters
    ----------
    result : SweepResult
    fig : matplotlib.figure.Figure, optional
        Cleared and drawn into; a new figure when omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import LogNorm, Normalize

    n = 1 + result.amplitudes.size
    reasons = _failure_lines(result)
    height = 3.4 + 0.14 * len(reasons)
    if fig is None:
        fig, axes = new_figure(1, n, figsize=(3.6 * n + 0.6, height), squeeze=False)
    else:
        fig.clf()
        axes = fig.subplots(1, n, squeeze=False)
    axes = axes[0]

    def heat(ax, values, title, cmap, norm):
        im = ax.imshow(np.ma.masked_invalid(values), origin="lower", aspect="auto", cmap=cmap, norm=norm)
        ax.set_xticks(range(result.taus.size), [f"{t:g}" for t in result.taus])
        ax.set_yticks(range(result.speeds.size), [f"{s:g}" for s in result.speeds])
        ax.set_xlabel("tau (s)")
        ax.set_ylabel("speed (m/s)")
        ax.set_title(title, fontsize=9)
        for (i, j), v in np.ndenumerate(values):
            if not np.isfinite(v):
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="//", color="C3", lw=0))
            ax.text(j, i, "fail" if not np.isfinite(v) else f"{v:.2g}", ha="center", va="center", fontsize=7,
                    bbox=dict(facecolor="white", alpha=0.7, linewidth=0, pad=1.5))  # readable on any colour
        return im

    margin = result.margin[np.isfinite(result.margin)]
    im = heat(axes[0], result.margin, "rightmost closed-loop root (1/s)", "viridis_r",
              Normalize(*(_span(margin) if margin.size else (-1.0, 0.0))))
    fig.colorbar(im, ax=axes[0], shrink=0.85, label="Re s (1/s)")
    error = result.error[np.isfinite(result.error) & (result.error > 0)]
    lo, hi = _span(error) if error.size else (1e-3, 1.0)
    norm = LogNorm(vmin=lo, vmax=hi)  # one scale for every amplitude: the panels are compared
    for k, a in enumerate(result.amplitudes):
        im = heat(axes[k + 1], result.error[:, :, k], f"max rel. nonlinear-linear diff\namplitude {a:g}",
                  "magma_r", norm)
    if result.amplitudes.size:
        fig.colorbar(im, ax=list(axes[1:]), shrink=0.85, label="max relative difference (dimensionless)")
    if reasons:
        fig.text(0.01, 0.01, "\n".join(reasons), fontsize=6.5, color="C3", va="bottom", ha="left")
        bottom = (0.12 * len(reasons) + 0.1) / height
        fig.get_layout_engine().set(rect=(0.0, bottom, 1.0, 1.0 - bottom))
    return fig


def _span(values: np.ndarray) -> tuple[float, float]:
    """(min, max) of ``values``, widened when all are equal (a colour scale needs a range)."""
    lo, hi = float(values.min()), float(values.max())
    if hi > lo:
        return lo, hi
    if lo > 0:
        return lo / 2, hi * 2
    d = 0.5 * abs(lo) or 1.0
    return lo - d, hi + d


def _failure_lines(result: "SweepResult") -> list[str]:
    """``speed, tau[, amplitude]: reason`` of every failed cell, wrapped for the figure."""
    lines = []
    for key, message in result.messages.items():
        speed, tau, stage = (key.split(",") + ["", ""])[:3]  # "speed,tau,design" or "speed,tau,amplitude"
        where = f"speed {speed} m/s, tau {tau} s, " + (stage if stage == "design" else f"amplitude {stage}")
        lines.extend(textwrap.wrap(f"failed at {where}: {message}", 160, subsequent_indent="    "))
    return lines
