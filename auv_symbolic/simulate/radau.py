"""Radau IIA collocation: the tableau, the collocation polynomial and the
Newton solve of the stage equations, built as CasADi expressions.

The s-stage Radau IIA method is the collocation method whose nodes are the
zeros of ``d^(s-1)/dt^(s-1) [t^(s-1) (t - 1)^s]`` on [0, 1]. It has order
``2s - 1`` at the grid points, stage order ``s``, is L-stable and stiffly
accurate (``c_s = 1``: the step result is the last stage). The coefficients
are computed here, not tabulated, for any s (1, 2, 3 are the ones tested):
``a_ij = int_0^{c_i} l_j``, ``b_j = int_0^1 l_j`` with ``l_j`` the Lagrange
basis on the nodes ``c``.

Dense output uses the collocation polynomial through ``(0, x_k)`` and the
stage values ``(c_i, Z_i)``: degree s, exact for the stage values, accurate to
O(h^(s+1)) between the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import polynomial as P

from ..errors import SimulationError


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


@lru_cache(maxsize=None)
def radau_iia(stages: int) -> RadauTableau:
    """The Radau IIA tableau for ``stages`` stages (coefficients computed).

    Examples
    --------
    >>> tab = radau_iia(3)
    >>> round(float(tab.c[0]), 12) == round((4 - 6 ** 0.5) / 10, 12)
    True
    """
    s = int(stages)
    if s < 1 or s != stages:
        raise SimulationError(f"stages must be a positive integer, got {stages!r}")
    # t^(s-1) (t-1)^s, differentiated s-1 times
    poly = P.polymul(P.polypow([0.0, 1.0], s - 1), P.polypow([-1.0, 1.0], s))
    poly = P.polyder(poly, s - 1) if s > 1 else poly
    c = np.sort(np.real(P.polyroots(poly)))
    # polish the roots with Newton on the exact polynomial
    dpoly = P.polyder(poly)
    for _ in range(3):
        c = c - P.polyval(c, poly) / P.polyval(c, dpoly)
    c[-1] = 1.0
    A = np.empty((s, s))
    b = np.empty(s)
    for j in range(s):
        lj = _lagrange_poly(c, j)
        ilj = P.polyint(lj)
        A[:, j] = P.polyval(c, ilj) - P.polyval(0.0, ilj)
        b[j] = P.polyval(1.0, ilj) - P.polyval(0.0, ilj)
    for arr in (c, A, b):
        arr.setflags(write=False)
    nodes = np.concatenate([[0.0], c])
    nodes.setflags(write=False)
    return RadauTableau(stages=s, c=c, A=A, b=b, order=2 * s - 1, nodes=nodes)


def _lagrange_poly(nodes: np.ndarray, j: int) -> np.ndarray:
    """Coefficients (ascending) of the Lagrange basis polynomial l_j on ``nodes``."""
    coef = np.array([1.0])
    for m, xm in enumerate(nodes):
        if m != j:
            coef = P.polymul(coef, np.array([-xm, 1.0]) / (nodes[j] - xm))
    return coef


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
