"""Clear messages for the issue's unclear ones (issue 10, "Unclear messages" and item 6).

``trim --turn-rate 100`` printed 6348 CasADi warning lines before its
one-line error (``--speed 100``: 2114); a random-bytes ``.npz`` was answered
with numpy's hint to unpickle it; ``trim("nps_auv2", ...)`` and
``simulate(plant, "law")`` ended in ``AttributeError``;
``characteristic_roots(count=10**6)`` returned 92 roots without saying so.
"""

from __future__ import annotations

import contextlib
import io
import warnings

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.cli import main
from auv_symbolic.errors import ArgumentTypeError, ModelFileError
from auv_symbolic.examples import liu2022
from auv_symbolic.jacobians import jacobian_sparsity, linearise_arrays
from auv_symbolic.linear.files import load_linear_model
from auv_symbolic.linear.roots import IncompleteRootsWarning


@pytest.fixture(scope="module")
def nps():
    model = auv.build_model("nps_auv2")
    return model, auv.trim(model, auv.StraightLevel(speed=1.5))


@pytest.mark.parametrize("argv", [
    ["trim", "nps_auv2", "--speed", "1.5", "--turn-rate", "100"],   # 6348 CasADi lines before
    ["trim", "nps_auv2", "--speed", "100"],                         # 2114
    ["trim", "remus100", "--speed", "1.5", "--turn-rate", "100"],
])
def test_trim_beyond_reach_is_one_line_without_casadi_chatter(argv, capsys):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    lines = [line for line in (out + err).splitlines() if line.strip()]
    assert len(lines) == 1 and "CasADi" not in lines[0] and "cannot be trimmed" in lines[0]
    assert "Reachable limit" in lines[0]  # the summary that matters


def test_the_library_trim_prints_nothing_either(nps):
    model, _ = nps
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(buffer):
        with pytest.raises(auv.TrimError):
            auv.trim(model, auv.SteadyTurn(speed=1.5, yaw_rate=100.0))
    assert buffer.getvalue() == ""


def test_random_bytes_npz_is_not_answered_with_unpickling_advice(tmp_path):
    path = tmp_path / "random.npz"
    path.write_bytes(np.random.default_rng(3).bytes(1000))
    with pytest.raises(ModelFileError) as info:
        load_linear_model(path)
    message = str(info.value)
    assert "is not an .npz archive (no zip header" in message and "pickle" not in message.lower()


def test_an_object_array_in_an_npz_is_not_answered_with_unpickling_advice(tmp_path):
    lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.0]], B=[[1.0]], tau=0.1)
    arrays = {k: np.asarray(v) for k, v in lin.to_dict().items() if k not in ("info", "operating_point")}
    arrays["A0"] = np.array([None], dtype=object)
    np.savez(tmp_path / "obj.npz", **arrays)
    with pytest.raises(ModelFileError, match="entry 'A0' holds Python objects") as info:
        load_linear_model(tmp_path / "obj.npz")
    assert "pickle" not in str(info.value).lower()


@pytest.mark.parametrize("call,words", [
    (lambda m, op: auv.trim("nps_auv2", auv.StraightLevel(speed=1.5)),
     "trim: model must be a VehicleModel, got the string 'nps_auv2'. Fix: model = auv.build_model('nps_auv2')"),
    (lambda m, op: auv.trim(auv.linearise(m, op), auv.StraightLevel(speed=1.5)),
     "trim: model must be a VehicleModel, got LinearDelayModel (it has no 'f'"),
    (lambda m, op: auv.linearise("nps_auv2", op), "linearise: model must be a VehicleModel, got the string"),
    (lambda m, op: auv.linearise_many("nps_auv2", [op]), "linearise_many: model must be a VehicleModel"),
    (lambda m, op: linearise_arrays("nps_auv2", np.zeros((1, 12)), np.zeros((1, 5))),
     "linearise_arrays: model must be a VehicleModel"),
    (lambda m, op: jacobian_sparsity(None), "jacobian_sparsity: model must be a VehicleModel, got NoneType"),
    (lambda m, op: auv.compare("a", "b"), "compare: linear_traj must be a Trajectory, got the string 'a'"),
    (lambda m, op: auv.compare.nonlinear_remainder_by_term("m", op, None),
     "nonlinear_remainder_by_term: model must be a VehicleModel"),
    (lambda m, op: auv.wave_exosystem("jonswap", n_components=2),
     "the wave spectrum must be a PiersonMoskowitz or Jonswap spectrum, got the string 'jonswap'"),
    (lambda m, op: auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.0]], B=[[1.0]], tau=0.1, state_names=5),
     "the state names must be a sequence of strings, got int 5"),
])
def test_a_wrong_argument_type_names_the_argument_and_the_fix(nps, call, words):
    model, op = nps
    with pytest.raises(ArgumentTypeError) as info:
        call(model, op)
    assert words in str(info.value)


def test_simulate_with_a_string_law_names_what_the_simulator_reads():
    plant = auv.LinearPlant(liu2022.model())
    with pytest.raises(ArgumentTypeError, match=r"law \(str\) has no attribute 'K'"):
        auv.simulate(plant, "law", t_end=1.0)


def test_characteristic_roots_says_when_it_returns_fewer_than_asked():
    from auv_symbolic.bench.design import bench_model

    lin, _ = bench_model(12)  # a low-rank A1: its deeper roots lie far to the left
    with pytest.warns(IncompleteRootsWarning, match=r"found 12 of the 13 roots asked for\. Every root right of "
                                                    r"Re s = -39\.\d+ 1/s is among them"):
        roots = auv.characteristic_roots(lin, count=13)
    assert len(roots.roots) == 12 and not roots.complete and roots.requested == 13
    with pytest.warns(IncompleteRootsWarning, match="found none of the 2 roots asked for"):
        auv.characteristic_roots(auv.LinearDelayModel(A0=[[-50.0]], A1=[[10.0]], B=[[1.0]], tau=10.0), count=2)


def test_characteristic_roots_stays_quiet_when_complete_or_asked_for_a_line():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert auv.characteristic_roots(liu2022.model(), count=10).complete
        auv.characteristic_roots(liu2022.model(), count=40, right_of=-5.0)


def test_set_n_stations_takes_an_integer(capsys):
    # --set made every value a float, so crossflow.n_stations=21 could never work
    assert main(["model", "remus100", "--set", "crossflow.n_stations=21"]) == 0
    assert main(["model", "remus100", "--set", "crossflow.n_stations=21.5"]) == 2
    assert "crossflow.n_stations" in capsys.readouterr().err
