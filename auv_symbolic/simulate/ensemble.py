"""Many closed loops at once: :func:`simulate_ensemble`, its runs and its statistics.

What may vary from run to run without building anything: the exosystem's
initial state (a wave amplitude, the phases of a sea), the exosystem itself
when it keeps its size and channels (another wave seed: other frequencies and
force amplitudes; its matrices are inputs of the compiled step), and the
initial state or history. The plant and the law are those of the ensemble:
vehicle parameters are constants of the model's CasADi Function, so a run
with other parameters is another plant (another ensemble).

Every run is exactly what a separate :func:`~auv_symbolic.simulate.simulate`
call with the same arguments gives: the step is chosen per run from the
tolerance, with all runs still open at a step evaluated together -- one call
of the compiled chunk mapped over the runs (CasADi's threads share it), or,
for a linear loop, one matrix product per chunk of steps for all runs that
share the exosystem's matrices. Runs go in chunks of ``chunk_size``; with an
``executor`` (``concurrent.futures``, ``dask.distributed``'s
``client.get_executor()``) each chunk is one task, and since the chunks are
the same either way, so are the results, bit for bit.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .._arrays import FrozenArrays, readonly, whole_number
from .._casadi_lock import casadi_entry, collect_garbage_under_lock, one_thread_in_casadi, results_in_order
from ..errors import ArgumentTypeError, SimulationError
from .base import ExosystemProtocol, LawProtocol, PlantProtocol, SimulationSetupError
from .._blas import one_blas_thread
from .driver import Simulator
from .failures import warn_actuator_limits
from .selection import n_steps_of, run_requests
from .trajectory import Trajectory

__all__ = ["EnsembleRun", "EnsembleResult", "simulate_ensemble", "DEFAULT_CHUNK_SIZE"]

#: runs per chunk (one mapped evaluation; one executor task)
DEFAULT_CHUNK_SIZE = 32


@dataclass(frozen=True, eq=False)
class EnsembleRun:
    """One run of an ensemble: what differs from the others (None: as in :func:`simulate`).

    Attributes
    ----------
    w0 : (m,) array_like or None
        Exosystem state at t = 0 (default: the exosystem's ``w0``, else zeros).
    x0 : (n,) array_like or None
        State at t = 0 (absolute for a nonlinear plant).
    history : array_like, callable, Trajectory or None
        State on ``[-tau, 0]``.
    exosystem : Exosystem or None
        This run's exosystem (same size, same channels as the ensemble's); None: the ensemble's.
    label : str
        A name for the run (kept in the result).

    Examples
    --------
    >>> runs = [EnsembleRun(w0=[a, 0.0], label=f"a={a:g}") for a in (0.5, 1.0, 2.0)]
    >>> runs[1].label
    'a=1'
    """

    w0: Any = None
    x0: Any = None
    history: Any = None
    exosystem: Any = None
    label: str = ""

    @classmethod
    def of(cls, value) -> "EnsembleRun":
        """An :class:`EnsembleRun` from itself or a mapping of its fields."""
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            unknown = set(value) - {"w0", "x0", "history", "exosystem", "label"}
            if unknown:
                raise ArgumentTypeError(f"an ensemble run has no field {sorted(unknown)}; the fields are w0, x0, "
                                        "history, exosystem, label")
            return cls(**value)
        raise ArgumentTypeError(f"runs must hold EnsembleRun objects or mappings (w0=..., x0=..., ...), got "
                                f"{type(value).__name__}. Fix: [EnsembleRun(w0=...), ...]")


@dataclass(frozen=True, eq=False)
class EnsembleResult(FrozenArrays):
    """The runs of an ensemble and their statistics (deviations from the reference).

    Attributes
    ----------
    trajectories : tuple of Trajectory or None
        Per run, in order; None where a run failed (its message in ``failures``).
    failures : dict
        ``run index -> message`` of every run that failed (left the plant's domain, diverged).
    errors : dict
        ``run index -> SimulationError`` of those runs (with its ``t``, ``x`` and trajectory so far).
    labels : tuple of str
    t : (T,) ndarray
        The common grid of the statistics (s): the coarsest step among the runs (the others'
        grids contain it).
    signal_names : tuple of str
        The plant's states, then its inputs.
    mean, std : (S, T) ndarray
        Across the successful runs at each time: mean and standard deviation (ddof = 1; zeros
        for a single run) of each signal's deviation (``x_dev``, ``u_dev``).
    run_mean, run_std, run_max : (R, S) ndarray
        Per run, over time on the common grid: mean, standard deviation and largest absolute
        deviation of each signal (NaN rows for failed runs).
    max : (S,) ndarray
        Largest absolute deviation of each signal over every successful run and time.
    counters : dict
        ``runs``, ``failed``, ``chunk_size``, ``chunks``, ``executor``, ``builds`` (steps built by
        this call), ``wall_time`` (s), ``h`` (per run, s), ``error_estimate`` (per run).
    """

    trajectories: tuple
    failures: dict
    errors: dict
    labels: tuple
    t: np.ndarray
    signal_names: tuple
    mean: np.ndarray
    std: np.ndarray
    run_mean: np.ndarray
    run_std: np.ndarray
    run_max: np.ndarray
    max: np.ndarray
    counters: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("t", "mean", "std", "run_mean", "run_std", "run_max", "max"):
            object.__setattr__(self, name, readonly(getattr(self, name)))
        object.__setattr__(self, "failures", dict(self.failures))
        object.__setattr__(self, "errors", dict(self.errors))
        object.__setattr__(self, "counters", dict(self.counters))

    def __len__(self) -> int:
        return len(self.trajectories)

    def __getitem__(self, index: int) -> Trajectory | None:
        return self.trajectories[index]

    def signal(self, name: str) -> int:
        """Row of a signal (state or input name) in ``mean``, ``std`` and the columns of ``run_*``."""
        from .._names import indices_of

        return indices_of([name], self.signal_names, "signal")[0]

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the statistics, the names, the failures and the counters (not the trajectories)."""
        return {"t": self.t.tolist(), "signal_names": list(self.signal_names), "labels": list(self.labels),
                "mean": self.mean.tolist(), "std": self.std.tolist(), "run_mean": self.run_mean.tolist(),
                "run_std": self.run_std.tolist(), "run_max": self.run_max.tolist(), "max": self.max.tolist(),
                "failures": {str(k): v for k, v in self.failures.items()}, "counters": dict(self.counters)}

    def __repr__(self) -> str:
        return (f"EnsembleResult(runs={len(self.trajectories)}, failed={len(self.failures)}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}] s, signals={len(self.signal_names)})")


@casadi_entry
def simulate_ensemble(plant: PlantProtocol, law: LawProtocol | None, runs: Sequence, *, t_end: float,
                      exosystem: ExosystemProtocol | None = None, h: float | None = None, stages: int = 3,
                      executor: Executor | None = None, chunk_size: int = DEFAULT_CHUNK_SIZE,
                      **options) -> EnsembleResult:
    """Simulate many closed loops of one plant and law at once; per-run trajectories and statistics.

    Parameters
    ----------
    plant : LinearPlant, NonlinearPlant or LinearDelayModel
    law : SuppressionLaw or None
    runs : sequence of EnsembleRun or of mappings
        What each run changes (``w0``, ``x0``, ``history``, ``exosystem``, ``label``).
    t_end : float
        Final time (s) of every run.
    exosystem : Exosystem, optional
        The runs' exosystem where a run gives none (default ``law.exosystem``).
    h, stages
        As for :func:`~auv_symbolic.simulate.simulate` (``h`` None: chosen per run from ``rtol``).
    executor : concurrent.futures.Executor, optional
        Where the chunks run (a ``ProcessPoolExecutor``, ``client.get_executor()`` of a Dask
        cluster whose workers have one thread each); in this process when omitted. The
        results are the same, bit for bit.
    chunk_size : int
        Runs per chunk (one mapped evaluation, one executor task).
    **options
        Every option of :func:`~auv_symbolic.simulate.simulate` (``rtol``, ``newton``, ``jit``,
        ``max_memory``, ...).

    Returns
    -------
    EnsembleResult

    Raises
    ------
    SimulationSetupError
        Before anything runs: an ensemble whose trajectories would need more memory than
        ``max_memory`` (the message gives the estimate and the options), a run past another
        work bound, an exosystem of another size or on other channels, bad options.
    ArgumentTypeError
        ``runs`` not a sequence of runs, ``chunk_size`` not a whole number.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> from auv_symbolic.examples import liu2022
    >>> runs = [EnsembleRun(w0=[a, a]) for a in (1.0, 2.0, 4.0)]
    >>> ens = simulate_ensemble(auv.LinearPlant(liu2022.model()), liu2022.design(), runs, t_end=5.0)
    >>> ens.std.shape == (3, ens.t.size), bool(ens.max[0] > 0)
    (True, True)
    """
    t0 = time.perf_counter()
    if isinstance(runs, (str, bytes, Mapping)) or not isinstance(runs, (Sequence, np.ndarray)):
        raise ArgumentTypeError(f"runs must be a sequence of EnsembleRun (or mappings), got {type(runs).__name__}")
    specs = [EnsembleRun.of(r) for r in runs]
    if not specs:
        raise SimulationSetupError("simulate_ensemble needs at least one run")
    chunk_size = whole_number(chunk_size, "chunk_size", 1, SimulationSetupError)
    sim = Simulator(plant, law, exosystem, t_end=t_end, h=h, stages=stages, **options)
    # the whole ensemble's memory, estimated before any run: every trajectory is kept
    first = sim.level(sim.h0).structure
    sim.limits.check_run(first, sim.t_end, n_steps_of(sim.t_end, sim.h0), len(sim.plant.output_names),
                         runs=len(specs))
    chunks = [specs[i:i + chunk_size] for i in range(0, len(specs), chunk_size)]
    builds = sim.builds  # with an executor, the workers build (or load) their own steps
    if executor is None:
        results = [r for chunk in chunks for r in _run_chunk(sim, chunk)]
    else:
        collect_garbage_under_lock()
        task = (sim.plant, law, exosystem, sim.t_end, h, stages, options)
        futures = [executor.submit(ensemble_chunk, task, chunk) for chunk in chunks]
        results = [r for part in results_in_order(futures) for r in part]
    results = [_as_result(r) for r in results]
    trajectories = tuple(r if isinstance(r, Trajectory) else None for r in results)
    errors = {i: r for i, r in enumerate(results) if isinstance(r, SimulationError)}
    failures = {i: str(r).splitlines()[0] for i, r in errors.items()}
    ok = [tr for tr in trajectories if tr is not None]
    if ok:
        warn_actuator_limits(sim.plant, sim.lw, _largest(ok))
    counters = {"runs": len(specs), "failed": len(failures), "chunk_size": chunk_size, "chunks": len(chunks),
                "executor": "local" if executor is None else type(executor).__name__,
                "builds": sim.builds if executor is None else builds,
                "wall_time": time.perf_counter() - t0,
                "h": [tr.h if tr is not None else None for tr in trajectories],
                "error_estimate": [None if tr is None or math.isnan(tr.error_estimate) else tr.error_estimate
                                   for tr in trajectories]}
    return _statistics(sim, trajectories, failures, errors, tuple(s.label for s in specs), counters)


def _run_chunk(sim: Simulator, chunk: list[EnsembleRun]) -> list:
    requests = [sim.request(r.w0, r.history, r.x0, r.exosystem) for r in chunk]
    with one_blas_thread:
        return run_requests(sim, requests, sim.t_end)


@one_thread_in_casadi  # a threaded executor (a Dask worker) runs chunks one at a time
def ensemble_chunk(task: tuple, chunk: list[EnsembleRun]) -> list:
    """One chunk of an ensemble in a worker (picklable in and out): trajectories, or failures as
    ``(message, t, x, trajectory)`` (an exception's keyword attributes do not survive pickling)."""
    plant, law, exosystem, t_end, h, stages, options = task
    sim = Simulator(plant, law, exosystem, t_end=t_end, h=h, stages=stages, **options)
    out = _run_chunk(sim, chunk)
    return [r if isinstance(r, Trajectory) else (str(r), r.t, r.x, r.trajectory) for r in out]


def _as_result(r):
    if isinstance(r, tuple):
        message, t, x, traj = r
        return SimulationError(message, t=t, x=x, trajectory=traj)
    return r


def _largest(trajectories: list[Trajectory]) -> Trajectory:
    """The run with the largest input deviation (the one a limit warning should speak of)."""
    return max(trajectories, key=lambda tr: float(np.max(np.abs(tr.u_dev))) if tr.u_dev.size else 0.0)


def _statistics(sim, trajectories, failures, errors, labels, counters) -> EnsembleResult:
    plant = sim.plant
    names = tuple(plant.state_names) + tuple(plant.input_names)
    R, S = len(trajectories), len(names)
    ok = [i for i, tr in enumerate(trajectories) if tr is not None]
    run_mean, run_std, run_max = (np.full((R, S), np.nan) for _ in range(3))
    if not ok:
        t = np.zeros(1)
        mean = std = np.full((S, 1), np.nan)
        return EnsembleResult(trajectories, failures, errors, labels, t, names, mean, std, run_mean, run_std,
                              run_max, np.full(S, np.nan), counters)
    coarse = max(trajectories[i].h for i in ok)
    T = min(int(round(trajectories[i].t[-1] / coarse)) for i in ok) + 1
    t = coarse * np.arange(T)
    stack = np.empty((len(ok), S, T))
    for j, i in enumerate(ok):
        tr = trajectories[i]
        r = int(round(coarse / tr.h))
        stack[j] = np.vstack([tr.x_dev, tr.u_dev])[:, ::r][:, :T]
    run_mean[ok] = stack.mean(axis=2)
    run_std[ok] = stack.std(axis=2)
    run_max[ok] = np.max(np.abs(stack), axis=2)
    mean = stack.mean(axis=0)
    std = stack.std(axis=0, ddof=1) if len(ok) > 1 else np.zeros_like(mean)
    return EnsembleResult(trajectories, failures, errors, labels, t, names, mean, std, run_mean, run_std,
                          run_max, run_max[ok].max(axis=0), counters)
