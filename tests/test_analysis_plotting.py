"""Figures of the loop analysis: they draw what the analysis computes, with units, on a given or a new Axes."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure

import auv_symbolic as auv
from auv_symbolic.analysis import abscissa_over_delay, delay_interval, frequency_response, loop_margins
from auv_symbolic.plotting.analysis import (plot_bode, plot_nyquist, plot_rms, plot_singular_values,
                                            plot_stability_chart, signal_unit)
from auv_symbolic.examples import liu2022
from auv_symbolic.plotting._figure import new_figure


@pytest.fixture(scope="module")
def paper():
    return SimpleNamespace(model=liu2022.model(), law=liu2022.design())


def labels(fig):
    return [a.get_xlabel() + " | " + a.get_ylabel() for a in fig.axes]


def test_bode_draws_the_exact_response_and_the_pade_ones(paper, tmp_path):
    w = np.logspace(-1, 2, 300)
    fig = plot_bode(paper.model, w, law=paper.law, output="y", input="w1", pade_orders=(1, 3))
    assert isinstance(fig, Figure)
    am, ap = fig.axes[:2]
    exact = frequency_response(paper.model, w, law=paper.law, inputs=["w1"], outputs=["y"])
    np.testing.assert_allclose(am.lines[0].get_ydata(), exact.magnitude_db()[0, 0])
    np.testing.assert_allclose(ap.lines[0].get_ydata(), exact.phase()[0, 0])
    assert len(am.lines) == 3 and "Pade order 3" in am.get_legend_handles_labels()[1][2]
    assert "rad/s" in ap.get_xlabel() and "deg" in ap.get_ylabel() and "dB" in am.get_ylabel()
    fig.savefig(tmp_path / "bode.png")
    assert (tmp_path / "bode.png").stat().st_size > 10_000


def test_bode_on_given_axes_and_units_of_vehicle_signals(paper):
    fig, axes = new_figure(2, 1)
    assert plot_bode(paper.model, [0.5, 1.0, 2.0], ax=axes) is fig
    assert signal_unit("z_d") == "m" and signal_unit("delta_s") == "rad" and signal_unit("x1") == "-"


def test_singular_values(paper, tmp_path):
    w = np.logspace(-1, 2, 200)
    fig = plot_singular_values(paper.model, w, law=paper.law, inputs=["w1", "w2"], outputs=["y", "u"],
                               pade_orders=(2,))
    sv = frequency_response(paper.model, w, law=paper.law, inputs=["w1", "w2"], outputs=["y", "u"]).singular_values()
    ax = fig.axes[0]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), 20 * np.log10(sv[0]))
    np.testing.assert_allclose(ax.lines[1].get_ydata(), 20 * np.log10(sv[1]))
    assert "rad/s" in ax.get_xlabel() and "dB" in ax.get_ylabel()
    fig.savefig(tmp_path / "sv.png")


def test_nyquist_marks_the_crossovers_of_the_margins(paper, tmp_path):
    m = loop_margins(paper.model, paper.law)
    fig = plot_nyquist(paper.model, paper.law, margins=m)
    ax = fig.axes[0]
    curve = next(line for line in ax.lines if line.get_label() == "loop at u")
    # the curve passes through the unit circle at the gain crossovers
    crossings = [line for line in ax.lines if line.get_marker() == "o" and line.get_xdata().size]
    pts = crossings[0].get_xdata() + 1j * crossings[0].get_ydata()
    np.testing.assert_allclose(np.abs(pts), 1.0, rtol=1e-9)
    assert curve.get_xdata().size > 1000 and "Re" in ax.get_xlabel()
    fig.savefig(tmp_path / "nyquist.png")


def test_stability_chart_1d_and_2d(paper, tmp_path):
    taus = np.linspace(0.0, 1.2, 13)
    ab = abscissa_over_delay(paper.model, paper.law, taus)
    iv = delay_interval(paper.model, paper.law)
    assert ab[0] < 0 and ab[-1] > 0
    fig = plot_stability_chart(taus, ab, intervals=iv, tau_design=paper.law.tau)
    ax = fig.axes[0]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), ab)
    assert "(s)" in ax.get_xlabel() and "1/s" in ax.get_ylabel()
    fig.savefig(tmp_path / "chart.png")
    fig2 = plot_stability_chart(taus, np.vstack([ab, ab - 0.1]), speeds=[1.0, 1.5], intervals=[iv, iv])
    assert any("m/s" in a.get_ylabel() for a in fig2.axes)
    fig2.savefig(tmp_path / "chart2.png")


class _Stats:
    """What plot_rms reads from a ResponseStatistics: names, std by name, conditions."""

    names = ("z_d", "theta", "delta_s")
    conditions = {"spectrum": "Jonswap", "spectrum_parameters": {"hs": 2.0}, "speed": 1.5, "depth": 10.0}
    values = {"z_d": 0.12, "theta": 0.023, "delta_s": 0.09}

    def __getitem__(self, name):
        return self.values[name]


def test_rms_bar_chart(tmp_path):
    stats = _Stats()
    fig = plot_rms(stats, {"z_d": 0.118, "theta": 0.024}, spread={"z_d": 0.01})
    ax = fig.axes[0]
    heights = [p.get_height() for p in ax.patches]
    assert heights[:3] == [0.12, 0.023, 0.09] and heights[3] == pytest.approx(0.118)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["z_d\n(m)", "theta\n(rad)", "delta_s\n(rad)"]
    assert "standard deviation" in ax.get_ylabel()
    fig.savefig(tmp_path / "rms.png")


def test_plots_reject_bad_input(paper):
    with pytest.raises(auv.ArgumentValueError):
        plot_bode(paper.model, [0.0, 1.0])
    with pytest.raises(auv.NameSelectionError):
        plot_bode(paper.model, [1.0], output="z")
