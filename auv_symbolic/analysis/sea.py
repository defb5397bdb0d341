"""Predicted response statistics of the closed loop in a sea state.

A long-crested linear sea with spectrum ``S(omega)`` (m^2 s/rad) is the limit
of the harmonics of :func:`auv_symbolic.wave_exosystem`: a component of wave
frequency ``omega`` and amplitude ``a`` (``a^2 / 2 = S(omega) d omega``)
excites, through the package's wave-force map
(:func:`auv_symbolic.wave_force_map`, 6 x 2, Morison inertia on a submerged
slender body), the body forces ``F(t) = H_w(omega) (a cos th0, a sin th0)``
with the phase at the hull centre ``th0 = -omega_e' t + eps`` and the signed
encounter frequency

    omega_e' = omega - k U cos(beta),   k = omega^2 / g,   beta = wave direction - heading

(``beta = pi``: head seas). As a phasor at ``omega_e = |omega_e'|``,
``F = Re(a e^{-j eps} H_w h e^{j omega_e t})`` with ``h = (1, j)`` for
``omega_e' > 0`` and ``h = (1, -j)`` for ``omega_e' < 0`` (the vehicle
overtakes the wave; the exosystem flips the same sign). With ``G`` the
closed-loop response from the force channels (:func:`.frequency_response`,
exact delayed loop), the output's variance is

    sigma^2 = int_0^inf S(omega) |G(j omega_e) H_w(omega) h|^2 d omega,

the continuous limit of the sum over components. Random phases make each
signal Gaussian in that limit, so an actuator with limits ``[lo, hi]``
(deviation from trim) saturates for the fraction of time
``Phi(lo / sigma) + Phi(-hi / sigma)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.special import ndtr

from .._arrays import FrozenArrays, finite_number, readonly, whole_number
from .._names import DISTURBANCE_NAMES_6DOF, indices_of
from ..disturbance import Exosystem, SlenderBody, wave_force_map
from ..errors import ArgumentTypeError, ArgumentValueError
from .frequency import frequency_response
from .loop import check_model, wire_law

#: the body-axis force and moment channels the wave-force map drives
FORCE_CHANNELS = DISTURBANCE_NAMES_6DOF[:6]
GRAVITY = 9.81  # m/s^2, the default of the package's spectra and wave exosystem

# Gauss-Kronrod 7-15 on [-1, 1] (QUADPACK qk15): the Kronrod nodes, their weights, and the
# weights of the embedded 7-point Gauss rule (zero on the Kronrod-only nodes)
_XK = np.array([0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
                0.207784955007898467600689403773245, 0.0])
_WK = np.array([0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                0.204432940075298892414161999234649, 0.209482141084727828012999174891714])
_WG = np.array([0.0, 0.129484966168869693270611432679082, 0.0, 0.279705391489276667901467771423780,
                0.0, 0.381830050505118944950369775488975, 0.0, 0.417959183673469387755102040816327])
_KRONROD_X = np.concatenate([-_XK[:-1], _XK[::-1]])
_KRONROD_W = np.concatenate([_WK[:-1], _WK[::-1]])
_GAUSS_W = np.concatenate([_WG[:-1], _WG[::-1]])


@dataclass(frozen=True, eq=False)
class ResponseStatistics(FrozenArrays):
    """Predicted standard deviations in a sea state (zero-mean Gaussian responses).

    Attributes
    ----------
    names : tuple of str
        The outputs, then the law's commands.
    std : (k,) ndarray
        Standard deviation of each signal (its units: m, rad, m/s, rad/s; rad or rpm for commands).
    significant : (k,) ndarray
        ``4 std``: the significant (crest-to-trough) value of a narrow-band
        response, as ``Hs = 4 sqrt(m0)``; the significant single amplitude is ``2 std``.
    command_names : tuple of str
    saturation_fraction : (p,) ndarray
        Fraction of time each command is beyond its limits (nan: no limits given).
    limits : (p, 2) ndarray
        ``(lower, upper)`` deviation limits used (+-inf: none).
    omega, omega_encounter : (F,) ndarray
        Wave and encounter frequencies of the quadrature (rad/s).
    density : (k, F) ndarray
        Variance density of each signal per unit wave frequency (units^2 s/rad).
    quadrature_error : (k,) ndarray
        Estimated relative error of ``std``: the 15-point Kronrod rule against its
        embedded 7-point Gauss rule, ``|sigma_K - sigma_G| / sigma_K`` (an overestimate).
    conditions : dict
        Spectrum, heading, wave direction, speed, depth (rad, m/s, m), feedforward.

    Examples
    --------
    >>> st = response_statistics(lin, law, auv.Jonswap(hs=2.0, tp=8.0), outputs=["z_d", "theta"])  # doctest: +SKIP
    >>> st["z_d"]                                                                             # doctest: +SKIP
    """

    names: tuple[str, ...]
    std: np.ndarray
    significant: np.ndarray
    command_names: tuple[str, ...]
    saturation_fraction: np.ndarray
    limits: np.ndarray
    omega: np.ndarray
    omega_encounter: np.ndarray
    density: np.ndarray
    quadrature_error: np.ndarray
    conditions: Mapping[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> float:
        """Standard deviation of one signal, by name."""
        return float(self.std[indices_of([name], self.names, "signal")[0]])

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (without the density, which ``density`` holds)."""
        return {"names": list(self.names), "std": self.std.tolist(), "significant": self.significant.tolist(),
                "command_names": list(self.command_names),
                "saturation_fraction": [None if math.isnan(v) else float(v) for v in self.saturation_fraction],
                "limits": [[str(v) if not math.isfinite(v) else float(v) for v in row] for row in self.limits],
                "quadrature_error": self.quadrature_error.tolist(), "conditions": dict(self.conditions),
                "units": "std in the signal's units (SI, rad, rpm); significant = 4 std"}

    def __repr__(self) -> str:
        rows = ", ".join(f"{n}={v:.4g}" for n, v in zip(self.names, self.std))
        return f"ResponseStatistics(std: {rows})"


