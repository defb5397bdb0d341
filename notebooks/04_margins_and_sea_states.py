# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 — How much margin does the law leave, how much delay does it tolerate, how far off depth in a sea?
#
# The demo's design case: NPS AUV II straight and level at 1.5 m/s and 10 m depth, the hull's
# hydrodynamic loads acting on the state of `tau = 0.2 s` ago, the paper's law designed on the
# heave-pitch subsystem `[w, q, z_d, theta]` with the stern plane, acting by name on the whole
# linearised vehicle. Everything here is computed on the **exact** delayed loop (the plant's
# `e^{-s tau}` and the law's distributed-delay memory in transfer form), with Pade approximants
# drawn beside it only to show what they cost:
#
# 1. frequency responses, exact against Pade;
# 2. the loop margins at the stern-plane input, and its Nyquist plot;
# 3. the interval of plant delays the fixed law tolerates, and the stability chart;
# 4. the standard deviations in a JONSWAP sea, predicted and simulated.
#
# The closing cells check each against numbers that do not share its code path.
# `auv-symbolic analyse` writes the same figures, `margins.json` and a `report.md`.

# %%
import numpy as np

import auv_symbolic as auv
from auv_symbolic.analysis import (abscissa_over_delay, closed_loop_roots, delay_interval, frequency_response,
                                   loop_margins, response_statistics)
from auv_symbolic.app.analyse import ensemble_statistics, feedback_only, stability_chart
from auv_symbolic.app.case import CaseConfig, build_case, wave_body
from auv_symbolic.plotting import new_figure
from auv_symbolic.plotting.analysis import (plot_bode, plot_nyquist, plot_rms, plot_singular_values,
                                            plot_stability_chart)

np.set_printoptions(precision=5, suppress=True)
cfg = CaseConfig()
case = build_case(cfg)
lin, law = case.linear_full, case.law       # the whole linearised vehicle; the law acts on it by name
print(lin)
print("K =", law.K)

# %% [markdown]
# ## 1. Frequency responses: the exact delay against Pade approximants
# The plant alone, stern plane to pitch, and the closed loop from the pitch wave moment to pitch.
# The legend gives each approximant's largest error relative to the response's peak.

# %%
omega = np.logspace(-2, 2, 600)
fig, axes = new_figure(2, 2, figsize=(13, 6.5), sharex=True)
plot_bode(lin, omega, input="delta_s", output="theta", pade_orders=(1, 2, 4), ax=axes[:, 0])
plot_bode(lin, omega, law=law, input="M_ext", output="theta", pade_orders=(1, 2, 4), ax=axes[:, 1])
fig

# %% [markdown]
# Singular values of the closed loop from the heave and pitch wave loads to depth and pitch
# (mixed units, so they depend on the units chosen; the axis says which).

# %%
fig = plot_singular_values(lin, omega, law=law, inputs=["Z_ext", "M_ext"], outputs=["z_d", "theta"],
                           pade_orders=(2,))
fig

# %% [markdown]
# ## 2. Loop margins
# The loop broken at the stern-plane input (with several actuators: each in turn, the others
# closed), on the exact delayed loop: gain margins, phase margin, the delay margin (the extra input
# delay that puts a root on the axis) and the balanced disk margin.

# %%
margins = loop_margins(lin, law)
print(margins)
print("crossover", margins.crossover_frequency, "rad/s; delay margin", margins.delay_margin, "s")
print("disk: gain factors", np.ravel(margins.disk_gain_range(margins.disk_margin)), "phase +-",
      margins.disk_phase(margins.disk_margin), "deg")

# %%
fig, (whole, near) = new_figure(1, 2, figsize=(12, 5.5))
plot_nyquist(lin, law, margins=margins, ax=whole)
plot_nyquist(lin, law, margins=margins, ax=near)
near.set_xlim(-2.5, 1.5)
near.set_ylim(-2.0, 2.0)
near.get_legend().remove()
near.set_title("around -1 and the unit circle")
fig

# %% [markdown]
# ## 3. The delay interval and the stability chart
# The law keeps its gain and its memory window of `tau = 0.2 s`; the vehicle's real delay `tau_p`
# is uncertain. The interval is found where a root crosses the imaginary axis (a frequency sweep,
# no Pade), for the whole vehicle and for the law's subsystem alone.

