"""Limits of :func:`~auv_symbolic.linear.roots.characteristic_roots`, checked before the work.

The Chebyshev discretisation of the delay system's generator has ``n (N + 1)``
eigenvalues (fewer with a low-rank ``A1``); :data:`SIZE_CAP` bounds the size the
default refinement grows to, :data:`MAX_GENERATOR_SIZE` the size an explicit
``n_nodes`` may ask for (a dense eigenproblem costs about ``size^3`` flops and
``16 size^2`` bytes). A ``count`` beyond the eigenvalues of the largest
discretisation can never be certified and is refused at once; a ``count``
within it that the model does not yield (its deeper roots lie beyond every
certified line) returns the roots found with an :class:`IncompleteRootsWarning`.
"""

from __future__ import annotations

import numpy as np

from .._arrays import whole_number
from ..errors import ArgumentValueError

__all__ = ["SIZE_CAP", "MAX_GENERATOR_SIZE", "IncompleteRootsWarning", "check_root_work", "incomplete_roots"]

#: the default discretisation keeps the generator's eigenproblem below this size (n (N + 1))
SIZE_CAP = 1200
#: the largest eigenproblem an explicit ``n_nodes`` may ask for (dense eig: ~size^3 flops, 16 size^2 bytes)
MAX_GENERATOR_SIZE = 4000


class IncompleteRootsWarning(UserWarning):
    """characteristic_roots returned fewer roots than asked for (all those right of its certified line)."""


def check_root_work(lin, count: int, n_nodes, tau: float) -> None:
    """Refuse, before the work, a count no discretisation can certify and an eigenproblem too large.

    Raises
    ------
    ArgumentValueError
        Naming the number, the limit and what changes it.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> check_root_work(paper, 10, None, 0.1)   # within the limits: nothing happens
    """
    n = lin.n_states
    if tau == 0.0 or not np.any(lin.A1 != 0.0):
        return
    # the refinement grows N by half while n (N + 1) <= SIZE_CAP: the last N is at most 3/2 of the cap's
    N_max = 3 * max(8, SIZE_CAP // n - 1) // 2
    if n_nodes is not None:
        N = whole_number(n_nodes, "n_nodes (Chebyshev degree)", 2)
        size = n * (N + 1)
        if size > MAX_GENERATOR_SIZE:
            raise ArgumentValueError(
                f"characteristic_roots: n_nodes = {N} makes the generator's eigenproblem {size} x {size} (dense "
                f"eig: about {size ** 3 / 1e9:.3g} Gflop, {16.0 * size * size / 1e9:.3g} GB); the limit is size "
                f"{MAX_GENERATOR_SIZE}. Fix: n_nodes <= {MAX_GENERATOR_SIZE // n - 1}, or raise "
                "auv_symbolic.linear.root_limits.MAX_GENERATOR_SIZE.")
        N_max = max(N_max, N)
    if count > n * (N_max + 1):
        raise ArgumentValueError(
            f"characteristic_roots: count = {count} roots can never be certified: the largest discretisation "
            f"within the size limit (N = {N_max}, {n} states) has {n * (N_max + 1)} eigenvalues, and only those "
            f"right of its certified line are roots it resolves. Fix: ask for count <= {n * (N_max + 1)} (for "
            "this model fewer may be certified: a warning says how many), or for the roots right of a line "
            "(right_of=...).")


def incomplete_roots(found: int, count: int, line: float, N: int, n: int) -> IncompleteRootsWarning:
    """The warning for ``found < count`` roots, all those right of ``line`` (1/s), at degree ``N``."""
    how = (f"the discretisation grew to N = {N} (it grows while that certifies more roots, up to "
           f"n (N + 1) = {SIZE_CAP})")
    if not found:
        return IncompleteRootsWarning(f"characteristic_roots: found none of the {count} roots asked for: {how} and "
                                      f"certifies no root of this model. Try a finer discretisation (n_nodes, up to "
                                      f"{MAX_GENERATOR_SIZE // n - 1}).")
    return IncompleteRootsWarning(
        f"characteristic_roots: found {found} of the {count} roots asked for. Every root right of Re s = {line:.4g} "
        f"1/s is among them; {how} and resolves no deeper one. For a complete answer ask for count <= {found}, or "
        "for the roots right of a line (right_of=...).")
