"""The ``auv-symbolic`` command: thin argument parsing over the library.

Each sub-command lives in its own module of this package and exposes
``register(subparsers)``; ``bench`` sub-commands live in
``auv_symbolic.bench`` (imported by :mod:`.bench` only, to run one). The
argument types the commands share with the benchmarks are in
:mod:`auv_symbolic.app.arguments`. Any :class:`AuvSymbolicError` (a user
mistake) ends in one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

from ..errors import AuvSymbolicError


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block), exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``auv-symbolic`` parser with every sub-command registered."""
    from . import analyse, bench, cache, demo, design, linearise, model, reproduce, sweep

    parser = _Parser(
        prog="auv-symbolic",
        description="Symbolic 6-DOF AUV models with state delay: trim, exact linearisation, "
                    "optimal disturbance suppression, collocation simulation.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in (demo, model, linearise, design, analyse, reproduce, sweep, bench, cache):  # the order --help lists them
        module.register(subparsers)
    return parser


def _version() -> str:
    from .. import __version__
    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``auv-symbolic``; returns the exit code."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        result = args.func(args)
    except AuvSymbolicError as exc:
        message = " ".join(str(exc).split())  # one line, whatever the library wrote
        print(f"auv-symbolic: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("auv-symbolic: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
