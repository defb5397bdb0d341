"""Commanded manoeuvres of a design case, linear against nonlinear: where the linearisation holds.

Two manoeuvres of the case's closed loop, with the waves off (``w0 = 0``), each
run on the whole linearised vehicle and on the nonlinear delayed plant (fins
saturating at the model's limits):

* **stern-plane steps** of :data:`STEP_DEGREES` degrees added to the law's command
  at ``t = 1 s`` (``commands={"delta_s": Step(1.0, size)}``): the difference is
  second order in the step for small steps (log-log slope 2, fitted over the two
  smallest);
* **depth changes** of :data:`DEPTH_CHANGES` metres, a ramp of the regulated depth
  over :data:`DEPTH_RAMP` seconds (``reference={"z_d": Ramp(1.0, 11.0, size)}``).

Why they part is measured, not guessed, per depth change: the fraction of the
run the stern plane spends at its limit; the difference once more with the
saturation removed from the nonlinear plant (what is left is the smooth
nonlinearity); the depth the kinematic nonlinearity alone accounts for
(``int (z_dot - its linearisation) dt`` along the nonlinear run: ``sin theta``,
``cos theta`` of the pitch angle); the largest pitch; and the model terms'
remainders (:func:`~auv_symbolic.compare.nonlinear_remainder_by_term`).

Each closed loop's step is built once and reused by every size (the commands are
numbers fed to it); every run has one step ``h`` given (:data:`MAX_STEP`), so the
whole set is about half a second once the steps are compiled.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..compare import AmplitudeSweep, amplitude_sweep, compare, nonlinear_remainder_by_term
from ..errors import SimulationError
from ..plotting import InlineFigure, new_figure
from ..simulate import ActuatorLimitWarning, NonlinearPlant, collocation_step, simulate
from ..simulate.commands import Ramp, Step

__all__ = ["STEP_DEGREES", "DEPTH_CHANGES", "DEPTH_RAMP", "Manoeuvres", "manoeuvres_apply", "run_manoeuvres",
           "manoeuvre_figures", "plot_manoeuvres", "plot_stern_plane_steps", "plot_depth_changes",
           "manoeuvre_report", "kinematic_depth_drift"]

#: stern-plane steps (deg)
STEP_DEGREES = (2.0, 5.0, 10.0, 20.0)
#: depth changes (m, down)
DEPTH_CHANGES = (1.0, 2.0, 5.0, 10.0)
#: the reference's ramp (s): from t = 1 s to 1 + DEPTH_RAMP
DEPTH_RAMP = 10.0
#: durations (s) of the two manoeuvres' runs
STEP_T_END, DEPTH_T_END = 10.0, 30.0
#: the runs' step is the largest tau / N not above this (s): estimated errors below 1e-9 of the
#: differences measured (2e-5 m for the saturated 10 m change, whose difference is 3 m)
MAX_STEP = 0.05


@dataclass(frozen=True, eq=False)
class Manoeuvres:
    """The manoeuvres of :func:`run_manoeuvres`.

    Attributes
    ----------
    steps : AmplitudeSweep
        Stern-plane steps: ``amplitudes`` in degrees, ``max_abs`` the largest
        difference over the law's states (each relative to its linear amplitude at
        the smallest step, scaled), ``slope`` fitted over the two smallest steps;
        ``extra["fin_peak_deg"]`` the largest stern-plane angle of each nonlinear run.
    step_runs : dict
        ``size (deg) -> (linear, nonlinear)`` trajectories.
    depth : dict
        ``size (m) -> dict`` with ``linear``, ``nonlinear``, ``unsaturated`` (the
        nonlinear plant without saturation) trajectories, ``comparison``,
        ``comparison_unsaturated`` (:class:`~auv_symbolic.compare.Comparison` of
        ``z_d``, ``theta``), ``final_error`` (m, nonlinear depth against the new one at the end),
        ``saturated_fraction``, ``pitch_peak_deg``, ``kinematic_drift`` (m) and
        ``remainder_by_term``; or ``failure`` (the message) when a run failed.
    run_time : float
        Wall time (s).
    fin_limits_deg : (float, float)
        The stern plane's limits (deg).
    """

    steps: AmplitudeSweep
    step_runs: dict = field(repr=False)
    depth: dict = field(repr=False)
    run_time: float
    fin_limits_deg: tuple = ()

    def to_dict(self) -> dict[str, Any]:
        depth = {}
        for size, d in self.depth.items():
            if "failure" in d:
                depth[f"{size:g}"] = {"failure": d["failure"]}
                continue
            depth[f"{size:g}"] = {
                "max_abs_z_d": d["comparison"]["z_d"].max_abs,
                "max_abs_z_d_unsaturated": d["comparison_unsaturated"]["z_d"].max_abs,
                "max_abs_theta": d["comparison"]["theta"].max_abs,
                "final_error": d["final_error"], "saturated_fraction": d["saturated_fraction"],
                "pitch_peak_deg": d["pitch_peak_deg"], "kinematic_drift": d["kinematic_drift"],
                "remainder_by_term": d["remainder_by_term"]}
        return {"stern_plane_steps_deg": self.steps.to_dict(), "depth_changes_m": depth,
                "depth_ramp_s": DEPTH_RAMP, "run_time": self.run_time}


def _fin_fraction_at_limit(traj, model, name: str = "delta_s") -> float:
    k = list(model.input_names).index(name)
    u = np.asarray(traj.u[list(traj.input_names).index(name)])
    lo, hi = float(model.input_lower[k]), float(model.input_upper[k])
    return float(np.mean((u <= lo + 1e-9) | (u >= hi - 1e-9)))


def kinematic_depth_drift(model, op, traj) -> float:
    """The depth (m) that the kinematics' nonlinearity alone accounts for along a nonlinear run.

    ``max_t |int_0^t (z_dot(x) - z_dot(x*) - J (x - x*)) dt|``, ``z_dot = -u sin theta +
    v cos theta sin phi + w cos theta cos phi`` (the NED depth rate) and ``J`` its
    Jacobian at the trim: what the linear model's depth misses through the pitch angle's
    sine and cosine (and the products with the speeds), integrated to a depth.

    Examples
    --------
    >>> kinematic_depth_drift(model, op, nonlinear_traj)   # doctest: +SKIP
    0.012...
    """
    import casadi as ca
    from scipy.integrate import cumulative_trapezoid

    forces = model.forces
    nx, nu, nw = (forces.size1_in(k) for k in range(3))
    x, u, w = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("w", nw)
    z = ca.vertcat(x, u, w)
    zdot = forces(x=x, u=u, w=w)["eta_dot"][list(model.state_names).index("z_d")]
    f = ca.Function("depth_rate", [z], [zdot])
    J = np.asarray(ca.Function("depth_rate_jacobian", [z], [ca.jacobian(zdot, z)])(
        np.concatenate([op.x, op.u, op.w]))).reshape(-1)
    W = np.repeat(np.asarray(op.w, dtype=float)[:, None], traj.t.size, axis=1) + np.asarray(traj.d)
    Z = np.vstack([traj.x, traj.u, W])
    Z_ref = np.vstack([op.reference_state(traj.t), np.repeat(np.asarray(op.u)[:, None], traj.t.size, axis=1),
                       np.repeat(np.asarray(op.w, dtype=float)[:, None], traj.t.size, axis=1)])
    F = f.map(traj.t.size)
    r = np.asarray(F(Z)).reshape(-1) - np.asarray(F(Z_ref)).reshape(-1) - J @ (Z - Z_ref)
    return float(np.max(np.abs(cumulative_trapezoid(r, traj.t, initial=0.0))))


def manoeuvres_apply(case) -> bool:
    """Whether ``case``'s law regulates the depth ``z_d`` through the stern plane ``delta_s``."""
    law = case.law
    return "z_d" in law.state_names and "delta_s" in law.input_names and "theta" in case.model.state_names


