"""Radau IIA collocation: the tableau, the collocation polynomial and the
Newton solve of the stage equations, built as CasADi expressions.

The s-stage Radau IIA method is the collocation method whose nodes are the
zeros of ``d^(s-1)/dt^(s-1) [t^(s-1) (t - 1)^s]`` on [0, 1]. It has order
``2s - 1`` at the grid points, stage order ``s``, is L-stable and stiffly
accurate (``c_s = 1``: the step result is the last stage). Its coefficients are
``a_ij = int_0^{c_i} l_j``, ``b_j = int_0^1 l_j`` with ``l_j`` the Lagrange
basis on the nodes ``c``.

How the tableau is computed (for s = 1 .. :data:`MAX_STAGES`), and why
------------------------------------------------------------------------
The monomial coefficients of that polynomial grow like ``binom(2s, s)`` and
its roots are ill-conditioned in the monomial basis (the nodes came out wrong
by 1.6e-2 at s = 20 and by 0.1 at s = 25 that way). Instead:

* the s - 1 interior nodes are the zeros of the Jacobi polynomial
  ``P_{s-1}^{(1,0)}(2c - 1)`` (right Radau points; ``c_s = 1``): the
  eigenvalues of its symmetric tridiagonal Jacobi matrix mapped to [0, 1]
  (Golub-Welsch; diagonal ``(1 - 1/((2k+1)(2k+3)))/2``, off-diagonal
  ``sqrt(k(k+1))/(2(2k+1))``), computed to absolute accuracy ~1e-16, then
  one Newton step on the three-term recurrence of ``P^{(1,0)}``;
* ``a_ij = c_i sum_k w_k l_j(c_i t_k)`` with the s-point Gauss-Legendre rule
  ``(t_k, w_k)`` on [0, 1] (exact: ``l_j`` has degree s - 1) and ``l_j``
  in product form, so no Vandermonde matrix is ever inverted; ``b`` is the
  last row (``c_s = 1``).

Against an 80-digit tableau (nodes from the polynomial's roots at high
precision, A from the simplifying condition C(s)) the error is below 1e-16 in
c and 2e-15 in A for every allowed s (``tests/test_radau_tableau.py``; 1.5e-15
measured up to s = 30). s = 1, 2, 3 are the
values this package has always used (tabulated: bit-identical, so stored
results reproduce; within 9 ulp of the exact tableau).

:data:`MAX_STAGES` is the largest s whose order 2s - 1 the tests show in double
precision (measured from two step sizes); beyond it the error is below
round-off before it is in its asymptotic regime, so the order cannot be
checked, and no run needs it (s = 3 is order 5).

Dense output uses the collocation polynomial through ``(0, x_k)`` and the
stage values ``(c_i, Z_i)``: degree s, exact for the stage values, accurate to
O(h^(s+1)) between the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import eigh_tridiagonal

from ..errors import SimulationError

#: Largest number of stages :func:`radau_iia` accepts (order 2 * 12 - 1 = 23).
MAX_STAGES = 12

# s = 1, 2, 3 as computed by this module since its first version (monomial roots, then the
# integrated Lagrange polynomials): kept bit for bit so that every stored result reproduces.
_KEPT = {
    1: ([1.0], [[1.0]]),
    2: ([0.33333333333333337, 1.0],
        [[0.41666666666666674, -0.08333333333333338], [0.75, 0.2499999999999999]]),
    3: ([0.15505102572168217, 0.6449489742783178, 1.0],
        [[0.1968154772236604, -0.06553542585019836, 0.02377097434822014],
         [0.3944243147390873, 0.29207341166522854, -0.041548752125997915],
         [0.3764030627004673, 0.5124858261884218, 0.1111111111111111]]),
}


@dataclass(frozen=True, eq=False)
class RadauTableau:
    """Butcher tableau of the s-stage Radau IIA method.

    Attributes
    ----------
    stages : int
    c : (s,) ndarray
        Collocation nodes in (0, 1], ``c[-1] == 1``.
    A : (s, s) ndarray
        Stage coefficients.
    b : (s,) ndarray
        Weights (equal to the last row of A).
    order : int
        ``2 s - 1``.
    nodes : (s + 1,) ndarray
        ``[0, c_1, ..., c_s]``: the nodes of the collocation polynomial.
    """

    stages: int
    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    order: int
    nodes: np.ndarray


def radau_iia(stages: int) -> RadauTableau:
    """The Radau IIA tableau for ``stages`` stages, 1 <= stages <= :data:`MAX_STAGES`.

    Raises
    ------
    SimulationError
        For a number of stages that is not a whole number in 1 .. MAX_STAGES.

    Examples
    --------
    >>> tab = radau_iia(3)
    >>> round(float(tab.c[0]), 12) == round((4 - 6 ** 0.5) / 10, 12)
    True
    >>> radau_iia(12).order
    23
    """
    if isinstance(stages, bool) or not isinstance(stages, (int, np.integer)) or not 1 <= stages <= MAX_STAGES:
        raise SimulationError(
            f"stages must be a whole number from 1 to {MAX_STAGES} (the Radau IIA order is 2 stages - 1), got "
            f"{stages!r}. Fix: use stages=3 (order 5, the default) or up to {MAX_STAGES}.")
    return _tableau(int(stages))


@lru_cache(maxsize=None)
def _tableau(s: int) -> RadauTableau:
    if s in _KEPT:
        c, A = (np.array(v, dtype=float) for v in _KEPT[s])
    else:
        c = radau_nodes(s)
        A = _collocation_matrix(c)
    b = A[-1].copy()
    nodes = np.concatenate([[0.0], c])
    for arr in (c, A, b, nodes):
        arr.setflags(write=False)
    return RadauTableau(stages=s, c=c, A=A, b=b, order=2 * s - 1, nodes=nodes)


def radau_nodes(stages: int) -> np.ndarray:
    """The s Radau IIA nodes (ascending, the last is 1), computed stably.

    Eigenvalues of the Jacobi matrix of ``P_{s-1}^{(1,0)}`` on [0, 1], then
    one Newton step on its recurrence; see the module docstring.

    Examples
    --------
    >>> radau_nodes(2)
    array([0.33333333, 1.        ])
    """
    n = int(stages) - 1
    if n == 0:
        return np.array([1.0])
    k = np.arange(n, dtype=float)
    diagonal = 0.5 * (1.0 - 1.0 / ((2 * k + 1) * (2 * k + 3)))
    k = k[1:]
    off = 0.5 * np.sqrt(k * (k + 1)) / (2 * k + 1)
    c = np.sort(eigh_tridiagonal(diagonal, off, eigvals_only=True))
    p, dp = _jacobi_1_0(n, 2.0 * c - 1.0)
    c = c - p / (2.0 * dp)
    return np.concatenate([c, [1.0]])


def _jacobi_1_0(n: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P_n^{(1,0)}(x)`` and its derivative in x by the three-term recurrence (n >= 1)."""
    a = 1.0  # alpha = 1, beta = 0
    p0, p1 = np.ones_like(x), 0.5 * (a + (a + 2.0) * x)
    d0, d1 = np.zeros_like(x), np.full_like(x, 0.5 * (a + 2.0))
    for k in range(2, n + 1):
        s2 = 2 * k + a
        c1 = 2.0 * k * (k + a) * (s2 - 2.0)
        c2 = (s2 - 1.0) * a * a
        c3 = (s2 - 2.0) * (s2 - 1.0) * s2
        c4 = 2.0 * (k + a - 1.0) * (k - 1.0) * s2
        p0, p1 = p1, ((c2 + c3 * x) * p1 - c4 * p0) / c1
        d0, d1 = d1, ((c2 + c3 * x) * d1 + c3 * p0 - c4 * d0) / c1
    return p1, d1


