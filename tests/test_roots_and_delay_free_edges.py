"""The edges of characteristic_roots and delay_free (issue 11, item 6), each against a closed form
or a check that does not share the code path:

* multiple roots: counted with their algebraic multiplicity, confirmed by the order of the zero of
  det Delta (its growth under s -> 2 s) and by factorised closed forms; match_roots uses them;
* structural zeros of A: exact, the pattern checked against exact nonnegative power series;
* the principal solution: the scalar sweep against Lambert W_0 (and a triangular 2 x 2 whose
  roots are the union of two scalar sets); "no real solution" named when every root is complex;
* no numpy warning escapes a failing solve.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.special import lambertw

import auv_symbolic as auv
from auv_symbolic.linear.delay_free import delay_free_residual
from auv_symbolic.linear.branch import NoRealSolutionError, rightmost_check, rightmost_solution
from auv_symbolic.linear.multiplicity import argument_count
from auv_symbolic.linear.pattern import closure, solution_pattern
from auv_symbolic.linear.roots import match_roots, scalar_roots_lambertw


@pytest.fixture(scope="module")
def nps():
    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    return auv.linearise(model, auv.trim(model, auv.StraightLevel(1.5, depth=10)))


def _det_order(lin, s0: complex, h: float) -> float:
    """log2(|det Delta(s0 + 2h)| / |det Delta(s0 + h)|): tends to the order of the zero at s0."""
    def det(s):
        return abs(np.linalg.det(s * np.eye(lin.n_states) - lin.A0 - lin.A1 * np.exp(-s * lin.tau)))
    return math.log2(det(s0 + 2 * h) / det(s0 + h))


# ---------------------------------------------------------------- multiplicities

def test_the_nps_model_has_a_fourfold_root_at_zero(nps):
    r = auv.characteristic_roots(nps, count=16)
    assert r.roots[0] == 0 and r.multiplicities[0] == 4
    assert np.all(r.multiplicities[1:] == 1)
    assert r.total >= 16 and r.complete and len(r.repeated()) == r.total
    # independent: det Delta(s) ~ c s^4 near 0 (the order from two step sizes; the next term is O(s^5))
    orders = [_det_order(nps, 0.0, h) for h in (1e-3, 1e-4)]
    assert abs(orders[1] - 4.0) < 0.02 and abs(orders[1] - 4) < abs(orders[0] - 4)
    # three states nothing reads (x_n, y_e, psi): nullity 3, so the root is defective (a Jordan chain)
    assert nps.n_states - np.linalg.matrix_rank(nps.A0 + nps.A1) == 3


def test_match_roots_counts_multiplicity(nps):
    d = auv.delay_free(nps)
    assert d.principal is True
    idx = d.match_roots()
    assert idx.tolist() == [0, 0, 0, 0] + list(range(1, 9))    # was [0, -1, -1, -1, 1, ...]
    # the documented meaning of -1 (left of every listed root) holds: nothing unmatched here
    assert np.all(idx >= 0)
    assert match_roots([0, 0, 0], [0.0], 1e-9).tolist() == [0, -1, -1]           # without multiplicities
    assert match_roots([0, 0, 0], [0.0], 1e-9, [2]).tolist() == [0, 0, -1]


def test_double_root_at_the_lambert_branch_point():
    """x' = -x(t - 1) / e: b tau e^{-a tau} = -1/e, where W_0 = W_-1 = -1: s = -1 is a double root."""
    lin = auv.LinearDelayModel(A0=[[0.0]], A1=[[-1 / math.e]], B=[[1.0]], tau=1.0)
    r = auv.characteristic_roots(lin, count=5)
    assert r.roots[0] == pytest.approx(-1.0, abs=1e-12) and r.multiplicities[0] == 2
    exact = scalar_roots_lambertw(0.0, -1 / math.e, 1.0, branches=range(1, 4))   # the complex branches
    exact = np.concatenate([exact, exact.conj()])
    for s, m in zip(r.roots[1:], r.multiplicities[1:]):
        assert m == 1 and np.min(np.abs(exact - s)) <= 1e-10 * abs(s)
    assert _det_order(lin, -1.0, 1e-4) == pytest.approx(2.0, abs=1e-3)


