"""Multiple characteristic roots: cluster the refined roots and count each cluster.

A root ``s*`` of ``chi(s) = det Delta(s)``, ``Delta(s) = s I - A0 - A1 e^{-s tau}``,
has algebraic multiplicity ``m`` when ``chi`` vanishes there to order ``m``.
Numerically a multiple root shows as a cluster: the generator's eigenvalues
near it and Newton's refinements of them. For a semisimple root (``m``
independent null vectors of ``Delta(s*)``, e.g. ``m`` states that nothing reads)
they coincide to rounding; for a defective one (a Jordan chain) they spread
like ``eps^(1/m)`` and Newton converges only linearly. Which it is, and how
many roots a cluster holds, the exact equation decides by the argument
principle::

    m(c, r) = (1 / 2 pi i) oint_{|s - c| = r} chi'(s) / chi(s) ds,
    chi'(s) / chi(s) = trace(Delta(s)^{-1} Delta'(s)),   Delta'(s) = I + tau A1 e^{-s tau},

the number of roots, with multiplicity, in the disc ``|s - c| < r``, and
``(1 / 2 pi i) oint (s - c) chi'/chi ds`` the sum of their offsets from ``c``,
so that a cluster's root is placed at its centroid ``c + m_1 / m``: accurate
to rounding times the disc's radius, where Newton's method on a defective
``m``-fold root stops at about ``eps^(1/m)``. The
integrand is analytic and periodic on the circle, so the trapezoidal rule
with ``P`` points converges geometrically: its error is about
``(r / d)^P`` for the nearest root outside at distance ``d``, and
:func:`cluster_roots` keeps ``r <= 0.3 d`` (``0.3^48 < 1e-25``). The count is
rounded to the nearest integer; a result further than 0.25 from one (a disc
too close to a root, or rounding in a nearly singular ``Delta``) is refused
and the cluster counts as its number of members.

The clusters are found by single linkage of the refined roots within
``CLUSTER_RADIUS max(1, |s|)``; a cluster of several members is one root
unless each member's own small disc counts exactly one (then they are
distinct simple roots that happen to be close, and stay apart).
"""

from __future__ import annotations

import numpy as np

__all__ = ["CLUSTER_RADIUS", "argument_count", "cluster_roots"]

#: refined roots closer than this (relative to max(1, |s|)) are examined as one cluster
CLUSTER_RADIUS = 1e-4

#: largest disc (relative to max(1, |s|)) in which a cluster's roots are counted
DISC_RADIUS = 1e-2

#: trapezoidal points on the counting circle
POINTS = 48


def argument_count(A0, A1, tau: float, center: complex, radius: float, points: int = POINTS,
                   moment: int = 0) -> complex:
    """``(1 / 2 pi i)`` times the contour integral of ``(s - center)^moment chi'/chi`` over ``|s - center| = radius``.

    With ``moment = 0`` close to an integer: the number of characteristic
    roots, with multiplicity, inside the circle (module docstring); complex,
    so that a caller sees how far from an integer it is. With ``moment = 1``
    the sum of those roots' offsets from ``center``.

    Parameters
    ----------
    A0, A1 : (n, n) array_like
        Model matrices (1/s).
    tau : float
        Delay (s).
    center : complex
        Centre of the disc (1/s).
    radius : float
        Radius (1/s), > 0; no root may lie on the circle.
    points : int
        Trapezoidal points.
    moment : int
        Power of ``s - center`` in the integrand.

    Returns
    -------
    complex

    Examples
    --------
    >>> round(argument_count([[0.0]], [[-np.exp(-1.0)]], 1.0, -1.0, 0.1).real, 12)   # s = -1 is a double root
    2.0
    """
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    n = A0.shape[0]
    z = np.exp(2j * np.pi * np.arange(points) / points)
    s = complex(center) + float(radius) * z
    e = np.exp(-s * tau)[:, None, None]
    eye = np.eye(n)
    Dl = s[:, None, None] * eye - A0 - A1 * e
    Dp = eye + tau * A1 * e
    with np.errstate(all="ignore"):
        try:
            g = np.trace(np.linalg.solve(Dl, Dp), axis1=1, axis2=2)
        except np.linalg.LinAlgError:  # a root on the circle: no count
            return complex(np.nan, np.nan)
    return complex(float(radius) * np.mean(g * z * (float(radius) * z) ** int(moment)))


def _count(A0, A1, tau, center, radius) -> int | None:
    """The rounded count, or None when it is no integer to within 0.25."""
    c = argument_count(A0, A1, tau, center, radius)
    m = round(c.real) if np.isfinite(c.real) else -1
    if m < 0 or abs(c - m) > 0.25:
        return None
    return int(m)


def _linkage(roots: np.ndarray) -> list[list[int]]:
    """Single-linkage clusters of ``roots`` (indices, in the order of their first member)."""
    groups: list[list[int]] = []
    for k, s in enumerate(roots):
        near = [g for g in groups
                if any(abs(s - roots[j]) <= CLUSTER_RADIUS * max(1.0, abs(s), abs(roots[j])) for j in g)]
        merged = [k]
        for g in near:
            merged = g + merged
            groups.remove(g)
        groups.append(sorted(merged))
    return sorted(groups, key=lambda g: g[0])


