//! The toy model behind the exported C functions: setting rules, parameter ranges,
//! instantiation checks, panics, FMU state, strings and logging.

mod common;

use common::fmi2_c_abi::*;
use common::*;
use fmi_export::binding::*;
use fmi_export::instance::Instance;
use fmi_export::Logger;
use std::ffi::CString;
use std::ptr::null_mut;

// ------------------------------------------------------------------------------------------
// 2. Setting rules
// ------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Instantiated,
    InitializationMode,
    StepComplete,
}

fn in_phase(p: Phase) -> Fmu {
    let f = Fmu::new("set", false);
    if p != Phase::Instantiated {
        assert_eq!(f.setup(0.0), OK);
        assert_eq!(f.enter(), OK);
    }
    if p == Phase::StepComplete {
        assert_eq!(f.exit(), OK, "{}", f.log_text());
    }
    f.clear_logs();
    f
}

/// Set one variable to a valid value of its type through the C function of that type.
fn set_one(f: &Fmu, vr: u32) -> fmi2Status {
    use fmi_export::variables::Kind;
    match VARIABLES[vr as usize].kind {
        Kind::Real => f.set_real(&[vr], &[0.25]),
        Kind::Integer => f.set_integer(&[vr], &[2]),
        Kind::Enumeration(_) => f.set_integer(&[vr], &[METHOD_EXACT]),
        Kind::Boolean => f.set_boolean(&[vr], &[true]),
        Kind::String => f.set_string(&[vr], &["set"]),
    }
}

