"""Physics checks when a vehicle loads and after with_parameters (issue 10, item 1).

Every reproducer of the issue is here, as a file edit, as ``with_parameters``
and (some) as ``--set``: each must end in a ModelFileError naming the file (or
"with_parameters"), the key, the quantity with its value, and the fix. The
shipped vehicles, the MSS HEAD set and geometrically scaled vehicles from 0.3 m
to 100 m must still load (the bounds are loose enough for real AUVs).
"""

from __future__ import annotations

import doctest
import importlib
import math
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import auv_symbolic as auv
from auv_symbolic.cli import main
from auv_symbolic import vehicle_checks as checks
from auv_symbolic.vehicle_checks import PLAUSIBLE_RANGES, plausible_ranges_text
from auv_symbolic.inertia import mass_properties
from auv_symbolic.errors import ModelFileError

MODELS = Path(__file__).resolve().parent.parent / "models"
HEAD = dict(rho=1025.0, g=9.81, mass=53400 / 9.81, buoyancy=53400.0)  # MSS HEAD set


def edited(tmp_path, vehicle: str, old: str, new: str) -> Path:
    text = (MODELS / f"{vehicle}.toml").read_text()
    pattern = re.compile(old, re.M)
    assert pattern.search(text), old
    path = tmp_path / "bad.toml"
    path.write_text(pattern.sub(new, text, count=1))
    return path


def refused(fn, *fragments) -> str:
    with pytest.raises(ModelFileError) as exc_info:
        fn()
    message = str(exc_info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert "Fix:" in message, message
    return message


# -- the reproducers of the issue ---------------------------------------------------
REPRODUCERS = [
    # (file regex, replacement, with_parameters change, fragments)
    (r"^Xudot = -7.6e-3", "Xudot = 0.1", {"hydrodynamics.added_mass.Xudot": 0.1},
     ["'hydrodynamics.added_mass.Xudot'", "not positive definite", "smallest eigenvalue is -1991.", "surge"]),
    (r"^Ixy = -13.58 ", "Ixy = 1e5 ", {"Ixy": 1e5}, ["'physical.Ixy'", "inertia tensor", "not positive definite"]),
    (r"^Xudot = -7.6e-3", "Xudot = 0.0732760047883", {"hydrodynamics.added_mass.Xudot": 0.0732760047883},
     ["'hydrodynamics.added_mass.Xudot'", "not positive definite", "smallest eigenvalue is -2.28"]),
    (r"^z_g = 0.061 ", "z_g = 1e6 ", {"z_g": 1e6}, ["'physical.z_g'", "abs(z_g) / L = 188679", "plausible range"]),
    (r"^Zwdot = -2.4e-1", "Zwdot = 1e300", {"hydrodynamics.added_mass.Zwdot": 1e300},
     ["'hydrodynamics.added_mass.Zwdot'", "1e+300", "plausible range [0, 10]"]),
    (r"^mass = 5454.54 ", "mass = 1e20 ", {"mass": 1e20}, ["'physical.mass'", "mass / (rho L^3) = 6.71695e+14"]),
    (r"^mass = 5454.54 ", "mass = 1e308 ", {"mass": 1e308}, ["'physical.mass'", "weight W = m g = inf N"]),
    (r"^eta_gain = 0.012 ", "eta_gain = -0.012 ", {"propulsion.eta_gain": -0.012},
     ["'propulsion.eta_gain'", "eta_gain = -0.012 must be positive", "reversed shaft"]),
]
IDS = ["Xudot=0.1", "Ixy=1e5", "Xudot=0.0732760047883", "z_g=1e6", "Zwdot=1e300", "mass=1e20", "mass=1e308",
       "eta_gain=-0.012"]


@pytest.mark.parametrize("old,new,change,fragments", REPRODUCERS, ids=IDS)
def test_issue_reproducer_in_a_file_is_refused_naming_file_key_and_value(tmp_path, old, new, change, fragments):
    path = edited(tmp_path, "nps_auv2", old, new)
    refused(lambda: auv.load_vehicle(path), str(path), *fragments)


@pytest.mark.parametrize("old,new,change,fragments", REPRODUCERS, ids=IDS)
def test_issue_reproducer_through_with_parameters(old, new, change, fragments):
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(**change), "(with_parameters)", *fragments)


