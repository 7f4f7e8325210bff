//! Discovery beyond the catalogue: lack of fit, proposals from the residual, identifiability.
//! Synthetic records with sensor noise and encoder quantisation; the tool sees only the
//! samples (and the logged force). Short records keep each identification to seconds.

mod common;

use common::{record_with, DT};
use ipc_identify::{identify, Dataset, ModelConfig, Options};
use ipc_physics::{Actuator, Plant, SensorModel, State};

/// Closed-loop forced record of `truth`, `seconds` long.
fn forced(truth: &ModelConfig, seed: u64, seconds: f64) -> Dataset {
    record_with(truth, 3.0, seed, seconds, &mut |_, _, u| u)
}

/// A free swing of the hanging pendulum on a fixed cart from `amplitude` rad, 1 kHz.
fn free_swing(truth: &ModelConfig, amplitude: f64, seed: u64, seconds: f64) -> Dataset {
    let sensor = SensorModel {
        x_noise_amplitude: 0.0,
        x_noise_std: 0.0,
        theta_noise_std: 5e-4,
        seed,
        x_resolution: 0.0,
        theta_resolution: std::f64::consts::TAU / 4096.0,
        theta_offset: 0.0,
    };
    let mut params = truth.plant;
    params.cart_fixed = true;
    let start = State { x: 0.0, x_dot: 0.0, theta: std::f64::consts::PI - amplitude, theta_dot: 0.0 };
    let mut plant = Plant::new(params, None, 1e-10, start, 0.0).unwrap();
    let mut drive = Actuator::new(truth.actuator, 0.0, 0.0);
    let n = (seconds / DT).round() as usize;
    let (mut time, mut theta) = (vec![], vec![]);
    for i in 0..=n {
        let t = i as f64 * DT;
        let s = plant.state();
        time.push(t);
        theta.push(sensor.measure(t, s.x, s.theta).1);
        if i < n {
            drive.drive(&mut plant, t, DT, 0.0).unwrap();
        }
    }
    Dataset { time, theta, ..Default::default() }
}

fn run(data: Dataset) -> ipc_identify::Identification {
    let id = identify(data, ModelConfig::nominal(), &Options::default()).expect("identification runs");
    let names: Vec<&str> = id.accepted.iter().map(|a| a.effect.name).collect();
    println!(
        "accepted {names:?}; level {:.3}; unexplained {:?}; proposals {:?}",
        id.rmse_extended,
        id.unexplained.as_ref().map(|u| (u.level, &u.correlates_with)),
        id.proposals.iter().map(|p| &p.effects).collect::<Vec<_>>()
    );
    id
}

#[test]
fn a_correct_model_leaves_noise_only() {
    for seed in [1, 2] {
        let id = run(forced(&ModelConfig::nominal(), seed, 8.0));
        assert!(id.accepted.is_empty(), "seed {seed}: named {:?}", id.cause());
        assert!(id.unexplained.is_none(), "seed {seed}: {:?}", id.unexplained);
        assert!(id.statement.starts_with("The final model explains the record"), "{}", id.statement);
    }
    let id = run(free_swing(&ModelConfig::nominal(), 0.5, 3, 12.0));
    assert!(id.unexplained.is_none(), "free swing: {:?}", id.unexplained);
}

/// Calibration of the noise-level limit: many seeds of clean records (run with
/// `cargo test --release -p ipc-identify --test beyond_catalogue -- --ignored --nocapture`).
#[test]
#[ignore]
fn calibration_of_the_lack_of_fit_test_on_clean_records() {
    let mut flagged = 0;
    let seeds = 1..=12u64;
    for seed in seeds.clone() {
        let id = run(forced(&ModelConfig::nominal(), seed, 8.0));
        flagged += id.unexplained.is_some() as usize;
        let z: Vec<String> = ipc_identify::proposals::implied_forces(&id.experiment, &id.extended, &id.validation)
            .map(|i| ipc_identify::lack_of_fit::correlations(&i))
            .unwrap_or_default()
            .iter()
            .map(|d| format!("{:.1}", d.2))
            .collect();
        println!("seed {seed}: level {:.3}, z {z:?}", id.rmse_extended);
    }
    println!("{flagged} of {} clean records flagged", seeds.count());
}
