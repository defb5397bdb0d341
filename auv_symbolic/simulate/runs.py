"""How a built CasADi step is iterated: chunks of L steps in one compiled call.

A :class:`~.casadi_step.StepProgram` maps the accumulator of step k to that
of step k + 1. :class:`CompiledRun` iterates it with ``mapaccum`` over a chunk
of ``L`` steps (CasADi's virtual machine, or C), and a run of any length is
``ceil(K / L)`` calls of that one Function, so nothing depends on ``t_end``
and a run stops at the first chunk with a failed step. Many runs at once are
the same chunk Function mapped over the runs (:meth:`CompiledRun.ensemble`):
one call per chunk for all of them, no new compile.

The linear closed loop is not iterated here: it is a matrix (:mod:`.linear_step`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..compiled import FAST_FLAGS, compile_function
from .base import SimulationSetupError
from .casadi_step import StepProgram

__all__ = ["CompiledRun", "chunk_length", "replay_steps"]

#: accumulator entries a chunk may hold for its L steps (mapaccum keeps them all: 8 bytes each)
_CHUNK_ENTRIES = 4_000_000
_MAX_CHUNK = 32


def chunk_length(acc_size: int) -> int:
    """Steps per compiled call: 32, fewer when the delay window is long (memory of ``mapaccum``)."""
    return int(max(1, min(_MAX_CHUNK, _CHUNK_ENTRIES // max(1, acc_size))))


@dataclass(frozen=True, eq=False)
class CompiledRun:
    """The step iterated by ``mapaccum`` over ``chunk`` steps in one ``casadi.Function``.

    Attributes
    ----------
    program : StepProgram
    function : casadi.Function
        ``(acc, t (1, L), p) -> (acc after L steps, out (rows, L))``.
    chunk : int
        L.
    mode : str
        ``"jit"`` (compiled C) or ``"casadi"`` (the virtual machine).
    compile_time : float
        Seconds spent compiling (0 for the virtual machine).
    """

    program: StepProgram
    function: Any
    chunk: int
    mode: str
    compile_time: float

    @classmethod
    def build(cls, program: StepProgram, jit: bool) -> "CompiledRun":
        """The chunk Function, compiled to C when ``jit``."""
        import casadi as ca

        L = chunk_length(program.structure.acc_size)
        inner = program.step.mapaccum("steps", L)
        a = ca.MX.sym("acc", program.structure.acc_size)
        tr = ca.MX.sym("t", program.structure.n_time, L)
        p = ca.MX.sym("p", program.params.size)
        acc_all, out_all = inner(a, tr, p)
        chunk = ca.Function("chunk", [a, tr, p], [acc_all[:, L - 1], out_all], ["acc", "t", "p"], ["acc_end", "out"])
        t0 = time.perf_counter()
        if jit:
            compiled = compile_function(chunk, flags=FAST_FLAGS)
            if compiled is None:
                raise SimulationSetupError("jit=True needs a C compiler on the PATH (cc or gcc, or $CC) and "
                                           "AUV_SYMBOLIC_JIT not set to 0; run with jit=False")
            chunk = compiled
        return cls(program, chunk, L, "jit" if jit else "casadi", time.perf_counter() - t0 if jit else 0.0)

    def _times(self, n_chunks: int, h: float, commands) -> np.ndarray | None:
        """Every chunk's time input, (n_chunks L, n_time): ``t_k`` and the commands of step k (the
        last step's held on the padding after the run); None without commands."""
        if commands is None:
            return None
        L = self.chunk
        K = commands.shape[0]
        out = np.zeros((n_chunks * L, self.program.structure.n_time))
        out[:, 0] = h * np.arange(n_chunks * L, dtype=float)
        out[:K, 1:] = commands.reshape(K, -1)
        out[K:, 1:] = out[K - 1, 1:]
        return out

    def outputs(self, acc0: np.ndarray, p: np.ndarray, n_steps: int, h: float, stop, commands=None) -> np.ndarray:
        """The (rows, K) outputs of the K steps from ``acc0``; chunks stop once ``stop(out)`` is True
        (a failed step: the columns from there on are NaN). ``commands``: (K, s, p_c) values at
        the stage times (:mod:`.commands`), None without.

        The chunk Function is evaluated through a ``FunctionBuffer`` bound to numpy arrays: a
        call costs microseconds, where converting its arguments to CasADi matrices and back
        cost about a millisecond (0.15 us per number).
        """
        L = self.chunk
        rows = self.program.layout.rows
        n_chunks = math.ceil(n_steps / L)
        out = np.full((n_chunks * L, rows), np.nan)  # row k: the outputs of step k (CasADi's column order)
        acc = np.array(acc0, dtype=float)
        acc_end = np.zeros_like(acc)
        all_times = self._times(n_chunks, h, commands)
        times = np.zeros(L) if all_times is None else np.zeros((L, all_times.shape[1]))
        p = np.ascontiguousarray(p, dtype=float)
        buf, evaluate = self.function.buffer()
        buf.set_arg(0, memoryview(acc))
        buf.set_arg(1, memoryview(times.reshape(-1)))
        buf.set_arg(2, memoryview(p))
        buf.set_res(0, memoryview(acc_end))
        for c in range(n_chunks):
            k0 = c * L
            if all_times is None:
                times[:] = h * np.arange(k0, k0 + L, dtype=float)
            else:
                times[:] = all_times[k0:k0 + L]
            target = out[k0:k0 + L]
            buf.set_res(1, memoryview(target.reshape(-1)))
            evaluate()
            if buf.ret() != 0:
                # CasADi stops the call at the first step it cannot evaluate (a linear solve on
                # non-finite values): replay the chunk step by step up to there
                target[:] = replay_steps(self.program.step, acc, times, p).T
            k1 = min(n_steps, k0 + L)
            if stop(out[k0:k1].T):
                break
            acc[:] = acc_end
        return out[:n_steps].T

    def outputs_many(self, accs: np.ndarray, ps: np.ndarray, n_steps: int, h: float, stop,
                     commands=None) -> np.ndarray:
        """:meth:`outputs` of R runs at once: ``accs`` (R, D), ``ps`` (R, P) -> (R, rows, K);
        ``commands``: None, or a list of R (K, s, p_c) arrays (one run at a time then).

        One call of the chunk Function mapped over the runs per chunk (no new compile: the map
        calls the compiled chunk); a chunk ends the loop once ``stop`` holds for every run.
        """
        R = accs.shape[0]
        if commands is not None:  # the time input differs per run: one call each (the map shares it)
            return np.stack([self.outputs(accs[r], ps[r], n_steps, h, stop, commands[r]) for r in range(R)])
        if R == 1:
            return self.outputs(accs[0], ps[0], n_steps, h, stop)[None]
        L, rows = self.chunk, self.program.layout.rows
        n_chunks = math.ceil(n_steps / L)
        out = np.full((R, n_chunks * L, rows), np.nan)
        acc = np.array(accs, dtype=float)          # (R, D): column r of CasADi's (D, R)
        acc_end = np.zeros_like(acc)
        p = np.ascontiguousarray(ps, dtype=float)  # (R, P)
        times = np.zeros(L)
        chunk_out = np.zeros((R, L, rows))
        mapped = self._mapped(R)
        buf, evaluate = mapped.buffer()
        buf.set_arg(0, memoryview(acc.reshape(-1)))
        buf.set_arg(1, memoryview(times))
        buf.set_arg(2, memoryview(p.reshape(-1)))
        buf.set_res(0, memoryview(acc_end.reshape(-1)))
        buf.set_res(1, memoryview(chunk_out.reshape(-1)))
        done = np.zeros(R, dtype=bool)
        for c in range(n_chunks):
            k0 = c * L
            times[:] = h * np.arange(k0, k0 + L, dtype=float)
            evaluate()
            if buf.ret() != 0:  # a run CasADi cannot evaluate: the others one by one, that one replayed
                for r in range(R):
                    chunk_out[r] = replay_steps(self.program.step, acc[r], times, p[r]).T
            k1 = min(n_steps, k0 + L)
            out[:, k0:k1] = chunk_out[:, :k1 - k0]
            done |= np.array([stop(out[r, k0:k1].T) for r in range(R)])
            if done.all():
                break
            acc[:] = acc_end
        return out[:, :n_steps].transpose(0, 2, 1)

    def _mapped(self, n_runs: int):
        """The chunk Function mapped over ``n_runs`` (the times shared), evaluated by CasADi's threads."""
        import os

        threads = max(1, min(n_runs, os.cpu_count() or 1))
        return self.function.map("chunks", "thread", n_runs, [1], [], {"max_num_threads": threads})

    def work(self, n_steps: int, newton: str) -> tuple[int, int]:
        """(nfev, njev) of ``n_steps`` steps: per stage and Newton iterate, Jacobians as ``newton`` evaluates them."""
        K, nit, s = n_steps, self.program.iterations, self.program.structure.stages
        return K * s * (nit + 1), {"exact": K * nit, "simplified": K, "frozen": 1}[newton]


def replay_steps(step, acc0: np.ndarray, times: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The per-step outputs of ``step`` from ``acc0``, NaN from the first step that fails."""
    out = np.full((step.size1_out(1), times.size), np.nan)
    acc = acc0
    for k, t in enumerate(times):
        try:
            acc, column = step(acc, t, p)
        except RuntimeError:
            break
        out[:, k] = np.asarray(column).reshape(-1)
        if not np.all(np.isfinite(out[:, k])):
            break
    return out
