"""The files ``auv-symbolic analyse`` writes (figures, ``margins.json``, ``report.md``) and the
margins / delay interval / sea-state section the demo's report shares with it. Every file goes
through the atomic writers of :mod:`auv_symbolic.io`, as the other commands' files do.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..analysis import frequency_response
from ..analysis.interval import CONFIRM_OFFSET
from ..io import atomic_savefigs, atomic_write_json, atomic_write_text, output_set
from ..plotting import new_figure
from ..plotting.analysis import plot_bode, plot_nyquist, plot_rms, plot_singular_values, plot_stability_chart

if TYPE_CHECKING:
    from .analyse import AnalyseResult, LoopAnalysis

#: the files an analysis writes besides its figures
ANALYSE_FILES = ("margins.json", "report.md")

#: the figures an analysis writes whatever its inputs (and ``nyquist_<input>.png`` per actuator)
ANALYSE_FIGURES = ("bode_open_loop.png", "bode_closed_loop.png", "singular_values.png", "stability_chart.png",
                   "rms.png")


def analyse_outputs(inputs: Sequence[str]) -> tuple[str, ...]:
    """Every file of an analysis's output set for a law on ``inputs`` (the actuator names)."""
    return ANALYSE_FIGURES + tuple(f"nyquist_{name}.png" for name in inputs) + ANALYSE_FILES

#: the Bode channels: (file, closed loop?, input, output)
BODE_CHANNELS = (("bode_open_loop.png", False, "delta_s", "theta"), ("bode_closed_loop.png", True, "M_ext", "theta"))

#: the singular-value plot: the heave and pitch wave loads to depth and pitch
SV_CHANNELS = (("Z_ext", "M_ext"), ("z_d", "theta"))


def _num(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}g}" if math.isfinite(v) else ("none" if math.isnan(v) else ("∞" if v > 0 else "-∞"))


def _deg(v: float) -> str:
    return f"{v:.1f}" if math.isfinite(v) else "-"


def loop_section(analysis: "LoopAnalysis", heading: str = "##") -> list[str]:
    """Markdown lines: the margins table, the delay interval and the sea-state statistics (a failed part
    says why)."""
    m, iv, st, ideal = analysis.margins, analysis.interval, analysis.statistics, analysis.statistics_ideal
    lines: list[str] = []
    for part, message in analysis.failures.items():
        lines += [f"**{part} could not be computed**: {message}", ""]
    if m is not None:
        lines += _margin_lines(m, heading)
    if iv is not None:
        lines += _interval_lines(iv, heading)
    if st is not None and ideal is not None:
        lines += _statistics_lines(analysis, heading)
    return lines


def _margin_lines(m, heading: str) -> list[str]:
    lines = [f"{heading} Stability margins (exact delayed loop, each actuator loop broken at the plant input)", "",
             "| loop | gain margin (lower, upper) | phase margin (deg) at (rad/s) | delay margin (s) | "
             "disk margin | disk: gain range, phase (deg) |", "| --- | --- | --- | ---: | ---: | --- |"]
    lo, hi = m.disk_gain_range(m.disk_margin)
    phase = m.disk_phase(m.disk_margin)
    for j, name in enumerate(m.input_names):
        gl, gu = float(m.gain_margin_lower[j]), float(m.gain_margin_upper[j])
        lines.append(f"| {name} | {_num(gl)}, {_num(gu)} | {_deg(float(m.phase_margin[j]))} at "
                     f"{_num(float(m.crossover_frequency[j]), 3)} | {_num(float(m.delay_margin[j]))} | "
                     f"{float(m.disk_margin[j]):.3g} | [{_num(float(lo[j]), 3)}, {_num(float(hi[j]), 3)}], "
                     f"±{_deg(float(phase[j]))} |")
    lines += ["", f"Multi-loop disk margin {m.disk_margin_multiloop:.3g} at {m.disk_margin_multiloop_frequency:.3g} "
              "rad/s. A gain margin of 0 (lower) or ∞ (upper) means no phase crossover: the gain can go to "
              "zero (or up without bound) before the loop goes unstable.", ""]
    return lines


