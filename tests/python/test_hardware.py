"""IPC_Controller.fmu on its hardware back-ends, against the rig emulator.

fmpy runs ONLY the controller FMU, with ``io_backend = udp://127.0.0.1:PORT`` (or a
pseudo-terminal serial line) pointing at ``target/release/ipc rig``, started here as a
subprocess.  Checked:

* lockstep: the pendulum is balanced from 8 deg, and the trajectory (what the controller
  measured, estimated and commanded, and the emulator's true plant state) equals the all-FMI
  closed loop with the same estimator -- IPC_Plant + IPC_Controller in fmi mode, hand-wired,
  the same encoder quantisation, the controller's ``current`` through the drive gain
  K_t K_g / R_p into the plant's F -- to 1e-9 (it is in fact bit-identical);
* the same over a pseudo-terminal serial pair;
* every fault the emulator injects (corrupt frames of each kind, sequence gap and duplicate,
  time-outs, rig restart, rail / angle / limit switch, drive fault, e-stop), the rig process
  killed and restarted, a dead rig with io_discard_after: safe state (F = 0), counted, logged
  once, the master survives; recovery only through ``rearm``;
* real time for 2 s: deadline misses and lateness reported, the pacing within a tolerance this
  shared machine holds; a master that stalls once is reported and the schedule slips;
* back-ends that cannot be opened are refused at fmi2ExitInitializationMode with a message
  saying what failed and how to fix it; FMU state save is refused while a rig is attached and
  works in fmi mode with the estimator.

Every loop is bounded in steps, every wait in time, every emulator by --max-runtime.
"""

from __future__ import annotations

import math
import os
import re
import select
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import (FMI2_DISCARD, FMI2_ERROR, FMI2_OK, FMI2_WARNING, LOGS_BY_INSTANCE, REPO_ROOT,
                      expect_fmi_error, format_logs)

IPC = REPO_ROOT / "target" / "release" / "ipc"
H = 1e-3
X0, THETA0 = 0.7, math.radians(8.0)
# Rig defaults of the controller FMU (paper Table 3 and the default encoders).
R_P, K_T, K_G = 0.03184, 0.49, 5.0
X_CPR, THETA_CPR = 20000.0, 4096.0
NEWTON_PER_AMP = K_T * K_G / R_P          # the same expression, in the same order, as ipc-rig
X_RES = 2 * math.pi * R_P / X_CPR         # = TAU * R_p / counts, as ipc-rig computes it
THETA_RES = 2 * math.pi / THETA_CPR

# fault_code bits
TIMEOUT, CORRUPT, SEQUENCE, RIG_RESTART, RAIL, ANGLE, DRIVE, LINK_LOST = (1 << i for i in range(8))

USED = ["x_used", "x_dot_used", "theta_used", "theta_dot_used", "F", "s", "current"]
COUNTERS = ["io_exchanges", "io_timeouts", "io_corrupt_frames", "io_sequence_gaps", "io_duplicate_frames",
            "io_rig_restarts", "limit_violations", "drive_faults", "deadline_misses", "fault_code", "status"]


# --------------------------------------------------------------------------
# The emulator as a subprocess
# --------------------------------------------------------------------------

@pytest.fixture(scope="session")
def ipc_binary():
    if not IPC.is_file():
        pytest.fail(f"{IPC} not found: build it with `cargo build --release -p ipc-cli`", pytrace=False)
    return IPC


