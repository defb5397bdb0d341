"""Vehicle descriptions: TOML files under ``models/``, validated and immutable.

A vehicle file holds numbers only (every one with its source); the physics is
in :mod:`auv_symbolic.dynamics`. The sections of a file and the keys each may
hold are fixed by :data:`SCHEMA` (some sections depend on their ``form``), so a
typo, a missing key, a string where a number belongs, a NaN or a negative
length is reported with the file, the key and the fix before any CasADi
expression is built.

Examples
--------
>>> import auv_symbolic as auv
>>> nps = auv.load_vehicle("nps_auv2")
>>> nps.parameters["rho"]
1000.0
>>> mss = nps.with_parameters(rho=1025.0, g=9.81, mass=53400 / 9.81, buoyancy=53400.0)
>>> mss.parameters["buoyancy"]
53400.0
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

from .errors import ModelFileError, UnknownVehicleError

__all__ = ["Vehicle", "load_vehicle", "available_vehicles", "models_directory", "SCHEMA",
           "POLYNOMIAL_FACTORS"]

#: Factors a Healey-Lienard polynomial term may multiply (``term = "u_r*q*delta_s"``).
#: ``delta_b`` is the bow-plane sum delta_bp + delta_bs; ``eps`` is the propeller factor.
POLYNOMIAL_FACTORS = ("u_r", "v_r", "w_r", "p", "q", "r", "delta_r", "delta_s", "delta_b", "eps")
_EQUATIONS = "XYZKMN"
_ACCELERATIONS = "uvwpqr"
#: the factors of a polynomial row that make it a fin row (owned by the control-surfaces delay group)
FIN_FACTORS = ("delta_r", "delta_s", "delta_b")


def term_factors(term: str) -> tuple[str, ...]:
    """The factors of a coefficient row's ``term``, e.g. ``"u_r * delta_s"`` -> ``("u_r", "delta_s")``."""
    return tuple(f.strip() for f in term.split("*"))


# --------------------------------------------------------------------------------------
# the schema: one small checker per kind of value
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Field:
    kind: str                       # number | positive | nonnegative | count | text | choice | bool | list
    required: bool = True
    choices: tuple[str, ...] = ()   # for "choice", or the words a number field may also take
    unit: str = ""
    doc: str = ""


def _num(unit="", doc="", required=True, words=()):
    return _Field("number", required, tuple(words), unit, doc)


def _pos(unit="", doc="", required=True, words=()):
    return _Field("positive", required, tuple(words), unit, doc)


def _nonneg(unit="", doc="", required=True):
    return _Field("nonnegative", required, (), unit, doc)


def _choice(*choices, doc=""):
    return _Field("choice", True, tuple(choices), "", doc)


_PHYSICAL = {
    "rho": _pos("kg/m^3", "water density"),
    "g": _pos("m/s^2", "gravitational acceleration"),
    "mass": _pos("kg", "vehicle mass, or 'displacement' (rho times the hull volume)",
                 words=("displacement",)),
    "buoyancy": _pos("N", "buoyancy force, or 'neutral' (B = W = mass*g)", words=("neutral",)),
    "length": _pos("m", "hull length L (the prime scaling and the strip stations use it)"),
    "diameter": _pos("m", "hull diameter D", required=False),
    "hull": _choice("prolate_spheroid", "unspecified", doc="hull shape used by derived quantities"),
    "x_g": _num("m", "CG position from the CO, BODY x"),
    "y_g": _num("m", "CG position from the CO, BODY y"),
    "z_g": _num("m", "CG position from the CO, BODY z (down)"),
    "x_b": _num("m", "CB position from the CO, BODY x"),
    "y_b": _num("m", "CB position from the CO, BODY y"),
    "z_b": _num("m", "CB position from the CO, BODY z (down)"),
    "Ix": _pos("kg m^2", "moment of inertia, or 'solid_spheroid' (0.4 m b^2)", words=("solid_spheroid",)),
    "Iy": _pos("kg m^2", "moment of inertia, or 'solid_spheroid' (0.2 m (a^2 + b^2))",
               words=("solid_spheroid",)),
    "Iz": _pos("kg m^2", "moment of inertia, or 'solid_spheroid' (0.2 m (a^2 + b^2))",
               words=("solid_spheroid",)),
    "Ixy": _num("kg m^2", "signed product of inertia (tensor entry is -Ixy)"),
    "Iyz": _num("kg m^2", "signed product of inertia (tensor entry is -Iyz)"),
    "Ixz": _num("kg m^2", "signed product of inertia (tensor entry is -Ixz)"),
    "inertia_about": _choice("CO", "CG", doc="point the inertia tensor is given about"),
}

