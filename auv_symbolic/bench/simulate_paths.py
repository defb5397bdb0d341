"""The parts of ``auv-symbolic bench simulate`` about the path a user takes (problems r, e, n).

* **r** -- the README's nonlinear loop (NPS AUV II, hydrodynamic loads 0.2 s late, heave-pitch law
  against a JONSWAP sea, 40 s): ``simulate`` with default arguments (first call, and again with
  another ``t_end`` and amplitude) beside the fastest reused ``Simulator`` (frozen Newton, C, a
  fixed ``h = tau / N``) at error <= 1e-8, every error against the method of steps with DOP853
  at rtol 1e-12 (shares no code with the collocation) and, as a check, our run at ``h = tau / 64``.
* **e** -- ensembles: N = 100 runs as one :func:`simulate_ensemble` call against a Python loop of
  N :func:`simulate` calls (the same arguments, so the same step per run; the loop reuses the cached
  step too), for the paper's linear loop and the README's nonlinear loop; the largest difference.
* **n** -- scaling of the linear path: the ``Simulator`` build for random delayed loops of n = 16,
  32, 64 states (law designed on them), and the per-step cost of the linear step matrix for
  N = tau / h = 16, 32, 64 (O(N): each step reads the window entries it needs).
"""

from __future__ import annotations

import time

import numpy as np

from . import timed_runs


def readme_rows(prob, repeats: int, reference: np.ndarray, log=print) -> tuple[list[dict], list[str]]:
    """Default ``simulate`` against reused tuned Simulators on the README loop."""
    from ..simulate import Simulator, clear_step_cache, simulate

    def err(traj):
        k = int(round(prob.sample_dt / traj.h))
        return float(np.max(np.abs(traj.x_dev[:, ::k][:, :reference.shape[1]] - reference)))

    rows, notes = [], []
    clear_step_cache()
    t0 = time.perf_counter()
    first = simulate(prob.plant, prob.law, prob.exo, w0=prob.w0, t_end=prob.t_end)
    first_s = time.perf_counter() - t0
    c = first.counters
    rows.append({"problem": "r", "method": "collocation (this)", "setting": "simulate() defaults, first call",
                 "error": err(first), "run_ms": 1e3 * first_s, "run_ms_median": 1e3 * first_s,
                 "build_s": c["build_time"] - c["compile_time"], "compile_s": c["compile_time"],
                 "steps": c["steps_run"], "nfev": c["nfev"], "mode": c["mode"], "h": first.h,
                 "error_estimate": first.error_estimate, "builds": c["builds"]})
    again, best, med = timed_runs(lambda: simulate(prob.plant, prob.law, prob.exo, w0=prob.w0, t_end=prob.t_end), repeats)
    other = simulate(prob.plant, prob.law, prob.exo, w0=0.5 * prob.w0, t_end=33.0)
    rows.append({"problem": "r", "method": "collocation (this)", "setting": "simulate() defaults, again",
                 "error": err(again), "run_ms": 1e3 * best, "run_ms_median": 1e3 * med, "build_s": 0.0,
                 "compile_s": again.counters["compile_time"], "steps": again.counters["steps_run"],
                 "nfev": again.counters["nfev"], "mode": again.counters["mode"], "h": again.h,
                 "error_estimate": again.error_estimate, "builds": again.counters["builds"]})
    notes.append(f"(r) simulate() defaults: h = {again.h:g} s chosen from rtol = {again.counters['rtol']:g} "
                 f"(tried {again.counters['h_tried']}), Newton {again.counters['newton']}, estimated error "
                 f"{again.error_estimate:.2e} (tolerance {again.counters['error_tolerance']:.2e}); a second call with "
                 f"t_end = 33 s and half the amplitude built {other.counters['builds']} steps")
    for N in (1, 2, 4, 8):
        t0 = time.perf_counter()
        sim = Simulator(prob.plant, prob.law, prob.exo, t_end=prob.t_end, h=prob.tau / N, newton="frozen", jit=True,
                        estimate_error=False)
        build = time.perf_counter() - t0
        traj, best, med = timed_runs(lambda: sim.run(w0=prob.w0), repeats)
        rows.append({"problem": "r", "method": "collocation (this)",
                     "setting": f"reused Simulator, frozen Newton, C, h = tau/{N}", "error": err(traj),
                     "run_ms": 1e3 * best, "run_ms_median": 1e3 * med, "build_s": build - sim.compile_time,
                     "compile_s": sim.compile_time, "steps": traj.counters["nsteps"], "nfev": traj.counters["nfev"],
                     "mode": traj.counters["mode"], "h": traj.h})
    tuned = [r for r in rows if r["setting"].startswith("reused") and r["error"] <= 1e-8]
    default = rows[1]
    if tuned:
        fastest = min(tuned, key=lambda r: r["run_ms"])
        ratio = default["run_ms"] / fastest["run_ms"]
        notes.append(f"(r) target simulate() defaults within 2x of the fastest reused path at error <= 1e-8: "
                     f"{'MET' if ratio <= 2.0 and default['error'] <= 1e-8 else 'MISSED'} (defaults "
                     f"{default['run_ms']:.3g} ms at error {default['error']:.1e}; fastest reused "
                     f"{fastest['run_ms']:.3g} ms [{fastest['setting']}] at {fastest['error']:.1e}: {ratio:.2f}x)")
    return rows, notes


