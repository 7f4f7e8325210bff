//! Sensor model for the measured outputs: the paper's sinusoidal position noise (section 5.1),
//! optional Gaussian noise and encoder quantisation.
//!
//! The Gaussian noise is a pure function of `(seed, channel, time)`, not of a generator that
//! advances with each call: the same communication point gives the same measurement however
//! often a master reads it, and saving and restoring the FMU state cannot shift the sequence.

/// Measurement model of the cart position and pendulum angle sensors.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorModel {
    /// Amplitude `a` of `a (sin 30t + sin 50t + sin 70t)` added to the cart position [m].
    pub x_noise_amplitude: f64,
    /// Standard deviation of white Gaussian noise on the cart position [m].
    pub x_noise_std: f64,
    /// Standard deviation of white Gaussian noise on the pendulum angle [rad].
    pub theta_noise_std: f64,
    /// Seed of the Gaussian noise.
    pub seed: u64,
    /// Cart encoder resolution [m] (0 = ideal sensor).
    pub x_resolution: f64,
    /// Pendulum encoder resolution [rad] (0 = ideal sensor).
    pub theta_resolution: f64,
    /// Constant offset of the pendulum angle sensor (a misaligned encoder zero) [rad].
    pub theta_offset: f64,
}

impl SensorModel {
    /// Measured `(x, theta)` at time `t` [s] for the true `x` [m] and `theta` [rad].
    pub fn measure(&self, t: f64, x: f64, theta: f64) -> (f64, f64) {
        let mut xm = x;
        if self.x_noise_amplitude != 0.0 {
            xm += self.x_noise_amplitude * ((30.0 * t).sin() + (50.0 * t).sin() + (70.0 * t).sin());
        }
        if self.x_noise_std != 0.0 {
            xm += self.x_noise_std * gaussian(self.seed, 0, t);
        }
        let mut thm = theta + self.theta_offset;
        if self.theta_noise_std != 0.0 {
            thm += self.theta_noise_std * gaussian(self.seed, 1, t);
        }
        (quantise(xm, self.x_resolution), quantise(thm, self.theta_resolution))
    }
}

/// Round to the nearest multiple of `resolution`; `0` leaves the value as it is.
#[inline]
pub fn quantise(value: f64, resolution: f64) -> f64 {
    if resolution > 0.0 {
        (value / resolution).round() * resolution
    } else {
        value
    }
}

/// SplitMix64 finaliser: a well-mixed 64-bit hash.
#[inline]
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Standard normal sample determined by `(seed, channel, t)` (Box-Muller on two hashes).
pub fn gaussian(seed: u64, channel: u64, t: f64) -> f64 {
    let h1 = mix(seed ^ mix(channel.wrapping_mul(0x1000_0000_01B3) ^ mix(t.to_bits())));
    let h2 = mix(h1);
    // Uniforms in (0, 1]: 53 random bits.
    let u1 = ((h1 >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
    let u2 = (h2 >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantisation_rounds_to_resolution() {
        assert_eq!(quantise(0.00149, 0.001), 0.001);
        assert_eq!(quantise(-0.0016, 0.001), -0.002);
        assert_eq!(quantise(0.123456, 0.0), 0.123456);
    }

    #[test]
    fn gaussian_noise_has_unit_variance_and_is_repeatable() {
        let n = 200_000;
        let samples: Vec<f64> = (0..n).map(|i| gaussian(7, 0, i as f64 * 1e-3)).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let var = samples.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
        assert_eq!(gaussian(7, 0, 0.5), gaussian(7, 0, 0.5));
        assert_ne!(gaussian(7, 0, 0.5), gaussian(8, 0, 0.5));
        assert_ne!(gaussian(7, 0, 0.5), gaussian(7, 1, 0.5));
    }
}