def recorded_point(model) -> dict[str, Any]:
    """The operating point a linearisation records: ``condition`` (speed, depth, heading) and the trim ``u``.

    Read from ``model.operating_point`` (an OperatingPoint) or, for models that only
    carry it in their provenance, ``model.info["operating_point"]``; empty when neither.
    """
    op = getattr(model, "operating_point", None)
    if op is not None:
        cond = getattr(op, "condition", None)
        condition = {k: getattr(cond, k) for k in ("speed", "depth", "heading") if hasattr(cond, k)}
        return {"condition": condition, "u": dict(zip(op.input_names, np.asarray(op.u, dtype=float).tolist()))}
    info = ((getattr(model, "info", None) or {}).get("operating_point") or {})
    return {"condition": dict(info.get("condition") or {}), "u": dict(info.get("u") or {})}


def _conditions(model, given: dict[str, Any]) -> dict[str, float]:
    """heading (rad), speed (m/s), depth (m): as given, else from the operating point the model records."""
    cond = recorded_point(model)["condition"]
    units = {"heading": "rad", "speed": "m/s", "depth": "m"}
    out, missing = {}, []
    for key, value in given.items():
        if value is not None:
            out[key] = finite_number(value, f"{key} ({units[key]})")
        elif key in cond:
            out[key] = float(cond[key])
        else:
            missing.append(key)
    if missing:
        raise ArgumentValueError(
            f"response_statistics needs the vehicle's {', '.join(f'{k} ({units[k]})' for k in missing)}: the model "
            f"does not record its operating point. Fix: pass {', '.join(f'{k}=...' for k in missing)}")
    return out


def _limits(limits, model, names) -> np.ndarray:
    out = np.tile([-np.inf, np.inf], (len(names), 1))
    if limits is None:
        return out
    if hasattr(limits, "input_lower") and hasattr(limits, "input_upper") and hasattr(limits, "input_names"):
        trim = recorded_point(model)["u"]
        if not trim:
            raise ArgumentValueError("limits from a vehicle model need the trim input; this model does not "
                                     "record its operating point. Fix: give limits={name: (lower, upper)} as "
                                     "deviations from trim")
        for k, name in enumerate(names):
            j = list(limits.input_names).index(name)
            u0 = float(trim[name])
            out[k] = (float(limits.input_lower[j]) - u0, float(limits.input_upper[j]) - u0)
        return out
    if not isinstance(limits, Mapping):
        raise ArgumentTypeError(f"limits must be a mapping {{input name: (lower, upper) or a symmetric bound}} "
                                f"or a VehicleModel, got {type(limits).__name__}")
    for name, value in limits.items():
        k = indices_of([name], names, "law input")[0]
        if np.ndim(value) == 0:
            bound = abs(finite_number(value, f"limit of {name}"))
            out[k] = (-bound, bound)
        else:
            lo, hi = (float(v) for v in value)
            if not lo < 0.0 < hi:
                raise ArgumentValueError(f"limits of {name} must bracket the trim (lower < 0 < upper as "
                                         f"deviations), got ({lo}, {hi})")
            out[k] = (lo, hi)
    return out


