//! Records as labs log them (issue 20): 20 to 200 Hz as well as 1 kHz, encoders only (4096
//! counts per turn, 0.17 mm), the command held between samples, many short episodes. The
//! records are made here with IPC_Plant's physics (`tests/common`); the identification sees only
//! the samples and the force.
//!
//! The full calibration table (20 seeds per row, every rate) is
//! `cargo run --release -p ipc-identify --example lab_rate`; these tests run fewer seeds with
//! bounds that fit them.

mod common;

use common::{lab_episodes, lab_record};
use ipc_identify::{identify, noise_units, ModelConfig, Options};

/// The lack-of-fit limit of the tool itself.
const LIMIT: f64 = ipc_identify::lack_of_fit::NOISE_LEVEL_LIMIT;

fn assert_clean(name: &str, id: &ipc_identify::Identification) {
    assert!(id.level <= LIMIT, "{name}: level {:.3} above {LIMIT}: {}", id.level, id.statement);
    assert!(id.unexplained.is_none(), "{name}: {:?}", id.unexplained);
    assert!(!id.statement.contains("still missing"), "{name}: {}", id.statement);
    assert!(id.accepted.is_empty(), "{name}: named {:?}: {}", id.accepted.iter().map(|a| a.effect.name).collect::<Vec<_>>(), id.statement);
}

#[test]
fn clean_records_at_50_hz_sit_at_the_noise_floor() {
    for seed in 1..=2 {
        let id = identify(lab_episodes(&ModelConfig::nominal(), seed, 30, 6.0, 0.02), ModelConfig::nominal(), &Options::default()).unwrap();
        assert_clean(&format!("30 x 6 s at 50 Hz, seed {seed}"), &id);
        let id = identify(lab_record(&ModelConfig::nominal(), seed, 30.0, 0.02), ModelConfig::nominal(), &Options::default()).unwrap();
        assert_clean(&format!("30 s at 50 Hz, seed {seed}"), &id);
    }
}

#[test]
fn clean_records_at_100_hz_and_1_khz_sit_at_the_noise_floor() {
    let id = identify(lab_episodes(&ModelConfig::nominal(), 3, 30, 6.0, 0.01), ModelConfig::nominal(), &Options::default()).unwrap();
    assert_clean("30 x 6 s at 100 Hz", &id);
    let id = identify(lab_record(&ModelConfig::nominal(), 3, 30.0, 1e-3), ModelConfig::nominal(), &Options::default()).unwrap();
    assert_clean("30 s at 1 kHz", &id);
}

/// The start states are free, so a wrong model might hide its error behind them: it cannot.
/// The nominal model on records with a hidden viscous friction stays far above the floor, and
/// the exact model on the same records sits at it.
#[test]
fn a_wrong_model_cannot_hide_behind_its_start_states() {
    let mut truth = ModelConfig::nominal();
    truth.set("cart_viscous_friction", 0.8).unwrap();
    for (name, data) in [
        ("30 x 6 s at 50 Hz", lab_episodes(&truth, 7, 30, 6.0, 0.02)),
        ("30 s at 1 kHz", lab_record(&truth, 7, 30.0, 1e-3)),
    ] {
        let id = identify(data, ModelConfig::nominal(), &Options::default()).unwrap();
        let exp = &id.experiment;
        let wrong = noise_units(exp, &ModelConfig::nominal(), &id.validation).unwrap();
        let right = noise_units(exp, &truth, &id.validation).unwrap();
        println!("{name}: nominal {wrong:.2}, truth {right:.2} noise units; {}", id.statement);
        assert!(right <= LIMIT, "{name}: the true model at {right:.3}");
        assert!(wrong > 2.0 * LIMIT, "{name}: the wrong model at {wrong:.3} hides behind its start states");
        // And the tool names it, with an interval around the truth, and nothing else.
        assert_eq!(id.accepted.iter().map(|a| a.effect.name).collect::<Vec<_>>(), ["cart_viscous_friction"], "{name}: {}", id.statement);
        let fit = &id.accepted[0].fit;
        let (lo, hi) = fit.ci95[0];
        assert!((lo..=hi).contains(&0.8), "{name}: {} [{lo}, {hi}]", fit.values[0]);
    }
}

/// Thirty separate forced episodes are no free swing: no sentence about a swing's decay.
#[test]
fn no_swing_sentence_across_forced_episodes() {
    let id = identify(lab_episodes(&ModelConfig::nominal(), 5, 30, 6.0, 0.02), ModelConfig::nominal(), &Options::default()).unwrap();
    assert!(!id.statement.contains("swing loses"), "{}", id.statement);
    assert!(ipc_identify::describe::free_swing_episode(&id.experiment).is_none());
}

