"""The optimal disturbance-suppression law (paper eqs 21-25) and its cost.

With ``A`` the delay-free matrix (:func:`auv_symbolic.delay_free`) and an
exosystem ``w' = G w`` whose disturbance is ``d = H w``, the law is::

    u = -K x~ - K_w w,   K = R^-1 B^T P,   K_w = R^-1 B^T P1,
    A^T P + P A - P B R^-1 B^T P + Q = 0              (eq. 24, CARE)
    (A - B K)^T P1 + P1 G + P D H = 0                 (eq. 25, Sylvester)

with ``x~(t) = x(t) + int_{t-tau}^t expm(A (t - tau - h)) A1 x(h) dh``
(eq. 19). Sign convention of eq. (25): ``scipy.linalg.solve_sylvester(a, b, q)``
solves ``a X + X b = q``, so ``P1 = solve_sylvester((A - B K)^T, G, -P D H)``;
``control.lyap(A, Q, C)`` solves ``A X + X Q + C = 0`` (opposite sign of the
constant term), so the same P1 is ``control.lyap((A - B K)^T, G, P D H)``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import scipy.linalg as sla

from ._arrays import FrozenArrays, as_matrix, as_vector, finite_number, readonly, whole_number
from ._blas import one_blas_thread
from .disturbance import Exosystem
from .errors import ArgumentTypeError, ArgumentValueError, DesignError, ShapeError
from .linear.delay_free import DelayFreeModel
from .linear.model import LinearDelayModel
from .linear.roots import CharacteristicRoots, characteristic_roots, complex_array, match_roots, sort_roots


class UncontrolledRootWarning(UserWarning):
    """A root the law cannot move is in, or near, the right half-plane."""


class ExosystemWarning(UserWarning):
    """The exosystem violates the paper's assumption Re eig(G) <= 0 (eq. 18)."""


def _rel(residual: np.ndarray, *terms: np.ndarray) -> float:
    scale = sum(float(np.linalg.norm(t)) for t in terms)
    r = float(np.linalg.norm(residual))
    return r / scale if scale > 0.0 else r


def care_residual(A, B, Q, R, P) -> float:
    """Relative residual of eq. (24), ``||A^T P + P A - P B R^-1 B^T P + Q||_F`` over the sum of term norms.

    Examples
    --------
    >>> care_residual([[0.0]], [[1.0]], [[1.0]], [[1.0]], [[1.0]])
    0.0
    """
    A, B, Q, R, P = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, Q, R, P))
    S = P @ B @ np.linalg.solve(R, B.T) @ P
    return _rel(A.T @ P + P @ A - S + Q, A.T @ P, P @ A, S, Q)


def sylvester_residual(Acl, G, P, DH, P1) -> float:
    """Relative residual of eq. (25), ``||Acl^T P1 + P1 G + P D H||_F`` over the sum of term norms.

    Examples
    --------
    >>> sylvester_residual([[-1.0]], [[0.0]], [[1.0]], [[1.0]], [[1.0]])
    0.0
    """
    Acl, G, P, DH, P1 = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (Acl, G, P, DH, P1))
    return _rel(Acl.T @ P1 + P1 @ G + P @ DH, Acl.T @ P1, P1 @ G, P @ DH)


