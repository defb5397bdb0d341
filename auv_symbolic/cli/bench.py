"""``auv-symbolic bench {linearise,design,simulate,analysis,pipeline}``: benchmarks that print
figures and ratios against a peer measured in the same run.

The one module of the command line that imports :mod:`auv_symbolic.bench`:
each benchmark module registers its own sub-command and runs it.
"""

from __future__ import annotations


def register(subparsers) -> None:
    from ..bench import analysis, design, linearise, pipeline, simulate

    parser = subparsers.add_parser("bench", help="benchmarks against peer libraries")
    sub = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    for module in (linearise, design, simulate, analysis, pipeline):
        module.register(sub)
    parser.set_defaults(func=lambda args: parser.print_help() or 2)
