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
# # 03 — Does the law designed on the linearisation hold on the nonlinear delayed vehicle?
#
# NPS AUV II, straight and level at 1.5 m/s and 10 m depth. The hull's
# hydrodynamic loads act on the state of `tau = 0.2 s` ago (fluid memory
# modelled as a pure delay). We design the paper's optimal
# disturbance-suppression law on the heave-pitch subsystem `[w, q, z_d, theta]`
# with the stern plane, against a JONSWAP sea, and simulate it on
#
# * the linearised whole vehicle (12 states, the law acting by name), and
# * the nonlinear delayed 6-DOF model, with the fins saturating at ±20°.
#
# If the model is smooth at the trim point, the two responses differ by a
# term of second order in the disturbance amplitude: on a log-log plot the
# difference has slope 2 until the fins saturate or the quadratic terms take over.

# %%
import numpy as np

import auv_symbolic as auv
from auv_symbolic.app.case import CaseConfig, build_case
from auv_symbolic.compare import amplitude_sweep, loglog_slope, nonlinear_remainder_by_term
from auv_symbolic.plotting.compare import plot_amplitude_sweep, plot_responses
from auv_symbolic.plotting.spectra import plot_law_spectrum

# the demo's design case (vehicle, delay, trim, subsystem, weights, sea), set up as the demo does
cfg = CaseConfig(t_end=30.0)
case = build_case(cfg)
model, op, lin_full, lin, waves, law = case.model, case.op, case.linear_full, case.linear, case.waves, case.law
print(op.u, op.residual)
print(lin)
print("K =", law.K)

# %% [markdown]
# ## The spectrum: what the law moves and what it cannot
# The delay-free transformation gives `A = A0 + expm(-tau A) A1`; the law
# places `eig(A - BK)`. The characteristic roots of the delay system that are
# not eigenvalues of `A` stay where they are (here far in the left half-plane).

# %%
plot_law_spectrum(law)

# %% [markdown]
# ## Linear against nonlinear at the nominal sea

# %%
plant_linear = case.linear_plant()        # auv.LinearPlant(lin_full)
plant_nonlinear = case.nonlinear_plant()  # auv.NonlinearPlant(model, op, saturation=True)
w0 = waves.w0
runs = {
    "linear": auv.simulate(plant_linear, law, waves, w0=w0, t_end=cfg.t_end, h=cfg.step),
    "nonlinear": auv.simulate(plant_nonlinear, law, waves, w0=w0, t_end=cfg.t_end, h=cfg.step),
    "nonlinear, open loop": auv.simulate(auv.NonlinearPlant(model, op), None, waves, w0=w0,
                                         t_end=cfg.t_end, h=cfg.step),
}
comparison = auv.compare(runs["linear"], runs["nonlinear"], states=cfg.states, inputs=cfg.inputs)
print(comparison.table())
plot_responses(runs, states=cfg.states, inputs=cfg.inputs)

# %% [markdown]
# ## The difference against the amplitude of the sea
# We scale the wave state by `a` and measure the largest difference
# (normalised by the linear response at the smallest amplitude).

# %%
amplitudes = [0.03, 0.1, 0.3, 3.0, 6.0]
saturated = []


def run(scale):
    nonlinear = auv.simulate(plant_nonlinear, law, waves, w0=scale * w0, t_end=cfg.t_end, h=cfg.step)
    k = list(model.input_names).index("delta_s")
    saturated.append(float(np.mean(np.abs(nonlinear.u[k]) >= model.input_upper[k] - 1e-9)))
    return auv.simulate(plant_linear, law, waves, w0=scale * w0, t_end=cfg.t_end, h=cfg.step), nonlinear


sweep = amplitude_sweep(run, amplitudes, states=cfg.states, fit_range=(0.03, 0.3))
print(f"slope over 0.03-0.3: {sweep.slope:.3f}; fraction of time at the stern-plane limit: {saturated}")
plot_amplitude_sweep(sweep)

# %% [markdown]
# ## Why they part at large amplitude
# The part of each model term that its linearisation misses, along the
# nonlinear run at the largest amplitude (as an acceleration): the
# hydrodynamic products (`u w`, `u q`) and the fin forces (`u^2 delta`) dominate,
# and the stern plane sits at its limit part of the time.

# %%
big = auv.simulate(plant_nonlinear, law, waves, w0=amplitudes[-1] * w0, t_end=cfg.t_end, h=cfg.step)
remainder = nonlinear_remainder_by_term(model, op, big)
for name, value in sorted(remainder.items(), key=lambda kv: -kv[1]):
    print(f"{name:18s} {value:.3e}")

# %% [markdown]
# ## Disturbance off: the law on the nonlinear delayed plant
# Start 0.5 m deep of the trim depth and 2° nose up, with no waves.

# %%
x_start = np.array(op.x)
for name, offset in {"z_d": 0.5, "theta": np.radians(2.0)}.items():
    x_start[model.state_names.index(name)] += offset
