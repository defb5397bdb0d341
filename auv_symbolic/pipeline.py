"""The end-to-end job behind ``auv-symbolic demo``: one vehicle, one trim point,
the paper's law designed on a named subsystem of the exact linearisation and
checked on the linearised and on the nonlinear delayed plant.

Every step is a public library call; this module only strings them together,
times them and collects the numbers a report needs::

    vehicle -> build_model(delay) -> trim -> linearise -> select -> delay_free
            -> wave_exosystem -> design_law -> simulate (linear, nonlinear, open loop)
            -> compare, amplitude_sweep

``run_demo`` returns a :class:`DemoResult`; ``write_demo_outputs`` turns it into
PNG figures, ``results.json``, ``matrices.npz`` and ``report.md``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .disturbance import FORCE_CHANNELS
from .errors import ShapeError

#: heave-pitch subsystem driven by the stern plane (DESIGN.md's example)
HEAVE_PITCH_STATES = ("w", "q", "z_d", "theta")


def step_for(tau: float, max_step: float) -> float:
    """Largest collocation step ``tau / N`` not above ``max_step`` (s): the simulator's own choice."""
    from .simulate import collocation_step

    return collocation_step(tau, max_step)


@dataclass(frozen=True)
class DemoConfig:
    """Settings of the end-to-end demo (defaults: NPS AUV II, heave-pitch, JONSWAP sea).

    Attributes
    ----------
    vehicle : str
        Vehicle name under ``models/`` or a TOML path.
    speed : float
        Straight-and-level trim speed (m/s).
    depth : float
        Trim and wave-force depth below the mean surface (m).
    tau : float
        State delay (s).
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
        ``tau / N`` not above 0.02 s (:func:`step_for`).
    amplitudes : tuple of float
        Scale factors of the wave state for the linear-vs-nonlinear sweep.
    saturation : bool
        Saturate the nonlinear plant's actuators at the vehicle's limits.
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
        if self.step is None and isinstance(self.tau, (int, float)) and math.isfinite(self.tau) and self.tau > 0:
            object.__setattr__(self, "step", step_for(float(self.tau), 0.02))
        if len(self.q_weights) != len(self.states):
            raise ShapeError(f"{len(self.q_weights)} Q weights for {len(self.states)} states {self.states}")
        if len(self.r_weights) != len(self.inputs):
            raise ShapeError(f"{len(self.r_weights)} R weights for {len(self.inputs)} inputs {self.inputs}")
        for name in ("speed", "tau", "hs", "tp", "t_end"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ShapeError(f"{name} must be a positive finite number, got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, eq=False)
class DemoResult:
    """Everything ``run_demo`` computed (objects, not files)."""

    config: DemoConfig
    model: Any
    op: Any
    linear_full: Any
    linear: Any
    delay_free_model: Any
    roots: Any
    exosystem: Any
    law: Any
    trajectories: dict
    comparison: Any
    sweep: Any
    costs: dict
    timings: dict
    decay: dict = field(default_factory=dict)
    vehicle_roots: Any = None
    truncation: Any = None


class _Timer:
    def __init__(self, timings: dict, key: str):
        self.timings, self.key = timings, key

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.timings[self.key] = time.perf_counter() - self.start


def wave_body(vehicle):
    """The :class:`~auv_symbolic.disturbance.SlenderBody` of a vehicle: its length,
    its displaced volume ``B / (rho g)`` and its water density."""
    from .disturbance import SlenderBody

    d = vehicle.derived
    return SlenderBody(length=float(d["length"]), volume=float(d["B"]) / (float(d["rho"]) * float(d["g"])),
                       rho=float(d["rho"]))


def demo_waves(vehicle, cfg: "DemoConfig"):
    """The demo's JONSWAP wave exosystem for ``vehicle`` at the trim speed and depth."""
    import auv_symbolic as auv

    return auv.wave_exosystem(auv.Jonswap(hs=cfg.hs, tp=cfg.tp), n_components=cfg.n_components, seed=cfg.seed,
                              depth=cfg.depth, speed=cfg.speed, body=wave_body(vehicle))


