"""A designed law on disk: what ``auv-symbolic design`` writes, and reading it back.

``design.json`` holds :meth:`SuppressionLaw.to_dict` (with the linear model it
was designed on) and loads back with :func:`load_law` to a law with the same
``K``, ``K_w``, ``P``, ``P1`` bit for bit. ``design.npz`` holds the matrices
with the ``roles`` and ``axes`` records of :data:`LAW_ROLES` and
:data:`LAW_AXES` (and those of :mod:`auv_symbolic.linear.files` for the model);
``design.m`` is the MATLAB script of :mod:`auv_symbolic.linear.matlab` with the
law's matrices appended.

Examples
--------
>>> from auv_symbolic.examples import liu2022
>>> import tempfile, pathlib
>>> law = liu2022.design()
>>> path = save_law(law, pathlib.Path(tempfile.mkdtemp()) / "design.json")
>>> bool(np.array_equal(load_law(path).K_w, law.K_w))
True
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ModelFileError
from .gains import SuppressionLaw
from .io import atomic_save_npz, atomic_write_json
from .linear.files import AXES, FILE_NAMES, ROLES, export_record
from .linear.matlab import write_matlab_script

__all__ = ["LAW_ROLES", "LAW_AXES", "save_law", "load_law", "save_law_arrays", "write_law_matlab_script"]

#: what each matrix of a law is (``u = -K x_tilde - K_w w``), for the ``roles`` record of its files
LAW_ROLES = {
    "law": "u = -K x_tilde - K_w w_exo, x_tilde(t) = x(t) + int_{t-tau}^t expm(A (t - tau - s)) A1 x(s) ds, "
           "w_exo' = G w_exo, the plant's disturbance w = H w_exo",
    "K": "state feedback on the transformed state x_tilde",
    "K_w": "feedforward on the exosystem state w_exo",
    "P": "stabilising solution of the Riccati equation A^T P + P A - P B R^-1 B^T P + Q = 0",
    "P1": "solution of the Sylvester equation (A - B K)^T P1 + P1 G + P B_disturbance H = 0",
    "A": "delay-free matrix (1/s), A = A0 + expm(-tau A) A1",
    "DH": "B_disturbance H: how the exosystem state enters the plant",
    "G": "exosystem matrix, w_exo' = G w_exo",
    "H": "exosystem output map onto the plant's disturbance channels, w = H w_exo",
    "Q": "state weight", "R": "input weight",
    "closed_loop_eigenvalues": "eig(A - B K) (1/s)",
    "uncontrolled_roots": "characteristic roots of the delay system the law cannot move (1/s)",
    "open_loop_roots": "rightmost characteristic roots of the open-loop delay system (1/s)",
}

#: rows and columns of each matrix of a law (name lists of the file)
LAW_AXES = {
    "K": ("input_names", "state_names"), "K_w": ("input_names", "exosystem_state_names"),
    "P": ("state_names", "state_names"), "P1": ("state_names", "exosystem_state_names"),
    "A": ("state_names", "state_names"), "DH": ("state_names", "exosystem_state_names"),
    "G": ("exosystem_state_names", "exosystem_state_names"), "H": ("exo_disturbance_names", "exosystem_state_names"),
    "Q": ("state_names", "state_names"), "R": ("input_names", "input_names"),
}


def save_law(law: SuppressionLaw, path: str | os.PathLike) -> Path:
    """Write ``law.to_dict()`` (the model it was designed on included) as JSON, atomically.

    Loads back with :func:`load_law`. Examples: see the module docstring.

    Parameters
    ----------
    law : SuppressionLaw
        The law to write.
    path : str or os.PathLike
        The ``.json`` file (its folder must exist); replaced whole, never half written.

    Returns
    -------
    pathlib.Path
        The absolute path written.
    """
    data = law.to_dict()
    data["roles"] = {**LAW_ROLES, **ROLES}
    return atomic_write_json(path, data)


def load_law(path: str | os.PathLike) -> SuppressionLaw:
    """Read a law written by :func:`save_law` or ``auv-symbolic design`` (``design.json``, or the folder holding it).

    Parameters
    ----------
    path : str or os.PathLike
        A ``.json`` file written by :func:`save_law`, or a folder holding ``design.json``.

    Returns
    -------
    SuppressionLaw
        Gains, matrices and the model it was designed on, equal to what was saved (bit for bit).

    Raises
    ------
    ModelFileError
        A missing or unreadable file, or one that holds no law.

    Examples
    --------
    >>> law = load_law("auv_symbolic_out/design")             # doctest: +SKIP
    >>> law.K                                                  # doctest: +SKIP
    """
    path = Path(path)
    if path.is_dir():
        path = path / "design.json"
    if not path.is_file():
        raise ModelFileError(f"law file {str(path)!r} does not exist; write one with `auv-symbolic design --out DIR` "
                             "(it writes DIR/design.json)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelFileError(f"cannot read a law from {str(path)!r}: {exc}") from None
    missing = [k for k in ("K", "K_w", "P", "P1", "delay_free", "model", "exosystem") if k not in data]
    if not isinstance(data, dict) or missing:
        raise ModelFileError(f"{str(path)!r} holds no law written by auv-symbolic design (missing {missing}); "
                             "`design.json` of `auv-symbolic design --out DIR` does")
    try:
        return SuppressionLaw.from_dict(data)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{str(path)!r}: the law in it cannot be read ({type(exc).__name__}: {exc})") from None


def _law_arrays(law: SuppressionLaw) -> dict[str, Any]:
    exo = law.exosystem
    return {"K": law.K, "K_w": law.K_w, "P": law.P, "P1": law.P1, "A": law.A, "DH": law.DH, "G": exo.G, "H": exo.H,
            "Q": law.Q, "R": law.R}


def save_law_arrays(law: SuppressionLaw, path: str | os.PathLike) -> Path:
    """``design.npz``: the law's matrices, the model's (``B_disturbance`` for ``D``), every name list, and
    ``roles_json``, ``axes_json`` saying what each matrix is and which names its rows and columns carry."""
    lin = law.delay_free_model.model
    record = export_record(lin)
    arrays = {FILE_NAMES[k]: getattr(lin, k) for k in ("A0", "A1", "B", "D", "C")}
    arrays.update(_law_arrays(law))
    names = {k: record[k] for k in ("state_names", "input_names", "disturbance_names", "output_names")}
    names.update(exosystem_state_names=list(law.exosystem_state_names),
                 exo_disturbance_names=list(law.disturbance_names))
    roles = {**ROLES, **LAW_ROLES}
    axes = {**{k: list(v) for k, v in AXES.items() if not k.endswith("_trim")}, **{k: list(v) for k, v in LAW_AXES.items()}}
    return atomic_save_npz(path, **arrays, tau=np.float64(law.tau),
                           closed_loop_eigenvalues=law.closed_loop_eigenvalues,
                           uncontrolled_roots=law.uncontrolled_roots, open_loop_roots=law.open_loop_roots.roots,
                           **{k: np.array(v, dtype=str) for k, v in names.items()},
                           roles_json=np.array(json.dumps(roles)), axes_json=np.array(json.dumps(axes)))


def write_law_matlab_script(law: SuppressionLaw, path: str | os.PathLike) -> Path:
    """``design.m``: the MATLAB script of the model the law was designed on (``sys`` with its delay) and the
    law's matrices with their names (``K``, ``K_w``, ``P``, ``P1``, ``A``, ``G``, ``H``, ``Q``, ``R``)."""
    extra: dict[str, Any] = dict(_law_arrays(law))
    extra.update(exosystem_state_names=list(law.exosystem_state_names),
                 exo_disturbance_names=list(law.disturbance_names))
    comments = {k: f"{k}: {LAW_ROLES[k]}; rows {LAW_AXES[k][0]}, columns {LAW_AXES[k][1]}" for k in LAW_AXES}
    comments["exosystem_state_names"] = "the law: " + LAW_ROLES["law"]
    return write_matlab_script(law.delay_free_model.model, path, extra=extra, extra_comments=comments,
                               title="the model and the disturbance-suppression law written by auv-symbolic design")
