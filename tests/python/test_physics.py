"""Frictionless dynamics against the independent reference (reference.py)."""

import math

import numpy as np
import pytest

import reference as R
from conftest import assert_matches

TOL = 1e-6


@pytest.mark.parametrize("h", [1e-3, 1e-2], ids=["h=1ms", "h=10ms"])
def test_free_fall_matches_reference(new_instance, h):
    inst = new_instance()
    inst.initialize({"theta0": 0.1})
    traj = inst.run(0.8, h, force=0.0)
    ref = R.simulate_eq3(R.Params(theta0=0.1), traj.t, 0.0)
    assert_matches(traj, ref, TOL, what=f"free fall, h={h}")
    # no friction: the rail transmits no force and the cart is never stuck
    assert np.all(traj.F_friction == 0.0), traj.F_friction[traj.F_friction != 0][:5]
    assert not traj.cart_stuck.any()
    # ideal sensors by default
    assert np.array_equal(traj.x_meas, traj.x)
    assert np.array_equal(traj.theta_meas, traj.theta)


def test_free_fall_conserves_energy(new_instance):
    p = R.Params(theta0=0.1)
    inst = new_instance()
    inst.initialize({"theta0": 0.1})
    traj = inst.run(0.8, 1e-3)
    E = R.energy(p, traj.x_dot, traj.theta, traj.theta_dot)
    E0 = p.pendulum_mass * p.gravity * p.pendulum_length * math.cos(0.1)
    rel = np.abs(E - E0) / abs(E0)
    k = int(np.argmax(rel))
    assert rel[k] < 1e-6, f"energy drift {rel[k]:.3e} (relative) at t={traj.t[k]:.3f}"
    # the run really exercises the nonlinear range
    assert np.abs(traj.theta).max() > math.pi / 2


def test_free_fall_conserves_horizontal_momentum(new_instance):
    p = R.Params(theta0=0.1)
    inst = new_instance()
    inst.initialize({"theta0": 0.1})
    traj = inst.run(0.8, 1e-2)
    P = R.horizontal_momentum(p, traj.x_dot, traj.theta, traj.theta_dot)
    assert np.abs(P).max() < 1e-6, f"max |momentum| {np.abs(P).max():.3e} kg m/s"


def test_parameters_initial_state_and_zoh_force(new_instance):
    """Non-default masses/length/gravity and all four initial conditions, set
    right after instantiate (before setupExperiment), with a force that
    changes every 10 ms step (zero-order hold)."""
    params = dict(cart_mass=1.3, pendulum_mass=0.4, pendulum_length=0.5, gravity=9.7,
                  x0=0.1, x_dot0=0.2, theta0=0.2, theta_dot0=-0.3)
    inst = new_instance()
    inst.initialize(before_setup=params)
    for k, v in params.items():
        assert inst.get(k) == v, k
    force = lambda t: 3.0 * math.sin(7.0 * t) + (2.0 if t >= 0.25 else 0.0)
    traj = inst.run(0.6, 1e-2, force=force)
    ref = R.simulate_eq3(R.Params(**params), traj.t, traj.forces)
    assert_matches(traj, ref, TOL, what="parameters + ZOH force")
    # a first-order-hold (interpolating) FMU would be far off: make sure the
    # test can tell the difference
    t_fine = np.linspace(0, 0.6, 601)
    f_lin = np.interp(t_fine[:-1], traj.t[:-1], traj.forces)
    alt = R.simulate_eq3(R.Params(**params), t_fine, f_lin)
    assert np.abs(alt["x"][::10] - ref["x"]).max() > 100 * TOL


def test_parameters_in_initialization_mode(new_instance):
    params = dict(cart_mass=3.0, pendulum_mass=0.2, pendulum_length=0.25, theta0=-0.15)
    inst = new_instance()
    inst.initialize(params)
    traj = inst.run(0.5, 1e-2, force=1.5)
    ref = R.simulate_eq3(R.Params(**params), traj.t, 1.5)
    assert_matches(traj, ref, TOL, what="parameters set in initialization mode")


def test_viscous_friction_and_pivot_damping(new_instance):
    params = dict(theta0=0.1, cart_viscous_friction=0.8, pivot_damping=0.02)
    p = R.Params(**params)
    inst = new_instance()
    inst.initialize(params)
    traj = inst.run(1.5, 1e-2)
    ref = R.simulate(p, traj.t, 0.0)
    assert_matches(traj, ref, TOL, what="viscous + pivot damping")
    # the rail force is the viscous force only
    err = np.abs(traj.F_friction - (-0.8 * traj.x_dot))
    assert err.max() < 1e-9 * (1 + np.abs(traj.F_friction).max()), err.max()
    # with F = 0 the energy can only decrease
    E = R.energy(p, traj.x_dot, traj.theta, traj.theta_dot)
    assert np.all(np.diff(E) <= 1e-9), np.diff(E).max()
    assert E[-1] < E[0] - 1e-3


def test_end_stops_limit_travel(new_instance):
    """end_stops = true keeps |x| <= rail_half_length; without them the same
    push takes the cart past the end of the rail."""
    common = dict(pendulum_mass=0.01, rail_half_length=0.5, end_stop_restitution=0.0)
    free = new_instance()
    free.initialize(common)
    t_free = free.run(1.5, 1e-2, force=10.0)
    assert t_free.x.max() > 1.0
    inst = new_instance()
    inst.initialize(dict(common, end_stops=True))
    traj = inst.run(1.5, 1e-2, force=10.0)
    assert np.all(np.abs(traj.x) <= 0.5 + 1e-9), traj.x.max()
    assert traj.x.max() > 0.5 - 1e-6, "the cart should reach the stop"
    at_stop = traj.x >= 0.5 - 1e-9
    # pushed against a perfectly plastic stop the cart rests there
    assert np.all(np.abs(traj.x_dot[at_stop]) < 1e-9), traj.x_dot[at_stop]
