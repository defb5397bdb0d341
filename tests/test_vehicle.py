"""Vehicle files: loading, immutability, with_parameters, and the user mistakes
that must end in a specific AuvSymbolicError naming the file, the key and the fix."""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.errors import AuvSymbolicError, DelaySpecError, ModelFileError, UnknownVehicleError
from auv_symbolic.vehicle import models_directory

MODELS = Path(__file__).resolve().parent.parent / "models"


def test_available_vehicles_and_load_by_name_and_path():
    assert set(auv.available_vehicles()) >= {"nps_auv2", "remus100"}
    by_name = auv.load_vehicle("nps_auv2")
    by_path = auv.load_vehicle(MODELS / "nps_auv2.toml")
    by_str = auv.load_vehicle(str(MODELS / "remus100.toml"))
    assert by_name.name == by_path.name == "nps_auv2"
    assert by_str.name == "remus100"
    assert by_name.fingerprint() == by_path.fingerprint()
    assert models_directory().resolve() == MODELS.resolve()


def test_default_nps_parameter_set_is_the_papers():
    d = auv.load_vehicle("nps_auv2").derived
    assert (d["rho"], d["g"], d["mass"]) == (1000.0, 9.8, 5454.54)
    assert d["W"] == d["B"] == 5454.54 * 9.8


def test_with_parameters_gives_the_mss_head_set():
    nps = auv.load_vehicle("nps_auv2")
    head = nps.with_parameters(rho=1025, g=9.81, mass=53400 / 9.81, buoyancy=53400)
    d = head.derived
    assert d["mass"] == pytest.approx(5443.425, abs=1e-3)
    assert d["B"] == 53400.0 and d["W"] == pytest.approx(53400.0, rel=1e-15)
    assert nps.derived["rho"] == 1000.0  # the original is unchanged
    assert head is not nps and head.fingerprint() != nps.fingerprint()
    assert dict(head.changes) == {"rho": 1025, "g": 9.81, "mass": 53400 / 9.81, "buoyancy": 53400}
    assert auv.build_model(head).model_id != auv.build_model(nps).model_id


def test_remus_derived_quantities_follow_pvs():
    d = auv.load_vehicle("remus100").derived
    assert d["mass"] == pytest.approx(31.029385, abs=1e-6)
    assert d["Ix"] == pytest.approx(0.112016, abs=1e-6)
    assert d["Iy"] == d["Iz"] == pytest.approx(4.027769, abs=1e-6)
    assert d["W"] == d["B"] == pytest.approx(304.398, abs=1e-3)
    from auv_symbolic.inertia import spheroid_k_factors
    k = spheroid_k_factors(d["a"], d["b"])
    for key, value in dict(e=0.99292419, alpha0=0.05264848, beta0=0.97367576, k1=0.02703594,
                           k2=0.94870190, k_prime=0.85064706).items():
        assert k[key] == pytest.approx(value, abs=1e-8), key
    lift = auv.build_model("remus100").info["lift"]
    assert lift["CD_0"] == pytest.approx(0.055960, abs=1e-6)
    assert lift["AR"] == pytest.approx(0.169643, abs=1e-6)
    assert lift["CL_alpha"] == pytest.approx(0.265997, abs=1e-6)


@pytest.mark.filterwarnings("ignore:.*stays neutrally buoyant:UserWarning")  # told, and tested elsewhere
def test_remus_mass_follows_rho_and_every_top_level_parameter_is_settable():
    remus = auv.load_vehicle("remus100")
    heavier = remus.with_parameters(rho=1030.0)
    assert heavier.derived["mass"] == pytest.approx(remus.derived["mass"] * 1030 / 1026, rel=1e-14)
    for key, value in remus.parameters.items():
        assert remus.with_parameters(**{key: value}).fingerprint() == remus.fingerprint()
    nps = auv.load_vehicle("nps_auv2")
    # each a plausible change (the physics checks refuse e.g. rho = 1.5 kg/m^3 or Iy = 1.5 kg m^2)
    new = {"rho": 1025.0, "g": 9.81, "mass": 5500.0, "buoyancy": 53500.0, "length": 5.4, "x_g": 0.01, "z_g": 0.07,
           "z_b": -0.01, "Ix": 2100.0, "Iy": 13600.0, "Iz": 13600.0, "Ixy": -10.0, "Iyz": -10.0, "Ixz": -10.0}
    for key, value in new.items():
        changed = nps.with_parameters(**{key: value})
        assert changed.parameters[key] != nps.parameters[key]
    dotted = nps.with_parameters(**{"hydrodynamics.coefficients.Zq.value": -0.1, "propulsion.C_d0": 0.004})
    assert dotted.section("hydrodynamics")["coefficients"]["Zq"]["value"] == -0.1
    assert np.float64(1.0).item() == 1.0 and nps.with_parameters(rho=np.float64(1010.0)).derived["rho"] == 1010.0


