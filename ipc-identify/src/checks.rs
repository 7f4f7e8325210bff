//! Checks of a record before anything is fitted: the mistakes a lab makes when it hands its log
//! to the tool (time in ms, the angle's zero hanging down, degrees, the force column not named,
//! a column that does not vary). Each returns a typed error that names the fix. A check can be
//! wrong for an unusual rig, so each has a name ([`Check`]) by which it can be skipped.

use crate::data::{ReadOptions, Record};
use crate::describe::swing_peaks;
use std::f64::consts::{PI, TAU};
use thiserror::Error;

/// A sample interval longer than this [s] is not a pendulum log in seconds: a pendulum of a
/// lab rig swings with a period of about 1 s, and 10 samples per second resolve no swing.
pub const MAX_INTERVAL: f64 = 0.1;
/// Fastest plausible angular rate [rad/s]: a pendulum falling from the upright reaches
/// sqrt(4 g / l) at the bottom, 28 rad/s for a 5 cm pendulum; a rig's motor adds little.
pub const MAX_RATE: f64 = 60.0;
/// A cart whose position spans more than this [m] moves (an encoder's noise or a fixed cart's
/// vibration spans well under a millimetre).
pub const MOVING_CART: f64 = 5e-3;
/// Range of a hanging pendulum's equivalent length [m] that the swing check accepts as a
/// pendulum's period (a 1 cm to 10 m pendulum swings with a period of 0.2 s to 6.3 s).
pub const PENDULUM_LENGTHS: (f64, f64) = (0.01, 10.0);
const GRAVITY: f64 = 9.81;

/// The checks, by the name `--skip-check` takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Check {
    /// A signal that never changes.
    Constant,
    /// The sample interval (time in ms or µs).
    Interval,
    /// Angles in degrees.
    Degrees,
    /// A moving cart without a force column.
    Force,
    /// The angle's zero at hanging down (a free swing about theta = 0).
    Rest,
}

impl Check {
    pub const ALL: [Check; 5] = [Check::Constant, Check::Interval, Check::Degrees, Check::Force, Check::Rest];

    pub fn name(self) -> &'static str {
        match self {
            Check::Constant => "constant",
            Check::Interval => "interval",
            Check::Degrees => "degrees",
            Check::Force => "force",
            Check::Rest => "rest",
        }
    }
}

/// A record that looks mis-read, with the fix.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum CheckError {
    #[error(
        "{signal} is constant ({value} in every row): {}; (if it is right: --skip-check constant)",
        constant_fix(signal)
    )]
    Constant { signal: &'static str, value: f64 },
    #[error(
        "the median sample interval is {median} s: {}; (if it is right: --skip-check interval)",
        interval_fix(*median)
    )]
    Interval { median: f64 },
    #[error(
        "theta looks like degrees ({}): convert it with --scale theta=0.0174533{}; (if it is radians: \
         --skip-check degrees)",
        if *rate > MAX_RATE { format!("a tenth of its steps are faster than {rate:.0} rad/s; a pendulum stays under {MAX_RATE} rad/s") }
        else { format!("a pendulum's equation of motion explains {:.0} % of its angular acceleration when theta is read as \
                        degrees, {:.0} % when it is read as radians", 100.0 * explained.1, 100.0 * explained.0) },
        if *theta_dot { " --scale theta_dot=0.0174533" } else { "" }
    )]
    /// `explained`: the fraction of the angular acceleration's variance that a pendulum's
    /// equation of motion explains with theta read as radians, and read as degrees.
    Degrees { rate: f64, explained: (f64, f64), theta_dot: bool },
    #[error(
        "the cart moves (x spans {x_range:.4} m) but no force was read: name the column of the force or the \
         motor command (--column F=NAME; for a normalised command also --scale F=NEWTONS_AT_1), or pass \
         --force-free if the cart truly ran free"
    )]
    ForceMissing { x_range: f64 },
    #[error(
        "the cart moves (x spans {x_range:.4} m) but the force F is {value} in every row: the wrong column \
         (--column F=NAME)? If the cart truly ran free, leave F out (--column F=-) and pass --force-free"
    )]
    ForceConstant { x_range: f64, value: f64 },
    #[error(
        "theta swings about {centre:.3} rad, the upright, with a period of {period:.3} s ({half_swings} half \
         swings) and no force on the cart; a pendulum cannot swing about the upright, only about hanging down, \
         and this period is that of a hanging pendulum {length:.3} m long: {}; (if the pendulum is held upright \
         by other means: --skip-check rest)",
        offset_fix(*offset)
    )]
    HangingZero { centre: f64, period: f64, half_swings: usize, length: f64, offset: f64 },
}

