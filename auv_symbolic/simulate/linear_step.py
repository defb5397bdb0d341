"""The linear closed loop's step as matrices, and its run in O(N) per step.

For a linear plant without saturation every quantity of a step is linear in
what the step reads: the start value ``z_k``, the exosystem state ``w_k``
and the ``N`` stored blocks of the delay window. The stage equations

    Z_i = z_k + h sum_j a_ij F_j,   F_j = Fv_j V + Fy_j y,   y = [z_k, w_k, window]

are assembled here at the level of matrices (Kronecker products, no scalar
expansion) and solved once, ``V = (I - h (A (x) I) Fv)^-1 (E + h (A (x) I) Fy) y``
(one refinement step polishes the solve's round-off). A step's *block*, what
the next steps read of it, is then one matrix times the window:

    block_k = [z_k, Z_1 .. Z_s, w_{k+1}, U (the applied inputs), x_tilde] = M window_k

All blocks live in one array, so the window of step k is a contiguous slice of
it and a step costs ``rows(M) x (columns of M that are not zero)``, which
grows like N (the plant delay's block, the law's memory over the window), not
like N^2 as a product with the whole shifted accumulator did. Steps are taken
``L`` at a time: the blocks ``k .. k + L - 1`` are one matrix (the stacked
propagators ``M, M^2, ...`` restricted to the window entries they read) times
the window of step k, so a run is ``K / L`` matrix products. ``L`` is chosen
so the propagator stays small (a few megabytes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .closed_loop import LoopStructure, LoopValues, StepOutputs
from .radau import RadauTableau

__all__ = ["BlockLayout", "LinearRun", "linear_block_matrix"]

#: entries of the stacked propagator (8 bytes each) and the flops spent building it, at most
_PROPAGATOR_ENTRIES = 2_000_000
_PROPAGATOR_FLOPS = 2e8
_MAX_CHUNK = 256


@dataclass(frozen=True)
class BlockLayout:
    """Offsets in one step's block: ``[nodes (q n_z), w (m), U (s p_l), x_tilde (n_l)]``."""

    n_z: int
    stages: int
    m: int
    p_l: int
    n_l: int

    @property
    def w0(self) -> int:
        return (self.stages + 1) * self.n_z

    @property
    def u0(self) -> int:
        return self.w0 + self.m

    @property
    def xt0(self) -> int:
        return self.u0 + self.stages * self.p_l

    @property
    def size(self) -> int:
        return self.xt0 + self.n_l