def test_vehicle_is_immutable():
    v = auv.load_vehicle("nps_auv2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.name = "other"  # type: ignore[misc]
    with pytest.raises(TypeError):
        v.data["physical"]["rho"] = 1.0  # type: ignore[index]
    with pytest.raises(TypeError):
        v.parameters["rho"] = 1.0  # type: ignore[index]
    model = auv.build_model(v)
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.f = None  # type: ignore[misc]
    with pytest.raises(ValueError):
        model.input_upper[0] = 1.0
    m = model.mass_matrix()
    m[0, 0] = 0.0
    assert model.mass_matrix()[0, 0] != 0.0


def test_to_dict_round_trip():
    v = auv.load_vehicle("remus100")
    again = auv.Vehicle.from_dict(v.to_dict(), path="copy")
    assert again.fingerprint() == v.fingerprint()


def test_models_directory_override(tmp_path, monkeypatch):
    shutil.copy(MODELS / "remus100.toml", tmp_path / "myauv.toml")
    monkeypatch.setenv("AUV_SYMBOLIC_MODELS", str(tmp_path))
    assert auv.available_vehicles() == ("myauv",)
    assert auv.load_vehicle("myauv").name == "remus100"


# --------------------------------------------------------------------------------------
# user mistakes
# --------------------------------------------------------------------------------------
def edited(tmp_path, vehicle: str, old: str, new: str, name="bad.toml") -> Path:
    text = (MODELS / f"{vehicle}.toml").read_text()
    pattern = re.compile(old, re.M)
    assert pattern.search(text), old
    path = tmp_path / name
    path.write_text(pattern.sub(new, text, count=1))
    return path


def check(exc_info, *fragments):
    message = str(exc_info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert "Fix:" in message or "Available" in message or "Valid" in message, message


BAD_FILES = [
    # (case, vehicle, regex, replacement, error fragments)
    ("missing key", "nps_auv2", r"^C_dy = 0\.5.*$", "", ["crossflow.C_dy", "missing key", "add `C_dy"]),
    ("unknown key", "nps_auv2", r"^rho = 1000\.0", "rhoo = 1000.0", ["physical.rhoo", "unknown key", "did you mean 'rho'"]),
    ("negative mass", "nps_auv2", r"^mass = 5454\.54", "mass = -5454.54", ["physical.mass", "must be positive"]),
    ("negative length", "remus100", r"^length = 1\.6", "length = -1.6", ["physical.length", "must be positive"]),
    ("string for number", "nps_auv2", r"^z_g = 0\.061", 'z_g = "0.061"', ["physical.z_g", "expected a number", "without quotes"]),
    ("NaN in file", "nps_auv2", r"^Ix = 2038\.0", "Ix = nan", ["physical.Ix", "not finite"]),
    ("bad form", "remus100", r'^form = "hoerner"', 'form = "horner"', ["crossflow.form", "did you mean 'hoerner'"]),
    ("bad factor", "nps_auv2", r'term = "v_r\*v_r",  ', 'term = "v_r*vr",  ', ["hydrodynamics.coefficients.Xvv.term", "did you mean 'v_r'"]),
    ("bad coefficient entry", "nps_auv2", r"^Xvv    = \{ value = 5\.3e-2,", "Xvv    = { valu = 5.3e-2,", ["Xvv.valu", "did you mean 'value'"]),
    ("bad input list", "remus100", r'^inputs = \["delta_r", "delta_s", "n_rpm"\]', 'inputs = ["delta_r", "n_rpm"]', ["actuators.inputs"]),
    ("boolean for number", "remus100", r"^z_g = 0\.02", "z_g = true", ["physical.z_g", "expected a number"]),
    ("missing section", "remus100", r"^\[crossflow\]", "[crossflo]", ["crossflo", "unknown key", "did you mean 'crossflow'"]),
    ("bad added-mass name", "nps_auv2", r"^Xudot = ", "Xuudot = ", ["Xuudot", "did you mean 'Xudot'"]),
    # the next three once escaped as a raw KeyError, IndexError and TypeError
    ("scale out of range", "nps_auv2", r"^(Zds    = .*scale = )2", r"\g<1>6", ["Zds.scale", "k = 1..5"]),
    ("empty coefficient name", "nps_auv2", r"^(Zds    = .*)$", r'\1\n"" = { value = 1.0, term = "u_r", scale = 2 }',
     ["hydrodynamics.coefficients.", "equation letter"]),
    ("form not a string", "remus100", r'^form = "hoerner"', 'form = ["hoerner"]', ["crossflow.form"]),
]


def _section(text: str, name: str) -> str:
    """The ``[name]`` table of a vehicle file, up to the next table."""
    return re.search(rf"^\[{re.escape(name)}\]\n(?:(?!^\[).*\n?)*", text, re.M).group(0)


def _swap_section(tmp_path, vehicle: str, donor: str, name: str) -> Path:
    text = (MODELS / f"{vehicle}.toml").read_text()
    tmp_path.mkdir(exist_ok=True)
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(_section(text, name), _section((MODELS / f"{donor}.toml").read_text(), name)))
    return path


def test_form_combinations_that_cannot_work_are_refused(tmp_path):
    # each built, then failed at build time (raw NotImplementedError, KeyError) or silently (fins without force)
    cases = [
        (_swap_section(tmp_path / "a", "nps_auv2", "remus100", "propulsion"), ["propulsion.form", "eps"]),
        (_swap_section(tmp_path / "b", "remus100", "nps_auv2", "control_surfaces"),
         ["control_surfaces.form", "no force", "lift_fins"]),
    ]
    text = (MODELS / "remus100.toml").read_text()
    for old, new in [('mass = "displacement"', "mass = 31.0"), ('hull = "prolate_spheroid"', 'hull = "unspecified"'),
                     ('Ix = "solid_spheroid"', "Ix = 0.1"), ('Iy = "solid_spheroid"', "Iy = 3.5"),
                     ('Iz = "solid_spheroid"', "Iz = 3.5")]:
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "c").mkdir()
    cases.append((tmp_path / "c" / "bad.toml", ["physical.hull", "fossen_mcd", "prolate_spheroid"]))
    cases[-1][0].write_text(text)
    for path, fragments in cases:
        with pytest.raises(ModelFileError) as exc_info:
            auv.load_vehicle(path)
        check(exc_info, str(path), *fragments)


