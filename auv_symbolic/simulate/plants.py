"""The plants: the linear delay model and the nonlinear vehicle model about a trim.

Both satisfy :class:`~auv_symbolic.simulate.base.PlantProtocol`; they differ by
their methods, not by a kind string. Integration coordinates are always
deviations ``z = x - x*(t)`` from the plant's reference trajectory: zero for
a :class:`LinearPlant`, the trim trajectory of the operating point for a
:class:`NonlinearPlant` (positions that grow along the path stay small
numbers).

Saturation and first-order actuator dynamics are options of the plant, not
of the model. Plants are frozen: a changed plant is a new plant.
"""

from __future__ import annotations

import numbers
from dataclasses import FrozenInstanceError, dataclass
from typing import Mapping

import numpy as np

from .._arrays import FrozenArrays, _float_array, delay_seconds, readonly
from .._names import indices_of
from ..errors import ArgumentTypeError, ArgumentValueError, NameSelectionError, ShapeError
from .base import (LinearModelProtocol, OperatingPointProtocol, SimulationSetupError, VehicleModelProtocol,
                   require)

__all__ = ["LinearPlant", "NonlinearPlant", "TrimTrajectory"]


# --------------------------------------------------------------------------
# plant options
def _real(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentTypeError(f"{what} must be a number, got {type(value).__name__} {value!r}")
    return float(value)


def _per_input(value, names, what: str) -> np.ndarray:
    """A per-input array from a scalar, a sequence or a {name: value} mapping (NaN where not named)."""
    p = len(names)
    if isinstance(value, Mapping):
        out = np.full(p, np.nan)
        for idx, name in zip(indices_of(value.keys(), names, "input"), value.keys()):
            out[idx] = _real(value[name], f"{what} of {name!r}")
        return out
    arr = _float_array(value, what, "sequence").reshape(-1)
    if arr.size == 1:
        arr = np.full(p, float(arr[0]))
    if arr.size != p:
        raise ShapeError(f"{what} has {arr.size} entries for {p} inputs {tuple(names)}")
    return arr


def saturation_limits(saturation, names, default_limits=None) -> tuple[np.ndarray, np.ndarray] | None:
    """(lower, upper) read-only arrays over the inputs ``names``, +-inf where unlimited, or None.

    Parameters
    ----------
    saturation : None, False, True, (lower, upper) or {input name: (lower, upper) or bound}
        ``True`` takes ``default_limits``; a scalar bound ``b`` means ``(-|b|, |b|)``.
    names : sequence of str
        The plant's inputs.
    default_limits : (lower, upper), optional
        The model's actuator limits.

    Examples
    --------
    >>> lo, hi = saturation_limits({"b": 0.4}, ("a", "b"))
    >>> lo.tolist(), hi.tolist()
    ([-inf, -0.4], [inf, 0.4])
    """
    if saturation is None or saturation is False:
        return None
    p = len(names)
    if saturation is True or (isinstance(saturation, str) and saturation == "model"):
        if default_limits is None:
            raise SimulationSetupError("saturation=True needs actuator limits from the model; "
                                       "give (lower, upper) or {name: (lower, upper)} instead")
        lo, hi = (np.array(v, dtype=float).reshape(-1) for v in default_limits)
    elif isinstance(saturation, Mapping):
        lo, hi = np.full(p, -np.inf), np.full(p, np.inf)
        for idx, name in zip(indices_of(saturation.keys(), names, "input"), saturation.keys()):
            pair = saturation[name]
            if np.isscalar(pair):
                pair = (-abs(_real(pair, f"saturation of {name!r}")), abs(_real(pair, f"saturation of {name!r}")))
            lo[idx], hi[idx] = (_real(v, f"saturation of {name!r}") for v in pair)
    else:
        try:
            lo, hi = saturation
        except (TypeError, ValueError):
            raise ArgumentTypeError("saturation must be None, True, (lower, upper) or {input name: (lower, upper)}, "
                                    f"got {saturation!r}") from None
        lo = _per_input(lo, names, "saturation lower limit")
        hi = _per_input(hi, names, "saturation upper limit")
    if lo.shape != (p,) or hi.shape != (p,):
        raise ShapeError(f"saturation limits must have {p} entries, got {lo.shape}, {hi.shape}")
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise ArgumentValueError(f"saturation limits need lower <= upper, got lower={lo}, upper={hi}")
    return readonly(lo), readonly(hi)


def actuator_time_constants(value, names) -> np.ndarray | None:
    """Per-input actuator time constants (s), NaN for inputs without dynamics, or None.

    Examples
    --------
    >>> actuator_time_constants({"b": 0.3}, ("a", "b")).tolist()
    [nan, 0.3]
    """
    if value is None:
        return None
    tc = _per_input(value, names, "actuator_time_constant")
    given = tc[~np.isnan(tc)]
    if np.any(given <= 0.0) or not np.all(np.isfinite(given)):
        raise ArgumentValueError(f"actuator time constants must be finite and > 0 s, got {tc}")
    return readonly(tc)


class _FrozenPlant:
    """Attributes are set once, in ``__init__``; assignment afterwards raises."""

    def _freeze(self, **attributes) -> None:
        for name, value in attributes.items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name, value):
        raise FrozenInstanceError(f"{type(self).__name__} is frozen: cannot set {name!r}. Fix: build a new "
                                  f"plant with the changed model or options")

    def __delattr__(self, name):
        raise FrozenInstanceError(f"{type(self).__name__} is frozen: cannot delete {name!r}")

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        """Number of inputs p."""
        return len(self.input_names)

    @property
    def n_disturbances(self) -> int:
        """Number of disturbance channels."""
        return len(self.disturbance_names)


