"""``LinearDelayModel``: the linear retarded system with names on every axis.

The model (the reference paper's eq. 14)::

    x'(t) = A0 x(t) + A1 x(t - tau) + B u(t) + D w(t),    y = C x

in deviation coordinates about an operating point. A model from
:func:`auv_symbolic.linearise` holds that :class:`~auv_symbolic.OperatingPoint`
itself (``lin.operating_point is op``) and the frame of its horizontal
position deviation (``position_frame``); a model given directly (the paper's
example) has neither (``None``, ``"ned"``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Sequence

import numpy as np

from .._arrays import FrozenArrays, as_matrix, delay_seconds, whole_number
from .._names import checked_names, indices_of
from ..errors import ArgumentTypeError, ArgumentValueError, ShapeError
from ..operating_point import OperatingPoint

__all__ = ["LinearDelayModel", "POSITION_FRAMES", "check_position_frame", "require_linear_model"]

#: coordinates of the horizontal position deviation (see :mod:`auv_symbolic.linearise`)
POSITION_FRAMES = ("ned", "path")


def check_position_frame(value: Any) -> str:
    """``value`` if it is one of :data:`POSITION_FRAMES`.

    Raises :class:`ArgumentTypeError` for a non-string and
    :class:`ArgumentValueError` for another string.

    Examples
    --------
    >>> check_position_frame("path")
    'path'
    """
    if not isinstance(value, str):
        raise ArgumentTypeError(f"position_frame must be 'ned' or 'path', got {type(value).__name__} {value!r}")
    if value not in POSITION_FRAMES:
        raise ArgumentValueError(f"position_frame must be 'ned' or 'path', got {value!r}")
    return value


def require_linear_model(value: Any) -> "LinearDelayModel":
    """``value`` if it is a :class:`LinearDelayModel`, else an :class:`ArgumentTypeError` saying how to make one.

    Examples
    --------
    >>> require_linear_model(LinearDelayModel(A0=[[-1.0]], B=[[1.0]])).n_states
    1
    """
    if not isinstance(value, LinearDelayModel):
        raise ArgumentTypeError(f"expected a LinearDelayModel, got {type(value).__name__}; build one with "
                                "auv.linearise(model, op) or auv.LinearDelayModel(A0=..., B=..., ...)")
    return value


def _is_empty(value) -> bool:
    try:
        return np.size(value) == 0
    except ValueError:  # ragged: not empty, and the constructor says what is wrong with it
        return False


#: keys of ``info`` that files written before the model held its operating point used for
#: what are now fields (``operating_point``, ``position_frame``) or copies of them
_OLD_INFO_KEYS = ("operating_point", "position_frame", "model_id", "tau")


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
        Provenance (vehicle, coordinates, ...), carried along untouched.
    operating_point : OperatingPoint, optional
        The trim trajectory the model was linearised about, held by reference
        (``select`` keeps it: its vectors stay those of the full model).
    position_frame : {"ned", "path"}
        Coordinates of the horizontal position deviation (see
        :func:`auv_symbolic.linearise`); ``"ned"`` by default.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-0.594, 1.0597], [-3.9403, -0.396]],
    ...                              A1=[[0, 2], [2, 0]], B=[0, 3], tau=0.1)
    >>> paper.n_states, paper.n_inputs, paper.operating_point
    (2, 1, None)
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
    operating_point: OperatingPoint | None = None
    position_frame: str = "ned"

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
        if not isinstance(self.info, Mapping):
            raise ArgumentTypeError(f"info must be a mapping, got {type(self.info).__name__}")
        if self.operating_point is not None and not isinstance(self.operating_point, OperatingPoint):
            raise ArgumentTypeError(f"operating_point must be an OperatingPoint (from auv.trim) or None, got "
                                    f"{type(self.operating_point).__name__}")
        frame = check_position_frame(self.position_frame)
        for name, value in (("A0", A0), ("A1", A1), ("B", B), ("D", D), ("C", C), ("tau", tau),
                            ("state_names", states), ("input_names", inputs),
                            ("disturbance_names", disturbances), ("output_names", outputs),
                            ("info", dict(self.info)), ("position_frame", frame)):
            object.__setattr__(self, name, value)

    @classmethod
    def _batch_like(cls, first: "LinearDelayModel", A0: np.ndarray, A1: np.ndarray, B: np.ndarray,
                    D: np.ndarray, operating_points: Sequence[OperatingPoint | None]) -> list["LinearDelayModel"]:
        """One model per point ``k``, with ``A0[k], A1[k], B[k], D[k]`` and ``operating_points[k]``,
        and every other field that of ``first`` (a constructor-built model): the trusted
        constructor of :func:`auv_symbolic.linearise_many`.

        It sets the fields without the constructor's validation, which is safe because
        nothing it sets can be invalid:

        * the stacks are checked here once, as a whole: 3-D float64 arrays of ``first``'s
          matrix shapes, read-only and C-contiguous, so each ``A0[k]`` is a read-only,
          C-contiguous (n, n) view, exactly what the constructor stores (finiteness is the
          caller's to check, with an error naming the point: ``linearise_many`` does);
        * ``C``, ``tau``, the name tuples, ``position_frame`` are ``first``'s validated,
          immutable values, shared (as ``select`` and ``with_matrices`` share nothing
          mutable either); ``info`` is a fresh copy of ``first.info`` per model, as the
          constructor copies it;
        * every operating point is an :class:`OperatingPoint` or None (checked per point:
          one ``isinstance`` test).

        About 1 us per model instead of the constructor's ~40 (tested equal, field by
        field, to constructor-built models).
        """
        operating_points = list(operating_points)
        N = len(operating_points)
        for name, stack in (("A0", A0), ("A1", A1), ("B", B), ("D", D)):
            shape = getattr(first, name).shape
            # every stack[k] has the strides of stack[0]: one contiguity test covers them all
            if (not isinstance(stack, np.ndarray) or stack.shape != (N, *shape) or stack.dtype != np.float64
                    or stack.flags.writeable or (N and not stack[0].flags.c_contiguous)):
                raise ShapeError(f"internal: a batch {name} of shape {np.shape(stack)} is not a read-only float64 "
                                 f"stack of {N} C-contiguous {shape} matrices")
        if not all(op is None or isinstance(op, OperatingPoint) for op in operating_points):
            raise ArgumentTypeError("every operating point of a batch must be an OperatingPoint or None")
        # fields in declaration order, so vars() matches a constructor-built model key for key
        template = {f.name: first.__dict__[f.name] for f in fields(cls)}
        info = first.info
        new = object.__new__
        out = []
        append = out.append
        for a0, a1, b, d, op in zip(list(A0), list(A1), list(B), list(D), operating_points):
            obj = new(cls)
            state = obj.__dict__
            state.update(template)
            state["A0"], state["A1"], state["B"], state["D"] = a0, a1, b, d
            state["info"] = dict(info)
            state["operating_point"] = op
            append(obj)
        return out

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
        (their columns are dropped); the states come in the order given.
        Unless ``outputs`` is given, the outputs kept are those whose row of
        ``C`` involves only kept states, in the order of the states they read
        (an output sits where the first kept state it reads sits; outputs
        that read none come last), so with ``C = I`` the outputs are the
        selected states in the same order. The operating point (the same
        object) and the position frame are kept.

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
            kept = [k for k in range(self.n_outputs) if not np.any(self.C[k, dropped] != 0.0)]
            # in the order of the kept states: an output sits where the first state it reads sits
            # (y = x stays y = x: states w, q, z_d, theta give outputs w, q, z_d, theta)
            reads = self.C[np.ix_(kept, si)] != 0.0
            first = [int(np.argmax(row)) if row.any() else len(si) for row in reads]
            oi = [k for _, k in sorted(zip(first, kept), key=lambda pair: pair[0])]
        else:
            oi = indices_of(outputs, self.output_names, "output")
        return LinearDelayModel(
            A0=self.A0[np.ix_(si, si)], A1=self.A1[np.ix_(si, si)], B=self.B[np.ix_(si, ii)],
            D=self.D[np.ix_(si, di)], C=self.C[np.ix_(oi, si)], tau=self.tau,
            state_names=[self.state_names[k] for k in si], input_names=[self.input_names[k] for k in ii],
            disturbance_names=[self.disturbance_names[k] for k in di],
            output_names=[self.output_names[k] for k in oi], info=self.info,
            operating_point=self.operating_point, position_frame=self.position_frame,
        )

    # -- conversions -------------------------------------------------------
    #: how :meth:`to_statespace` treats the delay
    STATESPACE_DELAY = ("limit", "pade", "exact")

    def to_statespace(self, delay: str | None = None, *, pade_order: int | None = None):
        """python-control ``StateSpace`` with inputs ``[u, w]`` and names kept.

        A state space has no place for ``x(t - tau)``; with a delay you say what
        to do with it (no default):

        * ``delay="limit"``: the delay-free limit ``tau -> 0``, ``A = A0 + A1``
          (exact for slow signals, wrong near ``1 / tau``);
        * ``delay="pade", pade_order=N``: ``x(t - tau)`` of every state that
          ``A1`` reads replaced by a Pade approximant of order N (N states per
          delayed state, named ``<state>_pade<k>``);
        * ``delay="exact"`` is not a state space: use
          :func:`auv_symbolic.frequency_response` (exact frequency responses of
          the delayed loop) or, in MATLAB, the internal-delay model that
          :func:`auv_symbolic.linear.matlab.write_matlab_script` writes.

        A model without delay (``has_delay`` False) needs no choice.

        Parameters
        ----------
        delay : {"limit", "pade", "exact"}, optional
            Required when the model has a delay.
        pade_order : int, optional
            Order of the Pade approximant; given alone it means ``delay="pade"``.

        Returns
        -------
        control.StateSpace

        Raises
        ------
        ArgumentValueError
            No choice for a delayed model, ``"exact"``, an unknown choice, or
            ``"pade"`` without a positive ``pade_order``.

        Examples
        --------
        >>> paper = LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[1.0], tau=0.1)
        >>> paper.to_statespace("pade", pade_order=2).nstates
        3
        >>> paper.to_statespace("limit").A
        array([[-0.5]])
        """
        import control

        if delay is None and pade_order is not None:
            delay = "pade"
        if delay is not None and delay not in self.STATESPACE_DELAY:
            raise ArgumentValueError(f"delay must be one of {self.STATESPACE_DELAY}, got {delay!r}")
        if self.has_delay and delay in (None, "exact"):
            raise ArgumentValueError(
                f"this model has a state delay (tau = {self.tau:g} s), which a state space cannot hold: "
                "choose to_statespace('limit') for the delay-free limit A0 + A1, "
                "to_statespace('pade', pade_order=N) for a Pade approximation of order N, or keep the delay "
                "exactly with auv_symbolic.frequency_response(lin, omega) (or the MATLAB internal-delay model "
                "of auv_symbolic.linear.matlab.write_matlab_script)")
        inputs = list(self.input_names) + list(self.disturbance_names)
        BD = np.hstack([self.B, self.D])
        Dyu = np.zeros((self.n_outputs, BD.shape[1]))
        if delay != "pade" or not self.has_delay:
            return control.ss(self.A0 + self.A1, BD, self.C, Dyu, states=list(self.state_names),
                              inputs=inputs, outputs=list(self.output_names))
        if pade_order is None:
            raise ArgumentValueError("to_statespace('pade') needs pade_order=N (N >= 1), e.g. pade_order=3")
        num, den = control.pade(self.tau, whole_number(pade_order, "pade_order", 1))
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
        """Plain-Python dictionary (lists and floats), the JSON export's content.

        The operating point is written as ``OperatingPoint.to_dict()`` (None
        without one), beside ``position_frame``; :meth:`from_dict` reads it back.
        """
        op = self.operating_point
        return {
            "A0": self.A0.tolist(), "A1": self.A1.tolist(), "B": self.B.tolist(), "D": self.D.tolist(),
            "C": self.C.tolist(), "tau": self.tau, "state_names": list(self.state_names),
            "input_names": list(self.input_names), "disturbance_names": list(self.disturbance_names),
            "output_names": list(self.output_names), "info": dict(self.info),
            "operating_point": None if op is None else op.to_dict(), "position_frame": self.position_frame,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "LinearDelayModel":
        """Inverse of :meth:`to_dict`; empty matrices keep their shapes.

        ``A0`` and ``B`` are required; every other key takes the constructor's
        default when absent. Also reads the layout written before the model
        held its operating point: ``info["operating_point"]`` and
        ``info["position_frame"]`` become the fields, and the copies
        ``info["model_id"]`` and ``info["tau"]`` are dropped where they agree
        with the operating point and ``tau``.

        Raises
        ------
        KeyError
            A missing ``A0`` or ``B``.
        ArgumentTypeError, ArgumentValueError, ShapeError
            Values that are no matrices, names or operating point.

        Examples
        --------
        >>> lin = LinearDelayModel(A0=[[-1.0]], B=[[1.0]], info={"vehicle": "toy"})
        >>> LinearDelayModel.from_dict(lin.to_dict()).info
        {'vehicle': 'toy'}
        """
        A0 = as_matrix(data["A0"], "A0")
        n = A0.shape[0]
        kw = {k: data[k] for k in ("A1", "D", "C", "tau", "state_names", "input_names", "disturbance_names",
                                   "output_names", "info", "position_frame") if k in data}
        kw["B"] = data["B"]
        # an empty matrix read back from a file has lost its shape: rebuild it from the names
        for key, names_key in (("B", "input_names"), ("D", "disturbance_names")):
            if key in kw and _is_empty(kw[key]):
                kw[key] = np.zeros((n, len(kw.get(names_key) or ())))
        if "C" in kw and _is_empty(kw["C"]):
            kw["C"] = np.zeros((0, n))
        info = dict(kw.get("info") or {})
        op_data = data.get("operating_point", info.get("operating_point"))
        op = None if op_data is None else OperatingPoint.from_dict(op_data)
        if "position_frame" not in kw and "position_frame" in info:
            kw["position_frame"] = info["position_frame"]
        if any(k in info for k in _OLD_INFO_KEYS):
            tau = delay_seconds(kw.get("tau", 0.0))
            same = {"operating_point": True, "position_frame": info.get("position_frame") == kw.get("position_frame"),
                    "model_id": op is not None and info.get("model_id") == op.model_id,
                    "tau": info.get("tau") == tau}
            info = {k: v for k, v in info.items() if not (k in _OLD_INFO_KEYS and same[k])}
        kw["info"] = info
        return cls(A0=A0, operating_point=op, **kw)

    def with_matrices(self, **changes: Any) -> "LinearDelayModel":
        """A copy with some fields replaced (validated again).

        Examples
        --------
        >>> LinearDelayModel(A0=[[-1.0]], B=[[1.0]]).with_matrices(tau=0.2).tau
        0.2
        """
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw.update(changes)
        return LinearDelayModel(**kw)

    def __repr__(self) -> str:
        return (f"LinearDelayModel(n={self.n_states}, p={self.n_inputs}, m={self.n_disturbances}, "
                f"q={self.n_outputs}, tau={self.tau:g} s, states={list(self.state_names)})")
