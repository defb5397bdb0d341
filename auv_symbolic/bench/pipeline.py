"""``auv-symbolic bench pipeline``: the README's six-line pipeline in fresh processes, stage by
stage, with a cold compiled-code cache and a warm one, beside the same job done with the peers.

Each run is a new Python process (:mod:`auv_symbolic.bench.pipeline_child`), so the first stage
times the imports as a user's script pays them. The runs, in one invocation:

* **ours, cold**: an empty cache folder (``AUV_SYMBOLIC_CACHE_DIR``); every compile the
  pipeline asks for is built, and its time is printed separately, by stage;
* **ours, warm**: ``--repeat`` more processes on the same folder (the median per stage);
* **peer**: python-control's ``linearize`` (finite differences) for the Jacobians, the plain
  fixed point ``A <- A0 + expm(-tau A) A1`` (scipy ``expm``) for the delay-free matrix,
  ``scipy.linalg.solve_continuous_are`` + ``solve_sylvester`` for the law, and scipy's
  ``solve_ivp`` (DOP853) with the method of steps for the nonlinear delayed loop (the peer of
  ``bench simulate``, imported from there) at each tolerance of ``--rtols``; the peer pipeline
  is scored with the loosest tolerance whose error is no worse than ours. Loading the vehicle,
  building the symbolic model, the trim and the wave exosystem have no peer: the peer process
  runs our code for them (and pays its imports).

Errors, each against something that shares no code with either side: the Jacobians against a
complex-step replay of the model's graph; the delay-free matrix, P and P1 by the residuals of
their defining equations; the simulation against the method of steps at rtol 1e-13 (DOP853,
computed here, not timed).

Beside the README's ``simulate`` (the default path) each of our processes also runs the tuned
path of the same loop (``Simulator(..., jit=True, newton="frozen")``, its compiled run from the
cache); it is printed apart and not part of the pipeline's sum.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

STAGES = ("import", "vehicle", "build_model", "trim", "linearise", "select", "delay_free", "waves",
          "design_law", "simulate")
#: the peer's solve_ivp tolerances (atol = rtol * 1e-3)
PEER_RTOLS = (1e-6, 1e-8, 1e-10, 1e-12)
TARGETS = {"warm_seconds": 2.0, "peer_ratio": 10.0}
CHILD = Path(__file__).with_name("pipeline_child.py")
_RUNPY = "import runpy, sys; runpy.run_path(sys.argv[1], run_name='__main__')"


def _child(mode: str, prefix: Path, env: dict, args=()) -> tuple[dict, Any, float]:
    """Run one fresh process; its JSON record, its arrays and its wall time (s, interpreter start included)."""
    cmd = [sys.executable, "-c", _RUNPY, str(CHILD), mode, str(prefix), *map(repr, args)]
    t = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"bench pipeline: the {mode} process failed:\n{proc.stderr[-4000:]}")
    record = json.loads(Path(f"{prefix}.json").read_text(encoding="utf-8"))
    return record, np.load(f"{prefix}.npz"), wall


def _env(cache: Path) -> dict:
    import auv_symbolic

    env = dict(os.environ)
    package_root = str(Path(auv_symbolic.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([package_root, *filter(None, [env.get("PYTHONPATH")])])
    env["AUV_SYMBOLIC_CACHE_DIR"] = str(cache)
    env.pop("AUV_SYMBOLIC_CACHE", None)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _reference():
    """The README case built here, and the method of steps at rtol 1e-12 on its loop (deviation states)."""
    from .. import (Jonswap, NonlinearPlant, StateDelay, StraightLevel, build_model, delay_free, design_law,
                    linearise, load_vehicle, trim, wave_exosystem)
    from . import pipeline_child as case
    from .simulate import Problem, method_of_steps

    model = build_model(load_vehicle("nps_auv2"), delay=StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = trim(model, StraightLevel(speed=1.5, depth=10.0))
    lin = linearise(model, op).select(states=case.STATES, inputs=case.INPUTS, disturbances=case.DISTURBANCES)
    w = case.WAVES
    waves = wave_exosystem(Jonswap(hs=w["hs"], tp=w["tp"]), n_components=w["n_components"], seed=w["seed"],
                           depth=w["depth"], speed=w["speed"])
    law = design_law(delay_free(lin), Q=np.diag(case.Q_DIAG), R=[[case.R_VALUE]], exosystem=waves)
    prob = Problem(name="readme", title="README loop", plant=NonlinearPlant(model, op), law=law, exo=waves,
                   w0=np.asarray(waves.w0), t_end=case.T_END, tau=model.tau, sample_dt=0.1, n=model.n_states)
    t = time.perf_counter()
    ref = method_of_steps(prob, rtol=1e-13, atol=1e-16, method="DOP853")(prob.sample_times)
    return model, op, waves, ref, time.perf_counter() - t


def _jacobian_error(model, op, arrays) -> float:
    """max |J - J_cs| / max |J_cs| of [A0 A1 B D] against the complex step (h = 1e-20)."""
    from .._complex_step import complex_step_jacobians
    from .._model_cache import sx_function

    x_tau = op.x - model.tau * op.xdot
    ref = complex_step_jacobians(sx_function(model), [op.x[None], x_tau[None], op.u[None], op.w[None]], h=1e-20)[0]
    J = np.hstack([arrays["A0"], arrays["A1"], arrays["B"], arrays["D"]])
    return float(np.max(np.abs(J - ref)) / np.max(np.abs(ref)))


def _design_errors(arrays, waves) -> dict[str, float]:
    """Residuals of the delay-free equation, the CARE and the Sylvester equation of one side's matrices."""
    from ..gains import care_residual, sylvester_residual
    from ..linear.delay_free import delay_free_residual
    from . import pipeline_child as case

    names_x = ("x_n", "y_e", "z_d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
    names_d = ("X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext", "current_n", "current_e", "current_d")
    si = [names_x.index(s) for s in case.STATES]
    di = [names_d.index(s) for s in case.DISTURBANCES]
    a0, a1 = arrays["A0"][np.ix_(si, si)], arrays["A1"][np.ix_(si, si)]
    b, d = arrays["B"][np.ix_(si, [1])], arrays["D"][np.ix_(si, di)]
    A, P, P1, K = arrays["A"], arrays["P"], arrays["P1"], arrays["K"]
    Q, R = np.diag(case.Q_DIAG), np.array([[case.R_VALUE]])
    DH = waves.channel_matrix(case.DISTURBANCES, d)
    return {"delay_free": delay_free_residual(A, a0, a1, 0.2)[1], "care": care_residual(A, b, Q, R, P),
            "sylvester": sylvester_residual(A - b @ K, waves.G, P, DH, P1)}


def run_bench(repeat: int = 3, rtols=PEER_RTOLS, cache_dir: str | None = None, with_peer: bool = True,
              echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the benchmark; returns its figures (also printed through ``echo``)."""
    results: dict[str, Any] = {"cores": os.cpu_count(), "load_start": os.getloadavg()}
    with tempfile.TemporaryDirectory(prefix="auv_bench_pipeline_") as tmp:
        cache = Path(cache_dir) if cache_dir else Path(tmp) / "cache"
        env = _env(cache)
        cold, cold_arrays, cold_wall = _child("ours", Path(tmp) / "cold", env)
        warm_runs = [_child("ours", Path(tmp) / f"warm{k}", env) for k in range(repeat)]
        peer, peer_arrays, peer_wall = _child("peer", Path(tmp) / "peer", env, rtols) if with_peer else (None,) * 3
        model, op, waves, ref, ref_s = _reference()
    results["load_end"] = os.getloadavg()
    warm = {s: statistics.median(r[0]["stages"][s] for r in warm_runs) for s in (*STAGES, "simulate_tuned")}
    warm_wall = statistics.median(r[2] for r in warm_runs)
    err_ours = float(np.max(np.abs(warm_runs[0][1]["x_dev"] - ref)))
    results["error_simulate_tuned"] = float(np.max(np.abs(warm_runs[0][1]["x_dev_tuned"] - ref)))
    compiles = cold["compiles"]
    warm_built = [c for r in warm_runs for c in r[0]["compiles"] if c["how"].startswith("built")]
    results.update({"ours_cold": cold["stages"], "ours_cold_wall_s": cold_wall, "ours_warm": warm,
                    "ours_warm_wall_s": warm_wall, "cold_compiles": compiles, "warm_builds": warm_built,
                    "reference_s": ref_s, "error_simulate_ours": err_ours,
                    "simulate_counters": warm_runs[0][0]["simulate_counters"],
                    "error_linearise_ours": _jacobian_error(model, op, cold_arrays),
                    "residuals_ours": _design_errors(cold_arrays, waves)})
    peer_stages = None
    if with_peer:
        runs = {float(k): {**v, "error": float(np.max(np.abs(peer_arrays[f"x_dev_{k}"] - ref)))}
                for k, v in peer["simulate_runs"].items()}
        good = [r for r in sorted(runs, reverse=True) if runs[r]["error"] <= err_ours]
        chosen = good[0] if good else min(runs, key=lambda r: runs[r]["error"])
        peer_stages = {**peer["stages"], "simulate": runs[chosen]["seconds"]}
        results.update({"peer": peer_stages, "peer_notes": peer["notes"], "peer_simulate_runs": runs,
                        "peer_rtol": chosen, "peer_matches_error": bool(good), "peer_wall_s": peer_wall,
                        "error_linearise_peer": _jacobian_error(model, op, peer_arrays),
                        "residuals_peer": _design_errors(peer_arrays, waves)})
    _print(results, warm, peer_stages, cache, echo)
    return results


def _print(results, warm, peer, cache, echo) -> None:
    cold, warm = dict(results["ours_cold"]), dict(warm)
    load0, load1 = results["load_start"], results["load_end"]
    echo(f"auv-symbolic bench pipeline: the README's pipeline in fresh processes; {results['cores']} cores, load "
         f"average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} at the start, {load1[0]:.2f} at the end")
    echo(f"compiled-code cache {cache} (empty before the cold run)")
    echo(f"{'stage':<12s} {'ours cold':>10s} {'ours warm':>10s} {'peer':>10s} {'peer/warm':>10s}  peer")
    notes = results.get("peer_notes", {})
    for s in STAGES:
        p = "" if peer is None else f"{peer[s]:9.3f}s"
        ratio = "" if peer is None or s in ("vehicle", "build_model", "trim", "waves") else f"{peer[s] / warm[s]:9.1f}x"
        note = notes.get(s, "")
        if s == "simulate" and peer is not None:
            note += f" at rtol {results['peer_rtol']:g}"
        if s == "import" and peer is not None:
            note = "numpy, scipy.linalg, control, auv_symbolic"
        echo(f"{s:<12s} {cold[s]:9.3f}s {warm[s]:9.3f}s {p:>10s} {ratio:>10s}  {note}")
    tuned_w = warm.pop("simulate_tuned")
    tuned_c = cold.pop("simulate_tuned")
    tot_c, tot_w = sum(cold.values()), sum(warm.values())
    tot_p = None if peer is None else sum(peer.values())
    echo(f"{'sum':<12s} {tot_c:9.3f}s {tot_w:9.3f}s " + ("" if tot_p is None else
                                                          f"{tot_p:9.3f}s {tot_p / tot_w:9.1f}x"))
    tuned_sum = tot_w - warm["simulate"] + tuned_w
    echo(f"{'(tuned sim)':<12s} {tuned_c:9.3f}s {tuned_w:9.3f}s" + ("" if peer is None else
         f" {peer['simulate']:9.3f}s {peer['simulate'] / tuned_w:9.1f}x") + "  simulate's tuned path (jit=True, "
         f"frozen Newton; cold: with its compile), error {results['error_simulate_tuned']:.1e}; not in the sum")
    echo(f"{'(sum, tuned)':<12s} {'':10s} {tuned_sum:9.3f}s" + ("" if peer is None else
         f" {tot_p:9.3f}s {tot_p / tuned_sum:9.1f}x") + "  the sum with the tuned simulate in place of the default")
    echo(f"{'process':<12s} {results['ours_cold_wall_s']:9.3f}s {results['ours_warm_wall_s']:9.3f}s "
         + ("" if peer is None else f"{results['peer_wall_s']:9.3f}s") + "  (wall time of the whole process, "
         "interpreter start included; the peer process runs every peer tolerance)")
    built = [c for c in results["cold_compiles"] if c["how"].startswith("built")]
    if built:
        total = sum(c["seconds"] for c in built if c["stage"] in STAGES)
        echo("compile, cold cache (inside the stages above): " + "; ".join(
            f"{c['stage']}: {c['name']} {' '.join(c['flags'])} {c['seconds']:.2f} s" for c in built))
        echo(f"  the cold run's sum without its compiles: {tot_c - total:.3f} s")
    else:
        echo("compile, cold cache: nothing compiled (no stage of this pipeline asked for compiled code)")
    loads = [c for c in results["cold_compiles"] if not c["how"].startswith("built")]
    if loads:
        echo("  other compile requests: " + "; ".join(f"{c['stage']}: {c['name']} {c['how']}" for c in loads))
    echo(f"warm runs built: {len(results['warm_builds'])} compiled functions (0 expected)")
    echo(f"simulate (ours): {json.dumps(results['simulate_counters'])}")
    echo("errors (each against an independent reference):")
    pe = results.get("error_linearise_peer")
    echo(f"  Jacobians [A0 A1 B D] vs complex step: ours {results['error_linearise_ours']:.1e}"
         + ("" if pe is None else f", control.linearize {pe:.1e}") + " (max relative)")
    ro, rp = results["residuals_ours"], results.get("residuals_peer")
    for key, label in (("delay_free", "delay-free A (eq. 20)"), ("care", "CARE (eq. 24)"),
                       ("sylvester", "Sylvester (eq. 25)")):
        echo(f"  residual of {label}: ours {ro[key]:.1e}" + ("" if rp is None else f", peer {rp[key]:.1e}"))
    echo(f"  simulate vs method of steps at rtol 1e-13 ({results['reference_s']:.1f} s, not timed): ours "
         f"{results['error_simulate_ours']:.1e} (default), {results['error_simulate_tuned']:.1e} (tuned)")
    if peer is not None:
        for rtol, run in sorted(results["peer_simulate_runs"].items(), reverse=True):
            mark = "  <- the peer pipeline's" if rtol == results["peer_rtol"] else ""
            echo(f"    peer solve_ivp rtol {rtol:g}: error {run['error']:.1e}, {run['seconds']:.2f} s, "
                 f"{run['nfev']} evaluations{mark}")
    echo("targets:")
    echo(f"  [{'PASS' if tot_w < TARGETS['warm_seconds'] else 'MISS'}] warm pipeline < {TARGETS['warm_seconds']:g} s: "
         f"{tot_w:.2f} s in its stages, {results['ours_warm_wall_s']:.2f} s for the whole process")
    if peer is not None:
        ok = tot_p / tot_w >= TARGETS["peer_ratio"] and results["peer_matches_error"]
        echo(f"  [{'PASS' if ok else 'MISS'}] >= {TARGETS['peer_ratio']:g}x faster than the peer pipeline at equal "
             f"or better error: {tot_p / tot_w:.1f}x" + ("" if results["peer_matches_error"] else
                                                           " (no peer tolerance reached our error)"))


def run(args) -> int:
    from ..io import atomic_write_json

    results = run_bench(repeat=args.repeat, rtols=tuple(args.rtols), cache_dir=args.cache_dir,
                        with_peer=not args.no_peer)
    if args.json:
        atomic_write_json(args.json, results)
        print(f"wrote {args.json}")
    return 0


def register(sub) -> None:
    from ..app.arguments import positive_int

    p = sub.add_parser("pipeline", help="the README pipeline in fresh processes, cold and warm cache, vs peers",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=positive_int, default=3, help="warm processes (median per stage; default 3)")
    p.add_argument("--rtols", type=float, nargs="+", default=list(PEER_RTOLS),
                   help="tolerances of the peer's solve_ivp (default 1e-6 1e-8 1e-10 1e-12)")
    p.add_argument("--cache-dir", default=None,
                   help="compiled-code cache to use (default: a new, empty temporary folder)")
    p.add_argument("--no-peer", action="store_true", help="time our pipeline only")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    p.set_defaults(func=run)