def test_a_bow_plane_term_written_with_spaces_still_needs_the_bow_plane_inputs(tmp_path):
    # the check split terms on '*' without stripping, so "u_r*u_r * delta_b" slipped past it
    text = (MODELS / "nps_auv2.toml").read_text()
    text = text.replace('inputs = ["delta_r", "delta_s", "delta_bp", "delta_bs", "n_rpm"]',
                        'inputs = ["delta_r", "delta_s", "n_rpm"]')
    text = text.replace('"u_r*u_r*delta_b"', '"u_r*u_r * delta_b"').replace('"u_r*q*delta_b"', '"u_r*q * delta_b"')
    text = text.replace('"u_r*w_r*delta_b"', '"u_r*w_r * delta_b"')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError) as exc_info:
        auv.load_vehicle(path)
    check(exc_info, "actuators.inputs", "bow-plane terms")


@pytest.mark.parametrize("case,vehicle,old,new,fragments", BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_bad_file_raises_model_file_error_naming_file_key_and_fix(tmp_path, case, vehicle, old, new, fragments):
    path = edited(tmp_path, vehicle, old, new)
    with pytest.raises(ModelFileError) as exc_info:
        auv.load_vehicle(path)
    check(exc_info, str(path), *fragments)


def test_file_not_found():
    with pytest.raises(ModelFileError) as exc_info:
        auv.load_vehicle("/no/such/dir/vehicle.toml")
    check(exc_info, "/no/such/dir/vehicle.toml", "not found", "nps_auv2")


def test_invalid_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text((MODELS / "nps_auv2.toml").read_text().replace("rho = 1000.0", "rho = = 1000.0"))
    with pytest.raises(ModelFileError) as exc_info:
        auv.load_vehicle(path)
    check(exc_info, str(path), "invalid TOML", "line")


def test_unknown_vehicle_name_lists_the_available_ones():
    with pytest.raises(UnknownVehicleError) as exc_info:
        auv.load_vehicle("remus")
    check(exc_info, "'remus'", "Did you mean 'remus100'", "nps_auv2, remus100")
    with pytest.raises(UnknownVehicleError):
        auv.build_model("no_such_vehicle")


@pytest.mark.parametrize("changes,fragments", [
    ({"rho": float("nan")}, ["'physical.rho'", "not finite"]),
    ({"mass": -1.0}, ["'physical.mass'", "must be positive"]),
    ({"length": 0.0}, ["'physical.length'", "must be positive"]),
    ({"g": "9.81"}, ["'physical.g'", "expected a number"]),
    ({"rhoo": 1025.0}, ["'rhoo'", "did you mean 'rho'"]),
    ({"propulsion.C_d": 1.0}, ["'propulsion.C_d'", "did you mean 'C_d0'"]),
    ({"buoyancy": "neutrall"}, ["'physical.buoyancy'", "'neutral'"]),
    ({"z_g": float("inf")}, ["'physical.z_g'", "not finite"]),
])
def test_with_parameters_validates(changes, fragments):
    with pytest.raises(ModelFileError) as exc_info:
        auv.load_vehicle("nps_auv2").with_parameters(**changes)
    check(exc_info, "nps_auv2.toml", *fragments)


def test_remus_with_cg_above_cb_is_rejected_where_the_damping_needs_it():
    # a load-time check since the physics checks (it used to wait for build_model)
    with pytest.raises(ModelFileError) as exc_info:
        auv.load_vehicle("remus100").with_parameters(z_g=-0.01)
    check(exc_info, "physical.z_g", "CG")


@pytest.mark.parametrize("term,fragment", [("restorng", "Did you mean 'restoring'"), ("drag", "Valid terms"),
                                           ("Kinematics", "Did you mean 'kinematics'")])
def test_bad_delay_term(term, fragment):
    with pytest.raises(DelaySpecError) as exc_info:
        auv.StateDelay(0.1, ("restoring", term))
    message = str(exc_info.value)
    assert fragment in message and "kinematics, rigid_body, hydrodynamics" in message


@pytest.mark.parametrize("tau", [0.0, -0.1, float("nan"), float("inf"), "0.1", None, True])
def test_bad_tau(tau):
    with pytest.raises(DelaySpecError) as exc_info:
        auv.StateDelay(tau, ("restoring",))
    assert "tau" in str(exc_info.value) and "Fix:" in str(exc_info.value)


def test_delay_must_be_a_state_delay():
    with pytest.raises(DelaySpecError) as exc_info:
        auv.build_model("remus100", delay=("restoring", 0.1))
    assert "StateDelay" in str(exc_info.value)


def test_state_delay_normalises_terms():
    d = auv.StateDelay(1, "restoring")
    assert d.tau == 1.0 and isinstance(d.tau, float) and d.terms == ("restoring",)
    assert auv.StateDelay(0.1, ["crossflow", "crossflow"]).terms == ("crossflow",)
    assert auv.DELAY_TERMS == ("kinematics", "rigid_body", "hydrodynamics", "crossflow", "restoring",
                               "control_surfaces", "propulsion")


def test_xdot_shape_errors_are_package_errors():
    model = auv.build_model("remus100")
    with pytest.raises(AuvSymbolicError):
        model.xdot(np.zeros(11), np.zeros(3))
    with pytest.raises(AuvSymbolicError):
        model.xdot(np.zeros(12), np.zeros(5))
    with pytest.raises(AuvSymbolicError):
        model.xdot(np.zeros(12), np.zeros(3), w=np.zeros(6))
    # these two escaped as a raw numpy ValueError and a CasADi "Degenerate map"
    with pytest.raises(AuvSymbolicError):
        model.xdot([[0.0] * 3, [0.0] * 2], np.zeros(3))
    with pytest.raises(AuvSymbolicError, match="no points"):
        model.xdot(np.zeros((12, 0)), np.zeros(3))


def test_frozen_mappings_of_results_are_written_as_json():
    import json
    from auv_symbolic.io import to_jsonable
    model = auv.build_model("remus100")
    # Vehicle.changes and VehicleModel.info are read-only MappingProxyType: json.dumps refused them
    text = json.dumps(to_jsonable({"changes": model.vehicle.with_parameters(rho=1025.0).changes,
                                   "info": {"form": model.info["hydrodynamics_form"]}}))
    assert json.loads(text)["changes"] == {"rho": 1025.0}


def test_cli_model_command_and_its_errors():
    from auv_symbolic.cli import main
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["model", "nps_auv2", "--tau", "0.1", "--delay-terms", "restoring,crossflow"]) == 0
    text = out.getvalue()
    for fragment in ("states (12)", "delta_bp", "current_e", "tau = 0.1 s on: restoring, crossflow",
                     "mass matrix", "1193.662", "straight-and-level"):
        assert fragment in text, fragment
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["model", "remus", "--speed", "1.5"]) == 2
        assert main(["model", "remus100", "--tau", "-1"]) == 2
        assert main(["model", "remus100", "--set", "rho=abc"]) == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 3 and all(line.startswith("auv-symbolic: error:") for line in lines)
    assert "Traceback" not in err.getvalue()


