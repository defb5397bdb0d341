"""The interval of plant delays a fixed law tolerates.

The law is designed for ``tau_d = law.tau``: its ``K`` and its memory window
use ``tau_d``. The plant's delay ``tau_p`` is uncertain. The closed loop then
has two delays (:mod:`.loop`)::

    chi(s; tau_p) = det(P(s) - A1 e^{-s tau_p}),
    P(s) = s I - A0 + B_l K T(s) E,    T(s) = I + (s I - A)^{-1} (expm(-A tau_d) - e^{-s tau_d} I) A1_l,

where ``P`` does not depend on ``tau_p``. A root crosses the imaginary axis
at ``s = j omega`` for the delays where ``chi(j omega; tau_p) = 0``. With
``A1 = U W`` (rank r, from its SVD) and ``P(j omega)`` invertible,
``det(P - z U W) = det(P) det(I - z W P^-1 U)``, so the crossings are

    e^{j omega tau_p} = mu,   mu an eigenvalue of W P(j omega)^-1 U with |mu| = 1,
    tau_p = (arg mu + 2 pi m) / omega,   m = 0, 1, 2, ...

(the frequency-sweeping test of Chen, Gu and Nett 1995, with the law's
distributed delay inside ``P``). ``|mu| = 1`` needs
``sigma_min(P(j omega)) <= ||A1||``, and
``sigma_min(P(j omega)) >= omega - ||A0|| - ||B_l K|| ||T||``, so every
crossing frequency is at most ``omega_bound = ||A0|| + ||A1|| + ||B_l K|| ||T||``.
The crossing frequencies are the zeros of the continuous function
``prod_k tanh(log |mu_k(omega)|)`` on ``(0, omega_bound]``: a dense grid
(log-spaced, plus a spacing of ``pi / (8 tau_d)`` for the memory term's
oscillation, plus points around every lightly damped root of ``det P``),
refined by Brent's method (:func:`.search.grid_zeros`).

Between consecutive crossing delays the number of roots in the right
half-plane does not change (the system is retarded: no root comes from
infinity), so the stable interval around ``tau_d`` ends at the nearest
crossing delays; each end is confirmed by the characteristic roots
(:func:`.roots.closed_loop_roots`) just inside and just outside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._arrays import FrozenArrays, readonly
from ..errors import DesignError
from .loop import check_model
from .roots import closed_loop_roots, reduced_wiring
from .roots import residuals as backward_error
from .search import grid_zeros

#: relative offset from an end of the interval at which the roots confirm it
CONFIRM_OFFSET = 1e-3


@dataclass(frozen=True, eq=False)
class DelayInterval(FrozenArrays):
    """Plant delays for which the fixed law keeps the loop stable: ``tau_min < tau_p < tau_max``.

    Attributes
    ----------
    tau_design : float
        The law's delay (s).
    tau_min, tau_max : float
        Ends of the stable interval around ``tau_design`` (s); ``tau_min = 0``
        when the loop is stable down to no delay, ``tau_max = inf`` when it is
        stable for every larger delay.
    omega_min, omega_max : float
        Frequency (rad/s) at which the roots cross the imaginary axis at each
        end (nan for an end without a crossing).
    crossing_frequencies : (c,) ndarray
        Every frequency (rad/s) at which some plant delay puts a root on the
        imaginary axis, with ``crossing_phases`` ``arg mu`` (rad): the
        crossing delays are ``(arg mu + 2 pi m) / omega``.
    crossing_residuals : (c,) ndarray
        Backward error of ``Delta_cl(j omega)`` at each crossing with its
        smallest delay (:func:`.roots.residuals`): about 1e-16 for a true crossing.
    abscissa : dict
        The spectral abscissa (1/s) at the design delay and just inside and
        just outside each finite end (relative offset 1e-3): negative
        inside, positive outside.
    omega_bound : float
        No crossing above this frequency (rad/s).
    structural_zero_states : tuple of str
        States nothing reads; their roots at 0 move with no delay (see
        :func:`.roots.closed_loop_roots`).

    Examples
    --------
    >>> from auv_symbolic.analysis import delay_interval
    >>> from auv_symbolic.examples import liu2022
    >>> iv = delay_interval(liu2022.model(), liu2022.design())
    >>> iv.tau_min, round(iv.tau_max, 4)                    # doctest: +SKIP
    """

    tau_design: float
    tau_min: float
    tau_max: float
    omega_min: float
    omega_max: float
    crossing_frequencies: np.ndarray
    crossing_phases: np.ndarray
    crossing_residuals: np.ndarray
    abscissa: dict = field(default_factory=dict)
    omega_bound: float = float("nan")
    structural_zero_states: tuple[str, ...] = ()
    method: str = "frequency sweep of eig(W P(j omega)^-1 U) + Chebyshev-generator roots"

    def contains(self, tau: float) -> bool:
        """True when the plant delay ``tau`` (s) is inside the stable interval."""
        # tau_min = 0 means the loop was checked stable with no delay at all
        return (self.tau_min < tau or self.tau_min == tau == 0.0) and tau < self.tau_max

    def crossing_delays(self, tau_limit: float) -> np.ndarray:
        """Every crossing delay up to ``tau_limit`` (s), sorted."""
        out = []
        for w, ph in zip(self.crossing_frequencies, self.crossing_phases):
            base = (float(ph) % (2 * math.pi)) / float(w)
            out.extend(np.arange(base, tau_limit, 2 * math.pi / float(w)).tolist())
        return np.array(sorted(out))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (JSON-ready; infinities as strings)."""
        def num(v):
            return v if math.isfinite(v) else str(v)
        return {"tau_design": self.tau_design, "tau_min": num(self.tau_min), "tau_max": num(self.tau_max),
                "omega_min": num(self.omega_min), "omega_max": num(self.omega_max),
                "crossing_frequencies": self.crossing_frequencies.tolist(),
                "crossing_phases": self.crossing_phases.tolist(),
                "crossing_residuals": self.crossing_residuals.tolist(),
                "abscissa": {k: num(v) for k, v in self.abscissa.items()}, "omega_bound": self.omega_bound,
                "structural_zero_states": list(self.structural_zero_states), "method": self.method,
                "units": "tau in s, omega in rad/s, abscissa in 1/s"}

    def __repr__(self) -> str:
        return (f"DelayInterval(tau_min={self.tau_min:.6g} s, tau_design={self.tau_design:g} s, "
                f"tau_max={self.tau_max:.6g} s)")