def test_xudot_01_m_is_indefinite_with_the_eigenvalue_of_the_issue():
    """Independent of the check: M's smallest eigenvalue computed by scipy is the one reported."""
    from auv_symbolic.vehicle import Vehicle

    data = auv.load_vehicle("nps_auv2").to_dict()
    data["hydrodynamics"]["added_mass"]["Xudot"] = 0.1
    M = mass_properties(Vehicle(name="x", data=data)).total  # built without the checks
    smallest = scipy.linalg.eigvalsh(M)[0]
    assert smallest == pytest.approx(-1991.4875, abs=1e-3)
    message = refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(**{"hydrodynamics.added_mass.Xudot": 0.1}))
    assert f"{smallest:.6g}" in message


@pytest.mark.parametrize("argv,fragment", [
    (["model", "nps_auv2", "--set", "Ixy=1e5"], "'physical.Ixy'"),
    (["model", "nps_auv2", "--set", "mass=1e308"], "weight W = m g = inf N"),
    (["model", "nps_auv2", "--set", "propulsion.eta_gain=-0.012"], "'propulsion.eta_gain'"),
])
def test_issue_reproducer_at_the_cli_is_one_line_and_exit_2(argv, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_demo_with_an_indefinite_mass_matrix_exits_2_before_any_work(tmp_path, capsys):
    path = edited(tmp_path, "nps_auv2", r"^Xudot = -7.6e-3", "Xudot = 0.1")
    out = tmp_path / "out"
    assert main(["demo", "--vehicle", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "not positive definite" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


# -- what must still load ---------------------------------------------------------
def test_shipped_vehicles_and_the_mss_head_set_load_and_their_figures():
    for vehicle in (auv.load_vehicle("nps_auv2"), auv.load_vehicle("remus100"),
                    auv.load_vehicle("nps_auv2").with_parameters(**HEAD)):
        inertia = checks.check_physics(vehicle)
        M, M_rb = inertia.total, inertia.mass_rb
        # the figures the bounds are chosen against (module docstring), by an independent computation
        np.linalg.cholesky(M)
        d = np.sqrt(np.diag(M))
        kappa = np.linalg.cond(M / np.outer(d, d))
        # generalised eigenvalues by Cholesky of M_RB, not scipy's eigh(M, M_RB)
        Linv = np.linalg.inv(np.linalg.cholesky(M_rb))
        ratios = np.linalg.eigvalsh(Linv @ M @ Linv.T)
        assert kappa < 1.6 and 1.0 <= ratios[0] and ratios[-1] < 5.0, (vehicle, kappa, ratios)


def _scaled_nps(lam: float):
    """NPS AUV II scaled geometrically by lam: lengths lam, mass lam^3, inertias lam^5 (prime coefficients fixed)."""
    v = auv.load_vehicle("nps_auv2")
    p = v.parameters
    changes = {k: p[k] * lam for k in ("length", "x_g", "y_g", "z_g", "x_b", "y_b", "z_b")}
    changes.update({k: p[k] * lam ** 3 for k in ("mass",)})
    changes.update({k: p[k] * lam ** 5 for k in ("Ix", "Iy", "Iz", "Ixy", "Iyz", "Ixz")})
    changes.update({"crossflow.H_x": 0.53 * lam, "crossflow.B_x": 0.53 * lam, "propulsion.eta_gain": 0.012 * lam})
    return v.with_parameters(**changes)


@pytest.mark.filterwarnings("ignore:.*stays neutrally buoyant:UserWarning")  # told, and tested elsewhere
@pytest.mark.parametrize("length", [0.3, 1.0, 20.0, 100.0])
def test_geometrically_scaled_vehicles_load(length):
    """The bounds are scale-free: a 0.3 m micro AUV and a 100 m submarine of NPS AUV II's shape pass."""
    lam = length / 5.3
    assert _scaled_nps(lam).derived["length"] == pytest.approx(length)
    remus = auv.load_vehicle("remus100")
    remus.with_parameters(length=1.6 * lam, diameter=0.19 * lam, z_g=0.02 * lam,
                          **{"propulsion.diameter": 0.14 * lam, "control_surfaces.fin_area": 0.00665 * lam ** 2})


@pytest.mark.filterwarnings("ignore:.*stays neutrally buoyant:UserWarning")  # told, and tested elsewhere
@pytest.mark.parametrize("changes", [
    {"rho": 1240.0}, {"rho": 998.0}, {"rho": 450.0, "g": 1.35}, {"g": 0.113}, {"buoyancy": 53454.0 * 1.05},
    {"z_b": 0.12}, {"Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0}, {"x_g": 0.12, "y_g": -0.07, "Iz": 14000.0},
])
def test_real_variations_load(changes):
    """Dead Sea, fresh water, Titan, Enceladus, 5 % positive buoyancy, CB below CG, ..."""
    auv.load_vehicle("nps_auv2").with_parameters(**changes)


# -- every bound of PLAUSIBLE_RANGES -------------------------------------------------
def _vehicle_for(bound):
    for name in ("nps_auv2", "remus100"):
        v = auv.load_vehicle(name)
        if checks._applies(bound, v.data) and checks._keys(v.data, bound.key):
            return v
    return None


def _raw_for(key: str, quantity: float, v) -> float:
    """The raw key value that gives ``quantity`` (the inverse of checks._scaled, written out)."""
    d = v.derived
    L = d["length"]
    name = key.split(".")[-1]
    if key == "physical.mass":
        return quantity * d["rho"] * L ** 3
    if key == "physical.buoyancy":
        return quantity * d["W"]
    if key in ("physical.diameter", "propulsion.diameter") or name in (
            "x_g", "y_g", "z_g", "x_b", "y_b", "z_b", "H_x", "B_x", "eta_gain"):
        return quantity * L
    if name == "fin_area":
        return quantity * L ** 2
    return quantity


CASES = [(b, side) for b in PLAUSIBLE_RANGES for side in ("high", "low")
         if (side == "high" and math.isfinite(b.high)) or (side == "low" and b.low > 0)]


@pytest.mark.parametrize("bound,side", CASES, ids=[f"{b.key}-{s}" for b, s in CASES])
def test_each_plausible_range_refuses_values_outside_it(bound, side):
    v = _vehicle_for(bound)
    assert v is not None, bound
    key = checks._keys(v.data, bound.key)[0]
    quantity = 2.0 * bound.high + 1e-3 if side == "high" else 0.5 * bound.low
    raw = _raw_for(key, quantity, v)
    change = {key if key.split(".")[0] != "physical" else key.split(".")[1]: raw}
    refused(lambda: v.with_parameters(**change), f"'{key}'", "(with_parameters)")


def test_the_readme_documents_every_bound():
    readme = (MODELS / "README.md").read_text()
    assert plausible_ranges_text() in readme


# -- inertia ----------------------------------------------------------------------------
def test_inertia_breaking_the_triangle_inequality():
    # positive definite, but Iz > Ix + Iy: no mass distribution has it
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(Iz=16000.0), "triangle inequality", "physical.I")


def test_inertia_about_the_cg_must_be_positive_definite_too():
    # about the CO as given Ix = 2038 is fine, but m z_g^2 = 5454.54 * 0.7^2 = 2672.7 > Ix leaves I_G negative
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(z_g=0.7), "about the CG", "not positive definite")


def test_radius_of_gyration_beyond_the_length():
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(Ix=2e5, Iy=2e6, Iz=2e6), "radius of gyration")


# -- the mass matrix ----------------------------------------------------------------------
def test_asymmetric_added_mass_names_the_pair():
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(**{"hydrodynamics.added_mass.Ypdot": 5e-3}),
            "not symmetric", "Kvdot")


