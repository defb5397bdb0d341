"""Root maps of the delay system and wave spectra (law helper's figures)."""

from __future__ import annotations

import numpy as np

from ._figure import new_figure


def plot_root_map(roots=None, *, eigenvalues_A=None, closed_loop=None, uncontrolled=None, ax=None,
                  title: str | None = None):
    """Complex-plane map of characteristic roots and eigenvalues.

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
    if roots is not None:
        r = _pts(roots)
        ax.plot(r.real, r.imag, ".", color="0.5", ms=5, label="open-loop roots")
    if eigenvalues_A is not None:
        e = _pts(eigenvalues_A)
        ax.plot(e.real, e.imag, "o", mfc="none", color="C0", ms=9, label="eig(A), moved by the law")
    if closed_loop is not None:
        c = _pts(closed_loop)
        ax.plot(c.real, c.imag, "x", color="C2", ms=9, mew=2, label="eig(A - BK)")
    if uncontrolled is not None:
        u = _pts(uncontrolled)
        if u.size:
            ax.plot(u.real, u.imag, "s", mfc="none", color="C3", ms=8, label="uncontrolled roots")
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.4)
    ax.set_xlabel("Re s (1/s)")
    ax.set_ylabel("Im s (rad/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    return fig


def plot_law_spectrum(law, ax=None, title: str | None = None):
    """:func:`plot_root_map` of a :class:`~auv_symbolic.gains.SuppressionLaw`.

    Examples
    --------
    >>> from auv_symbolic.examples import liu2022
    >>> fig = plot_law_spectrum(liu2022.design())
    """
    return plot_root_map(law.open_loop_roots.roots, eigenvalues_A=np.linalg.eigvals(law.A),
                         closed_loop=law.closed_loop_eigenvalues, uncontrolled=law.uncontrolled_roots,
                         ax=ax, title=title or "characteristic roots and closed-loop eigenvalues")


def plot_wave_spectrum(spectrum, exosystem=None, ax=None, omega_max: float | None = None):
    """Wave spectrum ``S(w)`` with the components an exosystem uses.

    Parameters
    ----------
    spectrum : PiersonMoskowitz or Jonswap
    exosystem : Exosystem, optional
        From :func:`auv_symbolic.wave_exosystem`; its ``info`` gives the
        component frequencies (stems at ``S(w_j)``) and bin edges.
    ax : matplotlib Axes, optional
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
    if ax is None:
        fig, ax = new_figure()
    else:
        fig = ax.figure
    wp = spectrum.peak_frequency
    top = omega_max or 4.0 * wp
    if omega_max is None and exosystem is not None and exosystem.info.get("bin_edges"):
        top = max(top, 1.05 * float(np.max(exosystem.info["bin_edges"])))
    w = np.linspace(0.02, top, 800)
    ax.plot(w, spectrum(w), color="C0", label=f"{type(spectrum).__name__} spectrum")
    if exosystem is not None and "omega" in exosystem.info:
        wj = np.asarray(exosystem.info["omega"])
        ax.vlines(wj, 0.0, spectrum(wj), color="C3", lw=1.5, label=f"{wj.size} components")
        ax.plot(wj, spectrum(wj), "o", color="C3", ms=4)
        edges = np.asarray(exosystem.info.get("bin_edges", []))
        for e in edges:
            ax.axvline(e, color="0.7", lw=0.5, ls=":")
    ax.set_xlabel("omega (rad/s)")
    ax.set_ylabel("S (m^2 s/rad)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig
