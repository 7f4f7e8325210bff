"""Shared fixtures and helpers for the IPC_Plant.fmu test suite.

* ``plant_fmu``  (session): path of IPC_Plant.fmu (env IPC_FMU_DIR, default
  <repo>/target/fmu); fails, does not skip, when the file is missing.
* ``plant``      (session): the FMU extracted once plus its model description,
  with ``plant.instance(...)`` creating ``PlantInstance`` objects (an
  ``fmpy.fmi2.FMU2Slave`` with a log-capturing logger).
* ``new_instance`` (function): factory that also frees every instance it made
  at the end of the test.

Log capture: fmpy's native logger proxy (fmpy.logging.addLoggerProxy) formats
the printf-style message the FMU passes and forwards it to ONE global Python
callback.  That callback here records every message and files it under the
instance name it was called with, so any number of instances can coexist.
"""

from __future__ import annotations

import ctypes
import itertools
import os
import pathlib
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
import pytest

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

try:
    from fmpy.logging import addLoggerProxy
except Exception as exc:  # pragma: no cover - only on exotic platforms
    raise RuntimeError(f"fmpy's native logger proxy is required by this suite: {exc}")

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
FMU_NAME = "IPC_Plant.fmu"

FMI2_OK, FMI2_WARNING, FMI2_DISCARD, FMI2_ERROR, FMI2_FATAL = 0, 1, 2, 3, 4
STATUS_NAMES = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]

REAL_OUTPUTS = ["x", "x_dot", "theta", "theta_dot", "x_meas", "theta_meas", "F_friction", "F_drive"]
BOOL_OUTPUTS = ["cart_stuck"]
ALL_OUTPUTS = REAL_OUTPUTS + BOOL_OUTPUTS


# --------------------------------------------------------------------------
# Log capture
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class LogRecord:
    env: int | None
    instance: str | None
    status: int
    category: str | None
    message: str

    def __str__(self):
        label = STATUS_NAMES[self.status] if 0 <= self.status < len(STATUS_NAMES) else self.status
        return f"[{label}] [{self.instance}] [{self.category}] {self.message}"


ALL_LOGS: list[LogRecord] = []
LOGS_BY_INSTANCE: dict[str, list[LogRecord]] = defaultdict(list)


def _decode(b):
    if b is None:
        return None
    try:
        return b.decode("utf-8")
    except UnicodeDecodeError:
        return b.decode("latin-1")


def _log_callback(env, instance_name, status, category, message):
    try:
        rec = LogRecord(env, _decode(instance_name), int(status), _decode(category),
                        _decode(message) or "")
        ALL_LOGS.append(rec)
        LOGS_BY_INSTANCE[rec.instance].append(rec)
    except Exception:  # never let an exception cross the C boundary
        pass


_LOGGER = fmi2CallbackLoggerTYPE(_log_callback)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(fmpy.free)


def make_callbacks(env: int | None = None) -> fmi2CallbackFunctions:
    """A fresh callback struct whose logger goes (via fmpy's printf proxy) to
    this module's recorder.  Creating one also re-points the proxy's global
    target at the recorder (fmpy.simulate_fmu may have re-pointed it)."""
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    cb.componentEnvironment = env
    addLoggerProxy(ctypes.byref(cb))
    return cb


def format_logs(records) -> str:
    records = list(records)
    if not records:
        return "    (no log messages)"
    return "\n".join("    " + str(r) for r in records)


# --------------------------------------------------------------------------
# FMU location / extraction
# --------------------------------------------------------------------------

def _fmu_path() -> pathlib.Path:
    d = os.environ.get("IPC_FMU_DIR")
    directory = pathlib.Path(d) if d else REPO_ROOT / "target" / "fmu"
    return directory / FMU_NAME


