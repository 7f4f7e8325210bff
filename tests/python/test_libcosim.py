"""IPC_Plant.fmu under a second, independent FMI 2.0 master: libcosim.

libcosim (DNV / Open Simulation Platform) is driven through the PyPI package
``libcosimpy``, which bundles ``libcosimc.so``.  It is a different importer from
fmpy (it parses modelDescription.xml with FMI Library, keeps time as integer
nanoseconds, and calls the FMU from a worker thread), so agreement between the
two masters is evidence that the FMU does not depend on one master's habits.

How the master is used here (all learnt from libcosimpy's own source):

* ``CosimExecution.from_step_size(ns)``: fixed-step execution, step in ns.
* ``CosimLocalSlave`` + ``add_local_slave``: the FMU instance.
* parameters are set with ``CosimExecution.*_initial_value`` (libcosim calls
  fmi2Set* after fmi2Instantiate and again in initialisation mode);
* the input F is set with an override manipulator
  (``CosimManipulator.create_override`` + ``slave_real_values``), which libcosim
  applies (fmi2SetReal) before every fmi2DoStep;
* outputs come from a time-series observer (every communication point) and a
  last-value observer (end state).

Known libcosim limitation, found while writing this file: libcosim ignores
variables of type Enumeration.  When it loads the FMU it logs

    [warning] FMI 2.0 Enumeration variable type not supported, variable with
    name friction_model will be ignored

and ``friction_model`` is then missing from the slave's variable list, so
neither ``integer_initial_value(slave, 17, 1)`` ("Variable with value reference
17 and type integer not found in model description for plant"), nor the
override manipulator ("Can't find variable with reference: 17 and type:
integer"), nor an OspSystemStructure.xml <InitialValue> ("Invalid system
structure: No such variable: plant:friction_model") can set it.  The FMU is
within the standard here (Enumeration is an FMI 2.0 type set with
fmi2SetInteger); the friction test therefore runs libcosim on a copy of the FMU
whose modelDescription.xml declares ``friction_model`` as <Integer> (same
binary, same value reference, same start value).  If a future libcosim exposes
the enumeration, the unmodified FMU is used instead.

libcosimpy quirk: ``time_series_real_samples`` drops as many trailing samples
as there are zeros in the step-number array, so a read that starts at step 0
loses its last sample; samples are therefore read from step 1 on.
"""

from __future__ import annotations

import re
import zipfile

import numpy as np
import pytest

from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimEnums import CosimErrorCode, CosimExecutionState, CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

import reference as R

NS_PER_S = 1_000_000_000
STATE = ("x", "x_dot", "theta", "theta_dot")
T_FREE_FALL = 0.8
THETA0 = 0.1
FREE_FALL_STEPS = [1e-3, 1e-2]

# What libcosim says when it drops an Enumeration variable (seen with libcosimpy 0.0.6).
ENUM_IGNORED_RE = re.compile(
    r"Enumeration variable type not supported, variable with name (\S+) will be ignored")
# Lines of libcosim's log at level warning, error or fatal.
LOG_PROBLEM_RE = re.compile(r"^\[[^\]]*\] \[[^\]]*\] \[(warning|error|fatal)\]\s*(.*)$",
                            re.MULTILINE)

_TYPE_NAMES = {"Real": CosimVariableType.REAL, "Integer": CosimVariableType.INTEGER,
               "Boolean": CosimVariableType.BOOLEAN, "String": CosimVariableType.STRING}


def ns(seconds: float) -> int:
    return int(round(seconds * NS_PER_S))


@pytest.fixture(scope="module", autouse=True)
def _libcosim_log_level():
    """libcosim writes its log to the process's stdout; keep it to warnings and
    worse (pytest's capfd then shows it with a failing test)."""
    log_output_level(CosimLogLevel.WARNING)
    yield


# --------------------------------------------------------------------------
# A small driver around libcosimpy
# --------------------------------------------------------------------------

