"""FMU state (get/set/serialize), multiple instances, reset."""

import ctypes

import numpy as np
import pytest


import reference as R
from conftest import (
    ALL_OUTPUTS,
    assert_error_logged,
    assert_fresh_instance_works,
    assert_trajectories_identical,
    expect_fmi_error,
    same_bits,
)

H = 1e-2
# one global grid, sliced, so that every run makes bit-identical doStep calls
T = np.arange(101) * H
T_A, T_B = T[:51], T[50:]  # 0 .. 0.5 and 0.5 .. 1.0
# friction with stick-slip, a falling pendulum and Gaussian noise: the state
# has to carry the mechanical state, the stick/slip mode and the noise generator
SCENARIO = dict(friction_model=R.FRICTION_PAPER, theta0=0.1, x_noise_std=0.001,
                theta_noise_std=0.0005, noise_seed=11, cart_viscous_friction=0.3)


def scenario_force(t):
    if t < 0.3 - 1e-9:
        return 20.0
    if t < 0.7 - 1e-9:
        return 0.0
    return -15.0


def start(new_instance, params=SCENARIO, **kw):
    inst = new_instance(**kw)
    inst.initialize(dict(params, F=scenario_force(0.0)))
    return inst


def test_get_set_state_bit_identical(new_instance):
    inst = start(new_instance)
    inst.run_grid(T_A, scenario_force)
    at_half = inst.outputs()
    state = inst.slave.getFMUstate()
    first = inst.run_grid(T_B, scenario_force)
    inst.slave.setFMUstate(state)
    assert inst.outputs() == at_half, "outputs not restored by setFMUstate"
    second = inst.run_grid(T_B, scenario_force)
    assert_trajectories_identical(first, second, "after setFMUstate")
    # the state can be set more than once
    inst.slave.setFMUstate(state)
    third = inst.run_grid(T_B, scenario_force)
    assert_trajectories_identical(first, third, "after a second setFMUstate")
    inst.slave.freeFMUstate(state)


def test_continuous_run_equals_run_with_get_state(new_instance):
    """Taking (and serializing) a state must not disturb the simulation."""
    a = start(new_instance)
    ta = a.run_grid(T, scenario_force)
    b = start(new_instance)
    tb1 = b.run_grid(T_A, scenario_force)
    s = b.slave.getFMUstate()
    b.slave.serializeFMUstate(s)
    tb2 = b.run_grid(T_B, scenario_force)
    n = len(T_A)
    for name in ALL_OUTPUTS:
        assert same_bits(ta[name][:n], tb1[name]), name
        assert same_bits(ta[name][n - 1:], tb2[name]), name
    b.slave.freeFMUstate(s)


def test_get_state_reuses_existing_state(new_instance):
    """fmi2GetFMUstate with *FMUstate != NULL overwrites that state."""
    inst = start(new_instance)
    inst.run_grid(T[:21], scenario_force)
    state = inst.slave.getFMUstate()
    inst.run_grid(T[20:51], scenario_force)
    at_half = inst.outputs()
    inst.slave.fmi2GetFMUstate(inst.component, ctypes.byref(state))
    first = inst.run_grid(T_B, scenario_force)
    inst.slave.setFMUstate(state)
    assert inst.outputs() == at_half
    second = inst.run_grid(T_B, scenario_force)
    assert_trajectories_identical(first, second, "reused FMU state")
    inst.slave.freeFMUstate(state)


def test_serialize_deserialize_same_and_fresh_instance(new_instance):
    inst = start(new_instance)
    inst.run_grid(T_A, scenario_force)
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    assert isinstance(blob, bytes) and len(blob) > 0
    assert inst.slave.serializeFMUstate(state) == blob, "serialization is not deterministic"
    first = inst.run_grid(T_B, scenario_force)

    restored = inst.slave.deSerializeFMUstate(blob)
    inst.slave.setFMUstate(restored)
    second = inst.run_grid(T_B, scenario_force)
    assert_trajectories_identical(first, second, "deserialized state, same instance")

    # a fresh instance initialised with *default* parameters: the state must
    # carry every parameter (friction model, noise settings, ...) too
    other = new_instance()
    other.initialize()
    s2 = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(s2)
    for name, value in SCENARIO.items():
        assert other.get(name) == value, f"parameter {name} not restored"
    third = other.run_grid(T_B, scenario_force)
    assert_trajectories_identical(first, third, "deserialized state, fresh instance")
    # and the state serializes back to the same byte string in the other instance
    assert other.slave.serializeFMUstate(s2) == blob
    for inst_, s in ((inst, state), (inst, restored), (other, s2)):
        inst_.slave.freeFMUstate(s)


