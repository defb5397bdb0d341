"""Assembly of the symbolic 6-DOF model with state delay: :func:`build_model`.

x = [x_n, y_e, z_d, phi, theta, psi, u, v, w, p, q, r] (the package's state order, README "Conventions"),
u = actuator positions (rad) and shaft speed (rpm), w = [X_ext, Y_ext, Z_ext,
K_ext, M_ext, N_ext, current_n, current_e, current_d].

    eta_dot = J(eta) nu
    nu_dot  = M^-1 (tau_RB + tau_hyd + tau_cf + tau_fins + tau_prop - g(eta) + tau_ext)
              - omega x nu_c,       nu_c = R(Theta)^T v_c

Each term group of :data:`DELAY_TERMS` is evaluated with the state ``x_tau``
when it is named in the :class:`StateDelay`, and with ``x`` otherwise. A group
evaluated at ``x_tau`` takes every state it uses from ``x_tau`` (attitude, and
so the body current nu_c = R(Theta_tau)^T v_c, and velocities); actuator
positions u(t) and disturbances w(t) are never delayed. The current-frame term
-omega x nu_c belongs to the ``kinematics`` group (it is the rotation of the
body frame seen by a constant NED vector, the same kind of term as J(eta) nu).
"""

from __future__ import annotations

import difflib
import math
import time
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import casadi as ca
import numpy as np

from .._arrays import readonly
from .._casadi_lock import casadi_builder, casadi_entry
from .._names import DISTURBANCE_NAMES_6DOF, STATE_NAMES_6DOF
from ..errors import DelaySpecError, ModelDomainError, ShapeError
from ..vehicle import Vehicle, load_vehicle
from . import kinematics as kin
from .actuators import CONTROL_SURFACE_FORMS, PROPULSION_FORMS
from .domain import ModelDomain, check_domain, model_domain
from ..inertia import mass_properties
from .hydrodynamics import CROSSFLOW_FORMS, HYDRODYNAMICS_FORMS, Flow
from .restoring import restoring_vector
from .rigid_body import coriolis_force

__all__ = ["DELAY_TERMS", "StateDelay", "VehicleModel", "build_model", "check_domain"]

#: Term groups a :class:`StateDelay` may name (models/README.md, "Delay groups").
DELAY_TERMS: tuple[str, ...] = (
    "kinematics", "rigid_body", "hydrodynamics", "crossflow", "restoring", "control_surfaces", "propulsion",
)

_TERM_DOC = {
    "kinematics": "eta_dot = J(eta_tau) nu_tau and the current-frame term -omega_tau x nu_c(Theta_tau)",
    "rigid_body": "rigid-body Coriolis-centripetal force -C_RB(nu_r) nu_r",
    "hydrodynamics": "NPS: Healey polynomial rows without fins or eps; REMUS: -C_A nu_r - D nu_r + hull lift/drag",
    "crossflow": "strip-theory cross-flow drag",
    "restoring": "-g(eta_tau)",
    "control_surfaces": "fin forces: velocities from x_tau, fin angles u(t)",
    "propulsion": "propeller (and NPS eps rows): velocities from x_tau, shaft speed u(t)",
}