class CosimRun:
    """One libcosim execution with one IPC_Plant slave, an override manipulator
    for inputs, a last-value observer and a time-series observer."""

    def __init__(self, fmu_path, step: float, instance_name: str = "plant"):
        self.step_ns = ns(step)
        assert self.step_ns > 0
        self.execution = CosimExecution.from_step_size(self.step_ns)
        self.slave = CosimLocalSlave(fmu_path=str(fmu_path), instance_name=instance_name)
        assert self.slave.ptr(), f"libcosim could not load {fmu_path}: {get_last_error_message()}"
        self.index = self.execution.add_local_slave(self.slave)
        assert self.index >= 0, f"add_local_slave failed: {get_last_error_message()}"
        self.variables = {v.name.decode(): v for v in self.execution.slave_variables(self.index)}
        self.override = CosimManipulator.create_override()
        self.last = CosimObserver.create_last_value()
        self.series = CosimObserver.create_time_series()
        assert self.execution.add_manipulator(self.override), get_last_error_message()
        assert self.execution.add_observer(self.last), get_last_error_message()
        assert self.execution.add_observer(self.series), get_last_error_message()
        self.steps_done = 0
        self.observed: list[str] = []

    # ---- variables, by name (value references come from libcosim's own list) ----
    def var(self, name):
        try:
            return self.variables[name]
        except KeyError:
            raise AssertionError(f"libcosim does not expose variable {name!r} "
                                 f"(it has: {sorted(self.variables)})") from None

    def vr(self, name) -> int:
        return int(self.var(name).reference)

    def vtype(self, name) -> CosimVariableType:
        return CosimVariableType(self.var(name).type)

    # ---- set-up ---------------------------------------------------------------
    def initial(self, values: dict):
        """Start values via the execution's initial-value API."""
        for name, value in values.items():
            t, vr = self.vtype(name), self.vr(name)
            if t == CosimVariableType.REAL:
                ok = self.execution.real_initial_value(self.index, vr, float(value))
            elif t == CosimVariableType.INTEGER:
                ok = self.execution.integer_initial_value(self.index, vr, int(value))
            elif t == CosimVariableType.BOOLEAN:
                ok = self.execution.boolean_initial_value(self.index, vr, bool(value))
            else:
                raise TypeError(f"unsupported type {t} of {name}")
            assert ok, f"libcosim refused initial value {name} = {value!r}: {get_last_error_message()}"

    def set_input(self, name, value: float):
        """Real input through the override manipulator (applied before each step)."""
        assert self.vtype(name) == CosimVariableType.REAL
        ok = self.override.slave_real_values(self.index, [self.vr(name)], [float(value)])
        assert ok, f"override of {name} failed: {get_last_error_message()}"

    def observe(self, names):
        for name in names:
            assert self.vtype(name) == CosimVariableType.REAL
            ok = self.series.start_time_series(self.index, self.vr(name), CosimVariableType.REAL)
            assert ok, f"time series of {name} failed: {get_last_error_message()}"
            self.observed.append(name)

    # ---- running ----------------------------------------------------------------
    def run(self, t_end: float):
        n = int(round(ns(t_end) / self.step_ns)) - self.steps_done
        assert n > 0
        ok = self.execution.step(n)
        status = self.execution.status()
        assert ok and CosimErrorCode(status.error_code) == CosimErrorCode.SUCCESS, (
            f"libcosim step failed: {get_last_error_message()} ({status!r})")
        assert CosimExecutionState(status.state) != CosimExecutionState.ERROR
        self.steps_done += n
        assert status.current_time == self.steps_done * self.step_ns
        return self

    # ---- results ----------------------------------------------------------------
    def samples(self, name):
        """(t [s], values) of an observed Real at the communication points after
        steps 1..steps_done (read from step 1: see the libcosimpy quirk above)."""
        n = self.steps_done
        t_ns, steps, values = self.series.time_series_real_samples(
            self.index, self.vr(name), from_step=1, sample_count=n)
        assert list(steps) == list(range(1, n + 1)), (
            f"time series of {name}: expected steps 1..{n}, got {len(steps)} samples "
            f"({list(steps[:3])}...{list(steps[-3:])})")
        t_ns = np.asarray(t_ns, dtype=np.int64)
        assert np.array_equal(t_ns, np.arange(1, n + 1, dtype=np.int64) * self.step_ns)
        return t_ns / NS_PER_S, np.asarray(values, dtype=float)

    def trajectory(self):
        """(t, {name: values}) of all observed Reals at the communication points after each step."""
        out = {}
        t = None
        for name in self.observed:
            ts, vals = self.samples(name)
            t = ts if t is None else t
            out[name] = vals
        return t, out

    def final(self, names):
        """End values from the last-value observer, by name."""
        result = {}
        for name in names:
            t, vr = self.vtype(name), self.vr(name)
            if t == CosimVariableType.REAL:
                result[name] = self.last.last_real_values(self.index, [vr])[0]
            elif t == CosimVariableType.INTEGER:
                result[name] = self.last.last_integer_values(self.index, [vr])[0]
            elif t == CosimVariableType.BOOLEAN:
                result[name] = bool(self.last.last_boolean_values(self.index, [vr])[0])
            else:
                raise TypeError(f"unsupported type {t} of {name}")
        return result

    def close(self):
        # The execution first: it owns the FMU instance (fmi2Terminate/FreeInstance).
        for attr in ("execution", "series", "last", "override", "slave"):
            if hasattr(self, attr):
                delattr(self, attr)


