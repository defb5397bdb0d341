"""A MATLAB script that rebuilds a linear delay model, its delay kept exactly.

The Control System Toolbox holds a state delay as an *internal delay*:
``delayss(A, B, C, D, delayterms)`` builds ``x' = A x + B u + sum_j A_j
x(t - t_j) + ...`` from a struct array with fields ``delay``, ``a``, ``b``,
``c``, ``d``. The script written here sets every matrix of the model
(``A0``, ``A1``, ``B``, ``B_disturbance`` for the API's ``D``, ``C``), the delay
``tau``, every name list and the trim vectors, then::

    delayterm = struct('delay', tau, 'a', A1, 'b', zeros(n, p + m), 'c', zeros(q, n), 'd', zeros(q, p + m));
    sys = delayss(A0, [B, B_disturbance], C, zeros(q, p + m), delayterm);

with the state, input and output names and the input groups ``control`` and
``disturbance``. ``sys`` keeps the delay: ``step(sys)`` and ``bode(sys)`` are
exact, no Pade approximation (``pade(sys, N)`` gives one if wanted). Further
matrices (a law's gains) are appended with :func:`matlab_script`'s ``extra``.

Every number is written with 17 significant digits, so MATLAB reads back the
same doubles (``A0`` in the script equals ``A0`` in the ``.mat`` file bit for
bit). Numpy only: no MATLAB is needed to write it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import ArgumentValueError
from ..io import atomic_write_text
from .files import FILE_NAMES, ROLES, export_record
from .model import LinearDelayModel, require_linear_model

__all__ = ["matlab_script", "write_matlab_script", "matlab_matrix", "matlab_names"]


def _number(value: float) -> str:
    value = float(value)
    if not np.isfinite(value):
        raise ArgumentValueError(f"a matrix entry {value!r} is not finite; MATLAB scripts hold finite numbers")
    return repr(value)  # the shortest string that reads back to the same double


def matlab_matrix(name: str, value, comment: str | None = None) -> str:
    """``name = [...];`` for a real matrix, one row a line (``zeros(r, c)`` when empty).

    Examples
    --------
    >>> print(matlab_matrix("K", [[0.5, -1.0]]))
    K = [
      0.5, -1.0];
    """
    M = np.atleast_2d(np.asarray(value, dtype=float))
    head = f"% {comment}\n" if comment else ""
    if M.size == 0:
        return f"{head}{name} = zeros({M.shape[0]}, {M.shape[1]});"
    rows = [", ".join(_number(v) for v in row) for row in M]
    return head + f"{name} = [\n  " + ";\n  ".join(rows) + "];"


def matlab_names(name: str, names: Sequence[str]) -> str:
    """``name = {'a'; 'b'};``, a column cell array of char (``cell(0, 1)`` when empty).

    Examples
    --------
    >>> matlab_names("input_names", ["delta_s"])
    "input_names = {'delta_s'};"
    """
    names = [str(n) for n in names]
    for n in names:
        if "'" in n or "\n" in n:
            raise ArgumentValueError(f"the name {n!r} cannot be written as a MATLAB char array")
    if not names:
        return f"{name} = cell(0, 1);"
    return f"{name} = {{" + "; ".join(f"'{n}'" for n in names) + "};"


def matlab_script(lin: LinearDelayModel, *, extra: Mapping[str, Any] | None = None,
                  extra_comments: Mapping[str, str] | None = None, title: str | None = None) -> str:
    """The text of a MATLAB script that rebuilds ``lin`` as ``sys = delayss(...)``.

    Parameters
    ----------
    lin : LinearDelayModel
    extra : mapping of str to matrix or name list, optional
        More variables to set after the model (e.g. a law's ``K``, ``K_w``);
        a sequence of strings becomes a cell array, anything else a matrix.
    extra_comments : mapping of str to str, optional
        A comment line written above each extra variable.
    title : str, optional
        First comment line.

    Returns
    -------
    str

    Examples
    --------
    >>> text = matlab_script(LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1))
    >>> "sys = delayss(A0, [B, B_disturbance], C, zeros(1, 1), delayterm);" in text
    True
    """
    lin = require_linear_model(lin)
    record = export_record(lin)
    n, p, m, q = lin.n_states, lin.n_inputs, lin.n_disturbances, lin.n_outputs
    lines = [f"% {title or 'linear delay model written by auv_symbolic'}",
             "% " + ROLES["model"] + ".",
             "% Run this script in MATLAB (Control System Toolbox): it sets the matrices, the names and",
             "% sys, the model with its state delay kept exactly as an internal delay (delayss).", ""]
    for key in ("A0", "A1", "B", "D", "C"):
        name = FILE_NAMES[key]
        lines += [matlab_matrix(name, getattr(lin, key), f"{name}: {ROLES[name]}"), ""]
    lines += [f"% tau: {ROLES['tau']}", f"tau = {_number(lin.tau)};", ""]
    for key in ("state_names", "input_names", "disturbance_names", "output_names"):
        lines.append(matlab_names(key, record[key]))
    lines.append("")
    if "x_trim" in record:
        for key, names in (("x_trim", "trim_state_names"), ("u_trim", "trim_input_names"),
                           ("w_trim", "trim_disturbance_names")):
            lines += [matlab_matrix(key, np.asarray(record[key]).reshape(-1, 1), ROLES[key]),
                      matlab_names(names, record[names]), ""]
    lines += [
        "% the delay model x' = A0 x + B u + B_disturbance w + A1 x(t - tau), y = C x: one internal delay term",
        f"delayterm = struct('delay', tau, 'a', A1, 'b', zeros({n}, {p + m}), 'c', zeros({q}, {n}), "
        f"'d', zeros({q}, {p + m}));",
        f"sys = delayss(A0, [B, B_disturbance], C, zeros({q}, {p + m}), delayterm);",
        "sys.StateName = state_names;",
        "sys.InputName = [input_names; disturbance_names];",
        "sys.OutputName = output_names;",
        f"sys.InputGroup.control = 1:{p};",
        f"sys.InputGroup.disturbance = {p + 1}:{p + m};",
        "% for comparison: the delay-free limit, ss(A0 + A1, [B, B_disturbance], C, 0), and pade(sys, 3)",
        "",
    ]
    comments = dict(extra_comments or {})
    for key, value in dict(extra or {}).items():
        if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
            if key in comments:
                lines.append(f"% {comments[key]}")
            lines.append(matlab_names(key, value))
        else:
            lines.append(matlab_matrix(key, value, comments.get(key)))
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def write_matlab_script(lin: LinearDelayModel, path: str | os.PathLike, **kwargs: Any) -> Path:
    """Write :func:`matlab_script` of ``lin`` to ``path`` (a ``.m`` file) atomically.

    The file name without ``.m`` must be a valid MATLAB identifier (a letter,
    then letters, digits or ``_``), or MATLAB cannot run it.

    Raises
    ------
    ArgumentValueError
        A path not ending in ``.m``, or a file name MATLAB cannot run.

    Examples
    --------
    >>> write_matlab_script(lin, "out/linear.m")            # doctest: +SKIP
    """
    path = Path(path)
    stem = path.stem
    if path.suffix != ".m" or not (stem[:1].isalpha() and all(c.isalnum() or c == "_" for c in stem)):
        raise ArgumentValueError(f"{str(path)!r}: a MATLAB script needs a name like linear.m (a letter, then "
                                 "letters, digits or _, and the suffix .m)")
    return atomic_write_text(path, matlab_script(lin, **kwargs))
