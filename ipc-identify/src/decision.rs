//! Does a candidate predict the held-out data better than the base model? A one-sided
//! Diebold-Mariano test on every held-out residual sample: the loss difference per sample
//! time, `d = sum over channels (base^2 - candidate^2)` (in units of the window's mean base
//! loss), has mean <= 0 when the candidate adds
//! nothing (its parameters were fitted on other data: on data it never saw an extra parameter
//! can only add error on average), and its mean is tested against 0 with a long-run variance
//! that accounts for the autocorrelation of `d` inside each window (multiple shooting with
//! refined start states makes a model's residuals smooth over a window). Windows (and
//! episodes) are disjoint in their samples, so their contributions are independent.
//!
//! Unlike a sign test over a handful of windows, its smallest attainable p does not depend on
//! the number of windows: it uses every sample, worth `n / tau` independent ones, `tau` the
//! integrated autocorrelation time of `d` (pooled over windows, Sokal's automatic window).

use crate::stats::{student_t_quantile, student_t_tail};

/// Sokal's window factor: the autocorrelation sum runs to the smallest lag `K >= C tau(K)`.
const SOKAL_C: f64 = 5.0;

/// The outcome of comparing a candidate with the base model on the held-out data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Held-out RMSE of the base model divided by the candidate's.
    pub gain: f64,
    /// One-sided p value of "the candidate predicts no better than the base model".
    pub p_value: f64,
    /// The test statistic: mean loss difference over its standard error.
    pub z: f64,
    /// Residual sample times compared (each with all channels).
    pub samples: usize,
    /// Integrated autocorrelation time of the loss difference [samples], at least 1.
    pub tau: f64,
}

impl Comparison {
    /// Independent samples the held-out data are worth.
    pub fn effective_samples(&self) -> f64 {
        self.samples as f64 / self.tau
    }

    /// How many times as much held-out data the same improvement would need to reach
    /// significance at `alpha` (the statistic grows as the square root of the data); `None`
    /// when the candidate does not improve the held-out error at all.
    pub fn data_factor_for(&self, alpha: f64) -> Option<f64> {
        if !(self.z > 0.0) {
            return None;
        }
        let critical = student_t_quantile(1.0 - alpha, (self.effective_samples() - 1.0).max(1.0));
        Some((critical / self.z).powi(2))
    }
}

/// Per-sample loss of `r` (one window's residuals, `channels` values per sample time).
fn losses(r: &[f64], channels: usize) -> impl Iterator<Item = f64> + '_ {
    r.chunks(channels).map(|c| c.iter().map(|v| v * v).sum::<f64>())
}

/// Integrated autocorrelation time of the series `parts` (independent pieces, one mean `mean`):
/// autocovariances pooled over the pieces, each within its own piece.
pub fn integrated_autocorrelation(parts: &[Vec<f64>], mean: f64) -> f64 {
    let n: usize = parts.iter().map(|p| p.len()).sum();
    let shortest = parts.iter().map(|p| p.len()).min().unwrap_or(0);
    if n == 0 || shortest < 4 {
        return 1.0;
    }
    let autocovariance = |k: usize| -> f64 {
        parts.iter().map(|p| (0..p.len() - k).map(|i| (p[i] - mean) * (p[i + k] - mean)).sum::<f64>()).sum::<f64>()
            / n as f64
    };
    let g0 = autocovariance(0);
    if !(g0 > 0.0) {
        return 1.0;
    }
    let mut tau = 1.0;
    for k in 1..shortest / 2 {
        tau += 2.0 * autocovariance(k) / g0;
        if k as f64 >= SOKAL_C * tau {
            break;
        }
    }
    tau.max(1.0)
}

