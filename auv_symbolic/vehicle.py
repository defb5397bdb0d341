"""Vehicle descriptions: TOML files under ``models/``, validated and immutable.

A vehicle file holds numbers only (every one with its source); the physics is
in :mod:`auv_symbolic.dynamics`. The sections of a file and the keys each may
hold are fixed by :data:`SCHEMA` (some sections depend on their ``form``), so a
typo, a missing key, a string where a number belongs, a NaN or a negative
length is reported with the file, the key and the fix before any CasADi
expression is built (:mod:`auv_symbolic.vehicle_schema`). Then the physics
checks of :mod:`auv_symbolic.vehicle_checks` refuse what no vehicle can be:
an indefinite or nearly singular mass matrix M = M_RB + M_A, an impossible
inertia tensor, a non-finite weight, magnitudes out of a plausible range,
signs the forms do not allow. Both run on every load and after every
:meth:`Vehicle.with_parameters`.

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
from typing import Any, Mapping

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as _toml  # type: ignore[no-redef]

from .errors import ModelFileError, UnknownVehicleError
from .vehicle_schema import PHYSICAL, POLYNOMIAL_FACTORS, SCHEMA, field_of, parse_value, validate

__all__ = ["Vehicle", "load_vehicle", "available_vehicles", "models_directory", "SCHEMA",
           "POLYNOMIAL_FACTORS"]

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
        validate(data, where)
        _derived(data, where)  # derived quantities now, so their errors surface at load
        vehicle = cls(name=data["name"], data=data, path=path, changes=changes or {})
        # the physics needs M = M_RB + M_A, defined once in dynamics/ (which imports this module)
        from .vehicle_checks import check_physics

        check_physics(vehicle, where)
        return vehicle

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
            With ``buoyancy = 'neutral'`` in the file, the buoyancy follows a new
            ``mass`` or ``g`` (B = W; a ``UserWarning`` says so): give
            ``buoyancy`` too for a heavy or light vehicle.
            or any other value by its dotted path, e.g.
            ``**{"propulsion.roll_torque_factor": 0.0}`` or
            ``**{"hydrodynamics.coefficients.Zq.value": -0.14}``.

        Raises
        ------
        ModelFileError
            For an unknown name (with a did-you-mean), an invalid value, or a
            parameter set the physics checks refuse; the message names the file
            with ``(with_parameters)``, the key, the value and the fix.

        Examples
        --------
        >>> heavy = load_vehicle("nps_auv2").with_parameters(mass=5500.0, buoyancy=53400.0)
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
        out = Vehicle.from_dict(data, path=self.path, changes=merged, where=where)
        moved = [k for k in ("mass", "g") if k in changes]
        if moved and "buoyancy" not in changes and data.get("physical", {}).get("buoyancy") == "neutral":
            import warnings

            warnings.warn(f"{where}: {' and '.join(moved)} changed with buoyancy = 'neutral', so the buoyancy "
                          f"follows the weight (B = W = {out.derived['W']:.6g} N) and the vehicle stays neutrally "
                          "buoyant. Fix: give buoyancy=<N> as well for a heavy or light vehicle.",
                          UserWarning, stacklevel=2)
        return out

    def parse_parameter(self, key: str, text: str) -> Any:
        """A value given as text (``--set key=value``) read by the kind its key has in :data:`SCHEMA`.

        Numbers become floats (or one of the words the key allows, e.g.
        ``buoyancy=neutral``), counts ints (``crossflow.n_stations=21``), booleans
        bools, strings and choices strings, lists TOML lists. The value is
        validated when passed to :meth:`with_parameters`.

        Raises
        ------
        ModelFileError
            For an unknown key (with a did-you-mean) or a text that is not of the key's kind.

        Examples
        --------
        >>> v = load_vehicle("remus100")
        >>> v.parse_parameter("crossflow.n_stations", "21"), v.parse_parameter("rho", "1025")
        (21, 1025.0)
        """
        spec = field_of(self.data, key)
        parts = key.split(".") if "." in key else ["physical", key]
        table: Any = self.data
        depth = 0
        while depth < len(parts) - 1 and isinstance(table, Mapping) and parts[depth] in table:
            table = table[parts[depth]]
            depth += 1
        is_table = isinstance(table, Mapping) and isinstance(table.get(parts[-1]), Mapping)
        if spec is None and is_table and depth == len(parts) - 1:
            entries = ", ".join(table[parts[-1]])
            raise ModelFileError(f"key {key!r} is a table ({entries}), not a value. Fix: set one entry, e.g. "
                                 f"{key}.{next(iter(table[parts[-1]]), 'entry')}=...")
        if spec is None:
            raise self._unknown(self.path or self.name, key, table if isinstance(table, Mapping) else {},
                                parts[:depth])
        current = table.get(parts[-1]) if isinstance(table, Mapping) and depth == len(parts) - 1 else None
        return parse_value(spec, key, text, example=list(current) if isinstance(current, tuple) else current)

    @staticmethod
    def _may_add(parts: list[str]) -> bool:
        # optional keys may be added: physical.diameter
        return parts[0] == "physical" and len(parts) == 2 and parts[1] in PHYSICAL

    @staticmethod
    def _unknown(where: str, key: str, table: Mapping[str, Any], prefix: list[str]) -> ModelFileError:
        names = list(table) if prefix else list(PHYSICAL)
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
        For a missing file, invalid TOML, an invalid parameter, or a parameter
        set the physics checks refuse (:mod:`auv_symbolic.vehicle_checks`).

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
    except UnicodeDecodeError as exc:
        raise ModelFileError(f"{path}: not UTF-8 text (byte {exc.object[exc.start:exc.start + 1]!r} at offset "
                             f"{exc.start}). Fix: save the vehicle file as UTF-8 (TOML requires it).") from None
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read: {exc.strerror or exc}. Fix: check the file.") from None
    return Vehicle.from_dict(data, path=str(path))
