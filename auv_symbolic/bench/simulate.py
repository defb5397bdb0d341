"""``auv-symbolic bench simulate``: work-precision of the collocation simulator
against jitcdde (compiled, adaptive) and scipy's ``solve_ivp`` with the method
of steps, on

(a) the paper's closed loop (Liu et al. 2022, §V) over 10 s, and
(b) a nonlinear 12-state NPS AUV II closed loop (straight and level at
    1.5 m/s, restoring forces delayed by 0.1 s, a heave-pitch law on
    ``[w, q, z_d, theta]`` driving ``delta_s``, a 0.5 rad/s harmonic heave
    force and pitch moment) over 100 s;

and, in :mod:`.simulate_paths`, what a user's call costs: (r) the README's loop with
``simulate``'s defaults beside the fastest reused path, (e) ensembles against a loop
of calls, (n) the linear path's cost against the state dimension and the delay.
Every row's compile time is its own (ours: the C compiles of its steps; jitcdde's:
its own), and the peer is scored where its output is defined (the column
``error t >= 0.5 s``; jitcdde's samples inside its initial discontinuity phase are
not the solution).

The error of a run is the largest absolute state error at the times
``0.1 j`` against a reference: (a) the method of steps with DOP853 at
rtol 1e-13 (x_tilde and u in closed form); (b) the method of steps with
DOP853 at rtol 1e-12 (the CasADi right-hand side called from Python; the
distances of our finest run and of the tightest jitcdde run to it are printed).

The peers integrate the law's memory the only way a point-delay solver can,
as the ODE ``I' = A I + expm(-A tau) A1 x(t) - A1 x(t - tau)`` (stable here
because the delay-free ``A`` of both examples has no eigenvalue with positive
real part; the simulator's quadrature needs no such assumption).

jitcdde is a benchmark dependency (``pip install auv_symbolic[bench]``); it
is imported only when this benchmark runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import AuvSymbolicError
from . import timed_runs
from .simulate_paths import ensemble_rows, paper_default_rows, readme_rows, scaling_rows


class BenchmarkDependencyError(AuvSymbolicError, ImportError):
    """A peer library the benchmark needs is not installed."""


def _import_jitcdde():
    try:
        import jitcdde  # noqa: F401
        import symengine  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise BenchmarkDependencyError(
            f"the simulate benchmark compares against jitcdde, which is not installed ({exc}). "
            "Install the benchmark extra: pip install 'auv_symbolic[bench]' (or pass --no-jitcdde)") from None
    return jitcdde


# --------------------------------------------------------------------------
# problems
@dataclass
class Problem:
    """A closed loop to benchmark, with everything the peers need."""

    name: str
    title: str
    plant: Any
    law: Any
    exo: Any
    w0: np.ndarray
    t_end: float
    tau: float
    sample_dt: float
    # deviation right-hand side for the peers: rhs(t, z, z_tau, u_full_dev, d_full_dev)
    n: int
    info: dict = field(default_factory=dict)
    reference: np.ndarray | None = None   # (n, n_samples) deviation states
    reference_note: str = ""

    @property
    def sample_times(self) -> np.ndarray:
        return self.sample_dt * np.arange(int(round(self.t_end / self.sample_dt)) + 1)


def paper_problem() -> Problem:
    """(a) the paper's closed loop, w0 = (10, 10), zero history, 10 s."""
    from ..examples import liu2022
    from ..simulate import LinearPlant

    law = liu2022.design()
    return Problem(name="a", title="paper closed loop (2 states, tau = 0.1 s), 10 s", plant=LinearPlant(liu2022.model()),
                   law=law, exo=liu2022.exosystem(), w0=np.array([10.0, 10.0]), t_end=10.0, tau=liu2022.TAU,
                   sample_dt=0.1, n=2)


