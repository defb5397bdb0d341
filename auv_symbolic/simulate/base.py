"""The simulator's contract: what a plant, a law and an exosystem provide.

These ``typing.Protocol`` classes are the one statement of what the
simulator reads (as ``scipy.integrate._ivp.base`` states the solver
contract). Any object with the attributes works: a
:class:`~auv_symbolic.gains.SuppressionLaw`, an
:class:`~auv_symbolic.disturbance.Exosystem`, or a ``types.SimpleNamespace``
in a test. An object without one of them is refused by :func:`require` with
an :class:`~auv_symbolic.errors.ArgumentTypeError` that names the attribute
and the fix, before anything is built.

Units: times in s, rates in 1/s; inputs are actuator positions (rad) and
shaft speed (rpm); every matrix is in deviation coordinates about the
operating point, its axes named by ``state_names``, ``input_names``,
``disturbance_names``.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, Sequence

import numpy as np

from ..errors import ArgumentTypeError, SimulationError

__all__ = ["SimulationSetupError", "ActuatorLimitWarning", "ExosystemProtocol", "LawProtocol", "PlantProtocol",
           "LinearModelProtocol",
           "VehicleModelProtocol", "OperatingPointProtocol", "protocol_members", "missing_members", "require"]


class SimulationSetupError(SimulationError, ValueError):
    """A simulation set up wrongly (t_end, step, delay grid, a run past a work bound): nothing was run."""


class ActuatorLimitWarning(UserWarning):
    """A plant without saturation was commanded beyond its model's actuator limits (once per run)."""


class LawDelayMismatchWarning(UserWarning):
    """A law designed for one delay runs on a plant with another: right for a robustness study
    (:func:`auv_symbolic.analysis.delay_interval` gives the plant delays it tolerates), a mistake otherwise."""


class ExosystemProtocol(Protocol):
    """An exosystem ``w' = G w`` driving the plant's disturbance channels with ``d = H w``.

    Attributes
    ----------
    G : (m, m) ndarray
        Exosystem matrix (1/s).
    H : (q, m) ndarray or None
        Map onto the ``q`` channels ``disturbance_names``; None is the identity.
    disturbance_names : sequence of str or None
        The plant channels the rows of ``H`` drive, by name; None: the law's
        ``disturbance_names``, else every channel of the plant in order.
    w0 : (m,) ndarray or None
        Initial state used when :func:`~auv_symbolic.simulate.simulate` gets no ``w0``.
    """

    G: np.ndarray
    H: np.ndarray | None
    disturbance_names: Sequence[str] | None
    w0: np.ndarray | None


class LawProtocol(Protocol):
    """A law ``u = -K x~ - K_w w`` on the transformed state ``x~`` (paper eq. 19).

    ``x~(t) = x(t) + int_{t-tau}^t expm(A (t - tau - h)) A1 x(h) dh``.

    Attributes
    ----------
    K : (p, n) ndarray
        State feedback (input units per state unit).
    K_w : (p, m) ndarray or None
        Feedforward on the exosystem state; None: no feedforward.
    A, A1 : (n, n) ndarray
        Delay-free matrix and delayed-state matrix of the design model (1/s).
    tau : float
        Delay of the design model (s).
    state_names, input_names : sequence of str or None
        The law's states and inputs, matched by name in the plant's; None:
        the plant's own, in order (the sizes must then agree).
    disturbance_names : sequence of str or None
        Channels of the design model's ``D`` (used when the exosystem names none).
    exosystem : ExosystemProtocol or None
        Taken when :func:`~auv_symbolic.simulate.simulate` gets no exosystem.
    position_frame : str
        ``'ned'`` or ``'path'``: the frame of the x_n, y_e deviations of the design model.
    """

    K: np.ndarray
    K_w: np.ndarray | None
    A: np.ndarray
    A1: np.ndarray
    tau: float
    state_names: Sequence[str] | None
    input_names: Sequence[str] | None
    disturbance_names: Sequence[str] | None
    exosystem: ExosystemProtocol | None
    position_frame: str


