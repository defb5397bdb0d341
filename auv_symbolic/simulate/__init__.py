"""Collocation simulation of delayed closed loops.

``simulate(plant, law, exosystem, w0=, t_end=, history=)`` integrates

    x'(t) = f(x(t), x(t - tau), u(t), d(t)),   u = -K x_tilde - K_w w,   w' = G w,  d = H w

with the s-stage Radau IIA collocation method (order 2s - 1, L-stable) on a
fixed grid ``h = tau / N``: the delayed stage values are stage values N steps
back, so the delay adds no interpolation error. The stage equations are solved
by Newton with the exact CasADi Jacobian; the step is one ``casadi.Function``,
iterated with ``mapaccum`` so a run is one call into compiled code (CasADi's
virtual machine, or C with ``jit=True``). For a linear plant without
saturation the step is linear and is applied as a precomputed matrix.

The law's memory ``int_{t-tau}^t expm(A (t - tau - h)) A1 x(h) dh`` is a
quadrature over the stored stage values (Radau weights on whole steps, the
collocation polynomials on the two partial steps), NOT an extra ODE: the
ODE form ``I' = A I + expm(-A tau) A1 x - A1 x(t - tau)`` (equivalently the
paper's ``x_tilde' = A x_tilde + B u + D w``) is unstable whenever ``A`` has
an eigenvalue with positive real part, even when the closed loop is stable;
see :mod:`.history`.

Layout (after scipy's ``_ivp``): :mod:`.radau` (the method), :mod:`.history`
(past values and the law's memory quadrature), :mod:`.closed_loop` (plants,
law wiring, the step), :mod:`.trajectory` (the result).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from .._arrays import as_vector, positive_number, whole_number
from ..errors import ShapeError, SimulationError
from .closed_loop import (LinearPlant, NonlinearPlant, SimulationSetupError, StepProgram, build_step,
                          wire_exosystem, wire_law)
from .history import History, history_blocks
from .radau import RadauTableau, radau_iia
from .trajectory import Trajectory

__all__ = ["simulate", "Simulator", "LinearPlant", "NonlinearPlant", "Trajectory", "SimulationSetupError",
           "radau_iia", "RadauTableau"]

#: default largest step (s) when the user does not fix h
DEFAULT_MAX_STEP = 0.01


def _jit_function(name, inputs, outputs):
    """A CasADi Function compiled to C in a private temporary directory.

    The directory is removed as soon as the shared object is loaded (a loaded
    library needs no file; forked workers never run atexit handlers).
    """
    import shutil
    import tempfile

    import casadi as ca

    tmp = tempfile.mkdtemp(prefix="auv_symbolic_jit_")
    try:
        return ca.Function(name, inputs, outputs,
                           {"jit": True, "compiler": "shell", "jit_cleanup": False, "jit_name": "auv_sim_run",
                            "jit_options": {"flags": ["-O2"], "verbose": False, "directory": tmp, "cleanup": False}})
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _delay_steps(tau: float, h: float, what: str) -> int:
    if tau == 0.0:
        return 0
    ratio = tau / h
    N = int(round(ratio))
    if N < 1 or abs(ratio - N) > 1e-9 * max(1.0, ratio):
        lo = max(1, math.floor(ratio))
        hint = f"h = {tau / lo:.6g} (N = {lo}) or h = {tau / (lo + 1):.6g} (N = {lo + 1})"
        raise SimulationSetupError(
            f"{what} tau = {tau:g} s is not a multiple of the step h = {h:g} s (tau/h = {ratio:.6g}); "
            f"the delayed stage values must fall on the grid: choose h = tau/N, e.g. {hint}")
    return N


def _choose_step(h, taus, max_step):
    taus = [t for t in taus if t > 0.0]
    if h is not None:
        h = float(h)
        if not math.isfinite(h) or h <= 0.0:
            raise SimulationSetupError(f"step h must be finite and > 0 s, got {h!r}")
        return h
    if not taus:
        return max_step
    base = taus[0]
    N = max(1, math.ceil(base / max_step - 1e-9))
    for k in range(N, N + 1000):
        hh = base / k
        if all(abs(t / hh - round(t / hh)) <= 1e-9 * max(1.0, t / hh) for t in taus):
            return hh
    raise SimulationSetupError(f"no common step divides the delays {taus}: give h explicitly")


class Simulator:
    """A closed loop built once, run many times (for different ``w0``, histories).

    Parameters are those of :func:`simulate` that fix the compiled step; see there.

    Examples
    --------
    >>> sim = Simulator(LinearPlant(lin), law, exo, t_end=10.0)   # doctest: +SKIP
    >>> traj = sim.run(w0=[1.0, 0.0])                                # doctest: +SKIP
    """

    def __init__(self, plant, law=None, exosystem=None, *, t_end: float, h: float | None = None,
                 stages: int = 3, newton_iterations: int | None = None, jit: bool = False,
                 max_step_reductions: int = 2, newton_tol: float = 1e-10, max_step: float = DEFAULT_MAX_STEP,
                 linear_fast_path: bool = True, newton: str = "exact"):
        try:
            t_end = float(t_end)
        except (TypeError, ValueError):
            raise SimulationSetupError(f"t_end must be a number of seconds, got {t_end!r}") from None
        if not math.isfinite(t_end) or t_end <= 0.0:
            raise SimulationSetupError(f"t_end must be finite and > 0 s, got {t_end!r}")
        if not isinstance(plant, (LinearPlant, NonlinearPlant)):
            if hasattr(plant, "A0") and hasattr(plant, "B"):
                plant = LinearPlant(plant)
            else:
                raise SimulationSetupError(f"plant must be a LinearPlant or NonlinearPlant, got {type(plant).__name__}")
        self.plant = plant
        self.law = law
        self.tab = radau_iia(stages)
        self.lw = wire_law(plant, law)
        self.ew = wire_exosystem(plant, law, exosystem)
        self.t_end = t_end
        self.jit = bool(jit)
        self.max_step_reductions = whole_number(max_step_reductions, "max_step_reductions", 0, SimulationSetupError)
        self.newton_tol = positive_number(newton_tol, "newton_tol", SimulationSetupError)
        max_step = positive_number(max_step, "max_step (s)", SimulationSetupError)
        self.linear_fast_path = bool(linear_fast_path)
        if newton not in ("exact", "simplified", "frozen"):
            raise SimulationSetupError(f"newton must be 'exact', 'simplified' or 'frozen', got {newton!r}")
        self.newton = newton
        law_tau = self.lw.tau if self.lw is not None else 0.0
        self.h0 = _choose_step(h, [plant.tau, law_tau], max_step)
        if newton_iterations is None:
            newton_iterations = 1 if plant.is_linear else {"exact": 3, "simplified": 3, "frozen": 4}[newton]
        self.newton_iterations = whole_number(newton_iterations, "newton_iterations", 1, SimulationSetupError)
        self._programs: dict[float, Any] = {}
        self.build_time = 0.0
        self.compile_time = 0.0
        self._prepare(self.h0)

    # -- building ------------------------------------------------------------
    def _prepare(self, h: float):
        if h in self._programs:
            return self._programs[h]
        import casadi as ca

        N_p = _delay_steps(self.plant.tau, h, "plant delay")
        N_l = _delay_steps(self.lw.tau, h, "law delay") if self.lw is not None else 0
        t0 = time.perf_counter()
        linear_mode = self.plant.is_linear and self.linear_fast_path
        if linear_mode:
            # the step is linear in the accumulator: its matrix is the step applied to the identity
            # (two exact Newton iterations: the second polishes the round-off of the first solve)
            prog = build_step(self.plant, self.lw, self.ew, self.tab, h, N_p, N_l, 2)
        else:
            prog = build_step(self.plant, self.lw, self.ew, self.tab, h, N_p, N_l, self.newton_iterations,
                              newton=self.newton)
        K = max(1, math.ceil(self.t_end / h - 1e-9))
        entry: dict[str, Any] = {"prog": prog, "K": K}
        if linear_mode:
            D = prog.acc_size
            acc_next, small = prog.step.map(D + 1)(np.hstack([np.eye(D), np.zeros((D, 1))]), np.zeros((1, D + 1)))
            acc_next, small = np.array(acc_next), np.array(small)
            P = acc_next[:, :D] - acc_next[:, D:]
            S = small[:, :D] - small[:, D:]
            entry["PhiT"] = np.ascontiguousarray(np.array(P).T)
            entry["Psi"] = np.array(S)
            entry["mode"] = "linear"
        else:
            L = K if K <= 256 else 128
            M = math.ceil(K / L)
            inner = prog.step.mapaccum("steps", L)
            a = ca.MX.sym("a", prog.acc_size)
            tr = ca.MX.sym("tr", 1, L)
            acc_all, small_all = inner(a, tr)
            chunk = ca.Function("chunk", [a, tr], [acc_all[:, L - 1], small_all])
            outer = chunk.mapaccum("run", M) if M > 1 else chunk
            a2 = ca.MX.sym("a", prog.acc_size)
            tr2 = ca.MX.sym("tr", 1, L * M)
            res = outer(a2, tr2)
            t1 = time.perf_counter()
            try:
                run = _jit_function("run", [a2, tr2], [res[0], res[1]]) if self.jit else \
                    ca.Function("run", [a2, tr2], [res[0], res[1]])
            except RuntimeError as exc:
                if not self.jit:
                    raise
                raise SimulationSetupError(f"CasADi JIT compilation failed ({str(exc).strip().splitlines()[-1]}); "
                                           "it needs a C compiler on the PATH (cc/gcc), or run with jit=False") from None
            self.compile_time += time.perf_counter() - t1
            entry.update(run=run, K_pad=L * M, mode="jit" if self.jit else "casadi")
        self.build_time += time.perf_counter() - t0
        self._programs[h] = entry
        return entry

    # -- running -------------------------------------------------------------
    def run(self, w0=None, history=None, x0=None) -> Trajectory:
        """Run from the given exosystem state and history; see :func:`simulate`."""
        plant = self.plant
        m = self.ew.G.shape[0]
        if w0 is None:
            w0 = self.ew.w0 if self.ew.w0 is not None else np.zeros(m)
        w0 = as_vector(w0, "w0 (exosystem initial state)", m)
        n = plant.n_states
        if x0 is not None:
            x0 = as_vector(x0, "x0", n)
        default = x0 if x0 is not None else (plant.reference(0.0) if plant.kind == "nonlinear" else np.zeros(n))
        if history is None and x0 is None and plant.kind == "nonlinear":
            # zero deviation on [-tau, 0] means the trim trajectory itself (positions grow, a turn turns)
            history = lambda t: plant.reference(np.asarray(t, dtype=float))  # noqa: E731
        hist = History(history, n, np.asarray(default, dtype=float),
                       reference=plant.reference if plant.kind == "nonlinear" else None)
        h = self.h0
        reductions = 0
        while True:
            traj, fail = self._run_once(h, w0, hist, x0)
            if fail is None:
                traj.counters["step_reductions"] = reductions
                return traj
            if reductions >= self.max_step_reductions:
                raise SimulationError(fail[1], t=fail[2], x=fail[3], trajectory=traj)
            reductions += 1
            h = h / 2.0
            self._prepare(h)

    def _run_once(self, h, w0, hist: History, x0):
        entry = self._prepare(h)
        prog: StepProgram = entry["prog"]
        tab = prog.tab
        s, q, n, n_z, m = tab.stages, tab.stages + 1, prog.n_x, prog.n_z, prog.m
        K = entry["K"]
        plant = self.plant
        # history blocks, in deviation coordinates
        Nw = prog.n_window
        blocks_x = history_blocks(hist, tab, h, Nw)  # (Nw, q, n) as given (absolute for nonlinear)
        if plant.kind == "nonlinear":
            times = (h * np.arange(-Nw, 0)[:, None] + h * tab.nodes[None, :]).reshape(-1)
            blocks_x = blocks_x - plant.reference(times).T.reshape(Nw, q, n)
        hb = np.zeros((Nw, q, n_z))
        hb[:, :, :n] = blocks_x
        if x0 is not None:
            z0x = np.asarray(x0) - plant.reference(0.0)
        else:
            z0x = hist(np.array([0.0]))[:, 0] - plant.reference(0.0)
        z0 = np.zeros(n_z)
        z0[:n] = z0x
        acc0 = np.concatenate([z0, w0, hb.reshape(-1)])
        t_row = h * np.arange(K)
        t_start = time.perf_counter()
        if entry["mode"] == "linear":
            D = acc0.size
            accs = np.empty((K + 1, D))
            accs[0] = acc0
            PhiT = entry["PhiT"]
            with np.errstate(over="ignore", invalid="ignore"):
                for k in range(K):
                    np.dot(accs[k], PhiT, out=accs[k + 1])
                small = entry["Psi"] @ accs[:-1].T
        else:
            K_pad = entry["K_pad"]
            t_pad = h * np.arange(K_pad)
            try:
                _, small = entry["run"](acc0, t_pad.reshape(1, -1))
                small = np.array(small)[:, :K]
            except RuntimeError:
                # CasADi stops the whole compiled run at the first step it cannot evaluate (a
                # linear solve on non-finite values); replay step by step to keep the run up to there
                small = _replay_steps(prog.step, acc0, t_row)
        run_time = time.perf_counter() - t_start
        lay = prog.small_layout
        Z = small[lay["Z"][0]:lay["Z"][1]].T.reshape(K, s, n_z)  # stage values per step
        w_next = small[lay["w"][0]:lay["w"][1]]
        U = small[lay["U"][0]:lay["U"][1]].T.reshape(K, s, prog.p_law) if prog.p_law else np.zeros((K, s, 0))
        xt = small[lay["xt"][0]:lay["xt"][1]]
        res = small[lay["res"][0]] if entry["mode"] != "linear" else np.zeros(K)
        # failure: first step with a non-finite value or an unconverged Newton solve
        scale = 1.0 + np.max(np.abs(np.nan_to_num(Z, nan=0.0, posinf=0.0, neginf=0.0)), axis=(1, 2))
        bad_nf = ~np.all(np.isfinite(Z.reshape(K, -1)), axis=1)
        bad_newton = ~(res <= self.newton_tol * scale)
        bad = np.flatnonzero(bad_nf | bad_newton)
        K_ok = int(bad[0]) if bad.size else K
        traj = self._assemble(prog, h, K_ok, z0, Z, w0, w_next, U, xt, hb, res, run_time, entry)
        if bad.size:
            k = int(bad[0])
            why = "a non-finite state" if bad_nf[k] else f"Newton residual {res[k]:.3g} after {prog.iterations} iterations"
            x_last = traj.x[:, -1]
            msg = (f"simulation failed at t = {k * h:g} s (step {k} of {K}, h = {h:g} s): {why}; "
                   f"state there {np.array2string(x_last, precision=4)}")
            return traj, ("nonfinite" if bad_nf[k] else "newton", msg, k * h, x_last)
        return traj, None

    def _assemble(self, prog, h, K, z0, Z, w0, w_next, U, xt, hb, res, run_time, entry) -> Trajectory:
        plant, lw, ew = self.plant, self.lw, self.ew
        tab = prog.tab
        s, n, n_z = tab.stages, prog.n_x, prog.n_z
        t = h * np.arange(K + 1)
        zg = np.vstack([z0[None, :], Z[:K, s - 1, :]]).T  # (n_z, K+1)
        x_dev = zg[:n]
        ref = plant.reference(t) if plant.kind == "nonlinear" else np.zeros_like(x_dev)
        x = x_dev + ref
        p = plant.n_inputs
        u_dev = np.zeros((p, K + 1))
        x_tilde = None
        w = np.column_stack([w0, w_next[:, :K]]) if prog.m else np.zeros((0, K + 1))
        if lw is not None:
            # t = 0: stage s of a virtual step -1 (its window is history)
            if prog.quadrature is not None:
                win = np.concatenate([np.zeros((1,) + hb.shape[1:]), hb[:-1]], axis=0)[:, :, list(lw.state_idx)]
                cur = hb[-1][:, list(lw.state_idx)]
                I0 = prog.quadrature.evaluate(win, cur)[:, s - 1]
            else:
                I0 = np.zeros(lw.K.shape[1])
            xt0 = z0[list(lw.state_idx)] + I0
            u0 = -lw.K @ xt0 - (lw.K_w @ w0 if prog.m else 0.0)
            if plant.saturation is not None:
                lo = plant.saturation[0][lw.input_idx] - plant.u_ref[lw.input_idx]
                hi = plant.saturation[1][lw.input_idx] - plant.u_ref[lw.input_idx]
                u0 = np.clip(u0, lo, hi)
            if n_z > n:  # actuator states start at trim
                act = np.flatnonzero(~np.isnan(plant.time_constants[lw.input_idx]))
                u0 = np.array(u0, dtype=float)
                u0[act] = z0[n:]
            u_dev[lw.input_idx, 0] = u0
            u_dev[lw.input_idx, 1:] = U[:K, s - 1, :].T
            x_tilde = np.column_stack([xt0, xt[:, :K]])
        u = u_dev + plant.u_ref[:, None]
        d = np.zeros((plant.n_disturbances, K + 1))
        if prog.m:
            np.add.at(d, ew.channel_idx, ew.H @ w)
        y = plant.outputs(x, u) if plant.kind == "nonlinear" else plant.outputs(x_dev, u_dev)
        starts = np.vstack([z0[None, :], Z[:K - 1, s - 1, :]]) if K else np.zeros((0, n_z))
        steps = np.concatenate([starts[:, None, :], Z[:K]], axis=1)
        blocks = np.concatenate([hb[:, :, :n], steps[:, :, :n]], axis=0)
        nit = prog.iterations
        counters = {
            "nsteps": K, "h": h, "stages": s, "n_delay": prog.n_plant_delay, "n_law_delay": prog.n_law_delay,
            "newton_iterations": nit, "newton": self.newton,
            # linear mode: the step is one precomputed matrix (one Jacobian at build, no rhs calls)
            "nfev": K * s * (nit + 1) if entry["mode"] != "linear" else 0,
            "njev": ({"exact": K * nit, "simplified": K, "frozen": 1}[self.newton]) if entry["mode"] != "linear" else 1,
            "newton_residual_max": float(np.max(res[:K])) if K else 0.0,
            "build_time": self.build_time, "compile_time": self.compile_time, "run_time": run_time,
            "mode": entry["mode"],
        }
        ok = K == entry["K"]
        reference = (lambda tt: plant.reference(tt)) if plant.kind == "nonlinear" else None
        return Trajectory(
            t=t, x=x, x_dev=x_dev, u=u, u_dev=u_dev, w=w, d=d, y=y, x_tilde=x_tilde,
            state_names=plant.state_names, input_names=plant.input_names,
            disturbance_names=plant.disturbance_names, output_names=plant.output_names,
            law_state_names=lw.state_names if lw is not None else (),
            counters=counters, success=ok, message="ok" if ok else "failed (see SimulationError)",
            h=h, tau=plant.tau, nodes=tab.nodes, block_start=-h * prog.n_window, blocks=blocks,
            reference=reference,
        )


def _replay_steps(step, acc0: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The per-step outputs of ``step`` from ``acc0``, NaN from the first step that fails."""
    small = np.full((step.size1_out(1), times.size), np.nan)
    acc = acc0
    for k, t in enumerate(times):
        try:
            acc, column = step(acc, t)
        except RuntimeError:
            break
        small[:, k] = np.asarray(column).reshape(-1)
        if not np.all(np.isfinite(small[:, k])):
            break
    return small


