"""The step size of each run, chosen from the tolerance; its error estimated; many runs at once.

:func:`run_requests` is what :meth:`Simulator.run` (one run) and
:func:`~auv_symbolic.simulate.simulate_ensemble` (many) do: for every run it
tries the candidate steps in turn (module docstring of :mod:`.driver`), with
all the runs still open at a step evaluated together (one mapped call per
chunk, one matrix product per chunk for a linear loop), so an ensemble gives
each run exactly what a separate :func:`~auv_symbolic.simulate.simulate`
call would. Every run ends as a :class:`Trajectory` or a
:class:`~auv_symbolic.errors.SimulationError` (raised by the caller for one run,
kept for an ensemble).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import SimulationError
from .base import SimulationSetupError
from .closed_loop import ExoWiring
from .execution import Attempt, assemble, run_start
from .failures import failure_message
from .history import History
from .trajectory import Trajectory

__all__ = ["Request", "run_requests", "ESTIMATE_ORDER", "MAX_REFINEMENTS", "n_steps_of"]

#: the convergence order the error estimate assumes (see :mod:`.driver`)
ESTIMATE_ORDER = 2
#: halvings of the first candidate step the selection tries at most
MAX_REFINEMENTS = 5


@dataclass(eq=False)
class Request:
    """One run to make: its history, exosystem state and wiring, optional jump ``x0``, its commands."""

    hist: History
    w0: np.ndarray
    x0: np.ndarray | None
    ew: ExoWiring
    commands: Any = None  # a commands.CommandWiring
    h_tried: list = field(default_factory=list)
    steps_run: int = 0


def n_steps_of(t_end: float, h: float) -> int:
    """Steps of a run: ``ceil(t_end / h)`` (at least one)."""
    return max(1, math.ceil(t_end / h - 1e-9))


def run_requests(sim, requests: list[Request], t_end: float) -> list[Trajectory | SimulationError]:
    """Each request's trajectory (or the error that ended it), the step chosen per run."""
    calls = _CallCounters(sim)
    if sim.h_fixed is not None:
        return _run_fixed(sim, requests, t_end, calls)
    return _run_selected(sim, requests, t_end, calls)


class _CallCounters:
    """What this call built, for every trajectory it returns (the simulator's constructor included once)."""

    def __init__(self, sim):
        self.sim = sim
        self.builds, self.build_time, self.compile_time = sim.take_unreported()

    def attempt(self, h: float, reqs: list[Request], t_end: float, estimator: bool = False) -> list[Attempt]:
        """The runs ``reqs`` at step ``h``; an ``estimator`` run (for the error estimate only) tries
        the first Newton variant alone: where it fails there is no estimate, not another build."""
        sim = self.sim
        level = sim.level(h)
        K = n_steps_of(t_end, h)
        sim.limits.check_run(level.structure, t_end, K, len(sim.plant.output_names), runs=len(reqs))
        before = (level.builds, level.build_time, level.compile_time)
        starts = [(run_start(sim.plant, level.structure, sim.tab, r.hist, r.w0, r.x0, r.commands, K), r.ew)
                  for r in reqs]
        chain = sim.chain[:1] if estimator else sim.chain
        attempts = level.attempt_many(starts, K, chain, sim.iterations, sim.newton_tol)
        added = sim.account(level, before)
        self.builds += added[0]
        self.build_time += added[1]
        self.compile_time += added[2]
        for r, a in zip(reqs, attempts):
            r.h_tried.append(h)
            r.steps_run += a.n_steps * max(1, len(a.tried))
        return attempts

    def counters(self, req: Request) -> dict:
        return {"builds": self.builds, "build_time": self.build_time, "compile_time": self.compile_time,
                "steps_run": req.steps_run, "h_tried": list(req.h_tried)}


def _run_fixed(sim, requests, t_end, calls) -> list:
    results: list[Any] = [None] * len(requests)
    accepted: dict[int, tuple[Attempt, int]] = {}
    pending = list(range(len(requests)))
    h = sim.h_fixed
    for reduction in range(sim.max_step_reductions + 1):
        attempts = calls.attempt(h, [requests[r] for r in pending], t_end)
        still = []
        for r, a in zip(pending, attempts):
            if a.failure is None:
                accepted[r] = (a, reduction)
            elif a.final or reduction == sim.max_step_reductions:
                results[r] = _error(sim, a, failure_message(a), calls, requests[r])
            else:
                still.append(r)
        pending = still
        if not pending:
            break
        h = h / 2.0
    # the error estimate: each accepted run once more at 2 h (h / 2 where 2 h does not divide the delays)
    by_h: dict[float, list[int]] = {}
    for r, (a, _) in accepted.items():
        by_h.setdefault(a.level.structure.h, []).append(r)
    estimates = {r: (math.nan, {}) for r in accepted}
    if sim.estimate_error:
        for h_run, members in by_h.items():
            other = 2.0 * h_run if sim.admissible(2.0 * h_run) else h_run / 2.0
            try:
                checks = calls.attempt(other, [requests[r] for r in members], t_end, estimator=True)
            except SimulationSetupError:  # the other step would pass a work bound: no estimate
                continue
            for r, check in zip(members, checks):
                if check.failure is None:
                    a = accepted[r][0]
                    fine, coarse = (a, check) if other > h_run else (check, a)
                    diff = max_difference(fine, coarse)
                    # of the finer run: diff / (2^p - 1); of the coarser one (ours, when other = h / 2): 2^p times that
                    scale = 1.0 if other > h_run else 2 ** ESTIMATE_ORDER
                    estimates[r] = (diff / (2 ** ESTIMATE_ORDER - 1) * scale, {"error_estimate_h": other})
    for r, (a, reduction) in accepted.items():
        estimate, extra = estimates[r]
        results[r] = _finish(sim, a, estimate, {**extra, "step_reductions": reduction}, calls, requests[r])
    return results


