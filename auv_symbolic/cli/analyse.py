"""``auv-symbolic analyse``: the exact analysis of the demo's design case (margins, the delay interval,
frequency responses against Pade, the stability chart, sea-state statistics against simulation)."""

from __future__ import annotations

import time

from ..app.arguments import VehicleHelpFormatter, add_case_options, positive_int, show_progress


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "analyse", help="exact analysis of the law's delayed loop: margins, delay interval, Bode and singular "
                        "values against Pade, Nyquist, stability chart, sea-state statistics; figures and a report",
        description="Set up the demo's design case (trim, exact linearisation, the law on the heave-pitch "
                    "subsystem), then analyse the loop on the exact delayed model (no Pade approximation): loop "
                    "margins at each actuator, the interval of plant delays the law tolerates, Bode and "
                    "singular-value plots against Pade approximants, a Nyquist plot per loop, the stability "
                    "chart (rightmost closed-loop root over plant delay x speed), and the predicted standard "
                    "deviations in the sea against linear-plant simulations. Writes the figures, margins.json "
                    "and report.md into --out.",
        formatter_class=VehicleHelpFormatter)
    parser.add_argument("--vehicle", default="nps_auv2",
                        help="vehicle name under models/ (nps_auv2, remus100) or a TOML path")
    add_case_options(parser)
    parser.add_argument("--hs", type=float, default=None, help="significant wave height (m); default per vehicle")
    parser.add_argument("--tp", type=float, default=None, help="wave peak period (s); default per vehicle")
    parser.add_argument("--pade-orders", type=positive_int, nargs="+", default=[2, 4], metavar="N",
                        help="orders of the Pade approximants of the plant delay drawn against the exact response")
    parser.add_argument("--speeds", type=float, nargs="+", default=None, metavar="U",
                        help="speeds (m/s) of the stability chart (default: the speed times 0.5, 0.75, 1 and 1.2)")
    parser.add_argument("--chart-points", type=positive_int, default=25,
                        help="plant delays of the stability chart, from 0 s")
    parser.add_argument("--runs", type=int, default=100,
                        help="linear-plant simulations (one ensemble, each run its own sea) the predicted statistics "
                             "are checked against (0: none; 100 take about 25 s)")
    parser.add_argument("--nonlinear-runs", type=int, default=4,
                        help="nonlinear-plant simulations reported beside them (0: none; about 20 s each)")
    parser.add_argument("--components", type=positive_int, default=100, help="wave harmonics of each run")
    parser.add_argument("--run-time", type=float, default=600.0,
                        help="seconds each run is averaged over (after 100 s of settling)")
    parser.add_argument("--out", default="auv_symbolic_out/analyse", help="output directory")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bars (they are off anyway when stderr is not a terminal)")
    parser.set_defaults(func=run)


def run(args) -> int:
    import math

    from ..app.analyse import run_analyse
    from ..app.analyse_report import write_analyse_outputs
    from ..app.arguments import checked_case_config, messages_beside_progress_bars
    from ..errors import ArgumentValueError
    from ..app.analyse_report import analyse_outputs
    from ..io import check_output_set

    # fail on a bad vehicle, delay, option or --out before the work, and before any file exists
    config = checked_case_config(args.vehicle, args.delay_terms, speed=args.speed, depth=args.depth, tau=args.tau,
                                 hs=args.hs, tp=args.tp)
    for flag, value in (("--runs", args.runs), ("--nonlinear-runs", args.nonlinear_runs)):
        if value < 0 or value == 1:
            raise ArgumentValueError(f"{flag} must be 0 (no simulations) or at least 2 (their standard error), "
                                     f"got {value}")
    if not (math.isfinite(args.run_time) and args.run_time > 0):
        raise ArgumentValueError(f"--run-time must be > 0 s, got {args.run_time}")
    check_output_set(args.out, analyse_outputs(config.inputs))
    start = time.perf_counter()
    with messages_beside_progress_bars():
        result = run_analyse(config, pade_orders=args.pade_orders, speeds=args.speeds,
                             chart_points=args.chart_points, runs=args.runs, nonlinear_runs=args.nonlinear_runs,
                             components=args.components,
                             run_time=args.run_time, progress=show_progress(args))
    written = write_analyse_outputs(result, args.out)
    m, iv, st = result.loop.margins, result.loop.interval, result.loop.statistics
    print(f"{config.vehicle} at {config.speed:g} m/s and {config.depth:g} m depth, tau = {config.tau:g} s on "
          f"{', '.join(config.delay_terms)}; law on {', '.join(result.case.linear.state_names)}")
    for j, name in enumerate(m.input_names):
        print(f"  loop at {name}: gain margin [{m.gain_margin_lower[j]:.3g}, {m.gain_margin_upper[j]:.3g}], "
              f"phase margin {m.phase_margin[j]:.1f} deg at {m.crossover_frequency[j]:.3g} rad/s, "
              f"delay margin {m.delay_margin[j]:.3g} s, disk margin {m.disk_margin[j]:.3g}")
    print(f"  plant delays the law tolerates: {iv.tau_min:.4g} s < tau_p < {iv.tau_max:.4g} s (whole vehicle), "
          f"{result.interval_subsystem.tau_max:.4g} s for the law's subsystem alone")
    sims = [e for e in (result.simulated, result.simulated_nonlinear) if e is not None]
    what = "" if not sims else "; simulated (+- one standard error): " + ", ".join(
        f"{e.runs} {e.plant}-plant runs" for e in sims)
    print(f"  std in the sea, feedback only (predicted{what}):")
    for k, name in enumerate(st.names):
        extra = "".join(f", {e.plant} {e.std[k]:.4g} +- {100 * e.spread[k]:.2f} %" for e in sims)
        print(f"    {name}: predicted {st.std[k]:.4g}{extra}")
    print(f"  wrote {len(written)} files to {args.out} in {time.perf_counter() - start:.1f} s:")
    for path in written:
        print(f"    {path}")
    return 0
