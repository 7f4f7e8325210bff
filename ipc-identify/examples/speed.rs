//! Wall time of `identify` on the benchmark records (a benchmark, not a test: no thresholds).
//!
//! `cargo run --release -p ipc-identify --example speed [-- --threads N] [--repeat N] [--only TEXT]`
//! (`--only` runs the cases whose name contains TEXT, e.g. `1 kHz`).
//!
//! 1. A lab record: 30 episodes of 6 s at 50 Hz, encoders only, the command held between
//!    samples (`tests/common::lab_episodes`), clean (nominal truth: round 1 tries every
//!    candidate), and with a hidden viscous rail friction of 0.8 N s/m.
//! 2. A 30 s forced record at 1 kHz (`lab_record`), clean; and 120 s of it, for the growth.
//! 3. The 55 s real free swing `single_pendulum_free_swing.csv` (1 kHz, theta and the published
//!    theta_dot), as `ipc identify` reads it by default.
//! 4. The 40 real cart-pole episodes `cartpole-ini/episodes` with the lab's nominal model
//!    (`docs/examples/cartpole-ini.toml`) and the README's options.
//!
//! The real recordings are read from `../shared/data/real` or `data/real`
//! (`scripts/get-data.sh`); a missing one is said and skipped.

#[path = "../tests/common/mod.rs"]
mod common;

use ipc_identify::data::{join, read_record};
use ipc_identify::{identify, parse_csv, Dataset, ModelConfig, Options, ReadOptions};
use std::sync::OnceLock;
use std::time::Instant;

/// `--only TEXT`: run the cases whose name contains TEXT.
static ONLY: OnceLock<Option<String>> = OnceLock::new();

/// CPU seconds this process has used (all threads; Linux `/proc/self/stat`, clock ticks of
/// 1/100 s), `None` elsewhere: on a shared machine the wall time depends on the others' load.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split(' ').collect();
    // utime and stime are fields 14 and 15 of the whole line, 12 and 13 after the name.
    Some((fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?) / 100.0)
}

/// Whether the case `name` is to run (`--only`); a case not run is not generated either, so that
/// a profile of one case shows that case.
fn wanted(name: &str) -> bool {
    ONLY.get().and_then(|o| o.as_deref()).is_none_or(|only| name.contains(only))
}

fn time(name: &str, data: &Dataset, nominal: &ModelConfig, opts: &Options, repeat: usize) {
    if !wanted(name) {
        return;
    }
    let mut best = f64::INFINITY;
    let mut cpu = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeat {
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let id = identify(data.clone(), *nominal, opts).expect("identify runs");
        best = best.min(t0.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, cpu_seconds()) {
            cpu = cpu.min(b - a);
        }
        last = Some(id);
    }
    let id = last.unwrap();
    let fitted = id.rounds.iter().flatten().filter(|c| c.screened.is_none()).count();
    let tried: usize = id.rounds.iter().map(|r| r.len()).sum();
    println!(
        "{name}: {best:.2} s wall, {cpu:.2} s CPU (best of {repeat}); {} windows, {tried} candidates ({fitted} fitted) \
         in {} rounds, named {:?}, level {:.2}",
        id.experiment.windows.len(),
        id.rounds.len(),
        id.accepted.iter().map(|a| a.effect.name).collect::<Vec<_>>(),
        id.level
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let threads = flag("--threads").map(|s| s.parse().expect("--threads takes a number"));
    let repeat = flag("--repeat").map_or(1, |s| s.parse().expect("--repeat takes a number"));
    ONLY.set(flag("--only")).expect("set once");
    let opts = Options { threads, ..Options::default() };
    println!("threads: {}", threads.map_or("one per core".to_string(), |n: usize| n.to_string()));
    let nominal = ModelConfig::nominal();
    let name = "30 x 6 s at 50 Hz, clean";
    if wanted(name) {
        let clean = common::lab_episodes(&nominal, 1, 30, 6.0, 0.02);
        time(name, &clean, &nominal, &opts, repeat);
    }
    let name = "30 x 6 s at 50 Hz, viscous rail friction";
    if wanted(name) {
        let mut truth = ModelConfig::nominal();
        truth.set("cart_viscous_friction", 0.8).unwrap();
        let friction = common::lab_episodes(&truth, 1, 30, 6.0, 0.02);
        time(name, &friction, &nominal, &opts, repeat);
    }
    for seconds in [30.0, 120.0] {
        let name = format!("{seconds} s forced at 1 kHz, clean");
        if wanted(&name) {
            let forced = common::lab_record(&nominal, 1, seconds, 1e-3);
            time(&name, &forced, &nominal, &opts, repeat);
        }
    }
    match real("single_pendulum_free_swing.csv") {
        Some(path) => {
            let text = std::fs::read_to_string(&path).expect("the free swing reads");
            let data = parse_csv(&text, &ReadOptions::default()).expect("the free swing reads");
            time("55 s real free swing at 1 kHz", &data, &nominal, &opts, repeat);
        }
        None => println!("single_pendulum_free_swing.csv: not found (bash scripts/get-data.sh)"),
    }
    match real("cartpole-ini/episodes") {
        Some(dir) => {
            let mut o = ReadOptions { theta_sign: -1.0, ..ReadOptions::default() };
            for (signal, column) in [("theta", "angle"), ("x", "position"), ("F", "Q")] {
                o.columns.insert(signal.into(), column.into());
            }
            o.scale.insert("F".into(), 6.21);
            let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
            files.sort_by_key(|p| {
                let stem = p.file_stem().unwrap().to_string_lossy().to_string();
                stem.trim_start_matches("Experiment-").parse::<u32>().unwrap_or(u32::MAX)
            });
            let records = files
                .iter()
                .map(|p| read_record(&std::fs::read_to_string(p).unwrap(), &p.file_name().unwrap().to_string_lossy(), &o).unwrap())
                .collect();
            let data = join(records).unwrap().data;
            // The lab's nominal model as shipped for users (docs/examples/cartpole-ini.toml).
            let text = std::fs::read_to_string("docs/examples/cartpole-ini.toml").expect("run from the repository root");
            let table: toml::Table = text.parse().expect("docs/examples/cartpole-ini.toml is TOML");
            let mut lab = ModelConfig::nominal();
            for (name, v) in &table {
                lab.set(name, v.as_float().expect("numbers")).unwrap();
            }
            time("40 real cart-pole episodes at 50 Hz", &data, &lab, &opts, repeat);
        }
        None => println!("cartpole-ini/episodes: not found (bash scripts/get-data.sh)"),
    }
}

/// A real recording in `../shared/data/real` or `data/real` (run from the repository root).
fn real(relative: &str) -> Option<std::path::PathBuf> {
    ["../shared/data/real", "data/real"].iter().map(|d| std::path::Path::new(d).join(relative)).find(|p| p.exists())
}