def _interval_lines(iv, heading: str) -> list[str]:
    lines = [f"{heading} Delay interval: plant delays the fixed law tolerates", "",
              f"The law is designed for tau = {iv.tau_design:g} s and kept; the whole linearised vehicle's "
              f"delay varies. Stable for **{_num(iv.tau_min)} s < tau_p < {_num(iv.tau_max)} s**"
              + (f" (at tau_max a root crosses the imaginary axis at {iv.omega_max:.4g} rad/s)"
                 if math.isfinite(iv.omega_max) else "") + ".", ""]
    conf = iv.abscissa
    for key, end in (("min", iv.tau_min), ("max", iv.tau_max)):
        if f"inside_{key}" in conf:
            inside, outside = (1 + CONFIRM_OFFSET, 1 - CONFIRM_OFFSET) if key == "min" else (
                1 - CONFIRM_OFFSET, 1 + CONFIRM_OFFSET)
            lines += [f"Confirmed at tau_{key} by the characteristic roots: rightmost root "
                      f"{conf[f'inside_{key}']:.3g} 1/s at {inside * end:.5g} s (inside), "
                      f"{conf[f'outside_{key}']:+.3g} 1/s at {outside * end:.5g} s (outside); at the design "
                      f"delay {conf['design']:.3g} 1/s.", ""]
    if iv.structural_zero_states:
        lines += [f"States nothing reads ({', '.join(iv.structural_zero_states)}: each a root at 0 that no delay "
                  "moves) are left out of the stability test.", ""]
    return lines


def _statistics_lines(analysis: "LoopAnalysis", heading: str) -> list[str]:
    from ..plotting.analysis import signal_unit

    st, ideal = analysis.statistics, analysis.statistics_ideal
    lines = [f"{heading} Sea-state statistics (predicted, exact loop)", "",
              f"JONSWAP Hs = {analysis.sea.hs:g} m, Tp = {analysis.sea.tp:g} s, head seas, "
              f"{st.conditions['speed']:g} m/s at {st.conditions['depth']:g} m depth; variance "
              "= ∫ S(ω) |G(jω_e) H_w(ω) h|² dω through the package's wave-force map at the encounter frequency. "
              "Feedback only: a real sea does not give the law its exosystem state; the ideal feedforward is "
              "the limit of a law designed on an exosystem holding the whole sea.", "",
              "| signal | unit | std, feedback only | significant (4 std) | std, ideal feedforward | "
              "time at the limits (Gaussian) |", "| --- | --- | ---: | ---: | ---: | ---: |"]
    for k, name in enumerate(st.names):
        sat = ""
        if name in st.command_names:
            f = float(st.saturation_fraction[list(st.command_names).index(name)])
            sat = "-" if math.isnan(f) else f"{f:.2e}"
        lines.append(f"| {name} | {signal_unit(name)} | {st.std[k]:.4g} | {st.significant[k]:.4g} | "
                     f"{ideal.std[k]:.4g} | {sat} |")
    lines.append("")
    return lines


