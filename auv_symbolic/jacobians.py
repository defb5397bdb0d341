"""Exact Jacobians of a vehicle model at one point or ten thousand, as arrays.

For ``x' = f(x, x_tau, u, w)`` the kernel is one CasADi Function returning the
dense ``A0 = df/dx``, ``A1 = df/dx_tau``, ``B = df/du`` and ``D = df/dw`` of a
point one after the other, each in numpy's row-major layout (zeros written by
CasADi; common subexpressions merged). It is CasADi's exact (algorithmic)
derivative, built once per model. A batch of points is one ``Function.map``
call (threaded) evaluated through a CasADi ``FunctionBuffer`` straight into
numpy memory; any ``concurrent.futures.Executor`` can share the work.

Batches are evaluated in chunks of a few fixed sizes (:data:`MAP_SIZES`; a
partial chunk is padded), so a new batch size reuses the maps built for the
earlier ones. Where a C compiler exists the Function is compiled to C
(:func:`auv_symbolic.compiled.compile_function`: built once per machine and
kept in the compiled-code cache, without fast-math or FMA contraction, so the
bits equal those of CasADi's virtual machine) and a batch of any size uses
that code once it is in the cache; a small batch on a machine that has not
built it yet runs on the virtual machine while the build runs in the
background, a large one (``JIT_MIN_POINTS``) waits for the build.

:mod:`auv_symbolic.linearise` turns these arrays into ``LinearDelayModel``
objects about operating points.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import threading
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any
import casadi as ca
import numpy as np
from ._arrays import MODEL_MEMBERS, require_memory, require_members, whole_number
from ._casadi_lock import (CASADI_LOCK, casadi_entry, collect_garbage_under_lock, one_thread_in_casadi,
                           results_in_order)
from ._disk_cache import stored_text
from .compiled import BIT_EXACT_FLAGS, compile_function, function_key
from ._model_cache import cached, sx_function
from .dynamics.domain import check_domain
from .errors import LinearisationError, ShapeError

__all__ = ["linearise_arrays", "jacobian_sparsity", "JacobianBatch", "JacobianKernel", "jacobian_kernel",
           "require_finite_jacobians"]

#: the sizes of the mapped CasADi calls a batch is cut into: full chunks of the largest, a
#: remainder padded to the smallest size that holds it (so at most four maps per model and
#: process, whatever the batch sizes; at most 4x padding on a small batch)
MAP_SIZES = (16, 64, 256, 1024)
#: points per mapped CasADi call in a batch
DEFAULT_MAP_CHUNK = MAP_SIZES[-1]


# --------------------------------------------------------------------------
# the Jacobian Function (built once per model)
# --------------------------------------------------------------------------
#: from this many points on, a batch waits for the compiled Jacobian Function if the cache
#: does not hold it yet (a compile of 2-7 s, once per machine); a smaller batch runs on the
#: virtual machine meanwhile and starts the build in the background
JIT_MIN_POINTS = 2000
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

    def compiled(self, build: bool | str = True) -> ca.Function | None:
        """The compiled ``fn`` (loaded from the compiled-code cache, or built), or None.

        ``build``: True builds it now on a cache miss; ``"background"`` starts the build
        in a detached process and returns None until a later call finds it finished;
        False only returns what this process has loaded already. None also without a
        compiler (or with ``AUV_SYMBOLIC_JIT=0``).
        """
        fj = self.maps.get("jit")
        if fj is not None or build is False:
            return fj
        with CASADI_LOCK:  # compile once, even when two threads ask
            if self.maps.get("jit") is None:
                if "jit_key" not in self.maps:
                    self.maps["jit_key"] = function_key(self.fn, BIT_EXACT_FLAGS, serialized=self.serialized)
                if self.maps["jit_key"] is not None:
                    self.maps["jit"] = compile_function(self.fn, flags=BIT_EXACT_FLAGS, key=self.maps["jit_key"],
                                                        background=build == "background")
        return self.maps.get("jit")

    def built_maps(self) -> tuple[tuple[int, bool], ...]:
        """The (size, compiled) of every mapped Function built so far (one per size class)."""
        return tuple(sorted(k for k in self.maps if isinstance(k, tuple) and len(k) == 2
                            and isinstance(k[0], int)))

    def _function(self, jit: bool) -> tuple[ca.Function, bool]:
        if jit:
            fj = self.compiled(False)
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
    """The kernel of ``model``, built once per machine: the symbolic Jacobian (0.1-0.3 s for NPS
    AUV II) is kept in the cache folder as the kernel's serialised Function (read back and
    deserialised in 20-50 ms; the same Function, so the same bits), keyed by ``model.f``'s
    serialised form, the CasADi version and the package's sources."""
    f = sx_function(model)
    built = {}

    def build() -> str:
        built["kernel"] = kernel = _kernel_from_graph(f)
        return json.dumps({"serialized": kernel.serialized, "rows": kernel.rows.tolist(),
                           "cols": kernel.cols.tolist()})

    recipe = f"jacobian kernel\ncasadi {ca.__version__}\nf {hashlib.sha256(f.serialize().encode()).hexdigest()}"
    text = stored_text(recipe, build, "linearisation (symbolic)")
    if "kernel" in built:
        return built["kernel"]
    data = json.loads(text)
    fn = ca.Function.deserialize(data["serialized"])
    rows, cols = (np.asarray(data[k], dtype=np.intp) for k in ("rows", "cols"))
    return JacobianKernel(fn=fn, rows=rows, cols=cols, n_x=f.size1_in(0), n_u=f.size1_in(2), n_w=f.size1_in(3),
                          serialized=data["serialized"])


