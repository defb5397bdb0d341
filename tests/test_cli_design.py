"""`auv-symbolic design` and `auv-symbolic bench design`."""

from __future__ import annotations

import json

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic._names import DISTURBANCE_NAMES_6DOF
from auv_symbolic.cli import main
from auv_symbolic.linear.files import load_linear_model
from auv_symbolic.errors import ModelFileError, ShapeError


def _vehicle_like_model() -> auv.LinearDelayModel:
    """A heave-pitch-like 5-state model with the 6-DOF disturbance channels."""
    rng = np.random.default_rng(0)
    n = 5
    A0 = rng.normal(size=(n, n)) * 0.5 - np.eye(n)
    A1 = np.zeros((n, n))
    A1[1, 3] = -0.4  # a delayed restoring moment
    B = rng.normal(size=(n, 2))
    D = rng.normal(size=(n, 9)) * 1e-3
    return auv.LinearDelayModel(A0=A0, A1=A1, B=B, D=D, tau=0.2,
                                state_names=["w", "q", "z_d", "theta", "u"],
                                input_names=["delta_s", "n_rpm"], disturbance_names=DISTURBANCE_NAMES_6DOF)


def test_paper_writes_json_npz_png(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["design", "--paper", "--out", str(out)]) == 0
    data = json.loads((out / "design.json").read_text())
    np.testing.assert_allclose(data["K"], [[0.14354652, 1.15503252]], atol=1e-7)
    assert data["care_residual"] <= 1e-12 and data["sylvester_residual"] <= 1e-12
    assert data["delay_free"]["iterations"] <= 10
    assert data["state_names"] == ["x1", "x2"]
    with np.load(out / "design.npz") as z:
        np.testing.assert_allclose(z["P1"], data["P1"])
        assert z["K_w"].shape == (1, 2)
    png = (out / "roots.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporary files
    assert "Sylvester residual" in capsys.readouterr().out


@pytest.mark.parametrize("layout", ["json", "npz", "npz-linearise"])
def test_model_file_with_selection_and_weights(tmp_path, layout):
    lin = _vehicle_like_model()
    path = tmp_path / f"lin.{layout[:4].rstrip('-')}"
    d = lin.to_dict()
    if layout == "json":
        path.write_text(json.dumps(d))
    elif layout == "npz":
        # the mappings (and the operating point, None here) as JSON text
        arrays = {k: np.asarray(v) for k, v in d.items() if k not in ("info", "operating_point")}
        arrays.update({k: np.asarray(json.dumps(d[k])) for k in ("info", "operating_point")})
        np.savez(path, **arrays)
    else:  # what linearise.save_linear_model writes: names as str arrays, info as JSON text
        arrays = {k: getattr(lin, k) for k in ("A0", "A1", "B", "D", "C")}
        arrays.update({k: np.array(list(getattr(lin, k)), dtype=str)
                       for k in ("state_names", "input_names", "disturbance_names", "output_names")})
        np.savez(path, tau=np.float64(lin.tau), info_json=np.array(json.dumps({"op": "trim"})), **arrays)
    back = load_linear_model(path)
    np.testing.assert_array_equal(back.A0, lin.A0)
    if layout == "npz-linearise":
        assert back.info == {"op": "trim"}
    assert back.state_names == lin.state_names and back.disturbance_names == lin.disturbance_names
    out = tmp_path / "out"
    rc = main(["design", str(path), "--states", "w,q", "z_d", "theta", "--inputs", "delta_s",
               "--q", "1,2,3,4", "--r", "10", "--exosystem", "paper", "--channels", "Z_ext", "M_ext",
               "--out", str(out)])
    assert rc == 0
    data = json.loads((out / "design.json").read_text())
    assert data["state_names"] == ["w", "q", "z_d", "theta"] and data["input_names"] == ["delta_s"]
    assert data["disturbance_names"] == ["Z_ext", "M_ext"]
    np.testing.assert_allclose(np.diag(data["Q"]), [1, 2, 3, 4])
    assert data["R"] == [[10.0]]


def test_waves_exosystem_on_a_vehicle_model(tmp_path):
    path = tmp_path / "lin.json"
    path.write_text(json.dumps(_vehicle_like_model().to_dict()))
    out = tmp_path / "waves"
    assert main(["design", str(path), "--exosystem", "waves", "--components", "3", "--hs", "1.5",
                 "--tp", "7", "--depth", "8", "--speed", "1.5", "--out", str(out)]) == 0
    data = json.loads((out / "design.json").read_text())
    assert np.asarray(data["K_w"]).shape == (2, 6)
    assert data["disturbance_names"] == ["X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext"]


@pytest.mark.parametrize("argv, message", [
    (["design", "missing.json"], "does not exist"),
    (["design"], "no model"),
    (["design", "--paper", "--q", "1,2,3"], "--q has 3 entries"),
    (["design", "--paper", "--q", "abc"], "--q must be a number"),
    (["design", "--paper", "--tau", "-0.1"], "--tau must be a finite delay > 0 s"),
    (["design", "--paper", "--states", "x1", "x9"], "unknown state name"),
    (["design", "--paper", "--r", "0"], "positive definite"),
    (["design", "--paper", "--exosystem", "waves"], "no operating point with speed, depth"),
    (["design", "--paper", "--exosystem", "waves", "--speed", "1", "--depth", "5"], "which the model does not have"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_bad_model_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ModelFileError):
        load_linear_model(bad)
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"hello": 1}))
    with pytest.raises(ModelFileError, match="holds no linear model"):
        load_linear_model(other)
    txt = tmp_path / "lin.txt"
    txt.write_text("")
    with pytest.raises(ModelFileError, match="unknown suffix"):
        load_linear_model(txt)


def test_bench_design_runs(capsys):
    assert main(["bench", "design", "--repeat", "1"]) == 0
    out = capsys.readouterr().out
    assert "delay_free" in out and "solve_continuous_are" in out and "control.care" in out


def test_a_model_file_with_only_A0_and_B_loads_with_the_constructor_defaults(tmp_path):
    # from_dict once required D, C, tau and the names; the CLI patched C and tau in itself
    path = tmp_path / "min.json"
    path.write_text(json.dumps({"A0": [[-1.0, 0.0], [0.0, -2.0]], "B": [[1.0], [0.0]]}))
    lin = load_linear_model(path)
    assert lin.tau == 0.0 and lin.D.shape == (2, 0) and np.array_equal(lin.C, np.eye(2))
    ragged = tmp_path / "ragged.json"
    ragged.write_text(json.dumps({"A0": [[1.0, 2.0], [3.0]], "B": [[1.0], [0.0]]}))
    with pytest.raises(ShapeError, match="A0"):
        load_linear_model(ragged)
