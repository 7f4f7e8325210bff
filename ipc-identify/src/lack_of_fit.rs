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
    /// The signals the remaining residual follows (e.g. "cart velocity" of the cart force).
    pub correlates_with: Vec<String>,
    /// Each signal's correlation and z, for the report.
    pub details: Vec<(String, f64, f64)>,
}

/// The signals a missing effect would follow.
/// A named signal of the motion.
type Signal = (&'static str, fn(&Instant) -> f64);

const SIGNALS: &[Signal] = &[
    ("cart position", |s| s.x),
    ("cart velocity", |s| s.x_dot),
    ("sign of the cart velocity", |s| if s.x_dot == 0.0 { 0.0 } else { s.x_dot.signum() }),
    ("cart acceleration", |s| s.x_ddot),
    ("angle", |s| s.theta.sin()),
    ("angular velocity", |s| s.theta_dot),
    ("square of the angular velocity", |s| s.theta_dot * s.theta_dot),
    ("sign of the angular velocity", |s| if s.theta_dot == 0.0 { 0.0 } else { s.theta_dot.signum() }),
    ("drive force", |s| s.drive),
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

/// Correlations of the implied cart force and pivot torque with the signals: (name, r, z),
/// z = r sqrt(n_eff).
pub fn correlations(implied: &Implied) -> Vec<(String, f64, f64)> {
    let mut out = Vec::new();
    let n = implied.instants.len();
    for (channel, torque) in [("cart force", false), ("pivot torque", true)] {
        if !torque && !implied.cart_moves {
            continue;
        }
        let y: Vec<f64> = implied.instants.iter().map(|s| if torque { s.torque } else { s.force }).collect();
        let ry = lag1(&y);
        for (name, f) in SIGNALS {
            let x: Vec<f64> = implied.instants.iter().map(f).collect();
            if name.contains("cart") && !implied.cart_moves || name.starts_with("drive") && x.iter().all(|v| *v == 0.0)
            {
                continue;
            }
            let r = correlation(&x, &y);
            let rho = (lag1(&x) * ry).clamp(0.0, 0.95);
            let n_eff = n as f64 * (1.0 - rho) / (1.0 + rho);
            out.push((format!("{channel} follows the {name}"), r, r * n_eff.sqrt()));
        }
    }
    out
}

/// The lack-of-fit test of `cfg` on the held-out windows `validation`, whose RMSE (noise units)
/// is `level`: `None` when the residual is at the noise level and follows none of the signals.
pub fn assess(exp: &Experiment, cfg: &ModelConfig, validation: &[usize], level: f64) -> Option<Unexplained> {
    let details = implied_forces(exp, cfg, validation).map(|i| correlations(&i)).unwrap_or_default();
    let mut sorted: Vec<&(String, f64, f64)> = details.iter().filter(|d| d.2.abs() > Z_LIMIT).collect();
    sorted.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    let correlates_with: Vec<String> = sorted.iter().map(|d| d.0.clone()).collect();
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
                format!("the remaining residual: {}", u.correlates_with.join(", "))
            };
            format!(
                "Something is still missing: the final model's held-out residual is {:.2} times the measurement noise \
                 (at most {NOISE_LEVEL_LIMIT} counts as noise); {follows}.",
                u.level
            )
        }
    }
}
