"""The ``auv-symbolic`` command: thin argument parsing over the library.

Each sub-command lives in its own module of this package and exposes
``register(subparsers)``; ``bench`` sub-commands live in
``auv_symbolic.bench`` (imported by :mod:`.bench` only, to run one). The
argument types the commands share with the benchmarks are in
:mod:`auv_symbolic.app.arguments`.

How a command ends (:func:`main`): 0 on success; **2** with one line on
stderr for every failure that is not a bug of the package: an
:class:`AuvSymbolicError` (a user mistake, named with its fix), and a failure
of the file system, of the memory, of an executor (a killed process-pool
worker, Dask workers killed repeatedly) or of a numerical library (numpy,
scipy, CasADi); **1** with one line that says it is an internal error and
where to report it, for anything else; **130** on Ctrl-C. The traceback is
printed only with ``--debug`` (or ``AUV_SYMBOLIC_DEBUG=1``). Warnings are one
line each (``auv-symbolic: warning: ...``).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
import warnings
from typing import Sequence

from ..errors import AuvSymbolicError

#: where an internal error is reported (printed with it)
REPORT_TO = ("the auv_symbolic issue tracker, with the command line and the output of "
             "`auv-symbolic --debug ...` (README, 'Reporting a problem')")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block), exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``auv-symbolic`` parser with every sub-command registered."""
    from . import bench, cache, demo, design, linearise, model, reproduce, sweep

    parser = _Parser(
        prog="auv-symbolic",
        description="Symbolic 6-DOF AUV models with state delay: trim, exact linearisation, "
                    "optimal disturbance suppression, collocation simulation.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true",
                        help="print the traceback of a failure (also AUV_SYMBOLIC_DEBUG=1)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in (demo, model, linearise, design, reproduce, sweep, bench, cache):  # the order --help lists them
        module.register(subparsers)
    return parser


def _version() -> str:
    from .. import __version__
    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``auv-symbolic``; returns the exit code (see the module docstring)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = bool(getattr(args, "debug", False)) or os.environ.get("AUV_SYMBOLIC_DEBUG", "") not in ("", "0")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            if not debug:
                warnings.showwarning = _one_line_warning
            result = args.func(args)
    except KeyboardInterrupt:
        print("auv-symbolic: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            traceback.print_exc()
        code, message = describe_failure(exc)
        print(message, file=sys.stderr)
        return code
    return int(result or 0)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"auv-symbolic: warning: {_one_line(message)}", file=sys.stderr if file is None else file)


def describe_failure(exc: BaseException) -> tuple[int, str]:
    """Exit code and the one line for a failure that ended a command.

    Examples
    --------
    >>> describe_failure(MemoryError())[0]
    2
    >>> describe_failure(AttributeError("x"))[1].startswith("auv-symbolic: internal error")
    True
    """
    if isinstance(exc, AuvSymbolicError):
        return 2, f"auv-symbolic: error: {_one_line(exc)}"
    external = _external_failure(exc)
    if external is not None:
        return 2, f"auv-symbolic: error: {_one_line(external)}"
    return 1, (f"auv-symbolic: internal error: {type(exc).__name__}: {_one_line(exc)[:300]}. This is a bug in "
               f"auv-symbolic, not in your input; please report it to {REPORT_TO}.")


def _external_failure(exc: BaseException) -> str | None:
    """The message for a failure of the environment or of a numerical library; None for a bug."""
    from concurrent.futures import BrokenExecutor, CancelledError

    text = _one_line(exc).rstrip(".")
    kind = type(exc)
    if isinstance(exc, MemoryError):
        return ("out of memory" + (f" ({text})" if text else "") + ". Fix: ask for less work (a shorter --t-end, "
                "fewer points or components) or run where more memory is free.")
    if isinstance(exc, CancelledError):
        return ("a task was cancelled by its executor (its workers went away?). Fix: run again, or use "
                "--executor serial.")
    if isinstance(exc, BrokenExecutor):
        return (f"a worker process died while running a task (killed, or out of memory): {text}. Fix: run "
                "again, with fewer --workers, or with --executor serial.")
    if kind.__module__.split(".")[0] == "distributed":
        if kind.__name__ == "KilledWorker":
            return (f"Dask workers died running a task, again and again (killed, or out of memory): {text}. "
                    "Fix: give the workers more memory, fewer tasks at once, or use --executor process.")
        return f"the Dask cluster failed: {kind.__name__}: {text}. Fix: check the cluster, or use --executor process."
    if isinstance(exc, OSError):
        where = " ".join(repr(str(f)) for f in (exc.filename, exc.filename2) if f)
        return (f"{exc.strerror or text}{': ' + where if where else ''} (the file system or the operating "
                "system refused). Fix: check the path, its permissions and the free space.")
    numerical = ("numpy", "scipy", "casadi")
    if kind.__module__.split(".")[0] in numerical or isinstance(exc, (ArithmeticError, FloatingPointError)) \
            or (isinstance(exc, RuntimeError) and ("casadi" in text.lower() or "std::" in text)):
        if "bad_alloc" in text:
            return ("out of memory inside CasADi (std::bad_alloc). Fix: ask for less work (a shorter --t-end, "
                    "a smaller delay over the step, fewer points).")
        return (f"a numerical computation failed ({kind.__name__}: {text[:300]}); the inputs are probably out "
                "of the range the method handles. Fix: check the values given; run with --debug for the "
                f"traceback, and if they are sensible, report it to {REPORT_TO}.")
    return None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