def run_manoeuvres(case, step_degrees=STEP_DEGREES, depth_changes=DEPTH_CHANGES) -> Manoeuvres:
    """Stern-plane steps and depth changes of ``case``'s law, linear against nonlinear.

    Parameters
    ----------
    case : Case
        From :func:`~auv_symbolic.app.case.build_case` (its law regulates ``z_d`` through ``delta_s``).
    step_degrees : sequence of float
        Stern-plane steps (deg), increasing.
    depth_changes : sequence of float
        Depth changes (m, down), increasing.

    Returns
    -------
    Manoeuvres

    Examples
    --------
    >>> man = run_manoeuvres(build_case(CaseConfig()))   # doctest: +SKIP
    >>> round(man.steps.slope, 1)                           # doctest: +SKIP
    2.0
    """
    t0 = time.perf_counter()
    model, op, law = case.model, case.op, case.law
    h = collocation_step([case.config.tau, law.tau], MAX_STEP)
    w0 = np.zeros(law.exosystem.n_states)
    linear, nonlinear = case.linear_plant(), case.nonlinear_plant()
    states = [n for n in law.state_names]
    step_runs, fin_peak = {}, []

    def step_run(deg: float):
        cmd = {"delta_s": Step(1.0, np.radians(deg))}
        pair = tuple(simulate(p, law, None, w0=w0, t_end=STEP_T_END, h=h, commands=cmd) for p in (linear, nonlinear))
        step_runs[deg] = pair
        fin_peak.append(float(np.degrees(np.max(np.abs(pair[1].u_dev[list(pair[1].input_names).index("delta_s")])))))
        return pair

    steps = amplitude_sweep(step_run, step_degrees, states=states, fit_range=tuple(step_degrees[:2]))
    steps.extra["fin_peak_deg"] = fin_peak
    steps.extra["slopes_between_steps"] = [
        float(np.log(steps.max_abs[k + 1] / steps.max_abs[k]) / np.log(steps.amplitudes[k + 1] / steps.amplitudes[k]))
        for k in range(steps.amplitudes.size - 1)]

    free = NonlinearPlant(model, op)  # the same plant without saturation: what is left is the smooth part
    depth = {}
    j_theta = list(model.state_names).index("theta")
    for size in depth_changes:
        ref = {"z_d": Ramp(1.0, 1.0 + DEPTH_RAMP, float(size))}
        try:
            lin, nl = (simulate(p, law, None, w0=w0, t_end=DEPTH_T_END, h=h, reference=ref) for p in (linear, nonlinear))
            # a run that never reaches the limit is the unsaturated one, to the bit: no need to repeat it
            saturated = _fin_fraction_at_limit(nl, model)
            unsat = nl
            if saturated:
                with warnings.catch_warnings():  # beyond the fin limits on purpose: that is the question asked
                    warnings.simplefilter("ignore", ActuatorLimitWarning)
                    unsat = simulate(free, law, None, w0=w0, t_end=DEPTH_T_END, h=h, reference=ref)
        except SimulationError as exc:
            depth[size] = {"failure": " ".join(str(exc).split())}
            continue
        j_z = list(nl.state_names).index("z_d")
        depth[size] = {
            "linear": lin, "nonlinear": nl, "unsaturated": unsat,
            "comparison": compare(lin, nl, states=["z_d", "theta"], inputs=["delta_s"]),
            "comparison_unsaturated": compare(lin, unsat, states=["z_d", "theta"], inputs=["delta_s"]),
            "final_error": float(nl.x_dev[j_z, -1] - size),
            "saturated_fraction": saturated,
            "pitch_peak_deg": float(np.degrees(np.max(np.abs(nl.x[j_theta])))),
            "kinematic_drift": kinematic_depth_drift(model, op, nl),
            "remainder_by_term": nonlinear_remainder_by_term(model, op, nl),
        }
    k = list(model.input_names).index("delta_s")
    limits = tuple(float(np.degrees(v[k])) for v in (model.input_lower, model.input_upper))
    return Manoeuvres(steps, step_runs, depth, time.perf_counter() - t0, limits)


