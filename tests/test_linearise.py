"""Exact linearisation: complex-step agreement, structural zeros, decoupling,
sweeps across executors (bit-identical), exports with round trip, the Pade
option against python-control, and the errors."""

from __future__ import annotations

import json
import types
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic._complex_step import complex_step_jacobians
from auv_symbolic._model_cache import sx_function
from auv_symbolic.errors import LinearisationError, NameSelectionError
from auv_symbolic.linear.files import load_linear_model, save_linear_model
from auv_symbolic.jacobians import jacobian_kernel, jacobian_sparsity, linearise_arrays
from auv_symbolic.linearise import COORDINATES, linearise, linearise_many
from auv_symbolic.operating_point import OperatingPoint
from auv_symbolic.trim import Dive, SteadyTurn, StraightLevel, reference_trajectory, trim

LATERAL = ["y_e", "phi", "psi", "v", "p", "r"]
LONGITUDINAL = ["x_n", "z_d", "theta", "u", "w", "q"]


@pytest.fixture(scope="module")
def nps():
    return auv.build_model("nps_auv2")


@pytest.fixture(scope="module")
def nps_delayed():
    return auv.build_model("nps_auv2", delay=auv.StateDelay(0.1, auv.DELAY_TERMS))


@pytest.fixture(scope="module")
def remus():
    return auv.build_model("remus100")


@pytest.fixture(scope="module")
def nps_op(nps):
    return trim(nps, StraightLevel(speed=1.5))


def _random_points(model, count, seed):
    rng = np.random.default_rng(seed)
    x = np.zeros((count, 12))
    x[:, 0:3] = rng.uniform(-50, 50, (count, 3))
    x[:, 3:6] = rng.uniform(-0.5, 0.5, (count, 3))
    x[:, 6] = rng.uniform(0.5, 2.0, count)
    x[:, 7:9] = rng.uniform(-0.3, 0.3, (count, 2))
    x[:, 9:12] = rng.uniform(-0.2, 0.2, (count, 3))
    x_tau = x + rng.normal(0.0, 0.02, x.shape)
    lo, hi = np.asarray(model.input_lower), np.asarray(model.input_upper)
    u = rng.uniform(0.8 * lo, 0.8 * hi, (count, model.n_inputs))
    u[:, -1] = rng.uniform(200.0, 0.95 * hi[-1], count)
    w = np.hstack([rng.uniform(-100, 100, (count, 6)), rng.uniform(-0.5, 0.5, (count, 3))])
    return x, x_tau, u, w


def _complex_step_batch(model, x, x_tau, u, w, h=1e-20):
    """d xdot / d [x, x_tau, u, w] at every point, by complex step (independent of CasADi AD)."""
    return complex_step_jacobians(sx_function(model), [x, x_tau, u, w], h=h)


@pytest.mark.parametrize("which", ["nps", "nps_delayed", "remus"])
def test_jacobians_match_complex_step(which, request):
    model = request.getfixturevalue(which)
    x, x_tau, u, w = _random_points(model, 120, seed=7)
    batch = linearise_arrays(model, x, u, w, x_tau)
    ref = _complex_step_batch(model, x, x_tau, u, w)
    exact = np.concatenate([batch.A0, batch.A1, batch.B, batch.D], axis=2)
    assert exact.shape == ref.shape
    # relative to the largest entry of each matrix at each point
    worst = 0.0
    col = 0
    for n in (12, 12, model.n_inputs, model.n_disturbances):
        blk = slice(col, col + n)
        scale = np.max(np.abs(ref[:, :, blk]), axis=(1, 2), keepdims=True)
        scale = np.where(scale == 0.0, 1.0, scale)
        worst = max(worst, float(np.max(np.abs(exact[:, :, blk] - ref[:, :, blk]) / scale)))
        col += n
    assert worst <= 1e-10, worst
    # entrywise too, where the entry is not tiny
    big = np.abs(ref) > 1e-6 * np.max(np.abs(ref))
    assert np.max(np.abs(exact - ref)[big] / np.abs(ref)[big]) <= 1e-10


def test_fourth_order_central_difference_agrees_off_trim(nps, nps_op):
    # Off the trim: at v = w = q = r = 0 the cross-flow speed sqrt(v_x^2 + w_x^2) + 1e-6 has a
    # curvature scale of 1e-6 (reference section 5), so no finite difference step is accurate there.
    x = nps_op.x + np.array([0, 0, 0, 0.1, 0.05, 0.2, 0.1, 0.1, 0.05, 0.02, 0.03, 0.05])
    u = nps_op.u
    op = OperatingPoint(x=x, u=u, w=nps_op.w, xdot=np.zeros(12), model_id=nps.model_id)
    lin = linearise(nps, op)
    A = np.zeros((12, 12))
    for j in range(12):
        h = 1e-3
        e = np.zeros(12)
        e[j] = h
        f = [nps.xdot(x + k * e, u) for k in (-2, -1, 1, 2)]
        A[:, j] = (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)
    assert np.max(np.abs(A - lin.A0)) <= 1e-8 * np.max(np.abs(lin.A0))