fn offset_fix(offset: f64) -> String {
    if offset.abs() < 1e-9 {
        // The log already hung at pi and --theta-offset moved it to the upright.
        "the --theta-offset given moves the hanging pendulum to the upright: drop the option".into()
    } else {
        format!("the log's zero is hanging down. Shift it by pi: --theta-offset {offset:.5}")
    }
}

fn constant_fix(signal: &str) -> String {
    match signal {
        "theta" => "the wrong column (--column theta=NAME)? A record without motion cannot be identified".into(),
        "x" => "the cart did not move; for a fixed cart leave x out (--column x=-)".into(),
        _ => format!("the wrong column (--column {signal}=NAME), or leave it out (--column {signal}=-)"),
    }
}

fn interval_fix(median: f64) -> String {
    let plausible = |dt: f64| (1e-5..=MAX_INTERVAL).contains(&dt);
    if plausible(median * 1e-3) {
        format!("time in ms? convert it with --scale time=1e-3 ({} s)", median * 1e-3)
    } else if plausible(median * 1e-6) {
        format!("time in µs? convert it with --scale time=1e-6 ({} s)", median * 1e-6)
    } else {
        format!("a pendulum needs at least {} samples per second", 1.0 / MAX_INTERVAL)
    }
}

/// Every check not in `skip`, in the order of [`Check::ALL`]; the first that fails.
pub fn check_input(record: &Record, opts: &ReadOptions, skip: &[Check]) -> Result<(), CheckError> {
    match failed_checks(record, opts, skip).into_iter().next() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Every check not in `skip` that fails, in the order of [`Check::ALL`], so that a user learns
/// all that is wrong with a record in one run (a record in ms with degrees fails two checks).
/// A record with a mis-read time axis is judged on its own numbers by the later checks, which
/// may then fail too: each message names its own fix.
pub fn failed_checks(record: &Record, opts: &ReadOptions, skip: &[Check]) -> Vec<CheckError> {
    Check::ALL
        .into_iter()
        .filter(|c| !skip.contains(c))
        .filter_map(|check| match check {
            Check::Constant => constant_signals(record).err(),
            Check::Interval => sample_interval(record).err(),
            Check::Degrees => degrees(record, opts).err(),
            Check::Force => force_present(record).err(),
            Check::Rest => rest_position(record, opts).err(),
        })
        .collect()
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)))
}

/// A signal that has the same value in every row (a wrong column, or a cart that never moved).
pub fn constant_signals(record: &Record) -> Result<(), CheckError> {
    let d = &record.data;
    let signals = [
        ("theta", Some(&d.theta)),
        ("x", d.x.as_ref()),
        ("x_dot", d.x_dot.as_ref()),
        ("theta_dot", d.theta_dot.as_ref()),
    ];
    for (signal, v) in signals {
        if let Some(v) = v {
            let (lo, hi) = range(v);
            if hi - lo <= 1e-12 * (1.0 + lo.abs()) {
                return Err(CheckError::Constant { signal, value: lo });
            }
        }
    }
    Ok(())
}

/// The median sample interval is that of a pendulum log in seconds.
pub fn sample_interval(record: &Record) -> Result<(), CheckError> {
    if record.median_interval > MAX_INTERVAL {
        return Err(CheckError::Interval { median: record.median_interval });
    }
    Ok(())
}

/// The rates the angle's steps imply, inside each episode [rad/s, absolute], over spans of at
/// least [`RATE_SPAN`] (so that one encoder count between two samples of a fast log is not a
/// fast motion).
fn rates(record: &Record) -> Vec<f64> {
    let d = &record.data;
    let k = ((RATE_SPAN / record.median_interval).ceil() as usize).max(1);
    d.episodes()
        .iter()
        .flat_map(|e| (e.start + k..e.end).map(move |i| (i - k, i)))
        .map(|(a, b)| ((d.theta[b] - d.theta[a]) / (d.time[b] - d.time[a])).abs())
        .collect()
}

