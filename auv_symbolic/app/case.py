"""One design case, set up once: the vehicle, its delayed model, the trim point,
the exact linearisation, the subsystem and the law designed on it against waves.

The demo (:mod:`.demo`), every cell of the sweep (:mod:`.sweep`) and the
notebook ``03_linear_vs_nonlinear`` start from :func:`build_case`; what they
check afterwards differs, the setup does not::

    load_vehicle -> build_model(StateDelay) -> trim(StraightLevel) -> linearise
        -> select(states, inputs, wave forces) -> wave_exosystem(Jonswap)
        -> delay_free -> design_law                                  = Case

The pieces the demo and the sweep share after the setup live here too: the
two plants the law is checked on, the runs over disturbance amplitudes (one
ensemble, one compiled step), and the closed loop's stability margin.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

import numpy as np

from .._arrays import delay_seconds, positive_number, whole_number
from ..linear.delay_free import DelayFreeModel, delay_free
from ..linear.model import LinearDelayModel
from ..linear.roots import characteristic_roots
from ..disturbance import FORCE_CHANNELS, Exosystem, Jonswap, SlenderBody, wave_exosystem
from ..dynamics.model import StateDelay, VehicleModel, build_model
from ..errors import ArgumentTypeError, ShapeError
from ..gains import SuppressionLaw, design_law
from ..linearise import linearise
from ..operating_point import OperatingPoint
from ..simulate import EnsembleRun, LinearPlant, NonlinearPlant, collocation_step, simulate, simulate_ensemble
from ..trim import StraightLevel, trim
from ..vehicle import Vehicle, load_vehicle

#: heave-pitch subsystem driven by the stern plane
HEAVE_PITCH_STATES = ("w", "q", "z_d", "theta")

#: the collocation step of a case is the largest tau / N not above this (s)
MAX_STEP = 0.02


@dataclass(frozen=True)
class CaseConfig:
    """A design case and how it is checked (defaults: NPS AUV II, heave-pitch, JONSWAP sea).

    The first group of fields says what law to design, the second how to
    simulate it; :meth:`for_vehicle` gives defaults suited to a vehicle.

    Attributes
    ----------
    vehicle : str
        Vehicle name under ``models/`` or a TOML path.
    speed : float
        Straight-and-level trim speed (m/s).
    depth : float
        Trim and wave-force depth below the mean surface (m).
    tau : float
        State delay (s), > 0.
    delay_terms : tuple of str
        Model terms evaluated at ``x(t - tau)``. Default ``("hydrodynamics",)``:
        the hull's lift and damping loads lag the motion (fluid memory), which
        a pure delay of a chord length over the speed stands in for.
    states, inputs : tuple of str
        Subsystem the law is designed on (by name).
    q_weights : tuple of float
        Diagonal of Q, one per state of ``states`` (Bryson: 1 / acceptable^2).
    r_weights : tuple of float
        Diagonal of R, one per input of ``inputs``.
    hs, tp : float
        JONSWAP significant wave height (m) and peak period (s).
    n_components : int
        Harmonics of the wave exosystem.
    seed : int
        Seed of the wave phases.
    t_end : float
        Simulated time (s).
    step : float, optional
        Collocation step h (s); must divide ``tau``. Default: the largest
        ``tau / N`` not above 0.02 s (:func:`~auv_symbolic.simulate.collocation_step`).
    amplitudes : tuple of float
        Scale factors of the wave state at which the linear and the nonlinear
        closed loop are compared.
    saturation : bool
        Saturate the nonlinear plant's actuators at the vehicle's limits.

    Raises
    ------
    ArgumentTypeError
        A number field that holds no number.
    ArgumentValueError
        ``speed``, ``tau``, ``hs``, ``tp``, ``t_end`` or ``step`` not finite and > 0.
    ShapeError
        A number of Q (R) weights other than the number of states (inputs).

    Examples
    --------
    >>> cfg = CaseConfig(tau=0.15)
    >>> cfg.step, cfg.states
    (0.01875, ('w', 'q', 'z_d', 'theta'))
    """

    vehicle: str = "nps_auv2"
    speed: float = 1.5
    depth: float = 10.0
    tau: float = 0.2
    delay_terms: tuple[str, ...] = ("hydrodynamics",)
    states: tuple[str, ...] = HEAVE_PITCH_STATES
    inputs: tuple[str, ...] = ("delta_s",)
    q_weights: tuple[float, ...] = (25.0, 100.0, 4.0, 100.0)
    r_weights: tuple[float, ...] = (8.0,)
    hs: float = 2.0
    tp: float = 8.0
    n_components: int = 6
    seed: int = 7
    t_end: float = 40.0
    step: float | None = None
    amplitudes: tuple[float, ...] = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
    saturation: bool = True

    def __post_init__(self) -> None:
        for name in ("speed", "hs", "tp", "t_end"):
            positive_number(getattr(self, name), name)
        delay_seconds(self.tau, "tau", positive=True)
        whole_number(self.n_components, "n_components", 1)
        for name in ("delay_terms", "states", "inputs", "q_weights", "r_weights", "amplitudes"):
            value = getattr(self, name)
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise ArgumentTypeError(f"CaseConfig {name} must be a sequence, got {value!r}. "
                                        f"Fix: pass a tuple, e.g. {name}=({value!r},)")
            object.__setattr__(self, name, tuple(value))
        if len(self.q_weights) != len(self.states):
            raise ShapeError(f"{len(self.q_weights)} Q weights for {len(self.states)} states {self.states}")
        if len(self.r_weights) != len(self.inputs):
            raise ShapeError(f"{len(self.r_weights)} R weights for {len(self.inputs)} inputs {self.inputs}")
        if self.step is None:
            object.__setattr__(self, "step", collocation_step(float(self.tau), MAX_STEP))
        else:
            positive_number(self.step, "step")

    @classmethod
    def for_vehicle(cls, vehicle: str, **changes: Any) -> "CaseConfig":
        """The default case suited to ``vehicle``, with ``changes`` (None values ignored).

        REMUS 100 is 1.6 m long and slower than NPS AUV II: a shallower trim,
        a smaller sea and a shorter delay.

        Examples
        --------
        >>> CaseConfig.for_vehicle("remus100", t_end=None).tau
        0.1
        """
        base: dict[str, Any] = {"vehicle": vehicle}
        if "remus" in Path(vehicle).stem.lower():
            # tau = 0.1 s, not 0.2: with the hydrodynamic loads 0.2 s late, REMUS's lightly damped
            # roll mode (6 rad/s) goes unstable (roots 0.265 +- 8.42j), which a heave-pitch law cannot touch
            base.update(speed=1.5, depth=5.0, tau=0.1, hs=1.0, tp=6.0)
        base.update({k: v for k, v in changes.items() if v is not None})
        return cls(**base)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, eq=False)
class Case:
    """A design case set up: every object from the vehicle to the law.

    Attributes
    ----------
    config : CaseConfig
    vehicle : Vehicle
    model : VehicleModel
        The delayed nonlinear model.
    op : OperatingPoint
        Straight-and-level trim at ``config.speed`` and ``config.depth``.
    linear_full : LinearDelayModel
        The whole vehicle's exact linearisation at ``op``.
    linear : LinearDelayModel
        The subsystem ``config.states`` x ``config.inputs`` x the wave force channels.
    waves : Exosystem
        The JONSWAP wave exosystem at the trim speed and depth.
    law : SuppressionLaw
        The law designed on ``linear`` against ``waves``; it holds the
        :class:`DelayFreeModel` (:attr:`delay_free_model`).
    timings : mapping
        Wall time (s) of the stages ``model``, ``trim`` and ``linearise and design``.
    """

    config: CaseConfig
    vehicle: Vehicle
    model: VehicleModel
    op: OperatingPoint
    linear_full: LinearDelayModel
    linear: LinearDelayModel
    waves: Exosystem
    law: SuppressionLaw
    timings: Mapping[str, float]

    @property
    def delay_free_model(self) -> DelayFreeModel:
        """The subsystem's delay-free model the law was designed on."""
        return self.law.delay_free_model

    def linear_plant(self) -> LinearPlant:
        """The whole linearised vehicle. The law acts on it by name (the inputs outside
        the subsystem stay at trim), so it differs from the nonlinear plant only by the
        nonlinearity, to second order in the amplitude."""
        return LinearPlant(self.linear_full)

    def nonlinear_plant(self) -> NonlinearPlant:
        """The nonlinear delayed vehicle, its actuators saturating if ``config.saturation``."""
        return NonlinearPlant(self.model, self.op, saturation=True if self.config.saturation else None)