#[test]
fn who_may_be_set_when() {
    // FMI 2.0 section 4.2.4 (footnotes of the fmi2SetXXX row) for the toy's variables:
    // outputs never (they have no start value: initial = calculated); fixed parameters in
    // instantiated and initializationMode; tunable parameters and inputs also in stepComplete.
    let outputs = [vr::y, vr::yu, vr::steps_taken, vr::last_event];
    let fixed = [vr::tau, vr::y0, vr::n_fixed, vr::enabled, vr::tag];
    let anytime = [vr::u, vr::hold, vr::gain, vr::substeps, vr::label, vr::method];
    assert_eq!(outputs.len() + fixed.len() + anytime.len(), VARIABLES.len());
    let mut problems = Vec::new();
    for p in [Phase::Instantiated, Phase::InitializationMode, Phase::StepComplete] {
        for (group, vrs, settable) in [
            ("output", &outputs[..], false),
            ("fixed parameter", &fixed[..], p != Phase::StepComplete),
            ("input or tunable parameter", &anytime[..], true),
        ] {
            for &vr in vrs {
                let f = in_phase(p);
                let name = VARIABLES[vr as usize].name;
                let status = set_one(&f, vr);
                if settable && status != OK {
                    problems.push(format!("{group} {name} refused in {p:?}: {}", f.log_text()));
                }
                if !settable {
                    if status != ERROR {
                        problems.push(format!("{group} {name} accepted in {p:?}"));
                    } else if !f.errors().iter().any(|m| has_word(m, name)) {
                        problems.push(format!("{group} {name} refused in {p:?} without naming it: {}", f.log_text()));
                    }
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn refused_multi_value_sets_change_nothing() {
    // Each case: a set call that must be refused as a whole, and the variables it names that
    // would have been valid on their own.
    let f = in_phase(Phase::StepComplete);
    let before_r = f.get_real(&[vr::u, vr::gain]).1;
    let before_i = f.get_integer(&[vr::substeps, vr::method]).1;
    let before_s = f.get_string(&[vr::label]).1;
    drop(f);

    let cases: Vec<(&str, Box<dyn Fn(&Fmu) -> fmi2Status>)> = vec![
        ("valid, valid, output", Box::new(|f: &Fmu| f.set_real(&[vr::u, vr::gain, vr::y], &[1.5, 2.5, 3.5]))),
        ("output first", Box::new(|f: &Fmu| f.set_real(&[vr::y, vr::u, vr::gain], &[3.5, 1.5, 2.5]))),
        ("fixed parameter last", Box::new(|f: &Fmu| f.set_real(&[vr::u, vr::gain, vr::tau], &[1.5, 2.5, 3.5]))),
        ("NaN last", Box::new(|f: &Fmu| f.set_real(&[vr::u, vr::gain], &[1.5, f64::NAN]))),
        ("unknown vr last", Box::new(|f: &Fmu| f.set_real(&[vr::u, vr::gain, 9999], &[1.5, 2.5, 1.0]))),
        ("wrong type last", Box::new(|f: &Fmu| f.set_real(&[vr::u, vr::gain, vr::substeps], &[1.5, 2.5, 1.0]))),
        ("not an enumeration item last", Box::new(|f: &Fmu| f.set_integer(&[vr::substeps, vr::method], &[7, 3]))),
        ("fixed Integer last", Box::new(|f: &Fmu| f.set_integer(&[vr::substeps, vr::n_fixed], &[7, 4]))),
        ("fixed String last", Box::new(|f: &Fmu| f.set_string(&[vr::label, vr::tag], &["new", "new"]))),
    ];
    for (what, call) in cases {
        let f = in_phase(Phase::StepComplete);
        assert_eq!(call(&f), ERROR, "{what}: must be refused");
        // GetXXX is allowed in the error state the refusal put the instance in.
        assert_eq!(f.get_real(&[vr::u, vr::gain]).1, before_r, "{what}: Real values half-written");
        assert_eq!(f.get_integer(&[vr::substeps, vr::method]).1, before_i, "{what}: Integer values half-written");
        assert_eq!(f.get_string(&[vr::label]).1, before_s, "{what}: String values half-written");
    }
    // The same calls without the bad element go through.
    let f = in_phase(Phase::StepComplete);
    assert_eq!(f.set_real(&[vr::u, vr::gain], &[1.5, 2.5]), OK);
    assert_eq!(f.get_real(&[vr::u, vr::gain]).1, vec![1.5, 2.5]);
    // Direct feedthrough: yu follows u and gain without a step.
    assert_eq!(f.real(vr::yu), 2.5 * 1.5);
}

#[test]
fn non_finite_reals_are_rejected_with_the_name() {
    for (vr, x) in [(vr::u, f64::NAN), (vr::u, f64::INFINITY), (vr::gain, f64::NEG_INFINITY), (vr::tau, f64::NAN)] {
        for p in [Phase::Instantiated, Phase::InitializationMode, Phase::StepComplete] {
            let name = VARIABLES[vr as usize].name;
            if vr == vr::tau && p == Phase::StepComplete {
                continue; // refused anyway (fixed)
            }
            let f = in_phase(p);
            assert_eq!(f.set_real(&[vr], &[x]), ERROR, "{name} = {x} in {p:?}");
            assert!(f.errors().iter().any(|m| has_word(m, name)), "{name} = {x} in {p:?}: {}", f.log_text());
            assert!(f.real(vr).is_finite());
        }
    }
}

#[test]
fn unknown_value_references_and_wrong_types_are_rejected() {
    let f = in_phase(Phase::StepComplete);
    let n = VARIABLES.len() as u32;
    assert_eq!(f.set_real(&[n], &[1.0]), ERROR);
    assert!(f.has_error_with(&[&n.to_string()]), "{}", f.log_text());
    let f = in_phase(Phase::StepComplete);
    assert_eq!(f.get_real(&[u32::MAX]).0, ERROR);
    assert!(f.has_error_with(&[&u32::MAX.to_string()]), "{}", f.log_text());

    // Each variable through each C type it does not have.
    use fmi_export::variables::Kind;
    for v in VARIABLES {
        let access = match v.kind {
            Kind::Real => "Real",
            Kind::Integer | Kind::Enumeration(_) => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
        };
        for other in ["Real", "Integer", "Boolean", "String"] {
            if other == access {
                continue;
            }
            for set in [true, false] {
                let f = in_phase(Phase::StepComplete);
                let status = match (other, set) {
                    ("Real", true) => f.set_real(&[v.vr], &[1.0]),
                    ("Integer", true) => f.set_integer(&[v.vr], &[1]),
                    ("Boolean", true) => f.set_boolean(&[v.vr], &[true]),
                    ("String", true) => f.set_string(&[v.vr], &["x"]),
                    ("Real", false) => f.get_real(&[v.vr]).0,
                    ("Integer", false) => f.get_integer(&[v.vr]).0,
                    ("Boolean", false) => f.get_boolean(&[v.vr]).0,
                    _ => f.get_string(&[v.vr]).0,
                };
                let call = format!("fmi2{}{other}({})", if set { "Set" } else { "Get" }, v.name);
                assert_eq!(status, ERROR, "{call} must be refused");
                assert!(f.errors().iter().any(|m| has_word(m, v.name)), "{call}: {}", f.log_text());
            }
        }
    }
}

#[test]
fn enumeration_values_must_be_items() {
    for p in [Phase::Instantiated, Phase::InitializationMode, Phase::StepComplete] {
        for bad in [0, 3, 5, -1, i32::MAX] {
            let f = in_phase(p);
            assert_eq!(f.set_integer(&[vr::method], &[bad]), ERROR, "method = {bad} in {p:?}");
            assert!(f.has_error_with(&["method"]), "{}", f.log_text());
            assert_eq!(f.integer(vr::method), METHOD_EULER);
        }
        let f = in_phase(p);
        for good in [METHOD_EXACT, METHOD_HEUN, METHOD_EULER] {
            assert_eq!(f.set_integer(&[vr::method], &[good]), OK, "{}", f.log_text());
        }
    }
}

// ------------------------------------------------------------------------------------------
// 3. Ranges at fmi2ExitInitializationMode
// ------------------------------------------------------------------------------------------

#[test]
fn parameter_ranges_are_checked_at_exit_initialization_mode() {
    enum Set {
        R(u32, f64),
        I(u32, i32),
    }
    let cases = [
        ("tau", Set::R(vr::tau, -1.0), false),
        ("gain", Set::R(vr::gain, 10.5), false),
        ("gain", Set::R(vr::gain, -10.5), false),
        ("n_fixed", Set::I(vr::n_fixed, 6), false),
        ("n_fixed", Set::I(vr::n_fixed, -1), false),
        ("substeps", Set::I(vr::substeps, 0), false),
        ("gain", Set::R(vr::gain, 10.0), true),
        ("n_fixed", Set::I(vr::n_fixed, 5), true),
        ("substeps", Set::I(vr::substeps, 100), true),
    ];
    for (name, set, in_range) in cases {
        for set_in_init in [false, true] {
            let f = Fmu::new("range", false);
            assert_eq!(f.setup(0.0), OK);
            if set_in_init {
                assert_eq!(f.enter(), OK);
            }
            // Out of range is accepted when set: the check is at the end of initialisation.
            let s = match set {
                Set::R(vr, x) => f.set_real(&[vr], &[x]),
                Set::I(vr, x) => f.set_integer(&[vr], &[x]),
            };
            assert_eq!(s, OK, "{}", f.log_text());
            if !set_in_init {
                assert_eq!(f.enter(), OK);
            }
            let s = f.exit();
            if in_range {
                assert_eq!(s, OK, "{name} in range: {}", f.log_text());
            } else {
                assert_eq!(s, ERROR, "{name} out of range must fail fmi2ExitInitializationMode");
                assert!(f.errors().iter().any(|m| has_word(m, name)), "{}", f.log_text());
                assert_eq!(f.step(0.0, 0.1), ERROR, "no stepping after a failed initialisation");
            }
        }
    }
    // tau = 0 is inside [min, max] but refused by the model, which names it too.
    let f = Fmu::new("range", false);
    assert_eq!(f.set_real(&[vr::tau], &[0.0]), OK);
    assert_eq!(f.setup(0.0), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), ERROR);
    assert!(f.has_error_with(&["tau"]), "{}", f.log_text());
}

// ------------------------------------------------------------------------------------------
// 4. fmi2Instantiate
// ------------------------------------------------------------------------------------------

unsafe fn instantiate(
    name: Option<&str>,
    ty: fmi2Type,
    guid: Option<&str>,
    cb: *const fmi2CallbackFunctions,
) -> fmi2Component {
    let name = name.map(|n| CString::new(n).unwrap());
    let guid = guid.map(|g| CString::new(g).unwrap());
    unsafe {
        fmi2Instantiate(
            name.as_ref().map_or(std::ptr::null(), |n| n.as_ptr()),
            ty,
            guid.as_ref().map_or(std::ptr::null(), |g| g.as_ptr()),
            std::ptr::null(),
            cb,
            0,
            0,
        )
    }
}

#[test]
fn instantiate_refuses_wrong_guid_and_type() {
    let cb = callbacks();
    let good = toy_guid();
    // Sanity: the right arguments work.
    let name = unique_name("inst");
    let c = unsafe { instantiate(Some(&name), fmi2Type_fmi2CoSimulation, Some(&good), &*cb) };
    assert!(!c.is_null());
    unsafe { fmi2FreeInstance(c) };

    let wrong = "{01234567-89ab-cdef-0123-456789abcdef}";
    let name = unique_name("inst");
    let c = unsafe { instantiate(Some(&name), fmi2Type_fmi2CoSimulation, Some(wrong), &*cb) };
    assert!(c.is_null());
    let logs = logs_of(&name);
    assert!(
        logs.iter().any(|e| e.level == log::Level::Error && e.message.contains("GUID") && e.message.contains(wrong)),
        "{logs:?}"
    );

    let name = unique_name("inst");
    let c = unsafe { instantiate(Some(&name), fmi2Type_fmi2CoSimulation, None, &*cb) };
    assert!(c.is_null(), "null GUID");
    assert!(logs_of(&name).iter().any(|e| e.message.contains("GUID")), "{:?}", logs_of(&name));

    let name = unique_name("inst");
    let c = unsafe { instantiate(Some(&name), fmi2Type_fmi2ModelExchange, Some(&good), &*cb) };
    assert!(c.is_null(), "model exchange is not provided");
    let logs = logs_of(&name);
    assert!(logs.iter().any(|e| e.level == log::Level::Error && e.message.contains("CoSimulation")), "{logs:?}");
    let name = unique_name("inst");
    let c = unsafe { instantiate(Some(&name), 7, Some(&good), &*cb) };
    assert!(c.is_null(), "fmuType 7");
    assert!(!logs_of(&name).is_empty());
}

#[test]
fn instantiate_survives_null_arguments() {
    let good = toy_guid();
    let c = unsafe { instantiate(Some("null-callbacks"), fmi2Type_fmi2CoSimulation, Some(&good), std::ptr::null()) };
    assert!(c.is_null());
    // A null logger in the callbacks: failure without logging, success without crashing.
    let mut cb = callbacks();
    cb.logger = None;
    let c = unsafe { instantiate(Some("null-logger"), fmi2Type_fmi2CoSimulation, Some("{bad}"), &*cb) };
    assert!(c.is_null());
    let c = unsafe { instantiate(Some("null-logger"), fmi2Type_fmi2CoSimulation, Some(&good), &*cb) };
    assert!(!c.is_null());
    unsafe {
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), ERROR); // refused, and nobody to tell
        fmi2FreeInstance(c);
    }
    // Null or empty instance name.
    let cb = callbacks();
    assert!(unsafe { instantiate(None, fmi2Type_fmi2CoSimulation, Some(&good), &*cb) }.is_null());
    assert!(unsafe { instantiate(Some(""), fmi2Type_fmi2CoSimulation, Some(&good), &*cb) }.is_null());
    // Null instance pointers are refused by every function.
    unsafe {
        assert_eq!(fmi2DoStep(null_mut(), 0.0, 0.1, 1), ERROR);
        assert_eq!(fmi2Reset(null_mut()), ERROR);
        fmi2FreeInstance(null_mut());
    }
}

// ------------------------------------------------------------------------------------------
// 5. Panics
// ------------------------------------------------------------------------------------------

#[test]
fn a_panic_in_the_model_is_caught_at_the_boundary() {
    let a = Fmu::new("panic", false);
    a.init();
    assert_eq!(a.set_real(&[vr::u], &[1.0]), OK);
    assert_eq!(a.step(0.0, 0.1), OK);
    assert_eq!(a.set_real(&[vr::u], &[PANIC_U]), OK);
    assert_eq!(a.step(0.1, 0.1), ERROR);
    assert!(
        a.errors().iter().any(|m| m.contains("fmi2DoStep")
            && m.to_lowercase().contains("panic")
            && m.contains("magic input u = -13")),
        "{}",
        a.log_text()
    );
    // The instance is now in the error state, but still answers.
    assert_eq!(a.step(0.1, 0.1), ERROR);
    assert!(a.errors().iter().any(|m| m.contains("not allowed")), "{}", a.log_text());
    assert!(a.real(vr::y).is_finite());

    // A panic in inputs_changed (fmi2SetReal of an input in stepComplete).
    let b = Fmu::new("panic", false);
    b.init();
    assert_eq!(b.set_real(&[vr::u], &[PANIC_SET_U]), ERROR);
    assert!(b.has_error_with(&["fmi2SetReal", "inputs_changed"]), "{}", b.log_text());

    // Another instance, and the panicked one reset, work normally.
    let c = Fmu::new("panic", false);
    c.init();
    assert_eq!(c.set_real(&[vr::u], &[1.0]), OK);
    assert_eq!(c.step(0.0, 0.1), OK);
    assert_eq!(c.real(vr::y), 0.1);
    assert!(c.errors().is_empty(), "{}", c.log_text());
    assert_eq!(a.reset(), OK);
    a.init();
    assert_eq!(a.set_real(&[vr::u], &[1.0]), OK);
    assert_eq!(a.step(0.0, 0.1), OK);
    assert_eq!(a.real(vr::y), 0.1);
}

#[test]
fn a_model_error_in_do_step_enters_the_error_state() {
    let f = Fmu::new("step-error", false);
    f.init();
    assert_eq!(f.set_real(&[vr::u], &[ERROR_U]), OK);
    assert_eq!(f.step(0.0, 0.1), ERROR);
    assert!(f.has_error_with(&["fmi2DoStep", "refused"]), "{}", f.log_text());
    assert_eq!(f.terminate(), ERROR, "fmi2Terminate is not allowed in the error state");
}

// ------------------------------------------------------------------------------------------
// 6. FMU state
// ------------------------------------------------------------------------------------------

/// Step `n` times from `t0` with a varying input, collecting the bits of every output.
fn trajectory(f: &Fmu, t0: f64, n: usize) -> Vec<u64> {
    let mut out = Vec::new();
    let mut t = t0;
    for k in 0..n {
        assert_eq!(f.set_real(&[vr::u], &[(k as f64 * 0.7).sin()]), OK, "{}", f.log_text());
        assert_eq!(f.step(t, 0.05), OK, "{}", f.log_text());
        t += 0.05;
        let (s, r) = f.get_real(&[vr::y, vr::yu]);
        assert_eq!(s, OK);
        out.extend(r.iter().map(|x| x.to_bits()));
        out.push(f.integer(vr::steps_taken) as u64);
        out.push(f.string(vr::last_event).len() as u64);
    }
    out
}

/// An instance that has run a few steps with non-default parameters; returns it and its time.
fn running() -> (Fmu, f64) {
    let f = Fmu::new("state", false);
    assert_eq!(f.set_real(&[vr::tau, vr::y0], &[0.3, 0.2]), OK);
    assert_eq!(f.set_integer(&[vr::substeps], &[3]), OK);
    f.init();
    let _ = trajectory(&f, 0.0, 4);
    (f, 4.0 * 0.05)
}

#[test]
fn get_set_state_continues_bit_identically() {
    let (f, t) = running();
    let (s, mut state) = f.get_state();
    assert_eq!(s, OK);
    assert!(!state.is_null());
    let reference = trajectory(&f, t, 10);
    // Change tunable things and state, then restore.
    assert_eq!(f.set_string(&[vr::label], &["changed"]), OK);
    assert_eq!(f.set_integer(&[vr::method], &[METHOD_HEUN]), OK);
    assert_eq!(f.set_state(state), OK);
    assert_eq!(f.string(vr::label), "toy");
    assert_eq!(trajectory(&f, t, 10), reference);
    // Restore again from the same state: a state can be used more than once.
    assert_eq!(f.set_state(state), OK);
    assert_eq!(trajectory(&f, t, 10), reference);
    // GetFMUstate into an existing state overwrites it.
    let (_, later) = f.get_state();
    let ahead = trajectory(&f, t + 0.5, 3);
    let mut existing = state;
    assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut existing) }, OK);
    assert_eq!(existing, state, "the existing state is reused");
    assert_eq!(f.set_state(later), OK);
    assert_eq!(f.set_state(state), OK);
    assert_eq!(f.step(t + 0.5 + 0.15, 0.05), OK, "time is that of the overwritten state");
    let mut later = later;
    assert_eq!(f.free_state(&mut later), OK);
    let _ = ahead;
    // Free: the pointer is nulled, so freeing it again is a harmless no-op.
    assert_eq!(f.free_state(&mut state), OK);
    assert!(state.is_null(), "fmi2FreeFMUstate must null the pointer");
    assert_eq!(f.free_state(&mut state), OK);
    assert!(f.errors().is_empty(), "{}", f.log_text());
}

