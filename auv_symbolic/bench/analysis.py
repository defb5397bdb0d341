"""``auv-symbolic bench analysis``: exact frequency responses against python-control and a plain loop.

Measured in one run on the demo's NPS AUV II linearisation (12 states, 5
inputs, 9 disturbance channels, hydrodynamics delayed 0.2 s, straight and
level at 1.5 m/s) and its heave-pitch law, at 1000 frequencies:

* the open loop ``C (j w I - A0 - A1 e^{-j w tau})^-1 [B D]`` by
  :func:`auv_symbolic.analysis.frequency_response` (one batched solve)
  against a plain Python loop of ``numpy.linalg.solve`` per frequency (the
  same numbers) and python-control's ``frequency_response`` of the Pade
  state-space model ``lin.to_statespace(pade_order=N)`` (an approximation,
  with ``N`` states per delayed state); target a few ms;
* the closed loop with the law's memory term in transfer form, against a
  plain loop (``(s I - A)^-1 (expm(-A tau) - e^{-s tau} I)`` and a solve per
  frequency);
* the other analyses (margins, delay interval, sea-state statistics), timed
  once each, with no peer (nothing else computes them exactly).

Not wired into the CLI yet: ``python -m auv_symbolic.bench.analysis``
runs it; ``register(sub)`` adds it to ``auv-symbolic bench``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from . import timed

FORCES = ["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"]


def register(sub) -> None:
    from ..app.arguments import positive_int

    p = sub.add_parser("analysis", help="exact frequency responses (12 states, 1000 frequencies) and the analyses")
    p.add_argument("--repeat", type=positive_int, default=30, help="timed repetitions per case (median reported)")
    p.add_argument("--frequencies", type=positive_int, default=1000, help="number of frequencies")
    p.add_argument("--pade", type=positive_int, default=4, help="Pade order of python-control's model")
    p.set_defaults(func=run)


def bench_models():
    """The demo's 12-state linearisation, its heave-pitch subsystem and the heave-pitch law."""
    import auv_symbolic as auv

    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    full = auv.linearise(model, op)
    lin = full.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"], disturbances=FORCES)
    law = auv.design_law(auv.delay_free(lin), Q=np.diag([25.0, 100.0, 4.0, 100.0]), R=[[8.0]])
    return full, lin, law


def plain_open_loop(lin, omega):
    """The defining formula, one frequency at a time."""
    BD = np.hstack([lin.B, lin.D])
    n = lin.n_states
    out = np.empty((lin.n_outputs, BD.shape[1], omega.size), dtype=complex)
    for k, w in enumerate(omega):
        s = 1j * w
        out[:, :, k] = lin.C @ np.linalg.solve(s * np.eye(n) - lin.A0 - lin.A1 * np.exp(-s * lin.tau), BD)
    return out


def plain_closed_loop(lin, law, omega):
    """The closed loop with ``T(s) = I + (s I - A)^-1 (expm(-A tau) - e^{-s tau} I) A1``, one frequency at a time."""
    import scipy.linalg as sla

    n, nl = lin.n_states, law.A.shape[0]
    si = [lin.state_names.index(x) for x in law.state_names]
    ui = [lin.input_names.index(u) for u in law.input_names]
    E = np.zeros((nl, n))
    E[np.arange(nl), si] = 1.0
    eA = sla.expm(-law.A * law.tau)
    BD = np.hstack([lin.B, lin.D])
    out = np.empty((lin.n_outputs + len(ui), BD.shape[1], omega.size), dtype=complex)
    for k, w in enumerate(omega):
        s = 1j * w
        T = np.eye(nl) + np.linalg.solve(s * np.eye(nl) - law.A, eA - np.exp(-s * law.tau) * np.eye(nl)) @ law.A1
        F = law.K @ T @ E
        X = np.linalg.solve(s * np.eye(n) - lin.A0 - lin.A1 * np.exp(-s * lin.tau) + lin.B[:, ui] @ F, BD)
        out[:, :, k] = np.vstack([lin.C @ X, -F @ X])
    return out


