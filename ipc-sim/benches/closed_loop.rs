//! The whole 10 s closed loop at 1 kHz through both FMUs with the native master (instantiate,
//! initialise, 10 000 communication steps with the full exchange, terminate). Needs the FMUs:
//! run `cargo run --release -p ipc-cli -- bundle` first.

use criterion::{criterion_group, criterion_main, Criterion};
use ipc_sim::{paper_cases, LoopFmus};
use std::path::Path;

fn bench(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmu");
    let fmus = LoopFmus::load(&dir).unwrap_or_else(|e| panic!("{e}: run `ipc bundle` first"));
    let nominal = &paper_cases()[0];
    let mut group = c.benchmark_group("closed loop 10 s at 1 kHz, nominal case");
    group.sample_size(30);
    for (name, alg) in ipc_sim::ALGORITHMS {
        group.bench_function(name, |b| b.iter(|| fmus.run(nominal, alg).unwrap()));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
