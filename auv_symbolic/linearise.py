"""Exact linearisation about a trim trajectory, for one point or ten thousand.

For the model ``x' = f(x, x_tau, u, w)`` (DESIGN.md) the linear delay model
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
memory. For large batches the Function is compiled to C once (JIT; built
without fast-math or FMA contraction, so the bits equal those of CasADi's
virtual machine).

``linearise_many`` validates the batch once (the points: type, model, shapes,
finiteness; the Jacobians: finiteness) and then builds each
``LinearDelayModel`` without its constructor: the fields that do not depend on
the point (C, tau, names) come from one constructor-built model, and each model
gets read-only, C-contiguous views of the batch arrays and its own ``info``
(tested equal, field by field, to constructor-built models and to ``linearise``).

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

import dataclasses
import math
import os
import threading
from operator import attrgetter
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import casadi as ca
import numpy as np

from ._arrays import whole_number
from ._casadi_lock import CASADI_LOCK, collect_garbage_under_lock, one_thread_in_casadi, results_in_order
from ._model_cache import cached, sx_function
from ._names import indices_of
from .delay import LinearDelayModel
from .errors import LinearisationError, ModelFileError, NameSelectionError, ShapeError
from .operating_point import OperatingPoint

__all__ = [
    "linearise", "linearise_many", "linearise_arrays", "jacobian_sparsity", "JacobianBatch", "c_compiler",
    "save_linear_model", "load_linear_model",
]

#: points per mapped CasADi call in a batch
DEFAULT_MAP_CHUNK = 1024


# --------------------------------------------------------------------------
# the Jacobian Function (built once per model)
# --------------------------------------------------------------------------
#: below this many points a batch is evaluated by CasADi's SX virtual machine;
#: from here on the Jacobian Function is compiled once (JIT, ~1 s) if a C compiler exists
JIT_MIN_POINTS = 2000
#: no fast-math and no FMA contraction: the compiled code performs the same IEEE
#: operations in the same order as the SX virtual machine, so results are bit-identical
JIT_FLAGS = ("-O2", "-fno-fast-math", "-ffp-contract=off")


def c_compiler() -> str | None:
    """The C compiler the JIT uses (``$CC``, gcc or cc), or None; ``AUV_SYMBOLIC_JIT=0`` disables it."""
    import shutil
    if os.environ.get("AUV_SYMBOLIC_JIT", "1").strip().lower() in ("0", "false", "no", "off"):
        return None
    for cand in (os.environ.get("CC"), "gcc", "cc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def _jit(fn: ca.Function) -> ca.Function | None:
    """``fn`` compiled to C and loaded (None when there is no compiler or it fails)."""
    import atexit
    import shutil
    import tempfile

    cc = c_compiler()
    if cc is None:
        return None
    folder = tempfile.mkdtemp(prefix="auv_symbolic_jit_")
    atexit.register(shutil.rmtree, folder, True)
    args = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    # the folder is removed at exit by us, not by CasADi (whose cleanup would run after
    # atexit and warn about files already gone); a loaded .so may be unlinked on POSIX
    opts = {"jit": True, "compiler": "shell", "jit_cleanup": False, "jit_temp_suffix": True,
            "jit_name": "linearisation",  # placed in jit_options["directory"]
            "jit_options": {"compiler": cc, "flags": list(JIT_FLAGS), "directory": folder + os.sep,
                            "verbose": False, "cleanup": False}}
    try:
        res = fn(*args)
        res = list(res) if isinstance(res, (list, tuple)) else [res]
        out = ca.Function(f"{fn.name()}_jit", args, res, fn.name_in(), fn.name_out(), opts)
        out(*[np.zeros(fn.size1_in(i)) for i in range(fn.n_in())])
    except Exception:  # no working toolchain: the SX virtual machine is always there
        shutil.rmtree(folder, True)
        return None
    if os.name == "posix":  # the library is loaded; forked workers never run atexit
        shutil.rmtree(folder, True)
    return out


@dataclass(frozen=True)
class _JacobianKernel:
    """``[A0 A1 B D]`` as one CasADi Function and the structure of its nonzeros."""

    fn: ca.Function            # (x, x_tau, u, w) -> A0, A1, B, D row-major, end to end; SX VM
    rows: np.ndarray           # row of each structural nonzero in [A0 A1 B D]
    cols: np.ndarray           # column of each structural nonzero
    n_x: int
    n_u: int
    n_w: int
    serialized: str = field(repr=False)
    maps: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def size(self) -> int:
        """Entries of the dense ``[A0 A1 B D]`` of one point."""
        return self.n_x * (2 * self.n_x + self.n_u + self.n_w)

    def split(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Views ``A0, A1, B, D`` of shapes (N, n, n), (N, n, n), (N, n, p), (N, n, m) of the
        (N, size) kernel output; each per-point matrix ``A0[k]`` is C-contiguous.

        Splitting the contiguous last axis of a C-ordered array never copies (tested).
        """
        N = flat.shape[0]
        n, p, m = self.n_x, self.n_u, self.n_w
        a, b, c = n * n, 2 * n * n, 2 * n * n + n * p
        return (flat[:, :a].reshape(N, n, n), flat[:, a:b].reshape(N, n, n), flat[:, b:c].reshape(N, n, p),
                flat[:, c:].reshape(N, n, m))

    def compiled(self, build: bool = True) -> ca.Function | None:
        """The JIT-compiled ``fn`` (built on first request), or None without a compiler."""
        if "jit" not in self.maps and build:
            with CASADI_LOCK:  # compile once, even when two threads ask
                if "jit" not in self.maps:
                    self.maps["jit"] = _jit(self.fn)
        return self.maps.get("jit")

    def _function(self, jit: bool) -> tuple[ca.Function, bool]:
        if jit:
            fj = self.compiled()
            if fj is not None:
                return fj, True
        return self.fn, False

    def single(self, x, x_tau, u, w) -> np.ndarray:
        """``[A0 A1 B D]`` (flat) at one point through a per-thread FunctionBuffer (no DM conversion).

        Uses the compiled Function if a batch already built it (same bits either way).
        """
        jit = self.maps.get("jit") is not None
        key = ("single", jit, threading.get_ident())
        entry = self.maps.get(key)
        if entry is None:
            buf, trigger = self._function(jit)[0].buffer()
            entry = (buf, trigger, np.empty(self.size))
            self.maps[key] = entry
        buf, trigger, res = entry
        args = [np.ascontiguousarray(a, dtype=float) for a in (x, x_tau, u, w)]
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(res))
        trigger()
        return res.copy()

    def mapped(self, chunk: int, jit: bool = False) -> tuple[ca.Function, Any, Any, bool]:
        """``fn.map(chunk, "thread")`` and its buffer, built once per chunk size and thread.

        A FunctionBuffer holds its own work memory, so each Python thread (a
        Dask worker thread, say) gets its own; the map itself is shared.
        """
        fn, jit = self._function(jit)
        key = (chunk, jit, threading.get_ident())
        entry = self.maps.get(key)
        if entry is None:
            threads = max(1, min(os.cpu_count() or 1, 8))
            fmap = self.maps.get((chunk, jit))
            if fmap is None:
                fmap = self.maps.setdefault((chunk, jit), fn.map(chunk, "thread", threads))
            buf, trigger = fmap.buffer()
            entry = (fmap, buf, trigger, jit)
            self.maps[key] = entry
        return entry


