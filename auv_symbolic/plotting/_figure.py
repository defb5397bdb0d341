"""Figure creation without pyplot's global state, and figures that show themselves.

The plotting helpers build their figures outside pyplot (no figure registry
to fill up, nothing shared between figures). Such a figure is no pyplot
figure, so IPython's inline backend, which displays what pyplot holds, never
shows it; :class:`InlineFigure` therefore carries its own rich display: a
``_repr_png_`` that IPython calls when a cell ends in the figure (or on
``display(fig)``), in JupyterLab, Notebook, VS Code and in HTML exported by
nbconvert, whatever the matplotlib backend (``Agg`` included). Where the inline
backend is active it formats the figure itself (it registers a PNG printer for
every ``Figure``), with the same result.
"""

from __future__ import annotations

import io

from matplotlib.figure import Figure

__all__ = ["InlineFigure", "new_figure"]


class InlineFigure(Figure):
    """A ``matplotlib.figure.Figure`` that displays itself as PNG in notebooks.

    Everything else is that of ``Figure`` (``savefig``, ``axes``, ...); it is
    not registered with pyplot, so it is never shown by ``plt.show()`` and
    never accumulates in pyplot's figure list.

    Examples
    --------
    >>> fig, ax = new_figure()
    >>> fig._repr_png_()[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
    True
    """

    def _repr_png_(self) -> bytes:
        buffer = io.BytesIO()
        self.savefig(buffer, format="png")
        return buffer.getvalue()


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=(7.0, 4.5), sharex=False, squeeze=True):
    """An :class:`InlineFigure` with a grid of Axes, not registered with pyplot.

    Parameters
    ----------
    nrows, ncols : int
        Grid of Axes.
    figsize : (float, float)
        Width and height (inches).
    sharex : bool
        Share the x axis between the Axes.
    squeeze : bool
        As for ``Figure.subplots``: a single Axes rather than a 1x1 array.

    Returns
    -------
    fig, axes

    Examples
    --------
    >>> fig, axes = new_figure(2, 1, sharex=True)
    >>> len(fig.axes)
    2
    """
    fig = InlineFigure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=squeeze)
    return fig, axes
