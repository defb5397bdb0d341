"""Threads: the public calls and the package's executor tasks are safe from several threads at once.

CasADi's C++ core is not thread-safe and its bindings release the GIL. Before
sweep cells and ``linearise_many`` chunks held ``_casadi_lock.CASADI_LOCK``,
two threads of one Dask worker building collocation steps at once corrupted
the heap and aborted CI; by hand the stress below crashed about one run in
two. Before the public calls held it (issue 10, item 4), four threads calling
``build_model``, ``trim``, ``linearise`` and ``simulate`` at once, in lockstep,
aborted the interpreter ("malloc(): unaligned tcache chunk detected",
segmentation fault) in 2 of 10 runs of :data:`FOUR_THREADS`. The stresses run in a
subprocess, so a crash is the test's failure instead of the end of the
session; the first also checks that the threaded results equal the serial
ones bit for bit.
"""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import threading
import time
import weakref
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from auv_symbolic._casadi_lock import (CASADI_LOCK, casadi_builder, casadi_entry, defer_destruction,
                                       results_in_order)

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


# --------------------------------------------------------------------------------------
# the public calls from four threads at once (issue 10, item 4)
# --------------------------------------------------------------------------------------
FOUR_THREADS = """
import threading, warnings
import numpy as np
import auv_symbolic as auv
from auv_symbolic.examples import liu2022

warnings.simplefilter("ignore")
law = liu2022.design()
paper = auv.LinearPlant(liu2022.model())
errors = []
barrier = threading.Barrier(4)

def together():  # every thread makes the same call at the same moment
    try:
        barrier.wait(timeout=600)
    except threading.BrokenBarrierError:
        pass

def worker(i):
    try:
        for k in range(6):
            together()
            model = auv.build_model("nps_auv2" if (i + k) % 2 else "remus100",
                                    delay=auv.StateDelay(0.1 + 0.01 * i, ("restoring",)))
            together()
            op = auv.trim(model, auv.StraightLevel(speed=1.2 + 0.05 * k))
            together()
            auv.linearise(model, op)
            auv.linearise_many(model, [op] * 10)
            together()
            auv.simulate(auv.NonlinearPlant(model, op), None, t_end=0.05)
            together()
            auv.simulate(paper, law, law.exosystem, w0=np.ones(2), t_end=0.2)
            del model, op  # dropped in this thread, outside any call
    except BaseException as exc:
        errors.append(f"{type(exc).__name__}: {exc}")
        barrier.abort()

threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
for t in threads:
    t.start()
for t in threads:
    t.join()
if errors:
    raise SystemExit("; ".join(errors))
print("ok")
"""

#: runs of FOUR_THREADS in the slow test (AUV_SYMBOLIC_THREAD_RUNS=30 for the issue's count)
THREAD_RUNS = int(os.environ.get("AUV_SYMBOLIC_THREAD_RUNS", "3"))


@pytest.mark.slow
def test_four_threads_calling_simulate_trim_linearise_and_build_model_do_not_crash():
    crashes = []
    for run in range(THREAD_RUNS):
        done = subprocess.run([sys.executable, "-c", FOUR_THREADS], cwd=ROOT, capture_output=True, text=True,
                              timeout=900)
        if done.returncode != 0 or not done.stdout.strip().endswith("ok"):
            crashes.append(f"run {run}: exit code {done.returncode} (negative: killed by a signal)\n"
                           f"{done.stderr[-2000:]}")
    assert not crashes, f"{len(crashes)} of {THREAD_RUNS} runs crashed:\n" + "\n".join(crashes)


def test_a_locked_call_runs_alone_and_keeps_its_result():
    inside = []

    @casadi_entry
    def call(k):
        inside.append(k)
        time.sleep(0.02)
        overlap = len(inside) > 1
        inside.remove(k)
        return overlap

    with ThreadPoolExecutor(4) as pool:
        assert not any(pool.map(call, range(12)))
    assert call.__name__ == "call" and call.__wrapped__ is not None


