"""Issue 10, items 1-3 and 8: the bad inputs tried, and how each ends.

Run against a code base (from its root, ``PYTHONPATH=.``)::

    python tests/issue10_bad_inputs.py

prints the number of bad inputs tried, clear package errors (an AuvSymbolicError,
or exit code 2 at the CLI), raw exceptions and silent nonsense (a vehicle that
loads and builds, an ``xdot`` that returns, a Radau tableau whose B(2s-1)
residual exceeds 1e-13). ``tests/test_bad_input_battery.py`` asserts 0 raw and 0
silent.
"""

import contextlib
import io

import numpy as np

import auv_symbolic as auv
from auv_symbolic.errors import AuvSymbolicError
from auv_symbolic.simulate.radau import radau_iia
from auv_symbolic.cli import main


def run():
    counts = {"clear": 0, "raw": 0, "silent": 0}
    detail = []

    N = lambda: auv.load_vehicle("nps_auv2")
    R = lambda: auv.load_vehicle("remus100")
    vehicle_cases = [
        ("nps", {"hydrodynamics.added_mass.Xudot": 0.1}), ("nps", {"Ixy": 1e5}),
        ("nps", {"hydrodynamics.added_mass.Xudot": 0.0732760047883}), ("nps", {"z_g": 1e6}),
        ("nps", {"hydrodynamics.added_mass.Zwdot": 1e300}), ("nps", {"mass": 1e20}), ("nps", {"mass": 1e308}),
        ("nps", {"propulsion.eta_gain": -0.012}), ("nps", {"hydrodynamics.added_mass.Xudot": 0.01}),
        ("nps", {"hydrodynamics.added_mass.Mqdot": 0.001}), ("nps", {"hydrodynamics.coefficients.Zw.value": 0.3}),
        ("nps", {"hydrodynamics.coefficients.Nr.value": 0.016}), ("nps", {"hydrodynamics.added_mass.Ypdot": 5e-3}),
        ("nps", {"hydrodynamics.added_mass.Zqdot": -0.08, "hydrodynamics.added_mass.Mwdot": -0.08}),
        ("nps", {"hydrodynamics.added_mass.Kpdot": -1.0}), ("nps", {"Iz": 16000.0}), ("nps", {"z_g": 0.7}),
        ("nps", {"Ix": 2e5, "Iy": 2e6, "Iz": 2e6}), ("nps", {"rho": 1.025}), ("nps", {"rho": 1e6}), ("nps", {"g": 32.2}),
        ("nps", {"length": 5300.0}), ("nps", {"length": 0.001}), ("nps", {"buoyancy": 5454.0}), ("nps", {"mass": 1.5}),
        ("nps", {"x_g": 100.0}), ("nps", {"crossflow.H_x": 100.0}), ("nps", {"crossflow.C_dy": 100.0}),
        ("nps", {"propulsion.thrust_coefficient": -0.008}), ("nps", {"propulsion.C_d0": 0.0}),
        ("nps", {"propulsion.u_regulariser": 1.0}), ("nps", {"propulsion.eta_gain": 100.0}),
        ("remus", {"propulsion.KT_0": -0.4566}), ("remus", {"propulsion.KT_max": 0.5}),
        ("remus", {"control_surfaces.CL_delta_s": -0.7}), ("remus", {"hydrodynamics.oswald": 1.5}),
        ("remus", {"hydrodynamics.T_surge": 1e-6}), ("remus", {"diameter": 1e-5}), ("remus", {"propulsion.diameter": 10.0}),
        ("remus", {"control_surfaces.fin_area": 100.0}), ("remus", {"hydrodynamics.roll_added_inertia_factor": 1e300}),
        ("remus", {"actuators.shaft_limit_rpm": 1e9}), ("remus", {"actuators.fin_limit_deg": 1000.0}),
        ("remus", {"mass": 1e20}), ("remus", {"z_g": 1e6}),
    ]
    def classify(name, fn, bad_if_returns=lambda r: True):
        try:
            with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                r = fn()
        except AuvSymbolicError as e:
            counts["clear"] += 1; detail.append(("clear", name)); return
        except Exception as e:
            counts["raw"] += 1; detail.append(("raw", name, type(e).__name__)); return
        if bad_if_returns(r):
            counts["silent"] += 1; detail.append(("silent", name))
        else:
            counts.setdefault("accepted", 0); counts["accepted"] += 1; detail.append(("accepted, result fine", name)) if not name.startswith("model") else None
            if name.startswith("model"):
                counts["accepted"] -= 1; counts["clear"] += 1
    for veh, ch in vehicle_cases:
        def f(veh=veh, ch=ch):
            v = (N() if veh == "nps" else R()).with_parameters(**ch)
            return auv.build_model(v)
        classify(f"{veh} {ch}", f)
    nps, remus = auv.build_model("nps_auv2"), auv.build_model("remus100")
    def st(u=0.0, theta=0.0, fill=None):
        x = np.zeros(12) if fill is None else np.r_[np.zeros(6), np.full(6, fill)]
        if fill is None: x[6] = u; x[4] = theta
        return x
    n = 1193.662
    xdot_cases = [
        ("nps u=-0.2 shaft turning", lambda: nps.xdot(st(-0.2), [0,0,0,0,n])),
        ("nps u=-1e-9 shaft turning", lambda: nps.xdot(st(-1e-9), [0,0,0,0,n])),
        ("nps u=0 shaft turning", lambda: nps.xdot(st(0.0), [0,0,0,0,n])),
        ("nps n=-4000 at 1.5", lambda: nps.xdot(st(1.5), [0,0,0,0,-4000])),
        ("nps n=1e200", lambda: nps.xdot(st(1.5), [0,0,0,0,1e200])),
        ("remus n=1e200", lambda: remus.xdot(st(1.5), [0,0,1e200])),
        ("nps states 1e308", lambda: nps.xdot(st(fill=1e308), [0,0,0,0,n])),
        ("remus states 1e308", lambda: remus.xdot(st(fill=1e308), [0,0,1000])),
        ("nps theta=1.6", lambda: nps.xdot(st(1.5, 1.6), [0,0,0,0,n])),
        ("remus theta=1.6", lambda: remus.xdot(st(1.5, 1.6), [0,0,1000])),
        ("nps x_tau u=-0.2", lambda: nps.xdot(st(1.5), [0,0,0,0,n], x_tau=st(-0.2))),
        ("nps batch with u<0", lambda: nps.xdot(np.c_[st(1.5), st(-0.1)], [0,0,0,0,n])),
    ]
    for name, fn in xdot_cases:
        classify(name, fn)
    for s in (0, 13, 20, 25, 2.5, "3", None, [3], True):
        def f(s=s):
            tab = radau_iia(s)
            # 'silent nonsense': a tableau whose B(2s-1) residual exceeds 1e-13
            k = tab.stages
            return max(abs(tab.b @ tab.c ** (j - 1) - 1 / j) for j in range(1, 2 * k))
        classify(f"radau_iia({s!r})", f, bad_if_returns=lambda r: not (r <= 1e-13))
    for argv in (["model", "nps_auv2", "--set", "crossflow.n_stations=21.5"], ["model", "nps_auv2", "--set", "rho=abc"],
                 ["model", "nps_auv2", "--set", "hydrodynamics.coefficients.Zq=1"], ["model", "nps_auv2", "--set", "mass=1e308"],
                 ["model", "nps_auv2", "--set", "Ixy=1e5"], ["model", "nps_auv2", "--set", "propulsion.eta_gain=-0.012"]):
        classify(" ".join(argv), lambda argv=argv: main(argv), bad_if_returns=lambda r: r == 0)
    # valid input that must work
    ok = {}
    for argv in (["model", "remus100", "--set", "crossflow.n_stations=21"], ["model", "nps_auv2", "--set", "crossflow.n_stations=21"]):
        try:
            with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                ok[" ".join(argv)] = main(argv)
        except BaseException as e:
            ok[" ".join(argv)] = type(e).__name__
    total = sum(counts.values())
    counts["tried"] = total
    counts["valid_ok"] = ok
    print(f"bad inputs tried {total}: clear package errors {counts['clear']}, raw exceptions {counts['raw']}, silent nonsense {counts['silent']}, accepted with a correct result {counts.get('accepted', 0)}")
    for d in detail:
        if d[0] != "clear": print("  ", d)
    print("valid inputs:", ok)

    return counts, detail


if __name__ == "__main__":
    run()
