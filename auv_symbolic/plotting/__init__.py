"""Matplotlib figures. Every function takes an optional ``ax`` (or ``fig``) and
returns the figure. A figure made here is an :class:`InlineFigure`: a
``matplotlib.figure.Figure`` outside pyplot (nothing registered, nothing
shared between figures) that shows itself as PNG when a notebook cell ends in
it, in Jupyter and in HTML exported by nbconvert. Axes carry symbols and units
(:func:`~.signals.signal_label`): SI units, angles and fin deflections in degrees.

Modules: :mod:`.trajectory` (time histories), :mod:`.compare` (linear against
nonlinear), :mod:`.linear` (spectra of linear models, sparsity),
:mod:`.spectra` (root maps of the law, wave spectra), :mod:`.roots` (framing
points in the complex plane), :mod:`.signals` (labels and units).
"""

from ._figure import InlineFigure, new_figure
from .signals import signal_label

__all__ = ["InlineFigure", "new_figure", "signal_label"]