def design_on_subsystem(config: "DemoConfig", vehicle, model, op):
    """Linearise at ``op``, pick the subsystem by name and design the law against the demo's waves.

    Returns
    -------
    lin_full, lin, waves, law
        The whole vehicle's ``LinearDelayModel``, the subsystem's, the wave
        ``Exosystem`` and the ``SuppressionLaw``.
    """
    import auv_symbolic as auv

    lin_full = auv.linearise(model, op)
    lin = lin_full.select(states=config.states, inputs=config.inputs, disturbances=FORCE_CHANNELS)
    waves = demo_waves(vehicle, config)
    law = auv.design_law(auv.delay_free(lin), Q=np.diag(config.q_weights), R=np.diag(config.r_weights),
                         exosystem=waves)
    return lin_full, lin, waves, law


def simulator_pool(exosystem, w0, t_end: float, h: float):
    """``run(plant, law, scale)``: the closed loop driven from ``w0 = scale * w0``.

    One :class:`~auv_symbolic.simulate.Simulator` (one compiled step, 0.2-0.4 s
    to build) per (plant, law) pair, reused for every scale: an amplitude only
    changes the exosystem's initial state, not the step.
    """
    import auv_symbolic as auv

    w0 = np.asarray(w0, dtype=float)
    simulators: dict = {}

    def run(plant, law, scale: float = 1.0):
        key = (id(plant), id(law))
        if key not in simulators:
            # the pair is kept alive with its Simulator, so its id() cannot be reused meanwhile
            simulators[key] = (auv.Simulator(plant, law, exosystem, t_end=t_end, h=h), plant, law)
        return simulators[key][0].run(w0=scale * w0)
    return run


def closed_loop_margin(law, lin) -> float:
    """Real part of the rightmost root of the closed-loop delay system (1/s).

    That spectrum is ``eig(A - B K)`` together with the open-loop characteristic
    roots that are not eigenvalues of ``A`` (the law cannot move them). The
    roots are resolved right of the rightmost ``eig(A - B K)``, so an
    unmoved root there is never missed, however deep the design looked.
    """
    import auv_symbolic as auv

    placed = float(np.max(np.real(law.closed_loop_eigenvalues)))
    roots = np.asarray(auv.characteristic_roots(lin, right_of=placed).roots, dtype=complex)
    eig_a = np.linalg.eigvals(law.A)
    unmoved = [r.real for r in roots if np.min(np.abs(eig_a - r)) > 1e-6 * (1.0 + abs(r))]
    return max([placed, *unmoved])


def default_config_for(vehicle: str, **changes: Any) -> DemoConfig:
    """Demo settings suited to ``vehicle`` (REMUS 100 is 1.6 m long and slower)."""
    base: dict[str, Any] = {"vehicle": vehicle}
    if "remus" in Path(vehicle).stem.lower():
        # tau = 0.1 s, not 0.2: with the hydrodynamic loads 0.2 s late, REMUS's lightly damped
        # roll mode (6 rad/s) goes unstable (roots 0.265 +- 8.42j), which a heave-pitch law cannot touch
        base.update(speed=1.5, depth=5.0, tau=0.1, hs=1.0, tp=6.0)
    base.update({k: v for k, v in changes.items() if v is not None})
    return DemoConfig(**base)


