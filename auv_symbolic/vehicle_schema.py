"""The vehicle-file schema: the sections and keys a file holds, their kinds, and
the checks of types and values (:func:`validate`), with errors naming the
file, the key and the fix; :func:`parse_value` reads a value given as text
(``--set key=value``) by its key's kind.

The physics checks (mass matrix, inertia, magnitudes, signs) follow in
:mod:`auv_symbolic.vehicle_checks`; :mod:`auv_symbolic.vehicle` runs both.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Mapping

from .errors import ModelFileError

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["SCHEMA", "POLYNOMIAL_FACTORS", "FIN_FACTORS", "EQUATION_LETTERS", "ACCELERATION_LETTERS", "Field",
           "term_factors", "validate", "field_of", "parse_value"]

#: Factors a Healey-Lienard polynomial term may multiply (``term = "u_r*q*delta_s"``).
#: ``delta_b`` is the bow-plane sum delta_bp + delta_bs; ``eps`` is the propeller factor.
POLYNOMIAL_FACTORS = ("u_r", "v_r", "w_r", "p", "q", "r", "delta_r", "delta_s", "delta_b", "eps")
#: The equation letters of the six DOFs and the matching acceleration letters (``Xudot`` ...).
EQUATION_LETTERS = "XYZKMN"
ACCELERATION_LETTERS = "uvwpqr"
#: the factors of a polynomial row that make it a fin row (owned by the control-surfaces delay group)
FIN_FACTORS = ("delta_r", "delta_s", "delta_b")
#: most strip stations of the cross-flow integral (200000 took minutes to build; 21 have converged)
MAX_STRIP_STATIONS = 1000


def term_factors(term: str) -> tuple[str, ...]:
    """The factors of a coefficient row's ``term``, e.g. ``"u_r * delta_s"`` -> ``("u_r", "delta_s")``."""
    return tuple(f.strip() for f in term.split("*"))


# --------------------------------------------------------------------------------------
# the schema: one small checker per kind of value
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Field:
    kind: str                       # number | positive | nonnegative | count | text | choice | bool | list
    required: bool = True
    choices: tuple[str, ...] = ()   # for "choice", or the words a number field may also take
    unit: str = ""
    doc: str = ""


def number_field(unit="", doc="", required=True, words=()):
    return Field("number", required, tuple(words), unit, doc)


def positive_field(unit="", doc="", required=True, words=()):
    return Field("positive", required, tuple(words), unit, doc)


def nonnegative_field(unit="", doc="", required=True):
    return Field("nonnegative", required, (), unit, doc)


def choice_field(*choices, doc=""):
    return Field("choice", True, tuple(choices), "", doc)


PHYSICAL = {
    "rho": positive_field("kg/m^3", "water density"),
    "g": positive_field("m/s^2", "gravitational acceleration"),
    "mass": positive_field("kg", "vehicle mass, or 'displacement' (rho times the hull volume)",
                 words=("displacement",)),
    "buoyancy": positive_field("N", "buoyancy force, or 'neutral' (B = W = mass*g)", words=("neutral",)),
    "length": positive_field("m", "hull length L (the prime scaling and the strip stations use it)"),
    "diameter": positive_field("m", "hull diameter D", required=False),
    "hull": choice_field("prolate_spheroid", "unspecified", doc="hull shape used by derived quantities"),
    "x_g": number_field("m", "CG position from the CO, BODY x"),
    "y_g": number_field("m", "CG position from the CO, BODY y"),
    "z_g": number_field("m", "CG position from the CO, BODY z (down)"),
    "x_b": number_field("m", "CB position from the CO, BODY x"),
    "y_b": number_field("m", "CB position from the CO, BODY y"),
    "z_b": number_field("m", "CB position from the CO, BODY z (down)"),
    "Ix": positive_field("kg m^2", "moment of inertia, or 'solid_spheroid' (0.4 m b^2)", words=("solid_spheroid",)),
    "Iy": positive_field("kg m^2", "moment of inertia, or 'solid_spheroid' (0.2 m (a^2 + b^2))",
               words=("solid_spheroid",)),
    "Iz": positive_field("kg m^2", "moment of inertia, or 'solid_spheroid' (0.2 m (a^2 + b^2))",
               words=("solid_spheroid",)),
    "Ixy": number_field("kg m^2", "signed product of inertia (tensor entry is -Ixy)"),
    "Iyz": number_field("kg m^2", "signed product of inertia (tensor entry is -Iyz)"),
    "Ixz": number_field("kg m^2", "signed product of inertia (tensor entry is -Ixz)"),
    "inertia_about": choice_field("CO", "CG", doc="point the inertia tensor is given about"),
}

