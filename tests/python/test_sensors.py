"""Sensor model: paper noise, Gaussian noise, quantisation of x_meas / theta_meas."""

import math

import numpy as np
import pytest

from conftest import same_bits


def paper_noise(t, a):
    """a (sin 30t + sin 50t + sin 70t), written out here from the brief."""
    return a * (np.sin(30.0 * t) + np.sin(50.0 * t) + np.sin(70.0 * t))


def test_paper_noise_on_x_meas(new_instance):
    inst = new_instance()
    inst.initialize({"theta0": 0.1, "x_noise_amplitude": 0.003})
    traj = inst.run(0.8, 1e-3)
    err = np.abs((traj.x_meas - traj.x) - paper_noise(traj.t, 0.003))
    k = int(np.argmax(err))
    assert err[k] < 1e-12, (f"x_meas - x - noise = {err[k]:.3e} at t={traj.t[k]:.3f} "
                            f"(x_meas-x={traj.x_meas[k] - traj.x[k]!r}, "
                            f"noise={paper_noise(traj.t[k], 0.003)!r})")
    assert np.array_equal(traj.theta_meas, traj.theta), "theta_meas must be ideal here"
    assert np.abs(traj.x_meas - traj.x).max() > 0.005  # the noise is really there


@pytest.mark.parametrize("name,res", [("x", 0.001), ("theta", 0.01)])
def test_quantisation(new_instance, name, res):
    inst = new_instance()
    inst.initialize({"theta0": 0.1, f"{name}_resolution": res})
    traj = inst.run(0.8, 1e-3)
    true, meas = traj[name], traj[f"{name}_meas"]
    multiple = np.abs(meas - np.round(meas / res) * res)
    assert multiple.max() < 1e-12, f"{name}_meas not a multiple of {res}: off by {multiple.max():.3e}"
    nearest = np.abs(meas - np.round(true / res) * res)
    assert nearest.max() < 1e-12, f"{name}_meas is not the nearest multiple of {res} to {name}"
    assert np.abs(meas - true).max() <= res / 2 + 1e-12
    assert len(np.unique(np.round(meas / res))) > 10  # the run crosses many levels
    other = "theta" if name == "x" else "x"
    assert np.array_equal(traj[f"{other}_meas"], traj[other])


def _gauss_run(new_instance, seed, n_seconds=2.0):
    inst = new_instance()
    # upright at rest with F = 0: x = theta = 0 exactly, so x_meas / theta_meas are pure noise
    inst.initialize({"x_noise_std": 0.002, "theta_noise_std": 0.001, "noise_seed": seed})
    return inst.run(n_seconds, 1e-3)


def test_gaussian_noise_statistics(new_instance):
    traj = _gauss_run(new_instance, seed=42)
    assert np.all(traj.x == 0.0) and np.all(traj.theta == 0.0)
    for name, sigma in (("x_meas", 0.002), ("theta_meas", 0.001)):
        e = traj[name][1:]
        n = len(e)
        assert abs(e.mean()) < 5 * sigma / math.sqrt(n), f"{name}: mean {e.mean():.3e}"
        assert 0.85 * sigma < e.std() < 1.15 * sigma, f"{name}: std {e.std():.3e}, expected {sigma}"
        within1 = np.mean(np.abs(e) < sigma)
        within2 = np.mean(np.abs(e) < 2 * sigma)
        assert abs(within1 - 0.6827) < 0.05, f"{name}: {within1:.3f} within 1 sigma (Gaussian: 0.683)"
        assert abs(within2 - 0.9545) < 0.025, f"{name}: {within2:.3f} within 2 sigma (Gaussian: 0.954)"
        r1 = np.corrcoef(e[:-1], e[1:])[0, 1]
        assert abs(r1) < 0.2, f"{name}: lag-1 autocorrelation {r1:.3f}"
        assert len(np.unique(e)) > 0.99 * n
    rxy = np.corrcoef(traj.x_meas[1:], traj.theta_meas[1:])[0, 1]
    assert abs(rxy) < 0.2, f"x and theta noise correlated: {rxy:.3f}"


def test_gaussian_noise_deterministic_given_seed(new_instance):
    a = _gauss_run(new_instance, seed=7, n_seconds=0.5)
    b = _gauss_run(new_instance, seed=7, n_seconds=0.5)
    c = _gauss_run(new_instance, seed=8, n_seconds=0.5)
    assert same_bits(a.x_meas, b.x_meas) and same_bits(a.theta_meas, b.theta_meas)
    assert np.mean(a.x_meas[1:] != c.x_meas[1:]) > 0.99, "a different seed must give different noise"
    assert np.mean(a.theta_meas[1:] != c.theta_meas[1:]) > 0.99