def run_demo(config: DemoConfig = DemoConfig(), progress: bool = True) -> DemoResult:
    """Run the end-to-end check of the law on one vehicle.

    Parameters
    ----------
    config : DemoConfig
    progress : bool
        Show tqdm progress over the steps and the amplitude sweep.

    Returns
    -------
    DemoResult

    Raises
    ------
    AuvSymbolicError
        From whichever step fails (unknown vehicle, unreachable speed, bad
        delay term, undesignable law, diverging simulation), with its cause.
    """
    from tqdm.auto import tqdm

    import auv_symbolic as auv
    from .compare import amplitude_sweep, compare, nonlinear_remainder_by_term
    from .gains import average_cost

    timings: dict[str, float] = {}
    steps = tqdm(total=7, desc="demo", unit="step", disable=not progress)

    def step(label):
        steps.set_postfix_str(label)
        return _Timer(timings, label)

    with step("model"):
        vehicle = auv.load_vehicle(config.vehicle)
        model = auv.build_model(vehicle, delay=auv.StateDelay(tau=config.tau, terms=tuple(config.delay_terms)))
    steps.update()
    with step("trim"):
        op = auv.trim(model, auv.StraightLevel(speed=config.speed, depth=config.depth))
    steps.update()
    with step("linearise and design"):
        lin_full, lin, waves, law = design_on_subsystem(config, vehicle, model, op)
        dfree = law.delay_free_model
    steps.update()
    with step("characteristic roots"):
        roots = auv.characteristic_roots(lin, count=12)
        # the whole vehicle's delay system (positions and heading left out: they only integrate);
        # the law acts on the subsystem only, so a root out here is one it cannot remove
        vehicle_roots = auv.characteristic_roots(
            lin_full.select(states=[n for n in lin_full.state_names if n not in ("x_n", "y_e", "psi")]), count=12)
    steps.update()

    w0 = np.asarray(waves.w0, dtype=float)
    nonlinear_plant = auv.NonlinearPlant(model, op, saturation=True if config.saturation else None)
    # the law is designed on the subsystem but checked on the whole linearised vehicle (it acts
    # by name; the other inputs stay at trim): then linear and nonlinear differ only by the
    # nonlinearity, to second order in the amplitude. The subsystem's own response is kept to
    # show what leaving the other states out costs (a first-order difference).
    linear_plant = auv.LinearPlant(lin_full)

    sim = simulator_pool(waves, w0, config.t_end, config.step)

    with step("simulate"):
        trajectories = {
            "linear, closed loop": sim(linear_plant, law),
            "nonlinear, closed loop": sim(nonlinear_plant, law),
            "linear subsystem, closed loop": sim(auv.LinearPlant(lin), law),
            "linear, open loop": sim(linear_plant, None),
            "nonlinear, open loop": sim(auv.NonlinearPlant(model, op), None),
        }
    steps.update()
    signals = dict(states=config.states, inputs=config.inputs)
    with step("compare"):
        comparison = compare(trajectories["linear, closed loop"], trajectories["nonlinear, closed loop"], **signals)
        truncation = compare(trajectories["linear, closed loop"], trajectories["linear subsystem, closed loop"],
                             **signals)
        saturation, remainders = [], []

        def run(scale: float):
            nonlinear = sim(nonlinear_plant, law, scale)
            saturation.append(saturated_fraction(nonlinear, model, config.inputs))
            remainders.append(nonlinear_remainder_by_term(model, op, nonlinear))
            return sim(linear_plant, law, scale), nonlinear

        small = [a for a in config.amplitudes if a <= 1.0]
        sweep = amplitude_sweep(run, config.amplitudes, states=config.states,
                                fit_range=(min(small), max(small)) if len(small) >= 2 else None,
                                progress=progress)
        sweep.extra["saturated_fraction"] = saturation
        sweep.extra["nonlinear_remainder_by_term"] = remainders
    steps.update()
    with step("decay"):
        decay = disturbance_off_decay(model, op, law, config)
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
    return DemoResult(config, model, op, lin_full, lin, dfree, roots, waves, law, trajectories,
                      comparison, sweep, costs, timings, decay, vehicle_roots, truncation)


def saturated_fraction(traj, model, inputs: Sequence[str], margin: float = 1e-9) -> dict[str, float]:
    """Fraction of the run each named input spends at its actuator limit."""
    out = {}
    for name in inputs:
        k = list(model.input_names).index(name)
        j = list(traj.input_names).index(name)
        u = np.asarray(traj.u[j])
        lo, hi = float(model.input_lower[k]), float(model.input_upper[k])
        out[name] = float(np.mean((u <= lo + margin * max(1.0, abs(lo))) | (u >= hi - margin * max(1.0, abs(hi)))))
    return out


