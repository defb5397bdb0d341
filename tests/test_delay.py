"""delay_free (Newton on A = A0 + expm(-tau A) A1) and characteristic_roots."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import auv_symbolic as auv
from auv_symbolic.linear.delay_free import delay_free_residual, fixed_point_contraction
from auv_symbolic.linear.roots import generator_matrix, scalar_roots_lambertw
from auv_symbolic.errors import DelaySpecError, DesignError, ShapeError
from auv_symbolic.examples import liu2022


@pytest.fixture(scope="module")
def paper():
    return liu2022.model()


def _random_model(n: int, seed: int, scale: float = 0.3, tau: float = 0.1):
    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(n, n)) - 2.0 * np.eye(n)
    A1 = scale * rng.normal(size=(n, n))
    return auv.LinearDelayModel(A0=A0, A1=A1, B=rng.normal(size=(n, 2)), tau=tau)


def test_paper_A_by_newton(paper):
    dfree = auv.delay_free(paper)
    assert dfree.residual <= 1e-12
    assert dfree.iterations <= 10
    assert "newton" in dfree.method
    assert dfree.start == "fixed-point"
    A = dfree.A
    # independent check of the equation
    assert np.linalg.norm(A - paper.A0 - sla.expm(-paper.tau * A) @ paper.A1) <= 1e-12 * np.linalg.norm(A)
    # quadratic convergence: the last Newton residuals fall fast
    hist = dfree.residual_history
    assert hist[-1] <= 1e-14 and len(hist) >= 2


def test_both_starts_converge_to_the_same_solution(paper):
    a = auv.delay_free(paper, start="fixed-point")
    b = auv.delay_free(paper, start="A0+A1")
    assert b.start == "A0+A1" and b.iterations <= 10
    np.testing.assert_allclose(a.A, b.A, atol=1e-12)


def test_eigenvalues_of_A_are_characteristic_roots(paper):
    dfree = auv.delay_free(paper)
    assert np.all(dfree.eigenvalue_check <= 1e-13)
    for lam in dfree.eigenvalues:
        det = np.linalg.det(lam * np.eye(2) - paper.A0 - paper.A1 * np.exp(-lam * paper.tau))
        assert abs(det) <= 1e-12
    roots = auv.characteristic_roots(paper, count=10)
    idx = dfree.match_roots(roots)
    assert sorted(idx.tolist()) == [0, 1]  # A's eigenvalues are the two rightmost roots


def test_delay_free_properties_delegate(paper):
    dfree = auv.delay_free(paper)
    assert dfree.state_names == paper.state_names
    assert dfree.input_names == paper.input_names
    assert dfree.disturbance_names == paper.disturbance_names
    np.testing.assert_array_equal(dfree.A1, paper.A1)
    assert dfree.tau == paper.tau
    assert dfree.model is paper
    assert isinstance(dfree.to_dict()["A"], list)


def test_n12_newton_converges():
    lin = _random_model(12, seed=3)
    dfree = auv.delay_free(lin)
    assert dfree.residual <= 1e-12 and dfree.iterations <= 10
    assert np.all(dfree.eigenvalue_check <= 1e-12)
    assert np.all(dfree.match_roots() >= 0)


def test_no_delay_is_closed_form():
    lin = _random_model(3, seed=1, tau=0.0)
    dfree = auv.delay_free(lin)
    np.testing.assert_array_equal(dfree.A, lin.A0 + lin.A1)
    assert dfree.method.startswith("closed form")


def test_contraction_condition_matches_lambert_w_bound(paper):
    c = fixed_point_contraction(paper.A0, paper.A1, paper.tau)
    a0 = np.linalg.norm(paper.A0, 2)
    a1 = np.linalg.norm(paper.A1, 2)
    assert c["contracts"]
    # rho* solves rho = a0 + a1 exp(tau rho), q = tau a1 exp(tau rho)
    assert c["rho"] == pytest.approx(a0 + a1 * np.exp(paper.tau * c["rho"]), rel=1e-12)
    assert c["q"] == pytest.approx(paper.tau * a1 * np.exp(paper.tau * c["rho"]), rel=1e-12)
    # the fixed point really contracts at rate <= q: error ratios of the iteration
    A = auv.delay_free(paper).A
    X = paper.A0 + paper.A1
    errs = []
    for _ in range(8):
        X = paper.A0 + sla.expm(-paper.tau * X) @ paper.A1
        errs.append(np.linalg.norm(X - A, 2))
    ratios = np.array(errs[1:]) / np.array(errs[:-1])
    assert np.all(ratios <= c["q"] + 1e-9)
    big = fixed_point_contraction(paper.A0, 20 * paper.A1, 1.0)
    assert not big["contracts"]


def test_nonconvergence_raises_with_history():
    lin = auv.LinearDelayModel(A0=[[0.0]], A1=[[-50.0]], B=[[1.0]], tau=1.0)
    with pytest.raises(DesignError) as info:
        auv.delay_free(lin, max_iterations=3, start="A0+A1")
    assert "did not converge" in str(info.value)
    assert "A0+A1" in info.value.residual_history


def test_tau_override_must_be_positive(paper):
    with pytest.raises(DelaySpecError):
        auv.delay_free(paper, tau=0.0)
    with pytest.raises(DelaySpecError):
        auv.delay_free(paper, tau=-0.1)
    with pytest.raises(DelaySpecError):
        auv.characteristic_roots(paper, tau=float("nan"))
    with pytest.raises(auv.ArgumentTypeError, match="tau"):  # a type error, not a bad delay
        auv.delay_free(paper, tau="0.05")
    assert auv.delay_free(paper, tau=0.05).tau == 0.05


def test_bad_model_inputs():
    with pytest.raises(auv.ArgumentValueError, match="non-finite"):
        auv.LinearDelayModel(A0=[[1.0, np.nan], [0, 1]], B=[1, 0], tau=0.1)
    with pytest.raises(ShapeError):
        auv.LinearDelayModel(A0=np.eye(2), A1=np.eye(3), B=[1, 0], tau=0.1)
    with pytest.raises(auv.ArgumentValueError, match="tau"):
        auv.LinearDelayModel(A0=np.eye(2), B=[1, 0], tau=-0.1)
    with pytest.raises(auv.ArgumentTypeError, match="tau"):
        auv.LinearDelayModel(A0=np.eye(2), B=[1, 0], tau="0.1")
    with pytest.raises(auv.ArgumentTypeError):
        auv.delay_free("not a model")
    with pytest.raises(auv.ArgumentTypeError, match="LinearDelayModel"):
        auv.characteristic_roots("not a model")
    paper = auv.LinearDelayModel(A0=-np.eye(2), A1=0.5 * np.eye(2), B=[1, 0], tau=0.1)
    with pytest.raises(auv.ArgumentValueError, match="start"):
        auv.delay_free(paper, start="zero")
    for options, error in (({"count": 0}, auv.ArgumentValueError), ({"count": 2.5}, auv.ArgumentTypeError),
                           ({"n_nodes": 1}, auv.ArgumentValueError)):
        with pytest.raises(error):
            auv.characteristic_roots(paper, **options)


@pytest.mark.parametrize("a,b,tau", [(-1.0, 0.5, 1.0), (0.2, -1.5, 0.7), (-0.5, -2.0, 0.3), (1.0, -3.0, 0.1)])
def test_scalar_roots_match_lambert_w(a, b, tau):
    lin = auv.LinearDelayModel(A0=[[a]], A1=[[b]], B=[[1.0]], tau=tau)
    roots = auv.characteristic_roots(lin, count=7)
    exact = scalar_roots_lambertw(a, b, tau, branches=range(-6, 7))
    for s in roots.roots:
        assert np.min(np.abs(exact - s)) <= 1e-10 * max(1.0, abs(s))
    # the rightmost root is the principal branch (b tau e^{-a tau} >= -1/e) or the k=0/-1 pair
    assert abs(roots.roots[0].real - exact[0].real) <= 1e-10
    assert roots.stable == bool(exact[0].real < 0)


def test_paper_roots_stable_under_doubling(paper):
    r1 = auv.characteristic_roots(paper, count=9, n_nodes=30)
    r2 = auv.characteristic_roots(paper, count=9, n_nodes=60)
    np.testing.assert_allclose(r1.roots, r2.roots, atol=1e-8)
    assert r1.stable and r1.spectral_abscissa == pytest.approx(-0.6265055, abs=1e-6)
    assert np.all(r1.residuals <= 1e-13)
    # array-like
    assert len(r1) == 9 and np.asarray(r1).shape == (9,) and r1[0] == r1.roots[0]
    # sorted by real part, descending
    assert np.all(np.diff(r1.roots.real) <= 1e-12)


def test_generator_eigenvalues_converge_without_newton(paper):
    """Spectral accuracy of the discretisation itself, before refinement."""
    exact = auv.characteristic_roots(paper, count=2).roots[0]
    errs = []
    for N in (4, 8, 16):
        ev = np.linalg.eigvals(generator_matrix(paper.A0, paper.A1, paper.tau, N))
        errs.append(np.min(np.abs(ev - exact)))
    assert errs[2] < 1e-10 < errs[0]


def test_roots_without_delay_are_eigenvalues():
    lin = _random_model(3, seed=2, tau=0.0)
    roots = auv.characteristic_roots(lin, count=10)
    assert len(roots) == 3 and roots.method == "eig"
    # a pair is never split: asking for 10 roots of the paper gives 11 (the 10th starts a pair)
    assert len(auv.characteristic_roots(liu2022.model(), count=10)) == 11
    np.testing.assert_allclose(np.sort_complex(roots.roots), np.sort_complex(np.linalg.eigvals(lin.A0 + lin.A1)))


def test_residual_function():
    A = auv.delay_free(liu2022.model()).A
    absr, rel = delay_free_residual(A, liu2022.A0, liu2022.A1, liu2022.TAU)
    assert rel <= 1e-12 and absr <= 1e-12


def test_initial_transformed_state(paper):
    dfree = auv.delay_free(paper)
    x0 = np.array([1.0, -2.0])
    # quadrature of eq. (19) at t = 0 with a constant history
    h = np.linspace(-paper.tau, 0.0, 401)
    vals = np.stack([sla.expm(dfree.A * (-paper.tau - hk)) @ paper.A1 @ x0 for hk in h])
    from scipy.integrate import simpson
    expected = x0 + simpson(vals, x=h, axis=0)
    np.testing.assert_allclose(dfree.initial_transformed_state(x0), expected, atol=1e-12)


@pytest.mark.parametrize("defective", [False, True])
def test_newton_step_solves_the_newton_equation(defective):
    from auv_symbolic.linear.delay_free import _newton_step

    rng = np.random.default_rng(4)
    n, tau = 4, 0.3
    X = np.diag([1.0] * n) + np.diag([1.0] * (n - 1), 1) if defective else rng.normal(size=(n, n))
    A1 = rng.normal(size=(n, n))
    F = rng.normal(size=(n, n))
    step, kind = _newton_step(X, F, A1, tau)
    assert kind == ("frechet-kron" if defective else "eig-rows")
    L = sla.expm_frechet(-tau * X, step, compute_expm=False)
    np.testing.assert_allclose(step + tau * L @ A1, -F, atol=1e-10)


def test_low_rank_delay_returns_what_is_resolved():
    """A rank-1, nilpotent A1: the roots beyond the first n lie far left; no endless refinement."""
    A0 = np.array([[-1.0, 0.5, 0.0], [0.0, -2.0, 1.0], [0.3, 0.0, -0.5]])
    A1 = np.zeros((3, 3))
    A1[0, 2] = -0.4
    lin = auv.LinearDelayModel(A0=A0, A1=A1, B=np.ones((3, 1)), tau=0.2)
    r = auv.characteristic_roots(lin, count=12)
    assert 3 <= len(r) <= 12 and r.n_nodes * 3 <= 1300
    assert r.complete == (len(r) >= 12)
    assert np.all(r.residuals <= 1e-12)
    assert r.to_dict()["requested"] == 12


@pytest.mark.parametrize("module", ["auv_symbolic.linear.model", "auv_symbolic.linear.delay_free",
                                    "auv_symbolic.linear.roots", "auv_symbolic.operating_point", "auv_symbolic.gains", "auv_symbolic.disturbance",
                                    "auv_symbolic.examples.liu2022", "auv_symbolic.plotting.spectra"])
def test_docstring_examples(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_certified_line_bounds_every_root_outside_the_disk(paper):
    """Roots outside |s| <= radius have Re s below the certified line (checked on deep roots)."""
    from auv_symbolic.linear.roots import _certified_line

    deep = auv.characteristic_roots(paper, count=40, n_nodes=120)
    for radius in (50.0, 100.0, 200.0):
        line = _certified_line(paper.A0, paper.A1, paper.tau, radius)
        outside = deep.roots[np.abs(deep.roots) > radius]
        assert outside.size and np.all(outside.real < line)
    r = auv.characteristic_roots(paper, count=5)
    assert r.complete and r.certified_real_part == pytest.approx(r.roots[-1].real)


def _low_rank_model(n: int, r: int, seed: int, tau: float = 0.2):
    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(n, n)) - 1.5 * np.eye(n)
    A1 = 0.8 * rng.normal(size=(n, r)) @ rng.normal(size=(r, n))
    return auv.LinearDelayModel(A0=A0, A1=A1, B=np.ones((n, 1)), tau=tau)


@pytest.mark.parametrize("make", [lambda: liu2022.model(), lambda: _random_model(12, seed=12),
                                  lambda: _low_rank_model(8, 2, seed=5)])
def test_right_of_lists_every_root_right_of_its_certified_line(make):
    lin = make()
    n = lin.n_states
    fast = auv.characteristic_roots(lin, count=n + 1, right_of=-1e-3)
    assert fast.certified_real_part <= -1e-3 or fast.complete
    assert fast.n_nodes >= 8 and np.all(fast.residuals <= 1e-12)
    # reference: deep in the spectrum, independent discretisation size
    deep = auv.characteristic_roots(lin, count=2 * n, n_nodes=48)
    assert deep.certified_real_part < fast.certified_real_part
    want = deep.roots[deep.roots.real > fast.certified_real_part + 1e-9]
    assert len(fast) >= len(want)
    for s in want:
        assert np.min(np.abs(fast.roots - s)) <= 1e-9 * max(1.0, abs(s))
    # and the same leading roots as the default call, which refines further
    full = auv.characteristic_roots(lin, count=n + 1)
    k = min(len(fast), len(full))
    np.testing.assert_allclose(fast.roots[:k], full.roots[:k], atol=1e-9)


@pytest.mark.parametrize("a,b,tau", [(-1.0, 0.5, 1.0), (0.2, -1.5, 0.7), (1.0, -3.0, 0.1)])
def test_right_of_roots_match_lambert_w(a, b, tau):
    lin = auv.LinearDelayModel(A0=[[a]], A1=[[b]], B=[[1.0]], tau=tau)
    roots = auv.characteristic_roots(lin, count=3, right_of=-0.5)
    exact = scalar_roots_lambertw(a, b, tau, branches=range(-6, 7))
    assert roots.certified_real_part <= -0.5 or roots.complete
    for s in roots.roots:
        assert np.min(np.abs(exact - s)) <= 1e-10 * max(1.0, abs(s))
    assert abs(roots.roots[0].real - exact[0].real) <= 1e-10
    # every closed-form root right of the certified line is listed
    for s in exact[exact.real > roots.certified_real_part + 1e-9]:
        assert np.min(np.abs(roots.roots - s)) <= 1e-10 * max(1.0, abs(s))


def test_right_of_far_left_refines_like_the_default(paper):
    r = auv.characteristic_roots(paper, count=9, right_of=-1e6)
    full = auv.characteristic_roots(paper, count=9)
    np.testing.assert_allclose(r.roots, full.roots, atol=1e-10)
    with pytest.raises(auv.ArgumentValueError, match="nan"):
        auv.characteristic_roots(paper, count=3, right_of=float("nan"))
    with pytest.raises(auv.ArgumentTypeError, match="right_of"):
        auv.characteristic_roots(paper, count=3, right_of="left")


def test_reduced_generator_has_the_same_characteristic_eigenvalues():
    """A1 = U W of rank r: size n + r N, eigenvalues those of the full collocation minus eig(D_11)."""
    from auv_symbolic.linear.generator import chebyshev as _cheb, low_rank_factors as _low_rank_factors, reduced_generator_matrix as _reduced_generator_matrix

    lin = _low_rank_model(6, 2, seed=1, tau=0.3)
    U, W = _low_rank_factors(lin.A1)
    assert U.shape == (6, 2) and np.abs(U @ W - lin.A1).max() <= 1e-14
    assert _low_rank_factors(_random_model(4, seed=1).A1) is None  # full rank: nothing to gain
    for N in (4, 8, 16):
        full = np.linalg.eigvals(generator_matrix(lin.A0, lin.A1, lin.tau, N))
        red = np.linalg.eigvals(_reduced_generator_matrix(lin.A0, U, W, lin.tau, N))
        assert len(red) == 6 + 2 * N
        for z in red:
            assert np.min(np.abs(full - z)) <= 1e-9 * max(1.0, abs(z))
        _, Dm = _cheb(N)
        d11 = np.linalg.eigvals(Dm[1:, 1:] * 2.0 / lin.tau)
        rest = [z for z in full if np.min(np.abs(red - z)) > 1e-6 * max(1.0, abs(z))]
        assert len(rest) == (6 - 2) * N
        for z in rest:
            assert np.min(np.abs(d11 - z)) <= 1e-6 * max(1.0, abs(z))


def test_reduced_and_full_generator_give_the_same_roots():
    from auv_symbolic.linear.generator import low_rank_factors as _low_rank_factors
    from auv_symbolic.linear.roots import _refined_generator_roots

    lin = _low_rank_model(8, 3, seed=2)
    factors = _low_rank_factors(lin.A1)
    for N in (8, 20):
        a, _, la = _refined_generator_roots(lin.A0, lin.A1, lin.tau, N, 30)
        b, _, lb = _refined_generator_roots(lin.A0, lin.A1, lin.tau, N, 30, factors=factors)
        assert la == lb and len(a) == len(b) >= 5
        np.testing.assert_allclose(a, b, atol=1e-10)


def test_batched_trace_sets_exactly_singular_aside():
    from auv_symbolic.linear.roots import _batched_trace

    rng = np.random.default_rng(0)
    Dl = rng.normal(size=(4, 3, 3)) + 0j
    Dl[2] = 0.0
    Dl[2, 0, 0] = 1.0  # exactly singular
    Dp = rng.normal(size=(4, 3, 3)) + 0j
    tr = _batched_trace(Dl, Dp)
    assert tr[2] == np.inf
    for k in (0, 1, 3):
        assert tr[k] == pytest.approx(np.trace(np.linalg.solve(Dl[k], Dp[k])), rel=1e-12)


def test_nodes_for_line_is_the_smallest_certifying_degree():
    from auv_symbolic.linear.roots import _line_from_norms, _nodes_for_line

    norms, tau = (7.3, 2.2), 0.1
    for line in (-1e-3, -5.0, -20.0, -40.0):
        N = _nodes_for_line(norms, tau, line)
        assert _line_from_norms(norms, tau, 0.5 * N / tau) <= line
        assert N == 2 or _line_from_norms(norms, tau, 0.5 * (N - 1) / tau) > line
    # far left or a huge delay: capped (the caller's size cap then applies), never an overflow
    assert _nodes_for_line(norms, tau, -1e9) == 2 ** 30
    assert _nodes_for_line(norms, 1e300, -1.0) == 2 ** 30


def test_right_of_certificate_on_random_models():
    """Seeded sweep over size, rank of A1, delay and scale: nothing right of the certified line is missed."""
    from auv_symbolic.linear.roots import _refined_generator_roots

    rng = np.random.default_rng(123)
    for _ in range(40):
        n = int(rng.integers(1, 7))
        r = int(rng.integers(1, n + 1))
        tau = float(rng.choice([0.05, 0.3, 1.0]))
        sc = float(rng.choice([0.2, 1.0, 2.0]))
        A0 = sc * rng.normal(size=(n, n)) - rng.uniform(0, 2) * np.eye(n)
        A1 = sc * rng.normal(size=(n, r)) @ rng.normal(size=(r, n)) / np.sqrt(r)
        lin = auv.LinearDelayModel(A0=A0, A1=A1, B=np.ones((n, 1)), tau=tau)
        margin = float(rng.choice([1e-3, 0.5, 2.0]))
        fast = auv.characteristic_roots(lin, count=n + 1, right_of=-margin)
        assert fast.certified_real_part <= -margin or fast.complete
        # reference: one pass of the full (unreduced) generator at twice the degree, no growth
        deep, _, deep_line = _refined_generator_roots(A0, A1, tau, max(48, 2 * fast.n_nodes), 6 * n + 10)
        assert deep_line <= fast.certified_real_part
        for s in deep[deep.real > fast.certified_real_part + 1e-7]:
            assert np.min(np.abs(fast.roots - s)) <= 1e-8 * max(1.0, abs(s))
        for s in fast.roots:
            assert np.min(np.abs(deep - s)) <= 1e-8 * max(1.0, abs(s))


def test_right_of_beyond_the_size_cap_behaves_as_without():
    lin = auv.LinearDelayModel(A0=[[-50.0]], A1=[[10.0]], B=[[1.0]], tau=10.0)  # needs N ~ 1200 > cap
    a = auv.characteristic_roots(lin, count=2, right_of=-1e-3)
    b = auv.characteristic_roots(lin, count=2)
    assert a.n_nodes == b.n_nodes
    np.testing.assert_allclose(a.roots, b.roots, atol=1e-12)
