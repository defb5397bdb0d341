"""What holding ``CASADI_LOCK`` costs a single-threaded caller (issue 10, item 4).

Times each locked public call against the same function without its lock
(``fn.__wrapped__``, what ``functools.wraps`` keeps), in one process,
alternating the two, in CPU time of this process (``time.process_time``: the
machine may be shared), and prints the best of each and the difference; first
the lock alone, around a function that does nothing::

    PYTHONPATH=. python tests/casadi_lock_cost.py

Not a pytest module (timings are not tests).
"""

from __future__ import annotations

import gc
import time

import numpy as np

import auv_symbolic as auv
from auv_symbolic.dynamics.model import VehicleModel
from auv_symbolic.examples import liu2022
from auv_symbolic.jacobians import linearise_arrays
from auv_symbolic.simulate.driver import simulate


def cpu_time(fn, number: int) -> float:
    """CPU seconds per call, over ``number`` calls."""
    t = time.process_time()
    for _ in range(number):
        fn()
    return (time.process_time() - t) / number


def main() -> None:
    model = auv.build_model("nps_auv2")
    op = auv.trim(model, auv.StraightLevel(speed=1.5))
    law = liu2022.design()
    plant = auv.LinearPlant(liu2022.model())
    x, u = op.x, op.u
    X, U = np.tile(x, (100, 1)), np.tile(u, (100, 1))
    from auv_symbolic._casadi_lock import casadi_entry
    from auv_symbolic.linearise import linearise as lin_fn
    from auv_symbolic.trim import trim as trim_fn

    def nothing():
        return None

    cases = [
        ("the lock alone (a function doing nothing)", casadi_entry(nothing), nothing, 200000),
        ("model.xdot, 1 point", lambda: model.xdot(x, u),
         lambda: VehicleModel.xdot.__wrapped__(model, x, u), 2000),
        ("linearise, 1 point", lambda: lin_fn(model, op), lambda: lin_fn.__wrapped__(model, op), 500),
        ("linearise_arrays, 100 points", lambda: linearise_arrays(model, X, U),
         lambda: linearise_arrays.__wrapped__(model, X, U), 300),
        ("trim, StraightLevel (solver built)", lambda: trim_fn(model, auv.StraightLevel(speed=1.5)),
         lambda: trim_fn.__wrapped__(model, auv.StraightLevel(speed=1.5)), 30),
        ("simulate, paper example, 1 s", lambda: simulate(plant, law, law.exosystem, w0=np.ones(2), t_end=1.0),
         lambda: simulate.__wrapped__(plant, law, law.exosystem, w0=np.ones(2), t_end=1.0), 30),
        ("build_model nps_auv2", lambda: auv.build_model("nps_auv2"),
         lambda: auv.build_model.__wrapped__("nps_auv2"), 10),
    ]
    print(f"{'call':42s} {'locked':>13s} {'unlocked':>13s} {'lock cost':>12s}")
    for name, locked, unlocked, number in cases:
        gc.collect()
        locked(), unlocked()  # warm-up
        # alternate, so that drift of a shared machine hits both alike; best of 5 rounds
        a, b = [], []
        for _ in range(5):
            a.append(cpu_time(locked, max(1, number // 5)))
            b.append(cpu_time(unlocked, max(1, number // 5)))
        ta, tb = min(a), min(b)
        print(f"{name:42s} {ta * 1e6:10.2f} us {tb * 1e6:10.2f} us {(ta - tb) * 1e6:+9.2f} us "
              f"({(ta / tb - 1) * 100 if tb > 0 else float('nan'):+.1f} %)")


if __name__ == "__main__":
    main()
