"""The commands speak one language (issue 12, items 4-6): one option name per concept, the
same per-vehicle defaults everywhere (CaseConfig.for_vehicle), every default in --help,
clean help text, design at the model file's own operating point, progress bars only on a
terminal, and hints that point the right way."""

from __future__ import annotations

import argparse
import contextlib
import io
import warnings

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.app.arguments import show_progress
from auv_symbolic.app.case import CaseConfig, build_case
from auv_symbolic.cli import build_parser, main

COMMANDS = ("demo", "model", "trim", "linearise", "design", "reproduce-paper", "sweep")


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


@pytest.mark.parametrize("name", COMMANDS)
def test_help_shows_every_default_and_no_markup(name):
    sub = _subparsers()[name]
    text = sub.format_help()
    assert "``" not in text and ":func:" not in text and ":class:" not in text
    for action in sub._actions:
        if action.option_strings and action.default not in (None, False, argparse.SUPPRESS) and action.help:
            assert "default" in sub._get_formatter()._get_help_string(action), (name, action.option_strings)
        if action.option_strings and action.default is None and action.help and not action.required:
            assert "default" in action.help or "given" in action.help or action.dest in (
                "states", "inputs", "disturbances", "channels", "scheduler", "turn_rate", "pitch", "model"), (
                name, action.option_strings, action.help)


def test_one_name_per_concept_and_the_per_vehicle_defaults_in_help():
    subs = _subparsers()
    options = {name: {s for a in sub._actions for s in a.option_strings} for name, sub in subs.items()}
    for name in ("demo", "model", "trim", "linearise"):
        assert {"--tau", "--delay-terms", "--speed"} <= options[name], name
    for name in ("demo", "trim", "linearise", "sweep", "design"):
        assert "--depth" in options[name], name
    assert not any("--terms" in o for o in options.values())
    case = CaseConfig.for_vehicle("remus100")
    for name in ("demo", "model", "linearise", "sweep"):
        text = subs[name].format_help()
        assert f"remus100: speed {case.speed:g} m/s, depth {case.depth:g} m, tau {case.tau:g} s" in text, name


def _run(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    return out.getvalue()


def test_model_delays_the_hydrodynamics_by_the_vehicles_tau():
    assert "tau = 0.2 s on: hydrodynamics" in _run(["model", "nps_auv2"])
    assert "tau = 0.1 s on: hydrodynamics" in _run(["model", "remus100"])
    assert "delay        none" in _run(["model", "remus100", "--no-delay"])


def test_design_of_a_saved_model_gives_the_demos_law(tmp_path):
    """design MODEL_FILE builds its waves at the file's speed and depth for its vehicle, so the demo's
    heave-pitch selection of the demo's linearisation gives the demo's law, bit for bit."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        case = build_case(CaseConfig(t_end=10.0))
    path = auv.save_linear_model(case.linear_full, tmp_path / "linear.json")
    out = tmp_path / "design"
    _run(["design", str(path), "--states", "w", "q", "z_d", "theta", "--inputs", "delta_s",
          "--disturbances", "X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext", "--q", "25,100,4,100",
          "--r", "8", "--out", str(out)])
    npz = np.load(out / "design.npz")
    assert np.array_equal(npz["K"], case.law.K) and np.array_equal(npz["K_w"], case.law.K_w)
    assert np.array_equal(npz["G"], case.waves.G)


def test_progress_bars_only_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    args = argparse.Namespace(quiet=False)
    with contextlib.redirect_stderr(io.StringIO()):
        assert not show_progress(args)  # a log file or a pipe
    with contextlib.redirect_stderr(Tty()):
        assert show_progress(args) and not show_progress(argparse.Namespace(quiet=True))


def test_hint_for_a_model_lacking_the_exosystems_channels():
    lat = auv.LinearDelayModel(A0=-np.eye(2), B=np.ones((2, 1)), D=np.ones((2, 2)),
                               state_names=["v", "r"], disturbance_names=["Y_ext", "N_ext"])
    waves = auv.wave_exosystem(auv.Jonswap(hs=1.0, tp=7.0), n_components=1, seed=1, depth=10.0, speed=1.5)
    with pytest.raises(auv.NameSelectionError) as info:
        auv.design_law(auv.delay_free(lat), Q=1.0, R=1.0, exosystem=waves)
    message = str(info.value)
    assert "Did you mean" not in message
    assert "X_ext, Z_ext, K_ext, M_ext, which the model does not have" in message


def test_hint_for_a_vector_of_weights():
    from auv_symbolic.examples import liu2022

    with pytest.raises(auv.ShapeError, match=r"np\.diag"):
        auv.design_law(auv.delay_free(liu2022.model()), Q=[1.0, 2.0], R=1.0)


def test_neutral_buoyancy_follows_the_mass_and_says_so():
    vehicle = auv.load_vehicle("nps_auv2")
    with pytest.warns(UserWarning, match="stays neutrally buoyant"):
        heavy = vehicle.with_parameters(mass=5500.0)
    assert heavy.derived["B"] == heavy.derived["W"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        light = vehicle.with_parameters(mass=5500.0, buoyancy=54000.0)  # both given: nothing to say
    assert light.derived["B"] > light.derived["W"]
