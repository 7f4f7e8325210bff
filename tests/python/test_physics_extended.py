"""The wider physics of issue 11 through the FMU: each check sets the new parameters by
fmi2SetReal and compares the trajectory with a closed form written here (the same physics
the library is checked against in ipc-physics/tests/physics_extended.rs)."""

import math

import numpy as np
import pytest

from conftest import FMI2_ERROR

CART_MASS, PEND_MASS, GRAV = 2.1, 0.65, 9.81
# A block: a pendulum of 1e-9 kg hanging straight down exerts no measurable force on the cart.
BLOCK = {"pendulum_mass": 1e-9, "theta0": math.pi}


def test_defaults_switch_every_new_effect_off(plant):
    starts = {n: plant.start(n) for n in (
        "pendulum_inertia", "cart_spring_stiffness", "cart_spring_rest_position",
        "cart_stribeck_friction", "cart_quadratic_drag", "pendulum_quadratic_drag",
        "cart_constant_force", "actuator_force_limit", "actuator_time_constant")}
    assert all(float(v) == 0.0 for v in starts.values()), starts
    assert float(plant.start("cart_stribeck_velocity")) == 0.01


def test_cart_spring_oscillates_at_sqrt_k_over_mass(new_instance):
    k, x_rest = 40.0, 0.1
    inst = new_instance()
    inst.initialize({**BLOCK, "cart_spring_stiffness": k, "cart_spring_rest_position": x_rest})
    traj = inst.run(3.0, 1e-2)
    omega = math.sqrt(k / (CART_MASS + 1e-9))
    want = x_rest - x_rest * np.cos(omega * traj.t)
    err = np.abs(traj.x - want).max()
    assert err < 1e-8, f"max |x - closed form| {err:.2e} m"


@pytest.mark.parametrize("inertia", [0.0, 0.004])
def test_physical_pendulum_swings_at_its_own_frequency(new_instance, inertia):
    """Small swings on a fixed cart: omega^2 = m g l / (J + m l^2); a uniform rod of 0.6 m
    (l = 0.3, J = m 0.36 / 12) swings slower than the point mass at 0.3 m."""
    l, amplitude = 0.3, 1e-3
    inst = new_instance()
    inst.initialize({"cart_fixed": True, "pendulum_length": l, "pendulum_inertia": inertia,
                     "theta0": math.pi + amplitude})
    traj = inst.run(4.0, 1e-2)
    omega = math.sqrt(PEND_MASS * GRAV * l / (inertia + PEND_MASS * l * l))
    want = math.pi + amplitude * np.cos(omega * traj.t)
    err = np.abs(traj.theta - want).max()
    # Linearisation error ~ amplitude * omega t * amplitude^2 / 16: ~1e-9 rad here.
    assert err < 2e-8, f"J = {inertia}: max |theta - closed form| {err:.2e} rad"


def test_force_limit_saturates_the_drive(new_instance):
    inst = new_instance()
    inst.initialize({**BLOCK, "actuator_force_limit": 5.0})
    traj = inst.run(1.0, 1e-2, force=1000.0)
    assert np.all(traj.F_drive[1:] == 5.0), traj.F_drive[:5]
    want = 5.0 * traj.t ** 2 / (2.0 * (CART_MASS + 1e-9))
    assert np.abs(traj.x - want).max() < 1e-9


def test_drive_lag_follows_a_step_of_f_with_its_time_constant(new_instance):
    """tau dF_drive/dt = F - F_drive from rest at 0: F_drive = F (1 - exp(-t/tau)), and the
    block moves by its double integral, x = F/M (t^2/2 - tau (t - tau (1 - exp(-t/tau))))."""
    tau, step = 0.05, 6.0
    inst = new_instance()
    inst.initialize({**BLOCK, "actuator_time_constant": tau})
    traj = inst.run(0.5, 1e-2, force=step)
    decay = np.exp(-traj.t / tau)
    err_f = np.abs(traj.F_drive - step * (1.0 - decay)).max()
    assert err_f < 1e-12, f"max |F_drive - closed form| {err_f:.2e} N"
    want_x = step / (CART_MASS + 1e-9) * (traj.t ** 2 / 2 - tau * (traj.t - tau * (1.0 - decay)))
    err_x = np.abs(traj.x - want_x).max()
    assert err_x < 1e-9, f"max |x - closed form| {err_x:.2e} m"
    # Half-way to the step after tau ln 2, not at once: the lag is there.
    assert abs(np.interp(tau * math.log(2.0), traj.t, traj.F_drive) - step / 2) < 0.1


def test_drive_lag_starts_at_rest_at_the_initial_command(new_instance):
    inst = new_instance()
    inst.initialize({**BLOCK, "actuator_time_constant": 0.05, "F": 4.0})
    traj = inst.run(0.3, 1e-2, force=4.0)
    assert np.all(traj.F_drive == 4.0), traj.F_drive[:5]
    want = 4.0 * traj.t ** 2 / (2.0 * (CART_MASS + 1e-9))
    assert np.abs(traj.x - want).max() < 1e-9


def test_stribeck_excess_holds_the_cart_that_coulomb_alone_lets_go(new_instance):
    held = new_instance()
    held.initialize({**BLOCK, "cart_coulomb_friction": 2.0, "cart_stribeck_friction": 1.5})
    traj = held.run(1.0, 1e-2, force=3.4)
    assert traj.cart_stuck[1:].all() and np.all(traj.x == 0.0)
    assert np.abs(traj.F_friction[1:] + 3.4).max() < 1e-12
    free = new_instance()
    free.initialize({**BLOCK, "cart_coulomb_friction": 2.0})
    traj = free.run(1.0, 1e-2, force=3.4)
    # (3.4 - 2) / M: the kinetic level only.
    want = 1.4 * traj.t ** 2 / (2.0 * (CART_MASS + 1e-9))
    assert np.abs(traj.x - want).max() < 1e-9


def test_open_bounds_are_refused_at_initialisation(new_instance, plant):
    # No inclusive FMI min for a value that must be > 0: the description says so instead.
    var = plant.var("cart_stribeck_velocity")
    assert var.min is None and "must be > 0 (checked at initialisation)" in var.description
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set({"cart_stribeck_velocity": 0.0})
    status = inst.raw("fmi2ExitInitializationMode")(inst.component)
    assert status == FMI2_ERROR
    assert any("cart_stribeck_velocity" in r.message for r in inst.error_logs()), inst.logs
