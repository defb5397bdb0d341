"""One fresh process of ``auv-symbolic bench pipeline``: the README's pipeline, stage by stage.

Run by :mod:`auv_symbolic.bench.pipeline` as a script in a new interpreter
(``runpy.run_path``), so nothing of numpy, CasADi or this package is loaded
before the first stage (the imports) starts its clock. ``ours`` runs the six
README lines; ``peer`` does the same job with the peers (python-control
``linearize`` for the Jacobians, a plain fixed point with ``scipy.linalg.expm``
for the delay-free matrix, scipy's CARE and Sylvester solvers for the law,
``solve_ivp`` with the method of steps for the nonlinear delayed loop, at each
requested tolerance); the stages without a peer (loading the vehicle, building
the symbolic model, the trim, the wave exosystem) run our code there too and
are marked so. Writes its figures as JSON and its arrays as ``.npz``.

Usage: ``python -c "import runpy, sys; runpy.run_path(sys.argv[1], run_name='__main__')"
PATH {ours,peer} OUT_PREFIX [RTOL ...]``.
"""

from __future__ import annotations

import time

_START = time.perf_counter()

import json  # noqa: E402 - stdlib only before the clock of the first stage
import sys  # noqa: E402

STATES = ["w", "q", "z_d", "theta"]
INPUTS = ["delta_s"]
DISTURBANCES = ["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"]
#: the README's weights and wave exosystem
Q_DIAG, R_VALUE = (25.0, 100.0, 4.0, 100.0), 8.0
WAVES = dict(hs=2.0, tp=8.0, n_components=6, seed=7, depth=10.0, speed=1.5)
T_END = 40.0


class _Clock:
    """Wall time of each stage, and the compile requests made during it."""

    def __init__(self):
        self.stages: dict[str, float] = {}
        self.compiles: list[dict] = []
        self.notes: dict[str, str] = {}
        self._seen = 0
        self._t = time.perf_counter()

    def mark(self, stage: str, note: str = "") -> None:
        now = time.perf_counter()
        self.stages[stage] = now - self._t
        if note:
            self.notes[stage] = note
        if "auv_symbolic.compiled" in sys.modules:
            events = sys.modules["auv_symbolic.compiled"].compile_events()
            for e in events[self._seen:]:
                self.compiles.append({"stage": stage, "name": e.name, "how": e.how, "seconds": e.seconds,
                                      "flags": list(e.flags), "detail": e.detail})
            self._seen = len(events)
        self._t = time.perf_counter()