def test_vehicle_and_model_pickle_for_process_pools():
    import pickle

    vehicle = auv.load_vehicle("nps_auv2").with_parameters(rho=1025.0)
    again = pickle.loads(pickle.dumps(vehicle))
    assert again.fingerprint() == vehicle.fingerprint() and dict(again.changes) == {"rho": 1025.0}
    model = auv.build_model(vehicle, auv.StateDelay(0.1, ("restoring",)))
    clone = pickle.loads(pickle.dumps(model))
    assert clone.model_id == model.model_id and clone.delay == model.delay
    x = np.r_[np.zeros(6), 1.5, 0.1, 0, 0, 0.01, 0]
    np.testing.assert_array_equal(clone.xdot(x, [0, 0, 0, 0, 1000]), model.xdot(x, [0, 0, 0, 0, 1000]))


@pytest.mark.filterwarnings("ignore:.*stays neutrally buoyant:UserWarning")  # told, and tested elsewhere
def test_fingerprint_ignores_int_versus_float():
    v = auv.load_vehicle("nps_auv2")
    assert v.with_parameters(rho=1000).fingerprint() == v.fingerprint()
    assert auv.build_model(v.with_parameters(g=9.8)).model_id == auv.build_model(v).model_id


def test_xdot_evaluates_columns_of_points():
    model = auv.build_model("remus100")
    rng = np.random.default_rng(0)
    X = rng.uniform(-0.2, 0.2, (12, 6))
    X[6] += 1.5
    U = np.array([[0.1], [0.0], [900.0]]) * np.ones((1, 6))
    out = model.xdot(X, U)
    assert out.shape == (12, 6)
    for k in range(6):
        np.testing.assert_array_equal(out[:, k], model.xdot(X[:, k], U[:, k]))
    np.testing.assert_array_equal(model.xdot(X, U[:, 0]), out)  # a vector input is broadcast


def test_xdot_rejects_non_finite_input():
    model = auv.build_model("remus100")
    x = np.zeros(12)
    x[7] = np.nan
    with pytest.raises(auv.ShapeError, match="non-finite"):
        model.xdot(x, np.zeros(3))


def test_vehicle_files_are_package_data():
    """auv_symbolic/models/*.toml is what a wheel ships (pyproject package-data)."""
    package_models = Path(auv.__file__).resolve().parent / "models"
    assert sorted(p.name for p in package_models.glob("*.toml")) == ["nps_auv2.toml", "remus100.toml"]


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_atomic_writes_follow_the_umask_read_without_changing_it(tmp_path, mask):
    import os
    from auv_symbolic.io import _umask, atomic_write_text
    old = os.umask(mask)
    try:
        assert _umask() == mask  # read from /proc/self/status where it exists
        path = atomic_write_text(tmp_path / "out.txt", "x")
        assert os.stat(path).st_mode & 0o777 == 0o666 & ~mask
    finally:
        os.umask(old)
