//! Lab-rate calibration (issue 20): clean records as labs log them, the nominal model exact.
//! `cargo run --release -p ipc-identify --example lab_rate -- [--seeds N] [--case TEXT] [--min-gain G]`
//! (`--min-gain`: the search's `Options::min_gain`, as `ipc identify --min-gain`)
#[path = "../tests/common/mod.rs"]
mod common;

use ipc_identify::{identify, Dataset, ModelConfig, Options};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let seeds: u64 = flag("--seeds").map_or(20, |s| s.parse().expect("--seeds N"));
    let only = flag("--case");
    let options = Options {
        min_gain: flag("--min-gain").map_or(Options::default().min_gain, |g| g.parse().expect("--min-gain G")),
        ..Options::default()
    };
    println!("| record | rate | runs | level median [max] | level <= 1.15 | named | s per run |");
    println!("|---|---|---|---|---|---|---|");
    for (rate, dt) in [("50 Hz", 0.02), ("100 Hz", 0.01), ("200 Hz", 0.005), ("1 kHz", 0.001)] {
        for (shape, make) in [
            ("30 x 6 s", Box::new(|seed: u64, dt: f64| common::lab_episodes(&ModelConfig::nominal(), seed, 30, 6.0, dt)) as Box<dyn Fn(u64, f64) -> Dataset>),
            ("30 s", Box::new(|seed: u64, dt: f64| common::lab_record(&ModelConfig::nominal(), seed, 30.0, dt))),
        ] {
            let name = format!("{shape} {rate}");
            if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
                continue;
            }
            let t0 = Instant::now();
            let (mut levels, mut named, mut ok) = (Vec::new(), Vec::new(), 0);
            for seed in 1..=seeds {
                let id = identify(make(seed, dt), ModelConfig::nominal(), &options).expect("identify runs");
                levels.push(id.level);
                ok += (id.unexplained.is_none() && id.level <= 1.15) as usize;
                if !id.accepted.is_empty() {
                    named.push(id.accepted.iter().map(|a| a.effect.name).collect::<Vec<_>>().join("+"));
                }
                eprintln!("{name} seed {seed}: level {:.3} unexplained {:?} named {:?} | {}", id.level, id.unexplained.as_ref().map(|u| &u.correlates_with), named.last(), id.stop);
            }
            levels.sort_by(f64::total_cmp);
            println!(
                "| {shape} | {rate} | {seeds} | {:.3} [{:.3}] | {ok} of {seeds} | {} {:?} | {:.1} |",
                levels[levels.len() / 2],
                levels.last().unwrap(),
                named.len(),
                named,
                t0.elapsed().as_secs_f64() / seeds as f64
            );
        }
    }
}
