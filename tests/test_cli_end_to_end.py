"""The end-to-end commands: bad input is one line and exit 2 with nothing
written; serial and Dask sweeps give the same numbers."""

from __future__ import annotations

import numpy as np
import pytest

from auv_symbolic.cli import main
from auv_symbolic.app.case import CaseConfig
from auv_symbolic.app.sweep import run_sweep


@pytest.mark.parametrize("argv, expected", [
    (["demo", "--vehicle", "no_such_auv"], "unknown vehicle 'no_such_auv'"),
    (["demo", "--speed", "-1"], "speed must be a finite positive number"),
    (["demo", "--speed", "fast"], "invalid float value"),
    (["demo", "--delay-terms", "hydrodynamic"], "unknown delay term"),
    (["demo", "--tau", "0"], "tau must be a finite delay > 0 s"),
    (["sweep", "--taus", "-0.1"], "tau must be positive"),
    (["sweep", "--vehicle", "nope"], "unknown vehicle"),
    (["sweep", "--executor", "process", "--workers", "0"], "expected a whole number >= 1"),
    (["sweep", "--executor", "dask", "--scheduler", "no port here", "--t-end", "1"], "cannot reach the Dask scheduler"),
    (["design", "--paper", "--r", "0"], "R must be positive definite"),
    (["linearise", "nps_auv2", "--speed", "9"], "cannot be trimmed"),
])
def test_bad_input_is_one_line_and_writes_nothing(argv, expected, tmp_path, capsys):
    out = tmp_path / "out"
    quiet = ["--quiet"] if argv[0] in ("demo", "sweep") else []
    assert _exit_code(argv + ["--out", str(out)] + quiet) == 2
    err = capsys.readouterr().err
    assert expected in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not out.exists()


def test_unwritable_out_is_rejected_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["demo", "--out", str(blocker / "sub"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "not a directory" in err and len(err.strip().splitlines()) == 1


def test_unreachable_speed_names_the_limit(tmp_path, capsys):
    assert main(["demo", "--speed", "3", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "cannot be trimmed" in err and "1.88" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def _exit_code(argv) -> int:
    """main()'s return value, or the code argparse exits with."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.slow
def test_sweep_serial_and_dask_give_identical_results():
    distributed = pytest.importorskip("distributed")
    base = CaseConfig(t_end=10.0)
    serial = run_sweep(base, [1.5], [0.1, 0.2], [0.3], progress=False)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as client:
        dask = run_sweep(base, [1.5], [0.1, 0.2], [0.3], executor=client.get_executor(), progress=False)
    np.testing.assert_array_equal(serial.margin, dask.margin)
    np.testing.assert_array_equal(serial.error, dask.error)
    assert np.all(np.isfinite(serial.margin)) and np.all(serial.margin < 0)
    assert np.all((serial.error > 0) & (serial.error < 0.1))


def test_demo_accepts_a_delay_that_is_no_multiple_of_the_default_step(tmp_path):
    cfg = CaseConfig(tau=0.15, t_end=2.0, amplitudes=(0.1, 1.0))
    assert cfg.tau / cfg.step == pytest.approx(round(cfg.tau / cfg.step), abs=1e-9) and cfg.step <= 0.02


@pytest.mark.parametrize("argv", [["bench", "simulate", "--repeats", "-1"], ["bench", "simulate", "--repeats", "0"],
                                  ["bench", "linearise", "--points", "10", "-5"], ["bench", "design", "--n", "0"]])
def test_bench_counts_must_be_whole_numbers_of_at_least_one(argv, capsys):
    # --repeats -1 once ended in a min([]) traceback after the setup had run
    assert _exit_code(argv) == 2
    assert "expected a whole number >= 1" in capsys.readouterr().err
