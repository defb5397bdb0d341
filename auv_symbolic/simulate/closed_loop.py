"""Plant + law wiring: the plants, saturation, actuator dynamics, and the
CasADi step function of the closed loop.

Integration coordinates are always deviations ``z = x - x*(t)`` from the
plant's reference trajectory (zero for a linear plant, the trim trajectory
``op.reference_state(t)`` for a nonlinear one: positions that grow along the
path stay small numbers). With first-order actuators the integrated state is
``z = [x_dev, a]``, ``a`` the actual positions of the law's inputs (deviation).

The law acts on its own states, inputs and disturbance channels, chosen by
NAME in the plant's: a heave-pitch law on ``[w, q, z_d, theta]`` driving
``delta_s`` runs on the full 12-state model, the other inputs held at trim.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .._names import indices_of
from ..errors import NameSelectionError, ShapeError, SimulationError
from .history import DistributedDelayQuadrature
from .radau import RadauTableau, lagrange_matrix, newton_stages


class SimulationSetupError(SimulationError, ValueError):
    """A simulation set up wrongly (t_end, step, delay grid): nothing was run."""


# --------------------------------------------------------------------------
# plant options
def _per_input(value, names, kind: str, allow_inf: bool = False) -> np.ndarray:
    """A per-input array from a scalar, a sequence or a {name: value} mapping."""
    p = len(names)
    if isinstance(value, Mapping):
        out = np.full(p, np.nan)
        for idx, name in zip(indices_of(value.keys(), names, "input"), value.keys()):
            out[idx] = float(value[name])
        return out
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(p, float(arr[0]))
    if arr.size != p:
        raise ShapeError(f"{kind} has {arr.size} entries for {p} inputs {tuple(names)}")
    return arr


def _saturation_limits(saturation, names, default_limits=None):
    """(lower, upper) arrays over the plant inputs, +-inf where unlimited, or None."""
    if saturation is None or saturation is False:
        return None
    p = len(names)
    if saturation is True or (isinstance(saturation, str) and saturation == "model"):
        if default_limits is None:
            raise SimulationSetupError("saturation=True needs actuator limits from the model; "
                                       "give (lower, upper) or {name: (lower, upper)} instead")
        lo, hi = (np.array(v, dtype=float).reshape(-1) for v in default_limits)
    elif isinstance(saturation, Mapping):
        lo, hi = np.full(p, -np.inf), np.full(p, np.inf)
        for idx, name in zip(indices_of(saturation.keys(), names, "input"), saturation.keys()):
            pair = saturation[name]
            if np.isscalar(pair):
                pair = (-abs(float(pair)), abs(float(pair)))
            lo[idx], hi[idx] = (float(v) for v in pair)
    else:
        try:
            lo, hi = saturation
        except (TypeError, ValueError):
            raise ShapeError("saturation must be None, True, (lower, upper) or {input name: (lower, upper)}, "
                             f"got {saturation!r}") from None
        lo = _per_input(lo, names, "saturation lower limit")
        hi = _per_input(hi, names, "saturation upper limit")
    if lo.shape != (p,) or hi.shape != (p,):
        raise ShapeError(f"saturation limits must have {p} entries, got {lo.shape}, {hi.shape}")
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise ShapeError(f"saturation limits need lower <= upper, got lower={lo}, upper={hi}")
    return lo, hi


def _time_constants(value, names):
    """Per-input actuator time constants (s), NaN for inputs without dynamics, or None."""
    if value is None:
        return None
    tc = _per_input(value, names, "actuator_time_constant")
    given = tc[~np.isnan(tc)]
    if np.any(given <= 0.0) or not np.all(np.isfinite(given)):
        raise ShapeError(f"actuator time constants must be finite and > 0 s, got {tc}")
    return tc


class _PlantBase:
    kind = "plant"
    saturation = None
    time_constants = None

    def _set_options(self, saturation, actuator_time_constant, default_limits=None):
        self.saturation = _saturation_limits(saturation, self.input_names, default_limits)
        self.time_constants = _time_constants(actuator_time_constant, self.input_names)

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    @property
    def n_disturbances(self) -> int:
        return len(self.disturbance_names)


class LinearPlant(_PlantBase):
    """The linear delayed plant ``x' = A0 x + A1 x(t - tau) + B u + D d``, deviation coordinates.

    Parameters
    ----------
    lin : LinearDelayModel
        (or anything with ``A0, A1, B, D, C, tau`` and the name tuples).
    saturation : None, (lower, upper) or {input name: (lower, upper)}
        Limits on the inputs, in deviation units (rad, rpm about trim).
    actuator_time_constant : None, float, sequence or {input name: float}
        First-order actuator ``a' = (u_cmd - a) / T`` (s) on the law's inputs.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> LinearPlant(lin).n_states
    1
    """

    kind = "linear"

    def __init__(self, lin, saturation=None, actuator_time_constant=None):
        self.model = lin
        self.A0 = np.asarray(lin.A0, dtype=float)
        n = self.A0.shape[0]
        self.A1 = np.zeros((n, n)) if getattr(lin, "A1", None) is None else np.asarray(lin.A1, dtype=float)
        self.B = np.asarray(lin.B, dtype=float).reshape(n, -1)
        D = getattr(lin, "D", None)
        self.D = np.zeros((n, 0)) if D is None else np.asarray(D, dtype=float).reshape(n, -1)
        C = getattr(lin, "C", None)
        self.C = np.eye(n) if C is None else np.asarray(C, dtype=float).reshape(-1, n)
        self.tau = float(getattr(lin, "tau", 0.0))
        self.state_names = tuple(getattr(lin, "state_names", None) or (f"x{i + 1}" for i in range(n)))
        self.input_names = tuple(getattr(lin, "input_names", None) or (f"u{i + 1}" for i in range(self.B.shape[1])))
        self.disturbance_names = tuple(getattr(lin, "disturbance_names", None)
                                       or (f"w{i + 1}" for i in range(self.D.shape[1])))
        self.output_names = tuple(getattr(lin, "output_names", None) or (f"y{i + 1}" for i in range(self.C.shape[0])))
        self._set_options(saturation, actuator_time_constant)
        self.u_ref = np.zeros(self.n_inputs)
        self.w_ref = np.zeros(self.n_disturbances)

    @property
    def is_linear(self) -> bool:
        """True when the closed loop step is linear (no saturation)."""
        return self.saturation is None

    def reference(self, t) -> np.ndarray:
        """Reference trajectory (zero: linear plants work in deviations)."""
        t = np.asarray(t, dtype=float)
        return np.zeros((self.n_states,) + t.shape)

    def rhs(self, z, z_tau, u, d, t):
        """CasADi right-hand side in deviation coordinates."""
        return _mul(self.A0, z) + _mul(self.A1, z_tau) + _mul(self.B, u) + _mul(self.D, d)

    def outputs(self, x_dev, u_dev) -> np.ndarray:
        """``y = C x``."""
        return self.C @ x_dev


def _mul(M, v):
    import casadi as ca

    if M.size == 0:
        return type(v).zeros(M.shape[0], 1)
    return ca.mtimes(ca.sparsify(ca.DM(M)), v)


class NonlinearPlant(_PlantBase):
    """The nonlinear delayed model ``x' = f(x, x(t - tau), u, w)`` about an operating point.

    The law acts on the deviation of its states from the trim trajectory
    ``op.reference_state(t)`` (by name; in a steady turn x_n, y_e follow the
    circle, as ``trim.reference_trajectory``); inputs outside the law stay at
    ``op.u``; the disturbance ``H w`` is added, by name, to ``op.w``; all
    states evolve by ``model.f``.

    Parameters
    ----------
    model : VehicleModel
        (or anything with ``f`` = casadi.Function(x, x_tau, u, w) -> xdot, ``tau``,
        ``state_names``, ``input_names``, ``disturbance_names``).
    op : OperatingPoint
        Trim trajectory ``x*(t) = op.x + op.xdot t`` with inputs ``op.u``, disturbance ``op.w``.
    saturation : None, True, (lower, upper) or {input name: (lower, upper)}
        Absolute limits (rad, rpm); True takes ``model.input_lower/upper``.
    actuator_time_constant : None, float, sequence or {input name: float}
        First-order actuator on the law's inputs (s).

    Examples
    --------
    >>> plant = NonlinearPlant(model, op)   # doctest: +SKIP
    """

    kind = "nonlinear"

    def __init__(self, model, op, saturation=None, actuator_time_constant=None):
        if not all(hasattr(op, a) for a in ("x", "u", "w", "xdot", "reference_state")):
            raise SimulationSetupError(f"NonlinearPlant needs an OperatingPoint (from auv.trim(model, ...)), "
                                       f"got {type(op).__name__}")
        if not hasattr(model, "f"):
            raise SimulationSetupError(f"NonlinearPlant needs a VehicleModel (from auv.build_model), "
                                       f"got {type(model).__name__}")
        self.model = model
        self.op = op
        self.f = model.f
        self.tau = float(getattr(model, "tau", 0.0) or 0.0)
        self.state_names = tuple(model.state_names)
        self.input_names = tuple(model.input_names)
        self.disturbance_names = tuple(model.disturbance_names)
        self.output_names = self.state_names
        mid, oid = getattr(model, "model_id", ""), getattr(op, "model_id", "")
        if mid and oid and mid != oid:
            raise SimulationSetupError(f"operating point belongs to model {oid!r}, not to {mid!r}: "
                                       "trim this model (auv.trim(model, ...)) and pass that point")
        for name, vec, size in (("x", op.x, self.n_states), ("u", op.u, self.n_inputs),
                                ("w", op.w, self.n_disturbances)):
            if np.asarray(vec).size != size:
                raise ShapeError(f"operating point {name} has {np.asarray(vec).size} entries, the model {size}")
        for attr, names in (("state_names", self.state_names), ("input_names", self.input_names)):
            opn = tuple(getattr(op, attr, ()) or ())
            if opn and opn != names:
                raise NameSelectionError(f"operating point {attr} {opn} differ from the model's {names}")
        limits = None
        if hasattr(model, "input_lower") and hasattr(model, "input_upper"):
            limits = (model.input_lower, model.input_upper)
        self._set_options(saturation, actuator_time_constant, limits)
        self.u_ref = np.asarray(op.u, dtype=float)
        self.w_ref = np.asarray(op.w, dtype=float)
        self.x_ref0 = np.asarray(op.x, dtype=float)
        self.xdot_ref = np.asarray(op.xdot, dtype=float)

        # a steady turn: x_n, y_e follow the circle of the trim trajectory (trim.reference_trajectory),
        # not the tangent line op.reference_state gives
        self.turn = None
        names = self.state_names
        if "psi" in tuple(getattr(op, "growing_states", ()) or ()) and {"x_n", "y_e", "psi"} <= set(names):
            ix, iy, ipsi = names.index("x_n"), names.index("y_e"), names.index("psi")
            rate = float(self.xdot_ref[ipsi])
            if rate != 0.0:
                self.turn = (ix, iy, rate, float(self.xdot_ref[ix]), float(self.xdot_ref[iy]))

    is_linear = False

    def _reference(self, t, lib):
        """x*(t) and x*'(t) with ``lib`` = numpy (t an array) or casadi (t symbolic)."""
        if lib is np:
            t = np.asarray(t, dtype=float)
            x = self.x_ref0.reshape((-1,) + (1,) * t.ndim) + self.xdot_ref.reshape((-1,) + (1,) * t.ndim) * t
            xd = np.broadcast_to(self.xdot_ref.reshape((-1,) + (1,) * t.ndim), x.shape).copy()
            if self.turn is not None:
                ix, iy, rate, vx, vy = self.turn
                a = rate * t
                x[ix] = self.x_ref0[ix] + (np.sin(a) * vx + (np.cos(a) - 1.0) * vy) / rate
                x[iy] = self.x_ref0[iy] + ((1.0 - np.cos(a)) * vx + np.sin(a) * vy) / rate
                xd[ix] = np.cos(a) * vx - np.sin(a) * vy
                xd[iy] = np.sin(a) * vx + np.cos(a) * vy
            return x, xd
        import casadi as ca

        x = [float(self.x_ref0[i]) + float(self.xdot_ref[i]) * t for i in range(self.n_states)]
        xd = [float(v) + 0 * t for v in self.xdot_ref]
        if self.turn is not None:
            ix, iy, rate, vx, vy = self.turn
            a = rate * t
            x[ix] = float(self.x_ref0[ix]) + (ca.sin(a) * vx + (ca.cos(a) - 1.0) * vy) / rate
            x[iy] = float(self.x_ref0[iy]) + ((1.0 - ca.cos(a)) * vx + ca.sin(a) * vy) / rate
            xd[ix] = ca.cos(a) * vx - ca.sin(a) * vy
            xd[iy] = ca.sin(a) * vx + ca.cos(a) * vy
        return ca.vertcat(*x), ca.vertcat(*xd)

    def reference(self, t) -> np.ndarray:
        """The trim trajectory x*(t): (n,) or (n, M).

        ``op.reference_state(t) = x + xdot t``, except x_n, y_e in a steady
        turn, which follow the circle (as :func:`auv_symbolic.trim.reference_trajectory`).
        """
        return self._reference(t, np)[0]

    def rhs(self, z, z_tau, u, d, t):
        """CasADi right-hand side in deviation coordinates, ``z' = f(x* + z, ...) - x*'``."""
        import casadi as ca

        x_ref, xd_ref = self._reference(t, ca)
        x_ref_tau, _ = self._reference(t - self.tau, ca)
        xdot = self.f(x_ref + z, x_ref_tau + z_tau, ca.DM(self.u_ref) + u, ca.DM(self.w_ref) + d)
        return xdot - xd_ref

    def outputs(self, x_dev, u_dev) -> np.ndarray:
        """All states are outputs: ``y = x`` (absolute)."""
        return x_dev


