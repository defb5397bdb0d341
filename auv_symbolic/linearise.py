"""Exact linearisation about a trim trajectory, for one point or ten thousand.

For the model ``x' = f(x, x_tau, u, w)`` (:mod:`auv_symbolic.dynamics.model`) the linear delay model
about an operating point ``op`` is::

    dx'(t) = A0 dx(t) + A1 dx(t - tau) + B du(t) + D dw(t),    y = C dx

with ``A0 = df/dx``, ``A1 = df/dx_tau``, ``B = df/du``, ``D = df/dw`` evaluated
on the trim trajectory at t = 0: ``x = op.x``, ``x_tau = op.x - tau op.xdot``
(the delayed state lies on the trajectory too), ``u = op.u``, ``w = op.w``.
The Jacobians are CasADi's exact (algorithmic) derivatives, built once per
model as one Function returning the dense A0, A1, B and D of a point one after
the other, each in numpy's row-major layout (zeros written by CasADi; common
subexpressions merged); a batch of points is one ``Function.map`` call
(threaded) evaluated through a CasADi ``FunctionBuffer`` straight into numpy
memory, in chunks of a few fixed sizes (a new batch size builds nothing).
Where a C compiler exists the batch runs compiled code, built once per machine
and kept in the compiled-code cache (:mod:`auv_symbolic.compiled`; without
fast-math or FMA contraction, so the bits equal those of CasADi's virtual
machine).

``linearise_many`` validates the batch once (the points: type, model, shapes,
finiteness; the Jacobians: finiteness), builds the first model with the
``LinearDelayModel`` constructor and the others with its trusted batch
constructor: they share the first one's validated C, tau and names, and each
gets read-only, C-contiguous views of the batch arrays and holds its
``OperatingPoint`` by reference (nothing is copied per point; tested equal,
field by field, to constructor-built models and to ``linearise``).

Deviation coordinates: ``dx(t) = x(t) - x*(t)`` with ``x*(t)`` the trim
trajectory (``op.reference_state(t)``; for x_n, y_e in a turn the circle of
:func:`auv_symbolic.trim.reference_trajectory`), ``du = u - op.u``,
``dw = w - op.w``. Nothing in ``f`` depends on x_n or y_e (their columns are
structurally zero), so only their rows need care: in a steady turn the rows
``x_n_dot, y_e_dot`` rotate with ``psi*(t)``, i.e. in NED deviation
coordinates the exact first-order model is time-varying in those two rows,
``[A0]_xy(t) = Rz(psi_dot t) [A0]_xy(0)``, and the matrices returned describe
t = 0. With ``position_frame="path"`` the horizontal deviation is instead
``e(t) = Rz(psi_dot t)^T (p(t) - p*(t))`` (the frame turning with the
trajectory), whose dynamics ``e' = [A0]_xy(0) dx - psi_dot S e``
(``S = [[0, -1], [1, 0]]``) are exactly time-invariant; ``A0[x_n, y_e] =
psi_dot`` and ``A0[y_e, x_n] = -psi_dot`` are then the only position columns
that are not zero. Straight-level and dive trims are time-invariant in both
frames (they coincide).
"""

from __future__ import annotations

from concurrent.futures import Executor
from operator import attrgetter
from typing import Sequence
import numpy as np
from ._arrays import MODEL_MEMBERS, require_members
from ._callable_module import make_module_callable
from ._casadi_lock import casadi_entry
from ._names import indices_of
from .dynamics.domain import check_domain
from .errors import ArgumentTypeError, LinearisationError
from .linear.model import LinearDelayModel, check_position_frame
from .operating_point import OperatingPoint
from .jacobians import JacobianBatch, jacobian_kernel, linearise_arrays, require_finite_jacobians

__all__ = ["linearise", "linearise_many"]

# --------------------------------------------------------------------------
# operating points -> LinearDelayModel
# --------------------------------------------------------------------------
#: ``info`` of every model linearise returns (besides the vehicle's name)
COORDINATES = ("deviation from the trim trajectory x*(t) at t = 0: dx = x - x*(t), du = u - u*, "
               "dw = w - w*")


