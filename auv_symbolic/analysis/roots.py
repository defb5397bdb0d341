"""Characteristic roots of the closed loop: two delays and a distributed delay.

The closed loop of a plant with delay ``tau_p`` and a law with memory window
``tau_l`` (:mod:`.loop`) is the retarded system::

    x'(t) = A0 x(t) + A1 x(t - tau_p)
            - B_l K [E x(t) + int_{-tau_l}^{0} expm(-A (tau_l + th)) A1_l E x(t + th) dth],

with characteristic function ``chi(s) = det Delta_cl(s)``,
``Delta_cl(s) = s I - A0 - A1 e^{-s tau_p} + B_l K T(s) E``. Its rightmost
roots are the eigenvalues of a Chebyshev collocation of the infinitesimal
generator on ``[-tau_max, 0]``, ``tau_max = max(tau_p, tau_l)`` (Breda, Maset
and Vermiglio 2005): on the nodes ``th_j = tau_max (cos(j pi / N) - 1) / 2``
the generator is ``d/dth``; at ``th_0 = 0`` it is the right-hand side above,
with ``x(t - tau_p)`` the interpolant at ``-tau_p`` and the distributed term
integrated against the Lagrange basis by Gauss-Legendre quadrature. Every
eigenvalue is then refined by Newton's method on the exact ``chi``
(``s <- s - 1 / trace(Delta_cl^-1 Delta_cl')``); those that do not converge,
or move far, are dropped.

Completeness: a root with ``Re s >= sigma`` satisfies
``|s| <= ||A0|| + ||A1|| e^{-sigma tau_p} + ||B_l K|| ||T||_sigma``
(``||T||_sigma`` from :meth:`.memory.MemoryTransfer.bound`); the degree-N
collocation resolves ``|s| <= N / (2 tau_max)``, so every root right of the
line where the bound meets that radius is found (:attr:`certified_real_part`).

States that nothing reads (a zero column in ``A0`` and ``A1``, not fed back
by the law: ``x_n``, ``y_e`` and then ``psi`` of a straight-level
linearisation under a heave-pitch law) each add an exact root at ``s = 0``
that no delay moves; they are taken out first and listed in
:attr:`ClosedLoopRoots.structural_zero_states`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from .._arrays import FrozenArrays, delay_seconds, readonly, whole_number
from ..linear.generator import chebyshev
from ..linear.roots import distinct_roots, sort_roots
from .loop import check_model, wire_law

#: largest generator matrix (rows) the root finder builds
_MAX_SIZE = 1600


@dataclass(frozen=True, eq=False)
class ClosedLoopRoots(FrozenArrays):
    """Rightmost characteristic roots of the closed loop (see the module docstring).

    Attributes
    ----------
    roots : (k,) complex ndarray
        Roots (1/s), sorted by real part, descending.
    residuals : (k,) ndarray
        Backward error at each root (:func:`residuals`), about 1e-16.
    plant_tau, law_tau : float
        The delays (s).
    n_nodes : int
        Chebyshev degree N used (0: no delay, plain eigenvalues).
    certified_real_part : float
        Every root with a larger real part is listed (1/s).
    structural_zero_states : tuple of str
        States taken out, each an exact root at 0 (not in :attr:`roots`).

    Examples
    --------
    >>> from auv_symbolic.analysis import closed_loop_roots
    >>> from auv_symbolic.examples import liu2022
    >>> r = closed_loop_roots(liu2022.model(), liu2022.design())
    >>> r.roots[:2].round(4)
    array([-2.3591+2.6103j, -2.3591-2.6103j])
    """

    roots: np.ndarray
    residuals: np.ndarray
    plant_tau: float
    law_tau: float
    n_nodes: int
    certified_real_part: float
    structural_zero_states: tuple[str, ...] = ()

    @property
    def spectral_abscissa(self) -> float:
        """Largest real part (1/s); when no root is listed, the certified line (no root lies right of it)."""
        return float(self.roots.real.max()) if self.roots.size else float(self.certified_real_part)

    @property
    def stable(self) -> bool:
        """Every root (structural zeros aside) in the open left half-plane, certified."""
        return self.certified_real_part <= 0.0 and self.spectral_abscissa < 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (complex roots as ``[re, im]`` pairs)."""
        return {"roots": [[float(r.real), float(r.imag)] for r in self.roots],
                "residuals": self.residuals.tolist(), "plant_tau": self.plant_tau, "law_tau": self.law_tau,
                "n_nodes": self.n_nodes, "certified_real_part": self.certified_real_part,
                "structural_zero_states": list(self.structural_zero_states),
                "spectral_abscissa": self.spectral_abscissa, "stable": self.stable}

    def __repr__(self) -> str:
        return (f"ClosedLoopRoots(k={self.roots.size}, spectral_abscissa={self.spectral_abscissa:.6g}, "
                f"stable={self.stable}, plant_tau={self.plant_tau:g}, law_tau={self.law_tau:g})")


