"""The job behind ``auv-symbolic analyse``, and the analysis section of the demo's report: the exact
analysis of a design case's delayed loop (:mod:`auv_symbolic.analysis`, no Pade anywhere)::

    build_case -> analyse_loop: loop_margins, delay_interval (whole linearised vehicle),
                  response_statistics in the case's sea (feedback only; the ideal feedforward)
               -> delay_interval of the law's subsystem alone
               -> stability chart: per speed a design case, the rightmost closed-loop root over
                  the plant's delay, and its interval
               -> ensembles (simulate_ensemble) of linear-plant and nonlinear-plant runs, each in its
                  own draw of a many-component sea, under the feedback-only law: the simulated
                  standard deviations the prediction is checked against, with their standard error

:func:`run_analyse` returns an :class:`AnalyseResult` (objects, not files);
:mod:`.analyse_report` turns it into figures, ``margins.json`` and ``report.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np

from .._arrays import positive_number, whole_number
from .._blas import one_blas_thread
from ..analysis import (DelayInterval, LoopMargins, ResponseStatistics, abscissa_over_delay, delay_interval,
                        loop_margins, response_statistics)
from ..disturbance import Jonswap, wave_exosystem
from ..errors import ArgumentTypeError, ArgumentValueError, AuvSymbolicError, DesignError, SimulationError
from ..simulate import EnsembleRun, LinearPlant, collocation_step, simulate_ensemble
from .case import Case, CaseConfig, build_case, timed_stage, wave_body

#: the stability chart's default speeds, as factors of the case's (NPS AUV II trims up to 1.9 m/s)
SPEED_FACTORS = (0.5, 0.75, 1.0, 1.2)

#: the longest collocation step of the sea-state runs (s): encounter frequencies below 2.1 rad/s, so
#: omega h <= 0.21 for Radau IIA of order 5 (its error there ~1e-6 of the response, far below the runs' spread)
RUN_STEP = 0.1


@dataclass(frozen=True)
class FeedbackOnlyLaw:
    """A law's feedback ``u = -K x~`` without its feedforward (``K_w = None``): what acts in a real sea,
    which does not give the law its exosystem's state. Satisfies the simulator's law protocol.

    Examples
    --------
    >>> fb = feedback_only(law)          # doctest: +SKIP
    >>> fb.K_w is None                   # doctest: +SKIP
    True
    """

    K: np.ndarray
    A: np.ndarray
    A1: np.ndarray
    tau: float
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    disturbance_names: tuple[str, ...] | None
    position_frame: str = "ned"
    K_w: None = None
    exosystem: None = None


def feedback_only(law) -> FeedbackOnlyLaw:
    """The feedback part of a :class:`~auv_symbolic.SuppressionLaw` (:class:`FeedbackOnlyLaw`)."""
    return FeedbackOnlyLaw(K=law.K, A=law.A, A1=law.A1, tau=float(law.tau), state_names=tuple(law.state_names),
                           input_names=tuple(law.input_names), disturbance_names=tuple(law.disturbance_names),
                           position_frame=str(getattr(law, "position_frame", "ned")))


@dataclass(frozen=True, eq=False)
class LoopAnalysis:
    """Margins, delay interval and sea-state statistics of a case's law on the whole linearised vehicle.

    Each part is None when it failed, with the reason in :attr:`failures` (a loop unstable at
    the design delay has no delay interval and margins that mean nothing).

    Attributes
    ----------
    margins : LoopMargins or None
        Each actuator loop broken at the plant input (loop-at-a-time), exact delays.
    interval : DelayInterval or None
        Plant delays (s) for which the fixed law keeps the whole linearised vehicle stable.
    statistics : ResponseStatistics or None
        Predicted standard deviations in the case's sea under the feedback-only law
        (a real sea does not give the law its exosystem state), with the saturation
        fraction of each actuator at the vehicle's limits.
    statistics_ideal : ResponseStatistics or None
        The same with the feedforward the design gives every harmonic (the limit of a
        law designed on an exosystem that holds the whole sea).
    sea : Jonswap
    failures : dict
        ``part -> message`` of each part that failed.
    """

    margins: LoopMargins | None
    interval: DelayInterval | None
    statistics: ResponseStatistics | None
    statistics_ideal: ResponseStatistics | None
    sea: Jonswap
    failures: Mapping[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (``margins.json``): units as in each result's own ``to_dict``; a failed part is None."""
        def d(x):
            return None if x is None else x.to_dict()
        return {"loop_margins": d(self.margins), "delay_interval": d(self.interval),
                "sea_state": {"spectrum": {"name": "Jonswap", **dict(vars(self.sea))},
                              "feedback_only": d(self.statistics), "ideal_feedforward": d(self.statistics_ideal)},
                "failures": dict(self.failures)}