def auv_problem() -> Problem:
    """(b) the NPS AUV II heave-pitch closed loop on the full nonlinear delayed model, 100 s."""
    import auv_symbolic as auv
    from ..simulate import NonlinearPlant

    model = auv.build_model("nps_auv2", delay=auv.StateDelay(tau=0.1, terms=("restoring",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5))
    lin = auv.linearise(model, op)
    sub = lin.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"], disturbances=["Z_ext", "M_ext"])
    exo = auv.Exosystem(G=[[0.0, 1.0], [-0.25, 0.0]], H=[[200.0, 0.0], [0.0, 50.0]],
                        disturbance_names=("Z_ext", "M_ext"))
    law = auv.design_law(auv.delay_free(sub), Q=np.diag([1.0, 1.0, 1.0, 10.0]), R=10.0 * np.eye(1), exosystem=exo)
    return Problem(name="b", title="NPS AUV II nonlinear 12-state loop (heave-pitch law, tau = 0.1 s), 100 s",
                   plant=NonlinearPlant(model, op), law=law, exo=exo, w0=np.array([20.0, 0.0]), t_end=100.0,
                   tau=0.1, sample_dt=0.1, n=12, info={"model": model, "op": op})


def readme_problem():
    """The README's six-line pipeline, as the Problem the benchmark's peers take."""
    import auv_symbolic as auv

    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    lin = auv.linearise(model, op).select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"],
                                          disturbances=["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"])
    waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=6, seed=7, depth=10.0, speed=1.5)
    law = auv.design_law(auv.delay_free(lin), Q=np.diag([25.0, 100.0, 4.0, 100.0]), R=[[8.0]], exosystem=waves)
    return Problem(name="r", title="README nonlinear loop (NPS AUV II, tau = 0.2 s, JONSWAP sea), 40 s",
                   plant=auv.NonlinearPlant(model, op), law=law, exo=waves, w0=np.asarray(waves.w0, dtype=float),
                   t_end=40.0, tau=0.2, sample_dt=0.2, n=12, info={"model": model, "op": op})


def _paper_reference(prob: Problem) -> np.ndarray:
    f = _method_of_steps(prob, rtol=1e-13, atol=1e-15, method="DOP853")
    return f(prob.sample_times)


# --------------------------------------------------------------------------
# peers: the augmented point-delay system [z, I, w]
def _aug_matrices(prob: Problem):
    import scipy.linalg

    law = prob.law
    A, A1 = np.asarray(law.A), np.asarray(law.A1)
    E = scipy.linalg.expm(-A * prob.tau) @ A1
    return A, A1, E


def _method_of_steps(prob: Problem, rtol, atol, method="DOP853"):
    """solve_ivp on [z, I, w] interval by interval (deviation coordinates), z(t - tau) from the
    previous interval's dense output; linear or nonlinear plant (the CasADi f called numerically).

    Returns a callable t -> z(t) and sets ``._nfev``."""
    from scipy.integrate import solve_ivp

    from ..simulate.closed_loop import wire_exosystem, wire_law
    from ..simulate.plants import LinearPlant

    plant, law = prob.plant, prob.law
    A, A1, E = _aug_matrices(prob)
    lw, ew = wire_law(plant, law), wire_exosystem(plant, law, prob.exo)
    G, H = ew.G, ew.H
    K, Kw = lw.K, lw.K_w
    n, tau, nl, m = prob.n, prob.tau, A.shape[0], G.shape[0]
    sidx, uidx, didx = lw.state_idx, lw.input_idx, ew.channel_idx
    pieces = []
    nfev = 0
    if isinstance(plant, LinearPlant):
        A0, A1p, B, D = plant.A0, plant.A1, plant.B, plant.D

        def plant_rhs(t, z, zt, u, d):
            return A0 @ z + A1p @ zt + B @ u + D @ d
    else:
        if plant.trim_trajectory.turn is not None:
            raise NotImplementedError("the benchmark peers use a straight reference trajectory (no turn)")
        f = plant.f
        x0, xd, u_ref, w_ref = plant.trim_trajectory.x0, plant.trim_trajectory.xdot, plant.u_ref, plant.w_ref

        def plant_rhs(t, z, zt, u, d):
            out = f(x0 + xd * t + z, x0 + xd * (t - tau) + zt, u_ref + u, w_ref + d)
            return np.asarray(out).reshape(-1) - xd

    def x_past(t):
        if t <= 0.0:
            return np.zeros(n)
        j = min(int(t / tau * (1 + 1e-14)), len(pieces) - 1)
        return pieces[j](t)[:n]

    y0 = np.concatenate([np.zeros(n + nl), prob.w0])
    for j in range(int(round(prob.t_end / tau))):
        def rhs(t, y):
            z, I, w = y[:n], y[n:n + nl], y[n + nl:]
            zt = x_past(t - tau)
            u = np.zeros(plant.n_inputs)
            u[uidx] = -K @ (z[sidx] + I) - Kw @ w
            d = np.zeros(plant.n_disturbances)
            np.add.at(d, didx, H @ w)
            return np.concatenate([plant_rhs(t, z, zt, u, d), A @ I + E @ z[sidx] - A1 @ zt[sidx], G @ w])

        sol = solve_ivp(rhs, (j * tau, (j + 1) * tau), y0, method=method, rtol=rtol, atol=atol, dense_output=True)
        nfev += sol.nfev
        pieces.append(sol.sol)
        y0 = sol.y[:, -1]

    def x_of(t):
        return np.array([x_past(ti) for ti in np.atleast_1d(t)]).T

    x_of._nfev = nfev
    return x_of


