"""Self-checks of the independent reference model (no FMU involved).

If these fail, the FMU comparisons elsewhere are meaningless."""

import math

import numpy as np
import pytest

import reference as R


def test_eq3_equals_mass_matrix_form():
    p = R.Params(pivot_damping=0.0)
    rng = np.random.default_rng(1)
    for th, w, F in rng.uniform([-3, -20, -30], [3, 20, 30], size=(200, 3)):
        a = R.eq3_accelerations(p, th, w, F)
        b = R.mass_matrix_accelerations(p, th, w, F)
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12)


def test_eq3_satisfies_lagrange_equations():
    p = R.Params()
    M, m, L, g = p.cart_mass, p.pendulum_mass, p.pendulum_length, p.gravity
    for th, w, F in [(0.1, 0.0, 0.0), (1.2, -3.0, 7.0), (-2.5, 9.0, -4.0)]:
        xdd, thdd = R.eq3_accelerations(p, th, w, F)
        r1 = (M + m) * xdd + m * L * math.cos(th) * thdd - m * L * w**2 * math.sin(th) - F
        r2 = m * L * math.cos(th) * xdd + m * L**2 * thdd - m * g * L * math.sin(th)
        assert abs(r1) < 1e-12 and abs(r2) < 1e-12


def test_reference_conserves_energy_and_momentum():
    p = R.Params(theta0=0.1)
    t = np.linspace(0.0, 0.8, 81)
    r = R.simulate_eq3(p, t, 0.0)
    E = R.energy(p, r["x_dot"], r["theta"], r["theta_dot"])
    assert np.abs(E / E[0] - 1).max() < 1e-9
    P = R.horizontal_momentum(p, r["x_dot"], r["theta"], r["theta_dot"])
    assert np.abs(P).max() < 1e-9
    # the scenario is strongly nonlinear (the pendulum falls past horizontal)
    assert np.abs(r["theta"]).max() > math.pi / 2


def test_hybrid_reference_without_friction_equals_eq3():
    p = R.Params(theta0=0.1)
    t = np.linspace(0.0, 0.8, 81)
    F = 3.0 * np.sin(7.0 * t[:-1])
    a = R.simulate_eq3(p, t, F)
    b = R.simulate(p, t, F)
    for k in ("x", "x_dot", "theta", "theta_dot"):
        assert np.abs(a[k] - b[k]).max() < 1e-10


def test_hybrid_reference_stiction_logic():
    p = R.Params(friction_model=R.FRICTION_PAPER)
    t = np.linspace(0.0, 1.0, 101)
    stuck = R.simulate(p, t, 5.0)
    assert stuck["cart_stuck"].all() and np.all(stuck["F_friction"] == -5.0)
    assert np.all(stuck["x"] == 0.0)
    slide = R.simulate(p, t, 20.0)
    assert not slide["cart_stuck"][1:].any() and slide["x"][-1] > 1.0
    # a tighter tolerance changes the hybrid result by far less than the test tolerances
    F = np.where(t[:-1] < 0.3 - 1e-9, 20.0, 0.0)
    a = R.simulate(p, t, F)
    b = R.simulate(p, t, F, rtol=1e-10, atol=1e-10)
    for k in ("x", "x_dot", "theta", "theta_dot"):
        assert np.abs(a[k] - b[k]).max() < 1e-7
    assert any(kind == "stop" for _, kind, _ in a["events"])


def test_friction_level_formula():
    p = R.Params(friction_model=R.FRICTION_PAPER, cart_coulomb_friction=0.5)
    x = 0.123
    expected = 11.1216 - 2.8256 * math.cos(32.34 * x) - 2.57 * math.sin(32.34 * x) + 0.5
    assert R.friction_level(p, x) == pytest.approx(expected, rel=1e-15)
    # the paper level is positive everywhere and lies between 7.30 N and 14.95 N
    xs = np.linspace(-1, 1, 10001)
    lv = R.paper_level(p, xs)
    assert 7.29 < lv.min() and lv.max() < 14.95
