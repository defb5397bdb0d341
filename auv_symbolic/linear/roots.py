"""Characteristic roots of the linear delay system.

The rightmost roots of ``det(s I - A0 - A1 e^{-s tau}) = 0``: eigenvalues of
a Chebyshev collocation of the infinitesimal generator (Breda, Maset and
Vermiglio 2005), each refined by Newton's method on the exact equation, with
a certified line right of which no root is missed; the scalar equation in
closed form (Lambert W). A multiple root is listed once with its algebraic
multiplicity (:attr:`CharacteristicRoots.multiplicities`, counted by the
argument principle on the exact equation, :mod:`.multiplicity`). Root sorting
and matching are public helpers of this module (:func:`sort_roots`,
:func:`match_roots`, :func:`root_residuals`): the delay-free transformation
and the law design use them.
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
from .generator import generator_matrix, low_rank_factors, reduced_generator_matrix
from .multiplicity import cluster_roots
from .root_limits import SIZE_CAP, IncompleteRootsWarning, check_root_work, incomplete_roots

__all__ = ["CharacteristicRoots", "characteristic_roots", "generator_matrix", "sort_roots", "distinct_roots",
           "match_roots", "complex_array", "root_residuals", "scalar_roots_lambertw"]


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


def distinct_roots(values) -> list[complex]:
    """Newton-refined roots with their copies dropped: an imaginary part below 1e-12 relative is
    set to zero (a real root), and a value within 1e-9 relative of one kept before is the same root.

    Examples
    --------
    >>> distinct_roots([-1.0 + 1e-15j, -1.0 + 1e-12j, 1 + 2j, 1 - 2j])
    [(-1+0j), (1+2j), (1-2j)]
    """
    roots: list[complex] = []
    for s in np.asarray(values, dtype=complex).reshape(-1):
        if abs(s.imag) <= 1e-12 * max(1.0, abs(s)):
            s = complex(s.real, 0.0)
        if all(abs(s - r) > 1e-9 * max(1.0, abs(s)) for r in roots):
            roots.append(complex(s))
    return roots


def complex_array(values) -> np.ndarray:
    """A complex array from complex numbers, reals, or ``{"re", "im"}`` mappings (what ``to_jsonable`` writes).

    Examples
    --------
    >>> complex_array([{"re": 1.0, "im": -2.0}, 3.0]).tolist()
    [(1-2j), (3+0j)]
    """
    out = [complex(v["re"], v["im"]) if isinstance(v, Mapping) else complex(v) for v in list(values)]
    return np.asarray(out, dtype=complex).reshape(-1)


def match_roots(values, roots, tol: float, multiplicities=None) -> np.ndarray:
    """For each of ``values``, the index of the nearest entry of ``roots`` not yet used up within
    ``|v - s| <= tol max(1, |s|)``, or -1 (root ``j`` is matched at most ``multiplicities[j]``
    times, once without ``multiplicities``).

    Parameters
    ----------
    values : (k,) array_like of complex
        E.g. the eigenvalues of the delay-free matrix A.
    roots : (r,) array_like of complex
        E.g. :attr:`CharacteristicRoots.roots`.
    tol : float
        Relative distance for a match.
    multiplicities : (r,) array_like of int, optional
        How often each root may be matched (e.g.
        :attr:`CharacteristicRoots.multiplicities`: an eigenvalue of A that
        is a multiple root matches it as often as its multiplicity).

    Returns
    -------
    (k,) ndarray of int

    Examples
    --------
    >>> match_roots([-1.0, 5.0], [-2.0, -1.0 + 1e-12], 1e-9).tolist()
    [1, -1]
    >>> match_roots([0.0, 0.0, -1.0, 0.0], [0.0, -1.0], 1e-9, multiplicities=[2, 1]).tolist()
    [0, 0, 1, -1]
    """
    values = np.asarray(values, dtype=complex).reshape(-1)
    roots = np.asarray(roots, dtype=complex).reshape(-1)
    left = (np.ones(len(roots), dtype=int) if multiplicities is None
            else np.array(multiplicities, dtype=int).reshape(-1).copy())
    out = np.full(len(values), -1, dtype=int)
    for k, v in enumerate(values):
        if len(roots) == 0:
            break
        dist = np.abs(roots - v)
        for j in np.argsort(dist):
            if dist[j] > tol * max(1.0, abs(roots[j])):
                break
            if left[j] > 0:
                out[k] = int(j)
                left[j] -= 1
                break
    return out


def root_residuals(lams, A0, A1, tau: float) -> np.ndarray:
    """``sigma_min(Delta(s)) / sigma_max(Delta(s))`` at each ``s`` of ``lams``, with
    ``Delta(s) = s I - A0 - A1 e^{-s tau}`` (one batched SVD): about 1e-16 at a root.

    A scalar ``Delta`` has ``sigma_min = sigma_max``; its backward error is
    ``|Delta(s)| / (|s| + |A0| + |A1| |e^{-s tau}|)`` instead.

    Examples
    --------
    >>> float(root_residuals([-0.5], [[-1.0]], [[0.5]], 0.0)[0])
    0.0
    >>> bool(root_residuals([-0.3], [[-1.0]], [[0.5]], 1.0)[0] > 0.01)   # no root: not small
    True
    """
    lams = np.asarray(lams, dtype=complex).reshape(-1)
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    if lams.size == 0:
        return np.empty(0)
    n = A0.shape[0]
    stack = lams[:, None, None] * np.eye(n) - A0 - A1 * np.exp(-lams * tau)[:, None, None]
    if n == 1:
        scale = np.abs(lams) + abs(A0[0, 0]) + abs(A1[0, 0]) * np.abs(np.exp(-lams * tau))
        return np.abs(stack[:, 0, 0]) / np.maximum(scale, np.finfo(float).tiny)
    sv = np.linalg.svd(stack, compute_uv=False)
    return sv[:, -1] / np.maximum(sv[:, 0], np.finfo(float).tiny)


@dataclass(frozen=True, eq=False)
class CharacteristicRoots(FrozenArrays):
    """Rightmost roots of ``det(s I - A0 - A1 e^{-s tau}) = 0``.

    Array-like: ``np.asarray(roots)``, ``len(roots)``, ``roots[0]`` (the
    rightmost) all work on :attr:`roots`.

    Attributes
    ----------
    roots : (k,) complex ndarray
        Distinct roots (1/s), sorted by real part, descending (ties: positive
        imaginary part first); a multiple root is listed once.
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
    multiplicities : (k,) int ndarray
        Algebraic multiplicity of each root (the order of the zero of
        ``det Delta``, counted by the argument principle on the exact
        equation; see :mod:`auv_symbolic.linear.multiplicity`). Without
        delay (method ``"eig"``) the roots are the eigenvalues as
        ``numpy.linalg.eigvals`` lists them, each with multiplicity 1.
        ``count`` and :attr:`complete` count roots with their multiplicity.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=1.0)
    >>> r = auv.characteristic_roots(lin, count=3)
    >>> r.stable
    True

    Two states that nothing reads give a double root at 0:

    >>> two = auv.LinearDelayModel(A0=[[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, -1.0]],
    ...                            A1=[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.5]], B=[0, 0, 1], tau=1.0)
    >>> r = auv.characteristic_roots(two, count=3)
    >>> r.roots[:2].round(6).tolist(), r.multiplicities[:2].tolist()
    ([0j, (-0.314923+0j)], [2, 1])
    """

    roots: np.ndarray
    residuals: np.ndarray
    refined: np.ndarray
    tau: float
    n_nodes: int
    method: str
    requested: int = 0
    certified_real_part: float = float("nan")
    multiplicities: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.multiplicities is None:
            object.__setattr__(self, "multiplicities", readonly(np.ones(len(self.roots)), int))

    @property
    def total(self) -> int:
        """Number of roots counted with their multiplicity."""
        return int(np.sum(self.multiplicities))

    def repeated(self) -> np.ndarray:
        """The roots, each listed as often as its multiplicity: ``(total,)`` complex, sorted as :attr:`roots`.

        Examples
        --------
        >>> r = CharacteristicRoots(np.array([0j, -1 + 0j]), np.zeros(2), np.ones(2, bool), 1.0, 8, "x", 3, -2.0,
        ...                         np.array([2, 1]))
        >>> r.repeated().tolist()
        [0j, 0j, (-1+0j)]
        """
        return np.repeat(self.roots, self.multiplicities)

    @property
    def complete(self) -> bool:
        """True when as many roots as requested were found, counted with multiplicity (a delay-free
        model has only n)."""
        return self.total >= self.requested or self.method == "eig"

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
                "multiplicities": self.multiplicities.tolist(),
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
        roots = complex_array(data["roots"])
        mult = data.get("multiplicities")
        return cls(roots=readonly(roots, complex),
                   residuals=readonly(np.asarray(data["residuals"], dtype=float)),
                   refined=readonly(np.asarray(data["refined"], dtype=bool), bool), tau=float(data["tau"]),
                   n_nodes=int(data["n_nodes"]), method=str(data["method"]), requested=int(data.get("requested", 0)),
                   certified_real_part=float(data.get("certified_real_part", float("nan"))),
                   multiplicities=readonly(np.ones(len(roots)) if mult is None else mult, int))

    def __repr__(self) -> str:
        multiple = "" if self.total == len(self.roots) else f", with multiplicity {self.total}"
        return (f"CharacteristicRoots(k={len(self.roots)}{multiple}, spectral_abscissa={self.spectral_abscissa:.6g}, "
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
    (two approximations converging to one root) are merged, and each root's
    algebraic multiplicity is counted on the exact equation
    (:func:`~auv_symbolic.linear.multiplicity.cluster_roots`): a multiple
    root is listed once, with its multiplicity in
    :attr:`CharacteristicRoots.multiplicities`.

    Parameters
    ----------
    lin : LinearDelayModel or DelayFreeModel
        The delay model (A0, A1 in 1/s, tau in s).
    count : int
        How many rightmost roots to return, counted with multiplicity
        (complex pairs count twice; one more is returned when the cut would
        split a pair). A delay-free model (``tau = 0`` or ``A1 = 0``) has
        only ``n``.
    n_nodes : int, optional
        Chebyshev degree N. Default ``max(12, 4 ceil(count / n) + 8)``
        (with ``right_of``: the smallest N that certifies ``right_of``, at
        least 8, if within the cap), capped so that ``n (N + 1)`` stays
        below ``SIZE_CAP`` (1200); it grows by half while fewer than ``count`` certified roots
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
    :func:`~auv_symbolic.linear.generator.reduced_generator_matrix`).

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
    factors = low_rank_factors(A1)
    found = -1
    while True:
        roots, mult, line = _refined_generator_roots(A0, A1, tau, N, count, factors=factors, norms=norms)
        total = int(mult.sum())
        # too few certified roots: refine the discretisation (the certified
        # line moves left like -ln(N) / tau); stop when refining adds
        # nothing (a low-rank A1 puts the deeper roots so far left,
        # Re s ~ -(d / tau) ln|s|, that no practical N reaches them), or
        # when the caller needs nothing left of the certified line (while
        # no root is certified, refining goes on: a long delay with a
        # strong A1 needs a fine discretisation for the first one)
        if (total >= count or 0 < total <= found or n * (N + 1) > SIZE_CAP
                or (right_of is not None and line <= right_of)):
            break
        found = total
        N = (3 * N) // 2
    # the first roots whose multiplicities reach count
    cut = int(np.searchsorted(np.cumsum(mult), count)) + 1 if total >= count else len(roots)
    # keep complex-conjugate pairs together
    if cut < len(roots) and roots[cut - 1].imag != 0.0 and abs(roots[cut] - np.conj(roots[cut - 1])) <= (
            1e-9 * max(1.0, abs(roots[cut]))):
        cut += 1
    roots, mult = roots[:cut], mult[:cut]
    ok = np.ones(len(roots), dtype=bool)
    if total >= count:
        line = float(roots[-1].real)  # complete up to the last root returned
    elif right_of is None:  # a caller who asked for count roots is told, not just handed fewer
        warnings.warn(incomplete_roots(total, count, line, N, n), stacklevel=2)
    return CharacteristicRoots(readonly(roots, complex), readonly(root_residuals(roots, A0, A1, tau)),
                               readonly(ok, bool), tau, N, "chebyshev-generator+newton", count, line,
                               readonly(mult, int))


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


def _refined_generator_roots(A0, A1, tau, N, count, *, factors=None,
                             norms=None) -> tuple[np.ndarray, np.ndarray, float]:
    """Newton-refined rightmost eigenvalues of the generator, those certified complete, with
    their multiplicities (:func:`~auv_symbolic.linear.multiplicity.cluster_roots`).

    Resolution: the collocation polynomial of degree N on ``[-tau, 0]``
    represents ``e^{s theta}`` accurately while ``|s| tau <= N / 2`` (the
    interpolation error is about ``(|s| tau / 4)^{N+1} / (N+1)!``), and there
    the generator's eigenvalues converge to every root (Breda, Maset and
    Vermiglio 2005). Roots outside that disk lie left of
    :func:`_certified_line`, so the refined roots right of that line are
    all the roots there are right of it. Eigenvalues that Newton moves far
    or does not converge from are spurious and dropped.

    ``factors``: ``(U, W)`` with ``A1 = U W`` of low rank (from
    :func:`~.generator.low_rank_factors`): the smaller :func:`~.generator.reduced_generator_matrix`
    is used. ``norms``: ``(||A0||_2, ||A1||_2)`` if already known.
    """
    if factors is None:
        M = generator_matrix(A0, A1, tau, N)
    else:
        M = reduced_generator_matrix(A0, factors[0], factors[1], tau, N)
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
    roots = distinct_roots(refined[good])
    # where Newton stopped short of convergence (linearly convergent at a defective multiple root)
    loose = ~good & np.isfinite(refined) & (moved <= 1e-2) & (refined.real >= line)
    distinct, mult = cluster_roots(sort_roots(np.array(roots, dtype=complex)), approx, A0, A1, tau,
                                   unsettled=refined[loose])
    order = np.lexsort((-distinct.imag, -np.round(distinct.real, 12)))  # as sort_roots
    return distinct[order], mult[order], line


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
