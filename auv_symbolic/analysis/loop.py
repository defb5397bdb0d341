"""The delayed plant and the law in the Laplace domain, wired by name.

Plant (any :class:`~auv_symbolic.LinearDelayModel`, deviation coordinates)::

    x' = A0 x + A1 x(t - tau_p) + B u + D d,    y = C x,
    Delta_p(s) = s I - A0 - A1 e^{-s tau_p}.

The law acts on its own states and inputs, found by NAME in the model's (the
simulator's wiring): ``E`` picks the law's states out of ``x``, ``B_l`` the
columns of ``B`` of the law's inputs; the other inputs stay at zero
deviation. With the memory transfer ``T(s)`` of :mod:`.memory`, the command is
``u_l = -K T(s) E x`` (feedback), so the closed loop's characteristic matrix is

    Delta_cl(s) = s I - A0 - A1 e^{-s tau_p} + B_l K T(s) E,
    T(s) = I + (s I - A)^{-1} (expm(-A tau_l) - e^{-s tau_l} I) A1_l,

with two delays: the plant's ``tau_p`` and the law's memory window
``tau_l`` (``law.tau``, the delay the law was designed for). When
``tau_p = tau_l`` and the model is the design model, its roots are
``eig(A - B K)`` and the open-loop roots that are not eigenvalues of ``A``
(see :func:`auv_symbolic.design_law`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._arrays import as_vector, delay_seconds, whole_number
from .._names import indices_of
from ..errors import ArgumentTypeError, ArgumentValueError, NameSelectionError
from .memory import MemoryTransfer


#: what the analysis reads from a linear delay model
MODEL_ATTRIBUTES = ("A0", "A1", "B", "D", "C", "tau", "state_names", "input_names", "disturbance_names",
                    "output_names", "select")


def check_model(model, who: str):
    """``model`` if it reads like a LinearDelayModel; a specific error naming the fix otherwise.

    A DelayFreeModel (which delegates the same names to its ``.model``) is refused: the
    analysis needs the delay model itself.
    """
    if hasattr(model, "model") and hasattr(model, "A") and hasattr(model, "residual"):
        raise ArgumentTypeError(f"{who} needs the LinearDelayModel, got a {type(model).__name__}: pass its .model")
    missing = [a for a in MODEL_ATTRIBUTES if not hasattr(model, a)]
    if missing:
        raise ArgumentTypeError(f"{who} needs a LinearDelayModel (from auv.linearise or auv.LinearDelayModel), "
                                f"got {type(model).__name__} without {', '.join(missing)}")
    return model


def check_omega(omega) -> np.ndarray:
    """Frequencies (rad/s) as a read-only 1-D float array, finite and > 0."""
    try:
        w = as_vector(omega, "omega (rad/s)")
    except ArgumentValueError:
        raise ArgumentValueError("omega (rad/s) must hold finite frequencies; it holds NaN or inf. "
                                 "Fix: e.g. omega = np.logspace(-2, 2, 500)") from None
    if w.size == 0:
        raise ArgumentValueError("omega (rad/s) is empty. Fix: e.g. omega = np.logspace(-2, 2, 500)")
    if np.any(w <= 0.0):
        bad = float(w[np.argmax(w <= 0.0)])
        raise ArgumentValueError(f"omega (rad/s) must be > 0, got {bad:g}: the response is evaluated at "
                                 "s = j omega for positive frequencies (the value at -omega is the complex "
                                 "conjugate; at 0 a model with an integrator has none). Fix: e.g. "
                                 "omega = np.logspace(-3, 2, 500)")
    return w


def pade_factor(s: np.ndarray, tau: float, order: int) -> np.ndarray:
    """The (order, order) Pade approximant of ``e^{-s tau}``: ``p(-s tau) / p(s tau)``.

    ``p(x) = sum_k c_k x^k``, ``c_k = (2N - k)! N! / ((2N)! k! (N - k)!)``.

    Examples
    --------
    >>> import numpy as np
    >>> bool(abs(pade_factor(np.array([1j]), 0.1, 4)[0] - np.exp(-0.1j)) < 1e-12)
    True
    """
    N = int(order)
    c = np.array([math.factorial(2 * N - k) * math.factorial(N)
                  / (math.factorial(2 * N) * math.factorial(k) * math.factorial(N - k)) for k in range(N + 1)])
    x = np.asarray(s, dtype=complex) * tau
    return np.polyval(c[::-1], -x) / np.polyval(c[::-1], x)


def delay_factor(s: np.ndarray, tau: float, pade_order: int | None = None) -> np.ndarray:
    """``e^{-s tau}``, or its Pade approximant of ``pade_order``."""
    if pade_order is None:
        return np.exp(-np.asarray(s, dtype=complex) * tau)
    return pade_factor(s, tau, pade_order)


def solve(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Batched ``M^-1 rhs``; where ``M`` is exactly singular (a root on the grid) the result is NaN."""
    rhs = np.broadcast_to(np.asarray(rhs, dtype=M.dtype), M.shape[:1] + rhs.shape[-2:])  # cast once, not per matrix
    try:
        return np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        out = np.full(rhs.shape, np.nan, dtype=complex)
        for k in range(M.shape[0]):
            try:
                out[k] = np.linalg.solve(M[k], rhs[k])
            except np.linalg.LinAlgError:
                pass
        return out