def _kernel_from_graph(f: ca.Function) -> JacobianKernel:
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


@casadi_entry
def jacobian_kernel(model) -> JacobianKernel:
    """The model's :class:`JacobianKernel`, built on first use and cached with the model.

    Examples
    --------
    >>> kernel = jacobian_kernel(model)            # doctest: +SKIP
    >>> kernel.fn.n_instructions(), kernel.size    # doctest: +SKIP
    """
    return cached(model, "jacobian_kernel", lambda: _build_kernel(model))


@casadi_entry
def jacobian_sparsity(model) -> dict[str, np.ndarray]:
    """Structural nonzeros of A0, A1, B and D (``casadi.jacobian_sparsity``).

    Parameters
    ----------
    model : VehicleModel
        The symbolic model (:func:`~auv_symbolic.build_model`); no operating point is needed.

    Returns
    -------
    dict with boolean arrays ``A0`` (n, n), ``A1`` (n, n), ``B`` (n, p), ``D`` (n, m):
    True where the entry can be nonzero at some point, False where it is an
    exact zero for every state, input and disturbance.
    """
    require_members(model, MODEL_MEMBERS, "jacobian_sparsity: model", "a VehicleModel",
                    "model = auv.build_model('nps_auv2'), then jacobian_sparsity(model)")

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
def _size_class(n: int) -> int:
    """The smallest of :data:`MAP_SIZES` that holds ``n`` points (``n`` <= the largest)."""
    return next(size for size in MAP_SIZES if size >= n)


