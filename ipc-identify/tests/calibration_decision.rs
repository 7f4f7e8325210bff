//! The held-out decision on short and episodic records, a few seeds of the study
//! `examples/calibration.rs` (its 20-seed table is in the README): clean data name nothing, a
//! hidden effect the fit improves severalfold is named on a 7 s record, whole episodes are held
//! out, and the result says why it stopped.

mod common;

use common::{episodes, record_with};
use ipc_identify::{identify, identify_with_progress, ModelConfig, Options, Progress, StopReason};
use std::cell::RefCell;

const RATE_50HZ: f64 = 0.02;

fn viscous() -> ModelConfig {
    let mut truth = ModelConfig::nominal();
    truth.set("cart_viscous_friction", 5.0).unwrap();
    truth
}

#[test]
fn clean_short_records_name_nothing_and_say_why() {
    for seed in 1..=3 {
        let data = record_with(&ModelConfig::nominal(), 3.0, seed, 5.0, RATE_50HZ);
        let id = identify(data, ModelConfig::nominal(), &Options::default()).unwrap();
        assert_eq!(id.cause(), "none", "seed {seed}: {}", id.stop);
        // The shorter automatic horizon leaves enough windows for the fit and the test.
        assert!(id.experiment.windows.len() >= 16, "seed {seed}: {} windows", id.experiment.windows.len());
        // Why, in numbers: the screen's best decrease, or the best candidate's gain over windows.
        assert_eq!(id.stop.accepted, 0, "{}", id.stop);
        match &id.stop.reason {
            StopReason::AllScreened { largest, .. } => assert!(*largest < ipc_identify::SCREEN_DECREASE, "{}", id.stop),
            StopReason::GainTooSmall { best, min_gain } => assert!(best.gain < *min_gain && best.windows > 0, "{}", id.stop),
            StopReason::NotSignificant { best, alpha, .. } => assert!(best.p_value >= *alpha, "{}", id.stop),
            other => panic!("seed {seed}: stopped for {}: {}", other.kind(), id.stop),
        }
        assert!(id.stop.to_string().starts_with("no effect is named"), "{}", id.stop);
        assert!(id.statement.contains("No effect is named"), "{}", id.statement);
    }
}

#[test]
fn a_severalfold_effect_is_named_on_a_7_s_record() {
    let mut seen = Vec::new();
    for seed in 1..=2 {
        let data = record_with(&viscous(), 3.0, seed, 7.0, RATE_50HZ);
        let calls = RefCell::new(Vec::<Progress>::new());
        let opts = Options { max_effects: 1, ..Options::default() };
        let id = identify_with_progress(data, ModelConfig::nominal(), &opts, &|p| calls.borrow_mut().push(p.clone())).unwrap();
        assert_eq!(id.cause(), "cart_viscous_friction", "seed {seed}: {}", id.stop);
        let a = &id.accepted[0];
        assert!(a.gain >= 5.0 && a.identifiable, "seed {seed}: gain {} identifiable {}", a.gain, a.identifiable);
        let (lo, hi) = a.fit.ci95[0];
        assert!(lo < 5.0 && 5.0 < hi, "seed {seed}: [{lo}, {hi}]");
        // One progress call per candidate of the one round, numbered in order.
        let calls = calls.into_inner();
        assert_eq!(calls.len(), id.rounds[0].len());
        assert!(calls
            .iter()
            .enumerate()
            .all(|(k, p)| p.round == 1 && p.candidate == k + 1 && p.candidates == calls.len()));
        assert_eq!(id.stop.reason, StopReason::MaxEffects { max: 1 }, "{}", id.stop);
        seen.push(a.fit.values[0]);
    }
    println!("fitted viscous friction: {seen:?}");
}

#[test]
fn with_episodes_whole_episodes_are_held_out_and_clean_data_name_nothing() {
    let data = episodes(&ModelConfig::nominal(), 3.0, 7, 6, 6.0, RATE_50HZ);
    let id = identify(data, ModelConfig::nominal(), &Options::default()).unwrap();
    assert!(id.held_out_episodes);
    let train: Vec<usize> = id.train.iter().map(|&w| id.experiment.windows[w].segment).collect();
    let held: Vec<usize> = id.validation.iter().map(|&w| id.experiment.windows[w].segment).collect();
    assert!(held.iter().all(|s| !train.contains(s)), "an episode is in both: {train:?} {held:?}");
    assert!(held.iter().all(|s| s % 2 == 1) && train.iter().all(|s| s % 2 == 0));
    assert_eq!(id.cause(), "none", "{}", id.stop);
}
