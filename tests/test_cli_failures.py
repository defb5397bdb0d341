"""One line and exit 2 for every failure at the command line (issue 10, item 6).

Each reproducer of the issue that ended in a raw traceback: a non-UTF-8
vehicle file (``UnicodeDecodeError``), ``model --set mass=1e308`` (brentq's
``ValueError``), ``design --paper --tau 1000`` (``OverflowError``), a ``.npy``
renamed ``.npz`` (``TypeError``), malformed ``.mat``/``.npz``/JSON linear
models (``IndexError``, ``TypeError``, ``RecursionError``), a killed
process-pool worker (``BrokenProcessPool``), Dask workers killed repeatedly
(``KilledWorker``). Failures of the file system, the memory and the numerical
libraries that reach the command line are one line and exit 2; anything else
is an internal error: one line saying so and where to report it, exit 1, the
traceback only with ``--debug``. (The output name blocked by a directory is in
``test_output_sets.py``; unclear messages in ``test_messages.py``.)
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.cli import describe_failure, main
from auv_symbolic.linear.files import save_linear_model

ROOT = Path(__file__).resolve().parents[1]


def run_cli(argv, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, f"{len(lines)} lines on stderr:\n{err[:3000]}"
    assert "Traceback" not in err
    return lines[0]


# --------------------------------------------------------------------------------------
# the reproducers
# --------------------------------------------------------------------------------------
def test_non_utf8_vehicle_file(tmp_path, capsys):
    text = (ROOT / "auv_symbolic" / "models" / "nps_auv2.toml").read_bytes()
    path = tmp_path / "latin1.toml"
    path.write_bytes(text.replace(b"NPS AUV II", b"NPS AUV II \xe9t\xe9", 1))
    code, _, err = run_cli(["model", path], capsys)
    assert code == 2 and "not UTF-8" in one_line(err)


def test_model_set_mass_1e308(capsys):
    code, _, err = run_cli(["model", "nps_auv2", "--set", "mass=1e308"], capsys)
    line = one_line(err)
    assert code == 2 and "physical.mass" in line and "not finite" in line


def test_design_paper_tau_1000(tmp_path, capsys):
    code, _, err = run_cli(["design", "--paper", "--tau", "1000", "--out", tmp_path / "d"], capsys)
    line = one_line(err)
    assert code == 2 and "did not converge" in line and "tau = 1000 s" in line
    assert not (tmp_path / "d").exists()


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    lin = auv.LinearDelayModel(A0=[[-1.0, 0.2], [0.0, -2.0]], A1=[[0.1, 0.0], [0.0, 0.0]], B=[[1.0], [0.5]],
                               D=[[1.0], [0.0]], tau=0.1)
    folder = tmp_path_factory.mktemp("linear")
    for suffix in (".npz", ".json", ".mat"):
        save_linear_model(lin, folder / f"good{suffix}")
    return folder


def _malformed(folder: Path, kind: str) -> Path:
    import scipy.io

    path = folder / kind
    if kind == "npy_renamed.npz":
        np.save(folder / "array.npy", np.eye(2))
        os.replace(folder / "array.npy", path)
    elif kind == "random_bytes.npz":
        path.write_bytes(np.random.default_rng(0).bytes(1000))
    elif kind == "empty.npz":
        path.write_bytes(b"")
    elif kind == "truncated.npz":
        data = (folder / "good.npz").read_bytes()
        path.write_bytes(data[:len(data) // 2])
    elif kind == "tau_empty.npz":
        arrays = dict(np.load(folder / "good.npz"))
        np.savez(path, **{**arrays, "tau": np.array([])})
    elif kind == "tau_empty.mat":
        mat = {k: v for k, v in scipy.io.loadmat(folder / "good.mat").items() if not k.startswith("__")}
        scipy.io.savemat(path, {**mat, "tau": np.zeros((0, 0))})
    elif kind == "random_bytes.mat":
        path.write_bytes(np.random.default_rng(1).bytes(500))
    elif kind == "names_number.json":
        data = json.loads((folder / "good.json").read_text())
        path.write_text(json.dumps({**data, "state_names": 5}))
    elif kind == "deep.json":
        path.write_text("[" * 100000 + "]" * 100000)
    elif kind == "truncated.json":
        path.write_text((folder / "good.json").read_text()[:60])
    return path


MALFORMED = ["npy_renamed.npz", "random_bytes.npz", "empty.npz", "truncated.npz", "tau_empty.npz", "tau_empty.mat",
             "random_bytes.mat", "names_number.json", "deep.json", "truncated.json"]


@pytest.mark.parametrize("kind", MALFORMED)
def test_malformed_linear_model_files(kind, saved, tmp_path, capsys):
    path = _malformed(saved, kind)
    code, _, err = run_cli(["design", path, "--out", tmp_path / "d"], capsys)
    line = one_line(err)
    assert code == 2 and line.startswith("auv-symbolic: error:") and path.name in line
    assert "pickle" not in line.lower()  # numpy's advice to unpickle a file of unknown origin


def test_npy_renamed_npz_says_what_it_is(saved, tmp_path, capsys):
    code, _, err = run_cli(["design", _malformed(saved, "npy_renamed.npz"), "--out", tmp_path / "d"], capsys)
    assert code == 2 and "single numpy array (.npy), not an .npz archive" in one_line(err)


# --------------------------------------------------------------------------------------
# executors
# --------------------------------------------------------------------------------------
def _descendants(pid: int) -> list[tuple[int, str]]:
    table = subprocess.run(["ps", "-e", "-o", "pid=,ppid=,args="], capture_output=True, text=True).stdout
    rows = [line.split(None, 2) for line in table.splitlines() if len(line.split(None, 2)) == 3]
    found, frontier = [], {pid}
    while frontier:
        children = [(int(p), args) for p, pp, args in rows if int(pp) in frontier]
        found += children
        frontier = {p for p, _ in children}
    return found


@pytest.mark.slow
def test_a_killed_process_pool_worker(tmp_path):
    cmd = [sys.executable, "-m", "auv_symbolic.cli", "sweep", "--executor", "process", "--workers", "1", "--quiet",
           "--speeds", "1.0", "1.5", "--taus", "0.1", "0.2", "--t-end", "5", "--out", str(tmp_path / "sweep")]
    run = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)))
    killed = None
    start = time.perf_counter()
    while run.poll() is None and killed is None and time.perf_counter() - start < 300:
        time.sleep(0.5)
        # the pool's forked workers carry the sweep's command line; not the resource tracker, not a
        # detached compiler of the compiled-code cache
        workers = [p for p, args in _descendants(run.pid) if "auv_symbolic.cli" in args]
        if workers and time.perf_counter() - start > 3:  # the pool is busy with the first cell
            os.kill(workers[-1], signal.SIGKILL)
            killed = workers[-1]
    out, err = run.communicate(timeout=300)
    assert killed is not None, "the sweep ended before a worker could be killed"
    line = one_line(err)
    assert run.returncode == 2 and "a worker process died" in line and "--executor serial" in line
    assert not (tmp_path / "sweep").exists()


@pytest.mark.slow
def test_dask_workers_killed_again_and_again(tmp_path, monkeypatch, capsys):
    from distributed import Client, KilledWorker, LocalCluster

    def suicide():
        os.kill(os.getpid(), signal.SIGKILL)

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        with pytest.raises(KilledWorker) as info:
            client.submit(suicide, pure=False).result(timeout=120)
    killed = info.value

    import auv_symbolic.app.sweep as sweep_module

    def run_sweep(*args, **kwargs):
        raise killed  # what run_sweep raises when the cell's workers die (the real exception, from a cluster)

    monkeypatch.setattr(sweep_module, "run_sweep", run_sweep)
    code, _, err = run_cli(["sweep", "--quiet", "--out", tmp_path / "sweep"], capsys)
    line = one_line(err)
    assert code == 2 and "Dask workers died running a task, again and again" in line


# --------------------------------------------------------------------------------------
# failures of other libraries, and internal errors
# --------------------------------------------------------------------------------------
def _failing_design(monkeypatch, exc: BaseException) -> None:
    import auv_symbolic.cli.design as design

    def build(args):
        raise exc

    monkeypatch.setattr(design, "build", build)


@pytest.mark.parametrize("exc,words", [
    (PermissionError(13, "Permission denied", "/data/lin.npz"), ["Permission denied", "/data/lin.npz"]),
    (OSError(28, "No space left on device"), ["No space left on device"]),
    (MemoryError(), ["out of memory"]),
    (np.linalg.LinAlgError("Singular matrix"), ["numerical computation failed", "LinAlgError: Singular matrix"]),
    (FloatingPointError("overflow"), ["numerical computation failed"]),
    (RuntimeError("Error in Function::call for 'f' [SXFunction] at .../casadi/core/function.cpp:1458"),
     ["numerical computation failed"]),
    (RuntimeError("std::bad_alloc"), ["out of memory inside CasADi"]),
])
def test_failures_of_the_environment_and_of_numerical_libraries_exit_2(monkeypatch, capsys, tmp_path, exc, words):
    _failing_design(monkeypatch, exc)
    code, _, err = run_cli(["design", "--paper", "--out", tmp_path / "d"], capsys)
    line = one_line(err)
    assert code == 2 and line.startswith("auv-symbolic: error:") and all(w in line for w in words), line


def test_an_internal_error_is_one_line_exit_1_and_says_where_to_report(monkeypatch, capsys, tmp_path):
    _failing_design(monkeypatch, AttributeError("'NoneType' object has no attribute 'A0'"))
    code, _, err = run_cli(["design", "--paper", "--out", tmp_path / "d"], capsys)
    line = one_line(err)
    assert code == 1 and line.startswith("auv-symbolic: internal error: AttributeError")
    assert "bug in auv-symbolic" in line and "report it" in line


def test_debug_prints_the_traceback(monkeypatch, capsys, tmp_path):
    _failing_design(monkeypatch, AttributeError("boom"))
    code, _, err = run_cli(["--debug", "design", "--paper", "--out", tmp_path / "d"], capsys)
    assert code == 1 and "Traceback (most recent call last)" in err and err.rstrip().splitlines()[-1].startswith(
        "auv-symbolic: internal error")


def test_ctrl_c_is_exit_130(monkeypatch, capsys, tmp_path):
    _failing_design(monkeypatch, KeyboardInterrupt())
    code, _, err = run_cli(["design", "--paper", "--out", tmp_path / "d"], capsys)
    assert code == 130 and one_line(err) == "auv-symbolic: interrupted"


def test_warnings_are_one_line(monkeypatch, capsys, tmp_path):
    import warnings

    import auv_symbolic.cli.design as design
    real = design.build

    def build(args):
        warnings.warn("the exosystem has eigenvalues with Re > 0\n   (a second line)")
        return real(args)

    monkeypatch.setattr(design, "build", build)
    code, _, err = run_cli(["design", "--paper", "--out", tmp_path / "d"], capsys)
    assert code == 0 and one_line(err) == ("auv-symbolic: warning: the exosystem has eigenvalues with Re > 0 "
                                           "(a second line)")


def test_describe_failure_classifies():
    assert describe_failure(auv.TrimError("x"))[0] == 2
    assert describe_failure(KeyError("k"))[0] == 1
    assert describe_failure(IsADirectoryError(21, "Is a directory", "out/results.json"))[0] == 2