/// A free swing (cart clamped) released 1 rad from hanging, logged at `dt` through a
/// 4096-count encoder, `seconds` long.
fn free_swing(truth: &ModelConfig, seconds: f64, dt: f64) -> ipc_identify::Dataset {
    use ipc_physics::{Plant, State};
    let mut params = truth.plant;
    params.cart_fixed = true;
    let start = State { x: 0.0, x_dot: 0.0, theta: std::f64::consts::PI - 1.0, theta_dot: 0.0 };
    let mut plant = Plant::new(params, None, 1e-11, start, 0.0).unwrap();
    let q = common::LAB_THETA_RESOLUTION;
    let n = (seconds / dt).round() as usize;
    let (mut time, mut theta) = (Vec::new(), Vec::new());
    for i in 0..=n {
        time.push(i as f64 * dt);
        theta.push((plant.state().theta / q).round() * q);
        if i < n {
            plant.step(0.0, dt).unwrap();
        }
    }
    ipc_identify::Dataset { time, theta, ..Default::default() }
}

/// A nominal swing period off by a factor of 1.5 to 3: the fit still reaches the true length
/// (it starts from the measured period too), and a record of a few seconds, where the length
/// predicts every held-out window many times better, is enough to accept it.
#[test]
fn a_far_off_nominal_period_is_found_on_short_free_swings() {
    let mut truth = ModelConfig::nominal();
    truth.set("pivot_damping", 2e-3).unwrap();
    let true_length = truth.plant.pendulum_length;
    for (seconds, dt) in [(8.0, 1e-3), (5.0, 0.01)] {
        for period_factor in [1.5, 1.0 / 3.0, 3.0] {
            let data = free_swing(&truth, seconds, dt);
            let mut nominal = truth;
            nominal.plant.pendulum_length = true_length * period_factor * period_factor;
            let name = format!("{seconds} s at {} Hz, nominal period x{period_factor:.2}", 1.0 / dt);
            let id = identify(data, nominal, &Options::default()).unwrap();
            let length = id.extended.plant.pendulum_length;
            println!("{name}: length {length:.4} (true {true_length}); {}", id.stop);
            assert!(
                id.accepted.iter().any(|a| a.effect.params.iter().any(|p| p.name == "pendulum_length")),
                "{name}: no length named: {}",
                id.statement
            );
            assert!((length / true_length - 1.0).abs() < 0.01, "{name}: length {length} against {true_length}");
            let gain = id.accepted[0].gain;
            assert!(gain > 3.0, "{name}: gain {gain}");
        }
    }
}

/// A first-order drive lag and a transport delay are different physics, and a record that
/// resolves them tells them apart: each hidden alone is named as itself, with an interval around
/// the hidden value.
#[test]
fn a_drive_lag_is_told_from_a_delay() {
    for (effect, parameter, value) in [
        ("actuator_time_constant", "actuator_time_constant", 0.03),
        ("input_delay", "input_delay", 0.02),
    ] {
        let mut truth = ModelConfig::nominal();
        truth.set(parameter, value).unwrap();
        let id = identify(lab_episodes(&truth, 11, 10, 6.0, 0.005), ModelConfig::nominal(), &Options::default()).unwrap();
        let named: Vec<&str> = id.accepted.iter().map(|a| a.effect.name).collect();
        println!("{effect}: named {named:?}; {}", id.statement);
        assert_eq!(named.first(), Some(&effect), "{}", id.statement);
        assert!(id.unexplained.is_none(), "{effect}: {}", id.statement);
        let fit = &id.accepted[0].fit;
        let i = fit.names.iter().position(|n| *n == parameter).unwrap();
        let (lo, hi) = fit.ci95[i];
        assert!((lo..=hi).contains(&value), "{effect}: {} [{lo}, {hi}] for {value}", fit.values[i]);
    }
}