@one_blas_thread  # small matrices: threads cost more than they give (0.5 s against 1.5-4 s on 2 busy cores)
def analyse_loop(case: Case) -> LoopAnalysis:
    """Margins, the delay interval and the sea-state statistics of ``case.law`` on ``case.linear_full``.

    Parameters
    ----------
    case : Case
        From :func:`~.case.build_case`.

    Returns
    -------
    LoopAnalysis

    Examples
    --------
    >>> analysis = analyse_loop(build_case(CaseConfig()))       # doctest: +SKIP
    >>> analysis.interval.tau_max                               # doctest: +SKIP
    0.7935...
    """
    if not isinstance(case, Case):
        raise ArgumentTypeError(f"analyse_loop needs a Case (app.case.build_case), got {type(case).__name__}")
    lin, law, cfg = case.linear_full, case.law, case.config
    sea = Jonswap(hs=cfg.hs, tp=cfg.tp)
    kw = dict(outputs=list(cfg.states), body=wave_body(case.vehicle), limits=case.model)
    parts = {"margins": lambda: loop_margins(lin, law), "interval": lambda: delay_interval(lin, law),
             "statistics": lambda: response_statistics(lin, law, sea, **kw),
             "statistics_ideal": lambda: response_statistics(lin, law, sea, feedforward="ideal", **kw)}
    done: dict[str, Any] = {}
    failures: dict[str, str] = {}
    for part, compute in parts.items():
        try:
            done[part] = compute()
        except AuvSymbolicError as exc:
            done[part] = None
            failures[part] = " ".join(str(exc).split())
    return LoopAnalysis(sea=sea, failures=failures, **done)


@dataclass(frozen=True, eq=False)
class StabilityChart:
    """The rightmost closed-loop root over plant delay x speed, the law designed at each speed.

    Attributes
    ----------
    speeds : (S,) ndarray
        Trim speeds (m/s); at each, the case is set up again and its law designed for the case's tau.
    taus : (T,) ndarray
        Plant delays (s).
    abscissa : (S, T) ndarray
        Spectral abscissa of the closed loop (1/s); nan in a row whose case failed.
    intervals : tuple of DelayInterval or None
        Each speed's stable interval (None where it failed).
    failures : dict
        ``speed -> message`` of the speeds whose case or interval failed.
    """

    speeds: np.ndarray
    taus: np.ndarray
    abscissa: np.ndarray
    intervals: tuple
    failures: Mapping[float, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"speeds": self.speeds.tolist(), "taus": self.taus.tolist(), "abscissa": self.abscissa.tolist(),
                "intervals": [None if iv is None else iv.to_dict() for iv in self.intervals],
                "failures": {f"{k:g}": v for k, v in self.failures.items()},
                "units": "speeds in m/s, taus in s, abscissa in 1/s (law designed at each speed for the case's tau)"}


