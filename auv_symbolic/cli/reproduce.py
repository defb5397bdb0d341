"""``auv-symbolic reproduce-paper``: the example of Liu et al. (2022, §V) end to end.

Designs the law on the paper's data, simulates the delayed closed loop for the
exosystem initial values -10, -2, 1, 10 and 30 (``w(0) = c [1, 1]``), draws the
equivalents of Figs 3-6 (x1, x2, y, u) and writes the table of the printed P
and P1 against what eqs (24)-(25) give.
"""

from __future__ import annotations

from ..app.arguments import HelpFormatter, show_progress


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce-paper", help="the example of Liu et al. (2022): Figs 3-6 and the P/P1 discrepancy table",
        description="Design the law on the data of Liu et al. (2022), Section V, simulate the delayed closed loop "
                    "for w(0) = c [1, 1], c in -10, -2, 1, 10, 30, draw the equivalents of Figs 3-6 and write the "
                    "printed P and P1 against what eqs (24)-(25) give.", formatter_class=HelpFormatter)
    parser.add_argument("--out", default="auv_symbolic_out/paper", help="output directory")
    parser.add_argument("--t-end", type=float, default=10.0, help="simulated time (s)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bar (it is off anyway when stderr is not a terminal)")
    parser.set_defaults(func=run)


#: the files of the command's output set
PAPER_FILES = ("figs3-6_closed_loop.png", "roots.png", "runs.npz", "paper.json", "discrepancy.md")


def run(args) -> int:
    import numpy as np
    from tqdm.auto import tqdm

    from ..errors import ArgumentValueError
    from ..examples import liu2022
    from ..io import atomic_save_npz, atomic_savefig, atomic_write_json, atomic_write_text, check_output_set
    from ..io import output_set
    from ..plotting.spectra import plot_law_spectrum
    from ..plotting.trajectory import plot_trajectory
    from ..simulate import LinearPlant, simulate

    if not (args.t_end > 0 and np.isfinite(args.t_end)):
        raise ArgumentValueError(f"--t-end must be a positive number of seconds, got {args.t_end}")
    check_output_set(args.out, PAPER_FILES)
    out = liu2022.reproduce()
    law = liu2022.design()
    plant = LinearPlant(liu2022.model())
    runs = [simulate(plant, law, law.exosystem, w0=c * np.ones(2), t_end=args.t_end)
            for c in tqdm(liu2022.W0_VALUES, desc="paper runs", unit="run", disable=not show_progress(args))]
    labels = [f"w(0) = {c:g}·[1, 1]" for c in liu2022.W0_VALUES]

    figures = {"figs3-6_closed_loop.png": plot_trajectory(
        runs, labels=labels, title="Liu et al. (2022) example: x1, x2 (Figs 3-4), y (Fig 5), u (Fig 6)"),
        "roots.png": plot_law_spectrum(law, title="paper example: roots, eig(A), eig(A - BK)")}
    summary = {k: v for k, v in out.items() if k not in ("best_consistent_A",)}
    summary["best_consistent_A"] = {k: v for k, v in out["best_consistent_A"].items()}
    summary["printed"] = {"P": liu2022.P_PRINTED, "P1": liu2022.P1_PRINTED}
    summary["peak_abs_u"] = {label: float(np.max(np.abs(r.u))) for label, r in zip(labels, runs)}
    summary["final_abs_x"] = {label: np.abs(r.x[:, -1]).tolist() for label, r in zip(labels, runs)}
    table = liu2022.readings_table()
    with output_set(args.out, "reproduce-paper", PAPER_FILES) as files:
        for name, fig in figures.items():
            atomic_savefig(fig, files.path(name))
        atomic_save_npz(files.path("runs.npz"), t=runs[0].t, initial_values=np.array(liu2022.W0_VALUES),
                        x=np.stack([r.x for r in runs]), u=np.stack([r.u for r in runs]),
                        y=np.stack([r.y for r in runs]), w=np.stack([r.w for r in runs]))
        atomic_write_json(files.path("paper.json"), summary)
        atomic_write_text(files.path("discrepancy.md"), "\n".join([
            "# Liu et al. (2022), §V: printed P and P1 against eqs (24)-(25)", "",
            f"Delay-free A (Newton, {out['newton_iterations']} iterations, residual {out['A_residual']:.2e}):", "",
            "```", np.array2string(np.asarray(out["A"]), precision=6), "```", "",
            f"CARE residual of the computed P: {out['care_residual']:.2e}; of the printed P: "
            f"{out['printed_P_care_residual']:.4f} (max entry).",
            f"Sylvester residual of the computed P1: {out['sylvester_residual']:.2e}; of the printed P, P1: "
            f"{out['printed_P1_sylvester_residual']:.4f} (max entry).", "",
            "Plausible readings of the paper (none reproduces the printed values):", "", table, ""]))
    directory = files.target
    print(f"A = {np.asarray(out['A']).round(4).tolist()} ({out['newton_iterations']} Newton iterations, "
          f"residual {out['A_residual']:.1e})")
    print(f"P = {np.asarray(out['P']).round(4).tolist()}   (printed {liu2022.P_PRINTED.tolist()})")
    print(f"P1 = {np.asarray(out['P1']).round(4).tolist()}   (printed {liu2022.P1_PRINTED.tolist()})")
    print(f"printed P leaves a CARE residual of {out['printed_P_care_residual']:.3f}, printed P1 a Sylvester "
          f"residual of {out['printed_P1_sylvester_residual']:.3f} (max entry): they do not satisfy eqs (24)-(25)")
    print(f"wrote figs3-6_closed_loop.png, roots.png, runs.npz, paper.json, discrepancy.md to {directory}")
    return 0
