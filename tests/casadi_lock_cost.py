"""What holding ``CASADI_LOCK`` costs a single-threaded caller (issue 10, item 4).

Times each locked public call against the same function without its lock
(``fn.__wrapped__``, what ``functools.wraps`` keeps), in one process, one
after the other, and prints the median of each and the difference::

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


def median_time(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main() -> None:
    model = auv.build_model("nps_auv2")
    op = auv.trim(model, auv.StraightLevel(speed=1.5))
    law = liu2022.design()
    plant = auv.LinearPlant(liu2022.model())
    x, u = op.x, op.u
    X, U = np.tile(x, (100, 1)), np.tile(u, (100, 1))
    trim_fn = auv.trim.__call__.__func__ if False else __import__("auv_symbolic.trim", fromlist=["trim"]).trim
    lin_fn = __import__("auv_symbolic.linearise", fromlist=["linearise"]).linearise
    cases = [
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
    print(f"{'call':38s} {'locked':>12s} {'unlocked':>12s} {'lock cost':>12s}")
    for name, locked, unlocked, repeat in cases:
        gc.collect()
        # alternate, so that drift of a shared machine hits both alike
        a, b = [], []
        for _ in range(3):
            a.append(median_time(locked, repeat // 3 or 1))
            b.append(median_time(unlocked, repeat // 3 or 1))
        ta, tb = min(a), min(b)
        print(f"{name:38s} {ta * 1e6:10.1f} us {tb * 1e6:10.1f} us {(ta - tb) * 1e6:+9.1f} us "
              f"({(ta / tb - 1) * 100:+.1f} %)")


if __name__ == "__main__":
    main()
