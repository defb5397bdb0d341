"""Zeros of a real function of frequency: a dense grid, then root refinement.

A grid finds a sign change; a zero the grid steps over twice (a tangency,
or two zeros between neighbouring points) shows up as a local minimum of
``|f|`` instead, which is minimised locally to decide (when it is small
against the change to the neighbouring points: a smooth function cannot
dip further than that between them). Every zero is refined by Brent's
method on the exact function.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq, minimize_scalar


def grid_zeros(f, grid: np.ndarray, values: np.ndarray | None = None, *, xtol: float = 1e-14,
               touch_tol: float = 1e-9) -> list[float]:
    """Zeros of ``f`` (a vectorised real function) on ``[grid[0], grid[-1]]``.

    Parameters
    ----------
    f : callable
        ``f(array) -> array`` of the same size; continuous.
    grid : (K,) ndarray
        Increasing points.
    values : (K,) ndarray, optional
        ``f(grid)`` if already computed.
    xtol : float
        Relative tolerance of the refined zeros.
    touch_tol : float
        A local minimum of ``|f|`` at most this small counts as a zero (a
        tangency, or a pair of zeros closer than the grid).

    Returns
    -------
    list of float, increasing.
    """
    grid = np.asarray(grid, dtype=float)
    v = np.asarray(f(grid) if values is None else values, dtype=float)
    scalar = lambda x: float(f(np.array([x]))[0])  # noqa: E731
    zeros: list[float] = []
    exact = np.flatnonzero(v == 0.0)
    zeros.extend(float(grid[k]) for k in exact)
    sign = np.sign(v)
    brackets = np.flatnonzero(sign[:-1] * sign[1:] < 0)
    for k in brackets:
        a, b = float(grid[k]), float(grid[k + 1])
        zeros.append(float(brentq(scalar, a, b, xtol=xtol * max(abs(a), 1e-300), rtol=4 * np.finfo(float).eps,
                                  maxiter=200)))
    av = np.abs(v)
    bracketed = np.zeros(grid.size, dtype=bool)
    bracketed[brackets] = True
    bracketed[brackets + 1] = True
    for k in range(1, grid.size - 1):
        if bracketed[k]:
            continue
        if not (av[k] <= av[k - 1] and av[k] <= av[k + 1]) or av[k] == 0.0:
            continue
        # between the grid points, the parabola through three values dips below the middle one by at
        # most a quarter of the larger change to a neighbour; a zero is looked for up to twice that
        if av[k] > 2.0 * max(abs(v[k] - v[k - 1]), abs(v[k + 1] - v[k])):
            continue
        lo, hi = float(grid[k - 1]), float(grid[k + 1])
        res = minimize_scalar(lambda x: abs(scalar(x)), bounds=(lo, hi), method="bounded",
                              options={"xatol": xtol * hi})
        if res.fun > touch_tol:
            continue
        # |f| dips to zero between grid points: resolve the dip on a finer grid
        sub = np.linspace(lo, hi, 65)
        sv = np.asarray(f(sub), dtype=float)
        inner = np.flatnonzero(np.sign(sv[:-1]) * np.sign(sv[1:]) < 0)
        for j in inner:
            zeros.append(float(brentq(scalar, float(sub[j]), float(sub[j + 1]), xtol=xtol * hi)))
        if inner.size == 0:
            zeros.append(float(res.x))  # a tangency: f touches zero without changing sign
    return sorted(zeros)
