"""The simulator at its edges (issue 10): a run that leaves the model's domain names the bound,
a command beyond the actuator limits is reported once, and work is bounded before it starts.
Each reproducer of the issue is a test here."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

import auv_symbolic as auv
from auv_symbolic.app.case import CaseConfig, build_case
from auv_symbolic.examples import liu2022
from auv_symbolic.simulate import ActuatorLimitWarning, LinearPlant, NonlinearPlant, SimulationSetupError, simulate
from auv_symbolic.simulate.limits import MAX_DELAY_STEPS, MAX_STEPS


@pytest.fixture(scope="module")
def case():
    return build_case(CaseConfig())


@pytest.mark.slow
def test_waves_x10_with_saturation_stall_the_vehicle_and_the_error_names_the_bound(case):
    """Reproducer: the demo's loop with the sea x10 and saturation stalls the vehicle at t = 34 s,
    which used to end in 'a non-finite state'."""
    plant = NonlinearPlant(case.model, case.op, saturation=True)
    with pytest.raises(auv.SimulationError) as info:
        simulate(plant, case.law, case.waves, w0=10 * case.waves.w0, t_end=40.0, h=case.config.step)
    err = info.value
    message = str(err)
    assert "surge speed u = " in message and "left the domain of the nps_auv2 model" in message
    assert "u >= 0.0001 m/s while the shaft turns" in message
    assert 34.0 < err.t < 34.6
    traj = err.trajectory
    assert traj is not None and traj.t[-1] == pytest.approx(err.t) and np.all(np.isfinite(traj.x))
    np.testing.assert_array_equal(err.x, traj.x[:, -1])
    # the surge speed was falling towards the bound when the run stopped
    u = traj.state("u")
    assert u[-1] < 0.2 * u[0] and u[-1] > 0


def test_a_command_beyond_the_actuator_limit_without_saturation_warns_once(case):
    """Reproducer: without saturation the stern plane is commanded to 1.17 rad, 3.3x its limit."""
    plant = NonlinearPlant(case.model, case.op)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = simulate(plant, case.law, case.waves, w0=10 * case.waves.w0, t_end=40.0, h=case.config.step)
    limit_warnings = [w for w in caught if issubclass(w.category, ActuatorLimitWarning)]
    assert len(limit_warnings) == 1
    text = str(limit_warnings[0].message)
    peak = float(np.max(np.abs(traj.input("delta_s"))))
    assert peak == pytest.approx(1.165, abs=0.005) and peak / case.model.input_upper[1] == pytest.approx(3.34, abs=0.02)
    assert f"delta_s = {peak:.4g}" in text and "3.3x its limit 0.3491" in text and "saturation=True" in text
    with warnings.catch_warnings():
        warnings.simplefilter("error", ActuatorLimitWarning)  # within the limits, or saturated: silent
        simulate(plant, case.law, case.waves, w0=case.waves.w0, t_end=40.0, h=case.config.step)
        simulate(NonlinearPlant(case.model, case.op, saturation=True), case.law, case.waves, w0=3 * case.waves.w0,
                 t_end=40.0, h=case.config.step)


# -- work bounded before it starts ----------------------------------------------------------
PAPER = LinearPlant(liu2022.model())


@pytest.mark.parametrize("options, words", [
    (dict(max_step=1e-6), [f"is 100000 steps of h = 1e-06 s, above max_delay_steps = {MAX_DELAY_STEPS}",
                           "raise max_delay_steps"]),
    (dict(h=1e-7), ["is 1000000 steps of h = 1e-07 s, above max_delay_steps", "a coarser step"]),
    (dict(t_end=1e9), [f"t_end = 1e+09 s at h = 0.01 s is 1e+11 steps, above max_steps = {MAX_STEPS}",
                       "raise max_steps"]),
    (dict(t_end=1e4, max_memory=1e5), ["need about", "more than the 100 kB allowed (max_memory", "raise max_memory"]),
])
def test_work_past_a_bound_is_refused_at_once_with_the_number_and_the_option(options, words):
    start = time.perf_counter()
    kwargs = dict(t_end=10.0) | options
    with pytest.raises(SimulationSetupError) as info:
        simulate(PAPER, liu2022.design(), liu2022.exosystem(), **kwargs)
    assert time.perf_counter() - start < 2.0
    for w in words:
        assert w in str(info.value)


def test_a_1000_s_delay_is_refused_before_it_builds():
    """Reproducer: a 1000 s delay raised a raw C++ std::bad_alloc after 47 s."""
    lin = liu2022.model(tau=1000.0)
    start = time.perf_counter()
    with pytest.raises(SimulationSetupError, match=r"plant delay tau = 1000 s is 100000 steps of h = 0.01 s"):
        simulate(LinearPlant(lin), None, t_end=10.0)
    model = auv.build_model("nps_auv2", delay=auv.StateDelay(tau=1000.0, terms=("hydrodynamics",)))
    op = auv.trim(model, auv.StraightLevel(speed=1.5))
    start = time.perf_counter()
    with pytest.raises(SimulationSetupError, match=r"tau = 1000 s is 10000 steps of h = 0.1 s, above max_delay_steps"):
        simulate(NonlinearPlant(model, op), None, t_end=10.0)
    assert time.perf_counter() - start < 2.0


def test_the_bounds_are_options():
    traj = simulate(PAPER, None, t_end=0.5, history=[1.0, 0.0], max_steps=50, max_delay_steps=10)
    assert traj.counters["nsteps"] == 50
    with pytest.raises(SimulationSetupError, match="above max_steps = 49"):
        simulate(PAPER, None, t_end=0.5, history=[1.0, 0.0], max_steps=49)
    with pytest.raises(SimulationSetupError, match="max_delay_steps must be a whole number >= 1"):
        simulate(PAPER, None, t_end=0.5, max_delay_steps=0)


@pytest.mark.slow
def test_the_demo_report_says_the_vehicle_left_the_domain():
    """The demo's amplitude sweep at x10 with saturation: its report row names what happened."""
    from auv_symbolic.app.demo import run_demo
    from auv_symbolic.app.report import demo_report

    result = run_demo(CaseConfig(t_end=36.0, amplitudes=(0.3, 1.0, 10.0)), progress=False)
    assert "left the domain of the nps_auv2 model" in result.sweep.extra["failures"][10.0]
    row = next(line for line in demo_report(result, []).splitlines() if line.startswith("| 10 |"))
    assert row.startswith("| 10 | left the model domain (marked on the figure) |") and "surge speed u = " in row