@pytest.fixture(scope="session")
def plant_fmu() -> pathlib.Path:
    path = _fmu_path()
    if not path.is_file():
        pytest.fail(
            f"{FMU_NAME} not found at {path}. Build it with "
            f"`cargo run --release -p ipc-cli -- bundle` (writes target/fmu/{FMU_NAME}) "
            f"or point IPC_FMU_DIR at the directory holding it.",
            pytrace=False,
        )
    return path


@dataclass
class PlantInfo:
    fmu_path: pathlib.Path
    unzipdir: str
    md: object  # fmpy.model_description.ModelDescription
    variables: dict = field(default_factory=dict)
    _counter: itertools.count = field(default_factory=lambda: itertools.count(1))

    @property
    def guid(self) -> str:
        return self.md.guid

    @property
    def model_identifier(self) -> str:
        return self.md.coSimulation.modelIdentifier

    def var(self, name):
        try:
            return self.variables[name]
        except KeyError:
            raise AssertionError(f"variable {name!r} is not in modelDescription.xml "
                                 f"(has: {sorted(self.variables)})") from None

    def vr(self, name) -> int:
        return self.var(name).valueReference

    def start(self, name):
        v = self.var(name)
        return None if v.start is None else v.start

    def next_name(self, prefix="ipc") -> str:
        return f"{prefix}{next(self._counter)}"

    def new_slave(self, instance_name: str) -> FMU2Slave:
        return FMU2Slave(guid=self.guid, unzipDirectory=self.unzipdir,
                         modelIdentifier=self.model_identifier, instanceName=instance_name)

    def instance(self, name=None, logging_on=False) -> "PlantInstance":
        return PlantInstance(self, name=name, logging_on=logging_on)


@pytest.fixture(scope="session")
def plant(plant_fmu, tmp_path_factory) -> PlantInfo:
    unzipdir = str(tmp_path_factory.mktemp("ipc_plant_fmu"))
    fmpy.extract(str(plant_fmu), unzipdir)
    # validate=False here: schema problems are reported by test_validate_fmu,
    # the other tests should still run.
    md = fmpy.read_model_description(unzipdir, validate=False)
    if md.coSimulation is None:
        pytest.fail("IPC_Plant.fmu has no CoSimulation interface", pytrace=False)
    return PlantInfo(plant_fmu, unzipdir, md, {v.name: v for v in md.modelVariables})


# --------------------------------------------------------------------------
# Instance helper
# --------------------------------------------------------------------------

class Trajectory(dict):
    """Outputs at the communication points: self['x'] etc. are numpy arrays;
    self.t the times, self.forces the force held on each interval."""

    def __init__(self, t, forces, columns):
        super().__init__(columns)
        self.t = np.asarray(t, dtype=float)
        self.forces = np.asarray(forces, dtype=float)

    def __getattr__(self, item):
        try:
            return self[item]
        except KeyError:
            raise AttributeError(item) from None


_ENV_COUNTER = itertools.count(0x1000)


