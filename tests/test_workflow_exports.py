"""Exports that MATLAB and python-control users read right (issue 12, item 3).

Every check compares against something that does not share the writer's code path:
scipy.io.loadmat for the .mat, a separate MATLAB-subset reader (and Octave, where
installed, running the script with a stand-in for delayss) for the .m, the law's
defining equations and a re-simulation for a law read back, python-control's Pade
blocks for to_statespace, numpy's CSV reader for trajectories.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import warnings

import numpy as np
import pytest
import scipy.io

import auv_symbolic as auv
from auv_symbolic.cli import main
from auv_symbolic.examples import liu2022
from auv_symbolic.law_files import load_law, save_law
from auv_symbolic.linear.files import ROLES
from auv_symbolic.linear.matlab import write_matlab_script

HEAVE_PITCH = ["w", "q", "z_d", "theta"]


@pytest.fixture(scope="module")
def heave_pitch():
    model = auv.build_model("nps_auv2", delay=auv.StateDelay(0.2, ("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5, depth=10.0))
    return auv.linearise(model, op).select(states=HEAVE_PITCH, inputs=["delta_s"],
                                           disturbances=["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"])


def test_select_keeps_the_state_order_for_the_outputs(heave_pitch):
    assert heave_pitch.output_names == tuple(HEAVE_PITCH)
    np.testing.assert_array_equal(heave_pitch.C, np.eye(4))
    # an output reading several states sits at the first one it reads; one reading none comes last
    lin = auv.LinearDelayModel(A0=-np.eye(3), B=np.ones((3, 1)), C=[[0, 0, 0], [0, 1, 1], [1, 0, 0]],
                               state_names=list("abc"), output_names=["none", "b+c", "a"])
    assert lin.select(states=["c", "a", "b"]).output_names == ("b+c", "a", "none")


def test_mat_file_names_every_role_and_axis(heave_pitch, tmp_path):
    path = auv.save_linear_model(heave_pitch, tmp_path / "linear.mat")
    z = scipy.io.loadmat(path)
    assert "D" not in z and np.array_equal(z["B_disturbance"], heave_pitch.D)
    roles = {k: str(z["roles"][k][0, 0][0]) for k in z["roles"].dtype.names}
    assert "NOT the feedthrough" in roles["B_disturbance"] and "no feedthrough" in roles["model"]
    for name in ("A0", "A1", "B", "B_disturbance", "C", "x_trim", "u_trim"):
        rows_cols = [str(np.ravel(v)[0]) for v in np.ravel(z["axes"][name][0, 0])]
        for axis, names_key in enumerate(rows_cols):  # every axis of every matrix has its names
            names = [str(np.ravel(v)[0]) for v in np.ravel(z[names_key])]
            assert len(names) == np.atleast_2d(z[name]).shape[axis], (name, names_key)
    assert [str(np.ravel(v)[0]) for v in np.ravel(z["output_names"])] == HEAVE_PITCH
    x_trim = dict(zip([str(np.ravel(v)[0]) for v in np.ravel(z["trim_state_names"])], np.ravel(z["x_trim"])))
    assert x_trim["u"] == 1.5 and x_trim["z_d"] == 10.0
    back = auv.load_linear_model(path)
    for k in ("A0", "A1", "B", "D", "C"):
        assert np.array_equal(getattr(back, k), getattr(heave_pitch, k))


def test_npz_and_json_carry_the_same_records(heave_pitch, tmp_path):
    z = np.load(auv.save_linear_model(heave_pitch, tmp_path / "linear.npz"))
    data = json.loads(auv.save_linear_model(heave_pitch, tmp_path / "linear.json").read_text())
    assert "D" not in z.files and "D" not in data
    assert json.loads(str(z["roles_json"])) == data["roles"] and data["roles"]["B_disturbance"] == ROLES["B_disturbance"]
    assert json.loads(str(z["axes_json"])) == data["axes"]
    assert np.array_equal(z["B_disturbance"], np.asarray(data["B_disturbance"]))
    assert list(z["trim_input_names"]) == data["trim_input_names"] == list(heave_pitch.operating_point.input_names)


def test_files_written_before_the_roles_still_load(heave_pitch, tmp_path):
    from auv_symbolic.io import to_jsonable

    (tmp_path / "old.json").write_text(json.dumps(to_jsonable(heave_pitch.to_dict())))  # the layout with "D"
    back = auv.load_linear_model(tmp_path / "old.json")
    assert np.array_equal(back.D, heave_pitch.D)


_NUMBER = r"[-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|inf|nan)"


def read_matlab_subset(text: str) -> dict:
    """The variables of a script in the subset matlab_script writes, read without its code: every
    statement ends in ';', brackets balance, strings are single-quoted, matrices are rows of numbers."""
    values, statement = {}, ""
    for line in text.splitlines():
        code = line.split("%", 1)[0] if "'" not in line.split("%", 1)[0] or "%" not in line else line
        if line.lstrip().startswith("%") or not line.strip():
            continue
        statement += code + "\n"
        if statement.count("[") != statement.count("]") or statement.count("(") != statement.count(")"):
            continue
        stmt = statement.strip()
        statement = ""
        assert stmt.endswith(";"), f"statement without ';': {stmt!r}"
        assert stmt.count("'") % 2 == 0 and stmt.count("{") == stmt.count("}"), stmt
        lhs, rhs = (s.strip() for s in stmt[:-1].split("=", 1))
        assert re.fullmatch(r"[A-Za-z]\w*(\.[A-Za-z]\w*)*", lhs), lhs
        rows = [r.strip() for r in rhs[1:-1].strip().split(";")] if rhs.startswith("[") else []
        if rows and all(re.fullmatch(rf"({_NUMBER})(, {_NUMBER})*", r) for r in rows):
            values[lhs] = np.array([[float(v) for v in r.split(", ")] for r in rows])
        elif rhs.startswith("{"):
            values[lhs] = re.findall(r"'([^']*)'", rhs)
        elif m := re.fullmatch(r"zeros\((\d+), (\d+)\)", rhs):
            values[lhs] = np.zeros((int(m[1]), int(m[2])))
        elif rhs == "cell(0, 1)":
            values[lhs] = []
        elif re.fullmatch(_NUMBER, rhs):
            values[lhs] = float(rhs)
        else:
            values[lhs] = rhs  # a call (struct, delayss, ...): its brackets balanced
    assert not statement.strip(), f"unfinished statement: {statement!r}"
    return values


def test_matlab_script_holds_the_mat_files_matrices(heave_pitch, tmp_path):
    mat = scipy.io.loadmat(auv.save_linear_model(heave_pitch, tmp_path / "linear.mat"))
    script = write_matlab_script(heave_pitch, tmp_path / "linear.m").read_text()
    values = read_matlab_subset(script)
    for name in ("A0", "A1", "B", "B_disturbance", "C", "x_trim", "u_trim"):
        assert np.array_equal(values[name].reshape(mat[name].shape), mat[name]), name  # bit for bit
    assert values["tau"] == 0.2 and values["state_names"] == HEAVE_PITCH
    assert values["sys.InputName"] == "[input_names; disturbance_names]"
    assert values["sys"] == "delayss(A0, [B, B_disturbance], C, zeros(4, 7), delayterm)"
    assert values["delayterm"] == ("struct('delay', tau, 'a', A1, 'b', zeros(4, 7), 'c', zeros(4, 4), "
                                   "'d', zeros(4, 7))")
    with pytest.raises(auv.ArgumentValueError):
        write_matlab_script(heave_pitch, tmp_path / "2nd-model.m")  # MATLAB cannot run that name


STUB_DELAYSS = """function sys = delayss(A, B, C, D, delayterms)
  % stand-in for the Control System Toolbox's delayss: checks the shapes, keeps the data
  n = size(A, 1);
  assert(size(A, 2) == n && size(B, 1) == n && size(C, 2) == n && isequal(size(D), [size(C, 1), size(B, 2)]));
  assert(isequal(size(delayterms.a), [n, n]) && isequal(size(delayterms.b), size(B)));
  sys = struct('A', A, 'B', B, 'C', C, 'D', D, 'InternalDelay', delayterms.delay, 'A1', delayterms.a);
