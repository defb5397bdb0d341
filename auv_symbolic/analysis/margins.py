"""Stability margins of the exact delayed loop, broken at each actuator input.

The loop transfer at the plant inputs of the law's actuators is (:mod:`.loop`)::

    L(s) = K T(s) E Delta_p(s)^{-1} B_l          (p x p; u_cmd = -L(s) u_in),

the return ratio of the negative-feedback loop, with the plant's delay and the
law's memory term exact. Loop-at-a-time (the other loops closed), the loop
seen at input j is ``l_j = L_jj - L_jo (I + L_oo)^{-1} L_oj``, so that
``[(I + L)^{-1}]_jj = 1 / (1 + l_j)``.

* Gain margins: ``1 + k l_j(j omega) = 0`` where ``l_j`` is real and
  negative, ``k = -1 / l_j``; the upper margin is the smallest such ``k > 1``,
  the lower the largest ``k < 1`` (0 when the gain can be reduced to nothing).
* Phase margin: ``180 deg + arg l_j`` at each gain crossover ``|l_j| = 1``
  (wrapped to (-180, 180]); the margin is the smallest in magnitude, and
  the delay margin ``min (PM mod 360 deg) / omega_c`` the extra input delay
  that puts a root on the axis.
* Disk margin (balanced, skew sigma = 0; Seiler, Packard and Gahinet 2020):
  ``alpha = 1 / max_omega |S_j - 1/2|`` per loop, ``S_j = 1 / (1 + l_j)``;
  multi-loop, ``alpha = 1 / max_omega mu(S - I/2)`` with ``S = (I + L)^{-1}``
  and ``mu`` over independent complex perturbations of every input
  (``mu`` is computed as its D-scaled upper bound ``inf_D sigma_max(D M D^-1)``,
  which equals ``mu`` for up to three inputs and is conservative beyond).
  The disk gives the simultaneous gain and phase variations
  ``[(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]`` and ``+-2 atan(alpha/2)``.

Where the crossings can be: for ``omega > ||A0|| + ||A1||``,
``||L(j omega)|| <= c / (omega - ||A0|| - ||A1||)`` with
``c = ||K|| ||T|| ||B_l||`` (:meth:`.memory.MemoryTransfer.bound`), and
``||L|| <= eps`` gives ``|l_j| <= eps / (1 - eps)``. So no gain crossover lies
above ``||A0|| + ||A1|| + 2 c``, and no phase crossover with a gain margin
below ``gain_limit`` above ``||A0|| + ||A1|| + (1 + gain_limit) c``: the
grid covers that band (log-spaced, plus a spacing of ``pi / (8 tau)`` for
the delays' oscillation, plus points around every lightly damped
closed- and open-loop root), and every zero is refined by Brent's method
(:func:`.search.grid_zeros`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from .._arrays import FrozenArrays, positive_number, readonly
from .loop import check_model, plant_delta, solve, wire_law
from .roots import closed_loop_roots, open_loop_roots
from .search import grid_zeros


@dataclass(frozen=True, eq=False)
class LoopMargins(FrozenArrays):
    """Margins of each actuator loop (loop-at-a-time) and the multi-loop disk margin.

    Per-loop arrays have one entry per law input (:attr:`input_names`).

    Attributes
    ----------
    input_names : tuple of str
    gain_margin_lower, gain_margin_upper : (p,) ndarray
        Factors on the loop gain that bring a root to the imaginary axis
        (lower in [0, 1), upper > 1; inf: none below ``gain_limit``).
    gain_margin_lower_frequency, gain_margin_upper_frequency : (p,) ndarray
        Where (rad/s); nan when there is none.
    phase_margin : (p,) ndarray
        Degrees; nan without a gain crossover.
    crossover_frequency : (p,) ndarray
        The gain crossover of :attr:`phase_margin` (rad/s).
    delay_margin : (p,) ndarray
        Extra delay at that input the loop tolerates (s).
    disk_margin : (p,) ndarray
        Balanced disk margin alpha per loop, with :attr:`disk_margin_frequency` (rad/s).
    disk_margin_multiloop : float
        For simultaneous perturbations of every input (equals the loop's for p = 1),
        at :attr:`disk_margin_multiloop_frequency`.
    gain_crossovers, phase_crossovers : tuple of ndarray
        All gain crossover and negative-real-axis crossing frequencies per loop (rad/s).
    closed_loop_abscissa : float
        Rightmost closed-loop root's real part (1/s): the margins mean what
        they say only for a stable loop (< 0).
    omega_bound : float
        Top of the searched band (rad/s).
    gain_limit : float

    Examples
    --------
    >>> from auv_symbolic.analysis import loop_margins
    >>> from auv_symbolic.examples import liu2022
    >>> m = loop_margins(liu2022.model(), liu2022.design())
    >>> bool(m.gain_margin_upper[0] > 1.0 and m.phase_margin[0] > 0.0)
    True
    """

    input_names: tuple[str, ...]
    gain_margin_lower: np.ndarray
    gain_margin_upper: np.ndarray
    gain_margin_lower_frequency: np.ndarray
    gain_margin_upper_frequency: np.ndarray
    phase_margin: np.ndarray
    crossover_frequency: np.ndarray
    delay_margin: np.ndarray
    disk_margin: np.ndarray
    disk_margin_frequency: np.ndarray
    disk_margin_multiloop: float
    disk_margin_multiloop_frequency: float
    gain_crossovers: tuple = ()
    phase_crossovers: tuple = ()
    closed_loop_abscissa: float = float("nan")
    omega_bound: float = float("nan")
    gain_limit: float = 1e3
    info: dict = field(default_factory=dict)

    def __setstate__(self, state: dict) -> None:
        # the crossover arrays sit in tuples, which FrozenArrays does not look into
        for key in ("gain_crossovers", "phase_crossovers"):
            state[key] = tuple(readonly(a) for a in state.get(key, ()))
        super().__setstate__(state)

    @staticmethod
    def disk_gain_range(alpha) -> tuple[np.ndarray, np.ndarray]:
        """Gain factors ``((2 - a)/(2 + a), (2 + a)/(2 - a))`` a disk margin ``a`` guarantees."""
        a = np.asarray(alpha, dtype=float)
        with np.errstate(divide="ignore"):
            return (2.0 - a) / (2.0 + a), np.where(a < 2.0, (2.0 + a) / (2.0 - a), np.inf)

    @staticmethod
    def disk_phase(alpha) -> np.ndarray:
        """Phase variation (deg) a disk margin ``alpha`` guarantees, ``2 atan(alpha / 2)``."""
        return np.degrees(2.0 * np.arctan(0.5 * np.asarray(alpha, dtype=float)))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (JSON-ready; infinities and nan as strings)."""
        def arr(a):
            return [float(v) if math.isfinite(v) else str(float(v)) for v in np.atleast_1d(a)]
        lo, hi = self.disk_gain_range(self.disk_margin)
        return {"input_names": list(self.input_names), "gain_margin_lower": arr(self.gain_margin_lower),
                "gain_margin_upper": arr(self.gain_margin_upper),
                "gain_margin_lower_frequency": arr(self.gain_margin_lower_frequency),
                "gain_margin_upper_frequency": arr(self.gain_margin_upper_frequency),
                "phase_margin_deg": arr(self.phase_margin), "crossover_frequency": arr(self.crossover_frequency),
                "delay_margin": arr(self.delay_margin), "disk_margin": arr(self.disk_margin),
                "disk_margin_frequency": arr(self.disk_margin_frequency),
                "disk_gain_range": [arr(lo), arr(hi)], "disk_phase_deg": arr(self.disk_phase(self.disk_margin)),
                "disk_margin_multiloop": arr(self.disk_margin_multiloop)[0],
                "disk_margin_multiloop_frequency": arr(self.disk_margin_multiloop_frequency)[0],
                "gain_crossovers": [arr(c) for c in self.gain_crossovers],
                "phase_crossovers": [arr(c) for c in self.phase_crossovers],
                "closed_loop_abscissa": self.closed_loop_abscissa, "omega_bound": self.omega_bound,
                "gain_limit": self.gain_limit, "info": dict(self.info),
                "units": "gains as factors, phases in deg, frequencies in rad/s, delay margin in s"}

    def __repr__(self) -> str:
        rows = ", ".join(f"{n}: GM [{lo:.3g}, {hi:.3g}], PM {pm:.3g} deg, DM {dm:.3g}"
                         for n, lo, hi, pm, dm in zip(self.input_names, self.gain_margin_lower,
                                                       self.gain_margin_upper, self.phase_margin, self.disk_margin))
        return f"LoopMargins({rows}; multiloop disk margin {self.disk_margin_multiloop:.3g})"


def loop_transfer(wiring, s) -> np.ndarray:
    """``L(s) = K T(s) E Delta_p(s)^-1 B_l`` at every point of ``s``: (F, p, p)."""
    model = wiring.model
    X = solve(plant_delta(model, s), wiring.B_l.astype(complex))
    return wiring.feedback(s) @ X


def loop_at_a_time(L: np.ndarray) -> np.ndarray:
    """``l_j = L_jj - L_jo (I + L_oo)^-1 L_oj`` for every j: (F, p)."""
    F, p, _ = L.shape
    if p == 1:
        return L[:, :, 0].copy()
    out = np.empty((F, p), dtype=complex)
    for j in range(p):
        o = [k for k in range(p) if k != j]
        Loo = np.eye(p - 1) + L[:, o][:, :, o]
        out[:, j] = L[:, j, j] - (L[:, j, o][:, None, :] @ solve(Loo, L[:, o, j][:, :, None]))[:, 0, 0]
    return out


def _mu_upper(M: np.ndarray, optimise: bool = True) -> np.ndarray:
    """``inf_D sigma_max(D M D^-1)`` over positive diagonal D, for every matrix of the stack (F, p, p).

    ``optimise=False`` stops at the Osborne balancing (equal row and column
    norms of ``|D M D^-1|``): a cheaper upper bound, used to rank grid points.
    """
    F, p, _ = M.shape
    if p == 1:
        return np.abs(M[:, 0, 0])
    d = np.ones((F, p))
    for _ in range(10):
        Md = (d[:, :, None] * np.abs(M)) / d[:, None, :]
        r = np.linalg.norm(Md, axis=2) + 1e-300
        c = np.linalg.norm(Md, axis=1) + 1e-300
        d = d * np.sqrt(c / r)
    start = np.linalg.norm((d[:, :, None] * M) / d[:, None, :], ord=2, axis=(1, 2))
    if not optimise:
        return start
    out = np.empty(F)
    for k in range(F):
        Mk = M[k]

        def obj(x, Mk=Mk):
            dk = np.exp(np.concatenate([[0.0], x]))
            return float(np.linalg.norm((dk[:, None] * Mk) / dk[None, :], 2))
        x0 = np.log(d[k, 1:] / d[k, 0])
        res = minimize(obj, x0, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-15, "maxiter": 4000})
        out[k] = min(float(res.fun), float(start[k]))
    return out