def linear_block_matrix(plant, st: LoopStructure, vals: LoopValues, tab: RadauTableau,
                        with_commands: bool = False):
    """The block of a step as a matrix over its accumulator ``y = [z_k, w_k, window]``.

    Returns
    -------
    (block size, acc size) ndarray
        Rows in the order of :class:`BlockLayout`.
    (block size, s p_c) ndarray
        With ``with_commands`` also: the block over the step's commands at its stage times
        (stage-major, as :class:`~.execution.RunStart` holds them), computed apart so the
        matrix over ``y`` is the one a loop without commands has, to the bit.
    """
    s, q = tab.stages, tab.stages + 1
    n, n_z, m = st.n_x, st.n_z, st.m
    p_l, n_l, Nw = st.p_l, st.n_l, st.n_window
    D = st.acc_size
    nV = s * n_z
    h = st.h
    sidx, uidx, act = list(st.state_idx), list(st.input_idx), list(st.act_idx)
    win0 = n_z + m

    def window_cols(b, node, rows):
        return [win0 + (b * q + node) * n_z + r for r in rows]

    A0, A1p, B, Dm = (np.asarray(M, dtype=float) for M in (plant.A0, plant.A1, plant.B, plant.D))
    B_l = B[:, uidx] if p_l else np.zeros((n, 0))
    # d = H w enters the plant channels channel_idx (repeats add)
    DH = Dm[:, list(st.channel_idx)] @ vals.H if m else np.zeros((n, 0))
    is_act = np.zeros(p_l, dtype=bool)
    is_act[act] = True

    Fv = np.zeros((nV, nV))
    Fy = np.zeros((nV, D))
    p_c = st.p_c if with_commands else 0
    Fc = np.zeros((nV, s * p_c))
    cmd_c = []  # per stage: the applied law inputs over the step's commands
    # per stage: the law's command u_cmd = Cv V + Cy y, and the applied input
    cmd_v, cmd_y = [], []
    for i in range(s):
        rows = slice(i * n_z, i * n_z + n)
        xi = slice(i * n_z, i * n_z + n)  # x_i inside V
        Fv[rows, xi] += A0
        if st.n_plant_delay > 0:
            Fy[rows, window_cols(Nw - st.n_plant_delay, i + 1, range(n))] += A1p
        else:
            Fv[rows, xi] += A1p
        if m:
            Wi = vals.Ec[i]                                  # w at the stage time = Ec_i w_k
            Fy[rows, n_z:n_z + m] += DH @ Wi
        cv, cy = np.zeros((p_l, nV)), np.zeros((p_l, D))
        if p_l:
            # x_tilde = x_i[sidx] + I_i;   u_cmd = -K x_tilde - K_w Ec_i w_k
            xt_v, xt_y = np.zeros((n_l, nV)), np.zeros((n_l, D))
            xt_v[:, [i * n_z + r for r in sidx]] += np.eye(n_l)
            if vals.quad is not None:
                Wwin = vals.quad.window[i].reshape(n_l, Nw, q, n_l)
                for b in range(Nw):
                    for node in range(q):
                        xt_y[:, window_cols(b, node, sidx)] += Wwin[:, b, node, :]
                Wcur = vals.quad.current[i].reshape(n_l, q, n_l)
                xt_y[:, sidx] += Wcur[:, 0, :]
                for j in range(s):
                    xt_v[:, [j * n_z + r for r in sidx]] += Wcur[:, j + 1, :]
            cv, cy = -vals.K @ xt_v, -vals.K @ xt_y
            if m:
                cy[:, n_z:n_z + m] -= vals.K_w @ vals.Ec[i]
            if i == s - 1:
                xt_last = (xt_v, xt_y)
            # applied: the command, or the actuator position where the input has dynamics
            av, ay = np.where(is_act[:, None], 0.0, cv), np.where(is_act[:, None], 0.0, cy)
            for jj, j in enumerate(act):
                av[j, i * n_z + n + jj] = 1.0
            Fv[rows] += B_l @ av
            Fy[rows] += B_l @ ay
            for jj, j in enumerate(act):  # a' = (u_cmd - a) / T
                r = i * n_z + n + jj
                Fv[r] += vals.Tinv[jj] * cv[j]
                Fy[r] += vals.Tinv[jj] * cy[j]
                Fv[r, r] -= vals.Tinv[jj]
            cmd_v.append(av)
            cmd_y.append(ay)
            if p_c:
                cc = np.zeros((p_l, s * p_c))
                for j, r in enumerate(st.command_pos):
                    if r >= 0:
                        cc[j, i * p_c + r] = 1.0
                ac = np.where(is_act[:, None], 0.0, cc)
                Fc[rows] += B_l @ ac
                for jj, j in enumerate(act):
                    Fc[i * n_z + n + jj] += vals.Tinv[jj] * cc[j]
                cmd_c.append(ac)
        for r in (st.extra_idx if p_c else ()):  # applied as commanded
            Fc[rows, i * p_c + r] += B[:, st.command_idx[r]]
    At = np.kron(np.asarray(tab.A, dtype=float), np.eye(n_z))
    S = np.eye(nV) - h * At @ Fv
    E = np.zeros((nV, D))
    for i in range(s):
        E[i * n_z:(i + 1) * n_z, :n_z] = np.eye(n_z)
    T = E + h * At @ Fy
    X = np.linalg.solve(S, T)
    # refinement on the stage equations' own residual, V - z_k - h (A (x) I) F(V): its large terms
    # (V and z_k) nearly cancel exactly, so it is accurate to round-off of the small h A F term and the
    # step matrix to a fraction of an ulp (the residual T - S X would leave ~0.5 ulp per step)
    for _ in range(2):
        X += np.linalg.solve(S, (E - X) + h * (At @ (Fy + Fv @ X)))

    lay = BlockLayout(n_z, s, m, p_l, n_l)
    M = np.zeros((lay.size, D))
    M[:n_z, :n_z] = np.eye(n_z)
    M[n_z:q * n_z] = X
    if m:
        M[lay.w0:lay.u0, n_z:n_z + m] = vals.Eh
    for i in range(len(cmd_v)):
        M[lay.u0 + i * p_l:lay.u0 + (i + 1) * p_l] = cmd_v[i] @ X + cmd_y[i]
    if p_l:
        xt_v, xt_y = xt_last
        M[lay.xt0:] = xt_v @ X + xt_y
    if not with_commands:
        return M
    Xc = np.linalg.solve(S, h * (At @ Fc))
    for _ in range(2):
        Xc += np.linalg.solve(S, -Xc + h * (At @ (Fc + Fv @ Xc)))
    Mc = np.zeros((lay.size, s * p_c))
    Mc[n_z:q * n_z] = Xc
    for i in range(len(cmd_c)):
        Mc[lay.u0 + i * p_l:lay.u0 + (i + 1) * p_l] = cmd_v[i] @ Xc + cmd_c[i]
    if p_l:
        Mc[lay.xt0:] = xt_last[0] @ Xc
    return M, Mc