#[test]
fn a_restored_state_recovers_from_the_error_state() {
    let (f, t) = running();
    let (_, mut state) = f.get_state();
    let reference = trajectory(&f, t, 5);
    assert_eq!(f.step(0.0, -1.0), ERROR);
    assert_eq!(f.step(t, 0.05), ERROR, "in the error state");
    assert_eq!(f.set_state(state), OK, "fmi2SetFMUstate is the way out of the error state");
    assert_eq!(trajectory(&f, t, 5), reference);
    assert_eq!(f.free_state(&mut state), OK);
}

#[test]
fn serialized_state_round_trips_bit_identically() {
    let (f, t) = running();
    let (_, mut state) = f.get_state();
    let bytes = f.serialize(state);
    // Serializing is deterministic.
    assert_eq!(f.serialize(state), bytes);
    let reference = trajectory(&f, t, 10);

    // Into the same instance.
    let (s, mut restored) = f.deserialize(&bytes);
    assert_eq!(s, OK, "{}", f.log_text());
    assert_eq!(f.serialize(restored), bytes, "deserialize then serialize gives the same bytes");
    assert_eq!(f.set_state(restored), OK);
    assert_eq!(trajectory(&f, t, 10), reference);

    // Into another instance that has never run.
    let g = Fmu::new("state", false);
    let (s, mut other) = g.deserialize(&bytes);
    assert_eq!(s, OK, "{}", g.log_text());
    assert_eq!(g.set_state(other), OK);
    assert_eq!(g.real(vr::tau), 0.3);
    assert_eq!(trajectory(&g, t, 10), reference);

    // Deserializing into an existing state overwrites it.
    let mut existing = other;
    let s = unsafe { fmi2DeSerializeFMUstate(g.c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut existing) };
    assert_eq!(s, OK);
    assert_eq!(existing, other);

    // A buffer that is too small is refused.
    let mut small = vec![0 as fmi2Byte; bytes.len() - 1];
    assert_eq!(unsafe { fmi2SerializeFMUstate(f.c, state, small.as_mut_ptr(), small.len()) }, ERROR);

    for s in [&mut state, &mut restored] {
        assert_eq!(f.free_state(s), OK);
    }
    assert_eq!(g.free_state(&mut other), OK);
}