def test_structural_zeros(nps, nps_delayed, remus):
    for model in (nps, nps_delayed, remus):
        sp = jacobian_sparsity(model)
        names = list(model.state_names)
        for pos in ("x_n", "y_e"):
            assert not sp["A0"][:, names.index(pos)].any()
            assert not sp["A1"][:, names.index(pos)].any()
    assert not jacobian_sparsity(nps)["A1"].any()  # no delay: A1 is structurally zero
    sp = jacobian_sparsity(nps_delayed)
    assert sp["A1"].any()
    # and the numbers respect the pattern exactly
    x, x_tau, u, w = _random_points(nps_delayed, 20, seed=3)
    batch = linearise_arrays(nps_delayed, x, u, w, x_tau)
    assert np.all(batch.A0[:, ~sp["A0"]] == 0.0) and np.all(batch.A1[:, ~sp["A1"]] == 0.0)
    assert np.all(batch.B[:, ~sp["B"]] == 0.0) and np.all(batch.D[:, ~sp["D"]] == 0.0)


def _blocks(lin):
    names = list(lin.state_names)
    lat = [names.index(n) for n in LATERAL]
    lon = [names.index(n) for n in LONGITUDINAL]
    ins = list(lin.input_names)
    lat_in = [ins.index("delta_r")]
    lon_in = [ins.index(n) for n in ins if n != "delta_r"]
    return lat, lon, lat_in, lon_in


def test_lateral_longitudinal_decoupling_at_straight_level():
    # NPS AUV II with a diagonal inertia tensor about the CO: exact zeros
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(Ixy=0.0, Iyz=0.0, Ixz=0.0)
    model = auv.build_model(vehicle)
    op = trim(model, StraightLevel(speed=1.5))
    lin = linearise(model, op)
    lat, lon, lat_in, lon_in = _blocks(lin)
    assert np.all(lin.A0[np.ix_(lat, lon)] == 0.0)
    assert np.all(lin.A0[np.ix_(lon, lat)] == 0.0)
    assert np.all(lin.B[np.ix_(lat, lon_in)] == 0.0)
    assert np.all(lin.B[np.ix_(lon, lat_in)] == 0.0)
    assert np.any(lin.A0[np.ix_(lat, lat)] != 0.0) and np.any(lin.A0[np.ix_(lon, lon)] != 0.0)


def test_nps_products_of_inertia_are_the_only_coupling(nps, nps_op):
    # With the tabulated Ixy = Iyz = Ixz = -13.58 kg m^2 the mass matrix couples pitch with
    # roll and yaw, so A0 = M^-1 (force Jacobian) couples the blocks (entries up to ~3e-3);
    # the kinematic rows stay exactly decoupled and the force Jacobian M A0 decouples to round-off.
    lin = linearise(nps, nps_op)
    lat, lon, lat_in, lon_in = _blocks(lin)
    kin = [k for k in lat if k < 6], [k for k in lon if k < 6]
    assert np.all(lin.A0[np.ix_(kin[0], lon)] == 0.0) and np.all(lin.A0[np.ix_(kin[1], lat)] == 0.0)
    coupling = np.max(np.abs(lin.A0[np.ix_(lat, lon)]))
    assert 1e-4 < coupling < 1e-2
    M = nps.mass_matrix()
    forces = M @ lin.A0[6:]
    forces_B = M @ lin.B[6:]
    lat_nu = [k - 6 for k in lat if k >= 6]
    lon_nu = [k - 6 for k in lon if k >= 6]
    scale = np.max(np.abs(forces))
    assert np.max(np.abs(forces[np.ix_(lat_nu, lon)])) <= 1e-12 * scale
    assert np.max(np.abs(forces[np.ix_(lon_nu, lat)])) <= 1e-12 * scale
    assert np.max(np.abs(forces_B[np.ix_(lat_nu, lon_in)])) <= 1e-12 * np.max(np.abs(forces_B))


def test_delay_split_sums_to_undelayed_jacobian(nps, nps_delayed):
    op0 = trim(nps, SteadyTurn(1.5, 0.04))
    opd = trim(nps_delayed, SteadyTurn(1.5, 0.04))
    lin0, lind = linearise(nps, op0), linearise(nps_delayed, opd)
    assert lind.tau == 0.1 and lind.has_delay and not lin0.has_delay
    # same trim (the delay does not change a steady state except through the lagged heading,
    # which f only reads in the position rows)
    assert np.allclose(opd.u, op0.u, rtol=1e-9, atol=1e-9)
    total = lind.A0 + lind.A1
    rows = [k for k, n in enumerate(lin0.state_names) if n not in ("x_n", "y_e")]
    assert np.allclose(total[rows], lin0.A0[rows], rtol=1e-10, atol=1e-12)


