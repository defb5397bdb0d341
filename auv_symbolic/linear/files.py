"""Linear models on disk: ``.npz``, ``.json`` and ``.mat``, each with a round trip.

Every format holds the five matrices, tau, the four name lists, the
operating point (as ``OperatingPoint.to_dict()``, and as the vectors
``x_trim``, ``u_trim``, ``w_trim`` with their own names), the position frame,
the ``info`` mapping, and two records that say what each entry is:

* ``roles`` (:data:`ROLES`): the model ``x' = A0 x + A1 x(t - tau) + B u +
  B_disturbance w``, ``y = C x``, one sentence per matrix. In files the
  paper's disturbance matrix ``D`` is named ``B_disturbance``: a MATLAB or
  python-control user reads ``D`` as the feedthrough of ``ss(A, B, C, D)``,
  which this model does not have (``y = C x``). The API keeps ``lin.D``.
* ``axes`` (:data:`AXES`): for each matrix or vector, the name lists of its
  rows and columns (``B_disturbance``: rows ``state_names``, columns
  ``disturbance_names``).

In ``.npz`` the mappings are JSON text (``roles_json``, ``axes_json``,
``info_json``, ``operating_point_json``); in ``.mat`` ``roles`` and ``axes``
are structs (``roles.B_disturbance`` is a string, ``axes.B_disturbance`` a
1x2 cell of the names of its rows and columns) and names are cell arrays.
Files written before (``D``, no roles; the operating point and the position
frame inside ``info``) load to the same model.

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

__all__ = ["save_linear_model", "load_linear_model", "LINEAR_MODEL_SUFFIXES", "ROLES", "AXES", "FILE_NAMES",
           "export_record"]

#: the file types :func:`save_linear_model` writes and :func:`load_linear_model` reads
LINEAR_MODEL_SUFFIXES = (".npz", ".json", ".mat")
_NAME_KEYS = ("state_names", "input_names", "disturbance_names", "output_names")
_MAT_KEYS = ("A0", "A1", "B", "D", "C")
#: the name a matrix has in a file (the disturbance matrix is ``B_disturbance`` there, ``D`` in the API)
FILE_NAMES = {"A0": "A0", "A1": "A1", "B": "B", "D": "B_disturbance", "C": "C"}

#: what each entry of a linear-model file is (the ``roles`` record of every export)
ROLES = {
    "model": "x'(t) = A0 x(t) + A1 x(t - tau) + B u(t) + B_disturbance w(t), y(t) = C x(t), in deviations "
             "from the operating point (no feedthrough: y = C x)",
    "A0": "current-state matrix (1/s): the Jacobian with respect to x(t)",
    "A1": "delayed-state matrix (1/s): the Jacobian with respect to x(t - tau)",
    "B": "control input matrix: the Jacobian with respect to the inputs u",
    "B_disturbance": "disturbance input matrix (the paper's D): the Jacobian with respect to the disturbance w; "
                     "NOT the feedthrough D of ss(A, B, C, D), which is zero here",
    "C": "output matrix, y = C x",
    "tau": "state delay (s) of A1",
    "x_trim": "the operating point's state (SI units, rad) at t = 0, all states of the vehicle",
    "u_trim": "the operating point's inputs (rad, rpm)",
    "w_trim": "the operating point's disturbance (N, N m, m/s)",
}

#: rows and columns of each matrix and vector: the name lists of its axes
AXES = {
    "A0": ("state_names", "state_names"), "A1": ("state_names", "state_names"),
    "B": ("state_names", "input_names"), "B_disturbance": ("state_names", "disturbance_names"),
    "C": ("output_names", "state_names"), "x_trim": ("trim_state_names",),
    "u_trim": ("trim_input_names",), "w_trim": ("trim_disturbance_names",),
}
#: the mappings stored as JSON text in .npz and .mat (key in the file -> to_dict key)
_JSON_KEYS = {"info_json": "info", "operating_point_json": "operating_point"}


def export_record(lin: LinearDelayModel) -> dict[str, Any]:
    """What every export of ``lin`` holds, by the name it has in a file.

    ``lin.to_dict()`` with ``D`` renamed ``B_disturbance``, the ``roles`` and
    ``axes`` records, and, when the model holds an operating point, its vectors
    ``x_trim``, ``u_trim``, ``w_trim`` with ``trim_state_names``,
    ``trim_input_names``, ``trim_disturbance_names`` (the whole vehicle's:
    after ``select`` they are longer than ``state_names``).

    Examples
    --------
    >>> rec = export_record(LinearDelayModel(A0=[[-1.0]], B=[[1.0]], D=[[0.5]]))
    >>> rec["B_disturbance"], rec["axes"]["B_disturbance"]
    ([[0.5]], ['state_names', 'disturbance_names'])
    """
    data = lin.to_dict()
    record: dict[str, Any] = {FILE_NAMES.get(k, k): v for k, v in data.items()}
    op = lin.operating_point
    keys = [k for k in AXES if not k.endswith("_trim") or op is not None]
    record["roles"] = {k: ROLES[k] for k in ("model", "A0", "A1", "B", "B_disturbance", "C", "tau", *keys) if k in ROLES}
    record["axes"] = {k: list(AXES[k]) for k in keys}
    if op is not None:
        record.update(x_trim=np.asarray(op.x).tolist(), u_trim=np.asarray(op.u).tolist(),
                      w_trim=np.asarray(op.w).tolist(), trim_state_names=list(op.state_names),
                      trim_input_names=list(op.input_names), trim_disturbance_names=list(op.disturbance_names))
    return record


_TRIM_NAMES = ("trim_state_names", "trim_input_names", "trim_disturbance_names")


def save_linear_model(lin: LinearDelayModel, path: str | os.PathLike) -> Path:
    """Write ``lin`` atomically; the format follows the suffix (.npz, .json, .mat).

    Every format holds :func:`export_record`: the matrices by their file names
    (``B_disturbance`` for the API's ``D``), the ``roles`` and ``axes``
    records, the names of every axis and the trim vectors with their names.
    Loads back with :func:`load_linear_model` to an equal model (matrices bit
    for bit, the operating point's vectors and condition included).

    Parameters
    ----------
    lin : LinearDelayModel
        The model to write.
    path : str or os.PathLike
        The file; its suffix (``.npz``, ``.json``, ``.mat``) chooses the format.

    Returns
    -------
    pathlib.Path
        The absolute path written.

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
    record = export_record(lin)
    if suffix == ".json":
        return atomic_write_json(path, record)
    texts = {key: json.dumps(to_jsonable(record[field])) for key, field in _JSON_KEYS.items()}
    trims = {k: np.asarray(record[k], dtype=float) for k in ("x_trim", "u_trim", "w_trim") if k in record}
    if suffix == ".npz":
        arrays = {FILE_NAMES[k]: getattr(lin, k) for k in _MAT_KEYS}
        arrays.update({k: np.array(record[k], dtype=str) for k in (*_NAME_KEYS, *_TRIM_NAMES) if k in record})
        texts.update(roles_json=json.dumps(record["roles"]), axes_json=json.dumps(record["axes"]))
        return atomic_save_npz(path, tau=np.float64(lin.tau), position_frame=np.array(lin.position_frame),
                               **{k: np.array(v) for k, v in texts.items()}, **arrays, **trims)
    import io

    import scipy.io

    mdict: dict[str, Any] = {FILE_NAMES[k]: np.asarray(getattr(lin, k)) for k in _MAT_KEYS}
    for k in (*_NAME_KEYS, *_TRIM_NAMES):
        if k in record:
            mdict[k] = _cell(record[k])
    mdict["tau"] = float(lin.tau)
    mdict["position_frame"] = lin.position_frame
    mdict["roles"] = dict(record["roles"])  # a MATLAB struct of strings
    mdict["axes"] = {k: _cell(v).reshape(1, -1) for k, v in record["axes"].items()}  # struct of 1xk cells
    mdict.update(trims)
    mdict.update(texts)
    buffer = io.BytesIO()
    scipy.io.savemat(buffer, mdict, do_compression=True, oned_as="column")
    return atomic_write_bytes(path, buffer.getvalue())


def _cell(names) -> np.ndarray:
    """A list of strings as a MATLAB cell array (an object array for scipy.io.savemat)."""
    cell = np.empty((len(names),), dtype=object)
    cell[:] = list(names)
    return cell


def load_linear_model(path: str | os.PathLike) -> LinearDelayModel:
    """Read a linear model from ``.npz``, ``.json`` or ``.mat``.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npz``, ``.json`` or ``.mat`` file.

    Returns
    -------
    LinearDelayModel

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
    if isinstance(data, dict) and "B_disturbance" in data and "D" not in data:
        data = {**data, "D": data["B_disturbance"]}  # the file name of the API's D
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
        key = FILE_NAMES[k] if FILE_NAMES[k] in z else k  # files written before the roles hold "D"
        arr = np.asarray(z[key], dtype=float)
        data[k] = arr.reshape(shapes[k]) if arr.size == 0 else arr
    data["tau"] = float(np.asarray(z["tau"]).reshape(-1)[0])
    for key, field in _JSON_KEYS.items():
        if key in z:  # files written before the model held its operating point have info_json only
            data[field] = json.loads(str(np.asarray(z[key]).reshape(-1)[0]))
    if "position_frame" in z:
        data["position_frame"] = str(np.asarray(z["position_frame"]).reshape(-1)[0])
    return data