# --------------------------------------------------------------------------
# the law, as the simulator sees it
@dataclass(frozen=True, eq=False)
class LawWiring:
    """Indices and matrices of the law in the plant's coordinates."""

    state_idx: np.ndarray
    input_idx: np.ndarray
    K: np.ndarray
    K_w: np.ndarray
    A: np.ndarray
    A1: np.ndarray
    tau: float
    state_names: tuple
    input_names: tuple


@dataclass(frozen=True, eq=False)
class ExoWiring:
    """The exosystem ``w' = G w`` and where ``d = H w`` enters the plant."""

    G: np.ndarray
    H: np.ndarray
    channel_idx: np.ndarray
    channel_names: tuple
    w0: np.ndarray | None = None


def _names_or(obj, attr, fallback, size, kind):
    names = getattr(obj, attr, None)
    if names is None:
        if len(fallback) != size:
            raise ShapeError(f"the law has {size} {kind}s and no {attr}; the plant has {len(fallback)}: "
                             f"give the law {attr}")
        return tuple(fallback)
    names = tuple(names)
    if len(names) != size:
        raise ShapeError(f"law {attr} has {len(names)} names for {size} {kind}s")
    return names


def _indices(names, available, kind, who):
    try:
        return np.array(indices_of(names, available, kind), dtype=int)
    except NameSelectionError as exc:
        raise NameSelectionError(f"{who}: {exc}") from None


