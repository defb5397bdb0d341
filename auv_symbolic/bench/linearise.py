"""``auv-symbolic bench linearise``: python-control's finite-difference
``control.linearize`` against ``linearise`` (one point) and against the batch
(``linearise_many`` / ``linearise_arrays``, 1000 and 10 000 points), in one run
on the same model, with the largest error of each method against a
complex-step reference (an independent complex replay of the model's SX
graph, no cancellation, exact to round-off).

Model building: ``linearise_many`` on the README's delayed model
(``StateDelay(tau=0.2, terms=("hydrodynamics",))``) at trimmed, perturbed
operating points, split into the Jacobian evaluation (``linearise_arrays``
on the same points) and the building of the ``LinearDelayModel`` list (the
rest), beside the path the building cost used to come from: one
``LinearDelayModel`` constructor call per point with ``op.to_dict()`` copied
into its ``info``.

The model is the README's (``StateDelay(tau=0.2, terms=("hydrodynamics",))``,
8037 kernel instructions) unless ``--undelayed`` or ``--tau`` says otherwise.
Timings are the median of ``--repeat`` runs after a warm-up (the machine may be
shared; the best run is kept in the JSON too); the cold costs, building the
Jacobian Function and compiling it (into a temporary folder: what a cold cache
costs once per machine) and loading it from the compiled-code cache, are
reported separately. The tuned path (``jit=True``, warmed up) is printed
beside the default path a user gets (``jit=None`` on a new model object: its
first call builds the kernel and loads the compiled code from the cache), and
new batch sizes are shown to build no map. ``--flags`` compares the compile
time and speed of the kernel at -O1 and -O2. The 1000-point target is judged on
``linearise_many`` (the finished list of ``LinearDelayModel``), the 10 000-point
one on the batch call (``linearise_arrays``).
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable

import numpy as np

from . import timed

TARGETS = {
    "one_point_ratio": 30.0,        # linearise vs control.linearize
    "thousand_ratio": 300.0,        # batch of 1000 vs a control.linearize loop
    "ten_thousand_seconds": 0.050,  # batch of 10 000 points on 2 cores
    "relative_error": 1e-12,        # ours against the complex-step reference
    "building_ratio": 5.0,          # model building at 10 000 points vs constructor + op.to_dict() per point
}

#: the delayed model of the README (and of the demo), for the model-building figures
README_DELAY = (0.2, ("hydrodynamics",))


def _median(fn: Callable[[], Any], repeat: int, min_time: float = 0.0) -> float:
    return timed(fn, repeat, min_time)[0]


def _random_points(model, count: int, seed: int):
    rng = np.random.default_rng(seed)
    x = np.zeros((count, 12))
    x[:, 3:6] = rng.uniform(-0.3, 0.3, (count, 3))
    x[:, 6] = rng.uniform(0.5, 1.8, count)
    x[:, 7:9] = rng.uniform(-0.2, 0.2, (count, 2))
    x[:, 9:12] = rng.uniform(-0.1, 0.1, (count, 3))
    lo, hi = np.asarray(model.input_lower), np.asarray(model.input_upper)
    u = rng.uniform(0.5 * lo, 0.5 * hi, (count, model.n_inputs))
    names = list(model.input_names)
    if "n_rpm" in names:
        u[:, names.index("n_rpm")] = rng.uniform(300.0, 0.95 * hi[names.index("n_rpm")], count)
    w = np.zeros((count, model.n_disturbances))
    return x, u, w


def _reference(model, x, x_tau, u, w) -> np.ndarray:
    """Complex-step [A0 A1 B D] at each point, (N, n, 2n + p + m)."""
    from .._complex_step import complex_step_jacobians
    from .._model_cache import sx_function

    return complex_step_jacobians(sx_function(model), [x, x_tau, u, w], h=1e-20)


def _rel_error(J: np.ndarray, ref: np.ndarray) -> float:
    """max over points of max|J - ref| / max|ref| (norm-wise relative error)."""
    J = J.reshape(ref.shape[0], -1)
    ref = ref.reshape(ref.shape[0], -1)
    scale = np.max(np.abs(ref), axis=1)
    scale = np.where(scale == 0.0, 1.0, scale)
    return float(np.max(np.max(np.abs(J - ref), axis=1) / scale))


def _control_jacobian(ss, nx, nu) -> np.ndarray:
    """python-control's [A, B_u, B_w] in the layout of [A0 + A1, B, D]."""
    return np.hstack([np.asarray(ss.A), np.asarray(ss.B)[:, :nu], np.asarray(ss.B)[:, nu:]])


