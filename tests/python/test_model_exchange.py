"""IPC_Plant's Model Exchange interface under fmpy's masters (CVode and Euler), against its
own Co-Simulation interface (the error-controlled integrator with event location inside
fmi2DoStep).

The scenario: the paper's rail friction, the pendulum swinging from 3.0 rad (near hanging),
and a piecewise-constant F that holds the cart (5 N), breaks it loose (20 N), reverses it
(-20 N) and lets it stick again (0 N). fmpy's CVode sets inputs only at events, so F is
piecewise constant by design here.
"""

import ctypes

import numpy as np
import pytest

import fmpy
from fmpy.fmi2 import FMU2Model
from fmpy.validation import validate_fmu

from conftest import LOGS_BY_INSTANCE, format_logs, make_callbacks

FRICTION_PAPER = 1
STOP = 3.0
CS_STEP = 1e-3
SCENARIO = {"friction_model": FRICTION_PAPER, "theta0": 3.0}
OUTPUTS = ["x", "x_dot", "theta", "theta_dot", "cart_stuck"]
# (time, F) rows; a repeated time is a jump, which fmpy turns into a time event.
F_ROWS = [(0.0, 5.0), (0.5, 5.0), (0.5, 20.0), (1.0, 20.0), (1.0, -20.0), (1.6, -20.0), (1.6, 0.0), (STOP, 0.0)]
F_JUMPS = [0.5, 1.0, 1.6]


def force_signal(rows=F_ROWS):
    return np.array(rows, dtype=[("time", float), ("F", float)])


def run_cs(plant_fmu, start=SCENARIO, stop=STOP, rows=F_ROWS):
    return fmpy.simulate_fmu(str(plant_fmu), fmi_type="CoSimulation", stop_time=stop, step_size=CS_STEP,
                             output_interval=CS_STEP, input=force_signal(rows), start_values=start, output=OUTPUTS)


def run_me(plant_fmu, solver, start=SCENARIO, stop=STOP, h=None, rows=F_ROWS, record_events=False):
    kw = dict(relative_tolerance=1e-10, output_interval=CS_STEP) if solver == "CVode" \
        else dict(step_size=h, output_interval=h)  # fmpy's Euler steps at the output interval
    return fmpy.simulate_fmu(str(plant_fmu), fmi_type="ModelExchange", solver=solver, stop_time=stop,
                             input=force_signal(rows), start_values=start, output=OUTPUTS,
                             record_events=record_events, **kw)


def stuck_sequence(result):
    """The run lengths of cart_stuck, as a list of its values (True, False, True, ...)."""
    s = list(result["cart_stuck"])
    return [v for i, v in enumerate(s) if i == 0 or v != s[i - 1]]


def deviation(me, cs, name):
    """Largest |ME - CS| of a continuous output on the CS grid (ME rows at events repeat a
    time; the states are continuous there, so interpolation is exact at grid points)."""
    return float(np.max(np.abs(np.interp(cs["time"], me["time"], me[name]) - cs[name])))


@pytest.fixture(scope="module")
def cs_run(plant_fmu):
    return run_cs(plant_fmu)


