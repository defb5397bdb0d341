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

BLAS is limited to one thread for the run (threaded BLAS on 12x12
matrices costs more in synchronisation than it gains; on a 2-core machine
shared with other jobs it is 5-10 times slower); the line ``blas threads``
says whether that worked.
"""

from __future__ import annotations

import ctypes
import inspect

import numpy as np

from . import timed


def register(sub) -> None:
    from ..app.arguments import positive_int

    p = sub.add_parser("design", help="delay-free A and the full law design for n = 12")
    p.add_argument("--repeat", type=positive_int, default=50, help="timed repetitions per case (median reported)")
    p.add_argument("--n", type=positive_int, default=12, help="state dimension")
    p.set_defaults(func=run)


def _single_thread_blas() -> str:
    """Limit the OpenBLAS libraries loaded by numpy/scipy to one thread (best effort)."""
    done = []
    try:
        with open("/proc/self/maps", encoding="utf-8") as fh:
            libs = sorted({line.split()[-1] for line in fh if "openblas" in line.lower() and ".so" in line})
    except OSError:
        libs = []
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads"):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(ctypes.c_int(1))
                done.append(sym)
                break
    return f"1 ({', '.join(done)})" if done else "unchanged (no OpenBLAS found)"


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

    threads = _single_thread_blas()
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
    return 0
