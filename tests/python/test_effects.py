"""The optional physical effects of the plant (off by default), each against an independent
expectation: a run without the effect, a closed form, or a scipy integration."""

import math

import numpy as np
from scipy.integrate import solve_ivp

G, L, M_PEND = 9.81, 0.3729, 0.65


def run(new_instance, params, t_end, h, force):
    inst = new_instance()
    inst.initialize(params)
    return inst.run(t_end, h, force=force)


def test_theta_sensor_offset_shifts_theta_meas_only(new_instance):
    tr = run(new_instance, {"theta0": 0.1, "theta_sensor_offset": 0.02}, 0.3, 1e-3, 0.0)
    ref = run(new_instance, {"theta0": 0.1}, 0.3, 1e-3, 0.0)
    assert np.array_equal(tr.theta, ref.theta)
    assert np.max(np.abs(tr.theta_meas - tr.theta - 0.02)) < 1e-15


def test_actuator_gain_and_deadzone_scale_the_force(new_instance):
    force = lambda t: 10.0 * math.sin(7.0 * t)
    gained = run(new_instance, {"theta0": 0.05, "actuator_gain": 0.5}, 0.5, 1e-3, force)
    half = run(new_instance, {"theta0": 0.05}, 0.5, 1e-3, lambda t: 0.5 * force(t))
    assert np.max(np.abs(gained.x - half.x)) < 1e-12
    dead = run(new_instance, {"theta0": 0.05, "actuator_deadzone": 3.0}, 0.5, 1e-3, force)
    beyond = lambda t: math.copysign(max(abs(force(t)) - 3.0, 0.0), force(t))
    shrunk = run(new_instance, {"theta0": 0.05}, 0.5, 1e-3, beyond)
    assert np.max(np.abs(dead.x - shrunk.x)) < 1e-12
    assert np.max(np.abs(dead.F_drive[1:] - np.array([beyond(t) for t in dead.t[:-1]]))) < 1e-12


def test_input_delay_shifts_the_response(new_instance):
    h, d = 1e-3, 10  # delay of 10 communication steps
    force = lambda t: 8.0 * math.cos(5.0 * t)
    delayed = run(new_instance, {"theta0": 0.0, "input_delay": d * h}, 0.5, h, force)
    assert np.all(delayed.x[: d + 1] == 0.0), "nothing moves before the first command arrives"
    # Same response, commands shifted by the delay (the no-delay run starts at rest too).
    shifted = run(new_instance, {"theta0": 0.0}, 0.5 - d * h, h, force)
    assert np.max(np.abs(delayed.x[d:] - shifted.x)) < 1e-9
    assert np.max(np.abs(delayed.theta[d:] - shifted.theta)) < 1e-9


def test_fixed_cart_is_a_fixed_pivot_pendulum(new_instance):
    tr = run(new_instance, {"theta0": 0.1, "cart_fixed": True}, 1.0, 1e-3, 50.0)
    assert np.all(tr.x == 0.0) and np.all(tr.x_dot == 0.0)
    sol = solve_ivp(lambda t, y: [y[1], G / L * math.sin(y[0])], (0, 1.0), [0.1, 0.0],
                    t_eval=tr.t, method="DOP853", rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(tr.theta - sol.y[0])) < 1e-6


def test_pivot_coulomb_friction_decays_linearly(new_instance):
    """Hanging pendulum on a fixed cart with dry pivot friction tau: for small swings the
    amplitude drops by 4 tau / (m g L) per period (energy lost = tau * angle swept)."""
    tau = 0.002
    amp0 = 0.2
    tr = run(new_instance, {"theta0": math.pi - amp0, "cart_fixed": True, "pivot_coulomb_friction": tau},
             6.0, 1e-3, 0.0)
    dev = tr.theta - math.pi
    # amplitude at each turning point (theta_dot changes sign)
    turns = np.where(np.sign(tr.theta_dot[1:]) != np.sign(tr.theta_dot[:-1]))[0]
    amps = np.abs(dev[turns])
    per_half_period = 2 * tau / (M_PEND * G * L)
    drops = -np.diff(amps)
    assert len(drops) >= 6
    assert np.all(np.abs(drops - per_half_period) < 0.1 * per_half_period), (drops, per_half_period)
    E = 0.5 * M_PEND * L**2 * tr.theta_dot**2 + M_PEND * G * L * np.cos(tr.theta)
    assert np.all(np.diff(E) <= 1e-12), "dry friction never adds energy"