def _band(sea, n_panels: int, kink: float | None, frequency_range=None) -> np.ndarray:
    """Panel edges covering the spectrum's energy (1e-7 .. 1 - 1e-7 of m0), or the given band."""
    from scipy.integrate import cumulative_trapezoid

    if frequency_range is None:
        wp = float(sea.peak_frequency)
        grid = np.linspace(1e-3 * wp, 12.0 * wp, 40001)
        cum = np.concatenate([[0.0], cumulative_trapezoid(sea(grid), grid)])
        lo, hi = np.interp([1e-7 * cum[-1], (1.0 - 1e-7) * cum[-1]], cum, grid)
    else:
        try:
            lo, hi = (finite_number(v, "frequency_range (rad/s)") for v in frequency_range)
        except (TypeError, ValueError):
            raise ArgumentValueError(f"frequency_range must be (low, high) in rad/s, got {frequency_range!r}") from None
        if not 0.0 < lo < hi:
            raise ArgumentValueError(f"frequency_range must be 0 < low < high (rad/s), got {frequency_range!r}")
    edges = np.linspace(lo, hi, n_panels + 1)
    if kink is not None and lo < kink < hi:
        edges = np.unique(np.concatenate([edges, [kink]]))
    return edges


def response_statistics(model, law, sea, *, outputs: Sequence[str] | None = None, heading: float | None = None,
                        speed: float | None = None, depth: float | None = None, wave_direction: float = math.pi,
                        body=None, limits=None, feedforward: str = "none", panels: int = 48,
                        frequency_range: tuple[float, float] | None = None
                        ) -> ResponseStatistics:
    """Standard deviation of each output and actuator command of the closed loop in a sea state.

    ``sigma^2 = int S(omega) |G(j omega_e) H_w(omega) h|^2 d omega`` through the
    package's wave-force map at the encounter frequency (module docstring),
    on the exact delayed loop. Composite Gauss-Kronrod (15 points per panel)
    over the band holding all but 2e-7 of the spectrum's energy; the error is
    estimated against the embedded 7-point Gauss rule (an overestimate).

    Parameters
    ----------
    model : LinearDelayModel
        The plant; its disturbance channels must include some of the body
        force channels ``X_ext .. N_ext`` (the waves act through them).
    law : SuppressionLaw
    sea : Jonswap or PiersonMoskowitz
        The wave spectrum (m^2 s/rad).
    outputs : sequence of str, optional
        Model outputs to report (all by default); the law's commands always follow.
    heading, speed, depth : float, optional
        Vehicle heading (rad), forward speed (m/s) and depth (m); default:
        the operating point the linearisation records (``auv.linearise`` does).
    wave_direction : float
        Direction the waves travel towards (rad, NED); pi (from the north) by default.
    body : SlenderBody, optional
        Hull of the wave-force map (default NPS AUV II; pass REMUS 100's for it).
    limits : mapping or VehicleModel, optional
        Actuator limits for the saturation fractions: ``{input: (lower,
        upper)}`` or ``{input: bound}`` as deviations from trim, or a
        VehicleModel (absolute limits, taken about the trim input the linearisation records).
    feedforward : {"none", "ideal"}
        ``"none"`` (default): the feedback-only loop; a real sea does not
        give the law its exosystem state. ``"ideal"``: the feedforward the
        design gives every harmonic (see :func:`.frequency_response`),
        the limit of a law designed on a wave exosystem holding all of them.
    panels : int
        Gauss-Kronrod panels over the band (15 evaluations of the wave-force map each).
    frequency_range : (float, float), optional
        Band of wave frequencies (rad/s) to integrate over; default: all but
        2e-7 of the spectrum's energy. (:func:`auv_symbolic.wave_exosystem`
        draws its components from 0.1 % to 99.9 % of the energy.)

    Returns
    -------
    ResponseStatistics

    Raises
    ------
    ArgumentTypeError
        ``sea`` is not a spectrum (an Exosystem included: pass its spectrum).
    ArgumentValueError
        A model without force channels, a speed, depth or heading that is
        neither given nor recorded, limits that do not bracket the trim.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> st = response_statistics(lin, law, auv.Jonswap(hs=2.0, tp=8.0))   # doctest: +SKIP
    """
    model = check_model(model, "response_statistics")
    if isinstance(sea, Exosystem) or not (callable(sea) and hasattr(sea, "peak_frequency")):
        raise ArgumentTypeError(f"sea must be a wave spectrum (auv.Jonswap(hs=..., tp=...) or "
                                f"auv.PiersonMoskowitz(hs=...)), got {type(sea).__name__}; the statistics "
                                "integrate over the continuous spectrum, not over an exosystem's components")
    channels = [c for c in FORCE_CHANNELS if c in model.disturbance_names]
    if not channels:
        raise ArgumentValueError(
            f"the model has no wave-force channel: its disturbance channels are {list(model.disturbance_names)}, "
            f"and the sea acts through the body forces and moments {list(FORCE_CHANNELS)}. Fix: keep them in the "
            "model, e.g. lin.select(..., disturbances=['X_ext', 'Y_ext', 'Z_ext', 'K_ext', 'M_ext', 'N_ext'])")
    wiring = wire_law(model, law, "response_statistics")
    vals = _conditions(model, {"heading": heading, "speed": speed, "depth": depth})
    heading, speed, depth = vals["heading"], vals["speed"], vals["depth"]
    if depth < 0.0:
        raise ArgumentValueError(f"depth must be >= 0 m, got {depth!r}")
    wave_direction = finite_number(wave_direction, "wave_direction (rad)")
    panels = whole_number(panels, "panels", 2)
    body = SlenderBody() if body is None else body
    g = float(getattr(sea, "g", GRAVITY))
    beta = wave_direction - heading
    cb = math.cos(beta)
    kink = g / (speed * cb) if speed * cb > 0.0 else None   # omega_e = 0 there: the vehicle rides the wave
    out_names = tuple(model.output_names) if outputs is None else tuple(
        model.output_names[k] for k in indices_of(outputs, model.output_names, "output"))
    names = out_names + tuple(wiring.command_names)
    limit_arr = _limits(limits, model, wiring.command_names)

    edges = _band(sea, panels, kink, frequency_range)
    half = 0.5 * np.diff(edges)
    omega = (0.5 * (edges[:-1] + edges[1:])[:, None] + half[:, None] * _KRONROD_X[None, :]).ravel()
    signed = omega - omega**2 / g * speed * cb
    omega_e = np.maximum(np.abs(signed), 1e-9)
    Hw = np.stack([wave_force_map(float(w), depth, beta, body, g) for w in omega])     # (F, 6, 2)
    rows = [FORCE_CHANNELS.index(c) for c in channels]
    h = np.where(signed[:, None] >= 0.0, np.array([1.0, 1j])[None, :], np.array([1.0, -1j])[None, :])
    force = np.einsum("fcj,fj->fc", Hw[:, rows, :], h)                                         # (F, c)
    fr = frequency_response(model, omega_e, law=law, inputs=channels, outputs=names, feedforward=feedforward)
    density = np.abs(np.einsum("ocf,fc->of", fr.H, force)) ** 2 * sea(omega)[None, :]
    var = density @ (half[:, None] * _KRONROD_W[None, :]).ravel()
    var_gauss = density @ (half[:, None] * _GAUSS_W[None, :]).ravel()
    std = np.sqrt(var)
    with np.errstate(invalid="ignore", divide="ignore"):
        err = np.abs(np.sqrt(np.maximum(var_gauss, 0.0)) - std) / np.where(std > 0, std, 1.0)
    p = len(wiring.command_names)
    sig_u = std[-p:]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = ndtr(limit_arr[:, 0] / sig_u) + ndtr(-limit_arr[:, 1] / sig_u)
    limited = np.isfinite(limit_arr).any(axis=1)
    frac = np.where(limited, frac, np.nan)
    conditions = {"spectrum": type(sea).__name__, "spectrum_parameters": dict(vars(sea)),
                  "heading": heading, "wave_direction": wave_direction, "speed": speed, "depth": depth,
                  "force_channels": channels, "feedforward": feedforward, "panels": panels,
                  "frequency_range": [float(edges[0]), float(edges[-1])],
                  "plant_tau": model.tau, "law_tau": wiring.tau_law}
    return ResponseStatistics(names, readonly(std), readonly(4.0 * std), tuple(wiring.command_names),
                              readonly(frac), readonly(limit_arr), readonly(omega), readonly(omega_e),
                              readonly(density), readonly(err), conditions)
