"""Work bounded before it starts: step counts, delay windows and memory, estimated first.

A run of ``K = t_end / h`` steps whose delay spans ``N = tau / h`` of them
carries the whole window in every step (cost and memory grow with N) and
keeps every step's values (memory grows with K). Both are known before
anything is built, so a run that could not finish (``h = 1e-7``), could not
fit (``t_end = 1e9``) or would exhaust the memory building its step (a
1000 s delay at the default step) is refused at once with the number, the
limit and the option that changes it:

* ``max_steps`` (default :data:`MAX_STEPS`): steps of one run;
* ``max_delay_steps`` (default :data:`MAX_DELAY_STEPS`): steps in the longest delay;
* ``max_memory`` (bytes; default half the memory available when the run
  starts, :func:`available_memory`): what the run's arrays need, estimated
  from its sizes (:func:`run_bytes`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .._arrays import positive_number, whole_number
from .base import SimulationSetupError
from .closed_loop import LoopStructure

__all__ = ["MAX_STEPS", "MAX_DELAY_STEPS", "WorkLimits", "available_memory", "run_bytes"]

#: steps of one run, at most (by default): about a minute of a 12-state nonlinear loop
MAX_STEPS = 5_000_000
#: steps in the longest delay, at most (by default): every step carries the window
MAX_DELAY_STEPS = 4096


def available_memory() -> float:
    """Bytes of physical memory available now (Linux ``SC_AVPHYS_PAGES``), or 8 GB if unknown."""
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not every OS has them
        return 8e9


def run_bytes(st: LoopStructure, n_steps: int, n_outputs: int, runs: int = 1) -> float:
    """Bytes a run needs: its per-step outputs and Trajectory arrays, the window it carries.

    ``n_outputs`` is the plant's output count. The estimate counts every array a
    :class:`~.trajectory.Trajectory` keeps (grid values, stage blocks, inputs,
    disturbances, outputs) and the step outputs they are made from.
    """
    s, n, n_z, q = st.stages, st.n_x, st.n_z, st.stages + 1
    per_step = (s * n_z + st.m + s * st.p_l + st.n_l + 2  # step outputs
                + 3 * n + n_outputs + 2 * st.n_u + st.m + st.n_d + st.n_l  # grid arrays
                + q * n + q * n_z)  # blocks, and their copy while assembling
    window = 40.0 * st.acc_size  # the accumulators of a compiled chunk (or the linear propagator's window)
    return 8.0 * runs * (per_step * (n_steps + st.n_window + 1) + window)


@dataclass(frozen=True)
class WorkLimits:
    """The bounds a run is checked against before it starts (see the module docstring).

    Attributes
    ----------
    max_steps : int
    max_delay_steps : int
    max_memory : float or None
        Bytes; None: half of :func:`available_memory` at each check.
    """

    max_steps: int = MAX_STEPS
    max_delay_steps: int = MAX_DELAY_STEPS
    max_memory: float | None = None

    @classmethod
    def of(cls, max_steps=MAX_STEPS, max_delay_steps=MAX_DELAY_STEPS, max_memory=None) -> "WorkLimits":
        """Validated limits (``SimulationSetupError`` for values that are not whole and >= 1, or > 0)."""
        memory = None if max_memory is None else positive_number(max_memory, "max_memory (bytes)",
                                                                 SimulationSetupError)
        return cls(whole_number(max_steps, "max_steps", 1, SimulationSetupError),
                   whole_number(max_delay_steps, "max_delay_steps", 1, SimulationSetupError), memory)

    def check_delay(self, tau: float, h: float, n_delay: int, what: str) -> None:
        """Refuse a delay longer than ``max_delay_steps`` steps of ``h``."""
        if n_delay > self.max_delay_steps:
            raise SimulationSetupError(
                f"the {what} tau = {tau:g} s is {n_delay} steps of h = {h:g} s, above max_delay_steps = "
                f"{self.max_delay_steps} (every step carries the whole delay window: its cost and memory grow "
                f"with it). Fix: a coarser step (h = tau / N with a smaller N, or a larger max_step), a shorter "
                f"delay, or raise max_delay_steps=...")

    def check_run(self, st: LoopStructure, t_end: float, n_steps: int, n_outputs: int, runs: int = 1) -> None:
        """Refuse a run of more than ``max_steps`` steps, or one needing more than ``max_memory``."""
        if n_steps > self.max_steps:
            raise SimulationSetupError(
                f"t_end = {t_end:g} s at h = {st.h:g} s is {n_steps:.4g} steps, above max_steps = "
                f"{self.max_steps}. Fix: a shorter t_end, a coarser step (h or max_step), or raise "
                f"max_steps=...")
        need = run_bytes(st, n_steps, n_outputs, runs)
        limit = self.max_memory if self.max_memory is not None else 0.5 * available_memory()
        if need > limit:
            what = f"{runs} runs of " if runs > 1 else ""
            raise SimulationSetupError(
                f"{what}{n_steps:.4g} steps (t_end = {t_end:g} s at h = {st.h:g} s, {st.n_z} states, a window "
                f"of {st.n_window} steps) need about {_size(need)}, more than the {_size(limit)} allowed "
                f"(max_memory; by default half the memory available). Fix: a shorter t_end, a coarser step, "
                f"fewer runs at once (simulate_ensemble keeps every run), or raise max_memory=... (bytes)")


def _size(nbytes: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{math.ceil(nbytes)} bytes"
