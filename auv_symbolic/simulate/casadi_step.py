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

The graph is matrix-level (MX) with one SX function per stage evaluation of
the plant (``stage_rhs``, mapped over the s stages): the generated C code
holds the plant's right-hand side once, however many Newton iterations call
it, so a compile takes seconds, not tens of seconds, and the cost of building
does not grow with the delay window (the window is only sliced).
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

    @property
    def size(self) -> int:
        return sum(r * c for _, r, c in self.fields)

    @classmethod
    def of(cls, st: LoopStructure, newton: str) -> "ParameterLayout":
        s, q, m, p_l, n_l = st.stages, st.stages + 1, st.m, st.p_l, st.n_l
        fields = []
        if p_l:
            fields.append(("K", p_l, n_l))
            if st.feedforward:
                fields.append(("K_w", p_l, m))
            if st.n_law_delay:
                fields += [("Wwin", s * n_l, st.n_window * q * n_l), ("Wcur", s * n_l, q * n_l)]
            if st.saturated:
                fields += [("lo", p_l, 1), ("hi", p_l, 1)]
            if st.n_a:
                fields.append(("Tinv", st.n_a, 1))
        if m:
            fields += [("Ec", s * m, m), ("Eh", m, m), ("H", st.n_h, m)]
        if newton == "frozen":
            fields.append(("J0inv", s * st.n_z, s * st.n_z))
        if not fields:  # an empty input makes mapaccum emit a copy of nothing, which C compilers warn about
            fields.append(("unused", 1, 1))
        return cls(tuple(fields))

    def unpack(self, p) -> dict[str, Any]:
        """The named matrices of a CasADi parameter vector ``p``."""
        import casadi as ca

        out, off = {}, 0
        for name, r, c in self.fields:
            out[name] = ca.reshape(p[off:off + r * c], r, c)
            off += r * c
        return out

    def pack(self, vals: LoopValues, J0inv: np.ndarray | None = None) -> np.ndarray:
        """The parameter vector of ``vals`` (and the frozen Newton matrix)."""
        s = vals.Ec.shape[0]
        source = {"K": vals.K, "K_w": vals.K_w, "lo": vals.lo, "hi": vals.hi, "Tinv": vals.Tinv, "unused": 0.0,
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
        ``(acc, t_k, p) -> (acc_next, out)``; ``out`` rows as :class:`OutputLayout`.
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
        J0 = np.array(self.stage_jacobian(np.zeros(nV), np.zeros(st.acc_size), 0.0, p_without))
        return np.linalg.inv(J0)


def build_step(plant, st: LoopStructure, tab: RadauTableau, *, newton: str, iterations: int) -> StepProgram:
    """Build the collocation step of the closed loop ``st`` on ``plant``.

    Parameters
    ----------
    plant : PlantProtocol
        Its ``rhs`` (and ``inside``, the domain) become the SX function of one stage.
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
    """
    import casadi as ca

    s, q = tab.stages, tab.stages + 1
    n, n_z, n_a, m = st.n_x, st.n_z, st.n_a, st.m
    p_l, n_l, Nw, h = st.p_l, st.n_l, st.n_window, st.h
    sidx, uidx, act = list(st.state_idx), list(st.input_idx), list(st.act_idx)
    lay = ParameterLayout.of(st, newton)

    # one stage of the plant: SX, inlined model; mapped over the stages (the C code holds it once)
    z, zt = ca.SX.sym("z", n), ca.SX.sym("z_tau", n)
    u, d, t = ca.SX.sym("u", st.n_u), ca.SX.sym("d", st.n_d), ca.SX.sym("t")
    stage_rhs = ca.Function("stage_rhs", [z, zt, u, d, t], [plant.rhs(z, zt, u, d, t), plant.inside(z, u, d, t)])
    rhs_all = stage_rhs.map(s)

    acc = ca.MX.sym("acc", st.acc_size)
    t_k = ca.MX.sym("t_k")
    p = ca.MX.sym("p", lay.size)
    V = ca.MX.sym("V", s * n_z)
    P = lay.unpack(p)
    z_k, w_k = acc[:n_z], acc[n_z:n_z + m]
    Wmat = ca.reshape(acc[n_z + m:], n_z, q * Nw)  # column b q + l: block b, node l
    times = t_k + ca.DM(np.asarray(tab.c).reshape(1, -1)) * h

    # Python-side selections (constants): the law's inputs in the plant's, the channels
    Su = np.zeros((st.n_u, p_l))
    Su[uidx, range(p_l)] = 1.0
    Sd = np.zeros((st.n_d, st.n_h))
    Sd[list(st.channel_idx), range(st.n_h)] = 1.0

    def stage_values(Vs, accs, ts, ps):
        """F (n_z, s), applied inputs (p_l, s), x_tilde (n_l, s), inside (1, s) at the stage values Vs."""
        P_ = lay.unpack(ps)
        zk, wk = accs[:n_z], accs[n_z:n_z + m]
        Wm = ca.reshape(accs[n_z + m:], n_z, q * Nw)
        tms = ts + ca.DM(np.asarray(tab.c).reshape(1, -1)) * h
        Z = ca.reshape(Vs, n_z, s)
        X = Z[:n, :]
        b = Nw - st.n_plant_delay
        Xtau = Wm[:n, b * q + 1:b * q + 1 + s] if st.n_plant_delay else X
        Wst = ca.reshape(ca.mtimes(P_["Ec"], wk), m, s) if m else ca.MX(0, s)
        Ufull = ca.MX.zeros(st.n_u, s)
        Adot = ca.MX(0, s)
        Uapp = ca.MX(0, s)
        Xt = ca.MX(0, s)
        if p_l:
            Xt = X[sidx, :]
            if st.n_law_delay:
                win_law = ca.vec(Wm[sidx, :])
                cur_law = ca.vec(ca.horzcat(zk, Z)[sidx, :])
                Xt = Xt + ca.reshape(ca.mtimes(P_["Wwin"], win_law) + ca.mtimes(P_["Wcur"], cur_law), n_l, s)
            Ucmd = -ca.mtimes(P_["K"], Xt)
            if st.feedforward:
                Ucmd = Ucmd - ca.mtimes(P_["K_w"], Wst)
            if st.saturated:
                Ucmd = ca.fmin(ca.fmax(Ucmd, ca.repmat(P_["lo"], 1, s)), ca.repmat(P_["hi"], 1, s))
            Uapp = Ucmd
            if n_a:
                Apos = Z[n:, :]
                Adot = (Ucmd[act, :] - Apos) * ca.repmat(P_["Tinv"], 1, s)
                keep = np.ones(p_l)
                keep[act] = 0.0
                Sa = np.zeros((p_l, n_a))
                Sa[act, range(n_a)] = 1.0
                Uapp = ca.mtimes(ca.DM(np.diag(keep)), Ucmd) + ca.mtimes(ca.DM(Sa), Apos)
            Ufull = ca.mtimes(ca.DM(Su), Uapp)
        Dfull = ca.mtimes(ca.DM(Sd), ca.mtimes(P_["H"], Wst)) if m else ca.MX.zeros(st.n_d, s)
        Xdot, inside = rhs_all(X, Xtau, Ufull, Dfull, tms)
        return ca.vertcat(Xdot, Adot), Uapp, Xt, inside

    F, Uapp, Xt, inside = stage_values(V, acc, t_k, p)
    R = V - ca.repmat(z_k, s, 1) - h * ca.vec(ca.mtimes(F, ca.DM(np.asarray(tab.A)).T))
    residual = ca.Function("stage_residual", [V, acc, t_k, p], [R])
    outputs = ca.Function("stage_outputs", [V, acc, t_k, p],
                          [R, ca.vec(Uapp), Xt[:, s - 1] if p_l else ca.MX(0, 1), ca.mmin(inside)])
    jac = ca.Function("stage_jacobian", [V, acc, t_k, p], [ca.jacobian(R, V)])

    # predictor: the last block's collocation polynomial, extrapolated, shifted to start at z_k
    last = Wmat[:, (Nw - 1) * q:Nw * q]
    L_ext = lagrange_matrix(tab.nodes, 1.0 + np.asarray(tab.c))  # (s, q)
    L_ext[:, -1] -= 1.0
    Vk = ca.vec(ca.repmat(z_k, 1, s) + ca.mtimes(last, ca.DM(L_ext).T))
    if newton == "frozen":
        J0inv = P["J0inv"]
        for _ in range(iterations):
            Vk = Vk - ca.mtimes(J0inv, residual(Vk, acc, t_k, p))
    else:
        J_fixed = jac(Vk, acc, t_k, p) if newton == "simplified" else None
        for _ in range(iterations):
            J = J_fixed if J_fixed is not None else jac(Vk, acc, t_k, p)
            Vk = Vk - ca.solve(J, residual(Vk, acc, t_k, p), "qr")
    R_end, U_end, xt_end, inside_end = outputs(Vk, acc, t_k, p)
    Z_end = ca.reshape(Vk, n_z, s)
    w_next = ca.mtimes(P["Eh"], w_k) if m else ca.MX(0, 1)
    acc_next = ca.vertcat(Z_end[:, s - 1], w_next, acc[n_z + m + q * n_z:], ca.vec(ca.horzcat(z_k, Z_end)))
    out = ca.vertcat(Vk, w_next, U_end, xt_end, ca.mmax(ca.fabs(R_end)), inside_end)
    step = ca.Function("collocation_step", [acc, t_k, p], [acc_next, out], ["acc", "t_k", "p"],
                       ["acc_next", "out"])
    return StepProgram(step=step, structure=st, params=lay,
                       layout=OutputLayout(n_z=n_z, stages=s, m=m, p_law=p_l, n_law=n_l),
                       newton=newton, iterations=iterations, stage_jacobian=jac)
