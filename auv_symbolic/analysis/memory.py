"""The law's memory term in transfer form: the Laplace transform of eq. (19).

The suppression law feeds back the transformed state (paper eq. 19)::

    x~(t) = x(t) + int_{t-tau}^{t} expm(A (t - tau - h)) A1 x(h) dh.

With ``h = t - r`` the integral is a convolution of ``x`` with the kernel
``expm(A (r - tau)) A1`` on ``r in [0, tau]``, so for zero initial history
``x~(s) = T(s) x(s)`` with

    T(s) = I + M(s) A1,
    M(s) = int_0^tau expm(A (r - tau)) e^{-s r} dr
         = e^{-s tau} int_0^tau expm((s I - A) u) du           (u = tau - r)
         = (s I - A)^{-1} (expm(-A tau) - e^{-s tau} I).

The last form is singular where ``s`` is an eigenvalue of ``A``, but the
singularity is removable: ``M`` is an entire function of ``s`` (the integral
of an entire integrand over a finite interval). In the eigenbasis
``A = V diag(l_i) V^-1``,

    M(s) = V diag(m(s, l_i)) V^-1,
    m(s, l) = (e^{-l tau} - e^{-s tau}) / (s - l) = tau e^{-s tau} phi1((s - l) tau),
    phi1(z) = (e^z - 1) / z    (phi1(0) = 1),

which is evaluated without cancellation at and near ``s = l``. Its derivative
(for Newton's method on characteristic roots) is

    M'(s) = V diag(m'(s, l_i)) V^-1,   m'(s, l) = -tau m(s, l) + tau^2 e^{-s tau} (phi1 - phi2)((s - l) tau),
    phi2(z) = (e^z - 1 - z) / z^2.

When ``A`` is not diagonalisable to working accuracy (the eigenvector matrix
ill-conditioned, or its residual large), ``M`` and ``M'`` come from one block
exponential per frequency instead (Van Loan 1978):
``expm([[Z, I, 0], [0, 0, I], [0, 0, 0]] tau)`` with ``Z = s I - A`` holds
``int_0^tau e^{Z u} du`` and ``int_0^tau e^{Z u} (tau - u) du`` in its first
block row.

With ``s = j omega`` this is the exact frequency response of the law's
distributed delay; nothing is approximated.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .._arrays import as_matrix, delay_seconds
from ..errors import ShapeError

#: |z| below which phi1 and phi2 are summed as series (cancellation above it is < 4 eps / |z|^2)
_SERIES_RADIUS = 0.5
_SERIES_TERMS = 22  # 0.5^22 / 23! ~ 1e-29: the truncation is far below round-off
#: eigendecomposition accepted when cond(V) and the residual are below these
_MAX_COND = 1e6
_MAX_RESIDUAL = 1e-13


def _phi12(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``phi1(z) = (e^z - 1)/z`` and ``phi2(z) = (e^z - 1 - z)/z^2``, elementwise, without cancellation."""
    z = np.asarray(z, dtype=complex)
    small = np.abs(z) < _SERIES_RADIUS
    phi1 = np.empty_like(z)
    phi2 = np.empty_like(z)
    zs = z[small]
    # phi1 = sum z^k / (k+1)!,  phi2 = sum z^k / (k+2)!  (Horner, from the highest term)
    p1 = np.zeros_like(zs)
    p2 = np.zeros_like(zs)
    fact = [1.0]
    for k in range(1, _SERIES_TERMS + 3):
        fact.append(fact[-1] * k)
    for k in range(_SERIES_TERMS, -1, -1):
        p1 = p1 * zs + 1.0 / fact[k + 1]
        p2 = p2 * zs + 1.0 / fact[k + 2]
    phi1[small] = p1
    phi2[small] = p2
    zb = z[~small]
    em1 = np.expm1(zb)
    phi1[~small] = em1 / zb
    phi2[~small] = (em1 - zb) / (zb * zb)
    return phi1, phi2


