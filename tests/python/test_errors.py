"""Bad calls: each must return fmi2Error (fmpy raises FMICallException with the
status), log an fmi2Error message through the logger callback although
loggingOn = False, leave the process alive, and not affect a new instance."""

import ctypes
import math
import pathlib
import re
import subprocess
import sys
import textwrap

import pytest

from fmpy.fmi2 import fmi2CoSimulation, fmi2ModelExchange

from conftest import (
    ALL_LOGS,
    FMI2_ERROR,
    FMI2_OK,
    LOGS_BY_INSTANCE,
    assert_error_logged,
    assert_fresh_instance_works,
    expect_fmi_error,
    format_logs,
    make_callbacks,
)

HERE = pathlib.Path(__file__).resolve().parent


def initialized(new_instance, params=None):
    inst = new_instance()
    inst.initialize(params or {"theta0": 0.1})
    return inst


def finish(inst, plant):
    inst.free()
    assert_fresh_instance_works(plant)


# ------------------------------------------------------------------ state machine

def test_do_step_before_initialization(new_instance, plant):
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    expect_fmi_error(inst.slave.doStep, 0.0, 0.01)
    hits = assert_error_logged(inst, [r"dostep"], what="doStep in state Instantiated")
    assert any(re.search(r"instantiated", r.message, re.I) for r in hits), (
        "the message should name the current state (Instantiated):\n" + format_logs(hits))
    finish(inst, plant)


def test_do_step_in_initialization_mode(new_instance, plant):
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    expect_fmi_error(inst.slave.doStep, 0.0, 0.01)
    hits = assert_error_logged(inst, [r"dostep"], what="doStep in initialization mode")
    assert any(re.search(r"initiali[sz]ation", r.message, re.I) for r in hits), format_logs(hits)
    finish(inst, plant)


def test_do_step_after_terminate(new_instance, plant):
    inst = initialized(new_instance)
    inst.run(0.05, 0.01)
    inst.slave.terminate()
    expect_fmi_error(inst.slave.doStep, inst.time, 0.01)
    hits = assert_error_logged(inst, [r"dostep"], what="doStep after terminate")
    assert any(re.search(r"terminated", r.message, re.I) for r in hits), format_logs(hits)
    finish(inst, plant)


def test_negative_step_size(new_instance, plant):
    inst = initialized(new_instance)
    expect_fmi_error(inst.slave.doStep, 0.0, -0.01)
    assert_error_logged(inst, [r"step ?size", r"communicationStepSize", r"negative", r"dostep"],
                        what="doStep with h < 0")
    finish(inst, plant)


# ------------------------------------------------------------------ value references

def _unused_vr(plant):
    return max(v.valueReference for v in plant.md.modelVariables) + 12345


@pytest.mark.parametrize("op", ["getReal", "setReal", "getBoolean", "getInteger"])
def test_unknown_value_reference(new_instance, plant, op):
    inst = initialized(new_instance)
    vr = _unused_vr(plant)
    f = getattr(inst.slave, op)
    args = ([vr], [1.0]) if op == "setReal" else ([vr],)
    expect_fmi_error(f, *args)
    assert_error_logged(inst, [r"value ?reference", str(vr)], what=f"{op}([{vr}])")
    finish(inst, plant)


def _vr_shared(plant, vr, types):
    return [v.name for v in plant.md.modelVariables
            if v.valueReference == vr and v.type in types]


def test_get_real_on_boolean_variable(new_instance, plant):
    vr = plant.vr("cart_stuck")
    clash = _vr_shared(plant, vr, ("Real",))
    if clash:
        pytest.skip(f"cart_stuck shares value reference {vr} with Real {clash} "
                    "(legal in FMI 2.0), so getReal on it is not an error")
    inst = initialized(new_instance)
    expect_fmi_error(inst.slave.getReal, [vr])
    assert_error_logged(inst, [r"cart_stuck", r"boolean", r"type"], what="getReal(cart_stuck)")
    finish(inst, plant)


