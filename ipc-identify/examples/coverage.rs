//! Do the 95 % intervals cover the truth at lab rates (issue 20, item 3)? For every catalogue
//! effect hidden at a realistic value in lab records (`tests/common::lab_episodes`: 30 episodes
//! of 6 s, encoders only, the command held between samples) at 50 Hz and at 1 kHz, over
//! independent seeds: the effect is fitted as `ipc identify` fits it (multiple shooting, the
//! windows' start states free, the effect's catalogue start values, the training windows) and
//! the interval of each parameter is compared with the hidden value.
//!
//! `cargo run --release -p ipc-identify --example coverage -- [--seeds N] [--effect NAME] [--rate 50|1000] [--episodes N] [--identify [--min-gain G]]`
//! (`--identify`: the whole search on each record instead of the effect's fit alone: is the
//! effect named, is a second one named besides it, do the final intervals cover the truth, and
//! each record's level and stop on standard error;
//! `--min-gain`: the search's `Options::min_gain`, as `ipc identify --min-gain`)

#[path = "../tests/common/mod.rs"]
mod common;

use ipc_identify::fit::levenberg_marquardt;
use ipc_identify::model::enable_effect;
use ipc_identify::{Experiment, ModelConfig, Options, CATALOGUE};

/// Each effect's hidden values, in the order of its catalogue parameters.
pub const HIDDEN: &[(&str, &[f64])] = &[
    ("cart_viscous_friction", &[0.8]),
    ("cart_coulomb_friction", &[0.5]),
    ("cart_position_friction", &[2.0, -0.5, 0.4]),
    ("pivot_viscous_damping", &[0.002]),
    ("pivot_coulomb_friction", &[0.005]),
    ("actuator_gain", &[0.8]),
    ("actuator_deadzone", &[0.3]),
    ("input_delay", &[0.01]),
    ("theta_sensor_offset", &[0.02]),
    ("pendulum_length", &[0.40]),
    ("cart_mass", &[2.4]),
    ("cart_spring", &[6.0, 0.02]),
    ("cart_constant_force", &[0.3]),
    ("cart_quadratic_drag", &[1.0]),
    ("cart_stribeck_friction", &[1.0, 0.05]),
    ("pendulum_quadratic_drag", &[2e-3]),
    ("pendulum_inertia", &[0.3729, 0.005]),
    ("actuator_force_limit", &[3.0]),
];

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let seeds: u64 = flag("--seeds").map_or(20, |s| s.parse().expect("--seeds N"));
    let episodes: usize = flag("--episodes").map_or(30, |s| s.parse().expect("--episodes N"));
    let only = flag("--effect");
    let rates: Vec<f64> = match flag("--rate") {
        Some(r) => vec![r.parse().expect("--rate HZ")],
        None => vec![50.0, 1000.0],
    };
    if args.iter().any(|a| a == "--identify") {
        let min_gain = flag("--min-gain").map_or(Options::default().min_gain, |g| g.parse().expect("--min-gain G"));
        return whole_search(seeds, episodes, only.as_deref(), &rates, min_gain);
    }
    println!("| effect | hidden | rate | seeds | intervals covering the truth | z mean, sd |");
    println!("|---|---|---|---|---|---|");
    for (name, hidden) in HIDDEN {
        if only.as_ref().is_some_and(|o| o != name) {
            continue;
        }
        let (effect, truth) = hidden_truth(name, hidden);
        let mut base = ModelConfig::nominal();
        enable_effect(&mut base, effect);
        let start: Vec<f64> =
            effect.params.iter().map(|s| s.start.unwrap_or_else(|| base.get(s.name).unwrap())).collect();
        for &rate in &rates {
            let (mut covered, mut total, mut z) = (vec![0; hidden.len()], 0, Vec::new());
            for seed in 1..=seeds {
                let data = common::lab_episodes(&truth, seed, episodes, 6.0, 1.0 / rate);
                // The horizon `identify` chooses for a hanging pendulum.
                let mut exp = Experiment::new(data, 1.0).unwrap();
                // The Runge-Kutta pair `identify` would choose for this record.
                exp.choose_method(&base);
                let train: Vec<usize> = (0..exp.windows.len()).step_by(2).collect();
                // As `identify` starts a one-parameter effect: from the best of a coarse scan.
                let mut start = start.clone();
                if effect.params.len() == 1 {
                    let zero = ipc_identify::zero_offsets(&exp, &train);
                    let offsets = exp.refined_offsets_of(&base, &train).unwrap_or(zero.clone());
                    let best = ipc_identify::scan_parameter(&exp, &base, &effect.params[0], start[0], &train, &offsets, &zero);
                    start[0] = best.1;
                }
                let Some(fit) = levenberg_marquardt(&exp, &base, effect.params, &start, &train) else {
                    eprintln!("{name} {rate} Hz seed {seed}: the fit failed");
                    total += 1;
                    continue;
                };
                total += 1;
                for (i, ((v, (lo, hi)), t)) in fit.values.iter().zip(&fit.ci95).zip(hidden.iter()).enumerate() {
                    covered[i] += (lo..=hi).contains(&t) as usize;
                    z.push((v - t) / ((hi - lo) / 2.0 / 1.96));
                }
                eprintln!("{name} {rate} Hz seed {seed}: {:?} {:?}", fit.values, fit.ci95);
            }
            let mean = z.iter().sum::<f64>() / z.len().max(1) as f64;
            let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (z.len().max(2) - 1) as f64).sqrt();
            println!(
                "| {name} | {hidden:?} | {rate} Hz | {total} | {} | {mean:+.2}, {sd:.2} |",
                covered.iter().map(|c| format!("{c} of {total}")).collect::<Vec<_>>().join(", ")
            );
        }
    }
}

