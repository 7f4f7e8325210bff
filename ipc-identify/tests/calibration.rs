//! Are the reported 95 % intervals honest? A Monte Carlo coverage study: the same experiment is
//! measured with 20 independent noise realisations, each is fitted as `ipc identify` fits an
//! effect (multiple shooting, window start states estimated with the parameters, the effect's
//! catalogue start values), and the fraction of intervals that contain the true value is
//! compared with 95 %.
//!
//! The experiment: the cart of a hanging pendulum driven by a multisine force plus a feedback
//! on the measured signals (so the force carries the sensor noise, as a controller's does),
//! measured at 1 kHz with white noise and encoder quantisation. The true
//! parameters are known to this test only; the fit sees the measured samples and the force.

mod common;

use common::record;
use ipc_identify::fit::levenberg_marquardt;
use ipc_identify::model::enable_effect;
use ipc_identify::{Experiment, ModelConfig, CATALOGUE};

const RUNS: u64 = 20;

/// z-scores (estimate - truth) / (half-width / 1.96) of every parameter over the runs, and how
/// many intervals covered the truth.
fn study(effect_name: &str, truth_values: &[f64], amplitude: f64) -> (Vec<f64>, usize, usize) {
    let effect = CATALOGUE.iter().find(|e| e.name == effect_name).unwrap();
    let mut truth = ModelConfig::nominal();
    enable_effect(&mut truth, effect);
    for (spec, v) in effect.params.iter().zip(truth_values) {
        truth.set(spec.name, *v).unwrap();
    }
    let mut base = ModelConfig::nominal();
    enable_effect(&mut base, effect);
    let start: Vec<f64> = effect.params.iter().map(|s| s.start.unwrap_or_else(|| base.get(s.name).unwrap())).collect();
    let (mut z, mut covered, mut total) = (Vec::new(), 0, 0);
    for seed in 1..=RUNS {
        let exp = Experiment::new(record(&truth, amplitude, seed), 0.3).unwrap();
        let train: Vec<usize> = (0..exp.windows.len()).step_by(2).collect();
        let fit = levenberg_marquardt(&exp, &base, effect.params, &start, &train).expect("the fit runs");
        for ((v, (lo, hi)), t) in fit.values.iter().zip(&fit.ci95).zip(truth_values) {
            total += 1;
            covered += (lo..=hi).contains(&t) as usize;
            z.push((v - t) / ((hi - lo) / 2.0 / 1.96));
        }
    }
    (z, covered, total)
}

fn check(effect: &str, truth: &[f64], amplitude: f64) {
    let (z, covered, total) = study(effect, truth, amplitude);
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (z.len() - 1) as f64).sqrt();
    let summary =
        format!("{effect}: {covered} of {total} intervals cover the truth; z mean {mean:+.2}, sd {sd:.2}; z {z:.2?}");
    println!("{summary}");
    // With honest intervals, coverage 95 %: fewer than 80 % has probability < 2 % for 20 runs.
    assert!(covered as f64 >= 0.8 * total as f64, "intervals too narrow or biased: {summary}");
    // No bias beyond a third of an interval's half-width (the mean of 20 z has sd 0.22).
    assert!(mean.abs() < 0.7, "biased: {summary}");
    // Honest intervals give z with sd 1: not far narrower, not far wider than the scatter.
    assert!(sd < 1.6, "intervals narrower than the scatter of the estimates: {summary}");
    assert!(sd > 0.5, "intervals far wider than the scatter of the estimates: {summary}");
}

#[test]
fn viscous_rail_friction_intervals_cover_the_truth() {
    check("cart_viscous_friction", &[5.0], 3.0);
}

#[test]
fn position_dependent_rail_friction_intervals_cover_the_truth() {
    // Stick-slip with the paper's curve at a third of its level: the hardest case.
    check("cart_position_friction", &[4.0, -1.5, 1.2], 6.0);
}
