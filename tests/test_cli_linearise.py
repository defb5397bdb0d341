"""``auv-symbolic trim`` and ``auv-symbolic linearise``: output, files, and one
line on stderr with exit code 2 for every user mistake."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv_symbolic.cli import main
from auv_symbolic.linear.files import load_linear_model


def test_trim_json(capsys):
    assert main(["trim", "nps_auv2", "--speed", "1.5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["u"]["n_rpm"] == pytest.approx(1193.662, abs=1e-3)
    assert data["condition"]["type"] == "StraightLevel"
    assert data["residual"] <= 1e-10
    assert data["growing_states"] == ["x_n", "y_e"]


def test_trim_text_turn_and_dive(capsys):
    assert main(["trim", "remus100", "--speed", "1.5", "--turn-rate", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "SteadyTurn" in out and "turn radius" in out and "grows at 0.05/s" in out
    assert main(["trim", "remus100", "--speed", "1.2", "--pitch", "-0.2", "--depth", "10", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["x"]["theta"] == -0.2 and data["x"]["z_d"] == 10.0


def test_linearise_writes_everything(tmp_path, capsys):
    out = tmp_path / "lin"
    assert main(["linearise", "nps_auv2", "--speed", "1.5", "--delay-terms", "restoring", "hydrodynamics",
                 "--tau", "0.1", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir() if p.name != ".auv-symbolic-output.json")
    assert names == ["eigenvalues.png", "linear.json", "linear.m", "linear.mat", "linear.npz",
                     "operating_point.json", "sparsity_A0.png"]
    models = [load_linear_model(out / f"linear{s}") for s in (".npz", ".json", ".mat")]
    for lin in models[1:]:
        for k in ("A0", "A1", "B", "D", "C"):
            assert np.array_equal(getattr(lin, k), getattr(models[0], k))
    assert models[0].tau == 0.1 and models[0].has_delay
    assert (out / "eigenvalues.png").read_bytes()[:4] == b"\x89PNG"
    assert "characteristic roots of the delayed plant" in capsys.readouterr().out


def test_linearise_selection(tmp_path):
    out = tmp_path / "hp"
    assert main(["linearise", "nps_auv2", "--speed", "1.5", "--states", "w", "q", "z_d", "theta",
                 "--inputs", "delta_s", "--out", str(out)]) == 0
    lin = load_linear_model(out / "linear.npz")
    assert lin.state_names == ("w", "q", "z_d", "theta") and lin.input_names == ("delta_s",)
    assert lin.A0.shape == (4, 4)
    out2 = tmp_path / "turn"
    assert main(["linearise", "remus100", "--speed", "1.5", "--turn-rate", "0.05", "--states", "u,v,w,r",
                 "--position-frame", "path", "--out", str(out2)]) == 0
    assert load_linear_model(out2 / "linear.json").state_names == ("u", "v", "w", "r")


@pytest.mark.parametrize("argv, fragment", [
    (["trim", "nps_auv2", "--speed", "0"], "speed must be > 0"),
    (["trim", "nps_auv2", "--speed", "-1"], "speed must be > 0"),
    (["trim", "nps_auv2", "--speed", "2.5"], "1.88496"),
    (["trim", "remus100", "--speed", "1.5", "--turn-rate", "0.5"], "delta_r"),
    (["trim", "remus100", "--speed", "1.5", "--pitch", "-1.2"], "delta_s"),
    (["trim", "no_such_vehicle", "--speed", "1.5"], "no_such_vehicle"),
    (["trim", "nps_auv2", "--speed", "1.5", "--no-delay", "--tau", "0.1"], "--no-delay excludes"),
    (["trim", "nps_auv2", "--speed", "1.5", "--no-delay", "--delay-terms", "restoring"], "--no-delay excludes"),
    (["trim", "nps_auv2", "--speed", "1.5", "--delay-terms", "restorng", "--tau", "0.1"], "restoring"),
    (["trim", "nps_auv2", "--speed", "1.5", "--delay-terms", "restoring", "--tau", "-0.1"], "tau"),
    (["linearise", "nps_auv2", "--speed", "1.5", "--states", "w", "thetaa", "--out", "{tmp}/x"], "theta"),
    (["linearise", "nps_auv2", "--speed", "1.5", "--inputs", "rudder", "--out", "{tmp}/x"], "delta_r"),
])
def test_bad_input_is_one_line_exit_2(argv, fragment, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("auv-symbolic: error: ") and err.count("\n") == 1
    assert fragment in err
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()  # nothing written for a failed run


def test_unwritable_out(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["linearise", "remus100", "--speed", "1.0", "--out", str(blocker / "sub")]) == 2
    assert "output directory" in capsys.readouterr().err


def test_exclusive_turn_and_pitch(capsys):
    with pytest.raises(SystemExit) as info:
        main(["trim", "nps_auv2", "--speed", "1.5", "--turn-rate", "0.05", "--pitch", "-0.1"])
    assert info.value.code == 2