#: the method-of-steps peer under a public name (``auv-symbolic bench pipeline`` reuses it)
method_of_steps = _method_of_steps


def casadi_to_symengine(f, inputs):
    """Rebuild a CasADi SX Function's outputs as symengine expressions.

    Parameters
    ----------
    f : casadi.Function (SX)
    inputs : list of lists of symengine expressions, one list per input (dense).
    """
    import casadi as ca
    import symengine as se

    unary = {ca.OP_SIN: se.sin, ca.OP_COS: se.cos, ca.OP_SQRT: se.sqrt, ca.OP_FABS: se.Abs,
             ca.OP_SIGN: se.sign, ca.OP_NEG: lambda a: -a, ca.OP_SQ: lambda a: a * a,
             ca.OP_EXP: se.exp, ca.OP_LOG: se.log, ca.OP_TAN: se.tan, ca.OP_ATAN: se.atan,
             ca.OP_TANH: se.tanh, ca.OP_NOT: se.Not}
    binary = {ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b, ca.OP_MUL: lambda a, b: a * b,
              ca.OP_DIV: lambda a, b: a / b, ca.OP_LT: se.Lt, ca.OP_LE: se.Le, ca.OP_POW: lambda a, b: a ** b,
              ca.OP_ATAN2: se.atan2, ca.OP_IF_ELSE_ZERO: lambda c, x: se.Piecewise((x, c), (0, True))}
    work: dict[int, Any] = {}
    out = [[se.Integer(0)] * f.nnz_out(i) for i in range(f.n_out())]
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        o, i = f.instruction_output(k), f.instruction_input(k)
        if op == ca.OP_INPUT:
            work[o[0]] = inputs[i[0]][i[1]]
        elif op == ca.OP_OUTPUT:
            out[o[0]][o[1]] = work[i[0]]
        elif op == ca.OP_CONST:
            work[o[0]] = se.RealDouble(f.instruction_constant(k))
        elif op in unary:
            work[o[0]] = unary[op](work[i[0]])
        elif op in binary:
            work[o[0]] = binary[op](work[i[0]], work[i[1]])
        else:  # pragma: no cover
            raise NotImplementedError(f"CasADi operation {op} has no symengine translation")
    return out