decay = auv.simulate(plant_nonlinear, law, waves, w0=np.zeros(waves.n_states), t_end=60.0, h=cfg.step,
                     history=lambda t: op.reference_state(t) + (x_start - op.x)[:, None])
plot_responses({"nonlinear, no waves": decay}, states=cfg.states, inputs=cfg.inputs)

# %% [markdown]
# ## Commanded responses: a stern-plane step and a depth change
# `simulate(..., commands={"delta_s": Step(t0, size)})` adds a signal to the law's
# command before saturation (also `Ramp`, `Sampled` samples, or any vectorised
# callable of time; named by the plant's inputs). `reference={"z_d": Ramp(...)}`
# moves the operating point the law regulates around: the law acts on
# `x - x_ref(t)`, `x_ref` the trim with the depth offset. Both are numbers fed to
# the compiled step, so a new signal builds nothing. The waves are off here.

# %%
from auv_symbolic.app.manoeuvres import plot_depth_changes, plot_stern_plane_steps, run_manoeuvres
from auv_symbolic.simulate.commands import Ramp, Step

calm = np.zeros(waves.n_states)
five = {"delta_s": Step(1.0, np.radians(5.0))}
step_runs = {name: auv.simulate(plant, law, None, w0=calm, t_end=10.0, commands=five)
             for name, plant in (("linear, 5 deg step", plant_linear), ("nonlinear, 5 deg step", plant_nonlinear))}
print(auv.compare(*step_runs.values(), states=cfg.states, inputs=cfg.inputs).table())
plot_responses(step_runs, states=cfg.states, inputs=cfg.inputs)

# %% [markdown]
# ### Steps of 2, 5, 10 and 20 degrees, and depth changes of 1, 2, 5 and 10 m
# The largest difference over the law's states against the step (log-log): the
# slope is 2 in the small-step limit (second order) and grows with the step (a
# cubic part); the middle panel divides the pitch difference by the step squared,
# which would give one curve if the difference were purely second order.

# %%
man = run_manoeuvres(case)
print(f"slope over {man.steps.fit_range[0]:g}-{man.steps.fit_range[1]:g} deg: {man.steps.slope:.2f}; "
      f"between successive steps: {np.round(man.steps.extra['slopes_between_steps'], 2)}")
plot_stern_plane_steps(man)

# %% [markdown]
# The depth changes (a 10 s ramp of the reference) at 1.5 m/s. Up to 5 m the
# stern plane stays inside its limits and the depth difference grows as the cube
# of the change, like the depth the kinematics alone misses
# (`sin(theta) - theta`, odd in the pitch angle); at 10 m the fin sits at its
# limit for almost half the run and the nonlinear vehicle lags behind. Removing
# the saturation from the nonlinear plant shows how much of the difference each
# cause carries (last panel).

# %%
for size, d in man.depth.items():
    print(f"{size:4g} m: max |dz| {d['comparison']['z_d'].max_abs:.3g} m (without saturation "
          f"{d['comparison_unsaturated']['z_d'].max_abs:.3g} m), kinematics alone {d['kinematic_drift']:.3g} m, "
          f"peak pitch {d['pitch_peak_deg']:.3g} deg, fin at its limit {100 * d['saturated_fraction']:.0f} % of the run")
plot_depth_changes(man)

# %% [markdown]
# ## Checks

# %%
assert op.residual < 1e-10
assert np.all(law.closed_loop_eigenvalues.real < 0)
# the roots the law cannot move: open-loop characteristic roots that are not eigenvalues of A
roots = np.asarray(auv.characteristic_roots(lin, count=12).roots)
eig_a = np.linalg.eigvals(law.A)
unmoved = [r for r in roots if np.min(np.abs(eig_a - r)) > 1e-6 * (1 + abs(r))]
assert len(unmoved) >= 2 and np.all(np.real(unmoved) < 0)
# second order in the amplitude over a decade
assert abs(loglog_slope(sweep.amplitudes[:3], sweep.max_abs[:3]) - 2.0) < 0.2
# small seas: linear is within 1 %; the largest sea saturates the fin and they part
assert sweep.comparisons[0].max_rel < 0.01
assert saturated[0] == 0.0 and saturated[-1] > 0.0
assert sweep.comparisons[-1].max_rel > 10 * sweep.comparisons[0].max_rel
# the hydrodynamic and fin terms explain the difference, not restoring or current
assert max(remainder, key=remainder.get) in ("hydrodynamics", "control_surfaces")
# with the waves off the nonlinear delayed loop decays
idx = [decay.state_names.index(n) for n in cfg.states]
assert np.all(np.abs(decay.x_dev[idx, -1]) < 1e-3 * np.abs(decay.x_dev[idx, 0]).max())
# commanded responses: second order for small steps, the 5 m depth change reached, the 10 m one saturating
assert 1.7 < man.steps.slope < 2.6
assert abs(man.depth[5.0]["final_error"]) < 0.05
assert all(man.depth[s]["saturated_fraction"] == 0.0 for s in (1.0, 2.0, 5.0))
assert man.depth[10.0]["saturated_fraction"] > 0.0
