"""The linear model holds its operating point by reference; its files (new and old layout)
load back to it; the trusted batch constructor builds what the constructor builds; the
file module needs no CasADi; results keep the content of their ``to_dict``."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.io import to_jsonable
from auv_symbolic.linear.files import load_linear_model, save_linear_model
from auv_symbolic.linear.model import LinearDelayModel
from auv_symbolic.linearise import COORDINATES
from auv_symbolic.operating_point import (
    CONDITIONS,
    Dive,
    OperatingPoint,
    SteadyTurn,
    StraightLevel,
    condition_from_dict,
)

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[1]
SUFFIXES = (".json", ".npz", ".mat")


def _point(**kw) -> OperatingPoint:
    """A small operating point without CasADi (three states, a turn-like condition)."""
    base = dict(x=[0.0, 0.1, 1.5], u=[0.2], w=[0.0, 0.3], xdot=[1.5, 0.0, 0.0],
                condition=SteadyTurn(speed=1.5, yaw_rate=0.05), residual=1e-15, status="solved", model_id="toy-1",
                state_names=("x_n", "theta", "u"), input_names=("delta",), disturbance_names=("X_ext", "Y_ext"),
                growing_states=("x_n",), info={"solver": "newton"})
    return OperatingPoint(**{**base, **kw})


def _small_model(op=None, frame="ned", **kw) -> LinearDelayModel:
    rng = np.random.default_rng(3)
    return LinearDelayModel(A0=rng.normal(size=(3, 3)), A1=0.1 * rng.normal(size=(3, 3)), B=rng.normal(size=(3, 1)),
                            D=rng.normal(size=(3, 2)), tau=0.2, state_names=("x_n", "theta", "u"),
                            input_names=("delta",), disturbance_names=("X_ext", "Y_ext"),
                            info={"vehicle": "toy"}, operating_point=op, position_frame=frame, **kw)


def _assert_same_point(back: OperatingPoint, op: OperatingPoint) -> None:
    """Equal in everything a file keeps (``info``, the solver statistics, is not written)."""
    assert type(back) is OperatingPoint
    for k in ("x", "u", "w", "xdot"):
        assert np.array_equal(getattr(back, k), getattr(op, k)) and not getattr(back, k).flags.writeable, k
    for k in ("condition", "residual", "status", "model_id", "state_names", "input_names", "disturbance_names",
              "growing_states"):
        assert getattr(back, k) == getattr(op, k), k
    assert type(back.condition) is type(op.condition)


# -- the operating point by reference ------------------------------------------------
def test_operating_point_is_held_by_reference_and_survives_select():
    op = _point()
    lin = _small_model(op, "path")
    assert lin.operating_point is op and lin.position_frame == "path"
    sub = lin.select(states=["theta", "u"], inputs=[])
    assert sub.operating_point is op and sub.position_frame == "path"
    assert lin.with_matrices(tau=0.3).operating_point is op
    assert "operating_point" not in lin.info and "position_frame" not in lin.info
    d = lin.to_dict()
    assert d["operating_point"] == op.to_dict() and d["position_frame"] == "path" and d["info"] == {"vehicle": "toy"}
    paper = LinearDelayModel(A0=[[-1.0]], B=[[1.0]])
    assert paper.operating_point is None and paper.position_frame == "ned"
    assert paper.to_dict()["operating_point"] is None


def test_delay_free_model_and_law_read_the_model_they_were_built_from():
    op = _point()
    lin = LinearDelayModel(A0=[[-1.0, 0.2], [0.0, -2.0]], A1=[[0.3, 0.0], [0.1, 0.2]], B=[[1.0], [0.5]], tau=0.1,
                           state_names=("theta", "u"), operating_point=op, position_frame="path")
    dfree = auv.delay_free(lin)
    assert dfree.operating_point is op and dfree.position_frame == "path"
    law = auv.design_law(dfree, Q=1.0, R=1.0)
    assert law.delay_free_model is dfree and law.A is dfree.A and law.A1 is lin.A1 and law.B is lin.B
    assert law.tau == lin.tau and law.state_names == lin.state_names and law.input_names == lin.input_names
    assert law.position_frame == "path" and law.disturbance_names == lin.disturbance_names
    # everything the simulator reads from a law
    for name in ("K", "K_w", "A", "A1", "tau", "state_names", "input_names", "disturbance_names", "exosystem",
                 "position_frame"):
        getattr(law, name)


@pytest.mark.parametrize("bad, error", [
    (dict(operating_point={"x": [0.0]}), auv.ArgumentTypeError),
    (dict(position_frame="body"), auv.ArgumentValueError),
    (dict(position_frame=None), auv.ArgumentTypeError),
])
def test_bad_operating_point_or_frame_is_named(bad, error):
    with pytest.raises(error, match="operating_point|position_frame"):
        LinearDelayModel(A0=[[-1.0]], B=[[1.0]], **bad)


@pytest.mark.parametrize("protocol", range(2, pickle.HIGHEST_PROTOCOL + 1))
def test_pickled_model_with_operating_point_stays_read_only(protocol):
    lin = _small_model(_point())
    back = pickle.loads(pickle.dumps(lin, protocol=protocol))
    for k in ("A0", "A1", "B", "D", "C"):
        assert np.array_equal(getattr(back, k), getattr(lin, k))
        with pytest.raises(ValueError):
            getattr(back, k)[0, 0] = 1.0
    _assert_same_point(back.operating_point, lin.operating_point)
    assert back.operating_point.info == {"solver": "newton"}
    for k in ("x", "u", "w", "xdot"):
        with pytest.raises(ValueError):
            getattr(back.operating_point, k)[0] = 1.0
    assert back.position_frame == lin.position_frame


# -- OperatingPoint.from_dict and the conditions -------------------------------------
@pytest.mark.parametrize("condition", [StraightLevel(1.2, depth=3.0), SteadyTurn(1.5, -0.04, heading=0.3),
                                       Dive(1.1, pitch=-0.2), None, "a note", {"type": "MyOwn", "speed": 2.0}])
def test_operating_point_round_trip_through_json(condition):
    op = _point(condition=condition, residual=float("nan"))
    back = OperatingPoint.from_dict(json.loads(json.dumps(to_jsonable(op.to_dict()))))
    for k in ("x", "u", "w", "xdot"):
        assert np.array_equal(getattr(back, k), getattr(op, k))
    assert back.condition == condition and type(back.condition) is type(condition)
    assert np.isnan(back.residual) and back.info == {}
    assert (back.state_names, back.input_names, back.disturbance_names) == (op.state_names, op.input_names,
                                                                             op.disturbance_names)


def test_nameless_operating_point_round_trip():
    op = OperatingPoint(x=[1.0, 2.0], u=[], w=[3.0], xdot=[0.0, 0.5])
    back = OperatingPoint.from_dict(op.to_dict())
    assert back.x.tolist() == [1.0, 2.0] and back.w.tolist() == [3.0] and back.state_names == ()


def test_condition_registry():
    assert set(CONDITIONS) == {"StraightLevel", "SteadyTurn", "Dive"}
    for cond in (StraightLevel(1.2), SteadyTurn(1.5, 0.05), Dive(1.0, -0.1)):
        assert condition_from_dict(cond.to_dict()) == cond
    with pytest.raises(auv.TrimError, match="yaw_rate"):  # a rebuilt condition is validated again
        condition_from_dict({"type": "SteadyTurn", "speed": 1.5, "yaw_rate": 0.0})
    import importlib

    # one class, wherever it is imported from
    assert auv.StraightLevel is StraightLevel and auv.TrimCondition is CONDITIONS["Dive"].__mro__[1]
    assert importlib.import_module("auv_symbolic.trim").StraightLevel is StraightLevel


def test_operating_point_from_bad_data_is_named():
    with pytest.raises(auv.ArgumentTypeError, match="mapping"):
        OperatingPoint.from_dict([1.0, 2.0])
    with pytest.raises(auv.ArgumentValueError, match="lacks u, w"):
        OperatingPoint.from_dict({"x": [1.0]})
    with pytest.raises(auv.ArgumentTypeError, match="operating point u"):
        OperatingPoint.from_dict({"x": [1.0], "u": 3.0, "w": []})


# -- files: new layout, old layout ---------------------------------------------------
@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("with_op", [True, False])
def test_new_files_round_trip(tmp_path, suffix, with_op):
    lin = _small_model(_point() if with_op else None, "path" if with_op else "ned")
    back = load_linear_model(save_linear_model(lin, tmp_path / f"lin{suffix}"))
    for k in ("A0", "A1", "B", "D", "C"):
        assert np.array_equal(getattr(back, k), getattr(lin, k)), k
    for k in ("tau", "state_names", "input_names", "disturbance_names", "output_names", "info", "position_frame"):
        assert getattr(back, k) == getattr(lin, k), k
    if with_op:
        _assert_same_point(back.operating_point, lin.operating_point)
    else:
        assert back.operating_point is None


@pytest.fixture(scope="module")
def turn_model():
    """The model, point and linearisation the old-layout fixtures were written from (tests/data/README.md).

    Today's trim of the fixtures' condition equals their point to round-off, not bit for bit: since
    the trim's ipopt solver takes the speed-dependent scale as a parameter (one solver for every
    speed), theta moved by 1 ulp and the bow planes by 3 ulps (1.3e-18). The point is therefore
    today's trim with the fixtures' x and u (read from the JSON, not by the loader under test),
    and the matrices are those the current code computes there.
    """
    import dataclasses

    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    trimmed = auv.trim(model, auv.SteadyTurn(speed=1.5, yaw_rate=0.05))
    stored = json.loads((DATA / "old_layout_turn_path.json").read_text())["info"]["operating_point"]
    x, u = (np.array([stored[k][name] for name in names]) for k, names in
            (("x", trimmed.state_names), ("u", trimmed.input_names)))
    np.testing.assert_allclose(x, trimmed.x, rtol=1e-15, atol=1e-17)
    np.testing.assert_allclose(u, trimmed.u, rtol=1e-15, atol=1e-17)
    op = dataclasses.replace(trimmed, x=x, u=u)
    return model, op, auv.linearise(model, op, outputs=["z_d", "theta", "psi"], position_frame="path")


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_old_layout_files_load(turn_model, suffix):
    """A file written by the code before this layout (operating point and frame in ``info``) loads to the
    model the current code computes: matrices bit for bit, the operating point and frame as fields."""
    model, op, lin = turn_model
    back = load_linear_model(DATA / f"old_layout_turn_path{suffix}")
    for k in ("A0", "A1", "B", "D", "C"):
        assert np.array_equal(getattr(back, k), getattr(lin, k)), k
    for k in ("tau", "state_names", "input_names", "disturbance_names", "output_names"):
        assert getattr(back, k) == getattr(lin, k), k
    assert back.position_frame == "path"
    _assert_same_point(back.operating_point, op)
    assert back.operating_point.condition == SteadyTurn(speed=1.5, yaw_rate=0.05)
    # the copies of the model id and tau are gone: what is left is what linearise writes
    assert back.info == lin.info == {"vehicle": "nps_auv2", "coordinates": COORDINATES}


def test_old_layout_dict_reads_like_the_new_one(turn_model):
    _, _, lin = turn_model
    old = json.loads((DATA / "old_layout_turn_path.json").read_text())
    assert "operating_point" in old["info"] and "operating_point" not in old  # it is the old layout
    new = json.loads(json.dumps(to_jsonable(lin.to_dict())))
    # the same content: what the old info held is now in two fields (and the copies are gone)
    assert new["operating_point"] == old["info"]["operating_point"]
    assert new["position_frame"] == old["info"]["position_frame"]
    assert old["info"]["model_id"] == new["operating_point"]["model_id"] and old["info"]["tau"] == new["tau"]
    assert {k: v for k, v in old["info"].items() if k not in ("operating_point", "position_frame", "model_id",
                                                              "tau")} == new["info"]
    assert {k: v for k, v in old.items() if k != "info"} == {k: v for k, v in new.items()
                                                            if k not in ("info", "operating_point", "position_frame")}
    # an old info whose copies disagree with the fields keeps them (nothing is silently lost)
    odd = {**old, "info": {**old["info"], "tau": 0.5}}
    assert LinearDelayModel.from_dict(odd).info["tau"] == 0.5


def _fresh(lines: str) -> str:
    """stdout of ``lines`` run in a fresh interpreter at the repository root, with the package face
    bypassed (what ``auv_symbolic/__init__.py`` imports is another matter)."""
    script = ("import sys, types\n"
              "pkg = types.ModuleType('auv_symbolic'); pkg.__path__ = ['auv_symbolic']\n"
              "sys.modules['auv_symbolic'] = pkg\n" + lines)
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_files_module_imports_no_casadi(suffix):
    """linear.files and what it imports load without CasADi, and read a file there."""
    out = _fresh("from auv_symbolic.linear.files import load_linear_model\n"
                 f"lin = load_linear_model({str(DATA / f'old_layout_turn_path{suffix}')!r})\n"
                 "assert lin.operating_point.condition.yaw_rate == 0.05\n"
                 "print(sorted(m for m in sys.modules if m.split('.')[0] == 'casadi'))\n")
    assert out == "[]"


def test_linear_model_needs_no_scipy_linalg():
    """The linear package's re-exports are lazy: the model and its JSON files need neither CasADi nor
    scipy.linalg (the delay-free transformation and the roots do)."""
    out = _fresh("from auv_symbolic.linear import LinearDelayModel, load_linear_model\n"
                 f"load_linear_model({str(DATA / 'old_layout_turn_path.json')!r})\n"
                 "print('casadi' in sys.modules, 'scipy.linalg' in sys.modules)\n"
                 "from auv_symbolic.linear import DelayFreeModel\n"
                 "print('scipy.linalg' in sys.modules)\n")
    assert out.split() == ["False", "False", "True"]


# -- the trusted batch constructor ---------------------------------------------------
def _stacks(N=4, n=3, p=1, m=2, seed=5):
    rng = np.random.default_rng(seed)
    flat = rng.normal(size=(N, n * (2 * n + p + m)))
    flat.setflags(write=False)
    a, b, c = n * n, 2 * n * n, 2 * n * n + n * p
    # the layout of the Jacobian kernel's output: per-point blocks, each C-ordered
    return (flat[:, :a].reshape(N, n, n), flat[:, a:b].reshape(N, n, n), flat[:, b:c].reshape(N, n, p),
            flat[:, c:].reshape(N, n, m))


def test_trusted_constructor_equals_the_constructor_field_by_field():
    A0, A1, B, D = _stacks()
    ops = [_point(x=[0.0, 0.1 * k, 1.5]) for k in range(4)]
    first = LinearDelayModel(A0=A0[0], A1=A1[0], B=B[0], D=D[0], C=[[0.0, 1.0, 0.0]], tau=0.2,
                             state_names=("x_n", "theta", "u"), input_names=("delta",),
                             disturbance_names=("X_ext", "Y_ext"), output_names=("theta",), info={"vehicle": "toy"},
                             operating_point=ops[0], position_frame="path")
    batch = LinearDelayModel._batch_like(first, A0[1:], A1[1:], B[1:], D[1:], ops[1:])
    assert len(batch) == 3
    for k, lin in enumerate(batch, start=1):
        ref = LinearDelayModel(A0=A0[k], A1=A1[k], B=B[k], D=D[k], C=first.C, tau=first.tau,
                               state_names=first.state_names, input_names=first.input_names,
                               disturbance_names=first.disturbance_names, output_names=first.output_names,
                               info=first.info, operating_point=ops[k], position_frame="path")
        assert list(vars(lin)) == list(vars(ref))
        for name, v in vars(ref).items():
            g = getattr(lin, name)
            assert type(g) is type(v), name
            if isinstance(v, np.ndarray):
                assert np.array_equal(g, v) and g.dtype == v.dtype and g.shape == v.shape, name
                assert not g.flags.writeable and g.flags.c_contiguous, name
            elif name == "operating_point":
                assert g is ops[k]
            else:
                assert g == v, name
        assert lin.info is not first.info
        back = pickle.loads(pickle.dumps(lin, 5))
        assert not back.A0.flags.writeable and np.array_equal(back.A0, A0[k])


def test_trusted_constructor_refuses_what_it_cannot_trust():
    A0, A1, B, D = _stacks()
    first = LinearDelayModel(A0=A0[0], A1=A1[0], B=B[0], D=D[0])
    writable = np.array(A0[1:])
    with pytest.raises(auv.ShapeError, match="read-only"):
        LinearDelayModel._batch_like(first, writable, A1[1:], B[1:], D[1:], [None] * 3)
    with pytest.raises(auv.ShapeError):
        LinearDelayModel._batch_like(first, A0[1:, :2], A1[1:], B[1:], D[1:], [None] * 3)
    with pytest.raises(auv.ShapeError):  # one point too few
        LinearDelayModel._batch_like(first, A0[1:], A1[1:], B[1:], D[1:], [None] * 2)
    strided = A0[1:, :, ::-1]  # read-only, right shape, but not C-contiguous per point
    with pytest.raises(auv.ShapeError, match="C-contiguous"):
        LinearDelayModel._batch_like(first, strided, A1[1:], B[1:], D[1:], [None] * 3)
    with pytest.raises(auv.ArgumentTypeError, match="OperatingPoint"):
        LinearDelayModel._batch_like(first, A0[1:], A1[1:], B[1:], D[1:], [None, {"x": []}, None])


# -- to_dict keeps its content -------------------------------------------------------
def test_law_and_delay_free_to_dict_keep_their_content():
    """The liu2022 law's and delay-free model's ``to_dict`` against the output of the code before the
    law read A, A1, B, tau and the names from its DelayFreeModel (tests/data/README.md)."""
    from auv_symbolic.examples import liu2022

    law = json.loads(json.dumps(to_jsonable(liu2022.design().to_dict())))
    # the law's dict gained the model it was designed on (so SuppressionLaw.from_dict can rebuild it)
    assert law.pop("model") == json.loads(json.dumps(to_jsonable(liu2022.model().to_dict())))
    # and the roots' multiplicities, the delay-free solution's principal flag (issue 11, item 6)
    assert law["open_loop_roots"].pop("multiplicities") == [1] * len(law["open_loop_roots"]["roots"])
    if "delay_free" in law:
        assert law["delay_free"].pop("principal") is True
    assert law == json.loads((DATA / "liu2022_law_to_dict_b65c6bc.json").read_text())
    dfree = json.loads(json.dumps(to_jsonable(auv.delay_free(liu2022.model()).to_dict())))
    old = json.loads((DATA / "liu2022_delay_free_to_dict_b65c6bc.json").read_text())
    # the model's dict gains the two fields (no operating point for the paper's model)
    assert dfree["model"].pop("operating_point") is None and dfree["model"].pop("position_frame") == "ned"
    assert dfree.pop("principal") is True
    assert dfree == old


def test_building_benchmark_compares_like_with_like():
    """The benchmark's two building paths (linearise_many and one constructor per point with
    op.to_dict() in info) build the same matrices and operating points (its figures: not here)."""
    from auv_symbolic.bench.linearise import _model_building

    lines: list[str] = []
    (entry,) = _model_building("nps_auv2", (24,), 2, 0, False, lines.append)
    assert entry["same_models"] and entry["points"] == 24
    assert any("per-point constructor" in line for line in lines)