def _build_kernel(model) -> _JacobianKernel:
    f = sx_function(model)
    nx, nu, nw = f.size1_in(0), f.size1_in(2), f.size1_in(3)
    x = ca.SX.sym("x", nx)
    xt = ca.SX.sym("x_tau", nx)
    u = ca.SX.sym("u", nu)
    w = ca.SX.sym("w", nw)
    xdot = f(x, xt, u, w)
    # common subexpressions merged (ca.cse: ~17% fewer instructions, ~17% faster in the
    # virtual machine); it only merges identical operations on identical operands, so every
    # entry keeps its bits (tested against the graph without it)
    J = ca.cse(ca.jacobian(xdot, ca.vertcat(x, xt, u, w)))
    sp = J.sparsity()
    rows, cols = (np.asarray(v, dtype=np.intp) for v in sp.get_triplet())
    # a transposed block in CasADi's column-major storage is the block in numpy's row-major
    # order: the buffer of one point is A0, A1, B, D one after the other, each a C-ordered
    # matrix (zeros written by CasADi), so every per-point matrix is a contiguous view
    blocks = [J[:, :nx], J[:, nx:2 * nx], J[:, 2 * nx:2 * nx + nu], J[:, 2 * nx + nu:]]
    dense = ca.vertcat(*[ca.vec(ca.densify(b.T)) for b in blocks])
    fn = ca.Function("linearisation", [x, xt, u, w], [dense], ["x", "x_tau", "u", "w"], ["J"])
    return _JacobianKernel(fn=fn, rows=rows, cols=cols, n_x=nx, n_u=nu, n_w=nw, serialized=fn.serialize())


def _kernel(model) -> _JacobianKernel:
    return cached(model, "jacobian_kernel", lambda: _build_kernel(model))


def jacobian_sparsity(model) -> dict[str, np.ndarray]:
    """Structural nonzeros of A0, A1, B and D (``casadi.jacobian_sparsity``).

    Returns
    -------
    dict with boolean arrays ``A0`` (n, n), ``A1`` (n, n), ``B`` (n, p), ``D`` (n, m):
    True where the entry can be nonzero at some point, False where it is an
    exact zero for every state, input and disturbance.
    """
    def build():
        f = sx_function(model)
        args = [ca.SX.sym(f.name_in(i), f.size1_in(i)) for i in range(4)]
        xdot = f(*args)
        out = {}
        for key, arg in zip(("A0", "A1", "B", "D"), args):
            sp = ca.jacobian_sparsity(xdot, arg)
            dense = np.zeros(sp.shape, dtype=bool)
            r, c = sp.get_triplet()
            dense[np.asarray(r, dtype=int), np.asarray(c, dtype=int)] = True
            dense.setflags(write=False)
            out[key] = dense
        return out
    return dict(cached(model, "jacobian_sparsity", build))


