"""Characteristic roots of the linear delay system.

The rightmost roots of ``det(s I - A0 - A1 e^{-s tau}) = 0``: eigenvalues of
a Chebyshev collocation of the infinitesimal generator (Breda, Maset and
Vermiglio 2005), each refined by Newton's method on the exact equation, with
a certified line right of which no root is missed; the scalar equation in
closed form (Lambert W). Root sorting and matching are public helpers of this
module (:func:`sort_roots`, :func:`match_roots`, :func:`root_residuals`):
the delay-free transformation and the law design use them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import scipy.linalg as sla
from scipy.special import lambertw

from .._arrays import FrozenArrays, delay_seconds, readonly, whole_number
from .._blas import one_blas_thread
from ..errors import ArgumentTypeError, ArgumentValueError, DelaySpecError
from .model import LinearDelayModel, require_linear_model
from .root_limits import SIZE_CAP, IncompleteRootsWarning, check_root_work, incomplete_roots

__all__ = ["CharacteristicRoots", "characteristic_roots", "generator_matrix", "sort_roots", "match_roots", "complex_array",
           "root_residuals", "scalar_roots_lambertw"]


def sort_roots(roots) -> np.ndarray:
    """``roots`` as a complex array sorted by real part, descending; ties (real parts equal to 12
    decimals) by imaginary part, descending, so a conjugate pair lists ``+i`` first.

    Examples
    --------
    >>> sort_roots([-2.0, -1 - 1j, -1 + 1j]).tolist()
    [(-1+1j), (-1-1j), (-2+0j)]
    """
    roots = np.asarray(roots, dtype=complex)
    order = np.lexsort((-roots.imag, -np.round(roots.real, 12)))
    return roots[order]


def complex_array(values) -> np.ndarray:
    """A complex array from complex numbers, reals, or ``{"re", "im"}`` mappings (what ``to_jsonable`` writes).

    Examples
    --------
    >>> complex_array([{"re": 1.0, "im": -2.0}, 3.0]).tolist()
    [(1-2j), (3+0j)]
    """
    out = [complex(v["re"], v["im"]) if isinstance(v, Mapping) else complex(v) for v in list(values)]
    return np.asarray(out, dtype=complex).reshape(-1)


def match_roots(values, roots, tol: float) -> np.ndarray:
    """For each of ``values``, the index of the nearest unused entry of ``roots`` within
    ``|v - s| <= tol max(1, |s|)``, or -1 (each root is matched at most once).

    Parameters
    ----------
    values : (k,) array_like of complex
        E.g. the eigenvalues of the delay-free matrix A.
    roots : (r,) array_like of complex
        E.g. :attr:`CharacteristicRoots.roots`.
    tol : float
        Relative distance for a match.

    Returns
    -------
    (k,) ndarray of int

    Examples
    --------
    >>> match_roots([-1.0, 5.0], [-2.0, -1.0 + 1e-12], 1e-9).tolist()
    [1, -1]
    """
    values = np.asarray(values, dtype=complex).reshape(-1)
    roots = np.asarray(roots, dtype=complex).reshape(-1)
    out = np.full(len(values), -1, dtype=int)
    used: set[int] = set()
    for k, v in enumerate(values):
        if len(roots) == 0:
            break
        dist = np.abs(roots - v)
        for j in np.argsort(dist):
            if dist[j] > tol * max(1.0, abs(roots[j])):
                break
            if int(j) not in used:
                out[k] = int(j)
                used.add(int(j))
                break
    return out


def root_residuals(lams, A0, A1, tau: float) -> np.ndarray:
    """``sigma_min(Delta(s)) / sigma_max(Delta(s))`` at each ``s`` of ``lams``, with
    ``Delta(s) = s I - A0 - A1 e^{-s tau}`` (one batched SVD): about 1e-16 at a root.

    Examples
    --------
    >>> float(root_residuals([-0.5], [[-1.0]], [[0.5]], 0.0)[0])
    0.0
    """
    lams = np.asarray(lams, dtype=complex).reshape(-1)
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    if lams.size == 0:
        return np.empty(0)
    n = A0.shape[0]
    stack = lams[:, None, None] * np.eye(n) - A0 - A1 * np.exp(-lams * tau)[:, None, None]
    sv = np.linalg.svd(stack, compute_uv=False)
    return sv[:, -1] / np.maximum(sv[:, 0], np.finfo(float).tiny)


def _cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points ``x_j = cos(j pi / N)`` and differentiation matrix (Trefethen 2000)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    Dm = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    Dm -= np.diag(Dm.sum(axis=1))
    return x, Dm


def generator_matrix(A0, A1, tau: float, n_nodes: int) -> np.ndarray:
    """Chebyshev collocation of the infinitesimal generator (Breda, Maset, Vermiglio 2005).

    The state space ``C([-tau, 0], R^n)`` is replaced by the values at the
    ``N + 1`` Chebyshev points ``theta_j = tau (cos(j pi / N) - 1) / 2``
    (``theta_0 = 0``, ``theta_N = -tau``). On ``theta_1..theta_N`` the
    generator acts as ``d/dtheta`` (the scaled Chebyshev differentiation
    matrix); at ``theta_0`` the domain condition gives the DDE itself,
    ``A0 u(0) + A1 u(-tau)``. The eigenvalues of the resulting
    ``n (N + 1)`` square matrix converge spectrally to the rightmost
    characteristic roots, as in DDE-BIFTOOL's ``mxorder``/``psd`` method.

    Parameters
    ----------
    A0, A1 : (n, n) array_like
        Model matrices (1/s).
    tau : float
        Delay (s), > 0.
    n_nodes : int
        ``N``, the polynomial degree (``N + 1`` nodes).

    Returns
    -------
    (n (N + 1), n (N + 1)) ndarray

    Examples
    --------
    >>> generator_matrix([[-1.0]], [[0.5]], 1.0, 4).shape
    (5, 5)
    """
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    n = A0.shape[0]
    N = int(n_nodes)
    _, Dm = _cheb(N)
    Dm = Dm * (2.0 / tau)
    M = np.zeros((n * (N + 1), n * (N + 1)))
    M[:n, :n] = A0
    M[:n, n * N:] = A1
    M[n:, :] = np.kron(Dm[1:, :], np.eye(n))
    return M


@dataclass(frozen=True, eq=False)
class CharacteristicRoots(FrozenArrays):
    """Rightmost roots of ``det(s I - A0 - A1 e^{-s tau}) = 0``.

    Array-like: ``np.asarray(roots)``, ``len(roots)``, ``roots[0]`` (the
    rightmost) all work on :attr:`roots`.

    Attributes
    ----------
    roots : (k,) complex ndarray
        Roots (1/s), sorted by real part, descending (ties: positive
        imaginary part first).
    residuals : (k,) ndarray
        ``sigma_min(Delta(s)) / ||Delta(s)||_2`` at each root (about 1e-16).
    refined : (k,) bool ndarray
        Whether Newton's refinement on the exact equation converged (always
        True: unconverged eigenvalues of the discretisation are dropped and the
        discretisation is refined instead).
    tau : float
        Delay (s).
    n_nodes : int
        Degree N of the Chebyshev discretisation (0: no delay, exact eig).
    method : str
        ``"chebyshev-generator+newton"`` or ``"eig"`` (no delay).
    requested : int
        The ``count`` asked for. Fewer roots are returned when the
        discretisation resolves no more (see :attr:`complete`).
    certified_real_part : float
        Every characteristic root with a larger real part is in
        :attr:`roots` (1/s); ``-inf`` without delay. When fewer roots than
        requested are returned, it is the line given by the disk the
        discretisation resolves (see ``_certified_line``).

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=1.0)
    >>> r = auv.characteristic_roots(lin, count=3)
    >>> r.stable
    True
    """

    roots: np.ndarray
    residuals: np.ndarray
    refined: np.ndarray
    tau: float
    n_nodes: int
    method: str
    requested: int = 0
    certified_real_part: float = float("nan")

    @property
    def complete(self) -> bool:
        """True when as many roots as requested were found (a delay-free model has only n)."""
        return len(self.roots) >= self.requested or self.method == "eig"

    @property
    def spectral_abscissa(self) -> float:
        """Largest real part (1/s); the delay system is exponentially stable iff it is < 0."""
        return float(self.roots.real.max()) if len(self.roots) else float("-inf")

    @property
    def stable(self) -> bool:
        """True when every root has a negative real part (the rightmost roots decide)."""
        return self.spectral_abscissa < 0.0

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.roots, dtype=dtype)

    def __len__(self) -> int:
        return len(self.roots)

    def __getitem__(self, item):
        return self.roots[item]

    def __iter__(self):
        return iter(self.roots)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (complex roots as ``{"re", "im"}`` after ``to_jsonable``)."""
        return {"roots": self.roots, "residuals": self.residuals.tolist(), "refined": self.refined.tolist(),
                "tau": self.tau, "n_nodes": self.n_nodes, "method": self.method,
                "requested": self.requested, "complete": self.complete,
                "certified_real_part": self.certified_real_part,
                "stable": self.stable, "spectral_abscissa": self.spectral_abscissa}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "CharacteristicRoots":
        """Inverse of :meth:`to_dict` (also after ``to_jsonable``: roots as ``{"re", "im"}``).

        Examples
        --------
        >>> r = CharacteristicRoots(np.array([-1 + 0j]), np.zeros(1), np.ones(1, bool), 0.0, 0, "eig", 1, -np.inf)
        >>> CharacteristicRoots.from_dict(r.to_dict()).roots
        array([-1.+0.j])
        """
        return cls(roots=readonly(complex_array(data["roots"]), complex),
                   residuals=readonly(np.asarray(data["residuals"], dtype=float)),
                   refined=readonly(np.asarray(data["refined"], dtype=bool), bool), tau=float(data["tau"]),
                   n_nodes=int(data["n_nodes"]), method=str(data["method"]), requested=int(data.get("requested", 0)),
                   certified_real_part=float(data.get("certified_real_part", float("nan"))))

    def __repr__(self) -> str:
        return (f"CharacteristicRoots(k={len(self.roots)}, spectral_abscissa={self.spectral_abscissa:.6g}, "
                f"stable={self.stable}, n_nodes={self.n_nodes})")