def _sweep_matrices(wiring):
    """``(U, W)`` with ``A1 = U W`` (rank r) and ``P(s)`` as a function of ``s``."""
    model = wiring.model
    Us, sv, Vh = np.linalg.svd(model.A1)
    r = int(np.count_nonzero(sv > model.n_states * np.finfo(float).eps * sv[0])) if sv[0] > 0 else 0
    U, W = Us[:, :r] * sv[:r], Vh[:r]

    def P(s):
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        return s[:, None, None] * np.eye(model.n_states) - model.A0 + wiring.B_l @ wiring.feedback(s)
    return U, W, P


def _mu(P, U, W, omega: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``W P(j omega)^-1 U`` at every frequency: (F, r)."""
    Pm = P(1j * omega)
    rhs = np.broadcast_to(U.astype(complex), (omega.size,) + U.shape)
    try:
        return np.linalg.eigvals(W @ np.linalg.solve(Pm, rhs))
    except np.linalg.LinAlgError:  # P exactly singular at a grid point: |mu| is infinite there
        out = np.full((omega.size, U.shape[1]), complex(np.inf))
        for k, p in enumerate(Pm):
            try:
                out[k] = np.linalg.eigvals(W @ np.linalg.solve(p, U))
            except np.linalg.LinAlgError:
                pass
        return out


def _crossing_function(P, U, W):
    def f(omega):
        mu = _mu(P, U, W, np.asarray(omega, dtype=float))
        with np.errstate(divide="ignore", over="ignore"):
            return np.prod(np.tanh(np.log(np.abs(mu))), axis=1)
    return f


def _grid(wiring, omega_bound: float, P_roots: np.ndarray) -> np.ndarray:
    tau_d = max(wiring.tau_law, 1e-12)
    lo = omega_bound * 1e-6
    parts = [np.geomspace(lo, omega_bound, 600)]
    if wiring.tau_law > 0:
        parts.append(np.arange(0.0, omega_bound, math.pi / (8.0 * tau_d))[1:])
    for p in P_roots:
        if 0.0 < p.imag <= omega_bound * 1.01:
            width = max(abs(p.real), 1e-9 * max(1.0, abs(p.imag)))
            parts.append(p.imag + width * np.linspace(-8.0, 8.0, 65))
    g = np.unique(np.concatenate(parts))
    return g[(g > 0.0) & (g <= omega_bound)]


def delay_interval(model, law) -> DelayInterval:
    """The interval of plant delays around the law's design delay for which the loop stays stable.

    The law is fixed (designed for ``tau_d = law.tau``: its gain and its
    memory window use ``tau_d``); the model's ``A1`` acts with a plant delay
    ``tau_p`` that varies (the model's own ``tau`` is not used). The closed
    loop's characteristic function has two delays (module docstring); its
    imaginary-axis crossings are found exactly (a frequency sweep of a
    matrix whose eigenvalues give ``e^{j omega tau_p}``, refined by Brent's
    method) and each end is confirmed by the characteristic roots on both
    sides.

    Parameters
    ----------
    model : LinearDelayModel
        The plant (a law designed on a subsystem acts on it by name).
    law : SuppressionLaw

    Returns
    -------
    DelayInterval

    Raises
    ------
    DesignError
        If the loop is unstable at the design delay (there is no interval
        around it), naming the rightmost root.
    ArgumentTypeError, NameSelectionError
        A model that is not a LinearDelayModel, a law that does not fit it.

    Examples
    --------
    >>> from auv_symbolic.analysis import delay_interval
    >>> from auv_symbolic.examples import liu2022
    >>> iv = delay_interval(liu2022.model(), liu2022.design())
    >>> iv.tau_min == 0.0 and iv.tau_max > 0.1
    True
    """
    model = check_model(model, "delay_interval")
    wiring, structural = reduced_wiring(model, law, "delay_interval")
    red = wiring.model
    tau_d = wiring.tau_law
    nominal = closed_loop_roots(red, law, plant_tau=tau_d, count=2)
    if not nominal.stable and not (nominal.roots.size and nominal.roots[0].real >= 0.0):
        raise DesignError(
            f"cannot decide whether the closed loop is stable at the design delay tau = {tau_d:g} s: the "
            f"characteristic roots are certified only right of Re s = {nominal.certified_real_part:.3g} 1/s "
            f"(Chebyshev degree {nominal.n_nodes}, the size limit). Fix: a smaller model (select the states "
            "the law acts on and those coupled to them)")
    if not nominal.stable:
        top = nominal.roots[0]
        raise DesignError(
            f"the closed loop is unstable at the design delay tau = {tau_d:g} s (rightmost root "
            f"{top.real:.6g}{top.imag:+.6g}j 1/s), so no "
            "interval of plant delays around it is stable. Fix: redesign the law (weights Q, R) or check that "
            "the model is the one it was designed for; states the law does not control must be stable on "
            "their own (select the subsystem the law acts on)")
    abscissa = {"design": nominal.spectral_abscissa}
    if not np.any(red.A1):
        at0 = closed_loop_roots(red, law, plant_tau=0.0, count=2).spectral_abscissa
        abscissa["at_zero"] = at0
        return DelayInterval(tau_d, 0.0, float("inf"), float("nan"), float("nan"), readonly(np.zeros(0)),
                             readonly(np.zeros(0)), readonly(np.zeros(0)), abscissa, 0.0, structural,
                             "no delayed term (A1 = 0): the plant delay changes nothing")
    U, W, P = _sweep_matrices(wiring)
    omega_bound = 1.01 * (float(np.linalg.norm(red.A0, 2)) + float(np.linalg.norm(red.A1, 2))
                          + float(np.linalg.norm(wiring.B_l @ wiring.K, 2)) * wiring.memory.bound(0.0))
    # the lightly damped roots of det P (the loop without the delayed plant term) are where |mu| peaks
    no_delay = red.with_matrices(A1=np.zeros_like(red.A0))
    P_roots = closed_loop_roots(no_delay, law, count=2 * red.n_states + 2, right_of=-1.0).roots
    grid = _grid(wiring, omega_bound, P_roots)
    f = _crossing_function(P, U, W)
    freqs = np.array(grid_zeros(f, grid), dtype=float)
    phases = np.zeros(freqs.size)
    residuals = np.zeros(freqs.size)
    for k, w in enumerate(freqs):
        mu = _mu(P, U, W, np.array([w]))[0]
        j = int(np.argmin(np.abs(np.log(np.abs(mu)))))
        phases[k] = float(np.angle(mu[j]))
        tau0 = (phases[k] % (2 * math.pi)) / w
        residuals[k] = backward_error(wiring, tau0, 1j * w)[0]
    ends = _ends(freqs, phases, tau_d)
    tau_min, omega_min, tau_max, omega_max = 0.0, float("nan"), float("inf"), float("nan")
    # the nearest crossing delay that changes stability on each side (a touching root does not)
    for side in ("above", "below"):
        for tau_c, w_c in ends[side]:
            lo, hi = _abscissae(red, law, tau_c)
            inside, outside = (lo, hi) if side == "above" else (hi, lo)
            if inside >= 0.0:
                raise DesignError(
                    f"internal inconsistency: the loop is unstable just {'below' if side == 'above' else 'above'} "
                    f"the crossing delay {tau_c:.6g} s (abscissa {inside:.3g} 1/s) although the sweep found no "
                    "crossing nearer the design delay; please report this model")
            if outside > 0.0:
                key = "max" if side == "above" else "min"
                abscissa.update({f"inside_{key}": inside, f"outside_{key}": outside})
                if side == "above":
                    tau_max, omega_max = tau_c, w_c
                else:
                    tau_min, omega_min = tau_c, w_c
                break
    if tau_min == 0.0:
        abscissa["at_zero"] = closed_loop_roots(red, law, plant_tau=0.0, count=2).spectral_abscissa
        if abscissa["at_zero"] >= 0.0:
            raise DesignError("internal inconsistency: the loop is unstable at tau_p = 0 although the sweep found "
                              "no crossing below the design delay; please report this model")
    return DelayInterval(tau_d, float(tau_min), float(tau_max), float(omega_min), float(omega_max),
                         readonly(freqs), readonly(phases), readonly(residuals), abscissa, omega_bound, structural)


def _ends(freqs, phases, tau_d: float, per_side: int = 6) -> dict[str, list[tuple[float, float]]]:
    """Crossing delays above and below ``tau_d``, nearest first: ``(tau, omega)`` pairs."""
    above, below = [], []
    for w, ph in zip(freqs, phases):
        period = 2 * math.pi / w
        base = (ph % (2 * math.pi)) / w
        m = math.ceil((tau_d - base) / period)
        for k in range(per_side):
            above.append((base + (m + k) * period, float(w)))
            t = base + (m - 1 - k) * period
            if t >= 0.0:
                below.append((t, float(w)))
    above = sorted(t for t in above if t[0] > tau_d)
    below = sorted((t for t in below if t[0] < tau_d), reverse=True)
    return {"above": above, "below": below}


def _abscissae(model, law, tau_c: float) -> tuple[float, float]:
    """Spectral abscissa just below and just above ``tau_c``."""
    lo = closed_loop_roots(model, law, plant_tau=tau_c * (1.0 - CONFIRM_OFFSET), count=2).spectral_abscissa
    hi = closed_loop_roots(model, law, plant_tau=tau_c * (1.0 + CONFIRM_OFFSET), count=2).spectral_abscissa
    return lo, hi