@pytest.fixture
def cosim_runs():
    """Factory cosim_runs(fmu_path, step) -> CosimRun; all are closed afterwards."""
    made = []

    def factory(fmu_path, step, instance_name="plant"):
        run = CosimRun(fmu_path, step, instance_name)
        made.append(run)
        return run

    yield factory
    for run in made:
        run.close()


def libcosim_problems(text: str):
    """(level, message) of every warning/error/fatal line in libcosim's log."""
    return [(m.group(1), m.group(2).strip()) for m in LOG_PROBLEM_RE.finditer(text)]


def free_fall(cosim_runs, fmu_path, h):
    run = cosim_runs(fmu_path, h)
    run.initial({"theta0": THETA0})
    run.set_input("F", 0.0)
    run.observe(STATE)
    return run.run(T_FREE_FALL)


# --------------------------------------------------------------------------
# Loading: what libcosim sees in the FMU and what it complains about
# --------------------------------------------------------------------------

def test_libcosim_loads_plant_and_sees_its_variables(plant, plant_fmu, cosim_runs, capfd):
    """libcosim imports the FMU, exposes every variable with the value reference
    and type of modelDescription.xml, runs it, and logs no warning or error
    except that it drops Enumeration variables (a libcosim limitation)."""
    capfd.readouterr()
    run = cosim_runs(plant_fmu, 1e-2)
    run.initial({"theta0": THETA0})
    run.set_input("F", 0.0)
    run.run(0.1)
    run.close()
    log = capfd.readouterr().out

    enum_vars = {v.name for v in plant.md.modelVariables if v.type == "Enumeration"}
    ignored = set(ENUM_IGNORED_RE.findall(log))
    assert ignored <= enum_vars, f"libcosim ignored non-Enumeration variables {ignored - enum_vars}"

    seen = cosim_runs(plant_fmu, 1e-2).variables
    for v in plant.md.modelVariables:
        if v.name in ignored:
            assert v.name not in seen
            continue
        assert v.name in seen, f"libcosim does not expose {v.name} (and did not say why)"
        lv = seen[v.name]
        assert lv.reference == v.valueReference, (v.name, lv.reference, v.valueReference)
        expected_type = CosimVariableType.INTEGER if v.type == "Enumeration" else _TYPE_NAMES[v.type]
        assert CosimVariableType(lv.type) == expected_type, (v.name, lv.type, v.type)
    assert set(seen) <= {v.name for v in plant.md.modelVariables}

    others = [(lvl, msg) for lvl, msg in libcosim_problems(log) if not ENUM_IGNORED_RE.search(msg)]
    assert not others, "libcosim complained about the FMU:\n" + "\n".join(
        f"  [{lvl}] {msg}" for lvl, msg in others)