def ours(prefix: str) -> None:
    clock = _Clock()
    import numpy as np
    import auv_symbolic as auv
    clock.mark("import")
    vehicle = auv.load_vehicle("nps_auv2")
    clock.mark("vehicle")
    model = auv.build_model(vehicle, delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    clock.mark("build_model")
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    clock.mark("trim")
    full = auv.linearise(model, op)
    clock.mark("linearise")
    lin = full.select(states=STATES, inputs=INPUTS, disturbances=DISTURBANCES)
    clock.mark("select")
    dfree = auv.delay_free(lin)
    clock.mark("delay_free")
    waves = auv.wave_exosystem(auv.Jonswap(hs=WAVES["hs"], tp=WAVES["tp"]), n_components=WAVES["n_components"],
                               seed=WAVES["seed"], depth=WAVES["depth"], speed=WAVES["speed"])
    clock.mark("waves")
    law = auv.design_law(dfree, Q=np.diag(Q_DIAG), R=[[R_VALUE]], exosystem=waves)
    clock.mark("design_law")
    traj = auv.simulate(auv.NonlinearPlant(model, op), law, waves, t_end=T_END)
    clock.mark("simulate")
    # not a README line: the tuned path of the same run (compiled step, frozen Newton), for comparison
    from auv_symbolic.simulate import Simulator

    tuned = Simulator(auv.NonlinearPlant(model, op), law, waves, t_end=T_END, jit=True, newton="frozen").run()
    clock.mark("simulate_tuned")
    k = int(round(0.1 / traj.h))
    np.savez(prefix + ".npz", A0=full.A0, A1=full.A1, B=full.B, D=full.D, A=dfree.A, P=law.P, P1=law.P1, K=law.K,
             K_w=law.K_w, x_dev=np.asarray(traj.x_dev)[:, ::k], x_dev_tuned=np.asarray(tuned.x_dev)[:, ::k],
             op_x=op.x, op_u=op.u)
    extra = {"simulate_counters": {key: (v if isinstance(v, (int, float, str, bool)) else str(v))
                                   for key, v in dict(traj.counters).items()},
             "delay_free_residual": float(dfree.residual), "care_residual": float(law.care_residual),
             "sylvester_residual": float(law.sylvester_residual)}
    _write(prefix, clock, extra)


def peer(prefix: str, rtols: list[float]) -> None:
    clock = _Clock()
    import numpy as np
    import scipy.linalg as sla
    import control
    import auv_symbolic as auv
    clock.mark("import")
    vehicle = auv.load_vehicle("nps_auv2")
    clock.mark("vehicle", "ours (no peer)")
    model = auv.build_model(vehicle, delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    clock.mark("build_model", "ours (no peer)")
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    clock.mark("trim", "ours (no peer)")
    nx, nu, nw, tau = model.n_states, model.n_inputs, model.n_disturbances, model.tau
    x_tau = op.x - tau * op.xdot

    def rhs(t, x, v, params):  # inputs v = [x_tau, u, w]
        return model.xdot(x, v[nx:nx + nu], v[nx + nu:], x_tau=v[:nx])

    sys_nl = control.nlsys(rhs, None, states=nx, inputs=nx + nu + nw, outputs=nx, name="nps_auv2")
    ss = control.linearize(sys_nl, op.x, np.concatenate([x_tau, op.u, op.w]))
    A0, Bv = np.asarray(ss.A), np.asarray(ss.B)
    A1, B, D = Bv[:, :nx], Bv[:, nx:nx + nu], Bv[:, nx + nu:]
    clock.mark("linearise", "control.linearize (forward differences)")
    names = list(model.state_names)
    si = [names.index(s) for s in STATES]
    ui = [list(model.input_names).index(s) for s in INPUTS]
    di = [list(model.disturbance_names).index(s) for s in DISTURBANCES]
    a0, a1, b, d = A0[np.ix_(si, si)], A1[np.ix_(si, si)], B[np.ix_(si, ui)], D[np.ix_(si, di)]
    clock.mark("select", "numpy indexing")
    A = a0 + a1
    for iteration in range(1, 1000):
        A_new = a0 + sla.expm(-tau * A) @ a1
        done = np.max(np.abs(A_new - A)) <= 1e-15 * max(1.0, np.max(np.abs(A_new)))
        A = A_new
        if done:
            break
    clock.mark("delay_free", f"fixed point A <- A0 + expm(-tau A) A1 with scipy expm ({iteration} iterations)")
    waves = auv.wave_exosystem(auv.Jonswap(hs=WAVES["hs"], tp=WAVES["tp"]), n_components=WAVES["n_components"],
                               seed=WAVES["seed"], depth=WAVES["depth"], speed=WAVES["speed"])
    clock.mark("waves", "ours (no peer)")
    Q, R = np.diag(Q_DIAG), np.array([[R_VALUE]])
    DH = waves.channel_matrix(DISTURBANCES, d)
    P = sla.solve_continuous_are(A, b, Q, R)
    K = np.linalg.solve(R, b.T @ P)
    P1 = sla.solve_sylvester((A - b @ K).T, waves.G, -P @ DH)
    K_w = np.linalg.solve(R, b.T @ P1)
    clock.mark("design_law", "scipy solve_continuous_are + solve_sylvester")
    # the loop the peer integrates is the one our law closes (wired by name as the simulator does);
    # building our law here is not timed
    from auv_symbolic.bench.simulate import Problem, method_of_steps

    lin = auv.linearise(model, op).select(states=STATES, inputs=INPUTS, disturbances=DISTURBANCES)
    law = auv.design_law(auv.delay_free(lin), Q=Q, R=R, exosystem=waves)
    prob = Problem(name="readme", title="README loop", plant=auv.NonlinearPlant(model, op), law=law, exo=waves,
                   w0=np.asarray(waves.w0), t_end=T_END, tau=tau, sample_dt=0.1, n=nx)
    runs = {}
    for rtol in rtols:
        t = time.perf_counter()
        z = method_of_steps(prob, rtol=rtol, atol=rtol * 1e-3, method="DOP853")
        seconds = time.perf_counter() - t
        runs[repr(rtol)] = {"seconds": seconds, "nfev": int(z._nfev), "x_dev": z(prob.sample_times)}
    clock.stages["simulate"] = 0.0  # the chosen tolerance's time is put in by the parent
    clock.notes["simulate"] = "solve_ivp DOP853, method of steps"
    np.savez(prefix + ".npz", A0=A0, A1=A1, B=B, D=D, A=A, P=P, P1=P1, K=K, K_w=K_w,
             **{f"x_dev_{key}": run["x_dev"] for key, run in runs.items()})
    extra = {"simulate_runs": {key: {"seconds": run["seconds"], "nfev": run["nfev"]} for key, run in runs.items()},
             "delay_free_iterations": iteration}
    _write(prefix, clock, extra)


def _write(prefix: str, clock: _Clock, extra: dict) -> None:
    record = {"stages": clock.stages, "notes": clock.notes, "compiles": clock.compiles,
              "since_start_s": time.perf_counter() - _START, **extra}
    with open(prefix + ".json", "w", encoding="utf-8") as fh:
        json.dump(record, fh, indent=1)


def main(argv: list[str]) -> None:
    mode, prefix = argv[0], argv[1]
    if mode == "ours":
        ours(prefix)
    else:
        peer(prefix, [float(v) for v in argv[2:]])


if __name__ == "__main__":
    main(sys.argv[2:])  # argv: -c, this file's path, mode, prefix, rtols
