"""The simulator's declared contract: protocols, frozen plants, picklable trajectories, layout."""

from __future__ import annotations

import ast
import dataclasses
import doctest
import importlib
import pickle
import re
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.errors import ArgumentTypeError, ArgumentValueError, ShapeError
from auv_symbolic.examples import liu2022
from auv_symbolic.operating_point import OperatingPoint
from auv_symbolic.simulate import (LawProtocol, LinearPlant, NonlinearPlant, PlantProtocol, SimulationSetupError,
                                   collocation_step, simulate)
from auv_symbolic.simulate.base import (ExosystemProtocol, LinearModelProtocol, OperatingPointProtocol,
                                        VehicleModelProtocol, missing_members, protocol_members)

SIMULATE = Path(auv.__file__).parent / "simulate"


@pytest.fixture(scope="module")
def law():
    return liu2022.design()


def _duck_law(law, **changes):
    """A SimpleNamespace with exactly the attributes of LawProtocol, copied from ``law``."""
    fields = {name: getattr(law, name) for name in protocol_members(LawProtocol)}
    fields.update(changes)
    return SimpleNamespace(**fields)


def _turning_model():
    """Planar kinematics x_n' = V cos psi, y_e' = V sin psi, psi' = r(t - tau) + u (a steady turn at u = 0)."""
    x, xt, u, w = ca.SX.sym("x", 4), ca.SX.sym("x_tau", 4), ca.SX.sym("u", 1), ca.SX.sym("w", 1)
    V = 1.5
    xdot = ca.vertcat(V * ca.cos(x[2]), V * ca.sin(x[2]), xt[3] + u, -x[3] + 0.05 + w)
    f = ca.Function("f", [x, xt, u, w], [xdot], ["x", "x_tau", "u", "w"], ["xdot"])
    names = ("x_n", "y_e", "psi", "r")
    model = SimpleNamespace(f=f, tau=0.1, state_names=names, input_names=("u",), disturbance_names=("w",),
                            model_id="turning")
    op = OperatingPoint(x=[0.0, 0.0, 0.0, 0.05], u=[0.0], w=[0.0], xdot=[V, 0.0, 0.05, 0.0], model_id="turning",
                        state_names=names, input_names=("u",), disturbance_names=("w",),
                        growing_states=("x_n", "y_e", "psi"))
    return model, op


# -- the protocols ------------------------------------------------------------
def test_the_package_objects_satisfy_the_protocols(law):
    lin = liu2022.model()
    model, op = _turning_model()
    assert missing_members(LinearPlant(lin), PlantProtocol) == []
    assert missing_members(NonlinearPlant(model, op), PlantProtocol) == []
    assert missing_members(law, LawProtocol) == []
    assert missing_members(law.exosystem, ExosystemProtocol) == []
    assert missing_members(lin, LinearModelProtocol) == []
    assert missing_members(op, OperatingPointProtocol) == []
    assert missing_members(auv.build_model("remus100"), VehicleModelProtocol) == []
    assert law.position_frame == "ned"


def test_the_law_protocol_is_what_the_simulator_reads():
    assert protocol_members(LawProtocol) == ("K", "K_w", "A", "A1", "tau", "state_names", "input_names",
                                             "disturbance_names", "exosystem", "position_frame")
    assert protocol_members(ExosystemProtocol) == ("G", "H", "disturbance_names", "w0")


def test_a_duck_typed_law_and_exosystem_give_the_same_run_bit_for_bit(law):
    exo = law.exosystem
    duck_exo = SimpleNamespace(G=exo.G, H=exo.H, disturbance_names=exo.disturbance_names, w0=exo.w0)
    plant = LinearPlant(liu2022.model())
    real = simulate(plant, law, exo, w0=[1.0, 1.0], t_end=1.0)
    duck = simulate(plant, _duck_law(law, exosystem=duck_exo), duck_exo, w0=[1.0, 1.0], t_end=1.0)
    assert np.array_equal(real.x, duck.x) and np.array_equal(real.u, duck.u)


def test_a_law_without_feedforward_runs_with_an_exosystem(law):
    """K_w None means no feedforward: the same run as K_w = 0 (it was a CasADi dimension error)."""
    plant = LinearPlant(liu2022.model())
    none = simulate(plant, _duck_law(law, K_w=None), law.exosystem, w0=[1.0, 1.0], t_end=1.0)
    zero = simulate(plant, _duck_law(law, K_w=np.zeros((1, 2))), law.exosystem, w0=[1.0, 1.0], t_end=1.0)
    assert np.array_equal(none.x, zero.x) and np.array_equal(none.u, zero.u) and np.any(none.d != 0.0)


