"""Figure creation without pyplot's global state."""

from __future__ import annotations

from matplotlib.figure import Figure


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=(7.0, 4.5), sharex=False, squeeze=True):
    """A ``Figure`` with a grid of Axes, not registered with pyplot.

    Returns
    -------
    fig, axes
    """
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=squeeze)
    return fig, axes