# --------------------------------------------------------------------------
# batch evaluation (serial, threaded map, or across an Executor)
# --------------------------------------------------------------------------
def _eval_block(kernel: _JacobianKernel, X, XT, U, W, chunk: int, progress=None, jit: bool = False):
    """``[A0 A1 B D]`` for N points, (N, size), via the mapped Function and its buffer.

    CasADi writes every full chunk straight into the result; only a last partial
    chunk of a batch larger than one chunk goes through a scratch buffer (a batch
    smaller than one chunk is evaluated into a result padded to the chunk, and a
    view of its first N rows returned). Returns the array and whether the
    compiled Function was used.
    """
    N = X.shape[0]
    nnz = kernel.size
    if N == 0 or nnz == 0:
        return np.empty((N, nnz)), False
    if N < chunk:  # a power of two >= N keeps the number of distinct maps small
        chunk = max(16, 1 << (N - 1).bit_length())
    fmap, buf, trigger, used_jit = kernel.mapped(chunk, jit)
    full = (N // chunk) * chunk
    padded = N < chunk
    out = np.empty((chunk if padded else N, nnz))
    pads = []
    if full < N:  # last partial chunk: pad by repeating the final point
        pad = chunk - (N - full)
        pads = [np.ascontiguousarray(np.vstack([A[full:], np.repeat(A[-1:], pad, axis=0)]))
                for A in (X, XT, U, W)]
    scratch = np.empty((chunk, nnz)) if (full < N and not padded) else None
    for start in range(0, N, chunk):
        stop = min(start + chunk, N)
        if start < full:
            blocks = [A[start:stop] for A in (X, XT, U, W)]
            target = out[start:stop]
        else:
            blocks = pads
            target = out[start:start + chunk] if scratch is None else scratch
        for i, B in enumerate(blocks):
            buf.set_arg(i, memoryview(B))
        buf.set_res(0, memoryview(target))
        trigger()
        if scratch is not None and target is scratch:
            out[start:stop] = scratch[:stop - start]
        if progress is not None:
            progress.update(stop - start)
    return out[:N], used_jit


_WORKER_KERNELS: dict[int, _JacobianKernel] = {}


@one_thread_in_casadi  # a thread-pool executor runs the chunks one at a time
def _worker_eval(serialized: str, rows, cols, sizes, X, XT, U, W, chunk: int, jit: bool = False):
    """Executed in a worker: deserialize the Function once per process (and compile it
    there when ``jit``), evaluate a chunk."""
    key = hash(serialized)
    kernel = _WORKER_KERNELS.get(key)
    if kernel is None:
        fn = ca.Function.deserialize(serialized)
        kernel = _JacobianKernel(fn=fn, rows=np.asarray(rows), cols=np.asarray(cols), n_x=sizes[0],
                                 n_u=sizes[1], n_w=sizes[2], serialized=serialized)
        if len(_WORKER_KERNELS) > 4:
            _WORKER_KERNELS.clear()
        _WORKER_KERNELS[key] = kernel
    return _eval_block(kernel, X, XT, U, W, chunk, jit=jit)


def _as_points(values, name: str, N: int, size: int) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1 and arr.size == size:
        arr = np.broadcast_to(arr, (N, size))
    if arr.shape != (N, size):
        raise ShapeError(f"{name} must have shape ({N}, {size}) (one row per point), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise LinearisationError(f"{name} holds NaN or inf at point {k}: {arr[k]}")
    return np.ascontiguousarray(arr, dtype=float)


@dataclass(frozen=True, eq=False)
class JacobianBatch:
    """Jacobians at N points, stacked along the first axis.

    Attributes
    ----------
    A0, A1 : (N, n, n) ndarray
    B : (N, n, p) ndarray
    D : (N, n, m) ndarray
    state_names, input_names, disturbance_names : tuple of str
    """

    A0: np.ndarray
    A1: np.ndarray
    B: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    disturbance_names: tuple[str, ...]
    method: str = "casadi-sx-vm"

    def __len__(self) -> int:
        return self.A0.shape[0]


def linearise_arrays(model, x, u, w=None, x_tau=None, *, executor: Executor | None = None,
                     chunk_size: int | None = None, progress: bool | None = None,
                     jit: bool | None = None) -> JacobianBatch:
    """Exact Jacobians at N points given as arrays, in one vectorised call.

    Parameters
    ----------
    model : VehicleModel
    x : (N, n) array_like
        States (SI, rad).
    u : (N, p) array_like
        Inputs (rad, rpm).
    w : (N, m) array_like, optional
        Disturbances; zeros by default. A single row is broadcast.
    x_tau : (N, n) array_like, optional
        Delayed states; ``x`` by default.
    executor : concurrent.futures.Executor, optional
        Splits the points into chunks evaluated by the executor's workers
        (``ProcessPoolExecutor``, or ``dask.distributed.Client.get_executor()``).
        Workers receive the serialized CasADi Function and rebuild it once.
        Chunks that share a process run one at a time (CasADi is not
        thread-safe; each chunk is still evaluated by CasADi's own threads).
    chunk_size : int, optional
        Points per executor task (default: N / (2 * workers)).
    progress : bool, optional
        tqdm progress bar; by default shown for N >= 20000.
    jit : bool, optional
        Compile the Jacobian Function to C once per model (and once per worker
        process) before evaluating. Default: for N >= ``JIT_MIN_POINTS`` when a
        C compiler exists. The compiled code is built without fast-math or FMA
        contraction, so it gives the same bits as CasADi's virtual machine.

    Returns
    -------
    JacobianBatch
        Bit-identical with or without an executor; ``method`` says which
        evaluator ran ("casadi-sx-vm" or "casadi-jit-c").
    """
    if chunk_size is not None:
        chunk_size = whole_number(chunk_size, "chunk_size (points per executor task)", 1)
    kernel = _kernel(model)
    X = np.asarray(x, dtype=float)
    if X.ndim != 2 or X.shape[1] != kernel.n_x:
        raise ShapeError(f"x must have shape (N, {kernel.n_x}), got {X.shape}")
    N = X.shape[0]
    X = _as_points(X, "x", N, kernel.n_x)
    U = _as_points(u, "u", N, kernel.n_u)
    W = _as_points(np.zeros(kernel.n_w) if w is None else w, "w", N, kernel.n_w)
    XT = X if x_tau is None else _as_points(x_tau, "x_tau", N, kernel.n_x)
    use_jit = (N >= JIT_MIN_POINTS and c_compiler() is not None) if jit is None else bool(jit)
    show = (N >= 20000) if progress is None else bool(progress)
    bar = None
    if show:
        from tqdm.auto import tqdm
        bar = tqdm(total=N, desc="linearise", unit="pt")
    try:
        if executor is None:
            nzs, used = _eval_block(kernel, X, XT, U, W, DEFAULT_MAP_CHUNK, bar, jit=use_jit)
        else:
            collect_garbage_under_lock()
            workers = int(getattr(executor, "_max_workers", 0) or 2)
            size = chunk_size or max(1, math.ceil(N / (2 * workers)))
            futures = []
            for start in range(0, N, size):
                sl = slice(start, min(start + size, N))
                futures.append((sl, executor.submit(
                    _worker_eval, kernel.serialized, kernel.rows, kernel.cols,
                    (kernel.n_x, kernel.n_u, kernel.n_w), X[sl], XT[sl], U[sl], W[sl], DEFAULT_MAP_CHUNK,
                    use_jit)))
            nzs = np.empty((N, kernel.size))
            used = bool(futures)
            for (sl, _), (part, part_jit) in zip(futures, results_in_order([f for _, f in futures])):
                nzs[sl] = part
                used = used and part_jit
                if bar is not None:
                    bar.update(sl.stop - sl.start)
    finally:
        if bar is not None:
            bar.close()
    nzs.setflags(write=False)  # a result object: its arrays are read-only views
    A0, A1, B, D = kernel.split(nzs)
    return JacobianBatch(A0=A0, A1=A1, B=B, D=D, state_names=tuple(model.state_names),
                         input_names=tuple(model.input_names),
                         disturbance_names=tuple(model.disturbance_names),
                         method="casadi-jit-c" if used else "casadi-sx-vm")


# --------------------------------------------------------------------------
# operating points -> LinearDelayModel
# --------------------------------------------------------------------------
def _check_op(model, op) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    for attr in ("x", "u", "w"):
        if not hasattr(op, attr):
            raise LinearisationError(f"linearise needs an OperatingPoint (from trim), got {type(op).__name__}")
    model_id = str(getattr(model, "model_id", ""))
    op_id = str(getattr(op, "model_id", ""))
    if op_id != model_id:
        raise LinearisationError(
            f"the operating point belongs to model {op_id!r}, not to {model_id!r}; trim this model "
            "(same vehicle parameters and delay) and linearise at that point.")
    nx, nu, nw = len(model.state_names), int(model.n_inputs), int(model.n_disturbances)
    if type(op) is OperatingPoint and op.x.size == nx and op.u.size == nu and op.w.size == nw:
        # finite, read-only and of the right shapes since construction (OperatingPoint validates)
        return op.x, op.u, op.w, op.xdot
    parts = []
    for attr, size in (("x", nx), ("u", nu), ("w", nw), ("xdot", nx)):
        value = getattr(op, attr, None)
        if value is None and attr == "xdot":
            value = np.zeros(nx)
        arr = np.asarray(value, dtype=float).reshape(-1)
        if arr.size != size:
            raise LinearisationError(f"operating point {attr} has {arr.size} entries, the model needs {size}")
        parts.append(arr)
    if not np.isfinite(np.concatenate(parts)).all():
        for attr, arr in zip(("x", "u", "w", "xdot"), parts):
            if not np.isfinite(arr).all():
                raise LinearisationError(f"operating point {attr} holds NaN or inf: {arr}; "
                                         "trim again (trim never returns such a point).")
    return tuple(parts)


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


def _condition_dict(cond, getters: dict):
    """``op.condition`` as in ``op.to_dict()``: a dataclass becomes ``{"type": ..., field: value}``."""
    if not hasattr(cond, "__dataclass_fields__"):
        return cond
    if isinstance(cond, type):  # a dataclass itself, not an instance: as op.to_dict() would
        return {"type": type(cond).__name__, **{k: getattr(cond, k) for k in cond.__dataclass_fields__}}
    kind = type(cond)
    entry = getters.get(kind)
    if entry is None:
        keys = tuple(cond.__dataclass_fields__)
        entry = getters[kind] = (("type",) + keys, kind.__name__, attrgetter(*keys) if keys else None,
                                 len(keys) == 1)
    keys, name, get, single = entry
    if get is None:
        return {"type": name}
    values = get(cond)
    return dict(zip(keys, (name, values) if single else (name, *values)))


def _op_dict(op) -> dict[str, Any]:
    """``op.to_dict()`` without ``dataclasses.asdict`` (the condition is flat)."""
    if not isinstance(op, OperatingPoint):
        return op.to_dict() if hasattr(op, "to_dict") else {}
    return {
        "x": dict(zip(op.state_names, op.x.tolist())), "u": dict(zip(op.input_names, op.u.tolist())),
        "w": dict(zip(op.disturbance_names, op.w.tolist())), "xdot": dict(zip(op.state_names, op.xdot.tolist())),
        "condition": _condition_dict(op.condition, {}), "residual": op.residual, "status": op.status,
        "model_id": op.model_id, "growing_states": list(op.growing_states),
    }


_OP_INFO_FIELDS = attrgetter("condition", "residual", "status", "model_id", "state_names", "input_names",
                             "disturbance_names", "growing_states")
_INFO_MAKERS: dict[tuple, Any] = {}


def _info_maker(state_names, input_names, disturbance_names, sizes: tuple[int, int, int]):
    """A function ``(base, x, u, w, xdot, condition, residual, status, model_id, growing)``
    returning ``{**base, "operating_point": _op_dict(op)}`` from the lists ``x, u, w, xdot``
    of one point, generated (as ``dataclasses`` generates ``__init__``) once per triple of
    name tuples: each inner dict is one constant-key dict display, twice as fast as
    ``dict(zip(names, values))``. None where that would not be the same dict: names that
    are not unique plain strings, or fewer or more names than values (zip truncates).
    """
    key = (state_names, input_names, disturbance_names, sizes)
    if key in _INFO_MAKERS:
        return _INFO_MAKERS[key]
    groups = (state_names, input_names, disturbance_names)
    ok = all(len(g) == n and len(set(g)) == n and all(type(name) is str for name in g)
             for g, n in zip(groups, sizes))
    maker = None
    if ok:
        def display(names, prefix):
            return "{" + ", ".join(f"{name!r}: {prefix}{i}" for i, name in enumerate(names)) + "}"

        def unpack(count, prefix, source):
            return f"    ({''.join(f'{prefix}{i}, ' for i in range(count))}) = {source}\n" if count else ""

        nx, nu, nw = sizes
        src = ("def make(base, x, u, w, xd, condition, residual, status, model_id, growing):\n"
               + unpack(nx, "x", "x") + unpack(nu, "u", "u") + unpack(nw, "w", "w") + unpack(nx, "d", "xd")
               + "    return {**base, 'operating_point': {"
               f"'x': {display(state_names, 'x')}, 'u': {display(input_names, 'u')}, "
               f"'w': {display(disturbance_names, 'w')}, 'xdot': {display(state_names, 'd')}, "
               "'condition': condition, 'residual': residual, 'status': status, 'model_id': model_id, "
               "'growing_states': list(growing)}}\n")
        namespace: dict[str, Any] = {}
        exec(compile(src, "<auv_symbolic.linearise info maker>", "exec"), namespace)  # noqa: S102
        maker = namespace["make"]
    if len(_INFO_MAKERS) > 64:
        _INFO_MAKERS.clear()
    _INFO_MAKERS[key] = maker
    return maker


def _generic_maker(sn, un, wn):
    """``_info_maker``'s result built with ``dict(zip(...))`` (any names, zip's truncation)."""
    def make(base, x, u, w, xd, condition, residual, status, model_id, growing):
        return {**base, "operating_point": {
            "x": dict(zip(sn, x)), "u": dict(zip(un, u)), "w": dict(zip(wn, w)), "xdot": dict(zip(sn, xd)),
            "condition": condition, "residual": residual, "status": status, "model_id": model_id,
            "growing_states": list(growing)}}
    return make


def _info_base(model, position_frame: str, kernel: _JacobianKernel | None = None) -> dict[str, Any]:
    """The part of every point's ``info`` that depends on the model only (same key order);
    cached per model with ``kernel`` (copied into each info, never handed out itself)."""
    if kernel is not None:
        key = ("info_base", position_frame)
        base = kernel.maps.get(key)
        if base is None:
            base = kernel.maps.setdefault(key, _info_base(model, position_frame))
        return base
    return {
        "vehicle": str(getattr(model, "name", "")),
        "model_id": str(getattr(model, "model_id", "")),
        "tau": float(getattr(model, "tau", 0.0) or 0.0),
        "position_frame": position_frame,
        "coordinates": "deviation from the trim trajectory x*(t) at t = 0: dx = x - x*(t), "
                       "du = u - u*, dw = w - w*",
    }


def _model_info(model, op, position_frame: str) -> dict[str, Any]:
    return {**_info_base(model, position_frame), "operating_point": _op_dict(op)}


#: fields of one LinearDelayModel that come from its point; the rest are shared by a batch
_POINT_FIELDS = ("A0", "A1", "B", "D", "info")


def _template(kernel: _JacobianKernel, batch: JacobianBatch, C, out_names, tau: float) -> dict[str, Any]:
    """Every ``LinearDelayModel`` field except those of ``_POINT_FIELDS``, as the constructor
    validated and normalised them (C read-only, name tuples, tau a float), in field order.

    Built once per model, output selection and matrix shapes from a constructor-built model
    of the batch's first point, and cached without that model's matrices (a cached
    prototype would keep its whole batch alive).
    """
    shapes = (batch.A0.shape[1:], batch.B.shape[1:], batch.D.shape[1:])
    key = ("template", None if out_names is None else tuple(out_names), shapes, tau)
    template = kernel.maps.get(key)
    if template is None:
        first = LinearDelayModel(
            A0=batch.A0[0], A1=batch.A1[0], B=batch.B[0], D=batch.D[0], C=C, tau=tau,
            state_names=batch.state_names, input_names=batch.input_names,
            disturbance_names=batch.disturbance_names, output_names=out_names, info={})
        template = {name: (None if name in _POINT_FIELDS else first.__dict__[name]) for name in _LDM_FIELDS}
        template = kernel.maps.setdefault(key, template)
    return template


def _to_models(model, batch: JacobianBatch, ops, outputs, position_frame,
               arrays: tuple[np.ndarray, ...] | None = None, plain: bool = False,
               kernel: _JacobianKernel | None = None) -> list[LinearDelayModel]:
    """One LinearDelayModel per point, equal in every field to a constructor-built one.

    The batch is validated once as a whole: the Jacobian blocks are checked finite
    here (the shapes and dtype are those of the kernel output, one 3-D float array
    per matrix), and the fields that do not depend on the point (C, tau, the name
    tuples) come from a constructor-built model (``_template``), shared by all. Each
    model then only gets its read-only, C-contiguous views ``A0[k], A1[k], B[k],
    D[k]`` and its own ``info``: a fraction of a microsecond instead of the
    constructor's ~40. ``arrays``: the ops' x, u, w, xdot as validated (N, .) rows
    (``linearise_many``); ``plain``: every op is an ``OperatingPoint`` whose vectors are
    those rows, so every info is built from four ``tolist`` calls of the batch.
    """
    C, out_names = (None, None) if outputs is None else _output_matrix(model, outputs)
    tau = float(getattr(model, "tau", 0.0) or 0.0)
    A0 = batch.A0
    names = list(model.state_names) if position_frame == "path" else []
    ipsi = names.index("psi") if "psi" in names else None
    if ipsi is not None:
        if arrays is not None:
            rates = np.array(arrays[3][:, ipsi])
        else:
            rates = np.array([float(np.asarray(op.xdot)[ipsi]) for op in ops])
        if np.any(rates != 0.0):
            A0 = np.array(A0)
            ix, iy = names.index("x_n"), names.index("y_e")
            A0[:, ix, iy] += rates
            A0[:, iy, ix] -= rates
    blocks = {"A0": A0, "A1": batch.A1, "B": batch.B, "D": batch.D}
    for key, arr in blocks.items():
        if arr.ndim != 3 or arr.shape[0] != len(ops) or arr.dtype != np.float64:
            raise ShapeError(f"internal: Jacobian block {key} has shape {arr.shape} ({arr.dtype}) "
                             f"for {len(ops)} points")
        # a finite sum proves every entry finite (NaN and inf propagate); only an overflowing
        # sum needs the entry-by-entry test
        if not math.isfinite(arr.sum()) and not np.isfinite(arr).all():
            k = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise LinearisationError(f"the Jacobian {key} is not finite at point {k} (the model is not "
                                     "differentiable there, e.g. at zero speed); choose another point.")
        if arr.flags.writeable:  # the path frame's shifted copy
            arr = arr.view()
            arr.setflags(write=False)
        blocks[key] = arr
    kernel = _kernel(model) if kernel is None else kernel
    template = _template(kernel, batch, C, out_names, tau)
    new = object.__new__
    cls = LinearDelayModel
    result = []
    append = result.append
    # list(array) yields the per-point views in C; the template gives every field its slot
    # in dataclass field order, so vars() matches a constructor-built model key for key
    views = (list(blocks["A0"]), list(blocks["A1"]), list(blocks["B"]), list(blocks["D"]))
    if not (plain and arrays is not None and ops):
        for a0, a1, b, d, op in zip(*views, ops):
            obj = new(cls)
            state = obj.__dict__
            state.update(template)
            state["A0"], state["A1"], state["B"], state["D"] = a0, a1, b, d
            state["info"] = _model_info(model, op, position_frame)
            append(obj)
        return result
    # OperatingPoints whose x, u, w, xdot are the rows of the validated batch: one tolist per
    # array instead of four per point, each info built by a generated _info_maker
    base = _info_base(model, position_frame, kernel)
    sizes = (arrays[0].shape[1], arrays[1].shape[1], arrays[2].shape[1])
    getters: dict = {}
    cond_dict = _condition_dict
    fields = _OP_INFO_FIELDS
    names = maker = None
    for a0, a1, b, d, op, x, u, w, xd in zip(*views, ops, *(a.tolist() for a in arrays)):
        cond, residual, status, model_id, sn, un, wn, growing = fields(op)
        if cond is not None:
            cond = cond_dict(cond, getters)
        if names is None or sn is not names[0] or un is not names[1] or wn is not names[2]:
            names = (sn, un, wn)
            maker = _info_maker(sn, un, wn, sizes) or _generic_maker(sn, un, wn)
        obj = new(cls)
        state = obj.__dict__
        state.update(template)
        state["A0"], state["A1"], state["B"], state["D"] = a0, a1, b, d
        state["info"] = maker(base, x, u, w, xd, cond, residual, status, model_id, growing)
        append(obj)
    return result


_LDM_FIELDS = tuple(f.name for f in dataclasses.fields(LinearDelayModel))
if not set(_POINT_FIELDS) <= set(_LDM_FIELDS):  # pragma: no cover - guards the fast path
    raise ImportError("LinearDelayModel lost a field the batch fast path sets")


def _check_frame(position_frame: str) -> None:
    if position_frame not in ("ned", "path"):
        raise LinearisationError(f"position_frame must be 'ned' or 'path', got {position_frame!r}")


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
        model.tau; names on every axis; ``info["operating_point"]`` holds the
        operating point.

    Raises
    ------
    LinearisationError
        An operating point of another model, or NaN/inf in it.
    NameSelectionError
        An unknown output name.

    Examples
    --------
    >>> op = auv.trim(model, auv.StraightLevel(speed=1.5))          # doctest: +SKIP
    >>> lin = auv.linearise(model, op)                            # doctest: +SKIP
    >>> heave_pitch = lin.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"])  # doctest: +SKIP
    """
    _check_frame(position_frame)
    x, u, w, xdot = _check_op(model, op)
    kernel = _kernel(model)
    tau = float(getattr(model, "tau", 0.0) or 0.0)
    x_tau = x - tau * xdot if tau > 0.0 else x
    flat = kernel.single(x, x_tau, u, w)[None]
    flat.setflags(write=False)
    A0, A1, B, D = kernel.split(flat)
    batch = JacobianBatch(A0=A0, A1=A1, B=B, D=D, state_names=tuple(model.state_names),
                          input_names=tuple(model.input_names), disturbance_names=tuple(model.disturbance_names))
    # an OperatingPoint's own vectors (what _check_op returned) build its info like a batch's rows
    plain = type(op) is OperatingPoint and x is op.x and u is op.u and w is op.w and xdot is op.xdot
    return _to_models(model, batch, [op], outputs, position_frame,
                      (x[None], u[None], w[None], xdot[None]), plain, kernel)[0]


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
    list of LinearDelayModel, in the order of ``ops``.

    Examples
    --------
    >>> ops = [auv.trim(model, auv.StraightLevel(s)) for s in (0.5, 1.0, 1.5)]   # doctest: +SKIP
    >>> lins = auv.linearise_many(model, ops)                                       # doctest: +SKIP
    """
    _check_frame(position_frame)
    ops = list(ops)
    if not ops:
        return []
    arrays = _batch_op_arrays(model, ops)
    plain = arrays is not None
    if not plain:  # not a plain batch of this model's points: check each, precise errors
        checked = [_check_op(model, op) for op in ops]
        arrays = tuple(np.array([c[i] for c in checked], dtype=float) for i in range(4))
    X, U, W, XD = arrays
    tau = float(getattr(model, "tau", 0.0) or 0.0)
    XT = X - tau * XD if tau > 0.0 else X
    batch = linearise_arrays(model, X, U, W, XT, executor=executor,
                             chunk_size=chunk_size, progress=progress, jit=jit)
    return _to_models(model, batch, ops, outputs, position_frame, arrays, plain)


_OP_ARRAYS = tuple(attrgetter(name) for name in ("x", "u", "w", "xdot"))
_OP_MODEL_ID = attrgetter("model_id")


def _batch_op_arrays(model, ops: list) -> tuple[np.ndarray, ...] | None:
    """x, u, w, xdot of every point as (N, n), (N, p), (N, m), (N, n) float arrays, validated
    once for the whole batch: every op an ``OperatingPoint`` of this model (its model_id),
    every row of the model's size, everything finite. None when any of that fails, and
    the caller checks point by point (``_check_op``) to name the point and the problem.
    """
    if set(map(type, ops)) != {OperatingPoint}:
        return None
    try:
        if set(map(_OP_MODEL_ID, ops)) != {str(getattr(model, "model_id", ""))}:
            return None
    except TypeError:  # an unhashable model_id: the per-point check reports it
        return None
    N = len(ops)
    sizes = (len(model.state_names), int(model.n_inputs), int(model.n_disturbances), len(model.state_names))
    out = []
    for get, size in zip(_OP_ARRAYS, sizes):
        try:
            arr = np.array(list(map(get, ops)), dtype=float)
        except (TypeError, ValueError):  # ragged: some point has another size
            return None
        if arr.shape != (N, size) or not np.isfinite(arr).all():
            return None
        out.append(arr)
    return tuple(out)


# --------------------------------------------------------------------------
# exports with round trip: .npz, .json, .mat
# --------------------------------------------------------------------------
_NAME_KEYS = ("state_names", "input_names", "disturbance_names", "output_names")
_MAT_KEYS = ("A0", "A1", "B", "D", "C")


def save_linear_model(lin: LinearDelayModel, path: str | os.PathLike) -> Path:
    """Write ``lin`` atomically; the format follows the suffix (.npz, .json, .mat).

    Every format holds the five matrices, tau, the four name lists and the
    ``info`` mapping (as JSON text in .npz and .mat), and loads back with
    :func:`load_linear_model` to an equal model (matrices bit for bit).
    """
    import io as _io
    import json

    from .io import atomic_save_npz, atomic_write_bytes, atomic_write_json, to_jsonable

    path = Path(path)
    suffix = path.suffix.lower()
    data = lin.to_dict()
    info_json = json.dumps(to_jsonable(data["info"]))
    if suffix == ".json":
        return atomic_write_json(path, data)
    if suffix == ".npz":
        arrays = {k: getattr(lin, k) for k in _MAT_KEYS}
        arrays.update({k: np.array(list(getattr(lin, k)), dtype=str) for k in _NAME_KEYS})
        return atomic_save_npz(path, tau=np.float64(lin.tau), info_json=np.array(info_json), **arrays)
    if suffix == ".mat":
        import scipy.io

        mdict = {k: np.asarray(getattr(lin, k)) for k in _MAT_KEYS}
        for k in _NAME_KEYS:
            cell = np.empty((len(getattr(lin, k)),), dtype=object)
            cell[:] = list(getattr(lin, k))
            mdict[k] = cell
        mdict["tau"] = float(lin.tau)
        mdict["info_json"] = info_json
        buffer = _io.BytesIO()
        scipy.io.savemat(buffer, mdict, do_compression=True, oned_as="column")
        return atomic_write_bytes(path, buffer.getvalue())
    raise ShapeError(f"unknown linear-model file type {suffix!r} for {str(path)!r}; use .npz, .json or .mat")


def load_linear_model(path: str | os.PathLike) -> LinearDelayModel:
    """Read a linear model from ``.npz``, ``.json`` or ``.mat``.

    Reads what :func:`save_linear_model` writes, and also the plain
    ``LinearDelayModel.to_dict()`` layout as ``.json`` or ``.npz`` (names as
    string arrays, ``info`` as JSON text under ``info`` or ``info_json``),
    optionally under a ``linear_model``, ``model`` or ``lin`` key.

    Raises
    ------
    ModelFileError
        A missing file, an unknown suffix, unreadable content or missing keys.
    ShapeError
        Matrices of inconsistent shapes.
    """
    import json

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
    except (KeyError, ValueError, OSError) as exc:
        if isinstance(exc, (ModelFileError, ShapeError, NameSelectionError)):
            raise
        raise ModelFileError(f"cannot read linear model from {str(path)!r}: {exc}") from None
    for wrapper in ("linear_model", "model", "lin"):
        if isinstance(data, dict) and "A0" not in data and isinstance(data.get(wrapper), dict):
            data = data[wrapper]
    if not isinstance(data, dict) or "A0" not in data or "B" not in data:
        raise ModelFileError(f"{str(path)!r} holds no linear model (keys A0, B, ... of LinearDelayModel.to_dict)")
    if not isinstance(data.get("info", {}), dict):
        data = {**data, "info": {}}
    return LinearDelayModel.from_dict(data)


def _npz_fields(path: Path) -> dict[str, Any]:
    """An ``.npz`` as ``to_dict()`` fields: string arrays become names, JSON text the info."""
    import json

    data: dict[str, Any] = {}
    with np.load(path, allow_pickle=False) as z:
        for key in z.files:
            value = z[key]
            data[key] = [str(v) for v in value.tolist()] if value.dtype.kind in "US" and value.ndim else value
    for key in ("info_json", "info"):  # save_linear_model writes info_json; a plain to_dict() dump, info
        if key in data and isinstance(data[key], np.ndarray) and data[key].dtype.kind in "US":
            text = str(data.pop(key))
            data["info"] = json.loads(text) if text else {}
    if "tau" in data:
        data["tau"] = float(data["tau"])
    return data


def _mat_fields(path: Path) -> dict[str, Any]:
    """A ``.mat`` written by :func:`save_linear_model` as ``to_dict()`` fields (MATLAB keeps no empty shapes)."""
    import json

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
    data["info"] = json.loads(str(np.asarray(z["info_json"]).reshape(-1)[0]))
    return data