def loop_grid(wiring, omega_hi: float, roots) -> np.ndarray:
    """The frequencies (rad/s) the loop is sampled at: log-spaced, a spacing of pi / (8 tau) for the delays,
    and 65 points within 8 damping widths of every root with 0 < Im s <= omega_hi (its resonance)."""
    model = wiring.model
    taus = [t for t in (model.tau if np.any(model.A1) else 0.0, wiring.tau_law) if t > 0]
    nonzero = np.abs(np.asarray(roots))
    nonzero = nonzero[nonzero > 1e-6]
    scale = min([1.0 / t for t in taus] + nonzero.tolist() + [1.0])
    lo = max(1e-4 * scale, 1e-8)
    parts = [np.geomspace(lo, omega_hi, int(100 * math.log10(omega_hi / lo)) + 2)]
    if taus:
        parts.append(np.arange(0.0, omega_hi, math.pi / (8.0 * max(taus)))[1:])
    for p in np.asarray(roots):
        if 0.0 < p.imag <= omega_hi:
            width = max(abs(p.real), 1e-9 * max(1.0, p.imag))
            parts.append(p.imag + width * np.linspace(-8.0, 8.0, 65))
    g = np.unique(np.concatenate(parts))
    return g[(g > 0.0) & (g <= omega_hi)]


