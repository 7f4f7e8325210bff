//! FMI 2.0 co-simulation state machine (FMI 2.0.x, section 4.2.4): every exported function in
//! every reachable state is accepted exactly when the standard's table allows it; otherwise it
//! returns fmi2Error and logs a message that names the function and the state.
//!
//! The expected table is transcribed here from the standard, not taken from the crate's
//! `allowed::` masks.

mod common;

use common::fmi2_c_abi::*;
use common::*;
use fmi_export::binding::*;
use std::ffi::c_char;
use std::ptr::null_mut;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum St {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}

/// The reachable states, in the column order of `TABLE`. (StepInProgress and StepCanceled need
/// an asynchronous fmi2DoStep, which this FMU does not have; Fatal is never entered.)
const STATES: [St; 6] =
    [St::Instantiated, St::InitializationMode, St::StepComplete, St::StepFailed, St::Terminated, St::Error];

impl St {
    /// The state's name as the standard spells it.
    fn standard_name(self) -> &'static str {
        match self {
            St::Instantiated => "instantiated",
            St::InitializationMode => "initializationMode",
            St::StepComplete => "stepComplete",
            St::StepFailed => "stepFailed",
            St::Terminated => "terminated",
            St::Error => "error",
        }
    }
}

/// FMI 2.0 section 4.2.4, table "Co-Simulation: function calls allowed per state", restricted
/// to the reachable columns. `x` = allowed (for the get/set functions some only for certain
/// variables, see the footnotes of the table; the probe uses a variable that qualifies).
///
/// Columns: instantiated, initializationMode, stepComplete, stepFailed, terminated, error.
const TABLE: &[(&str, &str)] = &[
    ("fmi2SetDebugLogging", "x x x x x x"),
    ("fmi2SetupExperiment", "x . . . . ."),
    ("fmi2EnterInitializationMode", "x . . . . ."),
    ("fmi2ExitInitializationMode", ". x . . . ."),
    ("fmi2Terminate", ". . x x . ."),
    ("fmi2Reset", "x x x x x x"),
    ("fmi2GetReal", ". x x x x x"),
    ("fmi2GetInteger", ". x x x x x"),
    ("fmi2GetBoolean", ". x x x x x"),
    ("fmi2GetString", ". x x x x x"),
    ("fmi2SetReal", "x x x . . ."),
    ("fmi2SetInteger", "x x x . . ."),
    ("fmi2SetBoolean", "x x x . . ."),
    ("fmi2SetString", "x x x . . ."),
    ("fmi2GetFMUstate", "x x x x x x"),
    ("fmi2SetFMUstate", "x x x x x x"),
    ("fmi2FreeFMUstate", "x x x x x x"),
    ("fmi2SerializedFMUstateSize", "x x x x x x"),
    ("fmi2SerializeFMUstate", "x x x x x x"),
    ("fmi2DeSerializeFMUstate", "x x x x x x"),
    ("fmi2GetDirectionalDerivative", ". x x x x x"),
    ("fmi2SetRealInputDerivatives", "x x x . . ."),
    ("fmi2GetRealOutputDerivatives", ". . x x x x"),
    ("fmi2DoStep", ". . x . . ."),
    ("fmi2CancelStep", ". . . . . ."), // only in stepInProgress
    ("fmi2GetStatus", ". . x x x ."),
    ("fmi2GetRealStatus", ". . x x x ."),
    ("fmi2GetIntegerStatus", ". . x x x ."),
    ("fmi2GetBooleanStatus", ". . x x x ."),
    ("fmi2GetStringStatus", ". . x x x ."),
];

/// Functions whose capability the model description declares absent: where the state allows
/// the call they fail with "not supported", which is not a state-machine refusal.
const UNSUPPORTED: &[&str] =
    &["fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives"];

fn allowed(function: &str, st: St) -> bool {
    let row = TABLE.iter().find(|(f, _)| *f == function).expect("function in table").1;
    let cols: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(cols.len(), STATES.len());
    let i = STATES.iter().position(|s| *s == st).unwrap();
    match cols[i] {
        "x" => true,
        "." => false,
        other => panic!("bad table entry {other}"),
    }
}

/// What a probe needs that must be made before the instance leaves Instantiated.
struct Ctx {
    state: fmi2FMUstate,
    bytes: Vec<u8>,
    /// States created by probes, freed afterwards.
    extra: Vec<fmi2FMUstate>,
}

