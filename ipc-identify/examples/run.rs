//! Development aid: identify a CSV and print the rounds.
use ipc_identify::*;
fn main() {
    let path = std::env::args().nth(1).expect("CSV path");
    let text = std::fs::read_to_string(&path).unwrap();
    let data = parse_csv(&text, &ReadOptions::default()).unwrap();
    let t0 = std::time::Instant::now();
    let progress =
        |p: &Progress| eprintln!("round {}: candidate {} of {}: {}", p.round, p.candidate, p.candidates, p.effect);
    let id = identify_with_progress(data, ModelConfig::nominal(), &Options::default(), &progress).unwrap();
    println!("{:.2} s; horizon {}; windows {}", t0.elapsed().as_secs_f64(), id.horizon, id.experiment.windows.len());
    println!("{}", id.statement);
    for (i, round) in id.rounds.iter().enumerate() {
        println!("round {i}");
        for c in round {
            let vals = c.fit.as_ref().map(|f| format!("{:?} ci {:?}", f.values, f.ci95)).unwrap_or_default();
            println!(
                "  {:24} gain {:7.3} p {:.1e} score {:9.2} sig {} {}",
                c.effect, c.gain, c.p_value, c.score, c.significant, vals
            );
        }
    }
    println!("stopped: {}", id.stop);
    println!(
        "cause {}; rmse {} -> {}; theta rad {:?} -> {:?}",
        id.cause(),
        id.rmse_nominal,
        id.rmse_extended,
        id.channel_rmse_nominal,
        id.channel_rmse_extended
    );
}