def test_get_boolean_on_real_variable(new_instance, plant):
    vr = plant.vr("theta")
    clash = _vr_shared(plant, vr, ("Boolean",))
    if clash:
        pytest.skip(f"theta shares value reference {vr} with Boolean {clash}")
    inst = initialized(new_instance)
    expect_fmi_error(inst.slave.getBoolean, [vr])
    assert_error_logged(inst, [r"theta", r"real", r"type"], what="getBoolean(theta)")
    finish(inst, plant)


# ------------------------------------------------------------------ values

@pytest.mark.parametrize("value,pattern", [(math.nan, r"nan|finite"),
                                           (math.inf, r"inf|finite"),
                                           (-math.inf, r"inf|finite")],
                         ids=["NaN", "+Inf", "-Inf"])
def test_non_finite_force_rejected(new_instance, plant, value, pattern):
    inst = initialized(new_instance)
    expect_fmi_error(inst.slave.setReal, [plant.vr("F")], [value])
    assert_error_logged(inst, [pattern], what=f"setReal(F, {value})")
    finish(inst, plant)


def test_non_finite_force_rejected_in_initialization_mode(new_instance, plant):
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    expect_fmi_error(inst.slave.setReal, [plant.vr("F")], [math.nan])
    assert_error_logged(inst, [r"nan|finite"], what="setReal(F, NaN) in initialization mode")
    finish(inst, plant)


@pytest.mark.parametrize("name", ["x", "theta_meas", "F_friction"])
def test_setting_an_output_rejected(new_instance, plant, name):
    inst = initialized(new_instance)
    expect_fmi_error(inst.slave.setReal, [plant.vr(name)], [1.0])
    assert_error_logged(inst, [rf"\b{name}\b", r"output", r"causality"],
                        what=f"setReal({name})")
    finish(inst, plant)


def test_setting_cart_stuck_rejected(new_instance, plant):
    inst = initialized(new_instance)
    expect_fmi_error(inst.slave.setBoolean, [plant.vr("cart_stuck")], [1])
    assert_error_logged(inst, [r"cart_stuck", r"output"], what="setBoolean(cart_stuck)")
    finish(inst, plant)


@pytest.mark.parametrize("name,value", [("cart_mass", 3.0), ("theta0", 0.2),
                                        ("friction_model", 1), ("end_stops", True),
                                        ("noise_seed", 5)])
def test_fixed_parameter_after_initialization(new_instance, plant, name, value):
    inst = initialized(new_instance)
    n_before = len(inst.logs)
    with pytest.raises(Exception) as info:
        inst.set({name: value})
    assert getattr(info.value, "status", None) == FMI2_ERROR, repr(info.value)
    assert_error_logged(inst, [rf"\b{name}\b"], since=n_before, what=f"set {name} after init")
    finish(inst, plant)


def test_negative_cart_mass_refused_at_exit_initialization(new_instance, plant):
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set({"cart_mass": -1.0})  # accepted by set ...
    expect_fmi_error(inst.slave.exitInitializationMode)  # ... refused here
    assert_error_logged(inst, [r"cart_mass"], what="exitInitializationMode with cart_mass < 0")
    finish(inst, plant)


@pytest.mark.parametrize("name,value", [("pendulum_length", 0.0), ("pendulum_mass", -0.5),
                                        ("friction_model", 7), ("integrator_tolerance", -1.0),
                                        ("rail_half_length", -1.0)])
def test_invalid_parameter_refused(new_instance, plant, name, value):
    """Either the set or exitInitializationMode must fail, naming the parameter."""
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    try:
        inst.set({name: value})
    except Exception as e:
        assert getattr(e, "status", None) == FMI2_ERROR, repr(e)
    else:
        expect_fmi_error(inst.slave.exitInitializationMode)
    assert_error_logged(inst, [rf"\b{name}\b"], what=f"{name} = {value}")
    finish(inst, plant)


# ------------------------------------------------------------------ NULL pointers (raw calls)

@pytest.mark.parametrize("fname,ctype", [("fmi2GetReal", ctypes.c_double),
                                         ("fmi2SetReal", ctypes.c_double),
                                         ("fmi2GetBoolean", ctypes.c_int),
                                         ("fmi2SetInteger", ctypes.c_int)])
def test_null_value_reference_array(new_instance, plant, fname, ctype):
    inst = initialized(new_instance)
    buf = (ctype * 1)()
    status = inst.raw(fname)(inst.component, None, 1, buf)
    assert status == FMI2_ERROR, f"{fname}(vr=NULL, nvr=1) returned {status}"
    assert_error_logged(inst, [r"null"], what=f"{fname}(vr=NULL)")
    finish(inst, plant)


@pytest.mark.parametrize("fname", ["fmi2GetReal", "fmi2SetReal"])
def test_null_value_array(new_instance, plant, fname):
    inst = initialized(new_instance)
    vr = (ctypes.c_uint * 1)(plant.vr("x") if fname == "fmi2GetReal" else plant.vr("F"))
    status = inst.raw(fname)(inst.component, vr, 1, None)
    assert status == FMI2_ERROR, f"{fname}(value=NULL, nvr=1) returned {status}"
    assert_error_logged(inst, [r"null"], what=f"{fname}(value=NULL)")
    finish(inst, plant)


def test_null_arrays_with_zero_count_are_fine(new_instance):
    inst = initialized(new_instance)
    for fname in ("fmi2GetReal", "fmi2SetReal", "fmi2GetBoolean", "fmi2GetInteger"):
        assert inst.raw(fname)(inst.component, None, 0, None) == FMI2_OK, fname
    inst.run(0.05, 0.01)


# ------------------------------------------------------------------ instantiate

def _raw_instantiate(plant, name, guid, fmu_type=fmi2CoSimulation):
    slave = plant.new_slave(name)
    cb = make_callbacks(0x77)
    uri = pathlib.Path(plant.unzipdir, "resources").as_uri().encode()
    comp = slave.fmi2Instantiate(name.encode(), fmu_type, guid.encode(), uri,
                                 ctypes.byref(cb), 0, 0)
    return slave, cb, comp


def test_wrong_guid_returns_null(plant):
    name = plant.next_name("badguid")
    slave, cb, comp = _raw_instantiate(plant, name, "{00000000-0000-0000-0000-000000000000}")
    try:
        assert comp is None, "fmi2Instantiate with a wrong GUID must return NULL"
        assert_error_logged(None, [r"guid"], name=name, what="fmi2Instantiate(wrong GUID)")
    finally:
        if comp is not None:
            slave.fmi2FreeInstance(comp)
        slave.freeLibrary()
    assert_fresh_instance_works(plant)


def test_model_exchange_type_is_instantiated(plant):
    """Model Exchange sits beside Co-Simulation (test_model_exchange.py runs it)."""
    name = plant.next_name("me")
    slave, cb, comp = _raw_instantiate(plant, name, plant.guid, fmi2ModelExchange)
    try:
        assert comp is not None, "fmi2Instantiate(fmi2ModelExchange) returned NULL:\n" + \
            format_logs(LOGS_BY_INSTANCE[name])
    finally:
        if comp is not None:
            slave.fmi2FreeInstance(comp)
        slave.freeLibrary()


def test_unknown_fmu_type_refused(plant):
    name = plant.next_name("badtype")
    slave, cb, comp = _raw_instantiate(plant, name, plant.guid, 2)
    try:
        assert comp is None, "fmi2Instantiate(fmuType = 2) must return NULL"
        assert_error_logged(None, [r"fmuType = 2.*model ?exchange.*co-?simulation"], name=name,
                            what="fmi2Instantiate(fmuType = 2)")
    finally:
        if comp is not None:
            slave.fmi2FreeInstance(comp)
        slave.freeLibrary()


def test_log_messages_are_printf_safe(plant):
    """The FMU passes messages with a format (e.g. "%s", msg): a GUID full of
    conversion specifiers comes back verbatim if it is echoed at all, and no
    message contains an unexpanded conversion."""
    name = plant.next_name("fmt")
    guid = "{bad%d%x%%guid}"
    slave, cb, comp = _raw_instantiate(plant, name, guid)
    try:
        assert comp is None
        recs = LOGS_BY_INSTANCE[name]
        assert recs, "no message logged for a wrong GUID"
        for r in recs:
            if "bad" in r.message:
                assert guid in r.message, f"message was mangled by printf: {r.message!r}"
    finally:
        slave.freeLibrary()


def test_no_unexpanded_format_specifiers(new_instance, plant):
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    with pytest.raises(Exception):
        inst.slave.doStep(0.0, 0.01)
    inst.free()
    inst = initialized(new_instance)
    for call in (lambda: inst.slave.getReal([_unused_vr(plant)]),
                 lambda: inst.slave.setReal([plant.vr("F")], [math.nan]),
                 lambda: inst.set({"cart_mass": 1.0})):
        with pytest.raises(Exception):
            call()
    msgs = [r.message for r in ALL_LOGS if r.instance and r.instance.startswith("ipc")]
    bad = [m for m in msgs if re.search(r"%[-+#0]*\d*(\.\d+)?(l|ll|z|h)?[sdiufgexXcp]", m)]
    assert not bad, "messages with unexpanded printf conversions:\n" + "\n".join(bad)


def test_logger_gets_instance_name_and_component_environment(new_instance):
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    with pytest.raises(Exception):
        inst.slave.doStep(0.0, 0.01)
    assert inst.logs, "nothing logged under the instance name"
    for r in inst.logs:
        assert r.env == inst.env, f"componentEnvironment {r.env!r}, expected {inst.env:#x}"
        assert r.instance == inst.name


# ------------------------------------------------------------------ logging switch

def _stick_slip_run(inst):
    inst.initialize({"friction_model": 1, "F": 20.0})
    inst.run(1.0, 0.01, force=lambda t: 20.0 if t < 0.3 - 1e-9 else 0.0)


def test_no_messages_when_logging_off(new_instance):
    inst = new_instance(logging_on=False)
    _stick_slip_run(inst)
    assert not inst.logs, "messages although loggingOn = False:\n" + format_logs(inst.logs)


def test_event_messages_when_logging_on(new_instance, plant):
    inst = new_instance(logging_on=True)
    _stick_slip_run(inst)
    info = [r for r in inst.logs if r.status == FMI2_OK]
    assert info, "loggingOn = True but no event message for the stick/slip transitions"
    cats = {c.name for c in plant.md.logCategories}
    if cats:
        unknown = {r.category for r in inst.logs} - cats
        assert not unknown, f"log categories {unknown} not declared in LogCategories {cats}"
    # and switching it off at run time silences them
    inst.slave.setDebugLogging(False, [])
    n = len(inst.logs)
    inst.run(inst.time + 1.0, 0.01, force=lambda t: 20.0 if t < 1.3 - 1e-9 else 0.0)
    assert len(inst.logs) == n, format_logs(inst.logs[n:])


# ------------------------------------------------------------------ crash-prone calls in a child process

CHILD_PRELUDE = """
import ctypes, pathlib, sys
sys.path.insert(0, {here!r})
import fmpy
from fmpy.fmi2 import FMU2Slave
md = fmpy.read_model_description({unzipdir!r}, validate=False)
slave = FMU2Slave(guid=md.guid, unzipDirectory={unzipdir!r},
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="child")
f = slave._functions
uri = pathlib.Path({unzipdir!r}, "resources").as_uri().encode()
"""


def _run_child(plant, body):
    code = CHILD_PRELUDE.format(here=str(HERE), unzipdir=plant.unzipdir) + textwrap.dedent(body)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    return proc


def test_null_component_is_rejected(plant):
    proc = _run_child(plant, """
        vr = (ctypes.c_uint * 1)(0); val = (ctypes.c_double * 1)()
        print("getReal", f["fmi2GetReal"](None, vr, 1, val))
        print("doStep", f["fmi2DoStep"](None, 0.0, 0.01, 1))
        print("exit", f["fmi2ExitInitializationMode"](None))
        f["fmi2FreeInstance"](None)
        print("done")
    """)
    assert proc.returncode == 0, f"child crashed (rc {proc.returncode}):\n{proc.stderr[-2000:]}"
    lines = dict(l.split() for l in proc.stdout.split("\n") if l.count(" ") == 1)
    for k in ("getReal", "doStep", "exit"):
        assert int(lines[k]) >= FMI2_ERROR, f"{k}(NULL component) returned {lines[k]}"
    assert "done" in proc.stdout


def test_instantiate_with_null_logger_does_not_crash(plant):
    proc = _run_child(plant, """
        from fmpy.fmi2 import fmi2CallbackFunctions
        cb = fmi2CallbackFunctions()  # all NULL: no logger, no allocator
        c = slave.fmi2Instantiate(b"child", 1, md.guid.encode(), uri, ctypes.byref(cb), 0, 0)
        print("component", "null" if c is None else "valid")
        if c is not None:
            # an error without a logger must still just return fmi2Error
            print("doStep", f["fmi2DoStep"](c, 0.0, 0.01, 1))
            f["fmi2FreeInstance"](c)
        c = slave.fmi2Instantiate(b"child", 1, md.guid.encode(), uri, None, 0, 0)
        print("nullcb", "null" if c is None else "valid")
        if c is not None:
            f["fmi2FreeInstance"](c)
        print("done")
    """)
    assert proc.returncode == 0, f"child crashed (rc {proc.returncode}):\n{proc.stderr[-2000:]}"
    assert "done" in proc.stdout, proc.stdout
    if "doStep" in proc.stdout:
        st = int(proc.stdout.split("doStep")[1].split()[0])
        assert st == FMI2_ERROR, proc.stdout


def test_free_then_new_instance_in_same_process(plant):
    """Many instantiate/free cycles in one process (library load/unload) keep working."""
    for _ in range(5):
        assert_fresh_instance_works(plant)


# ------------------------------------------------------------------ issue 13: what the fuzzer found

REAL_OUT = ["x", "x_dot", "theta", "theta_dot", "x_meas", "theta_meas", "F_friction", "F_drive"]


def _reals(inst, names):
    return dict(zip(names, inst.slave.getReal([inst.info.vr(n) for n in names])))


def _all_finite(values):
    return all(math.isfinite(v) for v in values.values())


@pytest.mark.parametrize("force", [1e94, -1e94, -sys.float_info.max, sys.float_info.max])
def test_absurd_finite_force_fails_the_step_and_keeps_the_state(new_instance, plant, force):
    """Issue 13.1: fmi2DoStep returned fmi2OK with -nan states for F around 1e94 or -DBL_MAX."""
    inst = initialized(new_instance)
    inst.run(0.02, 0.01)
    before = _reals(inst, REAL_OUT)
    inst.slave.setReal([plant.vr("F")], [force])
    status = inst.raw("fmi2DoStep")(inst.component, inst.time, 0.01, 1)
    after = _reals(inst, REAL_OUT)
    assert _all_finite(after), f"F = {force:g}: non-finite outputs {after}"
    if status in (FMI2_OK, 1):
        return  # a finite result is fine; NaN is not
    assert status == FMI2_ERROR, f"F = {force:g}: status {status}"
    assert_error_logged(inst, [r"not finite|NaN or infinite"], what=f"doStep with F = {force:g}")
    assert after == before, "the state before the step is kept"
    finish(inst, plant)


def test_step_of_dbl_max_is_refused(new_instance, plant):
    """Issue 13.1: h = DBL_MAX."""
    inst = initialized(new_instance)
    status = inst.raw("fmi2DoStep")(inst.component, 0.0, sys.float_info.max, 1)
    assert status in (2, FMI2_ERROR), f"h = DBL_MAX returned {status}"
    assert _all_finite(_reals(inst, REAL_OUT))
    finish(inst, plant)


def test_huge_initial_position_never_gives_nan_outputs(new_instance, plant):
    """Issue 13.1: x0 = DBL_MAX (with the paper friction cos(k x0) is NaN)."""
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set({"x0": sys.float_info.max, "friction_model": 1})
    assert _all_finite(_reals(inst, REAL_OUT)), "initialization mode"
    status = inst.raw("fmi2ExitInitializationMode")(inst.component)
    assert _all_finite(_reals(inst, REAL_OUT))
    if status == FMI2_OK:
        for k in range(3):
            st = inst.raw("fmi2DoStep")(inst.component, 0.01 * k, 0.01, 1)
            assert _all_finite(_reals(inst, REAL_OUT)), f"after step {k} (status {st})"
            if st != FMI2_OK:
                break
    else:
        assert status == FMI2_ERROR
        assert_error_logged(inst, [r"F_friction|x0"], what="x0 = DBL_MAX")
    finish(inst, plant)


def test_subnormal_resolution_is_refused_with_finite_initial_outputs(new_instance, plant):
    """Issue 13.1: theta_resolution = 5e-324 (allowed by its declared minimum 0) made
    theta_meas = inf."""
    inst = new_instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set({"theta_resolution": 5e-324, "theta0": 0.1})
    vals = _reals(inst, REAL_OUT)
    assert _all_finite(vals) and vals["theta_meas"] == 0.1, vals
    expect_fmi_error(inst.slave.exitInitializationMode)
    assert_error_logged(inst, [r"theta_resolution"], what="theta_resolution = 5e-324")
    finish(inst, plant)


@pytest.mark.parametrize("h", [1e3, 1e6])
def test_huge_step_is_discarded_at_its_start(new_instance, plant, h):
    """Issue 13.6: h = 1e3 to 1e6 s ran up to 12 s before a guard answered fmi2Error. Now the
    work bound (ipc-physics, scales with h) refuses it early with fmi2Discard; nothing of the
    step is done, so a master can retry shorter."""
    inst = initialized(new_instance, {"theta0": 0.1, "friction_model": 1})
    inst.run(0.02, 0.01)
    before = _reals(inst, REAL_OUT)
    status = inst.raw("fmi2DoStep")(inst.component, inst.time, h, 1)
    if status == FMI2_OK:
        # A long step the plant can do within its bound is fine, and finite.
        assert _all_finite(_reals(inst, REAL_OUT))
        return
    assert status == 2, f"h = {h:g}: status {status}"
    last = ctypes.c_double(-1.0)
    assert inst.raw("fmi2GetRealStatus")(inst.component, 2, ctypes.byref(last)) == FMI2_OK
    assert last.value == pytest.approx(inst.time), "fmi2LastSuccessfulTime is the start of the step"
    assert _reals(inst, REAL_OUT) == before
    inst.slave.terminate()
    finish(inst, plant)


def _child_controller(controller, body):
    code = CHILD_PRELUDE.format(here=str(HERE), unzipdir=controller.unzipdir) + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


def test_invalid_controller_set_up_shows_values_as_set_without_panic(controller):
    """Issue 13.2: F_max < 0 panicked in Controller::evaluate in Initialization Mode (Rust's
    default hook printed a backtrace on the host's stderr); torque_constant = -0 gave a NaN
    current with fmi2OK. Parameters are now checked before outputs are computed."""
    proc = _child_controller(controller, """
        from fmpy.fmi2 import fmi2CallbackFunctions
        md_vars = {v.name: v.valueReference for v in md.modelVariables}
        cb = fmi2CallbackFunctions()
        # The hardware values are checked in the simulation back-end too.
        for name, value in (("F_max", -1.0), ("F_max", 0.0), ("torque_constant", -0.0), ("io_timeout", -1.0),
                            ("x_counts_per_rev", 0.0), ("current_max", -2.0), ("x_limit", 0.0),
                            ("theta_limit", -0.1)):
            c = slave.fmi2Instantiate(b"child", 1, md.guid.encode(), uri, ctypes.byref(cb), 0, 0)
            f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0)
            f["fmi2EnterInitializationMode"](c)
            vr = (ctypes.c_uint * 1)(md_vars[name]); val = (ctypes.c_double * 1)(value)
            f["fmi2SetReal"](c, vr, 1, val)
            outs = ["F", "s", "current", "Psi_hat", "x_used"]
            vrs = (ctypes.c_uint * len(outs))(*[md_vars[o] for o in outs])
            got = (ctypes.c_double * len(outs))()
            st = f["fmi2GetReal"](c, vrs, len(outs), got)
            print(name, value, "get", st, *list(got))
            print(name, value, "exit", f["fmi2ExitInitializationMode"](c))
            f["fmi2FreeInstance"](c)
        print("done")
    """)
    assert proc.returncode == 0 and "done" in proc.stdout, proc.stderr[-2000:]
    assert "panicked" not in proc.stderr and "backtrace" not in proc.stderr, proc.stderr[-2000:]
    for line in proc.stdout.splitlines():
        parts = line.split()
        if len(parts) > 2 and parts[2] == "get":
            assert int(parts[3]) == FMI2_OK, line
            assert all(math.isfinite(float(x)) for x in parts[4:]), line
            assert float(parts[4]) == 0.0, f"no law evaluated with an invalid set-up: {line}"
        elif len(parts) > 2 and parts[2] == "exit":
            assert int(parts[3]) == FMI2_ERROR, f"invalid set-up accepted: {line}"