@contextlib.contextmanager
def timed_stage(timings: dict, label: str) -> Iterator[None]:
    """``with timed_stage(timings, "trim"): ...`` stores the block's wall time (s) as ``timings["trim"]``."""
    start = time.perf_counter()
    try:
        yield
    finally:
        timings[label] = time.perf_counter() - start


def wave_body(vehicle: Vehicle) -> SlenderBody:
    """The :class:`~auv_symbolic.disturbance.SlenderBody` of a vehicle: its length,
    its displaced volume ``B / (rho g)`` and its water density."""
    d = vehicle.derived
    return SlenderBody(length=float(d["length"]), volume=float(d["B"]) / (float(d["rho"]) * float(d["g"])),
                       rho=float(d["rho"]))


def case_waves(config: CaseConfig, vehicle: Vehicle) -> Exosystem:
    """The case's JONSWAP wave exosystem for ``vehicle`` at the trim speed and depth."""
    return wave_exosystem(Jonswap(hs=config.hs, tp=config.tp), n_components=config.n_components,
                          seed=config.seed, depth=config.depth, speed=config.speed, body=wave_body(vehicle))


def build_case(config: CaseConfig) -> Case:
    """Set up a design case: vehicle, delayed model, trim, linearisation, subsystem, waves, law.

    Parameters
    ----------
    config : CaseConfig

    Returns
    -------
    Case
        With the wall time of each stage in ``timings``.

    Raises
    ------
    AuvSymbolicError
        From the step that fails (unknown vehicle, bad delay term, unreachable
        speed, unknown state name, undesignable law), with its cause.

    Examples
    --------
    >>> case = build_case(CaseConfig(t_end=10.0))          # doctest: +SKIP
    >>> case.law.K.shape, case.linear.state_names          # doctest: +SKIP
    ((1, 4), ('w', 'q', 'z_d', 'theta'))
    """
    if not isinstance(config, CaseConfig):
        raise ArgumentTypeError(f"build_case needs a CaseConfig, got {type(config).__name__}. "
                                "Fix: build_case(CaseConfig(...)) or CaseConfig.for_vehicle(name)")
    timings: dict[str, float] = {}
    with timed_stage(timings, "model"):
        vehicle = load_vehicle(config.vehicle)
        model = build_model(vehicle, delay=StateDelay(tau=config.tau, terms=tuple(config.delay_terms)))
    with timed_stage(timings, "trim"):
        op = trim(model, StraightLevel(speed=config.speed, depth=config.depth))
    with timed_stage(timings, "linearise and design"):
        linear_full = linearise(model, op)
        linear = linear_full.select(states=config.states, inputs=config.inputs, disturbances=FORCE_CHANNELS)
        waves = case_waves(config, vehicle)
        law = design_law(delay_free(linear), Q=np.diag(config.q_weights), R=np.diag(config.r_weights),
                         exosystem=waves)
    return Case(config, vehicle, model, op, linear_full, linear, waves, law, timings)