def _collocation_matrix(c: np.ndarray) -> np.ndarray:
    """``a_ij = int_0^{c_i} l_j(t) dt`` by s-point Gauss-Legendre on each [0, c_i]."""
    s = c.size
    t, w = np.polynomial.legendre.leggauss(s)
    t, w = 0.5 * (t + 1.0), 0.5 * w
    points = c[:, None] * t[None, :]          # (i, k): quadrature points on [0, c_i]
    basis = lagrange_matrix(c, points.reshape(-1)).reshape(s, s, s)  # (i, k, j)
    return c[:, None] * np.einsum("k,ikj->ij", w, basis)


def lagrange_matrix(nodes, points) -> np.ndarray:
    """``L[p, l] = l_l(points[p])`` for the Lagrange basis on ``nodes``.

    Parameters
    ----------
    nodes : (q,) array_like
    points : (M,) array_like

    Returns
    -------
    (M, q) ndarray
    """
    nodes = np.asarray(nodes, dtype=float)
    points = np.atleast_1d(np.asarray(points, dtype=float))
    out = np.ones((points.size, nodes.size))
    for j, xj in enumerate(nodes):
        for m, xm in enumerate(nodes):
            if m != j:
                out[:, j] *= (points - xm) / (xj - xm)
    return out


def newton_stages(residual, jacobian, V0, iterations: int, simplified: bool = False):
    """Unrolled Newton iterations on the stage equations (CasADi MX).

    Parameters
    ----------
    residual, jacobian : callables
        ``residual(V)`` -> MX column of the stage equations; ``jacobian(V)``
        -> its exact Jacobian (built by CasADi AD).
    V0 : MX
        Predictor.
    iterations : int
        Number of Newton iterations (a fixed count: the run is one
        compiled call, so there is no data-dependent exit; the final residual
        is returned and checked by the driver).
    simplified : bool
        Evaluate the (exact) Jacobian once, at the predictor, and reuse it in
        every iteration (Hairer-Wanner's simplified Newton): linear instead of
        quadratic convergence, a third of the Jacobian evaluations.

    Returns
    -------
    V : MX
        The iterate after ``iterations`` steps.
    res_inf : MX
        max |residual(V)| at that iterate.
    """
    import casadi as ca

    V = V0
    J0 = jacobian(V0) if simplified else None
    for _ in range(iterations):
        V = V - ca.solve(J0 if simplified else jacobian(V), residual(V), "qr")
    return V, ca.mmax(ca.fabs(residual(V)))