def _run_selected(sim, requests, t_end, calls) -> list:
    R = len(requests)
    results: list[Any] = [None] * R
    previous: list[Attempt | None] = [None] * R
    best: list[tuple | None] = [None] * R
    last_failure: list[Attempt | None] = [None] * R
    if sim.estimate_error and sim.admissible(2.0 * sim.h0):
        try:
            for r, a in enumerate(calls.attempt(2.0 * sim.h0, requests, t_end, estimator=True)):
                previous[r] = a if a.failure is None else None
        except SimulationSetupError:  # the estimator's run would pass a work bound: compare candidates only
            pass
    pending = list(range(R))
    for j in range(MAX_REFINEMENTS + 1):
        h = sim.h0 / 2 ** j
        try:
            attempts = calls.attempt(h, [requests[r] for r in pending], t_end)
        except SimulationSetupError as exc:
            if j == 0 or all(best[r] is None for r in pending):
                raise
            note = str(exc).split(". Fix")[0]
            for r in pending:
                results[r] = _give_up(sim, r, best, previous, last_failure, calls, requests, note)
            return results
        still = []
        for r, a in zip(pending, attempts):
            if a.failure is not None and a.final:  # left the domain: no other step does better
                results[r] = _error(sim, a, failure_message(a), calls, requests[r])
                continue
            if a.failure is not None:
                last_failure[r], previous[r] = a, None
                still.append(r)
                continue
            if not sim.estimate_error:
                results[r] = _finish(sim, a, math.nan, {}, calls, requests[r])
                continue
            if previous[r] is not None:
                estimate = max_difference(a, previous[r]) / (2 ** ESTIMATE_ORDER - 1)
                extra = {"error_estimate_h": previous[r].level.structure.h}
                best[r] = (a, estimate, extra)
                if estimate <= tolerance(sim, a):
                    results[r] = _finish(sim, a, estimate, extra, calls, requests[r])
                    continue
            previous[r] = a
            still.append(r)
        pending = still
        if not pending:
            return results
    for r in pending:
        results[r] = _give_up(sim, r, best, previous, last_failure, calls, requests,
                              f"{MAX_REFINEMENTS} halvings of h")
    return results


def _give_up(sim, r, best, previous, last_failure, calls, requests, note):
    """The best a run reached when the selection stops before the tolerance."""
    if best[r] is not None:
        a, estimate, extra = best[r]
        return _finish(sim, a, estimate, {**extra, "tolerance_met": False}, calls, requests[r], note)
    if previous[r] is not None:  # one successful run only: no estimate
        return _finish(sim, previous[r], math.nan, {}, calls, requests[r])
    a = last_failure[r]
    return _error(sim, a, failure_message(a), calls, requests[r])


def tolerance(sim, attempt: Attempt) -> float:
    """``rtol * max |x_dev| + atol`` over the run (the states at the grid)."""
    n, K = sim.plant.n_states, attempt.n_ok
    Z = attempt.outputs.Z[:K, -1, :n]
    scale = max(float(np.max(np.abs(Z))) if Z.size else 0.0, float(np.max(np.abs(attempt.start.z0[:n]))))
    return sim.rtol * scale + sim.atol


def max_difference(fine: Attempt, coarse: Attempt) -> float:
    """max |x_fine - x_coarse| over the coarse grid (every r-th fine point), plant states."""
    r = int(round(coarse.level.structure.h / fine.level.structure.h))
    n = fine.level.structure.n_x
    xf = np.vstack([fine.start.z0[None, :n], fine.outputs.Z[:fine.n_ok, -1, :n]])[::r]
    xc = np.vstack([coarse.start.z0[None, :n], coarse.outputs.Z[:coarse.n_ok, -1, :n]])
    m = min(len(xf), len(xc))
    return float(np.max(np.abs(xf[:m] - xc[:m]))) if m else math.nan


def _finish(sim, attempt: Attempt, estimate: float, extra: dict, calls, req: Request,
            note: str | None = None) -> Trajectory:
    counters = {**calls.counters(req), "rtol": sim.rtol, "atol": sim.atol,
                "error_tolerance": tolerance(sim, attempt), "estimate_order": ESTIMATE_ORDER,
                "newton_tried": list(attempt.tried) or [attempt.newton], **extra}
    traj = assemble(attempt, counters, estimate)
    if not extra.get("tolerance_met", True):
        warnings.warn(f"simulate: the estimated error {estimate:.3g} is above the tolerance "
                      f"{counters['error_tolerance']:.3g} (rtol = {sim.rtol:g}) at h = {attempt.level.structure.h:g} s; "
                      f"the selection stopped at {note}. Fix: a looser rtol, or a finer h given explicitly (with "
                      "max_steps / max_memory raised)", stacklevel=4)
    return traj


def _error(sim, attempt: Attempt, reason: str, calls, req: Request) -> SimulationError:
    traj = assemble(attempt, calls.counters(req))
    h, k = attempt.level.structure.h, attempt.n_ok
    x_last = traj.x[:, -1]
    return SimulationError(
        f"simulation failed at t = {k * h:g} s (step {k} of {attempt.n_steps}, h = {h:g} s): {reason}; "
        f"state there {np.array2string(x_last, precision=4)}", t=k * h, x=x_last, trajectory=traj)