def disturbance_off_decay(model, op, law, config: DemoConfig, t_end: float = 60.0) -> dict[str, Any]:
    """Nonlinear closed loop with the disturbance off, from an initial offset.

    Starts from the trim trajectory displaced in every state of the law's
    subsystem (0.5 m depth, 2 deg pitch, 0.05 m/s heave, 0.5 deg/s pitch rate,
    as history on ``[-tau, 0]``) and reports the peak and final deviation, so
    "bounded and decaying" is a number.
    """
    import auv_symbolic as auv

    offsets = {"z_d": 0.5, "theta": math.radians(2.0), "w": 0.05, "q": math.radians(0.5),
               "phi": math.radians(2.0), "psi": math.radians(2.0), "v": 0.05, "r": math.radians(0.5)}
    x_start = np.array(op.x, dtype=float)
    for name in law.state_names:
        if name in offsets:
            x_start[list(model.state_names).index(name)] += offsets[name]
    plant = auv.NonlinearPlant(model, op, saturation=True if config.saturation else None)
    # w0 = 0 explicitly: with exosystem None, simulate() would take the law's waves and their w0
    traj = auv.simulate(plant, law, law.exosystem, w0=np.zeros(law.exosystem.n_states), t_end=t_end, h=config.step,
                        history=lambda t: op.reference_state(t) + (x_start - op.x)[:, None])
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


# --------------------------------------------------------------------------
# output files
def _fmt_matrix(M, digits: int = 4) -> str:
    M = np.atleast_2d(np.asarray(M))
    rows = [" ".join(f"{v:.{digits}g}" for v in row) for row in M]
    return "[" + ";\n ".join(rows) + "]"


def _complex_list(values) -> str:
    return ", ".join(f"{complex(v).real:.4g}{complex(v).imag:+.4g}j" for v in np.asarray(values).ravel())


def demo_figures(result: DemoResult) -> dict[str, Any]:
    """The demo's figures, by file name (``matplotlib.figure.Figure`` objects)."""
    from .plotting.compare import plot_amplitude_sweep, plot_responses
    from .plotting.spectra import plot_law_spectrum, plot_wave_spectrum

    cfg = result.config
    import auv_symbolic as auv
    spectrum = auv.Jonswap(hs=cfg.hs, tp=cfg.tp)
    figs = {
        "responses.png": plot_responses(
            result.trajectories, states=cfg.states, inputs=cfg.inputs,
            title=f"{cfg.vehicle} at {cfg.speed:g} m/s, JONSWAP Hs={cfg.hs:g} m Tp={cfg.tp:g} s: "
                  f"linear vs nonlinear delayed plant (tau={cfg.tau:g} s)"),
        "roots.png": plot_law_spectrum(result.law, title=f"eigenvalues and characteristic roots "
                                                         f"(tau={cfg.tau:g} s, {', '.join(cfg.delay_terms)})"),
        "amplitude_sweep.png": plot_amplitude_sweep(result.sweep),
        "waves.png": plot_wave_spectrum(spectrum, result.exosystem),
    }
    decay = result.decay.get("trajectory")
    if decay is not None:
        figs["decay.png"] = plot_responses({"nonlinear, disturbance off": decay}, states=cfg.states,
                                           inputs=cfg.inputs, title="nonlinear closed loop, disturbance off: "
                                                                    "decay from an initial offset")
    return figs


def demo_results(result: DemoResult) -> dict[str, Any]:
    """Machine-readable summary (what ``results.json`` holds)."""
    law, dfree, lin = result.law, result.delay_free_model, result.linear
    decay = {k: v for k, v in result.decay.items() if k != "trajectory"}
    return {
        "config": result.config.to_dict(),
        "model": {"name": result.model.name, "model_id": result.model.model_id, "tau": result.model.tau,
                  "delay_terms": list(result.config.delay_terms)},
        "trim": result.op.to_dict(),
        "subsystem": {"states": list(lin.state_names), "inputs": list(lin.input_names),
                      "disturbances": list(lin.disturbance_names)},
        "open_loop": {
            "eig_A0_plus_A1": np.linalg.eigvals(lin.A0 + lin.A1),
            "characteristic_roots": np.asarray(result.roots.roots),
            "vehicle_characteristic_roots": np.asarray(result.vehicle_roots.roots),
        },
        "delay_free": {"A": dfree.A, "eig_A": np.linalg.eigvals(dfree.A), "residual": dfree.residual,
                       "iterations": dfree.iterations, "method": dfree.method},
        "law": {"P": law.P, "P1": law.P1, "K": law.K, "K_w": law.K_w,
                "closed_loop_eigenvalues": law.closed_loop_eigenvalues,
                "uncontrolled_roots": law.uncontrolled_roots,
                "rightmost_closed_loop_root": closed_loop_margin(law, lin)},
        "costs": result.costs,
        "comparison": result.comparison.to_dict(),
        "subsystem_truncation": result.truncation.to_dict(),
        "amplitude_sweep": result.sweep.to_dict(),
        "disturbance_off": decay,
        "simulation_counters": {k: dict(v.counters) for k, v in result.trajectories.items()},
        "wall_times_s": result.timings,
    }