end
"""


@pytest.mark.skipif(shutil.which("octave-cli") is None, reason="Octave is not installed")
def test_octave_runs_the_design_script(tmp_path):
    out = tmp_path / "design"
    assert main(["design", "--paper", "--out", str(out)]) == 0
    (out / "delayss.m").write_text(STUB_DELAYSS)
    subprocess.run(["octave-cli", "--no-gui", "--quiet", "--eval",
                    "design; save('-mat7-binary', 'from_m.mat', 'A0', 'A1', 'B', 'K', 'K_w', 'P1', 'G');"
                    " x = sys.InternalDelay; save('-mat7-binary', 'delay.mat', 'x');"],
                   cwd=out, capture_output=True, timeout=300)
    z = scipy.io.loadmat(out / "from_m.mat")
    npz = np.load(out / "design.npz")
    for name in ("A0", "A1", "B", "K", "K_w", "P1", "G"):
        assert np.array_equal(z[name], npz[name]), name
    assert scipy.io.loadmat(out / "delay.mat")["x"].item() == 0.1


def test_a_law_written_by_design_loads_back_with_identical_gains(tmp_path):
    out = tmp_path / "paper"
    assert main(["design", "--paper", "--out", str(out)]) == 0
    law = load_law(out)
    direct = liu2022.design()
    for name in ("K", "K_w", "P", "P1", "A", "DH", "Q", "R"):
        assert np.array_equal(getattr(law, name), getattr(direct, name)), name
    # independent of the reader: the gains read back satisfy K = R^-1 B^T P and the CARE
    np.testing.assert_allclose(law.K, np.linalg.solve(law.R, law.B.T @ law.P), rtol=1e-12)
    from auv_symbolic.gains import care_residual

    assert care_residual(law.A, law.B, law.Q, law.R, law.P) < 1e-12
    # and it drives the delayed closed loop exactly as the law it was written from
    plant = auv.LinearPlant(liu2022.model())
    a = auv.simulate(plant, direct, w0=[1.0, 1.0], t_end=2.0)
    b = auv.simulate(plant, law, w0=[1.0, 1.0], t_end=2.0)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    npz = np.load(out / "design.npz")
    assert np.array_equal(npz["K"], law.K) and json.loads(str(npz["axes_json"]))["K_w"] == [
        "input_names", "exosystem_state_names"]
    with pytest.raises(auv.ModelFileError, match="does not exist"):
        load_law(tmp_path / "nothing")


def test_save_law_round_trip_of_a_vehicle_law(heave_pitch, tmp_path):
    waves = auv.wave_exosystem(auv.Jonswap(hs=2.0, tp=8.0), n_components=3, seed=7, depth=10.0, speed=1.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        law = auv.design_law(auv.delay_free(heave_pitch), Q=np.diag([25.0, 100.0, 4.0, 100.0]), R=8.0, exosystem=waves)
    back = load_law(save_law(law, tmp_path / "law.json"))
    assert np.array_equal(back.K, law.K) and np.array_equal(back.K_w, law.K_w)
    assert back.delay_free_model.model.operating_point.condition == heave_pitch.operating_point.condition
    assert np.array_equal(back.open_loop_roots.roots, law.open_loop_roots.roots)


def test_to_statespace_asks_what_to_do_with_the_delay():
    lin = liu2022.model()
    with pytest.raises(auv.ArgumentValueError, match="frequency_response"):
        lin.to_statespace()
    with pytest.raises(auv.ArgumentValueError, match="frequency_response"):
        lin.to_statespace("exact")
    with pytest.raises(auv.ArgumentValueError, match="pade_order"):
        lin.to_statespace("pade")
    np.testing.assert_array_equal(lin.to_statespace("limit").A, lin.A0 + lin.A1)
    pade = lin.to_statespace("pade", pade_order=3)
    assert pade.nstates == 2 + 3 * 2
    # against the exact response of the delayed plant, C (sI - A0 - A1 exp(-s tau))^-1 B, at 0.5 rad/s
    s = 0.5j
    exact = lin.C @ np.linalg.solve(s * np.eye(2) - lin.A0 - lin.A1 * np.exp(-s * lin.tau), lin.B)
    np.testing.assert_allclose(np.asarray(pade(s))[:, :1], exact, rtol=1e-6)
    assert abs(np.asarray(lin.to_statespace("limit")(s))[0, 0] - exact[0, 0]) > 1e-3 * abs(exact[0, 0])
    undelayed = lin.with_matrices(tau=0.0)
    assert undelayed.to_statespace().nstates == 2  # no delay: nothing to choose


def test_trajectory_csv_and_dataframe(tmp_path):
    traj = auv.simulate(auv.LinearPlant(liu2022.model()), liu2022.design(), w0=[1.0, 1.0], t_end=1.0)
    path = traj.to_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert header[:3] == ["t", "x.x1", "x.x2"] and "u.u" in header and "x_tilde.x1" in header
    assert np.array_equal(table[:, 0], traj.t) and np.array_equal(table[:, header.index("u.u")], traj.u[0])
    pandas = pytest.importorskip("pandas")
    df = traj.to_dataframe()
    assert isinstance(df, pandas.DataFrame) and df.index.name == "t"
    assert np.array_equal(df["x.x2"].to_numpy(), traj.x[1])
    with pytest.raises(auv.ArgumentValueError, match="signal group"):
        traj.columns(["nope"])


def test_python_dash_m_runs_the_command():
    import sys

    out = subprocess.run([sys.executable, "-m", "auv_symbolic", "--version"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("auv-symbolic ")