/// A lab that re-zeroes its angle encoder at every start: each of 12 episodes has its own zero
/// (up to 15 mrad, ten counts). The tool names the per-episode zeros, recovers each within its
/// interval, and the record then sits at the noise floor; no physics is bent to absorb them.
#[test]
fn an_encoder_zero_per_episode_is_named_per_episode() {
    let zero = |k: usize| 0.03 * (common::uniform(77, k as u64) - 0.5);
    let data = common::one_after_another(12, 10.0, |k| {
        let mut truth = ModelConfig::nominal();
        truth.theta_offset = zero(k);
        lab_record(&truth, 7700 + k as u64, 6.0, 0.02)
    });
    let id = identify(data, ModelConfig::nominal(), &Options::default()).unwrap();
    let named: Vec<&str> = id.accepted.iter().map(|a| a.effect.name).collect();
    println!("named {named:?}, level {:.2}; {}", id.level, id.statement);
    assert_eq!(named, ["episode_sensor_offsets"], "{}", id.statement);
    assert_eq!(id.episode_offsets.len(), 12);
    let mut covered = 0;
    for o in &id.episode_offsets {
        let truth = zero(o.segment);
        let (lo, hi) = o.theta_ci95;
        println!("{}: {:.5} [{lo:.5}, {hi:.5}] for {truth:.5}", o.name, o.theta);
        assert!((o.theta - truth).abs() < 2e-3, "{}: {} for {truth}", o.name, o.theta);
        covered += usize::from((lo..=hi).contains(&truth));
    }
    assert!(covered >= 10, "{covered} of 12 intervals cover the zero");
    assert!(id.level <= LIMIT, "level {:.3} after the zeros: {}", id.level, id.statement);
    assert!(id.statement.contains("differs from episode to episode"), "{}", id.statement);
}

/// A cable pulling the cart towards 2 cm off the rail's zero (a 6 N/m spring) at 50 Hz: the
/// search names the spring itself, alone, with intervals around both values. Its fit once
/// started at zero stiffness with the rest position at 0; the stiffness scan then met the
/// spring's whole pull as a constant force the record does not have, kept k = 0, and the search
/// named a constant force and the cart's mass instead. A constant force and the rest position
/// are one force, and the statement says no record separates them.
#[test]
fn a_cart_spring_is_named_as_itself_at_50_hz() {
    let mut truth = ModelConfig::nominal();
    truth.set("cart_spring_stiffness", 6.0).unwrap();
    truth.set("cart_spring_rest_position", 0.02).unwrap();
    let id = identify(lab_episodes(&truth, 5, 10, 6.0, 0.02), ModelConfig::nominal(), &Options::default()).unwrap();
    let named: Vec<&str> = id.accepted.iter().map(|a| a.effect.name).collect();
    println!("named {named:?}, level {:.3}; {}", id.level, id.statement);
    assert_eq!(named, ["cart_spring"], "{}", id.statement);
    assert!(id.unexplained.is_none(), "{}", id.statement);
    let fit = &id.accepted[0].fit;
    for (parameter, value) in [("cart_spring_stiffness", 6.0), ("cart_spring_rest_position", 0.02)] {
        let i = fit.names.iter().position(|n| *n == parameter).unwrap();
        let (lo, hi) = fit.ci95[i];
        assert!((lo..=hi).contains(&value), "{parameter}: {} [{lo}, {hi}] for {value}", fit.values[i]);
    }
    if id.statement.contains("cart_constant_force") {
        assert!(id.statement.contains("no record can"), "{}", id.statement);
    }
}

/// A cart faster than the sampling: 0.5 kg under 71.5 N·s/m of viscous friction (drive time
/// constant 8 ms) at 50 Hz takes up each held command within a sample, and the fourth
/// differences of its samples carried those kinks: the position noise was overstated 5 times,
/// the angle's twice, and the true model's level was 0.39, where a missing effect of up to that
/// factor would go unflagged. With the noise taken from the samples less the nominal model's
/// simulation the true model sits at 1 again (and the clean records above are unchanged: there
/// the two estimates agree).
#[test]
fn the_noise_yardstick_holds_for_a_cart_faster_than_the_sampling() {
    let mut truth = ModelConfig::nominal();
    for (name, value) in [("cart_mass", 0.5), ("actuator_gain", 6.43), ("cart_viscous_friction", 71.5)] {
        truth.set(name, value).unwrap();
    }
    let data = lab_episodes(&truth, 3, 10, 6.0, 0.02);
    let own = ipc_identify::Experiment::new(data.clone(), 1.0).unwrap();
    let (theta, x) = own.model_noise(&truth).unwrap();
    println!("noise: theta {:.3e} from the samples, {theta:.3e} less the model; x {:.3e}, {:.3e}", own.theta_scale, own.x_scale, x.unwrap());
    let id = identify(data, truth, &Options::default()).unwrap();
    println!("level {:.3}: {}", id.level, id.statement);
    assert!(id.level >= 0.85, "the true model at {:.3} noise units: the yardstick is too wide", id.level);
    assert_clean("0.5 kg cart at 50 Hz", &id);
}