def analyse_figures(result: "AnalyseResult") -> dict[str, Any]:
    """The analysis's figures, by file name: the Bode plots (exact against Pade), the singular values,
    a Nyquist plot per actuator loop, the stability chart and the predicted-against-simulated RMS chart."""
    case, loop = result.case, result.loop
    lin, law, cfg = case.linear_full, case.law, case.config
    figs: dict[str, Any] = {}
    for name, closed, u, y in BODE_CHANNELS:
        if u in lin.input_names + lin.disturbance_names and y in lin.output_names:
            fig = plot_bode(lin, result.omega, law=law if closed else None, input=u, output=y,
                            pade_orders=result.pade_orders)
            fig.axes[0].set_title(f"{cfg.vehicle} at {cfg.speed:g} m/s, "
                                  f"{'closed loop' if closed else 'open loop (plant alone)'}: {u} -> {y}, "
                                  f"plant delay {lin.tau:g} s", fontsize=10)
            figs[name] = fig
    ins = [c for c in SV_CHANNELS[0] if c in lin.disturbance_names]
    outs = [c for c in SV_CHANNELS[1] if c in lin.output_names]
    if ins and outs:
        fig = plot_singular_values(lin, result.omega, law=law, inputs=ins, outputs=outs,
                                   pade_orders=result.pade_orders)
        fig.axes[0].set_title(f"closed loop, wave loads {', '.join(ins)} -> {', '.join(outs)}: singular values "
                              "(mixed units: scale-dependent)", fontsize=10)
        figs["singular_values.png"] = fig
    for name in loop.margins.input_names:
        figs[f"nyquist_{name}.png"] = nyquist_figure(lin, law, loop.margins, name)
    figs["stability_chart.png"] = stability_figure(result.chart, cfg.tau, cfg.vehicle)
    sim, nl = result.simulated, result.simulated_nonlinear
    fig = plot_rms(loop.statistics, None if sim is None else sim.as_mapping(),
                   spread=None if sim is None else dict(zip(sim.names, sim.spread.tolist())),
                   nonlinear=None if nl is None else nl.as_mapping(),
                   nonlinear_spread=None if nl is None else dict(zip(nl.names, nl.spread.tolist())))
    what = "".join(f", {e.runs} {e.plant}-plant runs" for e in (sim, nl) if e is not None)
    if what:
        what += f" of {(sim or nl).run_time:g} s, {(sim or nl).components} harmonics each"
    fig.axes[0].set_title(f"std in JONSWAP Hs = {cfg.hs:g} m, Tp = {cfg.tp:g} s, head seas, {cfg.speed:g} m/s: "
                          f"predicted (feedback only){what}", fontsize=9)
    figs["rms.png"] = fig
    return figs


def stability_figure(chart, tau_design: float, vehicle: str):
    """The stability chart: the rightmost closed-loop root against the plant's delay, one line per speed
    with its interval's ends marked (left), and as a heat map over delay x speed (right)."""
    ok = [k for k, iv in enumerate(chart.intervals) if iv is not None]
    fig, (lines, heat) = new_figure(1, 2, figsize=(13.0, 5.0))
    for c, k in enumerate(ok):
        iv = chart.intervals[k]
        lines.plot(chart.taus, chart.abscissa[k], color=f"C{c}", lw=1.5,
                   label=f"{chart.speeds[k]:g} m/s: stable for {_num(iv.tau_min)} < tau_p < {_num(iv.tau_max)} s")
        for end in (iv.tau_min, iv.tau_max):
            if 0.0 < end <= chart.taus.max():
                lines.plot([end], [0.0], "o", color=f"C{c}", ms=6, mfc="none")
    for U, message in chart.failures.items():
        lines.plot([], [], " ", label=f"{U:g} m/s: failed ({message[:60]}...)")
    lines.axhline(0.0, color="k", lw=0.8)
    lines.axvline(tau_design, color="0.4", ls="--", lw=1.0, label=f"design delay {tau_design:g} s")
    lines.set_xlabel("plant delay tau_p (s)")
    lines.set_ylabel("rightmost closed-loop root, max Re s (1/s)")
    lines.set_title(f"linearised {vehicle}, law designed at each speed for tau = {tau_design:g} s", fontsize=10)
    lines.grid(True, alpha=0.3)
    lines.legend(fontsize=7, loc="upper left")
    if len(ok) >= 2:
        plot_stability_chart(chart.taus, chart.abscissa[ok], speeds=chart.speeds[ok],
                             intervals=[chart.intervals[k] for k in ok], tau_design=tau_design, ax=heat)
        heat.set_title("the same over delay x speed (rows: the speeds computed; black: Re s = 0)", fontsize=10)
    else:
        heat.set_axis_off()
        heat.text(0.5, 0.5, "a heat map needs two speeds or more", ha="center", va="center")
    return fig


def nyquist_figure(model, law, margins, loop: str):
    """Nyquist plot of one actuator loop: the whole curve, and the region around -1 and the unit circle."""
    fig, (whole, near) = new_figure(1, 2, figsize=(12.0, 6.0))
    plot_nyquist(model, law, margins=margins, inputs=[loop], ax=whole)
    plot_nyquist(model, law, margins=margins, inputs=[loop], ax=near)
    near.set_xlim(-2.5, 1.5)
    near.set_ylim(-2.0, 2.0)
    near.get_legend().remove()
    whole.set_title(f"loop at {loop} (the other loops closed), exact delays", fontsize=10)
    near.set_title("around -1 and the unit circle", fontsize=10)
    return fig


