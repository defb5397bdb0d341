"""``auv-symbolic analyse``, the demo's analysis section, and the sea-state prediction against ensembles
(issue 11, item 7 and the must-show).

The must-show: the predicted standard deviation of depth and pitch (and of every other signal of the
prediction) in the demo's sea against the ensemble of 100 linear-plant runs, each in its own draw
of the sea (seed: frequencies in their bins and phases). The simulation shares nothing with the
prediction (Radau collocation of the delayed loop driven by the wave exosystem's harmonics, against
an integral of |G(j omega_e) H_w h|^2 S(omega) through the exact frequency response). The Monte
Carlo error: with ``v_k`` run k's variance over its window, the runs are independent, so
``mean(v_k)`` has the standard error ``sd(v_k) / sqrt(N)`` (central limit theorem; sd from the runs),
and ``sigma = sqrt(mean v_k)`` the relative standard error ``sd(v_k) / (2 sqrt(N) mean v_k)`` (delta
method): 0.63 % for N = 100 runs of 600 s. The prediction must lie within 3 of those (and the
band's truncation, 0.1 %: the sea is drawn between 0.1 % and 99.9 % of its energy).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auv_symbolic.analysis import frequency_response, response_statistics
from auv_symbolic.app.analyse import analyse_loop, ensemble_statistics, feedback_only
from auv_symbolic.app.case import CaseConfig, build_case, wave_body
from auv_symbolic.cli import main
from auv_symbolic.disturbance import Jonswap, wave_exosystem
from auv_symbolic.errors import ArgumentValueError
from auv_symbolic.io import MANIFEST


@pytest.fixture(scope="module")
def case():
    return build_case(CaseConfig())


def window_variance_scatter(case, names, runs, components, run_time, first_seed=1000):
    """The standard deviation over runs of ``v_k`` (a run's variance over a window of ``run_time`` s) that the
    sums of random-phase harmonics give, with no simulation: in the steady state each signal is
    ``x(t) = sum_j A_j cos(w_j t + p_j)`` (``A_j`` from the exact frequency response at run k's
    encounter frequencies w_j), so ``x^2`` averages to ``s_k = sum_j A_j^2 / 2`` plus terms
    ``A_i A_j cos((w_i -+ w_j) t + ...)`` whose window averages, ``c(d) = |sin(d T / 2) / (d T / 2)|`` times a
    cosine of a uniform phase, have variance ``c^2 / 2``. Var(v_k) = E[Var(v_k | frequencies)] + Var(s_k)."""
    cfg = case.config
    sea = Jonswap(hs=cfg.hs, tp=cfg.tp)

    def c2(d):
        x = 0.5 * d * run_time
        return np.where(np.abs(x) < 1e-12, 1.0, (np.sin(x) / np.where(x == 0, 1.0, x)) ** 2)

    s, within = [], []
    for k in range(runs):
        exo = wave_exosystem(sea, n_components=components, seed=first_seed + k, depth=cfg.depth, speed=cfg.speed,
                             body=wave_body(case.vehicle))
        we = np.array(exo.info["omega_encounter"])
        fr = frequency_response(case.linear_full, we, law=case.law, inputs=list(exo.disturbance_names),
                                outputs=list(names))
        phasor = np.stack([exo.H[:, 2 * j:2 * j + 2] @ np.array([1.0, 1j]) for j in range(we.size)])   # (M, 6)
        P = np.abs(np.einsum("ocj,jc->oj", fr.H, phasor)) ** 2 * (exo.w0[0::2] ** 2 + exo.w0[1::2] ** 2)  # A_j^2
        C = c2(we[:, None] - we[None, :]) + c2(we[:, None] + we[None, :])
        np.fill_diagonal(C, 0.0)
        s.append(0.5 * P.sum(axis=1))
        within.append(0.25 * np.einsum("oi,ij,oj->o", P, C, P) + np.sum(P**2 * c2(2 * we), axis=1) / 8.0)
    s, within = np.array(s), np.array(within)
    return np.sqrt(within.mean(axis=0) + s.var(axis=0, ddof=1))


@pytest.mark.slow
def test_prediction_agrees_with_100_linear_runs_within_the_monte_carlo_error(case):
    cfg = case.config
    names = ["z_d", "theta", "w", "q", "delta_s"]
    pred = response_statistics(case.linear_full, case.law, Jonswap(hs=cfg.hs, tp=cfg.tp), outputs=names[:4],
                               body=wave_body(case.vehicle))
    sim = ensemble_statistics(case, names, plant="linear", runs=100, components=100, run_time=600.0)
    predicted = np.array([pred[n] for n in names])
    rel = sim.std / predicted - 1.0
    print("\npredicted", dict(zip(names, predicted.round(5))), "\nsimulated", dict(zip(names, sim.std.round(5))),
          "\nrelative difference", rel.round(4), "standard error", sim.spread.round(4))
    # the test has power: a 2 % error in the prediction would fail it
    assert np.all(sim.spread < 0.008) and np.all(sim.spread > 0.003)
    assert np.all(np.abs(rel) < 3.0 * sim.spread + 1e-3), (rel, sim.spread)
    # the scatter the standard error is made of, against the random-phase theory of each run's sea
    # (no simulation in it): the runs' sd(v_k) within 25 % of the theory's (an sd from 100 samples
    # scatters by about 7 %; the theory drops the window's mean and the transient)
    measured = sim.per_run[:, :2].std(axis=0, ddof=1)
    theory = window_variance_scatter(case, names[:2], runs=100, components=100, run_time=600.0)
    print("sd(v_k): measured", measured, "random-phase theory", theory)
    np.testing.assert_allclose(measured, theory, rtol=0.25)


@pytest.mark.slow
def test_nonlinear_ensemble_is_reported_beside_the_linear_one(case):
    """Two nonlinear-plant runs (the difference from the linear plant is the measured effect of the
    nonlinearity, here small at Hs = 2 m: within 10 % of the prediction and of the linear runs of the
    same seas)."""
    names = ["z_d", "theta"]
    kw = dict(runs=2, components=40, run_time=200.0, settle=50.0)
    lin = ensemble_statistics(case, names, plant="linear", **kw)
    nl = ensemble_statistics(case, names, plant="nonlinear", **kw)
    assert nl.plant == "nonlinear" and nl.runs == 2 and np.all(nl.spread > 0)
    np.testing.assert_allclose(nl.std, lin.std, rtol=0.1)
    assert json.loads(json.dumps(nl.to_dict()))["plant"] == "nonlinear"


def test_ensemble_statistics_bad_input(case):
    with pytest.raises(ArgumentValueError, match="no signal 'depth'"):
        ensemble_statistics(case, ["depth"], runs=2, run_time=1.0)
    with pytest.raises(ArgumentValueError, match="'linear' or 'nonlinear'"):
        ensemble_statistics(case, ["z_d"], plant="both", runs=2, run_time=1.0)
    with pytest.raises(ArgumentValueError, match="runs"):
        ensemble_statistics(case, ["z_d"], runs=1, run_time=1.0)


def test_feedback_only_law_keeps_the_feedback(case):
    fb = feedback_only(case.law)
    assert fb.K_w is None and fb.exosystem is None
    np.testing.assert_array_equal(fb.K, case.law.K)
    assert fb.tau == case.law.tau and fb.state_names == tuple(case.law.state_names)


def test_demo_analysis_section(case, tmp_path):
    """The demo's analysis: margins, delay interval and statistics, as margins.json and a report section."""
    loop = analyse_loop(case)
    assert not loop.failures
    assert 0.79 < loop.interval.tau_max < 0.80 and loop.interval.tau_min == 0.0
    assert loop.margins.closed_loop_abscissa < 0
    # the feedback-only law leaves more motion than the ideal feedforward
    assert np.all(loop.statistics.std >= loop.statistics_ideal.std)
    data = json.loads(json.dumps(loop.to_dict()))
    assert set(data) == {"loop_margins", "delay_interval", "sea_state", "failures"}
    from auv_symbolic.app.analyse_report import loop_section

    text = "\n".join(loop_section(loop))
    for words in ("Stability margins", "Delay interval", "Sea-state statistics", "0.7935"):
        assert words in text


@pytest.mark.slow
def test_analyse_command_writes_its_output_set(tmp_path, capsys):
    out = tmp_path / "analyse"
    argv = ["analyse", "--out", str(out), "--runs", "2", "--nonlinear-runs", "2", "--run-time", "30",
            "--components", "10", "--speeds", "1.0", "1.5", "--chart-points", "5", "--quiet"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "plant delays the law tolerates" in printed and "z_d: predicted" in printed
    names = {p.name for p in out.iterdir() if p.name != MANIFEST}
    assert json.loads((out / MANIFEST).read_text())["command"] == "analyse"
    figures = {"bode_open_loop.png", "bode_closed_loop.png", "singular_values.png", "nyquist_delta_s.png",
               "stability_chart.png", "rms.png"}
    assert names == figures | {"margins.json", "report.md"}        # no temporary file left
    data = json.loads((out / "margins.json").read_text())
    assert data["delay_interval"]["tau_max"] == pytest.approx(0.7935, abs=1e-3)
    assert data["sea_state"]["simulated"]["runs"] == 2 and data["sea_state"]["simulated_nonlinear"]["runs"] == 2
    assert [iv["tau_max"] > 0 for iv in data["stability_chart"]["intervals"]] == [True, True]
    report = (out / "report.md").read_text()
    for figure in figures:
        assert f"({figure})" in report
    for words in ("Predicted against simulated", "linear plant std", "nonlinear plant std", "delta method",
                  "Pade order", "Stability chart"):
        assert words in report


@pytest.mark.parametrize("argv, words", [
    (["--runs", "1"], "--runs must be 0"),
    (["--nonlinear-runs", "-2"], "--nonlinear-runs must be 0"),
    (["--run-time", "0"], "--run-time must be > 0 s"),
    (["--vehicle", "no_such_auv"], "unknown vehicle"),
])
def test_analyse_bad_input_is_one_line_and_writes_nothing(argv, words, tmp_path, capsys):
    out = tmp_path / "out"
    try:
        code = main(["analyse", "--out", str(out), "--quiet"] + argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
