"""The fixed public names resolve, whatever was imported before, and the package face is cheap."""

import importlib
import inspect
import subprocess
import sys

import numpy as np

import auv_symbolic as auv


def test_every_lazy_name_resolves():
    for name in auv._LAZY:
        assert getattr(auv, name) is not None, name


def test_modules_named_like_their_functions_are_the_module_and_call_the_function():
    import pickle

    for name in ("trim", "linearise", "simulate", "compare"):
        module = importlib.import_module(f"auv_symbolic.{name}")
        function = getattr(module, name)
        assert inspect.isfunction(function), name
        assert getattr(auv, name) is module, name                   # import auv_symbolic.X gives the module
        assert inspect.signature(module) == inspect.signature(function), name
        assert pickle.loads(pickle.dumps(module)) is module          # executor.submit(auv.linearise, ...) works
    paper = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    a = auv.simulate(auv.LinearPlant(paper), None, t_end=0.2, x0=[1.0])
    b = importlib.import_module("auv_symbolic.simulate.driver").simulate(auv.LinearPlant(paper), None, t_end=0.2,
                                                                        x0=[1.0])
    assert np.array_equal(a.x, b.x)


def test_import_auv_symbolic_is_cheap():
    # a fresh interpreter: the package face loads neither numpy, scipy, CasADi nor matplotlib (its
    # time is a benchmark figure, not a test); a name loads what it needs, and no more
    heavy = "('numpy', 'scipy', 'scipy.linalg', 'casadi', 'matplotlib')"
    code = ("import sys; import auv_symbolic as auv; print(*sorted(m for m in " + heavy + " if m in sys.modules)); "
            "auv.LinearDelayModel; print('|', *sorted(m for m in " + heavy + " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    face, model = out.split("|")
    assert face.split() == [], f"import auv_symbolic loaded {face.split()}"
    assert model.split() == ["numpy"], f"auv.LinearDelayModel loaded {model.split()}"


def test_design_names_exist():
    fixed = ["load_vehicle", "build_model", "StateDelay", "trim", "StraightLevel", "SteadyTurn", "Dive",
             "linearise", "linearise_many", "LinearDelayModel", "delay_free", "characteristic_roots",
             "Exosystem", "wave_exosystem", "Jonswap", "PiersonMoskowitz", "design_law", "simulate",
             "LinearPlant", "NonlinearPlant"]
    missing = [n for n in fixed if not hasattr(auv, n)]
    assert not missing
