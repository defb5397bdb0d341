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
# # The example of Liu et al. (2022), Section V, reproduced
#
# The delay model $\dot x = A_0 x + A_1 x(t-\tau) + B u + D w$ with the paper's data, its
# delay-free matrix $A = A_0 + e^{-\tau A} A_1$ (Newton's method), the characteristic roots,
# the law of eqs (23)-(25), a check of the printed $P$ and $P_1$, and the closed loop of
# the *transformed* system $\dot{\tilde x} = A\tilde x + Bu + Dw$, $\dot w = G w$, solved
# exactly with the matrix exponential of the augmented system (no DDE simulator here).

# %%
import numpy as np
import scipy.linalg as sla
from IPython.display import Markdown, display

import auv_symbolic as auv
from auv_symbolic.examples import liu2022
from auv_symbolic.plotting.spectra import plot_law_spectrum, plot_wave_spectrum
from auv_symbolic.plotting import new_figure, signal_label

np.set_printoptions(precision=5, suppress=True)

# %% [markdown]
# ## Delay-free matrix A

# %%
paper = liu2022.model()
dfree = auv.delay_free(paper)
print(dfree)
print("A =\n", dfree.A)
print("relative residuals of the iterates:", np.array(dfree.residual_history))
print("eig(A) =", dfree.eigenvalues)
print("sigma_min(Delta(lambda))/||Delta|| at eig(A):", dfree.eigenvalue_check)
print("fixed-point contraction:", dfree.contraction)

# %% [markdown]
# ## Characteristic roots of the open-loop delay system
#
# Chebyshev collocation of the infinitesimal generator, refined by Newton on
# $\det(sI - A_0 - A_1 e^{-s\tau}) = 0$. Doubling the discretisation does not move them.

# %%
roots = auv.characteristic_roots(paper, count=9, n_nodes=24)
roots2 = auv.characteristic_roots(paper, count=9, n_nodes=48)
print(roots.roots)
print("max change on doubling N:", np.abs(roots.roots - roots2.roots).max())
print("eigenvalues of A are roots number", dfree.match_roots(roots))

# %% [markdown]
# ## The law (eqs 24-25)

# %%
exo = liu2022.exosystem()
law = auv.design_law(dfree, Q=liu2022.Q, R=liu2022.R, exosystem=exo, root_count=9)
print(law)
print("P =\n", law.P, "\nP1 =\n", law.P1, "\nK =", law.K, "\nK_w =", law.K_w)
print("closed-loop eig(A - BK):", law.closed_loop_eigenvalues)
print("uncontrolled roots (stay in the closed loop):", law.uncontrolled_roots)

# %%
fig = plot_law_spectrum(law)
fig

# %% [markdown]
# ## The printed P and P1 against the equations
#
# The paper prints $P = [[1.2826, 0.2403], [0.2403, 0.4056]]$ and
# $P_1 = [[-0.1384, -0.2723], [-0.0886, -0.2152]]$. Their residuals in eqs (24)-(25)
# and the plausible alternative readings:

# %%
out = liu2022.reproduce()
print("max-entry CARE residual of the printed P:", out["printed_P_care_residual"])
print("max-entry Sylvester residual of the printed P, P1:", out["printed_P1_sylvester_residual"])
print("best A of all for the printed P, P1 (least squares):",
      {k: round(v["residual"], 4) for k, v in out["best_consistent_A"].items()})
display(Markdown(liu2022.readings_table()))

# %% [markdown]
# ## Closed loop of the transformed system
#
# $z = (\tilde x, w)$, $\dot z = M z$ with $M = [[A - BK, DH - BK_w], [0, G]]$; zero history,
# so $\tilde x(0) = x(0) = 0$; the paper's exosystem initial values $w(0) = (c, c)$,
# $c \in \{-10, -2, 1, 10, 30\}$.

# %%
M = law.augmented_matrix()
h, T = 0.02, 30.0
t = np.arange(0.0, T + h / 2, h)
E = sla.expm(M * h)
fig, axes = new_figure(3, 1, figsize=(7, 7), sharex=True)
for c in liu2022.W0_VALUES:
    z = np.empty((4, t.size))
    z[:, 0] = np.r_[0.0, 0.0, c, c]
    for k in range(1, t.size):
        z[:, k] = E @ z[:, k - 1]
    u = law.control(z[:2], z[2:])
    axes[0].plot(t, z[0], label=f"w0 = {c:g}")
    axes[1].plot(t, z[1])
    axes[2].plot(t, u[0])
axes[0].set_ylabel(signal_label("x1", tilde=True)[0])  # the transformed state, $\tilde{x}_{1}$
axes[1].set_ylabel(signal_label("x2", tilde=True)[0])
axes[2].set_ylabel("$u$")
axes[2].set_xlabel("$t$ (s)")
fig.suptitle("closed loop of the transformed system (the paper's data are dimensionless)")
axes[0].legend(fontsize=8)
fig

# %% [markdown]
# The analytic cost (21) from the Lyapunov equation on the augmented system, against
# the integral along the exact solution (Simpson's rule on a 0.01 s grid, to 200 s, where
# the slowest mode, exp(-0.1 t) of G, has decayed below 1e-8).

# %%
from auv_symbolic.costs import quadratic_cost

h2 = 0.01
E2 = sla.expm(M * h2)
t_long = np.arange(0.0, 200.0 + h2 / 2, h2)
z = np.empty((4, t_long.size))
z[:, 0] = np.r_[0.0, 0.0, 1.0, 1.0]
for k in range(1, t_long.size):
    z[:, k] = E2 @ z[:, k - 1]
J_exact = law.cost(np.zeros(2), [1.0, 1.0])
J_num = quadratic_cost(t_long, z[:2], law.control(z[:2], z[2:]), law.Q, law.R)
print(f"J analytic = {J_exact:.12f}, J integrated = {J_num:.12f}, difference {abs(J_exact - J_num):.1e}")

# %% [markdown]
# ## Waves: a JONSWAP sea as a harmonic exosystem

# %%
sea = auv.Jonswap(hs=2.0, tp=8.0)
waves = auv.wave_exosystem(sea, n_components=6, seed=1, depth=10.0)
print(waves, "\nencounter frequencies:", np.round(waves.info["omega_encounter"], 4))
fig = plot_wave_spectrum(sea, waves)
fig

# %% [markdown]
# ## Checks

# %%
assert dfree.residual <= 1e-12 and dfree.iterations <= 10
assert np.all(dfree.eigenvalue_check <= 1e-13)
assert sorted(dfree.match_roots(roots).tolist()) == [0, 1]
assert np.abs(roots.roots - roots2.roots).max() <= 1e-8
assert law.care_residual <= 1e-12 and law.sylvester_residual <= 1e-12
assert np.all(law.closed_loop_eigenvalues.real < 0) and np.all(law.uncontrolled_roots.real < -20)
assert out["printed_P_care_residual"] > 1.0 and out["printed_P1_sylvester_residual"] > 0.1
assert abs(J_exact - J_num) <= 1e-8 * max(1.0, J_exact)
assert waves.marginally_stable and waves.n_states == 12