def test_validate_fmu_finds_no_problem_and_both_interfaces_share_one_identifier(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []
    md = fmpy.read_model_description(str(plant_fmu))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "IPC_Plant"
    assert md.numberOfEventIndicators == 4
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == ["x", "x_dot", "theta", "theta_dot"]


def test_the_scenario_covers_rest_breakaway_reversal_and_a_second_stick(cs_run):
    assert stuck_sequence(cs_run) == [True, False, True]
    v = cs_run["x_dot"]
    assert v.max() > 0.1 and v.min() < -0.1, "the cart reverses"
    assert np.ptp(cs_run["theta"]) > 0.1, "the pendulum swings"


@pytest.mark.parametrize("extra", [{}, {"cart_stribeck_friction": 3.0, "cart_stribeck_velocity": 0.05}],
                         ids=["paper", "paper+stribeck"])
def test_cvode_model_exchange_matches_co_simulation(plant_fmu, cs_run, extra):
    """With Stribeck friction the cart sticks while the holding force is below the static
    level F_k + F_s, which the stick-to-slip indicator uses."""
    start = dict(SCENARIO, **extra)
    cs = run_cs(plant_fmu, start=start) if extra else cs_run
    me = run_me(plant_fmu, "CVode", start=start)
    for name in ("x", "theta"):
        d = deviation(me, cs, name)
        assert d < 1e-6, f"|d{name}| = {d:.3e}"
    assert stuck_sequence(me) == stuck_sequence(cs) == [True, False, True]


def test_euler_model_exchange_converges_at_first_order(plant_fmu, cs_run):
    errors = {}
    for h in (1e-4, 5e-5):
        me = run_me(plant_fmu, "Euler", h=h, record_events=True)
        assert stuck_sequence(me) == stuck_sequence(cs_run), f"h = {h}"
        errors[h] = {name: deviation(me, cs_run, name) for name in ("x", "theta")}
        # Events other than the jumps of F: at most two per physical transition (the
        # reversal and the second stick; a master may fire once more on the indicator that
        # was reset to zero).
        t = me["time"]
        event_times = t[1:][np.diff(t) == 0]
        state_events = [e for e in event_times if not any(abs(e - j) < 1e-9 for j in F_JUMPS)]
        assert len(state_events) <= 4, f"h = {h}: state events at {state_events}"
    for name in ("x", "theta"):
        coarse, fine = errors[1e-4][name], errors[5e-5][name]
        assert coarse < 1e-2, f"{name}: {coarse:.3e} at h = 1e-4"
        # Halving h halves the error of a first-order method (a margin for the O(h^2) part).
        assert 1.6 < coarse / fine < 2.4, f"{name}: {coarse:.3e} at h = 1e-4, {fine:.3e} at 5e-5"


@pytest.mark.parametrize("solver", ["CVode", "Euler"])
def test_a_cart_held_for_ten_seconds_stays_bitwise_still(plant_fmu, solver):
    rows = [(0.0, 4.0), (10.0, 4.0)]
    me = run_me(plant_fmu, solver, stop=10.0, h=1e-4, rows=rows)
    assert np.all(me["cart_stuck"])
    assert np.all(me["x_dot"] == 0.0), f"x_dot leaves 0: {me['x_dot'][me['x_dot'] != 0.0][:5]}"
    assert np.all(me["x"] == me["x"][0]), "the stuck cart's position changes"
    assert np.ptp(me["theta"]) > 0.1, "the pendulum swings over the stuck cart"


def test_end_stops_end_the_zeno_sequence_and_agree_with_co_simulation(plant_fmu):
    start = {"friction_model": 0, "theta0": 3.1, "end_stops": True, "rail_half_length": 0.2,
             "end_stop_restitution": 0.5, "cart_coulomb_friction": 1.0}
    rows = [(0.0, 8.0), (2.0, 8.0)]
    cs = run_cs(plant_fmu, start=start, stop=2.0, rows=rows)
    me = run_me(plant_fmu, "CVode", start=start, stop=2.0, rows=rows, record_events=True)
    t = me["time"]
    events = int(np.sum(np.diff(t) == 0))
    # Bounces shrink by the restitution: the sequence ends after some tens of impacts, two
    # events each at most (impact, velocity zero), not thousands of touches of zero.
    assert events < 100, f"{events} events"
    assert cs["x"][-1] == pytest.approx(0.2) and cs["cart_stuck"][-1]
    assert me["x"][-1] == pytest.approx(cs["x"][-1], abs=1e-9)
    assert me["cart_stuck"][-1], "the bounces end with the cart resting on the stop"
    assert deviation(me, cs, "theta") < 1e-6


def _me_instance(plant_fmu, tmp_path, name):
    unzipdir = fmpy.extract(str(plant_fmu), str(tmp_path / name))
    md = fmpy.read_model_description(unzipdir)
    fmu = FMU2Model(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="IPC_Plant", instanceName=name)
    fmu.instantiate(callbacks=make_callbacks())
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.parametrize("name,value", [("input_delay", 0.01), ("actuator_time_constant", 0.02),
                                        ("x_noise_std", 1e-3), ("theta_resolution", 1e-3)])
def test_model_exchange_refuses_what_it_cannot_compute_exactly_naming_the_parameter(plant_fmu, tmp_path, name, value):
    instance = f"me_refuse_{name}"
    fmu, vr = _me_instance(plant_fmu, tmp_path, instance)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr[name]], [value])
        with pytest.raises(Exception):
            fmu.exitInitializationMode()
        logs = LOGS_BY_INSTANCE[instance]
        assert any(name in r.message and "Model Exchange" in r.message for r in logs), format_logs(logs)
    finally:
        fmu.freeInstance()


def test_do_step_on_a_model_exchange_instance_is_refused_with_a_logged_error(plant_fmu, tmp_path):
    instance = "me_do_step"
    fmu, _ = _me_instance(plant_fmu, tmp_path, instance)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        do_step = fmu.dll.fmi2DoStep  # FMU2Model declares no co-simulation function
        do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        do_step.restype = ctypes.c_uint
        status = do_step(fmu.component, 0.0, 1e-3, 1)
        assert status == 3
        logs = LOGS_BY_INSTANCE[instance]
        assert any("fmi2DoStep" in r.message and "CoSimulation" in r.message for r in logs), format_logs(logs)
    finally:
        fmu.freeInstance()


def test_the_controller_in_model_exchange_is_a_sampled_data_block(plant_fmu):
    """IPC_Controller beside it: valid, and under fmpy's CVode its F changes only at the time
    events every sample_period (held in between while the inputs move)."""
    controller = plant_fmu.parent / "IPC_Controller.fmu"
    assert validate_fmu(str(controller)) == []
    period = 2e-3
    t = np.arange(0.0, 0.2 + 1e-12, 2.5e-4)
    rows = [(ti, 0.02 * np.sin(5 * ti), 0.1 * np.cos(5 * ti), 0.05 * np.sin(7 * ti), 0.35 * np.cos(7 * ti)) for ti in t]
    signal = np.array(rows, dtype=[("time", float), ("x", float), ("x_dot", float), ("theta", float),
                                   ("theta_dot", float)])
    me = fmpy.simulate_fmu(str(controller), fmi_type="ModelExchange", solver="CVode", stop_time=0.2,
                           output_interval=2.5e-4, input=signal, start_values={"sample_period": period},
                           output=["F"])
    time, force = me["time"], me["F"]
    changes = time[1:][np.diff(force) != 0.0]
    assert len(changes) > 50, "the law acts on the moving inputs"
    off_sample = [c for c in changes if abs(c / period - round(c / period)) > 1e-6]
    assert off_sample == [], f"F changed between samples at {off_sample[:5]}"