/// A fresh instance driven into `st`, with an FMU state and its serialized form taken while it
/// was Instantiated. Logs are cleared afterwards.
fn prepare(st: St) -> (Fmu, Ctx) {
    let f = Fmu::new("sm", false);
    let (s, state) = f.get_state();
    assert_eq!(s, OK, "{}", f.log_text());
    let bytes = f.serialize(state);
    let ctx = Ctx { state, bytes, extra: Vec::new() };
    if st != St::Instantiated {
        assert_eq!(f.setup(0.0), OK);
        assert_eq!(f.enter(), OK);
    }
    match st {
        St::Instantiated | St::InitializationMode => {}
        St::StepComplete => assert_eq!(f.exit(), OK),
        St::StepFailed => {
            assert_eq!(f.exit(), OK);
            assert_eq!(f.set_real(&[vr::u], &[DISCARD_U]), OK);
            assert_eq!(f.step(0.0, 0.1), DISCARD, "{}", f.log_text());
        }
        St::Terminated => {
            assert_eq!(f.exit(), OK);
            assert_eq!(f.terminate(), OK);
        }
        St::Error => {
            assert_eq!(f.exit(), OK);
            // An invalid step size: the call fails and the instance enters the error state.
            assert_eq!(f.step(0.0, -1.0), ERROR);
        }
    }
    f.clear_logs();
    (f, ctx)
}

/// Call `function` with arguments that are valid wherever the state allows the call.
unsafe fn probe(function: &str, f: &Fmu, ctx: &mut Ctx) -> fmi2Status {
    let c = f.c;
    unsafe {
        match function {
            "fmi2SetDebugLogging" => {
                let cats = [c"logEvents".as_ptr()];
                fmi2SetDebugLogging(c, 1, 1, cats.as_ptr())
            }
            "fmi2SetupExperiment" => fmi2SetupExperiment(c, 1, 1e-6, 0.0, 1, 10.0),
            "fmi2EnterInitializationMode" => fmi2EnterInitializationMode(c),
            "fmi2ExitInitializationMode" => fmi2ExitInitializationMode(c),
            "fmi2Terminate" => fmi2Terminate(c),
            "fmi2Reset" => fmi2Reset(c),
            "fmi2GetReal" => {
                let mut v = [0.0; 2];
                fmi2GetReal(c, [vr::u, vr::y].as_ptr(), 2, v.as_mut_ptr())
            }
            "fmi2GetInteger" => {
                let mut v = [0; 2];
                fmi2GetInteger(c, [vr::substeps, vr::method].as_ptr(), 2, v.as_mut_ptr())
            }
            "fmi2GetBoolean" => {
                let mut v = [0; 1];
                fmi2GetBoolean(c, [vr::hold].as_ptr(), 1, v.as_mut_ptr())
            }
            "fmi2GetString" => {
                let mut v = [std::ptr::null(); 1];
                fmi2GetString(c, [vr::label].as_ptr(), 1, v.as_mut_ptr())
            }
            // Inputs and tunable parameters: settable in all three states that allow setting.
            "fmi2SetReal" => fmi2SetReal(c, [vr::u].as_ptr(), 1, [0.5].as_ptr()),
            "fmi2SetInteger" => fmi2SetInteger(c, [vr::substeps].as_ptr(), 1, [2].as_ptr()),
            "fmi2SetBoolean" => fmi2SetBoolean(c, [vr::hold].as_ptr(), 1, [0].as_ptr()),
            "fmi2SetString" => {
                let v = [c"probe".as_ptr()];
                fmi2SetString(c, [vr::label].as_ptr(), 1, v.as_ptr())
            }
            "fmi2GetFMUstate" => {
                let mut s: fmi2FMUstate = null_mut();
                let st = fmi2GetFMUstate(c, &mut s);
                if !s.is_null() {
                    ctx.extra.push(s);
                }
                st
            }
            "fmi2SetFMUstate" => fmi2SetFMUstate(c, ctx.state),
            "fmi2FreeFMUstate" => fmi2FreeFMUstate(c, &mut ctx.state),
            "fmi2SerializedFMUstateSize" => {
                let mut n = 0usize;
                fmi2SerializedFMUstateSize(c, ctx.state, &mut n)
            }
            "fmi2SerializeFMUstate" => {
                let mut buf = vec![0 as c_char; ctx.bytes.len()];
                fmi2SerializeFMUstate(c, ctx.state, buf.as_mut_ptr(), buf.len())
            }
            "fmi2DeSerializeFMUstate" => {
                let mut s: fmi2FMUstate = null_mut();
                let st = fmi2DeSerializeFMUstate(c, ctx.bytes.as_ptr() as *const c_char, ctx.bytes.len(), &mut s);
                if !s.is_null() {
                    ctx.extra.push(s);
                }
                st
            }
            "fmi2GetDirectionalDerivative" => {
                let mut dv = [0.0];
                fmi2GetDirectionalDerivative(
                    c,
                    [vr::yu].as_ptr(),
                    1,
                    [vr::u].as_ptr(),
                    1,
                    [1.0].as_ptr(),
                    dv.as_mut_ptr(),
                )
            }
            "fmi2SetRealInputDerivatives" => {
                fmi2SetRealInputDerivatives(c, [vr::u].as_ptr(), 1, [1].as_ptr(), [0.0].as_ptr())
            }
            "fmi2GetRealOutputDerivatives" => {
                let mut v = [0.0];
                fmi2GetRealOutputDerivatives(c, [vr::y].as_ptr(), 1, [1].as_ptr(), v.as_mut_ptr())
            }
            // The instance is at its start time 0 in every state where fmi2DoStep is allowed.
            "fmi2DoStep" => fmi2DoStep(c, 0.0, 0.1, 1),
            "fmi2CancelStep" => fmi2CancelStep(c),
            "fmi2GetStatus" => {
                let mut v = 99;
                fmi2GetStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut v)
            }
            "fmi2GetRealStatus" => {
                let mut v = f64::NAN;
                fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut v)
            }
            "fmi2GetIntegerStatus" => {
                let mut v = 0;
                fmi2GetIntegerStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut v)
            }
            "fmi2GetBooleanStatus" => {
                let mut v = -1;
                fmi2GetBooleanStatus(c, fmi2StatusKind_fmi2Terminated, &mut v)
            }
            "fmi2GetStringStatus" => {
                let mut v: fmi2String = std::ptr::null();
                fmi2GetStringStatus(c, fmi2StatusKind_fmi2PendingStatus, &mut v)
            }
            other => panic!("no probe for {other}"),
        }
    }
}

