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
import re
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
    unzipdir = str(tmp_path_factory.mktemp("ipc_plant_model"))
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


# ==========================================================================
# IPC_Controller.fmu, IPC_ClosedLoop.ssp and the hand-wired closed loop
# (added for test_controller.py, test_closed_loop.py and test_ssp.py)
# ==========================================================================

CONTROLLER_FMU_NAME = "IPC_Controller.fmu"
SSP_NAME = "IPC_ClosedLoop.ssp"

NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSP_NS = {"ssd": NS_SSD, "ssc": NS_SSC, "ssv": NS_SSV}


def _artifact(name: str) -> pathlib.Path:
    path = _fmu_path().parent / name
    if not path.is_file():
        pytest.fail(
            f"{name} not found at {path}. Build it with `cargo run --release -p ipc-cli -- bundle` "
            f"(writes target/fmu/{name}) or point IPC_FMU_DIR at the directory holding it.",
            pytrace=False,
        )
    return path


@pytest.fixture(scope="session")
def controller_fmu() -> pathlib.Path:
    return _artifact(CONTROLLER_FMU_NAME)


@pytest.fixture(scope="session")
def closed_loop_ssp() -> pathlib.Path:
    return _artifact(SSP_NAME)


class SlaveInfo(PlantInfo):
    """PlantInfo for any FMU: ``instance()`` makes a generic ``SlaveInstance``."""

    def instance(self, name=None, logging_on=False) -> "SlaveInstance":
        return SlaveInstance(self, name=name, logging_on=logging_on)

    def enum_value(self, variable_name: str, item: str) -> int:
        """Integer value of enumeration item ``item`` of the variable's declared type."""
        v = self.var(variable_name)
        items = {i.name: int(i.value) for i in v.declaredType.items}
        assert item in items, f"{item!r} is not an item of {v.declaredType.name} ({sorted(items)})"
        return items[item]


def load_slave_info(fmu_path, tmp_path_factory, label) -> SlaveInfo:
    unzipdir = str(tmp_path_factory.mktemp(label))
    fmpy.extract(str(fmu_path), unzipdir)
    md = fmpy.read_model_description(unzipdir, validate=False)
    if md.coSimulation is None:
        pytest.fail(f"{fmu_path.name} has no CoSimulation interface", pytrace=False)
    return SlaveInfo(fmu_path, unzipdir, md, {v.name: v for v in md.modelVariables})


@pytest.fixture(scope="session")
def controller(controller_fmu, tmp_path_factory) -> SlaveInfo:
    """IPC_Controller.fmu extracted once, with its model description."""
    return load_slave_info(controller_fmu, tmp_path_factory, "ipc_controller_model")


@pytest.fixture(scope="session")
def plant_slave(plant_fmu, tmp_path_factory) -> SlaveInfo:
    """IPC_Plant.fmu as a SlaveInfo (generic instances, for the closed loop)."""
    return load_slave_info(plant_fmu, tmp_path_factory, "ipc_plant_slave")


class SlaveInstance(PlantInstance):
    """An FMU2Slave of any FMU with PlantInstance's typed set/get and log capture."""

    def __init__(self, info: SlaveInfo, name=None, logging_on=False):
        self.info = info
        self.name = name or info.next_name("slave")
        self.env = next(_ENV_COUNTER)
        self.slave = info.new_slave(self.name)
        self.callbacks = make_callbacks(self.env)
        self.freed = False
        self.slave.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def reals(self, names):
        return self.slave.getReal([self.info.vr(n) for n in names])

    def set_reals(self, names, values):
        self.slave.setReal([self.info.vr(n) for n in names], [float(v) for v in values])


@pytest.fixture
def new_controller(controller):
    """Factory: new_controller(name=None, logging_on=False) -> SlaveInstance of
    IPC_Controller; every instance made is freed at the end of the test."""
    made = []

    def factory(name=None, logging_on=False):
        inst = controller.instance(name=name, logging_on=logging_on)
        made.append(inst)
        return inst

    yield factory
    for inst in made:
        inst.free()


# --------------------------------------------------------------------------
# Parameter sets of IPC_ClosedLoop.ssp (read with lxml, independently of fmpy.ssp)
# --------------------------------------------------------------------------

@dataclass
class SspParameter:
    component: str      # "plant" / "controller"
    variable: str       # FMU variable name
    type: str           # Real / Integer / Boolean / String / Enumeration
    value: object       # float, int, bool, str; the item name for Enumeration
    unit: str | None = None
    enumeration: str | None = None
    encoded: int | None = None  # Enumeration: the integer the .ssv holds (ssv:Integer)


