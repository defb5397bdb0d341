"""``auv-symbolic bench design``: the law's building blocks against scipy and python-control.

Measured in one run on one random, seeded n = 12 delay model (p = 3
inputs, a 4-state harmonic exosystem):

* delay-free A: :func:`auv_symbolic.delay_free` (Newton, Kronecker Frechet
  derivative) against the plain fixed point ``A <- A0 + expm(-tau A) A1``
  with ``scipy.linalg.expm``, iterated to the same relative residual;
  target < 5 ms;
* the full design: :func:`auv_symbolic.design_law` (checks, CARE +
  refinement, Sylvester, uncontrolled roots) against the bare
  ``scipy.linalg.solve_continuous_are`` + ``solve_sylvester`` and
  ``control.care`` + ``control.lyap``; target < 20 ms. The characteristic
  roots design_law asks for (``uncontrolled_roots``: up to n + 1 roots,
  certified right of ``-stability_margin``; an eigenvalue problem of size
  n (N + 1), or n + r N for a rank-r ``A1``, with N = 8 here) and the
  numerical core (PBH checks, CARE with one Newton-Kleinman refinement,
  Sylvester) are timed separately. For comparison,
  ``characteristic_roots(count = n + 1)`` without ``right_of`` (refined
  until refining adds nothing, N = 16 then 24 here) is timed too; it is
  not part of the design.

BLAS runs as the library sets it: the package's calls hold one BLAS thread
(:data:`auv_symbolic._blas.one_blas_thread`), the peers run with numpy's
default; the line ``blas threads`` shows both settings.

Under load: the README's heave-pitch subsystem (``[w, q, z_d, theta]``,
``delta_s``, the six-component JONSWAP sea) is designed with no extra load and
then while two background processes multiply 300 x 300 matrices (one BLAS
thread each: both cores busy), each with the library's one BLAS
thread and, for comparison, with numpy's default threads (the library's
limit switched off); target: the library's default within 2x of its time
without the load.
"""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
import time

import numpy as np

from . import timed


def register(sub) -> None:
    from ..app.arguments import positive_int

    p = sub.add_parser("design", help="delay-free A and the full law design for n = 12")
    p.add_argument("--repeat", type=positive_int, default=50, help="timed repetitions per case (median reported)")
    p.add_argument("--n", type=positive_int, default=12, help="state dimension")
    p.add_argument("--no-load", action="store_true", help="skip the README subsystem under load")
    p.set_defaults(func=run)


def bench_model(n: int = 12, seed: int = 12):
    """The benchmark's delay model and exosystem (seeded, reproducible)."""
    from ..linear.model import LinearDelayModel
    from ..disturbance import Exosystem, harmonic_exosystem_matrix

    rng = np.random.default_rng(seed)
    lin = LinearDelayModel(A0=rng.normal(size=(n, n)) - 2.0 * np.eye(n), A1=0.3 * rng.normal(size=(n, n)),
                           B=rng.normal(size=(n, 3)), D=rng.normal(size=(n, 4)), tau=0.1)
    return lin, Exosystem(G=harmonic_exosystem_matrix([0.6, 1.1]))


