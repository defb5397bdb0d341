"""The domain of a vehicle model: where its equations hold, per form.

Each form's right-hand side is defined (finite, continuous) on a set of states
and inputs that its equations fix; outside it the model returns NaN, infinity
or a jump, and a simulation ends in "a non-finite state". :func:`model_domain`
collects the bounds of a vehicle's forms into a :class:`ModelDomain`
(``model.domain``); ``model.xdot`` refuses points outside it with a
:class:`~auv_symbolic.errors.ModelDomainError` naming the bound, and
:func:`check_domain` is the same check for other callers (trim, linearise, the
simulator).

Bounds that are **enforced** (outside them the equations are undefined):

* every model: ``|theta| < 90 deg``. The Euler-angle rates T(Theta) divide by
  cos(theta) (Fossen eq. 2.29).
* ``propulsion.form = "healey_eta"`` (NPS AUV II), from
  eta = k n / (u + u_reg), Ct = c L^2 eta|eta| / 2,
  eps = -1 + sign(n) sign(u + u_reg) (sqrt(Ct + 1) - 1) / (sqrt(Ct1 + 1) - 1 + eps_reg),
  X_prop = r2 u_r^2 C_d0 (eta|eta| - 1), with the absolute surge u:

  - ``u >= u_min`` whenever the shaft turns (``n_rpm != 0``), u_min =
    max(1e6 u_reg, 1e-6 m/s) (1e-4 m/s for the shipped u_reg = 1e-10). For
    u < 0, eta has the sign opposite to n, so Ct < -1 and sqrt(Ct + 1) is NaN for
    every -k |n| / eta_rev < u < 0 (eta_rev below; -0.50 m/s at 1193 rpm);
    at u = 0 the regulariser makes eta = k n / 1e-10 finite and
    X_prop = r2 u_r^2 C_d0 eta|eta| = 0 (0 times a finite number), so a turning
    propeller gives no thrust, while for u >> u_reg the thrust is
    r2 C_d0 k^2 n^2 (u_r / u)^2 - r2 C_d0 u_r^2, continuous as u -> 0+ (the
    bollard thrust). u_reg changes eta by the factor u / (u + u_reg): below
    u_min by more than 1e-6. With the shaft stopped eta = 0 and the form
    holds at any u (the vehicle at rest included).
  - ``n_rpm >= -eta_rev (u + u_reg) / k`` (in rpm), eta_rev = sqrt(2 / (c L^2))
    (2.983 for NPS AUV II, -3561 rpm at 1.5 m/s): a shaft reversed faster makes
    Ct < -1 and sqrt(Ct + 1) NaN.

Bounds of **validity** (the equations are finite but the form's physics does
not hold; :meth:`ModelDomain.check` with ``validity=True``):

* ``healey_lienard`` hydrodynamics, ``polynomial`` and ``lift_fins`` control
  surfaces, ``fossen_mcd`` hull lift: relative surge ``u_r = u - u_c >= 0``
  (flow from ahead). The Healey damping rows r_k c u_r (v_r, w_r, p, q, r)
  change sign with u_r (damping becomes anti-damping); fin forces
  proportional to u_r^2 delta keep their sign when the flow reverses (a real
  fin's lift reverses); the hull lift's angle of attack atan2(w_r, u_r) has
  its branch cut on u_r < 0, where the lift jumps.

The REMUS 100 forms (``fossen_mcd``, ``wageningen``, ``lift_fins``, ``hoerner``)
are finite for every state and input: only the theta bound is enforced.

For the simulator (and linearise): ``domain.inside(x, u, w)`` is a CasADi
expression, 1 inside every enforced bound and 0 outside, for SX/MX symbols
(build it into the step Function, on each stage value: a few dozen flops) or
numbers; when it is 0, :meth:`ModelDomain.violation` gives the message, e.g.
"surge speed u = -0.2 m/s left the domain of the nps_auv2 model (u >= 0.0001
m/s while the shaft turns: ...)". ``domain.function`` is the underlying
``casadi.Function`` ``domain(x[12], u[p], w[9]) -> (margin[k], value[k],
limit[k])``: bound i holds when ``margin[i] > 0`` (``>= 0`` where
``domain.closed[i]``). ``VehicleModel.xdot`` evaluates the right-hand side and
``inside`` in one compiled call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ModelDomainError, ShapeError
from .._casadi_lock import casadi_entry
from ..vehicle import Vehicle
from . import kinematics as kin

__all__ = ["DomainBound", "ModelDomain", "model_domain", "check_domain"]

#: u_min = max(U_MIN_PER_REGULARISER * u_regulariser, U_MIN_FLOOR) for the healey_eta propeller
U_MIN_PER_REGULARISER = 1e6
U_MIN_FLOOR = 1e-6


@dataclass(frozen=True)
class DomainBound:
    """One bound of a model's domain.

    Attributes
    ----------
    name : str
        The quantity in words, e.g. ``"surge speed u"``.
    symbol, unit : str
        How the quantity and its bound are printed (``"u"``, ``"m/s"``).
    relation : str
        ``">="``, ``">"`` or ``"<"``: value relation limit inside the domain.
    condition : str
        When it applies (``"while the shaft turns"``), or ``""``.
    reason : str
        Why, from the form's equations.
    fix : str
        What to do about a violation.
    enforced : bool
        True: outside, the equations are undefined (NaN, inf, a jump) and
        ``xdot`` refuses the point. False: a bound of validity only.
    """

    name: str
    symbol: str
    unit: str
    relation: str
    condition: str
    reason: str
    fix: str
    enforced: bool = True

    @property
    def closed(self) -> bool:
        return self.relation == ">="

    def describe(self, limit: float | None = None) -> str:
        shown = "" if limit is None else f" {_fmt(limit)} {self.unit}".rstrip()
        cond = f" {self.condition}" if self.condition else ""
        return f"{self.symbol} {self.relation}{shown}{cond}: {self.reason}"

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "symbol": self.symbol, "unit": self.unit, "relation": self.relation,
                "condition": self.condition, "reason": self.reason, "enforced": self.enforced}


def _fmt(value: float) -> str:
    return f"{value:.4g}"


@dataclass(frozen=True, eq=False)
class ModelDomain:
    """The domain of one vehicle model (``model.domain``).

    Attributes
    ----------
    model_name : str
    bounds : tuple of DomainBound
    function : casadi.Function
        ``domain(x, u, w) -> (margin, value, limit)``, one entry per bound; see
        the module docstring.
    n_inputs : int

    Examples
    --------
    >>> from auv_symbolic import build_model
    >>> domain = build_model("nps_auv2").domain
    >>> x = [0, 0, 0, 0, 0, 0, -0.2, 0, 0, 0, 0, 0]
    >>> print(domain.violation(x, [0, 0, 0, 0, 1193.7]))  # doctest: +ELLIPSIS
    surge speed u = -0.2 m/s left the domain of the nps_auv2 model (u >= 0.0001 m/s while the shaft turns: ...
    """

    model_name: str
    bounds: tuple[DomainBound, ...]
    function: ca.Function
    n_inputs: int

    @property
    def closed(self) -> tuple[bool, ...]:
        return tuple(b.closed for b in self.bounds)

    @casadi_entry
    def inside(self, x, u, w, *, validity: bool = False):
        """1 where ``(x, u, w)`` is inside every enforced bound (and every bound with
        ``validity=True``), else 0: a CasADi expression of SX/MX symbols or numbers.

        One evaluation costs a few dozen flops: build it into a step Function and
        test it there, then call :meth:`violation` for the message.
        """
        margin = self.function(x, u, w)[0]
        ok = 1
        for i, b in enumerate(self.bounds):
            if b.enforced or validity:
                ok = ca.logic_and(ok, margin[i] >= 0 if b.closed else margin[i] > 0)
        return ok

    @casadi_entry
    def evaluate(self, x, u, w=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(margin, value, limit)``, each (k, N) for N points (columns of x, u, w)."""
        x, u, w = _columns(x, u, w, self.n_inputs)
        count = x.shape[1]
        fn = self.function if count == 1 else self.function.map(count)
        # a FunctionBuffer on numpy memory: no DM conversion (35 us for one point instead of 170 us);
        # an (N, size) C-ordered array is the (size, N) column-major matrix CasADi reads and writes
        buf, trigger = fn.buffer()
        args = [np.ascontiguousarray(a.T, dtype=float) for a in (x, u, w)]
        outs = [np.empty((count, len(self.bounds))) for _ in range(3)]
        for i, arr in enumerate(args):
            buf.set_arg(i, memoryview(arr))
        for i, arr in enumerate(outs):
            buf.set_res(i, memoryview(arr))
        trigger()
        return tuple(arr.T for arr in outs)

    def _failures(self, margin: np.ndarray, validity: bool) -> np.ndarray:
        closed = np.array(self.closed)[:, None]
        use = np.array([b.enforced or validity for b in self.bounds])[:, None]
        inside = np.where(closed, margin >= 0, margin > 0) | ~use
        return ~inside

    def violation(self, x, u, w=None, *, validity: bool = False) -> str | None:
        """The message for the first violated bound (first point, bound order), or None.

        ``validity=True`` also checks the bounds of validity.
        """
        margin, value, limit = self.evaluate(x, u, w)
        bad = self._failures(margin, validity)
        if not bad.any():
            return None
        points = np.flatnonzero(bad.any(axis=0))
        k = int(points[0])
        i = int(np.flatnonzero(bad[:, k])[0])
        where = f" at point {k} of {margin.shape[1]}" if margin.shape[1] > 1 else ""
        return self._message(i, value[i, k], limit[i, k], where)

    def _message(self, i: int, value: float, limit: float, where: str) -> str:
        b = self.bounds[i]
        extra = f" ({math.degrees(value):.4g} deg)" if b.unit == "rad" else ""
        return (f"{b.name} {b.symbol} = {_fmt(value)} {b.unit}{extra}{where} left the domain of the "
                f"{self.model_name} model ({b.describe(limit)}). Fix: {b.fix}")

    def check(self, x, u, w=None, *, validity: bool = False, what: str = "") -> None:
        """Raise :class:`ModelDomainError` for a point outside the domain (see :meth:`violation`)."""
        message = self.violation(x, u, w, validity=validity)
        if message is not None:
            raise ModelDomainError(f"{what}{': ' if what else ''}{message}")

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model_name, "bounds": [b.to_dict() for b in self.bounds]}

    def __repr__(self) -> str:
        return f"ModelDomain({self.model_name!r}, bounds={[b.symbol + ' ' + b.relation for b in self.bounds]})"