@dataclass(frozen=True, eq=False)
class SuppressionLaw(FrozenArrays):
    """The designed law ``u = -K x~ - K_w w`` and everything it was built from.

    Attributes
    ----------
    K : (p, n) ndarray
        State feedback on the transformed state ``x~`` (input units per state unit).
    K_w : (p, k) ndarray
        Feedforward on the exosystem state ``w``.
    P : (n, n) ndarray
        Stabilising solution of the CARE (eq. 24), symmetric positive semidefinite.
    P1 : (n, k) ndarray
        Solution of the Sylvester equation (eq. 25).
    DH : (n, k) ndarray
        ``D_sel @ H``: how the exosystem state enters the plant.
    Q, R : ndarray
        Weights of eq. (21).
    exosystem : Exosystem
    closed_loop_eigenvalues : (n,) complex ndarray
        ``eig(A - B K)`` (1/s), sorted by real part, descending.
    uncontrolled_roots : (r,) complex ndarray
        Characteristic roots of the open-loop delay system that are not
        eigenvalues of ``A``; they stay in the closed-loop spectrum (see
        :func:`design_law`). Only the rightmost ones (of ``roots``) are listed.
    open_loop_roots : CharacteristicRoots
        The rightmost open-loop characteristic roots.
    eigenvalue_root_index : (n,) int ndarray
        Index in ``open_loop_roots`` of each eigenvalue of ``A`` (-1: left of all listed).
    care_residual, sylvester_residual : float
        Relative residuals of eqs (24) and (25).
    delay_free_model : DelayFreeModel
        The model the law was designed on, held by reference; ``A``, ``A1``,
        ``B``, ``tau``, the names and ``position_frame`` are read from it
        (properties, below).

    Examples
    --------
    >>> from auv_symbolic.examples import liu2022
    >>> law = liu2022.design()
    >>> law.K.shape, law.K_w.shape, law.A is law.delay_free_model.A
    ((1, 2), (1, 2), True)
    """

    K: np.ndarray
    K_w: np.ndarray
    P: np.ndarray
    P1: np.ndarray
    DH: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    exosystem: Exosystem
    closed_loop_eigenvalues: np.ndarray
    uncontrolled_roots: np.ndarray
    open_loop_roots: CharacteristicRoots
    eigenvalue_root_index: np.ndarray
    care_residual: float
    sylvester_residual: float
    delay_free_model: DelayFreeModel
    info: Mapping[str, Any] = field(default_factory=dict)

    # what the law was designed on, read from its DelayFreeModel (not copied)
    A = property(lambda self: self.delay_free_model.A, doc="Delay-free matrix A (1/s), (n, n).")
    A1 = property(lambda self: self.delay_free_model.A1, doc="Delayed-state matrix A1 (1/s), (n, n).")
    B = property(lambda self: self.delay_free_model.B, doc="Input matrix, (n, p).")
    tau = property(lambda self: self.delay_free_model.tau, doc="State delay (s).")
    state_names = property(lambda self: self.delay_free_model.state_names, doc="Names of the plant states.")
    input_names = property(lambda self: self.delay_free_model.input_names, doc="Names of the plant inputs.")
    position_frame = property(lambda self: self.delay_free_model.position_frame,
                              doc="Frame of the horizontal position deviation of the model: 'ned' or 'path'.")
    exosystem_state_names = property(lambda self: tuple(self.exosystem.state_names),
                                     doc="Names of the exosystem states (columns of K_w).")

    @property
    def disturbance_names(self) -> tuple[str, ...]:
        """The plant disturbance channels the exosystem drives (rows of ``H``): the
        exosystem's ``disturbance_names`` if it names them, else the model's."""
        named = self.exosystem.disturbance_names
        return tuple(named) if named is not None else tuple(self.delay_free_model.disturbance_names)

    @property
    def closed_loop_spectrum(self) -> np.ndarray:
        """``eig(A - B K)`` together with :attr:`uncontrolled_roots`, sorted (1/s)."""
        return sort_roots(np.concatenate([self.closed_loop_eigenvalues, self.uncontrolled_roots]))

    def control(self, x_tilde, w) -> np.ndarray:
        """``u = -K x~ - K_w w`` for one state (vectors) or many (time along the last axis)."""
        return -(self.K @ np.asarray(x_tilde, dtype=float)) - self.K_w @ np.asarray(w, dtype=float)

    def augmented_matrix(self) -> np.ndarray:
        """Closed loop of the transformed system, ``z = (x~, w)``, ``z' = M z``.

        ``M = [[A - B K, D H - B K_w], [0, G]]``.
        """
        n, k = self.A.shape[0], self.exosystem.n_states
        M = np.zeros((n + k, n + k))
        M[:n, :n] = self.A - self.B @ self.K
        M[:n, n:] = self.DH - self.B @ self.K_w
        M[n:, n:] = self.exosystem.G
        return M

    def cost_weight(self) -> np.ndarray:
        """``W`` with ``x~^T Q x~ + u^T R u = z^T W z`` under the law, ``z = (x~, w)``."""
        F = np.hstack([self.K, self.K_w])
        W = F.T @ self.R @ F
        n = self.A.shape[0]
        W[:n, :n] += self.Q
        return 0.5 * (W + W.T)

    @one_blas_thread
    def cost(self, x_tilde0, w0=None) -> float:
        """Analytic value of eq. (21) under the law, for an asymptotically stable exosystem.

        ``J = z0^T X z0`` with ``M^T X + X M + W = 0`` (Lyapunov equation on
        the augmented system of :meth:`augmented_matrix`).

        Parameters
        ----------
        x_tilde0 : (n,) array_like
            Initial transformed state (see :meth:`DelayFreeModel.initial_transformed_state`).
        w0 : (k,) array_like, optional
            Initial exosystem state; the exosystem's ``w0`` when omitted.

        Returns
        -------
        float
            Cost (units of ``Q``-weighted state squared times s).

        Raises
        ------
        DesignError
            If ``G`` is not Hurwitz (the integral diverges; use :meth:`average_cost`).

        Examples
        --------
        >>> from auv_symbolic.examples import liu2022
        >>> round(liu2022.design().cost([0.0, 0.0], [1.0, 1.0]), 6)
        0.897207
        """
        if not self.exosystem.asymptotically_stable:
            raise DesignError("the cost of eq. (21) is infinite unless every eigenvalue of G has Re < 0 "
                              f"(eig G = {np.round(self.exosystem.eigenvalues, 6)}); use average_cost (eq. 22)")
        z0 = self._z0(x_tilde0, w0)
        M = self.augmented_matrix()
        X = sla.solve_continuous_lyapunov(M.T, -self.cost_weight())
        return float(z0 @ X @ z0)

    def steady_state_map(self) -> np.ndarray:
        """``Pi`` with ``x~_ss = Pi w``: ``(A - B K) Pi - Pi G + (D H - B K_w) = 0``."""
        Acl = self.A - self.B @ self.K
        return sla.solve_sylvester(Acl, -self.exosystem.G, -(self.DH - self.B @ self.K_w))

    @one_blas_thread
    def average_cost(self, w0=None) -> float:
        """Analytic value of the average index (eq. 22) for a stable, not asymptotically stable exosystem.

        The transient of ``x~`` decays (``A - B K`` is Hurwitz), so the
        average is that of the periodic (quasi-periodic) steady state
        ``x~ = Pi w``: ``J = trace(W_ss S)`` with
        ``W_ss = [Pi; I]^T W [Pi; I]`` and ``S`` the time average of
        ``w w^T``. In the eigenbasis ``G = V diag(mu) V^-1`` with
        ``c = V^-1 w0``, ``S = V (E o c c^H) V^H`` where ``E_ij = 1`` iff
        ``mu_i = mu_j`` on the imaginary axis (decaying modes average to 0).
        Note: eq. (22) as printed integrates to infinity; the limit meant is
        ``lim (1/T) int_0^T``.

        Parameters
        ----------
        w0 : (k,) array_like, optional
            Initial exosystem state; the exosystem's ``w0`` when omitted.

        Returns
        -------
        float
            Average cost per unit time.

        Raises
        ------
        DesignError
            If the exosystem is not marginally stable (the average diverges),
            or ``G`` is defective.

        Examples
        --------
        >>> import auv_symbolic as auv
        >>> from auv_symbolic.examples import liu2022
        >>> exo = auv.Exosystem(G=[[0.0, 1.0], [-1.0, 0.0]], w0=[1.0, 0.0])
        >>> law = auv.design_law(auv.delay_free(liu2022.model()), Q=1.0, R=1.0, exosystem=exo)
        >>> law.average_cost() > 0
        True
        """
        exo = self.exosystem
        if exo.n_states == 0:
            return 0.0  # no disturbance: x_tilde and u decay, so their average cost is zero
        if not exo.marginally_stable:
            raise DesignError("the average index (22) needs Re eig(G) <= 0 with semisimple imaginary-axis "
                              f"eigenvalues; eig G = {np.round(exo.eigenvalues, 6)}")
        w0 = self._z0(np.zeros(self.A.shape[0]), w0)[self.A.shape[0]:]
        Pi = self.steady_state_map()
        T = np.vstack([Pi, np.eye(exo.n_states)])
        Wss = T.T @ self.cost_weight() @ T
        mu, V = np.linalg.eig(exo.G)
        if np.linalg.cond(V) > 1e10:
            raise DesignError("G is defective or nearly so; the average index needs a diagonalisable G")
        c = np.linalg.solve(V, w0.astype(complex))
        scale = max(1.0, float(np.abs(mu).max(initial=0.0)))
        on_axis = np.abs(mu.real) <= 1e-9 * scale
        E = (np.abs(mu[:, None] - mu[None, :]) <= 1e-9 * scale) & on_axis[:, None] & on_axis[None, :]
        S = V @ (E * np.outer(c, c.conj())) @ V.conj().T
        return float(np.real(np.trace(Wss @ S)))

    def _z0(self, x_tilde0, w0) -> np.ndarray:
        n, k = self.A.shape[0], self.exosystem.n_states
        x_tilde0 = as_vector(x_tilde0, "x_tilde0", n)
        if w0 is None:
            w0 = self.exosystem.w0 if self.exosystem.w0 is not None else np.zeros(k)
        w0 = as_vector(w0, "w0", k)
        return np.concatenate([x_tilde0, w0])

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (JSON-ready with ``auv_symbolic.io.to_jsonable``)."""
        return {
            "K": self.K.tolist(), "K_w": self.K_w.tolist(), "P": self.P.tolist(), "P1": self.P1.tolist(),
            "A": self.A.tolist(), "A1": self.A1.tolist(), "B": self.B.tolist(), "DH": self.DH.tolist(),
            "tau": self.tau, "Q": self.Q.tolist(), "R": self.R.tolist(), "exosystem": self.exosystem.to_dict(),
            "closed_loop_eigenvalues": self.closed_loop_eigenvalues,
            "uncontrolled_roots": self.uncontrolled_roots,
            "open_loop_roots": self.open_loop_roots.to_dict(),
            "eigenvalue_root_index": self.eigenvalue_root_index.tolist(),
            "care_residual": self.care_residual, "sylvester_residual": self.sylvester_residual,
            "state_names": list(self.state_names), "input_names": list(self.input_names),
            "disturbance_names": list(self.disturbance_names),
            "exosystem_state_names": list(self.exosystem_state_names),
            "delay_free": {k: v for k, v in self.delay_free_model.to_dict().items() if k != "model"},
            "model": self.delay_free_model.model.to_dict(),
            "sign_convention": "u = -K x_tilde - K_w w; (A - B K)^T P1 + P1 G + P D H = 0",
            "info": dict(self.info),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SuppressionLaw":
        """Inverse of :meth:`to_dict`, also of its JSON (``design.json``): read, not solved, so K, P are bit-equal.
        >>> from auv_symbolic.examples import liu2022
        >>> bool(np.array_equal(SuppressionLaw.from_dict(liu2022.design().to_dict()).K, liu2022.design().K))
        True
        """
        arr = lambda k, kind=float: readonly(complex_array(data[k]) if kind is complex else np.asarray(data[k], kind), kind)  # noqa: E731,E501
        return cls(**{k: arr(k) for k in ("K", "K_w", "P", "P1", "DH", "Q", "R")}, eigenvalue_root_index=arr(
            "eigenvalue_root_index", int), closed_loop_eigenvalues=arr("closed_loop_eigenvalues", complex),
            uncontrolled_roots=arr("uncontrolled_roots", complex), exosystem=Exosystem.from_dict(data["exosystem"]),
            open_loop_roots=CharacteristicRoots.from_dict(data["open_loop_roots"]), info=dict(data.get("info", {})),
            care_residual=float(data["care_residual"]), sylvester_residual=float(data["sylvester_residual"]),
            delay_free_model=DelayFreeModel.from_dict(data["delay_free"], LinearDelayModel.from_dict(data["model"])))

    def __repr__(self) -> str:
        return (f"SuppressionLaw(n={self.A.shape[0]}, p={self.B.shape[1]}, k={self.exosystem.n_states}, "
                f"care_residual={self.care_residual:.1e}, sylvester_residual={self.sylvester_residual:.1e})")


def _check_weights(Q, R, n: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    # a scalar weight means that multiple of the identity
    Q = as_matrix(Q, "Q", None)  # validated (numbers, finite) before a scalar is scaled
    R = as_matrix(R, "R", None)
    Q = as_matrix(Q[0, 0] * np.eye(n) if Q.shape == (1, 1) and n != 1 else Q, "Q", (n, n))
    R = as_matrix(R[0, 0] * np.eye(p) if R.shape == (1, 1) and p != 1 else R, "R", (p, p))
    if not np.allclose(Q, Q.T, rtol=1e-12, atol=1e-14 * max(1.0, np.abs(Q).max())):
        raise DesignError("Q must be symmetric (Q = Q^T)")
    if not np.allclose(R, R.T, rtol=1e-12, atol=1e-14 * max(1.0, np.abs(R).max())):
        raise DesignError("R must be symmetric (R = R^T)")
    Q = 0.5 * (Q + Q.T)
    R = 0.5 * (R + R.T)
    ev_r = np.linalg.eigvalsh(R)
    if ev_r.min() <= 1e-14 * max(1.0, ev_r.max()):
        raise DesignError(f"R must be positive definite; its eigenvalues are {np.round(ev_r, 12)}")
    ev_q = np.linalg.eigvalsh(Q)
    if ev_q.min() < -1e-12 * max(1.0, ev_q.max()):
        raise DesignError(f"Q must be positive semidefinite; its eigenvalues are {np.round(ev_q, 12)}")
    return Q, R


def _pbh(A, other, side: str, tol: float = 1e-9) -> list[complex]:
    """Eigenvalues of A with Re >= 0 that fail the PBH rank test with ``other``."""
    n = A.shape[0]
    lam = np.linalg.eigvals(A)
    scale = max(1.0, float(np.linalg.norm(A, 2)), float(np.linalg.norm(other, 2)))
    bad = []
    for value in lam:
        if value.real < -tol * scale:
            continue
        M = value * np.eye(n) - A
        T = np.hstack([M, other]) if side == "columns" else np.vstack([M, other])
        sv = np.linalg.svd(T, compute_uv=False)
        if sv[n - 1] <= tol * scale:
            bad.append(complex(value))
    return bad


def _fmt(values) -> str:
    return ", ".join(f"{complex(v).real:.6g}{complex(v).imag:+.6g}j" for v in values)


@one_blas_thread
def design_law(dfree: DelayFreeModel, Q, R, exosystem: Exosystem | None = None, *,
               root_count: int | None = None, stability_margin: float = 1e-3,
               refine: bool = True) -> SuppressionLaw:
    """Design the optimal disturbance-suppression law (paper theorem, eqs 23-25).

    Solves the CARE (24) with ``scipy.linalg.solve_continuous_are`` (plus
    one Newton-Kleinman step when it improves the residual) and the
    Sylvester equation ``(A - B K)^T P1 + P1 G + P D H = 0`` (25) with
    ``scipy.linalg.solve_sylvester((A - B K)^T, G, -P D H)``.

    Roots the law cannot move. With the transformation of eq. (19), an
    open-loop mode ``x(t) = e^{s t} v`` with ``Delta(s) v = 0``
    (``Delta(s) = s I - A0 - A1 e^{-s tau}``) has transformed state
    ``x~(t) = e^{s t} (s I - A)^{-1} Delta(s) v``, which is zero whenever
    ``s`` is not an eigenvalue of ``A`` (use
    ``int_{-tau}^0 e^{(sI - A) th} dth = (sI - A)^{-1} (I - e^{-(sI - A) tau})``
    and ``A - e^{-tau A} A1 = A0``). The law feeds back ``x~`` only, so
    those modes are invisible to it: the closed-loop spectrum is
    ``eig(A - B K)`` together with every open-loop characteristic root that
    is not an eigenvalue of ``A``. The rightmost of these are returned as
    ``uncontrolled_roots``; an :class:`UncontrolledRootWarning` is issued
    when one has ``Re s > -stability_margin``.

    Parameters
    ----------
    dfree : DelayFreeModel
        From :func:`auv_symbolic.delay_free`.
    Q : (n, n) array_like or float
        State weight of eq. (21), symmetric positive semidefinite (a scalar
        means that multiple of the identity).
    R : (p, p) array_like or float
        Input weight, symmetric positive definite (a scalar: times the identity).
    exosystem : Exosystem, optional
        Disturbance model; ``None``: no disturbance (``K_w`` has no columns).
    root_count : int, optional
        Open-loop characteristic roots to compute. Default: up to ``n + 1``
        (with eig(A) the n rightmost roots, this is the rightmost
        uncontrolled root or pair, the one that decides the warning), from
        the coarsest discretisation that certifies every root right of
        ``-stability_margin`` (``characteristic_roots(..., right_of=
        -stability_margin)``): fewer are listed when the next one lies left
        of ``open_loop_roots.certified_real_part``, which is then
        ``<= -stability_margin``. A given count is resolved as far as
        :func:`characteristic_roots` can; more cost time: resolving deeper
        into the retarded spectrum needs a finer discretisation.
    stability_margin : float
        Warn when an uncontrolled root has real part > ``-stability_margin`` (1/s).
    refine : bool
        Try one Newton-Kleinman refinement of P.

    Returns
    -------
    SuppressionLaw

    Raises
    ------
    ArgumentTypeError
        ``dfree`` is no DelayFreeModel, ``exosystem`` no Exosystem, an option of the wrong type.
    ShapeError
        Wrong shapes of Q, R, G, H (a model without inputs).
    ArgumentValueError
        Non-finite entries of Q, R; a negative ``stability_margin``, ``root_count < 1``.
    DesignError
        (A, B) not stabilisable, (Q, A) not detectable (both naming the
        offending eigenvalues), R not positive definite, Q not positive
        semidefinite, or a singular Sylvester equation (an eigenvalue of
        ``A - B K`` equal to minus one of ``G``, named).

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-0.594, 1.0597], [-3.9403, -0.396]], A1=[[0, 2], [2, 0]],
    ...                              B=[0, 3], D=[[0.2, 0.3], [0.5, 1.0]], tau=0.1)
    >>> law = auv.design_law(auv.delay_free(paper), Q=[[1, 0], [0, 1]], R=1.0,
    ...                      exosystem=auv.Exosystem(G=[[-0.5, 0.4], [-0.1, 0.0]]))
    >>> law.care_residual < 1e-12 and law.sylvester_residual < 1e-12
    True
    """
    if not isinstance(dfree, DelayFreeModel):
        raise ArgumentTypeError(f"design_law needs a DelayFreeModel, got {type(dfree).__name__}; "
                                "make one with auv.delay_free(lin)")
    A, B = np.asarray(dfree.A), np.asarray(dfree.B)
    n, p = B.shape
    if p == 0:
        raise ShapeError("the model has no inputs: nothing to design")
    Q, R = _check_weights(Q, R, n, p)
    if exosystem is None:
        exosystem = Exosystem(G=np.zeros((0, 0)), H=np.zeros((dfree.n_disturbances, 0)))
    if not isinstance(exosystem, Exosystem):
        raise ArgumentTypeError(f"exosystem must be an Exosystem (auv.Exosystem or auv.wave_exosystem), got "
                                f"{type(exosystem).__name__}")
    DH = exosystem.channel_matrix(dfree.disturbance_names, dfree.D)
    G = exosystem.G
    if G.size and np.any(np.linalg.eigvals(G).real > 1e-9 * max(1.0, np.abs(G).max())):
        warnings.warn("the exosystem has eigenvalues with Re > 0 (the paper assumes Re eig(G) <= 0, eq. 18): "
                      f"eig G = {_fmt(np.linalg.eigvals(G))}", ExosystemWarning, stacklevel=2)

    P, P1, K, K_w, cl, res_P, res_P1 = solve_equations(A, B, Q, R, G, DH, refine)

    stability_margin = finite_number(stability_margin, "stability_margin (1/s)")
    if stability_margin < 0.0:
        raise ArgumentValueError(f"stability_margin must be >= 0 (1/s), got {stability_margin!r}")
    if root_count is None:
        # the n + 1 rightmost roots, resolved only as deep as the warning needs
        roots = characteristic_roots(dfree.model, count=n + 1, right_of=-stability_margin)
    else:
        roots = characteristic_roots(dfree.model, count=whole_number(root_count, "root_count", 1))
    idx = match_roots(dfree.eigenvalues, np.asarray(roots.roots), 1e-7, roots.multiplicities)
    # a multiple root stays (in part) uncontrolled when A holds fewer copies of it than its multiplicity
    mask = np.asarray(roots.multiplicities) > np.bincount(idx[idx >= 0], minlength=len(roots.roots))
    unc = np.asarray(roots.roots)[mask]
    near = unc[unc.real > -stability_margin]
    if roots.certified_real_part > -stability_margin:
        warnings.warn(
            f"the characteristic roots are certified complete only right of Re s = "
            f"{roots.certified_real_part:.4g}; an uncontrolled root near the right half-plane cannot be "
            "excluded (raise root_count)", UncontrolledRootWarning, stacklevel=2)
    if near.size:
        warnings.warn(
            f"roots the law cannot move are in or near the right half-plane: {_fmt(near)}; the closed loop "
            "keeps them (they are open-loop characteristic roots that are not eigenvalues of A)",
            UncontrolledRootWarning, stacklevel=2)
    return SuppressionLaw(
        K=readonly(K), K_w=readonly(K_w), P=readonly(P), P1=readonly(P1), DH=readonly(DH), Q=readonly(Q),
        R=readonly(R), exosystem=exosystem, closed_loop_eigenvalues=readonly(sort_roots(cl), complex),
        uncontrolled_roots=readonly(unc, complex), open_loop_roots=roots,
        eigenvalue_root_index=readonly(idx, int), care_residual=float(res_P),
        sylvester_residual=float(res_P1), delay_free_model=dfree,
    )


@one_blas_thread
def solve_equations(A, B, Q, R, G, DH, refine: bool = True):
    """Checks, CARE (24) and Sylvester (25): the numerical core of :func:`design_law` (public for the design benchmark).

    Returns ``P, P1, K, K_w, closed-loop eigenvalues, CARE residual, Sylvester residual``.

    Examples
    --------
    >>> P, P1, K, K_w, cl, res_P, res_P1 = solve_equations(np.array([[0.0]]), np.array([[1.0]]), np.eye(1),
    ...                                                    np.eye(1), np.zeros((0, 0)), np.zeros((1, 0)))
    >>> float(K[0, 0]), K_w.shape    # x' = u, Q = R = 1: P = 1, K = 1
    (1.0, (1, 0))
    """
    n = A.shape[0]
    bad = _pbh(A, B, "columns")
    if bad:
        raise DesignError(f"(A, B) is not stabilisable: the eigenvalue(s) {_fmt(bad)} of the delay-free A are "
                          "uncontrollable (PBH test). Add an input that reaches them or select fewer states.")
    bad = _pbh(A, _psd_sqrt(Q), "rows")
    if bad:
        raise DesignError(f"(Q, A) is not detectable: the eigenvalue(s) {_fmt(bad)} of the delay-free A are "
                          "not seen by Q (PBH test). Weight the states of those modes in Q.")
    try:
        P = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"the Riccati equation (24) has no stabilising solution: {exc}") from None
    P = 0.5 * (P + P.T)
    res_P = care_residual(A, B, Q, R, P)
    if refine:
        K = np.linalg.solve(R, B.T @ P)
        Acl = A - B @ K
        P2 = sla.solve_continuous_lyapunov(Acl.T, -(Q + K.T @ R @ K))
        P2 = 0.5 * (P2 + P2.T)
        res_P2 = care_residual(A, B, Q, R, P2)
        if res_P2 < res_P:
            P, res_P = P2, res_P2
    K = np.linalg.solve(R, B.T @ P)
    Acl = A - B @ K
    cl = np.linalg.eigvals(Acl)
    if np.any(cl.real >= 0.0):
        raise DesignError(f"the Riccati solution does not stabilise A - B K: eigenvalues {_fmt(cl)}")

    k = G.shape[0]
    if k:
        mu = np.linalg.eigvals(G)
        scale = max(1.0, float(np.abs(cl).max()), float(np.abs(mu).max()))
        clash = [(a, b) for a in cl for b in mu if abs(a + b) <= 1e-10 * scale]
        if clash:
            pairs = "; ".join(f"eig(A-BK) = {_fmt([a])} and eig(G) = {_fmt([b])}" for a, b in clash)
            raise DesignError(f"the Sylvester equation (25) is singular: {pairs} (lambda + mu = 0). "
                              "Change G or the weights.")
        P1 = sla.solve_sylvester(Acl.T, G, -P @ DH)
        res_P1 = sylvester_residual(Acl, G, P, DH, P1)
    else:
        P1 = np.zeros((n, 0))
        res_P1 = 0.0
    K_w = np.linalg.solve(R, B.T @ P1)
    return P, P1, K, K_w, cl, res_P, res_P1


def _psd_sqrt(Q: np.ndarray) -> np.ndarray:
    """``C`` (r, n) with ``C^T C = Q`` for a positive semidefinite Q."""
    ev, V = np.linalg.eigh(Q)
    keep = ev > 1e-14 * max(1.0, ev.max())
    return (V[:, keep] * np.sqrt(ev[keep])).T
