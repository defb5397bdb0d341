"""The Radau IIA tableau for every allowed number of stages (issue 10, item 3).

Each check is independent of the code under test: an 80-digit tableau built
from the definition (the roots of d^(s-1)/dt^(s-1) [t^(s-1) (t-1)^s] and the
simplifying condition C(s)), the simplifying conditions B(2s-1), C(s), D(s-1)
evaluated on the double tableau in exact rational arithmetic (small s) or at
80 digits (every s), the closed-form stability function (the (s-1, s) Pade
approximant of exp), and convergence orders measured from two step sizes.

Reproducers: ``simulate(..., stages=20)`` returned an error of 3.4e-5 on
x' = -x (the monomial-root tableau was wrong by 2e-2) and ``stages=25`` failed
with "a non-finite state"; both are now refused up front, and every s the
simulator accepts solves x' = -x to round-off.
"""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath as mp
import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.errors import SimulationError
from auv_symbolic.simulate import LinearPlant, simulate
from auv_symbolic.simulate.radau import MAX_STAGES, radau_iia, radau_nodes

ALL_STAGES = list(range(1, MAX_STAGES + 1))
DIGITS = 80


def exact_tableau(s: int):
    """(c, A) at 80 digits from the definition, without the code under test."""
    with mp.workdps(DIGITS):
        coef = [0] * (2 * s)  # ascending coefficients of t^(s-1) (t - 1)^s
        for k in range(s + 1):
            coef[s - 1 + k] = math.comb(s, k) * (-1) ** (s - k)
        for _ in range(s - 1):
            coef = [i * coef[i] for i in range(1, len(coef))]
        roots = mp.polyroots(coef[::-1], maxsteps=500, extraprec=600)
        c = sorted(mp.re(r) for r in roots)
        # C(s): sum_j a_ij c_j^(k-1) = c_i^k / k, k = 1..s  ->  A V = W
        V = mp.matrix([[c[j] ** k for k in range(s)] for j in range(s)])
        W = mp.matrix([[c[i] ** (k + 1) / (k + 1) for k in range(s)] for i in range(s)])
        return c, W * mp.inverse(V)


def pade(s: int, z):
    """R(z) of s-stage Radau IIA: the (s-1, s) Pade approximant of exp(z), closed form."""
    k, j = s - 1, s
    num = sum(mp.factorial(k + j - i) * mp.factorial(k) / (mp.factorial(k + j) * mp.factorial(i)
                                                         * mp.factorial(k - i)) * z ** i for i in range(k + 1))
    den = sum(mp.factorial(k + j - i) * mp.factorial(j) / (mp.factorial(k + j) * mp.factorial(i)
                                                         * mp.factorial(j - i)) * (-z) ** i for i in range(j + 1))
    return num / den


# -- the tableau itself ------------------------------------------------------------
@pytest.mark.parametrize("s", ALL_STAGES)
def test_tableau_equals_the_80_digit_tableau(s):
    tab = radau_iia(s)
    c, A = exact_tableau(s)
    err_c = max(abs(float(tab.c[i] - c[i])) for i in range(s))
    err_A = max(abs(float(tab.A[i, j] - A[i, j])) for i in range(s) for j in range(s))
    assert err_c <= 1e-15 and err_A <= 2e-15, (err_c, err_A)
    assert tab.c[-1] == 1.0 and np.array_equal(tab.b, tab.A[-1]) and tab.order == 2 * s - 1
    assert np.array_equal(tab.nodes, np.r_[0.0, tab.c]) and np.all(np.diff(tab.c) > 0)


def _conditions(c, A, b, s, one, power):
    """Residuals of B(2s-1), C(s), D(s-1) in the arithmetic of ``one`` (Fraction or mpf)."""
    res = []
    for k in range(1, 2 * s):                               # B(2s-1): sum_j b_j c_j^(k-1) = 1/k
        res.append(sum(b[j] * power(c[j], k - 1) for j in range(s)) - one / k)
    for i in range(s):                                      # C(s): sum_j a_ij c_j^(k-1) = c_i^k / k
        for k in range(1, s + 1):
            res.append(sum(A[i][j] * power(c[j], k - 1) for j in range(s)) - power(c[i], k) / k)
    for j in range(s):                                      # D(s-1): sum_i b_i c_i^(k-1) a_ij = b_j (1 - c_j^k)/k
        for k in range(1, s):
            res.append(sum(b[i] * power(c[i], k - 1) * A[i][j] for i in range(s))
                       - b[j] * (one - power(c[j], k)) / k)
    return res


