"""Trim conditions and the trim solver.

A trim is a *trajectory*, not a point: at trim every velocity, rate and
attitude angle is constant, while the positions grow along the path. Which
states grow depends on the condition:

=================  ==========================  ===================================
condition          growing states              fixed at t = 0 (by the condition)
=================  ==========================  ===================================
``StraightLevel``  x_n, y_e                    x_n = y_e = 0, z_d = depth, psi = heading
``SteadyTurn``     x_n, y_e, psi               x_n = y_e = 0, z_d = depth, psi(0) = heading
``Dive``           x_n, y_e, z_d               x_n = y_e = 0, z_d(0) = depth, psi = heading, theta = pitch
=================  ==========================  ===================================

The trim equations are ``xdot_i = target_i`` for every state that does not
grow (target 0, except ``psi_dot = yaw_rate`` in a turn) plus the speed
``|nu_r| = speed`` (speed through the water: ``nu_r = nu - R(Theta)^T v_c``,
which is the ground speed when there is no current). The unknowns are the
states not fixed by the condition and all inputs. When the delayed state
``x_tau`` enters ``f``, it is evaluated on the trim trajectory,
``x_tau = x*(-tau) = x - tau * xdot*``: the delayed heading lags by
``tau * yaw_rate`` in a turn, and the delayed positions (which ``f`` never
reads) lag likewise.

Solvers
-------
* Square problem (as many unknowns as equations, e.g. REMUS 100 with
  delta_r, delta_s, n_rpm): CasADi ``rootfinder`` (Newton, exact Jacobian).
  The solution is then checked against the actuator limits.
* Under-determined problem (NPS AUV II: the stern plane and two bow planes
  can trade off against each other and against pitch): ipopt (CasADi
  ``nlpsol``) minimising the normalised fin effort ``sum (delta_i /
  delta_max_i)^2`` subject to the trim equations and the actuator bounds,
  followed by a minimum-norm Newton polish (``z -= pinv(J) F`` with the exact
  Jacobian) that brings the residual to round-off.
* If the square Newton solve does not converge, ipopt is tried as well.

A condition that cannot be met within the actuator limits raises
:class:`~auv_symbolic.errors.TrimError` naming the condition, the residual,
the actuator that limits it and the reachable limit of the condition's
parameter (found by a second ipopt solve that moves the speed, yaw rate or
pitch as close to the request as the bounds allow). ``trim`` never returns
``None`` or a point whose residual exceeds ``tol``.

Deviation coordinates
---------------------
``linearise(model, op)`` is about the trim trajectory ``x*(t)``:
``dx(t) = x(t) - x*(t)``, ``du = u - u*``, ``dw = w - w*``. For every state
except x_n and y_e in a turn, ``x*(t) = op.reference_state(t) = x + xdot t``
exactly. In a turn the horizontal position follows a circle (see
:func:`reference_trajectory`), and the NED rows of ``x_n_dot, y_e_dot`` rotate
with ``psi*(t)``: the linear model returned by ``linearise`` is then exact at
t = 0 and, for those two rows, time-varying afterwards; all other rows are
time-invariant along the whole turn. ``linearise(..., position_frame="path")``
expresses the horizontal position deviation in the frame that turns with the
trajectory, which makes the model exactly time-invariant (see
:mod:`auv_symbolic.linearise`).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ._callable_module import make_module_callable
from ._arrays import MODEL_MEMBERS, as_vector, positive_number, require_members
from ._casadi_lock import casadi_entry
from ._names import indices_of
from .errors import TrimError
from .operating_point import Dive, OperatingPoint, SteadyTurn, StraightLevel, TrimCondition
from .trim_equations import TrimProblem, current_indices, trim_problem, trim_residual

__all__ = ["StraightLevel", "SteadyTurn", "Dive", "trim", "reference_trajectory", "TrimCondition"]

#: residual tolerance of the trim equations (SI units: m/s^2, rad/s^2, m/s, rad/s)
DEFAULT_TOL = 1e-10
#: relative tolerance on actuator bounds (round-off of an active bound)
_BOUND_RTOL = 1e-9
# condition parameter vector P = [speed, yaw_rate, pitch, depth, heading]
_P_NAMES = TrimCondition.parameter_names


_UNITS = {"speed": "m/s", "yaw_rate": "rad/s", "pitch": "rad"}
#: ipopt endings whose point goes on to the polish if its residual is below 1e-6 ("search direction too
#: small": ipopt cannot improve a point that solves the equations, e.g. for an M of condition 1e8)
_IPOPT_DONE = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")


# --------------------------------------------------------------------------
# numerics
# --------------------------------------------------------------------------
def _scales(model, prob: TrimProblem, speed: float) -> np.ndarray:
    lo = np.asarray(model.input_lower, dtype=float)
    hi = np.asarray(model.input_upper, dtype=float)
    s_in = np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 1e-3)
    s_x = np.ones(len(prob.free_states))
    for j, k in enumerate(prob.free_states):
        if prob.state_names[k] in ("u", "v", "w"):
            s_x[j] = max(speed, 0.1)
    return np.concatenate([s_x, s_in])


def _propeller_index(model) -> int | None:
    names = tuple(model.input_names)
    for cand in ("n_rpm", "n"):
        if cand in names:
            return names.index(cand)
    return None


def _bracketed_root(f, a: float, b: float, fa: float, fb: float, xtol: float) -> float:
    """A root of ``f`` in ``[a, b]`` (``fa < 0 < fb``) to ``xtol``: regula falsi with the
    Illinois rule (superlinear, never leaves the bracket). Not scipy's brentq: importing
    scipy.optimize for it cost 0.4-0.8 s of a fresh process's first trim."""
    side = 0
    for _ in range(200):
        c = b - fb * (b - a) / (fb - fa)
        c = c if a < c < b else 0.5 * (a + b)
        fc = f(c)
        if fc == 0.0 or b - a < xtol:
            return c
        if fc < 0.0:  # the Illinois rule halves the value at the end that stays twice in a row
            a, fa, fb, side = c, fc, (0.5 * fb if side == -1 else fb), -1
        else:
            b, fb, fa, side = c, fc, (0.5 * fa if side == 1 else fa), 1
        if b - a < xtol:
            break
    return c