# %%
interval = delay_interval(lin, law)
interval_sub = delay_interval(case.linear, law)
print("whole vehicle:", interval, "crossing at", interval.omega_max, "rad/s")
print("heave-pitch subsystem alone:", interval_sub)
taus = np.unique(np.concatenate([np.linspace(0.0, 1.2, 17), interval.tau_max * np.array([0.99, 1.01])]))
abscissa = abscissa_over_delay(lin, law, taus)
fig = plot_stability_chart(taus, abscissa, intervals=interval, tau_design=law.tau)
fig

# %% [markdown]
# Over delay x speed: at each speed the case is set up again and its law designed for 0.2 s.

# %%
chart = stability_chart(cfg, [1.0, 1.5, 1.8], points=13)
print({f"{U:g} m/s": round(iv.tau_max, 4) for U, iv in zip(chart.speeds, chart.intervals)})
fig = plot_stability_chart(chart.taus, chart.abscissa, speeds=chart.speeds, intervals=list(chart.intervals),
                           tau_design=law.tau)
fig

# %% [markdown]
# ## 4. Sea-state statistics
# The standard deviation of each signal in the case's JONSWAP sea (head seas), predicted by
# integrating `S(omega) |G(j omega_e) H_w(omega) h|^2` over the spectrum through the wave-force map
# at the encounter frequency. The law is taken feedback-only: a real sea does not hand it its
# exosystem's state. Simulated: one `simulate_ensemble` of the linearised whole vehicle, each run in
# its own draw of 100 wave harmonics (its own seed: frequencies in their bins and phases), under the
# same feedback-only law; beside it two runs of the nonlinear delayed vehicle in the first two of
# those seas. `auv-symbolic analyse` runs 100 linear and 4 nonlinear runs.
#
# The error bars are the Monte Carlo standard error: with `v_k` run k's variance over its 600 s
# window, independent runs give `mean(v_k)` the standard error `sd(v_k) / sqrt(N)` (central limit
# theorem, `sd` measured from the runs), and `sigma = sqrt(mean v_k)` the relative standard error
# `sd(v_k) / (2 sqrt(N) mean v_k)` (delta method).

# %%
sea = auv.Jonswap(hs=cfg.hs, tp=cfg.tp)
stats = response_statistics(lin, law, sea, outputs=list(cfg.states), body=wave_body(case.vehicle),
                            limits=case.model)
print(stats)
print("significant values (4 std):", dict(zip(stats.names, stats.significant.round(4))))
print("fraction of time the stern plane would sit at its limits:", stats.saturation_fraction)
sim = ensemble_statistics(case, stats.names, plant="linear", runs=24, components=100, run_time=600.0)
sim_nl = ensemble_statistics(case, stats.names, plant="nonlinear", runs=2, components=100, run_time=200.0)
print(f"linear ensemble {sim.runs} runs in {sim.wall_time:.1f} s, nonlinear {sim_nl.runs} runs in "
      f"{sim_nl.wall_time:.1f} s")
fig = plot_rms(stats, sim.as_mapping(), spread=dict(zip(sim.names, sim.spread)), nonlinear=sim_nl.as_mapping(),
               nonlinear_spread=dict(zip(sim_nl.names, sim_nl.spread)))
fig

# %% [markdown]
# ## Checks against independent numbers

# %% [markdown]
# The exact open-loop response against the defining formula
# `C (j omega I - A0 - A1 e^{-j omega tau})^{-1} B`, evaluated here with a plain solve, and Pade
# approximants that converge to it as their order grows (below 1 rad/s, where `omega tau < 0.2`).

# %%
w5 = np.array([0.03, 0.3, 1.0, 3.0, 30.0])
fr = frequency_response(lin, w5, inputs=["delta_s"], outputs=["theta"])
j_u, j_y = lin.input_names.index("delta_s"), lin.output_names.index("theta")
direct = [(lin.C @ np.linalg.solve(1j * w * np.eye(lin.n_states) - lin.A0 - lin.A1 * np.exp(-1j * w * lin.tau),
                                   lin.B[:, j_u]))[j_y] for w in w5]
