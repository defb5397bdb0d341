"""Figures that tell the truth (issue 12, item 5): every listed root in the frame, component
amplitudes drawn as amplitudes, failed runs marked with their reason, one colour scale for
the panels a sweep compares, units on the axes, fins in degrees; and figures that show
themselves (PNG) without pyplot."""

from __future__ import annotations

import numpy as np

import auv_symbolic as auv
from auv_symbolic.app.figures import plot_sweep
from auv_symbolic.app.sweep import SweepResult
from auv_symbolic.compare import AmplitudeSweep
from auv_symbolic.examples import liu2022
from auv_symbolic.plotting import InlineFigure, signal_label
from auv_symbolic.plotting.compare import plot_amplitude_sweep
from auv_symbolic.plotting.spectra import plot_law_spectrum, plot_wave_spectrum


def _inside(ax, points):
    x0, x1 = sorted(ax.get_xlim())
    y0, y1 = sorted(ax.get_ylim())
    points = np.asarray(points)
    return bool(np.all((points.real >= x0) & (points.real <= x1) & (points.imag >= y0) & (points.imag <= y1)))


def test_every_listed_root_is_in_the_frame_and_near_ones_get_an_inset():
    law = liu2022.design()
    roots = auv.characteristic_roots(liu2022.model(), count=12)
    fig = plot_law_spectrum(law, roots=roots)
    ax = fig.axes[0]
    assert _inside(ax, roots.roots) and _inside(ax, law.closed_loop_eigenvalues)
    assert isinstance(fig, InlineFigure) and fig._repr_png_()[:4] == b"\x89PNG"
    far = plot_law_spectrum(law, roots=np.concatenate([roots.roots, [-400 + 900j, -400 - 900j]]))
    assert len(far.axes[0].child_axes) == 1  # the inset that zooms on eig(A) and eig(A - BK)
    assert _inside(far.axes[0].child_axes[0], np.linalg.eigvals(law.A))


def test_wave_components_are_drawn_as_their_amplitudes():
    sea = auv.Jonswap(hs=2.0, tp=8.0)
    waves = auv.wave_exosystem(sea, n_components=6, seed=7, depth=10.0, speed=1.5)
    fig = plot_wave_spectrum(sea, waves)
    heights = fig.axes[1].get_lines()[0].get_ydata()
    amp = np.asarray(waves.info["amplitude"])
    np.testing.assert_array_equal(heights, amp)
    # equal-energy bins: every component carries a sixth of the variance Hs^2 / 16
    np.testing.assert_allclose(amp ** 2 / 2, sea.hs ** 2 / 16 / 6, rtol=0.01)
    assert "(m)" in fig.axes[1].get_ylabel() and "rad/s" in fig.axes[1].get_xlabel()


def test_a_failed_run_is_marked_with_its_whole_reason():
    sweep = AmplitudeSweep(np.array([0.1, 1.0]), (), np.array([1e-3, 1e-1]), 2.0, (0.1, 1.0),
                           {"failures": {10.0: "simulation failed at t = 3 s: a non-finite state; state there [1 2 3]"}})
    fig = plot_amplitude_sweep(sweep)
    text = " ".join(t.get_text() for t in fig.texts)
    assert "failed at 10: simulation failed at t = 3 s" in text and "[1 2 3]" in text
    marks = [line for line in fig.axes[0].get_lines() if line.get_label() == "nonlinear run failed"]
    assert marks and marks[0].get_xdata()[0] == 10.0
    assert "dimensionless" in fig.axes[0].get_xlabel()


def test_sweep_error_panels_share_one_colour_scale():
    error = np.array([[[0.02, 0.2]], [[0.03, np.nan]]])
    res = SweepResult(np.array([1.0, 1.5]), np.array([0.2]), np.array([0.3, 3.0]), np.array([[-0.2], [-0.3]]),
                      error, {"1.5,0.2,3": "SimulationError: diverged"})
    fig = plot_sweep(res)
    images = [ax.get_images()[0] for ax in fig.axes if ax.get_images()]
    assert len(images) == 3
    assert images[1].norm is images[2].norm and images[1].norm.vmin == 0.02 and images[1].norm.vmax == 0.2
    assert any("amplitude 3: SimulationError: diverged" in t.get_text() for t in fig.texts)


def test_units_and_degrees():
    assert signal_label("delta_s", "input") == (r"$\delta_s$ (deg)", 180 / np.pi)
    assert signal_label("theta", "state", deviation=True)[0] == r"$\Delta \theta$ (deg)"
    assert signal_label("z_d")[0] == "$z_d$ (m)" and signal_label("q")[0] == "$q$ (deg/s)"
    assert signal_label("u", "input")[0] == "$u$"  # the paper's input is no surge speed
