"""Sweeps over speed x delay x disturbance amplitude, serial or on any executor.

Each (speed, tau) cell is one design case (:func:`~.case.build_case`) whose
law is checked by simulating the linear and the nonlinear closed loop at every
amplitude. A cell is a plain function of a frozen :class:`~.case.CaseConfig`,
so it runs the same in this process, in a ``ProcessPoolExecutor`` or on a Dask
cluster (``client.get_executor()``), and gives the same numbers: the
computation is deterministic and nothing depends on where it runs.

Parallel speed comes from processes. CasADi is not thread-safe, so threads
of one process (a thread pool, a Dask worker with several threads) run the
cells one after another (see ``_casadi_lock``); give Dask workers one
thread each (``dask worker --nthreads 1``, as the local cluster of
``auv-symbolic sweep --executor dask`` does) and as many processes as cores.
"""

from __future__ import annotations

import itertools
import warnings
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from .._casadi_lock import collect_garbage_under_lock, one_thread_in_casadi, results_in_order
from ..compare import compare
from ..errors import ArgumentTypeError, ArgumentValueError, AuvSymbolicError
from ..simulate import collocation_step
from .case import MAX_STEP, CaseConfig, amplitude_runs, build_case, closed_loop_margin


@dataclass(frozen=True)
class SweepResult:
    """Stability margin and linear-vs-nonlinear error over a grid.

    Attributes
    ----------
    speeds : (ns,) ndarray
        Trim speeds (m/s).
    taus : (nt,) ndarray
        State delays (s).
    amplitudes : (na,) ndarray
        Scale factors of the wave state.
    margin : (ns, nt) ndarray
        Real part of the rightmost closed-loop root (1/s): the largest of
        ``Re eig(A - B K)`` and of the uncontrolled roots. Negative is stable.
        NaN where the design failed.
    error : (ns, nt, na) ndarray
        Largest relative difference between the nonlinear and the linear
        closed loop over the subsystem's states. NaN where a run failed.
    messages : dict
        ``"speed,tau[,amplitude]" -> message`` of every failed cell.
    base : CaseConfig, optional
        The case every cell varies (its speed, tau, step and amplitudes come from the grid).
    """

    speeds: np.ndarray
    taus: np.ndarray
    amplitudes: np.ndarray
    margin: np.ndarray
    error: np.ndarray
    messages: dict
    base: CaseConfig | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``config`` (the base case, when known) and the grid's arrays as lists."""
        head = {"config": self.base.to_dict()} if self.base is not None else {}
        return {**head, "speeds": self.speeds.tolist(), "taus": self.taus.tolist(),
                "amplitudes": self.amplitudes.tolist(), "margin": self.margin.tolist(),
                "error": self.error.tolist(), "messages": dict(self.messages)}


@dataclass(frozen=True)
class CellResult:
    """One cell of a sweep: its margin (1/s, NaN if the design failed), the error at each
    amplitude (NaN where the run failed) and ``stage -> message`` of every failure."""

    margin: float
    error: tuple[float, ...]
    messages: dict = field(default_factory=dict)


def _failure(exc: AuvSymbolicError) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"  # the whole message, on one line


@one_thread_in_casadi  # a threaded executor (a Dask worker) runs cells one at a time
def sweep_cell(config: CaseConfig) -> CellResult:
    """One (speed, tau) cell of the sweep (picklable in and out).

    Parameters
    ----------
    config : CaseConfig
        The cell's case; the loops are compared at each of ``config.amplitudes``.

    Returns
    -------
    CellResult
        A failed design or run is a message in the result, not an exception.
    """
    error = [float("nan")] * len(config.amplitudes)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an uncontrolled root near the axis shows in the margin itself
            case = build_case(config)
    except AuvSymbolicError as exc:
        return CellResult(float("nan"), tuple(error), {"design": _failure(exc)})
    messages = {}
    margin = closed_loop_margin(case.law, case.linear)
    # the cell's amplitudes share one closed loop: each plant's runs are one ensemble (one compiled step)
    try:
        lin_runs, nl_runs = (amplitude_runs(plant, case.law, case.waves, case.waves.w0, config.amplitudes,
                                            config.t_end, config.step)
                             for plant in (case.linear_plant(), case.nonlinear_plant()))
    except AuvSymbolicError as exc:
        return CellResult(margin, tuple(error), {"simulate": _failure(exc)})
    for k, (a, lin_traj, nl_traj) in enumerate(zip(config.amplitudes, lin_runs, nl_runs)):
        failed = next((r for r in (lin_traj, nl_traj) if isinstance(r, AuvSymbolicError)), None)
        if failed is not None:
            messages[f"{a:g}"] = _failure(failed)
            continue
        error[k] = compare(lin_traj, nl_traj, states=config.states, inputs=config.inputs).max_rel
    return CellResult(margin, tuple(error), messages)


