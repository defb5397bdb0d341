"""The driver: :func:`simulate` and :class:`Simulator` (a closed loop built once, run many times).

A run is: choose the step ``h = tau / N`` (:func:`collocation_step`), wire the
law and the exosystem into the plant by name (:mod:`.closed_loop`), build the
collocation step and the way it is iterated (:mod:`.runs`), evaluate the
history on the first window (:mod:`.history`), run, check every step
(non-finite values, Newton residual), halve ``h`` on a failure, and assemble
the :class:`~.trajectory.Trajectory`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .._arrays import as_vector, delay_seconds, finite_number, positive_number, whole_number
from .._casadi_lock import casadi_builder, casadi_entry
from ..errors import ArgumentTypeError, SimulationError
from .base import (ExosystemProtocol, LawProtocol, LinearModelProtocol, PlantProtocol, SimulationSetupError,
                   missing_members)
from .closed_loop import StepOutputs, build_step, wire_exosystem, wire_law
from .history import History, history_blocks
from .plants import LinearPlant
from .radau import radau_iia
from .runs import CompiledRun, MatrixRun
from .trajectory import Trajectory

__all__ = ["simulate", "Simulator", "collocation_step", "as_plant", "DEFAULT_MAX_STEP"]

#: default largest step (s) when the user does not fix h
DEFAULT_MAX_STEP = 0.01

_NEWTON_VARIANTS = ("exact", "simplified", "frozen")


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


@dataclass(frozen=True, eq=False)
class RunStart:
    """Where a run starts, in deviation coordinates.

    Attributes
    ----------
    z0 : (n_z,) ndarray
        Integrated state at t = 0 (actuator positions after the plant states).
    w0 : (m,) ndarray
        Exosystem state at t = 0.
    blocks : (n_window, s + 1, n_z) ndarray
        The history at the nodes of the steps before t = 0.
    """

    z0: np.ndarray
    w0: np.ndarray
    blocks: np.ndarray

    def accumulator(self) -> np.ndarray:
        """The first accumulator of the step: ``[z0, w0, vec(blocks)]``."""
        return np.concatenate([self.z0, self.w0, self.blocks.reshape(-1)])


@dataclass(frozen=True, eq=False)
class Attempt:
    """One run at one step size: its outputs and the first step that failed, if any."""

    run: MatrixRun | CompiledRun
    start: RunStart
    outputs: StepOutputs
    n_ok: int
    run_time: float
    failure: str | None = None


class Simulator:
    """A closed loop built once, run many times (for different ``w0``, histories).

    Parameters are those of :func:`simulate` that fix the compiled step; see there.

    Examples
    --------
    >>> sim = Simulator(LinearPlant(lin), law, exo, t_end=10.0)   # doctest: +SKIP
    >>> traj = sim.run(w0=[1.0, 0.0])                                # doctest: +SKIP
    """

    @casadi_builder
    def __init__(self, plant: PlantProtocol, law: LawProtocol | None = None,
                 exosystem: ExosystemProtocol | None = None, *, t_end: float, h: float | None = None,
                 stages: int = 3, newton_iterations: int | None = None, jit: bool = False,
                 max_step_reductions: int = 2, newton_tol: float = 1e-10, max_step: float = DEFAULT_MAX_STEP,
                 linear_fast_path: bool = True, newton: str = "exact"):
        t_end = _positive_seconds(t_end, "t_end")
        plant = as_plant(plant)
        self.plant = plant
        self.law = law
        self.tab = radau_iia(whole_number(stages, "stages", 1, SimulationSetupError))
        self.lw = wire_law(plant, law)
        self.ew = wire_exosystem(plant, law, exosystem)
        self.t_end = t_end
        self.jit = bool(jit)
        self.max_step_reductions = whole_number(max_step_reductions, "max_step_reductions", 0, SimulationSetupError)
        self.newton_tol = positive_number(newton_tol, "newton_tol", SimulationSetupError)
        max_step = positive_number(max_step, "max_step (s)", SimulationSetupError)
        self.linear_fast_path = bool(linear_fast_path)
        if newton not in _NEWTON_VARIANTS:
            raise SimulationSetupError(f"newton must be 'exact', 'simplified' or 'frozen', got {newton!r}")
        self.newton = newton
        law_tau = self.lw.tau if self.lw is not None else 0.0
        self.h0 = _positive_seconds(h, "step h") if h is not None else collocation_step([plant.tau, law_tau],
                                                                                         max_step)
        if newton_iterations is None:
            newton_iterations = 1 if plant.is_linear else {"exact": 3, "simplified": 3, "frozen": 4}[newton]
        self.newton_iterations = whole_number(newton_iterations, "newton_iterations", 1, SimulationSetupError)
        self._runs: dict[float, MatrixRun | CompiledRun] = {}
        self.build_time = 0.0
        self.compile_time = 0.0
        self._prepare(self.h0)

    # -- building ------------------------------------------------------------
    def _prepare(self, h: float) -> MatrixRun | CompiledRun:
        if h in self._runs:
            return self._runs[h]
        N_p = _delay_steps(self.plant.tau, h, "plant delay")
        N_l = _delay_steps(self.lw.tau, h, "law delay") if self.lw is not None else 0
        t0 = time.perf_counter()
        K = max(1, math.ceil(self.t_end / h - 1e-9))
        if self.plant.is_linear and self.linear_fast_path:
            # the step is linear in the accumulator: its matrix is the step applied to the identity
            # (two exact Newton iterations: the second polishes the round-off of the first solve)
            run = MatrixRun.build(build_step(self.plant, self.lw, self.ew, self.tab, h=h, n_plant_delay=N_p,
                                             n_law_delay=N_l, iterations=2), K)
        else:
            program = build_step(self.plant, self.lw, self.ew, self.tab, h=h, n_plant_delay=N_p, n_law_delay=N_l,
                                 iterations=self.newton_iterations, newton=self.newton)
            run, compile_time = CompiledRun.build(program, K, self.jit)
            self.compile_time += compile_time
        self.build_time += time.perf_counter() - t0
        self._runs[h] = run
        return run

    # -- running -------------------------------------------------------------
    @casadi_entry
    def run(self, w0=None, history=None, x0=None) -> Trajectory:
        """Run from the given exosystem state and history; see :func:`simulate`."""
        plant = self.plant
        m = self.ew.n_states
        if w0 is None:
            w0 = self.ew.w0 if self.ew.w0 is not None else np.zeros(m)
        w0 = as_vector(w0, "w0 (exosystem initial state)", m)
        n = plant.n_states
        if x0 is not None:
            x0 = as_vector(x0, "x0", n)
        if history is None:
            # zero deviation on [-tau, 0] means the reference itself (positions grow, a turn turns)
            history = x0 if x0 is not None else plant.reference
        hist = History(history, n, reference=plant.trim_trajectory)
        h = self.h0
        reductions = 0
        while True:
            attempt = self._attempt(h, w0, hist, x0)
            if attempt.failure is None:
                return self._assemble(attempt, step_reductions=reductions)
            if reductions >= self.max_step_reductions:
                traj = self._assemble(attempt)
                k, x_last = attempt.n_ok, traj.x[:, -1]
                raise SimulationError(
                    f"simulation failed at t = {k * h:g} s (step {k} of {attempt.run.n_steps}, h = {h:g} s): "
                    f"{attempt.failure}; state there {np.array2string(x_last, precision=4)}",
                    t=k * h, x=x_last, trajectory=traj)
            reductions += 1
            h = h / 2.0
            self._prepare(h)

    def _attempt(self, h: float, w0: np.ndarray, hist: History, x0) -> Attempt:
        run = self._prepare(h)
        prog = run.program
        tab = prog.tab
        q, n, n_z, Nw = tab.stages + 1, prog.n_x, prog.n_z, prog.n_window
        plant = self.plant
        # history blocks, in deviation coordinates
        times = (h * np.arange(-Nw, 0)[:, None] + h * tab.nodes[None, :]).reshape(-1)
        blocks_x = history_blocks(hist, tab, h, Nw) - plant.reference(times).T.reshape(Nw, q, n)
        hb = np.zeros((Nw, q, n_z))
        hb[:, :, :n] = blocks_x
        z0 = np.zeros(n_z)
        z0[:n] = (x0 if x0 is not None else hist(np.array([0.0]))[:, 0]) - plant.reference(0.0)
        start = RunStart(z0=z0, w0=w0, blocks=hb)
        K = run.n_steps
        t_start = time.perf_counter()
        out = run.outputs(start.accumulator(), h * np.arange(K))
        run_time = time.perf_counter() - t_start
        # failure: first step with a non-finite value or an unconverged Newton solve
        Z, res = out.Z, out.residual
        scale = 1.0 + np.max(np.abs(np.nan_to_num(Z, nan=0.0, posinf=0.0, neginf=0.0)), axis=(1, 2))
        bad_nf = ~np.all(np.isfinite(Z.reshape(K, -1)), axis=1)
        bad = np.flatnonzero(bad_nf | ~(res <= self.newton_tol * scale))
        if not bad.size:
            return Attempt(run, start, out, K, run_time)
        k = int(bad[0])
        why = "a non-finite state" if bad_nf[k] else f"Newton residual {res[k]:.3g} after {prog.iterations} iterations"
        return Attempt(run, start, out, k, run_time, why)

    def _assemble(self, attempt: Attempt, step_reductions: int | None = None) -> Trajectory:
        """The trajectory of the first ``attempt.n_ok`` steps (``step_reductions`` joins the counters)."""
        plant, lw, ew = self.plant, self.lw, self.ew
        run, out, K = attempt.run, attempt.outputs, attempt.n_ok
        z0, w0, hb = attempt.start.z0, attempt.start.w0, attempt.start.blocks
        prog = run.program
        h, tab = prog.h, prog.tab
        s, n, n_z = tab.stages, prog.n_x, prog.n_z
        Z = out.Z
        t = h * np.arange(K + 1)
        zg = np.vstack([z0[None, :], Z[:K, s - 1, :]]).T  # (n_z, K+1)
        x_dev = zg[:n]
        x = x_dev + plant.reference(t)
        u_dev = np.zeros((plant.n_inputs, K + 1))
        x_tilde = None
        w = np.column_stack([w0, out.w_next[:, :K]]) if prog.m else np.zeros((0, K + 1))
        if lw is not None:
            # t = 0: stage s of a virtual step -1 (its window is history)
            if prog.quadrature is not None:
                win = np.concatenate([np.zeros((1,) + hb.shape[1:]), hb[:-1]], axis=0)[:, :, list(lw.state_idx)]
                cur = hb[-1][:, list(lw.state_idx)]
                I0 = prog.quadrature.evaluate(win, cur)[:, s - 1]
            else:
                I0 = np.zeros(lw.K.shape[1])
            xt0 = z0[list(lw.state_idx)] + I0
            u0 = -lw.K @ xt0 - (lw.K_w @ w0 if prog.m and lw.K_w.shape[1] else 0.0)
            if plant.saturation is not None:
                lo = plant.saturation[0][lw.input_idx] - plant.u_ref[lw.input_idx]
                hi = plant.saturation[1][lw.input_idx] - plant.u_ref[lw.input_idx]
                u0 = np.clip(u0, lo, hi)
            if n_z > n:  # actuator states start at trim
                act = np.flatnonzero(~np.isnan(plant.time_constants[lw.input_idx]))
                u0 = np.array(u0, dtype=float)
                u0[act] = z0[n:]
            u_dev[lw.input_idx, 0] = u0
            u_dev[lw.input_idx, 1:] = out.U[:K, s - 1, :].T
            x_tilde = np.column_stack([xt0, out.x_tilde[:, :K]])
        u = u_dev + plant.u_ref[:, None]
        d = np.zeros((plant.n_disturbances, K + 1))
        if prog.m:
            np.add.at(d, ew.channel_idx, ew.H @ w)
        starts = np.vstack([z0[None, :], Z[:K - 1, s - 1, :]]) if K else np.zeros((0, n_z))
        steps = np.concatenate([starts[:, None, :], Z[:K]], axis=1)
        nfev, njev = run.work(K, self.newton)
        counters = {
            "nsteps": K, "h": h, "stages": s, "n_delay": prog.n_plant_delay, "n_law_delay": prog.n_law_delay,
            "newton_iterations": prog.iterations, "newton": self.newton, "nfev": nfev, "njev": njev,
            "newton_residual_max": float(np.max(out.residual[:K])) if K else 0.0,
            "build_time": self.build_time, "compile_time": self.compile_time, "run_time": attempt.run_time,
            "mode": run.mode,
        }
        if step_reductions is not None:
            counters["step_reductions"] = step_reductions
        ok = K == run.n_steps
        return Trajectory(
            t=t, x=x, x_dev=x_dev, u=u, u_dev=u_dev, w=w, d=d, y=plant.outputs(x_dev, u_dev, t), x_tilde=x_tilde,
            state_names=plant.state_names, input_names=plant.input_names,
            disturbance_names=plant.disturbance_names, output_names=plant.output_names,
            law_state_names=lw.state_names if lw is not None else (),
            counters=counters, success=ok, message="ok" if ok else "failed (see SimulationError)",
            h=h, tau=plant.tau, nodes=tab.nodes, block_start=-h * prog.n_window,
            blocks=np.concatenate([hb[:, :, :n], steps[:, :, :n]], axis=0), reference=plant.trim_trajectory,
        )


@casadi_entry
def simulate(plant: PlantProtocol, law: LawProtocol | None = None, exosystem: ExosystemProtocol | None = None,
             w0=None, t_end: float = 10.0, history=None, x0=None, h: float | None = None, stages: int = 3,
             **options) -> Trajectory:
    """Simulate a delayed plant under the suppression law (or open loop).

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
        Step (s). Must divide the delay(s): ``tau = N h``. Default:
        :func:`collocation_step`, the largest ``tau / N <= 0.01 s``.
    stages : int
        Radau IIA stages s (order 2s - 1); 3 by default.
    **options
        ``newton_iterations`` (fixed count per step; 1 for linear plants,
        3 otherwise, 4 for ``newton="frozen"``), ``newton_tol`` (1e-10, on
        max |stage residual| relative to 1 + max |Z|), ``newton`` (``"exact"``:
        the exact CasADi Jacobian at every iterate; ``"simplified"``: at the
        predictor, reused; ``"frozen"``: at the reference trajectory, inverted
        once at build time, so the compiled step has no linear solve -- the
        fastest for loops that stay near their operating point; a step whose
        residual does not converge is caught by the check below),
        ``jit`` (compile the run to C), ``max_step_reductions`` (2: on a failed
        Newton solve or a non-finite state the run is repeated with h/2),
        ``max_step``, ``linear_fast_path``.

    Returns
    -------
    Trajectory

    Raises
    ------
    SimulationError
        A run that diverged (non-finite state, Newton failing after the step
        reductions); ``.t``, ``.x`` and ``.trajectory`` (up to the failure) are set.
    SimulationSetupError
        ``t_end <= 0``, ``tau`` not a multiple of a given ``h``, bad stages or options.
    ArgumentTypeError
        A plant, law or exosystem without an attribute the simulator reads
        (named in the message), or an option of the wrong type.
    ShapeError
        A history, ``x0`` or ``w0`` of the wrong shape, law matrices of mismatched sizes.
    ArgumentValueError
        A history or law matrix with NaN or inf.
    NameSelectionError
        A law state, input or disturbance name that the plant does not have.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> traj = simulate(LinearPlant(lin), None, t_end=1.0, history=[1.0])
    >>> bool(abs(traj.x[0, -1]) < 1.0)
    True
    """
    sim = Simulator(plant, law, exosystem, t_end=t_end, h=h, stages=stages, **options)
    return sim.run(w0=w0, history=history, x0=x0)
