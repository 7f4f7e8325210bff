//! A forced cart experiment for the identification tests: the cart of a hanging pendulum driven
//! by a multisine force plus a feedback on the measured signals, measured at 1 kHz with white
//! noise and encoder quantisation.

use ipc_identify::{Dataset, ModelConfig};
use ipc_physics::{Actuator, Plant, SensorModel, State};

// Not every test (nor the examples that include this file) uses every item.
#[allow(dead_code)]
pub const DT: f64 = 1e-3;
#[allow(dead_code)]
pub const DURATION: f64 = 20.0;

/// Feed-forward force [N]: five sines of `amplitude` N each, 0.3 to 2.1 Hz.
pub fn multisine(t: f64, amplitude: f64) -> f64 {
    let lines = [(0.31, 0.3), (0.67, 1.9), (1.13, 4.1), (1.57, 2.6), (2.09, 5.3)];
    lines.iter().map(|(f, phase)| amplitude * (std::f64::consts::TAU * f * t + phase).sin()).sum()
}

/// One measured record of the true model `truth`. The force is the multisine plus a PD
/// feedback on the *measured* cart position and angle, as a controller would apply: it keeps
/// the cart near the middle and passes the sensor noise on to the force, so the force and the
/// noise of the samples before it are correlated, as in a closed-loop rig log.
#[allow(dead_code)]
pub fn record(truth: &ModelConfig, amplitude: f64, seed: u64) -> Dataset {
    record_with(truth, amplitude, seed, DURATION, DT)
}

/// [`record`] of `duration` seconds, logged (and the force updated) every `dt` seconds.
#[allow(dead_code)]
pub fn record_with(truth: &ModelConfig, amplitude: f64, seed: u64, duration: f64, dt: f64) -> Dataset {
    record_through(truth, amplitude, seed, duration, dt, &mut |_, _, u| u)
}

/// [`record_with`], with `between(t, state, command)` giving the force that actually reaches
/// the cart (the identity for a drive that the model describes; e.g. a belt between drive and
/// cart otherwise).
#[allow(dead_code)]
pub fn record_through(
    truth: &ModelConfig,
    amplitude: f64,
    seed: u64,
    duration: f64,
    dt: f64,
    between: &mut dyn FnMut(f64, &State, f64) -> f64,
) -> Dataset {
    let sensor = SensorModel {
        x_noise_amplitude: 0.0,
        x_noise_std: 2e-4,
        theta_noise_std: 5e-4,
        seed,
        x_resolution: 1e-4,
        theta_resolution: std::f64::consts::TAU / 4096.0,
        theta_offset: 0.0,
    };
    let start = State { x: 0.0, x_dot: 0.0, theta: std::f64::consts::PI, theta_dot: 0.0 };
    let mut plant = Plant::new(truth.plant, None, 1e-10, start, 0.0).unwrap();
    // The drive between the logged command and the cart (ideal unless `truth` says otherwise).
    let mut drive = Actuator::new(truth.actuator, 0.0, 0.0);
    let n = (duration / dt).round() as usize;
    // The rate's difference spans 10 ms, at least one sample.
    let lag = ((0.01 / dt).round() as usize).max(1);
    let (mut time, mut theta, mut x, mut f) = (vec![], vec![], vec![], vec![]);
    // Rates for the feedback from differences over 10 samples (a lab's filtered derivative).
    let mut past = std::collections::VecDeque::from(vec![(0.0, std::f64::consts::PI); lag]);
    for i in 0..=n {
        let t = i as f64 * dt;
        let s = plant.state();
        let (xm, thm) = sensor.measure(t, s.x, s.theta);
        let (x_old, theta_old) = past.pop_front().unwrap();
        past.push_back((xm, thm));
        let span = lag as f64 * dt;
        let (x_rate, theta_rate) = ((xm - x_old) / span, (thm - theta_old) / span);
        // Stiff enough to keep the cart within some 0.5 m of the middle, as a rail would.
        let u = multisine(t, amplitude) - 150.0 * xm - 25.0 * x_rate
            + 10.0 * (thm - std::f64::consts::PI)
            + 0.5 * theta_rate;
        time.push(t);
        theta.push(thm);
        x.push(xm);
        f.push(u);
        if i < n {
            let applied = between(t, &s, u);
            drive.drive(&mut plant, t, dt, applied).unwrap();
        }
    }
    Dataset { time, theta, x: Some(x), force: Some(f), x_dot: None, theta_dot: None, segments: Vec::new() }
}

/// `count` episodes of [`record_with`] (seeds `seed`, `seed + 1`, ...; each starts at rest),
/// one after the other in time, as a lab logs repeated runs.
#[allow(dead_code)]
pub fn episodes(truth: &ModelConfig, amplitude: f64, seed: u64, count: usize, duration: f64, dt: f64) -> Dataset {
    one_after_another(count, dt, |k| record_with(truth, amplitude, seed + k as u64, duration, dt))
}

