"""Past values: the initial history and the distributed-delay quadrature.

The grid has a fixed step ``h = tau / N``; every step k stores a *block*, the
values of the collocation polynomial at the nodes ``t_k + theta_l h`` with
``theta = [0, c_1, ..., c_s]`` (start value and stage values). A delayed stage
value ``x(t_k + c_i h - tau)`` is then exactly stage i of the block N steps
back: no interpolation.

The law's memory term

    I(t) = int_{t - tau}^{t} expm(A (t - tau - h')) A1 x(h') dh'

is computed by quadrature over the stored blocks, at every stage time
``t = t_k + c_i h``:

* steps lying wholly inside the window use the Radau rule of the collocation
  nodes (weights ``h b_l``, nodes ``c_l``): it is exact for polynomials of
  degree ``2s - 2`` and, like the method itself, of order ``2s - 1`` at the grid
  (the sum is what the Radau method would give for the quadrature ODE
  ``v' = expm(A (t - tau - h')) A1 x(h')``);
* the two partial steps at the ends of the window (the window ends at a stage
  time, so it is not aligned with the grid) integrate the collocation
  polynomial exactly against the matrix exponential (Gauss-Legendre on the
  piece); the current step's piece is implicit in the stage values and goes
  into the Newton system.

Every weight matrix depends only on ``(A, A1, h, c)``, not on k, so they are
computed once.

Why not an extra ODE: differentiating ``I`` gives
``I' = A I + expm(-A tau) A1 x(t) - A1 x(t - tau)``, whose homogeneous part is
``A`` itself. Integrating that (or the paper's ``x_tilde' = A x_tilde + B u + D w``)
alongside the plant is unstable when ``A`` has eigenvalues with positive real
part: round-off and truncation errors in ``I`` grow like
``exp(max Re(lambda(A)) t)``, and ``x = x_tilde - I`` is then the difference
of two growing quantities, even when the closed loop is stable. The
quadrature over the window never amplifies anything outside the window
(``||expm(A s)||`` for ``s`` in ``[-tau, 0]`` only). Example
(``tests/test_simulate_accuracy.py``): ``x' = 0.5 x + 0.5 x(t - 0.1) + u`` has
``A = 0.954``; under its LQR law ``A - B K = -1.38``. From ``x(0) = 1`` the
quadrature gives ``|x(40)| ~ 1e-24``; the ODE form, solved by DOP853 at
rtol 1e-12, gives ``x(40) = -1.7e4``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import ArgumentTypeError, ArgumentValueError, ShapeError
from .radau import RadauTableau, lagrange_matrix
from .trajectory import Trajectory

_GL_POINTS = 16  # Gauss-Legendre points per partial step: exact to round-off for h ||A|| <~ 1


class History:
    """The state on ``[-tau, 0]``: a constant, a function of t, or a past Trajectory.

    Parameters
    ----------
    value : array_like (n,), callable or Trajectory
        * constant: the state before t = 0;
        * callable ``phi(t)``: ``t`` a (M,) array of times <= 0, returning an
          (n, M) array (an (n,) result for a scalar call is accepted too);
        * a :class:`Trajectory`: its dense output over its last ``tau``
          seconds, its end time mapped to t = 0. When both the past run and
          the new plant have a trim trajectory (nonlinear plants), the past
          run's deviation from its reference is continued (positions that
          grow along the path restart at the operating point).
    n : int
        Number of states expected.
    reference : callable, optional
        The new plant's trim trajectory ``t -> x*(t)`` (None for a linear plant).

    Raises
    ------
    ArgumentTypeError
        ``value`` is neither numbers, a function nor a Trajectory.
    ShapeError
        A constant or a Trajectory with another number of states.
    ArgumentValueError
        A constant with a non-finite entry.
    """

    def __init__(self, value, n: int, reference: Callable | None = None):
        self.n = int(n)
        self._t_min = -math.inf
        if isinstance(value, Trajectory):
            self._values = self._continuation(value, reference)
        elif callable(value):
            self._values = lambda t: _evaluate(value, t, self.n)
        else:
            const = _constant(value, self.n)
            self._values = lambda t: np.repeat(const[:, None], t.size, axis=1)

    def _continuation(self, traj: Trajectory, reference):
        if traj.x.shape[0] != self.n:
            raise ShapeError(f"history trajectory has {traj.x.shape[0]} states, the plant has {self.n}")
        t_end = float(traj.t[-1])
        self._t_min = float(traj.t[0]) - t_end - float(traj.tau)
        if reference is not None and traj.reference is not None:
            # nonlinear plant: continue the past run's DEVIATION from its reference, so the new
            # run's growing positions restart at the operating point (x_n = op.x_n at t = 0)
            fun = lambda t: traj.dense_dev(t + t_end) + reference(t)  # noqa: E731
        else:
            fun = lambda t: traj(t + t_end)  # noqa: E731
        return lambda t: np.asarray(fun(t), dtype=float).reshape(self.n, t.size)

    def __call__(self, t) -> np.ndarray:
        """History values at times ``t`` (M,) -> (n, M), validated."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.size and t.min() < self._t_min - 1e-12:
            raise ArgumentValueError(f"the history trajectory covers t >= {self._t_min:g} s only (relative to "
                                     f"the new start), the run needs t = {t.min():g} s: continue from a run at "
                                     "least tau long")
        vals = self._values(t)
        if not np.all(np.isfinite(vals)):
            bad = int(np.argwhere(~np.isfinite(vals))[0][1])
            raise ArgumentValueError(f"history holds a non-finite value at t = {t[bad]:g} s")
        return vals