/// Compare the held-out residuals of the base model and of a candidate, window by window
/// (the same samples, `channels` residuals per sample time).
pub fn compare(base: &[Vec<f64>], candidate: &[Vec<f64>], channels: usize) -> Comparison {
    let channels = channels.max(1);
    let d: Vec<Vec<f64>> = base
        .iter()
        .zip(candidate)
        .map(|(b, c)| {
            // In units of the window's mean base loss, so every window weighs alike: a window
            // where the base model is far off would otherwise dominate mean and variance (the
            // scale is even in the noise, so the null's mean stays <= 0).
            let scale = losses(b, channels).sum::<f64>() / (b.len() / channels).max(1) as f64;
            let scale = if scale > 0.0 { scale } else { 1.0 };
            losses(b, channels).zip(losses(c, channels)).map(|(lb, lc)| (lb - lc) / scale).collect()
        })
        .collect();
    let samples: usize = d.iter().map(|w| w.len()).sum();
    let sse = |r: &[Vec<f64>]| r.iter().flatten().map(|v| v * v).sum::<f64>();
    let (sse_base, sse_candidate) = (sse(base), sse(candidate));
    let gain = if sse_candidate > 0.0 { (sse_base / sse_candidate).sqrt() } else { f64::INFINITY };
    if samples < 2 {
        return Comparison { gain, p_value: 1.0, z: 0.0, samples, tau: 1.0 };
    }
    let mean = d.iter().flatten().sum::<f64>() / samples as f64;
    let tau = integrated_autocorrelation(&d, mean);
    let variance = d.iter().flatten().map(|v| (v - mean).powi(2)).sum::<f64>() / (samples - 1) as f64;
    let standard_error = (variance * tau / samples as f64).sqrt();
    let z = if standard_error > 0.0 {
        mean / standard_error
    } else if mean > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    let dof = (samples as f64 / tau - 1.0).max(1.0);
    let p_value = if standard_error == 0.0 && mean <= 0.0 {
        // No difference at all (the same predictions): nothing to test.
        1.0
    } else if z.is_finite() {
        student_t_tail(z, dof)
    } else {
        0.0
    };
    Comparison { gain, p_value, z, samples, tau }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible uniform generator (SplitMix64), so the tests need no dependency.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let (u, v) = (self.uniform().max(1e-300), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// AR(1) pieces with coefficient `phi`, unit innovations.
    fn ar1(rng: &mut Rng, pieces: usize, len: usize, phi: f64) -> Vec<Vec<f64>> {
        (0..pieces)
            .map(|_| {
                let mut x = rng.normal() / (1.0 - phi * phi).sqrt();
                (0..len)
                    .map(|_| {
                        x = phi * x + rng.normal();
                        x
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_autocorrelation_time_of_an_ar1_series_is_its_closed_form() {
        // tau = (1 + phi) / (1 - phi) for AR(1).
        let mut rng = Rng(3);
        for phi in [0.0, 0.5, 0.8] {
            let parts = ar1(&mut rng, 40, 500, phi);
            let n: usize = parts.iter().map(|p| p.len()).sum();
            let mean = parts.iter().flatten().sum::<f64>() / n as f64;
            let tau = integrated_autocorrelation(&parts, mean);
            let exact = (1.0 + phi) / (1.0 - phi);
            assert!((tau / exact - 1.0).abs() < 0.15, "phi {phi}: tau {tau}, exact {exact}");
        }
    }

    /// Held-out residuals where the candidate is the base plus a smooth error `shift`
    /// (`shift` 0: the same model; negative: the candidate removes part of a smooth misfit of
    /// the base model).
    fn pair(rng: &mut Rng, windows: usize, len: usize, misfit: f64, removed: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let noise = ar1(rng, windows, len, 0.6);
        let (mut b, mut c) = (Vec::new(), Vec::new());
        for (w, e) in noise.iter().enumerate() {
            let smooth: Vec<f64> = (0..len).map(|i| misfit * (i as f64 / len as f64 * 3.0 + w as f64).sin()).collect();
            b.push(e.iter().zip(&smooth).map(|(e, s)| e + s).collect());
            c.push(e.iter().zip(&smooth).map(|(e, s)| e + (1.0 - removed) * s).collect());
        }
        (b, c)
    }

    #[test]
    fn under_the_null_the_false_alarm_rate_is_at_most_alpha() {
        // The candidate carries a small random parameter error of its own (as a fit on other
        // data does): its held-out error is slightly larger; correlated noise (AR(1), tau 4).
        let mut rng = Rng(17);
        let trials = 400;
        let mut alarms = 0;
        for _ in 0..trials {
            let (base, _) = pair(&mut rng, 3, 100, 0.0, 0.0);
            let delta = 0.3 * rng.normal();
            let cand: Vec<Vec<f64>> = base
                .iter()
                .enumerate()
                .map(|(w, b)| b.iter().enumerate().map(|(i, v)| v + delta * ((i + w) as f64 * 0.05).cos()).collect())
                .collect();
            alarms += (compare(&base, &cand, 1).p_value < 0.05) as usize;
        }
        // Expected at most 5 %, i.e. 20 of 400; 34 has probability below 0.2 % at 5 %.
        assert!(alarms <= 34, "{alarms} of {trials} false alarms at alpha 0.05");
    }

    #[test]
    fn with_three_windows_a_clear_improvement_is_significant_and_a_tiny_one_is_not() {
        let mut rng = Rng(5);
        let (b, c) = pair(&mut rng, 3, 100, 5.0, 0.8);
        let clear = compare(&b, &c, 1);
        assert!(clear.gain > 2.0 && clear.p_value < 1e-4, "{clear:?}");
        let (b, c) = pair(&mut rng, 3, 100, 0.05, 0.5);
        let tiny = compare(&b, &c, 1);
        assert!(tiny.p_value > 0.01, "{tiny:?}");
        // The statistic grows as the square root of the data.
        let factor = tiny.data_factor_for(0.01);
        assert!(factor.map_or(true, |f| f > 1.0), "{tiny:?}");
    }

    #[test]
    fn identical_models_are_not_different() {
        let mut rng = Rng(9);
        let (b, _) = pair(&mut rng, 4, 50, 1.0, 0.0);
        let same = compare(&b, &b, 1);
        assert_eq!((same.gain, same.p_value), (1.0, 1.0));
        assert_eq!(same.data_factor_for(0.01), None);
    }

    #[test]
    fn channels_of_one_sample_time_are_one_loss() {
        // Two channels: the loss per sample time sums both, so the samples are counted once.
        let b = vec![vec![1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0, 2.0]];
        let c = vec![vec![0.5, 1.0, 0.4, 1.1, 0.6, 0.9, 0.5, 1.0]];
        assert_eq!(compare(&b, &c, 2).samples, 4);
        assert_eq!(compare(&b, &c, 1).samples, 8);
    }
}
