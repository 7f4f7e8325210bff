//! The drive lag through the FMI layer: `F_drive` follows a step of `F` with the time constant,
//! and the lag's state travels with the FMU state (get/set and serialise/deserialise), so a
//! run restored in the middle of the transient continues bit for bit.

use fmi_export::fmi2::abi::Real;
use fmi_export::instance::Instance;
use fmi_export::Logger;
use ipc_plant_model::{PlantFmu, VARIABLES};

const H: f64 = 1e-2;
const TAU: f64 = 0.05;

fn vr(name: &str) -> u32 {
    VARIABLES.iter().find(|v| v.name == name).unwrap_or_else(|| panic!("{name} not declared")).vr
}

/// A step of the command at t = 0.1 s, then a step back at 0.4 s.
fn command(k: usize) -> f64 {
    if (10..40).contains(&k) {
        12.0
    } else {
        -2.0
    }
}

fn started(set: &[(&str, f64)]) -> Instance<PlantFmu> {
    let logger = Logger::new(None, std::ptr::null_mut(), "drive_lag", false);
    let mut inst: Instance<PlantFmu> = Instance::new(logger, None);
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set::<Real>(&[vr("theta0")], &[0.2]).unwrap();
    inst.set::<Real>(&[vr("F")], &[command(0)]).unwrap();
    for (name, value) in set {
        inst.set::<Real>(&[vr(name)], &[*value]).unwrap();
    }
    inst.exit_initialization_mode().unwrap();
    inst
}

/// Outputs `x, x_dot, theta, theta_dot, F_drive` after each of the steps `range`.
fn run(inst: &mut Instance<PlantFmu>, range: std::ops::Range<usize>) -> Vec<[f64; 5]> {
    let outputs = [vr("x"), vr("x_dot"), vr("theta"), vr("theta_dot"), vr("F_drive")];
    range
        .map(|k| {
            inst.set::<Real>(&[vr("F")], &[command(k)]).unwrap();
            inst.do_step(k as f64 * H, H).unwrap();
            let mut y = [0.0; 5];
            inst.get::<Real>(&outputs, &mut y).unwrap();
            y
        })
        .collect()
}

#[test]
fn f_drive_follows_the_step_with_the_time_constant() {
    let mut inst = started(&[("actuator_time_constant", TAU)]);
    let mut f0 = [0.0];
    inst.get::<Real>(&[vr("F_drive")], &mut f0).unwrap();
    assert_eq!(f0[0], -2.0, "the lag starts at rest at the initial command");
    let out = run(&mut inst, 0..40);
    for (k, y) in out.iter().enumerate() {
        // After step k the time is (k + 1) H; the step of F was set at 10 H.
        let t = (k + 1) as f64 * H;
        let expected = if t <= 10.0 * H + 1e-12 { -2.0 } else { 12.0 - 14.0 * (-(t - 10.0 * H) / TAU).exp() };
        assert!((y[4] - expected).abs() < 1e-12, "t = {t}: F_drive {} vs {expected}", y[4]);
    }
}

#[test]
fn the_lag_state_is_saved_restored_and_serialised() {
    let set = &[("actuator_time_constant", TAU), ("input_delay", 0.013)];
    let mut whole = started(set);
    let reference = run(&mut whole, 0..60);

    // Interrupted at 0.15 s, in the middle of the rise (F_drive still far from 12 N).
    let mut inst = started(set);
    let first = run(&mut inst, 0..15);
    assert_eq!(first[..], reference[..15]);
    assert!((first[14][4] - 12.0).abs() > 1.0, "not in the transient: F_drive {}", first[14][4]);
    let state = inst.get_state();
    let bytes = Instance::<PlantFmu>::serialize(&state);
    let after = run(&mut inst, 15..60);
    assert_eq!(after[..], reference[15..], "an uninterrupted continuation");

    inst.set_state(&state).unwrap();
    assert_eq!(run(&mut inst, 15..60)[..], reference[15..], "after set_state");

    let mut fresh = started(set);
    fresh.set_state(&Instance::<PlantFmu>::deserialize(&bytes).unwrap()).unwrap();
    assert_eq!(run(&mut fresh, 15..60)[..], reference[15..], "after serialise/deserialise in a fresh instance");

    // A buffer cut before the lag state is refused with a message (the checksum catches it
    // first; the model's reader would report the truncation).
    let cut = Instance::<PlantFmu>::deserialize(&bytes[..bytes.len() - 9]);
    assert!(cut.is_err());
}

/// A step below the time resolution (h > 0 but t + h == t, as an outside fuzzer called it):
/// fmi2OK, nothing moves, and the run goes on as if it had not been made.
#[test]
fn a_step_below_the_time_resolution_moves_nothing_and_succeeds() {
    let (mut a, mut b) = (started(&[]), started(&[]));
    let first = run(&mut a, 0..20);
    assert_eq!(first, run(&mut b, 0..20));
    let t = 20.0 * H;
    assert!(t + 1e-18 == t);
    b.do_step(t, 1e-18).expect("a step of 1e-18 s at 0.2 s is accepted");
    let outputs = [vr("x"), vr("x_dot"), vr("theta"), vr("theta_dot"), vr("F_drive")];
    let mut y = [0.0; 5];
    b.get::<Real>(&outputs, &mut y).unwrap();
    assert_eq!(y, first[19], "the tiny step moved the plant");
    assert_eq!(run(&mut a, 20..40), run(&mut b, 20..40));
}
