"""Plant + law wiring: the closed loop's structure (what fixes a step) and values (what feeds it).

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

import threading
import warnings
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .._arrays import _float_array, delay_seconds, readonly
from .._names import indices_of
from ..errors import ArgumentValueError, NameSelectionError, ShapeError
from .base import (ExosystemProtocol, LawDelayMismatchWarning, LawProtocol, PlantProtocol, SimulationSetupError,
                   require)
from .history import DistributedDelayQuadrature
from .radau import RadauTableau

__all__ = ["LawWiring", "ExoWiring", "wire_law", "wire_exosystem", "LoopStructure", "LoopValues", "loop_setup",
           "memory_weights", "clear_memory_weights", "OutputLayout", "StepOutputs"]

_WEIGHTS_LOCK = threading.Lock()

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
    tau = delay_seconds(law.tau, "law tau")
    if tau != plant.tau:
        warnings.warn(LawDelayMismatchWarning(
            f"the law was designed for tau = {tau:g} s and runs on a plant with tau = {plant.tau:g} s: its "
            "memory term integrates over the design delay. Right for a robustness study "
            "(auv_symbolic.analysis.delay_interval gives the plant delays this law tolerates); otherwise design "
            "on the plant's linearisation"), stacklevel=3)
    return LawWiring(state_idx=s_idx, input_idx=u_idx, K=K, K_w=K_w, A=A, A1=A1, tau=tau,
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
# what fixes a step (its structure) and what only feeds it (its values)
@dataclass(frozen=True)
class LoopStructure:
    """The shape of a closed-loop step: sizes, index maps, the grid (hashable; a cache key).

    Two loops with the same structure share one built (compiled) step; their
    numbers (:class:`LoopValues`: the law's gains and memory weights, the
    exosystem's matrices, the limits) are inputs of that step.

    Attributes
    ----------
    n_x, n_a : int
        Plant states; actuator states (law inputs with first-order dynamics).
    n_u, n_d : int
        Plant inputs and disturbance channels.
    state_idx, input_idx : tuple of int
        Plant rows of the law's states and inputs (empty: open loop).
    act_idx : tuple of int
        Positions, among the law's inputs, of those with actuator dynamics.
    m : int
        Exosystem states.
    channel_idx : tuple of int
        Plant channels of the rows of ``H`` (repeats add).
    feedforward, saturated : bool
        The law has a ``K_w``; the plant saturates its inputs.
    stages : int
    h : float
        Step (s).
    n_plant_delay, n_law_delay : int
        The delays in steps (``tau = N h``; 0 for none).
    command_idx : tuple of int
        Plant rows of the commanded inputs (:mod:`.commands`; empty: none). Their values at
        the stage times enter the step beside its time, ``t_k`` of size :attr:`n_time`.
    """

    n_x: int
    n_a: int
    n_u: int
    n_d: int
    state_idx: tuple
    input_idx: tuple
    act_idx: tuple
    m: int
    channel_idx: tuple
    feedforward: bool
    saturated: bool
    stages: int
    h: float
    n_plant_delay: int
    n_law_delay: int
    command_idx: tuple = ()

    @property
    def p_c(self) -> int:
        """Commanded inputs."""
        return len(self.command_idx)

    @property
    def n_time(self) -> int:
        """Size of the step's time input: ``[t_k, commands at stage 1, ..., at stage s]``."""
        return 1 + self.stages * self.p_c

    @property
    def command_pos(self) -> tuple:
        """Per law input, its position among the commanded inputs (-1: not commanded)."""
        return tuple(self.command_idx.index(i) if i in self.command_idx else -1 for i in self.input_idx)

    @property
    def extra_idx(self) -> tuple:
        """Positions, among the commanded inputs, of those the law does not drive (applied as commanded)."""
        return tuple(r for r, i in enumerate(self.command_idx) if i not in self.input_idx)

    @property
    def n_z(self) -> int:
        """Integrated states (plant, then actuator positions)."""
        return self.n_x + self.n_a

    @property
    def n_l(self) -> int:
        return len(self.state_idx)

    @property
    def p_l(self) -> int:
        return len(self.input_idx)

    @property
    def n_h(self) -> int:
        return len(self.channel_idx)

    @property
    def n_window(self) -> int:
        """Steps of history the step reads (at least one: the predictor's block)."""
        return max(self.n_plant_delay, self.n_law_delay, 1)

    @property
    def acc_size(self) -> int:
        """Length of the accumulator ``[z_k, w_k, blocks k - n_window .. k - 1]``."""
        return self.n_z + self.m + self.n_window * (self.stages + 1) * self.n_z


@dataclass(frozen=True, eq=False)
class LoopValues:
    """The numbers a step of a given :class:`LoopStructure` runs with (deviation units).

    Attributes
    ----------
    K : (p_l, n_l) ndarray
    K_w : (p_l, m) ndarray
        Zeros without feedforward.
    quad : DistributedDelayQuadrature or None
        The law's memory weights (None without a law delay).
    Ec : (s, m, m) ndarray
        ``expm(G c_i h)``: the exosystem at the stage times.
    Eh : (m, m) ndarray
        ``expm(G h)``.
    H : (n_h, m) ndarray
    lo, hi : (p_l,) ndarray or None
        Saturation of the law's inputs about trim, +-1e300 where unlimited.
    Tinv : (n_a,) ndarray or None
        Inverse actuator time constants (1/s).
    xlo, xhi : (len(extra_idx),) ndarray or None
        Saturation about trim of the commanded inputs the law does not drive.
    """

    K: np.ndarray
    K_w: np.ndarray
    quad: DistributedDelayQuadrature | None
    Ec: np.ndarray
    Eh: np.ndarray
    H: np.ndarray
    lo: np.ndarray | None
    hi: np.ndarray | None
    Tinv: np.ndarray | None
    xlo: np.ndarray | None = None
    xhi: np.ndarray | None = None


def _limits_about_trim(plant, idx: list) -> tuple[np.ndarray, np.ndarray]:
    sat, u_ref = plant.saturation, plant.u_ref[idx]
    lo = np.where(np.isfinite(sat[0][idx]), sat[0][idx] - u_ref, -1e300)
    hi = np.where(np.isfinite(sat[1][idx]), sat[1][idx] - u_ref, 1e300)
    return lo, hi


def loop_setup(plant: PlantProtocol, lw: LawWiring | None, ew: ExoWiring, tab: RadauTableau, h: float,
               n_plant_delay: int, n_law_delay: int, command_idx: tuple = ()) -> tuple[LoopStructure, LoopValues]:
    """The structure and the values of the closed loop at step ``h``.

    The memory weights are the one costly part (a batched ``expm``); they are
    cached by their inputs (:func:`memory_weights`), the exosystem's matrices too.
    """

    s = tab.stages
    tc = plant.time_constants
    if lw is not None:
        sidx, uidx = tuple(int(i) for i in lw.state_idx), tuple(int(i) for i in lw.input_idx)
        K, K_w = np.asarray(lw.K), np.asarray(lw.K_w)
    else:
        sidx, uidx = (), ()
        K, K_w = np.zeros((0, 0)), np.zeros((0, ew.n_states))
    act = ()
    if lw is not None and tc is not None:
        act = tuple(int(j) for j in np.flatnonzero(~np.isnan(tc[lw.input_idx])))
    m = ew.n_states
    feedforward = lw is not None and m > 0 and K_w.shape[1] > 0
    sat = plant.saturation
    st = LoopStructure(n_x=plant.n_states, n_a=len(act), n_u=plant.n_inputs, n_d=plant.n_disturbances,
                       state_idx=sidx, input_idx=uidx, act_idx=act, m=m,
                       channel_idx=tuple(int(i) for i in ew.channel_idx), feedforward=bool(feedforward),
                       saturated=sat is not None and (lw is not None or bool(command_idx)), stages=s, h=float(h),
                       n_plant_delay=int(n_plant_delay), n_law_delay=int(n_law_delay),
                       command_idx=tuple(int(i) for i in command_idx))
    quad = None
    if lw is not None and n_law_delay > 0:
        quad = memory_weights(lw.A, lw.A1, n_law_delay, h, tab, st.n_window)
    lo = hi = xlo = xhi = None
    if st.saturated:
        lo, hi = _limits_about_trim(plant, list(uidx))
        if st.extra_idx:
            xlo, xhi = _limits_about_trim(plant, [st.command_idx[r] for r in st.extra_idx])
    Tinv = 1.0 / tc[list(uidx)][list(act)] if act else None
    Ec, Eh = exosystem_steps(ew.G, h, tab)
    if not feedforward:
        K_w = np.zeros((len(uidx), m))
    return st, LoopValues(K=K, K_w=K_w, quad=quad, Ec=np.asarray(Ec), Eh=np.asarray(Eh), H=np.asarray(ew.H),
                          lo=lo, hi=hi, Tinv=Tinv, xlo=xlo, xhi=xhi)


_WEIGHTS: "OrderedDict[tuple, DistributedDelayQuadrature]" = OrderedDict()
_WEIGHTS_MAX = 64


def memory_weights(A, A1, n_delay: int, h: float, tab: RadauTableau, n_window: int) -> DistributedDelayQuadrature:
    """:meth:`DistributedDelayQuadrature.build`, cached by its inputs (with the exosystem
    matrices, the last 64 kept).

    A notebook that reruns a loop, or an ensemble, builds the weights once.
    """
    A, A1 = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(A1, dtype=float)
    key = (A.shape, A.tobytes(), A1.tobytes(), int(n_delay), float(h), tab.stages, int(n_window))
    with _WEIGHTS_LOCK:
        hit = _WEIGHTS.get(key)
        if hit is not None:
            _WEIGHTS.move_to_end(key)
            return hit
    quad = DistributedDelayQuadrature.build(A, A1, n_delay, h, tab, n_window)
    with _WEIGHTS_LOCK:
        _WEIGHTS[key] = quad
        while len(_WEIGHTS) > _WEIGHTS_MAX:
            _WEIGHTS.popitem(last=False)
    return quad


def exosystem_steps(G: np.ndarray, h: float, tab: RadauTableau) -> tuple[np.ndarray, np.ndarray]:
    """``(expm(G c_i h) for each stage (s, m, m), expm(G h))``, cached by their inputs."""
    import scipy.linalg

    m = G.shape[0]
    if not m:
        return np.zeros((tab.stages, 0, 0)), np.zeros((0, 0))
    G = np.ascontiguousarray(G, dtype=float)
    key = ("exo", G.shape, G.tobytes(), float(h), tab.stages)
    with _WEIGHTS_LOCK:
        hit = _WEIGHTS.get(key)
        if hit is not None:
            _WEIGHTS.move_to_end(key)
            return hit
    times = np.concatenate([np.asarray(tab.c) * h, [h]])
    E = np.asarray(scipy.linalg.expm(G[None] * times[:, None, None]))
    out = (readonly(E[:-1]), readonly(E[-1]))
    with _WEIGHTS_LOCK:
        _WEIGHTS[key] = out
        while len(_WEIGHTS) > _WEIGHTS_MAX:
            _WEIGHTS.popitem(last=False)
    return out


def clear_memory_weights() -> None:
    """Forget the cached memory weights and exosystem matrices."""
    with _WEIGHTS_LOCK:
        _WEIGHTS.clear()


# --------------------------------------------------------------------------
# what a run gives, per step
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
    inside : (K,) ndarray
        1 where every stage value of the step is inside the plant's domain, else 0.
    """

    Z: np.ndarray
    w_next: np.ndarray
    U: np.ndarray
    x_tilde: np.ndarray
    residual: np.ndarray
    inside: np.ndarray


@dataclass(frozen=True)
class OutputLayout:
    """Rows of the step's per-step output column: ``[vec(Z), w_next, vec(U), x_tilde, residual, inside]``."""

    n_z: int
    stages: int
    m: int
    p_law: int
    n_law: int

    @property
    def rows(self) -> int:
        return self.n_z * self.stages + self.m + self.p_law * self.stages + self.n_law + 2

    def split(self, out: np.ndarray) -> StepOutputs:
        """The (rows, K) outputs of K steps as a :class:`StepOutputs`."""
        K = out.shape[1]
        s, n_z, m, p_l = self.stages, self.n_z, self.m, self.p_law
        z_end, u_start = n_z * s, n_z * s + m
        u_end = u_start + p_l * s
        U = out[u_start:u_end].T.reshape(K, s, p_l) if p_l else np.zeros((K, s, 0))
        return StepOutputs(Z=out[:z_end].T.reshape(K, s, n_z), w_next=out[z_end:u_start], U=U,
                           x_tilde=out[u_end:u_end + self.n_law], residual=out[u_end + self.n_law],
                           inside=out[u_end + self.n_law + 1])