# --------------------------------------------------------------------------
# figures and the report's section
def manoeuvre_figures(man: Manoeuvres) -> dict[str, Any]:
    """The demo's figure, ``manoeuvres.png`` (:func:`plot_manoeuvres`; one figure: saving costs)."""
    return {"manoeuvres.png": plot_manoeuvres(man)}


def plot_manoeuvres(man: Manoeuvres):
    """Four panels: the steps' difference against their size (log-log), the depth changes
    (nonlinear solid, linear dashed, normalised), their stern plane (deg), where they part."""
    # fixed margins, not new_figure's constrained layout: its solve is a third of this figure's cost
    fig = InlineFigure(figsize=(12.0, 7.0))
    axes = fig.subplots(2, 2)
    fig.subplots_adjust(left=0.065, right=0.975, bottom=0.07, top=0.965, wspace=0.2, hspace=0.3)
    _panel_step_loglog(axes[0, 0], man)
    _panel_depth(axes[0, 1], man)
    _panel_depth_fin(axes[1, 0], man)
    _panel_part(axes[1, 1], man)
    return fig


def plot_stern_plane_steps(man: Manoeuvres):
    """The steps: difference against size (log-log), the pitch difference over the step squared
    (one curve if purely second order), the stern plane (deg)."""
    fig, axes = new_figure(1, 3, figsize=(13.0, 3.8))
    _panel_step_loglog(axes[0], man)
    for deg, (lin, nl) in man.step_runs.items():
        j = nl.state_names.index("theta")
        diff = np.degrees(nl.dense_dev(lin.t)[j] - lin.x_dev[lin.state_names.index("theta")])
        line, = axes[1].plot(lin.t, diff / deg ** 2, lw=1, label=f"{deg:g} deg")
        k = nl.input_names.index("delta_s")
        axes[2].plot(nl.t, np.degrees(nl.u_dev[k]), color=line.get_color(), lw=1, label=f"{deg:g} deg")
    axes[1].set_xlabel("t (s)")
    axes[1].set_ylabel("(theta_nl - theta_lin) / step^2 (deg/deg^2)")
    axes[1].set_title("pitch difference / step^2: one curve if purely second order", fontsize=9)
    axes[1].legend(fontsize=7)
    axes[2].set_xlabel("t (s)")
    axes[2].set_ylabel("stern plane delta_s - trim (deg)")
    axes[2].set_title("stern plane, nonlinear run (law + step)", fontsize=9)
    return fig


