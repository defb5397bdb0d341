"""Commanded inputs and reference manoeuvres: signals of time added to the law's command.

``simulate(plant, law, ..., commands={"delta_s": Step(1.0, np.radians(5))})``
adds, at every stage time of the collocation grid, the signal's value to the
command of the plant input it names (rad for a fin, rpm for the shaft), before
saturation and before the actuator's first-order dynamics:

    u(t) = u* + sat(-K x_tilde(t) - K_w w(t) + c(t))

An input the law does not drive (or any input, open loop) gets ``u* + sat(c(t))``.

``reference={"z_d": Ramp(0.0, 10.0, 5.0)}`` moves the operating point the law
regulates around: the law acts on ``x - x_ref(t)``, ``x_ref(t)`` the trim with
the named states offset by the signals (a depth change in ``z_d``, m, NED: down is
positive; a heading change in ``psi``, rad). Only states the closed loop's
dynamics do not depend on can be moved this way (the position and heading: the
law's design matrices ``A`` and ``A1`` have zero columns there), so ``x_ref`` is
an operating point of both the linear and the nonlinear plant and the law's
memory of it vanishes; then ``-K (x_tilde - r) = -K x_tilde + K r`` and a
reference is a command ``K[:, z_d] r(t)`` on the law's inputs. The trajectory
stays in the plant's coordinates: ``x_dev`` is measured from the trim, so a 5 m
depth change ends with ``x_dev[z_d] = 5``.

Signals are sampled at the stage times and enter the compiled step as numbers
(one step per closed-loop structure and set of commanded inputs, reused for any
signal values). Four kinds:

* :class:`Step` ``(t0, size)``: 0 up to ``t0``, ``size`` after;
* :class:`Ramp` ``(t0, t1, size)``: 0 up to ``t0``, linear to ``size`` at ``t1``, held;
* :class:`Sampled` ``(t, values)``: linear interpolation of samples that cover the run;
* any callable ``c(t)`` mapping an (M,) array of times (s) to M values.

A step switches on just after ``t0`` (the value at ``t0`` itself is 0): a ``t0``
on the collocation grid then falls between two steps, and no step straddles the
jump, so the order of the method is kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from .._arrays import finite_number, readonly
from .._names import indices_of
from ..errors import ArgumentTypeError, ArgumentValueError, NameSelectionError, ShapeError
from .base import SimulationSetupError

__all__ = ["Step", "Ramp", "Sampled", "CommandWiring", "wire_commands", "REFERENCE_STATES"]

#: states a reference may move: the dynamics depend on none of them (positions, heading)
REFERENCE_STATES = ("x_n", "y_e", "z_d", "psi")

#: times within this (relative) distance of a switching time count as that time
_SWITCH_TOL = 1e-9


def _switch_time(t0: float) -> float:
    return t0 + _SWITCH_TOL * max(1.0, abs(t0))


@dataclass(frozen=True)
class Step:
    """A step of ``size`` (input units: rad, rpm; m or rad for a reference) just after ``t0`` (s).

    Examples
    --------
    >>> Step(1.0, 0.5)(np.array([0.0, 1.0, 1.5])).tolist()
    [0.0, 0.0, 0.5]
    """

    t0: float
    size: float

    def __post_init__(self):
        object.__setattr__(self, "t0", finite_number(self.t0, "Step t0 (s)"))
        object.__setattr__(self, "size", finite_number(self.size, "Step size"))

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.where(t > _switch_time(self.t0), self.size, 0.0)


@dataclass(frozen=True)
class Ramp:
    """0 up to ``t0``, linear to ``size`` at ``t1`` (s, ``t1 > t0``), then held.

    Examples
    --------
    >>> Ramp(1.0, 3.0, 4.0)(np.array([0.0, 2.0, 5.0])).tolist()
    [0.0, 2.0, 4.0]
    """

    t0: float
    t1: float
    size: float

    def __post_init__(self):
        for name in ("t0", "t1", "size"):
            object.__setattr__(self, name, finite_number(getattr(self, name), f"Ramp {name}"))
        if not self.t1 > self.t0:
            raise ArgumentValueError(f"Ramp needs t1 > t0, got t0 = {self.t0:g} s, t1 = {self.t1:g} s. "
                                     "Fix: a later t1, or Step(t0, size) for a jump")

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return self.size * np.clip((t - self.t0) / (self.t1 - self.t0), 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class Sampled:
    """Samples ``values`` at increasing times ``t`` (s), linearly interpolated.

    The samples must cover the run, ``[0, t_end]`` (checked when the run is set up);
    past the last sample (within the last collocation step) the last value is held.

    Examples
    --------
    >>> Sampled([0.0, 2.0], [0.0, 1.0])(np.array([1.0])).tolist()
    [0.5]
    """

    t: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float) if _numeric(self.t) else None
        v = np.asarray(self.values, dtype=float) if _numeric(self.values) else None
        if t is None or v is None:
            raise ArgumentTypeError("Sampled(t, values) needs two arrays of numbers")
        if t.ndim != 1 or v.shape != t.shape or t.size < 2:
            raise ShapeError(f"Sampled needs 1-D t and values of one length >= 2, got shapes {t.shape}, {v.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ArgumentValueError("Sampled t and values must be finite (a NaN or inf sample); "
                                     "Fix: drop or fill the missing samples")
        if np.any(np.diff(t) <= 0.0):
            raise ArgumentValueError("Sampled t must be strictly increasing")
        object.__setattr__(self, "t", readonly(t))
        object.__setattr__(self, "values", readonly(v))

    def __call__(self, t) -> np.ndarray:
        return np.interp(np.asarray(t, dtype=float), self.t, self.values)

    def __repr__(self) -> str:
        return f"Sampled({self.t.size} samples on [{self.t[0]:g}, {self.t[-1]:g}] s)"


def _numeric(value) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _signal(value, what: str) -> Callable:
    if isinstance(value, (bool, np.bool_)) or not callable(value):
        raise ArgumentTypeError(f"{what} must be a Step, Ramp, Sampled or a callable t -> value, got "
                                f"{type(value).__name__} {value!r}. Fix: e.g. Step(1.0, np.radians(5))")
    return value


@dataclass(frozen=True, eq=False)
class CommandWiring:
    """Commands as the simulator sees them: plant inputs and the signals summed on each.

    Attributes
    ----------
    input_idx : tuple of int
        Plant rows of the commanded inputs (the order of the step's command values).
    terms : tuple of tuple of (float, callable, str)
        Per commanded input: ``(coefficient, signal, label)``, the command being
        ``sum coefficient * signal(t)`` (a reference enters with the law's gain).
    """

    input_idx: tuple
    terms: tuple

    @property
    def size(self) -> int:
        return len(self.input_idx)

    def values(self, times) -> np.ndarray:
        """Commands at ``times`` (s): (p_c, M) array (validated: finite, one value per time).

        Raises
        ------
        ShapeError
            A callable returning another shape than its times.
        ArgumentValueError
            A non-finite value (the message names the signal and the first such time).
        """
        times = np.asarray(times, dtype=float).reshape(-1)
        out = np.zeros((self.size, times.size))
        for r, terms in enumerate(self.terms):
            for coef, signal, label in terms:
                try:
                    raw = signal(times)
                except Exception as exc:  # a user's callable: say which one failed, and how to call it
                    raise ArgumentValueError(
                        f"{label}: calling it with an array of {times.size} times (s) raised "
                        f"{type(exc).__name__}: {exc}. Fix: make it vectorised, e.g. "
                        "lambda t: np.where(t > 1.0, 0.1, 0.0)") from exc
                value = np.asarray(raw, dtype=float) if _numeric(raw) else None
                if value is None or value.shape != times.shape:
                    got = "non-numbers" if value is None else f"shape {value.shape}"
                    raise ShapeError(f"{label}: for an array of {times.size} times it returned {got}, expected "
                                     f"shape {times.shape} (one value per time). Fix: make it vectorised, e.g. "
                                     "lambda t: 0.1 * np.sin(t) instead of math.sin(t)")
                if not np.all(np.isfinite(value)):
                    k = int(np.argmin(np.isfinite(value)))
                    raise ArgumentValueError(f"{label} is {value[k]} at t = {times[k]:g} s: commands must be "
                                             "finite. Fix: a signal defined over the whole run [0, t_end]")
                out[r] += coef * value
        return out

    def check_span(self, t_end: float) -> None:
        """Every :class:`Sampled` signal covers ``[0, t_end]``."""
        for terms in self.terms:
            for _, signal, label in terms:
                if isinstance(signal, Sampled):
                    lo, hi = float(signal.t[0]), float(signal.t[-1])
                    tol = 1e-9 * max(1.0, t_end)
                    if lo > tol or hi < t_end - tol:
                        raise SimulationSetupError(
                            f"{label}: the samples cover t = [{lo:g}, {hi:g}] s, the run needs [0, {t_end:g}] s. "
                            f"Fix: samples from t = 0 to t_end = {t_end:g} s, or a shorter t_end")


def _mapping(value, what: str) -> Mapping:
    if not isinstance(value, Mapping):
        example = "{'delta_s': Step(1.0, 0.05)}" if what == "commands" else "{'z_d': Ramp(0.0, 10.0, 5.0)}"
        raise ArgumentTypeError(f"{what} must be a mapping {{name: signal}}, got {type(value).__name__} "
                                f"{value!r}. Fix: {what}={example}")
    return value


def wire_commands(plant, lw, commands: Mapping[str, Any] | None,
                  reference: Mapping[str, Any] | None) -> CommandWiring | None:
    """The commands and the reference of a run, mapped onto the plant's inputs (None: neither).

    Parameters
    ----------
    plant : PlantProtocol
    lw : LawWiring or None
        The law in the plant's coordinates (needed for a reference).
    commands : {input name: signal}, optional
    reference : {state name: signal}, optional
        Offsets of the regulated operating point from the trim (m, rad); the law's design
        matrices ``A``, ``A1`` must have zero columns for the states moved.

    Raises
    ------
    NameSelectionError
        An input the plant does not have (with the closest name), a reference state the
        law does not regulate.
    ArgumentTypeError
        Not a mapping, or a signal that is not callable.
    SimulationSetupError
        A reference without a law, on a state the dynamics depend on, or a command on an
        input with actuator dynamics that the law does not drive.
    """
    terms: dict[int, list] = {}
    if commands:
        commands = _mapping(commands, "commands")
        try:
            idx = indices_of(list(commands), plant.input_names, "input")
        except NameSelectionError as exc:
            raise NameSelectionError(f"commands are named by the plant's inputs: {exc.args[0]}") from None
        for i, (name, signal) in zip(idx, commands.items()):
            terms.setdefault(i, []).append((1.0, _signal(signal, f"command {name!r}"), f"command {name!r}"))
    if reference:
        reference = _mapping(reference, "reference")
        if lw is None:
            raise SimulationSetupError("a reference moves the operating point the law regulates around, and there "
                                       "is no law. Fix: pass a law, or command the inputs with commands={...}")
        for name, signal in reference.items():
            if name not in REFERENCE_STATES:
                raise SimulationSetupError(
                    f"reference {name!r}: only the position and heading ({', '.join(REFERENCE_STATES)}) can be moved "
                    "by a reference (the dynamics depend on the others, so the trim would change). Fix: trim at the "
                    "new condition (a new speed, a dive) and design there")
            try:
                col = indices_of([name], lw.state_names, "state")[0]
            except NameSelectionError as exc:
                raise NameSelectionError(f"reference {name!r} is not a state of the law, which regulates "
                                         f"{', '.join(lw.state_names)}: {exc.args[0]}") from None
            for M, label in ((lw.A, "A"), (lw.A1, "A1")):
                M = np.asarray(M, dtype=float)
                if np.any(np.abs(M[:, col]) > 1e-12 * max(1.0, float(np.max(np.abs(M))))):
                    raise SimulationSetupError(
                        f"reference {name!r}: the law's design matrix {label} depends on {name} (column "
                        f"{np.array2string(M[:, col], precision=3)}), so a moved {name} is no operating point of "
                        "its model. Fix: leave it out of the reference, or design on a subsystem without it")
            label = f"reference {name!r}"
            sig = _signal(signal, label)
            for j, i in enumerate(lw.input_idx):
                gain = float(lw.K[j, col])
                if gain != 0.0:
                    terms.setdefault(int(i), []).append((gain, sig, label))
    if not terms:
        return None
    tc = plant.time_constants
    law_inputs = set() if lw is None else {int(i) for i in lw.input_idx}
    for i in terms:
        if i not in law_inputs and tc is not None and not np.isnan(tc[i]):
            raise SimulationSetupError(
                f"command {plant.input_names[i]!r}: the plant gives this input actuator dynamics, which run only for "
                "inputs the law drives. Fix: drop actuator_time_constant for it, or design the law on it")
    order = tuple(sorted(terms))
    return CommandWiring(input_idx=order, terms=tuple(tuple(terms[i]) for i in order))