def _scalar_memory(s: np.ndarray, lam: np.ndarray, tau: float, derivative: bool):
    """``m(s, l)`` (and ``m'``) for every pair: arrays of shape (F, n).

    For ``Re (s - l) > 0`` the factor ``e^{-s tau} e^{(s - l) tau}`` is
    rewritten as ``e^{-l tau}`` times a decaying exponential, so nothing
    overflows that the law's own kernel ``expm(-A tau)`` does not.
    """
    z = (s[:, None] - lam[None, :]) * tau
    right = z.real > 0.0
    es = np.exp(-s * tau)[:, None]
    with np.errstate(over="ignore", invalid="ignore"):
        el = np.broadcast_to(np.exp(-lam * tau)[None, :], z.shape)
    phi1, phi2 = _phi12(z)
    # e^{-s tau} phi_k(z) for Re z <= 0, and the same value from e^{-l tau} for Re z > 0
    E1 = es * phi1
    E2 = es * phi2
    if np.any(right):
        zr = z[right]
        q = np.exp(-zr)
        big = np.abs(zr) >= _SERIES_RADIUS
        e_l = el[right]
        E1r = E1[right]
        E2r = E2[right]
        E1r[big] = e_l[big] * (-np.expm1(-zr[big])) / zr[big]
        E2r[big] = e_l[big] * (1.0 - q[big] - zr[big] * q[big]) / (zr[big] * zr[big])
        E1[right] = E1r
        E2[right] = E2r
    m = tau * E1
    if not derivative:
        return m, None
    dm = -tau * m + tau * tau * (E1 - E2)
    return m, dm


