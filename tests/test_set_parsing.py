"""``--set KEY=VALUE`` reads each value by its key's kind in the vehicle schema (issue 10, item 8, the
vehicle and CLI side): integers, booleans, strings and lists, not only floats.

Reproducer: ``--set crossflow.n_stations=21`` could never work (every value became a float, 21.0, which the
schema refuses as a count) and the suggested fix failed too.
"""

from __future__ import annotations

import pytest

import auv_symbolic as auv
from auv_symbolic.cli import main
from auv_symbolic.errors import ModelFileError
from auv_symbolic.vehicle_schema import Field, field_of, parse_value


@pytest.fixture(scope="module")
def nps():
    return auv.load_vehicle("nps_auv2")


@pytest.mark.parametrize("key,text,expected", [
    ("crossflow.n_stations", "21", 21),
    ("rho", "1025", 1025.0),
    ("physical.rho", " 1025.5 ", 1025.5),
    ("buoyancy", "neutral", "neutral"),
    ("buoyancy", "53400", 53400.0),
    ("hull", "prolate_spheroid", "prolate_spheroid"),
    ("crossflow.form", "hoerner", "hoerner"),
    ("hydrodynamics.added_mass.Xudot", "-8e-3", -8e-3),
    ("hydrodynamics.coefficients.Zq.value", "-0.14", -0.14),
    ("hydrodynamics.coefficients.Zq.scale", "3", 3),
    ("hydrodynamics.coefficients.Zq.term", "u_r*q", "u_r*q"),
    ("actuators.inputs", '["delta_r", "delta_s", "n_rpm"]', ["delta_r", "delta_s", "n_rpm"]),
])
def test_values_are_parsed_by_the_kind_of_their_key(nps, key, text, expected):
    value = nps.parse_parameter(key, text)
    assert value == expected and type(value) is type(expected)


def test_booleans():
    spec = Field("bool")
    assert [parse_value(spec, "k", t) for t in ("true", "False", "1", "no")] == [True, False, True, False]
    with pytest.raises(ModelFileError, match="key 'k' takes true or false, got 'maybe'"):
        parse_value(spec, "k", "maybe")


@pytest.mark.parametrize("key,text,fragments", [
    ("crossflow.n_stations", "21.5", ["'crossflow.n_stations' takes a whole number, got '21.5'",
                                      "crossflow.n_stations=11"]),
    ("rho", "dense", ["'rho' takes a positive number in kg/m^3", "e.g. rho=1000.0"]),
    ("actuators.inputs", "delta_r", ["takes a list"]),
    ("hydrodynamics.coefficients.Zq", "1", ["is a table (value, term, scale)", "Zq.value="]),
    ("rhoo", "1", ["unknown parameter", "did you mean 'rho'"]),
    ("propulsion.C_d", "1", ["unknown parameter", "did you mean 'C_d0'"]),
])
def test_a_wrong_kind_names_the_key_and_its_kind(nps, key, text, fragments):
    with pytest.raises(ModelFileError) as exc_info:
        nps.parse_parameter(key, text)
    message = str(exc_info.value)
    assert all(f in message for f in fragments), message
    assert "Fix:" in message and "pickle" not in message


def test_field_of_knows_every_key_of_the_shipped_files():
    for name in ("nps_auv2", "remus100"):
        v = auv.load_vehicle(name)
        for section in ("physical", "actuators", "hydrodynamics", "crossflow", "propulsion", "control_surfaces"):
            for key, value in v.section(section).items():
                if not isinstance(value, dict) and not hasattr(value, "keys"):
                    assert field_of(v.data, f"{section}.{key}") is not None, (name, section, key)


def test_issue_reproducer_n_stations_at_the_cli(capsys):
    assert main(["model", "remus100", "--set", "crossflow.n_stations=31"]) == 0
    assert "remus100" in capsys.readouterr().out


@pytest.mark.parametrize("item,fragment", [
    ("crossflow.n_stations=21.5", "takes a whole number"),
    ("rho=abc", "takes a positive number"),
    ("rho", "expected KEY=VALUE"),
    ("=3", "expected KEY=VALUE"),
])
def test_bad_set_is_one_line_exit_2(item, fragment, capsys):
    assert main(["model", "nps_auv2", "--set", item]) == 2
    err = capsys.readouterr().err
    assert fragment in err and f"--set {item!r}" in err and len(err.strip().splitlines()) == 1