/// `--identify`: the whole search on each record, every catalogue effect a candidate, the nominal
/// model the start: is the hidden effect named, is any other effect named besides it (a second,
/// spurious one), and does the final fit's interval of each hidden parameter cover the truth?
fn whole_search(seeds: u64, episodes: usize, only: Option<&str>, rates: &[f64], min_gain: f64) {
    use ipc_identify::identify;
    println!("| effect | hidden | rate | seeds | named | a second effect named | intervals covering the truth | s per record |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, hidden) in HIDDEN {
        if only.is_some_and(|o| o != *name) {
            continue;
        }
        let (effect, truth) = hidden_truth(name, hidden);
        for &rate in rates {
            let (mut named, mut second, mut covered) = (0, 0, vec![0; hidden.len()]);
            let t0 = std::time::Instant::now();
            for seed in 1..=seeds {
                let data = common::lab_episodes(&truth, seed, episodes, 6.0, 1.0 / rate);
                let id = identify(data, ModelConfig::nominal(), &Options { min_gain, ..Options::default() })
                    .expect("identify runs");
                let names: Vec<&str> = id.accepted.iter().map(|a| a.effect.name).collect();
                let others: Vec<&str> = names.iter().copied().filter(|n| n != name).collect();
                if names.contains(name) {
                    named += 1;
                    let fit = &id.accepted.last().unwrap().fit;
                    for (i, (spec, t)) in effect.params.iter().zip(hidden.iter()).enumerate() {
                        if let Some(k) = fit.names.iter().position(|n| *n == spec.name) {
                            covered[i] += (fit.ci95[k].0..=fit.ci95[k].1).contains(t) as usize;
                        }
                    }
                }
                second += !others.is_empty() as usize;
                eprintln!("{name} {rate} Hz seed {seed}: named {names:?}, level {:.3}, stop {} {:?}", id.level, id.stop.reason.kind(), id.stop.reason.best().map(|b| (b.effect.clone(), b.gain)));
            }
            println!(
                "| {name} | {hidden:?} | {rate} Hz | {seeds} | {named} of {seeds} | {second} of {seeds} | {} | {:.1} |",
                covered.iter().map(|c| format!("{c} of {seeds}")).collect::<Vec<_>>().join(", "),
                t0.elapsed().as_secs_f64() / seeds as f64
            );
        }
    }
}

/// The catalogue effect `name` and the nominal model with it switched on at the `hidden` values.
fn hidden_truth(name: &str, hidden: &[f64]) -> (&'static ipc_identify::model::Effect, ModelConfig) {
    let effect = CATALOGUE.iter().find(|e| e.name == name).expect("a catalogue effect");
    let mut truth = ModelConfig::nominal();
    enable_effect(&mut truth, effect);
    for (spec, v) in effect.params.iter().zip(hidden.iter()) {
        truth.set(spec.name, *v).unwrap();
    }
    (effect, truth)
}