def test_names_info_and_select(nps, nps_op):
    lin = linearise(nps, nps_op)
    assert lin.state_names == nps.state_names
    assert lin.input_names == nps.input_names
    assert lin.disturbance_names == nps.disturbance_names
    assert lin.output_names == nps.state_names
    assert lin.operating_point is nps_op and lin.position_frame == "ned"  # a reference, not a copy
    assert lin.info == {"vehicle": nps.name, "coordinates": COORDINATES}  # no copy of the point, tau, model_id
    d = lin.to_dict()
    assert d["operating_point"]["u"]["n_rpm"] == pytest.approx(1193.662, abs=1e-3)
    assert d["operating_point"]["model_id"] == nps.model_id and d["position_frame"] == "ned"
    json.dumps(d)  # plain JSON
    hp = lin.select(states=["w", "q", "z_d", "theta"], inputs=["delta_s"])
    assert hp.A0.shape == (4, 4) and hp.B.shape == (4, 1) and hp.state_names == ("w", "q", "z_d", "theta")
    assert hp.operating_point is nps_op and hp.position_frame == "ned"
    paper = lin.select(states=["u", "v", "w", "r"])
    assert paper.A0.shape == (4, 4)
    y = linearise(nps, nps_op, outputs=["z_d", "theta"])
    assert y.C.shape == (2, 12) and y.output_names == ("z_d", "theta")


def test_errors(nps, nps_op, remus, nps_delayed):
    lin = linearise(nps, nps_op)
    with pytest.raises(NameSelectionError, match="Did you mean 'theta'"):
        lin.select(states=["thetta"])
    with pytest.raises(NameSelectionError):
        lin.select(inputs=["rudder"])
    with pytest.raises(NameSelectionError):
        linearise(nps, nps_op, outputs=["depth"])
    with pytest.raises(LinearisationError, match="model_id|belongs to model"):
        linearise(remus, nps_op)
    with pytest.raises(LinearisationError, match="belongs to model"):
        linearise(nps_delayed, nps_op)  # same vehicle, different delay
    with pytest.raises(LinearisationError, match="belongs to model"):
        linearise_many(nps, [nps_op, trim(remus, StraightLevel(1.0))])
    for field in ("x", "u"):
        bad = OperatingPoint(x=nps_op.x, u=nps_op.u, w=nps_op.w, xdot=nps_op.xdot, model_id=nps.model_id)
        value = getattr(bad, field).copy()
        value[0] = np.nan
        object.__setattr__(bad, field, value)  # bypassing the OperatingPoint's own validation
        with pytest.raises(LinearisationError, match="NaN"):
            linearise(nps, bad)
    duck = types.SimpleNamespace(x=nps_op.x, u=nps_op.u, w=nps_op.w, xdot=nps_op.xdot, model_id=nps.model_id)
    with pytest.raises(auv.ArgumentTypeError, match="OperatingPoint"):
        linearise(nps, duck)
    with pytest.raises(auv.ArgumentValueError, match="non-finite"):  # an OperatingPoint cannot even hold NaN
        OperatingPoint(x=np.full(12, np.nan), u=nps_op.u, w=nps_op.w, xdot=np.zeros(12))
    x = np.tile(nps_op.x, (3, 1))
    u = np.tile(nps_op.u, (3, 1))
    u[1, 2] = np.nan
    with pytest.raises(LinearisationError, match="point 1"):
        linearise_arrays(nps, x, u)
    with pytest.raises(auv.ArgumentValueError, match="position_frame"):
        linearise(nps, nps_op, position_frame="body")
    with pytest.raises(auv.ArgumentTypeError, match="position_frame"):
        linearise_many(nps, [nps_op], position_frame=None)
    with pytest.raises(auv.ArgumentTypeError, match="OperatingPoint"):
        linearise(nps, "not an operating point")


def test_kernel_built_once_per_model(nps, remus):
    assert jacobian_kernel(nps) is jacobian_kernel(nps)
    assert jacobian_kernel(nps) is not jacobian_kernel(remus)
    other = auv.build_model("nps_auv2")
    assert jacobian_kernel(other) is not jacobian_kernel(nps)  # keyed on the model object, no global surprise


def test_linearise_many_equals_linearise_bitwise(nps):
    ops = [trim(nps, StraightLevel(s)) for s in (0.6, 1.0, 1.4, 1.8)]
    ops.append(trim(nps, SteadyTurn(1.2, 0.03)))
    ops.append(trim(nps, Dive(1.2, -0.1)))
    many = linearise_many(nps, ops)
    for op, lin in zip(ops, many):
        one = linearise(nps, op)
        for k in ("A0", "A1", "B", "D", "C"):
            assert np.array_equal(getattr(one, k), getattr(lin, k))
        assert lin.operating_point is op and one.operating_point is op


def _sweep_arrays(model, count=3000):
    x, x_tau, u, w = _random_points(model, count, seed=11)
    return x, u, w, x_tau