def test_garbage_collection_is_off_inside_a_locked_call_and_restored_after():
    assert gc.isenabled()
    with CASADI_LOCK:
        assert not gc.isenabled()
        with CASADI_LOCK:  # re-entrant
            assert CASADI_LOCK.depth() == 2
        assert not gc.isenabled()
    assert gc.isenabled() and CASADI_LOCK.depth() == 0


def test_a_collection_in_another_thread_waits_for_the_lock():
    # a gc.collect() elsewhere could free a CasADi object in a cycle while this thread is inside CasADi
    started, finished = threading.Event(), threading.Event()

    def collect():
        started.set()
        gc.collect()
        finished.set()

    with CASADI_LOCK:
        thread = threading.Thread(target=collect)
        thread.start()
        started.wait(5)
        assert not finished.wait(0.3)
    thread.join(5)
    assert finished.is_set()


def test_a_dropped_result_loses_its_members_only_under_the_lock():
    depth_at_death = []

    class Member:
        def __del__(self):
            depth_at_death.append(CASADI_LOCK.depth())

    class Result:
        def __init__(self):
            self.member = Member()

    @casadi_builder
    def build():
        return Result()

    result = build()
    probe = weakref.ref(result)
    del result  # the last reference goes outside the lock: the member waits
    assert probe() is None and depth_at_death == []
    with CASADI_LOCK:
        pass
    assert depth_at_death == [1]


def test_what_a_failed_call_leaves_in_its_traceback_dies_under_the_next_lock():
    depth_at_death = []

    class Member:
        def __del__(self):
            depth_at_death.append(CASADI_LOCK.depth())

    @casadi_entry
    def failing():
        member = Member()  # noqa: F841 (a CasADi object the call built before it failed)
        raise RuntimeError("failed")

    try:
        failing()
    except RuntimeError:
        pass  # the traceback, and its frames, go here: outside the lock
    assert depth_at_death == []
    with CASADI_LOCK:
        pass
    assert depth_at_death == [1]


def test_a_model_dropped_in_another_thread_is_freed_under_the_lock():
    import auv_symbolic as auv

    model = auv.build_model("remus100")
    domain = weakref.ref(model.domain)
    holder = [model]
    del model
    thread = threading.Thread(target=holder.clear)  # the last reference dies in another thread
    thread.start()
    thread.join()
    assert domain() is not None  # waiting for the lock
    with CASADI_LOCK:
        pass
    assert domain() is None


def test_defer_destruction_frees_at_the_outermost_release():
    class Probe:
        pass

    probe = Probe()
    ref = weakref.ref(probe)
    with CASADI_LOCK:
        with CASADI_LOCK:
            defer_destruction(probe)
            del probe
        assert ref() is not None  # still inside
    assert ref() is None


def test_a_caller_holding_the_lock_lets_a_thread_pool_take_it_while_it_waits():
    @casadi_entry
    def task(k):
        return k * k

    @casadi_entry
    def caller():
        with ThreadPoolExecutor(2) as pool:
            futures = [pool.submit(task, k) for k in range(6)]
            values = list(results_in_order(futures))
        return values, CASADI_LOCK.depth(), gc.isenabled()

    values, depth, gc_on = caller()
    assert values == [k * k for k in range(6)] and depth == 1 and not gc_on
    assert gc.isenabled()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_forked_child_starts_with_the_lock_free():
    with CASADI_LOCK:
        pid = os.fork()
        if pid == 0:  # the child: another thread's lock would never be released here
            ok = CASADI_LOCK.depth() == 0 and gc.isenabled()
            holder = threading.Thread(target=lambda: CASADI_LOCK.acquire() and CASADI_LOCK.release())
            holder.start()
            holder.join(5)
            os._exit(0 if ok and not holder.is_alive() else 1)
        _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