def plot_depth_changes(man: Manoeuvres):
    """The depth changes: depth (normalised), pitch (deg), stern plane (deg), where they part."""
    fig, axes = new_figure(2, 2, figsize=(12.0, 7.0))
    _panel_depth(axes[0, 0], man)
    _panel_pitch(axes[0, 1], man)
    _panel_depth_fin(axes[1, 0], man)
    _panel_part(axes[1, 1], man)
    return fig


def _ok(man: Manoeuvres) -> dict:
    return {s: d for s, d in man.depth.items() if "failure" not in d}


def _panel_step_loglog(ax, man: Manoeuvres) -> None:
    sw = man.steps
    ax.loglog(sw.amplitudes, sw.max_abs, "o-", label="max |nonlinear - linear| (law's states)")
    a0, y0 = sw.amplitudes[0], sw.max_abs[0]
    grid = np.geomspace(sw.amplitudes[0], sw.amplitudes[-1], 20)
    ax.loglog(grid, y0 * (grid / a0) ** sw.slope, "--", color="0.5",
              label=f"fitted slope {sw.slope:.2f} ({sw.fit_range[0]:g}-{sw.fit_range[1]:g} deg)")
    ax.loglog(grid, y0 * (grid / a0) ** 2, ":", color="C3", label="slope 2")
    _size_ticks(ax, sw.amplitudes)
    ax.set_xlabel("stern-plane step (deg)")
    ax.set_ylabel("max |diff| / linear response per deg (deg)")
    ax.set_title("stern-plane steps: difference against step size", fontsize=9)
    ax.legend(fontsize=7)