@pytest.mark.parametrize("missing", protocol_members(LawProtocol))
def test_a_law_without_an_attribute_is_a_type_error_naming_it(law, missing):
    duck = _duck_law(law)
    delattr(duck, missing)
    with pytest.raises(ArgumentTypeError, match=rf"law \(SimpleNamespace\) has no attribute '{missing}'.*Fix: "):
        simulate(LinearPlant(liu2022.model()), duck, law.exosystem, t_end=0.1)


@pytest.mark.parametrize("missing", protocol_members(ExosystemProtocol))
def test_an_exosystem_without_an_attribute_is_a_type_error_naming_it(law, missing):
    exo = {name: getattr(law.exosystem, name) for name in protocol_members(ExosystemProtocol)}
    del exo[missing]
    with pytest.raises(ArgumentTypeError, match=rf"exosystem \(SimpleNamespace\) has no attribute '{missing}'"):
        simulate(LinearPlant(liu2022.model()), law, SimpleNamespace(**exo), t_end=0.1)
    with pytest.raises(ArgumentTypeError, match=rf"law.exosystem \(SimpleNamespace\) has no attribute '{missing}'"):
        simulate(LinearPlant(liu2022.model()), _duck_law(law, exosystem=SimpleNamespace(**exo)), t_end=0.1)


def test_an_object_that_is_no_plant_is_a_type_error():
    with pytest.raises(ArgumentTypeError, match=r"plant must be a LinearPlant.*no 'state_names'.*'rhs'"):
        simulate(SimpleNamespace(A0=[[1.0]]), None, t_end=0.1)
    with pytest.raises(TypeError):
        simulate("nps_auv2", None, t_end=0.1)


def test_a_bare_linear_model_is_wrapped():
    lin = liu2022.model()
    assert np.array_equal(simulate(lin, None, t_end=0.5, history=[1.0, 0.0]).x,
                          simulate(LinearPlant(lin), None, t_end=0.5, history=[1.0, 0.0]).x)


def test_nonlinear_plant_names_what_model_and_op_lack():
    model, op = _turning_model()
    with pytest.raises(ArgumentTypeError, match=r"NonlinearPlant op \(SimpleNamespace\) has no attribute "
                                                r"'model_id', 'state_names', 'input_names', 'growing_states'"):
        NonlinearPlant(model, SimpleNamespace(x=op.x, u=op.u, w=op.w, xdot=op.xdot))
    with pytest.raises(ArgumentTypeError, match=r"NonlinearPlant model \(OperatingPoint\) has no attribute 'f'"):
        NonlinearPlant(op, op)


# -- frozen plants --------------------------------------------------------------
def test_plants_are_frozen():
    model, op = _turning_model()
    for plant in (LinearPlant(liu2022.model()), NonlinearPlant(model, op)):
        with pytest.raises(dataclasses.FrozenInstanceError, match="frozen: cannot set 'tau'"):
            plant.tau = 5.0
        with pytest.raises(AttributeError):
            plant.saturation = None
        with pytest.raises(AttributeError):
            del plant.tau
        with pytest.raises(ValueError, match="read-only"):
            plant.u_ref[0] = 1.0
        assert not hasattr(plant, "kind")
    with pytest.raises(ValueError, match="read-only"):
        LinearPlant(liu2022.model()).A0[0, 0] = 0.0


def test_the_plants_differ_by_their_methods_not_a_kind():
    model, op = _turning_model()
    lin, nl = LinearPlant(liu2022.model()), NonlinearPlant(model, op)
    assert lin.trim_trajectory is None and lin.position_frame is None and lin.is_linear
    assert nl.trim_trajectory is not None and nl.position_frame == "ned" and not nl.is_linear
    t = np.array([0.0, 2.0])
    assert np.array_equal(lin.reference(t), np.zeros((2, 2)))
    # the trim circle: x_n = V sin(r t) / r, y_e = V (1 - cos(r t)) / r
    assert np.allclose(nl.reference(t)[:2, 1], [1.5 * np.sin(0.1) / 0.05, 1.5 * (1 - np.cos(0.1)) / 0.05],
                       rtol=1e-14, atol=0)