def loop_margins(model, law, *, gain_limit: float = 1e3) -> LoopMargins:
    """Gain, phase, delay and disk margins of the exact delayed loop at each actuator input.

    Each loop is broken at the plant input of one of the law's actuators
    with the others closed (loop-at-a-time); the disk margin is also given
    for all inputs perturbed at once. Everything is evaluated on the exact
    delayed loop (the plant's ``e^{-s tau}`` and the law's memory term in
    transfer form), see the module docstring for the definitions and the
    band searched.

    Parameters
    ----------
    model : LinearDelayModel
        The plant (its own ``tau``); a law designed on a subsystem acts on it by name.
    law : SuppressionLaw
    gain_limit : float
        Gain margins above this factor are not searched for (reported inf).

    Returns
    -------
    LoopMargins

    Raises
    ------
    ArgumentTypeError, NameSelectionError
        A model that is not a LinearDelayModel, or a law that does not fit it.

    Examples
    --------
    >>> from auv_symbolic.analysis import loop_margins
    >>> from auv_symbolic.examples import liu2022
    >>> m = loop_margins(liu2022.model(), liu2022.design())
    >>> m.input_names
    ('u',)
    """
    model = check_model(model, "loop_margins")
    gain_limit = positive_number(gain_limit, "gain_limit")
    wiring = wire_law(model, law, "loop_margins")
    p = wiring.K.shape[0]
    a = float(np.linalg.norm(model.A0, 2)) + float(np.linalg.norm(model.A1, 2))
    c = float(np.linalg.norm(wiring.K, 2)) * wiring.memory.bound(0.0) * float(np.linalg.norm(wiring.B_l, 2))
    omega_hi = 1.01 * (a + (1.0 + max(gain_limit, 1.0)) * c) + 1e-6
    cl = closed_loop_roots(model, law, count=3 * model.n_states, right_of=-1.0)
    ol = open_loop_roots(model)
    grid = loop_grid(wiring, omega_hi, np.concatenate([cl.roots, ol]))

    def loops(w):
        return loop_at_a_time(loop_transfer(wiring, 1j * np.asarray(w, dtype=float)))

    ell = loops(grid)
    finite = np.all(np.isfinite(ell), axis=1)   # a grid point exactly on a root of the plant is dropped
    grid, ell = grid[finite], ell[finite]
    zero = _at_zero(wiring)
    gm_lo, gm_hi = np.zeros(p), np.full(p, np.inf)
    gm_lo_w, gm_hi_w = np.full(p, np.nan), np.full(p, np.nan)
    pm, wc, dm = np.full(p, np.nan), np.full(p, np.nan), np.full(p, np.inf)
    disk, disk_w = np.full(p, 2.0), np.full(p, np.inf)
    gcs, pcs = [], []
    for j in range(p):
        def lj(w, j=j):
            return loops(w)[:, j]
        with np.errstate(divide="ignore"):
            f_gain = lambda w: np.log(np.abs(lj(w)))  # noqa: E731
            gc = np.array(grid_zeros(f_gain, grid, np.log(np.abs(ell[:, j]))))
        f_phase = lambda w: np.imag(lj(w)) / np.maximum(np.abs(lj(w)), 1e-300)  # noqa: E731
        pc = np.array(grid_zeros(f_phase, grid, ell[:, j].imag / np.maximum(np.abs(ell[:, j]), 1e-300)))
        vals = lj(pc) if pc.size else np.zeros(0, dtype=complex)
        neg = vals.real < 0
        pc, ks = pc[neg], -1.0 / vals.real[neg]
        if zero is not None and np.isfinite(zero[j]) and zero[j].real < 0:
            pc, ks = np.concatenate([[0.0], pc]), np.concatenate([[-1.0 / zero[j].real], ks])
        gcs.append(readonly(gc))
        pcs.append(readonly(pc))
        up, low = ks > 1.0, ks < 1.0
        if up.any():
            k = int(np.argmin(np.where(up, ks, np.inf)))
            if ks[k] <= gain_limit:
                gm_hi[j], gm_hi_w[j] = ks[k], pc[k]
        if low.any():
            k = int(np.argmax(np.where(low, ks, -np.inf)))
            if ks[k] > 0.0:
                gm_lo[j], gm_lo_w[j] = ks[k], pc[k]
        if gc.size:
            ph = np.degrees(np.angle(lj(gc)))
            margins = (ph + 180.0 + 180.0) % 360.0 - 180.0
            margins = np.where(margins == -180.0, 180.0, margins)
            k = int(np.argmin(np.abs(margins)))
            pm[j], wc[j] = margins[k], gc[k]
            dm[j] = float(np.min(np.radians(margins % 360.0) / gc))
        disk[j], disk_w[j] = _disk(lambda w: np.abs(1.0 / (1.0 + lj(w)) - 0.5), grid,
                                   np.abs(1.0 / (1.0 + ell[:, j]) - 0.5))
    if p == 1:
        multi, multi_w = float(disk[0]), float(disk_w[0])
    else:
        def peak(w, optimise=True):
            L = loop_transfer(wiring, 1j * np.asarray(w, dtype=float))
            return _mu_upper(np.linalg.inv(np.eye(p) + L) - 0.5 * np.eye(p), optimise)
        rough = peak(grid, optimise=False)
        top = np.argsort(rough)[::-1][:20]
        exact = np.full(grid.size, -np.inf)
        exact[top] = peak(grid[top])
        multi, multi_w = _disk(peak, grid, exact)
    return LoopMargins(wiring.command_names, readonly(gm_lo), readonly(gm_hi), readonly(gm_lo_w), readonly(gm_hi_w),
                       readonly(pm), readonly(wc), readonly(dm), readonly(disk), readonly(disk_w), float(multi),
                       float(multi_w), tuple(gcs), tuple(pcs), cl.spectral_abscissa, float(omega_hi), gain_limit,
                       {"grid_points": int(grid.size), "plant_tau": model.tau, "law_tau": wiring.tau_law})


def _at_zero(wiring):
    """``l_j(0)`` (real) when the loop is finite at s = 0, else None."""
    D0 = plant_delta(wiring.model, np.array([0.0]))[0]
    if np.linalg.cond(D0) > 1e12:
        return None
    return loop_at_a_time(loop_transfer(wiring, np.array([0.0])))[0]


def _disk(peak_fn, grid, values) -> tuple[float, float]:
    """``1 / max peak_fn`` (at most 2, the limit at infinite frequency) and where: grid, then local refinement."""
    values = np.asarray(values, dtype=float)
    best = 0.5
    where = float("inf")
    order = np.argsort(values)[::-1]
    tried = 0
    for k in order:
        if tried >= 5 or values[k] < 0.99 * values[order[0]]:
            break
        if 0 < k < grid.size - 1 and not (values[k] >= values[k - 1] and values[k] >= values[k + 1]):
            continue
        tried += 1
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        res = minimize_scalar(lambda w: -float(peak_fn(np.array([w]))[0]), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12 * hi})
        v, w = max((-res.fun, float(res.x)), (values[k], float(grid[k])))
        if v > best:
            best, where = v, w
    return 1.0 / best, where
