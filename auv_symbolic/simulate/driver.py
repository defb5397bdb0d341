"""The driver: :func:`simulate` and :class:`Simulator` (a closed loop, its steps from the cache).

A call wires the law and the exosystem into the plant by name
(:mod:`.closed_loop`), chooses the step and the Newton variant, takes the
collocation step for that structure from the cache (:mod:`.cache`; built and
compiled once), evaluates the history on the first window (:mod:`.history`),
runs, checks every step (non-finite values, Newton residual, the plant's
domain), estimates the error and assembles the :class:`~.trajectory.Trajectory`.

How the step is chosen (``h`` not given)
----------------------------------------
The candidates are ``h_1 = tau / N``, the largest step not above ``max_step``
that divides the delays (:func:`collocation_step`), then ``h_1 / 2``,
``h_1 / 4``, ... The loop is run at ``2 h_1`` when that divides the delays too,
then at each candidate in turn; two runs at ``2 h`` and ``h`` give the error
estimate of the finer one,

    e(h) ~ max_k |x_h(t_k) - x_2h(t_k)| / (2^p - 1),   p = :data:`ESTIMATE_ORDER` = 2,

(Richardson; p = 2 is the order every Lipschitz, piecewise smooth right-hand
side keeps -- saturation, ``|v| v`` cross-flow drag -- where a smooth one has
``2 s - 1 = 5``; so for a smooth loop the estimate is pessimistic, by up to
10x, never optimistic). The first candidate whose estimate is within
``rtol * max_k |x_dev(t_k)| + atol`` is returned, with the estimate in
``Trajectory.error_estimate``. The runs are deterministic: the same call
gives the same step and the same numbers, whatever ran before.

``max_step`` defaults to :data:`DEFAULT_MAX_STEP` (0.01 s) for a linear plant
-- its steps are one matrix product each, so the grid is as fine as it ever
was -- and to :data:`DEFAULT_MAX_STEP_NONLINEAR` (0.1 s) otherwise, where the
tolerance, not the grid, should decide the cost.

How the Newton variant is chosen (``newton="auto"``)
----------------------------------------------------
Frozen Newton first (the stage Jacobian at the reference, inverted once: no
linear solve while running, the fastest for a loop near its operating
point); a run whose residual does not converge to ``newton_tol`` is repeated
with exact Newton at the same step; a run that still fails at every
candidate step raises :class:`~auv_symbolic.errors.SimulationError`.
"""

from __future__ import annotations

import functools
import math
import os
from typing import Sequence

import numpy as np

from .._arrays import as_vector, delay_seconds, finite_number, positive_number, whole_number
from .._casadi_lock import casadi_builder, casadi_entry
from ..compiled import c_compiler
from ..errors import ArgumentTypeError, SimulationError
from .base import (ExosystemProtocol, LawProtocol, LinearModelProtocol, PlantProtocol, SimulationSetupError,
                   missing_members)
from .._blas import one_blas_thread
from .closed_loop import wire_exosystem, wire_law
from .commands import wire_commands
from .execution import DEFAULT_ITERATIONS, Level
from .failures import warn_actuator_limits
from .history import History
from .limits import MAX_DELAY_STEPS, MAX_STEPS, WorkLimits
from .plants import LinearPlant
from .radau import radau_iia
from .selection import ESTIMATE_ORDER, MAX_REFINEMENTS, Request, n_steps_of, run_requests
from .trajectory import Trajectory

__all__ = ["simulate", "Simulator", "collocation_step", "as_plant", "DEFAULT_MAX_STEP",
           "DEFAULT_MAX_STEP_NONLINEAR", "DEFAULT_RTOL", "DEFAULT_ATOL", "ESTIMATE_ORDER", "MAX_REFINEMENTS"]

#: default largest step (s) of a linear plant (a matrix product per step)
DEFAULT_MAX_STEP = 0.01
#: default largest step (s) of any other plant (the tolerance refines it)
DEFAULT_MAX_STEP_NONLINEAR = 0.1
#: default relative tolerance on the estimated error, against the largest deviation of the run
DEFAULT_RTOL = 1e-8
#: default absolute tolerance (state units) added to it
DEFAULT_ATOL = 1e-12

