"""``auv-symbolic demo``: the end-to-end check of the law on a vehicle."""

from __future__ import annotations

import time

from ..app.arguments import VehicleHelpFormatter, add_case_options, show_progress


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo", help="end to end: trim, linearise, design the law against waves, check it on the "
                     "linear and on the nonlinear delayed plant, write figures and a report",
        description="Trim the vehicle straight and level, linearise it exactly with the state delay, design "
                    "the optimal disturbance-suppression law on the heave-pitch subsystem against a JONSWAP "
                    "sea, check it on the linearised and on the nonlinear delayed vehicle, and write figures, "
                    "results.json, matrices.npz, margins.json (loop margins, delay interval, sea-state statistics) "
                    "and report.md into --out.",
        formatter_class=VehicleHelpFormatter)
    parser.add_argument("--vehicle", default="nps_auv2",
                        help="vehicle name under models/ (nps_auv2, remus100) or a TOML path")
    add_case_options(parser)
    parser.add_argument("--hs", type=float, default=None, help="significant wave height (m); default per vehicle")
    parser.add_argument("--tp", type=float, default=None, help="wave peak period (s); default per vehicle")
    parser.add_argument("--t-end", type=float, default=None, help="simulated time (s) (default: 40)")
    parser.add_argument("--out", default="auv_symbolic_out", help="output directory")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bars (they are off anyway when stderr is not a terminal)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from ..app.arguments import checked_case_config, messages_beside_progress_bars
    from ..app.demo import run_demo
    from ..app.report import DEMO_OUTPUTS, write_demo_outputs
    from ..io import check_output_set

    # fail on a bad vehicle, delay or --out before the work, and before any file exists
    config = checked_case_config(args.vehicle, args.delay_terms, speed=args.speed, depth=args.depth, tau=args.tau,
                                 hs=args.hs, tp=args.tp, t_end=args.t_end)
    check_output_set(args.out, DEMO_OUTPUTS)
    start = time.perf_counter()
    with messages_beside_progress_bars():
        result = run_demo(config, progress=show_progress(args))
    written = write_demo_outputs(result, args.out)
    op, law, sweep = result.case.op, result.case.law, result.sweep
    print(f"{config.vehicle} at {config.speed:g} m/s and {config.depth:g} m depth, tau = {config.tau:g} s on "
          f"{', '.join(config.delay_terms)}")
    print(f"  trim: {', '.join(f'{n}={v:.4g}' for n, v in zip(op.input_names, op.u))} "
          f"(residual {op.residual:.1e})")
    print(f"  K = {law.K.round(4).tolist()}")
    print(f"  linear vs nonlinear at nominal sea: max relative difference {result.comparison.max_rel:.3g} "
          f"({result.comparison.worst.name}); amplitude slope {sweep.slope:.3f}")
    print(f"  disturbance off: final/initial deviation {result.decay['decay_ratio']:.2e}")
    print(f"  wrote {len(written)} files to {args.out} in {time.perf_counter() - start:.1f} s:")
    for path in written:
        print(f"    {path}")
    return 0