def _assert_batches_identical(a, b):
    for k in ("A0", "A1", "B", "D"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k


def test_process_pool_sweep_bit_identical(nps_delayed):
    x, u, w, x_tau = _sweep_arrays(nps_delayed)
    serial = linearise_arrays(nps_delayed, x, u, w, x_tau, jit=False)
    with ProcessPoolExecutor(max_workers=2) as pool:
        par = linearise_arrays(nps_delayed, x, u, w, x_tau, executor=pool, chunk_size=700, jit=False)
    _assert_batches_identical(serial, par)


def test_process_pool_linearise_many(nps):
    ops = [trim(nps, StraightLevel(s)) for s in np.linspace(0.5, 1.8, 6)]
    serial = linearise_many(nps, ops)
    with ProcessPoolExecutor(max_workers=2) as pool:
        par = linearise_many(nps, ops, executor=pool, chunk_size=2)
    for a, b in zip(serial, par):
        assert np.array_equal(a.A0, b.A0) and np.array_equal(a.B, b.B) and np.array_equal(a.D, b.D)


@pytest.mark.parametrize("bad, error", [(0, auv.ArgumentValueError), (-1, auv.ArgumentValueError),
                                        (0.5, auv.ArgumentTypeError), (2.0, auv.ArgumentTypeError),
                                        (True, auv.ArgumentTypeError), ("3", auv.ArgumentTypeError)])
def test_bad_chunk_size_is_refused_before_any_work(nps, bad, error):
    # -1 once sent no task at all and returned uninitialised memory as Jacobians
    x, u, w, x_tau = _sweep_arrays(nps, 10)
    with ThreadPoolExecutor(2) as pool, pytest.raises(error, match="chunk_size"):
        linearise_arrays(nps, x, u, w, x_tau, executor=pool, chunk_size=bad)


@pytest.mark.slow
def test_dask_sweep_bit_identical(nps_delayed):
    distributed = pytest.importorskip("distributed")
    x, u, w, x_tau = _sweep_arrays(nps_delayed)
    serial = linearise_arrays(nps_delayed, x, u, w, x_tau, jit=False)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2,
                            dashboard_address=None) as client:
        # the workers compile the Jacobian (JIT) themselves: still the same bits as the serial VM
        par = linearise_arrays(nps_delayed, x, u, w, x_tau, executor=client.get_executor(), chunk_size=500)
    from auv_symbolic.compiled import c_compiler
    assert par.method == ("casadi-jit-c" if c_compiler() else "casadi-sx-vm")
    _assert_batches_identical(serial, par)


def test_large_batch_progress_and_chunks(nps, capsys):
    x, u, w, x_tau = _sweep_arrays(nps, 2500)
    a = linearise_arrays(nps, x, u, w, x_tau, progress=True, jit=False)
    assert "linearise" in capsys.readouterr().err  # tqdm bar on stderr
    b = linearise_arrays(nps, x[:1300], u[:1300], w[:1300], x_tau[:1300])
    _assert_batches_identical(types.SimpleNamespace(**{k: getattr(a, k)[:1300] for k in ("A0", "A1", "B", "D")}), b)


# -- turn: the time-varying position rows and the path frame --------------------
def test_turn_position_rows_rotate_with_heading(remus):
    op = trim(remus, SteadyTurn(1.5, 0.05))
    lin0 = linearise(remus, op)
    t = 20.0
    x_t = reference_trajectory(op, t)
    op_t = OperatingPoint(x=x_t, u=op.u, w=op.w, xdot=op.xdot, condition=op.condition, model_id=op.model_id,
                          state_names=op.state_names, input_names=op.input_names,
                          disturbance_names=op.disturbance_names, growing_states=op.growing_states)
    lin_t = linearise(remus, op_t)
    a = 0.05 * t
    Rz = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    # every row but x_n, y_e is time-invariant along the turn
    assert np.allclose(lin_t.A0[2:], lin0.A0[2:], rtol=0, atol=1e-12)
    assert np.allclose(lin_t.B[2:], lin0.B[2:], rtol=0, atol=1e-12)
    # the position rows rotate with psi*(t)
    assert np.allclose(lin_t.A0[:2], Rz @ lin0.A0[:2], rtol=0, atol=1e-12)
    path = linearise(remus, op, position_frame="path")
    assert path.A0[0, 1] == pytest.approx(0.05) and path.A0[1, 0] == pytest.approx(-0.05)
    assert np.array_equal(path.A0[2:], lin0.A0[2:])
    assert path.position_frame == "path" and path.operating_point is op
    assert path.select(states=["x_n", "y_e", "psi"]).position_frame == "path"
    straight = trim(remus, StraightLevel(1.5))
    assert np.array_equal(linearise(remus, straight, position_frame="path").A0, linearise(remus, straight).A0)