@one_blas_thread
def stability_chart(config: CaseConfig, speeds: Sequence[float], points: int = 25,
                    tau_limit: float | None = None) -> StabilityChart:
    """The data of the stability chart: one design case per speed, its interval and its abscissa over delays.

    The delays run from 0 to ``tau_limit`` (default: 1.25 times the largest finite end of the
    intervals, or 5 ``config.tau`` when every interval is unbounded) at ``points`` equal steps, with
    points just inside and outside each interval's end added.

    Examples
    --------
    >>> chart = stability_chart(CaseConfig(), [1.0, 1.5])   # doctest: +SKIP
    """
    speeds = np.array([positive_number(s, "speed (m/s)") for s in speeds], dtype=float)
    points = whole_number(points, "points", 2)
    cases, intervals, failures = [], [], {}
    for U in speeds:
        try:
            case = build_case(replace(config, speed=float(U)))
            iv = delay_interval(case.linear_full, case.law)
        except AuvSymbolicError as exc:
            failures[float(U)] = " ".join(str(exc).split())
            cases.append(None)
            intervals.append(None)
            continue
        cases.append(case)
        intervals.append(iv)
    ends = [iv.tau_max for iv in intervals if iv is not None and math.isfinite(iv.tau_max)]
    hi = tau_limit if tau_limit is not None else (1.25 * max(ends) if ends else 5.0 * config.tau)
    hi = positive_number(hi, "tau_limit (s)")
    taus = np.linspace(0.0, hi, points)
    extra = [e * f for iv in intervals if iv is not None for e in (iv.tau_min, iv.tau_max)
             if 0.0 < e < hi for f in (0.99, 1.01)]
    taus = np.unique(np.concatenate([taus, extra]))
    abscissa = np.full((speeds.size, taus.size), np.nan)
    for k, case in enumerate(cases):
        if case is not None:
            abscissa[k] = abscissa_over_delay(case.linear_full, case.law, taus)
    return StabilityChart(speeds, taus, abscissa, tuple(intervals), failures)


@dataclass(frozen=True, eq=False)
class SimulatedStatistics:
    """Standard deviations of an ensemble of runs in the case's sea (the feedback-only law), with their
    Monte Carlo standard error.

    Each run ``k`` is a fresh draw of the sea (its own seed: frequencies in their bins and phases);
    ``v_k`` is its variance over the window ``[settle, settle + run_time]``. The runs are
    independent, so the ensemble's variance ``mean_k v_k`` has the standard error
    ``sd(v_k) / sqrt(runs)`` (central limit theorem; ``sd`` from the runs themselves, no model of
    the process), and the ensemble standard deviation ``sigma = sqrt(mean_k v_k)`` has, to first
    order (the delta method), the relative standard error ``sd(v_k) / (2 sqrt(runs) mean_k v_k)``.
    That error holds every source of run-to-run scatter: the finite window (close frequencies
    do not average out), and the sea's own discretisation (where each harmonic falls in its bin).

    Attributes
    ----------
    names : tuple of str
        The signals (states or inputs of the plant).
    std : (k,) ndarray
        ``sqrt(mean_k v_k)`` (signal units).
    spread : (k,) ndarray
        Relative standard error of ``std`` (as above).
    plant : str
        ``"linear"`` (the linearised whole vehicle) or ``"nonlinear"`` (the nonlinear delayed vehicle).
    runs, components : int
    run_time, settle, step : float
        Window (s) after a settling time (s), collocation step (s).
    per_run : (runs, k) ndarray
        ``v_k`` (squared signal units).
    wall_time : float
        Seconds the ensemble took.
    """

    names: tuple[str, ...]
    std: np.ndarray
    spread: np.ndarray
    plant: str
    runs: int
    components: int
    run_time: float
    settle: float
    step: float
    per_run: np.ndarray
    wall_time: float = float("nan")

    def as_mapping(self) -> dict[str, float]:
        return dict(zip(self.names, self.std.tolist()))

    def to_dict(self) -> dict[str, Any]:
        return {"names": list(self.names), "std": self.std.tolist(), "relative_standard_error": self.spread.tolist(),
                "plant": self.plant, "runs": self.runs, "components": self.components, "run_time_s": self.run_time,
                "settle_s": self.settle, "step_s": self.step, "variance_per_run": self.per_run.tolist(),
                "wall_time_s": self.wall_time, "law": "feedback only (K_w off)",
                "standard_error": "sd(v_k) / (2 sqrt(runs) mean(v_k)) of sqrt(mean(v_k)), v_k each run's "
                                  "variance over the window (independent runs: CLT and the delta method)"}