class Rig:
    """``ipc rig ...`` running; ``url`` is what it printed on its LISTEN line."""

    def __init__(self, binary, tmp_path, *args, listen="udp://127.0.0.1:0", record=False, name="rig"):
        self.stderr_path = tmp_path / f"{name}.stderr"
        self.record_path = tmp_path / f"{name}.csv" if record else None
        cmd = [str(binary), "rig"]
        cmd += ["--serial"] if listen == "serial" else ["--listen", listen]
        cmd += ["--set", f"x0={X0!r}", "--set", f"theta0={THETA0!r}", "--max-runtime", "120"]
        if self.record_path:
            cmd += ["--record", str(self.record_path)]
        cmd += list(args)
        self.stderr = open(self.stderr_path, "w")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.stderr,
                                     text=True, bufsize=1)
        ready, _, _ = select.select([self.proc.stdout], [], [], 10.0)
        line = self.proc.stdout.readline() if ready else ""
        if not line.startswith("LISTEN "):
            self.kill()
            raise AssertionError(f"ipc rig did not start ({cmd}): {line!r}\n{self.stderr_text()}")
        self.url = line.split()[1]

    @property
    def port(self):
        return int(self.url.rsplit(":", 1)[1])

    def stderr_text(self):
        self.stderr.flush()
        return self.stderr_path.read_text()

    def send(self, line):
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def kill(self):
        """SIGKILL: the rig process dies without a word."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self):
        if self.proc.poll() is None:
            try:
                self.send("quit")
                self.proc.wait(timeout=5)
            except Exception:
                self.kill()
        self.stderr.close()

    def recorded(self):
        return np.loadtxt(self.record_path, delimiter=",", skiprows=1, ndmin=2)


@pytest.fixture
def rigs(ipc_binary, tmp_path):
    """Factory: rigs(*args, listen=..., record=False) -> Rig; all stopped at the end."""
    made = []

    def start(*args, **kw):
        kw.setdefault("name", f"rig{len(made)}")
        r = Rig(ipc_binary, tmp_path, *args, **kw)
        made.append(r)
        return r

    yield start
    for r in made:
        r.stop()


# --------------------------------------------------------------------------
# Controller helpers
# --------------------------------------------------------------------------

def hw_controller(new_controller, controller, url, params=None, name=None, init=True, debug_logging=True):
    """A controller instance on ``url`` with the estimator on (warnings, discards and events
    logged unless ``debug_logging`` is False: then loggingOn stays false), initialised unless
    ``init`` is False."""
    inst = new_controller(name=name)
    if debug_logging:
        inst.slave.setDebugLogging(True, ["logStatusWarning", "logStatusDiscard", "logStatusError", "logEvents"])
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.setString([controller.vr("io_backend")], [url])
    # io_timeout generous: a loaded machine must not produce spurious time-outs here
    values = {"velocity_estimator": 1, "io_timeout": 0.5}
    values.update(params or {})
    inst.set(values)
    inst.slave.enterInitializationMode()
    if init:
        inst.slave.exitInitializationMode()
    return inst


class Run:
    """Rows of outputs after each communication point."""

    def __init__(self, inst):
        self.inst = inst
        self.vr_real = [inst.info.vr(n) for n in USED]
        self.vr_int = [inst.info.vr(n) for n in COUNTERS]
        self.vr_armed = [inst.info.vr("armed")]
        self.vr_rearm = [inst.info.vr("rearm")]
        self.reals, self.ints, self.armed = [], [], []
        self.k = 0
        self.record()

    def record(self):
        s = self.inst.slave
        self.reals.append(s.getReal(self.vr_real))
        self.ints.append(s.getInteger(self.vr_int))
        self.armed.append(bool(s.getBoolean(self.vr_armed)[0]))

    def step(self, n=1, rearm=None):
        s = self.inst.slave
        for _ in range(n):
            if rearm is not None:
                s.setBoolean(self.vr_rearm, [rearm])
                rearm = None
            s.doStep(self.k * H, H)
            self.k += 1
            self.record()
        return self

    def col(self, name):
        if name in USED:
            return np.array([r[USED.index(name)] for r in self.reals])
        return np.array([r[COUNTERS.index(name)] for r in self.ints])

    def last(self, name):
        return self.col(name)[-1]


def warnings_of(inst, pattern=r"fault"):
    return [r for r in inst.logs if r.status == FMI2_WARNING and re.search(pattern, r.message)]


def fault_logs(inst):
    return warnings_of(inst, r"^t = [^:]*: (fault|further fault)")


# --------------------------------------------------------------------------
# The all-FMI reference loop, once per session
# --------------------------------------------------------------------------

N_REF = 10000  # 10 s


@pytest.fixture(scope="session")
def reference(plant_slave, controller):
    """IPC_Plant + IPC_Controller (fmi mode, estimator on), hand-wired: at each t_k the
    controller gets x_meas, theta_meas (quantised like the rig's encoders; its x_dot,
    theta_dot inputs are ignored with the estimator on), its ``current`` goes through the
    drive gain into the plant's F, then both step.  Columns: the USED outputs and the plant's
    true state, at t_k = k h."""
    p = plant_slave.instance(name="ref_plant")
    c = controller.instance(name="ref_controller")
    try:
        for inst in (p, c):
            inst.slave.setupExperiment(startTime=0.0)
        p.set({"x0": X0, "theta0": THETA0, "friction_model": 1,
               "x_resolution": X_RES, "theta_resolution": THETA_RES})
        c.set({"velocity_estimator": 1})
        for inst in (p, c):
            inst.slave.enterInitializationMode()
        for inst in (p, c):
            inst.slave.exitInitializationMode()
        P, C = p.slave, c.slave
        sensed = [plant_slave.vr(n) for n in ("x_meas", "x_dot", "theta_meas", "theta_dot")]
        inputs = [controller.vr(n) for n in ("x", "x_dot", "theta", "theta_dot")]
        outs = [controller.vr(n) for n in USED]
        true = [plant_slave.vr(n) for n in ("x", "x_dot", "theta", "theta_dot")]
        f_in = [plant_slave.vr("F")]
        used, state = [], []
        for k in range(N_REF + 1):
            C.setReal(inputs, P.getReal(sensed))
            o = C.getReal(outs)
            P.setReal(f_in, [o[USED.index("current")] * NEWTON_PER_AMP])
            used.append(o)
            state.append(P.getReal(true))
            if k == N_REF:
                break
            P.doStep(k * H, H)
            C.doStep(k * H, H)
        return np.array(used), np.array(state)
    finally:
        p.free()
        c.free()


def assert_lockstep_equals_reference(run, rig, reference, what):
    used_ref, state_ref = reference
    used = np.array(run.reals)
    n = len(used)
    d_used = np.abs(used - used_ref[:n]).max(axis=0)
    rec = rig.recorded()
    assert rec.shape[0] == n, f"{what}: emulator recorded {rec.shape[0]} answers for {n} points"
    assert np.allclose(rec[:, 0], np.arange(n) * H, rtol=0, atol=1e-12), f"{what}: answer times"
    d_state = np.abs(rec[:, 1:5] - state_ref[:n]).max(axis=0)
    print(f"\n{what}: {n - 1} steps; max |hardware - all-FMI|: "
          + ", ".join(f"{k} {v:.3g}" for k, v in zip(USED, d_used))
          + "; true state x, x_dot, theta, theta_dot: " + ", ".join(f"{v:.3g}" for v in d_state))
    bad = {k: v for k, v in zip(USED, d_used) if not v <= 1e-9}
    assert not bad, f"{what}: controller outputs differ from the all-FMI loop: {bad}"
    assert (d_state <= 1e-9).all(), f"{what}: true plant state differs from the plant FMU's: {d_state}"
    # what the rig sends is what the plant FMU's sensors give
    assert np.array_equal(used[:, 0], used_ref[:n, 0]) and np.array_equal(used[:, 2], used_ref[:n, 2])
    return d_used, d_state


def assert_balanced(run, what, since=5.0):
    th = np.degrees(run.col("theta_used"))[int(since / H):]
    x = run.col("x_used")[int(since / H):]
    assert np.abs(th).max() < 2.0, f"{what}: not balanced: |theta| up to {np.abs(th).max():.2f} deg after {since} s"
    assert np.abs(x).max() < 0.05, f"{what}: cart wanders: |x| up to {np.abs(x).max():.3f} m after {since} s"


# --------------------------------------------------------------------------
# Lockstep: balance and equality with the all-FMI loop
# --------------------------------------------------------------------------

def test_lockstep_udp_balances_and_equals_the_fmi_loop(rigs, new_controller, controller, reference):
    rig = rigs(record=True)
    inst = hw_controller(new_controller, controller, rig.url)
    run = Run(inst).step(N_REF)
    assert_lockstep_equals_reference(run, rig, reference, "UDP lockstep")
    assert_balanced(run, "UDP lockstep")
    assert run.last("fault_code") == 0 and all(run.armed)
    assert run.last("io_exchanges") == N_REF + 1
    assert sum(run.last(n) for n in COUNTERS[1:9]) == 0, dict(zip(COUNTERS, run.ints[-1]))
    inst.slave.terminate()
    time.sleep(0.05)
    assert "controller left" in rig.stderr_text(), "fmi2Terminate sends BYE (drive disabled)"


def test_lockstep_serial_pty_equals_the_fmi_loop(rigs, new_controller, controller, reference):
    rig = rigs(listen="serial", record=True)
    assert rig.url.startswith("serial:///dev/"), rig.url
    inst = hw_controller(new_controller, controller, rig.url)
    run = Run(inst).step(N_REF)
    assert_lockstep_equals_reference(run, rig, reference, "serial (pty) lockstep")
    assert_balanced(run, "serial lockstep")
    assert run.last("fault_code") == 0 and run.last("io_corrupt_frames") == 0


def test_velocity_estimator_in_fmi_mode_ignores_velocity_inputs(new_controller, controller):
    """fmi mode with the estimator: x_dot / theta_dot inputs are ignored, the estimate is the
    documented filtered derivative (re-implemented here), and it is a pure function of the
    inputs at a communication point (setting them twice changes nothing)."""
    fc = 15.0
    inst = new_controller()
    inst.slave.setupExperiment(startTime=0.0)
    inst.set({"velocity_estimator": 1, "estimator_cutoff": fc})
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    a = math.exp(-H * 2 * math.pi * fc)
    prev = None
    for k in range(200):
        x, th = 0.1 * math.sin(3 * k * H), 0.05 * math.cos(5 * k * H)
        inst.set_reals(["x", "x_dot", "theta", "theta_dot"], [x, 123.0, th, -77.0])
        inst.set_reals(["x", "theta"], [x, th])  # again: no state change
        if prev is None:
            exp_xd, exp_td = 0.0, 0.0
        else:
            exp_xd = a * prev[1] + (1 - a) * (x - prev[0]) / H
            exp_td = a * prev[3] + (1 - a) * (th - prev[2]) / H
        xd, td = inst.reals(["x_dot_used", "theta_dot_used"])
        assert abs(xd - exp_xd) <= 1e-12 * (1 + abs(exp_xd)) and abs(td - exp_td) <= 1e-12 * (1 + abs(exp_td)), k
        assert inst.reals(["x_used", "theta_used"]) == [x, th]
        prev = (x, exp_xd, th, exp_td)
        inst.slave.doStep(k * H, H)


# --------------------------------------------------------------------------
# Faults
# --------------------------------------------------------------------------

AT = 3000          # answer number of the fault: the answer to step 3000 (t = 3 s, balanced)
REARM_STEP = 3060  # re-arm request
END = 4500

FAULTS = [
    # emulator plan,          fault bit,   counter,               count
    (f"crc:{AT}:5",            CORRUPT,     "io_corrupt_frames",   5),
    (f"length:{AT}",           CORRUPT,     "io_corrupt_frames",   1),
    (f"version:{AT}",          CORRUPT,     "io_corrupt_frames",   1),
    (f"garbage:{AT}",          CORRUPT,     "io_corrupt_frames",   1),
    (f"gap:{AT}",              SEQUENCE,    "io_sequence_gaps",    1),
    (f"duplicate:{AT}",        SEQUENCE,    "io_duplicate_frames", 1),
    (f"timeout:{AT}:3",        TIMEOUT,     "io_timeouts",         3),
    (f"restart:{AT}",          RIG_RESTART, "io_rig_restarts",     1),
    (f"rail:{AT}:20",          RAIL,        "limit_violations",    1),
    (f"limit:{AT}:20",         RAIL,        "limit_violations",    1),
    (f"angle:{AT}:20",         ANGLE,       "limit_violations",    1),
    (f"drive:{AT}:20",         DRIVE,       "drive_faults",        1),
    (f"estop:{AT}:20",         DRIVE,       "drive_faults",        1),
]


@pytest.mark.parametrize("plan,bit,counter,count", FAULTS, ids=[f[0].split(":")[0] for f in FAULTS])
def test_injected_fault_safe_state_counted_logged_once_rearm(rigs, new_controller, controller,
                                                             plan, bit, counter, count):
    rig = rigs("--fault", plan)
    inst = hw_controller(new_controller, controller, rig.url, {"io_timeout": 0.2})
    run = Run(inst).step(AT - 1)
    assert run.last("fault_code") == 0 and run.armed[-1], "no fault before the injection"
    run.step(REARM_STEP - (AT - 1))      # every doStep returns fmi2OK: the master survives
    fc, F, cur, st = run.col("fault_code"), run.col("F"), run.col("current"), run.col("status")
    hit = np.nonzero(fc)[0]
    assert len(hit), f"{plan}: no fault reported\n{format_logs(inst.logs)}"
    first = hit[0]
    assert first in (AT, AT + 1), f"{plan}: fault first reported at point {first}"
    # safe state from the fault to the re-arm: F = 0, current 0, status 3, disarmed
    assert (F[first:] == 0).all() and (cur[first:] == 0).all(), f"{plan}: force not zero in the safe state"
    assert (st[first:] == 3).all() and not any(run.armed[first:])
    assert (fc[first:] & bit).all() and (fc[first:] == fc[-1]).all(), f"{plan}: fault_code {set(fc[first:])}"
    assert fc[-1] == bit, f"{plan}: fault_code {fc[-1]}, expected {bit}"
    assert run.last(counter) == count, f"{plan}: {counter} = {run.last(counter)}, expected {count}"
    logs = fault_logs(inst)
    assert len(logs) == 1, f"{plan}: expected one fault log line, got\n{format_logs(logs)}"
    assert "Safe state" in logs[0].message and "rearm" in logs[0].message
    # explicit recovery
    run.step(1, rearm=True)
    assert run.armed[-1] and run.last("fault_code") == 0, f"{plan}: re-arm did not take\n{format_logs(inst.logs)}"
    assert run.last("F") != 0.0
    assert any("re-armed" in r.message for r in inst.logs)
    run.step(END - run.k)
    th = np.degrees(run.col("theta_used")[-500:])
    assert all(run.armed[REARM_STEP + 1:]) and np.abs(th).max() < 5.0, f"{plan}: not balanced again after re-arm"
    assert len(fault_logs(inst)) == 1, "no further fault"
    inst.slave.terminate()


def test_safety_transitions_are_logged_with_logging_off(rigs, new_controller, controller):
    """loggingOn = false and no fmi2SetDebugLogging: a corrupt frame still leaves its line
    (status fmi2Warning), and so does the re-arm; ordinary events stay silent."""
    at = 500
    rig = rigs("--fault", f"crc:{at}:1")
    inst = hw_controller(new_controller, controller, rig.url, {"io_timeout": 0.2}, debug_logging=False)
    run = Run(inst).step(at + 20)
    assert run.last("fault_code") == CORRUPT and not run.armed[-1]
    logs = fault_logs(inst)
    assert len(logs) == 1, f"expected one fault line with logging off, got\n{format_logs(inst.logs)}"
    assert "corrupt" in logs[0].message and "Safe state" in logs[0].message, logs[0].message
    run.step(1, rearm=True)
    assert run.armed[-1]
    assert len(warnings_of(inst, r"re-armed")) == 1, format_logs(inst.logs)
    # the rest is debug logging, which is off: no "rig answers" event, nothing but the two alerts
    assert not any("rig answers" in r.message for r in inst.logs), format_logs(inst.logs)
    assert len(inst.logs) == 2, format_logs(inst.logs)
    inst.slave.terminate()


def test_rearm_refused_while_the_fault_persists_and_never_automatic(rigs, new_controller, controller):
    rig = rigs("--fault", f"angle:{AT}:40")
    inst = hw_controller(new_controller, controller, rig.url)
    run = Run(inst).step(AT + 10)                        # fault active (answers AT .. AT+39)
    assert run.last("fault_code") == ANGLE
    run.step(1, rearm=True)                              # refused: still beyond the angle
    assert not run.armed[-1]
    refused = warnings_of(inst, r"re-arm refused")
    assert len(refused) == 1 and "angle" in refused[0].message, format_logs(inst.logs)
    run.step(100)                                        # fault clears at AT+40: still disarmed
    assert not any(run.armed[AT:]), "recovery must not be automatic"
    assert any("has cleared" in r.message for r in inst.logs), "clearing is reported"
    run.step(1, rearm=False)
    run.step(1, rearm=True)
    assert run.armed[-1] and run.last("fault_code") == 0


def test_fault_injected_from_stdin(rigs, new_controller, controller):
    """Faults on command while the emulator runs: `fault drive 10` on its standard input."""
    rig = rigs()
    inst = hw_controller(new_controller, controller, rig.url)
    run = Run(inst).step(2500)
    rig.send("fault drive 10")
    deadline = time.monotonic() + 5
    while run.last("fault_code") == 0 and time.monotonic() < deadline and run.k < 6000:
        run.step(1)
    assert run.last("fault_code") == DRIVE and run.last("drive_faults") == 1
    assert len(fault_logs(inst)) == 1


def test_rig_killed_and_restarted(rigs, new_controller, controller):
    rig = rigs()
    port = rig.port
    inst = hw_controller(new_controller, controller, rig.url, {"io_timeout": 0.2})
    run = Run(inst).step(3000)
    assert run.last("fault_code") == 0
    rig.kill()
    t0 = time.monotonic()
    run.step(50)                                         # the rig is gone: every step times out
    # Bounded by half of what waiting io_timeout per step would cost, not by a wall-clock
    # figure a loaded machine breaks.
    assert time.monotonic() - t0 < 0.5 * 50 * 0.2, "nothing listens any more: refused at once, no io_timeout wait"
    assert run.last("fault_code") == TIMEOUT and run.last("io_timeouts") == 50
    assert (run.col("F")[-50:] == 0).all() and not run.armed[-1]
    # the rig comes back on the same port: a restart, detected and still not re-armed
    rigs(listen=f"udp://127.0.0.1:{port}", name="rig_restarted")
    run.step(20)
    assert run.last("io_rig_restarts") == 1, dict(zip(COUNTERS, run.ints[-1]))
    assert run.last("fault_code") == TIMEOUT | RIG_RESTART and not run.armed[-1]
    logs = fault_logs(inst)
    assert len(logs) == 2 and "restarted" in logs[1].message, format_logs(logs)
    run.step(1, rearm=True)
    assert run.armed[-1]
    # the restarted emulator starts from 8 deg again: the controller balances it again
    run.step(3000)
    assert_balanced_tail = np.abs(np.degrees(run.col("theta_used")[-1000:])).max()
    assert assert_balanced_tail < 2.0, f"|theta| {assert_balanced_tail} deg after the restart"
    assert run.last("fault_code") == 0


def test_serial_rig_killed_is_detected_at_once(rigs, new_controller, controller):
    """The emulator holding the pty dies: the line hangs up, every step ends at once as a
    time-out (no io_timeout wait), safe state, logged once."""
    rig = rigs(listen="serial")
    inst = hw_controller(new_controller, controller, rig.url, {"io_timeout": 0.5})
    run = Run(inst).step(500)
    rig.kill()
    t0 = time.monotonic()
    run.step(20)
    assert time.monotonic() - t0 < 0.5 * 20 * 0.5, "a hung-up line must not cost io_timeout per step"
    assert run.last("fault_code") == TIMEOUT and run.last("io_timeouts") == 20
    assert (run.col("F")[-20:] == 0).all() and not run.armed[-1]
    logs = fault_logs(inst)
    assert len(logs) == 1 and "hung up" in logs[0].message, format_logs(logs)


def test_dead_rig_discards_after_io_discard_after(rigs, new_controller, controller):
    rig = rigs()
    inst = hw_controller(new_controller, controller, rig.url, {"io_timeout": 0.01, "io_discard_after": 0.1})
    run = Run(inst).step(200)
    rig.kill()
    do_step = inst.raw("fmi2DoStep")
    statuses = []
    t0 = time.monotonic()
    while len(statuses) < 1_000_000 and time.monotonic() - t0 < 3.0:
        status = do_step(inst.component, run.k * H, H, 1)
        statuses.append(status)
        if status != FMI2_OK:
            break
        run.k += 1
    silent = time.monotonic() - t0
    assert statuses[-1] == FMI2_DISCARD, f"last status {statuses[-1]} after {len(statuses)} steps"
    assert set(statuses[:-1]) <= {FMI2_OK}, "the safe state keeps stepping until io_discard_after"
    # Silence counts from the last frame, received before t0: a lower bound only (a loaded
    # machine makes it longer; the loop's 3 s cap bounds it above).
    assert silent >= 0.05, f"discarded after {silent:.3f} s of silence"
    assert inst.get("fault_code") & (LINK_LOST | TIMEOUT) == LINK_LOST | TIMEOUT
    assert inst.get("F") == 0.0
    discards = [r for r in inst.logs if r.status == FMI2_DISCARD]
    assert discards and "io_discard_after" in discards[-1].message
    inst.slave.terminate()                               # allowed after a discard


# --------------------------------------------------------------------------
# Real time
# --------------------------------------------------------------------------

def test_realtime_two_seconds_paced_and_reported(rigs, new_controller, controller):
    rig = rigs("--realtime")
    inst = hw_controller(new_controller, controller, rig.url, {"io_realtime": True})
    n = 2000
    run = Run(inst)
    t0 = time.perf_counter()
    ends = []
    for _ in range(n):
        run.step(1)
        ends.append(time.perf_counter() - t0)
    ends = np.array(ends)
    wall = ends[-1]
    period = np.diff(ends)
    misses, lat_max = run.last("deadline_misses"), inst.get("io_lateness_max")
    ahead = (np.arange(1, n + 1) * H - ends).max()
    print(f"\nreal time {n} x {H * 1e3:g} ms: wall {wall:.4f} s, period median {np.median(period) * 1e3:.3f} ms, "
          f"p99 {np.percentile(period, 99) * 1e3:.3f} ms, max {period.max() * 1e3:.3f} ms; "
          f"deadline misses {misses}, worst lateness {lat_max * 1e3:.3f} ms, ahead of the clock by at most "
          f"{ahead * 1e3:.3f} ms")
    # never ahead of the wall clock (the master is held back)...
    assert ahead < 1e-3, f"a step ended {ahead * 1e3:.3f} ms before its deadline"
    # ...and behind only by what is reported: each missed deadline slips the schedule by at
    # most the worst lateness (consistency, not a wall-clock limit a loaded machine breaks).
    assert wall >= 2.0 - 1e-3, f"2 s of real time took {wall:.3f} s"
    assert wall <= 2.0 + (misses + 1) * lat_max + 0.05, f"{wall:.3f} s with {misses} misses of <= {lat_max:.4f} s"
    assert np.median(period) >= H - 0.1e-3, f"median period {np.median(period) * 1e3:.3f} ms: hurried"
    assert 0 <= misses <= n
    assert lat_max >= 0.0 and math.isfinite(lat_max)
    if misses == 0:
        assert lat_max <= inst.get("io_lateness_tolerance")
    else:
        assert lat_max > inst.get("io_lateness_tolerance")
    assert run.last("io_exchanges") == n + 1 and run.last("io_timeouts") == 0
    assert run.last("fault_code") == 0, dict(zip(COUNTERS, run.ints[-1]))


def test_realtime_stalled_master_is_reported_and_the_schedule_slips(rigs, new_controller, controller):
    rig = rigs("--realtime")
    inst = hw_controller(new_controller, controller, rig.url, {"io_realtime": True})
    run = Run(inst).step(200)
    misses_before = run.last("deadline_misses")
    time.sleep(0.03)                                     # the master falls 30 ms behind
    run.step(1)
    assert run.last("deadline_misses") >= misses_before + 1
    assert inst.get("io_lateness_max") >= 0.025
    t0 = time.perf_counter()
    run.step(20)                                         # not hurried to catch up: 20 periods
    assert time.perf_counter() - t0 >= 20 * H - 1e-3
    assert run.last("fault_code") == 0, "lateness alone is reported, not a fault"


# --------------------------------------------------------------------------
# Back-ends that cannot be opened
# --------------------------------------------------------------------------

def refused(new_controller, controller, url, patterns, params=None):
    inst = hw_controller(new_controller, controller, url, params, init=False)
    n = len(inst.logs)
    t0 = time.monotonic()
    expect_fmi_error(inst.slave.exitInitializationMode)
    assert time.monotonic() - t0 < 10.0, "refused without waiting for a timeout"
    errs = [r for r in inst.logs[n:] if r.status == FMI2_ERROR]
    assert errs, f"{url}: nothing logged"
    text = " ".join(r.message for r in errs)
    assert "io_backend" in text or "velocity_estimator" in text, text
    for p in patterns:
        assert re.search(p, text, re.IGNORECASE), f"{url}: {p!r} not in {text!r}"
    return text


def test_unopenable_backends_are_refused_with_a_fix(new_controller, controller, rigs, tmp_path):
    import socket
    refused(new_controller, controller, "tcp://127.0.0.1:5005", [r"unknown scheme", r"udp://HOST:PORT"])
    refused(new_controller, controller, "udp://127.0.0.1", [r"bad URL", r"no port"])
    refused(new_controller, controller, "udp://127.0.0.1:70000", [r"bad URL", r"port"])
    refused(new_controller, controller, "serial:///dev/ttyIPCNOSUCH0?baud=115200", [r"no device", r"ls /dev/tty"])
    refused(new_controller, controller, "serial:///dev/ttyS0?baud=12345", [r"baud", r"supported"])
    # nothing listens: refused quickly, with how to start the emulator
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    free_port = s.getsockname()[1]
    s.close()
    refused(new_controller, controller, f"udp://127.0.0.1:{free_port}",
            [r"does not answer", r"refused", r"ipc rig --listen"])
    # local port busy
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        refused(new_controller, controller, f"udp://127.0.0.1:5005?bind=127.0.0.1:{taken.getsockname()[1]}",
                [r"port busy", r"bind"])
    finally:
        taken.close()
    # serial line busy: a second controller on the same pty
    rig = rigs(listen="serial")
    first = hw_controller(new_controller, controller, rig.url)
    refused(new_controller, controller, rig.url, [r"busy", r"another program"])
    Run(first).step(10)
    # a rig without velocities and no estimator
    refused(new_controller, controller, rig.url, [r"velocity_estimator"], {"velocity_estimator": 0})


def test_fmu_state_refused_while_a_rig_is_attached(rigs, new_controller, controller):
    rig = rigs()
    inst = hw_controller(new_controller, controller, rig.url)
    Run(inst).step(10)
    n = len(inst.logs)
    expect_fmi_error(inst.slave.getFMUstate)
    text = " ".join(r.message for r in inst.logs[n:] if r.status == FMI2_ERROR)
    assert "cannot be rewound" in text and "fmi" in text, text
    inst.slave.reset()                                    # the link goes with the instance
    state = inst.slave.getFMUstate()
    inst.slave.freeFMUstate(state)


def test_fmu_state_round_trip_in_fmi_mode_with_the_estimator(new_controller, controller):
    def make():
        inst = new_controller()
        inst.slave.setupExperiment(startTime=0.0)
        inst.set({"velocity_estimator": 1, "algorithm": 2})
        inst.slave.enterInitializationMode()
        inst.slave.exitInitializationMode()
        return inst

    def drive(inst, k0, k1):
        rows = []
        for k in range(k0, k1):
            inst.set_reals(["x", "theta"], [0.2 * math.sin(2 * k * H), 0.1 * math.cos(3 * k * H)])
            rows.append(inst.reals(USED + ["Psi_hat"]))
            inst.slave.doStep(k * H, H)
        return np.array(rows)

    a = make()
    drive(a, 0, 50)
    state = a.slave.getFMUstate()
    ref = drive(a, 50, 120)
    a.slave.setFMUstate(state)
    again = drive(a, 50, 120)
    assert np.array_equal(ref, again), "restored state continues identically (estimator included)"
    blob = a.slave.serializeFMUstate(state)
    b = make()
    b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
    assert np.array_equal(drive(b, 50, 120), ref)
    a.slave.freeFMUstate(state)


def test_rig_cli_rejects_bad_arguments(ipc_binary):
    for args, pattern in [(["--listen", "udp://127.0.0.1:0", "--fault", "bogus:1"], r"unknown fault"),
                          (["--listen", "tcp://x"], r"udp://IP:PORT"),
                          (["--listen", "udp://127.0.0.1:0", "--set", "nonsense=1"], r"unknown parameter"),
                          ([], r"--listen")]:
        p = subprocess.run([str(ipc_binary), "rig", *args], capture_output=True, text=True, timeout=20)
        assert p.returncode != 0 and re.search(pattern, p.stderr), (args, p.returncode, p.stderr)
    p = subprocess.run([str(ipc_binary), "rig", "--help"], capture_output=True, text=True, timeout=20)
    assert p.returncode == 0 and "--fault KIND:AT" in p.stdout
