"""Linear delay models and the delay-free transformation.

``LinearDelayModel`` is the linear retarded system (paper eq. 14)::

    x'(t) = A0 x(t) + A1 x(t - tau) + B u(t) + D w(t),    y = C x

in deviation coordinates about an operating point, with names on every axis.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ._arrays import FrozenArrays, as_matrix, delay_seconds, readonly
from ._names import checked_names, indices_of
from .errors import ArgumentTypeError, ShapeError


def _is_empty(value) -> bool:
    try:
        return np.size(value) == 0
    except ValueError:  # ragged: not empty, and the constructor says what is wrong with it
        return False


@dataclass(frozen=True, eq=False)
class LinearDelayModel(FrozenArrays):
    """Linear system with one state delay, ``x' = A0 x + A1 x(t - tau) + B u + D w``.

    Parameters
    ----------
    A0 : (n, n) array_like
        Jacobian of the right-hand side with respect to the current state (1/s).
    A1 : (n, n) array_like, optional
        Jacobian with respect to the delayed state ``x(t - tau)`` (1/s).
        Zeros when omitted.
    B : (n, p) array_like
        Input matrix (state units per second per input unit).
    D : (n, m) array_like, optional
        Disturbance matrix. An (n, 0) matrix when omitted.
    C : (q, n) array_like, optional
        Output matrix; the identity (all states measured) when omitted.
    tau : float
        State delay (s), finite and >= 0.
    state_names, input_names, disturbance_names, output_names : sequence of str, optional
        Names of the axes; ``x1..``, ``u1..``, ``w1..``, ``y1..`` when omitted
        (``output_names`` defaults to ``state_names`` when ``C`` is the identity).
    info : mapping, optional
        Provenance (vehicle, operating point, ...), carried along untouched.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-0.594, 1.0597], [-3.9403, -0.396]],
    ...                              A1=[[0, 2], [2, 0]], B=[0, 3], tau=0.1)
    >>> paper.n_states, paper.n_inputs
    (2, 1)
    """

    A0: np.ndarray
    B: np.ndarray
    A1: np.ndarray | None = None
    D: np.ndarray | None = None
    C: np.ndarray | None = None
    tau: float = 0.0
    state_names: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    disturbance_names: tuple[str, ...] | None = None
    output_names: tuple[str, ...] | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        A0 = as_matrix(self.A0, "A0")
        n = A0.shape[0]
        if A0.shape != (n, n):
            raise ShapeError(f"A0 must be square, got shape {A0.shape}")
        A1 = as_matrix(np.zeros((n, n)) if self.A1 is None else self.A1, "A1", (n, n))
        B = as_matrix(self.B, "B", (n, None))
        D = as_matrix(np.zeros((n, 0)) if self.D is None else self.D, "D", (n, None))
        identity_C = self.C is None
        C = as_matrix(np.eye(n) if identity_C else self.C, "C", (None, n))
        tau = delay_seconds(self.tau)
        states = checked_names(self.state_names, "x", n, "state")
        inputs = checked_names(self.input_names, "u", B.shape[1], "input")
        disturbances = checked_names(self.disturbance_names, "w", D.shape[1], "disturbance")
        if self.output_names is None and identity_C:
            outputs = states
        else:
            outputs = checked_names(self.output_names, "y", C.shape[0], "output")
        for name, value in (("A0", A0), ("A1", A1), ("B", B), ("D", D), ("C", C), ("tau", tau),
                            ("state_names", states), ("input_names", inputs),
                            ("disturbance_names", disturbances), ("output_names", outputs),
                            ("info", dict(self.info))):
            object.__setattr__(self, name, value)


    # -- sizes -------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states n."""
        return self.A0.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs p."""
        return self.B.shape[1]

    @property
    def n_disturbances(self) -> int:
        """Number of disturbance channels m."""
        return self.D.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs q."""
        return self.C.shape[0]

    @property
    def has_delay(self) -> bool:
        """True when ``tau > 0`` and ``A1`` is not all zeros."""
        return self.tau > 0.0 and bool(np.any(self.A1 != 0.0))

    # -- name-based views --------------------------------------------------
    def select(
        self,
        states: Sequence[str] | None = None,
        inputs: Sequence[str] | None = None,
        disturbances: Sequence[str] | None = None,
        outputs: Sequence[str] | None = None,
    ) -> "LinearDelayModel":
        """A smaller model, chosen by name; ``None`` keeps an axis whole.

        States outside the selection are treated as held at zero deviation
        (their columns are dropped). Unless ``outputs`` is given, the outputs
        kept are those whose row of ``C`` involves only kept states.

        Raises
        ------
        NameSelectionError
            For an unknown name; the message lists the valid ones.

        Examples
        --------
        >>> lin.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"])  # doctest: +SKIP
        """
        si = list(range(self.n_states)) if states is None else indices_of(states, self.state_names, "state")
        ii = list(range(self.n_inputs)) if inputs is None else indices_of(inputs, self.input_names, "input")
        di = (list(range(self.n_disturbances)) if disturbances is None
              else indices_of(disturbances, self.disturbance_names, "disturbance"))
        if outputs is None:
            dropped = np.setdiff1d(np.arange(self.n_states), si)
            oi = [k for k in range(self.n_outputs) if not np.any(self.C[k, dropped] != 0.0)]
        else:
            oi = indices_of(outputs, self.output_names, "output")
        return LinearDelayModel(
            A0=self.A0[np.ix_(si, si)], A1=self.A1[np.ix_(si, si)], B=self.B[np.ix_(si, ii)],
            D=self.D[np.ix_(si, di)], C=self.C[np.ix_(oi, si)], tau=self.tau,
            state_names=[self.state_names[k] for k in si], input_names=[self.input_names[k] for k in ii],
            disturbance_names=[self.disturbance_names[k] for k in di],
            output_names=[self.output_names[k] for k in oi], info=self.info,
        )

    # -- conversions -------------------------------------------------------
    def to_statespace(self, pade_order: int | None = None):
        """python-control ``StateSpace`` with inputs ``[u, w]`` and names kept.

        Parameters
        ----------
        pade_order : int, optional
            ``None`` (default) gives the delay-free limit ``A0 + A1``. An
            integer approximates ``x(t - tau)`` by a Pade approximant of that
            order on every state that ``A1`` reads, adding
            ``pade_order`` states per delayed state (named ``<state>_pade<k>``).

        Returns
        -------
        control.StateSpace
        """
        import control

        inputs = list(self.input_names) + list(self.disturbance_names)
        BD = np.hstack([self.B, self.D])
        Dyu = np.zeros((self.n_outputs, BD.shape[1]))
        if pade_order is None or not self.has_delay:
            return control.ss(self.A0 + self.A1, BD, self.C, Dyu, states=list(self.state_names),
                              inputs=inputs, outputs=list(self.output_names))
        num, den = control.pade(self.tau, int(pade_order))
        pade = control.tf2ss(num, den)
        Ad, Bd, Cd, Dd = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (pade.A, pade.B, pade.C, pade.D))
        delayed = [j for j in range(self.n_states) if np.any(self.A1[:, j] != 0.0)]
        k = Ad.shape[0]
        n, nd = self.n_states, len(delayed) * k
        A = np.zeros((n + nd, n + nd))
        A[:n, :n] = self.A0
        B = np.zeros((n + nd, BD.shape[1]))
        B[:n] = BD
        names = list(self.state_names)
        for slot, j in enumerate(delayed):
            rows = slice(n + slot * k, n + (slot + 1) * k)
            # z_j = Cd xd + Dd x_j approximates x_j(t - tau); x' gets A1[:, j] z_j
            A[rows, rows] = Ad
            A[rows, j] = Bd[:, 0]
            A[:n, rows] += np.outer(self.A1[:, j], Cd[0])
            A[:n, j] += self.A1[:, j] * Dd[0, 0]
            names += [f"{self.state_names[j]}_pade{i + 1}" for i in range(k)]
        C = np.hstack([self.C, np.zeros((self.n_outputs, nd))])
        return control.ss(A, B, C, Dyu, states=names, inputs=inputs, outputs=list(self.output_names))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (lists and floats), the JSON export's content."""
        return {
            "A0": self.A0.tolist(), "A1": self.A1.tolist(), "B": self.B.tolist(), "D": self.D.tolist(),
            "C": self.C.tolist(), "tau": self.tau, "state_names": list(self.state_names),
            "input_names": list(self.input_names), "disturbance_names": list(self.disturbance_names),
            "output_names": list(self.output_names), "info": dict(self.info),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "LinearDelayModel":
        """Inverse of :meth:`to_dict`; empty matrices keep their shapes.

        ``A0`` and ``B`` are required; every other key takes the constructor's
        default when absent. Raises ``KeyError`` for a missing ``A0``/``B`` and
        :class:`ShapeError` for values that are no matrices.
        """
        A0 = as_matrix(data["A0"], "A0")
        n = A0.shape[0]
        fields = {k: data[k] for k in ("A1", "D", "C", "tau", "state_names", "input_names", "disturbance_names",
                                       "output_names", "info") if k in data}
        fields["B"] = data["B"]
        # an empty matrix read back from a file has lost its shape: rebuild it from the names
        for key, names_key in (("B", "input_names"), ("D", "disturbance_names")):
            if key in fields and _is_empty(fields[key]):
                fields[key] = np.zeros((n, len(fields.get(names_key) or ())))
        if "C" in fields and _is_empty(fields["C"]):
            fields["C"] = np.zeros((0, n))
        return cls(A0=A0, **fields)

    def with_matrices(self, **changes: Any) -> "LinearDelayModel":
        """A copy with some fields replaced (validated again)."""
        fields = {k: getattr(self, k) for k in ("A0", "A1", "B", "D", "C", "tau", "state_names",
                                                "input_names", "disturbance_names", "output_names", "info")}
        fields.update(changes)
        return LinearDelayModel(**fields)

    def __repr__(self) -> str:
        return (f"LinearDelayModel(n={self.n_states}, p={self.n_inputs}, m={self.n_disturbances}, "
                f"q={self.n_outputs}, tau={self.tau:g} s, states={list(self.state_names)})")


# ===========================================================================
# The delay-free transformation (paper eqs 19-20) and characteristic roots.
# ===========================================================================

import scipy.linalg as _sla  # noqa: E402  (imports of the part below LinearDelayModel)
from scipy.special import lambertw as _lambertw  # noqa: E402

from .errors import DelaySpecError, DesignError  # noqa: E402


def _resolve_tau(lin: LinearDelayModel, tau: float | None) -> float:
    if tau is None:
        return float(lin.tau)
    try:
        value = float(tau)
    except (TypeError, ValueError):
        raise DelaySpecError(f"tau must be a number of seconds, got {tau!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise DelaySpecError(f"tau must be finite and > 0 s where a delay is required, got {tau!r}; "
                             "use the model's own tau (tau=None) for a delay-free model")
    return value


def _check_model(lin: Any) -> LinearDelayModel:
    if not isinstance(lin, LinearDelayModel):
        raise ArgumentTypeError(f"expected a LinearDelayModel, got {type(lin).__name__}; build one with "
                                "auv.linearise(model, op) or auv.LinearDelayModel(A0=..., B=..., ...)")
    return lin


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
    EA1 = _sla.expm(-tau * A) @ A1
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
    x = tau * a1 * math.exp(tau * a0)
    if tau == 0.0 or a1 == 0.0:
        return {"contracts": True, "q": 0.0, "rho": a0 + a1, "x": x}
    if x > 1.0 / math.e:
        return {"contracts": False, "q": float("nan"), "rho": float("nan"), "x": x}
    w = float(np.real(_lambertw(-x, 0)))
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
        K[:, k] = _sla.expm_frechet(Y, E, compute_expm=False).reshape(-1, order="F")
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

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of ``A`` (1/s), sorted by real part, descending."""
        return _sort_roots(np.linalg.eigvals(self.A))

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
        return _match(self.eigenvalues, np.asarray(roots.roots), tol)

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
        from ._arrays import as_vector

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

    def __repr__(self) -> str:
        return (f"DelayFreeModel(n={self.n_states}, tau={self.tau:g} s, residual={self.residual:.1e}, "
                f"iterations={self.iterations}, method={self.method!r})")


def _integral_expm(M: np.ndarray, T: float) -> np.ndarray:
    """``int_0^T expm(M s) ds`` from one block exponential (Van Loan)."""
    n = M.shape[0]
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = M
    big[:n, n:] = np.eye(n)
    return _sla.expm(big * T)[:n, n:]


def _delta(s: complex, A0: np.ndarray, A1: np.ndarray, tau: float) -> np.ndarray:
    return s * np.eye(A0.shape[0]) - A0 - A1 * np.exp(-s * tau)


def _eig_check(lams: np.ndarray, A0, A1, tau) -> np.ndarray:
    """``sigma_min(Delta(s)) / sigma_max(Delta(s))`` at each ``s`` (one batched SVD)."""
    lams = np.asarray(lams, dtype=complex).reshape(-1)
    if lams.size == 0:
        return np.empty(0)
    n = A0.shape[0]
    stack = lams[:, None, None] * np.eye(n) - A0 - A1 * np.exp(-lams * tau)[:, None, None]
    sv = np.linalg.svd(stack, compute_uv=False)
    return sv[:, -1] / np.maximum(sv[:, 0], np.finfo(float).tiny)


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
    DelaySpecError
        If ``tau`` is given and not finite and > 0.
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
    lin = _check_model(lin)
    if tau is not None:
        tau = _resolve_tau(lin, tau)
        lin = lin.with_matrices(tau=tau)
    tau = float(lin.tau)
    A0, A1 = lin.A0, lin.A1
    n = lin.n_states
    contraction = fixed_point_contraction(A0, A1, tau)
    if tau == 0.0 or not np.any(A1 != 0.0):
        A = A0 + A1
        absr, rel = delay_free_residual(A, A0, A1, tau)
        lam = _sort_roots(np.linalg.eigvals(A))
        return DelayFreeModel(readonly(A), lin, rel, absr, 0, "closed form (no delay)", (rel,), "no-delay",
                              readonly(_eig_check(lam, A0, A1, tau)), contraction)

    if isinstance(start, str):
        if start == "auto":
            starts = ["fixed-point", "A0+A1"]
        elif start in ("fixed-point", "A0+A1"):
            starts = [start]
        else:
            raise DesignError(f"unknown start {start!r}; use 'auto', 'fixed-point', 'A0+A1' or a matrix")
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
                X = A0 + _sla.expm(-tau * X) @ A1
                history.append(delay_free_residual(X, A0, A1, tau)[1])
            prefix = f" from fixed-point({int(fixed_point_iterations)})"
        else:
            prefix = f" from {label}"
        kinds = set()
        iterations = 0
        E = _sla.expm(-tau * X)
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
            E_new = _sla.expm(-tau * X_new)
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
            lam = _sort_roots(np.linalg.eigvals(X))
            method = f"newton({'+'.join(sorted(kinds)) or 'no step'}){prefix}"
            return DelayFreeModel(readonly(X), lin, rel, absr, iterations, method, tuple(history), label,
                                  readonly(_eig_check(lam, A0, A1, tau)), contraction)
    summary = "; ".join(f"start {k}: " + ", ".join(f"{r:.2e}" for r in v) for k, v in attempts.items())
    err = DesignError(
        f"A = A0 + expm(-tau A) A1 did not converge (tau = {tau:g} s, rtol = {rtol:g}); relative residuals: "
        f"{summary}. The fixed point contracts only if tau*||A1||*exp(tau*||A0|| + 1) < 1 "
        f"(here {contraction['x'] * math.e:.3g}); try a smaller tau or a start matrix.")
    err.residual_history = attempts
    raise err


# ---------------------------------------------------------------------------
# characteristic roots of det(s I - A0 - A1 e^{-s tau}) = 0
# ---------------------------------------------------------------------------

def _sort_roots(roots: np.ndarray) -> np.ndarray:
    roots = np.asarray(roots, dtype=complex)
    order = np.lexsort((-roots.imag, -np.round(roots.real, 12)))
    return roots[order]


def _match(values: np.ndarray, roots: np.ndarray, tol: float) -> np.ndarray:
    out = np.full(len(values), -1, dtype=int)
    used: set[int] = set()
    for k, v in enumerate(values):
        if len(roots) == 0:
            break
        dist = np.abs(roots - v)
        for j in np.argsort(dist):
            if dist[j] > tol * max(1.0, abs(roots[j])):
                break
            if int(j) not in used:
                out[k] = int(j)
                used.add(int(j))
                break
    return out


def _cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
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
    _, Dm = _cheb(N)
    Dm = Dm * (2.0 / tau)
    M = np.zeros((n * (N + 1), n * (N + 1)))
    M[:n, :n] = A0
    M[:n, n * N:] = A1
    M[n:, :] = np.kron(Dm[1:, :], np.eye(n))
    return M


@dataclass(frozen=True, eq=False)
class CharacteristicRoots(FrozenArrays):
    """Rightmost roots of ``det(s I - A0 - A1 e^{-s tau}) = 0``.

    Array-like: ``np.asarray(roots)``, ``len(roots)``, ``roots[0]`` (the
    rightmost) all work on :attr:`roots`.

    Attributes
    ----------
    roots : (k,) complex ndarray
        Roots (1/s), sorted by real part, descending (ties: positive
        imaginary part first).
    residuals : (k,) ndarray
        ``sigma_min(Delta(s)) / ||Delta(s)||_2`` at each root (about 1e-16).
    refined : (k,) bool ndarray
        Whether Newton's refinement on the exact equation converged (always
        True: unconverged eigenvalues of the discretisation are dropped and the
        discretisation is refined instead).
    tau : float
        Delay (s).
    n_nodes : int
        Degree N of the Chebyshev discretisation (0: no delay, exact eig).
    method : str
        ``"chebyshev-generator+newton"`` or ``"eig"`` (no delay).
    requested : int
        The ``count`` asked for. Fewer roots are returned when the
        discretisation resolves no more (see :attr:`complete`).
    certified_real_part : float
        Every characteristic root with a larger real part is in
        :attr:`roots` (1/s); ``-inf`` without delay. When fewer roots than
        requested are returned, it is the line given by the disk the
        discretisation resolves (see ``_certified_line``).

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=1.0)
    >>> r = auv.characteristic_roots(lin, count=3)
    >>> r.stable
    True
    """

    roots: np.ndarray
    residuals: np.ndarray
    refined: np.ndarray
    tau: float
    n_nodes: int
    method: str
    requested: int = 0
    certified_real_part: float = float("nan")

    @property
    def complete(self) -> bool:
        """True when as many roots as requested were found (a delay-free model has only n)."""
        return len(self.roots) >= self.requested or self.method == "eig"

    @property
    def spectral_abscissa(self) -> float:
        """Largest real part (1/s); the delay system is exponentially stable iff it is < 0."""
        return float(self.roots.real.max()) if len(self.roots) else float("-inf")

    @property
    def stable(self) -> bool:
        """True when every root has a negative real part (the rightmost roots decide)."""
        return self.spectral_abscissa < 0.0

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.roots, dtype=dtype)

    def __len__(self) -> int:
        return len(self.roots)

    def __getitem__(self, item):
        return self.roots[item]

    def __iter__(self):
        return iter(self.roots)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (complex roots as ``{"re", "im"}`` after ``to_jsonable``)."""
        return {"roots": self.roots, "residuals": self.residuals.tolist(), "refined": self.refined.tolist(),
                "tau": self.tau, "n_nodes": self.n_nodes, "method": self.method,
                "requested": self.requested, "complete": self.complete,
                "certified_real_part": self.certified_real_part,
                "stable": self.stable, "spectral_abscissa": self.spectral_abscissa}

    def __repr__(self) -> str:
        return (f"CharacteristicRoots(k={len(self.roots)}, spectral_abscissa={self.spectral_abscissa:.6g}, "
                f"stable={self.stable}, n_nodes={self.n_nodes})")


