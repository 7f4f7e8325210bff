//! Does a candidate predict the held-out data better than the base model? Both are judged on
//! the same held-out windows (each simulated from its own fitted start state), window by window.
//!
//! For each window `w` the log ratio `l_w = ln(mse_base,w / mse_candidate,w)` of the two mean
//! squared residuals is one number; windows (and episodes) are disjoint in their samples, so the
//! `l_w` are independent. The reported gain is `exp(mean l / 2)`: the geometric mean over the
//! held-out windows of the base-to-candidate RMSE ratio; the test is a one-sided Student t test
//! of `mean l > 0` over the windows. So the gain that is reported and the test that decides
//! measure the same thing: a candidate that predicts most windows several times better has a
//! large mean log ratio with a small spread, whatever the autocorrelation inside a window.
//!
//! Why not every residual sample (a Diebold-Mariano test on per-sample loss differences, as
//! before): inside a window the residuals of multiple shooting are smooth, the pooled
//! autocorrelation time then approaches the window length, and a few windows where a model is
//! far off dominate the sample mean and its variance. On an 8 s free swing a candidate that
//! gained 24.75x was rejected with p = 0.80. A window is the unit that is independent.
//!
//! Under the null (a candidate with no real effect, its parameters fitted on other data) the
//! mean log ratio is at most 0: on data it never saw an extra parameter can only add error on
//! average.

use crate::stats::{student_t_quantile, student_t_tail};

/// Sokal's window factor: the autocorrelation sum runs to the smallest lag `K >= C tau(K)`.
const SOKAL_C: f64 = 5.0;

/// The outcome of comparing a candidate with the base model on the held-out data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Geometric mean over the held-out windows of the base-to-candidate RMSE ratio.
    pub gain: f64,
    /// One-sided p value of "the candidate predicts no better than the base model".
    pub p_value: f64,
    /// The test statistic: mean log ratio over its standard error.
    pub z: f64,
    /// Held-out windows compared.
    pub windows: usize,
    /// Windows the candidate predicts better.
    pub better: usize,
}

impl Comparison {
    /// How many times as many held-out windows the same improvement would need to reach
    /// significance at `alpha` (the statistic grows as the square root of the windows); `None`
    /// when the candidate does not improve the held-out error at all.
    pub fn data_factor_for(&self, alpha: f64) -> Option<f64> {
        if !(self.z > 0.0) {
            return None;
        }
        let critical = student_t_quantile(1.0 - alpha, (self.windows as f64 - 1.0).max(1.0));
        Some((critical / self.z).powi(2).max(1.0))
    }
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
/// (the same windows in the same order). `_channels` residuals per sample time; the windows'
/// mean squares pool the channels (each already in noise units).
pub fn compare(base: &[Vec<f64>], candidate: &[Vec<f64>], _channels: usize) -> Comparison {
    let mse = |r: &Vec<f64>| r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64;
    let l: Vec<f64> = base
        .iter()
        .zip(candidate)
        .filter(|(b, _)| !b.is_empty())
        .map(|(b, c)| {
            let (mb, mc) = (mse(b), mse(c));
            if mb == mc {
                0.0
            } else {
                (mb.max(1e-300) / mc.max(1e-300)).ln()
            }
        })
        .collect();
    let windows = l.len();
    let better = l.iter().filter(|v| **v > 0.0).count();
    if windows == 0 {
        return Comparison { gain: 1.0, p_value: 1.0, z: 0.0, windows, better };
    }
    let mean = l.iter().sum::<f64>() / windows as f64;
    let gain = (mean / 2.0).exp();
    if windows < 2 {
        return Comparison { gain, p_value: 1.0, z: 0.0, windows, better };
    }
    let variance = l.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (windows - 1) as f64;
    let standard_error = (variance / windows as f64).sqrt();
    let z = if standard_error > 0.0 {
        mean / standard_error
    } else if mean > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    let p_value = if mean <= 0.0 && standard_error == 0.0 {
        // No difference at all (the same predictions): nothing to test.
        1.0
    } else if z.is_finite() {
        student_t_tail(z, (windows - 1) as f64)
    } else {
        0.0
    };
    Comparison { gain, p_value, z, windows, better }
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
        // data does): its held-out error is slightly larger; correlated noise (AR(1), tau 4);
        // 8 held-out windows, the fewest the identification uses.
        let mut rng = Rng(17);
        let trials = 400;
        let mut alarms = 0;
        for _ in 0..trials {
            let (base, _) = pair(&mut rng, 8, 100, 0.0, 0.0);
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
    fn a_clear_improvement_on_eight_windows_is_significant_and_a_tiny_one_is_not() {
        let mut rng = Rng(5);
        let (b, c) = pair(&mut rng, 8, 100, 5.0, 0.8);
        let clear = compare(&b, &c, 1);
        assert!(clear.gain > 2.0 && clear.p_value < 1e-4 && clear.better == 8, "{clear:?}");
        let (b, c) = pair(&mut rng, 8, 100, 0.05, 0.5);
        let tiny = compare(&b, &c, 1);
        assert!(tiny.p_value > 0.01, "{tiny:?}");
        // The statistic grows as the square root of the windows.
        let factor = tiny.data_factor_for(0.01);
        assert!(factor.map_or(true, |f| f > 1.0), "{tiny:?}");
    }

    #[test]
    fn a_few_windows_far_off_do_not_hide_a_gain_on_most() {
        // The candidate predicts 7 of 8 windows 20x better and one window 3x worse, where the
        // base model happened to fit: the pooled per-sample test was dominated by that window.
        let mut rng = Rng(23);
        let (noise, _) = pair(&mut rng, 8, 100, 0.0, 0.0);
        let base: Vec<Vec<f64>> =
            noise.iter().enumerate().map(|(w, e)| e.iter().map(|v| if w == 3 { *v } else { 20.0 * v }).collect()).collect();
        let cand: Vec<Vec<f64>> =
            noise.iter().enumerate().map(|(w, e)| e.iter().map(|v| if w == 3 { 3.0 * v } else { *v }).collect()).collect();
        let c = compare(&base, &cand, 1);
        assert_eq!(c.better, 7);
        assert!(c.gain > 5.0 && c.p_value < 0.01, "{c:?}");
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
    fn the_gain_is_the_geometric_mean_of_the_window_ratios() {
        // Two windows, RMSE ratios 2 and 8: geometric mean 4.
        let b = vec![vec![2.0; 10], vec![8.0; 10]];
        let c = vec![vec![1.0; 10], vec![1.0; 10]];
        let r = compare(&b, &c, 1);
        assert!((r.gain - 4.0).abs() < 1e-12 && r.windows == 2 && r.better == 2, "{r:?}");
    }
}