def _initial_guess(model, prob: TrimProblem, cond: TrimCondition, P, w) -> np.ndarray:
    names = prob.state_names
    x0 = np.zeros(len(names))
    x0[names.index("u")] = cond.speed
    if isinstance(cond, SteadyTurn):
        x0[names.index("r")] = cond.yaw_rate
    for k, p in prob.fixed.items():
        if p >= 0:
            x0[k] = P[p]
    lo = np.asarray(model.input_lower, dtype=float)
    hi = np.asarray(model.input_upper, dtype=float)
    u0 = np.clip(np.zeros(prob.n_inputs), lo, hi)
    ip = _propeller_index(model)
    if ip is not None:
        iu = names.index("u")

        def surge(n):
            uu = u0.copy()
            uu[ip] = n
            return float(model.xdot(x0, uu, w)[iu])

        a, b = max(lo[ip], 0.0), hi[ip]
        try:
            fa, fb = surge(a), surge(b)
            if fa < 0.0 < fb:
                u0[ip] = _bracketed_root(surge, a, b, fa, fb, 1e-9 * max(b, 1.0))
            else:
                u0[ip] = b if fb <= 0.0 else 0.5 * (a + b)
        except Exception:  # guess only; the solver decides
            u0[ip] = 0.5 * (a + b)
    return np.concatenate([x0[prob.free_states], u0])


