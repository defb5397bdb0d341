"""The end-to-end job behind ``auv-symbolic demo``: one design case (a vehicle, a
trim point, the paper's law designed on a named subsystem of the exact
linearisation) checked on the linearised and on the nonlinear delayed plant::

    build_case -> characteristic_roots -> simulate (linear, nonlinear, open loop)
               -> compare, amplitude_sweep -> disturbance off: decay from an offset
               -> commanded manoeuvres (:mod:`.manoeuvres`: stern-plane steps, depth changes)
               -> the exact loop analysis: margins, delay interval, sea-state statistics

:func:`run_demo` returns a :class:`DemoResult` (objects, not files);
:func:`auv_symbolic.app.report.write_demo_outputs` turns it into PNG figures,
``results.json``, ``matrices.npz`` and ``report.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..compare import AmplitudeSweep, Comparison, amplitude_sweep, compare, nonlinear_remainder_by_term
from ..linear.roots import CharacteristicRoots, IncompleteRootsWarning, characteristic_roots
from ..errors import ArgumentTypeError
from ..costs import average_cost
from ..simulate import LinearPlant, NonlinearPlant, simulate
from .analyse import LoopAnalysis, analyse_loop
from .case import Case, CaseConfig, amplitude_runs, build_case, simulator_pool, timed_stage
from .manoeuvres import manoeuvres_apply, run_manoeuvres


@dataclass(frozen=True, eq=False)
class DemoResult:
    """Everything :func:`run_demo` computed.

    Attributes
    ----------
    case : Case
        The design case set up (config, model, trim, linearisations, waves, law).
    roots : CharacteristicRoots
        The 12 rightmost characteristic roots of the subsystem's delay system.
    vehicle_roots : CharacteristicRoots
        The 12 rightmost of the whole vehicle's (positions and heading left
        out: they only integrate); a root out here is one the law cannot remove.
    trajectories : mapping of str to Trajectory
        ``"linear, closed loop"``, ``"nonlinear, closed loop"``, ``"linear
        subsystem, closed loop"``, ``"linear, open loop"``, ``"nonlinear, open loop"``.
    comparison : Comparison
        Nonlinear against linear closed loop at the nominal sea.
    truncation : Comparison
        The subsystem's own linear response against the whole linearised vehicle.
    sweep : AmplitudeSweep
        Linear against nonlinear over ``config.amplitudes``; ``extra`` holds the
        fraction of time at the actuator limits and the nonlinear remainder by term.
    decay : dict
        The nonlinear closed loop with the waves off (:func:`disturbance_off_decay`).
    costs : dict
        The average index of eq. (22), analytic and simulated (linear subsystem).
    timings : mapping of str to float
        Wall time (s) of each stage.
    manoeuvres : Manoeuvres or None
        Stern-plane steps and depth changes, linear against nonlinear (:mod:`.manoeuvres`);
        None when the law does not regulate the depth through the stern plane.
    analysis : LoopAnalysis, optional
        Margins, delay interval and sea-state statistics of the law on the whole linearised
        vehicle (:func:`~.analyse.analyse_loop`).
    """

    case: Case
    roots: CharacteristicRoots
    vehicle_roots: CharacteristicRoots
    trajectories: Mapping[str, Any]
    comparison: Comparison
    truncation: Comparison
    sweep: AmplitudeSweep
    decay: dict
    costs: dict
    timings: Mapping[str, float]
    manoeuvres: Any = None
    analysis: LoopAnalysis | None = None


def run_demo(config: CaseConfig = CaseConfig(), progress: bool = True) -> DemoResult:
    """Check the law of one design case end to end.

    Parameters
    ----------
    config : CaseConfig
    progress : bool
        Show tqdm progress over the steps and the amplitude sweep.

    Returns
    -------
    DemoResult

    Raises
    ------
    ArgumentTypeError
        If ``config`` is no :class:`CaseConfig`.
    AuvSymbolicError
        From whichever step fails (unknown vehicle, unreachable speed, bad
        delay term, undesignable law, diverging simulation), with its cause.

    Examples
    --------
    >>> result = run_demo(CaseConfig(t_end=10.0), progress=False)   # doctest: +SKIP
    >>> result.sweep.slope                                           # doctest: +SKIP
    2.0...
    """
    from tqdm.auto import tqdm

    if not isinstance(config, CaseConfig):
        raise ArgumentTypeError(f"run_demo needs a CaseConfig, got {type(config).__name__}. "
                                "Fix: run_demo(CaseConfig(...)) or CaseConfig.for_vehicle(name)")
    steps = tqdm(total=9, desc="demo", unit="step", disable=not progress)
    steps.set_postfix_str("model, trim, linearise and design")
    case = build_case(config)
    timings: dict[str, float] = dict(case.timings)
    steps.update(len(case.timings))

    def step(label):
        steps.set_postfix_str(label)
        return timed_stage(timings, label)

    model, op, law = case.model, case.op, case.law
    with step("characteristic roots"), warnings.catch_warnings():
        # the report lists the roots found; a low-rank A1 leaves fewer than 12 certified (all right of a line)
        warnings.simplefilter("ignore", IncompleteRootsWarning)
        roots = characteristic_roots(case.linear, count=12)
        # the whole vehicle's delay system (positions and heading left out: they only integrate);
        # the law acts on the subsystem only, so a root out here is one it cannot remove
        full = case.linear_full
        vehicle_roots = characteristic_roots(
            full.select(states=[n for n in full.state_names if n not in ("x_n", "y_e", "psi")]), count=12)
    steps.update()

    w0 = np.asarray(case.waves.w0, dtype=float)
    nonlinear_plant = case.nonlinear_plant()
    # the law is designed on the subsystem but checked on the whole linearised vehicle; the
    # subsystem's own response is kept to show what leaving the other states out costs (a
    # first-order difference)
    linear_plant = case.linear_plant()

    sim = simulator_pool(case.waves, w0, config.t_end, config.step)
    # every amplitude (the nominal 1 included) of each closed loop is one ensemble: one compiled step,
    # one mapped evaluation per chunk of steps for all of them
    scales = sorted(set(config.amplitudes) | {1.0})

    with step("simulate"):
        runs = {name: dict(zip(scales, amplitude_runs(plant, law, case.waves, w0, scales, config.t_end, config.step)))
                for name, plant in (("linear", linear_plant), ("nonlinear", nonlinear_plant))}
        trajectories = {
            "linear, closed loop": _trajectory(runs["linear"][1.0]),
            "nonlinear, closed loop": _trajectory(runs["nonlinear"][1.0]),
            "linear subsystem, closed loop": sim(LinearPlant(case.linear), law),
            "linear, open loop": sim(linear_plant, None),
            "nonlinear, open loop": sim(NonlinearPlant(model, op), None),
        }
    steps.update()
    signals = dict(states=config.states, inputs=config.inputs)
    with step("compare"):
        comparison = compare(trajectories["linear, closed loop"], trajectories["nonlinear, closed loop"], **signals)
        truncation = compare(trajectories["linear, closed loop"], trajectories["linear subsystem, closed loop"],
                             **signals)
        saturation, remainders = [], []

        def run(scale: float):
            nonlinear = _trajectory(runs["nonlinear"][scale])
            saturation.append(saturated_fraction(nonlinear, model, config.inputs))
            remainders.append(nonlinear_remainder_by_term(model, op, nonlinear))
            return _trajectory(runs["linear"][scale]), nonlinear

        small = [a for a in config.amplitudes if a <= 1.0]
        sweep = amplitude_sweep(run, config.amplitudes, states=config.states,
                                fit_range=(min(small), max(small)) if len(small) >= 2 else None,
                                progress=progress)
        sweep.extra["saturated_fraction"] = saturation
        sweep.extra["nonlinear_remainder_by_term"] = remainders
    steps.update()
    with step("decay"):
        decay = disturbance_off_decay(case)
    steps.update()
    manoeuvres = None
    if manoeuvres_apply(case):
        with step("manoeuvres"):
            manoeuvres = run_manoeuvres(case)
    steps.update()
    with step("margins, delay interval, sea state"):
        analysis = analyse_loop(case)
    steps.update()
    steps.close()

    lin_cl = trajectories["linear subsystem, closed loop"]  # x_tilde and u of the design model
    settle = lin_cl.t >= 0.5 * config.t_end  # average over the second half, after the transient
    Q, R = np.diag(config.q_weights), np.diag(config.r_weights)
    costs = {
        "average_index_eq22_analytic": float(law.average_cost(w0)),
        "average_index_eq22_linear_simulated": float(average_cost(
            lin_cl.t[settle], lin_cl.x_tilde[:, settle], lin_cl.u_dev[:, settle], Q, R)),
    }
    return DemoResult(case, roots, vehicle_roots, trajectories, comparison, truncation, sweep, decay, costs,
                      timings, manoeuvres, analysis)


def _trajectory(result):
    """The trajectory of an amplitude run, or the SimulationError that ended it, raised."""
    if isinstance(result, Exception):
        raise result
    return result


def saturated_fraction(traj, model, inputs: Sequence[str], margin: float = 1e-9) -> dict[str, float]:
    """Fraction of the run each named input spends at its actuator limit.

    Examples
    --------
    >>> saturated_fraction(nonlinear_traj, model, ["delta_s"])   # doctest: +SKIP
    {'delta_s': 0.0}
    """
    out = {}
    for name in inputs:
        k = list(model.input_names).index(name)
        j = list(traj.input_names).index(name)
        u = np.asarray(traj.u[j])
        lo, hi = float(model.input_lower[k]), float(model.input_upper[k])
        out[name] = float(np.mean((u <= lo + margin * max(1.0, abs(lo))) | (u >= hi - margin * max(1.0, abs(hi)))))
    return out


#: initial offsets of the disturbance-off run (m, rad, m/s, rad/s), applied to the law's states
DECAY_OFFSETS = {"z_d": 0.5, "theta": math.radians(2.0), "w": 0.05, "q": math.radians(0.5),
                 "phi": math.radians(2.0), "psi": math.radians(2.0), "v": 0.05, "r": math.radians(0.5)}


def disturbance_off_decay(case: Case, t_end: float = 60.0) -> dict[str, Any]:
    """Nonlinear closed loop with the disturbance off, from an initial offset.

    Starts from the trim trajectory displaced in every state of the law's
    subsystem (:data:`DECAY_OFFSETS`: 0.5 m depth, 2 deg pitch, 0.05 m/s
    heave, 0.5 deg/s pitch rate, as history on ``[-tau, 0]``) and reports the
    peak and final deviation, so "bounded and decaying" is a number.

    Returns
    -------
    dict
        ``t_end`` (s), ``initial``, ``peak``, ``final`` (state name -> absolute
        deviation), ``decay_ratio`` (largest final / initial) and ``trajectory``.
    """
    model, op, law = case.model, case.op, case.law
    x_start = np.array(op.x, dtype=float)
    for name in law.state_names:
        if name in DECAY_OFFSETS:
            x_start[list(model.state_names).index(name)] += DECAY_OFFSETS[name]
    # w0 = 0 explicitly: with exosystem None, simulate() would take the law's waves and their w0
    traj = simulate(case.nonlinear_plant(), law, law.exosystem, w0=np.zeros(law.exosystem.n_states), t_end=t_end,
                    h=case.config.step, history=lambda t: op.reference_state(t) + (x_start - op.x)[:, None])
    idx = [list(traj.state_names).index(n) for n in law.state_names]
    dev = np.abs(traj.x_dev[idx])
    initial = dev[:, 0]
    final = dev[:, -1]
    peak = dev.max(axis=1)
    return {
        "t_end": t_end,
        "initial": dict(zip(law.state_names, initial.tolist())),
        "peak": dict(zip(law.state_names, peak.tolist())),
        "final": dict(zip(law.state_names, final.tolist())),
        "decay_ratio": float(np.max(final / np.where(initial > 0, initial, np.inf))),
        "trajectory": traj,
    }