def _jitcdde_system(prob: Problem):
    """Symbolic right-hand side of [z, I, w] for jitcdde (deviation coordinates)."""
    import symengine as se
    from jitcdde import t as t_sym
    from jitcdde import y

    from ..simulate.closed_loop import wire_exosystem, wire_law
    from ..simulate.plants import LinearPlant

    plant, law = prob.plant, prob.law
    A, A1, E = _aug_matrices(prob)
    lw, ew = wire_law(plant, law), wire_exosystem(plant, law, prob.exo)  # as the method of steps wires it
    G, H = ew.G, ew.H
    K, Kw = lw.K, lw.K_w
    n, tau, nl, m = prob.n, prob.tau, A.shape[0], G.shape[0]
    z = [y(i) for i in range(n)]
    zt = [y(i, t_sym - tau) for i in range(n)]
    I = [y(n + i) for i in range(nl)]
    w = [y(n + nl + i) for i in range(m)]
    xl = [z[int(i)] for i in lw.state_idx]
    xlt = [zt[int(i)] for i in lw.state_idx]
    u_l = [-sum(K[r, c] * (xl[c] + I[c]) for c in range(nl)) - sum(Kw[r, c] * w[c] for c in range(m))
           for r in range(K.shape[0])]
    u_dev = [se.Integer(0)] * plant.n_inputs
    for r, j in enumerate(lw.input_idx):
        u_dev[int(j)] = u_l[r]
    d_dev = [se.Integer(0)] * plant.n_disturbances
    for r, j in enumerate(ew.channel_idx):
        d_dev[int(j)] = d_dev[int(j)] + sum(H[r, c] * w[c] for c in range(m))
    if isinstance(plant, LinearPlant):
        xdot = [sum(plant.A0[i, j] * z[j] + plant.A1[i, j] * zt[j] for j in range(n))
                + sum(plant.B[i, j] * u_dev[j] for j in range(plant.n_inputs))
                + sum(plant.D[i, j] * d_dev[j] for j in range(plant.n_disturbances)) for i in range(n)]
    else:
        if plant.trim_trajectory.turn is not None:
            raise NotImplementedError("the benchmark peers use a straight reference trajectory (no turn)")
        x0, xd = plant.trim_trajectory.x0, plant.trim_trajectory.xdot
        x_abs = [x0[i] + xd[i] * t_sym + z[i] for i in range(n)]
        xt_abs = [x0[i] + xd[i] * (t_sym - tau) + zt[i] for i in range(n)]
        u_abs = [plant.u_ref[i] + u_dev[i] for i in range(plant.n_inputs)]
        w_abs = [plant.w_ref[i] + d_dev[i] for i in range(plant.n_disturbances)]
        f = casadi_to_symengine(plant.f, [x_abs, xt_abs, u_abs, w_abs])[0]
        xdot = [f[i] - xd[i] for i in range(n)]
    Idot = [sum(A[i, j] * I[j] + E[i, j] * xl[j] - A1[i, j] * xlt[j] for j in range(nl)) for i in range(nl)]
    wdot = [sum(G[i, j] * w[j] for j in range(m)) for i in range(m)]
    return xdot + Idot + wdot, n + nl + m


# --------------------------------------------------------------------------
# error helpers
def _err(x, ref):
    return float(np.max(np.abs(np.asarray(x) - ref)))


#: samples from this time on score every method where jitcdde's output is defined: inside its initial
#: discontinuity phase (the first few delays, stepped through on discontinuities) its samples are not
#: the solution (its error floor 1.7e-7 on (b) came from one such sample; after 0.5 s it is ~1e-10)
DEFINED_FROM = 0.5


def _err_defined(x, ref, times):
    keep = np.asarray(times) >= DEFINED_FROM - 1e-12
    return float(np.max(np.abs(np.asarray(x)[:, keep] - ref[:, keep])))


def ours_rows(prob: Problem, steps_per_delay, repeats: int, variants) -> list[dict]:
    """Work-precision rows of the collocation simulator."""
    from ..simulate import Simulator

    rows = []
    for label, opts in variants:
        for N in steps_per_delay:
            h = prob.tau / N
            t0 = time.perf_counter()
            # a tuned, reused path: the step fixed, no error estimate (one run per call)
            sim = Simulator(prob.plant, prob.law, prob.exo, t_end=prob.t_end, h=h, estimate_error=False, **opts)
            build = time.perf_counter() - t0
            traj, best, med = timed_runs(lambda: sim.run(w0=prob.w0), repeats)
            k = int(round(prob.sample_dt / traj.h))
            rows.append({"problem": prob.name, "method": "collocation (this)", "setting": f"{label}, h = tau/{N}",
                         "error": _err(traj.x_dev[:, ::k], prob.reference),
                         "error_defined": _err_defined(traj.x_dev[:, ::k], prob.reference, prob.sample_times),
                         "run_ms": 1e3 * best,
                         "run_ms_median": 1e3 * med, "build_s": build - sim.compile_time,
                         "compile_s": sim.compile_time, "steps": traj.counters["nsteps"],
                         "nfev": traj.counters["nfev"], "mode": traj.counters["mode"],
                         "newton_res": traj.counters["newton_residual_max"]})
    return rows