fn status_name(s: fmi2Status) -> &'static str {
    ["fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"]
        .get(s as usize)
        .copied()
        .unwrap_or("?")
}

/// A message that refuses `function` because of state `st`: names both.
fn names_function_and_state(m: &str, function: &str, st: St) -> bool {
    has_word(m, function) && has_word(m, st.standard_name())
}

#[test]
fn table_covers_every_exported_function_with_a_status() {
    // Every fmi2* function of the standard that returns fmi2Status is in the table.
    let exported = [
        "fmi2SetDebugLogging",
        "fmi2SetupExperiment",
        "fmi2EnterInitializationMode",
        "fmi2ExitInitializationMode",
        "fmi2Terminate",
        "fmi2Reset",
        "fmi2GetReal",
        "fmi2GetInteger",
        "fmi2GetBoolean",
        "fmi2GetString",
        "fmi2SetReal",
        "fmi2SetInteger",
        "fmi2SetBoolean",
        "fmi2SetString",
        "fmi2GetFMUstate",
        "fmi2SetFMUstate",
        "fmi2FreeFMUstate",
        "fmi2SerializedFMUstateSize",
        "fmi2SerializeFMUstate",
        "fmi2DeSerializeFMUstate",
        "fmi2GetDirectionalDerivative",
        "fmi2SetRealInputDerivatives",
        "fmi2GetRealOutputDerivatives",
        "fmi2DoStep",
        "fmi2CancelStep",
        "fmi2GetStatus",
        "fmi2GetRealStatus",
        "fmi2GetIntegerStatus",
        "fmi2GetBooleanStatus",
        "fmi2GetStringStatus",
    ];
    assert_eq!(exported.len(), TABLE.len());
    for f in exported {
        assert!(TABLE.iter().any(|(g, _)| *g == f), "{f} missing from the table");
    }
}