def _corrupt(kind, blob):
    rng = np.random.default_rng(1234)
    if kind == "truncated_half":
        return blob[: len(blob) // 2]
    if kind == "truncated_by_one":
        return blob[:-1]
    if kind == "empty":
        return b""
    if kind == "header_overwritten":
        return bytes(b ^ 0xFF for b in blob[:8]) + blob[8:]
    if kind == "byte_flipped":
        i = len(blob) // 2
        return blob[:i] + bytes([blob[i] ^ 0x01]) + blob[i + 1:]
    if kind == "foreign":
        return rng.integers(0, 256, size=len(blob), dtype=np.uint8).tobytes()
    if kind == "extended":
        return blob + b"\0" * 16
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["truncated_half", "truncated_by_one", "empty",
                                  "header_overwritten", "byte_flipped", "foreign",
                                  "extended"])
def test_deserialize_rejects_bad_buffer(new_instance, plant, kind):
    inst = start(new_instance)
    inst.run_grid(T[:11], scenario_force)
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    bad = _corrupt(kind, blob)
    assert bad != blob
    n_logs = len(inst.logs)
    expect_fmi_error(inst.slave.deSerializeFMUstate, bad)
    assert_error_logged(inst, [r"checksum", r"truncat", r"corrupt", r"header", r"not a serialized",
                               r"length", r"size", r"invalid", r"mismatch"], since=n_logs,
                        what=f"fmi2DeSerializeFMUstate({kind})")
    inst.free()
    assert_fresh_instance_works(plant)


def _interleaved_params():
    a = dict(theta0=0.1)
    b = dict(theta0=-0.2, friction_model=R.FRICTION_PAPER, x_noise_std=0.001, noise_seed=3)
    return a, b


def test_two_instances_interleaved(new_instance):
    pa, pb = _interleaved_params()
    fb = lambda t: 20.0 if t < 0.3 - 1e-9 else 0.0

    solo_a = new_instance()
    solo_a.initialize(pa)
    ta = solo_a.run_grid(T, 0.0)
    solo_a.free()
    solo_b = new_instance()
    solo_b.initialize(dict(pb, F=20.0))
    tb = solo_b.run_grid(T, fb)
    solo_b.free()

    a = new_instance()
    b = new_instance()
    a.initialize(pa)
    b.initialize(dict(pb, F=20.0))
    # step them alternately, one communication step at a time
    segs_a, segs_b = [], []
    for k in range(len(T) - 1):
        segs_a.append(a.run_grid(T[k:k + 2], 0.0))
        segs_b.append(b.run_grid(T[k:k + 2], fb))
    for solo, segs, label in ((ta, segs_a, "A"), (tb, segs_b, "B")):
        for name in ALL_OUTPUTS:
            inter = np.concatenate([segs[0][name][:1]] + [s[name][1:] for s in segs])
            assert same_bits(inter, solo[name]), (
                f"instance {label}: {name} differs from its single-instance run at t="
                f"{T[np.nonzero(inter != solo[name])[0][:3]]}")
    # and the two instances really were different
    assert not np.array_equal(ta.theta, tb.theta)


def test_reset_returns_to_start_values(new_instance, plant):
    inst = start(new_instance)
    first = inst.run_grid(T[:81], scenario_force)
    inst.slave.setReal([plant.vr("F")], [7.0])
    inst.slave.reset()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    for name in SCENARIO:
        v = plant.var(name)
        if v.start is not None:
            exp = {"Real": float, "Integer": int, "Enumeration": int,
                   "Boolean": lambda s: s in ("true", "1")}[v.type](v.start)
            assert inst.get(name) == exp, f"{name} not back to its start value after reset"
    assert inst.get("F") == 0.0, "input F not back to its start value after reset"
    inst.set(dict(SCENARIO, F=scenario_force(0.0)))
    inst.slave.exitInitializationMode()
    inst.time = 0.0
    second = inst.run_grid(T[:81], scenario_force)
    assert_trajectories_identical(first, second, "after fmi2Reset")


def test_reset_then_defaults_gives_default_run(new_instance):
    inst = start(new_instance)
    inst.run_grid(T_A, scenario_force)
    inst.slave.reset()
    inst.initialize()
    after_reset = inst.run_grid(T_A, 0.0)
    fresh = new_instance()
    fresh.initialize()
    expected = fresh.run_grid(T_A, 0.0)
    assert_trajectories_identical(expected, after_reset, "default run after reset")
    assert np.all(after_reset.theta == 0.0) and np.all(after_reset.x == 0.0)