#[allow(dead_code)]
/// `count` records of `make(k)` joined into one record with one segment each, each starting
/// `gap` seconds after the previous one ends.
#[allow(dead_code)]
pub fn one_after_another(count: usize, gap: f64, make: impl Fn(usize) -> Dataset) -> Dataset {
    let mut all = Dataset { x: Some(Vec::new()), force: Some(Vec::new()), ..Default::default() };
    for k in 0..count {
        let e = make(k);
        let start = all.time.len();
        let t0 = all.time.last().map_or(0.0, |t| t + gap);
        all.time.extend(e.time.iter().map(|t| t + t0));
        all.theta.extend(e.theta);
        all.x.as_mut().unwrap().extend(e.x.unwrap());
        all.force.as_mut().unwrap().extend(e.force.unwrap());
        all.segments.push(ipc_identify::Segment { name: format!("episode {}", k + 1), start, end: all.time.len() });
    }
    all
}

/// A lab's encoders: 4096 counts per turn on the angle, 0.17 mm steps on the cart, nothing else
/// (the quantisation is the only measurement error, as on a rig with optical encoders).
#[allow(dead_code)]
pub const LAB_THETA_RESOLUTION: f64 = std::f64::consts::TAU / 4096.0;
#[allow(dead_code)]
pub const LAB_X_RESOLUTION: f64 = 1.7e-4;

/// A reproducible uniform number in [0, 1) for `seed` and `k` (SplitMix64).
#[allow(dead_code)]
pub fn uniform(seed: u64, k: u64) -> f64 {
    let mut z = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(k.wrapping_mul(0xbf58_476d_1ce4_e5b9));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// One episode as a lab logs it at `dt` (20-200 Hz or 1 kHz): the command computed from the
/// quantised samples and held until the next sample (zero-order hold), a multisine whose phases
/// and a start angle depend on `seed`, encoders only ([`LAB_THETA_RESOLUTION`],
/// [`LAB_X_RESOLUTION`]). The plant is IPC_Plant's physics at tolerance 1e-10.
#[allow(dead_code)]
pub fn lab_record(truth: &ModelConfig, seed: u64, duration: f64, dt: f64) -> Dataset {
    let sensor = SensorModel {
        x_noise_amplitude: 0.0,
        x_noise_std: 0.0,
        theta_noise_std: 0.0,
        seed,
        x_resolution: LAB_X_RESOLUTION,
        theta_resolution: LAB_THETA_RESOLUTION,
        // The angle sensor's zero, as the model's `theta_sensor_offset` describes it.
        theta_offset: truth.theta_offset,
    };
    let pi = std::f64::consts::PI;
    let start = State { x: 0.0, x_dot: 0.0, theta: pi + 0.4 * (uniform(seed, 99) - 0.5), theta_dot: 0.0 };
    let mut plant = Plant::new(truth.plant, None, 1e-10, start, 0.0).unwrap();
    let mut drive = Actuator::new(truth.actuator, 0.0, 0.0);
    let lines: Vec<(f64, f64, f64)> = [0.31, 0.67, 1.13, 1.57, 2.09]
        .iter()
        .enumerate()
        .map(|(k, f)| (*f * (0.9 + 0.2 * uniform(seed, 2 * k as u64)), std::f64::consts::TAU * uniform(seed, 2 * k as u64 + 1), 3.0))
        .collect();
    let n = (duration / dt).round() as usize;
    let lag = ((0.02 / dt).round() as usize).max(1);
    let (mut time, mut theta, mut x, mut f) = (vec![], vec![], vec![], vec![]);
    let mut past = std::collections::VecDeque::new();
    for i in 0..=n {
        let t = i as f64 * dt;
        let s = plant.state();
        let (xm, thm) = sensor.measure(t, s.x, s.theta);
        past.push_back((xm, thm));
        let (x_old, theta_old) = if past.len() > lag { past.pop_front().unwrap() } else { past[0] };
        let span = lag as f64 * dt;
        let (x_rate, theta_rate) = ((xm - x_old) / span, (thm - theta_old) / span);
        let feed: f64 = lines.iter().map(|(fr, ph, a)| a * (std::f64::consts::TAU * fr * t + ph).sin()).sum();
        let u = feed - 150.0 * xm - 25.0 * x_rate + 10.0 * (thm - pi) + 0.5 * theta_rate;
        time.push(t);
        theta.push(thm);
        x.push(xm);
        f.push(u);
        if i < n {
            drive.drive(&mut plant, t, dt, u).unwrap();
        }
    }
    Dataset { time, theta, x: Some(x), force: Some(f), x_dot: None, theta_dot: None, segments: Vec::new() }
}

/// `count` episodes of [`lab_record`] (seeds `1000 seed + k`), one after the other in time.
#[allow(dead_code)]
pub fn lab_episodes(truth: &ModelConfig, seed: u64, count: usize, duration: f64, dt: f64) -> Dataset {
    // Ten seconds between episodes, as between a lab's runs.
    one_after_another(count, 10.0, |k| lab_record(truth, 1000 * seed + k as u64, duration, dt))
}