def _disc(center: complex, spread: float, others: np.ndarray) -> float:
    """Counting radius about ``center``: at most ``DISC_RADIUS max(1, |c|)`` and ``0.3`` of the
    distance to the nearest of ``others`` beyond the cluster's own neighbourhood, at least ``4 spread``."""
    scale = max(1.0, abs(center))
    dist = np.abs(others - center)
    dist = dist[dist > max(2.0 * spread, CLUSTER_RADIUS * scale)]
    radius = min(DISC_RADIUS * scale, 0.3 * float(dist.min()) if dist.size else np.inf)
    return max(radius, 4.0 * spread)


def _centroid(A0, A1, tau, center: complex, radius: float, m: int) -> complex:
    """``center`` moved to the centroid of the ``m`` roots its disc counts (module docstring)."""
    shift = argument_count(A0, A1, tau, center, radius, moment=1) / m
    if not (np.isfinite(shift) and abs(shift) <= radius):
        return center
    out = center + shift
    return complex(out.real, 0.0) if abs(out.imag) <= 1e-12 * max(1.0, abs(out)) else complex(out)


def cluster_roots(roots, approximations, A0, A1, tau: float, unsettled=()) -> tuple[np.ndarray, np.ndarray]:
    """Merge the clusters of ``roots`` that are one multiple root and count every root's multiplicity.

    Parameters
    ----------
    roots : (k,) complex array_like
        Distinct refined roots (1/s), as Newton's method left them.
    approximations : (N,) complex array_like
        The eigenvalues of the discretised generator (1/s): roots that were
        not refined still bound the counting discs.
    A0, A1 : (n, n) array_like
    tau : float
    unsettled : (u,) complex array_like
        Where Newton's method stopped without converging (near a defective
        multiple root it converges only linearly): each cluster of them far
        from ``roots`` is counted too, and kept as a root when its disc
        holds one.

    Returns
    -------
    roots : (k',) complex ndarray
        One entry per distinct root, ``roots`` first in their order, then
        those found among ``unsettled``: a simple root of ``roots``
        unchanged, bit for bit; a multiple one at the centroid of the roots
        its disc counts (a lone member closer to it than ``1e-12 max(1,
        |s|)`` is kept).
    multiplicities : (k',) int ndarray
        Algebraic multiplicity of each (the argument-principle count; the
        cluster's size where the count is refused).

    Examples
    --------
    Two states that nothing reads: ``chi(s) = s^2``, one root listed, counted twice.

    >>> r, m = cluster_roots([0.0], [0.0, 0.0], np.zeros((2, 2)), np.zeros((2, 2)), 1.0)
    >>> r.tolist(), m.tolist()
    ([0j], [2])
    """
    roots = np.asarray(roots, dtype=complex).reshape(-1)
    approx = np.asarray(approximations, dtype=complex).reshape(-1)
    loose = np.asarray(unsettled, dtype=complex).reshape(-1)
    out: list[complex] = []
    mult: list[int] = []
    discs: list[float] = []
    for group in _linkage(roots):
        members = roots[group]
        center = complex(members.mean()) if len(group) > 1 else complex(members[0])
        spread = float(np.max(np.abs(members - center)))
        # everything outside the cluster bounds the disc: the other refined roots and the generator's
        # eigenvalues beyond the cluster's own neighbourhood (they stand for roots not refined)
        radius = _disc(center, spread, np.concatenate([np.delete(roots, group), approx]))
        total = _count(A0, A1, tau, center, radius)
        if len(group) > 1:
            gap = min(abs(members[i] - members[j]) for i in range(len(group)) for j in range(i))
            own = [_count(A0, A1, tau, s, 0.3 * gap) for s in members]
            if total == len(group) and all(c == 1 for c in own):
                out.extend(complex(s) for s in members)  # close but distinct simple roots
                mult.extend([1] * len(group))
                discs.extend([0.3 * gap] * len(group))
                continue
        m = total if total is not None and total >= 1 else len(group)
        if m >= 2 and total is not None:
            moved = _centroid(A0, A1, tau, center, radius, m)
            if not (len(group) == 1 and abs(moved - center) <= 1e-12 * max(1.0, abs(center))):
                center = moved
        out.append(center)
        mult.append(m)
        discs.append(radius)
    settled = np.array(out, dtype=complex)
    for group in _linkage(loose):
        members = loose[group]
        center = complex(members.mean())
        if any(abs(center - c) <= max(r, CLUSTER_RADIUS * max(1.0, abs(c))) for c, r in zip(settled, discs)):
            continue  # counted with a settled root
        spread = float(np.max(np.abs(members - center)))
        radius = _disc(center, spread, np.concatenate([settled, np.delete(loose, group), approx]))
        total = _count(A0, A1, tau, center, radius)
        if total:
            out.append(_centroid(A0, A1, tau, center, radius, total))
            mult.append(total)
    return np.array(out, dtype=complex), np.array(mult, dtype=int)