#[test]
fn corrupted_truncated_and_foreign_states_are_rejected() {
    let (f, _) = running();
    let (_, mut state) = f.get_state();
    let bytes = f.serialize(state);
    assert_eq!(f.free_state(&mut state), OK);
    let checker = Fmu::new("state-check", false);
    let mut accepted = Vec::new();
    // Every single changed byte.
    for i in 0..bytes.len() {
        for flip in [0x01u8, 0x80] {
            let mut b = bytes.clone();
            b[i] ^= flip;
            let (s, mut st) = checker.deserialize(&b);
            if s != ERROR || !st.is_null() {
                accepted.push(format!("byte {i} ^ {flip:#04x}"));
                checker.free_state(&mut st);
            }
        }
    }
    // Every truncation, and one trailing byte.
    for n in 0..bytes.len() {
        let (s, _) = checker.deserialize(&bytes[..n]);
        if s != ERROR {
            accepted.push(format!("truncated to {n} bytes"));
        }
    }
    let mut longer = bytes.clone();
    longer.push(0);
    if checker.deserialize(&longer).0 != ERROR {
        accepted.push("one byte appended".into());
    }
    assert!(accepted.is_empty(), "accepted bad buffers: {accepted:?}");

    // A state of a model with another model description (another GUID).
    assert_ne!(fmi_export::description::guid(&INFO_V2), toy_guid());
    let other = Instance::<ToyV2>::new(Logger::new(None, null_mut(), "v2", false), None);
    let foreign = Instance::<ToyV2>::serialize(&other.get_state());
    assert_eq!(
        foreign.len(),
        Instance::<Toy>::serialize(&Instance::<Toy>::new(Logger::new(None, null_mut(), "v1", false), None).get_state())
            .len()
    );
    let g = Fmu::new("state-check", false);
    let (s, st) = g.deserialize(&foreign);
    assert_eq!(s, ERROR);
    assert!(st.is_null());
    assert!(g.has_error_with(&["GUID"]), "{}", g.log_text());

    // And the untouched buffer still works after all that.
    let h = Fmu::new("state-check", false);
    let (s, mut st) = h.deserialize(&bytes);
    assert_eq!(s, OK, "{}", h.log_text());
    assert_eq!(h.free_state(&mut st), OK);
}