@dataclass(frozen=True, eq=False)
class MemoryTransfer:
    """``T(s) = I + M(s) A1``: the transfer from ``x`` to the law's ``x~`` (see the module docstring).

    Parameters
    ----------
    A : (n, n) array_like
        The law's delay-free matrix (1/s).
    A1 : (n, n) array_like
        The delayed-state matrix the law was designed with (1/s).
    tau : float
        The law's memory window (s), >= 0; 0 gives ``T = I``.

    Attributes
    ----------
    method : str
        ``"eigen"`` (diagonalisation, vectorised) or ``"block-expm"`` (one
        Van Loan exponential per frequency, for a non-diagonalisable ``A``).

    Examples
    --------
    >>> import numpy as np
    >>> mt = MemoryTransfer(A=[[0.5]], A1=[[1.0]], tau=0.2)
    >>> s = np.array([1j])
    >>> bool(np.allclose(mt.T(s)[0, 0, 0], 1 + (np.exp(-0.1) - np.exp(-0.2j)) / (1j - 0.5)))
    True
    """

    A: np.ndarray
    A1: np.ndarray
    tau: float
    method: str = field(default="", init=False)
    _V: np.ndarray | None = field(default=None, init=False, repr=False)
    _Vinv: np.ndarray | None = field(default=None, init=False, repr=False)
    _lam: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        A = as_matrix(self.A, "law A")
        n = A.shape[0]
        if A.shape != (n, n):
            raise ShapeError(f"law A must be square, got {A.shape}")
        A1 = as_matrix(self.A1, "law A1", (n, n))
        tau = delay_seconds(self.tau, "law tau")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "A1", A1)
        object.__setattr__(self, "tau", tau)
        if tau == 0.0 or not np.any(A1):
            object.__setattr__(self, "method", "identity")
            return
        decomposition = _eigen_decomposition(A)
        if decomposition is None:
            object.__setattr__(self, "method", "block-expm")
            return
        lam, V, Vinv = decomposition
        for key, value in (("_lam", lam), ("_V", V), ("_Vinv", Vinv), ("method", "eigen")):
            object.__setattr__(self, key, value)

    @property
    def n(self) -> int:
        """Number of law states."""
        return self.A.shape[0]

    def M(self, s, derivative: bool = False):
        """``M(s)`` (and ``M'(s)`` when ``derivative``) at the complex points ``s``: (F, n, n) arrays."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        n = self.n
        if self.method == "identity":
            Z = np.zeros((s.size, n, n), dtype=complex)
            return (Z, Z.copy()) if derivative else Z
        if self.method == "eigen":
            m, dm = _scalar_memory(s, self._lam, self.tau, derivative)
            M = (self._V[None] * m[:, None, :]) @ self._Vinv
            if not derivative:
                return M
            return M, (self._V[None] * dm[:, None, :]) @ self._Vinv
        return _block_expm_memory(self.A, self.tau, s, derivative)

    def T(self, s, derivative: bool = False):
        """``T(s) = I + M(s) A1`` (and ``T'(s) = M'(s) A1``): (F, n, n) arrays."""
        if derivative:
            M, dM = self.M(s, True)
            return np.eye(self.n) + M @ self.A1, dM @ self.A1
        return np.eye(self.n) + self.M(s) @ self.A1

    @functools.cached_property
    def _kernel_norms(self) -> tuple[np.ndarray, np.ndarray]:
        """``u_k = k tau / 64`` and ``||expm(-A u_k)||_2`` (k = 0..63), for :meth:`bound`."""
        u = self.tau / 64 * np.arange(64)
        # expm(-A u_k) = expm(-A h)^k: one exponential and 63 products, not 64 exponentials (the
        # bound is used by every closed-loop root search; round-off k eps is far inside its slack)
        step = sla.expm(-self.A * (self.tau / 64))
        powers = np.empty((64,) + self.A.shape)
        powers[0] = np.eye(self.n)
        for k in range(1, 64):
            powers[k] = powers[k - 1] @ step
        return u, np.linalg.norm(powers, 2, axis=(1, 2))

    def bound(self, sigma: float = 0.0) -> float:
        """An upper bound of ``||T(s)||_2`` on the half-plane ``Re s >= sigma``.

        ``||M(s)|| <= int_0^tau ||expm(-A u)|| e^{-sigma (tau - u)} du``; on each of
        64 pieces ``[u_k, u_k + h]``, ``||expm(-A u)|| <= ||expm(-A u_k)|| e^{a (u - u_k)}``
        with ``a = ||A||_2``, integrated exactly: rigorous, and close to the
        integral itself (``e^{a h}`` is near 1).
        """
        if self.method == "identity":
            return 1.0
        tau = self.tau
        u, norms = self._kernel_norms
        h = u[1] - u[0]
        c = float(np.linalg.norm(self.A, 2)) + float(sigma)
        piece = h if abs(c * h) < 1e-12 else np.expm1(c * h) / c
        integral = float(np.sum(norms * np.exp(-float(sigma) * (tau - u))) * piece)
        return 1.0 + float(np.linalg.norm(self.A1, 2)) * integral


def _eigen_decomposition(A: np.ndarray):
    """``(l, V, V^-1)`` when ``A`` is diagonalisable to working accuracy, else None.

    LAPACK balances before it computes eigenvectors; entries of ``A`` of
    size 1e-30 next to entries of size 1 (round-off left where the exact
    value is zero) make that balancing ruin the eigenvectors. The
    decomposition is therefore also tried on ``A`` with the entries below
    ``64 eps max|A|`` set to zero, and accepted only if it passes the
    residual test on the original ``A``.
    """
    scale = float(np.abs(A).max()) if A.size else 0.0
    candidates = [A]
    tiny = np.abs(A) < 64.0 * np.finfo(float).eps * scale
    if np.any(tiny & (A != 0.0)):
        candidates.append(np.where(tiny, 0.0, A))
    for cand in candidates:
        lam, V = np.linalg.eig(cand)
        V = V / np.linalg.norm(V, axis=0)
        cond = np.linalg.cond(V)
        if not np.isfinite(cond) or cond > _MAX_COND:
            continue
        res = np.abs(A @ V - V * lam).max() / max(scale, np.finfo(float).tiny)
        if res <= _MAX_RESIDUAL:
            return lam.astype(complex), V.astype(complex), np.linalg.inv(V).astype(complex)
    return None


def _block_expm_memory(A: np.ndarray, tau: float, s: np.ndarray, derivative: bool):
    """``M(s)`` (and ``M'``) from Van Loan block exponentials, one per point of ``s``."""
    n = A.shape[0]
    F = s.size
    big = np.zeros((F, 3 * n, 3 * n), dtype=complex)
    eye = np.eye(n)
    big[:, :n, :n] = s[:, None, None] * eye - A
    big[:, :n, n:2 * n] = eye
    big[:, n:2 * n, 2 * n:] = eye
    E = sla.expm(big * tau)
    J0 = E[:, :n, n:2 * n]          # int_0^tau e^{Z u} du
    J1 = E[:, :n, 2 * n:]           # int_0^tau e^{Z u} (tau - u) du
    es = np.exp(-s * tau)[:, None, None]
    M = es * J0
    if not derivative:
        return M
    # d/ds [e^{-s tau} int e^{Z u} du] = -tau M + e^{-s tau} int u e^{Z u} du
    dM = -tau * M + es * (tau * J0 - J1)
    return M, dM