def _check_op(model, op, where: str = "") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x, u, w, xdot of one operating point of ``model``; a precise error naming the problem."""
    if not isinstance(op, OperatingPoint):
        raise ArgumentTypeError(f"linearise needs an OperatingPoint (from auv.trim){where}, got "
                                f"{type(op).__name__}")
    if op.model_id != model.model_id:
        raise LinearisationError(
            f"the operating point{where} belongs to model {op.model_id!r}, not to {model.model_id!r}; trim this "
            "model (same vehicle parameters and delay) and linearise at that point.")
    parts = (op.x, op.u, op.w, op.xdot)
    for attr, arr, size in zip(("x", "u", "w", "xdot"), parts,
                               (model.n_states, model.n_inputs, model.n_disturbances, model.n_states)):
        if arr.size != size:
            raise LinearisationError(f"operating point{where} {attr} has {arr.size} entries, the model needs "
                                     f"{size}")
        if not np.isfinite(arr).all():  # only an OperatingPoint whose validation was bypassed
            raise LinearisationError(f"operating point{where} {attr} holds NaN or inf: {arr}; "
                                     "trim again (trim never returns such a point).")
    return parts


def _output_matrix(model, outputs) -> tuple[np.ndarray | None, list[str] | None]:
    names = tuple(model.state_names)
    if outputs is None:
        return None, None
    if isinstance(outputs, str):
        outputs = [outputs]
    outputs = list(outputs)
    idx = indices_of(outputs, names, "state (output)")
    C = np.zeros((len(idx), len(names)))
    C[np.arange(len(idx)), idx] = 1.0
    return C, [names[k] for k in idx]


def _to_models(model, batch: JacobianBatch, ops: list[OperatingPoint], outputs, position_frame: str,
               rates_psi: np.ndarray | None) -> list[LinearDelayModel]:
    """One LinearDelayModel per point, each holding its operating point by reference.

    The batch was checked as a whole (every Jacobian entry finite: ``require_finite_jacobians``); the
    first model is built by the constructor, the others by ``LinearDelayModel._batch_like``
    from the first one's validated C, tau and names and read-only views of the batch
    arrays (tested equal, field by field, to constructor-built models). ``rates_psi``:
    psi_dot of every point, for the path frame.
    """
    A0 = batch.A0
    if position_frame == "path" and rates_psi is not None and np.any(rates_psi != 0.0):
        names = model.state_names
        ix, iy = names.index("x_n"), names.index("y_e")
        A0 = np.array(A0)
        A0[:, ix, iy] += rates_psi
        A0[:, iy, ix] -= rates_psi
        A0.setflags(write=False)
    C, out_names = _output_matrix(model, outputs)
    first = LinearDelayModel(
        A0=A0[0], A1=batch.A1[0], B=batch.B[0], D=batch.D[0], C=C, tau=model.tau,
        state_names=batch.state_names, input_names=batch.input_names, disturbance_names=batch.disturbance_names,
        output_names=out_names, info={"vehicle": model.name, "coordinates": COORDINATES},
        operating_point=ops[0], position_frame=position_frame)
    if len(ops) == 1:
        return [first]
    return [first, *LinearDelayModel._batch_like(first, A0[1:], batch.A1[1:], batch.B[1:], batch.D[1:], ops[1:])]


def _psi_rates(model, XD: np.ndarray, position_frame: str) -> np.ndarray | None:
    if position_frame != "path" or "psi" not in model.state_names:
        return None
    return np.array(XD[:, model.state_names.index("psi")])


@casadi_entry
def linearise(model, op: OperatingPoint, outputs: Sequence[str] | None = None, *,
              position_frame: str = "ned") -> LinearDelayModel:
    """Exact linear delay model of ``model`` about the trim trajectory ``op``.

    Parameters
    ----------
    model : VehicleModel
    op : OperatingPoint
        From :func:`auv_symbolic.trim` on this very model (``op.model_id``
        must equal ``model.model_id``).
    outputs : sequence of str, optional
        State names measured (rows of C); all states by default (C = I).
    position_frame : {"ned", "path"}
        Coordinates of the horizontal position deviation; see the module
        docstring. Only a turn makes them differ.

    Returns
    -------
    LinearDelayModel
        A0 = df/dx (1/s), A1 = df/dx_tau, B = df/du, D = df/dw, C, tau =
        model.tau; names on every axis; ``operating_point`` is ``op`` itself
        (not a copy), ``position_frame`` as given, ``info`` the vehicle's
        name and the coordinates.

    Raises
    ------
    ArgumentTypeError
        ``op`` is no OperatingPoint.
    ArgumentValueError
        A ``position_frame`` other than "ned" and "path".
    LinearisationError
        An operating point of another model, or NaN/inf in it.
    ModelDomainError
        A point (or its delayed state) outside ``model.domain``, naming the bound
        (e.g. the NPS AUV II with the shaft turning and u below 1e-4 m/s).
    NameSelectionError
        An unknown output name.

    Examples
    --------
    >>> op = auv.trim(model, auv.StraightLevel(speed=1.5))          # doctest: +SKIP
    >>> lin = auv.linearise(model, op)                            # doctest: +SKIP
    >>> lin.operating_point is op                                 # doctest: +SKIP
    True
    >>> heave_pitch = lin.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"])  # doctest: +SKIP
    """
    check_position_frame(position_frame)
    require_members(model, MODEL_MEMBERS, "linearise: model", "a VehicleModel",
                    "model = auv.build_model('nps_auv2'), op = auv.trim(model, ...), then auv.linearise(model, op)")
    x, u, w, xdot = _check_op(model, op)
    kernel = jacobian_kernel(model)
    tau = model.tau
    x_tau = x - tau * xdot if tau > 0.0 else x
    if getattr(model, "domain", None) is not None:  # outside it the Jacobians are NaN or meaningless
        check_domain(model, x, u, w, x_tau if tau > 0.0 else None, what="linearise")
    flat = kernel.single(x, x_tau, u, w)[None]
    require_finite_jacobians(kernel, flat)
    flat.setflags(write=False)
    A0, A1, B, D = kernel.split(flat)
    batch = JacobianBatch(A0=A0, A1=A1, B=B, D=D, state_names=tuple(model.state_names),
                          input_names=tuple(model.input_names), disturbance_names=tuple(model.disturbance_names))
    return _to_models(model, batch, [op], outputs, position_frame, _psi_rates(model, xdot[None], position_frame))[0]


@casadi_entry
def linearise_many(model, ops: Sequence[OperatingPoint], executor: Executor | None = None, *,
                   outputs: Sequence[str] | None = None, position_frame: str = "ned",
                   chunk_size: int | None = None, progress: bool | None = None,
                   jit: bool | None = None) -> list[LinearDelayModel]:
    """``linearise`` at many operating points in one vectorised CasADi call.

    Parameters
    ----------
    model : VehicleModel
    ops : sequence of OperatingPoint
    executor : concurrent.futures.Executor, optional
        Any executor: ``ProcessPoolExecutor`` on one machine, or
        ``dask.distributed.Client(...).get_executor()`` on a cluster. The
        points are split into chunks; each worker deserializes the CasADi
        Jacobian Function (``Function.serialize``) once. The matrices are
        bit-identical to the serial call. Chunks that share a process (a
        thread pool) run one at a time: CasADi is not thread-safe.
    outputs, position_frame
        As in :func:`linearise`.
    chunk_size : int, optional
        Points per executor task.
    progress : bool, optional
        tqdm progress bar (default: only for >= 20000 points).
    jit : bool, optional
        As in :func:`linearise_arrays`.

    Returns
    -------
    list of LinearDelayModel, in the order of ``ops``; model k holds ``ops[k]``
    (``lins[k].operating_point is ops[k]``).

    Raises
    ------
    As :func:`linearise`; the message names the point.

    Examples
    --------
    >>> ops = [auv.trim(model, auv.StraightLevel(s)) for s in (0.5, 1.0, 1.5)]   # doctest: +SKIP
    >>> lins = auv.linearise_many(model, ops)                                       # doctest: +SKIP
    """
    check_position_frame(position_frame)
    require_members(model, MODEL_MEMBERS, "linearise_many: model", "a VehicleModel",
                    "model = auv.build_model('nps_auv2'), then auv.linearise_many(model, ops)")
    ops = list(ops)
    if not ops:
        return []
    arrays = _batch_op_arrays(model, ops)
    if arrays is None:  # not a clean batch of this model's points: check each, precise errors
        checked = [_check_op(model, op, f" at index {k}") for k, op in enumerate(ops)]
        arrays = tuple(np.array([c[i] for c in checked], dtype=float) for i in range(4))
    X, U, W, XD = arrays
    tau = model.tau
    XT = X - tau * XD if tau > 0.0 else X
    batch = linearise_arrays(model, X, U, W, XT, executor=executor,
                             chunk_size=chunk_size, progress=progress, jit=jit)
    return _to_models(model, batch, ops, outputs, position_frame, _psi_rates(model, XD, position_frame))


_OP_ARRAYS = tuple(attrgetter(name) for name in ("x", "u", "w", "xdot"))
_OP_MODEL_ID = attrgetter("model_id")


def _rows(vectors: list, size: int) -> np.ndarray | None:
    """``vectors`` as the rows of one read-only (N, size) float array, or None unless every
    one is a float64, C-contiguous vector of ``size`` entries (what an OperatingPoint holds).

    The rows are joined as bytes: a third of ``np.array(vectors)``'s time, which checks and
    converts every item (3.5 ms for 10 000 vectors of 12).
    """
    if set(map(len, vectors)) != {size} or set(map(_DTYPE, vectors)) != {_FLOAT}:
        return None if vectors else np.empty((0, size))
    try:
        data = b"".join(vectors)  # raises for a vector that is not C-contiguous
    except (BufferError, TypeError, ValueError):
        return None
    return np.frombuffer(data, dtype=np.float64).reshape(len(vectors), size)


_DTYPE = attrgetter("dtype")
_FLOAT = np.dtype(np.float64)


def _batch_op_arrays(model, ops: list) -> tuple[np.ndarray, ...] | None:
    """x, u, w, xdot of every point as (N, n), (N, p), (N, m), (N, n) float arrays, validated
    once for the whole batch: every op an ``OperatingPoint`` of this model (its model_id),
    every row of the model's size, everything finite. None when any of that fails, and
    the caller checks point by point (``_check_op``) to name the point and the problem.
    """
    if set(map(type, ops)) != {OperatingPoint}:
        return None
    if set(map(_OP_MODEL_ID, ops)) != {model.model_id}:
        return None
    sizes = (model.n_states, model.n_inputs, model.n_disturbances, model.n_states)
    out = []
    for get, size in zip(_OP_ARRAYS, sizes):
        arr = _rows(list(map(get, ops)), size)
        if arr is None or not np.isfinite(arr).all():
            return None
        out.append(arr)
    return tuple(out)

# `auv_symbolic.linearise` is the module and, called, the function (see _callable_module)
make_module_callable(__name__)
