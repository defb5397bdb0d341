"""The paper's example: values, residuals of the printed P and P1, the readings table."""

from __future__ import annotations

import numpy as np
import pytest

from auv_symbolic.examples import liu2022


@pytest.fixture(scope="module")
def out():
    return liu2022.reproduce()


def test_delay_free_A(out):
    assert out["A_residual"] <= 1e-12
    assert out["newton_iterations"] <= 10
    np.testing.assert_allclose(out["A"], [[-1.28149529, 3.26200812], [-2.01408095, 0.02848428]], atol=1e-8)
    assert np.all(out["eigenvalue_check"] <= 1e-13)
    assert sorted(out["eigenvalue_root_index"].tolist()) == [0, 1]


def test_law_values(out):
    assert out["care_residual"] <= 1e-12 and out["sylvester_residual"] <= 1e-12
    np.testing.assert_allclose(out["P"], [[0.3069272, 0.04784884], [0.04784884, 0.38501084]], atol=1e-7)
    np.testing.assert_allclose(out["P1"], [[-0.00810029, -0.04429098], [0.04261002, 0.07912789]], atol=1e-7)
    np.testing.assert_allclose(out["K"], [[0.14354652, 1.15503252]], atol=1e-7)
    np.testing.assert_allclose(out["K_w"], [[0.12783006, 0.23738366]], atol=1e-7)
    assert np.all(out["closed_loop_eigenvalues"].real < 0)
    assert out["uncontrolled_roots"][0] == pytest.approx(-26.08186187, abs=1e-6)


def test_printed_values_do_not_satisfy_the_equations(out):
    assert out["printed_P_care_residual"] > 1.0
    assert out["printed_P1_sylvester_residual"] > 0.1
    best = out["best_consistent_A"]
    assert best["transposed"]["residual"] > 1.0 and best["untransposed"]["residual"] > 1.0


def test_no_reading_reproduces_the_printed_values():
    rows = liu2022.readings()
    for r in rows[:-2]:  # the last two start from the printed P
        assert r["dP"] > 0.2 or r["dP1"] > 0.2, r["label"]
    assert rows[-1]["label"] == "printed values"


def test_docstring_table_is_what_the_code_computes():
    doc = liu2022.__doc__
    a = doc.index("<!-- readings-table -->") + len("<!-- readings-table -->\n")
    b = doc.index("<!-- /readings-table -->")
    assert doc[a:b].strip() == liu2022.readings_table().strip()


def test_model_names():
    lin = liu2022.model()
    assert lin.state_names == ("x1", "x2") and lin.input_names == ("u",)
    assert lin.disturbance_names == ("w1", "w2")