def test_fluid_taking_kinetic_energy_from_the_body_is_refused():
    # M positive definite (smallest eigenvalue 2119) but M v = lambda M_RB v has lambda = 0.26
    change = {"hydrodynamics.added_mass.Zqdot": -0.08, "hydrodynamics.added_mass.Mwdot": -0.08}
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(**change), "lambda = 0.264", "nearly singular")


def test_added_inertia_a_thousand_times_the_bodys_is_refused():
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(**{"hydrodynamics.added_mass.Kpdot": -1.0}),
            "lambda = 1.04e+03", "roll")


def test_condition_number_bound_is_applied(monkeypatch):
    """The mechanism, with the bound lowered below NPS AUV II's 1.18 (no in-range file reaches 1e4)."""
    monkeypatch.setattr(checks, "MASS_CONDITION_MAX", 1.1)
    refused(lambda: auv.load_vehicle("nps_auv2").with_parameters(rho=1001.0), "condition number 1.18")


@pytest.mark.slow
def test_the_condition_bound_lies_well_below_where_the_simulator_fails(monkeypatch):
    """M given a heave-pitch coupling with kappa = 1e4 simulates cleanly; at 1e8 the Newton check fails."""
    import dataclasses

    import auv_symbolic.dynamics.model as dm
    from auv_symbolic.simulate import NonlinearPlant, simulate

    base = auv.load_vehicle("nps_auv2")
    M0 = mass_properties(base).total

    def coupled(kappa):
        lo, hi = 0.0, 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            M = M0.copy()
            M[2, 4] = M[4, 2] = mid * math.sqrt(M[2, 2] * M[4, 4])
            d = 1 / np.sqrt(np.diag(M))
            ok = np.all(np.linalg.eigvalsh(M) > 0) and np.linalg.cond(M * np.outer(d, d)) < kappa
            lo, hi = (mid, hi) if ok else (lo, mid)
        M = M0.copy()
        M[2, 4] = M[4, 2] = lo * math.sqrt(M[2, 2] * M[4, 4])
        return M

    outcome = {}
    for kappa in (1e4, 1e8):
        M = coupled(kappa)
        monkeypatch.setattr(dm, "mass_properties", lambda v, M=M: dataclasses.replace(mass_properties(v), total=M))
        model = auv.build_model(base.with_parameters(rho=1000.0 + kappa * 1e-12))  # a fresh model id
        monkeypatch.undo()
        op = auv.trim(model, auv.StraightLevel(speed=1.5))
        x0 = op.x.copy()
        x0[8] += 0.01
        try:
            traj = simulate(NonlinearPlant(model, op), None, t_end=2.0, x0=x0, h=0.01)
            outcome[kappa] = traj.counters["step_reductions"]
        except auv.SimulationError as exc:
            outcome[kappa] = str(exc)
    assert outcome[1e4] == 0
    assert "Newton residual" in outcome[1e8]


