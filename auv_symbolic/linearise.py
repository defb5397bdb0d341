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
memory. For large batches the Function is compiled to C once (JIT; built
without fast-math or FMA contraction, so the bits equal those of CasADi's
virtual machine).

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

import math
import os
import threading
from concurrent.futures import Executor
from dataclasses import dataclass, field
from operator import attrgetter
from typing import Any, Sequence

import casadi as ca
import numpy as np

from ._arrays import whole_number
from ._casadi_lock import CASADI_LOCK, collect_garbage_under_lock, one_thread_in_casadi, results_in_order
from ._model_cache import cached, sx_function
from ._names import indices_of
from .errors import ArgumentTypeError, LinearisationError, ShapeError
from .linear.model import LinearDelayModel, check_position_frame
from .operating_point import OperatingPoint

__all__ = ["linearise", "linearise_many", "linearise_arrays", "jacobian_sparsity", "JacobianBatch", "JacobianKernel",
           "jacobian_kernel", "c_compiler"]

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
class JacobianKernel:
    """``[A0 A1 B D]`` as one CasADi Function and the structure of its nonzeros.

    Built once per model by :func:`jacobian_kernel`; :func:`linearise`,
    :func:`linearise_many` and :func:`linearise_arrays` evaluate it (the
    benchmark reads its size and compiles it ahead of time).
    """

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


def _build_kernel(model) -> JacobianKernel:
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
    return JacobianKernel(fn=fn, rows=rows, cols=cols, n_x=nx, n_u=nu, n_w=nw, serialized=fn.serialize())


def jacobian_kernel(model) -> JacobianKernel:
    """The model's :class:`JacobianKernel`, built on first use and cached with the model.

    Examples
    --------
    >>> kernel = jacobian_kernel(model)            # doctest: +SKIP
    >>> kernel.fn.n_instructions(), kernel.size    # doctest: +SKIP
    """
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
def _eval_block(kernel: JacobianKernel, X, XT, U, W, chunk: int, progress=None, jit: bool = False):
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


_WORKER_KERNELS: dict[int, JacobianKernel] = {}


@one_thread_in_casadi  # a thread-pool executor runs the chunks one at a time
def _worker_eval(serialized: str, rows, cols, sizes, X, XT, U, W, chunk: int, jit: bool = False):
    """Executed in a worker: deserialize the Function once per process (and compile it
    there when ``jit``), evaluate a chunk."""
    key = hash(serialized)
    kernel = _WORKER_KERNELS.get(key)
    if kernel is None:
        fn = ca.Function.deserialize(serialized)
        kernel = JacobianKernel(fn=fn, rows=np.asarray(rows), cols=np.asarray(cols), n_x=sizes[0],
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


def _check_finite(kernel: JacobianKernel, flat: np.ndarray) -> None:
    """LinearisationError naming the first point whose Jacobian has a NaN or inf.

    A finite sum of the contiguous kernel output proves every entry finite (NaN and
    inf propagate); only an overflowing sum needs the entry-by-entry test.
    """
    if flat.size == 0 or math.isfinite(flat.sum()) or np.isfinite(flat).all():
        return
    k, j = (int(i) for i in np.argwhere(~np.isfinite(flat))[0])
    n, p = kernel.n_x, kernel.n_u
    block = "A0" if j < n * n else "A1" if j < 2 * n * n else "B" if j < 2 * n * n + n * p else "D"
    raise LinearisationError(f"the Jacobian {block} is not finite at point {k} (the model is not "
                             "differentiable there, e.g. at zero speed); choose another point.")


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

    Raises
    ------
    ShapeError
        Arrays of the wrong shapes.
    LinearisationError
        NaN or inf in a point, or a Jacobian that is not finite there (the
        point is named).

    Examples
    --------
    >>> batch = linearise_arrays(model, np.tile(op.x, (100, 1)), np.tile(op.u, (100, 1)))   # doctest: +SKIP
    >>> batch.A0.shape                                                                      # doctest: +SKIP
    (100, 12, 12)
    """
    if chunk_size is not None:
        chunk_size = whole_number(chunk_size, "chunk_size (points per executor task)", 1)
    kernel = jacobian_kernel(model)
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
    _check_finite(kernel, nzs)
    nzs.setflags(write=False)  # a result object: its arrays are read-only views
    A0, A1, B, D = kernel.split(nzs)
    return JacobianBatch(A0=A0, A1=A1, B=B, D=D, state_names=tuple(model.state_names),
                         input_names=tuple(model.input_names),
                         disturbance_names=tuple(model.disturbance_names),
                         method="casadi-jit-c" if used else "casadi-sx-vm")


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

    The batch was checked as a whole (every Jacobian entry finite: ``_check_finite``); the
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
    x, u, w, xdot = _check_op(model, op)
    kernel = jacobian_kernel(model)
    tau = model.tau
    x_tau = x - tau * xdot if tau > 0.0 else x
    flat = kernel.single(x, x_tau, u, w)[None]
    _check_finite(kernel, flat)
    flat.setflags(write=False)
    A0, A1, B, D = kernel.split(flat)
    batch = JacobianBatch(A0=A0, A1=A1, B=B, D=D, state_names=tuple(model.state_names),
                          input_names=tuple(model.input_names), disturbance_names=tuple(model.disturbance_names))
    return _to_models(model, batch, [op], outputs, position_frame, _psi_rates(model, xdot[None], position_frame))[0]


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