def pade_errors(result: "AnalyseResult") -> list[tuple[str, int, float, float, float]]:
    """``(channel, order, max |H_N - H| / max |H|, max |H_N - H| / |H|, the frequency of that max)`` of each
    Pade approximant over the plots' band (the first as the Bode plot's legend gives it)."""
    lin, law = result.case.linear_full, result.case.law
    rows = []
    for _, closed, u, y in BODE_CHANNELS:
        if u not in lin.input_names + lin.disturbance_names or y not in lin.output_names:
            continue
        kw = dict(law=law if closed else None, inputs=[u], outputs=[y])
        exact = frequency_response(lin, result.omega, **kw).H[0, 0]
        for N in result.pade_orders:
            approx = frequency_response(lin, result.omega, pade_order=N, **kw).H[0, 0]
            pointwise = np.abs(approx - exact) / np.abs(exact)
            k = int(np.argmax(pointwise))
            rows.append((f"{'closed' if closed else 'open'} loop {u} -> {y}", N,
                         float(np.max(np.abs(approx - exact)) / np.max(np.abs(exact))), float(pointwise[k]),
                         float(result.omega[k])))
    return rows


def analyse_summary(result: "AnalyseResult") -> dict[str, Any]:
    """What ``margins.json`` holds (arrays as numpy; JSON through ``io.to_jsonable``)."""
    case = result.case
    out = {"config": case.config.to_dict(), **result.loop.to_dict(),
           "delay_interval_subsystem": result.interval_subsystem.to_dict(),
           "stability_chart": result.chart.to_dict(),
           "pade_error": [{"channel": c, "order": N, "max_error_over_peak": e, "max_pointwise_relative_error": p,
                           "at_rad_s": w} for c, N, e, p, w in pade_errors(result)],
           "wall_times_s": dict(result.timings)}
    if result.simulated is not None:
        out["sea_state"]["simulated"] = result.simulated.to_dict()
    if result.simulated_nonlinear is not None:
        out["sea_state"]["simulated_nonlinear"] = result.simulated_nonlinear.to_dict()
    return out


def simulated_lines(st, sim, nl) -> list[str]:
    """Markdown lines: the predicted standard deviations against the linear-plant ensemble (within its
    Monte Carlo standard error) and the nonlinear-plant ensemble beside it."""
    sets = [e for e in (sim, nl) if e is not None]
    if not sets:
        return []
    ref = sets[0]
    lines = ["## Predicted against simulated", "",
             "Ensembles of the closed loop under the feedback-only law, each run in its own draw of the sea "
             f"({ref.components} harmonics, its own seed: frequencies in their bins and phases), averaged over "
             f"{ref.run_time:g} s after {ref.settle:g} s, step {ref.step:g} s: "
             + ", ".join(f"{e.runs} runs of the {e.plant} plant ({e.wall_time:.0f} s)" for e in sets) + ". "
             "Simulated std = sqrt(mean_k v_k), v_k the variance of run k over its window. Standard error (se): "
             "the runs are independent, so the mean of v_k has the standard error sd(v_k)/sqrt(N) (central limit "
             "theorem, sd measured from the runs); the square root halves it relatively (delta method): "
             "se/std = sd(v_k) / (2 sqrt(N) mean(v_k)). It holds every source of run-to-run scatter (the finite "
             "window, the sea's discretisation). The linear plant must agree within 3 se; the nonlinear "
             "plant's difference is the measured effect of the nonlinearity (and of the actuator limits).", ""]
    head = "| signal | unit | predicted std |"
    rule = "| --- | --- | ---: |"
    for e in sets:
        head += f" {e.plant} plant std | se | difference | in se |"
        rule += " ---: | ---: | ---: | ---: |"
    lines += [head, rule]
    from ..plotting.analysis import signal_unit

    for k, name in enumerate(ref.names):
        p = float(st[name])
        row = f"| {name} | {signal_unit(name)} | {p:.4g} |"
        for e in sets:
            d = float(e.std[k]) / p - 1.0
            row += f" {float(e.std[k]):.4g} | {100 * float(e.spread[k]):.2f} % | {100 * d:+.2f} % | " \
                   f"{d / float(e.spread[k]):+.1f} |"
        lines.append(row)
    return lines + ["", "![rms](rms.png)", ""]


