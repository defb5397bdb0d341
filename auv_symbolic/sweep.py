"""Sweeps over speed x delay x disturbance amplitude, serial or on any executor.

Each (speed, tau) cell is one task: build the delayed model, trim, linearise,
design the law on the demo's subsystem against the demo's wave exosystem, and
simulate the linear and the nonlinear closed loop at every amplitude. A task
is a plain function of plain data, so it runs the same in this process, in a
``ProcessPoolExecutor`` or on a Dask cluster (``client.get_executor()``), and
gives the same numbers: the computation is deterministic and nothing depends
on where it runs.

Parallel speed comes from processes. CasADi is not thread-safe, so threads
of one process (a thread pool, a Dask worker with several threads) run the
cells one after another (see ``_casadi_lock``); give Dask workers one
thread each (``dask worker --nthreads 1``, as the local cluster of
``auv-symbolic sweep --executor dask`` does) and as many processes as cores.
"""

from __future__ import annotations

import itertools
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, replace
from typing import Any, Sequence

import numpy as np

from ._casadi_lock import collect_garbage_under_lock, one_thread_in_casadi, results_in_order
from .errors import AuvSymbolicError, ShapeError
from .pipeline import DemoConfig, closed_loop_margin, design_on_subsystem, simulator_pool, step_for


@dataclass(frozen=True)
class SweepResult:
    """Stability margin and linear-vs-nonlinear error over a grid.

    Attributes
    ----------
    speeds : (ns,) ndarray
        Trim speeds (m/s).
    taus : (nt,) ndarray
        State delays (s).
    amplitudes : (na,) ndarray
        Scale factors of the wave state.
    margin : (ns, nt) ndarray
        Real part of the rightmost closed-loop root (1/s): the largest of
        ``Re eig(A - B K)`` and of the uncontrolled roots. Negative is stable.
        NaN where the design failed.
    error : (ns, nt, na) ndarray
        Largest relative difference between the nonlinear and the linear
        closed loop over the subsystem's states. NaN where a run failed.
    messages : dict
        ``"speed,tau[,amplitude]" -> message`` of every failed cell.
    """

    speeds: np.ndarray
    taus: np.ndarray
    amplitudes: np.ndarray
    margin: np.ndarray
    error: np.ndarray
    messages: dict

    def to_dict(self) -> dict[str, Any]:
        return {"speeds": self.speeds.tolist(), "taus": self.taus.tolist(),
                "amplitudes": self.amplitudes.tolist(), "margin": self.margin.tolist(),
                "error": self.error.tolist(), "messages": dict(self.messages)}


@one_thread_in_casadi  # a threaded executor (a Dask worker) runs cells one at a time
def sweep_cell(config: dict, amplitudes: Sequence[float]) -> dict[str, Any]:
    """One (speed, tau) cell of the sweep; plain data in and out (picklable).

    Parameters
    ----------
    config : dict
        ``DemoConfig`` fields (``asdict``).
    amplitudes : sequence of float

    Returns
    -------
    dict
        ``margin`` (float), ``error`` (list over amplitudes), ``messages``.
    """
    import auv_symbolic as auv
    from .compare import compare

    cfg = DemoConfig(**config)
    out: dict[str, Any] = {"margin": float("nan"), "error": [float("nan")] * len(amplitudes), "messages": {}}
    try:
        vehicle = auv.load_vehicle(cfg.vehicle)
        model = auv.build_model(vehicle, delay=auv.StateDelay(tau=cfg.tau, terms=tuple(cfg.delay_terms)))
        op = auv.trim(model, auv.StraightLevel(speed=cfg.speed, depth=cfg.depth))
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an uncontrolled root near the axis shows in the margin itself
            lin_full, lin, waves, law = design_on_subsystem(cfg, vehicle, model, op)
    except AuvSymbolicError as exc:
        out["messages"]["design"] = f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
        return out
    out["margin"] = closed_loop_margin(law, lin)
    linear_plant = auv.LinearPlant(lin_full)  # the law acts by name on the whole linearised vehicle
    nonlinear_plant = auv.NonlinearPlant(model, op, saturation=True if cfg.saturation else None)
    sim = simulator_pool(waves, waves.w0, cfg.t_end, cfg.step)
    for k, a in enumerate(amplitudes):
        try:
            lin_traj = sim(linear_plant, law, a)
            nl_traj = sim(nonlinear_plant, law, a)
            out["error"][k] = compare(lin_traj, nl_traj, states=cfg.states, inputs=cfg.inputs).max_rel
        except AuvSymbolicError as exc:
            out["messages"][f"{a:g}"] = f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
    return out