def run_bench(vehicle: str = "nps_auv2", points=(1000, 10000), repeat: int = 5, control_loop: int = 1000,
              error_points: int = 200, seed: int = 0, delay_tau: float | None = None, undelayed: bool = False,
              flags: bool = False, echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the benchmark and return its figures (also printed through ``echo``)."""
    import control

    from .. import build_model
    from ..dynamics.model import DELAY_TERMS, StateDelay
    from ..compiled import c_compiler
    from ..jacobians import jacobian_kernel, linearise_arrays
    from ..linearise import linearise, linearise_many
    from ..operating_point import OperatingPoint
    from ..trim import StraightLevel, trim

    results: dict[str, Any] = {"vehicle": vehicle, "cores": os.cpu_count(), "repeat": repeat}
    delay = (StateDelay(delay_tau, DELAY_TERMS) if delay_tau else None if undelayed
             else StateDelay(*README_DELAY))
    t = time.perf_counter()
    model = build_model(vehicle, delay=delay)
    results["build_model_s"] = time.perf_counter() - t
    t = time.perf_counter()
    op = trim(model, StraightLevel(1.5))
    results["trim_s"] = time.perf_counter() - t
    t = time.perf_counter()
    kernel = jacobian_kernel(model)
    results["kernel_build_s"] = time.perf_counter() - t
    nx, nu, nw = model.n_states, model.n_inputs, model.n_disturbances
    echo(f"model {model.name} ({model.model_id}), tau = {model.tau:g} s; f has {model.f.n_instructions()} SX "
         f"instructions, the Jacobian kernel {kernel.fn.n_instructions()} ({kernel.rows.size} structural "
         f"nonzeros of {nx * (2 * nx + nu + nw)}); {os.cpu_count()} cores")
    echo(f"trim StraightLevel(1.5): n_rpm = {op.u[-1]:.6f}, residual {op.residual:.2g} "
         f"({op.info['solver']}, {results['trim_s'] * 1e3:.0f} ms)")

    # ---- python-control system on the same model -------------------------------------------------
    def rhs(t, x, uw, params):
        return model.xdot(x, uw[:nu], uw[nu:])

    sys = control.nlsys(rhs, None, states=nx, inputs=nu + nw, outputs=nx, name=model.name)
    uw = np.concatenate([op.u, op.w])

    # ---- one point ---------------------------------------------------------------------------------
    x_tau = op.x - model.tau * op.xdot
    ref1 = _reference(model, op.x[None], x_tau[None], op.u[None], op.w[None])
    ref1_sum = np.concatenate([ref1[:, :, :nx] + ref1[:, :, nx:2 * nx], ref1[:, :, 2 * nx:]], axis=2)
    t_ctrl = _median(lambda: control.linearize(sys, op.x, uw), repeat, min_time=0.2)
    err_ctrl1 = _rel_error(_control_jacobian(control.linearize(sys, op.x, uw), nx, nu)[None], ref1_sum)
    # cold: a fresh model object has no cached Jacobian Function
    fresh = build_model(vehicle, delay=delay)
    op_fresh = trim(fresh, StraightLevel(1.5))
    t = time.perf_counter()
    linearise(fresh, op_fresh)
    t_cold = time.perf_counter() - t
    t_vm = _median(lambda: linearise(model, op), max(repeat, 50), min_time=0.2)
    lin = linearise(model, op)
    ours1 = np.concatenate([lin.A0, lin.A1, lin.B, lin.D], axis=1)[None]
    err_ours1 = _rel_error(ours1, ref1)
    results["one_point"] = {"control_linearize_s": t_ctrl, "linearise_s": t_vm, "linearise_cold_s": t_cold,
                            "ratio": t_ctrl / t_vm, "error_control": err_ctrl1, "error_linearise": err_ours1}
    echo("")
    echo("one point (straight-level trim, 1.5 m/s):")
    echo(f"  control.linearize (forward differences, eps 1e-6) {t_ctrl * 1e6:9.1f} us   max rel error {err_ctrl1:.2e}")
    echo(f"  linearise (SX virtual machine)                    {t_vm * 1e6:9.1f} us   max rel error {err_ours1:.2e}"
         f"   {t_ctrl / t_vm:6.1f}x faster")
    echo(f"  linearise, first call on a new model (its Jacobian Function read from the cache, or built there) "
         f"{t_cold * 1e3:.1f} ms")

    # ---- batches ----------------------------------------------------------------------------------
    has_cc = c_compiler() is not None
    if has_cc:
        from ..compiled import BIT_EXACT_FLAGS, compile_events, compile_uncached

        _, results["jit_compile_s"] = compile_uncached(kernel.fn, flags=BIT_EXACT_FLAGS)
        t = time.perf_counter()
        kernel.compiled()
        results["jit_load_s"] = time.perf_counter() - t
        how = compile_events()[-1].how if compile_events() else "?"
        echo(f"  compile of the Jacobian kernel ({' '.join(BIT_EXACT_FLAGS)}; once per machine, kept in the "
             f"compiled-code cache): {results['jit_compile_s']:.2f} s; this process: {how} in "
             f"{results['jit_load_s'] * 1e3:.1f} ms")
        t_jit1 = _median(lambda: linearise(model, op), max(repeat, 50), min_time=0.2)
        results["one_point"]["linearise_jit_s"] = t_jit1
        results["one_point"]["ratio_jit"] = t_ctrl / t_jit1
        echo(f"  linearise (compiled)                              {t_jit1 * 1e6:9.1f} us"
             f"                          {t_ctrl / t_jit1:6.1f}x faster")
    else:
        echo("  (no C compiler: batches use the SX virtual machine)")

    loop_n = int(control_loop)
    xs, us, ws = _random_points(model, max(max(points), loop_n), seed)
    # control.linearize loop on the first loop_n points (timed once: it is long)
    t = time.perf_counter()
    ctrl_jacs = [control.linearize(sys, xs[k], np.concatenate([us[k], ws[k]])) for k in range(loop_n)]
    t_loop = time.perf_counter() - t
    per_point = t_loop / loop_n
    results["control_loop"] = {"points": loop_n, "seconds": t_loop, "per_point_s": per_point}
    echo("")
    echo(f"control.linearize loop over {loop_n} points: {t_loop:.3f} s ({per_point * 1e6:.0f} us per point)")
    err_idx = np.random.default_rng(seed + 1).choice(loop_n, size=min(error_points, loop_n), replace=False)
    ref_sub = _reference(model, xs[err_idx], xs[err_idx], us[err_idx], ws[err_idx])
    ref_sub_sum = np.concatenate([ref_sub[:, :, :nx] + ref_sub[:, :, nx:2 * nx], ref_sub[:, :, 2 * nx:]], axis=2)
    err_ctrl = _rel_error(np.array([_control_jacobian(ctrl_jacs[k], nx, nu) for k in err_idx]), ref_sub_sum)
    results["control_loop"]["error"] = err_ctrl
    echo(f"  its max rel error over {err_idx.size} of the points: {err_ctrl:.2e}")
    results["batches"] = []
    for n in points:
        X, U, W = xs[:n], us[:n], ws[:n]
        jit = has_cc
        t_arr, best_arr = timed(lambda: linearise_arrays(model, X, U, W, jit=jit), max(repeat, 11))
        batch = linearise_arrays(model, X, U, W, jit=jit)
        ops = [OperatingPoint(x=X[k], u=U[k], w=W[k], xdot=np.zeros(nx), model_id=model.model_id,
                              state_names=model.state_names, input_names=model.input_names,
                              disturbance_names=model.disturbance_names) for k in range(n)]
        t_many, best_many = timed(lambda: linearise_many(model, ops, jit=jit), max(repeat, 11))
        sub = err_idx[err_idx < n]
        ours = np.concatenate([batch.A0[sub], batch.A1[sub], batch.B[sub], batch.D[sub]], axis=2)
        err = _rel_error(ours, ref_sub[np.isin(err_idx, sub)])
        t_ctrl_n = per_point * n
        entry = {"points": n, "linearise_arrays_s": t_arr, "linearise_many_s": t_many,
                 "linearise_arrays_best_s": best_arr, "linearise_many_best_s": best_many, "method": batch.method,
                 "control_loop_s": t_ctrl_n, "control_loop_measured": n <= loop_n,
                 "ratio_arrays": t_ctrl_n / t_arr, "ratio_many": t_ctrl_n / t_many, "error": err}
        results["batches"].append(entry)
        how = "measured" if n <= loop_n else f"extrapolated from {loop_n}"
        echo(f"{n} points ({batch.method}, 'thread' map over {os.cpu_count()} cores):")
        echo(f"  linearise_arrays -> JacobianBatch       {t_arr * 1e3:9.2f} ms   {t_ctrl_n / t_arr:8.0f}x "
             f"faster than the control.linearize loop ({t_ctrl_n:.2f} s, {how}); best {best_arr * 1e3:.2f} ms")
        echo(f"  linearise_many -> {n} LinearDelayModel {t_many * 1e3:9.2f} ms   {t_ctrl_n / t_many:8.0f}x"
             f"{'':44}best {best_many * 1e3:.2f} ms")
        echo(f"  max rel error vs complex step over {sub.size} points: {err:.2e}")

    if has_cc:
        results["default_path"] = _default_path(vehicle, delay, xs, us, ws, results["batches"], echo, model)
        if flags:
            results["flags"] = _flag_sets(kernel, xs, us, ws, echo)
    results["building"] = _model_building(vehicle, points, max(repeat, 11), seed, has_cc, echo)

    # ---- targets ----------------------------------------------------------------------------------
    echo("")
    echo("targets:")
    checks = []
    one = results["one_point"]
    ratio1 = one.get("ratio_jit", one["ratio"])
    checks.append(("one point >= 30x faster than control.linearize", ratio1 >= TARGETS["one_point_ratio"],
                   f"{one['ratio']:.1f}x (VM), {one.get('ratio_jit', float('nan')):.1f}x (compiled)"))
    for entry in results["batches"]:
        if entry["points"] == 1000:
            checks.append(("1000 points >= 300x faster than a control.linearize loop",
                           entry["ratio_many"] >= TARGETS["thousand_ratio"],
                           f"{entry['ratio_many']:.0f}x (list of LinearDelayModel), {entry['ratio_arrays']:.0f}x "
                           "(JacobianBatch)"))
        if entry["points"] == 10000:
            checks.append(("10000 points < 50 ms", entry["linearise_arrays_s"] < TARGETS["ten_thousand_seconds"],
                           f"{entry['linearise_arrays_s'] * 1e3:.1f} ms (JacobianBatch), "
                           f"{entry['linearise_many_s'] * 1e3:.1f} ms (list of LinearDelayModel)"))
    for entry in results["building"]:
        if entry["points"] == 10000:
            checks.append((f"10000 models built >= {TARGETS['building_ratio']:g}x faster than constructor + "
                           "op.to_dict() per point", entry["ratio"] >= TARGETS["building_ratio"],
                           f"{entry['ratio']:.1f}x ({entry['building_s'] * 1e3:.1f} ms vs "
                           f"{entry['per_point_constructor_s'] * 1e3:.1f} ms)"))
    worst = max([one["error_linearise"]] + [e["error"] for e in results["batches"]])
    checks.append(("error <= 1e-12 relative", worst <= TARGETS["relative_error"],
                   f"ours {worst:.1e}, python-control {max(err_ctrl, err_ctrl1):.1e}"))
    for text, ok, detail in checks:
        echo(f"  [{'PASS' if ok else 'MISS'}] {text}: {detail}")
    results["targets"] = [{"target": t, "met": bool(ok), "measured": d} for t, ok, d in checks]
    return results


def _default_path(vehicle, delay, xs, us, ws, batches, echo: Callable[[str], None], model=None) -> dict[str, Any]:
    """What a user gets: ``linearise_arrays`` with ``jit=None`` on a new model object, first call and
    repeated, beside the tuned path; then batch sizes never seen, with the maps built before and after."""
    from .. import build_model
    from ..jacobians import jacobian_kernel, linearise_arrays

    fresh = build_model(vehicle, delay=delay)
    echo("")
    echo("default path (jit=None) on a new model object, compiled code from the cache:")
    out: dict[str, Any] = {"sizes": []}
    for entry in batches:
        n = entry["points"]
        X, U, W = xs[:n], us[:n], ws[:n]
        t = time.perf_counter()
        batch = linearise_arrays(fresh, X, U, W)
        first = time.perf_counter() - t
        # in turn, so that the shared machine's load hits both alike
        default, tuned = (float(np.median(t)) for t in _alternating(
            (lambda: linearise_arrays(fresh, X, U, W), lambda: linearise_arrays(model, X, U, W, jit=True)), 11))
        out[n] = {"first_s": first, "repeated_s": default, "tuned_s": tuned, "method": batch.method}
        echo(f"  {n} points ({batch.method}): first call {first * 1e3:8.2f} ms (on the first size: the kernel "
             f"from the cache, its code loaded), repeated {default * 1e3:7.2f} ms, tuned path (jit=True, the "
             f"warmed model) {tuned * 1e3:7.2f} ms: default/tuned {default / tuned:.2f}x")
    kernel = jacobian_kernel(fresh)
    # the first three open the remaining size classes (one map each, at most four per model and
    # process); every later size, never seen before, reuses them
    for n in (10, 50, 200, 7, 33, 150, 333, 777, 1500, 2500, 5000):
        before = kernel.built_maps()
        X, U, W = xs[:n], us[:n], ws[:n]
        t = time.perf_counter()
        linearise_arrays(fresh, X, U, W)
        first = time.perf_counter() - t
        again = _median(lambda: linearise_arrays(fresh, X, U, W), 5)
        new = sorted(set(kernel.built_maps()) - set(before))
        out["sizes"].append({"points": n, "first_s": first, "repeated_s": again, "maps_built": len(new)})
        echo(f"  new batch size {n:5d}: first call {first * 1e3:7.2f} ms, repeated {again * 1e3:7.2f} ms, "
             f"maps built {len(new)}" + (f" ({new})" if new else ""))
    later = out["sizes"][3:]
    echo(f"  maps of this model: {[size for size, _ in kernel.built_maps()]} (sizes {MAP_SIZES_NOTE}); the "
         f"{len(later)} sizes after the first three built {sum(e['maps_built'] for e in later)} maps")
    return out


MAP_SIZES_NOTE = "16, 64, 256, 1024: full chunks of 1024 and a padded remainder"


def _flag_sets(kernel, xs, us, ws, echo: Callable[[str], None]) -> list[dict[str, Any]]:
    """Compile time and speed of the kernel under each flag set; bits against the VM."""
    from ..compiled import compile_uncached

    n = 1024
    args = [np.ascontiguousarray(a[:n]) for a in (xs, xs, us, ws)]

    def evaluate(fn):
        fmap = fn.map(n, "thread", max(1, min(os.cpu_count() or 1, 8)))
        buf, trigger = fmap.buffer()
        out = np.empty((n, kernel.size))
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(out))
        med, best = timed(trigger, 21)
        return out.copy(), med, best

    ref, vm_med, vm_best = evaluate(kernel.fn)
    echo("")
    echo(f"compile flags (kernel of {kernel.fn.n_instructions()} instructions; {n} points through one map):")
    echo(f"  virtual machine                                     {vm_med * 1e3:7.2f} ms (best {vm_best * 1e3:.2f})")
    rows = []
    for flags in (("-O1", "-fno-fast-math", "-ffp-contract=off"), ("-O2", "-fno-fast-math", "-ffp-contract=off")):
        fn, seconds = compile_uncached(kernel.fn, flags=flags)
        out, med, best = evaluate(fn)
        same = bool(np.array_equal(out, ref))
        rows.append({"flags": list(flags), "compile_s": seconds, "eval_s": med, "eval_best_s": best, "bits_equal": same})
        echo(f"  {' '.join(flags):<36s} compile {seconds:5.2f} s, {med * 1e3:7.2f} ms (best {best * 1e3:.2f}), "
             f"bits equal to the VM: {same}")
    return rows


def _trim_speeds(model, echo: Callable[[str], None]) -> None:
    """trim at 20 speeds never seen (one ipopt solver serves them all), then at the same speeds again."""
    from ..trim import StraightLevel, trim

    speeds = np.linspace(0.6, 1.8, 20)
    rounds = []
    for _ in range(2):
        times = []
        for s in speeds:
            t = time.perf_counter()
            trim(model, StraightLevel(speed=float(s), depth=10.0))
            times.append(time.perf_counter() - t)
        rounds.append(times)
    echo("")
    echo(f"trim, StraightLevel at 20 speeds on a new model: first {rounds[0][0] * 1e3:.1f} ms (builds the "
         f"problem and its solver), each new speed after it {np.median(rounds[0][1:]) * 1e3:.1f} ms (median), "
         f"the same speeds again {np.median(rounds[1]) * 1e3:.1f} ms")


def _perturbed_points(model, count: int, seed: int) -> list:
    """``count`` OperatingPoints of ``model``: trims at 20 speeds, each perturbed (full points:
    names, condition, residual, as ``trim`` returns them)."""
    import dataclasses

    from ..trim import StraightLevel, trim

    rng = np.random.default_rng(seed)
    trims = [trim(model, StraightLevel(speed=float(s), depth=10.0)) for s in np.linspace(0.6, 1.8, 20)]
    scale = np.array([0, 0, 0.1, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.02, 0.02, 0.02])
    points = []
    for k in range(count):
        op = trims[k % len(trims)]
        points.append(dataclasses.replace(op, x=op.x + rng.normal(scale=scale),
                                          u=op.u + 0.01 * rng.normal(size=op.u.size)))
    return points


def _per_point_constructor(model, batch, ops) -> list:
    """The models as the constructor builds them, one call per point, each ``info`` holding
    ``op.to_dict()`` (the layout and cost of the code before the models held their points)."""
    from ..linear.model import LinearDelayModel
    from ..linearise import COORDINATES

    base = {"vehicle": model.name, "model_id": model.model_id, "tau": model.tau, "position_frame": "ned",
            "coordinates": COORDINATES}
    names = (batch.state_names, batch.input_names, batch.disturbance_names)
    return [LinearDelayModel(A0=batch.A0[k], A1=batch.A1[k], B=batch.B[k], D=batch.D[k], tau=model.tau,
                             state_names=names[0], input_names=names[1], disturbance_names=names[2],
                             info={**base, "operating_point": op.to_dict()})
            for k, op in enumerate(ops)]


def _alternating(fns: tuple[Callable[[], Any], ...], repeat: int) -> list[np.ndarray]:
    """Wall times (s) of each of ``fns``, run in turn ``repeat`` times after a warm-up.

    In turn, so that a load on the shared machine hits them alike; a result is released
    after its clock stops (freeing 10 000 models is no part of building them).
    """
    for fn in fns:
        fn()
    times = np.empty((repeat, len(fns)))
    for k in range(repeat):
        for j, fn in enumerate(fns):
            t = time.perf_counter()
            result = fn()
            times[k, j] = time.perf_counter() - t
            del result
    return [times[:, j] for j in range(len(fns))]


def _model_building(vehicle: str, points, repeat: int, seed: int, jit: bool,
                    echo: Callable[[str], None]) -> list[dict[str, Any]]:
    """``linearise_many`` on the README model: Jacobians vs building, beside the per-point constructor."""
    from .. import build_model
    from ..dynamics.model import StateDelay
    from ..jacobians import linearise_arrays
    from ..linearise import linearise_many

    model = build_model(vehicle, delay=StateDelay(*README_DELAY))
    _trim_speeds(model, echo)
    echo("")
    echo(f"model building: linearise_many on {model.name} with StateDelay(tau={README_DELAY[0]:g}, "
         f"terms={README_DELAY[1]}) (the README's model), trimmed and perturbed points:")
    out = []
    for n in points:
        ops = _perturbed_points(model, n, seed)
        X, U, W, XD = (np.array([getattr(op, k) for op in ops]) for k in ("x", "u", "w", "xdot"))
        XT = X - model.tau * XD
        batch = linearise_arrays(model, X, U, W, XT, jit=jit)
        # the building time of run k is linearise_many's minus linearise_arrays' of the same k; the
        # per-point constructor is timed on the same batch, without the Jacobians (in its favour)
        t_many, t_jac, t_old = _alternating((lambda: linearise_many(model, ops, jit=jit),
                                             lambda: linearise_arrays(model, X, U, W, XT, jit=jit),
                                             lambda: _per_point_constructor(model, batch, ops)), repeat)
        # the two paths build the same matrices (a check, not a timing)
        new, old = linearise_many(model, ops, jit=jit), _per_point_constructor(model, batch, ops)
        step = max(1, n // 50)
        same = all(np.array_equal(a.A0, b.A0) and np.array_equal(a.D, b.D)
                   and a.to_dict()["operating_point"] == b.info["operating_point"]
                   for a, b in zip(new[::step], old[::step]))
        building = float(np.median(t_many - t_jac))
        entry = {"points": n, "linearise_many_s": float(np.median(t_many)),
                 "linearise_many_best_s": float(t_many.min()), "jacobians_s": float(np.median(t_jac)),
                 "jacobians_best_s": float(t_jac.min()), "building_s": building,
                 "building_best_s": float(t_many.min() - t_jac.min()),
                 "per_point_constructor_s": float(np.median(t_old)),
                 "per_point_constructor_best_s": float(t_old.min()),
                 "ratio": float(np.median(t_old)) / building, "same_models": bool(same), "method": batch.method}
        out.append(entry)
        echo(f"{n} points ({batch.method}):")
        echo(f"  linearise_many                          {entry['linearise_many_s'] * 1e3:9.2f} ms   "
             f"best {entry['linearise_many_best_s'] * 1e3:.2f} ms")
        echo(f"    Jacobian evaluation (linearise_arrays) {entry['jacobians_s'] * 1e3:8.2f} ms   "
             f"best {entry['jacobians_best_s'] * 1e3:.2f} ms")
        echo(f"    model building (the rest)              {building * 1e3:8.2f} ms   "
             f"{building / n * 1e6:.2f} us per model; from the best runs {entry['building_best_s'] * 1e3:.2f} ms")
        old_s = entry["per_point_constructor_s"]
        echo(f"  per-point constructor + op.to_dict()    {old_s * 1e3:9.2f} ms   best {t_old.min() * 1e3:.2f} ms   "
             f"{old_s / n * 1e6:.2f} us per model: building is {entry['ratio']:.1f}x faster")
        echo(f"  same matrices and operating points on both paths: {same}")
    return out


def run(args) -> int:
    from ..io import atomic_write_json
    results = run_bench(vehicle=args.vehicle, points=tuple(args.points), repeat=args.repeat,
                        control_loop=args.control_loop, error_points=args.error_points, seed=args.seed,
                        delay_tau=args.tau, undelayed=args.undelayed, flags=args.flags)
    if args.json:
        atomic_write_json(args.json, results)
        print(f"wrote {args.json}")
    return 0


def register(sub) -> None:
    from ..app.arguments import positive_int

    p = sub.add_parser("linearise", help="exact linearisation vs python-control's control.linearize",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--vehicle", default="nps_auv2", help="vehicle (default nps_auv2)")
    p.add_argument("--points", type=positive_int, nargs="+", default=[1000, 10000], help="batch sizes (default 1000 10000)")
    p.add_argument("--repeat", type=positive_int, default=5,
                   help="timed repetitions (at least 11 for the batches); the median is reported")
    p.add_argument("--control-loop", type=positive_int, default=1000,
                   help="points in the control.linearize loop (larger batches are extrapolated from it)")
    p.add_argument("--error-points", type=positive_int, default=200, help="points checked against the complex step")
    p.add_argument("--tau", type=float, default=None, help="bench a model with every term delayed by tau (s)")
    p.add_argument("--undelayed", action="store_true", help="bench the undelayed model (default: the README's)")
    p.add_argument("--flags", action="store_true", help="also compare the kernel's compile flags (-O1, -O2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    p.set_defaults(func=run)