def _law_position_frame(law) -> str:
    """``position_frame`` of the linear model the law was designed on ('ned' if unknown)."""
    return str(getattr(law, "position_frame", "ned"))


def wire_law(plant, law) -> LawWiring | None:
    """Map the law's names onto the plant's; None for open loop."""
    if law is None:
        return None
    K = np.atleast_2d(np.asarray(law.K, dtype=float))
    p_l, n_l = K.shape
    A = np.asarray(getattr(law, "A"), dtype=float)
    A1 = np.asarray(getattr(law, "A1"), dtype=float)
    if A.shape != (n_l, n_l) or A1.shape != (n_l, n_l):
        raise ShapeError(f"law A {A.shape} and A1 {A1.shape} must be ({n_l}, {n_l}) like K's columns")
    K_w = getattr(law, "K_w", None)
    K_w = np.zeros((p_l, 0)) if K_w is None else np.asarray(K_w, dtype=float).reshape(p_l, -1)
    states = _names_or(law, "state_names", plant.state_names, n_l, "state")
    inputs = _names_or(law, "input_names", plant.input_names, p_l, "input")
    s_idx = _indices(states, plant.state_names, "state", "law state not in the plant")
    frame = _law_position_frame(law)
    if plant.kind == "nonlinear" and frame == "path" and {"x_n", "y_e"} & set(states):
        raise SimulationSetupError(
            "the law was designed on a linearisation with position_frame='path' (x_n, y_e deviations in "
            "the turning path frame), but the nonlinear plant measures them in NED; design on "
            "linearise(..., position_frame='ned') or leave x_n, y_e out of the law's states")
    u_idx = _indices(inputs, plant.input_names, "input", "law input not in the plant")
    tau = float(getattr(law, "tau", 0.0) or 0.0)
    for name, M in (("K", K), ("K_w", K_w), ("A", A), ("A1", A1)):
        if not np.all(np.isfinite(M)):
            raise ShapeError(f"law {name} holds a non-finite entry")
    return LawWiring(s_idx, u_idx, K, K_w, A, A1, tau, states, inputs)


