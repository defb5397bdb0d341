"""The Chebyshev collocation of the delay system's infinitesimal generator (Breda, Maset and
Vermiglio 2005): its eigenvalues converge spectrally to the rightmost characteristic roots
(:func:`auv_symbolic.linear.roots.characteristic_roots` refines them on the exact equation).
With a delayed-state matrix of low rank only its range is collocated on the delay interval
(:func:`reduced_generator_matrix`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["chebyshev", "generator_matrix", "low_rank_factors", "reduced_generator_matrix"]


def chebyshev(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points ``x_j = cos(j pi / N)`` and differentiation matrix (Trefethen 2000)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    Dm = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    Dm -= np.diag(Dm.sum(axis=1))
    return x, Dm


def generator_matrix(A0, A1, tau: float, n_nodes: int) -> np.ndarray:
    """Chebyshev collocation of the infinitesimal generator (Breda, Maset, Vermiglio 2005).

    The state space ``C([-tau, 0], R^n)`` is replaced by the values at the
    ``N + 1`` Chebyshev points ``theta_j = tau (cos(j pi / N) - 1) / 2``
    (``theta_0 = 0``, ``theta_N = -tau``). On ``theta_1..theta_N`` the
    generator acts as ``d/dtheta`` (the scaled Chebyshev differentiation
    matrix); at ``theta_0`` the domain condition gives the DDE itself,
    ``A0 u(0) + A1 u(-tau)``. The eigenvalues of the resulting
    ``n (N + 1)`` square matrix converge spectrally to the rightmost
    characteristic roots, as in DDE-BIFTOOL's ``mxorder``/``psd`` method.

    Parameters
    ----------
    A0, A1 : (n, n) array_like
        Model matrices (1/s).
    tau : float
        Delay (s), > 0.
    n_nodes : int
        ``N``, the polynomial degree (``N + 1`` nodes).

    Returns
    -------
    (n (N + 1), n (N + 1)) ndarray

    Examples
    --------
    >>> generator_matrix([[-1.0]], [[0.5]], 1.0, 4).shape
    (5, 5)
    """
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    n = A0.shape[0]
    N = int(n_nodes)
    _, Dm = chebyshev(N)
    Dm = Dm * (2.0 / tau)
    M = np.zeros((n * (N + 1), n * (N + 1)))
    M[:n, :n] = A0
    M[:n, n * N:] = A1
    M[n:, :] = np.kron(Dm[1:, :], np.eye(n))
    return M


def low_rank_factors(A1: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(U, W)`` with ``A1 = U W`` (``U`` n x r, ``W`` r x n) when the numerical rank r < n, else None.

    From the SVD; singular values below ``n eps sigma_max`` (the rank
    threshold of ``numpy.linalg.matrix_rank``) are dropped. The error is at
    rounding level and only reaches the starting points of Newton's method,
    which works on the exact ``A1``.
    """
    n = A1.shape[0]
    Us, sv, Vh = np.linalg.svd(A1)
    r = int(np.count_nonzero(sv > n * np.finfo(float).eps * sv[0])) if sv.size and sv[0] > 0 else 0
    if r >= n or r == 0:
        return None
    return Us[:, :r] * sv[:r], Vh[:r]


def reduced_generator_matrix(A0, U, W, tau: float, n_nodes: int) -> np.ndarray:
    """The generator of :func:`generator_matrix` with only ``z = W u`` collocated on the delay nodes.

    With ``A1 = U W`` (rank r), an eigenvector ``(u_0, ..., u_N)`` of the
    full collocation has ``(lambda - D_11) [u_1..u_N] = d_10 u_0^T``, so
    ``u_N = rho(lambda) u_0`` for a scalar rational ``rho`` and
    ``(lambda I - A0 - A1 rho(lambda)) u_0 = 0``. The unknowns
    ``(u_0, z_1 .. z_N)``, ``z_j = W u_j`` (r each), obey the same
    collocation equations, ``lambda z_i = D_i0 W u_0 + sum_j D_ij z_j`` and
    ``lambda u_0 = A0 u_0 + U z_N``, and give the same ``rho`` and so
    exactly the same characteristic eigenvalues; what is lost are only the
    ``(n - r) N`` eigenvalues of ``D_11`` (eigenvectors with ``u_0 = 0``
    and ``A1 u_N = 0``), which are no roots. Size ``n + r N``.
    """
    n, r = U.shape
    N = int(n_nodes)
    _, Dm = chebyshev(N)
    Dm = Dm * (2.0 / tau)
    M = np.zeros((n + r * N, n + r * N))
    M[:n, :n] = A0
    M[:n, n + r * (N - 1):] = U
    M[n:, :n] = np.kron(Dm[1:, :1], W)
    M[n:, n:] = np.kron(Dm[1:, 1:], np.eye(r))
    return M