@pytest.mark.parametrize("s", [1, 2, 3, 4, 5])
def test_simplifying_conditions_in_exact_rational_arithmetic(s):
    """The double tableau, read as exact rationals: every residual is its rounding, <= 1e-15."""
    tab = radau_iia(s)
    c = [Fraction(float(v)) for v in tab.c]
    A = [[Fraction(float(v)) for v in row] for row in tab.A]
    b = [Fraction(float(v)) for v in tab.b]
    res = _conditions(c, A, b, s, Fraction(1), lambda x, k: x ** k)
    assert max(abs(float(r)) for r in res) <= 1e-15


@pytest.mark.parametrize("s", ALL_STAGES)
def test_simplifying_conditions_at_80_digits(s):
    tab = radau_iia(s)
    with mp.workdps(DIGITS):
        c = [mp.mpf(float(v)) for v in tab.c]
        A = [[mp.mpf(float(v)) for v in row] for row in tab.A]
        b = [mp.mpf(float(v)) for v in tab.b]
        res = _conditions(c, A, b, s, mp.mpf(1), lambda x, k: x ** k)
        assert max(abs(float(r)) for r in res) <= 4e-15


@pytest.mark.parametrize("s", ALL_STAGES)
def test_stability_function_is_the_pade_approximant_and_l_stable(s):
    tab = radau_iia(s)
    for z in (-0.5, -3.0, -40.0, 1j, -2 + 5j):
        R = 1 + z * tab.b @ np.linalg.solve(np.eye(s) - z * tab.A, np.ones(s))
        with mp.workdps(30):
            exact = complex(pade(s, mp.mpc(z)))
        assert abs(R - exact) <= 1e-13 * max(1.0, abs(exact)), (z, R, exact)
    z = -1e8
    assert abs(1 + z * tab.b @ np.linalg.solve(np.eye(s) - z * tab.A, np.ones(s))) < 1e-6


def test_nodes_of_small_s_are_the_closed_forms():
    assert radau_nodes(1).tolist() == [1.0]
    np.testing.assert_allclose(radau_nodes(2), [1 / 3, 1.0], rtol=0, atol=1e-16)
    np.testing.assert_allclose(radau_nodes(3), [(4 - 6 ** 0.5) / 10, (4 + 6 ** 0.5) / 10, 1.0], rtol=0, atol=1e-16)


def test_small_s_are_the_values_used_before_bit_for_bit():
    """s = 1, 2, 3 did not move (the stored results, golden outputs included, were computed with them)."""
    assert radau_iia(1).A.tolist() == [[1.0]]
    assert radau_iia(2).c.tolist() == [0.33333333333333337, 1.0]
    assert radau_iia(2).A.tolist() == [[0.41666666666666674, -0.08333333333333338], [0.75, 0.2499999999999999]]
    assert radau_iia(3).c.tolist() == [0.15505102572168217, 0.6449489742783178, 1.0]
    assert radau_iia(3).A.tolist() == [
        [0.1968154772236604, -0.06553542585019836, 0.02377097434822014],
        [0.3944243147390873, 0.29207341166522854, -0.041548752125997915],
        [0.3764030627004673, 0.5124858261884218, 0.1111111111111111]]


def test_tableau_arrays_are_read_only():
    tab = radau_iia(5)
    for arr in (tab.c, tab.A, tab.b, tab.nodes):
        with pytest.raises(ValueError):
            arr[0] = 0.0


# -- the simulator with every allowed s ------------------------------------------
DECAY = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.0]], B=np.zeros((1, 0)), tau=0.0)


def decay_run(s, h, t_end):
    return simulate(LinearPlant(DECAY), None, t_end=t_end, h=h, stages=s, history=lambda t: np.exp(-t)[None, :])


@pytest.mark.parametrize("s", ALL_STAGES)
def test_decay_one_step_and_many_steps_equal_the_exact_method_to_round_off(s):
    """x' = -x: x_k = R(-h)^k exactly (R from its closed form); the run matches it to <= 1e-13."""
    for h, t_end in ((0.1, 0.1), (0.1, 10.0), (1.0, 30.0)):
        traj = decay_run(s, h, t_end)
        k = np.arange(traj.t.size)
        with mp.workdps(30):
            R = float(pade(s, mp.mpf(-h)))
        assert np.max(np.abs(traj.x[0] - R ** k)) <= 1e-13, (h, t_end)