def jitcdde_rows(prob: Problem, rtols, repeats: int) -> list[dict]:
    """Work-precision rows of jitcdde (C-compiled, adaptive Bogacki-Shampine)."""
    _import_jitcdde()
    from jitcdde import jitcdde

    t0 = time.perf_counter()
    rhs, dim = _jitcdde_system(prob)
    DDE = jitcdde(rhs, max_delay=prob.tau, verbose=False)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    DDE.compile_C(simplify=False, do_cse=False, verbose=False)
    compile_s = time.perf_counter() - t0
    y0 = np.concatenate([np.zeros(dim - prob.w0.size), prob.w0])
    # the past: zero deviation and zero I before t = 0; w jumps to w0 at t = 0
    past0 = np.zeros(dim)
    times = prob.sample_times
    rows = []
    for rtol in rtols:
        def run():
            DDE.purge_past()
            DDE.add_past_point(-prob.tau, past0, np.zeros(dim))
            DDE.add_past_point(0.0, y0, np.zeros(dim))
            # min_step far below jitcdde's default: at rtol <= 1e-10 the default stops the run
            DDE.set_integration_parameters(rtol=rtol, atol=rtol * 1e-2, first_step=1e-3 * prob.tau,
                                           min_step=1e-16, max_step=prob.tau)
            DDE.step_on_discontinuities()
            out = np.empty((dim, times.size))
            out[:, 0] = y0
            for j, tj in enumerate(times[1:], start=1):
                out[:, j] = DDE.integrate(tj)
            return out

        try:
            out, best, med = timed_runs(run, repeats)
        except Exception as exc:  # noqa: BLE001 - jitcdde's UnsuccessfulIntegration and friends
            rows.append({"problem": prob.name, "method": "jitcdde (compiled, adaptive)",
                         "setting": f"rtol = {rtol:.0e} (failed: {type(exc).__name__})", "error": float("inf"),
                         "run_ms": float("nan"), "run_ms_median": float("nan"), "build_s": build,
                         "compile_s": compile_s, "steps": None, "nfev": None, "mode": "C"})
            continue
        rows.append({"problem": prob.name, "method": "jitcdde (compiled, adaptive)", "setting": f"rtol = {rtol:.0e}",
                     "error": _err(out[:prob.n], prob.reference),
                     "error_defined": _err_defined(out[:prob.n], prob.reference, times),
                     "run_ms": 1e3 * best, "run_ms_median": 1e3 * med,
                     "build_s": build, "compile_s": compile_s, "steps": None, "nfev": None, "mode": "C",
                     "_x": out[:prob.n]})  # the final state, for the peer test; dropped from the report
    return rows


def solve_ivp_rows(prob: Problem, rtols, repeats: int, method="DOP853") -> list[dict]:
    """Work-precision rows of scipy solve_ivp with the method of steps (right-hand side in Python)."""
    rows = []
    for rtol in rtols:
        f, best, med = timed_runs(lambda: _method_of_steps(prob, rtol=rtol, atol=rtol * 1e-3, method=method),
                              repeats)
        x_f = f(prob.sample_times)
        rows.append({"problem": prob.name, "method": f"solve_ivp {method} + method of steps",
                     "setting": f"rtol = {rtol:.0e}", "error": _err(x_f, prob.reference),
                     "error_defined": _err_defined(x_f, prob.reference, prob.sample_times),
                     "run_ms": 1e3 * best, "run_ms_median": 1e3 * med, "build_s": 0.0, "compile_s": 0.0,
                     "steps": None, "nfev": f._nfev, "mode": "python"})
    return rows


