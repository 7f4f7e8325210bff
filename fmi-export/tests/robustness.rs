//! What the export layer guarantees whatever the model does (issue 13): no non-finite output
//! after a step or in Initialization Mode, the state before a failed step kept, parameters
//! checked before any output is computed, fmi2Warning exactly when a warning is logged, and
//! fmi2GetString without copies.

mod common;

use common::fmi2_c_abi::*;
use common::*;
use fmi_export::binding::*;

fn initialised(prefix: &str) -> Fmu {
    let f = Fmu::new(prefix, false);
    f.init();
    f
}

#[test]
fn a_step_with_a_non_finite_output_fails_naming_it_and_keeps_the_state() {
    let f = initialised("nan-step");
    assert_eq!(f.set_real(&[vr::u], &[2.0]), OK);
    assert_eq!(f.step(0.0, 0.1), OK);
    let (y, steps, event) = (f.real(vr::y), f.integer(vr::steps_taken), f.string(vr::last_event));
    assert_eq!(f.set_real(&[vr::u], &[NAN_U]), OK);
    assert_eq!(f.step(0.1, 0.1), ERROR);
    assert!(f.has_error_with(&["fmi2DoStep", "output y", "NaN", "not finite", "kept"]), "{}", f.log_text());
    // Values can still be read in the Error state: those of t = 0.1 s.
    assert_eq!(f.real(vr::y), y);
    assert!(f.real(vr::y).is_finite());
    assert_eq!(f.integer(vr::steps_taken), steps);
    assert_eq!(f.string(vr::last_event), event);
    assert_eq!(f.real(vr::u), NAN_U, "inputs as set before the step");
}

#[test]
fn a_too_long_step_is_discarded_at_its_start_and_can_be_retried_shorter() {
    let f = Fmu::new("retry", true);
    f.init();
    assert_eq!(f.set_real(&[vr::u], &[1.0]), OK);
    assert_eq!(f.step(0.0, 0.1), OK);
    let (st, mut saved) = f.get_state();
    assert_eq!(st, OK);
    let y = f.real(vr::y);
    assert_eq!(f.step(0.1, 2.0 * RETRY_H), DISCARD);
    let mut last = f64::NAN;
    assert_eq!(unsafe { fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut last) }, OK);
    assert_eq!(last, 0.1, "nothing of the step was done");
    let mut terminated = -1;
    assert_eq!(unsafe { fmi2GetBooleanStatus(f.c, fmi2StatusKind_fmi2Terminated, &mut terminated) }, OK);
    assert_eq!(terminated, 0, "the model does not ask to end the run");
    assert_eq!(f.real(vr::y), y, "state at the start of the step kept");
    assert!(f.logs().iter().any(|e| e.message.contains("retry with a smaller communication step")), "{}", f.log_text());
    // As the standard describes: restore the saved state, retry with a smaller step.
    assert_eq!(f.set_state(saved), OK);
    assert_eq!(f.step(0.1, RETRY_H), OK, "{}", f.log_text());
    assert!(f.real(vr::y) > y);
    assert_eq!(f.free_state(&mut saved), OK);
}

#[test]
fn an_input_that_makes_a_feedthrough_output_overflow_is_refused() {
    let f = initialised("feedthrough");
    assert_eq!(f.set_real(&[vr::gain], &[10.0]), OK);
    assert_eq!(f.set_real(&[vr::u], &[1.0]), OK);
    assert_eq!(f.set_real(&[vr::u], &[f64::MAX]), ERROR, "yu = 10 * DBL_MAX = inf");
    assert!(f.has_error_with(&["fmi2SetReal", "yu", "inf", "not finite"]), "{}", f.log_text());
    assert_eq!(f.real(vr::u), 1.0, "the input is left as it was");
    assert_eq!(f.real(vr::yu), 10.0);
}

#[test]
fn initial_outputs_are_computed_only_from_a_valid_set_up() {
    let f = Fmu::new("init-check", false);
    assert_eq!(f.setup(0.0), OK);
    // tau = 0 passes the declared minimum 0 but not the model's check: the outputs show the
    // values as set, and the set-up is refused at fmi2ExitInitializationMode, naming tau.
    assert_eq!(f.set_real(&[vr::tau, vr::y0, vr::u], &[0.0, 0.75, 2.0]), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.get_real(&[vr::y, vr::yu]), (OK, vec![0.75, 0.0]), "as set: y = y0, yu at its start value");
    assert_eq!(f.exit(), ERROR);
    assert!(f.has_error_with(&["tau"]), "{}", f.log_text());

    // A valid set-up whose feedthrough output overflows: never inf in Initialization Mode, and
    // refused when leaving it.
    let g = Fmu::new("init-overflow", false);
    assert_eq!(g.setup(0.0), OK);
    assert_eq!(g.enter(), OK);
    assert_eq!(g.set_real(&[vr::gain, vr::u], &[10.0, f64::MAX]), OK);
    let (st, v) = g.get_real(&[vr::y, vr::yu]);
    assert_eq!(st, OK);
    assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
    assert_eq!(g.exit(), ERROR);
    assert!(g.has_error_with(&["fmi2ExitInitializationMode", "yu", "not finite"]), "{}", g.log_text());
    let (st, v) = g.get_real(&[vr::y, vr::yu]);
    assert_eq!(st, OK, "values stay readable in the Error state");
    assert!(v.iter().all(|x| x.is_finite()), "and finite: {v:?}");
}

#[test]
fn a_logged_warning_makes_the_call_return_fmi2warning() {
    for logging in [false, true] {
        let f = initialised("warns");
        assert_eq!(f.set_real(&[vr::u], &[2.0 * WARN_U]), OK);
        assert_eq!(f.step(0.0, 0.1), WARNING, "loggingOn = {logging}");
        assert_eq!(f.set_real(&[vr::u], &[1.0]), OK);
        assert_eq!(f.step(0.1, 0.1), OK, "the next call starts without a warning");
    }
}

/// Issue 13: a 100 kB string read through fmi2GetString a million times in one call used to
/// be copied for every value reference until allocation failed (and Rust aborted the host).
/// Now every pointer points into the instance's one copy.
#[test]
fn get_string_hands_out_pointers_into_the_instance_storage() {
    let f = initialised("strings");
    let big = "x".repeat(100_000);
    assert_eq!(f.set_string(&[vr::label], &[&big]), OK);
    let n = 1_000_000;
    let vrs = vec![vr::label; n];
    let mut out: Vec<fmi2String> = vec![std::ptr::null(); n];
    for _ in 0..3 {
        let st = unsafe { fmi2GetString(f.c, vrs.as_ptr(), n, out.as_mut_ptr()) };
        assert_eq!(st, OK);
    }
    assert!(out.iter().all(|p| *p == out[0]), "one storage, no copies");
    assert_eq!(cstr(out[0]).len(), 100_000);
    // Still valid after further calls that do not change the variable (longer than required).
    assert_eq!(f.step(0.0, 0.1), OK);
    assert_eq!(cstr(out[0]), big);
}