# --------------------------------------------------------------------------
# 1. Free fall under libcosim vs the independent eq. 3 integration
# --------------------------------------------------------------------------

@pytest.mark.parametrize("h", FREE_FALL_STEPS, ids=lambda h: f"h={h:g}")
def test_libcosim_free_fall_matches_reference(plant_fmu, cosim_runs, h):
    run = free_fall(cosim_runs, plant_fmu, h)
    t, traj = run.trajectory()
    n = int(round(T_FREE_FALL / h))
    assert len(t) == n and t[-1] == pytest.approx(T_FREE_FALL, abs=1e-15)

    ref = R.simulate_eq3(R.Params(theta0=THETA0), np.concatenate(([0.0], t)), 0.0)
    errs = {}
    for name in STATE:
        d = np.abs(traj[name] - ref[name][1:])
        k = int(np.argmax(d))
        errs[name] = (float(d[k]), float(t[k]))
    bad = {k: v for k, v in errs.items() if not v[0] < 1e-6}
    assert not bad, "libcosim trajectory deviates from eq. 3 by more than 1e-6: " + ", ".join(
        f"{k}: {e:.3e} at t={tk:.3f}" for k, (e, tk) in bad.items())

    end = run.final(STATE + ("F", "cart_stuck"))
    assert end["F"] == 0.0 and end["cart_stuck"] is False
    for name in STATE:
        assert end[name] == traj[name][-1], f"last-value and time-series observers disagree on {name}"
        assert abs(end[name] - ref[name][-1]) < 1e-6, (
            f"{name}(0.8) = {end[name]!r}, reference {ref[name][-1]!r}")
    # the scenario is not trivial: the pendulum has fallen far and the cart moved
    assert abs(end["theta"]) > 1.0 and np.abs(traj["x"]).max() > 0.01, end