/// The shortest span over which [`degrees`] takes the angle's rate [s].
pub const RATE_SPAN: f64 = 5e-3;

/// Least fraction of the angular acceleration's variance a pendulum's equation must explain
/// with theta read as degrees before the check calls it degrees, and how much less it must
/// explain read as radians.
const DEGREES_EXPLAINED: f64 = 0.7;
const RADIANS_SHORTFALL: f64 = 0.3;

/// Angles that look like degrees: steps faster than a pendulum turns, or an angle whose motion a
/// pendulum's equation explains when it is read as degrees and not when read as radians.
///
/// Whatever drives the cart, a pendulum on it obeys `theta'' = a sin theta + b x'' cos theta -
/// c theta'` (point mass or physical pendulum; the sign of `a` and `b` free, so the zero may be
/// the upright or hanging down and the angle may count either way; a small encoder offset costs
/// little). An angle logged in degrees is 57 times too large, and `sin` of it has nothing to do
/// with its acceleration. (No constant term: a pendulum's acceleration averages to zero where
/// `sin theta` does, which is what ties the equation to the unit even for a small swing.) A radian angle from a counting encoder that goes over the top, turn after turn,
/// obeys the equation and passes, however far it counts.
pub fn degrees(record: &Record, _opts: &ReadOptions) -> Result<(), CheckError> {
    let d = &record.data;
    let mut r = rates(record);
    r.sort_by(f64::total_cmp);
    let rate = r.get(r.len() * 9 / 10).copied().unwrap_or(0.0);
    let explained = (pendulum_explains(record, 1.0), pendulum_explains(record, PI / 180.0));
    let looks_like_degrees = match explained {
        (Some(rad), Some(deg)) => deg >= DEGREES_EXPLAINED && rad < deg - RADIANS_SHORTFALL,
        _ => false,
    };
    if rate > MAX_RATE || looks_like_degrees {
        let explained = (explained.0.unwrap_or(f64::NAN), explained.1.unwrap_or(f64::NAN));
        return Err(CheckError::Degrees { rate, explained, theta_dot: d.theta_dot.is_some() });
    }
    Ok(())
}

/// Span of the differences that estimate the rates and accelerations [s]: long enough that an
/// encoder count is no acceleration, short against a pendulum's period.
const DIFFERENCE_SPAN: f64 = 0.03;

/// The fraction of the variance of the angle's acceleration (theta scaled by `scale`) that the
/// pendulum's equation of [`degrees`] explains by least squares, over every episode; `None` with
/// too few samples or no acceleration.
fn pendulum_explains(record: &Record, scale: f64) -> Option<f64> {
    let d = &record.data;
    let k = ((DIFFERENCE_SPAN / record.median_interval).round() as usize).max(1);
    let mut rows: Vec<[f64; 3]> = Vec::new();
    let mut y = Vec::new();
    // Second derivative at the middle of three samples a, b, c with their own times.
    let second = |ta: f64, tb: f64, tc: f64, a: f64, b: f64, c: f64| {
        2.0 * ((c - b) / (tc - tb) - (b - a) / (tb - ta)) / (tc - ta)
    };
    for e in d.episodes() {
        for i in e.start + k..e.end.saturating_sub(k) {
            let (a, c) = (i - k, i + k);
            let (ta, tb, tc) = (d.time[a], d.time[i], d.time[c]);
            let th = |j: usize| d.theta[j] * scale;
            let acc = second(ta, tb, tc, th(a), th(i), th(c));
            let rate = (th(c) - th(a)) / (tc - ta);
            let x_acc = d.x.as_ref().map_or(0.0, |x| second(ta, tb, tc, x[a], x[i], x[c]));
            let (sin, cos) = th(i).sin_cos();
            if !(acc.is_finite() && x_acc.is_finite() && rate.is_finite()) {
                continue;
            }
            rows.push([sin, x_acc * cos, rate]);
            y.push(acc);
        }
    }
    if y.len() < 30 {
        return None;
    }
    let a = nalgebra::DMatrix::from_fn(y.len(), 3, |i, j| rows[i][j]);
    let b = nalgebra::DVector::from_column_slice(&y);
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let total: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    if !(total > 0.0) {
        return None;
    }
    let fit = a.clone().svd(true, true).solve(&b, 1e-12).ok()?;
    let residual = (a * fit - b).norm_squared();
    Some((1.0 - residual / total).clamp(0.0, 1.0))
}