# -- exports ---------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".npz", ".json", ".mat"])
def test_export_round_trip(nps_delayed, suffix, tmp_path):
    op = trim(nps_delayed, SteadyTurn(1.5, 0.04))
    for lin in (linearise(nps_delayed, op), linearise(nps_delayed, op).select(states=["w", "q", "theta"],
                                                                              inputs=["delta_s"],
                                                                              disturbances=[])):
        path = save_linear_model(lin, tmp_path / f"lin{suffix}")
        back = load_linear_model(path)
        for k in ("A0", "A1", "B", "D", "C"):
            assert np.array_equal(getattr(lin, k), getattr(back, k)), k
        assert back.tau == lin.tau
        for k in ("state_names", "input_names", "disturbance_names", "output_names"):
            assert getattr(back, k) == getattr(lin, k)
        assert back.info == lin.info and back.position_frame == lin.position_frame
        _assert_same_operating_point(back.operating_point, op)
    assert [p.name for p in tmp_path.iterdir()] == [f"lin{suffix}"]  # no temporary files left


def _assert_same_operating_point(back, op):
    """Equal in everything a file keeps (``info``, the solver statistics, stays behind)."""
    assert type(back) is OperatingPoint and back is not op
    for k in ("x", "u", "w", "xdot"):
        assert np.array_equal(getattr(back, k), getattr(op, k)) and not getattr(back, k).flags.writeable, k
    for k in ("condition", "residual", "status", "model_id", "state_names", "input_names", "disturbance_names",
              "growing_states"):
        assert getattr(back, k) == getattr(op, k), k
    assert type(back.condition) is type(op.condition)


def test_export_bad_suffix(nps, nps_op, tmp_path):
    with pytest.raises(auv.ArgumentValueError, match="npz"):
        save_linear_model(linearise(nps, nps_op), tmp_path / "lin.csv")
    with pytest.raises(auv.ModelFileError):
        load_linear_model(tmp_path / "missing.npz")


def test_to_statespace_names_and_delay_free_limit(nps_delayed):
    pytest.importorskip("control")
    lin = linearise(nps_delayed, trim(nps_delayed, StraightLevel(1.5)))
    ss = lin.to_statespace("limit")
    assert np.array_equal(ss.A, lin.A0 + lin.A1)
    assert list(ss.state_labels) == list(lin.state_names)
    assert list(ss.input_labels) == list(lin.input_names) + list(lin.disturbance_names)


def test_pade_option_matches_python_control_interconnection():
    control = pytest.importorskip("control")
    # a small delay system where every state is delayed
    A0 = np.array([[-0.594, 1.0597], [-3.9403, -0.396]])
    A1 = np.array([[0.0, 0.2], [0.2, -0.1]])
    B = np.array([[0.0], [3.0]])
    lin = auv.LinearDelayModel(A0=A0, A1=A1, B=B, tau=0.3, state_names=["a", "b"], input_names=["u"])
    approx = lin.to_statespace(pade_order=3)
    # python-control: plant with inputs [z_a, z_b, u], the delays as Pade blocks in feedback
    plant = control.ss(A0, np.hstack([A1, B]), np.eye(2), np.zeros((2, 3)))
    num, den = control.pade(0.3, 3)
    delay = control.append(control.tf2ss(num, den), control.tf2ss(num, den))
    loop = control.interconnect(
        [control.ss(plant, inputs=["za", "zb", "u"], outputs=["a", "b"], name="plant"),
         control.ss(delay, inputs=["a", "b"], outputs=["za", "zb"], name="delay")],
        inputs=["u"], outputs=["a", "b"])
    w = np.logspace(-2, 2, 40)
    r1 = approx.frequency_response(w)
    r2 = loop.frequency_response(w)
    assert np.allclose(np.squeeze(r1.complex[:, 0]), np.squeeze(r2.complex), rtol=1e-9, atol=1e-12)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(approx.A)), np.sort_complex(np.linalg.eigvals(loop.A)),
                       rtol=1e-8)


def test_vertical_plane_eigenvalues_match_reference():
    # reference section 1.8 (MSS HEAD parameters rho = 1025, W = B = 53400 N, sign-corrected
    # heave Coriolis): d w_dot / d q = -0.2368 and eig(w, q, theta) = -0.527 +- 0.169i, -0.058
    vehicle = auv.load_vehicle("nps_auv2").with_parameters(rho=1025.0, g=9.81, mass=53400 / 9.81, buoyancy=53400.0)
    model = auv.build_model(vehicle)
    lin = linearise(model, trim(model, StraightLevel(1.5)))
    names = list(lin.state_names)
    assert lin.A0[names.index("w"), names.index("q")] == pytest.approx(-0.2368, abs=5e-5)
    ev = np.linalg.eigvals(lin.select(states=["w", "q", "theta"]).A0)
    ev = ev[np.argsort(ev.imag)]
    assert ev[0] == pytest.approx(-0.527 - 0.169j, abs=1e-3)
    assert ev[1] == pytest.approx(-0.058, abs=1e-3)
    assert ev[2] == pytest.approx(-0.527 + 0.169j, abs=1e-3)