_NEWTON_VARIANTS = ("auto", "exact", "simplified", "frozen")


def _positive_seconds(value, name: str) -> float:
    try:
        out = finite_number(value, name, SimulationSetupError)
    except SimulationSetupError:
        out = math.nan
    if not out > 0.0:
        raise SimulationSetupError(f"{name} must be finite and > 0 s, got {value!r}")
    return out


def collocation_step(tau: float | Sequence[float], max_step: float = DEFAULT_MAX_STEP) -> float:
    """The largest step ``h <= max_step`` (s) that divides every delay: ``tau = N h``.

    The simulator's own choice when no ``h`` is given: delayed stage values
    then fall on stored stage values, without interpolation.

    Parameters
    ----------
    tau : float or sequence of float
        Delay(s) (s), >= 0; zeros impose nothing.
    max_step : float
        Upper bound (s), > 0.

    Returns
    -------
    float
        ``tau[0] / N`` for the smallest N that divides the others, or
        ``max_step`` when no delay is positive.

    Raises
    ------
    SimulationSetupError
        ``max_step`` not positive, or no common step below ``N = ceil(tau/max_step) + 1000``.

    Examples
    --------
    >>> collocation_step(0.1, 0.01)
    0.01
    >>> round(collocation_step([0.2, 0.3], 0.04), 12)
    0.033333333333
    """
    max_step = positive_number(max_step, "max_step (s)", SimulationSetupError)
    taus = [tau] if np.ndim(tau) == 0 else list(tau)
    taus = [t for t in (delay_seconds(t, "tau") for t in taus) if t > 0.0]
    if not taus:
        return max_step
    base = taus[0]
    N = max(1, math.ceil(base / max_step - 1e-9))
    for k in range(N, N + 1000):
        hh = base / k
        if all(abs(t / hh - round(t / hh)) <= 1e-9 * max(1.0, t / hh) for t in taus):
            return hh
    raise SimulationSetupError(f"no common step divides the delays {taus}: give h explicitly")



def _delay_steps(tau: float, h: float, what: str) -> int:
    if tau == 0.0:
        return 0
    ratio = tau / h
    N = int(round(ratio))
    if N < 1 or abs(ratio - N) > 1e-9 * max(1.0, ratio):
        lo = max(1, math.floor(ratio))
        hint = f"h = {tau / lo:.6g} (N = {lo}) or h = {tau / (lo + 1):.6g} (N = {lo + 1})"
        raise SimulationSetupError(
            f"{what} tau = {tau:g} s is not a multiple of the step h = {h:g} s (tau/h = {ratio:.6g}); "
            f"the delayed stage values must fall on the grid: choose h = tau/N, e.g. {hint}")
    return N



def as_plant(plant) -> PlantProtocol:
    """``plant`` itself when it is a plant; a linear delay model wrapped in :class:`LinearPlant`.

    Raises
    ------
    ArgumentTypeError
        Neither a plant (:class:`~.base.PlantProtocol`) nor a linear model
        (:class:`~.base.LinearModelProtocol`).

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> as_plant(auv.LinearDelayModel(A0=[[-1.0]], B=[[1.0]]))
    LinearPlant(states=1, inputs=1, tau=0 s)
    """
    lacks = missing_members(plant, PlantProtocol)
    if not lacks:
        return plant
    if not missing_members(plant, LinearModelProtocol):
        return LinearPlant(plant)
    raise ArgumentTypeError(
        f"plant must be a LinearPlant, NonlinearPlant or LinearDelayModel, got {type(plant).__name__} (it has "
        f"no {', '.join(repr(name) for name in lacks)}). Fix: auv.LinearPlant(lin) or auv.NonlinearPlant(model, op)")



