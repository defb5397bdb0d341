"""The simulate benchmark: the CasADi -> symengine translation the jitcdde peer relies on,
and a quick CLI run of problem (a) without jitcdde."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from auv_symbolic.bench import simulate as bench
from auv_symbolic.cli import main


def test_casadi_to_symengine_is_exact():
    symengine = pytest.importorskip("symengine")
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 1)
    expr = ca.vertcat(ca.sin(x[0]) * ca.sqrt(x[1] ** 2 + 1) / (2 + ca.cos(x[2])),
                      ca.fabs(x[0]) * x[0] + ca.sign(y) * y,
                      ca.if_else(x[1] > 0, x[1] ** 3, -x[2]))
    f = ca.Function("f", [x, y], [expr])
    xs = list(symengine.symbols("a b c"))
    ys = [symengine.Symbol("d")]
    out = bench.casadi_to_symengine(f, [xs, ys])[0]
    for point in ([0.3, -0.7, 1.1, -2.0], [-1.2, 0.4, 0.2, 0.5]):
        sub = dict(zip(xs + ys, point))
        got = np.array([float(e.subs(sub)) for e in out])
        want = np.array(f(point[:3], point[3])).ravel()
        assert np.allclose(got, want, rtol=1e-14, atol=1e-15)


def test_bench_cli_problem_a_quick(tmp_path, capsys):
    code = main(["bench", "simulate", "--problems", "a", "--quick", "--no-jitcdde", "--repeats", "2",
                 "--out", str(tmp_path)])
    assert code == 0
    text = capsys.readouterr().out
    assert "| a | collocation (this) | s=3 linear step matrix, h = tau/4 |" in text
    assert "(a) target error <= 1e-9 in < 2 ms per run:" in text
    data = json.loads((tmp_path / "bench_simulate.json").read_text())
    ours = [r for r in data["rows"] if r["method"].startswith("collocation")]
    assert min(r["error"] for r in ours) < 1e-10
    assert (tmp_path / "bench_simulate.md").exists()


def test_bench_rejects_unknown_problem(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "simulate", "--problems", "c"])


def test_missing_jitcdde_gives_a_clear_message(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "jitcdde", None)  # import jitcdde -> ImportError
    with pytest.raises(bench.BenchmarkDependencyError, match=r"pip install 'auv_symbolic\[bench\]'"):
        bench._import_jitcdde()


@pytest.mark.slow
def test_paper_loop_agrees_with_jitcdde_peer():
    """Our collocation run of the paper's closed loop against jitcdde (compiled, adaptive
    Bogacki-Shampine on the augmented point-delay form): an independent integrator."""
    pytest.importorskip("jitcdde")
    from auv_symbolic.simulate import simulate

    prob = bench.paper_problem()
    prob.reference = bench._paper_reference(prob)  # method of steps, DOP853 at rtol 1e-13
    peer = bench.jitcdde_rows(prob, [1e-11], repeats=1)[0]
    assert peer["error"] < 1e-9  # the peer itself is that close to the method-of-steps reference
    ours = simulate(prob.plant, prob.law, prob.exo, w0=prob.w0, t_end=prob.t_end)
    x_ours = ours(prob.sample_times)
    scale = np.max(np.abs(peer["_x"]))
    assert np.max(np.abs(x_ours - peer["_x"])) < 1e-8 * scale