ACTUATORS = {
    "inputs": Field("list", doc="actuator names in input order"),
    "fin_limit_deg": positive_field("deg", "fin deflection limit (exposed, not applied in the model)"),
    "shaft_limit_rpm": positive_field("rpm", "shaft speed limit (exposed, not applied in the model)"),
}

FORMS: dict[str, dict[str, dict[str, Field]]] = {
    "hydrodynamics": {
        "healey_lienard": {
            "form": choice_field("healey_lienard", "fossen_mcd"),
            "added_mass": Field("table", doc="prime acceleration derivatives, e.g. Xudot = -7.6e-3"),
            "coefficients": Field("table", doc="prime coefficients {value, term, scale}"),
        },
        "fossen_mcd": {
            "form": choice_field("healey_lienard", "fossen_mcd"),
            "added_mass": choice_field("prolate_spheroid", doc="added mass from Lamb's k-factors"),
            "roll_added_inertia_factor": nonnegative_field("-", "M_A44 = factor * Ix(CG)"),
            "munk_moment_zeroed": Field("list", doc="1-based (row, column) entries of C_A set to 0"),
            "T_surge": positive_field("s", "D11 = M11 / T_surge"),
            "T_sway": positive_field("s", "D22 = M22 / T_sway"),
            "T_heave": positive_field("s", "D33 = M33 / T_heave"),
            "T_yaw": positive_field("s", "D66 = M66 / T_yaw"),
            "zeta_roll": nonnegative_field("-", "D44 = 2 zeta_roll omega_roll M44"),
            "zeta_pitch": nonnegative_field("-", "D55 = 2 zeta_pitch omega_pitch M55"),
            "damping_fade": nonnegative_field("s/m", "D11, D22 times exp(-damping_fade * U_r)"),
            "lift_area_factor": positive_field("-", "hull lift area S = factor * L * D"),
            "drag_cd0_factor": nonnegative_field("-", "CD_0 = factor * pi * b^2 / S"),
            "oswald": positive_field("-", "Oswald efficiency e in CD = CD_0 + CL^2/(pi e AR)"),
        },
    },
    "crossflow": {
        "healey_block": {
            "form": choice_field("healey_block", "hoerner", "none"),
            "n_stations": Field("count", doc="strip stations over [-L/2, L/2], both ends"),
            "C_dy": nonnegative_field("-", "sway cross-flow drag coefficient"),
            "C_dz": nonnegative_field("-", "heave cross-flow drag coefficient"),
            "H_x": nonnegative_field("m", "average height used with C_dy"),
            "B_x": nonnegative_field("m", "average width used with C_dz"),
            "speed_regulariser": nonnegative_field("m/s", "added to the local cross-flow speed"),
        },
        "hoerner": {
            "form": choice_field("healey_block", "hoerner", "none"),
            "n_stations": Field("count", doc="strip stations over [-L/2, L/2], both ends"),
            "C_d2D": nonnegative_field("-", "2-D cross-flow drag coefficient (Hoerner)"),
        },
        "none": {"form": choice_field("healey_block", "hoerner", "none")},
    },
    "propulsion": {
        "healey_eta": {
            "form": choice_field("healey_eta", "wageningen"),
            "C_d0": number_field("-", "X_prop = r2 u_r^2 C_d0 (eta|eta| - 1)"),
            "eta_gain": number_field("s/rad m/s", "eta = eta_gain * n / (u + u_regulariser), n in rad/s"),
            "thrust_coefficient": number_field("-", "Ct = thrust_coefficient * L^2 * eta|eta| / 2"),
            "u_regulariser": nonnegative_field("m/s", "added to u in eta and sign(u)"),
            "eps_regulariser": nonnegative_field("-", "added to the denominator of eps"),
            "Kprop": number_field("-", "roll: r3 Kprop u_r^2"),
            "Nprop": number_field("-", "yaw: r3 Nprop u_r^2"),
        },
        "wageningen": {
            "form": choice_field("healey_eta", "wageningen"),
            "diameter": positive_field("m", "propeller diameter D_p"),
            "thrust_deduction": nonnegative_field("-", "surge force (1 - t) X_prop"),
            "wake_factor": nonnegative_field("-", "V_a = wake_factor * U (absolute speed)"),
            "Ja_max": positive_field("-", "advance ratio at zero thrust slope end"),
            "KT_0": number_field("-", "thrust coefficient at J = 0"),
            "KQ_0": number_field("-", "torque coefficient at J = 0"),
            "KT_max": number_field("-", "thrust coefficient at Ja_max"),
            "KQ_max": number_field("-", "torque coefficient at Ja_max"),
            "roll_torque_factor": number_field("-", "roll moment = factor * K_prop"),
        },
    },
    "control_surfaces": {
        "polynomial": {"form": choice_field("polynomial", "lift_fins")},
        "lift_fins": {
            "form": choice_field("polynomial", "lift_fins"),
            "fin_area": positive_field("m^2", "area of one fin"),
            "fins_per_pair": positive_field("-", "A_r = A_s = fins_per_pair * fin_area"),
            "CL_delta_r": number_field("1/rad", "rudder lift slope"),
            "CL_delta_s": number_field("1/rad", "stern-plane lift slope"),
            "x_rudder_over_length": number_field("-", "rudder x position / L"),
            "x_stern_over_length": number_field("-", "stern-plane x position / L"),
        },
    },
}