def test_get_string_does_not_copy_per_call(controller):
    """Issue 13.3: a 100 kB io_backend read by many fmi2GetString calls was copied for every
    value reference until allocation failed and Rust aborted the host."""
    proc = _child_controller(controller, """
        from fmpy.fmi2 import fmi2CallbackFunctions
        vr_backend = [v.valueReference for v in md.modelVariables if v.name == "io_backend"][0]
        cb = fmi2CallbackFunctions()
        c = slave.fmi2Instantiate(b"child", 1, md.guid.encode(), uri, ctypes.byref(cb), 0, 0)
        big = b"x" * 100_000
        vr = (ctypes.c_uint * 1)(vr_backend); val = (ctypes.c_char_p * 1)(big)
        print("set", f["fmi2SetString"](c, vr, 1, val))
        f["fmi2EnterInitializationMode"](c)
        n = 1_000_000
        vrs = (ctypes.c_uint * n)(*([vr_backend] * n))
        out = (ctypes.c_char_p * n)()
        for _ in range(20):
            st = f["fmi2GetString"](c, vrs, n, out)
        addrs = ctypes.cast(ctypes.pointer(out), ctypes.POINTER(ctypes.c_void_p * n)).contents
        print("get", st, len(set(addrs)), len(ctypes.string_at(addrs[0])))
        f["fmi2FreeInstance"](c)
        print("done")
    """)
    assert proc.returncode == 0 and "done" in proc.stdout, f"rc {proc.returncode}: {proc.stderr[-2000:]}"
    get = [l.split() for l in proc.stdout.splitlines() if l.startswith("get")][0]
    assert get[1:] == [str(FMI2_OK), "1", "100000"], get


def test_warnings_are_logged_only_by_calls_that_return_fmi2warning(new_controller, controller):
    """Issue 13.4: "force saturated" was logged 1,312 times under logStatusWarning while the
    calls returned fmi2OK. Saturation is designed behaviour (in the status output): it is an
    event now, and logStatusWarning only carries messages of calls that return fmi2Warning."""
    inst = new_controller(logging_on=True)
    inst.initialize({"F_max": 1.0})
    do_step, set_real = inst.raw("fmi2DoStep"), inst.raw("fmi2SetReal")
    vrs = (ctypes.c_uint * 2)(controller.vr("x"), controller.vr("theta"))
    saw_saturation = False
    for k in range(200):
        n = len(inst.logs)
        vals = (ctypes.c_double * 2)(0.3 * math.sin(0.1 * k), 0.2 * math.cos(0.13 * k))
        statuses = [set_real(inst.component, vrs, 2, vals), do_step(inst.component, k * 1e-3, 1e-3, 1)]
        new = inst.logs[n:]
        warned = [r for r in new if r.category == "logStatusWarning"]
        if warned:
            assert 1 in statuses, "logStatusWarning without fmi2Warning:\n" + format_logs(warned)
        saw_saturation |= any("saturated" in r.message and r.category == "logEvents" for r in new)
        assert all(s == FMI2_OK for s in statuses), f"step {k}: {statuses}\n" + format_logs(new)
    assert saw_saturation, "the saturation events are logged under logEvents"
    assert inst.get("status") in (0, 1)