#[test]
fn every_function_in_every_state_follows_the_standard_table() {
    let mut problems = Vec::new();
    for (function, _) in TABLE {
        for st in STATES {
            let (f, mut ctx) = prepare(st);
            let status = unsafe { probe(function, &f, &mut ctx) };
            let logs = f.logs();
            let refusal = logs
                .iter()
                .find(|e| e.level == log::Level::Error && names_function_and_state(&e.message, function, st));
            let expect = allowed(function, st);
            let what = format!("{function} in {st:?} (standard: {})", if expect { "allowed" } else { "not allowed" });
            if expect {
                if refusal.is_some() || logs.iter().any(|e| e.message.contains("not allowed")) {
                    problems.push(format!("{what}: refused: {logs:?}"));
                } else if UNSUPPORTED.contains(function) {
                    if status != ERROR || !logs.iter().any(|e| e.message.contains("not supported")) {
                        problems.push(format!(
                            "{what}: expected fmi2Error 'not supported', got {} {logs:?}",
                            status_name(status)
                        ));
                    }
                } else {
                    let ok = match *function {
                        // No Integer status kind exists in FMI 2.0 for co-simulation.
                        "fmi2GetIntegerStatus" => status == DISCARD,
                        _ => status == OK,
                    };
                    if !ok {
                        problems.push(format!("{what}: returned {} {logs:?}", status_name(status)));
                    }
                }
            } else {
                if status != ERROR {
                    problems.push(format!("{what}: returned {} instead of fmi2Error", status_name(status)));
                }
                if refusal.is_none() {
                    problems.push(format!("{what}: no error message naming the function and the state: {logs:?}"));
                }
                // fmi2Error puts the instance into the error state (section 2.1.3): a later
                // refusal names that state.
                f.clear_logs();
                unsafe { fmi2CancelStep(f.c) };
                if !f.errors().iter().any(|m| names_function_and_state(m, "fmi2CancelStep", St::Error)) {
                    problems.push(format!(
                        "{what}: after the refusal the instance is not in the error state: {:?}",
                        f.logs()
                    ));
                }
            }
            // Clean up the FMU states (allowed in every reachable state).
            for mut s in ctx.extra.drain(..).chain(std::iter::once(ctx.state)) {
                if !s.is_null() {
                    unsafe { fmi2FreeFMUstate(f.c, &mut s) };
                }
            }
        }
    }
    assert!(problems.is_empty(), "{} deviations from the standard:\n{}", problems.len(), problems.join("\n"));
}

#[test]
fn instance_free_functions_work_in_every_state() {
    for st in STATES {
        let (f, mut ctx) = prepare(st);
        assert_eq!(cstr(fmi2GetTypesPlatform()), "default");
        assert_eq!(cstr(fmi2GetVersion()), "2.0");
        unsafe { fmi2FreeFMUstate(f.c, &mut ctx.state) };
        assert!(ctx.state.is_null());
        // fmi2FreeInstance is allowed in every reachable state: no error, no crash.
        let name = f.name.clone();
        drop(f);
        assert!(
            !logs_of(&name).iter().any(|e| e.level == log::Level::Error),
            "fmi2FreeInstance in {st:?}: {:?}",
            logs_of(&name)
        );
    }
}

#[test]
fn transitions_follow_the_standard() {
    let f = Fmu::new("transitions", false);
    let run = |f: &Fmu| -> Vec<u64> {
        f.init();
        assert_eq!(f.set_real(&[vr::u], &[1.0]), OK);
        let mut out = Vec::new();
        for k in 0..5 {
            assert_eq!(f.step(k as f64 * 0.1, 0.1), OK, "{}", f.log_text());
            out.push(f.real(vr::y).to_bits());
        }
        out
    };
    let first = run(&f);
    assert!(f64::from_bits(first[4]) > 0.0);
    // stepComplete -> terminated -> (fmi2Reset) -> instantiated: start values are back.
    assert_eq!(f.terminate(), OK);
    assert_eq!(f.step(0.5, 0.1), ERROR, "fmi2DoStep after fmi2Terminate");
    assert_eq!(f.reset(), OK);
    assert_eq!(f.set_real(&[vr::y0], &[0.0]), OK, "a fixed parameter is settable again after fmi2Reset");
    let again = run(&f);
    assert_eq!(first, again, "after fmi2Reset the instance behaves like a new one");
    // error -> (fmi2Reset) -> instantiated.
    assert_eq!(f.step(0.0, 0.1), ERROR, "wrong communication point");
    assert_eq!(f.reset(), OK);
    assert_eq!(run(&f), first);
    // stepFailed: the last successful time is where the model stopped, fmi2Terminated is true,
    // and fmi2Terminate leads to terminated.
    assert_eq!(f.set_real(&[vr::u], &[DISCARD_U]), OK);
    assert_eq!(f.step(0.5, 0.1), DISCARD);
    let mut t = f64::NAN;
    assert_eq!(unsafe { fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) }, OK);
    assert!((t - 0.55).abs() < 1e-12, "last successful time {t}");
    let mut term = 0;
    assert_eq!(unsafe { fmi2GetBooleanStatus(f.c, fmi2StatusKind_fmi2Terminated, &mut term) }, OK);
    assert_eq!(term, 1);
    assert_eq!(f.terminate(), OK);
    assert_eq!(f.terminate(), ERROR, "fmi2Terminate twice");
}