def wire_exosystem(plant, law, exosystem) -> ExoWiring:
    """The exosystem (from the argument, else the law's), mapped into the plant's channels."""
    exo = exosystem if exosystem is not None else getattr(law, "exosystem", None)
    if exo is None:
        return ExoWiring(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0, dtype=int), ())
    G = np.atleast_2d(np.asarray(exo.G, dtype=float))
    m = G.shape[0]
    if G.shape != (m, m):
        raise ShapeError(f"exosystem G must be square, got {G.shape}")
    H = getattr(exo, "H", None)
    H = np.eye(m) if H is None else np.atleast_2d(np.asarray(H, dtype=float))
    if H.shape[1] != m:
        raise ShapeError(f"exosystem H has {H.shape[1]} columns, G has {m} states")
    names = getattr(exo, "disturbance_names", None)
    if names is None:
        names = getattr(law, "disturbance_names", None) if law is not None else None
        if names is not None and len(tuple(names)) != H.shape[0]:
            names = None
    if names is None:
        # unnamed channels are taken in order only when they are all of the plant's: never a guess
        if H.shape[0] != plant.n_disturbances:
            raise ShapeError(f"the exosystem drives {H.shape[0]} unnamed disturbance channels, the plant has "
                             f"{plant.n_disturbances} ({', '.join(plant.disturbance_names)}); say which with "
                             "Exosystem(..., disturbance_names=[...])")
        names = plant.disturbance_names
    names = tuple(names)
    if len(names) != H.shape[0]:
        raise ShapeError(f"exosystem names {len(names)} channels, H has {H.shape[0]} rows")
    idx = _indices(names, plant.disturbance_names, "disturbance", "exosystem channel not in the plant")
    if law is not None:
        K_w = getattr(law, "K_w", None)
        if K_w is not None and np.asarray(K_w).reshape(np.atleast_2d(law.K).shape[0], -1).shape[1] != m:
            raise ShapeError(f"law K_w has {np.asarray(K_w).reshape(np.atleast_2d(law.K).shape[0], -1).shape[1]} "
                             f"columns, the exosystem has {m} states")
    w0 = getattr(exo, "w0", None)
    return ExoWiring(G, H, idx, names, None if w0 is None else np.asarray(w0, dtype=float))


