"""The operating point (trim trajectory) a linearisation is taken about, and
the trim conditions that define one.

``OperatingPoint`` is what :func:`auv_symbolic.trim` returns and what
:func:`auv_symbolic.linearise` takes; a ``LinearDelayModel`` holds it by
reference. The conditions (``StraightLevel``, ``SteadyTurn``, ``Dive``) are
small frozen dataclasses: their parameters are validated here, the equations
they pose are built by :mod:`auv_symbolic.trim` (which re-exports them).

Nothing here imports CasADi, so a linear model file (which stores its
operating point as ``OperatingPoint.to_dict()``) loads back without it:
:meth:`OperatingPoint.from_dict` rebuilds the point and its condition, the
latter by type name from :data:`CONDITIONS`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ._arrays import FrozenArrays, as_vector, finite_number
from .errors import ArgumentTypeError, ArgumentValueError, TrimError

__all__ = ["OperatingPoint", "TrimCondition", "StraightLevel", "SteadyTurn", "Dive", "CONDITIONS",
           "condition_from_dict"]


# --------------------------------------------------------------------------
# trim conditions
# --------------------------------------------------------------------------
def _finite(value, what: str, cond_repr: str) -> float:
    return finite_number(value, f"{cond_repr}: {what}", TrimError)


class TrimCondition:
    """Base class of the trim conditions (frozen dataclasses)."""

    kind: str = ""
    growing: tuple[str, ...] = ()
    #: condition parameter the limit search moves when the request is out of reach
    limit_parameter: str = "speed"
    #: order of :meth:`parameters`, the parameter vector of the trim equations
    parameter_names: tuple[str, ...] = ("speed", "yaw_rate", "pitch", "depth", "heading")

    def _validate(self) -> None:
        r = repr(self)
        for f in dataclasses.fields(self):  # store the floats: "1.5" passes as 1.5, not as a string
            object.__setattr__(self, f.name, _finite(getattr(self, f.name), f.name, r))
        speed = _finite(self.speed, "speed (m/s)", r)
        if speed <= 0.0:
            raise TrimError(f"{r}: speed must be > 0 m/s (got {speed:g}); the trim solver "
                            "needs forward motion for the fins and the propeller model.")
        _finite(self.depth, "depth (m)", r)
        heading = _finite(self.heading, "heading (rad)", r)
        if abs(heading) > 2 * math.pi:
            raise TrimError(f"{r}: heading must be in radians within [-2 pi, 2 pi], got {heading:g}")

    def parameters(self) -> np.ndarray:
        """``[speed, yaw_rate, pitch, depth, heading]`` (:attr:`parameter_names`)."""
        return np.array([float(getattr(self, n, 0.0)) for n in self.parameter_names])

    def fixed_states(self) -> dict[str, int]:
        """State name -> index into the parameter vector fixing it at t = 0."""
        return {"z_d": 3, "psi": 4}

    def rate_targets(self) -> dict[str, int]:
        """Non-growing states whose rate target is a parameter (index), not zero."""
        return {}

    def to_dict(self) -> dict[str, Any]:
        """``{"type": class name, field: value, ...}``, the layout :func:`condition_from_dict` reads."""
        return {"type": type(self).__name__, **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}}


@dataclass(frozen=True)
class StraightLevel(TrimCondition):
    """Straight and level flight at constant speed and depth.

    Parameters
    ----------
    speed : float
        Speed through the water (m/s), > 0.
    depth : float
        Depth z_d (m, positive down).
    heading : float
        Heading psi (rad); matters only with a current.

    Examples
    --------
    >>> op = auv.trim(model, auv.StraightLevel(speed=1.5))   # doctest: +SKIP
    """

    speed: float
    depth: float = 0.0
    heading: float = 0.0

    kind = "straight_level"
    growing = ("x_n", "y_e")
    limit_parameter = "speed"

    def __post_init__(self) -> None:
        self._validate()


@dataclass(frozen=True)
class SteadyTurn(TrimCondition):
    """Steady horizontal turn at constant speed, depth and yaw rate.

    Roll angle, sideslip, all body rates and the inputs are solved for; the
    heading grows at ``yaw_rate`` (psi_dot, rad/s, positive turning to
    starboard) and the path is a horizontal circle.

    Parameters
    ----------
    speed : float
        Speed through the water (m/s), > 0.
    yaw_rate : float
        Heading rate psi_dot (rad/s), nonzero.
    depth : float
        Depth z_d (m).
    heading : float
        Heading psi at t = 0 (rad).

    Examples
    --------
    >>> SteadyTurn(speed=1.5, yaw_rate=0.05).growing
    ('x_n', 'y_e', 'psi')
    """

    speed: float
    yaw_rate: float
    depth: float = 0.0
    heading: float = 0.0

    kind = "steady_turn"
    growing = ("x_n", "y_e", "psi")
    limit_parameter = "yaw_rate"

    def __post_init__(self) -> None:
        self._validate()
        rate = _finite(self.yaw_rate, "yaw_rate (rad/s)", repr(self))
        if rate == 0.0:
            raise TrimError(f"{self!r}: yaw_rate is zero; use StraightLevel for straight flight.")

    def rate_targets(self) -> dict[str, int]:
        return {"psi": 1}


@dataclass(frozen=True)
class Dive(TrimCondition):
    """Steady straight dive (or climb) at constant speed and body pitch.

    Parameters
    ----------
    speed : float
        Speed through the water (m/s), > 0.
    pitch : float
        Pitch angle theta (rad, positive nose up; a dive has pitch < 0),
        |pitch| < 80 deg.
    depth : float
        Depth z_d at t = 0 (m).
    heading : float
        Heading psi (rad).

    Examples
    --------
    >>> Dive(speed=1.5, pitch=-0.2).growing
    ('x_n', 'y_e', 'z_d')
    """

    speed: float
    pitch: float
    depth: float = 0.0
    heading: float = 0.0

    kind = "dive"
    growing = ("x_n", "y_e", "z_d")
    limit_parameter = "pitch"

    def __post_init__(self) -> None:
        self._validate()
        pitch = _finite(self.pitch, "pitch (rad)", repr(self))
        if abs(pitch) >= math.radians(80.0):
            raise TrimError(f"{self!r}: |pitch| must be < 80 deg (1.396 rad) away from the Euler "
                            f"singularity, got {pitch:g} rad")

    def fixed_states(self) -> dict[str, int]:
        return {"z_d": 3, "psi": 4, "theta": 2}


#: the conditions :func:`condition_from_dict` rebuilds, by the type name ``to_dict`` writes
CONDITIONS: Mapping[str, type[TrimCondition]] = {cls.__name__: cls for cls in (StraightLevel, SteadyTurn, Dive)}


def condition_from_dict(data: Any) -> Any:
    """A trim condition from ``TrimCondition.to_dict()`` (``{"type": "SteadyTurn", "speed": ...}``).

    A ``type`` not in :data:`CONDITIONS` (a condition class of the user's own)
    and anything that is no such mapping are returned as they are: a file
    written with such a condition still loads, its condition as plain data.

    Examples
    --------
    >>> condition_from_dict({"type": "StraightLevel", "speed": 1.5, "depth": 0.0, "heading": 0.0})
    StraightLevel(speed=1.5, depth=0.0, heading=0.0)
    """
    if not isinstance(data, Mapping) or data.get("type") not in CONDITIONS:
        return data
    fields = {k: v for k, v in data.items() if k != "type"}
    return CONDITIONS[data["type"]](**fields)


# --------------------------------------------------------------------------
# the operating point
# --------------------------------------------------------------------------
def _named(names: tuple[str, ...], values: np.ndarray):
    return dict(zip(names, values.tolist())) if names else values.tolist()


def _unnamed(value: Any, what: str) -> tuple[tuple[str, ...], Any]:
    """Names and values of a ``to_dict`` vector: ``{name: value}`` or a plain list."""
    if isinstance(value, Mapping):
        return tuple(str(k) for k in value), [float(v) for v in value.values()]
    if isinstance(value, (list, tuple, np.ndarray)):
        return (), value
    raise ArgumentTypeError(f"operating point {what} must be a mapping of name to value or a list, got "
                            f"{type(value).__name__}")


@dataclass(frozen=True, eq=False)
class OperatingPoint(FrozenArrays):
    """A trim trajectory ``x*(t) = x + xdot * t`` with constant ``u`` and ``w``.

    At trim every velocity and attitude is constant; only the states that grow
    along the path (``x_n``, ``y_e``, ``z_d`` in a dive, ``psi`` in a turn) have
    a nonzero ``xdot``. Deviation coordinates are ``x(t) - x*(t)``.

    Attributes
    ----------
    x : (12,) ndarray
        State at t = 0 (SI units, radians), in the model's state order.
    u : ndarray
        Trim inputs (rad, rpm).
    w : ndarray
        Disturbance held constant (N, N m, m/s).
    xdot : (12,) ndarray
        Model right-hand side at the point; zero except for the growing states.
    condition : object
        The trim condition that produced it.
    residual : float
        Largest absolute residual of the trim equations.
    status : str
        Solver status.
    model_id : str
        Identifier of the model it belongs to (checked by ``linearise``).
    state_names, input_names, disturbance_names : tuple of str
    growing_states : tuple of str
        States excluded from the trim equations because they grow along the path.
    info : mapping
        Solver statistics and anything else worth keeping.

    Examples
    --------
    >>> op = OperatingPoint(x=[0.0, 1.5], u=[0.0], w=[], xdot=[1.5, 0.0], state_names=("x_n", "u"))
    >>> op.reference_state(2.0).tolist()
    [3.0, 1.5]
    """

    x: np.ndarray
    u: np.ndarray
    w: np.ndarray
    xdot: np.ndarray
    condition: Any = None
    residual: float = float("nan")
    status: str = ""
    model_id: str = ""
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    disturbance_names: tuple[str, ...] = ()
    growing_states: tuple[str, ...] = ()
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", as_vector(self.x, "operating point x"))
        object.__setattr__(self, "u", as_vector(self.u, "operating point u"))
        object.__setattr__(self, "w", as_vector(self.w, "operating point w"))
        object.__setattr__(self, "xdot", as_vector(self.xdot, "operating point xdot", self.x.size))
        for name in ("state_names", "input_names", "disturbance_names", "growing_states"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "info", dict(self.info))

    def reference_state(self, t) -> np.ndarray:
        """The trim trajectory ``x*(t)``: (12,) for a scalar t, (12, len(t)) for an array.

        ``x + xdot t`` for every state, except ``x_n`` and ``y_e`` in a turn
        (``psi`` growing), which follow the circle: the horizontal velocity
        rotates with the heading, ``p(t) = p0 + (1/psi_dot)
        [[sin a, cos a - 1], [1 - cos a, sin a]] v_h0`` with ``a = psi_dot t``.
        """
        t = np.asarray(t, dtype=float)
        out = self.x + self.xdot * t if t.ndim == 0 else self.x[:, None] + self.xdot[:, None] * t[None, :]
        names = self.state_names
        if not names or "psi" not in names or self.xdot[names.index("psi")] == 0.0:
            return out
        ix, iy, ipsi = names.index("x_n"), names.index("y_e"), names.index("psi")
        rate, vx, vy = self.xdot[ipsi], self.xdot[ix], self.xdot[iy]
        a = rate * t
        out[ix] = self.x[ix] + (np.sin(a) * vx + (np.cos(a) - 1.0) * vy) / rate
        out[iy] = self.x[iy] + ((1.0 - np.cos(a)) * vx + np.sin(a) * vy) / rate
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary for JSON output (``info`` aside: solver statistics stay with the object).

        The vectors are ``{name: value}`` mappings (lists when the point has no
        names), the condition ``{"type": ..., field: value}``;
        :meth:`from_dict` reads it back.
        """
        cond = self.condition
        if isinstance(cond, TrimCondition):
            cond = cond.to_dict()
        elif dataclasses.is_dataclass(cond) and not isinstance(cond, type):
            cond = {"type": type(cond).__name__, **dataclasses.asdict(cond)}
        return {
            "x": _named(self.state_names, self.x), "u": _named(self.input_names, self.u),
            "w": _named(self.disturbance_names, self.w), "xdot": _named(self.state_names, self.xdot),
            "condition": cond, "residual": self.residual, "status": self.status,
            "model_id": self.model_id, "growing_states": list(self.growing_states),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "OperatingPoint":
        """Inverse of :meth:`to_dict`: names from the keys of ``x``, ``u``, ``w``; the condition rebuilt
        by :func:`condition_from_dict`; ``info`` empty (``to_dict`` does not write it).

        Raises
        ------
        ArgumentTypeError
            ``data`` is no mapping, or a vector is neither a mapping nor a list.
        ArgumentValueError
            A missing ``x``, ``u`` or ``w``; non-finite entries (``ShapeError`` for sizes).

        Examples
        --------
        >>> op = OperatingPoint(x=[0.0, 1.5], u=[0.0], w=[], xdot=[1.5, 0.0], state_names=("x_n", "u"))
        >>> OperatingPoint.from_dict(op.to_dict()).x.tolist()
        [0.0, 1.5]
        """
        if not isinstance(data, Mapping):
            raise ArgumentTypeError(f"an operating point must be read from a mapping (OperatingPoint.to_dict()), "
                                    f"got {type(data).__name__}")
        missing = [k for k in ("x", "u", "w") if k not in data]
        if missing:
            raise ArgumentValueError(f"the operating point lacks {', '.join(missing)}; expected the layout of "
                                     "OperatingPoint.to_dict()")
        states, x = _unnamed(data["x"], "x")
        inputs, u = _unnamed(data["u"], "u")
        disturbances, w = _unnamed(data["w"], "w")
        xdot = _unnamed(data["xdot"], "xdot")[1] if "xdot" in data else np.zeros(len(x))
        residual = data.get("residual", float("nan"))
        return cls(x=x, u=u, w=w, xdot=xdot, condition=condition_from_dict(data.get("condition")),
                   residual=float("nan") if residual is None else float(residual),
                   status=str(data.get("status", "")), model_id=str(data.get("model_id", "")),
                   state_names=states, input_names=inputs, disturbance_names=disturbances,
                   growing_states=tuple(data.get("growing_states", ())))