def structural_zero_states(model, law_states=()) -> list[int]:
    """Indices of states nothing reads (zero columns of A0 and A1, iterated), the law's states excepted."""
    A0 = np.asarray(model.A0)
    A1 = np.asarray(model.A1)
    keep = np.ones(model.n_states, dtype=bool)
    protected = set(int(i) for i in law_states)
    changed = True
    while changed:
        changed = False
        rows = np.flatnonzero(keep)
        for j in rows:
            if j in protected:
                continue
            if not np.any(A0[rows, j]) and not np.any(A1[rows, j]):
                keep[j] = False
                changed = True
                rows = np.flatnonzero(keep)
    return [int(j) for j in np.flatnonzero(~keep)]


def reduced_wiring(model, law, who: str):
    """The law wired on ``model`` without its structural zero states, and those states' names."""
    full = wire_law(model, law, who)
    drop = structural_zero_states(model, full.state_idx)
    if not drop:
        return full, ()
    kept = [name for j, name in enumerate(model.state_names) if j not in drop]
    return wire_law(model.select(states=kept), law, who), tuple(model.state_names[j] for j in drop)


def lagrange_rows(x_nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Lagrange basis of the Chebyshev points ``x_nodes`` at ``x``: (len(x), N + 1), barycentric form."""
    N = x_nodes.size - 1
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    x = np.atleast_1d(np.asarray(x, dtype=float))
    diff = x[:, None] - x_nodes[None, :]
    exact = np.abs(diff) < 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = w / diff
        L = terms / terms.sum(axis=1, keepdims=True)
    hit = exact.any(axis=1)
    L[hit] = exact[hit].astype(float)
    return L


def generator(wiring, tau_p: float, N: int) -> np.ndarray:
    """The collocated generator of the closed loop (module docstring), ``n (N + 1)`` square."""
    model = wiring.model
    n = model.n_states
    tau_l = wiring.tau_law
    tau_max = max(tau_p, tau_l)
    x, Dm = chebyshev(N)
    Dm = Dm * (2.0 / tau_max)
    M = np.zeros((n * (N + 1), n * (N + 1)))
    M[n:, :] = np.kron(Dm[1:, :], np.eye(n))
    top = np.zeros((n, n * (N + 1)))
    top[:, :n] += model.A0
    if np.any(model.A1):
        row = lagrange_rows(x, np.array([2.0 * (-tau_p) / tau_max + 1.0]))[0]
        top += np.kron(row[None, :], model.A1)
    BK = wiring.B_l @ wiring.K                     # (n, n_l)
    idx = wiring.state_idx
    top[:, idx] -= BK                              # the x(t) part of x~
    mem = wiring.memory
    if mem.method != "identity":
        G = N // 2 + 40   # exact for the degree-N basis times the smooth kernel's first 80 Taylor terms
        g, gw = np.polynomial.legendre.leggauss(G)
        th = 0.5 * tau_l * (g - 1.0)              # [-tau_l, 0]
        wt = 0.5 * tau_l * gw
        kernel = sla.expm(-mem.A[None] * (tau_l + th)[:, None, None]) @ mem.A1   # (G, n_l, n_l)
        L = lagrange_rows(x, 2.0 * th / tau_max + 1.0)                            # (G, N+1)
        W = np.einsum("g,gj,gab->jab", wt, L, kernel)                            # (N+1, n_l, n_l)
        for j in range(N + 1):
            top[:, j * n + idx] -= BK @ W[j]
    M[:n, :] = top
    return M


def _bound(wiring, tau_p: float, sigma: float) -> float:
    """Upper bound of ``|s|`` for a root with ``Re s >= sigma``."""
    m = wiring.model
    return (float(np.linalg.norm(m.A0, 2)) + float(np.linalg.norm(m.A1, 2)) * math.exp(-sigma * tau_p)
            + float(np.linalg.norm(wiring.B_l @ wiring.K, 2)) * wiring.memory.bound(sigma))


def certified_line(wiring, tau_p: float, radius: float) -> float:
    """Real part right of which every root has ``|s| <= radius`` (``inf`` if none can be certified)."""
    hi = 1e3 / max(tau_p, wiring.tau_law, 1e-3)
    if _bound(wiring, tau_p, hi) >= radius:
        return float("inf")
    lo = -1.0
    while _bound(wiring, tau_p, lo) < radius:
        lo *= 2.0
        if lo < -1e8:
            return float("-inf")
    return float(brentq(lambda sg: _bound(wiring, tau_p, sg) - radius, lo, hi, xtol=1e-12))


def _newton(wiring, tau_p: float, s0: np.ndarray, tol: float = 1e-14, max_iter: int = 20):
    s = np.array(s0, dtype=complex)
    done = np.zeros(s.size, dtype=bool)
    for _ in range(max_iter):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        Dl, Dp = wiring.closed_delta(s[act], tau_p, derivative=True)
        with np.errstate(all="ignore"):
            try:
                tr = np.trace(np.linalg.solve(Dl, Dp), axis1=1, axis2=2)
            except np.linalg.LinAlgError:
                tr = np.array([_trace(d, p) for d, p in zip(Dl, Dp)])
            step = np.where(np.isfinite(tr) & (tr != 0), 1.0 / tr, 0.0)
        s[act] -= step
        done[act[np.abs(step) <= tol * np.maximum(1.0, np.abs(s[act]))]] = True
    return s, done


def _trace(Dl, Dp) -> complex:
    try:
        return complex(np.trace(np.linalg.solve(Dl, Dp)))
    except np.linalg.LinAlgError:
        return complex(np.inf)


def residuals(wiring, tau_p: float, roots) -> np.ndarray:
    """Backward error of each root: ``sigma_min(Delta_cl(s))`` over the size of its terms,
    ``|s| + ||A0|| + ||A1|| |e^{-s tau_p}| + ||B_l K T(s) E||`` (2-norms): about 1e-16 at a root."""
    roots = np.atleast_1d(np.asarray(roots, dtype=complex))
    if roots.size == 0:
        return np.zeros(0)
    model = wiring.model
    sv = np.linalg.svd(wiring.closed_delta(roots, tau_p), compute_uv=False)
    fb = np.linalg.norm(wiring.B_l @ wiring.feedback(roots), 2, axis=(1, 2))
    scale = (np.abs(roots) + np.linalg.norm(model.A0, 2) + np.linalg.norm(model.A1, 2)
             * np.abs(np.exp(-roots * tau_p)) + fb)
    return sv[:, -1] / scale


def closed_loop_roots(model, law, *, plant_tau: float | None = None, count: int | None = None,
                      n_nodes: int | None = None, right_of: float = 0.0) -> ClosedLoopRoots:
    """Rightmost characteristic roots of the model closed by the law (two delays).

    Parameters
    ----------
    model : LinearDelayModel
        The plant; its ``A1`` acts with delay ``plant_tau``.
    law : SuppressionLaw
        Acts by name (:func:`.loop.wire_law`); its memory window is ``law.tau``.
    plant_tau : float, optional
        The plant's delay (s); ``model.tau`` by default.
    count : int, optional
        Roots wanted (default ``n + 2``); fewer are listed when the
        discretisation certifies no more.
    n_nodes : int, optional
        Chebyshev degree; default: the smallest that certifies ``right_of``,
        grown by half until ``count`` certified roots are found or the
        matrix would exceed 1600 rows.
    right_of : float
        The discretisation must certify every root right of this line (1/s).

    Returns
    -------
    ClosedLoopRoots

    Examples
    --------
    >>> from auv_symbolic.analysis import closed_loop_roots
    >>> from auv_symbolic.examples import liu2022
    >>> closed_loop_roots(liu2022.model(), liu2022.design(), plant_tau=0.3).stable
    True
    """
    model = check_model(model, "closed_loop_roots")
    tau_p = model.tau if plant_tau is None else delay_seconds(plant_tau, "plant_tau")
    full, names = reduced_wiring(model, law, "closed_loop_roots")
    model = full.model
    n = model.n_states
    count = n + 2 if count is None else whole_number(count, "count", 1)
    tau_l = full.tau_law
    if max(tau_p if np.any(model.A1) else 0.0, tau_l if full.memory.method != "identity" else 0.0) == 0.0:
        Mx = model.A0 + model.A1
        Mx[:, full.state_idx] -= full.B_l @ full.K
        r = sort_roots(np.linalg.eigvals(Mx))
        return ClosedLoopRoots(readonly(r, complex), readonly(residuals(full, tau_p, r)), tau_p, tau_l, 0,
                               float("-inf"), names)
    tau_max = max(tau_p, tau_l)
    if n_nodes is None:
        need = _bound(full, tau_p, float(right_of))
        N = max(12, math.ceil(2.0 * tau_max * need) + 2)
        N = min(N, max(12, _MAX_SIZE // n - 1))
    else:
        N = whole_number(n_nodes, "n_nodes", 2)
    found = -1
    while True:
        approx = sort_roots(sla.eigvals(generator(full, tau_p, N), overwrite_a=True, check_finite=False))
        radius = 0.5 * N / tau_max
        line = certified_line(full, tau_p, radius)
        cand = approx[np.abs(approx) <= 2.0 * radius][: 3 * count + 12]
        ref, conv = _newton(full, tau_p, cand)
        moved = np.abs(ref - cand) / np.maximum(1.0, np.abs(cand))
        good = conv & (moved <= 1e-3) & (ref.real >= line)
        roots_arr = sort_roots(np.array(distinct_roots(ref[good]), dtype=complex))
        enough = roots_arr.size >= count and line <= right_of
        # stop: enough roots; or refining found no more (a deep spectrum no practical N reaches) once
        # right_of is certified and some root is listed; or the next matrix would be too large
        if n_nodes is not None or enough or (0 < roots_arr.size <= found and line <= right_of) \
                or n * ((3 * N) // 2 + 1) > _MAX_SIZE:
            break
        found = roots_arr.size
        N = (3 * N) // 2
    if roots_arr.size > count:
        cut = count
        if roots_arr[cut - 1].imag != 0.0 and abs(roots_arr[cut] - np.conj(roots_arr[cut - 1])) <= 1e-9 * max(
                1.0, abs(roots_arr[cut])):
            cut += 1  # keep a complex pair together
        roots_arr = roots_arr[:cut]
        line = max(line, float(roots_arr[-1].real))
    return ClosedLoopRoots(readonly(roots_arr, complex), readonly(residuals(full, tau_p, roots_arr)), tau_p,
                           tau_l, N, float(line), names)


def abscissa_over_delay(model, law, plant_taus) -> np.ndarray:
    """The closed loop's spectral abscissa (1/s) at each plant delay (s): the data of a stability chart.

    Examples
    --------
    >>> from auv_symbolic.analysis import abscissa_over_delay
    >>> from auv_symbolic.examples import liu2022
    >>> bool(abscissa_over_delay(liu2022.model(), liu2022.design(), [0.1])[0] < 0)
    True
    """
    from .._arrays import as_vector

    taus = as_vector(plant_taus, "plant_taus (s)")
    return np.array([closed_loop_roots(model, law, plant_tau=float(t), count=2).spectral_abscissa for t in taus])


def open_loop_roots(model, right_of: float = -1.0) -> np.ndarray:
    """Rightmost roots of the plant alone, ``det(s I - A0 - A1 e^{-s tau}) = 0``, right of ``right_of`` (1/s).

    :func:`closed_loop_roots` with a law that does nothing (gain 0 on the first
    state and input); the analyses use these roots to put grid points through
    the plant's lightly damped resonances.

    Examples
    --------
    >>> from auv_symbolic.analysis import open_loop_roots
    >>> from auv_symbolic.examples import liu2022
    >>> open_loop_roots(liu2022.model())[:2].round(4)
    array([-0.6265+2.4781j, -0.6265-2.4781j])
    """
    from types import SimpleNamespace

    idle = SimpleNamespace(K=np.zeros((1, 1)), A=np.zeros((1, 1)), A1=np.zeros((1, 1)), tau=0.0,
                           state_names=tuple(model.state_names[:1]), input_names=tuple(model.input_names[:1]))
    return closed_loop_roots(model, idle, count=2 * model.n_states, right_of=right_of).roots
