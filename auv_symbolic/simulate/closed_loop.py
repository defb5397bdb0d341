"""Plant + law wiring and the CasADi step function of the closed loop.

Integration coordinates are always deviations ``z = x - x*(t)`` from the
plant's reference trajectory (see :mod:`.plants`). With first-order
actuators the integrated state is ``z = [x_dev, a]``, ``a`` the actual
positions of the law's inputs (deviation).

The law acts on its own states, inputs and disturbance channels, chosen by
NAME in the plant's: a heave-pitch law on ``[w, q, z_d, theta]`` driving
``delta_s`` runs on the full 12-state model, the other inputs held at trim.
What the wiring reads of a law and an exosystem is declared in
:mod:`.base` (:class:`~.base.LawProtocol`, :class:`~.base.ExosystemProtocol`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._arrays import _float_array, delay_seconds, readonly
from .._names import indices_of
from ..errors import ArgumentValueError, NameSelectionError, ShapeError
from .base import ExosystemProtocol, LawProtocol, PlantProtocol, SimulationSetupError, require
from .history import DistributedDelayQuadrature
from .radau import RadauTableau, lagrange_matrix, newton_stages

__all__ = ["LawWiring", "ExoWiring", "wire_law", "wire_exosystem", "OutputLayout", "StepOutputs", "StepProgram",
           "build_step"]

_LAW_FIX = ("pass a SuppressionLaw (auv.design_law), or give the object every attribute listed "
            "(None where a law has no feedforward, names or exosystem)")
_EXO_FIX = "pass an auv.Exosystem(G=..., H=..., disturbance_names=...), or give the object every attribute listed"


# --------------------------------------------------------------------------
# the law, as the simulator sees it
@dataclass(frozen=True, eq=False)
class LawWiring:
    """The law in the plant's coordinates: read-only matrices and the plant indices of its axes.

    Attributes
    ----------
    state_idx, input_idx : (n_l,), (p_l,) int ndarray
        Plant rows of the law's states and inputs.
    K : (p_l, n_l) ndarray
    K_w : (p_l, m) ndarray
        No columns when the law has no feedforward (``K_w`` None).
    A, A1 : (n_l, n_l) ndarray
        Design-model matrices of the memory term (1/s).
    tau : float
        Delay of the memory term (s).
    state_names, input_names : tuple of str
    """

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
    """The exosystem ``w' = G w`` and the plant channels ``channel_idx`` where ``d = H w`` enters."""

    G: np.ndarray
    H: np.ndarray
    channel_idx: np.ndarray
    channel_names: tuple
    w0: np.ndarray | None = None

    @property
    def n_states(self) -> int:
        """Exosystem states m."""
        return self.G.shape[0]


def _law_names(names, fallback, size: int, attr: str, kind: str) -> tuple:
    """The law's names for an axis, or the plant's when the law names none (sizes must agree)."""
    if names is None:
        if len(fallback) != size:
            raise ShapeError(f"the law has {size} {kind}s and no {attr}; the plant has {len(fallback)}: "
                             f"give the law {attr}")
        return tuple(fallback)
    names = tuple(names)
    if len(names) != size:
        raise ShapeError(f"law {attr} has {len(names)} names for {size} {kind}s")
    return names


def _indices(names, available, kind, who) -> np.ndarray:
    try:
        return readonly(indices_of(names, available, kind), int)
    except NameSelectionError as exc:
        raise NameSelectionError(f"{who}: {exc}") from None


def _matrix(value, name: str) -> np.ndarray:
    """``value`` as a read-only finite array of at least two dimensions (a 1-D gain is one row)."""
    arr = np.atleast_2d(_float_array(value, name, "matrix"))
    if not np.all(np.isfinite(arr)):
        raise ArgumentValueError(f"{name} holds a non-finite entry")
    arr.setflags(write=False)
    return arr