# --------------------------------------------------------------------------
def format_table(rows) -> str:
    """Markdown table; ``compile (s)`` is each row's own (ours: its steps' C compiles; jitcdde: its own)."""
    head = (f"| problem | method | setting | max error | error t >= {DEFINED_FROM:g} s | run (ms) | build (s) | "
            "compile (s) | steps | nfev |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    lines = [head]
    for r in rows:
        defined = r.get("error_defined")
        lines.append(f"| {r['problem']} | {r['method']} | {r['setting']} | {r['error']:.2e} | "
                     f"{'-' if defined is None else format(defined, '.2e')} | {r['run_ms']:.3g} | "
                     f"{r['build_s']:.3g} | {r['compile_s']:.3g} | {r['steps'] if r['steps'] is not None else '-'} | "
                     f"{r['nfev'] if r['nfev'] is not None else '-'} |")
    return "\n".join(lines)


def _fastest(rows, method_prefix, tol, key="error"):
    ok = [r for r in rows if r["method"].startswith(method_prefix) and r.get(key, r["error"]) <= tol]
    return min(ok, key=lambda r: r["run_ms"]) if ok else None


def verdicts(rows) -> list[str]:
    out = []
    a = _fastest([r for r in rows if r["problem"] == "a"], "collocation", 1e-9)
    if any(r["problem"] == "a" for r in rows):
        out.append("(a) target error <= 1e-9 in < 2 ms per run: "
                   + (f"{'MET' if a['run_ms'] < 2.0 else 'MISSED'} ({a['setting']}: {a['error']:.1e} in "
                      f"{a['run_ms']:.3g} ms)" if a else "MISSED (no run reached 1e-9)"))
    if any(r["problem"] == "b" for r in rows):
        ours = _fastest([r for r in rows if r["problem"] == "b"], "collocation", 1e-8)
        # the peer scored where its output is defined (after its initial discontinuity phase)
        peer = _fastest([r for r in rows if r["problem"] == "b"], "jitcdde", 1e-8, key="error_defined")
        if ours and peer:
            ratio = peer["run_ms"] / ours["run_ms"]
            out.append(f"(b) target error <= 1e-8 at >= 3x jitcdde's speed: {'MET' if ratio >= 3 else 'MISSED'} "
                       f"(ours {ours['run_ms']:.3g} ms [{ours['setting']}], jitcdde {peer['run_ms']:.3g} ms "
                       f"[{peer['setting']}]: {ratio:.1f}x)")
        elif ours:
            out.append(f"(b) ours reaches 1e-8 in {ours['run_ms']:.3g} ms; no jitcdde run reached 1e-8")
        else:
            out.append("(b) no collocation run reached 1e-8")
    return out


def run_benchmark(problems=("a", "b"), quick=False, with_jitcdde=True, repeats=None, log=print) -> dict:
    """Run the benchmark; returns {"rows": [...], "verdicts": [...], "notes": [...]}."""
    rows, notes = [], []
    if "a" in problems:
        prob = paper_problem()
        t0 = time.perf_counter()
        prob.reference = _paper_reference(prob)
        notes.append(f"(a) reference: method of steps, DOP853 rtol 1e-13 ({time.perf_counter() - t0:.2f} s)")
        rep = repeats or (5 if quick else 20)
        rows += ours_rows(prob, (1, 2, 4, 8) if quick else (1, 2, 4, 5, 8, 10), rep,
                          [("s=3 linear step matrix", {}),
                           ("s=3 CasADi VM", {"linear_fast_path": False, "newton": "frozen", "newton_iterations": 1,
                                              "jit": False})])
        default_rows, default_notes = paper_default_rows(prob, rep)
        rows += default_rows
        notes += default_notes
        rows += solve_ivp_rows(prob, (1e-6, 1e-9) if quick else (1e-6, 1e-8, 1e-10, 1e-12), 1 if quick else 3)
        if with_jitcdde:
            rows += jitcdde_rows(prob, (1e-6, 1e-9) if quick else (1e-6, 1e-8, 1e-10, 1e-12), 1 if quick else 3)
        log(format_table([r for r in rows if r["problem"] == "a"]))
    if "b" in problems:
        prob = auv_problem()
        from ..simulate import Simulator

        import shutil

        has_cc = bool(shutil.which("cc") or shutil.which("gcc"))
        # the reference comes from another integrator (scipy DOP853 on the method of steps), so
        # "error" is never our scheme measured against itself; our finest run is compared with it too
        t0 = time.perf_counter()
        prob.reference = _method_of_steps(prob, rtol=1e-12, atol=1e-15, method="DOP853")(prob.sample_times)
        notes.append(f"(b) reference: method of steps, DOP853 rtol 1e-12 ({time.perf_counter() - t0:.2f} s)")
        fine = Simulator(prob.plant, prob.law, prob.exo, t_end=prob.t_end, h=prob.tau / 32, jit=has_cc).run(w0=prob.w0)
        notes.append(f"(b) collocation s=3 at h = tau/32 vs that reference: "
                     f"{_err(fine.x_dev[:, ::int(round(prob.sample_dt / fine.h))], prob.reference):.1e}")
        rep = repeats or (1 if quick else 3)
        variants = [("s=3 exact Newton x3, VM", {"newton": "exact", "jit": False}),
                    ("s=3 exact Newton x3, JIT", {"newton": "exact", "jit": True}),
                    ("s=3 frozen Newton x4, VM", {"newton": "frozen", "jit": False}),
                    ("s=3 frozen Newton x4, JIT", {"jit": True, "newton": "frozen"})]
        if quick:
            variants = [variants[0], variants[3]]

        if not has_cc:
            variants = [v for v in variants if not v[1].get("jit")]
            notes.append("(b) no C compiler found: the JIT variants were skipped")
        rows += ours_rows(prob, (1, 2, 4) if quick else (1, 2, 4, 8), rep, variants)
        if with_jitcdde:
            jr = jitcdde_rows(prob, (1e-8, 1e-10) if quick else (1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12), rep)
            tight = min(jr, key=lambda r: r["error"])
            notes.append(f"(b) reference vs tightest jitcdde ({tight['setting']}): {tight['error']:.1e}")
            rows += jr
        rows += solve_ivp_rows(prob, (1e-8,) if quick else (1e-8, 1e-10), 1)
        log(format_table([r for r in rows if r["problem"] == "b"]))
    if "r" in problems:
        prob = readme_problem()
        t0 = time.perf_counter()
        prob.reference = _method_of_steps(prob, rtol=1e-12, atol=1e-15, method="DOP853")(prob.sample_times)
        notes.append(f"(r) reference: method of steps, DOP853 rtol 1e-12 ({time.perf_counter() - t0:.2f} s)")
        from ..simulate import Simulator

        fine = Simulator(prob.plant, prob.law, prob.exo, t_end=prob.t_end, h=prob.tau / 64,
                         estimate_error=False).run(w0=prob.w0)
        notes.append(f"(r) collocation at h = tau/64 vs that reference: "
                     f"{_err(fine.x_dev[:, ::int(round(prob.sample_dt / fine.h))], prob.reference):.1e}")
        r_rows, r_notes = readme_rows(prob, repeats or (3 if quick else 7), prob.reference)
        rows += r_rows
        notes += r_notes
        log(format_table(r_rows))
    if "e" in problems:
        a = paper_problem()
        r = readme_problem()
        e_rows, e_notes = ensemble_rows({"a": a, "r": r}, n_runs=20 if quick else 100)
        rows += e_rows
        notes += e_notes
        log(format_table(e_rows))
    if "n" in problems:
        n_rows, n_notes = scaling_rows()
        rows += n_rows
        notes += n_notes
        log(format_table(n_rows))
    for r in rows:
        r.pop("_x", None)
    return {"rows": rows, "verdicts": verdicts(rows), "notes": notes}


# --------------------------------------------------------------------------
# CLI
#: the benchmark's problems (see the module docstring and :mod:`.simulate_paths`)
PROBLEMS = ("a", "b", "r", "e", "n")


def _problem_list(text: str) -> str:
    import argparse

    bad = [p for p in text.split(",") if p.strip() not in PROBLEMS]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown problem(s) {bad}; choose from {', '.join(PROBLEMS)}")
    return text


def register(sub) -> None:
    from ..app.arguments import positive_int

    parser = sub.add_parser("simulate", help="collocation simulator vs jitcdde and solve_ivp (work-precision)")
    parser.add_argument("--problems", default="a,b,r", type=_problem_list,
                        help="comma list of a (paper loop), b (NPS AUV II loop), r (README loop: defaults against "
                             "the tuned path), e (ensembles of 100 runs against a loop), n (scaling of the "
                             "linear path with the state and the delay)")
    parser.add_argument("--quick", action="store_true", help="fewer settings and repeats")
    parser.add_argument("--no-jitcdde", action="store_true", help="skip the jitcdde peer")
    parser.add_argument("--repeats", type=positive_int, default=None, help="timing repeats per setting (best is reported)")
    parser.add_argument("--out", default=None, help="directory for bench_simulate.json and bench_simulate.md")
    parser.set_defaults(func=run)


def run(args) -> int:
    problems = tuple(p.strip() for p in args.problems.split(",") if p.strip())
    result = run_benchmark(problems, quick=args.quick, with_jitcdde=not args.no_jitcdde, repeats=args.repeats)
    for line in result["notes"] + result["verdicts"]:
        print(line)
    if args.out:
        from ..io import atomic_write_json, atomic_write_text, ensure_output_dir

        out = ensure_output_dir(args.out)
        atomic_write_json(out / "bench_simulate.json", result)
        atomic_write_text(out / "bench_simulate.md", format_table(result["rows"]) + "\n\n"
                          + "\n".join(f"- {v}" for v in result["notes"] + result["verdicts"]) + "\n")
    return 0