def run(args) -> int:
    import control
    import scipy.linalg as sla

    from ..linear.delay_free import delay_free, delay_free_residual
    from ..linear.roots import characteristic_roots
    from ..gains import design_law, solve_equations

    from .._blas import blas_threads, one_blas_thread

    outside = blas_threads()
    with one_blas_thread:
        inside = blas_threads()
    threads = (f"{_thread_counts(outside)} outside the library's calls (numpy's default), "
               f"{_thread_counts(inside)} inside them")
    lin, exo = bench_model(args.n)
    n = lin.n_states
    Q, R = np.eye(n), np.eye(lin.n_inputs)
    rep = max(1, int(args.repeat))

    dfree = delay_free(lin)
    target_res = max(dfree.residual, 1e-14)

    def fixed_point():
        X = lin.A0 + lin.A1
        for k in range(1, 500):
            X = lin.A0 + sla.expm(-lin.tau * X) @ lin.A1
            if delay_free_residual(X, lin.A0, lin.A1, lin.tau)[1] <= target_res:
                return X, k
        return X, 500

    X_fp, k_fp = fixed_point()
    t_ours_A = timed(lambda: delay_free(lin), rep)
    t_fp = timed(fixed_point, rep)

    law = design_law(dfree, Q, R, exo)
    DH = exo.channel_matrix(lin.disturbance_names, lin.D)

    def scipy_design():
        P = sla.solve_continuous_are(dfree.A, lin.B, Q, R)
        K = np.linalg.solve(R, lin.B.T @ P)
        P1 = sla.solve_sylvester((dfree.A - lin.B @ K).T, exo.G, -P @ DH)
        return P, P1

    def control_design():
        P, _, K = control.care(dfree.A, lin.B, Q, R)
        P1 = control.lyap((dfree.A - lin.B @ K).T, exo.G, P @ DH)
        return P, P1

    margin = inspect.signature(design_law).parameters["stability_margin"].default
    t_ours_law = timed(lambda: design_law(dfree, Q, R, exo), rep)
    t_roots = timed(lambda: characteristic_roots(lin, count=n + 1, right_of=-margin), rep)
    t_core = timed(lambda: solve_equations(dfree.A, lin.B, Q, R, exo.G, DH), rep)
    t_roots_full = timed(lambda: characteristic_roots(lin, count=n + 1), rep)
    r_law, r_full = law.open_loop_roots, characteristic_roots(lin, count=n + 1)
    t_scipy = timed(scipy_design, rep)
    t_control = timed(control_design, rep)
    P_s, P1_s = scipy_design()

    ms = 1e3
    print(f"auv-symbolic bench design: n = {n}, p = {lin.n_inputs}, exosystem k = {exo.n_states}, "
          f"{rep} runs each, blas threads: {threads}")
    print("targets are judged on the median; ratios are median / median of the peer below; on a shared "
          "machine the minimum is the better estimate of the intrinsic cost")
    print(f"{'case':56s} {'median ms':>10s} {'min ms':>8s} {'target':>7s} {'ratio':>7s}")

    def row(label, t, target=None, peer=None):
        (med, low) = t
        tgt = f"< {target:g}" if target else ""
        ratio = f"{med / peer[0]:.2f}x" if peer else ""
        flag = "" if target is None else ("  ok" if med * ms < target else "  MISSED")
        print(f"{label:56s} {med * ms:10.3f} {low * ms:8.3f} {tgt:>7s} {ratio:>7s}{flag}")
    row(f"delay_free (Newton, {dfree.iterations} it., res {dfree.residual:.1e})", t_ours_A, 5.0, t_fp)
    row(f"  peer: fixed point + scipy expm ({k_fp} it.)", t_fp)
    row("design_law (checks, CARE, Sylvester, roots)", t_ours_law, 20.0, t_scipy)
    row(f"  of which characteristic_roots, right_of={-margin:g}, N={r_law.n_nodes}", t_roots)
    row("  of which checks + CARE + refinement + Sylvester", t_core, None, t_scipy)
    row(f"  not used: characteristic_roots(n + 1), N={r_full.n_nodes}", t_roots_full)
    row("  peer: scipy solve_continuous_are + solve_sylvester", t_scipy)
    row("  peer: control.care + control.lyap", t_control, None)
    print(f"agreement: |A_newton - A_fixed_point| = {np.abs(dfree.A - X_fp).max():.1e}, "
          f"|P - P_scipy| = {np.abs(law.P - P_s).max():.1e}, |P1 - P1_scipy| = {np.abs(law.P1 - P1_s).max():.1e}; "
          f"residuals CARE {law.care_residual:.1e}, Sylvester {law.sylvester_residual:.1e}")
    print(f"roots: design_law's {len(r_law)} certified right of Re s = {r_law.certified_real_part:.4g}, "
          f"the refined call's {len(r_full)} right of {r_full.certified_real_part:.4g}; "
          f"uncontrolled roots listed: {len(law.uncontrolled_roots)}")
    if not args.no_load:
        under_load(max(rep, 30))
    return 0