def run(args) -> int:
    import control

    import auv_symbolic as auv
    from ..analysis import delay_interval, frequency_response, loop_margins, response_statistics

    full, lin, law = bench_models()
    omega = np.logspace(-3, 2, int(args.frequencies))
    rep = max(1, int(args.repeat))
    ours_ol = frequency_response(full, omega)
    ref_ol = plain_open_loop(full, omega)
    ours_cl = frequency_response(full, omega, law=law)
    ref_cl = plain_closed_loop(full, law, omega)
    pade = full.to_statespace(pade_order=int(args.pade))
    pade_H = np.asarray(control.frequency_response(pade, omega).complex).reshape(ours_ol.H.shape)

    t_ol = timed(lambda: frequency_response(full, omega), rep)
    t_ol_plain = timed(lambda: plain_open_loop(full, omega), max(3, rep // 5))
    t_pade = timed(lambda: control.frequency_response(pade, omega), max(3, rep // 5))
    t_cl = timed(lambda: frequency_response(full, omega, law=law), rep)
    t_cl_plain = timed(lambda: plain_closed_loop(full, law, omega), max(3, rep // 5))

    def rel(H, ref):
        return float(np.max(np.linalg.norm(H - ref, axis=(0, 1)) / np.linalg.norm(ref, axis=(0, 1))))

    ms = 1e3
    F = omega.size
    print(f"auv-symbolic bench analysis: NPS AUV II, {full.n_states} states, {full.n_inputs} inputs, "
          f"{full.n_disturbances} disturbance channels, tau = {full.tau:g} s; heave-pitch law "
          f"({law.A.shape[0]} states); {F} frequencies, {rep} runs (median; min beside it)")
    print(f"{'case':70s} {'median ms':>10s} {'min ms':>8s} {'peer/ours':>9s}")

    def row(label, t, ours=None):
        ratio = f"{t[0] / ours[0]:.1f}x" if ours else ""
        print(f"{label:70s} {t[0] * ms:10.3f} {t[1] * ms:8.3f} {ratio:>9s}")
    row("open loop, exact (frequency_response)", t_ol)
    row(f"  peer: plain loop of numpy.linalg.solve (diff {rel(ours_ol.H, ref_ol):.1e})", t_ol_plain, t_ol)
    row(f"  peer: python-control, Pade {args.pade} ({pade.nstates} states, error {rel(pade_H, ours_ol.H):.1e})",
        t_pade, t_ol)
    row("closed loop with the memory term, exact (frequency_response)", t_cl)
    row(f"  peer: plain loop (diff {rel(ours_cl.H, ref_cl):.1e})", t_cl_plain, t_cl)
    print("(diff/error: max over frequencies of ||H - H_exact||_F / ||H_exact||_F)")

    sea = auv.Jonswap(hs=2.0, tp=8.0)
    for label, fn in (("loop_margins (heave-pitch law on 12 states)", lambda: loop_margins(full, law)),
                      ("delay_interval (12 states)", lambda: delay_interval(full, law)),
                      ("delay_interval (heave-pitch subsystem)", lambda: delay_interval(lin, law)),
                      ("response_statistics (Jonswap, 48 Gauss-Kronrod panels)",
                       lambda: response_statistics(lin, law, sea))):
        t0 = time.perf_counter()
        result = fn()
        print(f"{label:70s} {(time.perf_counter() - t0) * ms:10.1f}  once: {result!r}")
    return 0


def main() -> None:  # pragma: no cover - command line
    parser = argparse.ArgumentParser(prog="python -m auv_symbolic.bench.analysis")
    sub = parser.add_subparsers(dest="benchmark")
    register(sub)
    args = parser.parse_args(["analysis", *sys.argv[1:]])
    raise SystemExit(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    main()