def _propagate(P: np.ndarray, Mb: np.ndarray, reads, position: dict, size: int, Nw: int) -> None:
    """Fill ``P[i]``: block k + i over the window entries of step k (i = 0 .. L - 1)."""
    for i in range(P.shape[0]):
        for b in range(Nw):
            r = reads[b]
            if not r.size:
                continue
            Mbr = Mb[:, b * size + r]
            src = i + b  # block index relative to the chunk's window start
            if src < Nw:
                P[i][:, [position[src * size + e] for e in r]] += Mbr
            else:
                P[i] += Mbr @ P[src - Nw][r]


@dataclass(frozen=True, eq=False)
class LinearRun:
    """A linear closed loop run block by block (see the module docstring).

    Attributes
    ----------
    structure : LoopStructure
    layout : BlockLayout
    M_first : (size, size * n_window) ndarray
        The block of step 0 over the history window, ``z_0`` read from it.
    M_z : (size, n_z) ndarray
        The part of step 0's block due to ``z_0`` (a start off the history adds ``M_z (z_0 - x(0-))``).
    P : (L * size, C) ndarray
        Blocks ``k .. k + L - 1`` over the ``C`` window entries ``cols`` they read.
    cols : (C,) int ndarray
        Offsets of those entries in the window (blocks flattened).
    chunk : int
        L.
    M_c : (size, s p_c) ndarray or None
        A block over its step's commands (None without commands).
    """

    structure: LoopStructure
    layout: BlockLayout
    M_first: np.ndarray
    M_z: np.ndarray
    P: np.ndarray
    cols: np.ndarray
    chunk: int
    M_c: np.ndarray | None = None
    mode = "linear"

    @classmethod
    def build(cls, plant, st: LoopStructure, vals: LoopValues, tab: RadauTableau) -> "LinearRun":
        """The step matrix, folded onto the stored blocks, and its stacked propagator."""
        Mfull, M_c = linear_block_matrix(plant, st, vals, tab, True) if st.p_c else (
            linear_block_matrix(plant, st, vals, tab), None)
        n_z, m, Nw, q = st.n_z, st.m, st.n_window, st.stages + 1
        lay = BlockLayout(n_z, st.stages, m, st.p_l, st.n_l)
        size = lay.size
        # onto the stored blocks: window node values where they are; z_k and w_k read from the last block
        Mb = np.zeros((size, Nw * size))
        for b in range(Nw):
            src = n_z + m + b * q * n_z
            Mb[:, b * size:b * size + q * n_z] = Mfull[:, src:src + q * n_z]
        last = (Nw - 1) * size
        Mb[:, last + st.stages * n_z:last + q * n_z] += Mfull[:, :n_z]
        Mb[:, last + lay.w0:last + lay.u0] += Mfull[:, n_z:n_z + m]
        M_z = Mfull[:, :n_z].copy()
        reads = [np.flatnonzero(np.any(Mb[:, b * size:(b + 1) * size] != 0.0, axis=0)) for b in range(Nw)]
        # a window block moves towards the old end step by step: at step k + i, block b' of the
        # window of step k sits at position b' - i, so it is read at positions 0 .. b'
        needed, acc = [], np.zeros(0, dtype=int)
        for b in range(Nw):
            acc = np.union1d(acc, reads[b])
            needed.append(acc)
        cols = np.concatenate([b * size + needed[b] for b in range(Nw)]).astype(np.intp)
        C = cols.size
        nnz = sum(r.size for r in reads)
        L = int(max(1, min(_MAX_CHUNK, _PROPAGATOR_ENTRIES // max(1, size * C),
                           _PROPAGATOR_FLOPS // max(1, size * nnz * C))))
        position = {int(c): j for j, c in enumerate(cols)}
        P = np.zeros((L, size, C))
        with np.errstate(over="ignore", invalid="ignore"):  # an unstable loop's powers overflow, as its run would
            _propagate(P, Mb, reads, position, size, Nw)
        return cls(st, lay, Mb, M_z, P.reshape(L * size, C), cols, L, M_c)

    def blocks(self, window0: np.ndarray, z0_jump: np.ndarray, n_steps: int) -> np.ndarray:
        """Every block of a run: the history window, then the K steps.

        Parameters
        ----------
        window0 : (n_window, size) or (n_window, size, R) ndarray
            The stored history blocks (R runs at once along the last axis).
        z0_jump : (n_z,) or (n_z, R) ndarray
            ``z_0`` minus the history's value at t = 0.
        n_steps : int

        Returns
        -------
        (n_window + K, size[, R]) ndarray
        """
        Nw, size, L = self.structure.n_window, self.layout.size, self.chunk
        batch = window0.shape[2:]  # () or (R,)
        total = Nw + n_steps + L
        buf = np.zeros((total * size,) + batch)
        buf[:Nw * size] = window0.reshape((Nw * size,) + batch)
        first = self.M_first @ buf[:Nw * size] + self.M_z @ z0_jump
        buf[Nw * size:(Nw + 1) * size] = first
        k = 1
        with np.errstate(over="ignore", invalid="ignore"):
            while k < n_steps:
                start = k * size  # the window of step k: blocks k - Nw .. k - 1
                y = buf[start + self.cols]
                buf[(Nw + k) * size:(Nw + k + L) * size] = self.P @ y
                k += L
        return buf[:(Nw + n_steps) * size].reshape((Nw + n_steps, size) + batch)

    def forced_blocks(self, commands: np.ndarray) -> np.ndarray:
        """The blocks the commands alone give from a zero history, (n_window + K, size): what a run
        with commands adds to the same run without (the loop is linear). Step by step, one product
        over the window entries a step reads and one over its K-th command row."""
        Nw, size = self.structure.n_window, self.layout.size
        K = commands.shape[0]
        c = commands.reshape(K, -1)
        buf = np.zeros(((Nw + K) * size))
        Mw = np.ascontiguousarray(self.M_first[:, self.cols])
        forced = c @ self.M_c.T  # (K, size): each step's own response to its commands
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(K):
                buf[(Nw + k) * size:(Nw + k + 1) * size] = Mw @ buf[k * size + self.cols] + forced[k]
        return buf.reshape(Nw + K, size)

    def outputs(self, blocks: np.ndarray) -> StepOutputs:
        """The per-step outputs of one run from its blocks (the layout the compiled path gives)."""
        lay, st = self.layout, self.structure
        Nw, s, n_z = st.n_window, st.stages, st.n_z
        steps = blocks[Nw:]
        K = steps.shape[0]
        Z = steps[:, n_z:(s + 1) * n_z].reshape(K, s, n_z)
        U = steps[:, lay.u0:lay.xt0].reshape(K, s, lay.p_l)
        return StepOutputs(Z=Z, w_next=steps[:, lay.w0:lay.u0].T, U=U, x_tilde=steps[:, lay.xt0:].T,
                           residual=np.zeros(K), inside=np.ones(K))

    def work(self, n_steps: int, newton: str) -> tuple[int, int]:
        """(nfev, njev): one Jacobian at build time, no right-hand-side calls while running."""
        return 0, 1
