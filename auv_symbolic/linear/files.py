"""Linear models on disk: ``.npz``, ``.json`` and ``.mat``, each with a round trip.

Every format holds the five matrices, tau, the four name lists, the
operating point (as ``OperatingPoint.to_dict()``), the position frame and the
``info`` mapping; the two mappings as JSON text in ``.npz`` and ``.mat``.
Files written before the model held its operating point (the operating point
and the position frame inside ``info``) load to the same model.

This module needs numpy, json and (for ``.mat``) scipy.io, never CasADi: a
tool that only reads linear models does not build vehicle models.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ArgumentValueError, AuvSymbolicError, ModelFileError, NameSelectionError, ShapeError
from ..io import atomic_save_npz, atomic_write_bytes, atomic_write_json, to_jsonable
from .model import LinearDelayModel

__all__ = ["save_linear_model", "load_linear_model", "LINEAR_MODEL_SUFFIXES"]

#: the file types :func:`save_linear_model` writes and :func:`load_linear_model` reads
LINEAR_MODEL_SUFFIXES = (".npz", ".json", ".mat")
_NAME_KEYS = ("state_names", "input_names", "disturbance_names", "output_names")
_MAT_KEYS = ("A0", "A1", "B", "D", "C")
#: the mappings stored as JSON text in .npz and .mat (key in the file -> to_dict key)
_JSON_KEYS = {"info_json": "info", "operating_point_json": "operating_point"}


def save_linear_model(lin: LinearDelayModel, path: str | os.PathLike) -> Path:
    """Write ``lin`` atomically; the format follows the suffix (.npz, .json, .mat).

    Loads back with :func:`load_linear_model` to an equal model (matrices bit
    for bit, the operating point's vectors and condition included).

    Raises
    ------
    ArgumentValueError
        An unknown suffix.

    Examples
    --------
    >>> save_linear_model(lin, "out/linear.mat")           # doctest: +SKIP
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in LINEAR_MODEL_SUFFIXES:
        raise ArgumentValueError(f"unknown linear-model file type {suffix!r} for {str(path)!r}; "
                                 "use .npz, .json or .mat")
    data = lin.to_dict()
    if suffix == ".json":
        return atomic_write_json(path, data)
    texts = {key: json.dumps(to_jsonable(data[field])) for key, field in _JSON_KEYS.items()}
    if suffix == ".npz":
        arrays = {k: getattr(lin, k) for k in _MAT_KEYS}
        arrays.update({k: np.array(list(getattr(lin, k)), dtype=str) for k in _NAME_KEYS})
        return atomic_save_npz(path, tau=np.float64(lin.tau), position_frame=np.array(lin.position_frame),
                               **{k: np.array(v) for k, v in texts.items()}, **arrays)
    import io

    import scipy.io

    mdict: dict[str, Any] = {k: np.asarray(getattr(lin, k)) for k in _MAT_KEYS}
    for k in _NAME_KEYS:
        cell = np.empty((len(getattr(lin, k)),), dtype=object)
        cell[:] = list(getattr(lin, k))
        mdict[k] = cell
    mdict["tau"] = float(lin.tau)
    mdict["position_frame"] = lin.position_frame
    mdict.update(texts)
    buffer = io.BytesIO()
    scipy.io.savemat(buffer, mdict, do_compression=True, oned_as="column")
    return atomic_write_bytes(path, buffer.getvalue())


def load_linear_model(path: str | os.PathLike) -> LinearDelayModel:
    """Read a linear model from ``.npz``, ``.json`` or ``.mat``.

    Reads what :func:`save_linear_model` writes (and wrote before the model
    held its operating point), and also the plain ``LinearDelayModel.to_dict()``
    layout as ``.json`` or ``.npz`` (names as string arrays, ``info`` and
    ``operating_point`` as JSON text under their own keys or ``info_json``,
    ``operating_point_json``), optionally under a
    ``linear_model``, ``model`` or ``lin`` key.

    Raises
    ------
    ModelFileError
        A missing file, an unknown suffix, unreadable content or missing keys.
    ShapeError
        Matrices of inconsistent shapes.

    Examples
    --------
    >>> lin = load_linear_model("out/linear.npz")          # doctest: +SKIP
    >>> lin.operating_point.condition                      # doctest: +SKIP
    StraightLevel(speed=1.5, depth=0.0, heading=0.0)
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ModelFileError(f"linear model file {str(path)!r} does not exist; write one with "
                             "`auv-symbolic linearise --out DIR`")
    try:
        if suffix == ".json":
            data: Any = json.loads(path.read_text(encoding="utf-8"))
        elif suffix == ".npz":
            data = _npz_fields(path)
        elif suffix == ".mat":
            data = _mat_fields(path)
        else:
            raise ModelFileError(f"{str(path)!r}: unknown suffix {suffix!r}; expected .npz, .json or .mat")
    except RecursionError:
        raise ModelFileError(f"cannot read linear model from {str(path)!r}: nested too deeply to be a linear "
                             "model (JSON arrays inside arrays, thousands deep)") from None
    except (KeyError, ValueError, OSError, IndexError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        if isinstance(exc, (ModelFileError, ShapeError, NameSelectionError)):
            raise
        what = f"no entry {exc}" if isinstance(exc, KeyError) else (str(exc) or type(exc).__name__)
        raise ModelFileError(f"cannot read linear model from {str(path)!r}: {what}. Write one with "
                             "save_linear_model or `auv-symbolic linearise --out DIR`.") from None
    for wrapper in ("linear_model", "model", "lin"):
        if isinstance(data, dict) and "A0" not in data and isinstance(data.get(wrapper), dict):
            data = data[wrapper]
    if not isinstance(data, dict) or "A0" not in data or "B" not in data:
        raise ModelFileError(f"{str(path)!r} holds no linear model (keys A0, B, ... of LinearDelayModel.to_dict)")
    if not isinstance(data.get("info", {}), dict):
        data = {**data, "info": {}}
    try:
        return LinearDelayModel.from_dict(data)
    except AuvSymbolicError as exc:  # a bad entry: the same error, naming the file
        raise type(exc)(f"{str(path)!r}: {exc}") from None
    except (TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
        raise ModelFileError(f"{str(path)!r} holds a malformed linear model ({type(exc).__name__}: {exc}); "
                             "write one with save_linear_model or `auv-symbolic linearise --out DIR`.") from None


def _json_text(value: np.ndarray) -> Any:
    text = str(value)
    return json.loads(text) if text else None


def _npz_fields(path: Path) -> dict[str, Any]:
    """An ``.npz`` as ``to_dict()`` fields: string arrays become names, JSON text the mappings."""
    data: dict[str, Any] = {}
    with open(path, "rb") as handle:
        magic = handle.read(6)
    if magic.startswith(b"\x93NUMPY"):
        raise ModelFileError(f"{str(path)!r} is a single numpy array (.npy), not an .npz archive of the "
                             "matrices and names; write the model with save_linear_model or "
                             "`auv-symbolic linearise --out DIR`.")
    if not magic.startswith(b"PK\x03\x04"):  # numpy would guess a pickle and advise unpickling it
        raise ModelFileError(f"{str(path)!r} is not an .npz archive (no zip header; it starts with "
                             f"{magic[:4]!r}); write the model with save_linear_model or "
                             "`auv-symbolic linearise --out DIR`.")
    with np.load(path, allow_pickle=False) as z:
        for key in z.files:
            try:
                value = z[key]
            except ValueError:  # an object array: numpy's message advises pickling
                raise ModelFileError(f"{str(path)!r}: entry {key!r} holds Python objects, not numbers or "
                                     "names; a linear model's .npz holds numeric arrays and strings only.") from None
            data[key] = [str(v) for v in value.tolist()] if value.dtype.kind in "US" and value.ndim else value
    # save_linear_model writes info_json and operating_point_json; a plain to_dict() dump, the
    # mappings as JSON text under their own keys
    for key, field in (*_JSON_KEYS.items(), ("info", "info"), ("operating_point", "operating_point")):
        if key in data and isinstance(data[key], np.ndarray) and data[key].dtype.kind in "US":
            data[field] = _json_text(data.pop(key))
    if "tau" in data:
        data["tau"] = float(data["tau"])
    if isinstance(data.get("position_frame"), np.ndarray):
        data["position_frame"] = str(data["position_frame"])
    return data


def _mat_fields(path: Path) -> dict[str, Any]:
    """A ``.mat`` written by :func:`save_linear_model` as ``to_dict()`` fields (MATLAB keeps no empty shapes)."""
    import scipy.io

    z = scipy.io.loadmat(path, squeeze_me=False, chars_as_strings=True)
    data: dict[str, Any] = {}
    for k in _NAME_KEYS:
        cell = z[k]
        data[k] = [str(np.asarray(e).reshape(-1)[0]) for e in cell.reshape(-1)] if cell.size else []
    n = len(data["state_names"])
    shapes = {"A0": (n, n), "A1": (n, n), "B": (n, len(data["input_names"])),
              "D": (n, len(data["disturbance_names"])), "C": (len(data["output_names"]), n)}
    for k in _MAT_KEYS:
        arr = np.asarray(z[k], dtype=float)
        data[k] = arr.reshape(shapes[k]) if arr.size == 0 else arr
    data["tau"] = float(np.asarray(z["tau"]).reshape(-1)[0])
    for key, field in _JSON_KEYS.items():
        if key in z:  # files written before the model held its operating point have info_json only
            data[field] = json.loads(str(np.asarray(z[key]).reshape(-1)[0]))
    if "position_frame" in z:
        data["position_frame"] = str(np.asarray(z["position_frame"]).reshape(-1)[0])
    return data
