"""Figures of linear models: the open-loop spectrum (characteristic roots of the
delayed plant), eigenvalues of the delay-free limit against speed, and the
sparsity pattern of a Jacobian. Each function takes an optional ``ax`` and
returns the Figure; no pyplot state is touched."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..linear.roots import characteristic_roots
from ._figure import new_figure
from .roots import draw_root_layers

__all__ = ["plot_eigenvalues", "plot_eigenvalues_vs_speed", "plot_sparsity", "open_loop_eigenvalues"]


def open_loop_eigenvalues(lin) -> np.ndarray:
    """Eigenvalues of the delay-free limit ``A0 + A1`` (1/s), sorted by real part, descending."""
    ev = np.linalg.eigvals(np.asarray(lin.A0) + np.asarray(lin.A1))
    return ev[np.argsort(-ev.real, kind="stable")]


def _axes(ax, **kwargs):
    if ax is None:
        fig, ax = new_figure(**kwargs)
        return fig, ax
    return ax.figure, ax


def plot_eigenvalues(lin, ax=None, *, label: str | None = None, show_a0: bool = False, roots=None,
                     count: int | None = None):
    """Open-loop spectrum in the complex plane: the characteristic roots of the delayed plant.

    With a delay the plant's spectrum is the roots of
    ``det(s I - A0 - A1 exp(-s tau)) = 0`` (:func:`auv_symbolic.characteristic_roots`),
    drawn with the eigenvalues of the delay-free limit ``A0 + A1`` for
    reference; without one it is ``eig(A0)``. Every point is inside the frame
    (an inset zooms near the imaginary axis when far roots stretch it).

    Parameters
    ----------
    lin : LinearDelayModel
    ax : matplotlib Axes, optional
    label : str, optional
        Legend label of the plant's roots (eigenvalues without a delay).
    show_a0 : bool
        With a delay, also mark ``eig(A0)`` (the instantaneous part alone).
    roots : CharacteristicRoots or array_like, optional
        Characteristic roots already computed (1/s); computed when omitted.
    count : int, optional
        How many rightmost roots to compute (default ``n + 6``).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> fig = plot_eigenvalues(lin)            # doctest: +SKIP
    >>> atomic_savefig(fig, "eigenvalues.png")  # doctest: +SKIP
    """
    fig, ax = _axes(ax, figsize=(6.5, 4.8))
    delayed = bool(getattr(lin, "has_delay", False))
    limit = open_loop_eigenvalues(lin)
    if delayed:
        if roots is None:
            roots = characteristic_roots(lin, count=count or lin.n_states + 6)
        plant = np.asarray(roots, dtype=complex).ravel()
        layers = [(plant, dict(marker="x", ls="none", ms=8, mew=1.5, color="C0",
                               label=label or f"characteristic roots, delay tau = {lin.tau:g} s")),
                  (limit, dict(marker="o", ls="none", mfc="none", ms=7, color="0.55",
                               label="delay-free limit eig(A0 + A1), for reference"))]
        if show_a0:
            e0 = np.linalg.eigvals(lin.A0)
            layers.append((e0, dict(marker="s", ls="none", mfc="none", ms=6, color="C1",
                                    label="eig(A0), instantaneous part")))
    else:
        plant = limit
        layers = [(plant, dict(marker="x", ls="none", ms=8, mew=1.5, color="C0", label=label or "eig(A0)"))]
    draw_root_layers(ax, layers, near=np.concatenate([plant[plant.real > _near_cut(plant)], limit]))
    zeros = int(np.sum(np.abs(limit) < 1e-9))  # s = 0 solves both: det(-A0 - A1) = 0
    title = "open-loop characteristic roots of the delayed plant" if delayed else "open-loop eigenvalues"
    speed = _speed_of(lin)
    if speed is not None:
        title += f" at {speed:g} m/s"
    if zeros:
        title += f" ({zeros} at the origin)"
    ax.set_title(title, fontsize=10)
    return fig


def _near_cut(points: np.ndarray) -> float:
    """Real part right of which roots count as near the imaginary axis: within a tenth of the
    spread of the rightmost root (the inset zooms on them)."""
    if points.size < 2:
        return -np.inf
    right = points.real.max()
    return right - 0.1 * np.ptp(points.real)


def _speed_of(lin) -> float | None:
    """The trim speed (m/s) of the model's operating point, if it has one with a speed."""
    op = lin.operating_point
    # every trim condition has a speed; a condition read from a file may be plain data
    speed = getattr(op.condition, "speed", None) if op is not None else None
    return None if speed is None else float(speed)