// ------------------------------------------------------------------------------------------
// 7. Strings and logging
// ------------------------------------------------------------------------------------------

#[test]
fn get_string_results_stay_valid_until_the_next_call() {
    let f = in_phase(Phase::StepComplete);
    assert_eq!(f.set_string(&[vr::label], &["grüße %s %n \u{1F600}"]), OK);
    let vrs = [vr::label, vr::tag, vr::last_event, vr::label];
    let mut out: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
    assert_eq!(unsafe { fmi2GetString(f.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) }, OK);
    // Read them before any other FMI call (all the standard guarantees), after disturbing the
    // heap: a pointer into a freed temporary would show here (or under a sanitizer).
    let noise: Vec<String> = (0..1000).map(|i| format!("noise {i} {}", "x".repeat(i % 50))).collect();
    let got: Vec<String> = out.iter().map(|p| cstr(*p)).collect();
    drop(noise);
    assert_eq!(got[0], "grüße %s %n \u{1F600}");
    assert_eq!(got[1], "fixed-tag");
    assert_eq!(got[2], "step 0 at t = 0 (toy)");
    assert_eq!(got[3], got[0]);
    // The next call returns the new value.
    assert_eq!(f.set_real(&[vr::u], &[0.5]), OK);
    assert_eq!(f.step(0.0, 0.1), OK);
    assert_eq!(f.string(vr::last_event), "step 1 at t = 0.1 (grüße %s %n \u{1F600})");
    // An interior NUL cannot be passed through C; a string set in one piece comes back whole.
    let long = "z".repeat(100_000);
    assert_eq!(f.set_string(&[vr::label], &[&long]), OK);
    assert_eq!(f.string(vr::label), long);
}

