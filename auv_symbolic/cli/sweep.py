"""``auv-symbolic sweep``: stability margin and linear-vs-nonlinear error over
speeds x delays x amplitudes, serial, on a local process pool or on Dask."""

from __future__ import annotations

import contextlib

from ..errors import AuvSymbolicError
from ..app.arguments import VehicleHelpFormatter, add_case_options, positive_int, show_progress


class ExecutorError(AuvSymbolicError):
    """An executor that cannot be started (Dask missing, scheduler unreachable)."""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep", help="margin and linear-vs-nonlinear error over speed x tau x amplitude",
        description="For every (speed, tau) cell: set up the demo's design case, design the law, take the "
                    "rightmost closed-loop root, and compare the linear and the nonlinear closed loop at every "
                    "wave amplitude; write sweep.json, sweep.npz and sweep.png (heatmaps) into --out.",
        formatter_class=VehicleHelpFormatter)
    parser.add_argument("--vehicle", default="nps_auv2",
                        help="vehicle name under models/ (nps_auv2, remus100) or a TOML path")
    parser.add_argument("--speeds", type=float, nargs="+", default=[1.0, 1.5], metavar="U",
                        help="trim speeds (m/s), the rows of the grid")
    parser.add_argument("--taus", type=float, nargs="+", default=[0.1, 0.2], metavar="TAU",
                        help="state delays (s), the columns of the grid")
    parser.add_argument("--amplitudes", type=float, nargs="+", default=[0.3, 1.0], metavar="A",
                        help="scale factors of the wave state (dimensionless)")
    add_case_options(parser, speed=False, tau=False)  # the grid's --speeds and --taus stand for them
    parser.add_argument("--t-end", type=float, default=20.0, help="simulated time per run (s)")
    parser.add_argument("--executor", choices=("serial", "process", "dask"), default="serial",
                        help="where the cells run")
    parser.add_argument("--workers", type=positive_int, default=2, help="process-pool / local-cluster size")
    parser.add_argument("--scheduler", default=None,
                        help="Dask scheduler address (tcp://host:port); a local cluster when omitted")
    parser.add_argument("--out", default="auv_symbolic_out/sweep", help="output directory")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bar (it is off anyway when stderr is not a terminal)")
    parser.set_defaults(func=run)


@contextlib.contextmanager
def open_executor(kind: str, workers: int = 2, scheduler: str | None = None):
    """Yield a ``concurrent.futures.Executor`` (or None for serial) and shut it down after."""
    if kind == "serial":
        yield None
        return
    if kind == "process":
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(max_workers=workers) as pool:
            yield pool
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ExecutorError("--executor dask needs dask.distributed: pip install 'dask[distributed]'") from None
    try:
        if scheduler:
            client = Client(scheduler, timeout="10s")
            cluster = None
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None)
            client = Client(cluster)
    except (OSError, TimeoutError, ValueError) as exc:
        if not scheduler:
            raise ExecutorError(f"cannot start a local Dask cluster of {workers} workers: {exc}. "
                                "Fix: fewer --workers, or --executor process.") from None
        raise ExecutorError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}. "
                            "Check --scheduler (tcp://host:port) or omit it for a local cluster.") from None
    except RuntimeError as exc:  # distributed's "Nanny failed to start" (a worker killed while starting, ...)
        raise ExecutorError(f"the local Dask cluster did not start: {exc}. Fix: run again, or use "
                            "--executor process.") from None
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


#: local worker processes per core at most (each loads CasADi, numpy and scipy: about 250 MB)
WORKERS_PER_CORE = 4


def _check_workers(args) -> None:
    """Refuse, before starting them, more local worker processes than the machine can hold."""
    import os

    from ..errors import ArgumentValueError

    local = args.executor == "process" or (args.executor == "dask" and not args.scheduler)
    limit = WORKERS_PER_CORE * (os.cpu_count() or 1)
    if local and args.workers > limit:
        raise ArgumentValueError(
            f"--workers {args.workers} would start {args.workers} processes on {os.cpu_count()} cores (about "
            f"{0.25 * args.workers:.3g} GB); the limit is {WORKERS_PER_CORE} per core, {limit} here: more "
            "processes than cores add memory, not speed. Fix: --workers "
            f"{os.cpu_count() or 1}, or a Dask cluster elsewhere (--scheduler).")


def run(args) -> int:
    from ..app.arguments import checked_case_config, messages_beside_progress_bars
    from ..app.report import SWEEP_FILES, write_sweep_outputs
    from ..app.sweep import run_sweep
    from ..dynamics.model import StateDelay
    from ..io import check_output_set

    base = checked_case_config(args.vehicle, args.delay_terms, t_end=args.t_end, depth=args.depth)
    for tau in args.taus:
        StateDelay(tau=tau, terms=tuple(base.delay_terms))
    check_output_set(args.out, SWEEP_FILES)
    _check_workers(args)
    with open_executor(args.executor, args.workers, args.scheduler) as executor:
        with messages_beside_progress_bars():
            result = run_sweep(base, args.speeds, args.taus, args.amplitudes, executor=executor,
                               progress=show_progress(args))
    written = write_sweep_outputs(result, args.out)
    print(f"margin (rightmost closed-loop root, 1/s), rows speed {result.speeds.tolist()}, "
          f"columns tau {result.taus.tolist()}:")
    print(result.margin.round(4))
    for k, a in enumerate(result.amplitudes):
        print(f"max relative nonlinear-linear difference at amplitude {a:g}:")
        print(result.error[:, :, k].round(4))
    for key, message in result.messages.items():
        print(f"  failed {key}: {message}")
    print(f"wrote {', '.join(SWEEP_FILES)} to {written[0].parent}")
    return 0
