"""The delay-free transformation (the reference paper's eqs 19-20).

``A = A0 + expm(-tau A) A1`` solved by Newton's method with the exact
derivative (Frechet derivative of the matrix exponential, solved row by row
in the eigenbasis), started from a few fixed-point steps; the sufficient
condition for the fixed point to contract (:func:`fixed_point_contraction`);
the result, :class:`DelayFreeModel`, holds the :class:`LinearDelayModel` it
was built from and reads like it (delegating properties).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import scipy.linalg as sla
from scipy.special import lambertw

from .._arrays import FrozenArrays, as_matrix, as_vector, delay_seconds, positive_number, readonly, whole_number
from .._blas import one_blas_thread
from ..errors import ArgumentValueError, DelaySpecError, DesignError
from .model import LinearDelayModel, require_linear_model
from .roots import CharacteristicRoots, characteristic_roots, match_roots, root_residuals, sort_roots

__all__ = ["DelayFreeModel", "delay_free", "delay_free_residual", "fixed_point_contraction"]


def delay_free_residual(A, A0, A1, tau: float) -> tuple[float, float]:
    """Residual of the delay-free matrix equation ``A = A0 + expm(-tau A) A1``.

    Parameters
    ----------
    A, A0, A1 : (n, n) array_like
        Candidate solution and the model's matrices (1/s).
    tau : float
        Delay (s).

    Returns
    -------
    absolute, relative : float
        ``||A - A0 - expm(-tau A) A1||_F`` and that norm divided by
        ``||A0||_F + ||expm(-tau A) A1||_F`` (a scale that is never zero for
        a non-trivial model).

    Examples
    --------
    >>> import numpy as np
    >>> delay_free_residual(np.eye(1) * 3.0, [[1.0]], [[2.0]], 0.0)
    (0.0, 0.0)
    """
    A = np.asarray(A, dtype=float)
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    EA1 = sla.expm(-tau * A) @ A1
    absolute = float(np.linalg.norm(A - A0 - EA1))
    scale = float(np.linalg.norm(A0) + np.linalg.norm(EA1))
    return absolute, (absolute / scale if scale > 0.0 else absolute)


def fixed_point_contraction(A0, A1, tau: float, ord: Any = 2) -> dict[str, float | bool]:
    """Sufficient condition for the fixed point ``A <- A0 + expm(-tau A) A1`` to contract.

    Derivation. Write ``a0 = ||A0||``, ``a1 = ||A1||`` (any submultiplicative
    norm; the spectral norm by default) and ``Phi(X) = A0 + expm(-tau X) A1``.
    From ``e^M - e^N = int_0^1 e^{sM} (M - N) e^{(1-s)N} ds`` follows
    ``||e^M - e^N|| <= ||M - N|| exp(max(||M||, ||N||))``, hence on the ball
    ``||X|| <= rho``::

        ||Phi(X) - Phi(Y)|| <= tau a1 exp(tau rho) ||X - Y||,
        ||Phi(X)||          <= a0 + a1 exp(tau rho).

    ``Phi`` maps the ball into itself when ``rho >= a0 + a1 exp(tau rho)``;
    the smallest such radius is ``rho* = a0 - W0(-tau a1 exp(tau a0)) / tau``
    (principal Lambert-W branch), which exists iff
    ``tau a1 exp(tau a0) <= 1/e``. There the Lipschitz constant is
    ``q = tau a1 exp(tau rho*) = tau (rho* - a0) = -W0(-tau a1 exp(tau a0))``,
    and ``q < 1`` exactly when ``tau a1 exp(tau a0 + 1) < 1``. Under that
    condition the equation has exactly one solution with ``||A|| <= rho*``,
    the iteration from any start in the ball converges to it linearly with
    factor ``q``, and ``||A_k - A|| <= q^k / (1 - q) ||A_1 - A_0||``. The
    start ``A0 + A1`` lies in the ball (``||A0 + A1|| <= a0 + a1 <= rho*``).
    Other solutions (other choices of n characteristic roots) may lie
    outside it. The condition is sufficient, not necessary: the iteration
    often converges beyond it, and Newton's method does not need it.

    Parameters
    ----------
    A0, A1 : (n, n) array_like
        Current-state and delayed-state matrices (1/s).
    tau : float
        Delay (s).
    ord : optional
        Matrix norm passed to ``numpy.linalg.norm`` (default 2).

    Returns
    -------
    dict
        ``contracts`` (bool), ``q`` (contraction factor, ``nan`` if no ball
        exists), ``rho`` (radius of the invariant ball, 1/s), ``x`` (the
        quantity ``tau a1 exp(tau a0)``, which must be < 1/e).

    Examples
    --------
    >>> c = fixed_point_contraction([[-0.594, 1.0597], [-3.9403, -0.396]], [[0, 2], [2, 0]], 0.1)
    >>> bool(c["contracts"]), round(c["q"], 3)
    (True, 0.483)
    """
    a0 = float(np.linalg.norm(np.asarray(A0, dtype=float), ord))
    a1 = float(np.linalg.norm(np.asarray(A1, dtype=float), ord))
    try:
        x = tau * a1 * math.exp(tau * a0)
    except OverflowError:  # tau a0 > 709: far from contracting (a 1000 s delay)
        x = math.inf
    if tau == 0.0 or a1 == 0.0:
        return {"contracts": True, "q": 0.0, "rho": a0 + a1, "x": x}
    if x > 1.0 / math.e:
        return {"contracts": False, "q": float("nan"), "rho": float("nan"), "x": x}
    w = float(np.real(lambertw(-x, 0)))
    q = -w
    return {"contracts": q < 1.0, "q": q, "rho": a0 + q / tau, "x": x}


def _newton_step(X: np.ndarray, F: np.ndarray, A1: np.ndarray, tau: float) -> tuple[np.ndarray, str]:
    """Solve the Newton equation ``E + tau L(-tau X, E) A1 = -F`` for the step ``E``.

    With ``-tau X = V diag(l) V^-1`` the Frechet derivative is
    ``L(-tau X, E) = V ((V^-1 E V) o Phi) V^-1`` with the divided
    differences ``Phi_ij = (e^li - e^lj) / (li - lj)`` (Daleckii-Krein).
    In the eigenbasis (``E~ = V^-1 E V``, ``A1~ = V^-1 A1 V``) the equation
    reads ``E~ + tau (E~ o Phi) A1~ = -F~``, and row i of ``E~`` appears
    only in row i: n separate n x n systems
    ``e_i (I + tau diag(Phi_i) A1~) = -f_i``, O(n^4) flops in all instead
    of the O(n^6) of the n^2 x n^2 Kronecker system. When V is badly
    conditioned the Kronecker matrix is built column by column from
    ``scipy.linalg.expm_frechet`` instead (robust, slower).
    """
    n = X.shape[0]
    Y = -tau * X
    lam, V = np.linalg.eig(Y)
    condV = np.linalg.cond(V)
    if np.isfinite(condV) and condV < 1e6:
        Vi = np.linalg.inv(V)
        d = lam[:, None] - lam[None, :]
        near = np.abs(d) < 1e-8 * np.maximum(1.0, np.abs(lam)[:, None])
        safe = np.where(near, 1.0, d)
        phi = np.where(near, np.exp(0.5 * (lam[:, None] + lam[None, :])),
                       np.exp(lam[None, :]) * np.expm1(safe) / safe)
        A1t = Vi @ A1 @ V
        Ft = Vi @ F @ V
        # row systems, transposed for a batched solve: (I + tau diag(phi_i) A1~)^T e_i^T = -f_i^T
        M = np.eye(n)[None, :, :] + tau * phi[:, :, None] * A1t[None, :, :]
        Et = np.linalg.solve(np.transpose(M, (0, 2, 1)), -Ft[:, :, None])[:, :, 0]
        return (V @ Et @ Vi).real, "eig-rows"
    K = np.empty((n * n, n * n))
    E = np.zeros((n, n))
    for k in range(n * n):
        i, j = k % n, k // n
        E[i, j] = 1.0
        K[:, k] = sla.expm_frechet(Y, E, compute_expm=False).reshape(-1, order="F")
        E[i, j] = 0.0
    J = np.eye(n * n) + tau * (np.kron(A1.T, np.eye(n)) @ K)
    step = np.linalg.solve(J, -F.reshape(-1, order="F")).reshape(n, n, order="F")
    return step, "frechet-kron"


@dataclass(frozen=True, eq=False)
class DelayFreeModel(FrozenArrays):
    """The delay-free form of a :class:`LinearDelayModel` (paper eq. 20).

    ``x~' = A x~ + B u + D w`` with ``A = A0 + expm(-tau A) A1`` and
    ``x~(t) = x(t) + int_{t-tau}^t expm(A (t - tau - h)) A1 x(h) dh``.

    Attributes
    ----------
    A : (n, n) ndarray
        Solution of the matrix equation (1/s).
    model : LinearDelayModel
        The delay model it was built from.
    residual : float
        Relative residual ``||A - A0 - e^{-tau A} A1||_F / (||A0||_F + ||e^{-tau A} A1||_F)``.
    residual_abs : float
        The absolute residual (1/s).
    iterations : int
        Newton iterations (not counting the fixed-point start-up iterations).
    method : str
        How ``A`` was found, e.g. ``"newton(eig-kron) from fixed-point(3)"``.
    residual_history : tuple of float
        Relative residual after every iterate, start-up included.
    start : str
        Which start converged: ``"fixed-point"``, ``"A0+A1"``, ``"given"`` or ``"no-delay"``.
    eigenvalue_check : (n,) ndarray
        For each eigenvalue ``l`` of ``A`` (order of :attr:`eigenvalues`),
        ``sigma_min(Delta(l)) / ||Delta(l)||_2`` with
        ``Delta(s) = s I - A0 - A1 e^{-s tau}``: about 1e-16 when ``l`` is a
        characteristic root, as it must be for any solution ``A``.
    contraction : dict
        :func:`fixed_point_contraction` of the model.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-0.594, 1.0597], [-3.9403, -0.396]],
    ...                              A1=[[0, 2], [2, 0]], B=[0, 3], tau=0.1)
    >>> dfree = auv.delay_free(paper)
    >>> dfree.residual < 1e-12, dfree.iterations <= 10
    (True, True)
    """

    A: np.ndarray
    model: LinearDelayModel
    residual: float
    residual_abs: float
    iterations: int
    method: str
    residual_history: tuple[float, ...]
    start: str
    eigenvalue_check: np.ndarray
    contraction: Mapping[str, Any]

    # delegating properties: a DelayFreeModel reads like its LinearDelayModel
    A0 = property(lambda self: self.model.A0, doc="Current-state matrix (1/s).")
    A1 = property(lambda self: self.model.A1, doc="Delayed-state matrix (1/s).")
    B = property(lambda self: self.model.B, doc="Input matrix.")
    D = property(lambda self: self.model.D, doc="Disturbance matrix.")
    C = property(lambda self: self.model.C, doc="Output matrix.")
    tau = property(lambda self: self.model.tau, doc="State delay (s).")
    state_names = property(lambda self: self.model.state_names, doc="State names.")
    input_names = property(lambda self: self.model.input_names, doc="Input names.")
    disturbance_names = property(lambda self: self.model.disturbance_names, doc="Disturbance names.")
    output_names = property(lambda self: self.model.output_names, doc="Output names.")
    n_states = property(lambda self: self.model.n_states, doc="Number of states.")
    n_inputs = property(lambda self: self.model.n_inputs, doc="Number of inputs.")
    n_disturbances = property(lambda self: self.model.n_disturbances, doc="Number of disturbances.")
    operating_point = property(lambda self: self.model.operating_point,
                               doc="The OperatingPoint the delay model was linearised at (or None).")
    position_frame = property(lambda self: self.model.position_frame,
                              doc="Coordinates of the horizontal position deviation, 'ned' or 'path'.")

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of ``A`` (1/s), sorted by real part, descending."""
        return sort_roots(np.linalg.eigvals(self.A))

    def match_roots(self, roots: "CharacteristicRoots | None" = None, tol: float = 1e-8) -> np.ndarray:
        """Which characteristic roots the eigenvalues of ``A`` are.

        Parameters
        ----------
        roots : CharacteristicRoots, optional
            Rightmost roots of the delay system; computed with
            ``count = n + 4`` when omitted.
        tol : float
            Relative distance (``|l - s| <= tol max(1, |s|)``) for a match.

        Returns
        -------
        (n,) ndarray of int
            For each entry of :attr:`eigenvalues`, its index in
            ``roots.roots`` (0 = rightmost), or -1 when it is not among them
            (it is then to the left of every listed root).

        Examples
        --------
        >>> from auv_symbolic.examples import liu2022
        >>> delay_free(liu2022.model()).match_roots().tolist()
        [0, 1]
        """
        if roots is None:
            roots = characteristic_roots(self.model, count=self.n_states + 4)
        return match_roots(self.eigenvalues, np.asarray(roots.roots), tol)

    @one_blas_thread
    def initial_transformed_state(self, x0) -> np.ndarray:
        """``x~(0)`` for the constant history ``x(t) = x0`` on ``[-tau, 0]``.

        ``x~(0) = x0 + (int_0^tau expm(-A s) ds) A1 x0`` (eq. 19 at t = 0).
        The paper's eq. (20) writes ``x~(0) = x(0)``, which holds only for a
        zero history.

        Parameters
        ----------
        x0 : (n,) array_like
            Constant initial history (state units).

        Returns
        -------
        (n,) ndarray

        Examples
        --------
        >>> from auv_symbolic.examples import liu2022
        >>> delay_free(liu2022.model()).initial_transformed_state([1.0, 0.0]).round(4)
        array([0.9662, 0.1975])
        """
        x0 = as_vector(x0, "x0", self.n_states)
        return x0 + _integral_expm(-self.A, self.tau) @ (self.A1 @ x0)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary of the result (JSON-ready with ``auv_symbolic.io.to_jsonable``)."""
        return {
            "A": self.A.tolist(), "residual": self.residual, "residual_abs": self.residual_abs,
            "iterations": self.iterations, "method": self.method,
            "residual_history": list(self.residual_history), "start": self.start,
            "eigenvalues": self.eigenvalues, "eigenvalue_check": self.eigenvalue_check.tolist(),
            "contraction": dict(self.contraction), "model": self.model.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], model: LinearDelayModel | None = None) -> "DelayFreeModel":
        """Inverse of :meth:`to_dict`; ``model`` stands in for a missing ``data["model"]``.

        ``A`` is read, not solved again, so it is the same matrix bit for bit.

        Examples
        --------
        >>> from auv_symbolic.examples import liu2022
        >>> d = delay_free(liu2022.model())
        >>> bool(np.array_equal(DelayFreeModel.from_dict(d.to_dict()).A, d.A))
        True
        """
        lin = model if model is not None else LinearDelayModel.from_dict(data["model"])
        return cls(A=readonly(np.asarray(data["A"], dtype=float)), model=lin, residual=float(data["residual"]),
                   residual_abs=float(data["residual_abs"]), iterations=int(data["iterations"]),
                   method=str(data["method"]), residual_history=tuple(float(v) for v in data["residual_history"]),
                   start=str(data["start"]), eigenvalue_check=readonly(np.asarray(data["eigenvalue_check"], float)),
                   contraction=dict(data.get("contraction", {})))

    def __repr__(self) -> str:
        return (f"DelayFreeModel(n={self.n_states}, tau={self.tau:g} s, residual={self.residual:.1e}, "
                f"iterations={self.iterations}, method={self.method!r})")


def _integral_expm(M: np.ndarray, T: float) -> np.ndarray:
    """``int_0^T expm(M s) ds`` from one block exponential (Van Loan)."""
    n = M.shape[0]
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = M
    big[:n, n:] = np.eye(n)
    return sla.expm(big * T)[:n, n:]



#: most iterations delay_free runs per start (10^4 fixed-point steps take about 10 s; Newton needs < 20)
MAX_ITERATIONS = 10000


def _iteration_count(value, name: str) -> int:
    count = whole_number(value, name, 0)
    if count > MAX_ITERATIONS:
        raise ArgumentValueError(f"{name} = {count} is above the limit of {MAX_ITERATIONS} iterations (each costs "
                                 "a matrix exponential; Newton converges in a few). Fix: ask for fewer, or raise "
                                 "auv_symbolic.linear.delay_free.MAX_ITERATIONS.")
    return count


@one_blas_thread
def delay_free(
    lin: LinearDelayModel,
    *,
    tau: float | None = None,
    start: str | np.ndarray = "auto",
    fixed_point_iterations: int = 3,
    max_iterations: int = 20,
    rtol: float = 1e-12,
) -> DelayFreeModel:
    """Solve ``A = A0 + expm(-tau A) A1`` by Newton's method (paper eq. 20).

    Newton's method is applied to ``F(X) = X - A0 - expm(-tau X) A1`` with
    the exact derivative ``F'(X)[E] = E + tau L(-tau X, E) A1``, where
    ``L`` is the Frechet derivative of the matrix exponential; in Kronecker
    form ``vec(F'(X)[E]) = (I + tau (A1^T kron I) K(-tau X)) vec(E)``.
    The Newton equation is solved in the eigenbasis of ``-tau X``, where it
    splits into n systems of size n (see :func:`_newton_step`), or, for a
    badly conditioned eigenbasis, with ``K`` built column by column from
    ``scipy.linalg.expm_frechet``. The residual is always evaluated
    exactly, so an inexact step can only slow convergence.

    Starts, in order (``start="auto"``): (1) ``fixed_point_iterations``
    steps of the fixed point ``X <- A0 + expm(-tau X) A1`` from ``A0 + A1``
    (it contracts under the condition of :func:`fixed_point_contraction`),
    (2) ``A0 + A1`` itself. The first start that converges is returned.

    Every solution ``A`` has eigenvalues that are characteristic roots of the
    delay system: for a left eigenvector ``v^H A = l v^H``,
    ``v^H expm(-tau A) = e^{-l tau} v^H``, so ``v^H (l I - A0 - A1 e^{-l tau}) = 0``.
    The result records this check (:attr:`DelayFreeModel.eigenvalue_check`);
    :meth:`DelayFreeModel.match_roots` says which roots they are. The
    equation may have several solutions (several choices of n roots); the
    starts above pick the one continuous in tau from ``A0 + A1``.

    Parameters
    ----------
    lin : LinearDelayModel
        The delay model (A0, A1, tau in s).
    tau : float, optional
        Override of ``lin.tau`` (s), > 0; the result's model carries it.
    start : {"auto", "fixed-point", "A0+A1"} or (n, n) array_like
        Starting point(s) of Newton's method.
    fixed_point_iterations : int
        Fixed-point steps before Newton in the ``"fixed-point"`` start.
    max_iterations : int
        Newton iterations per start.
    rtol : float
        Required relative residual (see :func:`delay_free_residual`).

    Returns
    -------
    DelayFreeModel

    Raises
    ------
    ArgumentTypeError
        ``lin`` is no LinearDelayModel, or an option of the wrong type.
    DelaySpecError
        If ``tau`` is given and not finite and > 0.
    ArgumentValueError
        An unknown ``start``, a negative iteration count, ``rtol <= 0``.
    DesignError
        If no start converges; the message and ``.residual_history``
        attribute hold the residuals of every attempt.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-0.594, 1.0597], [-3.9403, -0.396]],
    ...                              A1=[[0, 2], [2, 0]], B=[0, 3], tau=0.1)
    >>> auv.delay_free(paper).A.round(4)
    array([[-1.2815,  3.262 ],
           [-2.0141,  0.0285]])
    """
    lin = require_linear_model(lin)
    if tau is not None:
        lin = lin.with_matrices(tau=delay_seconds(tau, "tau", positive=True, error=DelaySpecError))
    tau = lin.tau
    fixed_point_iterations = _iteration_count(fixed_point_iterations, "fixed_point_iterations")
    max_iterations = _iteration_count(max_iterations, "max_iterations")
    rtol = positive_number(rtol, "rtol (relative residual)")
    A0, A1 = lin.A0, lin.A1
    n = lin.n_states
    contraction = fixed_point_contraction(A0, A1, tau)
    if tau == 0.0 or not np.any(A1 != 0.0):
        A = A0 + A1
        absr, rel = delay_free_residual(A, A0, A1, tau)
        lam = sort_roots(np.linalg.eigvals(A))
        return DelayFreeModel(readonly(A), lin, rel, absr, 0, "closed form (no delay)", (rel,), "no-delay",
                              readonly(root_residuals(lam, A0, A1, tau)), contraction)

    if isinstance(start, str):
        if start == "auto":
            starts = ["fixed-point", "A0+A1"]
        elif start in ("fixed-point", "A0+A1"):
            starts = [start]
        else:
            raise ArgumentValueError(f"unknown start {start!r}; use 'auto', 'fixed-point', 'A0+A1' or a matrix")
    else:
        starts = [as_matrix(start, "start", (n, n))]

    attempts: dict[str, list[float]] = {}
    for st in starts:
        label = "given" if not isinstance(st, str) else st
        history: list[float] = []
        X = np.array(A0 + A1) if isinstance(st, str) else np.array(st)
        prefix = ""
        if label == "fixed-point":
            for _ in range(int(fixed_point_iterations)):
                with np.errstate(over="ignore", invalid="ignore"):  # a diverging iteration is reported below
                    X = A0 + sla.expm(-tau * X) @ A1
                    history.append(delay_free_residual(X, A0, A1, tau)[1])
                if not np.isfinite(history[-1]):
                    break  # diverged: further steps only repeat NaN
            prefix = f" from fixed-point({int(fixed_point_iterations)})"
        else:
            prefix = f" from {label}"
        kinds = set()
        iterations = 0
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging start is reported below
            E = sla.expm(-tau * X)
            F = X - A0 - E @ A1
            scale = np.linalg.norm(A0) + np.linalg.norm(E @ A1)
            rel = float(np.linalg.norm(F) / scale)
            if not history or history[-1] != rel:
                history.append(rel)
            while rel > 0.1 * rtol and iterations < max_iterations and np.isfinite(rel):
                try:
                    step, kind = _newton_step(X, F, A1, tau)
                except np.linalg.LinAlgError:
                    break
                kinds.add(kind)
                X_new = X + step
                E_new = sla.expm(-tau * X_new)
                F_new = X_new - A0 - E_new @ A1
                rel_new = float(np.linalg.norm(F_new) / (np.linalg.norm(A0) + np.linalg.norm(E_new @ A1)))
                iterations += 1
                history.append(rel_new)
                if not np.isfinite(rel_new):
                    break
                stagnated = rel_new >= rel and rel_new <= rtol
                X, E, F, rel = X_new, E_new, F_new, rel_new
                if stagnated:
                    break
        attempts[label] = history
        if np.isfinite(rel) and rel <= rtol:
            absr, rel = delay_free_residual(X, A0, A1, tau)
            lam = sort_roots(np.linalg.eigvals(X))
            method = f"newton({'+'.join(sorted(kinds)) or 'no step'}){prefix}"
            return DelayFreeModel(readonly(X), lin, rel, absr, iterations, method, tuple(history), label,
                                  readonly(root_residuals(lam, A0, A1, tau)), contraction)
    summary = "; ".join(f"start {k}: " + ", ".join(f"{r:.2e}" for r in v) for k, v in attempts.items())
    err = DesignError(
        f"A = A0 + expm(-tau A) A1 did not converge (tau = {tau:g} s, rtol = {rtol:g}); relative residuals: "
        f"{summary}. The fixed point contracts only if tau*||A1||*exp(tau*||A0|| + 1) < 1 "
        f"(here {contraction['x'] * math.e:.3g}); try a smaller tau or a start matrix.")
    err.residual_history = attempts
    raise err