@dataclass
class SspParameterSet:
    name: str
    description: str | None
    resource: str                     # path inside the .ssp
    parameters: list                  # [SspParameter]
    enumerations: dict                # type name -> {item name: value}

    def get(self, component, variable):
        for p in self.parameters:
            if p.component == component and p.variable == variable:
                return p
        return None

    def fmi_value(self, p: SspParameter):
        """The value as set through FMI (Enumeration: the item's integer value)."""
        if p.type != "Enumeration":
            return p.value
        if p.enumeration is not None:
            items = self.enumerations.get(p.enumeration)
            assert items is not None, f"{self.name}: enumeration {p.enumeration} is not declared in the .ssv"
            assert p.value in items, f"{self.name}: {p.value!r} is not an item of {p.enumeration}"
            assert p.encoded in (None, items[p.value]), \
                f"{self.name}: {p.component}.{p.variable} = {p.encoded} is not the value of item {p.value}"
            return items[p.value]
        raise AssertionError(f"{self.name}: {p.component}.{p.variable} has no enumeration type name")

    def for_component(self, component):
        """{variable: FMI value} of one component."""
        return {p.variable: self.fmi_value(p) for p in self.parameters if p.component == component}

    def fmpy_parameter_set(self):
        """The set as an fmpy.ssp ParameterSet that fmpy's simulate_ssp can apply:
        fmpy 0.3.32 passes an Enumeration value through int(), so the item names
        are replaced by their values (typed Integer)."""
        from fmpy.ssp.ssd import Parameter, ParameterSet

        ps = ParameterSet(name=self.name)
        for p in self.parameters:
            value = self.fmi_value(p)
            ptype = "Integer" if p.type == "Enumeration" else p.type
            ps.parameters.append(Parameter(name=f"{p.component}.{p.variable}", type=ptype,
                                           value=str(value), unit=p.unit))
        return ps


_SSV_VALUE_TYPES = {
    "Real": float,
    "Integer": int,
    "Boolean": lambda s: {"true": True, "1": True, "false": False, "0": False}[s],
    "String": str,
    "Enumeration": str,
}


def parse_parameter_set(root, resource: str) -> SspParameterSet:
    """An ssv:ParameterSet element with hierarchical names (component.variable)."""
    assert root.tag == f"{{{NS_SSV}}}ParameterSet", f"{resource}: root is {root.tag}"
    params = []
    for p in root.findall("ssv:Parameters/ssv:Parameter", SSP_NS):
        name = p.get("name")
        component, _, variable = name.partition(".")
        assert variable, f"{resource}: parameter name {name!r} is not hierarchical (component.variable)"
        typed = [c for c in p if isinstance(c.tag, str) and c.tag.startswith(f"{{{NS_SSV}}}")]
        assert len(typed) == 1, f"{resource}: parameter {name} has {len(typed)} value elements"
        t = typed[0].tag.split("}")[1]
        value = _SSV_VALUE_TYPES[t](typed[0].get("value"))
        # ipc bundle writes an enumeration as ssv:Integer (fmpy cannot apply ssv:Enumeration),
        # the item named in the description: read back as the Enumeration it stands for.
        enum = re.fullmatch(r"enumeration (\S+), item (\S+)", p.get("description") or "")
        if t == "Integer" and enum:
            params.append(SspParameter(component, variable, "Enumeration", enum.group(2), None, enum.group(1),
                                       encoded=value))
            continue
        params.append(SspParameter(component, variable, t, value, typed[0].get("unit"),
                                   typed[0].get("name") if t == "Enumeration" else None))
    enums = {}
    for e in root.findall("ssv:Enumerations/ssc:Enumeration", SSP_NS):
        enums[e.get("name")] = {i.get("name"): int(i.get("value")) for i in e.findall("ssc:Item", SSP_NS)}
    return SspParameterSet(root.get("name"), root.get("description"), resource, params, enums)


def read_ssp_parameter_sets(ssp_path) -> dict:
    """{set name: SspParameterSet} of every resources/*.ssv in the archive."""
    import zipfile

    from lxml import etree

    sets = {}
    with zipfile.ZipFile(ssp_path) as z:
        for n in sorted(z.namelist()):
            if n.startswith("resources/") and n.endswith(".ssv"):
                ps = parse_parameter_set(etree.fromstring(z.read(n)), n)
                assert ps.name not in sets, f"two parameter sets named {ps.name}"
                sets[ps.name] = ps
    return sets