#[test]
fn set_debug_logging_rejects_unknown_categories_naming_the_known_ones() {
    let known = ["logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"];
    let f = in_phase(Phase::StepComplete);
    for k in known {
        let c = CString::new(k).unwrap();
        assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 1, 1, [c.as_ptr()].as_ptr()) }, OK, "{k}");
    }
    let bad = "logNothing%s%n";
    let c = CString::new(bad).unwrap();
    let cats = [c"logEvents".as_ptr(), c.as_ptr()];
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 1, 2, cats.as_ptr()) }, ERROR);
    let errors = f.errors();
    let m = errors
        .iter()
        .find(|m| m.contains(bad))
        .unwrap_or_else(|| panic!("no message with the literal category: {}", f.log_text()));
    for k in known {
        assert!(has_word(m, k), "{k} not named in {m}");
    }
}

/// A run through everything that can log: events, a warning, a discard, errors.
fn noisy_run(f: &Fmu) {
    f.init();
    assert_eq!(f.set_real(&[vr::u], &[2.0 * WARN_U]), OK);
    // A logged warning makes the call return fmi2Warning, whether or not the master hears it.
    assert_eq!(f.step(0.0, 0.1), WARNING, "{}", f.log_text());
    assert_eq!(f.set_real(&[vr::u], &[DISCARD_U]), OK);
    assert_eq!(f.step(0.1, 0.1), DISCARD);
    assert_eq!(f.set_real(&[vr::u], &[1.0]), ERROR, "setting an input in stepFailed");
}