def _newton(prob: TrimProblem, z0, P, w, max_iter: int = 60):
    solver = prob.solvers.get("newton")
    if solver is None:
        z = ca.SX.sym("z", prob.F.size1_in(0))
        Pw = ca.SX.sym("Pw", prob.F.size1_in(1) + prob.F.size1_in(2))
        nP = prob.F.size1_in(1)
        G = ca.Function("trim_G", [z, Pw], [prob.F(z, Pw[:nP], Pw[nP:])])
        solver = ca.rootfinder("trim_newton", "newton", G,
                               {"abstol": 1e-13, "abstolStep": 1e-15, "max_iter": max_iter,
                                "error_on_fail": False})
        prob.solvers["newton"] = solver
    try:
        z = np.asarray(solver(z0, np.concatenate([P, w])), dtype=float).reshape(-1)
    except RuntimeError:
        return None, {"success": False, "iter_count": max_iter}
    stats = dict(solver.stats())
    return z, {"success": bool(stats.get("success", False)), "iter_count": stats.get("iter_count")}


def _ipopt_solver(prob: TrimProblem, fin_mask: np.ndarray, with_parameter: bool):
    """ipopt in the scaled unknowns ``zeta = z / scale``, parameters ``[P, w, (moved parameter, requested
    value), scale]``: the speed-dependent scale is a parameter, so one solver serves every speed."""
    key = ("ipopt", with_parameter, tuple(fin_mask))
    solver = prob.solvers.get(key)
    if solver is not None:
        return solver
    nz = prob.n_free
    nP = prob.F.size1_in(1)
    nw = prob.F.size1_in(2)
    zeta = ca.SX.sym("zeta", nz + (1 if with_parameter else 0))
    par = ca.SX.sym("par", nP + nw + (2 if with_parameter else 0) + nz)
    z = zeta[:nz] * par[par.numel() - nz:]
    P = par[:nP]
    w = par[nP:nP + nw]
    if with_parameter:
        # par[-2] = index of the moved parameter (as float), par[-1] = requested value
        which = par[nP + nw]
        req = par[nP + nw + 1]
        s = zeta[nz]
        P = ca.vertcat(*[ca.if_else(which == j, s, P[j]) for j in range(nP)])
        objective = (s - req) ** 2 + 1e-6 * ca.sumsqr(zeta[:nz][np.flatnonzero(fin_mask).tolist()])
    else:
        fins = zeta[:nz][np.flatnonzero(fin_mask).tolist()] if fin_mask.any() else ca.SX(0.0)
        objective = ca.sumsqr(fins)
    g = prob.F(z, P, w)
    nlp = {"x": zeta, "p": par, "f": objective, "g": g}
    # show_eval_warnings: trial points outside the model's domain evaluate to NaN, which ipopt
    # handles (it backs off); CasADi would print one warning per evaluation (6348 lines for an
    # unreachable turn rate)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
            "ipopt.constr_viol_tol": 1e-12, "ipopt.max_iter": 300, "error_on_fail": False,
            "show_eval_warnings": False}
    solver = ca.nlpsol(f"trim_ipopt_{prob.kind}", "ipopt", nlp, opts)
    prob.solvers[key] = solver
    return solver


def _bounds(model, prob: TrimProblem, scale: np.ndarray):
    lo = np.full(prob.n_free, -np.inf)
    hi = np.full(prob.n_free, np.inf)
    for j, k in enumerate(prob.free_states):
        if prob.state_names[k] in ("phi", "theta"):
            lo[j], hi[j] = -1.4, 1.4
    nfs = len(prob.free_states)
    lo[nfs:] = np.asarray(model.input_lower, dtype=float)
    hi[nfs:] = np.asarray(model.input_upper, dtype=float)
    return lo / scale, hi / scale


