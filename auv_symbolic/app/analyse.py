"""The job behind ``auv-symbolic analyse``, and the analysis section of the demo's report: the exact
analysis of a design case's delayed loop (:mod:`auv_symbolic.analysis`, no Pade anywhere)::

    build_case -> analyse_loop: loop_margins, delay_interval (whole linearised vehicle),
                  response_statistics in the case's sea (feedback only; the ideal feedforward)
               -> delay_interval of the law's subsystem alone
               -> stability chart: per speed a design case, the rightmost closed-loop root over
                  the plant's delay, and its interval
               -> linear-plant runs in a many-component sea under the feedback-only law: the
                  simulated standard deviations the prediction is checked against

:func:`run_analyse` returns an :class:`AnalyseResult` (objects, not files);
:mod:`.analyse_report` turns it into figures, ``margins.json`` and ``report.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np

from .._arrays import positive_number, whole_number
from ..analysis import (DelayInterval, LoopMargins, ResponseStatistics, abscissa_over_delay, delay_interval,
                        loop_margins, response_statistics)
from ..disturbance import Jonswap, wave_exosystem
from ..errors import ArgumentTypeError, ArgumentValueError, AuvSymbolicError, DesignError
from ..simulate import LinearPlant, collocation_step, simulate
from .case import Case, CaseConfig, build_case, timed_stage, wave_body

#: the stability chart's default speeds, as factors of the case's (NPS AUV II trims up to 1.9 m/s)
SPEED_FACTORS = (0.5, 0.75, 1.0, 1.2)

#: the longest collocation step of the linear-plant runs (s): waves below 2 rad/s, Radau IIA of order 5
RUN_STEP = 0.05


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
    """Standard deviations of linear-plant runs in a many-component sea (the feedback-only law).

    Attributes
    ----------
    names : tuple of str
        The signals (the prediction's names).
    std : (k,) ndarray
        Mean over the runs of each run's standard deviation after ``settle`` (signal units).
    spread : (k,) ndarray
        Relative standard error of that mean (the runs' spread over ``sqrt(runs)``).
    runs, components : int
    run_time, settle, step : float
        Averaged window (s) after a settling time (s), collocation step (s).
    per_run : (runs, k) ndarray
    """

    names: tuple[str, ...]
    std: np.ndarray
    spread: np.ndarray
    runs: int
    components: int
    run_time: float
    settle: float
    step: float
    per_run: np.ndarray

    def as_mapping(self) -> dict[str, float]:
        return dict(zip(self.names, self.std.tolist()))

    def to_dict(self) -> dict[str, Any]:
        return {"names": list(self.names), "std": self.std.tolist(), "relative_standard_error": self.spread.tolist(),
                "runs": self.runs, "components": self.components, "run_time_s": self.run_time,
                "settle_s": self.settle, "step_s": self.step, "per_run": self.per_run.tolist(),
                "plant": "linearised whole vehicle", "law": "feedback only (K_w off)"}


def simulate_statistics(case: Case, names: Sequence[str], runs: int = 8, components: int = 100,
                        run_time: float = 600.0, settle: float = 100.0, progress: bool = False) -> SimulatedStatistics:
    """Run the linearised whole vehicle ``runs`` times in the case's sea, each a fresh draw of
    ``components`` wave harmonics (seeds 1000, 1001, ...), under :func:`feedback_only` of the law.

    Examples
    --------
    >>> sim = simulate_statistics(build_case(CaseConfig()), ["z_d", "delta_s"], runs=2)   # doctest: +SKIP
    """
    from tqdm.auto import tqdm

    runs = whole_number(runs, "runs", 2)
    components = whole_number(components, "components", 1)
    run_time = positive_number(run_time, "run_time (s)")
    settle = positive_number(settle, "settle (s)")
    cfg, law = case.config, case.law
    plant = LinearPlant(case.linear_full)
    fb = feedback_only(law)
    h = collocation_step(cfg.tau, RUN_STEP)
    per_run = []
    for k in tqdm(range(runs), desc="sea-state runs", unit="run", disable=not progress, leave=False):
        exo = wave_exosystem(Jonswap(hs=cfg.hs, tp=cfg.tp), n_components=components, seed=1000 + k,
                             depth=cfg.depth, speed=cfg.speed, body=wave_body(case.vehicle))
        traj = simulate(plant, fb, exo, t_end=settle + run_time, h=h)
        keep = traj.t >= settle
        row = []
        for name in names:
            if name in traj.state_names:
                row.append(float(np.std(traj.x_dev[list(traj.state_names).index(name), keep])))
            elif name in traj.input_names:
                row.append(float(np.std(traj.u_dev[list(traj.input_names).index(name), keep])))
            else:
                raise ArgumentValueError(f"no signal {name!r} in the run: states {list(traj.state_names)}, "
                                         f"inputs {list(traj.input_names)}")
        per_run.append(row)
    per = np.array(per_run)
    mean = per.mean(axis=0)
    spread = per.std(axis=0, ddof=1) / math.sqrt(runs) / np.where(mean > 0, mean, 1.0)
    return SimulatedStatistics(tuple(names), mean, spread, runs, components, run_time, settle, h, per)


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
        None when no runs were asked for.
    timings : mapping of str to float
    """

    case: Case
    loop: LoopAnalysis
    interval_subsystem: DelayInterval
    omega: np.ndarray
    pade_orders: tuple[int, ...]
    chart: StabilityChart
    simulated: SimulatedStatistics | None
    timings: Mapping[str, float]


def run_analyse(config: CaseConfig = CaseConfig(), *, pade_orders: Sequence[int] = (2, 4),
                speeds: Sequence[float] | None = None, chart_points: int = 25, runs: int = 8,
                components: int = 100, run_time: float = 600.0, progress: bool = True) -> AnalyseResult:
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
    runs, components, run_time : int, int, float
        Linear-plant runs (0: none) of ``components`` harmonics, each averaged over ``run_time``
        seconds after 100 s.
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
    if runs == 1:
        raise ArgumentValueError("runs must be 0 (no simulations) or at least 2 (the spread needs two)")
    speeds = [config.speed * f for f in SPEED_FACTORS] if speeds is None else list(speeds)
    steps = tqdm(total=5, desc="analyse", unit="step", disable=not progress)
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
    with step("subsystem interval"):
        sub = delay_interval(case.linear, case.law)
    steps.update()
    with step("stability chart"):
        chart = stability_chart(config, speeds, chart_points)
    steps.update()
    simulated = None
    if runs:
        with step("sea-state runs"):
            simulated = simulate_statistics(case, loop.statistics.names, runs, components, run_time,
                                            progress=progress)
    steps.update()
    steps.close()
    return AnalyseResult(case, loop, sub, np.logspace(-2.0, 2.0, 600), orders, chart, simulated, timings)
