"""Exosystems: the disturbance models of the suppression law (paper eqs 15-18).

An exosystem is a linear autonomous system ``w_exo' = G w_exo`` whose output
``d = H w_exo`` is the disturbance entering the plant through ``D``
(``x' = ... + D d``). Its names say which of the plant's disturbance
channels the rows of ``H`` drive, so a wave model built for the six
force/moment channels ``X_ext..N_ext`` plugs into a 12-state linearisation
(nine disturbance channels) by name.

Waves (:func:`wave_exosystem`) are the paper's sum of harmonics (eq. 15-17)
drawn from a Pierson-Moskowitz or JONSWAP spectrum; each harmonic is a 2x2
block ``[[0, omega], [-omega, 0]]`` and :func:`wave_force_map` maps its two
states onto the body-axis forces and moments by a documented strip-theory
model (Morison inertia term with deep-water linear waves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ._arrays import (FrozenArrays, as_matrix, as_vector, finite_number, positive_number, require_members,
                      whole_number)
from ._names import DISTURBANCE_NAMES_6DOF, checked_names, indices_of
from .errors import ArgumentValueError, NameSelectionError, ShapeError

#: the body-axis generalised force channels a wave exosystem drives
FORCE_CHANNELS: tuple[str, ...] = DISTURBANCE_NAMES_6DOF[:6]


@dataclass(frozen=True, eq=False)
class Exosystem(FrozenArrays):
    """Linear disturbance generator ``w' = G w``, disturbance ``d = H w``.

    Parameters
    ----------
    G : (k, k) array_like
        Exosystem matrix (1/s). The paper assumes ``Re eig(G) <= 0`` (eq. 18).
    H : (m, k) array_like, optional
        Output map onto the plant disturbance channels (channel units per
        exosystem-state unit). Identity (``m = k``) when omitted.
    disturbance_names : sequence of str, optional
        Names of the plant disturbance channels the ``m`` rows of ``H``
        drive. ``None``: the columns of the plant's ``D`` in order (then
        ``m`` must equal the number of columns).
    state_names : sequence of str, optional
        Names of the exosystem states (``w1..`` by default).
    w0 : (k,) array_like, optional
        A suggested initial state (e.g. the random phases of a wave
        realisation); ``None`` when there is none.
    info : mapping, optional
        Provenance (spectrum, frequencies, amplitudes, ...).

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> exo = auv.Exosystem(G=[[-0.5, 0.4], [-0.1, 0.0]])
    >>> exo.n_states, exo.asymptotically_stable
    (2, True)
    """

    G: np.ndarray
    H: np.ndarray | None = None
    disturbance_names: tuple[str, ...] | None = None
    state_names: tuple[str, ...] | None = None
    w0: np.ndarray | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        G = as_matrix(self.G, "G")
        k = G.shape[0]
        if G.shape != (k, k):
            raise ShapeError(f"G must be square, got shape {G.shape}")
        H = as_matrix(np.eye(k) if self.H is None else self.H, "H", (None, k))
        names = None if self.disturbance_names is None else checked_names(
            self.disturbance_names, "d", H.shape[0], "disturbance channel")
        states = checked_names(self.state_names, "w", k, "exosystem state")
        w0 = None if self.w0 is None else as_vector(self.w0, "w0", k)
        for key, value in (("G", G), ("H", H), ("disturbance_names", names), ("state_names", states),
                           ("w0", w0), ("info", dict(self.info))):
            object.__setattr__(self, key, value)

    @property
    def n_states(self) -> int:
        """Number of exosystem states k."""
        return self.G.shape[0]

    @property
    def n_channels(self) -> int:
        """Number of plant disturbance channels driven (rows of H)."""
        return self.H.shape[0]

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of G (1/s)."""
        return np.linalg.eigvals(self.G)

    @property
    def asymptotically_stable(self) -> bool:
        """All eigenvalues of G in the open left half-plane: use the cost of eq. (21)."""
        return bool(np.all(self.eigenvalues.real < 0.0))

    @property
    def marginally_stable(self) -> bool:
        """``Re eig(G) <= 0`` with semisimple imaginary-axis eigenvalues (eq. 18): cost (22)."""
        lam = self.eigenvalues
        tol = 1e-9 * max(1.0, float(np.abs(lam).max(initial=0.0)))
        if np.any(lam.real > tol):
            return False
        axis = lam[np.abs(lam.real) <= tol]
        for value in np.unique(np.round(axis, 9)):
            mult = int(np.sum(np.abs(axis - value) <= 1e-7 * max(1.0, abs(value))))
            rank = np.linalg.matrix_rank(self.G - value * np.eye(self.n_states), tol=1e-8 * max(1.0, abs(value)))
            if self.n_states - rank < mult:
                return False  # a Jordan block on the axis: the disturbance grows
        return True

    def channel_matrix(self, disturbance_names: Sequence[str], D) -> np.ndarray:
        """``D_sel @ H``: how the exosystem state enters a plant with disturbance matrix ``D``.

        Parameters
        ----------
        disturbance_names : sequence of str
            The plant's disturbance channel names (columns of ``D``).
        D : (n, m_plant) array_like
            The plant's disturbance matrix.

        Returns
        -------
        (n, k) ndarray

        Raises
        ------
        NameSelectionError
            If a channel named by the exosystem is not a plant channel.
        ShapeError
            If the exosystem has no names and ``H`` has the wrong row count.
        """
        D = np.asarray(D, dtype=float)
        if self.disturbance_names is None:
            if self.H.shape[0] != D.shape[1]:
                raise ShapeError(
                    f"the exosystem's H has {self.H.shape[0]} rows but the plant has {D.shape[1]} disturbance "
                    f"channels {tuple(disturbance_names)}; give Exosystem(disturbance_names=...) to pick them")
            return D @ self.H
        missing = [n for n in self.disturbance_names if n not in tuple(disturbance_names)]
        if missing:  # the names are right, the model lacks channels: no did-you-mean to another channel
            raise NameSelectionError(
                f"the exosystem drives the disturbance channels {', '.join(missing)}, which the model does not "
                f"have (its channels: {', '.join(disturbance_names) or 'none'}). Fix: keep them in the model "
                f"(select(disturbances=[...]) or --disturbances with {', '.join(self.disturbance_names)}), or "
                "use an exosystem that drives only the model's channels")
        idx = indices_of(self.disturbance_names, disturbance_names, "disturbance")
        return D[:, idx] @ self.H

    def state(self, t, w0=None) -> np.ndarray:
        """Exact exosystem trajectory ``expm(G t) w0`` at times ``t`` (s); shape (k, len(t))."""
        from scipy.linalg import expm

        w0 = self.w0 if w0 is None else as_vector(w0, "w0", self.n_states)
        if w0 is None:
            raise ArgumentValueError("no w0 given and the exosystem has no suggested initial state")
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.stack([expm(self.G * tk) @ w0 for tk in t], axis=1)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (JSON-ready)."""
        return {"G": self.G.tolist(), "H": self.H.tolist(),
                "disturbance_names": None if self.disturbance_names is None else list(self.disturbance_names),
                "state_names": list(self.state_names), "w0": None if self.w0 is None else self.w0.tolist(),
                "info": dict(self.info)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Exosystem":
        """Inverse of :meth:`to_dict`."""
        return cls(G=data["G"], H=data.get("H"), disturbance_names=data.get("disturbance_names"),
                   state_names=data.get("state_names"), w0=data.get("w0"), info=data.get("info", {}))

    def __repr__(self) -> str:
        return (f"Exosystem(k={self.n_states}, channels={self.n_channels}, "
                f"names={None if self.disturbance_names is None else list(self.disturbance_names)})")


# ---------------------------------------------------------------------------
# wave spectra
# ---------------------------------------------------------------------------

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class PiersonMoskowitz:
    """Modified Pierson-Moskowitz (ITTC/Bretschneider) spectrum from the significant wave height.

    ``S(w) = A w^-5 exp(-B w^-4)`` with ``A = 8.1e-3 g^2`` and
    ``B = 3.11 / hs^2`` (fully developed sea; Fossen 2011, eq. 8.49).

    Parameters
    ----------
    hs : float
        Significant wave height (m), > 0.
    g : float
        Gravity (m/s^2).

    Examples
    --------
    >>> round(PiersonMoskowitz(hs=2.0).peak_frequency, 4)
    0.8881
    """

    hs: float
    g: float = GRAVITY

    def __post_init__(self) -> None:
        positive_number(self.hs, "hs")
        positive_number(self.g, "g")

    @property
    def peak_frequency(self) -> float:
        """Peak frequency ``(4 B / 5)^(1/4)`` (rad/s)."""
        return (0.8 * 3.11 / self.hs**2) ** 0.25

    def __call__(self, omega) -> np.ndarray:
        """Spectral density (m^2 s/rad) at ``omega`` (rad/s)."""
        w = np.asarray(omega, dtype=float)
        out = np.zeros_like(w)
        pos = w > 0
        out[pos] = 8.1e-3 * self.g**2 * w[pos] ** -5 * np.exp(-3.11 / self.hs**2 * w[pos] ** -4)
        return out


@dataclass(frozen=True)
class Jonswap:
    """JONSWAP spectrum (DNV-RP-C205 form) from significant height and peak period.

    ``S(w) = A_g S_PM(w) gamma^exp(-(w - wp)^2 / (2 sigma^2 wp^2))`` with
    ``S_PM(w) = 5/16 hs^2 wp^4 w^-5 exp(-5/4 (w/wp)^-4)``,
    ``A_g = 1 - 0.287 ln(gamma)``, ``sigma = 0.07`` (w <= wp) / ``0.09``.

    Parameters
    ----------
    hs : float
        Significant wave height (m), > 0.
    tp : float
        Peak period (s), > 0.
    gamma : float
        Peak enhancement factor (1 gives Pierson-Moskowitz), in [1, 7].

    Examples
    --------
    >>> s = Jonswap(hs=2.0, tp=8.0)
    >>> round(s.peak_frequency, 4)
    0.7854
    """

    hs: float
    tp: float
    gamma: float = 3.3

    def __post_init__(self) -> None:
        positive_number(self.hs, "hs")
        positive_number(self.tp, "tp")
        if not 1.0 <= finite_number(self.gamma, "gamma") <= 7.0:
            raise ArgumentValueError(f"gamma must be in [1, 7], got {self.gamma!r}")

    @property
    def peak_frequency(self) -> float:
        """``2 pi / tp`` (rad/s)."""
        return 2.0 * math.pi / self.tp

    def __call__(self, omega) -> np.ndarray:
        """Spectral density (m^2 s/rad) at ``omega`` (rad/s)."""
        w = np.asarray(omega, dtype=float)
        wp = self.peak_frequency
        out = np.zeros_like(w)
        pos = w > 0
        wq = w[pos]
        pm = 5.0 / 16.0 * self.hs**2 * wp**4 * wq**-5 * np.exp(-1.25 * (wq / wp) ** -4)
        sigma = np.where(wq <= wp, 0.07, 0.09)
        peak = self.gamma ** np.exp(-((wq - wp) ** 2) / (2.0 * sigma**2 * wp**2))
        out[pos] = (1.0 - 0.287 * math.log(self.gamma)) * pm * peak
        return out


# ---------------------------------------------------------------------------
# wave force on a submerged slender body
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SlenderBody:
    """Geometry for :func:`wave_force_map` (defaults: NPS AUV II, neutrally buoyant at rho = 1000).

    Parameters
    ----------
    length : float
        Hull length L (m).
    volume : float
        Displaced volume (m^3); the cross-section area is ``volume / length``.
    added_mass_transverse : float
        Transverse added-mass coefficient ``Ca`` of a section (1 for a circular cylinder).
    added_mass_axial : float
        Axial added-mass coefficient (Lamb's k1; about 0.02 for L/D = 7).
    rho : float
        Water density (kg/m^3).
    """

    length: float = 5.3
    volume: float = 5454.54 / 1000.0
    added_mass_transverse: float = 1.0
    added_mass_axial: float = 0.02
    rho: float = 1000.0

    def __post_init__(self) -> None:
        for name in ("length", "volume", "rho"):
            positive_number(getattr(self, name), f"SlenderBody.{name}")
        for name in ("added_mass_transverse", "added_mass_axial"):
            if finite_number(getattr(self, name), f"SlenderBody.{name}") < 0.0:
                raise ArgumentValueError(f"SlenderBody.{name} must be >= 0, got {getattr(self, name)!r}")


def wave_force_map(omega: float, depth: float, relative_direction: float, body: SlenderBody = SlenderBody(),
                   g: float = GRAVITY, n_quad: int = 24) -> np.ndarray:
    """6x2 map from one harmonic's state ``(a cos th, a sin th)`` to ``[X, Y, Z, K, M, N]``.

    Model and assumptions (first-order wave excitation on a submerged slender body):

    * Linear deep-water waves: elevation ``zeta = a cos th``,
      ``th = k xi cos(beta) - omega t + eps`` along the hull, ``k = omega^2 / g``.
      Orbital accelerations at depth ``d`` (m, positive down) decay as ``e^{-k d}``:
      horizontal, in the wave direction, ``omega^2 a e^{-kd} sin th``; downward
      ``omega^2 a e^{-kd} cos th``.
    * The vehicle is level (phi = theta = 0), its centre at depth ``d``,
      ``beta = wave direction - heading`` (0: following seas, pi: head seas).
      The hull occupies ``xi in [-L/2, L/2]`` on its body x axis with a
      uniform section ``A_c = volume / L``; the wave length need not be long
      compared with L (the phase varies along the hull: that is what
      produces the pitch and yaw moments), but the hull diameter is small
      compared with the wave length (no variation across a section).
    * Per unit length, the Morison inertia term (Froude-Krylov plus
      diffraction through the added mass): ``f = rho A_c (1 + Ca) a_fluid``
      transversally and ``rho A_c (1 + Ca_axial) a_fluid`` axially. Drag,
      radiation damping (a submerged body's is small), second-order drift
      and the free-surface proximity effect on added mass are neglected;
      the body's own motion does not change the incident field.
    * Moments about the body origin: ``M = -int xi f_z``, ``N = int xi f_y``;
      ``K = 0`` (axisymmetric hull, force through the centreline).

    The integrals over the hull are evaluated by Gauss-Legendre quadrature.

    Parameters
    ----------
    omega : float
        Wave (absolute) frequency (rad/s).
    depth : float
        Depth of the hull centre below the mean free surface (m), >= 0.
    relative_direction : float
        ``beta`` (rad): direction the waves travel towards, minus the heading.
    body : SlenderBody
        Hull geometry and added-mass coefficients.
    g : float
        Gravity (m/s^2).
    n_quad : int
        Quadrature points along the hull.

    Returns
    -------
    (6, 2) ndarray
        Columns: the force/moment (N, N m) per unit of ``a cos th`` and of
        ``a sin th`` (m) at the hull centre.

    Examples
    --------
    >>> Hj = wave_force_map(0.8, depth=10.0, relative_direction=0.0)
    >>> Hj.shape, bool(abs(Hj[1]).max() < 1e-9)   # following seas: no sway force
    ((6, 2), True)
    """
    k = omega**2 / g
    xi, wq = np.polynomial.legendre.leggauss(int(n_quad))
    xi = 0.5 * body.length * xi
    wq = 0.5 * body.length * wq
    kappa = k * math.cos(relative_direction)
    c, s = np.cos(kappa * xi), np.sin(kappa * xi)
    amp = omega**2 * math.exp(-k * depth)
    area = body.volume / body.length
    mt = body.rho * area * (1.0 + body.added_mass_transverse)
    ma = body.rho * area * (1.0 + body.added_mass_axial)
    cb, sb = math.cos(relative_direction), math.sin(relative_direction)
    # with th(xi) = th0 + kappa xi and state (s1, s2) = (a cos th0, a sin th0):
    #   a cos th(xi) = s1 cos(kappa xi) - s2 sin(kappa xi)
    #   a sin th(xi) = s2 cos(kappa xi) + s1 sin(kappa xi)
    cos_row = np.array([np.sum(wq * c), -np.sum(wq * s)])       # int a cos th
    sin_row = np.array([np.sum(wq * s), np.sum(wq * c)])        # int a sin th
    xcos_row = np.array([np.sum(wq * xi * c), -np.sum(wq * xi * s)])
    xsin_row = np.array([np.sum(wq * xi * s), np.sum(wq * xi * c)])
    H = np.zeros((6, 2))
    H[0] = ma * amp * cb * sin_row
    H[1] = mt * amp * sb * sin_row
    H[2] = mt * amp * cos_row
    H[4] = -mt * amp * xcos_row
    H[5] = mt * amp * sb * xsin_row
    return H


def wave_components(spectrum, n_components: int, seed: int | None = None,
                    frequency_range: tuple[float, float] | None = None,
                    spacing: str = "equal-energy") -> dict[str, np.ndarray]:
    """Frequencies, amplitudes and phases of the harmonics of eq. (15).

    The band (``frequency_range``, default: from 0.1 % to 99.9 % of the
    cumulative energy ``m0 = int S dw``) is split into ``n_components``
    bins, of equal energy (default; a few components then still sit near
    the peak) or of equal width (``spacing="equal-width"``). Each
    component sits at a random point of its bin (equally spaced
    frequencies would make the sea periodic), with amplitude
    ``L_j = sqrt(2 int_bin S dw)``, the paper's ``sqrt(2 S(w_j) dw_j)`` with
    the bin integral in place of the midpoint rule, so the sum of
    ``L_j^2 / 2`` is the band's variance, and a phase ``eps_j`` uniform in
    ``[0, 2 pi)`` (the paper's assumptions).

    Parameters
    ----------
    spectrum : PiersonMoskowitz or Jonswap
        Wave spectrum (m^2 s/rad).
    n_components : int
        Number of harmonics ``l``.
    seed : int, optional
        Random seed (frequencies in their bins and phases).
    frequency_range : (float, float), optional
        Band (rad/s).
    spacing : {"equal-energy", "equal-width"}
        How the band is split.

    Returns
    -------
    dict with ``omega`` (rad/s), ``amplitude`` (m), ``phase`` (rad),
    ``bin_edges`` (rad/s).

    Examples
    --------
    >>> comp = wave_components(Jonswap(hs=2.0, tp=8.0), 5, seed=1)
    >>> comp["omega"].shape
    (5,)
    """
    n = _component_count(whole_number(n_components, "n_components", 1))
    require_members(spectrum, ("peak_frequency",), "the wave spectrum", "a PiersonMoskowitz or Jonswap spectrum",
                    "auv.Jonswap(hs=2.0, tp=8.0)")
    grid = np.linspace(0.02, 8.0 * spectrum.peak_frequency, 20001)
    dens = spectrum(grid)
    # the cumulative trapezoid rule, the operations of scipy's cumulative_trapezoid (same bits,
    # tested): importing scipy.integrate costs 0.1 s and brings scipy.optimize with it (0.4 s)
    cum = np.concatenate([[0.0], np.cumsum(np.diff(grid) * (dens[1:] + dens[:-1]) / 2.0)])
    if frequency_range is None:
        lo, hi = np.interp([1e-3 * cum[-1], (1 - 1e-3) * cum[-1]], cum, grid)
    else:
        lo, hi = (float(v) for v in frequency_range)
        if not (0.0 < lo < hi and math.isfinite(hi)):
            raise ArgumentValueError(f"frequency_range must be 0 < low < high, got {frequency_range!r}")
    if spacing == "equal-energy":
        e_lo, e_hi = np.interp([lo, hi], grid, cum)
        edges = np.interp(np.linspace(e_lo, e_hi, n + 1), cum, grid)
    elif spacing == "equal-width":
        edges = np.linspace(lo, hi, n + 1)
    else:
        raise ArgumentValueError(f"spacing must be 'equal-energy' or 'equal-width', got {spacing!r}")
    rng = np.random.default_rng(seed)
    omega = edges[:-1] + np.diff(edges) * rng.uniform(0.05, 0.95, size=n)
    energy = np.diff(np.interp(edges, grid, cum))
    amplitude = np.sqrt(2.0 * np.maximum(energy, 0.0))
    phase = rng.uniform(0.0, 2.0 * math.pi, size=n)
    return {"omega": omega, "amplitude": amplitude, "phase": phase, "bin_edges": edges}


#: most wave components of an exosystem: 2 n states, a dense G of 32 n^2 bytes (100000 components
#: asked for 320 GB), and a design and a simulation step that grow like n^3 and n^2
MAX_WAVE_COMPONENTS = 500


def _component_count(n: int) -> int:
    if n > MAX_WAVE_COMPONENTS:
        raise ArgumentValueError(
            f"n_components = {n} is above the limit of {MAX_WAVE_COMPONENTS} wave components (the exosystem "
            f"would have {2 * n} states and its G alone {32.0 * n * n / 1e9:.3g} GB; the design's Sylvester "
            "equation and every simulation step grow like n^3 and n^2). Fix: ask for fewer (a few dozen "
            "resolve a sea state; --components at the command line), or raise "
            "auv_symbolic.disturbance.MAX_WAVE_COMPONENTS.")
    return n


def harmonic_exosystem_matrix(omegas) -> np.ndarray:
    """Block-diagonal ``G`` with a block ``[[0, w], [-w, 0]]`` per frequency (rad/s).

    The state ``(a cos th, a sin th)`` with ``th = -w t + eps`` obeys it; this
    is eq. (17) of the paper written per harmonic (a real similarity of
    ``[[0, I], [-Omega, 0]]``).

    Examples
    --------
    >>> harmonic_exosystem_matrix([2.0])
    array([[ 0.,  2.],
           [-2.,  0.]])
    """
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    _component_count(omegas.size)
    G = np.zeros((2 * omegas.size, 2 * omegas.size))
    for j, w in enumerate(omegas):
        G[2 * j, 2 * j + 1] = w
        G[2 * j + 1, 2 * j] = -w
    return G


def wave_exosystem(spectrum, n_components: int = 8, seed: int | None = None, *, heading: float = 0.0,
                   wave_direction: float = math.pi, depth: float = 10.0, speed: float = 0.0,
                   body: SlenderBody = SlenderBody(), frequency_range: tuple[float, float] | None = None,
                   spacing: str = "equal-energy", channels: str = "forces") -> Exosystem:
    """Harmonic wave exosystem (paper eqs 15-17) with its force/moment map.

    Parameters
    ----------
    spectrum : PiersonMoskowitz or Jonswap
        Wave spectrum.
    n_components : int
        Number of harmonics (the exosystem has ``2 n_components`` states).
    seed : int, optional
        Seed of the random frequencies-in-bin and phases.
    heading : float
        Vehicle heading psi (rad, NED).
    wave_direction : float
        Direction the waves travel towards (rad, NED); default pi (from the
        north, head seas for heading 0).
    depth : float
        Depth of the vehicle below the mean surface (m), >= 0.
    speed : float
        Forward speed U (m/s). The harmonics are observed at the encounter
        frequency ``w_e = |w - k U cos(beta)|`` (``beta = wave_direction - heading``),
        which is the frequency of the exosystem blocks.
    body : SlenderBody
        Hull used by :func:`wave_force_map`.
    frequency_range : (float, float), optional
        Band of wave frequencies (rad/s), see :func:`wave_components`.
    spacing : {"equal-energy", "equal-width"}
        How the band is split into components (:func:`wave_components`).
    channels : {"forces", "elevation"}
        ``"forces"``: H maps onto ``X_ext..N_ext`` (N, N m);
        ``"elevation"``: one channel ``wave_elevation`` (m), for plots.

    Returns
    -------
    Exosystem
        ``G`` block diagonal with the encounter frequencies, ``H`` the
        force map, ``w0`` the realisation's initial state
        ``(a_j cos eps_j, a_j sin eps_j)``, ``info`` the components.

    Raises
    ------
    ShapeError
        For a non-positive height/period, negative depth or bad counts.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=2, seed=0)
    >>> waves.n_states, waves.disturbance_names[:3]
    (4, ('X_ext', 'Y_ext', 'Z_ext'))
    """
    heading, wave_direction, speed = (finite_number(value, name) for value, name in (
        (heading, "heading (rad)"), (wave_direction, "wave_direction (rad)"), (speed, "speed (m/s)")))
    if finite_number(depth, "depth (m)") < 0.0:
        raise ArgumentValueError(f"depth must be finite and >= 0 m, got {depth!r}")
    comp = wave_components(spectrum, n_components, seed, frequency_range, spacing)
    g = getattr(spectrum, "g", GRAVITY)
    beta = float(wave_direction) - float(heading)
    k = comp["omega"] ** 2 / g
    omega_e = np.abs(comp["omega"] - k * speed * math.cos(beta))
    # a negative encounter frequency reverses the sense of rotation: the
    # state (a cos th, a sin th) then obeys the block of |w_e| with th -> -th
    flip = (comp["omega"] - k * speed * math.cos(beta)) < 0
    if np.any(omega_e < 1e-6):
        raise ArgumentValueError("a wave component has zero encounter frequency (the vehicle rides it); "
                         "change speed, heading or n_components")
    G = harmonic_exosystem_matrix(omega_e)
    a, eps = comp["amplitude"], comp["phase"]
    w0 = np.empty(2 * a.size)
    w0[0::2] = a * np.cos(eps)
    w0[1::2] = a * np.sin(eps)
    w0[1::2][flip] *= -1.0  # (a cos th, a sin th) -> (a cos th, -a sin th) for a reversed block
    states = []
    for j in range(a.size):
        states += [f"wave{j + 1}_c", f"wave{j + 1}_s"]
    if channels == "forces":
        H = np.zeros((6, 2 * a.size))
        for j in range(a.size):
            Hj = wave_force_map(float(comp["omega"][j]), float(depth), beta, body, g)
            if flip[j]:
                Hj = Hj @ np.diag([1.0, -1.0])
            H[:, 2 * j:2 * j + 2] = np.where(np.abs(Hj) > 1e-12 * np.abs(Hj).max(), Hj, 0.0)
        names = FORCE_CHANNELS
    elif channels == "elevation":
        H = np.zeros((1, 2 * a.size))
        H[0, 0::2] = 1.0
        names = ("wave_elevation",)
    else:
        raise ArgumentValueError(f"channels must be 'forces' or 'elevation', got {channels!r}")
    info = {"spectrum": type(spectrum).__name__, "spectrum_parameters": dict(vars(spectrum)),
            "omega": comp["omega"].tolist(), "omega_encounter": omega_e.tolist(),
            "amplitude": a.tolist(), "phase": eps.tolist(), "bin_edges": comp["bin_edges"].tolist(),
            "heading": float(heading), "wave_direction": float(wave_direction), "depth": float(depth),
            "speed": float(speed), "seed": seed, "body": dict(vars(body))}
    return Exosystem(G=G, H=H, disturbance_names=names, state_names=states, w0=w0, info=info)