def _polish(prob: TrimProblem, z, P, w, scale, iterations: int = 8) -> np.ndarray:
    """Minimum-norm Newton steps (in scaled variables) onto the solution manifold."""
    z = np.array(z, dtype=float)
    best, best_r = z.copy(), np.max(np.abs(trim_residual(prob, z, P, w)))
    for _ in range(iterations):
        F = trim_residual(prob, z, P, w)
        if np.max(np.abs(F)) < 1e-15:
            break
        J = np.asarray(prob.J(z, P, w), dtype=float) * scale[None, :]
        step, *_ = np.linalg.lstsq(J, F, rcond=None)
        z = z - step * scale
        r = np.max(np.abs(trim_residual(prob, z, P, w)))
        if r < best_r:
            best, best_r = z.copy(), r
        elif r > 10 * best_r:
            break
    return best


def _snap_zeros(prob: TrimProblem, z, P, w, scale, tol: float) -> np.ndarray:
    """Set unknowns below 1e-13 of their scale to exactly zero, if the residual allows.

    A symmetric trim (straight and level, no lateral forces) then has exactly
    zero lateral states and fins, so the lateral and longitudinal blocks of
    its Jacobian decouple exactly instead of to 1e-28.
    """
    small = (np.abs(z) < 1e-13 * scale) & (z != 0.0)
    if not small.any():
        return z
    snapped = np.where(small, 0.0, z)
    r0 = float(np.max(np.abs(trim_residual(prob, z, P, w))))
    r1 = float(np.max(np.abs(trim_residual(prob, snapped, P, w))))
    return snapped if r1 <= min(tol, max(10.0 * r0, 1e-14)) else z


def _fin_mask(model, prob: TrimProblem) -> np.ndarray:
    ip = _propeller_index(model)
    mask = np.zeros(prob.n_free, dtype=bool)
    nfs = len(prob.free_states)
    for j in range(prob.n_inputs):
        if j != ip:
            mask[nfs + j] = True
    return mask


def _bound_violations(model, u) -> list[tuple[str, float, float, str]]:
    lo = np.asarray(model.input_lower, dtype=float)
    hi = np.asarray(model.input_upper, dtype=float)
    out = []
    for j, name in enumerate(model.input_names):
        tol = _BOUND_RTOL * max(abs(lo[j]), abs(hi[j]), 1.0)
        if u[j] > hi[j] + tol:
            out.append((name, float(u[j]), float(hi[j]), "upper"))
        elif u[j] < lo[j] - tol:
            out.append((name, float(u[j]), float(lo[j]), "lower"))
    return out


def _level_start(model, prob: TrimProblem, z_failed, P) -> np.ndarray:
    """Straight and level at the condition's speed, fins at zero, the propeller of the failed attempt:
    a start on the reachable side when that attempt ended far outside (an unreachable turn rate
    leaves roll and pitch at wild values, from which ipopt may not come back)."""
    z = np.zeros(prob.n_free)
    z[list(prob.free_states).index(prob.state_names.index("u"))] = P[_P_NAMES.index("speed")]
    ip = _propeller_index(model)
    if ip is not None:
        z[len(prob.free_states) + ip] = z_failed[len(prob.free_states) + ip]
    return z