#[test]
fn with_logging_off_only_errors_are_logged() {
    let f = Fmu::new("quiet", false);
    noisy_run(&f);
    let logs = f.logs();
    assert!(logs.iter().any(|e| e.level == log::Level::Error), "the error is logged: {logs:?}");
    let others: Vec<_> = logs.iter().filter(|e| e.level != log::Level::Error).collect();
    assert!(others.is_empty(), "with loggingOn = false only errors: {others:?}");

    // Counter-check: with logging on the same run logs calls (OK), the warning and the discard.
    let g = Fmu::new("loud", true);
    noisy_run(&g);
    let logs = g.logs();
    for level in [log::Level::Info, log::Level::Warn, log::Level::Trace, log::Level::Error] {
        assert!(logs.iter().any(|e| e.level == level), "no {level} message: {logs:?}");
    }
    assert!(logs.iter().any(|e| e.message.contains("toy step 1")), "event: {logs:?}");
}

#[test]
fn switching_debug_logging_off_keeps_errors() {
    // Instantiated with logging on, then fmi2SetDebugLogging(fmi2False, 0, NULL): debug logging
    // is off, and the instance must behave like one instantiated with loggingOn = false:
    // errors are still reported.
    let f = Fmu::new("switched-off", true);
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 0, 0, std::ptr::null()) }, OK);
    f.clear_logs();
    noisy_run(&f);
    let logs = f.logs();
    let others: Vec<_> = logs.iter().filter(|e| e.level != log::Level::Error).collect();
    assert!(others.is_empty(), "debug logging is off: {others:?}");
    assert!(
        logs.iter().any(|e| e.level == log::Level::Error && e.message.contains("fmi2SetReal")),
        "the error of fmi2SetReal in stepFailed is not logged after fmi2SetDebugLogging(fmi2False, 0, NULL): {logs:?}"
    );
}

#[test]
fn set_debug_logging_categories_select_what_is_logged() {
    // Logging off at instantiation, then only logEvents on: events and errors, nothing else.
    let f = Fmu::new("events-only", false);
    let cats = [c"logEvents".as_ptr()];
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 1, 1, cats.as_ptr()) }, OK);
    noisy_run(&f);
    let logs = f.logs();
    assert!(logs.iter().any(|e| e.message.contains("toy step 1")), "{logs:?}");
    assert!(!logs.iter().any(|e| e.level == log::Level::Warn || e.level == log::Level::Trace), "{logs:?}");
    assert!(!logs.iter().any(|e| e.message == "fmi2DoStep"), "calls are logAll: {logs:?}");
}

// ------------------------------------------------------------------------------------------
// Odds and ends
// ------------------------------------------------------------------------------------------

#[test]
fn null_array_arguments_are_refused_unless_empty() {
    let f = in_phase(Phase::StepComplete);
    let mut out = [0.0];
    assert_eq!(unsafe { fmi2GetReal(f.c, std::ptr::null(), 1, out.as_mut_ptr()) }, ERROR);
    assert!(f.has_error_with(&["fmi2GetReal", "null"]), "{}", f.log_text());
    let f = in_phase(Phase::StepComplete);
    assert_eq!(unsafe { fmi2SetReal(f.c, [vr::u].as_ptr(), 1, std::ptr::null()) }, ERROR);
    let f = in_phase(Phase::StepComplete);
    let vals = [c"a".as_ptr(), std::ptr::null()];
    assert_eq!(unsafe { fmi2SetString(f.c, [vr::label, vr::label].as_ptr(), 2, vals.as_ptr()) }, ERROR);
    assert_eq!(f.string(vr::label), "toy", "nothing half-written");
    let f = in_phase(Phase::StepComplete);
    unsafe {
        assert_eq!(fmi2GetReal(f.c, std::ptr::null(), 0, null_mut()), OK);
        assert_eq!(fmi2SetInteger(f.c, std::ptr::null(), 0, std::ptr::null()), OK);
        assert_eq!(fmi2GetString(f.c, std::ptr::null(), 0, null_mut()), OK);
        assert_eq!(fmi2GetFMUstate(f.c, null_mut()), ERROR);
    }
}

#[test]
fn initialization_mode_outputs_follow_inputs_and_parameters() {
    let f = in_phase(Phase::InitializationMode);
    assert_eq!(f.set_real(&[vr::u, vr::gain, vr::y0], &[2.0, 3.0, 0.5]), OK);
    assert_eq!(f.get_real(&[vr::y, vr::yu]).1, vec![0.5, 6.0]);
    assert_eq!(f.exit(), OK);
    assert_eq!(f.get_real(&[vr::y, vr::yu]).1, vec![0.5, 6.0]);
}