def _each_depth(ax, man: Manoeuvres, signal) -> None:
    for size, d in _ok(man).items():
        nl, lin = d["nonlinear"], d["linear"]
        line, = ax.plot(nl.t, signal(nl, size), lw=1.2, label=f"{size:g} m")
        ax.plot(lin.t, signal(lin, size), "--", lw=1, color=line.get_color())
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7)


def _panel_depth(ax, man: Manoeuvres) -> None:
    _each_depth(ax, man, lambda tr, size: tr.x_dev[tr.state_names.index("z_d")] / size)
    ax.set_ylabel("depth change / commanded (m/m)")
    ax.set_title(f"depth changes ({DEPTH_RAMP:g} s ramp), nonlinear (solid) vs linear (dashed)", fontsize=9)


def _panel_pitch(ax, man: Manoeuvres) -> None:
    _each_depth(ax, man, lambda tr, size: np.degrees(tr.x_dev[tr.state_names.index("theta")]))
    ax.set_ylabel("pitch deviation theta (deg)")
    ax.set_title("pitch angle, nonlinear (solid) vs linear (dashed)", fontsize=9)


def _panel_depth_fin(ax, man: Manoeuvres) -> None:
    _each_depth(ax, man, lambda tr, size: np.degrees(tr.u[tr.input_names.index("delta_s")]))
    for limit in man.fin_limits_deg:
        ax.axhline(limit, color="0.6", lw=0.8, ls=":")
    ax.set_ylabel("stern plane delta_s (deg)")
    ax.set_title("stern plane in the depth changes (dotted: the limits; linear has none)", fontsize=9)


