//! Wall time of `identify` on the two benchmark records (a benchmark, not a test: no thresholds).
//!
//! `cargo run --release -p ipc-identify --example speed [-- --threads N] [-- --repeat N]`
//!
//! 1. 40 episodes of 6 s at 50 Hz of the forced experiment of the tests (clean: nominal truth,
//!    so round 1 tries every candidate; with a hidden viscous rail friction, so two rounds run).
//! 2. The 55 s real free swing `../shared/data/real/single_pendulum_free_swing.csv` (1 kHz,
//!    theta and the published theta_dot), as `ipc identify` reads it by default.

#[path = "../tests/common/mod.rs"]
mod common;

use ipc_identify::{identify, parse_csv, Dataset, ModelConfig, Options, ReadOptions};
use std::time::Instant;

/// CPU seconds this process has used (all threads; Linux `/proc/self/stat`, clock ticks of
/// 1/100 s), `None` elsewhere: on a shared machine the wall time depends on the others' load.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split(' ').collect();
    // utime and stime are fields 14 and 15 of the whole line, 12 and 13 after the name.
    Some((fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?) / 100.0)
}

fn time(name: &str, data: &Dataset, opts: &Options, repeat: usize) {
    let mut best = f64::INFINITY;
    let mut cpu = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeat {
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let id = identify(data.clone(), ModelConfig::nominal(), opts).expect("identify runs");
        best = best.min(t0.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, cpu_seconds()) {
            cpu = cpu.min(b - a);
        }
        last = Some(id);
    }
    let id = last.unwrap();
    let tried: usize = id.rounds.iter().map(|r| r.len()).sum();
    println!(
        "{name}: {best:.2} s wall, {cpu:.2} s CPU (best of {repeat}); {} windows, {} candidate fits in {} rounds, cause {}",
        id.experiment.windows.len(),
        tried,
        id.rounds.len(),
        id.cause()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let threads = flag("--threads").map(|s| s.parse().expect("--threads takes a number"));
    let repeat = flag("--repeat").map_or(1, |s| s.parse().expect("--repeat takes a number"));
    let opts = Options { threads, ..Options::default() };
    println!("threads: {}", threads.map_or("one per core".to_string(), |n: usize| n.to_string()));
    let clean = common::episodes(&ModelConfig::nominal(), 3.0, 1, 40, 6.0, 0.02);
    time("40 x 6 s at 50 Hz, clean", &clean, &opts, repeat);
    let mut truth = ModelConfig::nominal();
    truth.set("cart_viscous_friction", 5.0).unwrap();
    let friction = common::episodes(&truth, 3.0, 1, 40, 6.0, 0.02);
    time("40 x 6 s at 50 Hz, viscous rail friction", &friction, &opts, repeat);
    let path = "../shared/data/real/single_pendulum_free_swing.csv";
    match std::fs::read_to_string(path) {
        Ok(text) => {
            let data = parse_csv(&text, &ReadOptions::default()).expect("the free swing reads");
            time("55 s real free swing at 1 kHz", &data, &opts, repeat);
        }
        Err(e) => println!("{path}: {e} (run from the repository root, with ../shared beside it)"),
    }
}