def _columns(x, u, w, n_inputs: int):
    try:
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        w = np.zeros(9) if w is None else np.asarray(w, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"the domain check needs numeric x, u, w ({exc})") from None
    count = max(a.shape[1] if a.ndim == 2 else 1 for a in (x, u, w))
    out = []
    for arr, size, name in ((x, 12, "x"), (u, n_inputs, "u"), (w, 9, "w")):
        if arr.ndim <= 1:
            if arr.size != size:
                raise ShapeError(f"{name} has {arr.size} entries, expected {size}")
            arr = np.repeat(arr.reshape(size, 1), count, axis=1)
        if arr.shape != (size, count):
            raise ShapeError(f"{name} has shape {arr.shape}, expected ({size},) or ({size}, {count})")
        out.append(arr)
    return out


# --------------------------------------------------------------------------------------
def _theta_bound(x):
    bound = DomainBound(
        "pitch angle", "|theta|", "rad", "<", "",
        "the Euler-angle rates T(Theta) divide by cos(theta)",
        "keep the pitch within +-90 deg (a law or saturation that stops the vehicle from looping)")
    theta = ca.fabs(x[4])
    return bound, ca.cos(x[4]), theta, ca.SX(math.pi / 2)


def _healey_eta_bounds(vehicle: Vehicle, x, u_sym, input_names):
    p = vehicle.section("propulsion")
    L = vehicle.derived["length"]
    k, reg = float(p["eta_gain"]), float(p["u_regulariser"])
    u_min = max(U_MIN_PER_REGULARISER * reg, U_MIN_FLOOR)
    eta_rev = math.sqrt(2.0 / (float(p["thrust_coefficient"]) * L ** 2))
    n_rpm = u_sym[input_names.index("n_rpm")]
    surge = x[6]
    forward = DomainBound(
        "surge speed", "u", "m/s", ">=", "while the shaft turns",
        "the Healey propeller's eta = k n / (u + u_reg) flips sign below u = 0, where sqrt(Ct + 1) is NaN "
        f"(for -{k:g} |n| / {eta_rev:.4g} < u < 0), and at u = 0 a turning propeller gives no thrust "
        "(X_prop = r2 u_r^2 C_d0 (eta|eta| - 1) with u_r = 0)",
        "keep the vehicle moving ahead while the propeller turns (n_rpm = 0 is allowed at any u), e.g. "
        "with a speed-holding law or actuator saturation that leaves thrust")
    m_forward = ca.if_else(n_rpm == 0, ca.inf, surge - u_min)
    rpm_per_rad_s = 60.0 / (2.0 * math.pi)
    limit_rpm = -eta_rev * (surge + reg) / k * rpm_per_rad_s
    reverse = DomainBound(
        "shaft speed", "n_rpm", "rpm", ">=", f"at this u (eta >= -{eta_rev:.4g})",
        "a shaft reversed faster makes Ct = c L^2 eta|eta| / 2 < -1 and sqrt(Ct + 1) NaN",
        "limit the reverse shaft speed (actuator saturation)")
    m_reverse = ca.if_else(surge + reg > 0, n_rpm - limit_rpm, ca.inf)
    return [(forward, m_forward, surge, ca.SX(u_min)), (reverse, m_reverse, n_rpm, limit_rpm)]