@dataclass(frozen=True)
class StateDelay:
    """A state delay tau (s) acting on the named term groups.

    Parameters
    ----------
    tau : float
        Delay in seconds, positive and finite.
    terms : tuple of str
        Names from :data:`DELAY_TERMS` (a single string is taken as one name).

    Raises
    ------
    DelaySpecError
        For an unknown term (the message lists the valid terms, with a
        did-you-mean) or a tau that is not positive and finite.

    Examples
    --------
    >>> StateDelay(0.1, ("restoring", "hydrodynamics")).terms
    ('restoring', 'hydrodynamics')
    """

    tau: float
    terms: tuple[str, ...]

    def __post_init__(self) -> None:
        tau = self.tau
        if isinstance(tau, bool) or not isinstance(tau, (int, float, np.integer, np.floating)):
            raise DelaySpecError(f"StateDelay tau must be a number of seconds, got {tau!r}. "
                                 "Fix: give a positive finite float, e.g. tau=0.1.")
        tau = float(tau)
        if not (math.isfinite(tau) and tau > 0):
            raise DelaySpecError(f"StateDelay tau must be positive and finite, got {tau!r}. "
                                 "Fix: give e.g. tau=0.1, or use delay=None for no delay.")
        terms = self.terms
        if isinstance(terms, str):
            terms = (terms,)
        try:
            terms = tuple(terms)
        except TypeError:
            raise DelaySpecError(f"StateDelay terms must be a tuple of names, got {self.terms!r}. "
                                 f"Fix: choose from {', '.join(DELAY_TERMS)}.") from None
        for term in terms:
            if term not in DELAY_TERMS:
                close = difflib.get_close_matches(str(term), DELAY_TERMS, n=1)
                hint = f" Did you mean {close[0]!r}?" if close else ""
                raise DelaySpecError(f"unknown delay term {term!r}.{hint} Valid terms: {', '.join(DELAY_TERMS)}.")
        unique = tuple(dict.fromkeys(terms))
        object.__setattr__(self, "tau", tau)
        object.__setattr__(self, "terms", unique)

    def to_dict(self) -> dict[str, Any]:
        return {"tau": self.tau, "terms": list(self.terms)}


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """The symbolic nonlinear 6-DOF model of one vehicle, with optional state delay.

    Attributes
    ----------
    f : casadi.Function
        ``f(x[12], x_tau[12], u[p], w[9]) -> xdot[12]``, named inputs and output.
    forces : casadi.Function
        ``forces(x, u, w)``: the generalised force of each term group at ``x``
        (undelayed), outputs named after the groups plus ``restoring`` (= -g),
        ``external``, ``current_rate`` and ``eta_dot``. For inspection and tests.
    vehicle : Vehicle
    delay : StateDelay or None
    state_names, input_names, disturbance_names : tuple of str
    input_lower, input_upper : ndarray
        Actuator limits (rad, rpm) from the file; not applied inside the model.
    model_id : str
        Unique to the vehicle parameters and the delay.
    domain : ModelDomain
        Where the equations hold (bounds on states and inputs, per form; see
        :mod:`auv_symbolic.dynamics.domain` and ``models/README.md``); ``xdot``
        refuses points outside it.
    build_seconds : float
        Wall time build_model took.
    """

    vehicle: Vehicle
    delay: StateDelay | None
    f: ca.Function
    forces: ca.Function
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    disturbance_names: tuple[str, ...]
    input_lower: np.ndarray
    input_upper: np.ndarray
    model_id: str
    domain: ModelDomain
    _checked: ca.Function = field(repr=False)
    _mass_matrix: np.ndarray = field(repr=False)
    _added_mass: np.ndarray = field(repr=False)
    info: Mapping[str, Any] = field(default_factory=dict, repr=False)
    build_seconds: float = 0.0

    @property
    def name(self) -> str:
        return self.vehicle.name

    @property
    def tau(self) -> float:
        """Delay (s); 0.0 without delay."""
        return self.delay.tau if self.delay is not None else 0.0

    @property
    def delayed_terms(self) -> tuple[str, ...]:
        return self.delay.terms if self.delay is not None else ()

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    @property
    def n_disturbances(self) -> int:
        return len(self.disturbance_names)

    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A, (6, 6), SI units (kg, kg m, kg m^2)."""
        return self._mass_matrix.copy()

    def added_mass(self) -> np.ndarray:
        """M_A, (6, 6)."""
        return self._added_mass.copy()

    @casadi_entry
    def xdot(self, x, u, w=None, x_tau=None) -> np.ndarray:
        """Numeric right-hand side.

        Parameters
        ----------
        x : (12,) or (12, N) array_like
            State (m, rad, m/s, rad/s); N columns evaluate N points at once.
        u : (n_inputs,) or (n_inputs, N) array_like
            Actuator positions (rad) and shaft speed (rpm).
        w : (9,) or (9, N) array_like, optional
            Disturbance (N, N m, m/s); zeros by default.
        x_tau : (12,) or (12, N) array_like, optional
            Delayed state x(t - tau); defaults to ``x``.

        Returns
        -------
        (12,) or (12, N) ndarray

        Raises
        ------
        ShapeError
            For arrays of the wrong size or with NaN/inf entries.
        ModelDomainError
            For a point outside ``self.domain`` (at x, and at x_tau when given),
            naming the bound, e.g. the NPS AUV II with the shaft turning and
            u < 1e-4 m/s, or for a right-hand side that is not finite there
            (``n_rpm = 1e200``, states of 1e308).

        Examples
        --------
        >>> model = build_model("remus100")
        >>> model.xdot([0, 0, 0, 0, 0, 0, 1.5, 0, 0, 0, 0, 0], [0, 0, 0]).shape
        (12,)
        """
        try:
            x = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"x must be numeric with {self.n_states} entries, got {x!r} ({exc})") from None
        columns = x.ndim == 2
        count = x.shape[1] if columns else 1
        if count == 0:
            raise ShapeError(f"x has shape {x.shape}: no points to evaluate")
        x = _points(x, "x", self.n_states, count)
        u = _points(u, "u", self.n_inputs, count)
        w = np.zeros((self.n_disturbances, count)) if w is None else _points(w, "w", self.n_disturbances, count)
        delayed = x_tau is not None
        x_tau = x if x_tau is None else _points(x_tau, "x_tau", self.n_states, count)
        f = self._checked if count == 1 else self._checked.map(count)
        out, inside_x, inside_tau = (np.asarray(v, dtype=float) for v in f(x, x_tau, u, w))
        if not (np.all(inside_x) and np.all(inside_tau)):  # name the bound (the slow path)
            check_domain(self, x, u, w, x_tau if delayed else None, what="xdot")
        if not np.all(np.isfinite(out)):
            raise ModelDomainError(self._not_finite(out, x, u, w, x_tau if delayed else None))
        return out if columns else out.reshape(-1)

    def _not_finite(self, out, x, u, w, x_tau) -> str:
        k = int(np.flatnonzero(~np.all(np.isfinite(out), axis=0))[0])
        names = [f"{n}_dot = {v:.4g}" for n, v in zip(self.state_names, out[:, k]) if not np.isfinite(v)]
        where = f" at point {k} of {out.shape[1]}" if out.shape[1] > 1 else ""
        largest = []
        for label, arr, names_ in (("x", x, self.state_names), ("u", u, self.input_names),
                                   ("w", w, self.disturbance_names), ("x_tau", x_tau, self.state_names)):
            if arr is not None:
                i = int(np.argmax(np.abs(arr[:, k])))
                largest.append(f"{names_[i]} = {arr[i, k]:.4g}")
        limits = ", ".join(f"{n} within +-{hi:g}" for n, hi in zip(self.input_names, self.input_upper))
        return (f"xdot: the right-hand side of the {self.name} model is not finite{where} "
                f"({', '.join(names[:4])}); the largest entries there: {', '.join(largest)}. Fix: keep the "
                f"states physical and the inputs near the actuator limits ({limits}).")

    def __reduce__(self):
        # rebuild from the vehicle and the delay (about 50 ms) instead of pickling SX graphs
        return (build_model, (self.vehicle, self.delay))

    def __repr__(self) -> str:
        return f"VehicleModel(name={self.name!r}, model_id={self.model_id!r}, tau={self.tau})"


def _points(value, name: str, size: int, count: int) -> np.ndarray:
    """(size, count) float array: a vector is one column, or repeated for count > 1."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be numeric with {size} entries, got {value!r} ({exc})") from None
    if arr.ndim <= 1:
        if arr.size != size:
            raise ShapeError(f"{name} has {arr.size} entries, expected {size}")
        arr = np.repeat(arr.reshape(size, 1), count, axis=1)
    if arr.ndim != 2 or arr.shape != (size, count):
        raise ShapeError(f"{name} has shape {arr.shape}, expected ({size},) or ({size}, {count})")
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ShapeError(f"{name} has a non-finite entry at {bad}: {arr[bad]}. Fix: pass finite values.")
    return arr


