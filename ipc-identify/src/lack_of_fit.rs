//! Lack of fit of the final model, always reported: are the held-out residuals at the
//! measurement-noise level and free of structure?
//!
//! - Level: the held-out RMSE in noise units (each channel's residual divided by its measurement
//!   noise estimated from the record). A model that explains the record leaves about 1.
//! - Structure: the generalised forces the held-out motion still needs beyond the final model
//!   ([`crate::proposals::implied_forces`]) are correlated with the signals a missing effect
//!   would follow. Neighbouring instants share the motion, so each correlation is tested with
//!   the effective sample size of the pair (Bartlett's AR(1) form `n (1 - r_a r_b) / (1 + r_a r_b)`
//!   with the lag-one autocorrelations of both series), not the number of instants.

use crate::model::ModelConfig;
use crate::proposals::{implied_forces, lag1, Implied, Instant};
use crate::shooting::Experiment;

/// Held-out RMSE (noise units) up to which the residual counts as measurement noise.
/// Calibrated on clean synthetic closed-loop records, 8 s at 1 kHz with noise and encoder
/// quantisation, identified with 0.3 s windows: 0.945 to 1.056 over 12 seeds, none flagged
/// (tests/beyond_catalogue.rs, `calibration_of_the_lack_of_fit_test_on_clean_records`).
pub const NOISE_LEVEL_LIMIT: f64 = 1.15;
/// |z| (correlation times sqrt of the effective sample size) above which a residual is said
/// to follow a signal: with some 14 tests per record, a Bonferroni level of about 1e-4 for
/// white residuals.
pub const Z_LIMIT: f64 = 4.0;

/// What the final model leaves unexplained.
#[derive(Clone, Debug, PartialEq)]
pub struct Unexplained {
    /// Held-out RMSE in noise units.
    pub level: f64,
    /// The signals the remaining residual follows (|z| above [`Z_LIMIT`]), strongest first.
    pub correlates_with: Vec<Finding>,
    /// Every tested signal's correlation and z, for the report.
    pub details: Vec<Finding>,
}

/// Which implied quantity a finding is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// The force on the cart the measured motion needs beyond the model's.
    CartForce,
    /// The torque at the pivot the measured swing needs beyond the model's.
    PivotTorque,
}

/// A signal of the motion a missing effect would follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    CartPosition,
    CartVelocity,
    CartVelocitySign,
    CartAcceleration,
    Angle,
    AngularVelocity,
    AngularVelocitySquared,
    AngularVelocitySign,
    DriveForce,
}

impl Channel {
    /// Stable name in result.json.
    pub fn code(self) -> &'static str {
        match self {
            Channel::CartForce => "cart_force",
            Channel::PivotTorque => "pivot_torque",
        }
    }
    fn words(self) -> &'static str {
        match self {
            Channel::CartForce => "cart force",
            Channel::PivotTorque => "pivot torque",
        }
    }
}

impl Signal {
    /// Stable name in result.json.
    pub fn code(self) -> &'static str {
        match self {
            Signal::CartPosition => "cart_position",
            Signal::CartVelocity => "cart_velocity",
            Signal::CartVelocitySign => "cart_velocity_sign",
            Signal::CartAcceleration => "cart_acceleration",
            Signal::Angle => "angle",
            Signal::AngularVelocity => "angular_velocity",
            Signal::AngularVelocitySquared => "angular_velocity_squared",
            Signal::AngularVelocitySign => "angular_velocity_sign",
            Signal::DriveForce => "drive_force",
        }
    }
    fn words(self) -> &'static str {
        match self {
            Signal::CartPosition => "cart position",
            Signal::CartVelocity => "cart velocity",
            Signal::CartVelocitySign => "sign of the cart velocity",
            Signal::CartAcceleration => "cart acceleration",
            Signal::Angle => "angle",
            Signal::AngularVelocity => "angular velocity",
            Signal::AngularVelocitySquared => "square of the angular velocity",
            Signal::AngularVelocitySign => "sign of the angular velocity",
            Signal::DriveForce => "drive force",
        }
    }
    /// A signal of the cart's motion (tested only where the cart moves).
    fn of_cart(self) -> bool {
        matches!(self, Signal::CartPosition | Signal::CartVelocity | Signal::CartVelocitySign | Signal::CartAcceleration)
    }
}