def test_jit_gives_the_same_bits_as_the_sx_virtual_machine(nps_delayed):
    from auv_symbolic.compiled import c_compiler
    if c_compiler() is None:
        pytest.skip("no C compiler")
    x, x_tau, u, w = _random_points(nps_delayed, 600, seed=5)
    vm = linearise_arrays(nps_delayed, x, u, w, x_tau, jit=False)
    jit = linearise_arrays(nps_delayed, x, u, w, x_tau, jit=True)
    assert vm.method == "casadi-sx-vm" and jit.method == "casadi-jit-c"
    _assert_batches_identical(vm, jit)
    assert not jit.A0.flags.writeable


def test_batch_models_equal_constructor_built_models(nps):
    ops = [trim(nps, StraightLevel(s)) for s in (0.7, 1.1, 1.6)]
    lins = linearise_many(nps, ops, outputs=["z_d", "theta"])
    for op, lin in zip(ops, lins):
        ref = _constructor_built(lin)
        assert set(vars(ref)) == set(vars(lin))
        for k, v in vars(ref).items():
            got = getattr(lin, k)
            if isinstance(v, np.ndarray):
                assert np.array_equal(v, got) and got.dtype == v.dtype and not got.flags.writeable
            else:
                assert got == v, k
        assert lin.operating_point is op
    assert lins[0].info is not lins[1].info


def _constructor_built(lin):
    return auv.LinearDelayModel(A0=lin.A0, A1=lin.A1, B=lin.B, D=lin.D, C=lin.C, tau=lin.tau,
                                state_names=lin.state_names, input_names=lin.input_names,
                                disturbance_names=lin.disturbance_names, output_names=lin.output_names,
                                info=lin.info, operating_point=lin.operating_point,
                                position_frame=lin.position_frame)


def _assert_same_fields(got, ref):
    """Every field equal, of the same type, in the same order; arrays of the same dtype,
    read-only and with the same contiguity; the operating point the same object."""
    assert list(vars(got)) == list(vars(ref))
    for k, v in vars(ref).items():
        g = getattr(got, k)
        assert type(g) is type(v), k
        if isinstance(v, np.ndarray):
            assert np.array_equal(v, g) and g.dtype == v.dtype and g.shape == v.shape, k
            assert not g.flags.writeable and g.flags.c_contiguous == v.flags.c_contiguous, k
        elif k == "operating_point":
            assert g is v
        else:
            assert g == v, k


@pytest.mark.parametrize("case", ["nps", "nps_delayed_outputs", "remus_turn_path"])
def test_batch_fast_path_equals_constructor_and_linearise(case, request):
    """The trusted batch constructor against the constructor and against linearise(), field by
    field, immutability and pickling under every protocol (the operating point included)."""
    import dataclasses
    import pickle

    if case == "nps":
        model, kw = request.getfixturevalue("nps"), {}
        ops = [trim(model, StraightLevel(s)) for s in (0.7, 1.6)] + [trim(model, Dive(1.2, -0.1))]
    elif case == "nps_delayed_outputs":
        model, kw = request.getfixturevalue("nps_delayed"), {"outputs": ["z_d", "theta"]}
        ops = [trim(model, StraightLevel(s)) for s in (0.9, 1.4)] + [trim(model, SteadyTurn(1.2, 0.03))]
    else:
        model, kw = request.getfixturevalue("remus"), {"position_frame": "path"}
        ops = [trim(model, SteadyTurn(1.5, r)) for r in (0.03, -0.05)] + [trim(model, StraightLevel(1.5))]
    lins = linearise_many(model, ops, **kw)
    for op, lin in zip(ops, lins):
        assert lin.operating_point is op and lin.position_frame == kw.get("position_frame", "ned")
        ref = _constructor_built(lin)
        _assert_same_fields(lin, ref)
        one = linearise(model, op, **kw)
        _assert_same_fields(lin, one)
        assert lin.info == one.info == ref.info == {"vehicle": model.name, "coordinates": COORDINATES}
        assert json.dumps(lin.to_dict()) == json.dumps(one.to_dict())
        assert lin.to_dict()["operating_point"] == op.to_dict()
        with pytest.raises(dataclasses.FrozenInstanceError):
            lin.A0 = np.zeros((12, 12))
        with pytest.raises(dataclasses.FrozenInstanceError):
            lin.operating_point = None
        for k in ("A0", "A1", "B", "D", "C"):
            with pytest.raises(ValueError):
                getattr(lin, k)[0, 0] = 1.0
        for protocol in range(2, pickle.HIGHEST_PROTOCOL + 1):
            back = pickle.loads(pickle.dumps(lin, protocol))
            ref_back = pickle.loads(pickle.dumps(ref, protocol))
            assert type(back) is auv.LinearDelayModel and list(vars(back)) == list(vars(ref_back))
            for k, v in vars(ref_back).items():
                g = getattr(back, k)
                if isinstance(v, np.ndarray):
                    assert np.array_equal(g, v) and not g.flags.writeable and not v.flags.writeable, (protocol, k)
                elif k == "operating_point":
                    _assert_same_operating_point(g, op)
                    _assert_same_operating_point(v, op)
                else:
                    assert g == v, (protocol, k)
    # names are shared, each point's info is its own, each holds its own point
    assert lins[0].state_names is lins[1].state_names and lins[0].C is lins[1].C
    assert lins[0].info is not lins[1].info
    assert [lin.operating_point for lin in lins] == ops


