"""Rail friction (paper model: Fs(x) = F0 + a cos(kx) + b sin(kx)) with stiction."""


import numpy as np
import pytest

import reference as R
from conftest import assert_matches

F0, A, B, K = 11.1216, -2.8256, -2.57, 32.34
PAPER = R.FRICTION_PAPER
X0_VALUES = [0.0, 0.05, -0.3]


def Fs(x):
    """Friction level computed here from the brief's formula (not from reference.py)."""
    x = np.asarray(x, dtype=float)
    return F0 + A * np.cos(K * x) + B * np.sin(K * x)


@pytest.mark.parametrize("x0", X0_VALUES)
def test_static_friction_holds_5N(new_instance, x0):
    inst = new_instance()
    inst.initialize({"friction_model": PAPER, "x0": x0, "theta0": 0.0, "F": 5.0})
    traj = inst.run(2.0, 1e-2, force=5.0)
    assert Fs(x0) > 5.0  # precondition of the scenario
    dx = np.abs(traj.x - x0)
    assert dx.max() < 1e-12, f"cart crept by {dx.max():.3e} m"
    assert np.all(traj.x_dot == 0.0), f"x_dot not exactly 0: max |x_dot| {np.abs(traj.x_dot).max():.3e}"
    assert traj.cart_stuck.all(), f"cart_stuck false at t={traj.t[~traj.cart_stuck][:5]}"
    tv = np.abs(np.diff(traj.F_friction)).sum()
    assert np.all(traj.F_friction == -5.0), (
        f"F_friction not exactly -5: range [{traj.F_friction.min()!r}, {traj.F_friction.max()!r}], "
        f"total variation {tv:.3e}")
    assert tv == 0.0
    assert np.abs(traj.theta).max() < 1e-12 and np.abs(traj.theta_dot).max() < 1e-12


@pytest.mark.parametrize("x0", X0_VALUES)
def test_static_friction_holds_negative_push(new_instance, x0):
    inst = new_instance()
    inst.initialize({"friction_model": PAPER, "x0": x0, "F": -6.5})
    traj = inst.run(1.0, 1e-2, force=-6.5)
    assert np.all(traj.x == x0) and np.all(traj.x_dot == 0.0) and traj.cart_stuck.all()
    assert np.all(traj.F_friction == 6.5), (traj.F_friction.min(), traj.F_friction.max())


@pytest.mark.parametrize("x0", X0_VALUES)
def test_sliding_friction_20N(new_instance, x0):
    inst = new_instance()
    inst.initialize({"friction_model": PAPER, "x0": x0, "F": 20.0})
    traj = inst.run(2.0, 1e-2, force=20.0)
    assert traj.x[-1] - x0 > 1.0, f"cart moved only {traj.x[-1] - x0:.4f} m"
    assert np.all(traj.x_dot[1:] > 0.0), f"x_dot <= 0 at t={traj.t[1:][traj.x_dot[1:] <= 0][:5]}"
    assert not traj.cart_stuck[1:].any()
    sliding = (~traj.cart_stuck) & (traj.x_dot != 0.0)
    assert sliding.sum() >= len(traj.t) - 1
    err = np.abs(np.abs(traj.F_friction[sliding]) - Fs(traj.x[sliding]))
    k = int(np.argmax(err))
    assert err[k] < 1e-9, (f"|F_friction| - Fs(x) = {err[k]:.3e} at t={traj.t[sliding][k]:.3f} "
                           f"(F_friction={traj.F_friction[sliding][k]!r}, Fs={Fs(traj.x[sliding][k])!r})")
    assert np.all(traj.F_friction[sliding] < 0.0), "friction must oppose the (positive) velocity"
    ref = R.simulate(R.Params(friction_model=PAPER, x0=x0), traj.t, 20.0)
    assert_matches(traj, ref, 1e-6, what=f"sliding at 20 N from x0={x0}")


def test_sliding_with_viscous_and_coulomb_parts(new_instance):
    params = dict(friction_model=PAPER, cart_viscous_friction=1.5, cart_coulomb_friction=0.7,
                  x0=0.05)
    inst = new_instance()
    inst.initialize(dict(params, F=25.0))
    traj = inst.run(1.0, 1e-2, force=25.0)
    sl = (~traj.cart_stuck) & (traj.x_dot != 0.0)
    assert sl.sum() >= len(traj.t) - 1
    expected = -(Fs(traj.x[sl]) + 0.7) - 1.5 * traj.x_dot[sl]
    err = np.abs(traj.F_friction[sl] - expected)
    assert err.max() < 1e-9, err.max()
    ref = R.simulate(R.Params(**params), traj.t, 25.0)
    assert_matches(traj, ref, 1e-6, what="paper + coulomb + viscous")


def test_constant_coulomb_friction_without_paper_model(new_instance):
    """friction_model = none with cart_coulomb_friction = 3 N: 2 N does not
    move the cart, 4 N does, against a 3 N rail force."""
    held = new_instance()
    held.initialize(dict(cart_coulomb_friction=3.0, F=2.0))
    t1 = held.run(0.5, 1e-2, force=2.0)
    assert np.all(t1.x == 0.0) and np.all(t1.x_dot == 0.0) and t1.cart_stuck.all()
    assert np.all(t1.F_friction == -2.0)
    moving = new_instance()
    moving.initialize(dict(cart_coulomb_friction=3.0, F=4.0))
    t2 = moving.run(0.5, 1e-2, force=4.0)
    assert np.all(t2.x_dot[1:] > 0) and not t2.cart_stuck[1:].any()
    assert np.abs(t2.F_friction[1:] + 3.0).max() < 1e-9
    ref = R.simulate(R.Params(cart_coulomb_friction=3.0), t2.t, 4.0)
    assert_matches(t2, ref, 1e-6, what="constant Coulomb friction")


@pytest.mark.parametrize("h", [1e-2, 1e-3], ids=["h=10ms", "h=1ms"])
def test_stick_slip_push_and_release(new_instance, h):
    """20 N for 0.3 s, then 0: the cart decelerates, stops and stays stopped.
    gravity = 0 so that the pendulum cannot tear the cart loose again."""
    params = dict(friction_model=PAPER, gravity=0.0)
    inst = new_instance()
    inst.initialize(dict(params, F=20.0))
    force = lambda t: 20.0 if t < 0.3 - 1e-9 else 0.0
    traj = inst.run(1.5, h, force=force)
    ref = R.simulate(R.Params(**params), traj.t, traj.forces)
    stops = [t for t, kind, _ in ref["events"] if kind == "stop"]
    assert len(stops) == 1 and 0.4 < stops[0] < 1.2, ref["events"]
    t_stop = stops[0]

    moving = (traj.t > 0) & (traj.t < t_stop - 1e-6)
    assert np.all(traj.x_dot[moving] > 0) and not traj.cart_stuck[moving].any()
    after = traj.t > t_stop + 1e-6
    assert after.sum() > 10
    assert np.all(traj.x_dot[after] == 0.0), f"x_dot after stop: {traj.x_dot[after][:5]}"
    assert traj.cart_stuck[after].all(), f"cart_stuck false at t={traj.t[after][~traj.cart_stuck[after]][:5]}"
    assert np.all(traj.x[after] == traj.x[after][0]), "cart creeps after stopping"
    assert np.all(np.abs(traj.F_friction[after]) <= Fs(traj.x[after]))
    # while decelerating after release, the rail force is the full level
    decel = moving & (traj.t > 0.3 + 1e-9)
    assert np.abs(traj.F_friction[decel] + Fs(traj.x[decel])).max() < 1e-9
    assert_matches(traj, ref, 1e-6, what=f"stick-slip, h={h}")
    # static force while stuck (pendulum spinning freely with g = 0)
    assert np.abs(traj.F_friction[after] - ref["F_friction"][after]).max() < 1e-6


def test_push_and_release_with_falling_pendulum(new_instance):
    """Default gravity: the falling pendulum breaks the cart loose and stops
    it several times; the whole hybrid trajectory follows the reference."""
    params = dict(friction_model=PAPER)
    inst = new_instance()
    inst.initialize(dict(params, F=20.0))
    force = lambda t: 20.0 if t < 0.3 - 1e-9 else 0.0
    traj = inst.run(2.0, 1e-2, force=force)
    ref = R.simulate(R.Params(**params), traj.t, traj.forces)
    assert sum(kind == "stop" for _, kind, _ in ref["events"]) >= 2, ref["events"]
    assert_matches(traj, ref, 1e-6, what="stick-slip with falling pendulum")
    assert np.array_equal(traj.cart_stuck, ref["cart_stuck"]), (
        "cart_stuck differs at t=" + str(traj.t[traj.cart_stuck != ref["cart_stuck"]]))
    stuck = traj.cart_stuck
    assert np.all(traj.x_dot[stuck] == 0.0)
    assert np.abs(traj.F_friction - ref["F_friction"]).max() < 1e-6