def simulate(plant, law=None, exosystem=None, w0=None, t_end: float = 10.0, history=None, x0=None,
             h: float | None = None, stages: int = 3, **options) -> Trajectory:
    """Simulate a delayed plant under the suppression law (or open loop).

    Parameters
    ----------
    plant : LinearPlant, NonlinearPlant or LinearDelayModel
        A bare ``LinearDelayModel`` is wrapped in ``LinearPlant``.
    law : SuppressionLaw or None
        Anything with ``K`` (p, n), ``K_w`` (p, m), ``A``, ``A1`` (n, n), ``tau`` (s)
        and ``state_names`` / ``input_names`` (matched by name in the plant's).
        None: open loop (inputs at trim).
    exosystem : Exosystem or None
        ``w' = G w``, ``d = H w`` into the plant channels ``disturbance_names``;
        None takes ``law.exosystem`` (no disturbance if neither).
    w0 : (m,) array_like, optional
        Exosystem state at t = 0 (default ``exosystem.w0`` if it has one, else zeros).
    t_end : float
        Final time (s), > 0. The grid is ``k h``, k = 0..ceil(t_end / h).
    history : (n,) array_like, callable or Trajectory, optional
        State on ``[-tau, 0]`` (absolute for a nonlinear plant): constant,
        ``phi(t)`` mapping an (M,) array of times to (n, M), or a past run.
        Default: ``x0`` if given, else the reference (zero deviation).
    x0 : (n,) array_like, optional
        State at t = 0 if different from ``history(0)`` (a jump is allowed).
    h : float, optional
        Step (s). Must divide the delay(s): ``tau = N h``. Default: the largest
        ``tau / N <= 0.01 s``.
    stages : int
        Radau IIA stages s (order 2s - 1); 3 by default.
    **options
        ``newton_iterations`` (fixed count per step; 1 for linear plants,
        3 otherwise, 4 for ``newton="frozen"``), ``newton_tol`` (1e-10, on
        max |stage residual| relative to 1 + max |Z|), ``newton`` (``"exact"``:
        the exact CasADi Jacobian at every iterate; ``"simplified"``: at the
        predictor, reused; ``"frozen"``: at the reference trajectory, inverted
        once at build time, so the compiled step has no linear solve -- the
        fastest for loops that stay near their operating point; a step whose
        residual does not converge is caught by the check below),
        ``jit`` (compile the run to C), ``max_step_reductions`` (2: on a failed
        Newton solve or a non-finite state the run is repeated with h/2),
        ``max_step``, ``linear_fast_path``.

    Returns
    -------
    Trajectory

    Raises
    ------
    SimulationError
        A run that diverged (non-finite state, Newton failing after the step
        reductions); ``.t``, ``.x`` and ``.trajectory`` (up to the failure) are set.
    SimulationSetupError
        ``t_end <= 0``, ``tau`` not a multiple of a given ``h``, bad stages.
    ShapeError
        A history or ``w0`` of the wrong shape, or with NaN.
    NameSelectionError
        A law state, input or disturbance name that the plant does not have.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> traj = simulate(LinearPlant(lin), None, t_end=1.0, history=[1.0])
    >>> bool(abs(traj.x[0, -1]) < 1.0)
    True
    """
    sim = Simulator(plant, law, exosystem, t_end=t_end, h=h, stages=stages, **options)
    return sim.run(w0=w0, history=history, x0=x0)