def _relative_surge_bound(vehicle: Vehicle, x, w):
    reasons = []
    if vehicle.section("hydrodynamics")["form"] == "healey_lienard":
        reasons.append("the Healey damping rows r_k c u_r (v_r, w_r, p, q, r) change sign with u_r")
    else:
        reasons.append("the hull lift's angle of attack atan2(w_r, u_r) has its branch cut on u_r < 0")
    reasons.append("fin forces proportional to u_r^2 delta keep their sign when the flow reverses")
    bound = DomainBound(
        "relative surge speed", "u_r", "m/s", ">=", "(flow from ahead)", "; ".join(reasons),
        "the form is for forward flight through the water: keep u above the current's surge component",
        enforced=False)
    u_r = x[6] - kin.body_current(x[0:6], w[6:9])[0]
    return bound, u_r, u_r, ca.SX(0.0)


def model_domain(vehicle: Vehicle, input_names: tuple[str, ...]) -> ModelDomain:
    """The :class:`ModelDomain` of a vehicle's forms (see the module docstring).

    Examples
    --------
    >>> from auv_symbolic import load_vehicle
    >>> [b.symbol for b in model_domain(load_vehicle("nps_auv2"), load_vehicle("nps_auv2").input_names).bounds]
    ['|theta|', 'u', 'n_rpm', 'u_r']
    """
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", len(input_names))
    w = ca.SX.sym("w", 9)
    entries = [_theta_bound(x)]
    if vehicle.section("propulsion")["form"] == "healey_eta":
        entries += _healey_eta_bounds(vehicle, x, u, input_names)
    entries.append(_relative_surge_bound(vehicle, x, w))
    bounds = tuple(e[0] for e in entries)
    margin = ca.vertcat(*(e[1] for e in entries))
    value = ca.vertcat(*(e[2] for e in entries))
    limit = ca.vertcat(*(e[3] for e in entries))
    fn = ca.Function("domain", [x, u, w], [margin, value, limit], ["x", "u", "w"], ["margin", "value", "limit"])
    return ModelDomain(model_name=vehicle.name, bounds=bounds, function=fn, n_inputs=len(input_names))


@casadi_entry
def check_domain(model, x, u, w=None, x_tau=None, *, validity: bool = False, what: str = "") -> None:
    """Raise :class:`~auv_symbolic.errors.ModelDomainError` if a point leaves ``model.domain``.

    Checks ``(x, u, w)`` and, when given, ``(x_tau, u, w)`` (a delayed term
    group evaluates the form at x_tau). Points may be columns, as for ``xdot``.

    Parameters
    ----------
    model : VehicleModel
    x, u, w, x_tau : array_like
        As for :meth:`VehicleModel.xdot`.
    validity : bool
        Also check the bounds of validity (relative surge u_r >= 0).
    what : str
        Prefix of the message (e.g. ``"linearise"``).

    Examples
    --------
    >>> from auv_symbolic import build_model
    >>> model = build_model("nps_auv2")
    >>> check_domain(model, [0, 0, 0, 0, 0.1, 0, 1.5, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1193.7])  # inside: None
    """
    model.domain.check(x, u, w, validity=validity, what=what)
    if x_tau is not None:
        model.domain.check(x_tau, u, w, validity=validity, what=(what + " (at x_tau)").strip())