def run_sweep(base: DemoConfig, speeds: Sequence[float], taus: Sequence[float], amplitudes: Sequence[float],
              executor: Executor | None = None, max_step: float = 0.02, progress: bool = True) -> SweepResult:
    """Stability margin and linear-vs-nonlinear error over speeds x delays x amplitudes.

    Parameters
    ----------
    base : DemoConfig
        Everything but speed, tau and step (those come from the grid).
    speeds : sequence of float
        Trim speeds (m/s), > 0.
    taus : sequence of float
        State delays (s), > 0.
    amplitudes : sequence of float
        Scale factors of the wave state, > 0.
    executor : concurrent.futures.Executor, optional
        Where the cells run (``ProcessPoolExecutor``, ``client.get_executor()``
        of a Dask cluster, ...); serial in this process when omitted. Cells
        that share a process run one at a time (CasADi is not thread-safe).
    max_step : float
        Upper bound of the collocation step (s); the step divides each tau.
    progress : bool
        tqdm progress over the cells.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> res = run_sweep(DemoConfig(t_end=10.0), [1.0, 1.5], [0.1, 0.2], [0.3, 1.0])  # doctest: +SKIP
    """
    from tqdm.auto import tqdm

    speeds, taus, amplitudes = (np.asarray(v, dtype=float).reshape(-1) for v in (speeds, taus, amplitudes))
    for name, values in (("speeds", speeds), ("taus", taus), ("amplitudes", amplitudes)):
        if values.size == 0 or not np.all(np.isfinite(values)) or np.any(values <= 0):
            raise ShapeError(f"{name} must be positive finite numbers, got {values.tolist()}")
    cells = list(itertools.product(range(speeds.size), range(taus.size)))
    configs = [asdict(replace(base, speed=float(speeds[i]), tau=float(taus[j]),
                              step=step_for(float(taus[j]), max_step))) for i, j in cells]
    amps = amplitudes.tolist()
    if executor is None:
        results = [sweep_cell(c, amps) for c in tqdm(configs, desc="sweep", unit="cell", disable=not progress)]
    else:
        collect_garbage_under_lock()
        futures = [executor.submit(sweep_cell, c, amps) for c in configs]
        results = list(tqdm(results_in_order(futures), total=len(futures), desc="sweep", unit="cell",
                            disable=not progress))
    margin = np.full((speeds.size, taus.size), np.nan)
    error = np.full((speeds.size, taus.size, amplitudes.size), np.nan)
    messages = {}
    for (i, j), res in zip(cells, results):
        margin[i, j] = res["margin"]
        error[i, j] = res["error"]
        for key, message in res["messages"].items():
            messages[f"{speeds[i]:g},{taus[j]:g},{key}"] = message
    return SweepResult(speeds, taus, amplitudes, margin, error, messages)


def plot_sweep(result: SweepResult, fig=None):
    """Heatmaps: stability margin over (speed, tau), and the linear-vs-nonlinear error per amplitude.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .plotting._figure import new_figure

    n = 1 + result.amplitudes.size
    if fig is None:
        fig, axes = new_figure(1, n, figsize=(3.6 * n + 0.6, 3.4), squeeze=False)
    else:
        fig.clf()
        axes = fig.subplots(1, n, squeeze=False)
    axes = axes[0]
    extent_labels = dict(xticks=range(result.taus.size), yticks=range(result.speeds.size))

    def heat(ax, values, title, cmap, log=False):
        from matplotlib.colors import LogNorm
        finite = values[np.isfinite(values)]
        norm = None
        if log and finite.size and np.all(finite > 0):
            norm = LogNorm(vmin=finite.min(), vmax=max(finite.max(), finite.min() * 1.0001))
        im = ax.imshow(values, origin="lower", aspect="auto", cmap=cmap, norm=norm)
        ax.set(**extent_labels)
        ax.set_xticklabels([f"{t:g}" for t in result.taus])
        ax.set_yticklabels([f"{s:g}" for s in result.speeds])
        ax.set_xlabel("tau (s)")
        ax.set_ylabel("speed (m/s)")
        ax.set_title(title, fontsize=9)
        for (i, j), v in np.ndenumerate(values):
            ax.text(j, i, "fail" if not np.isfinite(v) else f"{v:.2g}", ha="center", va="center", fontsize=7,
                    bbox=dict(facecolor="white", alpha=0.7, linewidth=0, pad=1.5))  # readable on any colour
        fig.colorbar(im, ax=ax, shrink=0.85)

    heat(axes[0], result.margin, "rightmost closed-loop root (1/s)", "viridis_r")
    for k, a in enumerate(result.amplitudes):
        heat(axes[k + 1], result.error[:, :, k], f"max rel. nonlinear-linear diff\namplitude {a:g}", "magma_r",
             log=True)
    return fig