# -- option and argument errors on the builtin split ---------------------------------
@pytest.mark.parametrize("options, error, match", [
    ({"saturation": 3.0}, ArgumentTypeError, "saturation must be None, True"),
    ({"saturation": ([0.5], [-0.5])}, ArgumentValueError, "lower <= upper"),
    ({"saturation": {"u": "big"}}, ArgumentTypeError, "saturation of 'u' must be a number"),
    ({"saturation": ([0.0, 0.0], [1.0, 1.0])}, ShapeError, "2 entries for 1 inputs"),
    ({"actuator_time_constant": -0.1}, ArgumentValueError, "finite and > 0"),
    ({"actuator_time_constant": "slow"}, ArgumentTypeError, "actuator_time_constant must be a numeric"),
])
def test_plant_options(options, error, match):
    with pytest.raises(error, match=match) as info:
        LinearPlant(liu2022.model(), **options)
    assert isinstance(info.value, ShapeError) == (error is ShapeError)  # a value is no shape problem


def test_law_values_and_types(law):
    plant = LinearPlant(liu2022.model())
    with pytest.raises(ArgumentValueError, match="law K holds a non-finite entry") as info:
        simulate(plant, _duck_law(law, K=np.array([[np.nan, 0.0]])), t_end=0.1)
    assert not isinstance(info.value, ShapeError)
    with pytest.raises(ArgumentTypeError, match="law K must be a numeric matrix"):
        simulate(plant, _duck_law(law, K="gains"), t_end=0.1)
    with pytest.raises(ShapeError, match="law A"):
        simulate(plant, _duck_law(law, A=np.eye(3)), t_end=0.1)
    with pytest.raises(ShapeError, match="K_w has 1 columns, the exosystem has 2 states"):
        simulate(plant, _duck_law(law, K_w=np.ones((1, 1))), t_end=0.1)
    with pytest.raises(ArgumentValueError, match="law tau"):
        simulate(plant, _duck_law(law, tau=-0.1), t_end=0.1)


@pytest.mark.parametrize("arguments", [{"t_end": "10"}, {"h": "0.01"}, {"stages": "3"}, {"stages": 2.5}])
def test_arguments_of_the_wrong_type(arguments):
    kwargs = {"t_end": 0.5, **arguments}
    with pytest.raises(ArgumentTypeError):
        simulate(LinearPlant(liu2022.model()), None, **kwargs)


def test_history_of_the_wrong_type():
    with pytest.raises(ArgumentTypeError, match="history must be an array of 2 states"):
        simulate(LinearPlant(liu2022.model()), None, t_end=0.5, history="calm")


# -- the step choice ------------------------------------------------------------------
def test_collocation_step():
    assert collocation_step(0.1, 0.01) == 0.1 / 10
    assert collocation_step(0.2, 0.03) == 0.2 / 7              # the largest tau / N <= max_step
    assert collocation_step(0.0, 0.02) == 0.02                 # no delay: max_step itself
    h = collocation_step([0.2, 0.3], 0.04)                     # a common divisor: 0.1 / 3
    assert h == 0.2 / 6 and abs(0.3 / h - 9) < 1e-12
    with pytest.raises(SimulationSetupError, match="max_step"):
        collocation_step(0.1, 0.0)
    with pytest.raises(ArgumentValueError, match="tau"):
        collocation_step(-0.1, 0.01)


# -- the result ------------------------------------------------------------------------
def _assert_same_trajectory(a, b):
    for name in ("t", "x", "x_dev", "u", "u_dev", "w", "d", "y", "x_tilde", "blocks", "nodes"):
        va, vb = getattr(a, name), getattr(b, name)
        assert (va is None and vb is None) or np.array_equal(va, vb), name
        if vb is not None:
            assert not vb.flags.writeable, name
    assert a.to_dict() == b.to_dict()


