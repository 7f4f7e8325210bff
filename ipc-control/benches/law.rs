//! One controller evaluation plus one adaptation step, for SMC and AFSMC, over a set of states
//! near the upright (a balancing trajectory's typical range).

use criterion::{criterion_group, criterion_main, Criterion};
use ipc_control::{Controller, ControllerConfig, ALGORITHMS};
use std::hint::black_box;

fn states() -> Vec<[f64; 4]> {
    (0..256)
        .map(|i| {
            let a = i as f64 * 0.0245;
            [0.7 * a.cos(), 0.3 * (1.3 * a).sin(), 0.14 * (0.7 * a).cos(), 0.5 * (2.1 * a).sin()]
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    for alg in ALGORITHMS {
        let mut ctl = Controller::paper(ControllerConfig::PAPER, alg);
        let states = states();
        let mut i = 0;
        c.bench_function(&format!("{}: evaluate + adapt", alg.name), |b| {
            b.iter(|| {
                let cmd = ctl.evaluate(black_box(states[i & 255]));
                ctl.advance(&cmd, 1e-3);
                i += 1;
                black_box(cmd.force)
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