def _names(names, prefix: str, size: int) -> tuple[str, ...]:
    return tuple(names or (f"{prefix}{i + 1}" for i in range(size)))


class LinearPlant(_FrozenPlant):
    """The linear delayed plant ``x' = A0 x + A1 x(t - tau) + B u + D d``, deviation coordinates.

    Parameters
    ----------
    lin : LinearDelayModel
        (or anything with ``A0, A1, B, D, C, tau`` and the name tuples:
        :class:`~auv_symbolic.simulate.base.LinearModelProtocol`).
    saturation : None, (lower, upper) or {input name: (lower, upper)}
        Limits on the inputs, in deviation units (rad, rpm about trim).
    actuator_time_constant : None, float, sequence or {input name: float}
        First-order actuator ``a' = (u_cmd - a) / T`` (s) on the law's inputs.

    Raises
    ------
    ArgumentTypeError
        ``lin`` misses one of the attributes, or an option of the wrong type.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> LinearPlant(lin).n_states
    1
    """

    #: the reference is zero; a linear model measures x_n, y_e in its own frame (not checked)
    trim_trajectory = None
    position_frame = None

    def __init__(self, lin, saturation=None, actuator_time_constant=None):
        require(lin, LinearModelProtocol, "LinearPlant lin",
                "pass a LinearDelayModel (auv.linearise(model, op) or auv.LinearDelayModel(A0=..., B=...))")
        A0 = readonly(lin.A0)
        n = A0.shape[0]
        B = readonly(np.asarray(lin.B, dtype=float).reshape(n, -1))
        D = np.zeros((n, 0)) if lin.D is None else np.asarray(lin.D, dtype=float).reshape(n, -1)
        C = np.eye(n) if lin.C is None else np.asarray(lin.C, dtype=float).reshape(-1, n)
        inputs = _names(lin.input_names, "u", B.shape[1])
        self._freeze(
            model=lin, A0=A0, A1=readonly(np.zeros((n, n)) if lin.A1 is None else lin.A1), B=B, D=readonly(D),
            C=readonly(C), tau=delay_seconds(lin.tau, "LinearPlant tau"),
            state_names=_names(lin.state_names, "x", n), input_names=inputs,
            disturbance_names=_names(lin.disturbance_names, "w", D.shape[1]),
            output_names=_names(lin.output_names, "y", C.shape[0]),
            saturation=saturation_limits(saturation, inputs),
            time_constants=actuator_time_constants(actuator_time_constant, inputs),
            u_ref=readonly(np.zeros(len(inputs))), w_ref=readonly(np.zeros(D.shape[1])))

    @property
    def is_linear(self) -> bool:
        """True when the closed loop step is linear (no saturation)."""
        return self.saturation is None

    def reference(self, t) -> np.ndarray:
        """Reference trajectory (zero: linear plants work in deviations)."""
        t = np.asarray(t, dtype=float)
        return np.zeros((self.n_states,) + t.shape)

    def rhs(self, z, z_tau, u, d, t):
        """CasADi right-hand side in deviation coordinates."""
        return _mul(self.A0, z) + _mul(self.A1, z_tau) + _mul(self.B, u) + _mul(self.D, d)

    def outputs(self, x_dev, u_dev, t) -> np.ndarray:
        """``y = C x`` (deviations)."""
        return self.C @ x_dev

    def inside(self, z, u, d, t):
        """The linear model holds everywhere: the CasADi constant 1."""
        import casadi as ca

        return ca.SX(1)

    def violation(self, z, u, d, t) -> str | None:
        """None: a linear model has no domain to leave."""
        return None

    def cache_key(self) -> tuple[tuple, tuple]:
        """``(key, keep)``: the plant's matrices by content (a new ``LinearPlant(lin)`` of the
        same model hits the step cache), and nothing to keep alive."""
        mats = tuple((M.shape, M.tobytes()) for M in (self.A0, self.A1, self.B, self.D))
        return ("linear", mats, self.tau), ()

    def __repr__(self) -> str:
        return f"LinearPlant(states={self.n_states}, inputs={self.n_inputs}, tau={self.tau:g} s)"