_ACTUATORS = {
    "inputs": _Field("list", doc="actuator names in input order"),
    "fin_limit_deg": _pos("deg", "fin deflection limit (exposed, not applied in the model)"),
    "shaft_limit_rpm": _pos("rpm", "shaft speed limit (exposed, not applied in the model)"),
}

_FORMS: dict[str, dict[str, dict[str, _Field]]] = {
    "hydrodynamics": {
        "healey_lienard": {
            "form": _choice("healey_lienard", "fossen_mcd"),
            "added_mass": _Field("table", doc="prime acceleration derivatives, e.g. Xudot = -7.6e-3"),
            "coefficients": _Field("table", doc="prime coefficients {value, term, scale}"),
        },
        "fossen_mcd": {
            "form": _choice("healey_lienard", "fossen_mcd"),
            "added_mass": _choice("prolate_spheroid", doc="added mass from Lamb's k-factors"),
            "roll_added_inertia_factor": _nonneg("-", "M_A44 = factor * Ix(CG)"),
            "munk_moment_zeroed": _Field("list", doc="1-based (row, column) entries of C_A set to 0"),
            "T_surge": _pos("s", "D11 = M11 / T_surge"),
            "T_sway": _pos("s", "D22 = M22 / T_sway"),
            "T_heave": _pos("s", "D33 = M33 / T_heave"),
            "T_yaw": _pos("s", "D66 = M66 / T_yaw"),
            "zeta_roll": _nonneg("-", "D44 = 2 zeta_roll omega_roll M44"),
            "zeta_pitch": _nonneg("-", "D55 = 2 zeta_pitch omega_pitch M55"),
            "damping_fade": _nonneg("s/m", "D11, D22 times exp(-damping_fade * U_r)"),
            "lift_area_factor": _pos("-", "hull lift area S = factor * L * D"),
            "drag_cd0_factor": _nonneg("-", "CD_0 = factor * pi * b^2 / S"),
            "oswald": _pos("-", "Oswald efficiency e in CD = CD_0 + CL^2/(pi e AR)"),
        },
    },
    "crossflow": {
        "healey_block": {
            "form": _choice("healey_block", "hoerner", "none"),
            "n_stations": _Field("count", doc="strip stations over [-L/2, L/2], both ends"),
            "C_dy": _nonneg("-", "sway cross-flow drag coefficient"),
            "C_dz": _nonneg("-", "heave cross-flow drag coefficient"),
            "H_x": _nonneg("m", "average height used with C_dy"),
            "B_x": _nonneg("m", "average width used with C_dz"),
            "speed_regulariser": _nonneg("m/s", "added to the local cross-flow speed"),
        },
        "hoerner": {
            "form": _choice("healey_block", "hoerner", "none"),
            "n_stations": _Field("count", doc="strip stations over [-L/2, L/2], both ends"),
            "C_d2D": _nonneg("-", "2-D cross-flow drag coefficient (Hoerner)"),
        },
        "none": {"form": _choice("healey_block", "hoerner", "none")},
    },
    "propulsion": {
        "healey_eta": {
            "form": _choice("healey_eta", "wageningen"),
            "C_d0": _num("-", "X_prop = r2 u_r^2 C_d0 (eta|eta| - 1)"),
            "eta_gain": _num("s/rad m/s", "eta = eta_gain * n / (u + u_regulariser), n in rad/s"),
            "thrust_coefficient": _num("-", "Ct = thrust_coefficient * L^2 * eta|eta| / 2"),
            "u_regulariser": _nonneg("m/s", "added to u in eta and sign(u)"),
            "eps_regulariser": _nonneg("-", "added to the denominator of eps"),
            "Kprop": _num("-", "roll: r3 Kprop u_r^2"),
            "Nprop": _num("-", "yaw: r3 Nprop u_r^2"),
        },
        "wageningen": {
            "form": _choice("healey_eta", "wageningen"),
            "diameter": _pos("m", "propeller diameter D_p"),
            "thrust_deduction": _nonneg("-", "surge force (1 - t) X_prop"),
            "wake_factor": _nonneg("-", "V_a = wake_factor * U (absolute speed)"),
            "Ja_max": _pos("-", "advance ratio at zero thrust slope end"),
            "KT_0": _num("-", "thrust coefficient at J = 0"),
            "KQ_0": _num("-", "torque coefficient at J = 0"),
            "KT_max": _num("-", "thrust coefficient at Ja_max"),
            "KQ_max": _num("-", "torque coefficient at Ja_max"),
            "roll_torque_factor": _num("-", "roll moment = factor * K_prop"),
        },
    },
    "control_surfaces": {
        "polynomial": {"form": _choice("polynomial", "lift_fins")},
        "lift_fins": {
            "form": _choice("polynomial", "lift_fins"),
            "fin_area": _pos("m^2", "area of one fin"),
            "fins_per_pair": _pos("-", "A_r = A_s = fins_per_pair * fin_area"),
            "CL_delta_r": _num("1/rad", "rudder lift slope"),
            "CL_delta_s": _num("1/rad", "stern-plane lift slope"),
            "x_rudder_over_length": _num("-", "rudder x position / L"),
            "x_stern_over_length": _num("-", "stern-plane x position / L"),
        },
    },
}

