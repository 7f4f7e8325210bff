//! Raw lab logs: each feature of the reader on a log of the plant itself, checked by predicting
//! it with the true model from the true window start states (so the only error left is the
//! integrator's, some 1e-9 rad, unless the reader got the timing, the units or the episodes
//! wrong); and the input checks on the shared real recordings (`../shared/data/real`).

use ipc_identify::checks::{check_input, CheckError};
use ipc_identify::data::{join, read_record, Note, Record};
use ipc_identify::{channel_rmse, Experiment, ModelConfig, ReadOptions};
use ipc_physics::{Actuator, Plant, State};
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

/// A logged run of the nominal plant: the times, the true state at each and the force held
/// from each time to the next. `jitter` is the relative spread of the 10 ms steps.
struct Run {
    time: Vec<f64>,
    states: Vec<State>,
    force: Vec<f64>,
    cart_fixed: bool,
}

/// A deterministic sequence in [0, 1) (a test needs the same jitter on every machine).
fn uniform(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

fn run(samples: usize, jitter: f64, start: State, cart_fixed: bool, force_amplitude: f64) -> Run {
    let mut params = ModelConfig::nominal().plant;
    params.cart_fixed = cart_fixed;
    let mut plant = Plant::new(params, None, 1e-11, start, 0.0).unwrap();
    let mut drive = Actuator::new(ModelConfig::nominal().actuator, 0.0, 0.0);
    let mut seed = 7;
    let mut t = 0.0f64;
    let mut out = Run { time: vec![], states: vec![], force: vec![], cart_fixed };
    for i in 0..samples {
        // A multisine force and a pull towards the middle, as a lab's excitation.
        let u = force_amplitude * ((3.1 * t).sin() + (7.3 * t + 1.0).sin()) - 20.0 * plant.state().x;
        out.time.push(t);
        out.states.push(plant.state());
        out.force.push(u);
        if i + 1 < samples {
            let dt = 0.01 * (1.0 + jitter * (2.0 * uniform(&mut seed) - 1.0));
            drive.drive(&mut plant, t, dt, u).unwrap();
            t += dt;
        }
    }
    out
}

/// A swinging hanging pendulum on a forced cart.
fn forced_swing(samples: usize, jitter: f64) -> Run {
    run(samples, jitter, State { x: 0.0, x_dot: 0.0, theta: PI - 0.4, theta_dot: 0.0 }, false, 3.0)
}

/// The log of `r` as CSV, the rows `keep` only, each row from `row(i)`.
fn csv(header: &str, keep: &[usize], row: impl Fn(usize) -> String) -> String {
    std::iter::once(header.to_string()).chain(keep.iter().map(|&i| row(i))).collect::<Vec<_>>().join("\n")
}

/// The angle error [rad] of the true model over every window, each simulated from the true
/// state at its start; `kept[i]` is the run's sample of the record's sample i.
fn true_model_error(record: &Record, r: &Run, kept: &[usize]) -> f64 {
    let mut exp = Experiment::new(record.data.clone(), 0.3).unwrap();
    assert_eq!(exp.cart_fixed, r.cart_fixed);
    for w in &mut exp.windows {
        w.state = r.states[kept[w.start]];
        w.free.clear();
    }
    let all: Vec<usize> = (0..exp.windows.len()).collect();
    channel_rmse(&exp, &ModelConfig::nominal(), &all).unwrap().0
}

fn opts(pairs: &[(&str, &str)], scales: &[(&str, f64)]) -> ReadOptions {
    let mut o = ReadOptions::default();
    o.columns.extend(pairs.iter().map(|(a, b)| (a.to_string(), b.to_string())));
    o.scale.extend(scales.iter().map(|(a, b)| (a.to_string(), *b)));
    o
}

#[test]
fn jittered_time_stamps_are_simulated_at_the_logged_times() {
    let r = forced_swing(600, 0.3);
    let all: Vec<usize> = (0..r.time.len()).collect();
    // A lab's log: wall-clock time in ms not starting at 0, the lab's own names and a normalised
    // command Q = F / 6.21.
    let text = csv("stamp_ms,angle,position,Q", &all, |i| {
        format!("{:?},{:?},{:?},{:?}", 39_379.0 + 1e3 * r.time[i], r.states[i].theta, r.states[i].x, r.force[i] / 6.21)
    });
    let o = opts(
        &[("time", "stamp_ms"), ("theta", "angle"), ("x", "position"), ("F", "Q")],
        &[("time", 1e-3), ("F", 6.21)],
    );
    let rec = read_record(&text, "lab.csv", &o).unwrap();
    assert!((rec.data.time[0] - 39.379).abs() < 1e-9);
    assert!(rec.notes.is_empty(), "{:?}", rec.notes);
    let exact = true_model_error(&rec, &r, &all);
    assert!(exact < 1e-6, "the true model on the logged times: {exact} rad");
    // The same samples on a uniform time axis (what a reader that ignored the stamps would
    // simulate): the error is the jitter's.
    let mut uniform = rec.clone();
    let (t0, t1, n) = (uniform.data.time[0], *uniform.data.time.last().unwrap(), uniform.data.time.len());
    uniform.data.time = (0..n).map(|i| t0 + (t1 - t0) * i as f64 / (n - 1) as f64).collect();
    let wrong = true_model_error(&uniform, &r, &all);
    assert!(wrong > 1000.0 * exact.max(1e-9) && wrong > 1e-4, "uniform time axis: {wrong} rad, logged: {exact}");
    // Without --scale F=6.21 the command is taken as newtons: the prediction is wrong.
    let unscaled = read_record(
        &text,
        "lab.csv",
        &opts(&[("time", "stamp_ms"), ("theta", "angle"), ("x", "position"), ("F", "Q")], &[("time", 1e-3)]),
    )
    .unwrap();
    assert!(true_model_error(&unscaled, &r, &all) > 1e-3);
}

#[test]
fn a_short_gap_is_bridged_and_a_long_gap_splits_the_record() {
    let r = forced_swing(800, 0.05);
    let row = |i: usize| format!("{:?},{:?},{:?},{:?}", r.time[i], r.states[i].theta, r.states[i].x, r.force[i]);
    // Three samples lost at 200: bridged, one episode.
    let short: Vec<usize> = (0..800).filter(|i| !(200..203).contains(i)).collect();
    let rec = read_record(&csv("time,theta,x,F", &short, row), "short.csv", &ReadOptions::default()).unwrap();
    assert_eq!(rec.data.episodes().len(), 1);
    assert!(matches!(&rec.notes[..], [Note::GapBridged { row: 202, .. }]), "{:?}", rec.notes);
    // The command at the lost samples was never logged: the model holds the last one over the
    // gap, so only the windows across it see an error.
    let exp = Experiment::new(rec.data.clone(), 0.3).unwrap();
    assert!(exp.windows.iter().any(|w| w.start < 200 && w.end > 200), "a window spans the bridged gap");
    // Thirty lost at 400 (more than the bridged gap): two episodes, no window across the gap,
    // and the true model predicts both exactly from their own states.
    let long: Vec<usize> = (0..800).filter(|i| !(400..430).contains(i)).collect();
    let rec = read_record(&csv("time,theta,x,F", &long, row), "long.csv", &ReadOptions::default()).unwrap();
    let eps = rec.data.episodes();
    assert_eq!(eps.len(), 2);
    assert_eq!((eps[0].name.as_str(), eps[0].end, eps[1].name.as_str()), ("long.csv part 1", 400, "long.csv part 2"));
    assert!(matches!(&rec.notes[..], [Note::Split { row: 402, .. }]), "{:?}", rec.notes);
    let exp = Experiment::new(rec.data.clone(), 0.3).unwrap();
    assert!(exp.windows.iter().all(|w| w.end < 400 || w.start >= 400));
    assert!(exp.windows.iter().any(|w| w.segment == 1));
    let e = true_model_error(&rec, &r, &long);
    assert!(e < 1e-6, "{e} rad");
}

#[test]
fn a_wrapped_angle_is_unwrapped_and_predicted() {
    // A pendulum on a fixed pivot turning over the top (12 rad/s at the bottom), logged by a
    // lab with the opposite sign and wrapped to (-pi, pi].
    let r = run(500, 0.1, State { x: 0.0, x_dot: 0.0, theta: PI, theta_dot: 12.0 }, true, 0.0);
    let all: Vec<usize> = (0..500).collect();
    let wrap = |v: f64| v - TAU * ((v + PI) / TAU).floor();
    let text = csv("time,angle", &all, |i| format!("{:?},{:?}", r.time[i], wrap(-r.states[i].theta)));
    let o = ReadOptions { theta_sign: -1.0, ..opts(&[("theta", "angle")], &[]) };
    let rec = read_record(&text, "turning.csv", &o).unwrap();
    let jumps = match &rec.notes[..] {
        [Note::Unwrapped { jumps, .. }] => *jumps,
        other => panic!("{other:?}"),
    };
    assert!(jumps >= 4, "{jumps}");
    // Unwrapped to the true angle (up to whole turns), so the true model predicts it.
    let turns = (rec.data.theta[0] - r.states[0].theta) / TAU;
    assert!((turns - turns.round()).abs() < 1e-9);
    let e = true_model_error(&rec, &r, &all);
    assert!(e < 1e-6, "{e} rad");
}

#[test]
fn episodes_from_a_column_and_from_several_files() {
    let a = forced_swing(300, 0.1);
    let b = run(300, 0.1, State { x: 0.05, x_dot: 0.0, theta: PI + 0.3, theta_dot: 0.0 }, false, 2.0);
    let all: Vec<usize> = (0..300).collect();
    let row =
        |r: &Run, i: usize| format!("{:?},{:?},{:?},{:?}", r.time[i], r.states[i].theta, r.states[i].x, r.force[i]);
    // One file with an episode column: both runs' times start at 0.
    let mut text = csv("trial,time,theta,x,F", &all, |i| format!("1,{}", row(&a, i)));
    text.push('\n');
    text.push_str(&csv("", &all, |i| format!("2,{}", row(&b, i)))[1..]);
    let rec = read_record(&text, "both.csv", &opts(&[("episode", "trial")], &[])).unwrap();
    let names: Vec<String> = rec.data.episodes().into_iter().map(|e| e.name).collect();
    assert_eq!(names, ["both.csv episode 1", "both.csv episode 2"]);
    // Two files.
    let files = join(vec![
        read_record(&csv("time,theta,x,F", &all, |i| row(&a, i)), "a.csv", &ReadOptions::default()).unwrap(),
        read_record(&csv("time,theta,x,F", &all, |i| row(&b, i)), "b.csv", &ReadOptions::default()).unwrap(),
    ])
    .unwrap();
    assert_eq!(files.data.episodes().iter().map(|e| e.name.as_str()).collect::<Vec<_>>(), ["a.csv", "b.csv"]);
    // Either way each episode is predicted from its own states with its own force.
    let both = Run {
        time: a.time.iter().chain(&b.time).copied().collect(),
        states: a.states.iter().chain(&b.states).copied().collect(),
        force: vec![],
        cart_fixed: false,
    };
    let kept: Vec<usize> = (0..600).collect();
    for rec in [&rec, &files] {
        let e = true_model_error(rec, &both, &kept);
        assert!(e < 1e-6, "{e} rad");
    }
}

#[path = "../../tests/support/real_data.rs"]
mod real_data;

fn read_file(path: &Path, o: &ReadOptions) -> Record {
    let text = std::fs::read_to_string(path).unwrap();
    read_record(&text, &path.file_name().unwrap().to_string_lossy(), o).unwrap()
}

/// The cart-pole README's options: `--column theta=angle --column x=position --column F=Q
/// --scale F=6.21 --theta-sign -1`.
fn cartpole_options() -> ReadOptions {
    ReadOptions { theta_sign: -1.0, ..opts(&[("theta", "angle"), ("x", "position"), ("F", "Q")], &[("F", 6.21)]) }
}

fn cartpole_files(test: &str) -> Option<Vec<PathBuf>> {
    let dir = real_data::real_data("cartpole-ini/episodes", test)?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.retain(|p| p.extension().is_some_and(|x| x == "csv"));
    files.sort();
    assert_eq!(files.len(), 40, "the 40 cart-pole episodes in {}", dir.display());
    Some(files)
}

#[test]
fn the_cartpole_logs_are_read_as_they_are_and_pass_the_checks() {
    let Some(files) = cartpole_files("the_cartpole_logs_are_read_as_they_are_and_pass_the_checks") else { return };
    let o = cartpole_options();
    let records: Vec<Record> = files.iter().map(|p| read_file(p, &o)).collect();
    let rec = join(records).unwrap();
    assert_eq!(rec.data.episodes().len(), 40);
    assert!((rec.median_interval - 0.0203).abs() < 5e-4, "{}", rec.median_interval);
    // Each episode's angle wraps while the pole swings through hanging; some samples are lost.
    let unwrapped = rec.notes.iter().filter(|n| matches!(n, Note::Unwrapped { .. })).count();
    assert_eq!(unwrapped, 40);
    let bridged = rec.notes.iter().filter(|n| matches!(n, Note::GapBridged { .. })).count();
    assert!((10..=30).contains(&bridged), "{bridged} bridged gaps");
    assert!(!rec.notes.iter().any(|n| matches!(n, Note::Split { .. } | Note::LeftOut { .. })), "{:?}", rec.notes);
    assert!(rec.data.time.windows(2).all(|w| w[1] > w[0]));
    assert!(
        rec.data.theta.iter().all(|t| t.is_finite())
            && rec.data.force.as_ref().unwrap().iter().all(|f| f.abs() <= 6.21 + 1e-9)
    );
    assert_eq!(check_input(&rec, &o, &[]), Ok(()));
    // The realistic mistake: the command column not named, the cart moves.
    let no_force = ReadOptions { theta_sign: -1.0, ..opts(&[("theta", "angle"), ("x", "position")], &[]) };
    let rec = read_file(&files[0], &no_force);
    let e = check_input(&rec, &no_force, &[]).unwrap_err();
    assert!(matches!(e, CheckError::ForceMissing { .. }) && e.to_string().contains("--column F=NAME"), "{e}");
}

#[test]
fn the_free_swing_passes_the_checks_and_its_mistakes_are_named() {
    let Some(path) =
        real_data::real_data("single_pendulum_free_swing.csv", "the_free_swing_passes_the_checks_and_its_mistakes_are_named")
    else {
        return;
    };
    // Its README: theta = pi is hanging, time in s; no option needed.
    let o = ReadOptions::default();
    let rec = read_file(&path, &o);
    assert!(rec.notes.is_empty(), "{:?}", rec.notes);
    assert_eq!(check_input(&rec, &o, &[]), Ok(()));
    // A --theta-offset given although the zero is already the upright.
    let shifted = ReadOptions { theta_offset: PI, ..Default::default() };
    let e = check_input(&read_file(&path, &shifted), &shifted, &[]).unwrap_err();
    match &e {
        CheckError::HangingZero { period, offset, .. } => {
            assert!((period - 0.824).abs() < 0.02, "{period}");
            assert!(offset.abs() < 1e-12, "{offset}");
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("drop the option"), "{e}");
    // Time in ms.
    let ms = opts(&[], &[("time", 1e3)]);
    let e = check_input(&read_file(&path, &ms), &ms, &[]).unwrap_err();
    assert!(matches!(e, CheckError::Interval { .. }) && e.to_string().contains("--scale time=1e-3"), "{e}");
    // Degrees.
    let deg = opts(&[], &[("theta", 180.0 / PI), ("theta_dot", 180.0 / PI)]);
    let e = check_input(&read_file(&path, &deg), &deg, &[]).unwrap_err();
    assert!(matches!(e, CheckError::Degrees { .. }) && e.to_string().contains("--scale theta=0.0174533"), "{e}");
}

#[test]
fn an_episode_too_short_for_a_window_is_named_as_left_out() {
    use ipc_identify::report::{episode_scores, episodes_json};
    use ipc_identify::{identify, Options};
    let swing = |n, theta| run(n, 0.05, State { x: 0.0, x_dot: 0.0, theta, theta_dot: 0.0 }, true, 0.0);
    let (long, short) = (swing(700, PI - 0.5), swing(60, PI - 0.2));
    let log = |r: &Run| {
        let all: Vec<usize> = (0..r.time.len()).collect();
        csv("time,theta", &all, |i| format!("{:?},{:?}", r.time[i], r.states[i].theta))
    };
    let o = ReadOptions::default();
    let rec = join(vec![
        read_record(&log(&long), "long.csv", &o).unwrap(),
        read_record(&log(&short), "short.csv", &o).unwrap(),
    ])
    .unwrap();
    // No effect tried: only the windows and the scores matter here.
    let options = Options { horizon: Some(1.0), max_effects: 0, ..Options::default() };
    let id = identify(rec.data.clone(), ModelConfig::nominal(), &options).unwrap();
    let scores = episode_scores(&id);
    assert_eq!(
        scores.iter().map(|s| (s.name.as_str(), s.windows)).collect::<Vec<_>>(),
        [("long.csv", 6), ("short.csv", 0)]
    );
    // The true model: the long episode's error is the start-state estimate's only.
    let (theta, x) = scores[0].nominal.unwrap();
    assert!(theta < 1e-3 && x.is_none(), "{theta}");
    assert!(scores[1].nominal.is_none());
    let json = episodes_json(&scores, &rec.notes, id.horizon);
    let left_out = json["episodes"][1]["left_out"].as_str().unwrap();
    assert!(left_out.contains("shorter than one 1 s prediction window"), "{left_out}");
    assert!(json["episodes"][0]["left_out"].is_null());
}