def ensemble_statistics(case: Case, names: Sequence[str], *, plant: str = "linear", runs: int = 100,
                        components: int = 100, run_time: float = 600.0, settle: float = 100.0,
                        chunk: int = 25, first_seed: int = 1000) -> SimulatedStatistics:
    """Simulate ``runs`` closed loops in the case's sea with :func:`~auv_symbolic.simulate.simulate_ensemble`,
    each a fresh draw of ``components`` wave harmonics (seeds ``first_seed``, ``first_seed + 1``, ...), under
    :func:`feedback_only` of the law, and measure each signal's standard deviation.

    Parameters
    ----------
    case : Case
    names : sequence of str
        States or inputs of the plant.
    plant : {"linear", "nonlinear"}
        The linearised whole vehicle or the nonlinear delayed vehicle (``case.nonlinear_plant()``).
    runs : int
        At least 2 (the standard error needs two).
    components, run_time, settle
        Harmonics per run; the averaging window (s) after ``settle`` (s).
    chunk : int
        Runs per :func:`simulate_ensemble` call (only the variances are kept, so memory stays that
        of ``chunk`` trajectories).

    Returns
    -------
    SimulatedStatistics

    Raises
    ------
    SimulationError
        If a run fails (its message says which run and why).

    Examples
    --------
    >>> sim = ensemble_statistics(build_case(CaseConfig()), ["z_d", "theta"], runs=2)   # doctest: +SKIP
    """
    import time

    runs = whole_number(runs, "runs", 2)
    components = whole_number(components, "components", 1)
    chunk = whole_number(chunk, "chunk", 1)
    run_time = positive_number(run_time, "run_time (s)")
    settle = positive_number(settle, "settle (s)")
    if plant not in ("linear", "nonlinear"):
        raise ArgumentValueError(f"plant must be 'linear' or 'nonlinear', got {plant!r}")
    cfg = case.config
    sim_plant = LinearPlant(case.linear_full) if plant == "linear" else case.nonlinear_plant()
    signals = tuple(sim_plant.state_names) + tuple(sim_plant.input_names)
    for name in names:
        if name not in signals:
            raise ArgumentValueError(f"no signal {name!r} in the {plant} plant: states {list(sim_plant.state_names)}, "
                                     f"inputs {list(sim_plant.input_names)}")
    fb = feedback_only(case.law)
    h = collocation_step(cfg.tau, RUN_STEP)
    sea = Jonswap(hs=cfg.hs, tp=cfg.tp)
    t0 = time.perf_counter()
    variances = []
    for start in range(0, runs, chunk):
        exos = [wave_exosystem(sea, n_components=components, seed=first_seed + k, depth=cfg.depth, speed=cfg.speed,
                               body=wave_body(case.vehicle)) for k in range(start, min(runs, start + chunk))]
        ens = simulate_ensemble(sim_plant, fb, [EnsembleRun(exosystem=e, label=f"seed {first_seed + start + i}")
                                                for i, e in enumerate(exos)], exosystem=exos[0],
                                t_end=settle + run_time, h=h)
        if ens.failures:
            k, message = next(iter(ens.failures.items()))
            raise SimulationError(f"{plant}-plant sea-state run {start + k} (seed {first_seed + start + k}) failed: "
                                  f"{message}")
        for tr in ens.trajectories:
            keep = tr.t >= settle
            stack = np.vstack([tr.x_dev, tr.u_dev])
            variances.append([float(np.var(stack[signals.index(n), keep])) for n in names])
        del ens
    v = np.array(variances)
    mean = v.mean(axis=0)
    std = np.sqrt(mean)
    spread = v.std(axis=0, ddof=1) / (2.0 * math.sqrt(runs) * np.where(mean > 0, mean, 1.0))
    return SimulatedStatistics(tuple(names), std, spread, plant, runs, components, run_time, settle, h, v,
                               time.perf_counter() - t0)


@dataclass(frozen=True, eq=False)
class AnalyseResult:
    """Everything :func:`run_analyse` computed.

    Attributes
    ----------
    case : Case
    loop : LoopAnalysis
        On the whole linearised vehicle.
    interval_subsystem : DelayInterval
        The law's subsystem alone (what the loop it closes tolerates; the rest of the vehicle may
        limit the delay first).
    omega : (F,) ndarray
        Frequencies of the Bode and singular-value plots (rad/s).
    pade_orders : tuple of int
        Pade approximants of the plant delay drawn against the exact response.
    chart : StabilityChart
    simulated : SimulatedStatistics or None
        The linear-plant ensemble (None when no runs were asked for).
    simulated_nonlinear : SimulatedStatistics or None
        The nonlinear-plant ensemble beside it (None when no runs were asked for): its difference
        from the prediction is the measured effect of the nonlinearity.
    timings : mapping of str to float
    """

    case: Case
    loop: LoopAnalysis
    interval_subsystem: DelayInterval
    omega: np.ndarray
    pade_orders: tuple[int, ...]
    chart: StabilityChart
    simulated: SimulatedStatistics | None
    simulated_nonlinear: SimulatedStatistics | None
    timings: Mapping[str, float]


