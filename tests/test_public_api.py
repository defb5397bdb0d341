"""The public names of DESIGN.md resolve, whatever was imported before."""

import importlib
import inspect

import auv_symbolic as auv


def test_every_lazy_name_resolves():
    for name in auv._LAZY:
        assert getattr(auv, name) is not None, name


def test_functions_named_like_their_modules_stay_functions():
    for module in ("trim", "linearise", "simulate", "compare"):
        importlib.import_module(f"auv_symbolic.{module}")
        assert inspect.isfunction(getattr(auv, module)), module


def test_design_names_exist():
    fixed = ["load_vehicle", "build_model", "StateDelay", "trim", "StraightLevel", "SteadyTurn", "Dive",
             "linearise", "linearise_many", "LinearDelayModel", "delay_free", "characteristic_roots",
             "Exosystem", "wave_exosystem", "Jonswap", "PiersonMoskowitz", "design_law", "simulate",
             "LinearPlant", "NonlinearPlant"]
    missing = [n for n in fixed if not hasattr(auv, n)]
    assert not missing
