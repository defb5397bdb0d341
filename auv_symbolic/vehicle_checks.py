"""Physics checks of a vehicle, run when it loads and after ``with_parameters``.

The schema (:mod:`auv_symbolic.vehicle`) checks types, finiteness and the sign
of lengths; these checks refuse parameter sets no vehicle can have, before
any CasADi expression is built, each with a :class:`ModelFileError` naming the
file (``... (with_parameters)`` for a changed copy), the key, the quantity that
failed with its value, and the fix. In this order:

1. **Derived quantities finite**: weight W = m g, buoyancy, the prime scales
   r_k = rho/2 L^k, M_RB, M_A, the inertia tensors (``mass = 1e308`` gives
   W = inf).
2. **Magnitudes in a plausible range**: :data:`PLAUSIBLE_RANGES`. Each bound is
   loose enough never to refuse a real AUV (from a 0.1 m micro AUV to a 175 m
   submarine, in any water, on any ocean world from Enceladus to Earth) and tight
   enough to refuse unit slips and the impossible (``z_g = 1e6``, ``mass = 1e20``,
   ``Zwdot = 1e300``); the reason of each is in the table.
3. **The inertia tensor**, as given and about the CG (I_G = I_O + m S(r_g)^2):
   positive definite, its principal moments satisfying the triangle inequalities
   I_1 + I_2 >= I_3 (true of every mass distribution), and radii of gyration
   sqrt(I_k / m) between L/1000 and L (every point of the body is within L of
   its CG).
4. **The mass matrix** M = M_RB + M_A (:func:`auv_symbolic.inertia.mass_properties`):
   symmetric; positive definite (``Xudot = 0.1`` makes its smallest eigenvalue
   -1991 kg); its kinetic energy relative to the rigid body's,
   the generalised eigenvalues lambda of M v = lambda M_RB v, within
   [:data:`MASS_RATIO_MIN`, :data:`MASS_RATIO_MAX`] (an ideal fluid only adds
   kinetic energy, lambda >= 1; a nearly singular M such as
   ``Xudot = 0.0732`` has lambda = 6.2e-4 and a spurious 48 rad/s surge mode);
   and its condition number after symmetric diagonal scaling,
   kappa(D^-1/2 M D^-1/2), D = diag(M), at most :data:`MASS_CONDITION_MAX`.
   That kappa is unit-free and governs the round-off of M^-1 tau: the shipped
   vehicles have 1.18 (NPS AUV II) and 1.50 (REMUS 100); the simulator's
   Newton check (residual <= 1e-10 of the state, step h = 0.01 s) fails once
   h n eps kappa |nu_dot| reaches 1e-10, i.e. near kappa = 1e7 (measured with
   NPS AUV II's heave-pitch entry of M raised: 1e4 to 1e6 run clean, 1e7 needs
   two step halvings, 1e8 fails); the bound 1e4 keeps a factor 1000 below that.
5. **Signs the forms require**: added-mass derivatives on the diagonal <= 0
   (added mass is positive), the linear damping rows u_r * (own velocity) <= 0
   (dissipative in forward flight), the Healey propeller gain eta_gain > 0 (n > 0
   pushes forward; ``eta_gain = -0.012`` trimmed to n = -1193 rpm), its
   thrust coefficient and drag C_d0 > 0, the Wageningen bollard thrust and
   torque KT_0, KQ_0 > 0 falling with the advance ratio, fin lift slopes > 0,
   and for ``fossen_mcd`` a CG below the CB (its roll and pitch damping take
   sqrt(W (z_g - z_b))).

Examples
--------
>>> import auv_symbolic as auv
>>> auv.load_vehicle("nps_auv2").with_parameters(Ixy=1e5)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
auv_symbolic.errors.ModelFileError: ...nps_auv2.toml (with_parameters): key 'physical.Ixy': the inertia tensor ...
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Mapping

import numpy as np
import scipy.linalg

from .errors import ModelFileError
from .inertia import MassProperties, mass_properties, prime_scales
from .vehicle_schema import ACCELERATION_LETTERS, EQUATION_LETTERS, term_factors

if TYPE_CHECKING:
    from .vehicle import Vehicle

__all__ = ["check_physics", "PlausibleRange", "PLAUSIBLE_RANGES", "MASS_CONDITION_MAX", "MASS_RATIO_MIN",
           "MASS_RATIO_MAX"]

#: Largest condition number of M after symmetric diagonal scaling (see the module docstring).
MASS_CONDITION_MAX = 1e4
#: Bounds on the generalised eigenvalues of (M, M_RB): the kinetic energy of body and fluid over
#: the body's, for any motion. An ideal fluid gives >= 1; 1/2 leaves room for identified tables
#: whose off-diagonal derivatives are not exactly consistent. 1000: no hull adds a thousand times
#: its own inertia (NPS AUV II: 1.10 to 4.40, REMUS 100: 1.03 to 2.09).
MASS_RATIO_MIN = 0.5
MASS_RATIO_MAX = 1e3
_DOFS = ("surge u", "sway v", "heave w", "roll p", "pitch q", "yaw r")


@dataclass(frozen=True)
class PlausibleRange:
    """A bound on one quantity of a vehicle file.

    Attributes
    ----------
    key : str
        The key blamed (dotted path; ``*`` for every key of a table).
    quantity : str
        What is bounded, e.g. ``"mass / (rho L^3)"``.
    low, high : float
        Inclusive bounds (``-inf``/``inf`` for none).
    why : str
        The justification.
    forms : tuple of str
        ``section=form`` pairs the bound applies to (empty: every vehicle).
    """

    key: str
    quantity: str
    low: float
    high: float
    why: str
    forms: tuple[str, ...] = ()


def _R(key, quantity, low, high, why, *forms):
    return PlausibleRange(key, quantity, float(low), float(high), why, tuple(forms))


_PRIME = ("prime coefficients are scaled by rho/2 L^k: for a body of length L the added mass is below "
          "about rho L^3 (a disc of diameter L: prime 0.67) and drag below about 2 on an area below L^2; "
          "the largest of NPS AUV II is 0.3")
_HL = "hydrodynamics=healey_lienard"
_FM = "hydrodynamics=fossen_mcd"
_HE = "propulsion=healey_eta"
_WA = "propulsion=wageningen"
_LF = "control_surfaces=lift_fins"

#: Every magnitude bound, with its reason (documented in ``models/README.md``).
PLAUSIBLE_RANGES: tuple[PlausibleRange, ...] = (
    _R("physical.rho", "rho (kg/m^3)", 400, 2000,
       "water is 998 to 1030, brines up to 1250, liquid hydrocarbons 450 to 660 (Titan); refuses g/cm^3 (1.025)"),
    _R("physical.g", "g (m/s^2)", 0.1, 30,
       "Enceladus 0.11 to Earth 9.83; refuses ft/s^2 (32.2)"),
    _R("physical.length", "L (m)", 0.05, 500,
       "micro AUVs from 0.1 m, the longest submarine 175 m; refuses mm or cm for m"),
    _R("physical.diameter", "D / L", 1e-3, 1.0, "the length is the longest dimension of the hull"),
    _R("physical.mass", "mass / (rho L^3)", 1e-4, 20,
       "low: a neutrally buoyant spheroid as slender as L/D = 72 (REMUS 100: 7e-3, NPS AUV II: 0.037); high: a "
       "body of length L fits in a ball of 0.96 L^3 (Jung) and no material is denser than 20 rho (tungsten 19)"),
    _R("physical.buoyancy", "B / W", 0.5, 2.0,
       "AUVs are trimmed within a few % of neutral; refuses kg for N (a factor 1/g)"),
    *(_R(f"physical.{k}", f"abs({k}) / L", 0, 1.0, "the CG and CB lie in the hull, and the CO on or near it")
      for k in ("x_g", "y_g", "z_g", "x_b", "y_b", "z_b")),
    _R("hydrodynamics.added_mass.*", "abs(prime derivative)", 0, 10, _PRIME, _HL),
    _R("hydrodynamics.coefficients.*.value", "abs(prime coefficient)", 0, 10, _PRIME, _HL),
    _R("hydrodynamics.roll_added_inertia_factor", "M_A44 / Ix", 0, 10,
       "appendages add roll inertia, not ten times the hull's (PVS: 0.3)", _FM),
    *(_R(f"hydrodynamics.{k}", f"{k} (s)", 0.01, 1e4, "a time constant of seconds to minutes (PVS: 1 to 20 s)",
         _FM) for k in ("T_surge", "T_sway", "T_heave", "T_yaw")),
    *(_R(f"hydrodynamics.{k}", k, 0, 10, "a damping ratio (PVS: 0.3, 0.8)", _FM) for k in ("zeta_roll", "zeta_pitch")),
    _R("hydrodynamics.damping_fade", "damping_fade (s/m)", 0, 100, "exp(-fade U_r) over 0.01 .. 10 m/s (PVS: 3)", _FM),
    _R("hydrodynamics.lift_area_factor", "S / (L D)", 0, 10, "a hull lift area of order L D (PVS: 0.7)", _FM),
    _R("hydrodynamics.drag_cd0_factor", "drag_cd0_factor", 0, 10, "CD_0 of order 0.1 (PVS: 0.42)", _FM),
    _R("hydrodynamics.oswald", "Oswald efficiency e", 0, 1.0, "e <= 1 by definition (1: elliptic lift)", _FM),
    *(_R(f"crossflow.{k}", k, 0, 10, "2-D drag coefficients are below about 2 (flat plate 2.0)")
      for k in ("C_dy", "C_dz", "C_d2D")),
    *(_R(f"crossflow.{k}", f"{k} / L", 0, 1.0, "a section dimension of the hull") for k in ("H_x", "B_x")),
    _R("crossflow.speed_regulariser", "speed_regulariser (m/s)", 0, 1e-3, "a regulariser, not a speed (MSS: 1e-6)"),
    _R("propulsion.eta_gain", "eta_gain / L (1/rad)", 0, 1.0,
       "the advance per radian of shaft, pitch / (2 pi), is below L (MSS: 0.012 m)", _HE),
    _R("propulsion.thrust_coefficient", "thrust_coefficient", 0, 10, "MSS: 0.008", _HE),
    _R("propulsion.C_d0", "C_d0", 0, 10, "a prime drag coefficient (MSS: 0.00385)", _HE),
    *(_R(f"propulsion.{k}", k, 0, 1e-3, "a regulariser (MSS: 1e-10)", _HE) for k in ("u_regulariser", "eps_regulariser")),
    *(_R(f"propulsion.{k}", f"abs({k})", 0, 10, _PRIME, _HE) for k in ("Kprop", "Nprop")),
    _R("propulsion.diameter", "D_p / L", 0, 1.0, "a propeller smaller than the hull (PVS: 0.14 m of 1.6 m)", _WA),
    _R("propulsion.thrust_deduction", "thrust_deduction t", 0, 0.99, "the thrust (1 - t) X stays positive", _WA),
    _R("propulsion.wake_factor", "wake_factor", 0, 2.0, "V_a = (1 - w) U, 1 - w near 1 (PVS: 0.944)", _WA),
    _R("propulsion.Ja_max", "Ja_max", 0, 10, "advance ratios of real propellers are below 2 (PVS: 0.66)", _WA),
    *(_R(f"propulsion.{k}", f"abs({k})", 0, 10, "B-series KT < 1, KQ < 0.2", _WA) for k in ("KT_0", "KQ_0", "KT_max", "KQ_max")),
    _R("propulsion.roll_torque_factor", "abs(roll_torque_factor)", 0, 10, "PVS: 0.1", _WA),
    _R("control_surfaces.fin_area", "fin_area / L^2", 0, 1.0, "a fin smaller than the hull", _LF),
    _R("control_surfaces.fins_per_pair", "fins_per_pair", 0, 10, "PVS: 2", _LF),
    *(_R(f"control_surfaces.{k}", k, 0, 10, "thin-airfoil theory gives at most 2 pi for an infinite wing", _LF)
      for k in ("CL_delta_r", "CL_delta_s")),
    *(_R(f"control_surfaces.{k}", f"abs({k})", 0, 1.0, "the fin is on the hull", _LF)
      for k in ("x_rudder_over_length", "x_stern_over_length")),
    _R("actuators.fin_limit_deg", "fin_limit_deg", 0, 90, "a fin deflection in degrees"),
    _R("actuators.shaft_limit_rpm", "shaft_limit_rpm", 0, 1e5, "the fastest small thrusters turn at 2e4 rpm"),
)


def _lookup(data: Mapping[str, Any], key: str):
    table: Any = data
    for part in key.split("."):
        if not isinstance(table, Mapping) or part not in table:
            return None
        table = table[part]
    return table


def _keys(data: Mapping[str, Any], pattern: str) -> list[str]:
    """The concrete keys a pattern with ``*`` names."""
    if "*" not in pattern:
        return [pattern] if _lookup(data, pattern) is not None else []
    head, _, tail = pattern.partition(".*")
    table = _lookup(data, head)
    if not isinstance(table, Mapping):
        return []
    return [f"{head}.{name}{tail}" for name in table if _lookup(data, f"{head}.{name}{tail}") is not None]


def _scaled(key: str, value: float, d: Mapping[str, float]) -> float:
    """The quantity a :class:`PlausibleRange` bounds, from the raw value of its key."""
    L = d["length"]
    name = key.split(".")[-1] if not key.endswith(".value") else "value"
    if key == "physical.mass":
        return d["mass"] / (d["rho"] * L ** 3)
    if key == "physical.buoyancy":
        return d["B"] / d["W"]
    if key in ("physical.diameter", "propulsion.diameter") or name in (
            "x_g", "y_g", "z_g", "x_b", "y_b", "z_b", "H_x", "B_x", "eta_gain"):
        return abs(value) / L
    if name == "fin_area":
        return value / L ** 2
    return abs(value)


class _Fail:
    def __init__(self, where: str):
        self.where = where

    def __call__(self, key: str, problem: str, fix: str) -> ModelFileError:
        return ModelFileError(f"{self.where}: key {key!r}: {problem}. Fix: {fix}.")


def check_physics(vehicle: Vehicle, where: str | None = None) -> MassProperties:
    """Refuse a vehicle no body can be (see the module docstring); return its mass properties.

    Parameters
    ----------
    vehicle : Vehicle
        A vehicle whose file passed the schema.
    where : str, optional
        The origin named in errors (default: the vehicle's path).

    Raises
    ------
    ModelFileError
        Naming the file, the key, the quantity with its value, and the fix.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> M = check_physics(auv.load_vehicle("remus100")).total
    >>> bool(np.all(np.linalg.eigvalsh(M) > 0))
    True
    """
    fail = _Fail(where or vehicle.path or vehicle.name)
    d = vehicle.derived
    _check_finite(vehicle, d, fail)
    _check_ranges(vehicle, d, fail)
    inertia = mass_properties(vehicle)
    _check_matrices_finite(inertia, fail)
    _check_inertia(vehicle, d, inertia, fail)
    _check_mass_matrix(vehicle, inertia, fail)
    _check_signs(vehicle, d, fail)
    return inertia


# --------------------------------------------------------------------------------------
def _check_finite(vehicle: Vehicle, d: Mapping[str, float], fail: _Fail) -> None:
    if not math.isfinite(d["mass"]):
        raise fail("physical.mass", f"the mass (rho times the hull volume) {d['mass']!r} kg is not finite",
                   "check rho, length and diameter")
    if not math.isfinite(d["W"]):
        raise fail("physical.mass", f"the weight W = m g = {d['W']!r} N is not finite (mass = {d['mass']!r} kg, "
                                    f"g = {d['g']!r} m/s^2)", "give the mass in kg (NPS AUV II: 5454.54)")
    r5 = prime_scales(d["rho"], d["length"])[5]
    if not math.isfinite(r5):
        raise fail("physical.length", f"the prime scale r5 = rho/2 L^5 = {r5!r} is not finite "
                                      f"(length = {d['length']!r} m)", "give the length in m")
    for key in ("Ix", "Iy", "Iz"):
        if not math.isfinite(d[key]):
            raise fail(f"physical.{key}", f"the moment of inertia {key} = {d[key]!r} kg m^2 is not finite",
                       "check the mass and the diameter")


def _check_matrices_finite(inertia: MassProperties, fail: _Fail) -> None:
    for name, matrix, key in (("I_O", inertia.inertia_o, "physical.mass"), ("I_G", inertia.inertia_g, "physical.mass"),
                              ("M_RB", inertia.mass_rb, "physical.mass"),
                              ("M_A", inertia.added_mass, "hydrodynamics.added_mass")):
        if not np.all(np.isfinite(matrix)):
            i, j = (int(k) for k in np.argwhere(~np.isfinite(matrix))[0])
            raise fail(key, f"{name}[{i}, {j}] = {matrix[i, j]!r} is not finite", "check the magnitudes of the "
                       "mass, the CG offset and the added-mass derivatives")


def _applies(bound: PlausibleRange, data: Mapping[str, Any]) -> bool:
    for pair in bound.forms:
        section, _, form = pair.partition("=")
        if data[section].get("form") != form:
            return False
    return True


def _check_ranges(vehicle: Vehicle, d: Mapping[str, float], fail: _Fail) -> None:
    data = vehicle.data
    for bound in PLAUSIBLE_RANGES:
        if not _applies(bound, data):
            continue
        for key in _keys(data, bound.key):
            raw = _lookup(data, key)
            if isinstance(raw, str) and key not in ("physical.mass", "physical.buoyancy"):
                continue  # 'solid_spheroid' and the like: derived, bounded through what they give
            value = _scaled(key, raw if not isinstance(raw, str) else 0.0, d)
            if not bound.low <= value <= bound.high:
                shown = f" ({key.split('.')[-1] if not key.endswith('.value') else key} = {raw!r})"
                raise fail(key, f"{bound.quantity} = {value:.6g}{shown} is outside the plausible range "
                                f"[{bound.low:g}, {bound.high:g}]: {bound.why}",
                           "check the value and its unit (SI: m, kg, N, s, rad)")


def _principal(tensor: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(0.5 * (tensor + tensor.T))


def _check_inertia(vehicle: Vehicle, d: Mapping[str, float], inertia: MassProperties, fail: _Fail) -> None:
    about = vehicle.parameters["inertia_about"]
    m, L = d["mass"], d["length"]
    given = inertia.inertia_o if about == "CO" else inertia.inertia_g
    tensors = [(f"the inertia tensor about the {about} (as given)", given, "physical.Ixy" if _products(d) else
                "physical.Ix")]
    if about == "CO":
        tensors.append(("the inertia tensor about the CG, I_G = I_O + m S(r_g)^2,", inertia.inertia_g, "physical.z_g"))
    for what, tensor, key in tensors:
        moments = _principal(tensor)
        shown = ", ".join(f"{v:.6g}" for v in moments)
        if not moments[0] > 0:
            blame = _inertia_blame(d, key)
            raise fail(blame, f"{what} is not positive definite: principal moments {shown} kg m^2 "
                              f"(Ix, Iy, Iz = {d['Ix']:g}, {d['Iy']:g}, {d['Iz']:g}; Ixy, Iyz, Ixz = {d['Ixy']:g}, "
                              f"{d['Iyz']:g}, {d['Ixz']:g}; r_g = ({d['x_g']:g}, {d['y_g']:g}, {d['z_g']:g}) m)",
                       "every product of inertia is smaller than the moments it couples (|Ixy| < sqrt(Ix Iy)), "
                       "and m |r_g|^2 is below the moments about the CO; check their values and signs")
        a, b, c = moments
        if a + b < c * (1.0 - 1e-12):
            raise fail(_inertia_blame(d, key), f"{what} breaks the triangle inequality I_1 + I_2 >= I_3 of every "
                                               f"body: principal moments {shown} kg m^2",
                       "the largest moment cannot exceed the sum of the other two; check Ix, Iy, Iz")
    radii = np.sqrt(np.maximum(_principal(inertia.inertia_g), 0.0) / m) / L
    if not (radii.min() >= 1e-3 and radii.max() <= 1.0):
        k = int(np.argmin(radii) if radii.min() < 1e-3 else np.argmax(radii))
        raise fail(_inertia_blame(d, "physical.Ix"),
                   f"a principal radius of gyration about the CG, sqrt(I_k / m), is {radii[k]:.3g} L "
                   f"(principal moments {', '.join(f'{v:.6g}' for v in _principal(inertia.inertia_g))} kg m^2, "
                   f"m = {m:.6g} kg, L = {L:g} m); a body of length L has radii between L/1000 and L",
                   "check the moments of inertia (kg m^2) and the mass (kg)")


def _products(d: Mapping[str, float]) -> bool:
    return any(abs(d[k]) > 1e-3 * min(d["Ix"], d["Iy"], d["Iz"]) for k in ("Ixy", "Iyz", "Ixz"))


def _inertia_blame(d: Mapping[str, float], default: str) -> str:
    """The product of inertia out of proportion, if one is (else ``default``)."""
    pairs = {"Ixy": ("Ix", "Iy"), "Iyz": ("Iy", "Iz"), "Ixz": ("Ix", "Iz")}
    worst = max(pairs, key=lambda k: abs(d[k]) / math.sqrt(max(d[pairs[k][0]] * d[pairs[k][1]], 1e-300)))
    a, b = pairs[worst]
    if abs(d[worst]) >= math.sqrt(max(d[a] * d[b], 0.0)):
        return f"physical.{worst}"
    return default


def _dof_keys(vehicle: Vehicle, k: int) -> str:
    """The file keys behind the diagonal M[k, k]."""
    rigid = "physical.mass" if k < 3 else f"physical.I{'xyz'[k - 3]}"
    if vehicle.section("hydrodynamics")["form"] == "healey_lienard":
        return f"hydrodynamics.added_mass.{EQUATION_LETTERS[k]}{ACCELERATION_LETTERS[k]}dot"
    return rigid


def _check_mass_matrix(vehicle: Vehicle, inertia: MassProperties, fail: _Fail) -> None:
    M, M_rb, M_a = inertia.total, inertia.mass_rb, inertia.added_mass
    asym = np.abs(M - M.T)
    if asym.max() > 1e-12 * np.abs(M).max():
        i, j = (int(k) for k in np.unravel_index(np.argmax(asym), asym.shape))
        a, b = (f"{EQUATION_LETTERS[r]}{ACCELERATION_LETTERS[c]}dot" for r, c in ((i, j), (j, i)))
        raise fail(f"hydrodynamics.added_mass.{a}", f"M = M_RB + M_A is not symmetric: M[{i}, {j}] = {M[i, j]:.6g}, "
                                                    f"M[{j}, {i}] = {M[j, i]:.6g} (the added mass of a fluid is)",
                   f"give {a} and {b} the same value")
    values, vectors = np.linalg.eigh(M)
    if not values[0] > 0:
        v = vectors[:, 0] ** 2
        k = int(np.argmax(v))
        key = _dof_keys(vehicle, k)
        unit = "kg" if k < 3 else "kg m^2"
        raise fail(key, f"M = M_RB + M_A is not positive definite: its smallest eigenvalue is {values[0]:.6g} {unit} "
                        f"(eigenvector {100 * v[k]:.0f} % {_DOFS[k]}); M[{k}, {k}] = M_RB + M_A = {M_rb[k, k]:.6g} "
                        f"+ ({M_a[k, k]:.6g}) {unit}", _mass_fix(vehicle, k))
    ratios = scipy.linalg.eigh(M, M_rb, eigvals_only=True)
    if not (ratios[0] >= MASS_RATIO_MIN and ratios[-1] <= MASS_RATIO_MAX):
        low = ratios[0] < MASS_RATIO_MIN
        lam, vecs = scipy.linalg.eigh(M, M_rb)
        v = vecs[:, 0 if low else -1] ** 2
        k = int(np.argmax(v / v.sum()))
        what = (f"the fluid takes kinetic energy from the body: M v = lambda M_RB v has lambda = {ratios[0]:.3g} "
                f"< {MASS_RATIO_MIN:g}" if low else
                f"M v = lambda M_RB v has lambda = {ratios[-1]:.3g} > {MASS_RATIO_MAX:g} (added inertia a thousand "
                f"times the body's)")
        raise fail(_dof_keys(vehicle, k), f"{what}, mostly in {_DOFS[k]}: M[{k}, {k}] = M_RB + M_A = "
                                          f"{M_rb[k, k]:.6g} + ({M_a[k, k]:.6g}); M is then nearly singular and the "
                                          f"model has a spurious fast mode", _mass_fix(vehicle, k))
    scale = 1.0 / np.sqrt(np.diag(M))
    kappa = float(np.linalg.cond(M * np.outer(scale, scale)))
    if not kappa <= MASS_CONDITION_MAX:
        raise fail("hydrodynamics.added_mass" if vehicle.section("hydrodynamics")["form"] == "healey_lienard"
                   else "physical.z_g",
                   f"M = M_RB + M_A is nearly singular: condition number {kappa:.3g} after diagonal scaling "
                   f"(> {MASS_CONDITION_MAX:g}; NPS AUV II 1.18, REMUS 100 1.50): the accelerations M^-1 tau "
                   "would lose log10 of it in digits", "check the off-diagonal added-mass derivatives and the CG offset")


def _mass_fix(vehicle: Vehicle, k: int) -> str:
    if vehicle.section("hydrodynamics")["form"] == "healey_lienard":
        name = f"{EQUATION_LETTERS[k]}{ACCELERATION_LETTERS[k]}dot"
        return (f"added mass is positive, so the prime derivative {name} is negative (NPS AUV II: "
                "Xudot = -7.6e-3, Zwdot = -0.24); check its sign, its magnitude and the off-diagonal "
                "derivatives of that row")
    return "check the mass, the inertia and the CG offset"


def _check_signs(vehicle: Vehicle, d: Mapping[str, float], fail: _Fail) -> None:
    data = vehicle.data
    hyd = data["hydrodynamics"]
    r3 = prime_scales(d["rho"], d["length"])[3]
    if hyd["form"] == "healey_lienard":
        for k, (e, a) in enumerate(zip(EQUATION_LETTERS, ACCELERATION_LETTERS)):
            name = f"{e}{a}dot"
            value = hyd["added_mass"][name]
            if value > 0:
                scale = d["length"] ** 2 if k >= 3 else 1.0
                raise fail(f"hydrodynamics.added_mass.{name}",
                           f"{name} = {value!r} > 0 gives a negative added {'mass' if k < 3 else 'inertia'} "
                           f"-r3 {'L^2 ' if k >= 3 else ''}{name} = {-r3 * scale * value:.6g}",
                           f"added mass is positive: write {name} <= 0 (NPS AUV II: {name} < 0)")
        own = {"X": "u_r", "Y": "v_r", "Z": "w_r", "K": "p", "M": "q", "N": "r"}
        for name, row in hyd["coefficients"].items():
            factors = sorted(term_factors(row["term"]))
            if factors == sorted(("u_r", own[name[0]])) and row["value"] > 0:
                raise fail(f"hydrodynamics.coefficients.{name}.value",
                           f"the linear damping row {name} = {row['value']!r} (term {row['term']!r}) is positive: it "
                           "would feed energy into the motion in forward flight (u_r > 0)",
                           "write it <= 0 (NPS AUV II: Yv = -0.1, Zw = -0.3, Kp = -0.011, Muq = -0.068, Nr = -0.016)")
    if hyd["form"] == "fossen_mcd" and not d["W"] * (d["z_g"] - d["z_b"]) > 0:
        raise fail("physical.z_g", f"fossen_mcd damping needs the CG below the CB (W (z_g - z_b) > 0, got "
                                   f"z_g = {d['z_g']!r} m, z_b = {d['z_b']!r} m): its roll and pitch damping take "
                                   "sqrt(W (z_g - z_b) / M)", "give z_g > z_b")
    prop = data["propulsion"]
    if prop["form"] == "healey_eta":
        for key, what in (("eta_gain", "n > 0 pushes the vehicle forward: eta = eta_gain n / u = 1 "
                                       "(thrust = drag) needs eta_gain > 0; a negative one trims to a reversed shaft"),
                          ("thrust_coefficient", "eps divides by sqrt(Ct1 + 1) - 1, Ct1 = c L^2 / 2 > 0"),
                          ("C_d0", "the surge drag r2 C_d0 u^2 opposes forward motion")):
            if not prop[key] > 0:
                raise fail(f"propulsion.{key}", f"{key} = {prop[key]!r} must be positive: {what}",
                           f"write {key} > 0 (MSS: {_MSS_PROP[key]})")
    if prop["form"] == "wageningen":
        for key in ("KT_0", "KQ_0"):
            if not prop[key] > 0:
                raise fail(f"propulsion.{key}", f"{key} = {prop[key]!r} must be positive: the bollard thrust and "
                                                "torque of a shaft turning forward (n > 0) are positive",
                           f"write {key} > 0 (PVS: KT_0 = 0.4566, KQ_0 = 0.0700)")
        for hi, lo in (("KT_max", "KT_0"), ("KQ_max", "KQ_0")):
            if prop[hi] > prop[lo]:
                raise fail(f"propulsion.{hi}", f"{hi} = {prop[hi]!r} > {lo} = {prop[lo]!r}: the propeller's thrust "
                                               "and torque would grow with the advance ratio",
                           f"write {hi} <= {lo} (PVS: {hi} = {_PVS_PROP[hi]})")
    fins = data["control_surfaces"]
    if fins["form"] == "lift_fins":
        for key in ("CL_delta_r", "CL_delta_s"):
            if not fins[key] > 0:
                raise fail(f"control_surfaces.{key}", f"{key} = {fins[key]!r} must be positive: the form's fin "
                                                      "force -1/2 rho U^2 A CL delta takes the lift slope positive",
                           f"write {key} > 0 (PVS: 0.5, 0.7)")


_MSS_PROP = {"eta_gain": 0.012, "thrust_coefficient": 0.008, "C_d0": 0.00385}
_PVS_PROP = {"KT_max": 0.1798, "KQ_max": 0.0312}


def plausible_ranges_text(forms: Callable[[PlausibleRange], bool] = lambda r: True) -> str:
    """The bounds as a markdown table (what ``models/README.md`` shows)."""
    rows = ["| key | quantity | range | why |", "| --- | --- | --- | --- |"]
    for r in PLAUSIBLE_RANGES:
        if forms(r):
            form = f" ({', '.join(r.forms)})" if r.forms else ""
            rows.append(f"| `{r.key}`{form} | {r.quantity} | [{r.low:g}, {r.high:g}] | {r.why} |")
    return "\n".join(rows)
