"""The ``auv-symbolic`` command: thin argument parsing over the library.

Each sub-command lives in its own module of this package and exposes
``register(subparsers)``; ``bench`` sub-commands live in
``auv_symbolic.bench``. Any :class:`AuvSymbolicError` (a user mistake) ends in
one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Sequence

from ..errors import AuvSymbolicError

#: command modules, in the order ``--help`` lists them
COMMAND_MODULES = ("demo", "model", "linearise", "design", "reproduce", "sweep", "bench")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block), exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def name_list(values) -> list[str] | None:
    """``--states w q`` or ``--states w,q`` -> ``['w', 'q']``; None when not given."""
    if not values:
        return None
    out: list[str] = []
    for v in values:
        out.extend(s for s in str(v).replace(",", " ").split() if s)
    return out


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="auv-symbolic",
        description="Symbolic 6-DOF AUV models with state delay: trim, exact linearisation, "
                    "optimal disturbance suppression, collocation simulation.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:  # a command not built yet
            if exc.name == f"{__name__}.{name}":
                continue
            raise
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
