"""The result of a simulation: arrays on the grid, names, counters, dense output."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from .._arrays import FrozenArrays, readonly
from .._names import indices_of
from ..errors import ArgumentValueError
from .radau import lagrange_matrix

#: the array attributes (each read-only; x_tilde, nodes and blocks may be None)
_ARRAYS = ("t", "x", "x_dev", "u", "u_dev", "w", "d", "y", "x_tilde", "nodes", "blocks")
_NAMES = ("state_names", "input_names", "disturbance_names", "output_names", "law_state_names")


@dataclass(frozen=True, eq=False)
class Trajectory(FrozenArrays):
    """A simulated run (time along the last axis, as ``solve_ivp``).

    Frozen: every array is read-only (after unpickling too), and a
    trajectory pickles, its dense output included.

    Attributes
    ----------
    t : (N,) ndarray
        Grid times (s), ``t[k] = k h``.
    x : (n, N) ndarray
        States as integrated: deviations for a linear plant, absolute states
        for a nonlinear one (SI units, rad).
    x_dev : (n, N) ndarray
        Deviation from the plant's reference trajectory (equals ``x`` for a linear plant).
    u, u_dev : (p, N) ndarray
        Inputs applied to the plant (after saturation and actuator dynamics),
        absolute / deviation from trim.
    w : (m, N) ndarray
        Exosystem state.
    d : (n_d, N) ndarray
        Plant disturbance channels driven by the exosystem, ``H w`` (deviation from ``op.w``).
    y : (q, N) ndarray
        Outputs (``C x`` for a linear plant, the states for a nonlinear one).
    x_tilde : (n_law, N) ndarray or None
        The law's transformed state ``x + int expm(A(t - tau - h)) A1 x(h) dh``.
    state_names, input_names, disturbance_names, output_names : tuple of str
    law_state_names : tuple of str
    counters : dict
        ``nsteps``, ``nfev`` (right-hand-side evaluations, per stage), ``njev``,
        ``newton`` (the variant that ran: ``"frozen"``, ``"exact"``, ...; ``"matrix"`` for
        the linear step matrix), ``newton_iterations`` (per step, fixed), ``newton_residual_max``,
        ``mode`` (``"linear"``, ``"jit"``, ``"casadi"``), ``builds`` (steps this call built:
        0 when every step came from the cache), ``build_time``, ``compile_time``, ``run_time``
        (s), ``steps_run`` (every step computed, the error estimate's and retries included),
        ``h``, ``h_tried``, ``stages``, ``n_delay``, and the error estimate's counters.
    success : bool
    message : str
    h : float
        Step (s).
    tau : float
        Plant delay (s).
    nodes : (s + 1,) ndarray
        Collocation nodes ``[0, c_1..c_s]`` of the dense output.
    block_start : float
        Start time (s) of the first block (``-tau`` or earlier: the history is covered).
    blocks : (n_blocks, s + 1, n) ndarray
        Deviation values at the nodes of every step, history steps first.
    reference : callable or None
        ``t -> x*(t)`` (n, M), the plant's trim trajectory; None when it is
        zero (linear plant): ``x = x_dev + reference(t)``.
    error_estimate : float
        Estimated largest error of ``x`` over the grid (state units: m, rad, m/s, ...),
        from the same run at another step (see :func:`~auv_symbolic.simulate.simulate`,
        ``rtol``); NaN when not estimated. ``counters`` say how: ``error_estimate_h``
        (the other run's step), ``error_tolerance`` (what it was held to), ``rtol``, ``atol``.

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> traj = auv.simulate(auv.LinearPlant(lin), None, t_end=1.0, history=[1.0])
    >>> traj.x.shape, traj.x.flags.writeable
    ((1, 101), False)
    """

    t: np.ndarray
    x: np.ndarray
    x_dev: np.ndarray
    u: np.ndarray
    u_dev: np.ndarray
    w: np.ndarray
    d: np.ndarray
    y: np.ndarray
    x_tilde: np.ndarray | None
    state_names: tuple
    input_names: tuple
    disturbance_names: tuple
    output_names: tuple
    law_state_names: tuple = ()
    counters: Mapping[str, Any] = field(default_factory=dict)
    success: bool = True
    message: str = ""
    h: float = 0.0
    tau: float = 0.0
    nodes: np.ndarray | None = None
    block_start: float = 0.0
    blocks: np.ndarray | None = None
    reference: Callable[[Any], np.ndarray] | None = None
    error_estimate: float = math.nan

    def __post_init__(self) -> None:
        fields = vars(self)
        for name in _ARRAYS:
            if fields[name] is not None:
                object.__setattr__(self, name, readonly(fields[name], np.asarray(fields[name]).dtype))
        for name in _NAMES:
            object.__setattr__(self, name, tuple(fields[name]))
        object.__setattr__(self, "counters", dict(self.counters))

    # -- dense output ------------------------------------------------------
    def __call__(self, t) -> np.ndarray:
        """States (as in ``x``) at time(s) ``t`` from the collocation polynomials.

        Covers ``[-tau, t[-1]]`` (the history blocks included). Returns (n,) for
        a scalar ``t``, (n, M) for an array.
        """
        return self._dense(t, absolute=True)

    def dense_dev(self, t) -> np.ndarray:
        """Deviation states at ``t`` (dense output)."""
        return self._dense(t, absolute=False)

    def _dense(self, t, absolute: bool) -> np.ndarray:
        scalar = np.ndim(t) == 0
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if self.blocks is None:
            raise ArgumentValueError("this trajectory holds no collocation data for dense output (it was built "
                                     "without blocks): only the grid values t, x, ... are available")
        lo, hi = self.block_start, self.block_start + self.h * self.blocks.shape[0]
        tol = 1e-9 * max(1.0, abs(hi))
        if tt.size and (tt.min() < lo - tol or tt.max() > hi + tol):
            raise ArgumentValueError(f"dense output covers [{lo:g}, {hi:g}] s, asked for [{tt.min():g}, "
                                     f"{tt.max():g}] s: ask for times in that span")
        pos = (tt - lo) / self.h
        k = np.clip(np.floor(pos).astype(int), 0, self.blocks.shape[0] - 1)
        theta = pos - k
        # a time on a grid point belongs to the step it ends (stage c_s = 1)
        on_grid = (np.abs(theta) < 1e-12) & (k > 0)
        k = np.where(on_grid, k - 1, k)
        theta = np.where(on_grid, 1.0, theta)
        # every time at once: the basis at each theta (M, q) against its step's block (M, q, n)
        out = np.einsum("mq,mqn->nm", lagrange_matrix(self.nodes, theta), self.blocks[k])
        if absolute and self.reference is not None:
            out = out + self.reference(tt)
        return out[:, 0] if scalar else out

    # -- export ------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (names with every array) for JSON."""
        out = {
            "t": self.t.tolist(),
            "state_names": list(self.state_names), "input_names": list(self.input_names),
            "disturbance_names": list(self.disturbance_names), "output_names": list(self.output_names),
            "law_state_names": list(self.law_state_names),
            "x": self.x.tolist(), "x_dev": self.x_dev.tolist(), "u": self.u.tolist(), "u_dev": self.u_dev.tolist(),
            "w": self.w.tolist(), "d": self.d.tolist(), "y": self.y.tolist(),
            "x_tilde": None if self.x_tilde is None else self.x_tilde.tolist(),
            "counters": {k: (v.item() if isinstance(v, np.generic) else v) for k, v in self.counters.items()},
            "success": bool(self.success), "message": self.message, "h": self.h, "tau": self.tau,
            "error_estimate": None if math.isnan(self.error_estimate) else float(self.error_estimate),
        }
        return out

    def to_npz(self, path) -> Any:
        """Write the arrays and names to ``path`` (.npz), atomically."""
        from ..io import atomic_save_npz

        fields = vars(self)
        arrays = {k: fields[k] for k in ("t", "x", "x_dev", "u", "u_dev", "w", "d", "y")}
        if self.x_tilde is not None:
            arrays["x_tilde"] = self.x_tilde
        for k in _NAMES:
            arrays[k] = np.array(fields[k], dtype=str)
        arrays["counters_json"] = np.array(json.dumps(
            {k: (v.item() if isinstance(v, np.generic) else v) for k, v in self.counters.items()}))
        return atomic_save_npz(path, **arrays)

    def state(self, name: str) -> np.ndarray:
        """One state's row of ``x`` by name."""
        return self.x[indices_of([name], self.state_names, "state")[0]]

    def input(self, name: str) -> np.ndarray:
        """One input's row of ``u`` by name."""
        return self.u[indices_of([name], self.input_names, "input")[0]]

    def __repr__(self) -> str:
        return (f"Trajectory(t=[{self.t[0]:g}, {self.t[-1]:g}] s, {self.t.size} points, "
                f"states={len(self.state_names)}, success={self.success}, h={self.h:g})")

    #: the signal groups of :meth:`columns`, in their column order
    TABLE_GROUPS = ("x", "x_dev", "u", "u_dev", "w", "d", "y", "x_tilde")

    def columns(self, groups=None) -> tuple[list[str], np.ndarray]:
        """The run as a table: column names and an (N, k) array, time first.

        Columns are ``t`` (s), then ``<group>.<name>`` for each signal of each
        group: ``x.theta``, ``x_dev.theta``, ``u.delta_s``, ``d.Z_ext``,
        ``y.z_d``, ``x_tilde.w``; the exosystem state is ``w.1``, ``w.2``, ...
        Units are the package's: SI, angles in rad, shaft speed in rpm.

        Parameters
        ----------
        groups : sequence of str, optional
            Any of :attr:`TABLE_GROUPS` (default: all, ``x_tilde`` when the run had a law).
        """
        groups = [g for g in self.TABLE_GROUPS if g != "x_tilde" or self.x_tilde is not None] \
            if groups is None else list(groups)
        names = {"x": self.state_names, "x_dev": self.state_names, "u": self.input_names,
                 "u_dev": self.input_names, "d": self.disturbance_names, "y": self.output_names,
                 "x_tilde": self.law_state_names, "w": tuple(str(k + 1) for k in range(self.w.shape[0]))}
        header, blocks = ["t"], [self.t[None, :]]
        for g in groups:
            if g not in names or getattr(self, g) is None:
                raise ArgumentValueError(f"unknown or empty signal group {g!r}; choose from "
                                         f"{', '.join(k for k in self.TABLE_GROUPS if getattr(self, k) is not None)}")
            header += [f"{g}.{n}" for n in names[g]]
            blocks.append(np.asarray(getattr(self, g), dtype=float).reshape(len(names[g]), self.t.size))
        return header, np.vstack(blocks).T

    def to_csv(self, path, groups=None):
        """Write :meth:`columns` as CSV (a header line, then one row per grid time, 17 digits), atomically.

        Examples
        --------
        >>> from auv_symbolic.examples import liu2022
        >>> import auv_symbolic as auv, tempfile, os
        >>> traj = auv.simulate(auv.LinearPlant(liu2022.model()), liu2022.design(), w0=[1.0, 1.0], t_end=1.0)
        >>> path = traj.to_csv(os.path.join(tempfile.mkdtemp(), "run.csv"))
        >>> open(path).readline().split(",")[:3]
        ['t', 'x.x1', 'x.x2']
        """
        import io

        from ..io import atomic_write_text

        header, table = self.columns(groups)
        buffer = io.StringIO()
        np.savetxt(buffer, table, delimiter=",", fmt="%.17g", header=",".join(header), comments="")
        return atomic_write_text(path, buffer.getvalue())

    def to_dataframe(self, groups=None):
        """:meth:`columns` as a ``pandas.DataFrame`` indexed by ``t`` (s); needs pandas.

        Raises
        ------
        ImportError
            pandas is not installed (``pip install pandas``).

        Examples
        --------
        >>> df = traj.to_dataframe()                  # doctest: +SKIP
        >>> df["x.theta"].plot()                      # doctest: +SKIP
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Trajectory.to_dataframe needs pandas: pip install pandas "
                              "(or write the run with Trajectory.to_csv)") from None
        header, table = self.columns(groups)
        return pd.DataFrame(table[:, 1:], columns=header[1:], index=pd.Index(table[:, 0], name="t"))