def _eval_block(kernel: JacobianKernel, X, XT, U, W, progress=None, jit: bool = False):
    """``[A0 A1 B D]`` for N points, (N, size), via the mapped Functions and their buffers.

    Full chunks of the largest map size are written by CasADi straight into the
    result; the remainder is evaluated by the smallest map that holds it, padded by
    repeating the last point (through a scratch buffer when full chunks precede it;
    a batch smaller than one chunk is evaluated into a padded result, and a view of
    its first N rows returned). Each point's Jacobian is evaluated on its own, so the
    chunking does not change a bit. Returns the array and whether the compiled
    Function was used.
    """
    N = X.shape[0]
    nnz = kernel.size
    if N == 0 or nnz == 0:
        return np.empty((N, nnz)), False
    big = MAP_SIZES[-1]
    full = (N // big) * big
    rest = N - full
    out = np.empty((N if full else _size_class(rest), nnz))
    used_jit = False
    if full:
        _, buf, trigger, used_jit = kernel.mapped(big, jit)
        for start in range(0, full, big):
            for i, A in enumerate((X, XT, U, W)):
                buf.set_arg(i, memoryview(A[start:start + big]))
            buf.set_res(0, memoryview(out[start:start + big]))
            trigger()
            if progress is not None:
                progress.update(big)
    if rest:
        size = _size_class(rest)
        _, buf, trigger, used_jit = kernel.mapped(size, jit)
        pads = [np.ascontiguousarray(np.vstack([A[full:], np.repeat(A[-1:], size - rest, axis=0)]))
                for A in (X, XT, U, W)]
        target = np.empty((size, nnz)) if full else out
        for i, A in enumerate(pads):
            buf.set_arg(i, memoryview(A))
        buf.set_res(0, memoryview(target))
        trigger()
        if full:
            out[full:] = target[:rest]
        if progress is not None:
            progress.update(rest)
    return out[:N], used_jit


_WORKER_KERNELS: dict[int, JacobianKernel] = {}


@one_thread_in_casadi  # a thread-pool executor runs the chunks one at a time
def _worker_eval(serialized: str, rows, cols, sizes, X, XT, U, W, jit: bool = False):
    """Executed in a worker: deserialize the Function once per process (and, when ``jit``,
    load its compiled code from the cache, or build it), evaluate a chunk."""
    key = hash(serialized)
    kernel = _WORKER_KERNELS.get(key)
    if kernel is None:
        fn = ca.Function.deserialize(serialized)
        kernel = JacobianKernel(fn=fn, rows=np.asarray(rows), cols=np.asarray(cols), n_x=sizes[0],
                                 n_u=sizes[1], n_w=sizes[2], serialized=serialized)
        if len(_WORKER_KERNELS) > 4:
            _WORKER_KERNELS.clear()
        _WORKER_KERNELS[key] = kernel
    if jit:
        kernel.compiled(True)
    return _eval_block(kernel, X, XT, U, W, jit=jit)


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


def require_finite_jacobians(kernel: JacobianKernel, flat: np.ndarray) -> None:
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


@casadi_entry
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
        True: evaluate the compiled Jacobian Function (loaded from the
        compiled-code cache, or built there first: a few seconds, once per
        machine; each worker process loads it too). False: CasADi's virtual
        machine. Default: compiled whenever a C compiler exists and the cache
        holds the Function; on a miss a batch of ``JIT_MIN_POINTS`` or more
        waits for the build, a smaller one runs on the virtual machine and
        starts the build in the background. The compiled code is built without
        fast-math or FMA contraction, so it gives the same bits as CasADi's
        virtual machine (tested); ``AUV_SYMBOLIC_JIT=0`` turns it off.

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
    ModelDomainError
        A point (or its delayed state) outside ``model.domain``: the bound and
        the point are named.

    Examples
    --------
    >>> batch = linearise_arrays(model, np.tile(op.x, (100, 1)), np.tile(op.u, (100, 1)))   # doctest: +SKIP
    >>> batch.A0.shape                                                                      # doctest: +SKIP
    (100, 12, 12)
    """
    if chunk_size is not None:
        chunk_size = whole_number(chunk_size, "chunk_size (points per executor task)", 1)
    require_members(model, MODEL_MEMBERS, "linearise_arrays: model", "a VehicleModel",
                    "model = auv.build_model('nps_auv2'), then linearise_arrays(model, x, u)")
    kernel = jacobian_kernel(model)
    X = np.asarray(x, dtype=float)
    if X.ndim != 2 or X.shape[1] != kernel.n_x:
        raise ShapeError(f"x must have shape (N, {kernel.n_x}), got {X.shape}")
    N = X.shape[0]
    require_memory(8.0 * N * kernel.size, f"the Jacobians of {N} points ({kernel.size} entries each)",
                   "linearise fewer points per call (in chunks of, say, 10^5)")
    X = _as_points(X, "x", N, kernel.n_x)
    U = _as_points(u, "u", N, kernel.n_u)
    W = _as_points(np.zeros(kernel.n_w) if w is None else w, "w", N, kernel.n_w)
    XT = X if x_tau is None else _as_points(x_tau, "x_tau", N, kernel.n_x)
    if getattr(model, "domain", None) is not None:  # outside it the Jacobians are NaN or meaningless
        delayed = None if XT is X or np.array_equal(XT, X) else XT.T
        check_domain(model, X.T, U.T, W.T, delayed, what="linearise")
    if jit is None:  # the virtual machine only until the compiled code exists
        use_jit = kernel.compiled(True if N >= JIT_MIN_POINTS else "background") is not None
    else:
        use_jit = bool(jit) and kernel.compiled(True) is not None
    show = (N >= 20000) if progress is None else bool(progress)
    bar = None
    if show:
        from tqdm.auto import tqdm
        bar = tqdm(total=N, desc="linearise", unit="pt")
    try:
        if executor is None:
            nzs, used = _eval_block(kernel, X, XT, U, W, bar, jit=use_jit)
        else:
            collect_garbage_under_lock()
            workers = int(getattr(executor, "_max_workers", 0) or 2)
            size = chunk_size or max(1, math.ceil(N / (2 * workers)))
            futures = []
            for start in range(0, N, size):
                sl = slice(start, min(start + size, N))
                futures.append((sl, executor.submit(
                    _worker_eval, kernel.serialized, kernel.rows, kernel.cols,
                    (kernel.n_x, kernel.n_u, kernel.n_w), X[sl], XT[sl], U[sl], W[sl], use_jit)))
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
    require_finite_jacobians(kernel, nzs)
    nzs.setflags(write=False)  # a result object: its arrays are read-only views
    A0, A1, B, D = kernel.split(nzs)
    return JacobianBatch(A0=A0, A1=A1, B=B, D=D, state_names=tuple(model.state_names),
                         input_names=tuple(model.input_names),
                         disturbance_names=tuple(model.disturbance_names),
                         method="casadi-jit-c" if used else "casadi-sx-vm")


