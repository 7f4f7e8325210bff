//! The report's sentence on what the nominal model gets wrong must name, in physical terms,
//! what the measurement shows: the force on the cart that the measured motion needs beyond the
//! nominal model's, and what it follows. It comes from the nominal model and the data alone,
//! before any catalogue effect is fitted, so it is checked here against hidden effects of
//! known size.

mod common;

use common::record;
use ipc_identify::describe::CartForceAnalysis;
use ipc_identify::{Experiment, ModelConfig};

fn statement(truth: &ModelConfig, amplitude: f64) -> String {
    let exp = Experiment::new(record(truth, amplitude, 5), 0.3).unwrap();
    let s = CartForceAnalysis::new(&exp, &ModelConfig::nominal()).unwrap().statement();
    println!("{s}");
    s
}

/// The first number after `marker` in `s`.
fn number_after(s: &str, marker: &str) -> f64 {
    let rest = &s[s.find(marker).unwrap_or_else(|| panic!("no '{marker}' in: {s}")) + marker.len()..];
    let num: String =
        rest.trim_start().chars().take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-' || *c == '+').collect();
    num.parse().unwrap_or_else(|_| panic!("no number after '{marker}' in: {s}"))
}

fn with(name: &str, value: f64) -> ModelConfig {
    let mut truth = ModelConfig::nominal();
    truth.set(name, value).unwrap();
    truth
}

#[test]
fn dry_rail_friction_shows_as_a_force_against_the_motion() {
    let s = statement(&with("cart_coulomb_friction", 3.0), 6.0);
    assert!(s.contains("N against the direction of motion"), "{s}");
    let size = number_after(&s, "noise included):");
    assert!((size - 3.0).abs() < 0.5, "{size} N for 3 N: {s}");
}

#[test]
fn position_dependent_friction_shows_as_dry_friction_at_the_level_where_the_cart_runs() {
    let mut truth = ModelConfig::nominal();
    truth.plant.rail_friction.position_dependent = true;
    for (name, v) in [("friction_F0", 4.0), ("friction_a", -1.5), ("friction_b", 1.2)] {
        truth.set(name, v).unwrap();
    }
    let s = statement(&truth, 6.0);
    assert!(s.contains("N against the direction of motion"), "{s}");
    // The curve spans 2.08 .. 5.92 N along the rail.
    let size = number_after(&s, "noise included):");
    assert!((2.08..=5.92).contains(&size), "{size} N: {s}");
}

#[test]
fn viscous_rail_friction_shows_as_a_force_proportional_to_the_velocity() {
    let s = statement(&with("cart_viscous_friction", 5.0), 3.0);
    assert!(s.contains("times the velocity, against it"), "{s}");
    let size = number_after(&s, "noise included):");
    assert!((size - 5.0).abs() < 0.5, "{size} N s/m for 5: {s}");
}

#[test]
fn a_weak_drive_shows_as_a_fraction_of_the_command() {
    let s = statement(&with("actuator_gain", 0.8), 3.0);
    let percent = number_after(&s, "the cart responds to");
    assert!((percent - 80.0).abs() < 4.0, "{percent} % for 80 %: {s}");
}

#[test]
fn a_heavier_cart_shows_as_a_smaller_response_to_the_drive() {
    // 2.6 kg instead of 2.1: the cart accelerates as if it got 2.1 / 2.6 = 81 % of the force.
    let s = statement(&with("cart_mass", 2.6), 3.0);
    let percent = number_after(&s, "the cart responds to");
    assert!((percent - 81.0).abs() < 5.0, "{percent} % for 81 %: {s}");
}

#[test]
fn the_nominal_plant_shows_no_extra_force() {
    let s = statement(&ModelConfig::nominal(), 3.0);
    assert!(s.contains("follows neither"), "{s}");
    assert!(!s.contains("stands still"), "{s}");
}

#[test]
fn the_statement_does_not_call_the_model_complete_when_a_fit_gains_severalfold() {
    // The cart-force analysis of a clean record sees nothing; a candidate that predicts the
    // held-out data 5x better contradicts "nothing is missing", so the text may not say it.
    let exp = Experiment::new(record(&ModelConfig::nominal(), 3.0, 5), 0.3).unwrap();
    let analysis = CartForceAnalysis::new(&exp, &ModelConfig::nominal()).unwrap();
    let s = analysis.statement_given(Some(("pendulum_length", 5.0)));
    assert!(!s.contains("no systematic cart force is missing") && s.contains("pendulum_length"), "{s}");
    let small = analysis.statement_given(Some(("pendulum_length", 1.05)));
    assert!(small.contains("no systematic cart force is missing"), "{small}");
}