# --------------------------------------------------------------------------------------
def _flow(state, u_sym, input_names, current_ned) -> Flow:
    eta, nu = state[0:6], state[6:12]
    nu_c = kin.body_current(eta, current_ned)
    nu_r = ca.vertcat(nu[0:3] - nu_c, nu[3:6])
    inputs = {name: u_sym[i] for i, name in enumerate(input_names)}
    if "delta_bp" in inputs:
        inputs["delta_b"] = inputs["delta_bp"] + inputs["delta_bs"]
    return Flow(eta=eta, nu=nu, nu_c=nu_c, nu_r=nu_r, inputs=inputs)


class _Physics:
    """The vehicle's physics objects, chosen by the ``form`` keys of its file."""

    def __init__(self, vehicle: Vehicle):
        d = vehicle.derived
        self.vehicle = vehicle
        self.mass = d["mass"]
        self.r_g = np.array([d["x_g"], d["y_g"], d["z_g"]])
        self.r_b = np.array([d["x_b"], d["y_b"], d["z_b"]])
        self.W, self.B = d["W"], d["B"]
        inertia = mass_properties(vehicle)
        self.inertia_o = inertia.inertia_o
        self.mass_rb = inertia.mass_rb
        self.hydro = HYDRODYNAMICS_FORMS[vehicle.section("hydrodynamics")["form"]](vehicle, self.mass_rb)
        self.crossflow = CROSSFLOW_FORMS[vehicle.section("crossflow")["form"]]
        self.propeller = PROPULSION_FORMS[vehicle.section("propulsion")["form"]](vehicle)
        self.fins = CONTROL_SURFACE_FORMS[vehicle.section("control_surfaces")["form"]](vehicle)
        self.added_mass = inertia.added_mass
        self.mass_matrix = inertia.total

    def group(self, name: str, flow: Flow):
        """Generalised force (6-vector) of one term group; kinematics handled apart."""
        if name == "rigid_body":
            return coriolis_force(self.mass, self.r_g, self.inertia_o, flow.nu_r[0:3], flow.nu_r[3:6])
        if name == "hydrodynamics":
            return self.hydro.group_force("hydrodynamics", flow)
        if name == "crossflow":
            return self.crossflow(self.vehicle, flow)
        if name == "restoring":
            return -restoring_vector(flow.eta, self.W, self.B, self.r_g, self.r_b)
        if name == "control_surfaces":
            return self.fins.force(flow) + self.hydro.group_force("control_surfaces", flow)
        if name == "propulsion":
            eps = self.propeller.eps(flow) if self.hydro.uses_eps() else None
            return self.propeller.force(flow) + self.hydro.group_force("propulsion", flow, eps)
        raise KeyError(name)  # pragma: no cover


