#[path = "../tests/common/mod.rs"]
mod common;
use ipc_identify::{identify_with_progress, ModelConfig, Options};
use std::time::Instant;
fn main() {
    let data = common::lab_episodes(&ModelConfig::nominal(), 1, 30, 6.0, 0.02);
    let t0 = Instant::now();
    let last = std::cell::Cell::new(0.0);
    let id = identify_with_progress(data, ModelConfig::nominal(), &Options::default(), &|p| {
        let t = t0.elapsed().as_secs_f64();
        eprintln!("{:6.2} (+{:.2}) round {} {} {}", t, t - last.get(), p.round, p.candidate, p.effect);
        last.set(t);
    }).unwrap();
    eprintln!("total {:.2} s, level {:.3}", t0.elapsed().as_secs_f64(), id.level);
}