def _root(arr):
    while arr.base is not None:
        arr = arr.base
    return arr


def test_batch_models_are_views_and_release_their_batch(nps):
    """Each model's matrices after the first are C-contiguous read-only views of one batch
    block, which nothing cached keeps alive once the models are gone."""
    import gc
    import weakref

    ops = [trim(nps, StraightLevel(s)) for s in (0.8, 1.0, 1.3)]
    lins = linearise_many(nps, ops)
    root = _root(lins[1].A0)
    for lin in lins[1:]:
        for k in ("A0", "A1", "B", "D"):
            assert _root(getattr(lin, k)) is root and getattr(lin, k).flags.c_contiguous
    ref = weakref.ref(root)
    del lins, lin, root
    gc.collect()
    assert ref() is None
    batch = linearise_arrays(nps, np.array([op.x for op in ops]), np.array([op.u for op in ops]))
    assert all(_root(getattr(batch, k)) is _root(batch.A0) for k in ("A1", "B", "D"))
    assert batch.A0[1].flags.c_contiguous and batch.D[0].flags.c_contiguous


def test_linearise_many_falls_back_to_per_point_checks(nps, nps_op):
    """Anything but a clean batch of this model's OperatingPoints is checked point by
    point, and the error names the point: another type, a NaN smuggled in, a wrong size."""
    duck = types.SimpleNamespace(x=nps_op.x, u=nps_op.u, w=nps_op.w, xdot=nps_op.xdot, model_id=nps.model_id)
    with pytest.raises(auv.ArgumentTypeError, match="OperatingPoint .* at index 1, got SimpleNamespace"):
        linearise_many(nps, [nps_op, duck])
    bad = OperatingPoint(x=nps_op.x, u=nps_op.u, w=nps_op.w, xdot=nps_op.xdot, model_id=nps.model_id)
    x = nps_op.x.copy()
    x[4] = np.nan
    object.__setattr__(bad, "x", x)  # bypassing the OperatingPoint's own validation
    with pytest.raises(LinearisationError, match="index 1 x holds NaN"):
        linearise_many(nps, [nps_op, bad])
    short = OperatingPoint(x=nps_op.x[:6], u=nps_op.u, w=nps_op.w, xdot=np.zeros(6), model_id=nps.model_id)
    with pytest.raises(LinearisationError, match="entries"):
        linearise_many(nps, [nps_op, short])
    # vectors of another dtype or layout (only by bypassing the validation) take the per-point path
    # and give the same matrices as clean points
    odd = OperatingPoint(x=nps_op.x, u=nps_op.u, w=nps_op.w, xdot=nps_op.xdot, model_id=nps.model_id)
    object.__setattr__(odd, "u", nps_op.u.astype(np.longdouble))  # the same values, 16 bytes each
    object.__setattr__(odd, "x", np.repeat(nps_op.x, 2)[::2])  # not C-contiguous
    clean = linearise_many(nps, [nps_op, nps_op])
    for lin in linearise_many(nps, [nps_op, odd]):
        for k in ("A0", "A1", "B", "D"):
            assert np.array_equal(getattr(lin, k), getattr(clean[0], k)), k
    # points without names, or with other names, are held as they are
    nameless = OperatingPoint(x=nps_op.x, u=nps_op.u, w=nps_op.w, xdot=nps_op.xdot, model_id=nps.model_id)
    renamed = OperatingPoint(x=nps_op.x, u=nps_op.u, w=nps_op.w, xdot=nps_op.xdot, model_id=nps.model_id,
                             state_names=[f"s{k}" for k in range(12)], input_names=nps_op.input_names[:2],
                             disturbance_names=["d"] * 9, condition=nps_op.condition)
    pts = [nameless, renamed, nps_op]
    for op, lin in zip(pts, linearise_many(nps, pts)):
        one = linearise(nps, op)
        assert lin.operating_point is op and one.operating_point is op and lin.info == one.info
        assert lin.to_dict()["operating_point"] == op.to_dict()
        _assert_same_fields(lin, one)
    assert linearise(nps, nameless).to_dict()["operating_point"]["x"] == nps_op.x.tolist()


