"""How a built step is iterated over a run: one matrix, or one compiled CasADi call.

A :class:`~.closed_loop.StepProgram` maps the accumulator of step k to that of
step k + 1 and the step's outputs. For a linear closed loop that map is linear,
so it is applied as a precomputed matrix (:class:`MatrixRun`); otherwise the
step is iterated with ``mapaccum`` inside one ``casadi.Function``, run by
CasADi's virtual machine or compiled to C (:class:`CompiledRun`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from ..compiled import FAST_FLAGS, compile_function
from .base import SimulationSetupError
from .closed_loop import StepOutputs, StepProgram

__all__ = ["MatrixRun", "CompiledRun", "replay_steps"]


@dataclass(frozen=True, eq=False)
class MatrixRun:
    """The linear step applied as a matrix: ``acc_{k+1} = Phi acc_k``, outputs ``Psi acc_k``.

    Attributes
    ----------
    program : StepProgram
    n_steps : int
        Steps K of a run.
    PhiT : (D, D) ndarray
        ``Phi`` transposed (C-contiguous: each step is one row-vector product).
    Psi : (rows, D) ndarray
    """

    program: StepProgram
    n_steps: int
    PhiT: np.ndarray
    Psi: np.ndarray
    mode: ClassVar[str] = "linear"

    @classmethod
    def build(cls, program: StepProgram, n_steps: int) -> "MatrixRun":
        """``Phi`` and ``Psi`` as the step applied to the identity (one batched call of the step)."""
        D = program.acc_size
        acc_next, out = program.step.map(D + 1)(np.hstack([np.eye(D), np.zeros((D, 1))]), np.zeros((1, D + 1)))
        acc_next, out = np.array(acc_next), np.array(out)
        P = acc_next[:, :D] - acc_next[:, D:]
        S = out[:, :D] - out[:, D:]
        return cls(program, n_steps, np.ascontiguousarray(np.array(P).T), np.array(S))

    def outputs(self, acc0: np.ndarray, times: np.ndarray) -> StepOutputs:
        """The K steps from ``acc0`` (the times do not enter a linear time-invariant step)."""
        K = self.n_steps
        accs = np.empty((K + 1, acc0.size))
        accs[0] = acc0
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(K):
                np.dot(accs[k], self.PhiT, out=accs[k + 1])
            out = self.Psi @ accs[:-1].T
        return replace(self.program.layout.split(out), residual=np.zeros(K))

    def work(self, n_steps: int, newton: str) -> tuple[int, int]:
        """(nfev, njev): one Jacobian at build time, no right-hand-side calls while running."""
        return 0, 1


@dataclass(frozen=True, eq=False)
class CompiledRun:
    """The step iterated by ``mapaccum`` in one ``casadi.Function`` (VM or C).

    Long runs are two levels of ``mapaccum`` (chunks of 128 steps) so the
    expression graph stays small; the run is padded to ``n_padded`` steps.
    """

    program: StepProgram
    n_steps: int
    function: Any
    n_padded: int
    mode: str

    @classmethod
    def build(cls, program: StepProgram, n_steps: int, jit: bool) -> tuple["CompiledRun", float]:
        """The run function and the time (s) spent creating (compiling) it."""
        import time

        import casadi as ca

        K = n_steps
        L = K if K <= 256 else 128
        M = math.ceil(K / L)
        inner = program.step.mapaccum("steps", L)
        a = ca.MX.sym("a", program.acc_size)
        tr = ca.MX.sym("tr", 1, L)
        acc_all, out_all = inner(a, tr)
        chunk = ca.Function("chunk", [a, tr], [acc_all[:, L - 1], out_all])
        outer = chunk.mapaccum("run", M) if M > 1 else chunk
        a2 = ca.MX.sym("a", program.acc_size)
        tr2 = ca.MX.sym("tr", 1, L * M)
        res = outer(a2, tr2)
        t1 = time.perf_counter()
        run = ca.Function("run", [a2, tr2], [res[0], res[1]])
        if jit:
            compiled = compile_function(run, flags=FAST_FLAGS)
            if compiled is None:
                raise SimulationSetupError("jit=True needs a C compiler on the PATH (cc or gcc, or $CC) and "
                                           "AUV_SYMBOLIC_JIT not set to 0; run with jit=False")
            run = compiled
        return cls(program, K, run, L * M, "jit" if jit else "casadi"), time.perf_counter() - t1

    def outputs(self, acc0: np.ndarray, times: np.ndarray) -> StepOutputs:
        """The K steps from ``acc0`` at the step start times ``times`` (K,)."""
        t_pad = self.program.h * np.arange(self.n_padded)
        try:
            _, out = self.function(acc0, t_pad.reshape(1, -1))
            out = np.array(out)[:, :self.n_steps]
        except RuntimeError:
            # CasADi stops the whole compiled run at the first step it cannot evaluate (a
            # linear solve on non-finite values); replay step by step to keep the run up to there
            out = replay_steps(self.program.step, acc0, times)
        return self.program.layout.split(out)

    def work(self, n_steps: int, newton: str) -> tuple[int, int]:
        """(nfev, njev) of ``n_steps`` steps: per stage and Newton iterate, Jacobians as ``newton`` evaluates them."""
        K, nit, s = n_steps, self.program.iterations, self.program.tab.stages
        return K * s * (nit + 1), {"exact": K * nit, "simplified": K, "frozen": 1}[newton]


def replay_steps(step, acc0: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The per-step outputs of ``step`` from ``acc0``, NaN from the first step that fails."""
    out = np.full((step.size1_out(1), times.size), np.nan)
    acc = acc0
    for k, t in enumerate(times):
        try:
            acc, column = step(acc, t)
        except RuntimeError:
            break
        out[:, k] = np.asarray(column).reshape(-1)
        if not np.all(np.isfinite(out[:, k])):
            break
    return out