def _limit_search(model, prob: TrimProblem, cond: TrimCondition, P, w, z_start, scale, fin_mask,
                  fins_zero: bool = False):
    """Move the condition's parameter as close to the request as the bounds allow.

    ``fins_zero`` holds every fin at zero (the propeller-limited speed).
    """
    pname = cond.limit_parameter
    pj = _P_NAMES.index(pname)
    req = float(P[pj])
    solver = _ipopt_solver(prob, fin_mask, with_parameter=True)
    lo, hi = _bounds(model, prob, scale)
    if fins_zero:
        lo, hi = lo.copy(), hi.copy()
        zero_ok = fin_mask & (lo <= 0.0) & (hi >= 0.0)
        # a 1e-13 wide box, not lo == hi: CasADi would count fixed variables and warn
        # "overconstrained" (the lateral equations are satisfied by symmetry)
        lo[zero_ok] = -1e-13
        hi[zero_ok] = 1e-13
    s_lo, s_hi = (0.0, req) if req > 0 else (req, 0.0)
    if pname == "speed":
        s_lo = 1e-3
    best = None
    starts = [(z, f * req) for z in (z_start, _level_start(model, prob, z_start, P)) for f in (0.5, 0.9, 0.2)]
    for z0, s0 in starts:
        zeta0 = np.clip(np.asarray(z0, dtype=float) / scale, lo, hi)
        try:
            sol = solver(x0=np.append(zeta0, s0), p=np.concatenate([P, w, [pj, req], scale]),
                         lbx=np.append(lo, s_lo), ubx=np.append(hi, s_hi), lbg=0.0, ubg=0.0)
        except RuntimeError:
            continue
        zeta = np.asarray(sol["x"], dtype=float).reshape(-1)
        Ps = np.array(P, dtype=float)
        Ps[pj] = zeta[-1]
        r = np.max(np.abs(trim_residual(prob, zeta[:-1] * scale, Ps, w)))
        if r < 1e-6 and (best is None or abs(zeta[-1] - req) < abs(best[0] - req)):
            best = (float(zeta[-1]), zeta[:-1] * scale)
    if best is None:
        return None
    s, z = best
    u = z[len(prob.free_states):]
    lo_u = np.asarray(model.input_lower, dtype=float)
    hi_u = np.asarray(model.input_upper, dtype=float)
    active = []
    for j, name in enumerate(model.input_names):
        span = hi_u[j] - lo_u[j]
        if abs(u[j] - hi_u[j]) < 1e-5 * span:
            active.append(f"{name} at its upper limit {hi_u[j]:g}")
        elif abs(u[j] - lo_u[j]) < 1e-5 * span:
            active.append(f"{name} at its lower limit {lo_u[j]:g}")
    return {"parameter": pname, "value": s, "active": active, "z": z}


def _fail(model, prob, cond, P, w, z_try, scale, fin_mask, reason: str, residual: float) -> TrimError:
    limit = _limit_search(model, prob, cond, P, w, z_try, scale, fin_mask)
    msg = f"{cond!r} cannot be trimmed for {getattr(model, 'name', 'the model')}: {reason}"
    msg += (f"; residual of the best attempt {residual:.3g}" if math.isfinite(residual)
            else "; the solver diverged (residual not finite)")
    if limit is not None:
        unit = _UNITS.get(limit["parameter"], "")
        active = ", ".join(limit["active"]) or "no actuator at a limit (equations cease to have a solution)"
        msg += (f". Reachable limit within the actuator limits: {limit['parameter']} = "
                f"{limit['value']:.6g} {unit} ({active})")
        if limit["parameter"] == "speed" and fin_mask.any():
            plain = _limit_search(model, prob, cond, P, w, z_try, scale, fin_mask, fins_zero=True)
            if plain is not None and abs(plain["value"] - limit["value"]) > 1e-9:
                active0 = ", ".join(plain["active"]) or "no actuator at a limit"
                msg += (f"; with the fins at zero: speed = {plain['value']:.6g} {unit} ({active0})")
    else:
        msg += ". No trim within the actuator limits was found near this condition"
    msg += ". Ask for less, or change the vehicle's actuator limits."
    return TrimError(msg)


def _as_disturbance(model, w) -> np.ndarray:
    names = tuple(model.disturbance_names)
    if w is None:
        return np.zeros(len(names))
    if isinstance(w, Mapping):
        out = np.zeros(len(names))
        for name, value in w.items():
            out[indices_of([name], names, "disturbance")[0]] = as_vector(value, f"trim: w[{name!r}]", 1)[0]
        w = out
    return as_vector(w, f"trim: w (one value per disturbance channel: {', '.join(names)})", len(names))