#: step giving an error <= 1e-13 against exp(-t) over 0.1 s (one step) and the whole run
EXACT_STEP = {2: (1e-4, 1.0), 3: (0.01, 10.0)}


@pytest.mark.parametrize("s", ALL_STAGES[1:])
def test_decay_matches_exp_to_1e_13(s):
    h, t_end = EXACT_STEP.get(s, (0.1, 10.0))
    for span in (h, t_end):
        traj = decay_run(s, h, span)
        assert np.max(np.abs(traj.x[0] - np.exp(-traj.t))) <= 1e-13, (h, span)


# steps h with a relative local error of about 1e-12 .. 1e-10 (80-digit stability function): large enough
# that round-off does not dominate, small enough to be in the asymptotic regime (s <= MAX_STAGES)
ORDER_STEP = {1: 0.001, 2: 0.01, 3: 0.05, 4: 0.25, 5: 0.488, 6: 0.954, 7: 1.49, 8: 2.328, 9: 2.91,
              10: 4.547, 11: 5.684, 12: 5.684}


def measured_order(err_small, err_large, ratio=1.25):
    return math.log(err_large / err_small) / math.log(ratio)


@pytest.mark.parametrize("s", ALL_STAGES)
def test_measured_order_on_decay(s):
    """Relative error at T = 5 h = 4 (1.25 h): order 2s - 1 to 4 %."""
    h = ORDER_STEP[s]
    errs = [abs(decay_run(s, step, n * step).x[0, -1] * math.exp(n * step) - 1.0)
            for step, n in ((h, 5), (1.25 * h, 4))]
    p = measured_order(*errs)
    assert 0.99 * (2 * s - 1) <= p <= 1.04 * (2 * s - 1), (errs, p)


def scalar_dde(a, tau=1.0):
    """x'(t) = -a x(t) + e^(-a tau) x(t - tau), history e^(-a t): x = e^(-a t) q(t), q by the method of steps."""
    return auv.LinearDelayModel(A0=[[-a]], A1=[[math.exp(-a * tau)]], B=np.zeros((1, 0)), tau=tau)


def scalar_dde_exact(t, a):
    q = np.where(t <= 1.0, 1.0 + t, 2.0 + (t - 1.0) + 0.5 * (t - 1.0) ** 2)
    return np.exp(-a * t) * q


@pytest.mark.parametrize("s", ALL_STAGES)
def test_measured_order_on_a_scalar_dde(s):
    """h = tau/5 and tau/4 on [0, 2 tau], a h = ORDER_STEP[s] at the smaller step: order 2s - 1 to 4 %."""
    a = 5.0 * ORDER_STEP[s]
    errs = []
    for N in (5, 4):
        traj = simulate(LinearPlant(scalar_dde(a)), None, t_end=2.0, h=1.0 / N, stages=s,
                        history=lambda t: np.exp(-a * t)[None, :])
        errs.append(np.max(np.abs(traj.x[0] / scalar_dde_exact(traj.t, a) - 1.0)))
    p = measured_order(*errs)
    assert 0.99 * (2 * s - 1) <= p <= 1.04 * (2 * s - 1), (errs, p)


def test_scalar_dde_exact_solution_solves_the_equation():
    """The closed form used above, checked against its own equation by central differences."""
    a, t = 3.0, np.array([0.3, 0.7, 1.2, 1.8])
    d = 1e-6
    lhs = (scalar_dde_exact(t + d, a) - scalar_dde_exact(t - d, a)) / (2 * d)
    past = np.where(t - 1.0 <= 0.0, np.exp(-a * (t - 1.0)), scalar_dde_exact(t - 1.0, a))
    rhs = -a * scalar_dde_exact(t, a) + math.exp(-a) * past
    np.testing.assert_allclose(lhs, rhs, rtol=1e-8)


# -- the bound on s ------------------------------------------------------------------
@pytest.mark.parametrize("stages", [0, -1, MAX_STAGES + 1, 20, 25, 2.5, 3.0, True, "3", None, [3]])
def test_stages_outside_the_allowed_range_are_refused_with_the_range(stages):
    with pytest.raises(SimulationError) as exc_info:
        radau_iia(stages)
    message = str(exc_info.value)
    assert f"1 to {MAX_STAGES}" in message and "Fix" in message


@pytest.mark.parametrize("stages", [20, 25])
def test_issue_reproducers_stages_20_and_25_are_refused_before_the_run(stages):
    with pytest.raises(SimulationError, match=f"got {stages}"):
        decay_run(stages, 0.1, 1.0)
