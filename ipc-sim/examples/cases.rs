//! Run every case with both controllers through the FMUs and print the metrics.
use ipc_sim::*;
fn main() {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "target/fmu".into());
    let fmus = LoopFmus::load(std::path::Path::new(&dir)).unwrap();
    for case in paper_cases().into_iter().chain(extra_cases()) {
        for (name, alg) in ALGORITHMS {
            let t0 = std::time::Instant::now();
            let tr = fmus.run(&case, alg).unwrap();
            let dt = t0.elapsed();
            let m = metrics(&tr);
            println!(
                "{:22} {:5} {:6.1} ms  late x {:.4} th {:.4} settle {:?} peakF {:.1} TV {:.1} effort {:.1} psi {:.2}",
                case.id,
                name,
                dt.as_secs_f64() * 1e3,
                m.late_x,
                m.late_theta,
                m.settling_time.map(|t| (t * 100.0).round() / 100.0),
                m.peak_force,
                m.chatter,
                m.effort,
                tr.psi_hat.last().unwrap()
            );
        }
    }
}
