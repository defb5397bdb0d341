"""Work is bounded before it starts, outside the simulator (issue 10, item 5).

Reproducers: ``crossflow.n_stations = 200000`` built for minutes;
``wave_exosystem(n_components=100000)`` raised a raw ``MemoryError``;
``characteristic_roots(count=10**6)`` ran for 85 s and returned 287 roots (the
issue saw 92) without saying so. Past each documented limit the error gives
the number and what changes it, at once; below it the call runs as before.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic import _arrays
from auv_symbolic.cli import main
from auv_symbolic.disturbance import MAX_WAVE_COMPONENTS, harmonic_exosystem_matrix
from auv_symbolic.errors import ArgumentValueError, ModelFileError
from auv_symbolic.examples import liu2022
from auv_symbolic.jacobians import linearise_arrays
from auv_symbolic.linear.delay_free import MAX_ITERATIONS
from auv_symbolic.linear.root_limits import MAX_GENERATOR_SIZE
from auv_symbolic.vehicle_schema import MAX_STRIP_STATIONS


class Clock:
    """Wall time of the block, to show a refusal comes before the work (not a timing test)."""

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.start


def test_strip_stations_above_the_limit():
    remus = auv.load_vehicle("remus100")
    with Clock() as clock, pytest.raises(ModelFileError) as info:
        remus.with_parameters(**{"crossflow.n_stations": 200000})
    message = str(info.value)
    assert "crossflow.n_stations" in message and "200000 stations is above the limit of 1000" in message
    assert "MAX_STRIP_STATIONS" in message and clock.seconds < 5.0
    model = auv.build_model(remus.with_parameters(**{"crossflow.n_stations": MAX_STRIP_STATIONS}))
    assert model.vehicle.section("crossflow")["n_stations"] == MAX_STRIP_STATIONS  # the limit itself builds


def test_strip_stations_at_the_command_line(capsys):
    assert main(["model", "remus100", "--set", "crossflow.n_stations=200000"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "above the limit of 1000" in err


def test_wave_components_above_the_limit():
    sea = auv.Jonswap(hs=1.0, tp=7.0)
    with pytest.raises(ArgumentValueError) as info:
        auv.wave_exosystem(sea, n_components=100000)
    message = str(info.value)
    assert "n_components = 100000 is above the limit of 500" in message and "320 GB" in message
    assert "MAX_WAVE_COMPONENTS" in message and "--components" in message
    with pytest.raises(ArgumentValueError, match="above the limit"):
        harmonic_exosystem_matrix(np.ones(MAX_WAVE_COMPONENTS + 1))
    assert auv.wave_exosystem(sea, n_components=MAX_WAVE_COMPONENTS, seed=0).G.shape == (1000, 1000)


def test_wave_components_at_the_command_line(tmp_path, capsys):
    assert main(["design", "--paper", "--exosystem", "waves", "--channels", "d1", "--components", "100000",
                 "--speed", "1.5", "--depth", "10", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "above the limit of 500" in err and not (tmp_path / "d").exists()


def test_characteristic_roots_count_no_discretisation_can_certify():
    with Clock() as clock, pytest.raises(ArgumentValueError) as info:
        auv.characteristic_roots(liu2022.model(), count=10**6)
    message = str(info.value)
    assert "count = 1000000 roots can never be certified" in message and "count <= 1798" in message
    assert clock.seconds < 1.0  # it was 85 s of work


def test_characteristic_roots_n_nodes_above_the_eigenproblem_limit():
    with pytest.raises(ArgumentValueError) as info:
        auv.characteristic_roots(liu2022.model(), n_nodes=10**6)
    message = str(info.value)
    assert "eigenproblem 2000002 x 2000002" in message and f"n_nodes <= {MAX_GENERATOR_SIZE // 2 - 1}" in message
    auv.characteristic_roots(liu2022.model(), count=4, n_nodes=200)  # below it: as before


def test_design_roots_at_the_command_line(tmp_path, capsys):
    assert main(["design", "--paper", "--roots", "1000000", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "can never be certified" in err


@pytest.mark.parametrize("option", ["fixed_point_iterations", "max_iterations"])
def test_delay_free_iterations_above_the_limit(option):
    with pytest.raises(ArgumentValueError, match=rf"{option} = 10000000 is above the limit of {MAX_ITERATIONS}"):
        auv.delay_free(liu2022.model(), **{option: 10**7})


def test_a_diverging_fixed_point_stops_at_nan():
    # 10^4 fixed-point steps on a delay that diverges at once: it was 10 s of NaN arithmetic
    with Clock() as clock, pytest.raises(auv.DesignError, match=r"start fixed-point: nan, nan\."):
        auv.delay_free(liu2022.model(), tau=30.0, fixed_point_iterations=MAX_ITERATIONS, start="fixed-point")
    assert clock.seconds < 5.0


def test_linearise_arrays_checks_the_memory_of_its_jacobians(monkeypatch):
    model = auv.build_model("remus100")
    op = auv.trim(model, auv.StraightLevel(speed=1.5))
    monkeypatch.setattr(_arrays, "available_memory", lambda: 10**6)  # 1 MB free
    X, U = np.tile(op.x, (1000, 1)), np.tile(op.u, (1000, 1))
    with pytest.raises(ArgumentValueError) as info:
        linearise_arrays(model, X, U)
    message = str(info.value)
    assert "the Jacobians of 1000 points" in message and "would need 3.46 MB of memory, and 1 MB is available" in \
        message and "fewer points per call" in message
    assert len(linearise_arrays(model, X[:100], U[:100])) == 100  # 346 kB fit


def test_available_memory_is_read_where_the_system_tells():
    free = _arrays.available_memory()
    assert free is None or free > 0


def test_sweep_workers_beyond_the_machine(tmp_path, capsys):
    # --workers 100000 started 100000 processes (each loads CasADi): all the memory
    assert main(["sweep", "--executor", "process", "--workers", "100000", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--workers 100000 would start 100000 processes" in err
    assert "the limit is 4 per core" in err and not (tmp_path / "s").exists()