def _thread_counts(counts: dict) -> str:
    return "/".join(str(v) for v in counts.values()) or "unknown (threadpoolctl missing)"


#: a background process keeping a core busy: 300 x 300 products
_LOAD = ("import numpy as np\n"
         "a = np.random.default_rng(0).random((300, 300))\n"
         "while True:\n"
         "    a = a @ a\n"
         "    a /= np.abs(a).max()\n")


def readme_subsystem():
    """The README's heave-pitch design inputs: (lin, waves, Q, R)."""
    from .. import (Jonswap, StateDelay, StraightLevel, build_model, linearise, load_vehicle, trim,
                    wave_exosystem)

    model = build_model(load_vehicle("nps_auv2"), delay=StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = trim(model, StraightLevel(speed=1.5, depth=10.0))
    lin = linearise(model, op).select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"],
                                      disturbances=["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"])
    waves = wave_exosystem(Jonswap(hs=2.0, tp=8.0), n_components=6, seed=7, depth=10.0, speed=1.5)
    return lin, waves, np.diag([25.0, 100.0, 4.0, 100.0]), np.array([[8.0]])


def under_load(rep: int, processes: int = 2) -> dict:
    """delay_free and design_law of the README subsystem without and with a two-process load.

    The load processes run throughout and are stopped (SIGSTOP) for the idle runs and resumed
    (SIGCONT) for the loaded ones, in turn: whatever else the shared machine does hits both alike.
    """
    import signal

    from .._blas import one_blas_thread
    from ..gains import design_law
    from ..linear.delay_free import delay_free

    lin, waves, Q, R = readme_subsystem()
    dfree = delay_free(lin)
    cases = {"delay_free": lambda: delay_free(lin), "design_law": lambda: design_law(dfree, Q, R, waves)}
    labels = (("library (one BLAS thread)", True), ("numpy's default BLAS threads", False))
    times: dict = {(state, name, label): [] for state in ("idle", "loaded") for name in cases for label, _ in labels}
    for fn in cases.values():
        fn()
    load_before = os.getloadavg()[0]
    # one BLAS thread each: the processes keep one core busy each (both cores, on this machine)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", _LOAD], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env=env) for _ in range(processes)]
    try:
        time.sleep(1.0)  # the load processes import numpy and start multiplying
        for _ in range(rep):
            for state, sig in (("idle", signal.SIGSTOP), ("loaded", signal.SIGCONT)):
                for proc in procs:
                    os.kill(proc.pid, sig)
                time.sleep(0.05)
                for label, enabled in labels:
                    one_blas_thread.enabled = enabled
                    try:
                        for name, fn in cases.items():
                            t = time.perf_counter()
                            fn()
                            times[(state, name, label)].append(time.perf_counter() - t)
                    finally:
                        one_blas_thread.enabled = True
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()
    idle = {(n, lab): (float(np.median(times[("idle", n, lab)])), 0.0) for n in cases for lab, _ in labels}
    loaded = {(n, lab): (float(np.median(times[("loaded", n, lab)])), 0.0) for n in cases for lab, _ in labels}
    print(f"README heave-pitch subsystem (n = {lin.n_states}, exosystem k = {waves.n_states}), median of {rep} "
          f"runs; load: {processes} processes of 300 x 300 numpy products (one BLAS thread each), stopped "
          f"for the idle runs and resumed for the loaded ones in turn (load average {load_before:.2f} before them)")
    print(f"{'case':56s} {'idle ms':>10s} {'loaded ms':>10s} {'loaded/idle':>12s}")
    for (name, label), (med, _) in idle.items():
        lmed = loaded[(name, label)][0]
        target = "  ok" if lmed <= 2.0 * med else "  MISSED (target <= 2x)"
        print(f"{name + ', ' + label:56s} {med * 1e3:10.3f} {lmed * 1e3:10.3f} {lmed / med:11.2f}x"
              + (target if label.startswith("library") else ""))
    return {"idle": idle, "loaded": loaded}