class PlantInstance:
    """An FMU2Slave of IPC_Plant with typed set/get by variable name and a
    per-instance list of captured log records (``self.logs``)."""

    def __init__(self, info: PlantInfo, name=None, logging_on=False):
        self.info = info
        self.name = name or info.next_name()
        self.env = next(_ENV_COUNTER)
        self.slave = info.new_slave(self.name)
        self.callbacks = make_callbacks(self.env)
        self.freed = False
        self.slave.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        self._real_out = [info.vr(n) for n in REAL_OUTPUTS]
        self._bool_out = [info.vr(n) for n in BOOL_OUTPUTS]

    # ---- logs --------------------------------------------------------------
    @property
    def logs(self) -> list[LogRecord]:
        return LOGS_BY_INSTANCE[self.name]

    def error_logs(self) -> list[LogRecord]:
        return [r for r in self.logs if r.status >= FMI2_ERROR]

    # ---- raw access ----------------------------------------------------------
    @property
    def component(self):
        return self.slave.component

    def raw(self, fname):
        """The ctypes function of the loaded library (argtypes set by fmpy,
        called directly: returns the status instead of raising)."""
        return self.slave._functions[fname]

    # ---- typed set/get ------------------------------------------------------
    def set(self, values: dict):
        for name, value in values.items():
            v = self.info.var(name)
            if v.type == "Real":
                self.slave.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.slave.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.slave.setBoolean([v.valueReference], [1 if value else 0])
            else:
                raise TypeError(f"unsupported type {v.type} of {name}")

    def get(self, name):
        v = self.info.var(name)
        if v.type == "Real":
            return self.slave.getReal([v.valueReference])[0]
        if v.type in ("Integer", "Enumeration"):
            return self.slave.getInteger([v.valueReference])[0]
        if v.type == "Boolean":
            return bool(self.slave.getBoolean([v.valueReference])[0])
        raise TypeError(f"unsupported type {v.type} of {name}")

    def outputs(self):
        reals = self.slave.getReal(self._real_out)
        bools = self.slave.getBoolean(self._bool_out)
        return reals, [bool(b) for b in bools]

    # ---- life cycle -----------------------------------------------------------
    def initialize(self, params=None, start_time=0.0, stop_time=None, tolerance=None,
                   before_setup=None):
        """setupExperiment, enterInitializationMode, set ``params`` (in
        initialization mode; ``before_setup`` ones right after instantiate),
        exitInitializationMode."""
        if before_setup:
            self.set(before_setup)
        self.slave.setupExperiment(tolerance=tolerance, startTime=start_time, stopTime=stop_time)
        self.slave.enterInitializationMode()
        if params:
            self.set(params)
        self.slave.exitInitializationMode()
        self.time = start_time
        return self

    def run(self, t_end, h, force=0.0, t0=None):
        """Step from t0 (default: current time) to t_end with step h, holding
        ``force`` (scalar, callable f(t) or array per interval) constant over
        each step.  Returns a Trajectory including the point t0."""
        t0 = self.time if t0 is None else t0
        n = int(round((t_end - t0) / h))
        return self.run_grid(t0 + np.arange(n + 1) * h, force)

    def run_grid(self, t, force=0.0):
        """Step along the communication points ``t`` (t[0] = current time):
        doStep(t[k], t[k+1] - t[k]) with F = force on that interval."""
        t = np.asarray(t, dtype=float)
        n = len(t) - 1
        if callable(force):
            forces = np.array([float(force(tk)) for tk in t[:-1]])
        else:
            forces = np.broadcast_to(np.asarray(force, dtype=float), (n,)).copy()
        reals = np.empty((n + 1, len(REAL_OUTPUTS)))
        bools = np.empty((n + 1, len(BOOL_OUTPUTS)), dtype=bool)
        reals[0], bools[0] = self.outputs()
        f_vr = [self.info.vr("F")]
        for k in range(n):
            self.slave.setReal(f_vr, [forces[k]])
            self.slave.doStep(t[k], t[k + 1] - t[k])
            reals[k + 1], bools[k + 1] = self.outputs()
        self.time = t[-1]
        cols = {name: reals[:, i] for i, name in enumerate(REAL_OUTPUTS)}
        cols.update({name: bools[:, i] for i, name in enumerate(BOOL_OUTPUTS)})
        return Trajectory(t, forces, cols)

    def free(self):
        if not self.freed:
            self.freed = True
            try:
                self.slave.freeInstance()
            except Exception:
                pass


@pytest.fixture
def new_instance(plant):
    """Factory: new_instance(name=None, logging_on=False) -> PlantInstance;
    every instance made is freed at the end of the test."""
    made = []

    def factory(name=None, logging_on=False):
        inst = plant.instance(name=name, logging_on=logging_on)
        made.append(inst)
        return inst

    yield factory
    for inst in made:
        inst.free()