def _mul(M, v):
    import casadi as ca

    if M.size == 0:
        return type(v).zeros(M.shape[0], 1)
    return ca.mtimes(ca.sparsify(ca.DM(M)), v)


@dataclass(frozen=True, eq=False)
class TrimTrajectory(FrozenArrays):
    """The trim trajectory ``x*(t) = x0 + xdot t``; x_n, y_e on a circle in a steady turn.

    Callable (numpy) and picklable: a :class:`Trajectory` of a nonlinear
    plant keeps it for its absolute dense output.

    Attributes
    ----------
    x0 : (n,) ndarray
        State at t = 0 (SI, rad).
    xdot : (n,) ndarray
        Its rate (zero except for the growing states).
    turn : tuple or None
        ``(ix, iy, yaw rate (rad/s), x_n rate, y_e rate at t = 0 (m/s))`` in a
        steady turn (as :func:`auv_symbolic.trim.reference_trajectory`), else None.

    Examples
    --------
    >>> ref = TrimTrajectory(x0=[0.0, 1.0], xdot=[2.0, 0.0])
    >>> ref(1.5).tolist()
    [3.0, 1.0]
    """

    x0: np.ndarray
    xdot: np.ndarray
    turn: tuple | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x0", readonly(self.x0))
        object.__setattr__(self, "xdot", readonly(self.xdot))

    @classmethod
    def of(cls, op: OperatingPointProtocol, state_names) -> "TrimTrajectory":
        """The trim trajectory of an operating point whose states are ``state_names``."""
        x0, xdot = np.asarray(op.x, dtype=float), np.asarray(op.xdot, dtype=float)
        turn = None
        if "psi" in tuple(op.growing_states or ()) and {"x_n", "y_e", "psi"} <= set(state_names):
            ix, iy, ipsi = (state_names.index(name) for name in ("x_n", "y_e", "psi"))
            rate = float(xdot[ipsi])
            if rate != 0.0:
                turn = (ix, iy, rate, float(xdot[ix]), float(xdot[iy]))
        return cls(x0, xdot, turn)

    def __call__(self, t) -> np.ndarray:
        """``x*(t)``: (n,) for a scalar ``t``, (n, M) for M times."""
        return self.numeric(t)[0]

    def numeric(self, t) -> tuple[np.ndarray, np.ndarray]:
        """``x*(t)`` and ``x*'(t)`` for an array of times (numpy)."""
        t = np.asarray(t, dtype=float)
        x = self.x0.reshape((-1,) + (1,) * t.ndim) + self.xdot.reshape((-1,) + (1,) * t.ndim) * t
        xd = np.broadcast_to(self.xdot.reshape((-1,) + (1,) * t.ndim), x.shape).copy()
        if self.turn is not None:
            ix, iy, rate, vx, vy = self.turn
            a = rate * t
            x[ix] = self.x0[ix] + (np.sin(a) * vx + (np.cos(a) - 1.0) * vy) / rate
            x[iy] = self.x0[iy] + ((1.0 - np.cos(a)) * vx + np.sin(a) * vy) / rate
            xd[ix] = np.cos(a) * vx - np.sin(a) * vy
            xd[iy] = np.sin(a) * vx + np.cos(a) * vy
        return x, xd

    def symbolic(self, t):
        """``x*(t)`` and ``x*'(t)`` as CasADi column vectors for a symbolic time ``t``."""
        import casadi as ca

        x = [float(self.x0[i]) + float(self.xdot[i]) * t for i in range(self.x0.size)]
        xd = [float(v) + 0 * t for v in self.xdot]
        if self.turn is not None:
            ix, iy, rate, vx, vy = self.turn
            a = rate * t
            x[ix] = float(self.x0[ix]) + (ca.sin(a) * vx + (ca.cos(a) - 1.0) * vy) / rate
            x[iy] = float(self.x0[iy]) + ((1.0 - ca.cos(a)) * vx + ca.sin(a) * vy) / rate
            xd[ix] = ca.cos(a) * vx - ca.sin(a) * vy
            xd[iy] = ca.sin(a) * vx + ca.cos(a) * vy
        return ca.vertcat(*x), ca.vertcat(*xd)