@casadi_entry
def trim(model, condition: TrimCondition, *, w=None, tol: float = DEFAULT_TOL) -> OperatingPoint:
    """Trim ``model`` at ``condition``: the inputs and states of a steady motion.

    Parameters
    ----------
    model : VehicleModel
        From :func:`auv_symbolic.build_model` (anything with the same
        model interface: ``f``, names, ``input_lower/upper``, ``tau``, ``model_id``).
    condition : StraightLevel, SteadyTurn or Dive
    w : (9,) array_like or mapping, optional
        Constant disturbance (external body forces N, N m; NED current m/s),
        zeros by default; a mapping gives channels by name.
    tol : float
        Largest acceptable residual of the trim equations (m/s^2, rad/s^2, m/s).

    Returns
    -------
    OperatingPoint
        ``x`` at t = 0, ``u``, ``w``, ``xdot`` (the trajectory's rates, zero
        except for the growing states), ``residual``, ``status``,
        ``growing_states``, and ``info`` (solver, iterations, x_tau, turn
        radius, ...).

    Raises
    ------
    TrimError
        A bad condition, or one that cannot be met within the actuator limits
        (the message names the limiting actuator and the reachable limit).

    Examples
    --------
    >>> op = auv.trim(model, auv.StraightLevel(speed=1.5))             # doctest: +SKIP
    >>> op.u                                                       # doctest: +SKIP
    """
    require_members(model, MODEL_MEMBERS, "trim: model", "a VehicleModel",
                    "model = auv.build_model('nps_auv2'), then auv.trim(model, condition)")
    if not isinstance(condition, TrimCondition):
        raise TrimError(f"trim: condition must be StraightLevel, SteadyTurn or Dive, got {condition!r}")
    w = _as_disturbance(model, w)
    tol = positive_number(tol, "trim: tol (residual bound)")
    cur = current_indices(model)
    if isinstance(condition, SteadyTurn) and cur is not None and np.any(w[cur[:2]] != 0.0):
        raise TrimError(f"{condition!r}: a horizontal current makes a turn unsteady (the body-frame "
                        "current rotates with the heading), so there is no trim; set current_n = "
                        "current_e = 0 or trim straight-level.")
    prob = trim_problem(model, condition)
    P = condition.parameters()
    scale = _scales(model, prob, condition.speed)
    fin_mask = _fin_mask(model, prob)
    z0 = _initial_guess(model, prob, condition, P, w)
    attempts = []
    z = None
    solver_name = ""
    iterations = None
    if prob.n_free == prob.n_eq:
        zn, st = _newton(prob, z0, P, w)
        attempts.append(("newton", st))
        if zn is not None and np.all(np.isfinite(zn)):
            rn = np.max(np.abs(trim_residual(prob, zn, P, w)))
            if st["success"] or rn <= tol:
                z, solver_name, iterations = zn, "rootfinder (newton)", st["iter_count"]
    elif prob.n_free < prob.n_eq:
        raise TrimError(f"{condition!r}: {prob.n_eq} trim equations but only {prob.n_free} unknowns "
                        f"for {getattr(model, 'name', 'this model')}; the condition over-constrains it.")
    viol = _bound_violations(model, z[len(prob.free_states):]) if z is not None else []
    if viol:
        reason = "; ".join(f"it needs {n} = {v:.6g}, beyond its {side} limit {b:g}" for n, v, b, side in viol)
        rn = float(np.max(np.abs(trim_residual(prob, z, P, w))))
        raise _fail(model, prob, condition, P, w, z, scale, fin_mask, reason, rn)
    if z is None:
        solver = _ipopt_solver(prob, fin_mask, with_parameter=False)
        lo, hi = _bounds(model, prob, scale)
        sol = solver(x0=np.clip(z0 / scale, lo, hi), p=np.r_[P, w, scale], lbx=lo, ubx=hi, lbg=0.0, ubg=0.0)
        st = dict(solver.stats())
        attempts.append(("ipopt", {"success": st.get("success"), "return_status": st.get("return_status"),
                                   "iter_count": st.get("iter_count")}))
        zi = np.asarray(sol["x"], dtype=float).reshape(-1) * scale
        ri = float(np.max(np.abs(trim_residual(prob, zi, P, w))))
        ok = st.get("return_status") in _IPOPT_DONE and ri < 1e-6
        if not ok:
            raise _fail(model, prob, condition, P, w, zi, scale, fin_mask,
                        f"ipopt ended with {st.get('return_status')} within the actuator limits", ri)
        z = _polish(prob, zi, P, w, scale)
        solver_name, iterations = "ipopt + min-norm Newton polish", st.get("iter_count")
        viol = _bound_violations(model, z[len(prob.free_states):])
        if viol:
            reason = "; ".join(f"{n} = {v:.6g} beyond its {side} limit {b:g}" for n, v, b, side in viol)
            raise _fail(model, prob, condition, P, w, z, scale, fin_mask, reason, ri)
    z = _snap_zeros(prob, z, P, w, scale, tol)
    residual_vec = trim_residual(prob, z, P, w)
    residual = float(np.max(np.abs(residual_vec)))
    if not residual <= tol:
        raise _fail(model, prob, condition, P, w, z, scale, fin_mask,
                    f"the solver stopped at residual {residual:.3g} > tol {tol:g}", residual)
    x, x_tau, u, xdot_model, xdot_traj = (np.asarray(v, dtype=float).reshape(-1)
                                          for v in prob.assemble(z, P, w))
    names = prob.state_names
    iu = names.index("u")
    if x[iu] <= 0.0:
        raise TrimError(f"{condition!r}: the solver converged to a point with u = {x[iu]:.4g} m/s <= 0 "
                        "(backwards); no forward trim found.")
    for angle in ("phi", "theta"):
        value = x[names.index(angle)]
        if abs(value) >= 0.5 * math.pi:
            raise TrimError(f"{condition!r}: the solver converged to {angle} = {value:.4g} rad, beyond "
                            "+-90 deg (an inverted or singular attitude); no usable trim found.")
    info: dict[str, Any] = {
        "solver": solver_name, "iterations": iterations, "attempts": attempts,
        "equations": list(prob.equations), "residuals": residual_vec.tolist(),
        "unknowns": [names[k] for k in prob.free_states] + list(model.input_names),
        "x_tau": x_tau.tolist(), "tau": model.tau,
        "xdot_model": xdot_model.tolist(), "tol": tol,
    }
    if isinstance(condition, SteadyTurn):
        vh = math.hypot(xdot_traj[names.index("x_n")], xdot_traj[names.index("y_e")])
        info["turn_radius"] = vh / abs(condition.yaw_rate)
        info["horizontal_speed"] = vh
    if isinstance(condition, Dive):
        info["flight_path_angle"] = math.atan2(-xdot_traj[names.index("z_d")],
                                               math.hypot(xdot_traj[names.index("x_n")],
                                                          xdot_traj[names.index("y_e")]))
    return OperatingPoint(
        x=x, u=u, w=w, xdot=xdot_traj, condition=condition, residual=residual,
        status=f"solved: {solver_name}", model_id=str(getattr(model, "model_id", "")),
        state_names=names, input_names=tuple(model.input_names),
        disturbance_names=tuple(model.disturbance_names),
        growing_states=tuple(condition.growing), info=info,
    )


def reference_trajectory(op: OperatingPoint, t) -> np.ndarray:
    """The exact trim trajectory ``x*(t)``, the circle of a turn included
    (:meth:`OperatingPoint.reference_state`, kept under this name).

    Parameters
    ----------
    op : OperatingPoint
        A trim (:func:`trim`).
    t : float or (M,) array_like
        Times (s) from the trim's start.

    Returns
    -------
    (n,) or (n, M) ndarray
        The states on the trim trajectory at those times (SI units, NED positions).
    """
    return op.reference_state(t)

# `auv_symbolic.trim` is the module and, called, the function (see _callable_module)
make_module_callable(__name__)