_TOP = {
    "schema_version": _Field("count"),
    "name": _Field("text"),
    "description": _Field("text"),
    "source": _Field("text"),
    "physical": _Field("table"),
    "actuators": _Field("table"),
    "hydrodynamics": _Field("table"),
    "crossflow": _Field("table"),
    "propulsion": _Field("table"),
    "control_surfaces": _Field("table"),
}

#: The keys each section holds: ``SCHEMA[section]`` or, for a section with a
#: ``form``, ``SCHEMA[section][form]``.
SCHEMA: Mapping[str, Any] = MappingProxyType({
    "top": _TOP, "physical": _PHYSICAL, "actuators": _ACTUATORS, **_FORMS,
})

_FIN_INPUTS = {
    "polynomial": (("delta_r", "delta_s", "delta_bp", "delta_bs", "n_rpm"), ("delta_r", "delta_s", "n_rpm")),
    "lift_fins": (("delta_r", "delta_s", "n_rpm"),),
}


# --------------------------------------------------------------------------------------
# locating files
# --------------------------------------------------------------------------------------
def models_directory() -> Path:
    """The directory holding the shipped vehicle files.

    Looked up in this order: ``$AUV_SYMBOLIC_MODELS``; ``auv_symbolic/models/``
    inside the installed package (package data of a wheel); ``models/`` next
    to the package directory (a source checkout or an editable install).
    """
    env = os.environ.get("AUV_SYMBOLIC_MODELS")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent
    for candidate in (here / "models", here.parent / "models"):
        if candidate.is_dir() and any(candidate.glob("*.toml")):
            return candidate
    return here.parent / "models"


def available_vehicles() -> tuple[str, ...]:
    """Names of the vehicle files under :func:`models_directory` (no suffix), sorted."""
    directory = models_directory()
    if not directory.is_dir():
        return ()
    return tuple(sorted(p.stem for p in directory.glob("*.toml")))