def characteristic_roots(lin, count: int = 10, *, n_nodes: int | None = None,
                         tau: float | None = None, right_of: float | None = None) -> CharacteristicRoots:
    """Rightmost roots of the delay system's characteristic equation.

    ``det(s I - A0 - A1 e^{-s tau}) = 0``: eigenvalues of the Chebyshev
    collocation of the infinitesimal generator (:func:`generator_matrix`),
    each refined by Newton's method on the exact equation; duplicates
    (two approximations converging to one root) are merged.

    Parameters
    ----------
    lin : LinearDelayModel or DelayFreeModel
        The delay model (A0, A1 in 1/s, tau in s).
    count : int
        How many rightmost roots to return (complex pairs count twice; one
        more is returned when the cut would split a pair). A delay-free
        model (``tau = 0`` or ``A1 = 0``) has only ``n``.
    n_nodes : int, optional
        Chebyshev degree N. Default ``max(12, 4 ceil(count / n) + 8)``
        (with ``right_of``: the smallest N that certifies ``right_of``, at
        least 8, if within the cap), capped so that ``n (N + 1)`` stays below 1200; it grows by half while fewer than ``count`` certified roots
        are found (see :func:`_refined_generator_roots`: only roots right
        of the line beyond which no root can hide from the discretisation
        are kept). Doubling it does not move the rightmost roots (they are
        refined on the exact equation).
    tau : float, optional
        Override of the model's delay (s), > 0.
    right_of : float, optional
        Only the roots with ``Re s > right_of`` (1/s) are needed: the
        discretisation starts at the smallest N (at least 8) whose certified
        line is at or left of ``right_of`` and is refined no further once it
        is (when that N is beyond the size cap, it starts and grows as
        without ``right_of``). Fewer than ``count`` roots may then be returned, but every root
        right of :attr:`CharacteristicRoots.certified_real_part`
        (``<= right_of``) is among them. This is what :func:`design_law`
        needs for its warning, at a fraction of the cost of resolving
        ``count`` roots deep in the retarded spectrum. Default ``None``:
        refine until ``count`` roots are found or refining adds nothing.

    Returns
    -------
    CharacteristicRoots

    Raises
    ------
    DelaySpecError
        For a given ``tau`` that is not finite and > 0.
    ShapeError
        ``count < 1``, ``n_nodes < 2`` or a ``right_of`` that is nan.

    Notes
    -----
    When ``A1`` has rank ``r < n`` (a vehicle's delayed terms usually reach
    a few states only), ``A1 = U W`` is factored and only ``W x`` is
    collocated on the delay interval: an eigenproblem of size ``n + r N``
    instead of ``n (N + 1)`` with the same characteristic eigenvalues (see
    :func:`_reduced_generator_matrix`).

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-0.594, 1.0597], [-3.9403, -0.396]],
    ...                              A1=[[0, 2], [2, 0]], B=[0, 3], tau=0.1)
    >>> r = auv.characteristic_roots(paper, count=4)
    >>> r.roots[:2].round(4)
    array([-0.6265+2.4781j, -0.6265-2.4781j])
    """
    if isinstance(lin, DelayFreeModel):
        lin = lin.model
    lin = _check_model(lin)
    tau = _resolve_tau(lin, tau)
    count = int(count)
    if count < 1:
        raise ShapeError(f"count must be a positive integer, got {count}")
    A0, A1 = lin.A0, lin.A1
    n = lin.n_states
    if tau == 0.0 or not np.any(A1 != 0.0):
        r = _sort_roots(np.linalg.eigvals(A0 + A1))[:count]
        return CharacteristicRoots(readonly(r, complex), readonly(_eig_check(r, A0, A1, tau)),
                                   readonly(np.ones(len(r)), bool), tau, 0, "eig", count, float("-inf"))
    if right_of is not None:
        right_of = float(right_of)
        if math.isnan(right_of):
            raise ShapeError("right_of must be a real number, got nan")
    norms = (float(np.linalg.norm(A0, 2)), float(np.linalg.norm(A1, 2)))
    if n_nodes is None:
        cap = max(8, 1200 // n - 1)
        # about n roots per "layer" of the retarded spectrum; each layer
        # needs a few more collocation nodes (too few: the loop below doubles N)
        n_nodes = min(max(12, 4 * math.ceil(count / n) + 8), cap)
        if right_of is not None:
            # the coarsest discretisation that certifies everything right of
            # the line; beyond the size cap no N can: start as without right_of
            need = max(_MIN_NODES, _nodes_for_line(norms, tau, right_of))
            if need <= cap:
                n_nodes = need
    N = int(n_nodes)
    if N < 2:
        raise ShapeError(f"n_nodes must be >= 2, got {N}")
    factors = _low_rank_factors(A1)
    found = -1
    while True:
        roots, line = _refined_generator_roots(A0, A1, tau, N, count, factors=factors, norms=norms)
        # too few certified roots: refine the discretisation (the certified
        # line moves left like -ln(N) / tau); stop when refining adds
        # nothing (a low-rank A1 puts the deeper roots so far left,
        # Re s ~ -(d / tau) ln|s|, that no practical N reaches them), or
        # when the caller needs nothing left of the certified line
        if (len(roots) >= count or len(roots) <= found or n * (N + 1) > 1200
                or (right_of is not None and line <= right_of)):
            break
        found = len(roots)
        N = (3 * N) // 2
    cut = count
    # keep complex-conjugate pairs together
    if cut < len(roots) and roots[cut - 1].imag != 0.0 and abs(roots[cut] - np.conj(roots[cut - 1])) <= (
            1e-9 * max(1.0, abs(roots[cut]))):
        cut += 1
    roots = roots[:cut]
    ok = np.ones(len(roots), dtype=bool)
    if len(roots) >= count:
        line = float(roots[-1].real)  # complete up to the last root returned
    return CharacteristicRoots(readonly(roots, complex), readonly(_eig_check(roots, A0, A1, tau)), readonly(ok, bool),
                               tau, N, "chebyshev-generator+newton", count, line)


def _newton_roots(s0: np.ndarray, A0, A1, tau, tol=1e-14, max_iter=15) -> tuple[np.ndarray, np.ndarray]:
    """Batched Newton on ``det Delta(s) = 0`` for many starting points at once."""
    n = A0.shape[0]
    eye = np.eye(n)
    s = np.array(s0, dtype=complex)
    done = np.zeros(s.size, dtype=bool)
    for _ in range(max_iter):
        act = ~done
        if not act.any():
            break
        sa = s[act]
        e = np.exp(-sa * tau)[:, None, None]
        Dl = sa[:, None, None] * eye - A0 - A1 * e
        Dp = eye + tau * A1 * e
        with np.errstate(all="ignore"):
            tr = _batched_trace(Dl, Dp)
            step = np.where(np.isfinite(tr) & (tr != 0), 1.0 / tr, 0.0)
        sa = sa - step
        s[act] = sa
        idx = np.flatnonzero(act)
        conv = np.abs(step) <= tol * np.maximum(1.0, np.abs(sa))
        done[idx[conv]] = True
    return s, done


def _batched_trace(Dl: np.ndarray, Dp: np.ndarray) -> np.ndarray:
    """``trace(Dl_k^{-1} Dp_k)`` for a stack; ``inf`` where ``Dl_k`` is exactly singular (a root)."""
    try:
        return np.trace(np.linalg.solve(Dl, Dp), axis1=1, axis2=2)
    except np.linalg.LinAlgError:
        pass
    # one exactly singular Delta makes the whole batch fail: set those aside
    # (an exact zero pivot, det == 0) and solve the rest at once
    tr = np.full(Dl.shape[0], complex(np.inf))
    ok = np.linalg.det(Dl) != 0.0
    try:
        tr[ok] = np.trace(np.linalg.solve(Dl[ok], Dp[ok]), axis1=1, axis2=2)
    except np.linalg.LinAlgError:  # not isolated by the determinant: one at a time
        tr = np.array([_trace_or_inf(d, p) for d, p in zip(Dl, Dp)])
    return tr


def _trace_or_inf(Dl, Dp) -> complex:
    try:
        return complex(np.trace(np.linalg.solve(Dl, Dp)))
    except np.linalg.LinAlgError:
        return complex(np.inf)  # Delta exactly singular: s is a root, step 0


def _certified_line(A0, A1, tau, radius) -> float:
    """Real part right of which every characteristic root lies in the disk ``|s| <= radius``.

    From ``Delta(s) v = 0``: ``|s| <= ||A0|| + ||A1|| e^{-tau Re s}``, so a
    root with ``|s| > radius`` has
    ``Re s < -ln((radius - ||A0||) / ||A1||) / tau``.
    """
    return _line_from_norms((float(np.linalg.norm(A0, 2)), float(np.linalg.norm(A1, 2))), tau, radius)


def _line_from_norms(norms: tuple[float, float], tau: float, radius: float) -> float:
    """:func:`_certified_line` from ``(||A0||_2, ||A1||_2)``."""
    a0, a1 = norms
    if radius <= a0:
        return float("inf")
    return -math.log((radius - a0) / a1) / tau


#: Fewest Chebyshev nodes ``characteristic_roots`` starts from when given
#: ``right_of``: at the edge of the resolved disk, ``|s| tau = N / 2``, the
#: interpolation error of ``e^{s theta}`` is then ``(N / 8)^{N+1} / (N+1)! <= 3e-6``.
_MIN_NODES = 8


def _nodes_for_line(norms: tuple[float, float], tau: float, line: float) -> int:
    """Smallest N whose disk ``|s| <= N / (2 tau)`` certifies every root with ``Re s > line``.

    Such a root has ``|s| <= ||A0|| + ||A1|| e^{-tau line}``; a huge value
    (a line far left) is capped at ``2**30``, the caller's size cap applies.
    """
    a0, a1 = norms
    expo = -tau * line
    if expo > 700.0:
        return 2 ** 30
    need = 2.0 * tau * (a0 + a1 * math.exp(expo))
    if not need < 2.0 ** 30:  # also inf
        return 2 ** 30
    N = max(2, math.ceil(need))
    while N < 2 ** 30 and _line_from_norms(norms, tau, 0.5 * N / tau) > line:  # rounding
        N += 1
    return N


def _low_rank_factors(A1: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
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


def _reduced_generator_matrix(A0, U, W, tau: float, n_nodes: int) -> np.ndarray:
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
    _, Dm = _cheb(N)
    Dm = Dm * (2.0 / tau)
    M = np.zeros((n + r * N, n + r * N))
    M[:n, :n] = A0
    M[:n, n + r * (N - 1):] = U
    M[n:, :n] = np.kron(Dm[1:, :1], W)
    M[n:, n:] = np.kron(Dm[1:, 1:], np.eye(r))
    return M


def _refined_generator_roots(A0, A1, tau, N, count, *, factors=None, norms=None) -> tuple[np.ndarray, float]:
    """Newton-refined rightmost eigenvalues of the generator, those certified complete.

    Resolution: the collocation polynomial of degree N on ``[-tau, 0]``
    represents ``e^{s theta}`` accurately while ``|s| tau <= N / 2`` (the
    interpolation error is about ``(|s| tau / 4)^{N+1} / (N+1)!``), and there
    the generator's eigenvalues converge to every root (Breda, Maset and
    Vermiglio 2005). Roots outside that disk lie left of
    :func:`_certified_line`, so the refined roots right of that line are
    all the roots there are right of it. Eigenvalues that Newton moves far
    or does not converge from are spurious and dropped.

    ``factors``: ``(U, W)`` with ``A1 = U W`` of low rank (from
    :func:`_low_rank_factors`): the smaller :func:`_reduced_generator_matrix`
    is used. ``norms``: ``(||A0||_2, ||A1||_2)`` if already known.
    """
    if factors is None:
        M = generator_matrix(A0, A1, tau, N)
    else:
        M = _reduced_generator_matrix(A0, factors[0], factors[1], tau, N)
    approx = _sort_roots(_sla.eigvals(M, overwrite_a=True, check_finite=False))
    radius = 0.5 * N / tau
    if norms is None:
        line = _certified_line(A0, A1, tau, radius)
    else:
        line = _line_from_norms(norms, tau, radius)
    cand = approx[np.abs(approx) <= 2.0 * radius]
    cand = cand[: 3 * count + 12]
    refined, conv = _newton_roots(cand, A0, A1, tau)
    moved = np.abs(refined - cand) / np.maximum(1.0, np.abs(cand))
    good = conv & (moved <= 1e-3) & (refined.real >= line)
    roots: list[complex] = []
    for s in refined[good]:
        if abs(s.imag) <= 1e-12 * max(1.0, abs(s)):
            s = complex(s.real, 0.0)
        if all(abs(s - r) > 1e-9 * max(1.0, abs(s)) for r in roots):
            roots.append(complex(s))
    return _sort_roots(np.array(roots, dtype=complex)), line


def scalar_roots_lambertw(a: float, b: float, tau: float, branches=range(-3, 4)) -> np.ndarray:
    """Roots of ``s = a + b e^{-s tau}`` (scalar DDE) in closed form.

    ``s = a + W_k(b tau e^{-a tau}) / tau`` over the Lambert-W branches
    ``k``; the principal branch ``k = 0`` gives the rightmost root for
    ``b tau e^{-a tau} >= -1/e`` (Shinozaki and Mori 2006).

    Parameters
    ----------
    a, b : float
        Coefficients (1/s) of ``x' = a x + b x(t - tau)``.
    tau : float
        Delay (s), > 0.
    branches : iterable of int
        Lambert-W branches to evaluate.

    Returns
    -------
    complex ndarray, sorted by real part, descending.

    Examples
    --------
    >>> scalar_roots_lambertw(-1.0, 0.5, 1.0, branches=[0]).real.round(6)
    array([-0.314923])
    """
    z = b * tau * math.exp(-a * tau)
    return _sort_roots(np.array([a + complex(_lambertw(z, k)) / tau for k in branches]))
