"""The closed loop's collocation step as one CasADi Function, built once per structure.

``step(acc, t_k, p) -> (acc_next, out)`` maps the accumulator of step k
(``[z_k, w_k, blocks k - N .. k - 1]``, see :mod:`.history`) to that of step
k + 1 and the step's outputs. Everything that only feeds the step is in the
parameter vector ``p`` (:class:`ParameterLayout`): the law's gains and memory
weights, the exosystem's matrices, the saturation limits, the actuator rates
and, for frozen Newton, the inverse of the stage Jacobian at the reference.
So one built (and compiled) step serves every law of the same shape, every
sea of the same size and every amplitude, initial state and duration; the
cache (:mod:`.cache`) keys it by the structure alone.

The stage equations are one SX function (the plant inlined at the s stages)
of inputs whose sizes do not depend on the delay window; the step around it is
MX (it slices the window and calls that function at each Newton iterate), so
the generated C code holds the plant once, however many iterations call it:
a compile takes seconds, not tens of seconds, and building does not grow
with the window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .closed_loop import LoopStructure, LoopValues, OutputLayout
from .radau import RadauTableau, lagrange_matrix

__all__ = ["ParameterLayout", "StepProgram", "build_step"]


@dataclass(frozen=True)
class ParameterLayout:
    """Where each matrix sits in the step's parameter vector (column-major, CasADi's order)."""

    fields: tuple  # ((name, rows, cols), ...)
    n_stage_fields: int

    @property
    def size(self) -> int:
        return sum(r * c for _, r, c in self.fields)

    @classmethod
    def of(cls, st: LoopStructure, newton: str) -> "ParameterLayout":
        """The fields for a loop: first those one stage evaluation reads (:attr:`stage_size` of them,
        independent of the delay window), then those of the step."""
        s, q, m, p_l, n_l = st.stages, st.stages + 1, st.m, st.p_l, st.n_l
        fields = []
        if p_l:
            fields.append(("K", p_l, n_l))
            if st.feedforward:
                fields.append(("K_w", p_l, m))
            if st.n_law_delay:
                fields.append(("Wcur", s * n_l, q * n_l))
            if st.saturated:
                fields += [("lo", p_l, 1), ("hi", p_l, 1)]
            if st.n_a:
                fields.append(("Tinv", st.n_a, 1))
        if st.saturated and st.extra_idx:
            fields += [("xlo", len(st.extra_idx), 1), ("xhi", len(st.extra_idx), 1)]
        if m:
            fields.append(("H", st.n_h, m))
        if not fields:  # an empty input makes the generated C copy nothing, which compilers warn about
            fields.append(("unused", 1, 1))
        stage = len(fields)
        if p_l and st.n_law_delay:
            fields.append(("Wwin", s * n_l, st.n_window * q * n_l))
        if m:
            fields += [("Ec", s * m, m), ("Eh", m, m)]
        if newton == "frozen":
            fields.append(("J0inv", s * st.n_z, s * st.n_z))
        return cls(tuple(fields), stage)

    @property
    def stage_size(self) -> int:
        """Entries read by one stage evaluation (the leading part of the vector)."""
        return sum(r * c for _, r, c in self.fields[:self.n_stage_fields])

    def unpack(self, p, stage_only: bool = False) -> dict[str, Any]:
        """The named matrices of a CasADi parameter vector ``p`` (its stage part with ``stage_only``)."""
        import casadi as ca

        out, off = {}, 0
        for name, r, c in self.fields[:self.n_stage_fields] if stage_only else self.fields:
            out[name] = ca.reshape(p[off:off + r * c], r, c)
            off += r * c
        return out

    def pack(self, vals: LoopValues, J0inv: np.ndarray | None = None) -> np.ndarray:
        """The parameter vector of ``vals`` (and the frozen Newton matrix)."""
        s = vals.Ec.shape[0]
        source = {"K": vals.K, "K_w": vals.K_w, "lo": vals.lo, "hi": vals.hi, "Tinv": vals.Tinv, "unused": 0.0,
                  "xlo": vals.xlo, "xhi": vals.xhi,
                  "Ec": vals.Ec.reshape(s * vals.Ec.shape[1], -1) if vals.Ec.size else vals.Ec,
                  "Eh": vals.Eh, "H": vals.H, "J0inv": J0inv}
        if vals.quad is not None:
            source["Wwin"] = vals.quad.window.reshape(-1, vals.quad.window.shape[2])
            source["Wcur"] = vals.quad.current.reshape(-1, vals.quad.current.shape[2])
        parts = [np.asarray(source[name], dtype=float).reshape(r, c).reshape(-1, order="F")
                 for name, r, c in self.fields]
        return np.concatenate(parts) if parts else np.zeros(0)


@dataclass(frozen=True, eq=False)
class StepProgram:
    """A built step: the CasADi Function, its layouts, and the Jacobian at the reference.

    Attributes
    ----------
    step : casadi.Function
        ``(acc, t_k, p) -> (acc_next, out)``; ``out`` rows as :class:`OutputLayout`; ``t_k`` is the
        step's start time, followed by the commands at its stage times when there are any
        (:attr:`~.closed_loop.LoopStructure.n_time` entries).
    structure : LoopStructure
    params : ParameterLayout
    layout : OutputLayout
    newton : str
        ``"exact"``, ``"simplified"`` or ``"frozen"``.
    iterations : int
        Newton iterations per step (a fixed count, unrolled).
    stage_jacobian : casadi.Function
        ``(V, acc, t_k, p) -> dR/dV``, for the frozen variant's matrix at the reference.
    """

    step: Any
    structure: LoopStructure
    params: ParameterLayout
    layout: OutputLayout
    newton: str
    iterations: int
    stage_jacobian: Any

    def frozen_matrix(self, p_without: np.ndarray) -> np.ndarray:
        """``inv(dR/dV)`` at the reference trajectory (zero deviation, t = 0) for the parameters
        ``p_without`` (the vector without the matrix itself, zeros in its place)."""
        st = self.structure
        nV = st.stages * st.n_z
        t0 = np.zeros(st.n_time) if st.p_c else 0.0  # no command at the reference
        J0 = np.array(self.stage_jacobian(np.zeros(nV), np.zeros(st.acc_size), t0, p_without))
        return np.linalg.inv(J0)


def build_step(plant, st: LoopStructure, tab: RadauTableau, *, newton: str, iterations: int) -> StepProgram:
    """Build the collocation step of the closed loop ``st`` on ``plant``.

    Parameters
    ----------
    plant : PlantProtocol
        Its ``rhs`` (and ``inside``, the domain) enter the SX stage equations.
    st : LoopStructure
    tab : RadauTableau
    newton : str
        ``"exact"`` (the exact Jacobian at every iterate, a QR solve each), ``"simplified"``
        (the exact Jacobian at the predictor, reused) or ``"frozen"`` (the inverse Jacobian at
        the reference trajectory, a parameter: no linear solve at run time; linear convergence
        whose rate is the distance from the reference).
    iterations : int
        Newton iterations per step.

    Returns
    -------
    StepProgram

    Notes
    -----
    The stage equations ``R(V) = V - z_k - h (A (x) I) F(V)`` are one SX function of the
    stage values ``V``, a context the step computes once from its accumulator (``z_k``, the
    window's part of the law's memory, the exosystem at the stage times, the delayed stage
    values: their sizes do not depend on the window) and the stage parameters; its exact
    Jacobian is SX too. The step itself is MX: it slices the window, calls those functions and
    solves, so the generated C holds the plant once per function, not once per Newton iterate.
    """
    import casadi as ca

    s, q = tab.stages, tab.stages + 1
    n, n_z, n_a, m = st.n_x, st.n_z, st.n_a, st.m
    p_l, n_l, Nw, h = st.p_l, st.n_l, st.n_window, st.h
    sidx, uidx, act = list(st.state_idx), list(st.input_idx), list(st.act_idx)
    lay = ParameterLayout.of(st, newton)
    quad = bool(p_l and st.n_law_delay)
    n_ctx = n_z + (n_l * s if quad else 0) + m * s + (n * s if st.n_plant_delay else 0)

    # -- the stage equations, SX ------------------------------------------------
    V = ca.SX.sym("V", s * n_z)
    ctx = ca.SX.sym("ctx", n_ctx)
    p_c = st.p_c
    t_in = ca.SX.sym("t", st.n_time)  # [t_k, commands at the stage times]
    t = t_in[0] if p_c else t_in
    pos = st.command_pos
    ps = ca.SX.sym("p", lay.stage_size)
    P = lay.unpack(ps, stage_only=True)
    z_k = ctx[:n_z]
    off = n_z
    I_win = ca.reshape(ctx[off:off + n_l * s], n_l, s) if quad else None
    off += n_l * s if quad else 0
    W_st = ca.reshape(ctx[off:off + m * s], m, s)
    off += m * s
    X_tau = ca.reshape(ctx[off:off + n * s], n, s) if st.n_plant_delay else None
    Z = ca.reshape(V, n_z, s)
    cur_law = ca.vec(ca.horzcat(z_k, Z)[sidx, :]) if quad else None
    F_cols, U_cols, inside = [], [], []
    xt_last = ca.SX(0, 1)
    for i in range(s):
        x_i = Z[:n, i]
        x_tau = X_tau[:, i] if st.n_plant_delay else x_i
        u_full = ca.SX.zeros(st.n_u, 1)
        adot = ca.SX(0, 1)
        if p_l:
            x_til = x_i[sidx]
            if quad:
                x_til = x_til + I_win[:, i] + ca.mtimes(P["Wcur"][i * n_l:(i + 1) * n_l, :], cur_law)
            u_cmd = -ca.mtimes(P["K"], x_til)
            if st.feedforward:
                u_cmd = u_cmd - ca.mtimes(P["K_w"], W_st[:, i])
            if p_c:  # added before saturation and the actuators
                u_cmd = ca.vertcat(*[u_cmd[j] + t_in[1 + i * p_c + pos[j]] if pos[j] >= 0 else u_cmd[j]
                                     for j in range(p_l)])
            if st.saturated:
                u_cmd = ca.fmin(ca.fmax(u_cmd, P["lo"]), P["hi"])
            parts = [u_cmd[j] for j in range(p_l)]
            if n_a:
                a = Z[n:, i]
                adot = (u_cmd[act] - a) * P["Tinv"]
                for jj, j in enumerate(act):
                    parts[j] = a[jj]
            u_app = ca.vertcat(*parts)
            U_cols.append(u_app)
            for j in range(p_l):
                u_full[uidx[j]] = u_app[j]
            if i == s - 1:
                xt_last = x_til
        for jj, r in enumerate(st.extra_idx):  # commanded, not driven by the law: applied as commanded
            c_r = t_in[1 + i * p_c + r]
            if st.saturated:
                c_r = ca.fmin(ca.fmax(c_r, P["xlo"][jj]), P["xhi"][jj])
            u_full[st.command_idx[r]] = c_r
        d_full = ca.SX.zeros(st.n_d, 1)
        if m:
            d_l = ca.mtimes(P["H"], W_st[:, i])
            for r, ch in enumerate(st.channel_idx):
                d_full[ch] = d_full[ch] + d_l[r]
        t_i = t + float(tab.c[i]) * h
        F_cols.append(ca.vertcat(plant.rhs(x_i, x_tau, u_full, d_full, t_i), adot))
        inside.append(plant.inside(x_i, u_full, d_full, t_i))
    F = ca.horzcat(*F_cols)
    R = V - ca.repmat(z_k, s, 1) - h * ca.vec(ca.mtimes(F, ca.DM(np.asarray(tab.A)).T))
    U_all = ca.vec(ca.horzcat(*U_cols)) if U_cols else ca.SX(0, 1)
    residual = ca.Function("stage_residual", [V, ctx, t_in, ps], [R])
    # what the step reports besides the stages: no plant evaluation in it (the code holds the plant once)
    outputs = ca.Function("stage_outputs", [V, ctx, t_in, ps], [U_all, xt_last, ca.mmin(ca.vertcat(*inside))])
    jac_sx = ca.Function("stage_jacobian", [V, ctx, t_in, ps], [ca.jacobian(R, V)])

    # -- the step, MX -------------------------------------------------------------
    acc = ca.MX.sym("acc", st.acc_size)
    t_k = ca.MX.sym("t_k", st.n_time)
    p = ca.MX.sym("p", lay.size)
    Pm = lay.unpack(p)
    p_stage = p[:lay.stage_size]
    zk = acc[:n_z]
    wk = acc[n_z:n_z + m]
    Wmat = ca.reshape(acc[n_z + m:], n_z, q * Nw)  # column b q + l: block b, node l
    parts = [zk]
    if quad:
        parts.append(ca.mtimes(Pm["Wwin"], ca.vec(Wmat[sidx, :])))
    if m:
        parts.append(ca.mtimes(Pm["Ec"], wk))
    if st.n_plant_delay:
        b = Nw - st.n_plant_delay
        parts.append(ca.vec(Wmat[:n, b * q + 1:b * q + 1 + s]))
    context = ca.vertcat(*parts)

    # predictor: the last block's collocation polynomial, extrapolated, shifted to start at z_k
    last = Wmat[:, (Nw - 1) * q:Nw * q]
    L_ext = lagrange_matrix(tab.nodes, 1.0 + np.asarray(tab.c))  # (s, q)
    L_ext[:, -1] -= 1.0
    Vk = ca.vec(ca.repmat(zk, 1, s) + ca.mtimes(last, ca.DM(L_ext).T))
    if newton == "frozen":
        for _ in range(iterations):
            Vk = Vk - ca.mtimes(Pm["J0inv"], residual(Vk, context, t_k, p_stage))
    else:
        J_fixed = jac_sx(Vk, context, t_k, p_stage) if newton == "simplified" else None
        for _ in range(iterations):
            J = J_fixed if J_fixed is not None else jac_sx(Vk, context, t_k, p_stage)
            Vk = Vk - ca.solve(J, residual(Vk, context, t_k, p_stage), "qr")
    R_end = residual(Vk, context, t_k, p_stage)
    U_end, xt_end, inside_end = outputs(Vk, context, t_k, p_stage)
    Z_end = ca.reshape(Vk, n_z, s)
    w_next = ca.mtimes(Pm["Eh"], wk) if m else ca.MX(0, 1)
    acc_next = ca.vertcat(Z_end[:, s - 1], w_next, acc[n_z + m + q * n_z:], ca.vec(ca.horzcat(zk, Z_end)))
    out = ca.vertcat(Vk, w_next, U_end, xt_end, ca.mmax(ca.fabs(R_end)), inside_end)
    step = ca.Function("collocation_step", [acc, t_k, p], [acc_next, out], ["acc", "t_k", "p"],
                       ["acc_next", "out"])
    Vs = ca.MX.sym("V", s * n_z)
    jac = ca.Function("step_jacobian", [Vs, acc, t_k, p], [jac_sx(Vs, context, t_k, p_stage)])
    return StepProgram(step=step, structure=st, params=lay,
                       layout=OutputLayout(n_z=n_z, stages=s, m=m, p_law=p_l, n_law=n_l),
                       newton=newton, iterations=iterations, stage_jacobian=jac)
