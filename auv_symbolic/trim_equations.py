"""The trim equations of a vehicle model for one kind of condition, built once symbolically.

The unknowns ``z`` are the states the condition leaves free and all inputs; the
parameters ``P = [speed, yaw_rate, pitch, depth, heading]`` (SI units: m/s,
rad/s, rad, m, rad) and the disturbance ``w`` enter as arguments, so one
:class:`TrimProblem` (compiled once per model and condition kind, cached on the
model) serves every speed, turn rate and depth. :mod:`auv_symbolic.trim` solves
them; the conditions and the meaning of each equation are documented there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ._model_cache import cached, sx_function
from .operating_point import TrimCondition

__all__ = ["TrimProblem", "trim_problem", "build_trim_problem", "trim_residual", "current_indices",
           "rotate_ned_to_body"]

# condition parameter vector P = [speed, yaw_rate, pitch, depth, heading]
P_NAMES = TrimCondition.parameter_names


@dataclass
class TrimProblem:
    """The trim equations ``F(z, P, w) = 0`` of one model and condition kind, their Jacobian in ``z``,
    the map from ``z`` to the trajectory's ``x, x_tau, u, xdot`` and the ipopt solvers made for them
    (``solvers``, filled by :mod:`auv_symbolic.trim`)."""
    kind: str
    free_states: list[int]
    n_inputs: int
    fixed: dict[int, int]            # state index -> parameter index
    equations: list[str]
    F: ca.Function                   # (z, P, w) -> residual
    J: ca.Function                   # (z, P, w) -> dF/dz
    assemble: ca.Function            # (z, P, w) -> (x, x_tau, u, xdot)
    state_names: tuple[str, ...] = ()
    solvers: dict = field(default_factory=dict)

    @property
    def n_free(self) -> int:
        return len(self.free_states) + self.n_inputs

    @property
    def n_eq(self) -> int:
        return len(self.equations)


def current_indices(model) -> list[int] | None:
    """Indices of the NED current components (current_n, current_e, current_d) in ``w``, or None."""
    names = tuple(model.disturbance_names)
    try:
        return [names.index(n) for n in ("current_n", "current_e", "current_d")]
    except ValueError:
        return None


def rotate_ned_to_body(phi, theta, psi, v):
    """R_zyx(phi, theta, psi)^T v (NED -> BODY)."""
    cphi, sphi, cth, sth, cpsi, spsi = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta), ca.cos(psi), ca.sin(psi)
    R = ca.vertcat(
        ca.horzcat(cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        ca.horzcat(spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        ca.horzcat(-sth, cth * sphi, cth * cphi),
    )
    return R.T @ v


def build_trim_problem(model, cond: TrimCondition) -> TrimProblem:
    """Build the trim equations of ``model`` for conditions of ``cond``'s kind (symbolic, uncached)."""
    f = sx_function(model)
    names = tuple(model.state_names)
    idx = {n: k for k, n in enumerate(names)}
    nx, nu, nw = len(names), int(model.n_inputs), int(model.n_disturbances)
    fixed = {idx["x_n"]: -1, idx["y_e"]: -1}
    fixed.update({idx[n]: p for n, p in cond.fixed_states().items()})
    free_states = [k for k in range(nx) if k not in fixed]
    growing = [idx[n] for n in cond.growing]
    rated = [k for k in range(nx) if k not in growing or names[k] in cond.rate_targets()]
    targets = {idx[n]: p for n, p in cond.rate_targets().items()}

    z = ca.SX.sym("z", len(free_states) + nu)
    P = ca.SX.sym("P", len(P_NAMES))
    w = ca.SX.sym("w", nw)
    xs = []
    for k in range(nx):
        if k in fixed:
            xs.append(P[fixed[k]] if fixed[k] >= 0 else ca.SX(0.0))
        else:
            xs.append(z[free_states.index(k)])
    x = ca.vertcat(*xs)
    u = z[len(free_states):]
    # x_tau = x*(-tau) on the trajectory. Growing-state rates: psi by the condition; the
    # positions by f itself, evaluated with the lagged heading (f never reads positions, so
    # the positions of x_tau used in that first evaluation do not matter)
    tau = model.tau
    x_tau = x
    if tau > 0.0:
        lag = ca.SX.zeros(nx)
        for k in growing:
            if k in targets:
                lag[k] = P[targets[k]]
        x_tau1 = x - tau * lag
        xdot1 = f(x, x_tau1, u, w)
        for k in growing:
            if k not in targets:
                lag[k] = xdot1[k]
        x_tau = x - tau * lag
    xdot = f(x, x_tau, u, w)
    grow_rate = ca.SX.zeros(nx)
    for k in growing:
        grow_rate[k] = P[targets[k]] if k in targets else xdot[k]
    res, eqs = [], []
    for k in rated:
        res.append(xdot[k] - (P[targets[k]] if k in targets else 0.0))
        eqs.append(f"d{names[k]}/dt" + (" - target" if k in targets else ""))
    cur = current_indices(model)
    vel = x[idx["u"]:idx["u"] + 3] if "u" in idx else x[6:9]
    if cur is not None:
        vc = ca.vertcat(*[w[i] for i in cur])
        vel = vel - rotate_ned_to_body(x[idx["phi"]], x[idx["theta"]], x[idx["psi"]], vc)
    res.append(ca.sqrt(ca.sumsqr(vel)) - P[0])
    eqs.append("speed")
    F = ca.vertcat(*res)
    xdot_traj = ca.SX.zeros(nx)
    for k in growing:
        xdot_traj[k] = grow_rate[k]
    return TrimProblem(
        kind=cond.kind, free_states=free_states, n_inputs=nu, fixed=fixed, equations=eqs,
        F=ca.Function("trim_residual", [z, P, w], [F]),
        J=ca.Function("trim_residual_jacobian", [z, P, w], [ca.jacobian(F, z)]),
        assemble=ca.Function("trim_assemble", [z, P, w], [x, x_tau, u, xdot, xdot_traj]),
        state_names=names,
    )


def trim_problem(model, cond: TrimCondition) -> TrimProblem:
    """The trim equations of ``model`` for ``cond``'s kind, built once per model (cached on it)."""
    return cached(model, ("trim_problem", cond.kind), lambda: build_trim_problem(model, cond))


def trim_residual(prob: TrimProblem, z, P, w) -> np.ndarray:
    """The residual ``F(z, P, w)`` of the trim equations as a flat float array (SI units)."""
    return np.asarray(prob.F(z, P, w), dtype=float).reshape(-1)
