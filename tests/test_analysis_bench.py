"""The analysis benchmark runs (not yet a CLI subcommand: through its own parser) and its peers agree."""

from __future__ import annotations

import argparse

import numpy as np

from auv_symbolic.bench import analysis as bench


def test_bench_analysis_quick(capsys):
    parser = argparse.ArgumentParser()
    bench.register(parser.add_subparsers(dest="benchmark"))
    args = parser.parse_args(["analysis", "--repeat", "1", "--frequencies", "40", "--pade", "2"])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "open loop, exact (frequency_response)" in text and "python-control" in text
    assert "plain loop of numpy.linalg.solve (diff" in text
    assert "delay_interval (12 states)" in text and "tau_max=0.7935" in text


def test_plain_loops_are_the_defining_formula():
    full, lin, law = bench.bench_models()
    w = np.array([0.05, 0.8, 6.0])
    from auv_symbolic.analysis import frequency_response

    np.testing.assert_allclose(bench.plain_open_loop(lin, w), frequency_response(lin, w).H, rtol=1e-12, atol=0)
    np.testing.assert_allclose(bench.plain_closed_loop(lin, law, w), frequency_response(lin, w, law=law).H,
                               rtol=1e-10, atol=1e-16)
