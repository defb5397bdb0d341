"""Issue 10: the bad inputs tried, and how each ends.

Run against a code base (from its root, ``PYTHONPATH=.``)::

    python tests/issue10_bad_inputs.py

:func:`run` (items 1-3 and 8) prints the number of bad inputs tried, clear
package errors (an AuvSymbolicError, or exit code 2 at the CLI), raw
exceptions and silent nonsense (a vehicle that loads and builds, an ``xdot``
that returns, a Radau tableau whose B(2s-1) residual exceeds 1e-13).
:func:`run_edges` (items 4-7 outside the simulator: wrong types, the domain in
linearise, bounded work, the command line's failures, malformed files) adds
hangs (a case still running after :data:`HANG_SECONDS`) and unclear endings (a
command that exits 2 but prints more than one line, CasADi chatter, a
traceback, or advice to unpickle a file). ``tests/test_bad_input_battery.py``
asserts 0 raw, 0 silent, 0 hangs and 0 unclear.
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
        except AuvSymbolicError:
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


#: a case still running after this many seconds counts as a hang (the issue's "runs for minutes")
HANG_SECONDS = 120


class _Hang(BaseException):
    pass


def _alarm(signum, frame):
    raise _Hang()


def _cli_ending(argv) -> tuple[str, str]:
    """How ``auv-symbolic argv`` ends: clear (exit 2, one line), unclear, silent (exit 0), raw."""
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    except _Hang:
        raise
    except Exception as exc:  # a traceback at the command line
        return "raw", f"{type(exc).__name__}: {str(exc)[:120]}"
    text = err.getvalue()
    lines = [line for line in (text + out.getvalue()).splitlines() if "CasADi" in line or "Traceback" in line]
    err_lines = [line for line in text.splitlines() if line.strip()]
    if code == 0:
        return "silent", "exit 0"
    if code != 2:
        return "raw", f"exit {code}: {text.strip()[-200:]}"
    if len(err_lines) != 1 or lines or "pickle" in text.lower() or not err_lines[0].startswith("auv-symbolic: error"):
        return "unclear", f"{len(err_lines)} lines on stderr, {len(lines)} of CasADi or a traceback: {text[:160]!r}"
    return "clear", err_lines[0][:160]


def _edge_cases(tmp):
    """(name, kind, callable): kind "api" (an exception or a result) or "cli" (an argv)."""
    import json
    import os
    import dataclasses
    import warnings
    from pathlib import Path

    import scipy.io

    from auv_symbolic.examples import liu2022
    from auv_symbolic.jacobians import jacobian_sparsity, linearise_arrays
    from auv_symbolic.linear.files import load_linear_model, save_linear_model
    from auv_symbolic.disturbance import harmonic_exosystem_matrix

    tmp = Path(tmp)
    nps = auv.build_model("nps_auv2", delay=auv.StateDelay(0.2, ("hydrodynamics",)))
    op = auv.trim(nps, auv.StraightLevel(speed=1.5))
    lin = auv.linearise(nps, op)
    paper = liu2022.model()
    plant = auv.LinearPlant(paper)

    def at(**values):
        x = np.array(op.x)
        for name, value in values.items():
            x[op.state_names.index(name)] = value
        return dataclasses.replace(op, x=x)

    def roots_silently(**kw):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            r = auv.characteristic_roots(**kw)
        return r, any("roots asked for" in str(w.message) for w in seen)

    cases = [
        ("trim('nps_auv2', ...)", "api", lambda: auv.trim("nps_auv2", auv.StraightLevel(speed=1.5))),
        ("trim(None, ...)", "api", lambda: auv.trim(None, auv.StraightLevel(speed=1.5))),
        ("trim(LinearDelayModel, ...)", "api", lambda: auv.trim(lin, auv.StraightLevel(speed=1.5))),
        ("linearise('nps_auv2', op)", "api", lambda: auv.linearise("nps_auv2", op)),
        ("linearise_many('nps_auv2', ops)", "api", lambda: auv.linearise_many("nps_auv2", [op])),
        ("linearise_arrays('nps', ...)", "api", lambda: linearise_arrays("nps", np.zeros((1, 12)), np.zeros((1, 5)))),
        ("jacobian_sparsity(None)", "api", lambda: jacobian_sparsity(None)),
        ("compare('a', 'b')", "api", lambda: auv.compare("a", "b")),
        ("nonlinear_remainder_by_term('m', op, None)", "api",
         lambda: auv.compare.nonlinear_remainder_by_term("m", op, None)),
        ("wave_exosystem('jonswap')", "api", lambda: auv.wave_exosystem("jonswap", n_components=2)),
        ("LinearDelayModel(state_names=5)", "api",
         lambda: auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.0]], B=[[1.0]], tau=0.1, state_names=5)),
        ("simulate(plant, 'law')", "api", lambda: auv.simulate(plant, "law", t_end=1.0)),
        ("linearise at u = -0.2 (NaN Jacobian)", "api", lambda: auv.linearise(nps, at(u=-0.2))),
        ("linearise at u = 5e-5 (outside the domain, finite)", "api", lambda: auv.linearise(nps, at(u=5e-5))),
        ("linearise at theta = 1.6", "api", lambda: auv.linearise(nps, at(theta=1.6))),
        ("linearise_many with u = -0.1 at point 2", "api", lambda: auv.linearise_many(nps, [op, op, at(u=-0.1)])),
        ("linearise_arrays with x_tau u = -0.3", "api", lambda: linearise_arrays(
            nps, np.tile(op.x, (2, 1)), np.tile(op.u, (2, 1)), x_tau=np.tile(at(u=-0.3).x, (2, 1)))),
        ("linearise_arrays 10^9 points", "api", lambda: linearise_arrays(
            nps, np.broadcast_to(op.x, (10 ** 9, 12)), np.broadcast_to(op.u, (10 ** 9, 5)))),
        ("wave_exosystem(n_components=100000)", "api",
         lambda: auv.wave_exosystem(auv.Jonswap(hs=1.0, tp=7.0), n_components=100000)),
        ("harmonic_exosystem_matrix(10^5 frequencies)", "api", lambda: harmonic_exosystem_matrix(np.ones(10 ** 5))),
        ("crossflow.n_stations = 200000", "api", lambda: auv.build_model(
            auv.load_vehicle("remus100").with_parameters(**{"crossflow.n_stations": 200000}))),
        ("characteristic_roots(count=10**6)", "roots", lambda: roots_silently(lin=paper, count=10 ** 6)),
        ("characteristic_roots(n_nodes=10**6)", "api", lambda: auv.characteristic_roots(paper, n_nodes=10 ** 6)),
        ("delay_free(fixed_point_iterations=10**7)", "api",
         lambda: auv.delay_free(paper, fixed_point_iterations=10 ** 7)),
        ("delay_free(tau=1000)", "api", lambda: auv.delay_free(paper, tau=1000.0)),
    ]
    # malformed linear-model files, through the loader and through `design FILE`
    good = tmp / "good"
    good.mkdir()
    small = auv.LinearDelayModel(A0=[[-1.0, 0.2], [0.0, -2.0]], A1=[[0.1, 0.0], [0.0, 0.0]], B=[[1.0], [0.5]],
                                 D=[[1.0], [0.0]], tau=0.1)
    for suffix in (".npz", ".json", ".mat"):
        save_linear_model(small, good / f"good{suffix}")
    bad = tmp / "bad"
    bad.mkdir()
    np.save(bad / "array.npy", np.eye(2))
    os.replace(bad / "array.npy", bad / "npy_renamed.npz")
    (bad / "random_bytes.npz").write_bytes(np.random.default_rng(0).bytes(1000))
    (bad / "empty.npz").write_bytes(b"")
    data = (good / "good.npz").read_bytes()
    (bad / "truncated.npz").write_bytes(data[:len(data) // 2])
    arrays = dict(np.load(good / "good.npz"))
    np.savez(bad / "tau_empty.npz", **{**arrays, "tau": np.array([])})
    np.savez(bad / "object_array.npz", **{**arrays, "A0": np.array([None, 1], dtype=object)})
    mat = {k: v for k, v in scipy.io.loadmat(good / "good.mat").items() if not k.startswith("__")}
    scipy.io.savemat(bad / "tau_empty.mat", {**mat, "tau": np.zeros((0, 0))})
    (bad / "random_bytes.mat").write_bytes(np.random.default_rng(1).bytes(500))
    js = json.loads((good / "good.json").read_text())
    (bad / "names_number.json").write_text(json.dumps({**js, "state_names": 5}))
    (bad / "deep.json").write_text("[" * 100000 + "]" * 100000)
    (bad / "truncated.json").write_text((good / "good.json").read_text()[:60])
    for path in sorted(bad.iterdir()):
        cases.append((f"load_linear_model({path.name})", "api", lambda path=path: load_linear_model(path)))
        cases.append((f"design {path.name}", "cli", ["design", path, "--out", tmp / f"d_{path.stem}"]))
    blocked = tmp / "blocked"
    blocked.mkdir()
    (blocked / "design.json").mkdir()
    (tmp / "latin1.toml").write_bytes(
        (Path(auv.load_vehicle("nps_auv2").path).read_bytes()).replace(b"NPS AUV II", b"NPS AUV II \xe9t\xe9", 1))
    cases += [
        ("model latin1.toml (not UTF-8)", "cli", ["model", tmp / "latin1.toml"]),
        ("model --set mass=1e308", "cli", ["model", "nps_auv2", "--set", "mass=1e308"]),
        ("design --paper --tau 1000", "cli", ["design", "--paper", "--tau", "1000", "--out", tmp / "d_tau"]),
        ("design --out D with D/design.json a directory", "cli", ["design", "--paper", "--out", blocked]),
        ("trim nps_auv2 --speed 1.5 --turn-rate 100", "cli", ["trim", "nps_auv2", "--speed", "1.5", "--turn-rate", "100"]),
        ("trim nps_auv2 --speed 100", "cli", ["trim", "nps_auv2", "--speed", "100"]),
        ("design --paper --exosystem waves --components 100000", "cli",
         ["design", "--paper", "--exosystem", "waves", "--channels", "d1", "--components", "100000",
          "--out", tmp / "d_waves"]),
        ("design --paper --roots 1000000", "cli", ["design", "--paper", "--roots", "1000000", "--out", tmp / "d_roots"]),
        ("model remus100 --set crossflow.n_stations=200000", "cli",
         ["model", "remus100", "--set", "crossflow.n_stations=200000"]),
        ("sweep --executor process --workers 100000", "cli",
         ["sweep", "--executor", "process", "--workers", "100000", "--quiet", "--speeds", "1.0", "--taus", "0.1",
          "--amplitudes", "1.0", "--t-end", "0.1", "--out", tmp / "s_workers"]),
    ]
    return cases


def run_edges():
    """The cases of items 4-7 outside the simulator; returns (counts, detail)."""
    import signal
    import tempfile

    counts = {"clear": 0, "raw": 0, "silent": 0, "hang": 0, "unclear": 0}
    detail = []
    previous = signal.signal(signal.SIGALRM, _alarm)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for name, kind, case in _edge_cases(tmp):
                signal.alarm(HANG_SECONDS)
                try:
                    if kind == "cli":
                        ending, why = _cli_ending(case)
                    else:
                        try:
                            with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                                result = case()
                        except AuvSymbolicError as exc:
                            ending, why = "clear", str(exc)[:160]
                            if "pickle" in str(exc).lower():
                                ending = "unclear"
                        except _Hang:
                            raise
                        except Exception as exc:
                            ending, why = "raw", f"{type(exc).__name__}: {str(exc)[:120]}"
                        else:
                            if kind == "roots" and result[1]:
                                ending, why = "clear", "returned fewer roots and said so (IncompleteRootsWarning)"
                            else:
                                ending, why = "silent", "returned"
                except _Hang:
                    ending, why = "hang", f"still running after {HANG_SECONDS} s"
                finally:
                    signal.alarm(0)
                counts[ending] += 1
                detail.append((ending, name, why))
    finally:
        signal.signal(signal.SIGALRM, previous)
    counts["tried"] = len(detail)
    print(f"edges: bad inputs tried {counts['tried']}: clear package errors {counts['clear']}, raw exceptions "
          f"{counts['raw']}, silent nonsense {counts['silent']}, hangs {counts['hang']}, unclear {counts['unclear']}")
    for d in detail:
        if d[0] != "clear":
            print("  ", d)
    return counts, detail


if __name__ == "__main__":
    import sys

    if "--edges-only" not in sys.argv:
        run()
    run_edges()