@pytest.mark.parametrize("coupled", [False, True])
def test_squared_scalar_factor_gives_doubled_multiplicities(coupled):
    """Delta = f(s) I (+ a nilpotent coupling), f(s) = s + e^{-1 - s}: det = f^2. f has a double root
    at -1 (f(-1) = f'(-1) = 0, f''(-1) = 1) and simple complex ones, W_k(-1/e) for k != 0, -1; so det
    has a 4-fold root at -1 and double complex roots. Coupled, the 4-fold root is defective (Newton's
    method converges only linearly there: the roots come from the counted clusters)."""
    A0 = np.array([[0.0, 1.0], [0.0, 0.0]]) if coupled else np.zeros((2, 2))
    lin = auv.LinearDelayModel(A0=A0, A1=-np.eye(2) / math.e, B=[[1.0], [0.0]], tau=1.0)
    r = auv.characteristic_roots(lin, count=6)
    assert r.roots[0] == pytest.approx(-1.0, abs=1e-12)
    assert r.multiplicities.tolist()[:3] == [4, 2, 2]
    pair = scalar_roots_lambertw(0.0, -1 / math.e, 1.0, branches=[1])[0]   # W_1(-1/e) - 0 over tau = 1
    assert min(abs(r.roots[1] - pair), abs(r.roots[1] - pair.conjugate())) <= 1e-10
    assert _det_order(lin, -1.0, 1e-3) == pytest.approx(4.0, abs=1e-2)


def test_argument_count_against_a_polynomial():
    """A1 = 0 makes det Delta a polynomial with known zeros: -1 (triple, a Jordan block) and 2."""
    A0 = np.array([[-1.0, 1.0, 0.0, 0.0], [0.0, -1.0, 1.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 2.0]])
    A1 = np.zeros((4, 4))
    assert argument_count(A0, A1, 0.5, -1.0, 0.5).real == pytest.approx(3.0, abs=1e-12)
    assert argument_count(A0, A1, 0.5, 2.0, 0.5).real == pytest.approx(1.0, abs=1e-12)
    assert argument_count(A0, A1, 0.5, 0.5, 3.0).real == pytest.approx(4.0, abs=1e-12)
    # the first moment: the offsets of the zeros inside from the centre
    assert argument_count(A0, A1, 0.5, -0.9, 0.5, moment=1).real == pytest.approx(3 * -0.1, abs=1e-12)


def test_close_simple_roots_stay_apart():
    """Two uncoupled scalar delay systems whose rightmost roots are 1e-6 apart: two simple roots."""
    a = 0.3
    b2 = -0.5 * (1 + 1e-6)
    lin = auv.LinearDelayModel(A0=np.diag([a, a]), A1=np.diag([-0.5, b2]), B=[[1.0], [1.0]], tau=1.0)
    r = auv.characteristic_roots(lin, count=4)
    exact = [a + complex(lambertw(b * math.exp(-a), 0)) for b in (-0.5, b2)]   # the rightmost pairs
    assert abs(exact[0] - exact[1]) < 1e-5
    assert len(r.roots) == 4 and r.multiplicities.tolist() == [1, 1, 1, 1]
    for s in exact + [e.conjugate() for e in exact]:
        assert np.min(np.abs(r.roots - s)) <= 1e-12


def test_multiplicities_survive_to_dict():
    lin = auv.LinearDelayModel(A0=[[0.0]], A1=[[-1 / math.e]], B=[[1.0]], tau=1.0)
    r = auv.characteristic_roots(lin, count=3)
    from auv_symbolic.io import to_jsonable

    back = type(r).from_dict(to_jsonable(r.to_dict()))
    assert back.multiplicities.tolist() == r.multiplicities.tolist() and "with multiplicity" in repr(r)


# ---------------------------------------------------------------- structural zeros

def test_heave_pitch_structural_zeros_are_exact(nps):
    sub = nps.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"])
    d = auv.delay_free(sub)
    A = np.asarray(d.A)
    j = list(sub.state_names)
    # columns of A1 that are zero: A[:, k] = A0[:, k] for any solution (z_d, theta)
    for name in ("z_d", "theta"):
        k = j.index(name)
        assert not np.any(sub.A1[:, k])
        np.testing.assert_array_equal(A[:, k], sub.A0[:, k])
    assert A[j.index("theta"), j.index("theta")] == 0.0 and not np.any(A[:, j.index("z_d")])
    lam, V = np.linalg.eig(A)
    assert np.max(np.linalg.norm(A @ V - V * lam, axis=0)) <= 1e-14 * np.linalg.norm(A, 2)   # was 1e-3
    assert delay_free_residual(A, sub.A0, sub.A1, sub.tau)[1] <= 1e-14