def _constant(value, n: int) -> np.ndarray:
    """A constant history as a finite (n,) array."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"history must be an array of {n} states, a function of t or a "
                                f"Trajectory, got {value!r}") from None
    if arr.ndim == 0 and n == 1:
        arr = arr.reshape(1)
    if arr.shape != (n,):
        raise ShapeError(f"history has shape {arr.shape}, expected ({n},): one value per state")
    if not np.all(np.isfinite(arr)):
        raise ArgumentValueError(f"history holds a non-finite value: {arr}")
    return arr


def _evaluate(fun, t: np.ndarray, n: int) -> np.ndarray:
    """Call the user function on the array of times; fall back to one call per time."""
    shape = None
    try:
        raw = fun(t)
        shape = np.shape(raw)
        vectorised = _as_values(raw, n, t.size)
    except Exception:  # noqa: BLE001 - a scalar-only function; try point by point below
        vectorised = None
    if vectorised is not None:
        return vectorised
    cols = []
    for ti in t:
        try:
            col = _as_values(fun(float(ti)), n, 1)
        except Exception as exc:  # noqa: BLE001 - a user function; say which
            if shape is not None:  # it takes arrays, and gave the wrong shape
                raise ShapeError(f"history function returned shape {shape} for {t.size} times; expected "
                                 f"({n}, {t.size}): one row per state") from None
            raise ArgumentValueError(f"history function failed at t = {ti:g} s: {exc!r}") from None
        if col is None:
            got = np.shape(fun(float(ti)))
            raise ShapeError(f"history function returned shape {got} at t = {ti:g} s; expected ({n},) "
                             f"for a scalar t or ({n}, M) for M times (one row per state)")
        cols.append(col[:, 0])
    return np.column_stack(cols)


def _as_values(raw, n: int, m: int):
    """``raw`` as an (n, m) float array, or None if it has another shape."""
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.shape == (n, m):
        return arr
    if arr.size == n * m and (arr.ndim == 1 or arr.shape == (m, n) and n != m) and (n == 1 or m == 1):
        return arr.reshape(n, m)
    return None


def history_blocks(history: History, tab: RadauTableau, h: float, n_blocks: int) -> np.ndarray:
    """Blocks of steps ``-n_blocks .. -1``: history values at the nodes.

    Returns
    -------
    (n_blocks, s + 1, n) ndarray
    """
    if n_blocks == 0:
        return np.zeros((0, tab.stages + 1, history.n))
    starts = h * np.arange(-n_blocks, 0)
    times = (starts[:, None] + h * tab.nodes[None, :]).reshape(-1)
    times[-1] = 0.0 if abs(times[-1]) < 1e-15 else times[-1]
    vals = history(times)  # (n, n_blocks*(s+1))
    return vals.T.reshape(n_blocks, tab.stages + 1, history.n)


def expm_batch(A: np.ndarray, args: np.ndarray) -> np.ndarray:
    """``expm(A * a)`` for every ``a`` of ``args``, in one batched call: (len(args), n, n)."""
    import scipy.linalg

    args = np.asarray(args, dtype=float).reshape(-1)
    if args.size == 0:
        return np.zeros((0,) + A.shape)
    return np.asarray(scipy.linalg.expm(A[None, :, :] * args[:, None, None]))


@dataclass(frozen=True, eq=False)
class DistributedDelayQuadrature:
    """Weights of ``I(t_k + c_i h)`` on the stored blocks (see module docstring).

    Attributes
    ----------
    window : (s, n, n_window * (s+1) * n) ndarray
        ``window[i] @ vec(blocks k-n_window .. k-1)`` is the part of I at stage i
        from past steps (block-major, then node, then state).
    current : (s, n, (s+1) * n) ndarray
        ``current[i] @ vec([x_k, Z_1, ..., Z_s])``: the part from the current step.
    n_delay : int
        Steps in the law's delay (tau / h).
    """

    window: np.ndarray
    current: np.ndarray
    n_delay: int

    @classmethod
    def build(cls, A, A1, n_delay: int, h: float, tab: RadauTableau, n_window: int | None = None):
        """Weights for the law matrices ``A``, ``A1`` with ``tau = n_delay * h``.

        ``n_window >= n_delay`` pads the window (the plant may need a longer one).
        """
        A = np.asarray(A, dtype=float)
        A1 = np.asarray(A1, dtype=float)
        n = A.shape[0]
        s = tab.stages
        q_nodes = s + 1
        n_window = n_delay if n_window is None else n_window
        tau = n_delay * h
        window = np.zeros((s, n, n_window, q_nodes, n))
        current = np.zeros((s, n, q_nodes, n))
        if n_delay == 0 or not np.any(A1):
            return cls(window.reshape(s, n, -1), current.reshape(s, n, -1), n_delay)
        gl_x, gl_w = np.polynomial.legendre.leggauss(_GL_POINTS)
        # every argument of expm(A arg) the weights need, in one batched expm (not one call each):
        # the two partial pieces of every stage (current step, oldest step) at the Gauss-Legendre
        # points, and the Radau nodes of the whole steps in between
        pieces = []  # (stage, lo, hi, shift, current?) of the partial steps
        for i in range(s):
            pieces.append((i, 0.0, float(tab.c[i]), -tau, True))   # current step [t_k, t_k + c_i h]
            pieces.append((i, float(tab.c[i]), 1.0, 0.0, False))   # oldest step [c_i h, h] of step k - n_delay
        thetas, weights, args = [], [], []
        for i, lo, hi, shift, _ in pieces:
            th = 0.5 * (hi - lo) * gl_x + 0.5 * (hi + lo)
            thetas.append(th)
            weights.append(0.5 * (hi - lo) * gl_w)
            args.append((tab.c[i] - th) * h + shift)
        q_back = np.arange(1, n_delay)  # whole steps 1 .. n_delay - 1 back
        whole = (q_back[:, None, None] - n_delay + tab.c[None, :, None] - tab.c[None, None, :]) * h  # (q, i, l)
        all_args = np.concatenate([np.concatenate(args), whole.reshape(-1)])
        E = expm_batch(A, all_args) @ A1                       # (count, n, n)
        n_gl = _GL_POINTS
        for k, (i, lo, hi, _, is_current) in enumerate(pieces):
            if hi - lo <= 0.0:
                continue
            L = lagrange_matrix(tab.nodes, thetas[k])          # (G, q)
            Eg = E[k * n_gl:(k + 1) * n_gl]                    # (G, n, n)
            # h int_lo^hi expm(A((c_i - theta) h + shift)) A1 l_l(theta) dtheta, per node l -> (n, q, n)
            part = np.einsum("g,gl,gab->alb", h * weights[k], L, Eg)
            if is_current:
                current[i] += part
            else:
                window[i, :, n_window - n_delay] += part
        if n_delay > 1:
            # the Radau rule on the stage values (nodes 1..s) of the whole steps q = 1 .. n_delay - 1 back
            Ew = E[len(pieces) * n_gl:].reshape(n_delay - 1, s, s, n, n)  # (q, i, l, n, n)
            window[:, :, n_window - q_back, 1:] += h * np.einsum("l,qilab->iaqlb", tab.b, Ew)
        return cls(window.reshape(s, n, -1), current.reshape(s, n, -1), n_delay)

    def evaluate(self, window_blocks: np.ndarray, current_block: np.ndarray) -> np.ndarray:
        """I at the s stage times of a step, from numpy blocks.

        Parameters
        ----------
        window_blocks : (n_window, s+1, n) ndarray
        current_block : (s+1, n) ndarray

        Returns
        -------
        (n, s) ndarray
        """
        wv = window_blocks.reshape(-1)
        cv = current_block.reshape(-1)
        return np.stack([self.window[i] @ wv + self.current[i] @ cv for i in range(self.window.shape[0])],
                        axis=1)
