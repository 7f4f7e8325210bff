//! Calibration of the held-out decision: how often does `identify` name an effect on clean data
//! (the nominal model is the truth), and does it name a real one on a short record?
//!
//! `nice cargo run --release -p ipc-identify --example calibration [-- --seeds N] [-- --case NAME]`
//!
//! Clean data: the forced hanging-pendulum experiment of the tests (`tests/common`: multisine
//! plus feedback on the measured signals, white noise and encoder quantisation), for each record
//! length (5 s, 10 s, 30 s, 40 episodes of 6 s) and log rate (1 kHz, 50 Hz), over independent
//! noise seeds; every applicable catalogue effect is a candidate. A false discovery is any named
//! effect. Power: a hidden viscous rail friction on a 7 s record.

#[path = "../tests/common/mod.rs"]
mod common;

use ipc_identify::{identify, Dataset, ModelConfig, Options};
use std::time::Instant;

struct Case {
    name: String,
    truth: ModelConfig,
    make: Box<dyn Fn(&ModelConfig, u64) -> Dataset>,
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for (rate, dt) in [("1 kHz", 1e-3), ("50 Hz", 0.02)] {
        for secs in [5.0, 10.0, 30.0] {
            out.push(Case {
                name: format!("clean {secs} s {rate}"),
                truth: ModelConfig::nominal(),
                make: Box::new(move |t, seed| common::record_with(t, 3.0, seed, secs, dt)),
            });
        }
        out.push(Case {
            name: format!("clean 40x6 s {rate}"),
            truth: ModelConfig::nominal(),
            make: Box::new(move |t, seed| common::episodes(t, 3.0, 1000 * seed, 40, 6.0, dt)),
        });
    }
    for (rate, dt) in [("1 kHz", 1e-3), ("50 Hz", 0.02)] {
        let mut truth = ModelConfig::nominal();
        truth.set("cart_viscous_friction", 5.0).unwrap();
        out.push(Case {
            name: format!("viscous 5 N s/m, 7 s {rate}"),
            truth,
            make: Box::new(move |t, seed| common::record_with(t, 3.0, seed, 7.0, dt)),
        });
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let seeds: u64 = flag("--seeds").map_or(20, |s| s.parse().expect("--seeds takes a number"));
    let only = flag("--case");
    println!("| record | runs | named (false discoveries on clean data) | best candidate's gain, median [max] | smallest p, median | horizon [s] | held-out | s per run |");
    println!("|---|---|---|---|---|---|---|---|");
    for case in cases().into_iter().filter(|c| only.as_ref().map_or(true, |o| c.name.contains(o.as_str()))) {
        let (mut named, mut gains, mut ps, mut names) = (0, Vec::new(), Vec::new(), Vec::new());
        let (mut horizon, mut held) = (0.0, String::new());
        let t0 = Instant::now();
        for seed in 1..=seeds {
            let data = (case.make)(&case.truth, seed);
            let id = identify(data, ModelConfig::nominal(), &Options::default()).expect("identify runs");
            if !id.accepted.is_empty() {
                named += 1;
                names.push(id.accepted.iter().map(|a| a.effect.name).collect::<Vec<_>>().join("+"));
            }
            let first = &id.rounds[0];
            gains.push(first.iter().map(|c| c.gain).fold(0.0, f64::max));
            ps.push(first.iter().map(|c| c.p_value).fold(1.0, f64::min));
            horizon = id.horizon;
            held = format!(
                "{} of {} windows{}",
                id.validation.len(),
                id.experiment.windows.len(),
                if id.held_out_episodes { ", whole episodes" } else { "" }
            );
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let max_gain = gains.iter().copied().fold(0.0, f64::max);
        names.sort();
        names.dedup();
        println!(
            "| {} | {} | {}{} | {:.3} [{:.3}] | {:.1e} | {} | {} | {:.1} |",
            case.name,
            seeds,
            named,
            if names.is_empty() { String::new() } else { format!(" ({})", names.join(", ")) },
            median(&mut gains),
            max_gain,
            median(&mut ps),
            horizon,
            held,
            t0.elapsed().as_secs_f64() / seeds as f64
        );
    }
}