class PlantProtocol(Protocol):
    """What the step builder and the driver need from a plant.

    The integrated coordinates are deviations ``z = x - x*(t)`` from the
    plant's reference trajectory ``x*`` (zero for a linear plant).

    Attributes
    ----------
    state_names, input_names, disturbance_names, output_names : tuple of str
    n_states, n_inputs, n_disturbances : int
    tau : float
        State delay (s), >= 0.
    u_ref : (p,) ndarray
        Inputs at the reference (absolute; zeros for a linear plant).
    saturation : (lower, upper) of (p,) ndarrays, or None
        Absolute input limits (+-inf where unlimited).
    time_constants : (p,) ndarray or None
        First-order actuator time constants (s), NaN where an input has none.
    is_linear : bool
        True when the closed-loop step is linear in the state (applied as one matrix).
    position_frame : str or None
        Frame in which the plant measures x_n, y_e (a law designed in another
        frame is refused); None: not checked (the plant is a linear model itself).
    trim_trajectory : callable or None
        ``t -> x*(t)`` as a picklable object the :class:`Trajectory` keeps for
        its absolute dense output; None when the reference is zero.
    """

    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    disturbance_names: tuple[str, ...]
    output_names: tuple[str, ...]
    n_states: int
    n_inputs: int
    n_disturbances: int
    tau: float
    u_ref: np.ndarray
    saturation: tuple[np.ndarray, np.ndarray] | None
    time_constants: np.ndarray | None
    is_linear: bool
    position_frame: str | None
    trim_trajectory: Callable[[Any], np.ndarray] | None

    def reference(self, t) -> np.ndarray:
        """The reference ``x*(t)``: (n,) for a scalar ``t``, (n, M) for M times."""

    def rhs(self, z, z_tau, u, d, t):
        """CasADi right-hand side in deviation coordinates, ``z' = f(x* + z, ...) - x*'``."""

    def outputs(self, x_dev, u_dev, t) -> np.ndarray:
        """Outputs (q, N) from deviation states (n, N) and inputs (p, N) at the times t (N,)."""

    def inside(self, z, u, d, t):
        """CasADi expression: 1 where the deviation point lies inside the plant's domain, else 0
        (the constant 1 for a plant whose equations hold everywhere)."""

    def violation(self, z, u, d, t) -> str | None:
        """For numbers: the message naming the bound the point ``(z, u, d)`` at ``t`` leaves, or None."""


class LinearModelProtocol(Protocol):
    """What :class:`~auv_symbolic.simulate.LinearPlant` reads of a linear delay model.

    ``x' = A0 x + A1 x(t - tau) + B u + D d``, ``y = C x`` (a ``LinearDelayModel``).
    None stands for a zero ``A1`` or ``D``, an identity ``C`` and the default
    names ``x1..``, ``u1..``, ``w1..``, ``y1..``.
    """

    A0: np.ndarray
    A1: np.ndarray | None
    B: np.ndarray
    D: np.ndarray | None
    C: np.ndarray | None
    tau: float
    state_names: Sequence[str] | None
    input_names: Sequence[str] | None
    disturbance_names: Sequence[str] | None
    output_names: Sequence[str] | None


class VehicleModelProtocol(Protocol):
    """What :class:`~auv_symbolic.simulate.NonlinearPlant` reads of a model (a ``VehicleModel``).

    ``f`` is a ``casadi.Function(x, x_tau, u, w) -> xdot``. A model may also
    give ``input_lower`` and ``input_upper`` (absolute actuator limits), which
    ``saturation=True`` takes.
    """

    f: Any
    tau: float
    state_names: Sequence[str]
    input_names: Sequence[str]
    disturbance_names: Sequence[str]
    model_id: str


class OperatingPointProtocol(Protocol):
    """What :class:`~auv_symbolic.simulate.NonlinearPlant` reads of an ``OperatingPoint``.

    The trim trajectory is ``x*(t) = x + xdot t`` (a circle for x_n, y_e when
    ``psi`` is among ``growing_states``), with inputs ``u`` and disturbance ``w``.
    """

    x: np.ndarray
    u: np.ndarray
    w: np.ndarray
    xdot: np.ndarray
    model_id: str
    state_names: Sequence[str]
    input_names: Sequence[str]
    growing_states: Sequence[str]


def protocol_members(protocol: type) -> tuple[str, ...]:
    """The attribute and method names a protocol declares, in declaration order.

    Examples
    --------
    >>> protocol_members(ExosystemProtocol)
    ('G', 'H', 'disturbance_names', 'w0')
    """
    names: dict[str, None] = {}
    for cls in reversed(protocol.__mro__):
        if cls in (Protocol, object) or not cls.__dict__.get("_is_protocol", False):
            continue
        for name in (*cls.__dict__.get("__annotations__", {}), *cls.__dict__):
            if not name.startswith("_"):
                names[name] = None
    return tuple(names)


def missing_members(obj, protocol: type) -> list[str]:
    """The members of ``protocol`` that ``obj`` lacks (an empty list: ``obj`` satisfies it)."""
    return [name for name in protocol_members(protocol) if not hasattr(obj, name)]


def require(obj, protocol: type, argument: str, fix: str):
    """``obj`` itself, once it has every member of ``protocol``.

    Parameters
    ----------
    obj : object
        The argument to check (duck typing: any class).
    protocol : type
        One of the protocols of this module.
    argument : str
        The argument's name, for the message (``"law"``, ``"exosystem"``).
    fix : str
        What the user should pass instead.

    Raises
    ------
    ArgumentTypeError
        Naming every missing attribute, the protocol and ``fix``.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> try:
    ...     require(SimpleNamespace(G=[[0.0]]), ExosystemProtocol, "exosystem", "pass an auv.Exosystem")
    ... except TypeError as exc:
    ...     print(str(exc).split(":")[0])
    exosystem (SimpleNamespace) has no attribute 'H', 'disturbance_names', 'w0'
    """
    missing = missing_members(obj, protocol)
    if missing:
        names = ", ".join(repr(name) for name in missing)
        raise ArgumentTypeError(
            f"{argument} ({type(obj).__name__}) has no attribute {names}: the simulator reads "
            f"{', '.join(protocol_members(protocol))} ({protocol.__name__} in auv_symbolic.simulate.base). "
            f"Fix: {fix}")
    return obj