def _delay_model(lin: Any) -> Any:
    """The delay model of ``lin``: itself, or the ``model`` a ``DelayFreeModel`` holds."""
    if isinstance(lin, LinearDelayModel):
        return lin
    inner = getattr(lin, "model", None)  # a DelayFreeModel (its module imports this one)
    return inner if isinstance(inner, LinearDelayModel) else lin


def _real_line(value: Any) -> float:
    """``right_of`` as a float: a real number, +-inf allowed, nan not."""
    if isinstance(value, (bool, str)) or value is None:
        raise ArgumentTypeError(f"right_of must be a real number (1/s), got {type(value).__name__} {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"right_of must be a real number (1/s), got {type(value).__name__} {value!r}") from None
    if math.isnan(out):
        raise ArgumentValueError("right_of must be a real number (1/s), got nan")
    return out


@one_blas_thread
def characteristic_roots(lin, count: int = 10, *, n_nodes: int | None = None,
                         tau: float | None = None, right_of: float | None = None) -> CharacteristicRoots:
    """Rightmost roots of the delay system's characteristic equation.

    ``det(s I - A0 - A1 e^{-s tau}) = 0``: eigenvalues of the Chebyshev
    collocation of the infinitesimal generator (:func:`generator_matrix`),
    each refined by Newton's method on the exact equation; duplicates
    (two approximations converging to one root) are merged.

    Parameters
    ----------
    lin : LinearDelayModel or DelayFreeModel
        The delay model (A0, A1 in 1/s, tau in s).
    count : int
        How many rightmost roots to return (complex pairs count twice; one
        more is returned when the cut would split a pair). A delay-free
        model (``tau = 0`` or ``A1 = 0``) has only ``n``.
    n_nodes : int, optional
        Chebyshev degree N. Default ``max(12, 4 ceil(count / n) + 8)``
        (with ``right_of``: the smallest N that certifies ``right_of``, at
        least 8, if within the cap), capped so that ``n (N + 1)`` stays
        below 1200; it grows by half while fewer than ``count`` certified roots
        are found (see :func:`_refined_generator_roots`: only roots right
        of the line beyond which no root can hide from the discretisation
        are kept). Doubling it does not move the rightmost roots (they are
        refined on the exact equation).
    tau : float, optional
        Override of the model's delay (s), > 0.
    right_of : float, optional
        Only the roots with ``Re s > right_of`` (1/s) are needed: the
        discretisation starts at the smallest N (at least 8) whose certified
        line is at or left of ``right_of`` and is refined no further once it
        is (when that N is beyond the size cap, it starts and grows as
        without ``right_of``). Fewer than ``count`` roots may then be returned, but every root
        right of :attr:`CharacteristicRoots.certified_real_part`
        (``<= right_of``) is among them. This is what :func:`design_law`
        needs for its warning, at a fraction of the cost of resolving
        ``count`` roots deep in the retarded spectrum. Default ``None``:
        refine until ``count`` roots are found or refining adds nothing.

    Returns
    -------
    CharacteristicRoots

    Raises
    ------
    ArgumentTypeError
        A model of another type, a ``count`` or ``n_nodes`` that is no whole
        number, a ``right_of`` that is no real number.
    DelaySpecError
        For a given ``tau`` that is not finite and > 0.
    ArgumentValueError
        ``count < 1``, ``n_nodes < 2`` or a ``right_of`` that is nan; before the
        work, a ``count`` no discretisation within the size limit can certify,
        or an ``n_nodes`` beyond ``MAX_GENERATOR_SIZE`` (:mod:`.root_limits`).

    Warns
    -----
    IncompleteRootsWarning
        When fewer than ``count`` roots are returned without ``right_of``.

    Notes
    -----
    When ``A1`` has rank ``r < n`` (a vehicle's delayed terms usually reach
    a few states only), ``A1 = U W`` is factored and only ``W x`` is
    collocated on the delay interval: an eigenproblem of size ``n + r N``
    instead of ``n (N + 1)`` with the same characteristic eigenvalues (see
    :func:`_reduced_generator_matrix`).

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> paper = auv.LinearDelayModel(A0=[[-0.594, 1.0597], [-3.9403, -0.396]],
    ...                              A1=[[0, 2], [2, 0]], B=[0, 3], tau=0.1)
    >>> r = auv.characteristic_roots(paper, count=4)
    >>> r.roots[:2].round(4)
    array([-0.6265+2.4781j, -0.6265-2.4781j])
    """
    lin = require_linear_model(_delay_model(lin))
    tau = lin.tau if tau is None else delay_seconds(tau, "tau", positive=True, error=DelaySpecError)
    count = whole_number(count, "count (roots)", 1)
    A0, A1 = lin.A0, lin.A1
    n = lin.n_states
    check_root_work(lin, count, n_nodes, tau)
    if tau == 0.0 or not np.any(A1 != 0.0):
        r = sort_roots(np.linalg.eigvals(A0 + A1))[:count]
        return CharacteristicRoots(readonly(r, complex), readonly(root_residuals(r, A0, A1, tau)),
                                   readonly(np.ones(len(r)), bool), tau, 0, "eig", count, float("-inf"))
    if right_of is not None:
        right_of = _real_line(right_of)
    norms = (float(np.linalg.norm(A0, 2)), float(np.linalg.norm(A1, 2)))
    if n_nodes is None:
        cap = max(8, SIZE_CAP // n - 1)
        # about n roots per "layer" of the retarded spectrum; each layer
        # needs a few more collocation nodes (too few: the loop below doubles N)
        n_nodes = min(max(12, 4 * math.ceil(count / n) + 8), cap)
        if right_of is not None:
            # the coarsest discretisation that certifies everything right of
            # the line; beyond the size cap no N can: start as without right_of
            need = max(_MIN_NODES, _nodes_for_line(norms, tau, right_of))
            if need <= cap:
                n_nodes = need
    N = whole_number(n_nodes, "n_nodes (Chebyshev degree)", 2)
    factors = _low_rank_factors(A1)
    found = -1
    while True:
        roots, line = _refined_generator_roots(A0, A1, tau, N, count, factors=factors, norms=norms)
        # too few certified roots: refine the discretisation (the certified
        # line moves left like -ln(N) / tau); stop when refining adds
        # nothing (a low-rank A1 puts the deeper roots so far left,
        # Re s ~ -(d / tau) ln|s|, that no practical N reaches them), or
        # when the caller needs nothing left of the certified line
        if (len(roots) >= count or len(roots) <= found or n * (N + 1) > SIZE_CAP
                or (right_of is not None and line <= right_of)):
            break
        found = len(roots)
        N = (3 * N) // 2
    cut = count
    # keep complex-conjugate pairs together
    if cut < len(roots) and roots[cut - 1].imag != 0.0 and abs(roots[cut] - np.conj(roots[cut - 1])) <= (
            1e-9 * max(1.0, abs(roots[cut]))):
        cut += 1
    roots = roots[:cut]
    ok = np.ones(len(roots), dtype=bool)
    if len(roots) >= count:
        line = float(roots[-1].real)  # complete up to the last root returned
    elif right_of is None:  # a caller who asked for count roots is told, not just handed fewer
        warnings.warn(incomplete_roots(len(roots), count, line, N, n), stacklevel=2)
    return CharacteristicRoots(readonly(roots, complex), readonly(root_residuals(roots, A0, A1, tau)),
                               readonly(ok, bool), tau, N, "chebyshev-generator+newton", count, line)


def _newton_roots(s0: np.ndarray, A0, A1, tau, tol=1e-14, max_iter=15) -> tuple[np.ndarray, np.ndarray]:
    """Batched Newton on ``det Delta(s) = 0`` for many starting points at once."""
    n = A0.shape[0]
    eye = np.eye(n)
    s = np.array(s0, dtype=complex)
    done = np.zeros(s.size, dtype=bool)
    for _ in range(max_iter):
        act = ~done
        if not act.any():
            break
        sa = s[act]
        e = np.exp(-sa * tau)[:, None, None]
        Dl = sa[:, None, None] * eye - A0 - A1 * e
        Dp = eye + tau * A1 * e
        with np.errstate(all="ignore"):
            tr = _batched_trace(Dl, Dp)
            step = np.where(np.isfinite(tr) & (tr != 0), 1.0 / tr, 0.0)
        sa = sa - step
        s[act] = sa
        idx = np.flatnonzero(act)
        conv = np.abs(step) <= tol * np.maximum(1.0, np.abs(sa))
        done[idx[conv]] = True
    return s, done


def _batched_trace(Dl: np.ndarray, Dp: np.ndarray) -> np.ndarray:
    """``trace(Dl_k^{-1} Dp_k)`` for a stack; ``inf`` where ``Dl_k`` is exactly singular (a root)."""
    try:
        return np.trace(np.linalg.solve(Dl, Dp), axis1=1, axis2=2)
    except np.linalg.LinAlgError:
        pass
    # one exactly singular Delta makes the whole batch fail: set those aside
    # (an exact zero pivot, det == 0) and solve the rest at once
    tr = np.full(Dl.shape[0], complex(np.inf))
    ok = np.linalg.det(Dl) != 0.0
    try:
        tr[ok] = np.trace(np.linalg.solve(Dl[ok], Dp[ok]), axis1=1, axis2=2)
    except np.linalg.LinAlgError:  # not isolated by the determinant: one at a time
        tr = np.array([_trace_or_inf(d, p) for d, p in zip(Dl, Dp)])
    return tr


def _trace_or_inf(Dl, Dp) -> complex:
    try:
        return complex(np.trace(np.linalg.solve(Dl, Dp)))
    except np.linalg.LinAlgError:
        return complex(np.inf)  # Delta exactly singular: s is a root, step 0


def _certified_line(A0, A1, tau, radius) -> float:
    """Real part right of which every characteristic root lies in the disk ``|s| <= radius``.

    From ``Delta(s) v = 0``: ``|s| <= ||A0|| + ||A1|| e^{-tau Re s}``, so a
    root with ``|s| > radius`` has
    ``Re s < -ln((radius - ||A0||) / ||A1||) / tau``.
    """
    return _line_from_norms((float(np.linalg.norm(A0, 2)), float(np.linalg.norm(A1, 2))), tau, radius)


def _line_from_norms(norms: tuple[float, float], tau: float, radius: float) -> float:
    """:func:`_certified_line` from ``(||A0||_2, ||A1||_2)``."""
    a0, a1 = norms
    if radius <= a0:
        return float("inf")
    return -math.log((radius - a0) / a1) / tau


#: Fewest Chebyshev nodes ``characteristic_roots`` starts from when given
#: ``right_of``: at the edge of the resolved disk, ``|s| tau = N / 2``, the
#: interpolation error of ``e^{s theta}`` is then ``(N / 8)^{N+1} / (N+1)! <= 3e-6``.
_MIN_NODES = 8


def _nodes_for_line(norms: tuple[float, float], tau: float, line: float) -> int:
    """Smallest N whose disk ``|s| <= N / (2 tau)`` certifies every root with ``Re s > line``.

    Such a root has ``|s| <= ||A0|| + ||A1|| e^{-tau line}``; a huge value
    (a line far left) is capped at ``2**30``, the caller's size cap applies.
    """
    a0, a1 = norms
    expo = -tau * line
    if expo > 700.0:
        return 2 ** 30
    need = 2.0 * tau * (a0 + a1 * math.exp(expo))
    if not need < 2.0 ** 30:  # also inf
        return 2 ** 30
    N = max(2, math.ceil(need))
    while N < 2 ** 30 and _line_from_norms(norms, tau, 0.5 * N / tau) > line:  # rounding
        N += 1
    return N


def _low_rank_factors(A1: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(U, W)`` with ``A1 = U W`` (``U`` n x r, ``W`` r x n) when the numerical rank r < n, else None.

    From the SVD; singular values below ``n eps sigma_max`` (the rank
    threshold of ``numpy.linalg.matrix_rank``) are dropped. The error is at
    rounding level and only reaches the starting points of Newton's method,
    which works on the exact ``A1``.
    """
    n = A1.shape[0]
    Us, sv, Vh = np.linalg.svd(A1)
    r = int(np.count_nonzero(sv > n * np.finfo(float).eps * sv[0])) if sv.size and sv[0] > 0 else 0
    if r >= n or r == 0:
        return None
    return Us[:, :r] * sv[:r], Vh[:r]


def _reduced_generator_matrix(A0, U, W, tau: float, n_nodes: int) -> np.ndarray:
    """The generator of :func:`generator_matrix` with only ``z = W u`` collocated on the delay nodes.

    With ``A1 = U W`` (rank r), an eigenvector ``(u_0, ..., u_N)`` of the
    full collocation has ``(lambda - D_11) [u_1..u_N] = d_10 u_0^T``, so
    ``u_N = rho(lambda) u_0`` for a scalar rational ``rho`` and
    ``(lambda I - A0 - A1 rho(lambda)) u_0 = 0``. The unknowns
    ``(u_0, z_1 .. z_N)``, ``z_j = W u_j`` (r each), obey the same
    collocation equations, ``lambda z_i = D_i0 W u_0 + sum_j D_ij z_j`` and
    ``lambda u_0 = A0 u_0 + U z_N``, and give the same ``rho`` and so
    exactly the same characteristic eigenvalues; what is lost are only the
    ``(n - r) N`` eigenvalues of ``D_11`` (eigenvectors with ``u_0 = 0``
    and ``A1 u_N = 0``), which are no roots. Size ``n + r N``.
    """
    n, r = U.shape
    N = int(n_nodes)
    _, Dm = _cheb(N)
    Dm = Dm * (2.0 / tau)
    M = np.zeros((n + r * N, n + r * N))
    M[:n, :n] = A0
    M[:n, n + r * (N - 1):] = U
    M[n:, :n] = np.kron(Dm[1:, :1], W)
    M[n:, n:] = np.kron(Dm[1:, 1:], np.eye(r))
    return M


def _refined_generator_roots(A0, A1, tau, N, count, *, factors=None, norms=None) -> tuple[np.ndarray, float]:
    """Newton-refined rightmost eigenvalues of the generator, those certified complete.

    Resolution: the collocation polynomial of degree N on ``[-tau, 0]``
    represents ``e^{s theta}`` accurately while ``|s| tau <= N / 2`` (the
    interpolation error is about ``(|s| tau / 4)^{N+1} / (N+1)!``), and there
    the generator's eigenvalues converge to every root (Breda, Maset and
    Vermiglio 2005). Roots outside that disk lie left of
    :func:`_certified_line`, so the refined roots right of that line are
    all the roots there are right of it. Eigenvalues that Newton moves far
    or does not converge from are spurious and dropped.

    ``factors``: ``(U, W)`` with ``A1 = U W`` of low rank (from
    :func:`_low_rank_factors`): the smaller :func:`_reduced_generator_matrix`
    is used. ``norms``: ``(||A0||_2, ||A1||_2)`` if already known.
    """
    if factors is None:
        M = generator_matrix(A0, A1, tau, N)
    else:
        M = _reduced_generator_matrix(A0, factors[0], factors[1], tau, N)
    approx = sort_roots(sla.eigvals(M, overwrite_a=True, check_finite=False))
    radius = 0.5 * N / tau
    if norms is None:
        line = _certified_line(A0, A1, tau, radius)
    else:
        line = _line_from_norms(norms, tau, radius)
    cand = approx[np.abs(approx) <= 2.0 * radius]
    cand = cand[: 3 * count + 12]
    refined, conv = _newton_roots(cand, A0, A1, tau)
    moved = np.abs(refined - cand) / np.maximum(1.0, np.abs(cand))
    good = conv & (moved <= 1e-3) & (refined.real >= line)
    roots: list[complex] = []
    for s in refined[good]:
        if abs(s.imag) <= 1e-12 * max(1.0, abs(s)):
            s = complex(s.real, 0.0)
        if all(abs(s - r) > 1e-9 * max(1.0, abs(s)) for r in roots):
            roots.append(complex(s))
    return sort_roots(np.array(roots, dtype=complex)), line


def scalar_roots_lambertw(a: float, b: float, tau: float, branches=range(-3, 4)) -> np.ndarray:
    """Roots of ``s = a + b e^{-s tau}`` (scalar DDE) in closed form.

    ``s = a + W_k(b tau e^{-a tau}) / tau`` over the Lambert-W branches
    ``k``; the principal branch ``k = 0`` gives the rightmost root for
    ``b tau e^{-a tau} >= -1/e`` (Shinozaki and Mori 2006).

    Parameters
    ----------
    a, b : float
        Coefficients (1/s) of ``x' = a x + b x(t - tau)``.
    tau : float
        Delay (s), > 0.
    branches : iterable of int
        Lambert-W branches to evaluate.

    Returns
    -------
    complex ndarray, sorted by real part, descending.

    Examples
    --------
    >>> scalar_roots_lambertw(-1.0, 0.5, 1.0, branches=[0]).real.round(6)
    array([-0.314923])
    """
    z = b * tau * math.exp(-a * tau)
    return sort_roots(np.array([a + complex(lambertw(z, k)) / tau for k in branches]))