def _resolve(name_or_path: str | os.PathLike) -> Path:
    text = os.fspath(name_or_path)
    path = Path(text)
    looks_like_path = path.suffix == ".toml" or os.sep in text or (os.altsep and os.altsep in text)
    if looks_like_path:
        if not path.is_file():
            raise ModelFileError(
                f"vehicle file {text!r} not found. Fix: give an existing .toml path, or one of the "
                f"vehicle names {', '.join(available_vehicles()) or '(none found)'}.")
        return path
    candidate = models_directory() / f"{text}.toml"
    if candidate.is_file():
        return candidate
    names = available_vehicles()
    close = difflib.get_close_matches(text, names, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise UnknownVehicleError(
        f"unknown vehicle {text!r} (no file {str(candidate)!r}).{hint} Available vehicles: "
        f"{', '.join(names) or '(none)'}; or give a path to a .toml file.")


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
class _Checker:
    """Validates the nested dictionary of one file; errors name the file and the key."""

    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, problem: str, fix: str) -> ModelFileError:
        return ModelFileError(f"{self.where}: key {key!r}: {problem}. Fix: {fix}.")

    def keys(self, table: Mapping[str, Any], schema: Mapping[str, _Field], prefix: str,
             extra_ok: Callable[[str], bool] = lambda k: False) -> None:
        for key in table:
            if key not in schema and not extra_ok(key):
                close = difflib.get_close_matches(key, list(schema), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise self.fail(prefix + key, "unknown key",
                                f"{hint}valid keys here: {', '.join(schema)}")
        for key, spec in schema.items():
            if key not in table:
                if spec.required:
                    raise self.fail(prefix + key, "missing key",
                                    f"add `{key} = ...`" + (f" ({spec.doc}, {spec.unit})" if spec.doc else ""))
                continue
            self.value(prefix + key, table[key], spec)

    def value(self, key: str, value: Any, spec: _Field) -> None:
        kind = spec.kind
        if kind in ("number", "positive", "nonnegative"):
            if isinstance(value, str) and value in spec.choices:
                return
            words = f" or one of {', '.join(map(repr, spec.choices))}" if spec.choices else ""
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(key, f"expected a number{words}, got {type(value).__name__} {value!r}",
                                f"write a number in {spec.unit or 'SI units'}{words}, without quotes")
            if not math.isfinite(value):
                raise self.fail(key, f"value {value!r} is not finite",
                                f"give a finite number in {spec.unit or 'SI units'}")
            if kind == "positive" and not value > 0:
                raise self.fail(key, f"value {value!r} must be positive",
                                f"give a positive {spec.doc or 'number'} in {spec.unit}")
            if kind == "nonnegative" and value < 0:
                raise self.fail(key, f"value {value!r} must not be negative",
                                f"give a number >= 0 in {spec.unit or 'SI units'}")
        elif kind == "count":
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise self.fail(key, f"expected a positive integer, got {value!r}", "write e.g. 11")
        elif kind == "text":
            if not isinstance(value, str):
                raise self.fail(key, f"expected a string, got {value!r}", 'write it in quotes, "..."')
        elif kind == "choice":
            if value not in spec.choices:
                close = difflib.get_close_matches(str(value), spec.choices, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise self.fail(key, f"invalid value {value!r}",
                                f"{hint}choose one of {', '.join(map(repr, spec.choices))}")
        elif kind == "table":
            if not isinstance(value, Mapping):
                raise self.fail(key, f"expected a table, got {value!r}", f"write it as a [{key}] section")
        elif kind == "list":
            if not isinstance(value, (list, tuple)):
                raise self.fail(key, f"expected a list, got {value!r}", "write it as [ ..., ... ]")


def _validate(data: Mapping[str, Any], where: str) -> None:
    chk = _Checker(where)
    chk.keys(data, _TOP, "")
    if data["schema_version"] != 1:
        raise chk.fail("schema_version", f"unsupported version {data['schema_version']!r}", "use 1")
    phys = data["physical"]
    chk.keys(phys, _PHYSICAL, "physical.")
    if phys["hull"] != "prolate_spheroid":
        for key in ("mass", "Ix", "Iy", "Iz"):
            if isinstance(phys[key], str):
                raise chk.fail(f"physical.{key}", f"{phys[key]!r} needs hull = 'prolate_spheroid'",
                               "give a number, or set physical.hull = 'prolate_spheroid'")
    if phys["hull"] == "prolate_spheroid" and "diameter" not in phys:
        raise chk.fail("physical.diameter", "missing key (a prolate spheroid hull needs it)",
                       "add `diameter = ...` in m")
    for section in ("hydrodynamics", "crossflow", "propulsion", "control_surfaces"):
        table = data[section]
        forms = _FORMS[section]
        form = table.get("form")
        if not isinstance(form, str) or form not in forms:
            chk.value(f"{section}.form", form, _choice(*forms))
        chk.keys(table, forms[form], f"{section}.")
    hyd = data["hydrodynamics"]
    if hyd["form"] == "healey_lienard":
        _validate_added_mass(chk, hyd["added_mass"])
        _validate_coefficients(chk, hyd["coefficients"])
    else:
        for i, entry in enumerate(hyd["munk_moment_zeroed"]):
            if (not isinstance(entry, (list, tuple)) or len(entry) != 2
                    or not all(isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= 6 for k in entry)):
                raise chk.fail(f"hydrodynamics.munk_moment_zeroed[{i}]", f"invalid entry {entry!r}",
                               "give [row, column] with 1-based indices 1..6")
    act = data["actuators"]
    chk.keys(act, _ACTUATORS, "actuators.")
    allowed = _FIN_INPUTS[data["control_surfaces"]["form"]]
    if tuple(act["inputs"]) not in allowed:
        raise chk.fail("actuators.inputs", f"invalid input list {list(act['inputs'])!r}",
                       "use one of " + "; ".join(str(list(a)) for a in allowed))
    if hyd["form"] == "healey_lienard":
        factors = {f for c in hyd["coefficients"].values() for f in term_factors(c["term"])}
        if "delta_b" in factors and "delta_bp" not in act["inputs"]:
            raise chk.fail("actuators.inputs", "bow-plane terms (delta_b) but no bow-plane inputs",
                           "add 'delta_bp', 'delta_bs' to the inputs")
        if "eps" in factors and data["propulsion"]["form"] != "healey_eta":
            raise chk.fail("propulsion.form", "coefficient rows use eps, the Healey propeller factor",
                           "use propulsion.form = 'healey_eta', or drop the eps rows")
    elif data["control_surfaces"]["form"] == "polynomial":
        raise chk.fail("control_surfaces.form", "'polynomial' fins are rows of healey_lienard hydrodynamics; "
                       "with fossen_mcd they would exert no force", "use control_surfaces.form = 'lift_fins'")
    if data["propulsion"]["form"] == "healey_eta" and hyd["form"] != "healey_lienard":
        raise chk.fail("propulsion.form", "'healey_eta' needs hydrodynamics.form = 'healey_lienard'",
                       "use propulsion.form = 'wageningen'")
    if data["crossflow"]["form"] == "hoerner" and "diameter" not in phys:
        raise chk.fail("physical.diameter", "missing key (the Hoerner cross-flow needs it)",
                       "add `diameter = ...` in m")
    if data["crossflow"]["form"] != "none" and data["crossflow"]["n_stations"] < 2:
        raise chk.fail("crossflow.n_stations", "must be at least 2", "use e.g. 11 or 21")
    if hyd["form"] == "fossen_mcd" and phys["hull"] != "prolate_spheroid":
        raise chk.fail("physical.hull", "fossen_mcd computes its added mass and lift from a spheroid hull",
                       "set physical.hull = 'prolate_spheroid' (with its diameter)")


def _validate_added_mass(chk: _Checker, table: Mapping[str, Any]) -> None:
    valid = [f"{e}{a}dot" for e in _EQUATIONS for a in _ACCELERATIONS]
    for key, value in table.items():
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise chk.fail(f"hydrodynamics.added_mass.{key}", "unknown acceleration derivative",
                           f"{hint}names are <X|Y|Z|K|M|N><u|v|w|p|q|r>dot, e.g. Xudot")
        chk.value(f"hydrodynamics.added_mass.{key}", value, _num())
    for e, a in zip(_EQUATIONS, _ACCELERATIONS):
        if f"{e}{a}dot" not in table:
            raise chk.fail(f"hydrodynamics.added_mass.{e}{a}dot", "missing key",
                           f"add the diagonal added-mass derivative `{e}{a}dot = ...`")


_COEF_SCHEMA = {"value": _num(), "term": _Field("text"), "scale": _Field("count", doc="k of r_k = rho/2 L^k")}
#: r_k = rho/2 L^k exists for these k (prime_scales)
_SCALES = range(1, 6)


def _validate_coefficients(chk: _Checker, table: Mapping[str, Any]) -> None:
    for name, entry in table.items():
        key = f"hydrodynamics.coefficients.{name}"
        if not name or name[0] not in _EQUATIONS:
            raise chk.fail(key, "a coefficient name must start with its equation letter",
                           "rename it X..., Y..., Z..., K..., M... or N...")
        if not isinstance(entry, Mapping):
            raise chk.fail(key, f"expected an inline table, got {entry!r}",
                           '{ value = ..., term = "u_r*v_r", scale = 2 }')
        chk.keys(entry, _COEF_SCHEMA, key + ".")
        if entry["scale"] not in _SCALES:
            raise chk.fail(key + ".scale", f"r_k exists for k = 1..5, got {entry['scale']!r}",
                           "use the power of L of the prime coefficient (2 to 5)")
        for factor in term_factors(entry["term"]):
            if factor not in POLYNOMIAL_FACTORS:
                close = difflib.get_close_matches(factor, POLYNOMIAL_FACTORS, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise chk.fail(key + ".term", f"unknown factor {factor!r}",
                               f"{hint}factors: {', '.join(POLYNOMIAL_FACTORS)}, joined by '*'")


# --------------------------------------------------------------------------------------
# immutable nested data
# --------------------------------------------------------------------------------------
def _freeze(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return MappingProxyType({k: _freeze(v) for k, v in obj.items()})
    if isinstance(obj, (list, tuple)):
        return tuple(_freeze(v) for v in obj)
    return obj


def _thaw(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {k: _thaw(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return [_thaw(v) for v in obj]
    return copy.copy(obj)


@dataclass(frozen=True, eq=False)
class Vehicle:
    """A validated, immutable vehicle description.

    Attributes
    ----------
    name : str
        Vehicle name (the file's ``name`` key).
    data : mapping
        The whole file as read-only nested mappings and tuples.
    path : str
        The file it was read from (a copy made by :meth:`with_parameters` keeps it).
    changes : mapping
        Parameters changed by :meth:`with_parameters` since loading.

    Examples
    --------
    >>> v = load_vehicle("remus100")
    >>> round(v.derived["mass"], 6)
    31.029385
    """

    name: str
    data: Mapping[str, Any]
    path: str = ""
    changes: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", _freeze(self.data))
        object.__setattr__(self, "changes", MappingProxyType(dict(self.changes)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: str = "<dict>",
                  changes: Mapping[str, Any] | None = None, where: str | None = None) -> "Vehicle":
        """Validate ``data`` (the parsed TOML) and return the vehicle.

        ``where`` names the origin in error messages (default: ``path``).
        """
        where = where or path
        if not isinstance(data, Mapping):
            raise ModelFileError(f"{where}: expected a table of sections, got {type(data).__name__}")
        _validate(data, where)
        _derived(data, where)  # derived quantities now, so their errors surface at load
        return cls(name=data["name"], data=data, path=path, changes=changes or {})

    # ----------------------------------------------------------------------------------
    @property
    def parameters(self) -> Mapping[str, Any]:
        """The top-level physical parameters as written (``rho``, ``g``, ``mass``, ...)."""
        return self.data["physical"]

    @property
    def derived(self) -> Mapping[str, float]:
        """Numbers computed from the file: mass, weight W, buoyancy B, the inertia
        tensor about the CO, hull semi-axes (all SI)."""
        return _derived(self.data, self.path)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(self.data["actuators"]["inputs"])

    def section(self, name: str) -> Mapping[str, Any]:
        """One section of the file (read-only)."""
        return self.data[name]

    def fingerprint(self) -> str:
        """Hex digest of the canonical parameter set (two equal vehicles share it;
        ``rho=1025`` and ``rho=1025.0`` are the same)."""
        text = json.dumps(_canonical(self.data), sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(text.encode()).hexdigest()

    def __reduce__(self):
        # MappingProxyType does not pickle: rebuild from plain data (process pools, caches)
        return (_rebuild_vehicle, (self.to_dict(), self.path, dict(self.changes)))

    def with_parameters(self, **changes: Any) -> "Vehicle":
        """A validated copy with some parameters changed.

        Parameters
        ----------
        **changes
            Top-level physical parameters by name (``rho`` kg/m^3, ``g`` m/s^2,
            ``mass`` kg, ``buoyancy`` N, ``length`` m, ``z_g`` m, ``Ix`` kg m^2, ...),
            or any other value by its dotted path, e.g.
            ``**{"propulsion.roll_torque_factor": 0.0}`` or
            ``**{"hydrodynamics.coefficients.Zq.value": -0.14}``.

        Raises
        ------
        ModelFileError
            For an unknown name (with a did-you-mean) or an invalid value.

        Examples
        --------
        >>> heavy = load_vehicle("nps_auv2").with_parameters(mass=5500.0)
        """
        data = _thaw(self.data)
        where = f"{self.path or self.name} (with_parameters)"
        for key, value in changes.items():
            parts = key.split(".") if "." in key else ["physical", key]
            table = data
            for depth, part in enumerate(parts[:-1]):
                if not isinstance(table, dict) or part not in table:
                    raise self._unknown(where, key, table if isinstance(table, dict) else {}, parts[:depth])
                table = table[part]
            if not isinstance(table, dict) or (parts[-1] not in table and not self._may_add(parts)):
                raise self._unknown(where, key, table if isinstance(table, dict) else {}, parts[:-1])
            if hasattr(value, "item") and callable(value.item):  # numpy scalar
                value = value.item()
            table[parts[-1]] = value
        merged = {**self.changes, **changes}
        return Vehicle.from_dict(data, path=self.path, changes=merged, where=where)

    @staticmethod
    def _may_add(parts: list[str]) -> bool:
        # optional keys may be added: physical.diameter
        return parts[0] == "physical" and len(parts) == 2 and parts[1] in _PHYSICAL

    @staticmethod
    def _unknown(where: str, key: str, table: Mapping[str, Any], prefix: list[str]) -> ModelFileError:
        names = list(table) if prefix else list(_PHYSICAL)
        last = key.split(".")[-1]
        close = difflib.get_close_matches(last, names, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        return ModelFileError(f"{where}: key {key!r}: unknown parameter. Fix: {hint}valid names: "
                              f"{', '.join(names)} (other sections by dotted path, e.g. 'propulsion.C_d0')")

    def to_dict(self) -> dict[str, Any]:
        """The parameter set as plain Python data."""
        return _thaw(self.data)

    def __repr__(self) -> str:
        changed = f", changes={dict(self.changes)!r}" if self.changes else ""
        return f"Vehicle(name={self.name!r}, path={self.path!r}{changed})"


def _rebuild_vehicle(data: dict, path: str, changes: dict) -> Vehicle:
    return Vehicle.from_dict(data, path=path, changes=changes)


def _canonical(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {k: _canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, (int, float)) and not isinstance(obj, bool):
        return float(obj)
    return obj


def _derived(data: Mapping[str, Any], where: str) -> Mapping[str, float]:
    """Mass, weight, buoyancy, semi-axes and the inertia tensor about the CO."""
    p = data["physical"]
    L = float(p["length"])
    out: dict[str, float] = {"length": L, "rho": float(p["rho"]), "g": float(p["g"])}
    if p["hull"] == "prolate_spheroid":
        a, b = L / 2.0, float(p["diameter"]) / 2.0
        if not b < a:
            raise ModelFileError(f"{where}: key 'physical.diameter': a prolate spheroid needs "
                                 f"diameter < length (got {2 * b} >= {L}). Fix: check the two values.")
        out["a"], out["b"] = a, b
    rho = float(p["rho"])
    if p["mass"] == "displacement":
        out["mass"] = 4.0 / 3.0 * math.pi * rho * out["a"] * out["b"] ** 2
    else:
        out["mass"] = float(p["mass"])
    m = out["mass"]
    out["W"] = m * float(p["g"])
    out["B"] = out["W"] if p["buoyancy"] == "neutral" else float(p["buoyancy"])
    for key in ("Ix", "Iy", "Iz"):
        if p[key] == "solid_spheroid":
            a, b = out["a"], out["b"]
            out[key] = 0.4 * m * b ** 2 if key == "Ix" else 0.2 * m * (a ** 2 + b ** 2)
        else:
            out[key] = float(p[key])
    for key in ("x_g", "y_g", "z_g", "x_b", "y_b", "z_b", "Ixy", "Iyz", "Ixz"):
        out[key] = float(p[key])
    if "diameter" in p:
        out["diameter"] = float(p["diameter"])
    return MappingProxyType(out)


def load_vehicle(name_or_path: "str | os.PathLike | Vehicle") -> Vehicle:
    """Read and validate a vehicle file.

    Parameters
    ----------
    name_or_path : str or path-like
        A name of a file under ``models/`` without the suffix (see
        :func:`available_vehicles`), or a path to a ``.toml`` file.

    Returns
    -------
    Vehicle

    Raises
    ------
    UnknownVehicleError
        For a name with no file (the message lists the available vehicles).
    ModelFileError
        For a missing file, invalid TOML, or an invalid parameter.

    Examples
    --------
    >>> load_vehicle("nps_auv2").name
    'nps_auv2'
    """
    if isinstance(name_or_path, Vehicle):
        return name_or_path
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise ModelFileError(f"load_vehicle expects a vehicle name or a path, got {name_or_path!r}. "
                             f"Fix: use one of {', '.join(available_vehicles())} or a .toml path.")
    path = _resolve(name_or_path)
    try:
        with open(path, "rb") as fh:
            data = _toml.load(fh)
    except _toml.TOMLDecodeError as exc:
        raise ModelFileError(f"{path}: invalid TOML: {exc}. Fix: correct the syntax at that line.") from None
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read: {exc.strerror or exc}. Fix: check the file.") from None
    return Vehicle.from_dict(data, path=str(path))