def plot_eigenvalues_vs_speed(speeds: Sequence[float], lins: Sequence, ax=None, *, part: str = "real",
                              skip_zero: bool = True):
    """Open-loop eigenvalues (delay-free limit) against trim speed.

    Parameters
    ----------
    speeds : sequence of float
        Trim speeds (m/s), one per model.
    lins : sequence of LinearDelayModel
    ax : matplotlib Axes, optional
    part : {"real", "imag"}
        Plot the real parts (damping, 1/s) or the imaginary parts (rad/s).
    skip_zero : bool
        Leave out the eigenvalues at the origin (the position and heading integrators).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if len(speeds) != len(lins):
        from ..errors import ShapeError
        raise ShapeError(f"{len(speeds)} speeds for {len(lins)} linear models")
    fig, ax = _axes(ax, figsize=(7.0, 4.5))
    xs, ys, cs = [], [], []
    for s, lin in zip(speeds, lins):
        ev = open_loop_eigenvalues(lin)
        if skip_zero:
            ev = ev[np.abs(ev) >= 1e-9]
        xs.extend([s] * ev.size)
        ys.extend(ev.real if part == "real" else ev.imag)
        cs.extend(np.abs(ev.imag) > 1e-9)
    xs, ys, cs = np.asarray(xs), np.asarray(ys), np.asarray(cs, dtype=bool)
    ax.scatter(xs[~cs], ys[~cs], s=14, marker="o", label="real eigenvalue")
    ax.scatter(xs[cs], ys[cs], s=22, marker="x", label="complex pair")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("trim speed (m/s)")
    ax.set_ylabel("Re(eigenvalue) (1/s)" if part == "real" else "Im(eigenvalue) (rad/s)")
    ax.set_title("delay-free limit eig(A0 + A1) against speed" if any(getattr(m, "has_delay", False) for m in lins)
                 else "open-loop eigenvalues against speed")
    ax.legend(loc="best", fontsize="small")
    return fig


def plot_sparsity(lin, matrix: str = "A0", ax=None, *, structure: np.ndarray | None = None):
    """Nonzero pattern of ``lin.<matrix>`` with state/input names on the axes.

    Parameters
    ----------
    lin : LinearDelayModel
    matrix : {"A0", "A1", "B", "D"}
    ax : matplotlib Axes, optional
    structure : bool array, optional
        Structural nonzeros (``jacobian_sparsity(model)[matrix]``); entries that
        can be nonzero but are zero at this point are drawn in light grey.

    Returns
    -------
    matplotlib.figure.Figure
    """
    M = np.asarray(getattr(lin, matrix))
    fig, ax = _axes(ax, figsize=(6.5, 5.5))
    img = np.zeros(M.shape)
    if structure is not None:
        img[np.asarray(structure, dtype=bool)] = 0.35
    img[M != 0.0] = 1.0
    ax.imshow(img, cmap="Greys", vmin=0.0, vmax=1.0, interpolation="nearest")
    rows = list(lin.state_names)
    cols = {"A0": rows, "A1": rows, "B": list(lin.input_names), "D": list(lin.disturbance_names)}.get(matrix, rows)
    ax.set_yticks(range(len(rows)), rows, fontsize="small")
    ax.set_xticks(range(len(cols)), cols, rotation=60, ha="right", fontsize="small")
    ax.set_xticks(np.arange(-0.5, len(cols)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(rows)), minor=True)
    ax.grid(which="minor", color="0.85", lw=0.5)
    ax.tick_params(which="minor", length=0)
    nnz = int(np.count_nonzero(M))
    ax.set_title(f"sparsity of {matrix}: {nnz} of {M.size} entries nonzero")
    return fig
