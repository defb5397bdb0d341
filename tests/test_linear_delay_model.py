"""LinearDelayModel: validation, names, selection, immutability."""

import pickle

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.linear.model import LinearDelayModel
from auv_symbolic.errors import NameSelectionError, ShapeError

PAPER = dict(A0=[[-0.594, 1.0597], [-3.9403, -0.396]], A1=[[0, 2], [2, 0]], B=[0, 3], D=[[0.2, 0.3], [0.5, 1]],
             C=[[1, 0]], tau=0.1)


@pytest.mark.parametrize("protocol", range(2, pickle.HIGHEST_PROTOCOL + 1))
def test_pickled_copy_stays_immutable(protocol):
    back = pickle.loads(pickle.dumps(LinearDelayModel(**PAPER), protocol=protocol))
    np.testing.assert_array_equal(back.A1, np.array(PAPER["A1"], dtype=float))
    for name in ("A0", "A1", "B", "D", "C"):
        with pytest.raises(ValueError):
            getattr(back, name)[0, 0] = 1.0


@pytest.mark.parametrize("change, match", [
    (dict(A0=[[1.0, 2.0]]), "square"),
    (dict(A1=np.eye(3)), "A1 has shape"),
    (dict(B=[[0.0], [1.0], [2.0]]), "B has shape"),
    (dict(tau=-0.1), "tau must be a finite delay >= 0"),
    (dict(tau=float("nan")), "tau .s. must be a finite number"),
    (dict(A0=[[np.nan, 0.0], [0.0, 1.0]]), "non-finite"),
    (dict(state_names=["a"]), "1 state names given for 2"),
    (dict(state_names=["a", "a"]), "duplicate state names"),
])
def test_bad_matrices_are_named(change, match):
    # ShapeError for shapes and names, ArgumentValueError (its base) for values
    with pytest.raises(auv.ArgumentValueError, match=match):
        LinearDelayModel(**{**PAPER, **change})


def test_select_keeps_names_and_entries():
    lin = LinearDelayModel(**PAPER, state_names=["a", "b"], input_names=["f"], disturbance_names=["d1", "d2"],
                           output_names=["y"])
    sub = lin.select(states=["b"], disturbances=["d2"])
    assert sub.state_names == ("b",) and sub.disturbance_names == ("d2",)
    assert sub.A0[0, 0] == lin.A0[1, 1] and sub.D[0, 0] == lin.D[1, 1]
    assert sub.output_names == ()  # y = x1 reads a dropped state
    with pytest.raises(NameSelectionError, match="Did you mean 'f'"):
        lin.select(inputs=["ff"])


def test_round_trip_and_delay_free_limit():
    lin = LinearDelayModel(**PAPER)
    back = LinearDelayModel.from_dict(lin.to_dict())
    for name in ("A0", "A1", "B", "D", "C"):
        np.testing.assert_array_equal(getattr(back, name), getattr(lin, name))
    sys = lin.to_statespace("limit")
    np.testing.assert_array_equal(np.asarray(sys.A), lin.A0 + lin.A1)


def test_pickled_operating_point_stays_immutable():
    from auv_symbolic.operating_point import OperatingPoint

    op = OperatingPoint(x=np.zeros(3), u=[1.0], w=[], xdot=[1.0, 0.0, 0.0], state_names=("a", "b", "c"))
    back = pickle.loads(pickle.dumps(op, protocol=5))
    with pytest.raises(ValueError):
        back.x[0] = 1.0
    np.testing.assert_array_equal(back.reference_state(2.0), [2.0, 0.0, 0.0])


def test_select_takes_a_single_name_as_one_name():
    lin = LinearDelayModel(**PAPER, state_names=["theta", "q"])
    assert lin.select(states="theta").state_names == ("theta",)


def test_a_single_string_is_one_name_when_naming_axes():
    # "uv" was split into the states ('u', 'v'), and "Z_ext" into five letters
    with pytest.raises(ShapeError, match="1 state names given for 2 states"):
        LinearDelayModel(**PAPER, state_names="uv")
    from auv_symbolic.disturbance import Exosystem
    assert Exosystem(G=[[0.0]], H=[[1.0]], disturbance_names="Z_ext").disturbance_names == ("Z_ext",)