def run_analyse(config: CaseConfig = CaseConfig(), *, pade_orders: Sequence[int] = (2, 4),
                speeds: Sequence[float] | None = None, chart_points: int = 25, runs: int = 100,
                nonlinear_runs: int = 4, components: int = 100, run_time: float = 600.0,
                progress: bool = True) -> AnalyseResult:
    """Analyse one design case's loop exactly.

    Parameters
    ----------
    config : CaseConfig
    pade_orders : sequence of int
        Orders of the Pade approximants compared with the exact delay in the Bode and
        singular-value plots.
    speeds : sequence of float, optional
        Speeds (m/s) of the stability chart; default ``speed x SPEED_FACTORS`` (0.5, 0.75, 1, 1.2).
    chart_points : int
        Plant delays of the chart (equally spaced from 0; points at each interval's ends added).
    runs, nonlinear_runs, components, run_time : int, int, int, float
        Linear-plant and nonlinear-plant runs (0: none, else at least 2) of ``components`` harmonics
        each, averaged over ``run_time`` seconds after 100 s (:func:`ensemble_statistics`; 100 linear
        runs take about 25 s, a nonlinear run about 20 s).
    progress : bool

    Returns
    -------
    AnalyseResult

    Raises
    ------
    DesignError
        A part of the loop analysis failed (e.g. the loop is unstable at the design delay).

    Examples
    --------
    >>> result = run_analyse(CaseConfig(), runs=2, progress=False)   # doctest: +SKIP
    """
    from tqdm.auto import tqdm

    if not isinstance(config, CaseConfig):
        raise ArgumentTypeError(f"run_analyse needs a CaseConfig, got {type(config).__name__}. "
                                "Fix: run_analyse(CaseConfig(...)) or CaseConfig.for_vehicle(name)")
    orders = tuple(whole_number(N, "pade order", 1) for N in pade_orders)
    runs = whole_number(runs, "runs", 0)
    nonlinear_runs = whole_number(nonlinear_runs, "nonlinear_runs", 0)
    if 1 in (runs, nonlinear_runs):
        raise ArgumentValueError("runs and nonlinear_runs must be 0 (no simulations) or at least 2 (the standard "
                                 "error needs two)")
    speeds = [config.speed * f for f in SPEED_FACTORS] if speeds is None else list(speeds)
    steps = tqdm(total=6, desc="analyse", unit="step", disable=not progress)
    timings: dict[str, float] = {}

    def step(label):
        steps.set_postfix_str(label)
        return timed_stage(timings, label)

    with step("case"):
        case = build_case(config)
    steps.update()
    with step("margins, interval, statistics"):
        loop = analyse_loop(case)
    steps.update()
    if loop.failures:
        steps.close()
        raise DesignError("the loop analysis of the design case failed: " + "; ".join(
            f"{part}: {message}" for part, message in loop.failures.items()))
    with step("subsystem interval"), one_blas_thread:
        sub = delay_interval(case.linear, case.law)
    steps.update()
    with step("stability chart"):
        chart = stability_chart(config, speeds, chart_points)
    steps.update()
    simulated = simulated_nl = None
    kw = dict(components=components, run_time=run_time)
    if runs:
        with step("sea-state runs, linear plant"):
            simulated = ensemble_statistics(case, loop.statistics.names, plant="linear", runs=runs, **kw)
    steps.update()
    if nonlinear_runs:
        with step("sea-state runs, nonlinear plant"):
            simulated_nl = ensemble_statistics(case, loop.statistics.names, plant="nonlinear", runs=nonlinear_runs,
                                               **kw)
    steps.update()
    steps.close()
    return AnalyseResult(case, loop, sub, np.logspace(-2.0, 2.0, 600), orders, chart, simulated, simulated_nl,
                         timings)
