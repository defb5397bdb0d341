"""The quadratic costs of the paper from trajectory arrays: eq. (21) and eq. (22).

Independent of the law object: ``t``, ``x_tilde`` and ``u`` from any
simulation (``traj.t``, ``traj.x_tilde``, ``traj.u_dev``) and the weights. The
law's own analytic values are :meth:`SuppressionLaw.cost` and
:meth:`SuppressionLaw.average_cost` (:mod:`auv_symbolic.gains`); the tests
compare the two.
"""

from __future__ import annotations

import numpy as np

from ._arrays import as_matrix, as_vector
from .errors import ArgumentValueError, ShapeError

__all__ = ["quadratic_cost", "average_cost"]


def _integrand(t, x_tilde, u, Q, R) -> tuple[np.ndarray, np.ndarray]:
    t = as_vector(t, "t")
    x = np.atleast_2d(np.asarray(x_tilde, dtype=float))
    uu = np.atleast_2d(np.asarray(u, dtype=float))
    if x.shape[-1] != t.size or uu.shape[-1] != t.size:
        raise ShapeError(f"x_tilde {x.shape} and u {uu.shape} must have time ({t.size} samples) "
                         "along the last axis")
    Q = as_matrix(Q, "Q", (x.shape[0], x.shape[0]))
    R = as_matrix(R, "R", (uu.shape[0], uu.shape[0]))
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(uu))):
        raise ArgumentValueError("x_tilde and u must be finite")
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ArgumentValueError("t must hold at least two strictly increasing times")
    return t, np.einsum("ik,ij,jk->k", x, Q, x) + np.einsum("ik,ij,jk->k", uu, R, uu)


def quadratic_cost(t, x_tilde, u, Q, R, method: str = "simpson") -> float:
    """Eq. (21) from trajectory arrays: ``int x~^T Q x~ + u^T R u dt`` over ``t``.

    Parameters
    ----------
    t : (N,) array_like
        Strictly increasing times (s).
    x_tilde : (n, N) array_like
        Transformed state ``x~`` at those times.
    u : (p, N) array_like
        Input.
    Q, R : array_like
        Weights.
    method : {"simpson", "trapezoid"}
        Quadrature rule (composite Simpson is 4th order on a uniform grid).

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> round(quadratic_cost(t, np.ones((1, 11)), np.zeros((1, 11)), [[2.0]], [[1.0]]), 12)
    2.0
    """
    from scipy.integrate import simpson, trapezoid

    t, f = _integrand(t, x_tilde, u, Q, R)
    if method == "simpson":
        return float(simpson(f, x=t))
    if method == "trapezoid":
        return float(trapezoid(f, x=t))
    raise ArgumentValueError(f"method must be 'simpson' or 'trapezoid', got {method!r}")


def average_cost(t, x_tilde, u, Q, R, method: str = "simpson") -> float:
    """Eq. (22) from trajectory arrays: :func:`quadratic_cost` divided by the duration.

    For a long window (many periods of the slowest harmonic, after the
    transient) it approaches the limit of eq. (22).

    Parameters
    ----------
    t : (M,) array_like
        Sample times (s), increasing.
    x_tilde : (n, M) array_like
        The law's transformed state at those times.
    u : (p, M) array_like
        The law's command (deviation from trim) at those times.
    Q : (n, n) array_like
        State weight, symmetric positive semidefinite.
    R : (p, p) array_like
        Input weight, symmetric positive definite.
    method : {"simpson", "trapezoid"}
        Quadrature rule in time.

    Returns
    -------
    float
        ``(1 / T) int_0^T (x_tilde' Q x_tilde + u' R u) dt`` with ``T = t[-1] - t[0]``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 2 * np.pi, 2001)
    >>> round(average_cost(t, np.sin(t)[None], np.zeros((1, t.size)), [[1.0]], [[1.0]]), 8)
    0.5
    """
    t_arr = as_vector(t, "t")
    return quadratic_cost(t_arr, x_tilde, u, Q, R, method) / float(t_arr[-1] - t_arr[0])