def wire_law(plant: PlantProtocol, law: LawProtocol | None) -> LawWiring | None:
    """Map the law's names onto the plant's; None for open loop.

    Raises
    ------
    ArgumentTypeError
        ``law`` misses an attribute of :class:`~.base.LawProtocol`, or holds no numbers.
    ShapeError, ArgumentValueError
        Matrices of inconsistent sizes, or with a non-finite entry.
    NameSelectionError
        A law state or input the plant does not have.
    SimulationSetupError
        A law on x_n, y_e designed in another position frame than the plant's.
    """
    if law is None:
        return None
    require(law, LawProtocol, "law", _LAW_FIX)
    K = _matrix(law.K, "law K")
    p_l, n_l = K.shape
    A, A1 = _matrix(law.A, "law A"), _matrix(law.A1, "law A1")
    if A.shape != (n_l, n_l) or A1.shape != (n_l, n_l):
        raise ShapeError(f"law A {A.shape} and A1 {A1.shape} must be ({n_l}, {n_l}) like K's columns")
    K_w = readonly(np.zeros((p_l, 0))) if law.K_w is None else _matrix(law.K_w, "law K_w")
    if K_w.size % p_l:
        raise ShapeError(f"law K_w has {K_w.size} entries, not a multiple of K's {p_l} rows")
    K_w = K_w.reshape(p_l, -1)
    states = _law_names(law.state_names, plant.state_names, n_l, "state_names", "state")
    inputs = _law_names(law.input_names, plant.input_names, p_l, "input_names", "input")
    s_idx = _indices(states, plant.state_names, "state", "law state not in the plant")
    frame = str(law.position_frame)
    if plant.position_frame is not None and frame != plant.position_frame and {"x_n", "y_e"} & set(states):
        raise SimulationSetupError(
            f"the law was designed on a linearisation with position_frame={frame!r} (x_n, y_e deviations in "
            f"that frame), but the plant measures them in {plant.position_frame!r}; design on "
            f"linearise(..., position_frame={plant.position_frame!r}) or leave x_n, y_e out of the law's states")
    u_idx = _indices(inputs, plant.input_names, "input", "law input not in the plant")
    return LawWiring(state_idx=s_idx, input_idx=u_idx, K=K, K_w=K_w, A=A, A1=A1, tau=delay_seconds(law.tau, "law tau"),
                     state_names=states, input_names=inputs)


def wire_exosystem(plant: PlantProtocol, law: LawProtocol | None,
                   exosystem: ExosystemProtocol | None) -> ExoWiring:
    """The exosystem (from the argument, else the law's), mapped into the plant's channels.

    Raises
    ------
    ArgumentTypeError
        The exosystem misses an attribute of :class:`~.base.ExosystemProtocol`.
    ShapeError
        ``G`` not square, ``H`` not matching, unnamed channels that are not
        all of the plant's, or a law ``K_w`` of another width than ``G``.
    NameSelectionError
        A channel the plant does not have.
    """
    exo = exosystem if exosystem is not None else (law.exosystem if law is not None else None)
    if exo is None:
        return ExoWiring(G=readonly(np.zeros((0, 0))), H=readonly(np.zeros((0, 0))),
                         channel_idx=readonly(np.zeros(0), int), channel_names=())
    require(exo, ExosystemProtocol, "exosystem" if exosystem is not None else "law.exosystem", _EXO_FIX)
    G = _matrix(exo.G, "exosystem G")
    m = G.shape[0]
    if G.shape != (m, m):
        raise ShapeError(f"exosystem G must be square, got {G.shape}")
    H = readonly(np.eye(m)) if exo.H is None else _matrix(exo.H, "exosystem H")
    if H.shape[1] != m:
        raise ShapeError(f"exosystem H has {H.shape[1]} columns, G has {m} states")
    names = exo.disturbance_names
    if names is None and law is not None and law.disturbance_names is not None \
            and len(tuple(law.disturbance_names)) == H.shape[0]:
        names = law.disturbance_names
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
    if law is not None and law.K_w is not None:
        columns = np.reshape(law.K_w, (np.atleast_2d(law.K).shape[0], -1)).shape[1]
        if columns != m:
            raise ShapeError(f"law K_w has {columns} columns, the exosystem has {m} states")
    return ExoWiring(G=G, H=H, channel_idx=idx, channel_names=names, w0=None if exo.w0 is None else readonly(exo.w0))


