"""The closed loop IPC_Plant <-> IPC_Controller, wired by hand in fmpy exactly as
ipc_sim::closed_loop does it (scheme "zero_delay" of conftest.ClosedLoop): at each
communication point read the plant's x_meas, x_dot, theta_meas, theta_dot, set
them as the controller's x, x_dot, theta, theta_dot, read F (direct
feedthrough), set it on the plant, then doStep both; 10 s in steps of 1 ms.

The case parameters are read from the parameter sets (.ssv) inside
target/fmu/IPC_ClosedLoop.ssp, the one copy of the case table the tests see;
the paper's defining values are checked against them below.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

# The paper's simulation study (section 5): four cases, two controllers.
PAPER_CASES = ["nominal", "noise", "friction", "length"]
ALGORITHMS = ["SMC", "AFSMC"]
PAPER_RUNS = [f"{c}_{a}" for c in PAPER_CASES for a in ALGORITHMS]
EXTRA_CASES = ["friction_compensated", "experiment"]

STOP, STEP = 10.0, 1e-3
LATE = 2.0                           # the last 2 s
SETTLED_THETA, SETTLED_X = 0.01, 0.02
# Runs that do not settle, with the band their late oscillation must stay in.
# SMC with the 0.5 m pendulum (controller designed for 0.3729 m) keeps oscillating.
OSCILLATING = {"length_SMC": (0.15, 0.1)}


def late(trace, name):
    mask = trace.t >= trace.t[-1] - LATE - 1e-9
    return np.abs(trace[name][mask]).max()


def test_paper_parameter_sets_are_the_papers(ssp_parameter_sets):
    """Table 2 of the paper as the .ssv files state it: initial state
    [0.7 m, 0, 8 deg, 0], and what each case changes."""
    sets = ssp_parameter_sets
    missing = [r for r in PAPER_RUNS if r not in sets]
    assert not missing, f"parameter sets missing from the SSP: {missing} (has {sorted(sets)})"
    for run in PAPER_RUNS:
        ps = sets[run]
        case, alg = run.rsplit("_", 1)
        plant = ps.for_component("plant")
        ctl = ps.for_component("controller")
        assert ps.get("controller", "algorithm").value == alg, run
        assert plant.get("x0") == 0.7, (run, plant)
        assert plant.get("theta0") == math.radians(8.0), (run, plant)
        assert plant.get("x_dot0", 0.0) == 0.0 and plant.get("theta_dot0", 0.0) == 0.0, run
        defining = {
            "nominal": {},
            "noise": {"x_noise_amplitude": 0.003},
            "friction": {"friction_model": ("paper", "FrictionModel")},
            "length": {"pendulum_length": 0.5},
        }[case]
        extra = {k: v for k, v in plant.items() if k not in ("x0", "theta0")}
        for name, want in defining.items():
            p = ps.get("plant", name)
            assert p is not None, f"{run}: plant.{name} is not set"
            if isinstance(want, tuple):
                assert (p.type, p.value, p.enumeration) == ("Enumeration", *want), (run, p)
            else:
                assert p.value == want, (run, p)
        assert set(extra) == set(defining), f"{run}: plant parameters {sorted(extra)}, expected {sorted(defining)}"
        # the controller keeps its design values (the 0.3729 m pendulum in the length case)
        assert set(ctl) == {"algorithm"}, f"{run}: controller parameters {sorted(ctl)}"


@pytest.mark.parametrize("run", PAPER_RUNS)
def test_paper_run_keeps_pendulum_up_and_settles(loop_runs, run):
    tr = loop_runs(run)
    n = int(round(STOP / STEP))
    assert len(tr.t) == n + 1 and tr.t[-1] == pytest.approx(STOP, abs=1e-12)
    for name in ("x", "theta", "x_dot", "theta_dot", "F"):
        assert np.all(np.isfinite(tr[name])), f"{run}: {name} is not finite"
    worst = np.abs(tr.theta).max()
    assert worst < math.pi / 2, f"{run}: the pendulum fell (max |theta| = {worst:.3f} rad)"
    assert not np.any(tr.status == 2), f"{run}: the controller went out of range"
    # the run starts from the paper's initial state and the controller acts
    assert tr.x[0] == 0.7 and tr.theta[0] == math.radians(8.0)
    assert abs(tr.F[0]) > 1.0, f"{run}: no initial control action (F(0) = {tr.F[0]})"

    th, x = late(tr, "theta"), late(tr, "x")
    settled = th < SETTLED_THETA and x < SETTLED_X
    if run in OSCILLATING:
        band_th, band_x = OSCILLATING[run]
        assert th < band_th and x < band_x, (
            f"{run}: late oscillation |theta| {th:.4f} rad, |x| {x:.4f} m exceeds the band "
            f"{band_th} rad / {band_x} m")
        assert not settled, (
            f"{run} now settles (late |theta| {th:.2e} rad, |x| {x:.2e} m): update OSCILLATING")
        # it is an oscillation, not a drift: theta keeps changing sign late in the run
        mask = tr.t >= tr.t[-1] - LATE - 1e-9
        crossings = np.count_nonzero(np.diff(np.sign(tr.theta[mask])) != 0)
        assert crossings >= 4, f"{run}: only {crossings} sign changes of theta in the last 2 s"
    else:
        assert settled, (
            f"{run}: not settled over the last {LATE} s: max |theta| {th:.3e} rad "
            f"(< {SETTLED_THETA}), max |x| {x:.3e} m (< {SETTLED_X})")


@pytest.mark.parametrize("run", [f"{c}_{a}" for c in EXTRA_CASES for a in ALGORITHMS])
def test_extra_runs_keep_pendulum_up(loop_runs, run):
    tr = loop_runs(run)
    worst = np.abs(tr.theta).max()
    assert worst < math.pi / 2 and not np.any(tr.status == 2), f"{run}: max |theta| {worst:.3f} rad"


def test_adaptive_controller_adapts_and_smc_does_not(loop_runs):
    smc, afsmc = loop_runs("nominal_SMC"), loop_runs("nominal_AFSMC")
    assert np.ptp(smc.Psi_hat) == 0.0, "SMC changed the AFSMC bound"
    assert np.ptp(afsmc.Psi_hat) > 1e-3, "AFSMC did not adapt Psi_hat"


def test_noise_reaches_the_controller_only_through_x_meas(loop_runs):
    """In the noise case the controller sees x_meas = x + 0.003 (sin 30t + sin 50t
    + sin 70t), the plant's true x is the state."""
    tr = loop_runs("noise_SMC")
    t = tr.t
    noise = 0.003 * (np.sin(30 * t) + np.sin(50 * t) + np.sin(70 * t))
    assert np.abs(tr.x_meas - tr.x - noise).max() < 1e-12
    nominal = loop_runs("nominal_SMC")
    assert np.array_equal(nominal.x_meas, nominal.x)


def test_length_case_changes_only_the_plant(loop_runs):
    """The 0.5 m pendulum is slower than the 0.3729 m one: the first swing differs
    from nominal although the controller is the same."""
    a, b = loop_runs("nominal_SMC"), loop_runs("length_SMC")
    assert a.F[0] == b.F[0], "same controller, same initial state: same initial force"
    assert a.theta[100] != b.theta[100]
