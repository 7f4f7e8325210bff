//! Checks of a record before anything is fitted: the mistakes a lab makes when it hands its log
//! to the tool (time in ms, the angle's zero hanging down, degrees, the force column not named,
//! a column that does not vary). Each returns a typed error that names the fix. A check can be
//! wrong for an unusual rig, so each has a name ([`Check`]) by which it can be skipped.

use crate::data::{Note, ReadOptions, Record};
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
        else { format!("|theta| reaches {max_abs:.1}, more than a turn, and never wraps") },
        if *theta_dot { " --scale theta_dot=0.0174533" } else { "" }
    )]
    Degrees { max_abs: f64, rate: f64, theta_dot: bool },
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
         and this period is that of a hanging pendulum {length:.3} m long: the log's zero is hanging down. \
         Shift it by pi: --theta-offset {offset:.5}; (if the pendulum is held upright by other means: \
         --skip-check rest)"
    )]
    HangingZero { centre: f64, period: f64, half_swings: usize, length: f64, offset: f64 },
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
    for check in Check::ALL.into_iter().filter(|c| !skip.contains(c)) {
        match check {
            Check::Constant => constant_signals(record)?,
            Check::Interval => sample_interval(record)?,
            Check::Degrees => degrees(record, opts)?,
            Check::Force => force_present(record)?,
            Check::Rest => rest_position(record, opts)?,
        }
    }
    Ok(())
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

/// Angles that look like degrees: steps faster than a pendulum turns, or values beyond a turn
/// (within +-360) in a log that never wrapped. (An angle beyond a turn in radians needs a
/// pendulum that went over the top, which an unwrapped log shows.)
pub fn degrees(record: &Record, opts: &ReadOptions) -> Result<(), CheckError> {
    let d = &record.data;
    let mut r = rates(record);
    r.sort_by(f64::total_cmp);
    let rate = r.get(r.len() * 9 / 10).copied().unwrap_or(0.0);
    let logged: Vec<f64> = d.theta.iter().map(|t| t - opts.theta_offset).collect();
    let (lo, hi) = range(&logged);
    let max_abs = lo.abs().max(hi.abs());
    let unwrapped = record.notes.iter().any(|n| matches!(n, Note::Unwrapped { .. }));
    let beyond_a_turn = !unwrapped && max_abs > TAU + 0.5 && max_abs <= 360.5;
    if rate > MAX_RATE || beyond_a_turn {
        return Err(CheckError::Degrees { max_abs, rate, theta_dot: d.theta_dot.is_some() });
    }
    Ok(())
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
        let mut opts = ReadOptions::default();
        opts.scale.insert("theta".into(), PI / 180.0);
        assert!(!matches!(check(&deg, &opts), Err(CheckError::Degrees { .. })));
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