#: what a model may state beyond VehicleModelProtocol: actuator limits (``saturation=True`` takes
#: them) and its domain (a :class:`~auv_symbolic.dynamics.domain.ModelDomain`, checked at every step)
_OPTIONAL_MEMBERS = ("input_lower", "input_upper", "domain")


def _optional_members(model) -> dict:
    """The optional members of a model, None where it has none."""
    return {name: getattr(model, name, None) for name in _OPTIONAL_MEMBERS}


def _model_limits(model):
    """``(input_lower, input_upper)`` of the model, or None when it states none."""
    extra = _optional_members(model)
    lower, upper = extra["input_lower"], extra["input_upper"]
    return None if lower is None or upper is None else (lower, upper)


class NonlinearPlant(_FrozenPlant):
    """The nonlinear delayed model ``x' = f(x, x(t - tau), u, w)`` about an operating point.

    The law acts on the deviation of its states from the trim trajectory
    ``op.reference_state(t)`` (by name; in a steady turn x_n, y_e follow the
    circle, as ``trim.reference_trajectory``); inputs outside the law stay at
    ``op.u``; the disturbance ``H w`` is added, by name, to ``op.w``; all
    states evolve by ``model.f``.

    Parameters
    ----------
    model : VehicleModel
        (or anything with ``f`` = casadi.Function(x, x_tau, u, w) -> xdot, ``tau``,
        the name tuples and ``model_id``:
        :class:`~auv_symbolic.simulate.base.VehicleModelProtocol`).
    op : OperatingPoint
        Trim trajectory ``x*(t) = op.x + op.xdot t`` with inputs ``op.u``, disturbance ``op.w``.
    saturation : None, True, (lower, upper) or {input name: (lower, upper)}
        Absolute limits (rad, rpm); True takes ``model.input_lower/upper``.
    actuator_time_constant : None, float, sequence or {input name: float}
        First-order actuator on the law's inputs (s).

    Raises
    ------
    ArgumentTypeError
        ``model`` or ``op`` misses an attribute (not a model or an operating point).
    SimulationSetupError
        ``op`` was trimmed on another model.
    ShapeError, NameSelectionError
        ``op`` has other sizes or names than the model.

    Examples
    --------
    >>> plant = NonlinearPlant(model, op)   # doctest: +SKIP
    """

    is_linear = False
    #: the frame of x_n, y_e in ``model.f``
    position_frame = "ned"

    def __init__(self, model, op, saturation=None, actuator_time_constant=None):
        require(model, VehicleModelProtocol, "NonlinearPlant model", "pass a VehicleModel from auv.build_model")
        require(op, OperatingPointProtocol, "NonlinearPlant op",
                "pass the OperatingPoint from auv.trim(model, ...)")
        states, inputs = tuple(model.state_names), tuple(model.input_names)
        disturbances = tuple(model.disturbance_names)
        if model.model_id and op.model_id and model.model_id != op.model_id:
            raise SimulationSetupError(f"operating point belongs to model {op.model_id!r}, not to {model.model_id!r}: "
                                       "trim this model (auv.trim(model, ...)) and pass that point")
        for name, vec, size in (("x", op.x, len(states)), ("u", op.u, len(inputs)), ("w", op.w, len(disturbances))):
            if np.asarray(vec).size != size:
                raise ShapeError(f"operating point {name} has {np.asarray(vec).size} entries, the model {size}")
        for attr, names, given in (("state_names", states, op.state_names), ("input_names", inputs, op.input_names)):
            opn = tuple(given or ())
            if opn and opn != names:
                raise NameSelectionError(f"operating point {attr} {opn} differ from the model's {names}")
        self._freeze(
            model=model, op=op, f=model.f, tau=delay_seconds(model.tau, "NonlinearPlant model tau"),
            state_names=states, input_names=inputs, disturbance_names=disturbances, output_names=states,
            saturation=saturation_limits(saturation, inputs, _model_limits(model)),
            time_constants=actuator_time_constants(actuator_time_constant, inputs),
            u_ref=readonly(op.u), w_ref=readonly(op.w), trim_trajectory=TrimTrajectory.of(op, states),
            actuator_limits=_model_limits(model), domain=_optional_members(model)["domain"])

    def reference(self, t) -> np.ndarray:
        """The trim trajectory x*(t): (n,) or (n, M).

        ``op.reference_state(t) = x + xdot t``, except x_n, y_e in a steady
        turn, which follow the circle (as :func:`auv_symbolic.trim.reference_trajectory`).
        """
        return self.trim_trajectory(t)

    def rhs(self, z, z_tau, u, d, t):
        """CasADi right-hand side in deviation coordinates, ``z' = f(x* + z, ...) - x*'``."""
        import casadi as ca

        x_ref, xd_ref = self.trim_trajectory.symbolic(t)
        x_ref_tau, _ = self.trim_trajectory.symbolic(t - self.tau)
        xdot = self.f(x_ref + z, x_ref_tau + z_tau, ca.DM(self.u_ref) + u, ca.DM(self.w_ref) + d)
        return xdot - xd_ref

    def outputs(self, x_dev, u_dev, t) -> np.ndarray:
        """All states are outputs: ``y = x`` (absolute, ``x* + x_dev``)."""
        return x_dev + self.reference(t)

    def inside(self, z, u, d, t):
        """CasADi 1 where ``x* + z, u* + u, w* + d`` lies inside the model's enforced domain, else 0."""
        import casadi as ca

        if self.domain is None:
            return ca.SX(1)
        x_ref, _ = self.trim_trajectory.symbolic(t)
        return self.domain.inside(x_ref + z, ca.DM(self.u_ref) + u, ca.DM(self.w_ref) + d)

    def violation(self, z, u, d, t) -> str | None:
        """The domain's message for the deviation point ``(z, u, d)`` at time ``t`` (numbers), or None."""
        if self.domain is None:
            return None
        x = np.asarray(z, dtype=float) + self.reference(float(t))
        return self.domain.violation(x, self.u_ref + np.asarray(u, dtype=float),
                                     self.w_ref + np.asarray(d, dtype=float))

    def cache_key(self) -> tuple[tuple, tuple]:
        """``(key, keep)``: the trim by content, and the model by its ``model_id`` when it is a
        :class:`~auv_symbolic.dynamics.model.VehicleModel` (the id is a fingerprint of the vehicle's
        parameters and the delay, so the same vehicle built again shares the step), otherwise by
        identity (kept alive with the cached step, so its id is never reused meanwhile)."""
        from ..dynamics.model import VehicleModel

        ref = self.trim_trajectory
        trim = tuple(np.asarray(v, dtype=float).tobytes() for v in (ref.x0, ref.xdot, self.u_ref, self.w_ref))
        if isinstance(self.model, VehicleModel) and self.model.model_id:
            return ("vehicle", self.model.model_id, trim, ref.turn, self.tau), ()
        return ("nonlinear", id(self.model), id(self.f), trim, ref.turn, self.tau), (self.model, self.f)

    def __repr__(self) -> str:
        return (f"NonlinearPlant(model={self.model.model_id!r}, states={self.n_states}, inputs={self.n_inputs}, "
                f"tau={self.tau:g} s)")
