"""Command-line argument types shared by the command modules (:mod:`auv_symbolic.cli`)
and the benchmarks (:mod:`auv_symbolic.bench`), so neither imports the other for them.

Only the standard library: the command line's ``--help`` stays cheap.
"""

from __future__ import annotations

import argparse


def name_list(values) -> list[str] | None:
    """``--states w q`` or ``--states w,q`` -> ``['w', 'q']``; None when not given.

    Examples
    --------
    >>> name_list(["w,q", "theta"])
    ['w', 'q', 'theta']
    """
    if not values:
        return None
    out: list[str] = []
    for v in values:
        out.extend(s for s in str(v).replace(",", " ").split() if s)
    return out


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (else ``argparse.ArgumentTypeError``, which argparse reports).

    Examples
    --------
    >>> positive_int("12")
    12
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value