class Simulator:
    """A closed loop set up once, run many times (for different ``w0``, histories, ``t_end``).

    Parameters are those of :func:`simulate`; see there. ``t_end`` is the
    default duration of :meth:`run`; ``commands`` and ``reference`` belong to the
    simulator (they fix which inputs the step takes commands for), every run uses them. The constructor prepares (builds, or takes
    from the step cache) the steps of the first candidate step size, so its
    time is the loop's build time; :meth:`run` builds only what a finer step or
    another Newton variant needs, once.

    Attributes
    ----------
    build_time, compile_time : float
        Seconds this simulator spent preparing steps, and compiling C among them.
    builds : int
        Steps it built (the others came from the cache).

    Examples
    --------
    >>> sim = Simulator(LinearPlant(lin), law, exo, t_end=10.0)   # doctest: +SKIP
    >>> traj = sim.run(w0=[1.0, 0.0])                                # doctest: +SKIP
    """

    @casadi_builder
    def __init__(self, plant: PlantProtocol, law: LawProtocol | None = None,
                 exosystem: ExosystemProtocol | None = None, *, t_end: float = 10.0, h: float | None = None,
                 stages: int = 3, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, newton: str = "auto",
                 newton_iterations: int | None = None, newton_tol: float = 1e-10, jit: bool | str = "auto",
                 max_step: float | None = None, max_step_reductions: int = 2, linear_fast_path: bool = True,
                 estimate_error: bool = True, max_steps: int = MAX_STEPS, max_delay_steps: int = MAX_DELAY_STEPS,
                 max_memory: float | None = None, commands=None, reference=None):
        self.t_end = _positive_seconds(t_end, "t_end")
        plant = as_plant(plant)
        self.plant = plant
        self.law = law
        self.tab = radau_iia(whole_number(stages, "stages", 1, SimulationSetupError))
        self.lw = wire_law(plant, law)
        self.ew = wire_exosystem(plant, law, exosystem)
        self.cw = wire_commands(plant, self.lw, commands, reference)
        if self.cw is not None:
            self.cw.check_span(self.t_end)
        self.rtol = positive_number(rtol, "rtol", SimulationSetupError)
        self.atol = finite_number(atol, "atol", SimulationSetupError)
        if self.atol < 0:
            raise SimulationSetupError(f"atol must be >= 0, got {atol!r}")
        if not isinstance(newton, str) or newton not in _NEWTON_VARIANTS:
            raise SimulationSetupError(f"newton must be 'auto', 'exact', 'simplified' or 'frozen', got {newton!r}")
        self.newton = newton
        chain = ("frozen", "exact") if newton == "auto" else (newton,)
        if newton_iterations is None:
            self.iterations = {v: DEFAULT_ITERATIONS[v] for v in chain}
        else:
            count = whole_number(newton_iterations, "newton_iterations", 1, SimulationSetupError)
            self.iterations = {v: count for v in chain}
        self.chain = chain
        self.newton_tol = positive_number(newton_tol, "newton_tol", SimulationSetupError)
        self.use_matrix = bool(plant.is_linear) and bool(linear_fast_path)
        self.jit = False if self.use_matrix else _jit_choice(jit)
        self.max_step_reductions = whole_number(max_step_reductions, "max_step_reductions", 0, SimulationSetupError)
        self.linear_fast_path = bool(linear_fast_path)
        self.estimate_error = bool(estimate_error)
        self.limits = WorkLimits.of(max_steps, max_delay_steps, max_memory)
        self.law_tau = self.lw.tau if self.lw is not None else 0.0
        if max_step is None:
            max_step = DEFAULT_MAX_STEP if plant.is_linear else DEFAULT_MAX_STEP_NONLINEAR
        self.max_step = positive_number(max_step, "max_step (s)", SimulationSetupError)
        self.h_fixed = _positive_seconds(h, "step h") if h is not None else None
        self.h0 = self.h_fixed if h is not None else collocation_step([plant.tau, self.law_tau], self.max_step)
        self._levels: dict[float, Level] = {}
        self.build_time = self.compile_time = 0.0
        self.builds = 0
        with one_blas_thread:
            first = self._level(self.h0)  # validates the grid and the window, builds the first step
            self.limits.check_run(first.structure, self.t_end, n_steps_of(self.t_end, self.h0),
                                  len(plant.output_names))
            self._prepare_steps(first)
        # what the constructor built counts for the first run's trajectory (simulate() is both)
        self._unreported = (self.builds, self.build_time, self.compile_time)

    # -- the levels (one step size each) ----------------------------------------
    def _admissible(self, h: float) -> bool:
        return all(t == 0.0 or abs(t / h - round(t / h)) <= 1e-9 * max(1.0, t / h) and round(t / h) >= 1
                   for t in (self.plant.tau, self.law_tau))

    def _level(self, h: float) -> Level:
        if h not in self._levels:
            N_p = _delay_steps(self.plant.tau, h, "plant delay")
            N_l = _delay_steps(self.law_tau, h, "law delay") if self.lw is not None else 0
            for tau, N, what in ((self.plant.tau, N_p, "plant delay"), (self.law_tau, N_l, "law delay")):
                self.limits.check_delay(tau, h, N, what)
            self._levels[h] = Level.prepare(self.plant, self.lw, self.ew, self.tab, h, N_p, N_l,
                                            use_matrix=self.use_matrix, jit=self.jit,
                                            command_idx=() if self.cw is None else self.cw.input_idx)
        return self._levels[h]

    def _prepare_steps(self, level: Level) -> None:
        before = (level.builds, level.build_time, level.compile_time)
        if self.use_matrix:
            level.matrix_run()
        else:
            run = level.compiled_run(self.chain[0], self.iterations[self.chain[0]])
            level.parameters(run.program)
        self._account(level, before)

    def _account(self, level: Level, before) -> tuple[int, float, float]:
        added = (level.builds - before[0], level.build_time - before[1], level.compile_time - before[2])
        self.builds += added[0]
        self.build_time += added[1]
        self.compile_time += added[2]
        return added

    # -- running -----------------------------------------------------------------
    @casadi_entry
    def run(self, w0=None, history=None, x0=None, t_end: float | None = None) -> Trajectory:
        """Run from the given exosystem state and history; see :func:`simulate`."""
        t_end = self.t_end if t_end is None else _positive_seconds(t_end, "t_end")
        if self.cw is not None:
            self.cw.check_span(t_end)
        with one_blas_thread:
            result = run_requests(self, [self.request(w0, history, x0)], t_end)[0]
        if isinstance(result, SimulationError):
            raise result
        warn_actuator_limits(self.plant, self.lw, result)
        return result

    def request(self, w0=None, history=None, x0=None, exosystem=None) -> Request:
        """A validated run of this loop (:func:`~.selection.run_requests`); ``exosystem``: another
        sea of the same size on the same channels (an ensemble's run), None: the loop's own."""
        plant = self.plant
        ew = self.ew if exosystem is None else wire_exosystem(plant, self.law, exosystem)
        m = ew.n_states
        if w0 is None:
            w0 = ew.w0 if ew.w0 is not None else np.zeros(m)
        w0 = as_vector(w0, "w0 (exosystem initial state)", m)
        n = plant.n_states
        if x0 is not None:
            x0 = as_vector(x0, "x0", n)
        if history is None:
            # zero deviation on [-tau, 0] means the reference itself (positions grow, a turn turns)
            history = x0 if x0 is not None else plant.reference
        return Request(History(history, n, reference=plant.trim_trajectory), w0, x0, ew, self.cw)

    # what selection.run_requests reads of the simulator
    def level(self, h: float) -> Level:
        return self._level(h)

    def admissible(self, h: float) -> bool:
        return self._admissible(h)

    def account(self, level: Level, before) -> tuple[int, float, float]:
        return self._account(level, before)

    def take_unreported(self) -> tuple[int, float, float]:
        """What the constructor built and has not yet reported on a trajectory (then zero)."""
        out, self._unreported = self._unreported, (0, 0.0, 0.0)
        return out