def test_kernel_common_subexpressions_keep_every_bit(nps_delayed):
    """The kernel merges common subexpressions (ca.cse); the Jacobian without that step
    gives the same bits at random points."""
    import casadi as ca

    f = sx_function(nps_delayed)
    args = [ca.SX.sym(f.name_in(i), f.size1_in(i)) for i in range(4)]
    J = ca.jacobian(f(*args), ca.vertcat(*args))
    plain = ca.Function("plain", args, [ca.densify(J)])
    kernel = jacobian_kernel(nps_delayed)
    assert kernel.fn.n_instructions() < plain.n_instructions()
    x, x_tau, u, w = _random_points(nps_delayed, 300, seed=8)
    batch = linearise_arrays(nps_delayed, x, u, w, x_tau, jit=False)
    ref = np.array(plain.map(300)(x.T, x_tau.T, u.T, w.T)).reshape(12, 300, -1).transpose(1, 0, 2)
    ours = np.concatenate([batch.A0, batch.A1, batch.B, batch.D], axis=2)
    assert np.array_equal(ours, ref)


@pytest.mark.parametrize("count", [1, 1024, 1025])
def test_chunk_edges_bitwise(nps, count):
    """A batch below one chunk (padded result), exactly one chunk, one point past it
    (scratch buffer for the tail): the same bits as the one-point path."""
    x, x_tau, u, w = _random_points(nps, count, seed=3)
    batch = linearise_arrays(nps, x, u, w, x_tau, jit=False)
    assert batch.A0.shape == (count, 12, 12)
    for k in sorted({0, count // 2, count - 1}):
        one = jacobian_kernel(nps).single(x[k], x_tau[k], u[k], w[k])
        got = np.concatenate([getattr(batch, m)[k].reshape(-1) for m in ("A0", "A1", "B", "D")])
        assert np.array_equal(got, one)


@pytest.mark.parametrize("name", ["nps_auv2", "remus100"])
def test_jacobians_match_differences_of_the_independent_numpy_model(name):
    # tests/reference_models.py (branch refnp) is written from the reference facts without the
    # package's physics; it is real-valued only (math.*), so this uses 6th-order central
    # differences, step 1e-3 of each variable's scale: truncation ~1e-15, round-off ~1e-13.
    rm = pytest.importorskip("tests.reference_models")
    model = auv.build_model(name)
    x, _, u, w = _random_points(model, 12, seed=21)
    batch = linearise_arrays(model, x, u, w)
    coeffs = ((1, 45.0), (2, -9.0), (3, 1.0))
    worst = 0.0
    for k in range(x.shape[0]):
        point = np.concatenate([x[k], u[k], w[k]])
        nx, nu = 12, model.n_inputs

        def g(z):
            return rm.reference_xdot(name, z[:nx], z[nx:nx + nu], z[nx + nu:])

        J = np.zeros((12, point.size))
        for j in range(point.size):
            h = 1e-3 * max(1.0, abs(point[j]))
            acc = np.zeros(12)
            for m, c in coeffs:
                e = np.zeros(point.size)
                e[j] = m * h
                acc += c * (g(point + e) - g(point - e))
            J[:, j] = acc / (60.0 * h)
        exact = np.hstack([batch.A0[k] + batch.A1[k], batch.B[k], batch.D[k]])
        worst = max(worst, float(np.max(np.abs(J - exact)) / np.max(np.abs(exact))))
    assert worst <= 1e-10, worst


def test_path_frame_model_predicts_the_nonlinear_turn(remus):
    # The documented claim: in a steady turn the path-frame linear model is exactly
    # time-invariant. Perturb the nonlinear model and compare its deviation from the circle,
    # horizontal part rotated into the turning frame, with expm(A t) dx0: the relative error
    # must shrink in proportion to the perturbation (first-order exactness), while the
    # NED-frame model frozen at t = 0 gets the positions wrong by O(psi_dot t).
    from scipy.integrate import solve_ivp
    from scipy.linalg import expm

    rate = 0.05
    op = trim(remus, SteadyTurn(1.5, rate))
    path = linearise(remus, op, position_frame="path")
    ned = linearise(remus, op)
    errors, ned_errors = [], []
    for scale in (1.0, 0.1):
        dx0 = np.zeros(12)
        dx0[[1, 7, 11, 3]] = np.array([0.02, 2e-3, 1e-3, 1e-3]) * scale  # y_e, v, r, phi
        sol = solve_ivp(lambda t, x: remus.xdot(x, op.u, op.w), (0.0, 40.0), op.x + dx0, method="DOP853",
                        rtol=1e-12, atol=1e-13, t_eval=[10.0, 25.0, 40.0])
        err = ned_err = 0.0
        for k, t in enumerate(sol.t):
            dev = sol.y[:, k] - reference_trajectory(op, t)
            a = rate * t
            Rz = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            dev_path = dev.copy()
            dev_path[:2] = Rz.T @ dev[:2]
            pred = expm(path.A0 * t) @ dx0
            err = max(err, np.max(np.abs(dev_path - pred)) / np.max(np.abs(pred)))
            pred_ned = expm(ned.A0 * t) @ dx0
            ned_err = max(ned_err, np.max(np.abs(dev - pred_ned)) / np.max(np.abs(pred_ned)))
        errors.append(err)
        ned_errors.append(ned_err)
    assert errors[1] < 1e-3 and errors[1] < 0.2 * errors[0]
    assert min(ned_errors) > 0.3