# --------------------------------------------------------------------------
# the step program
@dataclass(frozen=True, eq=False)
class StepOutputs:
    """What the steps of a run give, per step k (time along the first axis).

    Attributes
    ----------
    Z : (K, s, n_z) ndarray
        Stage values (deviations; actuator positions after the plant states).
    w_next : (m, K) ndarray
        Exosystem state at the end of each step.
    U : (K, s, p_law) ndarray
        Inputs the law applies at the stage times (after saturation and actuators).
    x_tilde : (n_law, K) ndarray
        The law's transformed state at the end of each step.
    residual : (K,) ndarray
        max |stage residual| after the Newton iterations (zeros for the matrix step).
    """

    Z: np.ndarray
    w_next: np.ndarray
    U: np.ndarray
    x_tilde: np.ndarray
    residual: np.ndarray


@dataclass(frozen=True)
class OutputLayout:
    """Rows of the step's per-step output column: ``[vec(Z), w_next, vec(U), x_tilde, residual]``."""

    n_z: int
    stages: int
    m: int
    p_law: int
    n_law: int

    def split(self, out: np.ndarray) -> StepOutputs:
        """The (rows, K) outputs of K steps as a :class:`StepOutputs`."""
        K = out.shape[1]
        s, n_z, m, p_l = self.stages, self.n_z, self.m, self.p_law
        z_end, u_start = n_z * s, n_z * s + m
        u_end = u_start + p_l * s
        U = out[u_start:u_end].T.reshape(K, s, p_l) if p_l else np.zeros((K, s, 0))
        return StepOutputs(Z=out[:z_end].T.reshape(K, s, n_z), w_next=out[z_end:u_start], U=U,
                           x_tilde=out[u_end:u_end + self.n_law], residual=out[u_end + self.n_law])


@dataclass(frozen=True, eq=False)
class StepProgram:
    """Everything a run needs: the CasADi step and the layout of its accumulator and outputs.

    The accumulator is ``[z_k (n_z), w_k (m), blocks k - n_window .. k - 1]``, a
    block being the values at the nodes ``[0, c_1..c_s]`` of one step.
    """

    step: Any                  # casadi.Function (acc, t_k) -> (acc_next, out)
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
    newton: str
    layout: OutputLayout

    @property
    def acc_size(self) -> int:
        """Length of the accumulator."""
        return self.n_z + self.m + self.n_window * (self.tab.stages + 1) * self.n_z


def build_step(plant: PlantProtocol, lw: LawWiring | None, ew: ExoWiring, tab: RadauTableau, *, h: float,
               n_plant_delay: int, n_law_delay: int, iterations: int, newton: str = "exact") -> StepProgram:
    """Build the closed-loop collocation step as one ``casadi.Function``.

    Parameters
    ----------
    plant : PlantProtocol
    lw : LawWiring or None
        The law in the plant's coordinates (None: open loop).
    ew : ExoWiring
    tab : RadauTableau
    h : float
        Step (s).
    n_plant_delay, n_law_delay : int
        The delays in steps (``tau = N h``; 0 for none).
    iterations : int
        Newton iterations per step (a fixed count, unrolled into the step).
    newton : str
        ``"exact"`` (the exact Jacobian at every iterate), ``"simplified"``
        (the exact Jacobian at the predictor, reused) or ``"frozen"`` (the exact
        Jacobian at the reference trajectory, inverted once at build time: the
        step is then pure SX, no linear solve at run time; linear convergence
        whose rate is the distance from the reference).

    Returns
    -------
    StepProgram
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
            if m and lw.K_w.shape[1]:  # a law without feedforward (K_w None) has no columns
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
    return StepProgram(step=step, tab=tab, h=h, n_plant_delay=n_plant_delay, n_law_delay=n_law_delay,
                       n_window=n_window, n_z=n_z, n_x=n, m=m, p_law=p_l, quadrature=quad,
                       iterations=iterations, linear=bool(plant.is_linear), newton=newton,
                       layout=OutputLayout(n_z=n_z, stages=s, m=m, p_law=p_l, n_law=n_l))
