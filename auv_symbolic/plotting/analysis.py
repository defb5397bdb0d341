"""Figures of the exact loop analysis (:mod:`auv_symbolic.analysis`): Bode and
singular-value plots (exact delay against Pade approximants), a Nyquist plot
per actuator loop, the stability chart over the plant delay, and the
predicted-against-simulated RMS bar chart. Each function takes an optional
``ax`` and returns the Figure; no pyplot state is touched.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..analysis import closed_loop_roots, frequency_response, loop_margins, open_loop_roots
from ..analysis.loop import wire_law
from ..analysis.margins import loop_at_a_time, loop_grid, loop_transfer
from ._figure import new_figure

__all__ = ["plot_bode", "plot_singular_values", "plot_nyquist", "plot_stability_chart", "plot_rms", "signal_unit"]

#: units of the 6-DOF state, input and disturbance names (deviation coordinates)
_UNITS = {"x_n": "m", "y_e": "m", "z_d": "m", "phi": "rad", "theta": "rad", "psi": "rad", "u": "m/s", "v": "m/s",
          "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s", "delta_r": "rad", "delta_s": "rad",
          "delta_bp": "rad", "delta_bs": "rad", "n_rpm": "rpm", "X_ext": "N", "Y_ext": "N", "Z_ext": "N",
          "K_ext": "N m", "M_ext": "N m", "N_ext": "N m", "current_n": "m/s", "current_e": "m/s",
          "current_d": "m/s"}


def signal_unit(name: str) -> str:
    """The unit of a 6-DOF signal name (``"z_d"`` -> ``"m"``); ``"-"`` for names without one.

    Examples
    --------
    >>> signal_unit("theta"), signal_unit("y1")
    ('rad', '-')
    """
    return _UNITS.get(name, "-")


def _pair_axes(ax, figsize):
    if ax is None:
        fig, axes = new_figure(2, 1, figsize=figsize, sharex=True)
        return fig, axes
    axes = tuple(ax)
    return axes[0].figure, axes


def _responses(model, omega, law, output, input, pade_orders, feedforward):
    kw = dict(law=law, inputs=[input], outputs=[output])
    if law is not None:
        kw["feedforward"] = feedforward
    exact = frequency_response(model, omega, **kw)
    pade = [(N, frequency_response(model, omega, pade_order=N, **kw)) for N in pade_orders]
    return exact, pade


def plot_bode(model, omega, *, law=None, output: str | None = None, input: str | None = None,
              pade_orders: Sequence[int] = (2, 4), feedforward: str = "none", ax=None):
    """Bode plot of one channel: the exact delayed response against Pade approximants of the plant delay.

    Parameters
    ----------
    model : LinearDelayModel
    omega : (F,) array_like
        Frequencies (rad/s), > 0.
    law : SuppressionLaw, optional
        Closes the loop (see :func:`auv_symbolic.analysis.frequency_response`).
    output, input : str, optional
        The channel; the first output and the first input by default.
    pade_orders : sequence of int
        Orders of the Pade approximants drawn for comparison (the plant's
        ``e^{-s tau}``; the law's memory term stays exact).
    feedforward : str
        Passed on with a law.
    ax : pair of matplotlib Axes, optional
        (magnitude, phase).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> from auv_symbolic.examples import liu2022
    >>> fig = plot_bode(liu2022.model(), np.logspace(-1, 2, 300), law=liu2022.design(), input="w1")
    """
    out_names = tuple(model.output_names) + (tuple(law.input_names) if law is not None else ())
    output = out_names[0] if output is None else output
    input = (tuple(model.input_names) + tuple(model.disturbance_names))[0] if input is None else input
    exact, pade = _responses(model, omega, law, output, input, pade_orders, feedforward)
    fig, (am, ap) = _pair_axes(ax, (7.0, 5.5))
    w = exact.omega
    am.semilogx(w, exact.magnitude_db()[0, 0], color="k", lw=2.0, label="exact delay")
    ap.semilogx(w, exact.phase()[0, 0], color="k", lw=2.0)
    for k, (N, fr) in enumerate(pade):
        err = np.abs(fr.H[0, 0] - exact.H[0, 0]).max() / np.abs(exact.H[0, 0]).max()
        am.semilogx(w, fr.magnitude_db()[0, 0], ls="--", color=f"C{k}",
                    label=f"Pade order {N} (max rel. error {err:.1e})")
        ap.semilogx(w, fr.phase()[0, 0], ls="--", color=f"C{k}")
    units = (signal_unit(output), signal_unit(input))
    ref = "dB" if units == ("-", "-") else f"dB re 1 {units[0]} / {units[1]}"
    am.set_ylabel(f"|{output} / {input}| ({ref})")
    ap.set_ylabel("phase (deg)")
    ap.set_xlabel("frequency (rad/s)")
    kind = "closed loop" if law is not None else "open loop"
    am.set_title(f"{kind}: {input} -> {output}, plant delay {model.tau:g} s")
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    am.legend(fontsize=8, loc="best")
    return fig


def plot_singular_values(model, omega, *, law=None, inputs: Sequence[str] | None = None,
                         outputs: Sequence[str] | None = None, pade_orders: Sequence[int] = (2, 4),
                         feedforward: str = "none", ax=None):
    """Largest and smallest singular values of a MIMO response, exact against Pade approximants.

    The channels should share units (e.g. all actuator inputs, or all forces) for the singular
    values to mean something; the axis label says which.

    Parameters
    ----------
    model : LinearDelayModel
        The delayed linear model.
    omega : (F,) array_like
        Frequencies (rad/s), finite and positive.
    law : SuppressionLaw, optional
        Close the loop with it (as :func:`~auv_symbolic.analysis.frequency_response`).
    inputs, outputs : sequence of str, optional
        Channels by name (default: every actuator input, every output).
    pade_orders : sequence of int
        Orders of the Pade approximants of ``e^{-s tau}`` drawn beside the exact response.
    feedforward : str
        As for :func:`~auv_symbolic.analysis.frequency_response`.
    ax : matplotlib Axes, optional
        Draw into it instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> from auv_symbolic.examples import liu2022
    >>> fig = plot_singular_values(liu2022.model(), np.logspace(-1, 2, 200), inputs=["w1", "w2"])
    """
    kw = dict(law=law, inputs=inputs, outputs=outputs)
    if law is not None:
        kw["feedforward"] = feedforward
    exact = frequency_response(model, omega, **kw)
    if ax is None:
        fig, ax = new_figure(figsize=(7.0, 4.5))
    else:
        fig = ax.figure
    w = exact.omega
    sv = exact.singular_values()
    with np.errstate(divide="ignore"):
        ax.semilogx(w, 20 * np.log10(sv[0]), color="k", lw=2.0, label="exact: largest")
        if sv.shape[0] > 1:
            ax.semilogx(w, 20 * np.log10(sv[-1]), color="k", lw=1.2, label="exact: smallest")
        for k, N in enumerate(pade_orders):
            svp = frequency_response(model, omega, pade_order=N, **kw).singular_values()
            ax.semilogx(w, 20 * np.log10(svp[0]), ls="--", color=f"C{k}", label=f"Pade order {N}")
            if sv.shape[0] > 1:
                ax.semilogx(w, 20 * np.log10(svp[-1]), ls=":", color=f"C{k}")
    units = sorted({signal_unit(n) for n in exact.input_names})
    out_units = sorted({signal_unit(n) for n in exact.output_names})
    ax.set_xlabel("frequency (rad/s)")
    pair = ("|".join(out_units), "|".join(units))
    ax.set_ylabel("singular value (dB)" if pair == ("-", "-") else f"singular value (dB re 1 {pair[0]} / {pair[1]})")
    ax.set_title(f"{', '.join(exact.input_names)} -> {', '.join(exact.output_names)}"
                 + (" (closed loop)" if law is not None else " (open loop)"))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def _disk_boundary(alpha: float, n: int = 400) -> np.ndarray:
    """Boundary of the loop values l for which ``-1/l`` lies in the balanced disk ``D(alpha, 0)``."""
    delta = alpha * np.exp(1j * np.linspace(0.0, 2 * np.pi, n))
    f = (1 + 0.5 * delta) / (1 - 0.5 * delta)
    return -1.0 / f


def plot_nyquist(model, law, *, omega=None, margins=None, ax=None):
    """Nyquist plot of each actuator loop (loop-at-a-time, the other loops closed), exact delays.

    The critical point -1, the unit circle, the gain and phase crossovers, and the
    region the balanced disk margin keeps the curve out of (shaded) are marked.

    Parameters
    ----------
    model : LinearDelayModel
    law : SuppressionLaw
    omega : array_like, optional
        Frequencies (rad/s); by default the margins' grid up to 1e3 rad/s (log-spaced, plus
        points through every lightly damped resonance).
    margins : LoopMargins, optional
        From :func:`auv_symbolic.analysis.loop_margins` (computed when omitted).
    ax : matplotlib Axes, optional

    Examples
    --------
    >>> from auv_symbolic.examples import liu2022
    >>> fig = plot_nyquist(liu2022.model(), liu2022.design())
    """
    margins = loop_margins(model, law) if margins is None else margins
    wiring = wire_law(model, law, "plot_nyquist")
    if omega is None:
        roots = np.concatenate([closed_loop_roots(model, law, right_of=-1.0).roots, open_loop_roots(model)])
        omega = np.unique(np.concatenate([np.geomspace(1e-3, 1e3, 3000), loop_grid(wiring, 1e3, roots)]))
    omega = np.asarray(omega, dtype=float)
    ell = loop_at_a_time(loop_transfer(wiring, 1j * omega))
    if ax is None:
        fig, ax = new_figure(figsize=(6.5, 6.0))
    else:
        fig = ax.figure
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.75", lw=0.8, label="|l| = 1")
    for j, name in enumerate(wiring.command_names):
        c = f"C{j}"
        ax.plot(ell[:, j].real, ell[:, j].imag, color=c, lw=1.5, label=f"loop at {name}")
        ax.plot(ell[:, j].real, -ell[:, j].imag, color=c, lw=0.8, ls="--")
        alpha = float(margins.disk_margin[j])
        region = _disk_boundary(alpha)
        ax.fill(region.real, region.imag, color=c, alpha=0.15,
                label=f"disk margin {alpha:.3g} at {name}: excluded region")
        gc = margins.gain_crossovers[j]
        if gc.size:
            lg = loop_at_a_time(loop_transfer(wiring, 1j * gc))[:, j]
            ax.plot(lg.real, lg.imag, "o", color=c, ms=6, mfc="none")
        pc = margins.phase_crossovers[j]
        if pc.size:
            lp = loop_at_a_time(loop_transfer(wiring, 1j * np.maximum(pc, 1e-12)))[:, j]
            ax.plot(lp.real, lp.imag, "s", color=c, ms=6, mfc="none")
    ax.plot([-1.0], [0.0], "r+", ms=14, mew=2, label="-1")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("Re l(j omega) (-)")
    ax.set_ylabel("Im l(j omega) (-)")
    ax.set_title("Nyquist plot of each actuator loop, exact delays")
    ax.plot([], [], "ko", mfc="none", label="gain crossovers")
    ax.plot([], [], "ks", mfc="none", label="phase crossovers")
    ax.plot([], [], "k--", lw=0.8, label="omega < 0")
    lim = max(2.5, min(10.0, 1.2 * float(np.nanmax(np.abs(ell[omega >= omega.min() * 10])))))
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return fig


def plot_stability_chart(plant_taus, abscissa, *, speeds=None, intervals=None, tau_design: float | None = None,
                         ax=None):
    """Rightmost closed-loop root against the plant delay (and speed), with the stable interval marked.

    Parameters
    ----------
    plant_taus : (T,) array_like
        Plant delays (s).
    abscissa : (T,) or (S, T) array_like
        Spectral abscissa (1/s) at each delay (and speed), e.g. from
        :func:`auv_symbolic.analysis.abscissa_over_delay`.
    speeds : (S,) array_like, optional
        Speeds (m/s) of the rows of a 2-D ``abscissa``: a heat map.
    intervals : DelayInterval or sequence of DelayInterval, optional
        One per speed (or one): its ends are marked.
    tau_design : float, optional
        The law's delay (s), marked.
    ax : matplotlib Axes, optional

    Examples
    --------
    >>> import numpy as np
    >>> fig = plot_stability_chart(np.linspace(0, 1, 5), [-2, -1, -0.5, -0.1, 0.1], tau_design=0.1)
    """
    taus = np.asarray(plant_taus, dtype=float)
    ab = np.asarray(abscissa, dtype=float)
    if ax is None:
        fig, ax = new_figure(figsize=(7.0, 4.5))
    else:
        fig = ax.figure
    if intervals is not None and not isinstance(intervals, (list, tuple)):
        intervals = [intervals]
    if speeds is None:
        ax.plot(taus, ab, color="k", lw=1.5, label="rightmost closed-loop root")
        ax.axhline(0.0, color="r", lw=0.8)
        if intervals:
            iv = intervals[0]
            hi = iv.tau_max if np.isfinite(iv.tau_max) else taus.max()
            ax.axvspan(iv.tau_min, hi, color="C2", alpha=0.15,
                       label=f"stable interval ({iv.tau_min:.4g}, {iv.tau_max:.4g}) s")
            for end, w in ((iv.tau_min, iv.omega_min), (iv.tau_max, iv.omega_max)):
                if np.isfinite(w):
                    ax.axvline(end, color="C2", ls="--", lw=1.0)
                    ax.annotate(f"{end:.4g} s\n{w:.3g} rad/s", (end, 0.0), textcoords="offset points",
                                xytext=(4, -26), fontsize=8, color="C2")
        ax.set_ylabel("max Re s (1/s)")
    else:
        sp = np.asarray(speeds, dtype=float)
        lim = float(np.nanmax(np.abs(ab))) or 1.0
        mesh = ax.pcolormesh(taus, sp, ab, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="nearest")
        ax.contour(taus, sp, ab, levels=[0.0], colors="k", linewidths=1.5)
        fig.colorbar(mesh, ax=ax, label="max Re s (1/s)")
        if intervals:
            top = float(taus.max())
            for k, (iv, U) in enumerate(zip(intervals, sp)):
                hi = min(iv.tau_max, top)
                ax.plot([iv.tau_min, hi], [U, U], color="k", lw=1.0, label="stable interval" if k == 0 else None)
                ends = [t for t in (iv.tau_min, iv.tau_max) if 0.0 < t <= top]
                ax.plot(ends, [U] * len(ends), "k|", ms=12, mew=2)
                if iv.tau_max > top:
                    ax.annotate(f"{iv.tau_max:.3g} s", (top, U), textcoords="offset points", xytext=(-4, 4),
                                ha="right", fontsize=7)
            ax.set_xlim(float(taus.min()), top)
        ax.set_ylabel("speed (m/s)")
    if tau_design is not None:
        ax.axvline(tau_design, color="C1", lw=1.2, label=f"design delay {tau_design:g} s")
    ax.set_xlabel("plant delay tau_p (s)")
    ax.set_title("stability chart: the law fixed, the plant's delay varied")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def plot_rms(predicted, simulated: Mapping[str, float] | None = None, *, names: Sequence[str] | None = None,
             spread: Mapping[str, float] | None = None, ax=None):
    """Predicted standard deviations (a ResponseStatistics) against simulated ones, per signal.

    Bars on a log scale (the signals have different units, given under each name).

    Parameters
    ----------
    predicted : ResponseStatistics
    simulated : mapping of name -> std, optional
    names : sequence of str, optional
        Signals to show (all of ``predicted`` by default).
    spread : mapping of name -> relative error, optional
        Error bars on the simulated values (e.g. the Monte Carlo spread).
    ax : matplotlib Axes, optional

    Examples
    --------
    >>> fig = plot_rms(stats, {"z_d": 0.12, "theta": 0.023})   # doctest: +SKIP
    """
    names = list(predicted.names if names is None else names)
    pred = np.array([predicted[n] for n in names])
    if ax is None:
        fig, ax = new_figure(figsize=(max(5.0, 1.1 * len(names) + 2.0), 4.5))
    else:
        fig = ax.figure
    x = np.arange(len(names))
    width = 0.38 if simulated else 0.6
    ax.bar(x - (width / 2 if simulated else 0.0), pred, width, color="C0", label="predicted (exact loop)")
    if simulated:
        sim = np.array([simulated.get(n, np.nan) for n in names], dtype=float)
        err = None if spread is None else np.array([spread.get(n, 0.0) for n in names]) * sim
        ax.bar(x + width / 2, sim, width, color="C1", yerr=err, capsize=3,
               label="simulated" + (" (error bar: spread)" if spread is not None else ""))
        for k in range(len(names)):
            if np.isfinite(sim[k]):
                ax.annotate(f"{100 * (sim[k] / pred[k] - 1):+.1f} %", (x[k] + width / 2, sim[k]),
                            textcoords="offset points", xytext=(0, 3), ha="center", fontsize=7)
    ax.set_yscale("log")
    values = np.concatenate([pred, sim[np.isfinite(sim)]]) if simulated else pred
    values = values[values > 0]
    if values.size:
        ax.set_ylim(values.min() / 10.0, values.max() * 2.0)   # bars a decade tall at least: no truncated base
    ax.set_xticks(x)
    ax.set_xticklabels([f"{n}\n({signal_unit(n)})" for n in names])
    ax.set_ylabel("standard deviation (signal's unit, log scale)")
    cond = getattr(predicted, "conditions", {}) or {}
    spec = cond.get("spectrum_parameters", {})
    ax.set_title(f"{cond.get('spectrum', 'sea')} {', '.join(f'{k}={v:g}' for k, v in spec.items())}; "
                 f"speed {cond.get('speed', float('nan')):g} m/s, depth {cond.get('depth', float('nan')):g} m")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig
