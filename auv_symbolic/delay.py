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

from ._arrays import as_matrix, readonly
from ._names import default_names, indices_of
from .errors import ShapeError


def _names(given: Sequence[str] | None, prefix: str, count: int, kind: str) -> tuple[str, ...]:
    if given is None:
        return default_names(prefix, count)
    names = tuple(str(n) for n in given)
    if len(names) != count:
        raise ShapeError(f"{len(names)} {kind} names given for {count} {kind}s: {names}")
    if len(set(names)) != len(names):
        dupes = sorted({n for n in names if names.count(n) > 1})
        raise ShapeError(f"duplicate {kind} names: {dupes}")
    return names


@dataclass(frozen=True, eq=False)
class LinearDelayModel:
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
        try:
            tau = float(self.tau)
        except (TypeError, ValueError):
            raise ShapeError(f"tau must be a number of seconds, got {self.tau!r}") from None
        if not math.isfinite(tau) or tau < 0.0:
            raise ShapeError(f"tau must be finite and >= 0 s, got {self.tau!r}")
        states = _names(self.state_names, "x", n, "state")
        inputs = _names(self.input_names, "u", B.shape[1], "input")
        disturbances = _names(self.disturbance_names, "w", D.shape[1], "disturbance")
        if self.output_names is None and identity_C:
            outputs = states
        else:
            outputs = _names(self.output_names, "y", C.shape[0], "output")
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
        """Inverse of :meth:`to_dict`; empty matrices keep their shapes."""
        n = len(data["A0"])
        def mat(key, rows, cols_key):
            value = np.asarray(data[key], dtype=float)
            if value.size == 0:
                return np.zeros((rows, len(data[cols_key])))
            return value
        return cls(
            A0=data["A0"], A1=data.get("A1"), B=mat("B", n, "input_names"),
            D=mat("D", n, "disturbance_names"),
            C=(np.zeros((0, n)) if len(data["C"]) == 0 else data["C"]), tau=data["tau"],
            state_names=data.get("state_names"), input_names=data.get("input_names"),
            disturbance_names=data.get("disturbance_names"), output_names=data.get("output_names"),
            info=data.get("info", {}),
        )

    def with_matrices(self, **changes: Any) -> "LinearDelayModel":
        """A copy with some fields replaced (validated again)."""
        fields = {k: getattr(self, k) for k in ("A0", "A1", "B", "D", "C", "tau", "state_names",
                                                "input_names", "disturbance_names", "output_names", "info")}
        fields.update(changes)
        return LinearDelayModel(**fields)

    def __repr__(self) -> str:
        return (f"LinearDelayModel(n={self.n_states}, p={self.n_inputs}, m={self.n_disturbances}, "
                f"q={self.n_outputs}, tau={self.tau:g} s, states={list(self.state_names)})")