/// A moving cart needs the force that moved it (else the model simulates a free cart).
pub fn force_present(record: &Record) -> Result<(), CheckError> {
    let d = &record.data;
    let Some(x) = &d.x else { return Ok(()) };
    let (lo, hi) = range(x);
    let x_range = hi - lo;
    if x_range <= MOVING_CART {
        return Ok(());
    }
    match &d.force {
        None => Err(CheckError::ForceMissing { x_range }),
        Some(f) => {
            let (a, b) = range(f);
            if b - a <= 1e-12 * (1.0 + a.abs()) {
                Err(CheckError::ForceConstant { x_range, value: a })
            } else {
                Ok(())
            }
        }
    }
}

/// The angle's zero is the upright: a free swing (no force, several half swings of one period)
/// about theta = 0 is a pendulum hanging down whose log counts from the bottom. Judged on the
/// longest episode.
pub fn rest_position(record: &Record, opts: &ReadOptions) -> Result<(), CheckError> {
    let d = &record.data;
    if d.force.as_ref().is_some_and(|f| f.iter().any(|v| *v != 0.0)) {
        // A controlled pendulum can oscillate about the upright.
        return Ok(());
    }
    let Some(e) = d.episodes().into_iter().max_by_key(|e| e.end - e.start) else { return Ok(()) };
    let (t, theta) = (&d.time[e.start..e.end], &d.theta[e.start..e.end]);
    let mut sorted = theta.to_vec();
    sorted.sort_by(f64::total_cmp);
    let centre = sorted[sorted.len() / 2];
    let wrapped = (centre + PI).rem_euclid(TAU) - PI;
    if wrapped.abs() > 0.5 {
        return Ok(());
    }
    let peaks = swing_peaks(t, theta, centre);
    if peaks.len() < 4 {
        return Ok(());
    }
    let half = (peaks[peaks.len() - 1].0 - peaks[0].0) / (peaks.len() - 1) as f64;
    let period = 2.0 * half;
    let length = GRAVITY * (period / TAU).powi(2);
    if !(PENDULUM_LENGTHS.0..=PENDULUM_LENGTHS.1).contains(&length) {
        return Ok(());
    }
    let offset = (opts.theta_offset + PI + PI).rem_euclid(TAU) - PI;
    Err(CheckError::HangingZero { centre, period, half_swings: peaks.len(), length, offset })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::read_record;

    /// A CSV of `n` samples `dt` apart of a free swing about `centre` (period 1 s, amplitude 0.5
    /// rad), with an optional x and F column.
    fn swing_csv(n: usize, dt: f64, centre: f64, columns: &str, extra: impl Fn(f64) -> String) -> String {
        let mut lines = vec![format!("time,theta{columns}")];
        lines.extend((0..n).map(|i| {
            let t = i as f64 * dt;
            format!("{t},{}{}", centre + 0.5 * (TAU * t).cos() * (-0.05 * t).exp(), extra(t))
        }));
        lines.join("\n")
    }

    fn read(text: &str, opts: &ReadOptions) -> Record {
        read_record(text, "log.csv", opts).unwrap()
    }

    fn check(text: &str, opts: &ReadOptions) -> Result<(), CheckError> {
        check_input(&read(text, opts), opts, &[])
    }

    #[test]
    fn a_correct_free_swing_passes() {
        assert_eq!(check(&swing_csv(2000, 1e-3, PI, "", |_| String::new()), &ReadOptions::default()), Ok(()));
    }

    #[test]
    fn time_in_ms_is_named() {
        let text = swing_csv(200, 20.0, PI, "", |_| String::new());
        let e = check(&text, &ReadOptions::default()).unwrap_err();
        assert_eq!(e, CheckError::Interval { median: 20.0 });
        assert!(e.to_string().contains("--scale time=1e-3"), "{e}");
        let us = swing_csv(200, 1000.0, PI, "", |_| String::new());
        assert!(check(&us, &ReadOptions::default()).unwrap_err().to_string().contains("--scale time=1e-6"));
        let mut opts = ReadOptions::default();
        opts.scale.insert("time".into(), 1e-3);
        assert_eq!(check(&text, &opts), Ok(()));
    }

    #[test]
    fn a_swing_about_zero_without_force_is_a_forgotten_offset() {
        let text = swing_csv(5000, 1e-3, 0.0, "", |_| String::new());
        let e = check(&text, &ReadOptions::default()).unwrap_err();
        let CheckError::HangingZero { period, length, offset, .. } = e else { panic!("{e}") };
        assert!((period - 1.0).abs() < 0.01, "{period}");
        assert!((length - GRAVITY / (TAU * TAU)).abs() < 0.01, "{length}");
        assert!((offset - PI).abs() < 1e-12 || (offset + PI).abs() < 1e-12, "{offset}");
        assert!(e.to_string().contains("--theta-offset 3.14159") || e.to_string().contains("--theta-offset -3.14159"));
        // With the offset given, or driven by a force (a controller can hold it about the
        // upright), it passes.
        let opts = ReadOptions { theta_offset: PI, ..Default::default() };
        assert_eq!(check(&text, &opts), Ok(()));
        let forced = swing_csv(5000, 1e-3, 0.0, ",F", |t| format!(",{}", (3.0 * t).sin()));
        assert_eq!(check(&forced, &ReadOptions::default()), Ok(()));
        // An offset given twice is named too: the fix is to take it back.
        let hanging = swing_csv(5000, 1e-3, PI, "", |_| String::new());
        let e = check(&hanging, &opts).unwrap_err();
        assert!(matches!(e, CheckError::HangingZero { offset, .. } if offset.abs() < 1e-12), "{e}");
        assert!(e.to_string().contains("drop the option") && !e.to_string().contains("-0.00000"), "{e}");
    }

    #[test]
    fn degrees_are_named() {
        let deg = swing_csv(2000, 1e-3, 180.0, "", |_| String::new());
        let e = check(&deg, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, CheckError::Degrees { .. }), "{e}");
        assert!(e.to_string().contains("--scale theta=0.0174533"), "{e}");
        // A fast swing in degrees about the upright: its steps are too fast.
        let mut lines = vec!["time,theta".to_string()];
        lines.extend((0..500).map(|i| format!("{},{}", i as f64 * 0.01, 5.0 * (20.0 * i as f64 * 0.01).sin())));
        let e = check(&lines.join("\n"), &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, CheckError::Degrees { rate, .. } if rate > MAX_RATE), "{e}");
        // A slow swing in degrees (no step is too fast): the pendulum's equation tells.
        let swing = pumped_pendulum(0.0, 0.15, 1500);
        let mut lines = vec!["time,theta".to_string()];
        lines.extend(swing.iter().enumerate().map(|(i, th)| format!("{},{}", i as f64 * 0.02, th.to_degrees())));
        let e = check(&lines.join("\n"), &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, CheckError::Degrees { rate, .. } if rate < MAX_RATE), "{e}");
        let mut opts = ReadOptions::default();
        opts.scale.insert("theta".into(), PI / 180.0);
        assert!(!matches!(check(&deg, &opts), Err(CheckError::Degrees { .. })));
    }

    /// A hanging pendulum (theta = pi at rest, period 1 s) released at `pi - amplitude`, with a
    /// torque `pump` [rad/s^2] in the direction of its motion and some damping, logged at 50 Hz
    /// through a 4096-count encoder, `samples` rows.
    fn pumped_pendulum(pump: f64, amplitude: f64, samples: usize) -> Vec<f64> {
        let (mut theta, mut rate) = (PI - amplitude, 0.0f64);
        let (dt, omega0, q) = (0.02, TAU, TAU / 4096.0);
        let mut out = Vec::with_capacity(samples);
        for _ in 0..samples {
            out.push((theta / q).round() * q);
            for _ in 0..100 {
                let h = dt / 100.0;
                let acc = omega0 * omega0 * theta.sin() + pump * rate.signum() - 0.1 * rate;
                rate += h * acc;
                theta += h * rate;
            }
        }
        out
    }

    /// A pendulum at 50 Hz driven over the top again and again: theta (radians, never
    /// wrapped) counts past two turns, as a counting encoder's does.
    #[test]
    fn a_counting_encoder_in_radians_passes() {
        let swing = pumped_pendulum(4.0, 0.5, 1500);
        let mut lines = vec!["time,theta".to_string()];
        lines.extend(swing.iter().enumerate().map(|(i, th)| format!("{},{}", i as f64 * 0.02, th)));
        let rec = read(&lines.join("\n"), &ReadOptions::default());
        let (lo, hi) = range(&rec.data.theta);
        assert!(hi.abs().max(lo.abs()) > 12.0, "the log counts past two turns: {lo}..{hi}");
        assert_eq!(degrees(&rec, &ReadOptions::default()), Ok(()));
        // The same log in degrees is caught.
        let lines: Vec<String> = std::iter::once("time,theta".to_string())
            .chain(swing.iter().enumerate().map(|(i, th)| format!("{},{}", i as f64 * 0.02, th.to_degrees())))
            .collect();
        assert!(matches!(check(&lines.join("\n"), &ReadOptions::default()), Err(CheckError::Degrees { .. })));
    }

    #[test]
    fn a_moving_cart_needs_its_force() {
        let moving = swing_csv(2000, 1e-3, PI, ",x", |t| format!(",{}", 0.1 * t));
        let e = check(&moving, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, CheckError::ForceMissing { .. }), "{e}");
        assert!(e.to_string().contains("--column F=NAME") && e.to_string().contains("--force-free"), "{e}");
        assert_eq!(
            check_input(&read(&moving, &ReadOptions::default()), &ReadOptions::default(), &[Check::Force]),
            Ok(())
        );
        let zero_force = swing_csv(2000, 1e-3, PI, ",x,F", |t| format!(",{},0", 0.1 * t));
        assert!(matches!(check(&zero_force, &ReadOptions::default()), Err(CheckError::ForceConstant { .. })));
        let forced = swing_csv(2000, 1e-3, PI, ",x,F", |t| format!(",{},{}", 0.1 * t, t.sin()));
        assert_eq!(check(&forced, &ReadOptions::default()), Ok(()));
        // A cart that only jitters by its encoder's noise is a fixed cart.
        let still = swing_csv(2000, 1e-3, PI, ",x", |t| format!(",{}", 1e-4 * (t * 1e3).sin()));
        assert_eq!(check(&still, &ReadOptions::default()), Ok(()));
    }

    #[test]
    fn every_failed_check_is_reported_at_once() {
        // Degrees, and the angle's zero hanging down: two mistakes, one run.
        let mut lines = vec!["time,theta".to_string()];
        lines.extend((0..5000).map(|i| {
            let t = i as f64 * 1e-3;
            format!("{t},{}", 30.0 * (TAU * t).cos() * (-0.05 * t).exp())
        }));
        let failed = failed_checks(&read(&lines.join("\n"), &ReadOptions::default()), &ReadOptions::default(), &[]);
        assert_eq!(failed.len(), 2, "{failed:?}");
        assert!(matches!(failed[0], CheckError::Degrees { .. }), "{failed:?}");
        assert!(matches!(failed[1], CheckError::HangingZero { .. }), "{failed:?}");
    }

    #[test]
    fn constant_signals_are_named() {
        let mut lines = vec!["time,theta".to_string()];
        lines.extend((0..50).map(|i| format!("{},3.1", i as f64 * 0.01)));
        let e = check(&lines.join("\n"), &ReadOptions::default()).unwrap_err();
        assert_eq!(e, CheckError::Constant { signal: "theta", value: 3.1 });
        let x = swing_csv(2000, 1e-3, PI, ",x", |_| ",0.25".into());
        let e = check(&x, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, CheckError::Constant { signal: "x", .. }) && e.to_string().contains("--column x=-"), "{e}");
        let mut opts = ReadOptions::default();
        opts.columns.insert("x".into(), "-".into());
        assert_eq!(check(&x, &opts), Ok(()));
    }
}
