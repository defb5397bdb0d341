"""Which solution of ``A = A0 + expm(-tau A) A1``: the one whose spectrum is the rightmost roots.

Every solution ``A`` has n characteristic roots of the delay system as its
eigenvalues (a left eigenvector ``v^H A = l v^H`` gives
``v^H Delta(l) = 0``), and the equation has one solution per admissible
choice of n roots. The law designed on ``A`` moves those n roots and cannot
touch the others (:func:`auv_symbolic.design_law`), so the useful solution
is the principal one: its eigenvalues are the n rightmost roots, counted with
multiplicity. For ``x' = a x + b x(t - tau)`` it is
``a + W_0(b tau e^{-a tau}) / tau`` (principal Lambert-W branch).

:func:`rightmost_check` says whether a solution is principal;
:func:`rightmost_solution` builds the principal one from the roots and
their left null vectors: with ``v_k^H Delta(s_k) = 0`` for n roots whose
null vectors are independent, ``A = W^{-1} diag(s) W`` (rows of ``W`` the
``v_k^H``) satisfies ``v_k^H A = s_k v_k^H`` and
``v_k^H (A0 + expm(-tau A) A1) = v_k^H (A0 + e^{-s_k tau} A1) = s_k v_k^H``,
so ``A = A0 + expm(-tau A) A1`` on the basis ``W``: it is the solution.
A real ``A`` needs a spectrum closed under conjugation, with conjugate null
vectors for conjugate roots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from .roots import CharacteristicRoots

__all__ = ["RightmostCheck", "rightmost_check", "rightmost_solution", "NoRealSolutionError"]


class NoRealSolutionError(DesignError):
    """No real matrix has the n rightmost characteristic roots as its spectrum."""


@dataclass(frozen=True)
class RightmostCheck:
    """Whether the eigenvalues of a solution are the n rightmost characteristic roots.

    Attributes
    ----------
    principal : bool or None
        True: they are (certified); False: some root right of the lowest
        eigenvalue is not among them (:attr:`skipped`); None: the roots are
        certified only right of :attr:`certified_real_part`, above the lowest
        eigenvalue, and none right of it is skipped.
    skipped : tuple of complex
        Roots (1/s) right of the lowest eigenvalue that the spectrum leaves out.
    lowest : float
        The smallest real part of the eigenvalues (1/s).
    certified_real_part : float
        Every root right of it was listed (1/s).
    """

    principal: bool | None
    skipped: tuple[complex, ...]
    lowest: float
    certified_real_part: float


def _radius(s: complex, m: int) -> float:
    """How far an eigenvalue of A may sit from an m-fold root: a defective root splits like eps^(1/m)."""
    return max(1e-7, 1e-15 ** (1.0 / m)) * max(1.0, abs(s))


def rightmost_check(eigenvalues, roots: CharacteristicRoots) -> RightmostCheck:
    """Compare the eigenvalues of a solution with the rightmost characteristic roots.

    Parameters
    ----------
    eigenvalues : (n,) complex array_like
        Eigenvalues of the solution ``A`` (1/s).
    roots : CharacteristicRoots
        At least the ``n + 1`` rightmost roots, or those right of the lowest eigenvalue.

    Returns
    -------
    RightmostCheck

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[1.6]], A1=[[-1.8]], B=[[1.0]], tau=1.0)
    >>> roots = auv.characteristic_roots(lin, count=2)
    >>> rightmost_check([0.4355], roots).principal   # the W_-1 branch; W_0 gives 0.7483
    False
    """
    lam = np.asarray(eigenvalues, dtype=complex).reshape(-1)
    listed = np.asarray(roots.roots, dtype=complex)
    left = np.array(roots.multiplicities, dtype=int).copy()
    for v in lam[np.argsort(-lam.real)]:
        if not listed.size:
            break
        dist = np.abs(listed - v)
        for j in np.argsort(dist):
            if dist[j] > _radius(listed[j], int(roots.multiplicities[j])):
                break
            if left[j] > 0:
                left[j] -= 1
                break
    lowest = float(lam.real.min()) if lam.size else float("inf")
    tie = 1e-9 * max(1.0, abs(lowest))
    skipped = tuple(complex(s) for s, k in zip(listed, left) if k > 0 and s.real > lowest + tie)
    line = float(roots.certified_real_part)
    if skipped:
        principal: bool | None = False
    elif line <= lowest + tie:
        principal = True  # every root right of the lowest eigenvalue is listed, and each is used
    else:
        principal = None
    return RightmostCheck(principal, skipped, lowest, line)


def _format(values) -> str:
    return ", ".join(f"{complex(v).real:.6g}{complex(v).imag:+.6g}j" for v in values)


def rightmost_solution(A0, A1, tau: float, roots: CharacteristicRoots) -> np.ndarray:
    """The real solution whose eigenvalues are the n rightmost roots (module docstring).

    Parameters
    ----------
    A0, A1 : (n, n) array_like
        Model matrices (1/s).
    tau : float
        Delay (s).
    roots : CharacteristicRoots
        At least the n rightmost roots, counted with multiplicity.

    Returns
    -------
    (n, n) ndarray
        ``W^{-1} diag(s) W``: a start for Newton's method, exact to rounding.

    Raises
    ------
    NoRealSolutionError
        The n rightmost roots are not closed under conjugation (the cut
        splits a complex pair), so no real matrix has them as its spectrum;
        for a scalar model without any real root it says so.
    DesignError
        Fewer than n roots are listed, a multiple root among them is
        defective (fewer null vectors than its multiplicity), or the null
        vectors are dependent: no solution has these roots as its spectrum.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[1.6]], A1=[[-1.8]], B=[[1.0]], tau=1.0)
    >>> rightmost_solution(lin.A0, lin.A1, lin.tau, auv.characteristic_roots(lin, count=2)).round(4)
    array([[0.7483]])
    """
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    n = A0.shape[0]
    listed = np.asarray(roots.roots, dtype=complex)
    mult = np.asarray(roots.multiplicities, dtype=int)
    if int(mult.sum()) < n:
        raise DesignError(f"only {int(mult.sum())} characteristic roots are resolved (certified right of Re s = "
                          f"{roots.certified_real_part:.4g} 1/s), {n} are needed for the rightmost solution")
    take = np.minimum(mult, np.maximum(0, n - np.concatenate([[0], np.cumsum(mult)[:-1]])))
    chosen = [(complex(s), int(k)) for s, k in zip(listed, take) if k > 0]
    needed = [s for s, k in chosen for _ in range(k)]
    for s, k in chosen:
        if s.imag != 0.0 and sum(kk for r, kk in chosen if abs(r - np.conj(s)) <= 1e-9 * max(1.0, abs(s))) != k:
            rest = [r for r in listed if abs(r - np.conj(s)) <= 1e-9 * max(1.0, abs(s))]
            message = (f"no real A = A0 + expm(-tau A) A1 has the {n} rightmost characteristic roots as its "
                       f"eigenvalues: they are {_format(needed)}, and the cut after {n} splits the complex pair "
                       f"{_format([s] + rest[:1])} (a real matrix's spectrum is closed under conjugation)")
            if n == 1:
                z = float(A1[0, 0]) * tau * math.exp(-float(A0[0, 0]) * tau)
                if z < -1.0 / math.e:
                    message = (f"no real solution of A = A0 + expm(-tau A) A1 exists: every characteristic root of "
                               f"x' = a x + b x(t - tau) is complex, since b tau e^(-a tau) = {z:.6g} < -1/e "
                               f"(the rightmost are {_format([s, np.conj(s)])} 1/s)")
            raise NoRealSolutionError(message + ". Fix: the delay-free transformation needs a real A; "
                                                "change tau or the delayed terms")
    rows: list[np.ndarray] = []
    vals: list[complex] = []
    for s, k in chosen:
        if s.imag < 0.0:
            continue  # taken with its conjugate
        D = s * np.eye(n) - A0 - A1 * np.exp(-s * tau)
        U, sv, _ = np.linalg.svd(D)
        size = abs(s) + np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2) * abs(np.exp(-s * tau))
        null = int(np.count_nonzero(sv <= 1e-9 * size))
        if null < k:
            raise DesignError(
                f"the characteristic root {_format([s])} (multiplicity {int(mult[list(listed).index(s)])}) has "
                f"only {null} independent null vector(s), fewer than the {k} a diagonalisable solution with the "
                f"{n} rightmost roots {_format(needed)} needs (the root is defective); no such solution is built")
        for j in range(n - k, n):
            v = U[:, j].conj()
            if s.imag == 0.0:
                rows.append(v.real if np.abs(v.imag).max() <= 1e-12 else v)
                vals.append(s)
            else:
                rows.extend([v, v.conj()])
                vals.extend([s, np.conj(s)])
    W = np.array(rows, dtype=complex)
    cond = np.linalg.cond(W)
    if not np.isfinite(cond) or cond > 1e12:
        raise DesignError(
            f"no solution has the {n} rightmost characteristic roots {_format(needed)} as its eigenvalues: their "
            f"left null vectors are dependent (condition number {cond:.2g})")
    A = np.linalg.solve(W, np.asarray(vals)[:, None] * W)
    return np.ascontiguousarray(A.real)