def paper_default_rows(prob, repeats: int) -> tuple[list[dict], list[str]]:
    """``simulate`` with default arguments on the paper's loop, per call after the first."""
    from ..simulate import simulate

    def call():
        return simulate(prob.plant, prob.law, prob.exo, w0=prob.w0, t_end=prob.t_end)

    call()
    traj, best, med = timed_runs(call, max(repeats, 20))
    k = int(round(prob.sample_dt / traj.h))
    error = float(np.max(np.abs(traj.x_dev[:, ::k] - prob.reference)))
    row = {"problem": "a", "method": "collocation (this)", "setting": "simulate() defaults, after the first call",
           "error": error, "run_ms": 1e3 * best, "run_ms_median": 1e3 * med, "build_s": 0.0, "compile_s": 0.0,
           "steps": traj.counters["steps_run"], "nfev": 0, "mode": traj.counters["mode"], "h": traj.h,
           "error_estimate": traj.error_estimate, "builds": traj.counters["builds"]}
    note = (f"(a) target simulate() defaults under 3 ms per call after the first: "
            f"{'MET' if best * 1e3 < 3.0 else 'MISSED'} ({1e3 * best:.3g} ms best, {1e3 * med:.3g} ms median; "
            f"h = {traj.h:g} s, estimated error {traj.error_estimate:.1e}, error {error:.1e}, builds "
            f"{traj.counters['builds']})")
    return [row], [note]


def ensemble_rows(problems: dict, n_runs: int = 100, log=print) -> tuple[list[dict], list[str]]:
    """simulate_ensemble of ``n_runs`` against a loop of as many simulate calls, same run."""
    from ..simulate import EnsembleRun, simulate, simulate_ensemble

    rows, notes = [], []
    rng = np.random.default_rng(20261217)
    for key, prob in problems.items():
        scales = rng.uniform(0.2, 1.5, n_runs)
        runs = [EnsembleRun(w0=a * prob.w0) for a in scales]
        simulate_ensemble(prob.plant, prob.law, runs[:2], exosystem=prob.exo, t_end=prob.t_end)  # build once
        t0 = time.perf_counter()
        ens = simulate_ensemble(prob.plant, prob.law, runs, exosystem=prob.exo, t_end=prob.t_end)
        t_ens = time.perf_counter() - t0
        t0 = time.perf_counter()
        loop = [simulate(prob.plant, prob.law, prob.exo, w0=r.w0, t_end=prob.t_end) for r in runs]
        t_loop = time.perf_counter() - t0
        diff = max(float(np.max(np.abs(a.x - b.x))) for a, b in zip(ens.trajectories, loop))
        ratio = t_loop / t_ens
        for label, seconds in (("simulate_ensemble", t_ens), (f"loop of {n_runs} simulate calls", t_loop)):
            rows.append({"problem": "e", "method": label, "setting": f"{prob.name}: {n_runs} runs, t_end = "
                         f"{prob.t_end:g} s", "error": diff, "run_ms": 1e3 * seconds, "run_ms_median": 1e3 * seconds,
                         "build_s": 0.0, "compile_s": 0.0, "steps": None, "nfev": None, "mode": ens.counters["executor"]})
        notes.append(f"(e) {prob.name}: {n_runs} runs as one ensemble {t_ens:.3g} s, as a loop of simulate calls "
                     f"{t_loop:.3g} s: {ratio:.1f}x (target >= 10x: {'MET' if ratio >= 10 else 'MISSED'}); largest "
                     f"difference {diff:.1e} (target <= 1e-12: {'MET' if diff <= 1e-12 else 'MISSED'})")
    return rows, notes


