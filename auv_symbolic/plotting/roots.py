"""Points in the complex plane (characteristic roots, eigenvalues), every one
inside the frame, with a zoomed inset when the points that matter sit in a
small corner of a frame stretched by roots far to the left."""

from __future__ import annotations

import numpy as np

__all__ = ["draw_root_layers"]


def draw_root_layers(ax, layers, *, near=None, inset: bool | None = None) -> None:
    """Draw ``layers`` of complex points on ``ax``, framed so that every point shows.

    Parameters
    ----------
    ax : matplotlib Axes
    layers : sequence of (complex ndarray, dict)
        Points (1/s) and the keyword arguments of ``ax.plot`` for them (a ``label`` each).
    near : complex ndarray, optional
        The points an inset zooms on (default: those within a tenth of the
        spread of the rightmost one).
    inset : bool, optional
        Force the inset on or off; by default it is drawn when ``near`` spans
        less than a tenth of the frame.

    Examples
    --------
    >>> from auv_symbolic.plotting import new_figure
    >>> fig, ax = new_figure()
    >>> draw_root_layers(ax, [(np.array([-1 + 1j, -1 - 1j, -40 + 60j]), dict(marker="x", ls="none", label="roots"))])
    >>> len(ax.child_axes)
    1
    """
    _plot_layers(ax, layers)
    ax.set_xlabel("Re s (1/s)")
    ax.set_ylabel("Im s (rad/s)")
    near = _rightmost(layers) if near is None else np.asarray(near, dtype=complex).ravel()
    corners = _corners_by_emptiness(ax, layers) if layers else [0, 1, 2, 3]
    legend_loc = "best"
    if near.size and (inset or inset is None and _needs_inset(ax, near)):
        cx, cy = _CORNERS[corners[0]]
        zoom = ax.inset_axes([cx, cy, _INSET, _INSET], zorder=5)
        legend_loc = _CORNER_LOC[corners[1]]
        _plot_layers(zoom, layers, grid=False)
        _frame(zoom, np.concatenate([near, [0j]]))  # the imaginary axis is the reference
        zoom.tick_params(labelsize=7)
        zoom.set_title("zoom near the imaginary axis", fontsize=7)
        ax.indicate_inset_zoom(zoom, edgecolor="0.4")
    if layers:
        ax.legend(loc=legend_loc, fontsize=8)


def _plot_layers(ax, layers, grid: bool = True) -> None:
    for points, style in layers:
        ax.plot(points.real, points.imag, **style)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.4)
    if grid:
        ax.grid(True, alpha=0.3)
    allp = np.concatenate([p for p, _ in layers]) if layers else np.zeros(0, complex)
    _frame(ax, np.concatenate([allp, [0j]]))


def _frame(ax, points: np.ndarray, pad: float = 0.08) -> None:
    """Limits that hold every point (and the origin's axes) with a margin."""
    re, im = points.real, points.imag
    span_re = max(float(np.ptp(re)), 1e-3 * max(1.0, float(np.abs(re).max(initial=0.0))), 1e-6)
    span_im = max(float(np.ptp(im)), 0.2 * span_re, 1e-6)
    ax.set_xlim(re.min() - pad * span_re, re.max() + pad * span_re)
    ax.set_ylim(im.min() - pad * span_im, im.max() + pad * span_im)


def _rightmost(layers) -> np.ndarray:
    """The roots within a tenth of the spread of the rightmost one (when no eigenvalues are given)."""
    allp = np.concatenate([p for p, _ in layers]) if layers else np.zeros(0, complex)
    if allp.size < 2:
        return allp
    cut = allp.real.max() - 0.1 * np.ptp(allp.real)
    return allp[allp.real >= cut]


def _needs_inset(ax, near: np.ndarray) -> bool:
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    return (np.ptp(near.real) < 0.1 * (x1 - x0)) and (np.ptp(near.imag) < 0.1 * (y1 - y0) or np.ptp(near.imag) == 0)


_INSET = 0.42
#: lower-left corners (axes fraction) of the four inset places, and the legend location in each
_CORNERS = [(0.55, 0.55), (0.03, 0.55), (0.55, 0.03), (0.03, 0.03)]
_CORNER_LOC = ["upper right", "upper left", "lower right", "lower left"]


def _corners_by_emptiness(ax, layers) -> list[int]:
    """Indices of :data:`_CORNERS`, the corner holding the fewest points first."""
    allp = np.concatenate([p for p, _ in layers])
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    fx, fy = (allp.real - x0) / (x1 - x0), (allp.imag - y0) / (y1 - y0)
    counts = [int(np.sum((fx >= cx - 0.03) & (fx <= cx + _INSET + 0.03) & (fy >= cy - 0.03)
                         & (fy <= cy + _INSET + 0.03))) for cx, cy in _CORNERS]
    return sorted(range(4), key=lambda k: (counts[k], k))
