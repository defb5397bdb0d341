"""The package's executor tasks are safe in a thread pool (a Dask worker's threads).

CasADi's C++ core is not thread-safe and its bindings release the GIL. Before
sweep cells and ``linearise_many`` chunks held ``_casadi_lock.CASADI_LOCK``,
two threads of one Dask worker building collocation steps at once corrupted
the heap and aborted CI; by hand the stress below crashed about one run in
two. It runs in a subprocess, so a crash is this test's failure instead of
the end of the session, and it checks that the threaded results equal the
serial ones bit for bit.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from auv_symbolic._casadi_lock import results_in_order

ROOT = Path(__file__).resolve().parents[1]

STRESS = """
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import auv_symbolic as auv
from auv_symbolic.app.case import CaseConfig
from auv_symbolic.app.sweep import run_sweep

warnings.simplefilter("ignore")
# short runs and many amplitudes: many collocation steps built, little time integrating
grid = dict(speeds=[1.2, 1.5], taus=[0.1, 0.2], amplitudes=[0.1, 0.3, 0.5, 1.0])
base = CaseConfig(t_end=0.4)
serial = run_sweep(base, **grid, progress=False)
with ThreadPoolExecutor(4) as pool:
    threaded = run_sweep(base, **grid, executor=pool, progress=False)
for name in ("margin", "error"):
    a, b = getattr(serial, name), getattr(threaded, name)
    if not np.array_equal(a, b, equal_nan=True):
        raise SystemExit(f"sweep {name}: threaded differs from serial by {np.nanmax(np.abs(a - b)):.3g}")

model = auv.build_model("nps_auv2")
ops = [auv.trim(model, auv.StraightLevel(speed=s)) for s in np.linspace(1.0, 1.8, 24)]
one = auv.linearise_many(model, ops)
with ThreadPoolExecutor(4) as pool:
    many = auv.linearise_many(model, ops, executor=pool)
if not all(np.array_equal(p.A0, q.A0) and np.array_equal(p.B, q.B) for p, q in zip(one, many)):
    raise SystemExit("linearise_many: threaded chunks differ from the serial batch")
print("ok")
"""


@pytest.mark.slow
def test_thread_pool_runs_sweep_cells_and_linearise_chunks_without_crash_or_drift():
    done = subprocess.run([sys.executable, "-c", STRESS], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), (
        f"exit code {done.returncode} (negative: killed by a signal)\n{done.stderr[-3000:]}")


def test_a_failing_task_is_reported_only_after_the_running_ones_finish():
    # the tasks still running are inside CasADi: the caller must not go on before they end
    release = threading.Event()
    finished = []

    def task(k):
        if k == 0:
            raise RuntimeError("task 0 failed")
        release.wait(5.0)
        finished.append(k)
        return k

    with ThreadPoolExecutor(2) as pool:
        futures = [pool.submit(task, k) for k in range(6)]
        threading.Timer(0.2, release.set).start()
        with pytest.raises(RuntimeError, match="task 0 failed"):
            list(results_in_order(futures))
        assert all(f.done() for f in futures)
        # every other task either ran to its end before the error came out, or never started
        assert 1 in finished and len(finished) + sum(f.cancelled() for f in futures) == 5