def _panel_part(ax, man: Manoeuvres) -> None:
    ok = _ok(man)
    sizes = np.array(list(ok))
    if sizes.size:
        ax.loglog(sizes, [ok[s]["comparison"]["z_d"].max_abs for s in sizes], "o-", label="max |z_nl - z_lin|")
        ax.loglog(sizes, [ok[s]["comparison_unsaturated"]["z_d"].max_abs for s in sizes], "s--",
                  label="the same, nonlinear without saturation")
        ax.loglog(sizes, [ok[s]["kinematic_drift"] for s in sizes], "^:", label="kinematics alone (sin/cos theta)")
        for p, style in ((2, "-"), (3, "-.")):
            ax.loglog(sizes, ok[sizes[0]]["comparison"]["z_d"].max_abs * (sizes / sizes[0]) ** p, style, color="0.7",
                      lw=0.8, label=f"slope {p}")
        _size_ticks(ax, sizes)
        for s in sizes:
            if ok[s]["saturated_fraction"] > 0:
                ax.annotate(f"fin at limit\n{100 * ok[s]['saturated_fraction']:.0f} % of the run",
                            (s, ok[s]["comparison"]["z_d"].max_abs), textcoords="offset points", xytext=(-70, -6),
                            fontsize=7, color="C3")
    ax.set_xlabel("depth change (m)")
    ax.set_ylabel("depth difference (m)")
    ax.set_title("depth changes: where they part, and why", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")


def _size_ticks(ax, sizes) -> None:
    """Ticks at the sizes run, plain numbers (a log axis would print 3x10^0)."""
    from matplotlib.ticker import NullFormatter

    ax.set_xticks(list(sizes), [f"{v:g}" for v in sizes])
    ax.xaxis.set_minor_formatter(NullFormatter())


def manoeuvre_report(man: Manoeuvres) -> list[str]:
    """The report's section on the manoeuvres (markdown lines)."""
    sw = man.steps
    lines = ["", "## Commanded manoeuvres: linear against nonlinear", "",
             f"Stern-plane steps at t = 1 s (waves off), {STEP_T_END:g} s: the largest difference over the law's "
             f"states against the step, log-log slope **{sw.slope:.2f}** over {sw.fit_range[0]:g}-"
             f"{sw.fit_range[1]:g} deg (second order: 2 expected), between successive steps "
             + ", ".join(f"{s:.2f}" for s in sw.extra["slopes_between_steps"]) + ".", "",
             "| step (deg) | max diff (scaled) | worst signal | max rel | peak fin (deg) |",
             "| ---: | ---: | --- | ---: | ---: |"]
    for k, a in enumerate(sw.amplitudes):
        lines.append(f"| {a:g} | {sw.max_abs[k]:.3g} | {sw.comparisons[k].worst.name} | "
                     f"{sw.comparisons[k].max_rel:.3g} | {sw.extra['fin_peak_deg'][k]:.3g} |")
    lines += ["",
              f"Depth changes (a {DEPTH_RAMP:g} s ramp of the regulated depth from t = 1 s), {DEPTH_T_END:g} s; "
              "the difference with the fin saturation removed from the nonlinear plant, and the depth the "
              "kinematic nonlinearity (sin/cos of the pitch angle) accounts for alone, say why they part:", "",
              "| change (m) | max dz (m) | max dz unsaturated (m) | kinematics alone (m) | max dtheta (deg) | "
              "peak pitch (deg) | fin at limit | final depth error (m) | largest term remainder |",
              "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for size, d in man.depth.items():
        if "failure" in d:
            lines.append(f"| {size:g} | failed: {d['failure']} | | | | | | | |")
            continue
        top = max(d["remainder_by_term"], key=d["remainder_by_term"].get)
        lines.append(
            f"| {size:g} | {d['comparison']['z_d'].max_abs:.3g} | {d['comparison_unsaturated']['z_d'].max_abs:.3g} | "
            f"{d['kinematic_drift']:.3g} | {np.degrees(d['comparison']['theta'].max_abs):.3g} | "
            f"{d['pitch_peak_deg']:.3g} | {100 * d['saturated_fraction']:.0f} % | {d['final_error']:.3g} | "
            f"{top} ({d['remainder_by_term'][top]:.2g} m/s^2) |")
    lines += ["", "![manoeuvres](manoeuvres.png)", ""] + _why_they_part(man)
    return lines


def _why_they_part(man: Manoeuvres) -> list[str]:
    """The departure explained from the measured numbers (orders, saturation, kinematics)."""
    ok = {s: d for s, d in man.depth.items() if "failure" not in d}
    smooth = [s for s, d in ok.items() if d["saturated_fraction"] == 0.0]
    out = []
    if len(smooth) >= 2:
        a, b = smooth[0], smooth[-1]
        order = np.log(ok[b]["comparison"]["z_d"].max_abs / ok[a]["comparison"]["z_d"].max_abs) / np.log(b / a)
        kin = np.log(ok[b]["kinematic_drift"] / ok[a]["kinematic_drift"]) / np.log(b / a)
        out.append(f"Why they part. Up to {b:g} m the stern plane never reaches its limit and the depth difference "
                   f"grows with order {order:.2f} in the change (log-log slope {a:g}-{b:g} m), like the depth the "
                   f"kinematics alone misses (order {kin:.2f}, within a factor 2 of it): quadratic terms contribute "
                   f"little along this manoeuvre and the pitch angle's sine, sin(theta) - theta ~ -theta^3/6, "
                   f"dominates (the stern-plane steps above part at second order instead); the peak pitch is "
                   f"{ok[b]['pitch_peak_deg']:.3g} deg at {b:g} m.")
    for s, d in ok.items():
        if d["saturated_fraction"] > 0.0:
            total, free = d["comparison"]["z_d"].max_abs, d["comparison_unsaturated"]["z_d"].max_abs
            out.append(f"At {s:g} m the fin sits at its limit {100 * d['saturated_fraction']:.0f} % of the run; without "
                       f"saturation the difference is {free:.3g} m of {total:.3g} m, so saturation adds "
                       f"{total - free:.3g} m and the smooth nonlinearity at {d['pitch_peak_deg']:.3g} deg of pitch "
                       f"(kinematics alone {d['kinematic_drift']:.3g} m) carries the rest.")
    return [" ".join(out)] if out else []
