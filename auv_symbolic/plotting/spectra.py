"""Root maps of the delay system and wave spectra (law helper's figures)."""

from __future__ import annotations

import numpy as np

from ..linear.roots import match_roots
from ._figure import new_figure
from .roots import draw_root_layers


def plot_root_map(roots=None, *, eigenvalues_A=None, closed_loop=None, uncontrolled=None, ax=None,
                  title: str | None = None, inset: bool | None = None):
    """Complex-plane map of characteristic roots and eigenvalues.

    Every point given is inside the frame. When the points near the imaginary
    axis (the eigenvalues of ``A`` and ``A - B K``, or the rightmost roots) sit
    in a small corner of a frame stretched by roots far to the left, an inset
    zooms on them.

    Parameters
    ----------
    roots : array_like or CharacteristicRoots, optional
        Open-loop characteristic roots (1/s), drawn as small dots.
    eigenvalues_A : array_like, optional
        Eigenvalues of the delay-free ``A`` (circles).
    closed_loop : array_like, optional
        ``eig(A - B K)`` (crosses).
    uncontrolled : array_like, optional
        Roots the law cannot move (red squares).
    ax : matplotlib Axes, optional
    title : str, optional
    inset : bool, optional
        Force the zoomed inset on (True) or off (False); by default it is drawn
        when the near points span less than a tenth of the frame.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> fig = plot_root_map([-1 + 2j, -1 - 2j], eigenvalues_A=[-1 + 2j, -1 - 2j])
    """
    if ax is None:
        fig, ax = new_figure()
    else:
        fig = ax.figure

    def _pts(v):
        return np.asarray(v, dtype=complex).ravel()

    layers = []  # (points, plot style)
    if roots is not None:
        layers.append((_pts(roots), dict(marker=".", ls="none", color="0.45", ms=5, label="open-loop roots")))
    near = []
    if eigenvalues_A is not None:
        near.append(_pts(eigenvalues_A))
        layers.append((near[-1], dict(marker="o", ls="none", mfc="none", color="C0", ms=9,
                                      label="eig(A), moved by the law")))
    if closed_loop is not None:
        near.append(_pts(closed_loop))
        layers.append((near[-1], dict(marker="x", ls="none", color="C2", ms=9, mew=2, label="eig(A - BK)")))
    if uncontrolled is not None and _pts(uncontrolled).size:
        layers.append((_pts(uncontrolled), dict(marker="s", ls="none", mfc="none", color="C3", ms=8,
                                                label="uncontrolled roots")))
    draw_root_layers(ax, layers, near=np.concatenate(near) if near else None, inset=inset)
    if title:
        ax.set_title(title)
    return fig


def plot_law_spectrum(law, ax=None, title: str | None = None, roots=None):
    """:func:`plot_root_map` of a :class:`~auv_symbolic.gains.SuppressionLaw`.

    Parameters
    ----------
    law : SuppressionLaw
    ax : matplotlib Axes, optional
    title : str, optional
    roots : CharacteristicRoots or array_like, optional
        Open-loop characteristic roots to draw (1/s); default the law's
        ``open_loop_roots``. Those that are no eigenvalue of ``A`` are marked
        as roots the law cannot move.

    Examples
    --------
    >>> from auv_symbolic.examples import liu2022
    >>> fig = plot_law_spectrum(liu2022.design())
    """
    eig_a = np.linalg.eigvals(law.A)
    if roots is None:
        listed, uncontrolled = np.asarray(law.open_loop_roots.roots), law.uncontrolled_roots
    else:
        listed = np.asarray(roots, dtype=complex).ravel()
        moved = match_roots(eig_a, listed, 1e-7)  # as design_law matches them
        uncontrolled = np.delete(listed, moved[moved >= 0])
    return plot_root_map(listed, eigenvalues_A=eig_a, closed_loop=law.closed_loop_eigenvalues,
                         uncontrolled=uncontrolled, ax=ax,
                         title=title or "characteristic roots and closed-loop eigenvalues")


def plot_wave_spectrum(spectrum, exosystem=None, ax=None, omega_max: float | None = None):
    """Wave spectrum ``S(w)`` and the amplitudes of the components an exosystem uses.

    Each component stands for the energy of its frequency bin: its amplitude
    is ``L_j = sqrt(2 int_bin S dw)`` (m), which is what is drawn for it (in a
    panel of its own, or on a second y axis when one ``ax`` is given), not the
    spectral density at its frequency; the bins are shaded on the spectrum.

    Parameters
    ----------
    spectrum : PiersonMoskowitz or Jonswap
    exosystem : Exosystem, optional
        From :func:`auv_symbolic.wave_exosystem`; its ``info`` gives the
        component frequencies, amplitudes and bin edges.
    ax : matplotlib Axes or sequence of two Axes, optional
        Where to draw: the spectrum (and the amplitudes on a twin axis), or
        (spectrum, amplitudes); a new figure of two panels otherwise.
    omega_max : float, optional
        Right end of the frequency axis (rad/s).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import auv_symbolic as auv
    >>> fig = plot_wave_spectrum(auv.Jonswap(hs=2.0, tp=8.0))
    """
    info = {} if exosystem is None else dict(exosystem.info)
    has_components = "omega" in info and "amplitude" in info
    if ax is None:
        if has_components:
            fig, (ax_s, ax_a) = new_figure(2, 1, figsize=(7.0, 5.6), sharex=True)
        else:
            fig, ax_s = new_figure()
            ax_a = None
    else:
        axes = list(np.atleast_1d(ax))
        ax_s = axes[0]
        ax_a = axes[1] if len(axes) > 1 else (ax_s.twinx() if has_components else None)
        fig = ax_s.figure
    wp = spectrum.peak_frequency
    top = omega_max or 4.0 * wp
    if omega_max is None and info.get("bin_edges"):
        top = max(top, 1.05 * float(np.max(info["bin_edges"])))
    w = np.linspace(0.02, top, 800)
    ax_s.plot(w, spectrum(w), color="C0", label=f"{type(spectrum).__name__} spectrum")
    edges = np.asarray(info.get("bin_edges", []), dtype=float)
    for k in range(edges.size - 1):
        ax_s.axvspan(edges[k], edges[k + 1], color="0.85" if k % 2 else "0.93", lw=0, zorder=0,
                     label="frequency bins, one per component" if k == 0 else None)
    ax_s.set_ylabel(r"$S(\omega)$ (m$^2$ s/rad)")
    ax_s.grid(True, alpha=0.3)
    ax_s.legend(loc="upper right", fontsize=8)
    if has_components and ax_a is not None:
        wj, amp = np.asarray(info["omega"], dtype=float), np.asarray(info["amplitude"], dtype=float)
        ax_a.vlines(wj, 0.0, amp, color="C3", lw=1.5)
        ax_a.plot(wj, amp, "o", color="C3", ms=5, label=f"{wj.size} components: amplitude "
                                                         r"$L_j = \sqrt{2 \int_{bin} S\, d\omega}$")
        ax_a.set_ylim(0.0, 1.15 * float(amp.max(initial=0.0)) or 1.0)
        ax_a.set_ylabel(r"component amplitude $L_j$ (m)", color="C3" if ax_a is not ax_s else None)
        ax_a.legend(loc="upper center", fontsize=8)
        ax_a.grid(True, alpha=0.3)
    bottom = ax_a if ax_a is not None and ax is None else ax_s
    bottom.set_xlabel(r"wave frequency $\omega$ (rad/s)")
    return fig