def test_linear_trajectory_pickles_read_only(law):
    traj = simulate(LinearPlant(liu2022.model()), law, w0=[1.0, 1.0], t_end=1.0)
    back = pickle.loads(pickle.dumps(traj, protocol=5))
    _assert_same_trajectory(traj, back)
    t = np.linspace(-0.1, 1.0, 37)
    assert np.array_equal(traj(t), back(t)) and back.reference is None
    with pytest.raises(ValueError, match="read-only"):
        back.x[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        back.h = 0.5


def test_nonlinear_trajectory_pickles_with_its_dense_output():
    model, op = _turning_model()
    traj = simulate(NonlinearPlant(model, op), None, t_end=2.0, h=0.02)
    back = pickle.loads(pickle.dumps(traj))
    _assert_same_trajectory(traj, back)
    t = np.linspace(-0.1, 2.0, 53)
    assert np.array_equal(traj(t), back(t)) and np.array_equal(traj.dense_dev(t), back.dense_dev(t))
    # the absolute dense output follows the trim circle (an independent closed form)
    assert np.allclose(back(t)[:2], [1.5 * np.sin(0.05 * t) / 0.05, 1.5 * (1 - np.cos(0.05 * t)) / 0.05],
                       atol=1e-9, rtol=0)
    assert not back.reference.x0.flags.writeable


def test_trajectory_arrays_are_read_only_copies():
    x = np.zeros((1, 2))
    traj = auv.Trajectory(t=np.array([0.0, 1.0]), x=x, x_dev=x, u=np.zeros((0, 2)), u_dev=np.zeros((0, 2)),
                          w=np.zeros((0, 2)), d=np.zeros((0, 2)), y=x, x_tilde=None, state_names=["a"],
                          input_names=(), disturbance_names=(), output_names=("a",))
    assert x.flags.writeable and not traj.x.flags.writeable and traj.state_names == ("a",)
    with pytest.raises(ArgumentValueError, match="no collocation data"):
        traj(0.5)


# -- the layout ---------------------------------------------------------------------------
def test_simulate_init_only_re_exports():
    tree = ast.parse((SIMULATE / "__init__.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue  # the docstring
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        if (isinstance(node, ast.Expr) and isinstance(node.value, ast.Call)
                and getattr(node.value.func, "id", "") == "make_module_callable"):
            continue  # auv.simulate(...) calls the function (auv_symbolic._callable_module)
        assert isinstance(node, ast.Assign) and [t.id for t in node.targets] == ["__all__"], ast.dump(node)


def test_simulate_modules_are_small_and_import_no_private_names():
    leaves = {"_arrays", "_names", "_casadi_lock", "_model_cache", "_callable_module", "errors"}
    for path in SIMULATE.glob("*.py"):
        assert len(path.read_text().splitlines()) <= 600, path.name
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[-1] not in leaves:
                private = [a.name for a in node.names if a.name.startswith("_")]
                assert not private, f"{path.name} imports {private} from {node.module}"


def test_no_kind_strings_and_no_attribute_probes_for_the_contract():
    for path in SIMULATE.glob("*.py"):
        text = path.read_text()
        assert not re.search(r"\.kind\b|kind = ", text), path.name
        probes = re.findall(r"hasattr\(|getattr\([^)]*,[^)]*,", text)
        # the two left: require() checks a protocol's members, _optional_members reads a model's
        # optional limits and domain
        assert len(probes) <= {"base.py": 1, "plants.py": 1}.get(path.name, 0), (path.name, probes)


@pytest.mark.parametrize("module", ["base", "plants", "driver", "trajectory", "cache", "ensemble"])
def test_docstring_examples(module):
    result = doctest.testmod(importlib.import_module(f"auv_symbolic.simulate.{module}"),
                             optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0 and result.attempted > 0


def test_a_law_on_a_plant_of_another_delay_says_so():
    """A law designed for tau = 0.1 s run on a tau = 0.2 s plant: allowed (a robustness study), and said."""
    import dataclasses
    import warnings

    from auv_symbolic.examples import liu2022
    from auv_symbolic.simulate import LawDelayMismatchWarning, LinearPlant, simulate

    model, law = liu2022.model(), liu2022.design()
    with warnings.catch_warnings():
        warnings.simplefilter("error", LawDelayMismatchWarning)
        simulate(LinearPlant(model), law, t_end=0.5)              # matched: silent
    plant = LinearPlant(dataclasses.replace(model, tau=2.0 * model.tau))
    with pytest.warns(LawDelayMismatchWarning, match=r"designed for tau = 0\.1 s .* plant with tau = 0\.2 s"):
        traj = simulate(plant, law, t_end=0.5)
    assert np.all(np.isfinite(traj.x))