TOP = {
    "schema_version": Field("count"),
    "name": Field("text"),
    "description": Field("text"),
    "source": Field("text"),
    "physical": Field("table"),
    "actuators": Field("table"),
    "hydrodynamics": Field("table"),
    "crossflow": Field("table"),
    "propulsion": Field("table"),
    "control_surfaces": Field("table"),
}

#: The keys each section holds: ``SCHEMA[section]`` or, for a section with a
#: ``form``, ``SCHEMA[section][form]``.
SCHEMA: Mapping[str, Any] = MappingProxyType({
    "top": TOP, "physical": PHYSICAL, "actuators": ACTUATORS, **FORMS,
})

FIN_INPUTS = {
    "polynomial": (("delta_r", "delta_s", "delta_bp", "delta_bs", "n_rpm"), ("delta_r", "delta_s", "n_rpm")),
    "lift_fins": (("delta_r", "delta_s", "n_rpm"),),
}


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
class Checker:
    """Validates the nested dictionary of one file; errors name the file and the key."""

    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, problem: str, fix: str) -> ModelFileError:
        return ModelFileError(f"{self.where}: key {key!r}: {problem}. Fix: {fix}.")

    def keys(self, table: Mapping[str, Any], schema: Mapping[str, Field], prefix: str,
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

    def value(self, key: str, value: Any, spec: Field) -> None:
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


def validate(data: Mapping[str, Any], where: str) -> None:
    chk = Checker(where)
    chk.keys(data, TOP, "")
    if data["schema_version"] != 1:
        raise chk.fail("schema_version", f"unsupported version {data['schema_version']!r}", "use 1")
    phys = data["physical"]
    chk.keys(phys, PHYSICAL, "physical.")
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
        forms = FORMS[section]
        form = table.get("form")
        if not isinstance(form, str) or form not in forms:
            chk.value(f"{section}.form", form, choice_field(*forms))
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
    chk.keys(act, ACTUATORS, "actuators.")
    allowed = FIN_INPUTS[data["control_surfaces"]["form"]]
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
    if data["crossflow"]["form"] != "none" and data["crossflow"]["n_stations"] > MAX_STRIP_STATIONS:
        raise chk.fail("crossflow.n_stations",
                       f"{data['crossflow']['n_stations']} stations is above the limit of {MAX_STRIP_STATIONS} "
                       "(each adds about 1 ms to building the model and 3 ms to its first linearisation, and "
                       "strip theory has converged long before)",
                       "use e.g. 21, or raise auv_symbolic.vehicle_schema.MAX_STRIP_STATIONS")
    if hyd["form"] == "fossen_mcd" and phys["hull"] != "prolate_spheroid":
        raise chk.fail("physical.hull", "fossen_mcd computes its added mass and lift from a spheroid hull",
                       "set physical.hull = 'prolate_spheroid' (with its diameter)")


def _validate_added_mass(chk: Checker, table: Mapping[str, Any]) -> None:
    valid = [f"{e}{a}dot" for e in EQUATION_LETTERS for a in ACCELERATION_LETTERS]
    for key, value in table.items():
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise chk.fail(f"hydrodynamics.added_mass.{key}", "unknown acceleration derivative",
                           f"{hint}names are <X|Y|Z|K|M|N><u|v|w|p|q|r>dot, e.g. Xudot")
        chk.value(f"hydrodynamics.added_mass.{key}", value, number_field())
    for e, a in zip(EQUATION_LETTERS, ACCELERATION_LETTERS):
        if f"{e}{a}dot" not in table:
            raise chk.fail(f"hydrodynamics.added_mass.{e}{a}dot", "missing key",
                           f"add the diagonal added-mass derivative `{e}{a}dot = ...`")


COEFFICIENT_FIELDS = {"value": number_field(), "term": Field("text"), "scale": Field("count", doc="k of r_k = rho/2 L^k")}
#: r_k = rho/2 L^k exists for these k (prime_scales)
_SCALES = range(1, 6)


def _validate_coefficients(chk: Checker, table: Mapping[str, Any]) -> None:
    for name, entry in table.items():
        key = f"hydrodynamics.coefficients.{name}"
        if not name or name[0] not in EQUATION_LETTERS:
            raise chk.fail(key, "a coefficient name must start with its equation letter",
                           "rename it X..., Y..., Z..., K..., M... or N...")
        if not isinstance(entry, Mapping):
            raise chk.fail(key, f"expected an inline table, got {entry!r}",
                           '{ value = ..., term = "u_r*v_r", scale = 2 }')
        chk.keys(entry, COEFFICIENT_FIELDS, key + ".")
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
# one value given as text (``--set key=value``), read by its key's kind
# --------------------------------------------------------------------------------------
_KIND_WORDS = {"number": "a number", "positive": "a positive number", "nonnegative": "a number >= 0",
               "count": "a whole number", "text": "a string", "choice": "one of its choices", "bool": "true or false",
               "list": "a list", "table": "a table"}


def field_of(data: Mapping[str, Any], key: str) -> Field | None:
    """The schema :class:`Field` of a dotted key in a parsed file, or None if the file has no such key.

    A key without a dot is a ``[physical]`` parameter (as in ``with_parameters``).

    Examples
    --------
    >>> from auv_symbolic import load_vehicle
    >>> field_of(load_vehicle("remus100").data, "crossflow.n_stations").kind
    'count'
    """
    parts = key.split(".") if "." in key else ["physical", key]
    section, rest = parts[0], parts[1:]
    if section in ("physical", "actuators") and len(rest) == 1:
        return (PHYSICAL if section == "physical" else ACTUATORS).get(rest[0])
    if section not in FORMS or not rest or not isinstance(data.get(section), Mapping):
        return None
    form = data[section].get("form")
    if rest == ["form"]:
        return choice_field(*FORMS[section])
    fields = FORMS[section].get(form, {})
    if len(rest) == 1:
        return fields.get(rest[0])
    if section == "hydrodynamics" and form == "healey_lienard":
        if rest[0] == "added_mass" and len(rest) == 2:
            return number_field()
        if rest[0] == "coefficients" and len(rest) == 3:
            return COEFFICIENT_FIELDS.get(rest[2])
    return None


def parse_value(spec: Field, key: str, text: str, example: Any = None) -> Any:
    """``text`` as the value a key of kind ``spec.kind`` holds (float, int, bool, str or list).

    Raises
    ------
    ModelFileError
        Naming the key, its kind and the text, with an example of the right form
        (``example``, e.g. the key's current value, when given).

    Examples
    --------
    >>> parse_value(Field("count"), "crossflow.n_stations", "21")
    21
    >>> parse_value(number_field("kg/m^3"), "rho", "1025")
    1025.0
    """
    text = text.strip()
    kind = spec.kind

    def wrong(fallback: str) -> ModelFileError:
        shown = fallback if example is None or isinstance(example, (dict, Mapping)) else \
            (f"'{example}'" if isinstance(example, str) and kind == "list" else str(example))
        unit = f" in {spec.unit}" if spec.unit and spec.unit != "-" else ""
        words = f" or one of {', '.join(map(repr, spec.choices))}" if spec.choices and kind != "choice" else ""
        return ModelFileError(f"key {key!r} takes {_KIND_WORDS.get(kind, kind)}{unit}{words}, got {text!r}. "
                              f"Fix: e.g. {key}={shown}")

    if kind in ("number", "positive", "nonnegative"):
        if text in spec.choices:
            return text
        try:
            return float(text)
        except ValueError:
            raise wrong("1.5") from None
    if kind == "count":
        if not text.lstrip("+").isdigit():
            raise wrong("21")
        return int(text)
    if kind == "bool":
        lowered = text.lower()
        if lowered not in ("true", "false", "1", "0", "yes", "no"):
            raise wrong("true")
        return lowered in ("true", "1", "yes")
    if kind in ("text", "choice"):
        if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
            text = text[1:-1]
        return text
    if kind == "list":
        try:
            value = _toml.loads(f"v = {text}")["v"]
        except _toml.TOMLDecodeError:
            value = None
        if not isinstance(value, list):
            raise wrong("'[\"delta_r\", \"delta_s\", \"n_rpm\"]'")
        return value
    raise ModelFileError(f"key {key!r} is a table, not a value. Fix: set its entries one by one, e.g. "
                         f"{key}.<entry>=<value>")