@pytest.fixture(scope="session")
def ssp_parameter_sets(closed_loop_ssp) -> dict:
    return read_ssp_parameter_sets(closed_loop_ssp)


# --------------------------------------------------------------------------
# The closed loop, hand-wired in fmpy
# --------------------------------------------------------------------------

# Plant output -> controller input, as ipc_sim::cases::CONNECTIONS wires them (the SSP's
# connections are checked against this in test_ssp.py).
SENSOR_WIRING = [("x_meas", "x"), ("x_dot", "x_dot"), ("theta_meas", "theta"), ("theta_dot", "theta_dot")]
PLANT_RECORD = ["x", "x_dot", "theta", "theta_dot", "x_meas", "theta_meas"]
CONTROLLER_RECORD = ["F", "s", "Psi_hat"]


class LoopTrace(dict):
    """Columns (numpy arrays) of one closed-loop run; ``t`` the times of the rows."""

    def __getattr__(self, item):
        try:
            return self[item]
        except KeyError:
            raise AttributeError(item) from None


class ClosedLoop:
    """Plant and controller instances wired by hand, in one of three schemes:

    * ``"zero_delay"`` -- ipc_sim::closed_loop: at each point t_k read the plant
      sensors, set them on the controller, read F (direct feedthrough), set it on
      the plant, then doStep both over [t_k, t_k + h]; rows at t_k = k h, k = 0..n.
    * ``"fmpy_ssp"`` -- fmpy.ssp.simulation.simulate_ssp: every connector starts at
      0.0; per step, for plant then controller: set its inputs from the connector
      values, doStep(time, h), read its outputs; then copy outputs to inputs;
      ``time += h`` while ``time < stop``. A row holds the values after the step,
      labelled with the time before it.
    * ``"libcosim"`` -- libcosim's fixed-step algorithm: outputs are copied to inputs
      once after initialisation and after each step (both FMUs step over the same
      interval, the outputs read right after the step); time is integer nanoseconds,
      doStep(t_k, t_k+1 - t_k) with t_k = k h_ns / 1e9 in double; rows after each
      step, at t_k+1.
    """

    def __init__(self, plant_info: SlaveInfo, controller_info: SlaveInfo):
        self.plant_info = plant_info
        self.controller_info = controller_info

    def _instances(self, pset: SspParameterSet, stop_time):
        plant = self.plant_info.instance(name=self.plant_info.next_name("loop_plant"))
        ctl = self.controller_info.instance(name=self.controller_info.next_name("loop_controller"))
        for inst, comp in ((plant, "plant"), (ctl, "controller")):
            inst.slave.setupExperiment(startTime=0.0, stopTime=stop_time)
            inst.set(pset.for_component(comp) if pset is not None else {})
        for inst in (plant, ctl):
            inst.slave.enterInitializationMode()
        for inst in (plant, ctl):
            inst.slave.exitInitializationMode()
        return plant, ctl

    def run(self, pset: SspParameterSet, scheme="zero_delay", stop_time=10.0, h=1e-3) -> LoopTrace:
        known = {"plant", "controller"}
        if pset is not None:
            stray = {p.component for p in pset.parameters} - known
            assert not stray, f"{pset.name}: parameters for unknown components {stray}"
        if scheme == "zero_delay":
            plant, ctl = self._instances(pset, stop_time)
        else:
            plant, ctl = self._instances(pset, None)
        try:
            if scheme == "zero_delay":
                return self._zero_delay(plant, ctl, stop_time, h)
            if scheme == "fmpy_ssp":
                return self._fmpy_ssp(plant, ctl, stop_time, h)
            if scheme == "libcosim":
                return self._libcosim(plant, ctl, stop_time, h)
            raise ValueError(scheme)
        finally:
            plant.free()
            ctl.free()

    def _vrs(self):
        p, c = self.plant_info, self.controller_info
        return dict(
            sensed=[p.vr(o) for o, _ in SENSOR_WIRING],
            ctl_in=[c.vr(i) for _, i in SENSOR_WIRING],
            plant_rec=[p.vr(n) for n in PLANT_RECORD],
            ctl_rec=[c.vr(n) for n in CONTROLLER_RECORD],
            status=[c.vr("status")],
            f_in=[p.vr("F")],
            f_out=[c.vr("F")],
        )

    @staticmethod
    def _trace(t, plant_rows, ctl_rows, status, applied=None):
        out = LoopTrace(t=np.asarray(t, dtype=float))
        pr, cr = np.asarray(plant_rows, dtype=float), np.asarray(ctl_rows, dtype=float)
        for i, n in enumerate(PLANT_RECORD):
            out[n] = pr[:, i]
        for i, n in enumerate(CONTROLLER_RECORD):
            out[n] = cr[:, i]
        out["status"] = np.asarray(status, dtype=int)
        if applied is not None:
            out["F_applied"] = np.asarray(applied, dtype=float)
        return out

    def _zero_delay(self, plant, ctl, stop_time, h):
        v = self._vrs()
        P, C = plant.slave, ctl.slave
        n = int(round(stop_time / h))
        t, prow, crow, st = [], [], [], []
        for k in range(n + 1):
            tk = k * h
            C.setReal(v["ctl_in"], P.getReal(v["sensed"]))
            cmd = C.getReal(v["ctl_rec"])
            P.setReal(v["f_in"], cmd[:1])
            t.append(tk)
            prow.append(P.getReal(v["plant_rec"]))
            crow.append(cmd)
            st.append(C.getInteger(v["status"])[0])
            if k == n:
                break
            P.doStep(tk, h)
            C.doStep(tk, h)
        return self._trace(t, prow, crow, st)

    def _fmpy_ssp(self, plant, ctl, stop_time, h):
        v = self._vrs()
        P, C = plant.slave, ctl.slave
        f_conn = [0.0]                      # plant.F connector
        in_conn = [0.0, 0.0, 0.0, 0.0]      # controller input connectors
        t, prow, crow, st, applied = [], [], [], [], []
        time = 0.0
        while time < stop_time:
            P.setReal(v["f_in"], f_conn)
            applied.append(f_conn[0])
            P.doStep(time, h)
            sensed = P.getReal(v["sensed"])
            C.setReal(v["ctl_in"], in_conn)
            C.doStep(time, h)
            f_out = C.getReal(v["f_out"])
            in_conn, f_conn = list(sensed), list(f_out)
            t.append(time)
            prow.append(P.getReal(v["plant_rec"]))
            crow.append(C.getReal(v["ctl_rec"]))
            st.append(C.getInteger(v["status"])[0])
            time += h
        return self._trace(t, prow, crow, st, applied)

    def _libcosim(self, plant, ctl, stop_time, h):
        v = self._vrs()
        P, C = plant.slave, ctl.slave
        h_ns = int(round(h * 1e9))
        n = int(round(stop_time * 1e9)) // h_ns
        C.setReal(v["ctl_in"], P.getReal(v["sensed"]))
        f_conn = C.getReal(v["f_out"])
        t, prow, crow, st, applied = [], [], [], [], []
        for k in range(n):
            # libcosim: doStep(t, h) with t = k h_ns / 1e9 and h = t_k+1 - t_k in double
            tk = (k * h_ns) / 1e9
            hk = ((k + 1) * h_ns) / 1e9 - tk
            P.setReal(v["f_in"], f_conn)
            applied.append(f_conn[0])
            P.doStep(tk, hk)
            C.doStep(tk, hk)
            sensed = P.getReal(v["sensed"])
            f_conn = C.getReal(v["f_out"])
            t.append(((k + 1) * h_ns) / 1e9)
            prow.append(P.getReal(v["plant_rec"]))
            crow.append(C.getReal(v["ctl_rec"]))
            st.append(C.getInteger(v["status"])[0])
            C.setReal(v["ctl_in"], sensed)
        return self._trace(t, prow, crow, st, applied)


class LoopRuns:
    """Memoised closed-loop runs, shared by the test modules of a session."""

    def __init__(self, loop: ClosedLoop, sets: dict):
        self.loop = loop
        self.sets = sets
        self._cache = {}

    def __call__(self, set_name, scheme="zero_delay") -> LoopTrace:
        key = (set_name, scheme)
        if key not in self._cache:
            assert set_name in self.sets, (
                f"parameter set {set_name!r} is not in {SSP_NAME} (has: {sorted(self.sets)})")
            self._cache[key] = self.loop.run(self.sets[set_name], scheme)
        return self._cache[key]


@pytest.fixture(scope="session")
def loop_runs(plant_slave, controller, ssp_parameter_sets) -> LoopRuns:
    """loop_runs(set_name, scheme="zero_delay") -> LoopTrace, computed once per session."""
    return LoopRuns(ClosedLoop(plant_slave, controller), ssp_parameter_sets)