@pytest.fixture(autouse=True)
def _rearm_logger():
    """Make sure fmpy's logger proxy forwards to our recorder in every test."""
    make_callbacks()
    yield


# --------------------------------------------------------------------------
# Assertion helpers
# --------------------------------------------------------------------------

def expect_fmi_error(func, *args, expected=FMI2_ERROR):
    """Call an fmpy wrapper that must fail with fmi2Error; return the exception."""
    with pytest.raises(FMICallException) as info:
        func(*args)
    assert info.value.status == expected, (
        f"{info.value.function} returned status {info.value.status}, expected {expected}")
    return info.value


def assert_error_logged(inst, patterns, since=0, what="", name=None):
    """Some message of status fmi2Error logged for ``inst`` (a PlantInstance,
    or None together with ``name`` = the instance name used) after index
    ``since`` matches one of the regular expressions ``patterns``
    (case-insensitive).  Returns the matching records."""
    import re

    name = inst.name if inst is not None else name
    recs = LOGS_BY_INSTANCE[name][since:]
    errs = [r for r in recs if r.status == FMI2_ERROR]
    hit = [r for r in errs if any(re.search(p, r.message, re.IGNORECASE) for p in patterns)]
    assert hit, (
        f"{what}: expected an fmi2Error log message for instance {name!r} matching "
        f"one of {list(patterns)}; messages for this instance:\n{format_logs(recs)}\n"
        f"last messages of any instance:\n{format_logs(ALL_LOGS[-10:])}")
    return hit


def assert_fresh_instance_works(plant: PlantInfo):
    """A new instance runs a short free fall and produces the reference result."""
    import reference

    inst = plant.instance()
    try:
        inst.initialize({"theta0": 0.1})
        traj = inst.run(0.05, 0.01)
        ref = reference.simulate_eq3(reference.Params(theta0=0.1), traj.t, 0.0)
        err = np.abs(traj.theta - ref["theta"]).max()
        assert err < 1e-6, f"fresh instance after an error gives wrong theta (err {err:g})"
    finally:
        inst.free()


def max_abs_err(traj, ref, names=("x", "x_dot", "theta", "theta_dot")):
    errs = {}
    for n in names:
        d = np.abs(np.asarray(traj[n]) - np.asarray(ref[n]))
        i = int(np.argmax(d))
        errs[n] = (float(d[i]), float(traj.t[i]))
    return errs


def assert_matches(traj, ref, tol, names=("x", "x_dot", "theta", "theta_dot"), what=""):
    errs = max_abs_err(traj, ref, names)
    bad = {n: e for n, e in errs.items() if not e[0] < tol}
    assert not bad, (f"{what}: FMU deviates from the reference by more than {tol:g}: "
                     + ", ".join(f"{n}: {e:.3e} (worst at t={t:.4f})" for n, (e, t) in bad.items()))


def same_bits(a, b) -> bool:
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def assert_trajectories_identical(a: Trajectory, b: Trajectory, what=""):
    assert same_bits(a.t, b.t), f"{what}: different time grids"
    diffs = []
    for name in ALL_OUTPUTS:
        if not same_bits(a[name], b[name]):
            d = np.nonzero(a[name] != b[name])[0]
            first = int(d[0]) if len(d) else -1
            diffs.append(f"{name} (first difference at t={a.t[first]:.4f}: "
                         f"{a[name][first]!r} vs {b[name][first]!r})" if first >= 0
                         else f"{name} (differs only in bit pattern, e.g. -0.0)")
    assert not diffs, f"{what}: not bit-identical: " + "; ".join(diffs)


def pytest_sessionfinish(session, exitstatus):
    """With IPC_TEST_LOG_FILE set, write every captured FMU log message there."""
    target = os.environ.get("IPC_TEST_LOG_FILE")
    if target:
        with open(target, "w", encoding="utf-8") as f:
            for rec in ALL_LOGS:
                f.write(f"{rec}\n")
