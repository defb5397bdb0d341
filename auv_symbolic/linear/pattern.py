"""The structural zeros of the delay-free matrix ``A = A0 + expm(-tau A) A1``.

Which entries of the solution are exactly zero follows from the zero
patterns of ``A0`` and ``A1`` alone (:func:`solution_pattern`), so
:func:`~auv_symbolic.linear.delay_free.delay_free` keeps them exact by
projecting every iterate onto the pattern (:func:`project`). Rounding in the
matrix exponential's scaling and squaring and in the eigenbasis solve of the
Newton step otherwise leaves values of 1e-30 to 1e-25 there; LAPACK's
balancing then scales the matrix by those tiny entries, and its eigenvectors
come back with residuals of about 1e-3 instead of 1e-16.
"""

from __future__ import annotations

import numpy as np

__all__ = ["closure", "solution_pattern", "project", "respects"]


def closure(S: np.ndarray) -> np.ndarray:
    """Reflexive-transitive closure of a boolean pattern: the pattern of ``I + X + X^2 + ...``.

    ``C[i, j]`` is True when ``j`` is reachable from ``i`` along True entries
    (in zero or more steps), i.e. when ``(X^k)[i, j]`` can be nonzero for
    some ``k >= 0`` and some ``X`` with pattern ``S``. Repeated squaring of
    ``I | S``: at most ``log2(n) + 1`` boolean products.

    Examples
    --------
    >>> closure(np.array([[False, True], [False, False]])).tolist()
    [[True, True], [False, True]]
    """
    S = np.asarray(S, dtype=bool)
    C = S | np.eye(S.shape[0], dtype=bool)
    while True:
        nxt = (C.astype(np.int64) @ C.astype(np.int64)) > 0
        if np.array_equal(nxt, C):
            return C
        C = nxt


def solution_pattern(A0, A1) -> np.ndarray:
    """Where the delay-free solution may be nonzero: the least pattern ``S`` with
    ``S = P0 | (C(S) P1)``, from ``S = P0 | P1``.

    ``P0``, ``P1`` are the nonzero patterns of ``A0`` and ``A1``, ``C(S)``
    the closure of ``S`` (:func:`closure`), the products boolean. The map
    only adds entries, so the iteration from ``P0 | P1`` ends after at most
    ``n^2`` steps.

    Why every iterate of the solver, and so its solution, vanishes outside
    ``S``. Let ``V_S`` be the matrices that vanish outside ``S``.

    1. The fixed-point map ``Phi(X) = A0 + expm(-tau X) A1`` maps ``V_S``
       into itself: each power ``X^k`` of an ``X`` in ``V_S`` vanishes
       outside ``C(S)``, so does ``expm(-tau X) = sum (-tau X)^k / k!``,
       and ``expm(-tau X) A1`` vanishes outside ``C(S) P1``, which with
       ``P0`` is ``S``.
    2. Newton's step maps ``V_S`` into itself. ``F(X) = X - Phi(X)`` is in
       ``V_S``; the derivative ``F'(X)[E] = E + tau L(-tau X, E) A1``, with
       the Frechet derivative ``L(Y, E) = sum_k 1/k! sum_{i+j=k-1} Y^i E Y^j``,
       maps ``E`` in ``V_S`` to ``V_S`` (``L`` vanishes outside
       ``C(S) S C(S)``, which lies in ``C(S)`` since ``C(S)`` is transitive
       and contains ``S``; times ``A1`` that is inside ``C(S) P1``, in
       ``S``). ``F'(X)`` is invertible where the step is taken, so it is
       injective on the finite-dimensional ``V_S``, hence onto it: the step
       ``E = -F'(X)^{-1} F(X)`` lies in ``V_S``.
    3. The starts ``A0 + A1`` and the fixed-point iterates from it are in
       ``V_S``, and ``V_S`` is closed, so the limit of the iterates is.

    So the entries outside ``S`` are zero in exact arithmetic, and
    projecting each iterate onto ``V_S`` (:func:`project`) removes rounding
    only. A zero column ``j`` of ``A1`` gives, for any solution,
    ``A[:, j] = A0[:, j]`` (a column of ``expm(-tau A) A1`` is ``expm(-tau
    A)`` times that column of ``A1``): a state nothing delayed reads, like
    ``z_d`` and ``theta`` in a vehicle whose delayed terms are its
    hydrodynamic loads.

    Parameters
    ----------
    A0, A1 : (n, n) array_like

    Returns
    -------
    (n, n) bool ndarray

    Examples
    --------
    Heave-pitch with the hydrodynamic loads delayed: only the velocities ``w``,
    ``q`` (columns 0, 1) are read with delay; ``z_d`` (column 2) is read by
    nothing, and ``theta`` (column 3) only by ``A0``.

    >>> A0 = [[-1.0, 0.3, 0, 0.01], [0.2, -0.9, 0, -0.07], [1, 0, 0, -1.5], [0, 1, 0, 0]]
    >>> A1 = [[-0.3, -0.6, 0, 0], [0.2, -0.8, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]
    >>> solution_pattern(A0, A1).astype(int).tolist()
    [[1, 1, 0, 1], [1, 1, 0, 1], [1, 1, 0, 1], [1, 1, 0, 0]]
    """
    P0 = np.asarray(A0) != 0
    P1 = np.asarray(A1) != 0
    S = P0 | P1
    while True:
        nxt = P0 | ((closure(S).astype(np.int64) @ P1.astype(np.int64)) > 0)
        if np.array_equal(nxt, S):
            return S
        S = nxt | S


def project(X: np.ndarray, pattern: np.ndarray) -> np.ndarray:
    """``X`` with its entries outside ``pattern`` set to exactly zero (the others untouched).

    Examples
    --------
    >>> project(np.array([[1.0, 3e-30], [2.0, 4.0]]), np.array([[True, False], [True, True]])).tolist()
    [[1.0, 0.0], [2.0, 4.0]]
    """
    return np.where(pattern, X, 0.0)


def respects(X: np.ndarray, pattern: np.ndarray, rtol: float = 0.0) -> bool:
    """True when ``X`` is zero outside ``pattern`` (to ``rtol`` times its largest entry).

    Examples
    --------
    >>> respects(np.array([[1.0, 1e-20]]), np.array([[True, False]]), rtol=1e-12)
    True
    """
    X = np.asarray(X)
    outside = np.abs(X[~pattern])
    return bool(outside.size == 0 or outside.max() <= rtol * np.abs(X).max())