#[test]
fn steps_respect_start_and_stop_time() {
    let f = Fmu::new("times", false);
    assert_eq!(unsafe { fmi2SetupExperiment(f.c, 0, 0.0, 1.0, 1, 1.25) }, OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), OK);
    assert_eq!(f.step(0.0, 0.1), ERROR, "the first communication point is the start time");
    assert!(f.has_error_with(&["fmi2DoStep", "currentCommunicationPoint"]), "{}", f.log_text());
    let f = Fmu::new("times", false);
    assert_eq!(unsafe { fmi2SetupExperiment(f.c, 0, 0.0, 1.0, 1, 1.25) }, OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), OK);
    assert_eq!(f.step(1.0, 0.25), OK);
    assert_eq!(f.step(1.25, 0.1), ERROR, "beyond stopTime");
    assert!(f.has_error_with(&["stopTime"]), "{}", f.log_text());
    let f = Fmu::new("times", false);
    assert_eq!(unsafe { fmi2SetupExperiment(f.c, 0, 0.0, 1.0, 1, 0.5) }, ERROR, "stopTime < startTime");
}

/// FMI 2.0 refusals keep the FMI 2.0 state names (the FMI 3.0 ones:
/// fmus/plant/fmi3/tests/fmi3_functions.rs), word for word.
#[test]
fn fmi2_refusals_name_the_fmi2_states() {
    let a = Fmu::new("states2", false);
    assert_eq!(a.step(0.0, 0.1), ERROR);
    assert!(
        a.has_error_with(&["fmi2Error: fmi2DoStep is not allowed in state Instantiated (allowed in: StepComplete)"]),
        "{}",
        a.log_text()
    );
    let b = Fmu::new("states2", false);
    assert_eq!(b.terminate(), ERROR);
    assert!(
        b.has_error_with(&[
            "fmi2Terminate is not allowed in state Instantiated (allowed in: StepComplete, StepFailed)"
        ]),
        "{}",
        b.log_text()
    );
    let c = Fmu::new("states2", false);
    c.init();
    assert_eq!(c.set_real(&[vr::u], &[PANIC_U]), OK);
    assert_eq!(c.step(0.0, 0.1), ERROR);
    assert!(c.has_error_with(&["fmi2DoStep", "the instance is now in state Error"]), "{}", c.log_text());
}

/// `Instance::get` and `Instance::set`, for Rust callers, typed by a version's `Access` type:
/// they read and store as the C getters and setters of that type do, and refuse what those
/// refuse, with the same messages.
#[test]
fn typed_instance_access_refuses_what_the_c_functions_refuse() {
    use fmi_export::fmi2::abi::{Boolean, Integer, Real};
    use fmi_export::fmi3::abi::Float64;
    let mut inst = Instance::<Toy>::new(Logger::new(None, null_mut(), "typed", false), None);
    inst.set::<Real>(&[vr::u, vr::gain], &[1.5, 2.5]).unwrap();
    inst.set::<Integer>(&[vr::method], &[METHOD_HEUN]).unwrap();
    inst.set::<Boolean>(&[vr::hold], &[1]).unwrap();
    let (mut reals, mut integers, mut booleans) = ([0.0; 2], [0; 1], [0; 1]);
    inst.get::<Real>(&[vr::u, vr::gain], &mut reals).unwrap();
    inst.get::<Integer>(&[vr::method], &mut integers).unwrap();
    inst.get::<Boolean>(&[vr::hold], &mut booleans).unwrap();
    assert_eq!((reals, integers, booleans), ([1.5, 2.5], [METHOD_HEUN], [1]));

    let refused = |r: Result<(), fmi_export::instance::Failure>| r.expect_err("accepted").message;
    let text = refused(inst.get::<Real>(&[vr::u, 9999], &mut [0.0; 2]));
    assert!(text.starts_with("fmi2GetReal: unknown value reference 9999"), "{text}");
    let text = refused(inst.set::<Integer>(&[vr::u], &[1]));
    assert!(text.starts_with("fmi2SetInteger: variable u") && text.ends_with("is of type Real, not Integer"), "{text}");
    let text = refused(inst.set::<Integer>(&[vr::method], &[7]));
    assert!(text.starts_with("fmi2SetInteger: method = 7 is not an item of Method"), "{text}");
    let text = refused(inst.set::<Real>(&[vr::u], &[f64::NAN]));
    assert!(text.starts_with("fmi2SetReal: u = NaN is not a finite number"), "{text}");
    // FMI 3.0's types are named as FMI 3.0 names them.
    let text = refused(inst.get::<Float64>(&[9999], &mut [0.0]));
    assert!(text.starts_with("fmi3GetFloat64: unknown value reference 9999"), "{text}");
    // A fixed parameter after initialisation, and a refused call changed nothing.
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let text = refused(inst.set::<Real>(&[vr::gain, vr::tau], &[3.0, 2.0]));
    assert!(text.starts_with("fmi2SetReal: variable tau") && text.contains("cannot be set in state"), "{text}");
    inst.get::<Real>(&[vr::u, vr::gain], &mut reals).unwrap();
    assert_eq!(reals, [1.5, 2.5]);
}