def test_solution_pattern_is_the_support_of_the_fixed_point_map():
    """With nonnegative entries nothing cancels: the support of A0 + (sum_k X^k / k!) A1 for X >= 0 on
    the pattern S is computed exactly by the series in floating point; it must be S (closed and least)."""
    rng = np.random.default_rng(3)
    for trial in range(30):
        n = int(rng.integers(2, 8))
        P0 = rng.random((n, n)) < 0.3
        P1 = rng.random((n, n)) < 0.15
        A0 = np.where(P0, rng.uniform(0.1, 1.0, (n, n)), 0.0)
        A1 = np.where(P1, rng.uniform(0.1, 1.0, (n, n)), 0.0)
        S = solution_pattern(A0, A1)
        X = np.where(S, rng.uniform(0.1, 1.0, (n, n)), 0.0)
        T, term = np.eye(n), np.eye(n)
        for k in range(1, 2 * n + 2):
            term = term @ X / k
            T = T + term
        np.testing.assert_array_equal((A0 + T @ A1) != 0, S | (A0 != 0))   # closed under the map
        assert np.all(S <= ((A0 != 0) | (A1 != 0) | closure(S)))           # inside what the map reaches
        # least: iterating the map from A0 + A1 itself reaches every entry of S
        Y = A0 + A1
        for _ in range(n * n + 1):
            T, term = np.eye(n), np.eye(n)
            for k in range(1, 2 * n + 2):
                term = term @ Y / k
                T = T + term
            Y = A0 + T @ A1
            Y /= Y.max()   # positive entries: the support is all that matters, and no overflow
        np.testing.assert_array_equal(Y != 0, S)


def test_random_sparse_models_keep_their_zeros():
    rng = np.random.default_rng(11)
    for trial in range(10):
        n = 5
        A0 = np.where(rng.random((n, n)) < 0.4, rng.normal(size=(n, n)), 0.0) - np.eye(n)
        A1 = np.where(rng.random((n, n)) < 0.2, 0.3 * rng.normal(size=(n, n)), 0.0)
        lin = auv.LinearDelayModel(A0=A0, A1=A1, B=np.ones((n, 1)), tau=0.3)
        try:
            d = auv.delay_free(lin)
        except auv.DesignError:
            continue
        S = solution_pattern(A0, A1)
        assert not np.any(np.asarray(d.A)[~S])
        assert delay_free_residual(d.A, A0, A1, 0.3)[1] <= 1e-12


# ---------------------------------------------------------------- the principal solution

A_GRID = (-2.0, -0.8, 0.0, 0.4, 1.2, 1.6, 2.4)
B_GRID = (-3.0, -1.8, -1.0, -0.6, -0.2, 0.5, 1.5)


@pytest.mark.parametrize("tau", [0.3, 1.0, 2.0])
def test_scalar_sweep_returns_the_principal_branch_or_says_no_real_solution(tau):
    """147 scalar cases: A = a + W_0(b tau e^{-a tau}) / tau (the rightmost root) where it is real,
    NoRealSolutionError naming it where every root is complex; never a numpy warning."""
    for a in A_GRID:
        for b in B_GRID:
            z = b * tau * math.exp(-a * tau)
            lin = auv.LinearDelayModel(A0=[[a]], A1=[[b]], B=[[1.0]], tau=tau)
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                if z >= -1 / math.e:
                    A = float(auv.delay_free(lin).A[0, 0])
                    assert A == pytest.approx(a + lambertw(z, 0).real / tau, abs=1e-9), (a, b, tau)
                else:
                    with pytest.raises(NoRealSolutionError, match="no real solution.*every characteristic root"):
                        auv.delay_free(lin)


def test_the_issue_case_and_what_an_explicit_start_returns():
    lin = auv.LinearDelayModel(A0=[[1.6]], A1=[[-1.8]], B=[[1.0]], tau=1.0)
    d = auv.delay_free(lin)
    assert d.A[0, 0] == pytest.approx(1.6 + lambertw(-1.8 * math.exp(-1.6), 0).real, abs=1e-12)
    assert d.start == "rightmost" and d.principal is True
    other = auv.delay_free(lin, start="A0+A1")        # an explicit start: the solution it converges to
    assert other.A[0, 0] == pytest.approx(1.6 + lambertw(-1.8 * math.exp(-1.6), -1).real, abs=1e-10)
    assert other.principal is False
    back = type(d).from_dict(d.to_dict())
    assert back.principal is True