# --------------------------------------------------------------------------
# 2. Paper friction (stiction at 5 N, sliding at 20 N) under libcosim
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def friction_fmu(plant, plant_fmu, tmp_path_factory):
    """The FMU libcosim can set friction_model on: the original if libcosim exposes
    friction_model, otherwise a copy whose modelDescription.xml declares the
    Enumeration variables as Integer (binary untouched)."""
    probe = CosimRun(plant_fmu, 1e-2)
    exposed = "friction_model" in probe.variables
    probe.close()
    if exposed:
        return plant_fmu

    enum_vars = [v.name for v in plant.md.modelVariables if v.type == "Enumeration"]
    assert "friction_model" in enum_vars
    out = tmp_path_factory.mktemp("libcosim_fmu") / plant_fmu.name
    with zipfile.ZipFile(plant_fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                xml = data.decode("utf-8")
                for name in enum_vars:
                    pat = re.compile(r'(<ScalarVariable\b[^>]*\bname="' + re.escape(name)
                                     + r'"[^>]*>\s*)<Enumeration\b([^>]*?)(/?>)')
                    xml, count = pat.subn(
                        lambda m: m.group(1) + "<Integer"
                        + re.sub(r'\s+declaredType="[^"]*"', "", m.group(2)) + m.group(3), xml)
                    assert count == 1, f"could not re-declare {name} as Integer"
                data = xml.encode("utf-8")
            zout.writestr(info, data)
    return out


def paper_friction_run(cosim_runs, fmu_path, force, t_end=1.0, h=1e-2):
    run = cosim_runs(fmu_path, h)
    run.initial({"friction_model": R.FRICTION_PAPER, "theta0": 0.0, "x0": 0.0})
    run.set_input("F", force)
    run.observe(STATE + ("F_friction",))
    return run.run(t_end)


def test_libcosim_paper_friction_holds_5N(friction_fmu, cosim_runs):
    run = paper_friction_run(cosim_runs, friction_fmu, 5.0)
    assert R.friction_level(R.Params(friction_model=R.FRICTION_PAPER), 0.0) > 5.0
    end = run.final(STATE + ("F", "F_friction", "cart_stuck", "friction_model"))
    assert end["friction_model"] == R.FRICTION_PAPER, "friction_model did not reach the FMU"
    assert end["F"] == 5.0, "the master's 5 N did not reach the FMU"
    assert end["x"] == 0.0 and end["x_dot"] == 0.0, f"cart moved under 5 N: {end}"
    assert end["cart_stuck"] is True, end
    assert end["F_friction"] == -5.0, f"rail force should hold the 5 N exactly: {end}"
    t, traj = run.trajectory()
    assert np.all(traj["x"] == 0.0) and np.all(traj["x_dot"] == 0.0), (
        f"cart moved at some communication point: max |x| {np.abs(traj['x']).max():.3e}")


def test_libcosim_paper_friction_slides_at_20N(friction_fmu, cosim_runs):
    run = paper_friction_run(cosim_runs, friction_fmu, 20.0)
    end = run.final(STATE + ("F", "F_friction", "cart_stuck", "friction_model"))
    assert end["friction_model"] == R.FRICTION_PAPER and end["F"] == 20.0
    assert end["x"] > 0.01, f"cart did not move under 20 N: {end}"
    assert end["x_dot"] > 0.0 and end["cart_stuck"] is False, end
    # and it slides as the independent hybrid reference says
    t, traj = run.trajectory()
    ref = R.simulate(R.Params(friction_model=R.FRICTION_PAPER), np.concatenate(([0.0], t)), 20.0)
    for name in STATE:
        err = np.abs(traj[name] - ref[name][1:]).max()
        assert err < 1e-6, f"{name} deviates from the hybrid reference by {err:.3e}"


def test_libcosim_without_friction_moves_at_5N(friction_fmu, cosim_runs):
    """Control for the stiction test: the same FMU with friction_model = 0
    (its start value) does move under 5 N, so the 'stuck' result above is the
    friction model's doing and not an input that never arrived."""
    run = cosim_runs(friction_fmu, 1e-2)
    run.initial({"theta0": 0.0})
    run.set_input("F", 5.0)
    run.run(1.0)
    end = run.final(("x", "cart_stuck", "friction_model"))
    assert end["friction_model"] == R.FRICTION_NONE
    assert end["x"] > 0.5 and end["cart_stuck"] is False, end


# --------------------------------------------------------------------------
# 3. fmpy and libcosim agree
# --------------------------------------------------------------------------

@pytest.mark.parametrize("h", FREE_FALL_STEPS, ids=lambda h: f"h={h:g}")
def test_fmpy_and_libcosim_agree(plant_fmu, cosim_runs, new_instance, h):
    run = free_fall(cosim_runs, plant_fmu, h)
    t, traj = run.trajectory()
    end = run.final(STATE)

    inst = new_instance()
    inst.initialize({"theta0": THETA0})
    # the same communication points as libcosim's (k * h_ns / 1e9)
    fm = inst.run_grid(np.concatenate(([0.0], t)), 0.0)

    final_diff = {name: abs(fm[name][-1] - end[name]) for name in STATE}
    traj_diff = {name: float(np.abs(fm[name][1:] - traj[name]).max()) for name in STATE}
    assert all(d < 1e-12 for d in final_diff.values()), (
        "final state differs between fmpy and libcosim: "
        + ", ".join(f"{k}: {d:.3e}" for k, d in final_diff.items()))
    assert all(d < 1e-12 for d in traj_diff.values()), (
        "trajectories differ between fmpy and libcosim: "
        + ", ".join(f"{k}: {d:.3e}" for k, d in traj_diff.items()))