def _random_loop(n: int, tau: float, seed: int = 0):
    """A random stable-ish delayed plant of n states (n / 4 inputs) and the law designed on it."""
    import auv_symbolic as auv

    rng = np.random.default_rng(seed + n)
    p = max(1, n // 4)
    A0 = rng.normal(scale=1.0 / np.sqrt(n), size=(n, n)) - 1.5 * np.eye(n)
    A1 = rng.normal(scale=0.3 / np.sqrt(n), size=(n, n))
    B = rng.normal(size=(n, p))
    lin = auv.LinearDelayModel(A0=A0, A1=A1, B=B, tau=tau)
    law = auv.design_law(auv.delay_free(lin), Q=np.eye(n), R=np.eye(p))
    return lin, law


def scaling_rows(log=print) -> tuple[list[dict], list[str]]:
    """Simulator build against n (16, 32, 64) and per-step cost against N (16, 32, 64)."""
    from ..simulate import LinearPlant, Simulator, clear_step_cache

    rows, notes = [], []
    tau = 0.1
    builds = {}
    for n, N in ((16, 10), (32, 10), (64, 10), (64, 64)):
        lin, law = _random_loop(n, tau)
        clear_step_cache()
        t0 = time.perf_counter()
        Simulator(LinearPlant(lin), law, None, t_end=1.0, h=tau / N, estimate_error=False)
        builds[n, N] = time.perf_counter() - t0
        rows.append({"problem": "n", "method": "Simulator build (linear step matrix)",
                     "setting": f"random delayed loop, n = {n}, N = tau/h = {N}", "error": float("nan"),
                     "run_ms": float("nan"), "run_ms_median": float("nan"), "build_s": builds[n, N],
                     "compile_s": 0.0, "steps": None, "nfev": None, "mode": "linear"})
    notes.append(f"(n) target Simulator build for a random 64-state delayed loop under 10 s: "
                 f"{'MET' if max(builds[64, 10], builds[64, 64]) < 10 else 'MISSED'} ("
                 + ", ".join(f"n = {n}, N = {N}: {v:.2f} s" for (n, N), v in builds.items()) + ")")
    lin, law = _random_loop(16, tau)
    per_step = {}
    for N in (16, 32, 64):
        sim = Simulator(LinearPlant(lin), law, None, t_end=2000 * tau / N, h=tau / N, estimate_error=False)
        x0 = np.ones(16)
        traj, best, _ = timed_runs(lambda: sim.run(x0=x0), 7)
        per_step[N] = best / traj.counters["nsteps"]
        rows.append({"problem": "n", "method": "linear step matrix, per step", "setting": f"n = 16, N = {N}",
                     "error": float("nan"), "run_ms": 1e3 * best, "run_ms_median": 1e3 * best, "build_s": 0.0,
                     "compile_s": 0.0, "steps": traj.counters["nsteps"], "nfev": None, "mode": "linear"})
    growth = per_step[64] / per_step[16]
    notes.append(f"(n) target per-step cost of the linear path at most linear from N = 16 to 64 (x4): "
                 f"{'MET' if growth <= 4.0 else 'MISSED'} (" + ", ".join(f"N = {k}: {1e6 * v:.1f} us"
                                                                        for k, v in per_step.items())
                 + f"; x{growth:.2f})")
    return rows, notes
