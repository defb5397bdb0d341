"""One run at one step size: its step (from the cache), its start, its checks, its Trajectory.

:class:`Level` is the closed loop prepared at one ``h``: the structure and the
values (:func:`~.closed_loop.loop_setup`), and the steps it runs with, taken
from the step cache (:mod:`.cache`): the linear step matrix, or the CasADi
step for each Newton variant tried. :meth:`Level.attempt` runs it from a
start; :func:`assemble` turns the outputs into a :class:`~.trajectory.Trajectory`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .cache import cached, content_key, plant_key
from .casadi_step import StepProgram, build_step
from .closed_loop import ExoWiring, LawWiring, LoopStructure, LoopValues, StepOutputs, loop_setup
from .history import History, history_blocks
from .linear_step import LinearRun
from .radau import RadauTableau, lagrange_matrix
from .runs import CompiledRun
from .base import SimulationSetupError
from .trajectory import Trajectory

__all__ = ["RunStart", "Attempt", "Level", "assemble", "DEFAULT_ITERATIONS"]

#: Newton iterations per step, by variant
DEFAULT_ITERATIONS = {"exact": 3, "simplified": 3, "frozen": 4}


@dataclass(frozen=True, eq=False)
class RunStart:
    """Where a run starts, in deviation coordinates.

    Attributes
    ----------
    z0 : (n_z,) ndarray
        Integrated state at t = 0 (actuator positions after the plant states).
    w0 : (m,) ndarray
        Exosystem state at t = 0.
    blocks : (n_window, s + 1, n_z) ndarray
        The history at the nodes of the steps before t = 0.
    commands : (K, s, p_c) ndarray or None
        The commands at the stage times of the run's K steps (:mod:`.commands`).
    command0 : (p_c,) ndarray or None
        The commands at t = 0.
    """

    z0: np.ndarray
    w0: np.ndarray
    blocks: np.ndarray
    commands: np.ndarray | None = None
    command0: np.ndarray | None = None

    def accumulator(self) -> np.ndarray:
        """The first accumulator of the step: ``[z0, w0, vec(blocks)]``."""
        return np.concatenate([self.z0, self.w0, self.blocks.reshape(-1)])


def run_start(plant, st: LoopStructure, tab: RadauTableau, hist: History, w0: np.ndarray, x0, commands=None,
              n_steps: int = 0) -> RunStart:
    """The start of a run at step ``st.h``: history blocks and ``z0`` as deviations; the
    :class:`~.commands.CommandWiring` ``commands`` sampled at the stage times of ``n_steps`` steps."""
    h, q, n, Nw = st.h, tab.stages + 1, st.n_x, st.n_window
    times = (h * np.arange(-Nw, 0)[:, None] + h * tab.nodes[None, :]).reshape(-1)
    hb = np.zeros((Nw, q, st.n_z))
    hb[:, :, :n] = history_blocks(hist, tab, h, Nw) - plant.reference(times).T.reshape(Nw, q, n)
    z0 = np.zeros(st.n_z)
    z0[:n] = (x0 if x0 is not None else hist(np.array([0.0]))[:, 0]) - plant.reference(0.0)
    c_stage = c0 = None
    if commands is not None and st.p_c:
        # the stage times as the step computes them: t_k + c_i h, t_k = k h
        t_stage = (h * np.arange(n_steps, dtype=float))[:, None] + np.asarray(tab.c, dtype=float)[None, :] * h
        c_stage = commands.values(t_stage.reshape(-1)).T.reshape(n_steps, tab.stages, st.p_c)
        c0 = commands.values(np.array([0.0]))[:, 0]
    return RunStart(z0=z0, w0=np.asarray(w0, dtype=float), blocks=hb, commands=c_stage, command0=c0)


@dataclass(frozen=True, eq=False)
class Attempt:
    """One run at one step size: its outputs, how many steps passed the checks, and why the next failed.

    ``failure`` is None (every step passed), ``"domain"`` (a finite step left the plant's
    domain) or a numerical reason (a non-finite state, an unconverged Newton solve);
    ``exit`` is the domain's message when the solution left (or, for a numerical failure, was
    heading out of) the plant's domain at the failed step: no other step size or Newton
    variant is tried then.
    """

    level: "Level"
    run: object  # LinearRun or CompiledRun
    values: LoopValues
    ew: ExoWiring
    start: RunStart
    outputs: StepOutputs
    n_steps: int
    n_ok: int
    newton: str
    iterations: int
    run_time: float
    failure: str | None = None
    tried: tuple = ()
    exit: str | None = None

    @property
    def mode(self) -> str:
        return self.run.mode

    @property
    def final(self) -> bool:
        """True when the run cannot do better at another step: it passed, or it left the domain."""
        return self.failure is None or self.exit is not None


def first_failure(out: StepOutputs, newton_tol: float, linear: bool = False) -> tuple[int, str | None]:
    """``(k, why)``: the first step that is non-finite, unconverged or outside the domain
    (``linear``: the step matrix's outputs, which have no residual and no domain)."""
    K = out.residual.size
    Z = out.Z.reshape(K, -1)
    if linear:
        finite = np.isfinite(Z).all(axis=1)
        if finite.all():
            return K, None
        return int(np.argmin(finite)), "a non-finite state"
    finite = np.all(np.isfinite(Z), axis=1)
    scale = 1.0 + np.max(np.abs(np.where(finite[:, None], Z, 0.0)), axis=1, initial=0.0)
    converged = out.residual <= newton_tol * scale
    outside = finite & converged & ~(out.inside > 0.5)
    bad = np.flatnonzero(~finite | ~converged | outside)
    if not bad.size:
        return K, None
    k = int(bad[0])
    if outside[k]:
        return k, "domain"
    if not finite[k]:
        return k, "a non-finite state"
    return k, f"Newton residual {out.residual[k]:.3g}"


@dataclass(eq=False)
class Level:
    """The closed loop prepared at one step ``h`` (see the module docstring).

    ``builds`` counts the steps this level built (cache misses), ``compile_time`` the C
    compiles among them, ``build_time`` everything it spent preparing.
    """

    plant: object
    lw: LawWiring | None
    ew: ExoWiring
    tab: RadauTableau
    structure: LoopStructure
    values: LoopValues
    use_matrix: bool
    jit: bool | str  # True, False or "frozen" (compile that variant only)
    command_idx: tuple = ()
    builds: int = 0
    build_time: float = 0.0
    compile_time: float = 0.0
    _runs: dict = field(default_factory=dict)
    _params: dict = field(default_factory=dict)
    _values: dict = field(default_factory=dict)

    @classmethod
    def prepare(cls, plant, lw, ew, tab, h: float, n_plant_delay: int, n_law_delay: int, *, use_matrix: bool,
                jit: bool | str, command_idx: tuple = ()) -> "Level":
        t0 = time.perf_counter()
        st, vals = loop_setup(plant, lw, ew, tab, h, n_plant_delay, n_law_delay, command_idx)
        level = cls(plant, lw, ew, tab, st, vals, use_matrix, jit, command_idx)
        level.build_time += time.perf_counter() - t0
        return level

    # -- the steps, from the cache --------------------------------------------
    def compiled_run(self, newton: str, iterations: int) -> CompiledRun:
        if (newton, iterations) not in self._runs:
            pk, keep = plant_key(self.plant)
            # jit "frozen" (the default with a compiler): only the frozen step is compiled (a few seconds);
            # the exact and simplified fallbacks, whose Jacobians take tens of seconds to compile, run on
            # CasADi's virtual machine unless compiling was asked for (jit=True)
            jit = self.jit is True or (self.jit == "frozen" and newton == "frozen")
            key = ("casadi", pk, self.structure, newton, iterations, jit)

            def build():
                program = build_step(self.plant, self.structure, self.tab, newton=newton, iterations=iterations)
                return CompiledRun.build(program, jit)

            t0 = time.perf_counter()
            run, built = cached(key, build, keep)
            self.build_time += time.perf_counter() - t0
            if built:
                self.builds += 1
                self.compile_time += run.compile_time
            self._runs[(newton, iterations)] = run
        return self._runs[(newton, iterations)]

    def values_for(self, ew: ExoWiring) -> LoopValues:
        """The loop's values with the exosystem ``ew`` (an ensemble's run may bring its own sea)."""
        if ew is self.ew:
            return self.values
        key = id(ew)
        if key not in self._values:
            st, vals = loop_setup(self.plant, self.lw, ew, self.tab, self.structure.h, self.structure.n_plant_delay,
                                  self.structure.n_law_delay, self.command_idx)
            if st != self.structure:
                raise SimulationSetupError(
                    f"an exosystem of {ew.n_states} states driving {ew.channel_names} does not fit the loop set "
                    f"up for {self.ew.n_states} states driving {self.ew.channel_names}: every run of an ensemble "
                    "needs an exosystem of the same size on the same channels")
            self._values[key] = (ew, vals)  # ew kept alive with its id
        return self._values[key][1]

    def matrix_run_for(self, ew: ExoWiring) -> LinearRun:
        """The step matrix with the exosystem ``ew`` (cached by content, like :meth:`matrix_run`)."""
        if ew is self.ew:
            return self.matrix_run()
        vals = self.values_for(ew)
        return self._matrix_run(ew, vals)

    def matrix_run(self) -> LinearRun:
        if "matrix" not in self._runs:
            self._runs["matrix"] = self._matrix_run(self.ew, self.values)
        return self._runs["matrix"]

    def _matrix_run(self, ew: ExoWiring, vals: LoopValues) -> LinearRun:
        pk, keep = plant_key(self.plant)
        lw = self.lw
        law = () if lw is None else content_key(lw.K, lw.K_w, lw.A, lw.A1) + (lw.tau,)
        key = ("linear", pk, self.structure, law, content_key(ew.G, ew.H, vals.Tinv), self.tab.stages)
        t0 = time.perf_counter()
        run, built = cached(key, lambda: LinearRun.build(self.plant, self.structure, vals, self.tab), keep)
        self.build_time += time.perf_counter() - t0
        self.builds += int(built)
        return run

    def parameters(self, program: StepProgram, vals: LoopValues | None = None) -> np.ndarray:
        """The step's parameter vector; for frozen Newton with the inverse Jacobian at the reference
        (which the exosystem does not enter: one matrix for every run of an ensemble)."""
        vals = self.values if vals is None else vals
        key = (program.newton, id(vals))
        if key not in self._params:
            if program.newton == "frozen":
                p = program.params.pack(vals, self._frozen_matrix(program))
            else:
                p = program.params.pack(vals)
            self._params[key] = (vals, p)
        return self._params[key][1]

    def _frozen_matrix(self, program: StepProgram) -> np.ndarray:
        nV = self.structure.stages * self.structure.n_z
        base = program.params.pack(self.values, np.zeros((nV, nV)))
        pk, keep = plant_key(self.plant)
        key = ("frozen_matrix", pk, self.structure, base.tobytes())
        J0inv, _ = cached(key, lambda: program.frozen_matrix(base), keep)
        return J0inv

    # -- running ---------------------------------------------------------------
    def attempt(self, start: RunStart, n_steps: int, newton_chain: tuple, iterations: dict,
                newton_tol: float) -> Attempt:
        """One run (see :meth:`attempt_many`)."""
        return self.attempt_many([(start, self.ew)], n_steps, newton_chain, iterations, newton_tol)[0]

    def attempt_many(self, requests, n_steps: int, newton_chain: tuple, iterations: dict,
                     newton_tol: float) -> list[Attempt]:
        """Run ``n_steps`` for each ``(start, exosystem wiring)`` of ``requests``, all at once.

        A linear loop is its step matrix (one product per chunk for all runs that share the
        exosystem's matrices); otherwise each Newton variant of ``newton_chain`` in turn, for the
        runs it has not solved yet (a domain exit ends a run's chain), as one mapped evaluation.
        """
        out: list[Attempt | None] = [None] * len(requests)
        if self.use_matrix:
            groups: dict[int, list[int]] = {}
            for r, (_, ew) in enumerate(requests):
                groups.setdefault(id(self.values_for(ew)), []).append(r)
            for members in groups.values():
                ew = requests[members[0]][1]
                run = self.matrix_run_for(ew)
                t0 = time.perf_counter()
                outs = matrix_outputs(run, [requests[r][0] for r in members], n_steps)
                dt = (time.perf_counter() - t0) / len(members)
                for r, o in zip(members, outs):
                    k, why = first_failure(o, newton_tol, linear=True)
                    out[r] = with_exit(Attempt(self, run, self.values_for(ew), ew, requests[r][0], o, n_steps, k,
                                               "matrix", 1, dt, why, ("matrix",)))
            return out
        todo = list(range(len(requests)))
        tried: list[list[str]] = [[] for _ in requests]
        for newton in newton_chain:
            if not todo:
                break
            run = self.compiled_run(newton, iterations[newton])
            vals = [self.values_for(requests[r][1]) for r in todo]
            ps = np.stack([self.parameters(run.program, v) for v in vals])
            accs = np.stack([requests[r][0].accumulator() for r in todo])
            commands = [requests[r][0].commands for r in todo] if self.structure.p_c else None
            layout = run.program.layout
            t0 = time.perf_counter()
            raw = run.outputs_many(accs, ps, n_steps, self.structure.h,
                                   lambda cols: first_failure(layout.split(cols), newton_tol)[1] is not None,
                                   commands)
            dt = (time.perf_counter() - t0) / len(todo)
            still = []
            for j, r in enumerate(todo):
                o = layout.split(raw[j])
                k, why = first_failure(o, newton_tol)
                tried[r].append(newton)
                out[r] = with_exit(Attempt(self, run, vals[j], requests[r][1], requests[r][0], o, n_steps, k,
                                           newton, iterations[newton], dt, why, tuple(tried[r])))
                if not out[r].final:
                    still.append(r)
            todo = still
        return out


def matrix_outputs(run: LinearRun, starts: list[RunStart], n_steps: int) -> list[StepOutputs]:
    """Outputs of the linear step matrix from each start (all runs in one product per chunk)."""
    lay, st = run.layout, run.structure
    R = len(starts)
    window0 = np.zeros((st.n_window, lay.size, R))
    jump = np.zeros((st.n_z, R))
    for r, start in enumerate(starts):
        window0[:, :lay.w0, r] = start.blocks.reshape(st.n_window, -1)
        window0[-1, lay.w0:lay.u0, r] = start.w0
        jump[:, r] = start.z0 - start.blocks[-1, -1]
    if st.p_c:  # the free response as without commands, plus the commands' own (zero from zero history)
        return [run.outputs(run.blocks(window0[:, :, r], jump[:, r], n_steps) + run.forced_blocks(start.commands))
                for r, start in enumerate(starts)]
    if R == 1:  # a matrix-vector product per chunk
        return [run.outputs(run.blocks(window0[:, :, 0], jump[:, 0], n_steps))]
    blocks = run.blocks(window0, jump, n_steps)
    return [run.outputs(np.ascontiguousarray(blocks[:, :, r])) for r in range(R)]


def assemble(attempt: Attempt, counters: dict, error_estimate: float = float("nan")) -> Trajectory:
    """The trajectory of the first ``attempt.n_ok`` steps; ``counters`` join the run's own."""
    level = attempt.level
    plant, lw, tab, st, vals = level.plant, level.lw, level.tab, level.structure, attempt.values
    out, K = attempt.outputs, attempt.n_ok
    z0, w0, hb = attempt.start.z0, attempt.start.w0, attempt.start.blocks
    h, s, n, n_z = st.h, tab.stages, st.n_x, st.n_z
    Z = out.Z
    t = h * np.arange(K + 1)
    zg = np.vstack([z0[None, :], Z[:K, s - 1, :]]).T  # (n_z, K+1)
    x_dev = zg[:n]
    x = x_dev + plant.reference(t)
    u_dev = np.zeros((plant.n_inputs, K + 1))
    x_tilde = None
    w = np.column_stack([w0, out.w_next[:, :K]]) if st.m else np.zeros((0, K + 1))
    if lw is not None:
        uidx = list(lw.input_idx)
        # t = 0: stage s of a virtual step -1 (its window is history)
        if vals.quad is not None:
            win = np.concatenate([np.zeros((1,) + hb.shape[1:]), hb[:-1]], axis=0)[:, :, list(lw.state_idx)]
            cur = hb[-1][:, list(lw.state_idx)]
            I0 = vals.quad.evaluate(win, cur)[:, s - 1]
        else:
            I0 = np.zeros(lw.K.shape[1])
        xt0 = z0[list(lw.state_idx)] + I0
        u0 = -lw.K @ xt0 - (vals.K_w @ w0 if st.feedforward else 0.0)
        if st.p_c:
            pos = np.array(st.command_pos)
            u0 = u0 + np.where(pos >= 0, attempt.start.command0[np.maximum(pos, 0)], 0.0)
        if vals.lo is not None:
            u0 = np.clip(u0, vals.lo, vals.hi)
        if st.n_a:  # actuator states start at trim
            u0 = np.array(u0, dtype=float)
            u0[list(st.act_idx)] = z0[n:]
        u_dev[uidx, 0] = u0
        u_dev[uidx, 1:] = out.U[:K, s - 1, :].T
        x_tilde = np.column_stack([xt0, out.x_tilde[:, :K]])
    if st.extra_idx:  # commanded inputs outside the law: as commanded (saturated), at the step ends
        extra = list(st.extra_idx)
        c = np.column_stack([attempt.start.command0[extra], attempt.start.commands[:K, s - 1, extra].T])
        if vals.xlo is not None:
            c = np.clip(c, vals.xlo[:, None], vals.xhi[:, None])
        u_dev[[st.command_idx[r] for r in extra]] = c
    u = u_dev + plant.u_ref[:, None]
    d = np.zeros((plant.n_disturbances, K + 1))
    if st.m:
        np.add.at(d, list(st.channel_idx), vals.H @ w)
    starts = np.vstack([z0[None, :], Z[:K - 1, s - 1, :]]) if K else np.zeros((0, n_z))
    steps = np.concatenate([starts[:, None, :], Z[:K]], axis=1)
    nfev, njev = attempt.run.work(K, attempt.newton)
    run_counters = {
        "nsteps": K, "h": h, "stages": s, "n_delay": st.n_plant_delay, "n_law_delay": st.n_law_delay,
        "newton_iterations": attempt.iterations,
        "newton": attempt.newton, "nfev": nfev, "njev": njev,
        "newton_residual_max": float(np.max(out.residual[:K])) if K else 0.0,
        "run_time": attempt.run_time, "mode": attempt.mode,
    }
    run_counters.update(counters)
    ok = K == attempt.n_steps
    return Trajectory(
        t=t, x=x, x_dev=x_dev, u=u, u_dev=u_dev, w=w, d=d, y=plant.outputs(x_dev, u_dev, t), x_tilde=x_tilde,
        state_names=plant.state_names, input_names=plant.input_names,
        disturbance_names=plant.disturbance_names, output_names=plant.output_names,
        law_state_names=lw.state_names if lw is not None else (),
        counters=run_counters, success=ok, message="ok" if ok else "failed (see SimulationError)",
        h=h, tau=plant.tau, nodes=tab.nodes, block_start=-h * st.n_window,
        blocks=np.concatenate([hb[:, :, :n], steps[:, :, :n]], axis=0), reference=plant.trim_trajectory,
        error_estimate=error_estimate,
    )


def predicted_stages(start: RunStart, out: StepOutputs, k: int, tab: RadauTableau) -> tuple[np.ndarray, np.ndarray]:
    """``(z_k, stage values (s, n_z))`` of step k as the predictor extrapolates them from the
    block before it: finite where the solve of step k was not, for the domain's message."""
    q = tab.stages + 1
    if k == 0:
        last = start.blocks[-1]
        z_k = start.z0
    else:
        prev = start.z0 if k == 1 else out.Z[k - 2, -1]
        last = np.vstack([prev[None, :], out.Z[k - 1]])
        z_k = out.Z[k - 1, -1]
    L_ext = lagrange_matrix(tab.nodes, 1.0 + np.asarray(tab.c))
    L_ext[:, -1] -= 1.0
    return z_k, z_k[None, :] + L_ext @ last.reshape(q, -1)


def stage_point(attempt: Attempt, k: int, Z: np.ndarray, U: np.ndarray, i: int):
    """(z, u, d, t) of stage i of step k in plant coordinates (deviations), for the plant's ``violation``."""
    level, st = attempt.level, attempt.level.structure
    plant = level.plant
    u = np.zeros(plant.n_inputs)
    if st.p_l:
        u[list(st.input_idx)] = U
    for jj, r in enumerate(st.extra_idx):
        c = attempt.start.commands[k, i, r]
        u[st.command_idx[r]] = c if attempt.values.xlo is None else min(max(c, attempt.values.xlo[jj]),
                                                                         attempt.values.xhi[jj])
    d = np.zeros(plant.n_disturbances)
    if st.m:
        w_k = attempt.start.w0 if k == 0 else attempt.outputs.w_next[:, k - 1]
        np.add.at(d, list(st.channel_idx), attempt.values.H @ (attempt.values.Ec[i] @ w_k))
    return Z[:st.n_x], u, d, (k + level.tab.c[i]) * st.h


def with_exit(attempt: Attempt) -> Attempt:
    """``attempt`` with ``exit`` set: the domain's message for the failed step's stage values (a
    finite step outside the domain), or for its predictor (a numerical failure whose solution
    the last good step extrapolates out of the domain)."""
    if attempt.failure is None:
        return attempt
    plant, tab, k, out = attempt.level.plant, attempt.level.tab, attempt.n_ok, attempt.outputs
    if attempt.failure == "domain":
        Z, U = out.Z[k], out.U[k]
    else:
        with np.errstate(all="ignore"):
            _, Z = predicted_stages(attempt.start, out, k, tab)
        if not np.all(np.isfinite(Z)):
            return attempt
        U = np.repeat((out.U[k - 1, -1] if k else np.zeros(out.U.shape[2]))[None, :], tab.stages, axis=0)
    for i in range(tab.stages):
        message = plant.violation(*stage_point(attempt, k, Z[i], U[i], i))
        if message is not None:
            return replace(attempt, exit=message)
    return attempt

