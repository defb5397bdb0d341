# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 — Trim and exact linearisation of NPS AUV II over its speed range
#
# We trim NPS AUV II straight and level from 0.4 m/s to 1.85 m/s (it tops out at
# 1.885 m/s at 1500 rpm with the fins at zero), linearise exactly at every trim in
# one vectorised CasADi call, look at how the open-loop eigenvalues move with
# speed, and compare python-control's finite-difference Jacobian with the exact one.
#
# The linear models are in deviation coordinates about the trim *trajectory*
# `x*(t) = x + xdot t` (x_n grows at the speed); nothing in the model depends on
# x_n or y_e, so their columns of A0 are exact zeros.

# %%
import time

import numpy as np

import auv_symbolic as auv
from auv_symbolic.jacobians import jacobian_sparsity
from auv_symbolic.linearise import linearise, linearise_many
from auv_symbolic.plotting.linear import plot_eigenvalues, plot_eigenvalues_vs_speed, plot_sparsity
from auv_symbolic.trim import StraightLevel, SteadyTurn, trim

model = auv.build_model("nps_auv2")
model

# %% [markdown]
# ## Trim over the speed range
# Reference (MSS `npsauv.m`, Healey's propeller): at straight-level trim the
# propeller ratio is 1, so the shaft speed is `n = u / 0.012` rad/s = 795.775 u rpm.

# %%
speeds = np.linspace(0.4, 1.85, 12)
t0 = time.perf_counter()
ops = [trim(model, StraightLevel(speed=s)) for s in speeds]
t_trim = time.perf_counter() - t0
rpm = np.array([op.u[model.input_names.index("n_rpm")] for op in ops])
residuals = np.array([op.residual for op in ops])
fins = np.array([op.u[:4] for op in ops])
for s, n, r in zip(speeds, rpm, residuals):
    print(f"U = {s:5.3f} m/s   n = {n:9.3f} rpm   795.775 U = {795.775 * s:9.3f}   residual {r:.1e}")
print(f"{len(ops)} trims in {t_trim:.2f} s")

# %% [markdown]
# Asking for more than the propeller can give is an error that names the limit:

# %%
try:
    trim(model, StraightLevel(speed=2.0))
except auv.TrimError as exc:
    limit_message = str(exc)
print(limit_message)

# %% [markdown]
# ## Exact linearisation at every trim, in one call

# %%
t0 = time.perf_counter()
lins = linearise_many(model, ops)
t_lin = time.perf_counter() - t0
print(f"{len(lins)} linear models in {t_lin * 1e3:.1f} ms; {lins[0]}")

# %% [markdown]
# The sway–yaw pair moves left in proportion to speed (every sway and yaw term of
# Healey's model is proportional to u); the heave–pitch pair gets better damped, while
# its real pole (set by the metacentric restoring moment, which does not grow with
# speed) stays slow.

# %%
fig = plot_eigenvalues_vs_speed(speeds, lins)
fig

# %%
lin15 = linearise(model, trim(model, StraightLevel(1.5)))
fig = plot_eigenvalues(lin15)
fig

# %%
fig = plot_sparsity(lin15, "A0", structure=jacobian_sparsity(model)["A0"])
fig

# %% [markdown]
# The heave–pitch subsystem by name, and a steady turn (roll and sideslip solved for):

# %%
heave_pitch = lin15.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"])
print(heave_pitch)
print("heave-pitch eigenvalues:", np.round(np.linalg.eigvals(heave_pitch.A0), 4))
turn = trim(model, SteadyTurn(speed=1.5, yaw_rate=0.04))
print(f"turn: phi = {turn.x[3]:.4f} rad, v = {turn.x[7]:.4f} m/s, delta_r = {turn.u[0]:.4f} rad, "
      f"n = {turn.u[-1]:.1f} rpm, radius {turn.info['turn_radius']:.1f} m")

# %% [markdown]
# ## python-control's finite-difference Jacobian against the exact one
# `control.linearize` perturbs each state and input by 1e-6 (forward differences).
# The reference is a complex-step Jacobian (an independent complex replay of the
# model's expression graph: no subtractive cancellation, exact to round-off).
# The comparison is made off the trim, where the model is smooth; at v = w = q = r = 0 the
# cross-flow speed `sqrt(v^2 + w^2) + 1e-6` bends on a 1e-6 scale, the size of the
# finite-difference step itself.

# %%
import control

from auv_symbolic._complex_step import complex_step_jacobians
from auv_symbolic._model_cache import sx_function

p, m = model.n_inputs, model.n_disturbances
sys = control.nlsys(lambda t, x, uw, params: model.xdot(x, uw[:p], uw[p:]), None,
                    states=12, inputs=p + m, outputs=12, name="nps_auv2")
x_pt = ops[8].x + np.array([0, 0, 0, 0.05, 0.03, 0.1, 0.0, 0.08, 0.05, 0.02, 0.02, 0.03])
u_pt, w_pt = ops[8].u.copy(), ops[8].w
u_pt[:4] = [0.05, -0.04, 0.02, 0.03]
t0 = time.perf_counter()
ss = control.linearize(sys, x_pt, np.concatenate([u_pt, w_pt]))
t_ctrl = time.perf_counter() - t0
exact = auv.linearise_arrays(model, x_pt[None], u_pt[None], w_pt[None])
J = complex_step_jacobians(sx_function(model), [x_pt, x_pt, u_pt, w_pt])[0]  # [A0 A1 B D] side by side
n = model.n_states
cs_A0, cs_A1, cs_B, cs_D = J[:, :n], J[:, n:2 * n], J[:, 2 * n:2 * n + p], J[:, 2 * n + p:]
ref = np.hstack([cs_A0 + cs_A1, cs_B, cs_D])
ours = np.hstack([exact.A0[0] + exact.A1[0], exact.B[0], exact.D[0]])
theirs = np.hstack([ss.A, ss.B])
err_ours = np.max(np.abs(ours - ref)) / np.max(np.abs(ref))
err_ctrl = np.max(np.abs(theirs - ref)) / np.max(np.abs(ref))
print(f"python-control: max relative error {err_ctrl:.2e} ({t_ctrl * 1e3:.1f} ms)")
print(f"exact (CasADi): max relative error {err_ours:.2e}")

# %% [markdown]
# ## Checks

# %%
assert np.all(residuals <= 1e-10)
assert np.allclose(rpm, 795.775 * speeds, rtol=1e-6)
assert abs(trim(model, StraightLevel(1.5)).u[-1] - 1193.662) < 1e-3
assert np.max(np.abs(fins)) <= 1e-9
assert "1.88496" in limit_message and "n_rpm" in limit_message

# %%
for lin in lins:
    assert np.all(lin.A0[:, :2] == 0.0)  # nothing depends on x_n or y_e
    ev = np.linalg.eigvals(lin.A0 + lin.A1)
    nonzero = ev[np.abs(ev) > 1e-9]
    assert np.all(nonzero.real < 0.0)  # open-loop stable apart from the integrators
# sway-yaw: every (v, r) term of the Healey model is proportional to u, and there is no
# restoring force in sway or yaw, so its eigenvalues scale exactly with the speed
sway_yaw = np.array([np.sort(np.linalg.eigvals(l.select(states=["v", "r"]).A0).real) for l in lins])
assert np.allclose(sway_yaw / speeds[:, None], sway_yaw[0] / speeds[0], rtol=1e-9)

# %%
assert err_ours <= 1e-12
assert 1e-9 < err_ctrl < 1e-4
assert abs(turn.xdot[5] - 0.04) == 0.0 and turn.residual <= 1e-10