def _grid(values, name: str) -> np.ndarray:
    try:
        out = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"{name} must be a sequence of numbers, got {values!r}") from None
    if out.size == 0 or not np.all(np.isfinite(out)) or np.any(out <= 0):
        raise ArgumentValueError(f"{name} must be positive finite numbers, got {out.tolist()}")
    return out


def run_sweep(base: CaseConfig, speeds: Sequence[float], taus: Sequence[float], amplitudes: Sequence[float],
              executor: Executor | None = None, max_step: float = MAX_STEP, progress: bool = True) -> SweepResult:
    """Stability margin and linear-vs-nonlinear error over speeds x delays x amplitudes.

    Parameters
    ----------
    base : CaseConfig
        Everything but speed, tau, step and amplitudes (those come from the grid).
    speeds : sequence of float
        Trim speeds (m/s), > 0.
    taus : sequence of float
        State delays (s), > 0.
    amplitudes : sequence of float
        Scale factors of the wave state, > 0.
    executor : concurrent.futures.Executor, optional
        Where the cells run (``ProcessPoolExecutor``, ``client.get_executor()``
        of a Dask cluster, ...); serial in this process when omitted. Cells
        that share a process run one at a time (CasADi is not thread-safe).
    max_step : float
        Upper bound of the collocation step (s); the step divides each tau.
    progress : bool
        tqdm progress over the cells.

    Returns
    -------
    SweepResult

    Raises
    ------
    ArgumentTypeError
        ``base`` no :class:`CaseConfig`, or a grid that holds no numbers.
    ArgumentValueError
        A grid that is empty or holds a value that is not finite and > 0.

    Examples
    --------
    >>> res = run_sweep(CaseConfig(t_end=10.0), [1.0, 1.5], [0.1, 0.2], [0.3, 1.0])  # doctest: +SKIP
    >>> res.margin.shape, res.error.shape                                             # doctest: +SKIP
    ((2, 2), (2, 2, 2))
    """
    from tqdm.auto import tqdm

    if not isinstance(base, CaseConfig):
        raise ArgumentTypeError(f"run_sweep needs a CaseConfig as base, got {type(base).__name__}. "
                                "Fix: run_sweep(CaseConfig(...), speeds, taus, amplitudes)")
    speeds, taus, amplitudes = (_grid(v, name) for v, name in
                                ((speeds, "speeds"), (taus, "taus"), (amplitudes, "amplitudes")))
    cells = list(itertools.product(range(speeds.size), range(taus.size)))
    configs = [replace(base, speed=float(speeds[i]), tau=float(taus[j]), step=collocation_step(float(taus[j]), max_step),
                       amplitudes=tuple(amplitudes.tolist())) for i, j in cells]
    if executor is None:
        results = [sweep_cell(c) for c in tqdm(configs, desc="sweep", unit="cell", disable=not progress)]
    else:
        collect_garbage_under_lock()
        futures = [executor.submit(sweep_cell, c) for c in configs]
        results = list(tqdm(results_in_order(futures), total=len(futures), desc="sweep", unit="cell",
                            disable=not progress))
    margin = np.full((speeds.size, taus.size), np.nan)
    error = np.full((speeds.size, taus.size, amplitudes.size), np.nan)
    messages = {}
    for (i, j), res in zip(cells, results):
        margin[i, j] = res.margin
        error[i, j] = res.error
        for key, message in res.messages.items():
            messages[f"{speeds[i]:g},{taus[j]:g},{key}"] = message
    return SweepResult(speeds, taus, amplitudes, margin, error, messages, base)