assert np.max(np.abs(fr.H[0, 0] - direct) / np.abs(direct)) < 1e-10
low = omega[omega < 1.0]
exact = frequency_response(lin, low, inputs=["delta_s"], outputs=["theta"]).H[0, 0]
errors = [np.max(np.abs(frequency_response(lin, low, inputs=["delta_s"], outputs=["theta"], pade_order=N).H[0, 0]
                        - exact) / np.abs(exact)) for N in (1, 2, 3)]
print("Pade errors below 1 rad/s, orders 1, 2, 3:", errors)
assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-6

# %% [markdown]
# The margins: the gain crossover is where the loop's magnitude is 1, and a disk margin can never
# promise more phase than the classical phase margin gives.

# %%
assert margins.closed_loop_abscissa < 0
assert float(margins.disk_phase(margins.disk_margin)[0]) <= float(margins.phase_margin[0]) + 1e-9
assert 0.5 < float(margins.crossover_frequency[0]) < 2.0 and float(margins.delay_margin[0]) > 1.0

# %% [markdown]
# The delay interval, confirmed two ways: by the characteristic roots just inside and outside its
# end (a Chebyshev collocation of the closed loop, not the frequency sweep that found it), and by
# simulating the linear closed loop from an offset, with no sea, at plant delays either side of it
# (0.78 s and 0.80 s: multiples of the 0.02 s step, like the design delay): it decays inside and
# grows outside, at the rate of the rightmost root.

# %%
t_max = interval.tau_max
inside = closed_loop_roots(lin, law, plant_tau=0.99 * t_max).spectral_abscissa
outside = closed_loop_roots(lin, law, plant_tau=1.01 * t_max).spectral_abscissa
print(f"rightmost root at 0.99 tau_max: {inside:.4g} 1/s, at 1.01 tau_max: {outside:.4g} 1/s")
assert inside < 0 < outside and 0.78 < t_max < 0.80


def growth_rate(tau_p, t_end=1200.0, start=400.0, window=20.0):
    """Slope (1/s) of the log of the largest deviation over 20 s windows from 400 s on (least squares), of
    the states the delay can move (positions and heading integrate)."""
    plant = auv.LinearPlant(lin.with_matrices(tau=tau_p))
    x0 = np.zeros(lin.n_states)
    x0[lin.state_names.index("z_d")], x0[lin.state_names.index("phi")] = 0.5, 0.03
    run = auv.simulate(plant, feedback_only(law), None, t_end=t_end, history=x0, h=0.02)
    rows = [k for k, n in enumerate(run.state_names) if n not in ("x_n", "y_e", "psi")]
    x = np.abs(run.x_dev[rows]).max(axis=0)
    starts = np.arange(start, t_end - window + 1e-9, window)
    envelope = [x[(run.t >= a) & (run.t < a + window)].max() for a in starts]
    return float(np.polyfit(starts, np.log(envelope), 1)[0])


rates = {tau_p: growth_rate(tau_p) for tau_p in (0.78, 0.80)}
roots = {tau_p: closed_loop_roots(lin, law, plant_tau=tau_p).spectral_abscissa for tau_p in rates}
print("simulated growth rate (1/s):", rates, "rightmost root:", roots)
assert rates[0.78] < 0.0 < rates[0.80]
assert all(abs(rates[t] / roots[t] - 1.0) < 0.05 for t in rates)


# %% [markdown]
# The predicted standard deviations against the linear ensemble: within three standard errors
# (plus 0.1 %: the sea is drawn between 0.1 % and 99.9 % of its energy). The nonlinear vehicle is
# reported beside it, not held to it: its difference is the effect of the nonlinearity.

# %%
rel = sim.std / stats.std - 1.0
print("linear ensemble / predicted - 1:", dict(zip(stats.names, rel.round(4))), "standard errors:",
      sim.spread.round(4))
print("nonlinear runs / predicted - 1:", dict(zip(stats.names, (sim_nl.std / stats.std - 1).round(4))))
assert np.all(sim.spread < 0.02)
assert np.all(np.abs(rel) < 3 * sim.spread + 1e-3)
