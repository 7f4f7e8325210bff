//! Velocity estimation from sampled encoder positions.
//!
//! **Filtered derivative** (the one estimator here): the backward difference of successive
//! positions through a first-order low-pass of cut-off `f_c`, discretised exactly for a
//! piecewise-constant difference quotient:
//!
//! ```text
//! a   = exp(-dt / tau),  tau = 1 / (2 pi f_c)
//! v_k = a v_{k-1} + (1 - a) (p_k - p_{k-1}) / dt
//! ```
//!
//! Transfer function (constant `dt = h`): `V(z)/P(z) = (1 - a)(1 - z^-1) / (h (1 - a z^-1))`.
//! At frequencies well below `f_c` it is a derivative delayed by
//! `h a / (1 - a) + h / 2` (the discrete low-pass contributes `h a / (1 - a) = tau - h/2 + O(h^2/tau)`,
//! the backward difference `h/2`), i.e. `tau` to within `h^2 / (12 tau)`: 7.97 ms at
//! `f_c = 20 Hz`, `h = 1 ms`. Its gain on encoder quantisation noise is bounded: one count
//! `q` of position step moves the estimate by at most `(1 - a) q / h ~ 2 pi f_c q`.
//!
//! The first sample has no predecessor: the estimate starts at 0 (the rig starts at rest).
//! The estimator is a pure function of its committed state and the new sample (`estimate`),
//! with the sample made the new state only by `commit`: a master that sets inputs several
//! times at one communication point gets the same estimate every time.

/// State of one channel.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Channel {
    /// Last committed position and velocity estimate.
    pub last: Option<(f64, f64)>,
}

impl Channel {
    /// Estimate at a new position `p`, `dt` seconds after the committed sample.
    #[inline]
    pub fn estimate(&self, p: f64, dt: f64, cutoff_hz: f64) -> f64 {
        match self.last {
            None => 0.0,
            Some((p0, v0)) => {
                if !(dt > 0.0 && dt.is_finite()) {
                    return v0;
                }
                let a = (-dt * std::f64::consts::TAU * cutoff_hz).exp();
                a * v0 + (1.0 - a) * (p - p0) / dt
            }
        }
    }

    pub fn commit(&mut self, p: f64, v: f64) {
        self.last = Some((p, v));
    }
}

/// Filtered-derivative estimator of `x_dot` and `theta_dot` from `x` and `theta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityEstimator {
    /// Cut-off frequency of the low-pass, Hz.
    pub cutoff_hz: f64,
    pub x: Channel,
    pub theta: Channel,
}

impl VelocityEstimator {
    pub fn new(cutoff_hz: f64) -> VelocityEstimator {
        VelocityEstimator { cutoff_hz, x: Channel::default(), theta: Channel::default() }
    }

    /// Low-frequency delay of the estimate behind the true velocity at sample period `h`, s.
    pub fn delay(&self, h: f64) -> f64 {
        let a = (-h * std::f64::consts::TAU * self.cutoff_hz).exp();
        h * a / (1.0 - a) + 0.5 * h
    }

    /// `(x_dot, theta_dot)` at the positions `(x, theta)` sampled `dt` after the committed ones.
    pub fn estimate(&self, x: f64, theta: f64, dt: f64) -> (f64, f64) {
        (self.x.estimate(x, dt, self.cutoff_hz), self.theta.estimate(theta, dt, self.cutoff_hz))
    }

    /// Make a sample and its estimate the state the next estimate starts from.
    pub fn commit(&mut self, x: f64, theta: f64, x_dot: f64, theta_dot: f64) {
        self.x.commit(x, x_dot);
        self.theta.commit(theta, theta_dot);
    }

    /// Forget the history (after a rig restart: positions jump).
    pub fn reset(&mut self) {
        self.x = Channel::default();
        self.theta = Channel::default();
    }

    /// For FMU state save: `[has, x, x_dot, has, theta, theta_dot]`.
    pub fn to_array(&self) -> [f64; 6] {
        let ch = |c: &Channel| match c.last {
            None => [0.0, 0.0, 0.0],
            Some((p, v)) => [1.0, p, v],
        };
        let (a, b) = (ch(&self.x), ch(&self.theta));
        [a[0], a[1], a[2], b[0], b[1], b[2]]
    }

    pub fn from_array(cutoff_hz: f64, s: [f64; 6]) -> VelocityEstimator {
        let ch = |h: f64, p: f64, v: f64| Channel { last: (h != 0.0).then_some((p, v)) };
        VelocityEstimator { cutoff_hz, x: ch(s[0], s[1], s[2]), theta: ch(s[3], s[4], s[5]) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_sample_gives_zero_and_estimate_is_pure() {
        let mut e = VelocityEstimator::new(20.0);
        assert_eq!(e.estimate(0.3, 0.1, 1e-3), (0.0, 0.0));
        e.commit(0.3, 0.1, 0.0, 0.0);
        let a = e.estimate(0.301, 0.1, 1e-3);
        assert_eq!(a, e.estimate(0.301, 0.1, 1e-3), "no hidden state change");
        let decay = (-1e-3 * std::f64::consts::TAU * 20.0f64).exp();
        assert!((a.0 - (1.0 - decay) * 1.0).abs() < 1e-12, "{a:?}");
    }

    /// A ramp p = v t is tracked exactly in steady state; a sine is tracked with gain ~1 and
    /// the documented delay at low frequency.
    #[test]
    fn ramp_exact_and_sine_delay_as_documented() {
        let h = 1e-3;
        let mut e = VelocityEstimator::new(20.0);
        let mut v = 0.0;
        for k in 0..2000 {
            let t = k as f64 * h;
            let (vx, _) = e.estimate(0.7 * t, 0.0, h);
            e.commit(0.7 * t, 0.0, vx, 0.0);
            v = vx;
        }
        assert!((v - 0.7).abs() < 1e-9, "ramp: {v}");

        let w = std::f64::consts::TAU * 1.0; // 1 Hz, far below the cut-off
        let mut e = VelocityEstimator::new(20.0);
        let (mut best_lag, mut best_err) = (0.0, f64::INFINITY);
        let mut est = Vec::new();
        for k in 0..6000 {
            let t = k as f64 * h;
            let p = (w * t).sin();
            let (vx, _) = e.estimate(p, 0.0, h);
            e.commit(p, 0.0, vx, 0.0);
            est.push((t, vx));
        }
        // lag that best aligns the estimate with the true derivative w cos(w (t - lag))
        for i in 0..200 {
            let lag = i as f64 * 1e-4;
            let err: f64 = est[3000..].iter().map(|(t, v)| (v - w * (w * (t - lag)).cos()).powi(2)).sum();
            if err < best_err {
                best_err = err;
                best_lag = lag;
            }
        }
        let expected = e.delay(h);
        assert!((best_lag - expected).abs() < 1.5e-4, "lag {best_lag} s, documented {expected} s");
    }

    #[test]
    fn quantisation_step_bounded_and_save_restore() {
        let h = 1e-3;
        let q = 1.5e-3;
        let mut e = VelocityEstimator::new(20.0);
        e.commit(0.0, 0.0, 0.0, 0.0);
        let (_, th) = e.estimate(0.0, q, h);
        assert!(th <= std::f64::consts::TAU * 20.0 * q * 1.0001, "{th}");
        e.commit(0.0, q, 0.0, th);
        let back = VelocityEstimator::from_array(20.0, e.to_array());
        assert_eq!(back, e);
        assert_eq!(
            VelocityEstimator::from_array(20.0, VelocityEstimator::new(20.0).to_array()),
            VelocityEstimator::new(20.0)
        );
    }
}