def test_triangular_model_gets_the_rightmost_union():
    """Upper triangular: det Delta is the product of two scalar factors, its roots the union of two
    Lambert-W sets; the principal A has the two rightmost of the union (here both of the first factor)."""
    A0 = np.array([[1.6, 0.3], [0.0, -3.0]])
    A1 = np.array([[-1.8, 0.0], [0.0, 0.5]])
    lin = auv.LinearDelayModel(A0=A0, A1=A1, B=[[1.0], [1.0]], tau=1.0)
    union = np.concatenate([scalar_roots_lambertw(1.6, -1.8, 1.0, range(-4, 5)),
                            scalar_roots_lambertw(-3.0, 0.5, 1.0, range(-4, 5))])
    want = np.sort(union.real[np.argsort(-union.real)][:2])
    d = auv.delay_free(lin)
    np.testing.assert_allclose(np.sort(d.eigenvalues.real), want, atol=1e-9)
    assert d.principal is True and not np.any(d.eigenvalues.imag)


def test_rightmost_solution_refuses_what_cannot_exist():
    # the cut after n = 1 splits the complex pair of x' = -x(t - 1)
    lin = auv.LinearDelayModel(A0=[[0.0]], A1=[[-1.0]], B=[[1.0]], tau=1.0)
    with pytest.raises(NoRealSolutionError, match="-1/e"):
        rightmost_solution(lin.A0, lin.A1, lin.tau, auv.characteristic_roots(lin, count=2))
    # a defective double root among the two rightmost: no diagonalisable solution is built
    jordan = auv.LinearDelayModel(A0=[[0.0, 1.0], [0.0, 0.0]], A1=-np.eye(2) / math.e, B=[[1.0], [0.0]], tau=1.0)
    with pytest.raises(auv.DesignError, match="defective"):
        rightmost_solution(jordan.A0, jordan.A1, jordan.tau, auv.characteristic_roots(jordan, count=3))
    # and the check itself: the W_-1 value is not principal, the W_0 one is
    roots = auv.characteristic_roots(auv.LinearDelayModel(A0=[[1.6]], A1=[[-1.8]], B=[[1.0]], tau=1.0), count=2)
    assert rightmost_check([0.4355], roots).principal is False
    assert rightmost_check([roots.roots[0]], roots).principal is True


def test_a_failing_solve_leaks_no_warning_and_names_the_cause():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(NoRealSolutionError, match="no real solution") as info:
            auv.delay_free(auv.LinearDelayModel(A0=[[0.0]], A1=[[-1.0]], B=[[1.0]], tau=1.0))
        assert "did not converge" not in str(info.value) and info.value.residual_history
        # a 2 x 2 whose Newton iterations diverge: the error, no overflow warning before it
        big = auv.LinearDelayModel(A0=[[-2.4, 0.0], [0.0, -2.4]], A1=[[-3.0, 0.2], [0.0, -3.0]], B=[[1.0], [1.0]],
                                   tau=3.0)
        with pytest.raises(auv.DesignError):
            auv.delay_free(big)


def test_no_warning_is_even_recorded_on_the_way_to_the_error():
    """The same failures with every warning recorded (not raised, so a warning caught and swallowed as an
    exception inside would not hide one): the list stays empty, and the scalar's message names the cause,
    b tau e^{-a tau} below -1/e."""
    cases = [auv.LinearDelayModel(A0=[[a]], A1=[[b]], B=[[1.0]], tau=1.0) for a, b in ((0.0, -1.0), (1.6, -6.0))]
    cases.append(auv.LinearDelayModel(A0=[[-2.4, 0.0], [0.0, -2.4]], A1=[[-3.0, 0.2], [0.0, -3.0]],
                                      B=[[1.0], [1.0]], tau=3.0))
    for lin in cases:
        assert lin.n_states > 1 or float(lin.A1[0, 0]) * lin.tau * math.exp(-float(lin.A0[0, 0]) * lin.tau) < -1 / math.e
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with pytest.raises(auv.DesignError) as info:
                auv.delay_free(lin)
        assert caught == [], [str(w.message) for w in caught]
        if lin.n_states == 1:
            assert isinstance(info.value, NoRealSolutionError) and "no real solution" in str(info.value)
            assert "< -1/e" in str(info.value) and "every characteristic root" in str(info.value)
            assert "did not converge" not in str(info.value)
