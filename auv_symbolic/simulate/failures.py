"""What a failed or questionable run says: the domain bound it left, the actuator limits it passed.

A step whose converged stage values leave the plant's domain ends the run
with the domain's own message ("surge speed u = ... left the domain of the
nps_auv2 model (u >= ...)"); a step that fails numerically (a non-finite
state, a Newton solve that does not converge at any step size) is reported
with the bound its solution was heading out of, when the predictor of that
step (the last good step's collocation polynomial, extrapolated) is outside
the domain. A plant without saturation commanded beyond its model's
actuator limits is told once per run (:class:`~.base.ActuatorLimitWarning`).
"""

from __future__ import annotations

import warnings

import numpy as np

from .base import ActuatorLimitWarning
from .execution import Attempt
from .plants import NonlinearPlant
from .trajectory import Trajectory

__all__ = ["failure_message", "warn_actuator_limits"]


def failure_message(attempt: Attempt) -> str:
    """Why a run ended: the domain bound it left, or the numerical failure (and the bound its
    solution was heading out of, when the predictor of the failed step says so)."""
    if attempt.failure == "domain":
        return attempt.exit or "a stage value left the plant's domain"
    reason = attempt.failure
    if reason.startswith("Newton"):
        reason += f" after {attempt.iterations} {attempt.newton} Newton iterations"
    if attempt.exit is not None:
        return f"{reason}; the solution extrapolated from the last good step leaves the domain: {attempt.exit}"
    return reason


def warn_actuator_limits(plant, lw, traj: Trajectory) -> None:
    """One warning when a plant without saturation is commanded beyond its model's actuator limits."""
    if lw is None or not isinstance(plant, NonlinearPlant) or plant.saturation is not None:
        return
    limits = plant.actuator_limits
    if limits is None:
        return
    worst = []
    for j in lw.input_idx:
        u = traj.u[j]
        lo, hi = float(limits[0][j]), float(limits[1][j])
        over = np.maximum(u - hi, lo - u)
        k = int(np.argmax(over))
        if over[k] > 1e-12 * max(1.0, abs(hi), abs(lo)):
            bound = hi if u[k] > hi else lo
            ratio = f"{abs(u[k] / bound):.2g}x its limit" if bound else "beyond its limit"
            worst.append(f"{traj.input_names[j]} = {u[k]:.4g} at t = {traj.t[k]:g} s ({ratio} {bound:.4g})")
    if worst:
        warnings.warn(ActuatorLimitWarning(
            f"the law commands {'; '.join(worst)}, beyond the model's actuator limits, and the plant does not "
            "saturate: the run applies those values. Fix: NonlinearPlant(model, op, saturation=True) applies "
            "the model's limits"), stacklevel=4)