def plant_delta(model, s, tau: float | None = None, pade_order: int | None = None) -> np.ndarray:
    """``Delta_p(s) = s I - A0 - A1 e^{-s tau}`` at every point of ``s``: (F, n, n)."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    tau = model.tau if tau is None else tau
    n = model.n_states
    out = np.multiply.outer(-delay_factor(s, tau, pade_order), model.A1) if np.any(model.A1) else \
        np.zeros((s.size, n, n), dtype=complex)
    out -= model.A0
    out.reshape(s.size, n * n)[:, :: n + 1] += s[:, None]   # + s I, on the diagonal only
    return out


def plant_delta_derivative(model, s, tau: float | None = None) -> np.ndarray:
    """``d Delta_p / ds = I + tau A1 e^{-s tau}``: (F, n, n)."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    tau = model.tau if tau is None else tau
    return np.eye(model.n_states) + tau * model.A1 * np.exp(-s * tau)[:, None, None]


@dataclass(frozen=True, eq=False)
class LawWiring:
    """A law placed on a model by name: the frequency-domain face of the simulator's wiring.

    Attributes
    ----------
    model : LinearDelayModel
    law : SuppressionLaw
    state_idx : (n_l,) int ndarray
        Positions of the law's states in the model's.
    input_idx : (p_l,) int ndarray
        Positions of the law's inputs in the model's.
    memory : MemoryTransfer
        ``T(s)`` of the law (its ``A``, ``A1`` and ``tau``).
    K : (p_l, n_l) ndarray
    B_l : (n, p_l) ndarray
        The model's ``B`` columns of the law's inputs.
    command_names : tuple of str
        The law's input names (its commands).
    """

    model: object
    law: object
    state_idx: np.ndarray
    input_idx: np.ndarray
    memory: MemoryTransfer
    K: np.ndarray
    B_l: np.ndarray
    command_names: tuple

    @property
    def tau_law(self) -> float:
        """The law's memory window (s)."""
        return self.memory.tau

    def feedback(self, s, derivative: bool = False):
        """``F(s) = K T(s) E`` as (F, p_l, n): the command is ``u_l = -F(s) x``."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        n = self.model.n_states
        out = np.zeros((s.size, self.K.shape[0], n), dtype=complex)
        if derivative:
            T, dT = self.memory.T(s, True)
            dout = np.zeros_like(out)
            dout[:, :, self.state_idx] = self.K @ dT
            out[:, :, self.state_idx] = self.K @ T
            return out, dout
        out[:, :, self.state_idx] = self.K @ self.memory.T(s)
        return out

    def closed_delta(self, s, tau_p: float | None = None, pade_order: int | None = None,
                     derivative: bool = False):
        """``Delta_cl(s)`` (and its derivative) at every point of ``s``: (F, n, n)."""
        tau_p = self.model.tau if tau_p is None else tau_p
        if derivative:
            F, dF = self.feedback(s, True)
            return (plant_delta(self.model, s, tau_p) + self.B_l @ F,
                    plant_delta_derivative(self.model, s, tau_p) + self.B_l @ dF)
        return plant_delta(self.model, s, tau_p, pade_order) + self.B_l @ self.feedback(s)


def wire_law(model, law, who: str = "the analysis") -> LawWiring:
    """Place ``law`` on ``model`` by name.

    Raises
    ------
    ArgumentTypeError
        ``law`` is not a designed law (no ``K``, ``A``, ``A1``, ``tau``).
    NameSelectionError
        A state or input of the law that the model does not have (the
        message names it and the fix).
    ShapeError
        ``K`` does not match the law's names.
    """
    missing = [a for a in ("K", "A", "A1", "tau", "state_names", "input_names") if not hasattr(law, a)]
    if missing:
        raise ArgumentTypeError(f"{who} needs a SuppressionLaw (from auv.design_law), got {type(law).__name__} "
                                f"without {', '.join(missing)}")
    states, inputs = tuple(law.state_names), tuple(law.input_names)
    try:
        s_idx = indices_of(states, model.state_names, "state")
        u_idx = indices_of(inputs, model.input_names, "input")
    except NameSelectionError as exc:
        raise NameSelectionError(
            f"the law does not fit the model: {exc} The law acts by name on states {list(states)} and inputs "
            f"{list(inputs)}; the model must have them all. Fix: analyse the law on the model it was designed "
            "on, or on a linearisation of the same vehicle that contains those states and inputs "
            "(e.g. the full 12-state lin).") from None
    K = np.atleast_2d(np.asarray(law.K, dtype=float))
    if K.shape != (len(inputs), len(states)):
        raise ArgumentValueError(f"law K has shape {K.shape}, its names say ({len(inputs)}, {len(states)})")
    memory = MemoryTransfer(law.A, law.A1, delay_seconds(law.tau, "law tau"))
    B_l = np.asarray(model.B, dtype=float)[:, u_idx]
    return LawWiring(model, law, np.array(s_idx, dtype=int), np.array(u_idx, dtype=int), memory, K, B_l, inputs)


def check_pade_order(pade_order) -> int | None:
    """``None`` or a whole number >= 1."""
    return None if pade_order is None else whole_number(pade_order, "pade_order", 1)


#: what the law's feedforward ``-K_w w`` means in a response from an external disturbance ``d``
FEEDFORWARD_MODES = ("none", "measured", "ideal")


def feedforward_matrix(wiring: LawWiring, s, mode: str, disturbance_names) -> np.ndarray | None:
    """``Phi(s)`` with the feedforward command ``u_ff = Phi(s) d`` on the named model channels, or None.

    * ``"none"``: the feedback-only loop. The exosystem state ``w`` is not
      known for an external ``d``, so ``-K_w w`` cannot act.
    * ``"measured"``: ``w = H^-1 d_e`` (``d_e`` the exosystem's channels),
      possible only when ``H`` is square and invertible (the paper's example,
      ``H = I``): ``Phi = -K_w H^-1`` on those channels, a static feedforward.
    * ``"ideal"``: the feedforward the law's own design (Sylvester eq. 25)
      gives a harmonic disturbance of frequency ``omega`` when its exosystem
      holds that harmonic: with ``G v = s v``,
      ``(A - B K)^T P1 v + s P1 v + P D H v = 0``, so
      ``-K_w w = R^-1 B^T ((A - B K)^T + s I)^-1 P D d``. It is anticausal
      (poles at ``-eig(A - B K)``): it is what the law achieves when the
      harmonic's whole trajectory is known, the limit of designing it on an
      exosystem with that harmonic. Channels the design model does not
      have get no feedforward.
    """
    if mode == "none":
        return None
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    law = wiring.law
    names = tuple(disturbance_names)
    p = wiring.K.shape[0]
    out = np.zeros((s.size, p, len(names)), dtype=complex)
    if mode == "measured":
        exo = getattr(law, "exosystem", None)
        H = None if exo is None else np.asarray(exo.H, dtype=float)
        K_w = np.atleast_2d(np.asarray(getattr(law, "K_w", np.zeros((p, 0))), dtype=float))
        if H is None or H.size == 0 or H.shape[0] != H.shape[1] or np.linalg.matrix_rank(H) < H.shape[0]:
            shape = None if H is None else H.shape
            raise ArgumentValueError(
                f"feedforward='measured' needs an exosystem whose H is square and invertible (then d = H w "
                f"gives w); this law's H has shape {shape}, so its feedforward K_w w cannot be driven by an "
                "external disturbance d. Fix: feedforward='none' (the feedback-only response) or "
                "feedforward='ideal' (the feedforward the design gives each harmonic)")
        channels = tuple(getattr(law, "disturbance_names", None) or ())
        idx = indices_of(channels, names, "disturbance") if channels else list(range(H.shape[0]))
        out[:, :, idx] = -(K_w @ np.linalg.inv(H))
        return out
    if mode == "ideal":
        needed = [a for a in ("P", "R", "B", "delay_free_model") if not hasattr(law, a)]
        if needed:
            raise ArgumentTypeError(f"feedforward='ideal' needs the law's {', '.join(needed)} (a SuppressionLaw "
                                    "from auv.design_law)")
        design = law.delay_free_model.model
        A, B, P = (np.asarray(m, dtype=float) for m in (law.A, law.B, law.P))
        R = np.atleast_2d(np.asarray(law.R, dtype=float))
        cols = [k for k, name in enumerate(names) if name in design.disturbance_names]
        if not cols:
            return out
        D = np.asarray(design.D, dtype=float)[:, [design.disturbance_names.index(names[k]) for k in cols]]
        n = A.shape[0]
        Acl_T = (A - B @ wiring.K).T
        X = np.linalg.solve(Acl_T[None] + s[:, None, None] * np.eye(n), np.broadcast_to(P @ D, (s.size, n, len(cols))))
        out[:, :, cols] = np.linalg.solve(R, B.T) @ X
        return out
    raise ArgumentValueError(f"feedforward must be one of {FEEDFORWARD_MODES}, got {mode!r}")