# --------------------------------------------------------------------------
# the step program
@dataclass(eq=False)
class StepProgram:
    """Everything a run needs: the CasADi step, the layout of its accumulator."""

    step: Any                  # casadi.Function (acc, t_k) -> (acc_next, small)
    tab: RadauTableau
    h: float
    n_plant_delay: int
    n_law_delay: int
    n_window: int
    n_z: int
    n_x: int
    m: int
    p_law: int
    quadrature: DistributedDelayQuadrature | None
    iterations: int
    linear: bool
    newton: str = "exact"
    small_layout: dict = field(default_factory=dict)

    @property
    def acc_size(self) -> int:
        return self.n_z + self.m + self.n_window * (self.tab.stages + 1) * self.n_z


def build_step(plant, lw: LawWiring | None, ew: ExoWiring, tab: RadauTableau, h: float,
               n_plant_delay: int, n_law_delay: int, iterations: int,
               newton: str = "exact") -> StepProgram:
    """Build the closed-loop collocation step as one ``casadi.Function``.

    ``newton``: ``"exact"`` (the exact Jacobian at every iterate), ``"simplified"``
    (the exact Jacobian at the predictor, reused) or ``"frozen"`` (the exact
    Jacobian at the reference trajectory, inverted once at build time: the
    step is then pure SX, no linear solve at run time; linear convergence
    whose rate is the distance from the reference).
    """
    import casadi as ca
    import scipy.linalg

    s = tab.stages
    q = s + 1
    n = plant.n_states
    tc = plant.time_constants
    p_l = 0 if lw is None else lw.K.shape[0]
    n_l = 0 if lw is None else lw.K.shape[1]
    act = lw is not None and tc is not None and np.any(~np.isnan(tc[lw.input_idx]))
    act_idx = np.flatnonzero(~np.isnan(tc[lw.input_idx])) if act else np.zeros(0, dtype=int)
    n_a = act_idx.size
    n_z = n + n_a
    m = ew.G.shape[0]
    n_window = max(n_plant_delay, n_law_delay, 1)
    quad = None
    if lw is not None and n_law_delay > 0:
        quad = DistributedDelayQuadrature.build(lw.A, lw.A1, n_law_delay, h, tab, n_window)

    exp_Gh = scipy.linalg.expm(ew.G * h) if m else np.zeros((0, 0))
    exp_Gc = np.stack([scipy.linalg.expm(ew.G * (ci * h)) for ci in tab.c]) if m else np.zeros((s, 0, 0))

    # the step body is SX (fast virtual machine, inlined model); only the Newton loop with its
    # numeric linear solves is MX
    X = ca.SX
    acc = X.sym("acc", n_z + m + n_window * q * n_z)
    t_k = X.sym("t_k")
    z_k = acc[:n_z]
    w_k = acc[n_z:n_z + m]
    window = acc[n_z + m:]
    Wmat = ca.reshape(window, n_z, q * n_window)  # column b*q + l
    V = X.sym("V", n_z * s)
    Z = ca.reshape(V, n_z, s)

    # exosystem at the stage times, exactly
    W_st = [ca.mtimes(ca.DM(exp_Gc[i]), w_k) for i in range(s)] if m else [X.zeros(0, 1)] * s

    # law memory at the stage times: window part (explicit) + current part (implicit)
    if quad is not None:
        win_law = ca.vec(Wmat[list(lw.state_idx), :])
        cur = ca.horzcat(z_k, Z)
        cur_law = ca.vec(cur[list(lw.state_idx), :])
        I_st = [ca.mtimes(ca.sparsify(ca.DM(quad.window[i])), win_law)
                + ca.mtimes(ca.sparsify(ca.DM(quad.current[i])), cur_law) for i in range(s)]
    else:
        I_st = [X.zeros(n_l, 1)] * s

    sat = plant.saturation
    u_ref_l = plant.u_ref[lw.input_idx] if lw is not None else np.zeros(0)
    F_cols, U_cols = [], []
    for i in range(s):
        Zi = Z[:, i]
        x_i = Zi[:n]
        if n_plant_delay > 0:
            b = n_window - n_plant_delay
            x_tau = Wmat[:n, b * q + (i + 1)]
        else:
            x_tau = x_i
        u_full = X.zeros(plant.n_inputs, 1)
        adot = X.zeros(n_a, 1)
        if lw is not None:
            x_til = x_i[list(lw.state_idx)] + I_st[i]
            u_cmd = -ca.mtimes(ca.DM(lw.K), x_til)
            if m:
                u_cmd = u_cmd - ca.mtimes(ca.DM(lw.K_w), W_st[i])
            if sat is not None:
                lo = sat[0][lw.input_idx] - u_ref_l
                hi = sat[1][lw.input_idx] - u_ref_l
                lo_dm = ca.DM(np.where(np.isfinite(lo), lo, -1e300))
                hi_dm = ca.DM(np.where(np.isfinite(hi), hi, 1e300))
                u_cmd = ca.fmin(ca.fmax(u_cmd, lo_dm), hi_dm)
            u_app = u_cmd
            if n_a:
                a = Zi[n:]
                T = ca.DM(tc[lw.input_idx][act_idx])
                adot = (u_cmd[list(act_idx)] - a) / T
                parts = [u_cmd[j] for j in range(p_l)]
                for jj, j in enumerate(act_idx):
                    parts[j] = a[jj]
                u_app = ca.vertcat(*parts)
            U_cols.append(u_app)
            for j in range(p_l):
                u_full[int(lw.input_idx[j])] = u_app[j]
        d_full = X.zeros(plant.n_disturbances, 1)
        if m:
            d_l = ca.mtimes(ca.DM(ew.H), W_st[i])
            for r in range(ew.H.shape[0]):
                d_full[int(ew.channel_idx[r])] = d_full[int(ew.channel_idx[r])] + d_l[r]
        xdot = plant.rhs(x_i, x_tau, u_full, d_full, t_k + tab.c[i] * h)
        F_cols.append(ca.vertcat(xdot, adot))
    F = ca.horzcat(*F_cols)
    R = V - ca.repmat(z_k, s, 1) - h * ca.vec(ca.mtimes(F, ca.DM(tab.A).T))
    RJ = ca.Function("stage_equations", [V, acc, t_k], [R, ca.jacobian(R, V)])
    R_only = ca.Function("stage_residual", [V, acc, t_k], [R])

    # predictor: the last block's collocation polynomial, extrapolated, shifted to start at z_k
    last = Wmat[:, (n_window - 1) * q:n_window * q]
    L_ext = lagrange_matrix(tab.nodes, 1.0 + tab.c)  # (s, q)
    L_ext[:, -1] -= 1.0
    Z0 = ca.repmat(z_k, 1, s) + ca.mtimes(last, ca.DM(L_ext).T)
    predictor = ca.Function("predictor", [acc], [ca.vec(Z0)])

    # outputs at the solution: applied law inputs, x_tilde at the last stage, the next accumulator
    U_expr = ca.vec(ca.horzcat(*U_cols)) if U_cols else X.zeros(0, 1)
    xt_last = (Z[list(lw.state_idx), s - 1] + I_st[s - 1]) if lw is not None else X.zeros(0, 1)
    w_next = ca.mtimes(ca.DM(exp_Gh), w_k) if m else X.zeros(0, 1)
    new_block = ca.vec(ca.horzcat(z_k, Z))
    acc_next = ca.vertcat(Z[:, s - 1], w_next, window[q * n_z:], new_block)
    post = ca.Function("post", [V, acc, t_k], [acc_next, ca.vertcat(V, w_next, U_expr, xt_last)])

    if newton == "frozen":
        J0 = np.array(RJ(np.zeros(V.numel()), np.zeros(acc.numel()), 0.0)[1])
        J0inv = ca.DM(np.linalg.inv(J0))
        Vk = predictor(acc)
        for _ in range(iterations):
            Vk = Vk - ca.mtimes(J0inv, R_only(Vk, acc, t_k))
        res = ca.mmax(ca.fabs(R_only(Vk, acc, t_k)))
        acc_next_s, small_s = post(Vk, acc, t_k)
        step = ca.Function("collocation_step", [acc, t_k], [acc_next_s, ca.vertcat(small_s, res)],
                           ["acc", "t_k"], ["acc_next", "out"])
    else:
        acc_m = ca.MX.sym("acc", acc.numel())
        t_m = ca.MX.sym("t_k")
        V_sol, res = newton_stages(lambda v: R_only(v, acc_m, t_m), lambda v: RJ(v, acc_m, t_m)[1],
                                   predictor(acc_m), iterations, newton == "simplified")
        acc_next_m, small_m = post(V_sol, acc_m, t_m)
        step = ca.Function("collocation_step", [acc_m, t_m], [acc_next_m, ca.vertcat(small_m, res)],
                           ["acc", "t_k"], ["acc_next", "out"])
    layout = {"Z": (0, n_z * s), "w": (n_z * s, n_z * s + m), "U": (n_z * s + m, n_z * s + m + p_l * s),
              "xt": (n_z * s + m + p_l * s, n_z * s + m + p_l * s + n_l), "res": (n_z * s + m + p_l * s + n_l,)}
    return StepProgram(step=step, tab=tab, h=h, n_plant_delay=n_plant_delay, n_law_delay=n_law_delay,
                       n_window=n_window, n_z=n_z, n_x=n, m=m, p_law=p_l, quadrature=quad,
                       iterations=iterations, newton=newton,
                       linear=bool(getattr(plant, "is_linear", False)), small_layout=layout)
