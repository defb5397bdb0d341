"""The files the demo and the sweep write: the figures, ``results.json``,
``matrices.npz`` and ``report.md`` of a demo; ``sweep.json``, ``sweep.npz`` and
``sweep.png`` of a sweep. Each command's files are one output set
(:func:`auv_symbolic.io.output_set`): written into a temporary sibling of the
output directory and moved into its place whole at the end, so the directory
holds either the previous set or the new one, never a mix, whatever
interrupts the run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..io import (atomic_save_npz, atomic_savefig, atomic_savefigs, atomic_write_json, atomic_write_text,
                  output_set)
from ..law_files import LAW_AXES, LAW_ROLES
from ..linear.files import AXES, ROLES
from .analyse_report import loop_section
from .case import closed_loop_margin
from .figures import demo_figures, plot_sweep
from .manoeuvres import manoeuvre_report

if TYPE_CHECKING:
    from .demo import DemoResult
    from .sweep import SweepResult

#: the files a demo writes besides its figures
DEMO_FILES = ("results.json", "matrices.npz", "margins.json", "report.md")

#: the figures a demo writes (decay.png only when the disturbance-off run was made)
DEMO_FIGURES = ("responses.png", "roots.png", "amplitude_sweep.png", "waves.png", "decay.png")

#: every file of a demo's output set
DEMO_OUTPUTS = DEMO_FIGURES + DEMO_FILES

#: the files a sweep writes
SWEEP_FILES = ("sweep.json", "sweep.npz", "sweep.png")


def _fmt_matrix(M, digits: int = 4) -> str:
    M = np.atleast_2d(np.asarray(M))
    rows = [" ".join(f"{v:.{digits}g}" for v in row) for row in M]
    return "[" + ";\n ".join(rows) + "]"


def _complex_list(values) -> str:
    return ", ".join(f"{complex(v).real:.4g}{complex(v).imag:+.4g}j" for v in np.asarray(values).ravel())


def demo_results(result: "DemoResult") -> dict[str, Any]:
    """Machine-readable summary of a demo (what ``results.json`` holds; arrays as numpy)."""
    case = result.case
    law, dfree, lin = case.law, case.delay_free_model, case.linear
    decay = {k: v for k, v in result.decay.items() if k != "trajectory"}
    return {
        "config": case.config.to_dict(),
        "model": {"name": case.model.name, "model_id": case.model.model_id, "tau": case.model.tau,
                  "delay_terms": list(case.config.delay_terms)},
        "trim": case.op.to_dict(),
        "subsystem": {"states": list(lin.state_names), "inputs": list(lin.input_names),
                      "disturbances": list(lin.disturbance_names)},
        "open_loop": {
            "eig_A0_plus_A1": np.linalg.eigvals(lin.A0 + lin.A1),
            "characteristic_roots": np.asarray(result.roots.roots),
            "vehicle_characteristic_roots": np.asarray(result.vehicle_roots.roots),
        },
        "delay_free": {"A": dfree.A, "eig_A": np.linalg.eigvals(dfree.A), "residual": dfree.residual,
                       "iterations": dfree.iterations, "method": dfree.method},
        "law": {"P": law.P, "P1": law.P1, "K": law.K, "K_w": law.K_w,
                "closed_loop_eigenvalues": law.closed_loop_eigenvalues,
                "uncontrolled_roots": law.uncontrolled_roots,
                "rightmost_closed_loop_root": closed_loop_margin(law, lin)},
        "costs": result.costs,
        "comparison": result.comparison.to_dict(),
        "subsystem_truncation": result.truncation.to_dict(),
        "amplitude_sweep": result.sweep.to_dict(),
        "disturbance_off": decay,
        "simulation_counters": {k: dict(v.counters) for k, v in result.trajectories.items()},
        "wall_times_s": dict(result.timings),
        **({"manoeuvres": result.manoeuvres.to_dict()} if result.manoeuvres is not None else {}),
    }


def demo_report(result: "DemoResult", figures: Sequence[str]) -> str:
    """``report.md`` of a demo: the figures (by file name) and the numbers."""
    case = result.case
    cfg, law, op, lin, dfree = case.config, case.law, case.op, case.linear, case.delay_free_model
    sweep, decay = result.sweep, result.decay
    sat = sweep.extra.get("saturated_fraction", [])
    remainders = sweep.extra.get("nonlinear_remainder_by_term", [])
    lines = [
        f"# auv_symbolic demo: {cfg.vehicle} at {cfg.speed:g} m/s",
        "",
        f"State delay tau = {cfg.tau:g} s on the terms: {', '.join(cfg.delay_terms)}. "
        f"Law designed on the subsystem {', '.join(lin.state_names)} with input(s) {', '.join(lin.input_names)} "
        f"against a JONSWAP sea (Hs = {cfg.hs:g} m, Tp = {cfg.tp:g} s, {cfg.n_components} harmonics, "
        f"depth {cfg.depth:g} m).",
        "",
        "## Trim (straight and level)",
        "",
        "| quantity | value |", "| --- | ---: |",
    ]
    for name, value in zip(op.input_names, op.u):
        lines.append(f"| {name} | {value:.6g} |")
    lines += [f"| trim residual | {op.residual:.3g} |", f"| solver status | {op.status} |", ""]
    lines += [
        "## Spectrum",
        "",
        f"- eig(A0 + A1) (no delay): {_complex_list(np.linalg.eigvals(lin.A0 + lin.A1))}",
        f"- rightmost characteristic roots of the delay system: {_complex_list(result.roots.roots[:8])}",
        f"- eig(A), A = A0 + expm(-tau A) A1 (residual {dfree.residual:.2g}, "
        f"{dfree.iterations} iterations, {dfree.method}): "
        f"{_complex_list(np.linalg.eigvals(dfree.A))}",
        f"- closed loop eig(A - BK): {_complex_list(law.closed_loop_eigenvalues)}",
        f"- roots the law cannot move (uncontrolled): {_complex_list(law.uncontrolled_roots) or 'none'}",
        f"- rightmost roots of the whole vehicle's delay system (all states but x_n, y_e, psi; "
        f"the law acts on the subsystem only): {_complex_list(result.vehicle_roots.roots[:6])}",
        "",
        "![roots](roots.png)",
        "",
        "## Law",
        "",
        "```", f"P  = {_fmt_matrix(law.P)}", f"P1 = {_fmt_matrix(law.P1)}", f"K  = {_fmt_matrix(law.K)}",
        f"K_w = {_fmt_matrix(law.K_w)}", "```", "",
        "## Costs", "",
        "| index | value |", "| --- | ---: |",
    ]
    lines += [f"| {k} | {v:.6g} |" for k, v in result.costs.items()]
    lines += [
        "",
        "The simulated average is over the second half of the run; the analytic value is the limit of "
        "eq. (22) (infinite window), so they differ by the finite-window error of a quasi-periodic signal.",
        "",
        "## Linear against nonlinear",
        "",
        "![responses](responses.png)",
        "",
        "The law is designed on the subsystem and applied, by name, to the whole vehicle. "
        "Differences of the nonlinear closed loop from the linearised whole vehicle, at the nominal sea:",
        "",
        result.comparison.table(),
        "",
        "What designing on the subsystem leaves out (the subsystem's own linear response against the "
        "linearised whole vehicle, both under the law; a first-order effect of the couplings through "
        "the other states):",
        "",
        result.truncation.table(),
        "",
        f"Amplitude sweep (scale of the wave state): fitted log-log slope **{sweep.slope:.3f}** over "
        f"{sweep.fit_range[0]:g}–{sweep.fit_range[1]:g} (2 expected for a smooth plant).",
        "",
        "| amplitude | max normalised diff | worst signal | max rel diff | time at fin limit | "
        "largest nonlinear remainder (m/s² or rad/s²) |",
        "| ---: | ---: | --- | ---: | ---: | --- |",
    ]
    for k, a in enumerate(sweep.amplitudes):
        fraction = ", ".join(f"{v:.0%}" for v in sat[k].values()) if k < len(sat) else "-"
        top = ""
        if k < len(remainders):
            ranked = sorted(remainders[k].items(), key=lambda kv: -kv[1])[:2]
            top = ", ".join(f"{name} {value:.2g}" for name, value in ranked)
        lines.append(f"| {a:g} | {sweep.max_abs[k]:.3g} | {sweep.comparisons[k].worst.name} | "
                     f"{sweep.comparisons[k].max_rel:.3g} | {fraction} | {top} |")
    for a, message in sweep.extra.get("failures", {}).items():
        what = "left the model domain" if "left the domain" in message else "failed"
        lines.append(f"| {a:g} | {what} (marked on the figure) | - | - | - | {message.replace('|', '/')} |")
    lines += [
        "",
        "Where the slope leaves 2, the fins saturate (fifth column) or a term's nonlinear part "
        "grows large (last column: the two term groups whose part beyond their linearisation is "
        "largest along the nonlinear run, as an acceleration; see `compare.nonlinear_remainder_by_term`).",
        "",
        "![amplitude sweep](amplitude_sweep.png)",
        "",
    ]
    if decay:
        lines += [
            "## Disturbance off: does the law stabilise the nonlinear delayed plant?",
            "",
            f"From an initial offset, after {decay['t_end']:g} s the largest remaining deviation is "
            f"{decay['decay_ratio']:.2e} of the initial one.",
            "",
            "| state | initial | peak | final |", "| --- | ---: | ---: | ---: |",
        ]
        for name in decay["initial"]:
            lines.append(f"| {name} | {decay['initial'][name]:.3g} | {decay['peak'][name]:.3g} | "
                         f"{decay['final'][name]:.3g} |")
        lines += ["", "![decay](decay.png)", ""]
    if result.manoeuvres is not None:
        lines += manoeuvre_report(result.manoeuvres)[1:] + [""]
    if result.analysis is not None:
        lines += ["## The exact loop analysis (margins, delay interval, sea state; see also `auv-symbolic analyse`)",
                  ""] + loop_section(result.analysis, heading="###")
    lines += ["## Wave spectrum", "", "![waves](waves.png)", "", "## Wall times (s)", "",
              "| step | s |", "| --- | ---: |"]
    lines += [f"| {k} | {v:.3f} |" for k, v in result.timings.items()]
    lines += ["", "Files: " + ", ".join(sorted(figures) + list(DEMO_FILES)), ""]
    return "\n".join(lines)


def write_demo_outputs(result: "DemoResult", out_dir) -> list[Path]:
    """Write the demo's figures, ``results.json``, ``matrices.npz``, ``margins.json`` (the loop analysis)
    and ``report.md`` as one output set that replaces ``out_dir`` whole (:func:`auv_symbolic.io.output_set`).

    Returns
    -------
    list of Path
        The files at their place in ``out_dir``, figures first.

    Raises
    ------
    OutputError
        If ``out_dir`` cannot be created or written, or is a directory that holds
        other files than an output set.

    Examples
    --------
    >>> write_demo_outputs(run_demo(CaseConfig(t_end=10.0)), "out")   # doctest: +SKIP
    [PosixPath('/abs/out/responses.png'), ..., PosixPath('/abs/out/report.md')]
    """
    figures = demo_figures(result)
    with output_set(out_dir, "demo", DEMO_OUTPUTS) as out:
        atomic_savefigs([(fig, out.path(name)) for name, fig in figures.items()])
        atomic_write_json(out.path("results.json"), demo_results(result))
        atomic_save_npz(out.path("matrices.npz"), **demo_matrices(result))
        if result.analysis is not None:
            atomic_write_json(out.path("margins.json"), result.analysis.to_dict())
        atomic_write_text(out.path("report.md"), demo_report(result, list(figures)))
    return out.written


def demo_matrices(result: "DemoResult") -> dict[str, Any]:
    """What ``matrices.npz`` holds: the subsystem's model (the disturbance matrix as ``B_disturbance``:
    it is no feedthrough), the law, the waves, the trim, every axis's names and the ``roles_json`` and
    ``axes_json`` records saying what each matrix is and which names its rows and columns carry."""
    case = result.case
    lin, law, op = case.linear, case.law, case.op
    names = {"state_names": lin.state_names, "input_names": lin.input_names,
             "disturbance_names": lin.disturbance_names, "output_names": lin.output_names,
             "exosystem_state_names": law.exosystem_state_names, "exo_disturbance_names": law.disturbance_names,
             "trim_state_names": op.state_names, "trim_input_names": op.input_names}
    axes = {k: list(v) for k, v in {**AXES, **LAW_AXES}.items() if k in _DEMO_MATRICES or k in ("x_trim", "u_trim")}
    roles = {k: v for k, v in {**ROLES, **LAW_ROLES}.items() if k in axes or k in ("model", "law", "tau")}
    return dict(A0=lin.A0, A1=lin.A1, B=lin.B, B_disturbance=lin.D, C=lin.C, tau=lin.tau,
                A=case.delay_free_model.A, P=law.P, P1=law.P1, K=law.K, K_w=law.K_w,
                G=case.waves.G, H=case.waves.H, x_trim=op.x, u_trim=op.u,
                **{k: np.array(v, dtype=str) for k, v in names.items()},
                roles_json=np.array(json.dumps(roles)), axes_json=np.array(json.dumps(axes)))


#: the matrices of ``matrices.npz``
_DEMO_MATRICES = ("A0", "A1", "B", "B_disturbance", "C", "A", "P", "P1", "K", "K_w", "G", "H")


def write_sweep_outputs(result: "SweepResult", out_dir) -> list[Path]:
    """Write ``sweep.json`` (the base case and the grid), ``sweep.npz`` and ``sweep.png`` as one
    output set that replaces ``out_dir`` whole.

    Returns
    -------
    list of Path
        The files at their place in ``out_dir``.

    Raises
    ------
    OutputError
        If ``out_dir`` cannot be created or written, or is a directory that holds
        other files than an output set.
    """
    figure = plot_sweep(result)
    with output_set(out_dir, "sweep", SWEEP_FILES) as out:
        atomic_write_json(out.path("sweep.json"), result.to_dict())
        atomic_save_npz(out.path("sweep.npz"), speeds=result.speeds, taus=result.taus,
                        amplitudes=result.amplitudes, margin=result.margin, error=result.error)
        atomic_savefig(figure, out.path("sweep.png"))
    return out.written