/// The residual of one channel follows one signal: their correlation and its z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Finding {
    pub channel: Channel,
    pub signal: Signal,
    pub correlation: f64,
    /// `correlation * sqrt(n_eff)`, the effective sample size from both series' lag-1
    /// autocorrelation.
    pub z: f64,
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} follows the {}", self.channel.words(), self.signal.words())
    }
}

impl Finding {
    /// result.json's form: the codes, the numbers and the sentence.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({ "channel": self.channel.code(), "signal": self.signal.code(),
                            "correlation": self.correlation, "z": self.z, "text": self.to_string() })
    }
}

/// Each signal's value at an instant.
const SIGNALS: &[(Signal, fn(&Instant) -> f64)] = &[
    (Signal::CartPosition, |s| s.x),
    (Signal::CartVelocity, |s| s.x_dot),
    (Signal::CartVelocitySign, |s| if s.x_dot == 0.0 { 0.0 } else { s.x_dot.signum() }),
    (Signal::CartAcceleration, |s| s.x_ddot),
    (Signal::Angle, |s| s.theta.sin()),
    (Signal::AngularVelocity, |s| s.theta_dot),
    (Signal::AngularVelocitySquared, |s| s.theta_dot * s.theta_dot),
    (Signal::AngularVelocitySign, |s| if s.theta_dot == 0.0 { 0.0 } else { s.theta_dot.signum() }),
    (Signal::DriveForce, |s| s.drive),
];

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return 0.0;
    }
    sab / (saa * sbb).sqrt()
}

/// Correlations of the implied cart force and pivot torque with the signals, with their z.
pub fn correlations(implied: &Implied) -> Vec<Finding> {
    let mut out = Vec::new();
    let n = implied.instants.len();
    for channel in [Channel::CartForce, Channel::PivotTorque] {
        let torque = channel == Channel::PivotTorque;
        if !torque && !implied.cart_moves {
            continue;
        }
        let y: Vec<f64> = implied.instants.iter().map(|s| if torque { s.torque } else { s.force }).collect();
        let ry = lag1(&y);
        for (signal, f) in SIGNALS {
            let x: Vec<f64> = implied.instants.iter().map(f).collect();
            if signal.of_cart() && !implied.cart_moves
                || *signal == Signal::DriveForce && x.iter().all(|v| *v == 0.0)
            {
                continue;
            }
            let r = correlation(&x, &y);
            let rho = (lag1(&x) * ry).clamp(0.0, 0.95);
            let n_eff = n as f64 * (1.0 - rho) / (1.0 + rho);
            out.push(Finding { channel, signal: *signal, correlation: r, z: r * n_eff.sqrt() });
        }
    }
    out
}

/// The lack-of-fit test of `cfg` on the held-out windows `validation`, whose RMSE (noise units)
/// is `level`: `None` when the residual is at the noise level and follows none of the signals.
pub fn assess(exp: &Experiment, cfg: &ModelConfig, validation: &[usize], level: f64) -> Option<Unexplained> {
    let details = implied_forces(exp, cfg, validation).map(|i| correlations(&i)).unwrap_or_default();
    let mut correlates_with: Vec<Finding> = details.iter().copied().filter(|d| d.z.abs() > Z_LIMIT).collect();
    correlates_with.sort_by(|a, b| b.z.abs().total_cmp(&a.z.abs()));
    (level > NOISE_LEVEL_LIMIT || !correlates_with.is_empty()).then_some(Unexplained {
        level,
        correlates_with,
        details,
    })
}

/// The sentence that leads the statement.
pub fn sentence(u: Option<&Unexplained>, level: f64) -> String {
    match u {
        None => format!(
            "The final model explains the record: its held-out residual is at the measurement-noise level ({level:.2} \
             noise units, limit {NOISE_LEVEL_LIMIT}) and follows none of the tested signals; nothing is missing."
        ),
        Some(u) => {
            let follows = if u.correlates_with.is_empty() {
                "it follows none of the tested signals".to_string()
            } else {
                let each: Vec<String> = u.correlates_with.iter().map(|f| f.to_string()).collect();
                format!("the remaining residual: {}", each.join(", "))
            };
            format!(
                "Something is still missing: the final model's held-out residual is {:.2} times the measurement noise \
                 (at most {NOISE_LEVEL_LIMIT} counts as noise); {follows}.",
                u.level
            )
        }
    }
}