@casadi_builder
def build_model(vehicle: "Vehicle | str", delay: StateDelay | None = None) -> VehicleModel:
    """Build the symbolic model of a vehicle.

    Parameters
    ----------
    vehicle : Vehicle or str
        A :class:`Vehicle`, a vehicle name (``"nps_auv2"``, ``"remus100"``) or a path.
    delay : StateDelay, optional
        Term groups evaluated at ``x_tau``; None for no delay (``x_tau`` then has
        no effect on ``f``).

    Returns
    -------
    VehicleModel

    Raises
    ------
    ModelFileError, UnknownVehicleError
        For a bad vehicle file or name.
    DelaySpecError
        For a delay that is not a :class:`StateDelay`.

    Examples
    --------
    >>> model = build_model("nps_auv2", delay=StateDelay(0.1, ("restoring",)))
    >>> model.f.name_in()
    ['x', 'x_tau', 'u', 'w']
    """
    start = time.perf_counter()
    vehicle = load_vehicle(vehicle)
    if delay is not None and not isinstance(delay, StateDelay):
        raise DelaySpecError(f"delay must be a StateDelay or None, got {delay!r}. "
                             f"Fix: delay=StateDelay(tau=0.1, terms=('restoring',)); terms: {', '.join(DELAY_TERMS)}.")
    physics = _Physics(vehicle)
    input_names = vehicle.input_names
    x = ca.SX.sym("x", 12)
    x_tau = ca.SX.sym("x_tau", 12)
    u = ca.SX.sym("u", len(input_names))
    w = ca.SX.sym("w", 9)
    current = w[6:9]
    delayed = set(delay.terms) if delay is not None else set()
    flows = {"now": _flow(x, u, input_names, current)}
    if delayed:
        flows["tau"] = _flow(x_tau, u, input_names, current)

    # every term at x(t), built once: the outputs of `forces`, and the undelayed terms of f
    now = flows["now"]
    now_terms = {term: physics.group(term, now) for term in DELAY_TERMS[1:]}
    now_terms["kinematics"] = (kin.eta_dot(now.eta, now.nu), kin.body_current_rate(now.nu, now.nu_c))

    def term_value(term: str):
        if term not in delayed:
            return now_terms[term]
        late = flows["tau"]
        if term == "kinematics":
            return kin.eta_dot(late.eta, late.nu), kin.body_current_rate(late.nu, late.nu_c)
        return physics.group(term, late)

    tau_sum = w[0:6]
    for term in DELAY_TERMS[1:]:
        tau_sum = tau_sum + term_value(term)
    m_inv = np.linalg.inv(physics.mass_matrix)
    eta_dot, current_rate = term_value("kinematics")
    nu_dot = ca.DM(m_inv) @ tau_sum + current_rate
    xdot = ca.vertcat(eta_dot, nu_dot)
    f = ca.Function("f", [x, x_tau, u, w], [xdot], ["x", "x_tau", "u", "w"], ["xdot"])

    forces = ca.Function(
        "forces", [x, u, w],
        [*(now_terms[term] for term in DELAY_TERMS[1:]), w[0:6], now_terms["kinematics"][1],
         now_terms["kinematics"][0]],
        ["x", "u", "w"], [*DELAY_TERMS[1:], "external", "current_rate", "eta_dot"])

    domain = model_domain(vehicle, input_names)
    checked = ca.Function("xdot_checked", [x, x_tau, u, w], [xdot, domain.inside(x, u, w), domain.inside(x_tau, u, w)],
                          ["x", "x_tau", "u", "w"], ["xdot", "inside", "inside_tau"])

    act = vehicle.section("actuators")
    fin = math.radians(act["fin_limit_deg"])
    upper = np.array([act["shaft_limit_rpm"] if n == "n_rpm" else fin for n in input_names])
    delay_tag = "" if delay is None else f"+tau={delay.tau!r}:{','.join(delay.terms)}"
    model_id = f"{vehicle.name}-{vehicle.fingerprint()[:16]}{delay_tag}"
    info = {"hydrodynamics_form": physics.hydro.form, "term_doc": dict(_TERM_DOC),
            "mass_rb": readonly(physics.mass_rb), "inertia_o": readonly(physics.inertia_o)}
    for attr in ("k_factors", "damping", "lift", "natural_frequencies"):
        if hasattr(physics.hydro, attr):
            info[attr] = getattr(physics.hydro, attr)
    return VehicleModel(
        vehicle=vehicle, delay=delay, f=f, forces=forces,
        state_names=STATE_NAMES_6DOF, input_names=input_names, disturbance_names=DISTURBANCE_NAMES_6DOF,
        input_lower=readonly(-upper), input_upper=readonly(upper), model_id=model_id,
        domain=domain, _checked=checked,
        _mass_matrix=readonly(physics.mass_matrix), _added_mass=readonly(physics.added_mass),
        info=MappingProxyType(info), build_seconds=time.perf_counter() - start,
    )