def _jit_choice(jit) -> bool | str:
    """True, False, or ``"frozen"`` for ``"auto"`` with a compiler: the frozen step compiled, the
    fallbacks (exact, simplified Newton) on the virtual machine."""
    if isinstance(jit, str):
        if jit != "auto":
            raise SimulationSetupError(f"jit must be True, False or 'auto', got {jit!r}")
        have = _have_compiler(os.environ.get("AUV_SYMBOLIC_JIT", ""), os.environ.get("CC", ""),
                              os.environ.get("PATH", ""))
        return "frozen" if have else False
    if not isinstance(jit, (bool, np.bool_)):
        raise ArgumentTypeError(f"jit must be True, False or 'auto', got {type(jit).__name__} {jit!r}")
    return bool(jit)


@functools.lru_cache(maxsize=8)
def _have_compiler(jit_env: str, cc: str, path: str) -> bool:
    """Whether :func:`~auv_symbolic.compiled.c_compiler` finds one (cached by what it reads)."""
    return c_compiler() is not None



@casadi_entry
def simulate(plant: PlantProtocol, law: LawProtocol | None = None, exosystem: ExosystemProtocol | None = None,
             w0=None, t_end: float = 10.0, history=None, x0=None, h: float | None = None, stages: int = 3,
             *, rtol: float = DEFAULT_RTOL, commands=None, reference=None, **options) -> Trajectory:
    """Simulate a delayed plant under the suppression law (or open loop).

    The step, the Newton variant and the compiled code are chosen for you
    (module docstring of :mod:`auv_symbolic.simulate.driver`): the step is the
    largest candidate whose estimated error is within ``rtol``, the collocation
    step is built (and compiled to C when a compiler is there) once per closed-loop
    structure and reused by every later call, whatever ``w0``, ``x0``, history,
    amplitude or ``t_end`` it gets (``traj.counters["builds"]`` is 0 then).

    Parameters
    ----------
    plant : LinearPlant, NonlinearPlant or LinearDelayModel
        A bare ``LinearDelayModel`` is wrapped in ``LinearPlant``; any object
        with the members of :class:`~.base.PlantProtocol` is used as it is.
    law : SuppressionLaw or None
        Anything with the attributes of :class:`~.base.LawProtocol`: ``K``
        (p, n), ``K_w`` (p, m), ``A``, ``A1`` (n, n), ``tau`` (s), the names
        ``state_names`` / ``input_names`` (matched by name in the plant's),
        ``disturbance_names``, ``exosystem`` and ``position_frame``.
        None: open loop (inputs at trim).
    exosystem : Exosystem or None
        ``w' = G w``, ``d = H w`` into the plant channels ``disturbance_names``
        (:class:`~.base.ExosystemProtocol`); None takes ``law.exosystem`` (no
        disturbance if neither).
    w0 : (m,) array_like, optional
        Exosystem state at t = 0 (default ``exosystem.w0`` if it has one, else zeros).
    t_end : float
        Final time (s), > 0. The grid is ``k h``, k = 0..ceil(t_end / h).
    history : (n,) array_like, callable or Trajectory, optional
        State on ``[-tau, 0]`` (absolute for a nonlinear plant): constant,
        ``phi(t)`` mapping an (M,) array of times to (n, M), or a past run.
        Default: ``x0`` if given, else the reference (zero deviation).
    x0 : (n,) array_like, optional
        State at t = 0 if different from ``history(0)`` (a jump is allowed).
    h : float, optional
        Step (s); must divide the delay(s): ``tau = N h``. Default: chosen from
        ``rtol`` (candidates ``tau / N <= max_step`` and their halvings). A given
        ``h`` is used as it is (halved only after a failed step), and its error
        estimated from one more run at ``2 h`` (``h / 2`` when ``2 h`` does not divide the delay).
    stages : int
        Radau IIA stages s (order 2s - 1); 3 by default.
    rtol : float
        Tolerance on the estimated error of the states over the grid, relative to
        their largest deviation in the run: ``error_estimate <= rtol max|x_dev| + atol``.
        Default 1e-8 (the README's nonlinear loop: estimate 8e-9 m, error 3e-9 m against a
        run 64 times finer).
    commands : {input name: signal}, optional
        Signals added to the command of the named plant inputs before saturation (rad for
        fins, rpm for the shaft): :class:`~.commands.Step`, :class:`~.commands.Ramp`,
        :class:`~.commands.Sampled` or a callable of an (M,) array of times (s); an input the
        law does not drive (or every input, open loop) is held at ``trim + signal``.
        See :mod:`auv_symbolic.simulate.commands`. Commands are numbers fed to the compiled
        step: a new signal on the same inputs builds nothing.
    reference : {state name: signal}, optional
        Moves the operating point the law regulates around: the law acts on ``x - x_ref(t)``,
        ``x_ref`` the trim with ``z_d`` (m, down) or ``psi`` (rad) offset by the signal, e.g.
        ``{"z_d": Ramp(0.0, 10.0, 5.0)}`` for 5 m deeper over 10 s. Only position and heading
        states of the law's (those its design matrices do not depend on).
    **options
        ``atol`` (1e-12, state units); ``max_step`` (largest candidate step, s: 0.01 for a
        linear plant, 0.1 otherwise); ``newton`` (``"auto"``: frozen, then exact where it
        does not converge; or one of ``"exact"`` -- the exact CasADi Jacobian at every
        iterate --, ``"simplified"`` -- at the predictor, reused --, ``"frozen"`` -- at the
        reference trajectory, inverted once: no linear solve at run time); ``newton_iterations``
        (per step: 3, 4 for frozen); ``newton_tol`` (1e-10, on max |stage residual| relative
        to 1 + max |Z|); ``jit`` (``"auto"``: compile the frozen-Newton step to C when a compiler
        is there, a few seconds once per structure, and run the exact and simplified fallbacks,
        whose Jacobians take far longer to compile, on CasADi's virtual machine; True: compile
        every variant; False: none); ``max_step_reductions`` (2: a failed run at a given ``h`` is repeated at
        h/2); ``linear_fast_path`` (True: a linear plant without saturation runs as a
        matrix); ``estimate_error`` (True); the work bounds ``max_steps`` (5e6),
        ``max_delay_steps`` (4096) and ``max_memory`` (bytes; half the available memory):
        see :mod:`~auv_symbolic.simulate.limits`.

    Returns
    -------
    Trajectory
        With ``error_estimate`` and the counters of how it was obtained.

    Raises
    ------
    SimulationError
        A run that left the plant's domain (the message names the bound, e.g. "surge
        speed u = ... left the domain of the nps_auv2 model"), or diverged (non-finite
        state, Newton failing at every step size tried); ``.t``, ``.x`` and
        ``.trajectory`` (up to the failure) are set.
    SimulationSetupError
        ``t_end <= 0``, ``tau`` not a multiple of a given ``h``, bad stages or options, or
        a run past a work bound (the message gives the number and the option).
    ArgumentTypeError
        A plant, law or exosystem without an attribute the simulator reads
        (named in the message), or an option of the wrong type.
    ShapeError
        A history, ``x0`` or ``w0`` of the wrong shape, law matrices of mismatched sizes.
    ArgumentValueError
        A history or law matrix with NaN or inf.
    NameSelectionError
        A law state, input or disturbance name that the plant does not have; a command on
        an input the plant does not have, a reference on a state the law does not regulate.

    Warns
    -----
    ActuatorLimitWarning
        Once per run, when a plant without saturation is commanded beyond its model's limits.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> traj = simulate(LinearPlant(lin), None, t_end=1.0, history=[1.0])
    >>> bool(abs(traj.x[0, -1]) < 1.0), bool(traj.error_estimate < 1e-8)
    (True, True)

    A step of the input at t = 0.5 s (``commands``, named by the plant's inputs):

    >>> from auv_symbolic.simulate.commands import Step
    >>> traj = simulate(LinearPlant(lin), None, t_end=2.0, commands={"u1": Step(0.5, 1.0)})
    >>> round(float(traj.u[0, -1]), 12), bool(traj.x[0, -1] > 0.5)
    (1.0, True)
    """
    unknown = set(options) - _OPTIONS
    if unknown:
        raise ArgumentTypeError(f"simulate() got unknown option(s) {sorted(unknown)}; the options are "
                                f"{', '.join(sorted(_OPTIONS))}")
    with one_blas_thread:
        sim = Simulator(plant, law, exosystem, t_end=t_end, h=h, stages=stages, rtol=rtol, commands=commands,
                        reference=reference, **options)
        return sim.run(w0=w0, history=history, x0=x0)


_OPTIONS = frozenset({"atol", "newton", "newton_iterations", "newton_tol", "jit", "max_step", "max_step_reductions",
                      "linear_fast_path", "estimate_error", "max_steps", "max_delay_steps", "max_memory"})