def demo_report(result: DemoResult, figures: Sequence[str]) -> str:
    """``report.md``: the figures and the numbers."""
    cfg, law, op, lin = result.config, result.law, result.op, result.linear
    sweep, decay = result.sweep, result.decay
    sat = sweep.extra.get("saturated_fraction", [])
    remainders = sweep.extra.get("nonlinear_remainder_by_term", [])
    lines = [
        f"# auv_symbolic demo: {cfg.vehicle} at {cfg.speed:g} m/s",
        "",
        f"State delay tau = {cfg.tau:g} s on the terms: {', '.join(cfg.delay_terms)}. "
        f"Law designed on the subsystem {', '.join(lin.state_names)} with input(s) {', '.join(lin.input_names)} "
        f"against a JONSWAP sea (Hs = {cfg.hs:g} m, Tp = {cfg.tp:g} s, {cfg.n_components} harmonics, "
        f"depth {cfg.depth:g} m).",
        "",
        "## Trim (straight and level)",
        "",
        "| quantity | value |", "| --- | ---: |",
    ]
    for name, value in zip(op.input_names, op.u):
        lines.append(f"| {name} | {value:.6g} |")
    lines += [f"| trim residual | {op.residual:.3g} |", f"| solver status | {op.status} |", ""]
    lines += [
        "## Spectrum",
        "",
        f"- eig(A0 + A1) (no delay): {_complex_list(np.linalg.eigvals(lin.A0 + lin.A1))}",
        f"- rightmost characteristic roots of the delay system: {_complex_list(result.roots.roots[:8])}",
        f"- eig(A), A = A0 + expm(-tau A) A1 (residual {result.delay_free_model.residual:.2g}, "
        f"{result.delay_free_model.iterations} iterations, {result.delay_free_model.method}): "
        f"{_complex_list(np.linalg.eigvals(result.delay_free_model.A))}",
        f"- closed loop eig(A - BK): {_complex_list(law.closed_loop_eigenvalues)}",
        f"- roots the law cannot move (uncontrolled): {_complex_list(law.uncontrolled_roots) or 'none'}",
        f"- rightmost roots of the whole vehicle's delay system (all states but x_n, y_e, psi; "
        f"the law acts on the subsystem only): {_complex_list(result.vehicle_roots.roots[:6])}",
        "",
        "![roots](roots.png)",
        "",
        "## Law",
        "",
        "```", f"P  = {_fmt_matrix(law.P)}", f"P1 = {_fmt_matrix(law.P1)}", f"K  = {_fmt_matrix(law.K)}",
        f"K_w = {_fmt_matrix(law.K_w)}", "```", "",
        "## Costs", "",
        "| index | value |", "| --- | ---: |",
    ]
    lines += [f"| {k} | {v:.6g} |" for k, v in result.costs.items()]
    lines += [
        "",
        "The simulated average is over the second half of the run; the analytic value is the limit of "
        "eq. (22) (infinite window), so they differ by the finite-window error of a quasi-periodic signal.",
        "",
        "## Linear against nonlinear",
        "",
        "![responses](responses.png)",
        "",
        "The law is designed on the subsystem and applied, by name, to the whole vehicle. "
        "Differences of the nonlinear closed loop from the linearised whole vehicle, at the nominal sea:",
        "",
        result.comparison.table(),
        "",
        "What designing on the subsystem leaves out (the subsystem's own linear response against the "
        "linearised whole vehicle, both under the law; a first-order effect of the couplings through "
        "the other states):",
        "",
        result.truncation.table(),
        "",
        f"Amplitude sweep (scale of the wave state): fitted log-log slope **{sweep.slope:.3f}** over "
        f"{sweep.fit_range[0]:g}–{sweep.fit_range[1]:g} (2 expected for a smooth plant).",
        "",
        "| amplitude | max normalised diff | worst signal | max rel diff | time at fin limit | "
        "largest nonlinear remainder (m/s² or rad/s²) |",
        "| ---: | ---: | --- | ---: | ---: | --- |",
    ]
    for k, a in enumerate(sweep.amplitudes):
        fraction = ", ".join(f"{v:.0%}" for v in sat[k].values()) if k < len(sat) else "-"
        top = ""
        if k < len(remainders):
            ranked = sorted(remainders[k].items(), key=lambda kv: -kv[1])[:2]
            top = ", ".join(f"{name} {value:.2g}" for name, value in ranked)
        lines.append(f"| {a:g} | {sweep.max_abs[k]:.3g} | {sweep.comparisons[k].worst.name} | "
                     f"{sweep.comparisons[k].max_rel:.3g} | {fraction} | {top} |")
    for a, message in sweep.extra.get("failures", {}).items():
        lines.append(f"| {a:g} | diverged | - | - | - | {message} |")
    lines += [
        "",
        "Where the slope leaves 2, the fins saturate (fifth column) or a term's nonlinear part "
        "grows large (last column: the two term groups whose part beyond their linearisation is "
        "largest along the nonlinear run, as an acceleration; see `compare.nonlinear_remainder_by_term`).",
        "",
        "![amplitude sweep](amplitude_sweep.png)",
        "",
    ]
    if decay:
        lines += [
            "## Disturbance off: does the law stabilise the nonlinear delayed plant?",
            "",
            f"From an initial offset, after {decay['t_end']:g} s the largest remaining deviation is "
            f"{decay['decay_ratio']:.2e} of the initial one.",
            "",
            "| state | initial | peak | final |", "| --- | ---: | ---: | ---: |",
        ]
        for name in decay["initial"]:
            lines.append(f"| {name} | {decay['initial'][name]:.3g} | {decay['peak'][name]:.3g} | "
                         f"{decay['final'][name]:.3g} |")
        lines += ["", "![decay](decay.png)", ""]
    lines += ["## Wave spectrum", "", "![waves](waves.png)", "", "## Wall times (s)", "",
              "| step | s |", "| --- | ---: |"]
    lines += [f"| {k} | {v:.3f} |" for k, v in result.timings.items()]
    lines += ["", "Files: " + ", ".join(sorted(figures) + ["results.json", "matrices.npz", "report.md"]), ""]
    return "\n".join(lines)