# -- signs ------------------------------------------------------------------------------
@pytest.mark.parametrize("vehicle,change,fragments", [
    ("nps_auv2", {"hydrodynamics.added_mass.Xudot": 0.01}, ["Xudot = 0.01 > 0", "negative added mass"]),
    ("nps_auv2", {"hydrodynamics.added_mass.Mqdot": 0.001}, ["Mqdot = 0.001 > 0", "negative added inertia"]),
    ("nps_auv2", {"hydrodynamics.coefficients.Zw.value": 0.3}, ["linear damping row Zw", "forward flight"]),
    ("nps_auv2", {"hydrodynamics.coefficients.Nr.value": 0.016}, ["linear damping row Nr"]),
    ("nps_auv2", {"propulsion.thrust_coefficient": -0.008}, ["thrust_coefficient = -0.008 must be positive"]),
    ("nps_auv2", {"propulsion.C_d0": 0.0}, ["C_d0 = 0.0 must be positive"]),
    ("remus100", {"propulsion.KT_0": -0.4566}, ["KT_0 = -0.4566 must be positive", "bollard"]),
    ("remus100", {"propulsion.KT_max": 0.5}, ["KT_max = 0.5 > KT_0", "advance ratio"]),
    ("remus100", {"control_surfaces.CL_delta_s": -0.7}, ["CL_delta_s = -0.7 must be positive"]),
    ("remus100", {"z_g": -0.01}, ["'physical.z_g'", "CG below the CB"]),
])
def test_signs_the_forms_require(vehicle, change, fragments):
    refused(lambda: auv.load_vehicle(vehicle).with_parameters(**change), "(with_parameters)", *fragments)


def test_signs_of_the_shipped_damping_rows_are_the_ones_required():
    """The rule (u_r times the equation's own velocity, value <= 0) selects the five damping rows of NPS AUV II."""
    table = auv.load_vehicle("nps_auv2").section("hydrodynamics")["coefficients"]
    own = {"X": "u_r", "Y": "v_r", "Z": "w_r", "K": "p", "M": "q", "N": "r"}
    rows = {n for n, r in table.items() if sorted(r["term"].replace(" ", "").split("*")) == sorted(["u_r", own[n[0]]])}
    assert rows == {"Yv", "Zw", "Kp", "Muq", "Nr"}
    assert all(table[n]["value"] < 0 for n in rows)


def test_module_examples():
    for name in ("auv_symbolic.vehicle_checks", "auv_symbolic.inertia", "auv_symbolic.vehicle",
                 "auv_symbolic.vehicle_schema"):
        result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
        assert result.failed == 0, name


def test_non_utf8_vehicle_file_is_a_model_file_error(tmp_path, capsys):
    """Issue 10 (raw tracebacks): a non-UTF-8 vehicle file raised UnicodeDecodeError."""
    path = tmp_path / "latin1.toml"
    path.write_bytes((MODELS / "nps_auv2.toml").read_bytes().replace("§".encode(), b"\xa7"))
    refused(lambda: auv.load_vehicle(path), str(path), "not UTF-8")
    assert main(["model", str(path)]) == 2
    assert "not UTF-8" in capsys.readouterr().err
