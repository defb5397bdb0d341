"""``auv-symbolic bench {linearise,design,simulate}``: benchmarks that print
figures and ratios against a peer measured in the same run."""

from __future__ import annotations

import importlib

BENCHMARKS = {
    "linearise": "auv_symbolic.bench.linearise",
    "design": "auv_symbolic.bench.design",
    "simulate": "auv_symbolic.bench.simulate",
}


def register(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="benchmarks against peer libraries")
    sub = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    for name, module_name in BENCHMARKS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        module.register(sub)
    parser.set_defaults(func=lambda args: parser.print_help() or 2)