def analyse_report(result: "AnalyseResult", figures: Sequence[str]) -> str:
    """``report.md`` of an analysis: the numbers and the figures (by file name)."""
    case, loop, cfg = result.case, result.loop, result.case.config
    sub = result.interval_subsystem
    lines = [f"# auv_symbolic analyse: {cfg.vehicle} at {cfg.speed:g} m/s, {cfg.depth:g} m depth", "",
             f"State delay tau = {cfg.tau:g} s on {', '.join(cfg.delay_terms)}; the law designed on "
             f"{', '.join(case.linear.state_names)} with {', '.join(case.linear.input_names)} (as the demo does) "
             "acts by name on the whole linearised vehicle. Everything below is computed on the exact delayed "
             "loop (no Pade approximation) unless it says Pade.", ""]
    lines += loop_section(loop)
    lines += [f"The law's subsystem alone ({', '.join(case.linear.state_names)}) tolerates "
              f"{_num(sub.tau_min)} s < tau_p < {_num(sub.tau_max)} s"
              + (f" (crossing at {sub.omega_max:.4g} rad/s)" if math.isfinite(sub.omega_max) else "")
              + ("; the rest of the vehicle limits the delay first." if sub.tau_max > loop.interval.tau_max
                 else "."), ""]
    lines += simulated_lines(loop.statistics, result.simulated, result.simulated_nonlinear)
    lines += ["## Frequency responses: the exact delay against Pade approximants", "",
              "Over 0.01-100 rad/s: the largest error relative to the response's peak (as in the plots' legends), "
              "and the largest relative to the response at the same frequency (where the response is small, "
              "the approximant's phase error at high omega tau shows).", "",
              "| channel | Pade order | max error / peak | max pointwise relative error | at (rad/s) |",
              "| --- | ---: | ---: | ---: | ---: |"]
    lines += [f"| {c} | {N} | {e:.2e} | {p:.2e} | {w:.3g} |" for c, N, e, p, w in pade_errors(result)]
    lines += [""] + [f"![{name}]({name})" for name in figures if name.startswith(("bode", "singular"))] + [""]
    lines += ["## Nyquist plots", ""] + [f"![{name}]({name})" for name in figures if name.startswith("nyquist")]
    chart = result.chart
    lines += ["", "## Stability chart", "",
              f"At each speed ({', '.join(f'{U:g}' for U in chart.speeds)} m/s) the case is set up again and its "
              f"law designed for tau = {cfg.tau:g} s; the plant's delay then varies.", "",
              "| speed (m/s) | tau_min (s) | tau_max (s) | crossing (rad/s) |", "| ---: | ---: | ---: | ---: |"]
    for U, iv in zip(chart.speeds, chart.intervals):
        if iv is None:
            lines.append(f"| {U:g} | failed: {chart.failures.get(float(U), '')} | | |")
        else:
            lines.append(f"| {U:g} | {_num(iv.tau_min)} | {_num(iv.tau_max)} | {_num(iv.omega_max)} |")
    lines += ["", "![stability chart](stability_chart.png)", "", "## Wall times (s)", "",
              "| step | s |", "| --- | ---: |"] + [f"| {k} | {v:.2f} |" for k, v in result.timings.items()]
    lines += ["", "Files: " + ", ".join(sorted(figures) + list(ANALYSE_FILES)), ""]
    return "\n".join(lines)


def write_analyse_outputs(result: "AnalyseResult", out_dir) -> list[Path]:
    """Write the figures, ``margins.json`` and ``report.md`` as one output set that replaces ``out_dir``
    whole (:func:`auv_symbolic.io.output_set`); the files written, figures first.

    Raises
    ------
    OutputError
        If ``out_dir`` cannot be created or written, or holds files of no output set.
    """
    figures = analyse_figures(result)
    with output_set(out_dir, "analyse", analyse_outputs(result.case.law.input_names)) as out:
        atomic_savefigs([(fig, out.path(name)) for name, fig in figures.items()])
        atomic_write_json(out.path("margins.json"), analyse_summary(result))
        atomic_write_text(out.path("report.md"), analyse_report(result, list(figures)))
    return out.written