def write_demo_outputs(result: DemoResult, out_dir) -> list[Path]:
    """Write figures, ``results.json``, ``matrices.npz`` and ``report.md`` into ``out_dir``.

    Every file is written atomically (temporary file, then rename).

    Returns
    -------
    list of Path
        The files written.
    """
    from .io import atomic_save_npz, atomic_savefig, atomic_write_json, atomic_write_text, ensure_output_dir

    out = ensure_output_dir(out_dir)
    figures = demo_figures(result)
    written = [atomic_savefig(fig, out / name) for name, fig in figures.items()]
    written.append(atomic_write_json(out / "results.json", demo_results(result)))
    lin, law = result.linear, result.law
    written.append(atomic_save_npz(
        out / "matrices.npz", A0=lin.A0, A1=lin.A1, B=lin.B, D=lin.D, C=lin.C, tau=lin.tau,
        A=result.delay_free_model.A, P=law.P, P1=law.P1, K=law.K, K_w=law.K_w,
        G=result.exosystem.G, H=result.exosystem.H, x_trim=result.op.x, u_trim=result.op.u,
        state_names=np.array(lin.state_names), input_names=np.array(lin.input_names),
        disturbance_names=np.array(lin.disturbance_names)))
    written.append(atomic_write_text(out / "report.md", demo_report(result, list(figures))))
    return written