def simulator_pool(exosystem: Exosystem, w0, t_end: float, h: float) -> Callable[..., Any]:
    """``run(plant, law, scale)``: the closed loop driven from ``w0 = scale * w0``.

    Every call takes its compiled step from the simulator's cache (one per closed-loop
    structure): an amplitude only changes the exosystem's initial state, not the step.
    """
    w0 = np.asarray(w0, dtype=float)

    def run(plant, law, scale: float = 1.0):
        return simulate(plant, law, exosystem, w0=scale * w0, t_end=t_end, h=h)
    return run


def amplitude_runs(plant, law, exosystem: Exosystem, w0, scales, t_end: float, h: float) -> list:
    """The closed loop from ``scale * w0`` for every scale, as one ensemble (one mapped evaluation
    per chunk of steps for all scales): a Trajectory per scale, or the SimulationError that ended it."""
    w0 = np.asarray(w0, dtype=float)
    ens = simulate_ensemble(plant, law, [EnsembleRun(w0=float(a) * w0) for a in scales], exosystem=exosystem,
                            t_end=t_end, h=h)
    return [traj if traj is not None else ens.errors[i] for i, traj in enumerate(ens.trajectories)]


def closed_loop_margin(law: SuppressionLaw, lin: LinearDelayModel) -> float:
    """Real part of the rightmost root of the closed-loop delay system (1/s).

    That spectrum is ``eig(A - B K)`` together with the open-loop characteristic
    roots that are not eigenvalues of ``A`` (the law cannot move them). The
    roots are resolved right of the rightmost ``eig(A - B K)``, so an
    unmoved root there is never missed, however deep the design looked.
    """
    placed = float(np.max(np.real(law.closed_loop_eigenvalues)))
    roots = np.asarray(characteristic_roots(lin, right_of=placed).roots, dtype=complex)
    eig_a = np.linalg.eigvals(law.A)
    unmoved = [r.real for r in roots if np.min(np.abs(eig_a - r)) > 1e-6 * (1.0 + abs(r))]
    return max([placed, *unmoved])
