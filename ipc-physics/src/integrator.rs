//! Dormand-Prince 5(4) step for the 4-state plant, with an embedded error estimate.
//!
//! Error control is what lets a master pick any communication step: the plant takes as many
//! internal steps as the tolerance needs, and always ends exactly on the communication point.
//! The derivative may depend on time (the lagged drive force is a known function of time), so
//! each stage is evaluated at its own time `c_i h` into the step.

pub type Vec4 = [f64; 4];

#[inline]
fn axpy(y: &Vec4, terms: &[(f64, &Vec4)], h: f64) -> Vec4 {
    let mut out = *y;
    for (c, k) in terms {
        for i in 0..4 {
            out[i] += h * c * k[i];
        }
    }
    out
}

/// Result of one trial step.
pub struct Trial {
    /// Fifth-order solution at `t + h`.
    pub y: Vec4,
    /// Derivative at the new point (first stage of the next step: FSAL).
    pub dy: Vec4,
    /// Error estimate, normalised: accept the step when `error <= 1`.
    pub error: f64,
    /// Dormand-Prince: the stages `k3, k4, k5, k6` of the step, for its continuous solution
    /// ([`Method::interpolate`]); unused by Bogacki-Shampine.
    pub stages: [Vec4; 4],
}

/// One Dormand-Prince step of size `h` from `y0` with derivative `k1 = f(0, y0)`; `f(s, y)` is
/// the derivative at `s` seconds into the step.
#[inline]
pub fn dopri5_step<F: Fn(f64, &Vec4) -> Vec4>(f: &F, y0: &Vec4, k1: &Vec4, h: f64, tol: f64) -> Trial {
    let k2 = f(h / 5.0, &axpy(y0, &[(1.0 / 5.0, k1)], h));
    let k3 = f(0.3 * h, &axpy(y0, &[(3.0 / 40.0, k1), (9.0 / 40.0, &k2)], h));
    let k4 = f(0.8 * h, &axpy(y0, &[(44.0 / 45.0, k1), (-56.0 / 15.0, &k2), (32.0 / 9.0, &k3)], h));
    let k5 = f(
        8.0 / 9.0 * h,
        &axpy(
            y0,
            &[(19372.0 / 6561.0, k1), (-25360.0 / 2187.0, &k2), (64448.0 / 6561.0, &k3), (-212.0 / 729.0, &k4)],
            h,
        ),
    );
    let k6 = f(
        h,
        &axpy(
            y0,
            &[
                (9017.0 / 3168.0, k1),
                (-355.0 / 33.0, &k2),
                (46732.0 / 5247.0, &k3),
                (49.0 / 176.0, &k4),
                (-5103.0 / 18656.0, &k5),
            ],
            h,
        ),
    );
    let y = axpy(
        y0,
        &[(35.0 / 384.0, k1), (500.0 / 1113.0, &k3), (125.0 / 192.0, &k4), (-2187.0 / 6784.0, &k5), (11.0 / 84.0, &k6)],
        h,
    );
    let k7 = f(h, &y);
    // Difference between the 5th- and the embedded 4th-order solutions.
    let (e1, e3, e4, e5, e6, e7) =
        (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0);
    let mut error: f64 = 0.0;
    for i in 0..4 {
        let e = h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] + e7 * k7[i]);
        let scale = tol * (1.0 + y0[i].abs().max(y[i].abs()));
        let ratio = e.abs() / scale;
        // `f64::max` drops a NaN operand: a NaN or infinite solution, derivative or error must
        // reject the step instead of passing as error 0.
        if !(ratio.is_finite() && y[i].is_finite() && k7[i].is_finite()) {
            error = f64::INFINITY;
            break;
        }
        error = error.max(ratio);
    }
    Trial { y, dy: k7, error, stages: [k3, k4, k5, k6] }
}

/// Step-size factor from a normalised error (safety 0.9, growth limited to [0.2, 5]) for
/// Dormand-Prince, whose error estimate is of order 5 in `h`. A non-finite error (a rejected,
/// non-finite trial) gives the strongest reduction, 0.2.
#[inline]
pub fn step_factor(error: f64) -> f64 {
    // Outside (1e-4, 2500) the clamp decides whatever pow returns (0.9 * 1e-4^-0.2 = 5.68,
    // 0.9 * 2500^-0.2 = 0.188), so pow is not called there: a record sampled faster than its
    // steps need (1 kHz samples end every step) has errors far below 1e-4, and pow was 8 % of
    // an identification's time. The factor is the same bit for bit.
    if error < 1e-4 {
        5.0
    } else if !error.is_finite() || error > 2500.0 {
        0.2
    } else {
        (0.9 * error.powf(-0.2)).clamp(0.2, 5.0)
    }
}

/// The embedded Runge-Kutta pair a [`crate::Plant`] steps with. Both control the same
/// tolerance; they differ in cost. Dormand-Prince 5(4) takes 6 new derivatives per step and long
/// steps; Bogacki-Shampine 3(2) takes 3 and shorter steps. Where something else bounds the step
/// (a force held over each 1 ms sample of a 1 kHz record ends every step at the next sample,
/// far below what the tolerance would allow), the cheaper pair reaches the same tolerance at half
/// the cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// The plant's default (the FMUs step with it).
    #[default]
    DormandPrince54,
    BogackiShampine32,
}

impl Method {
    /// One trial step of this pair (see [`dopri5_step`]).
    #[inline]
    pub fn step<F: Fn(f64, &Vec4) -> Vec4>(self, f: &F, y0: &Vec4, k1: &Vec4, h: f64, tol: f64) -> Trial {
        match self {
            Method::DormandPrince54 => dopri5_step(f, y0, k1, h, tol),
            Method::BogackiShampine32 => bs23_step(f, y0, k1, h, tol),
        }
    }

    /// The solution `theta h` into an accepted step of size `h` from `y0` (derivative `k1`),
    /// `0 <= theta <= 1`, from the step's own stages and no new derivative (dense output): the
    /// state between the ends of a step without ending a step there. Dormand-Prince: its
    /// continuous extension of order 4 (Dormand and Prince 1986; the coefficients of Hairer,
    /// Norsett and Wanner, Solving ODEs I, II.6). Bogacki-Shampine: the cubic Hermite
    /// interpolant of both ends' values and derivatives, of order 3 like the pair itself.
    pub fn interpolate(self, y0: &Vec4, k1: &Vec4, trial: &Trial, h: f64, theta: f64) -> Vec4 {
        let one_minus = 1.0 - theta;
        let mut out = [0.0; 4];
        match self {
            Method::DormandPrince54 => {
                let [k3, k4, k5, k6] = &trial.stages;
                let k7 = &trial.dy;
                let (d1, d3, d4) =
                    (-12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0, -10690763975.0 / 1880347072.0);
                let (d5, d6, d7) =
                    (701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0);
                for i in 0..4 {
                    let difference = trial.y[i] - y0[i];
                    let b = h * k1[i] - difference;
                    let c = difference - h * k7[i] - b;
                    let d = h * (d1 * k1[i] + d3 * k3[i] + d4 * k4[i] + d5 * k5[i] + d6 * k6[i] + d7 * k7[i]);
                    out[i] = y0[i] + theta * (difference + one_minus * (b + theta * (c + one_minus * d)));
                }
            }
            Method::BogackiShampine32 => {
                // Hermite basis on [0, 1].
                let (t2, t3) = (theta * theta, theta * theta * theta);
                let (h00, h10, h01, h11) = (2.0 * t3 - 3.0 * t2 + 1.0, t3 - 2.0 * t2 + theta, 3.0 * t2 - 2.0 * t3, t3 - t2);
                for i in 0..4 {
                    out[i] = h00 * y0[i] + h * h10 * k1[i] + h01 * trial.y[i] + h * h11 * trial.dy[i];
                }
            }
        }
        out
    }

    /// New derivatives one trial step costs (the first stage is the last one of the step
    /// before: FSAL).
    pub fn derivatives_per_step(self) -> u64 {
        match self {
            Method::DormandPrince54 => 6,
            Method::BogackiShampine32 => 3,
        }
    }

    /// Step-size factor from a normalised error: `0.9 error^(-1/q)`, `q` the order in `h` of the
    /// pair's error estimate (5 for Dormand-Prince, 3 for Bogacki-Shampine), limited to [0.2, 5].
    #[inline]
    pub fn step_factor(self, error: f64) -> f64 {
        match self {
            Method::DormandPrince54 => step_factor(error),
            Method::BogackiShampine32 => {
                // As for Dormand-Prince: outside (5e-3, 100) the clamp decides (0.9 / cbrt(5e-3)
                // = 5.26, 0.9 / cbrt(100) = 0.194).
                if error < 5e-3 {
                    5.0
                } else if !error.is_finite() || error > 100.0 {
                    0.2
                } else {
                    (0.9 * error.cbrt().recip()).clamp(0.2, 5.0)
                }
            }
        }
    }
}

/// One Bogacki-Shampine 3(2) step of size `h` from `y0` with `k1 = f(0, y0)`: the third-order
/// solution, the derivative there (FSAL) and the normalised difference from the embedded
/// second-order solution (Bogacki and Shampine 1989, the pair of MATLAB's ode23).
#[inline]
pub fn bs23_step<F: Fn(f64, &Vec4) -> Vec4>(f: &F, y0: &Vec4, k1: &Vec4, h: f64, tol: f64) -> Trial {
    let k2 = f(0.5 * h, &axpy(y0, &[(0.5, k1)], h));
    let k3 = f(0.75 * h, &axpy(y0, &[(0.75, &k2)], h));
    let y = axpy(y0, &[(2.0 / 9.0, k1), (1.0 / 3.0, &k2), (4.0 / 9.0, &k3)], h);
    let k4 = f(h, &y);
    // y minus the second-order z = y0 + h (7/24 k1 + 1/4 k2 + 1/3 k3 + 1/8 k4).
    let (e1, e2, e3, e4) = (-5.0 / 72.0, 1.0 / 12.0, 1.0 / 9.0, -1.0 / 8.0);
    let mut error: f64 = 0.0;
    for i in 0..4 {
        let e = h * (e1 * k1[i] + e2 * k2[i] + e3 * k3[i] + e4 * k4[i]);
        let scale = tol * (1.0 + y0[i].abs().max(y[i].abs()));
        let ratio = e.abs() / scale;
        if !(ratio.is_finite() && y[i].is_finite() && k4[i].is_finite()) {
            error = f64::INFINITY;
            break;
        }
        error = error.max(ratio);
    }
    Trial { y, dy: k4, error, stages: [[0.0; 4]; 4] }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator pair: the exact solution is known, the order must be 5.
    #[test]
    fn local_error_is_fifth_order() {
        let f = |_: f64, y: &Vec4| [y[1], -y[0], y[3], -4.0 * y[2]];
        let y0 = [1.0, 0.0, 0.0, 2.0];
        let exact = |t: f64| [t.cos(), -t.sin(), (2.0 * t).sin(), 2.0 * (2.0 * t).cos()];
        let err = |h: f64| {
            let t = dopri5_step(&f, &y0, &f(0.0, &y0), h, 1.0);
            let e = exact(h);
            (0..4).map(|i| (t.y[i] - e[i]).abs()).fold(0.0, f64::max)
        };
        // Local error ~ h^6: halving h divides it by ~64.
        let ratio = err(0.1) / err(0.05);
        assert!(ratio > 50.0 && ratio < 80.0, "ratio {ratio}");
    }

    /// A right-hand side that depends on time only (`y' = e^{-s/tau}`, the lag's shape, and
    /// `y' = cos(3 s)`): every stage must see its own time for the order to stay 5.
    #[test]
    fn time_dependent_derivative_keeps_fifth_order() {
        let f = |s: f64, _: &Vec4| [(-s / 0.05).exp(), (3.0 * s).cos(), 0.0, 0.0];
        let y0 = [0.0; 4];
        let exact = |h: f64| [0.05 * (1.0 - (-h / 0.05).exp()), (3.0 * h).sin() / 3.0];
        let err = |h: f64| {
            let t = dopri5_step(&f, &y0, &f(0.0, &y0), h, 1.0);
            let e = exact(h);
            (t.y[0] - e[0]).abs().max((t.y[1] - e[1]).abs())
        };
        let ratio = err(0.02) / err(0.01);
        assert!(ratio > 50.0 && ratio < 80.0, "ratio {ratio}");
    }

    /// A derivative that turns NaN or infinite must reject the step (error = inf, strongest
    /// step reduction), never pass as a zero error.
    #[test]
    fn non_finite_trials_are_rejected() {
        let y0 = [1.0, 0.0, 0.0, 0.0];
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let f = move |_: f64, y: &Vec4| if y[0] != 1.0 { [bad, 0.0, 0.0, 0.0] } else { [1.0, 0.0, 0.0, 0.0] };
            let t = dopri5_step(&f, &y0, &f(0.0, &y0), 1e-3, 1e-10);
            assert_eq!(t.error, f64::INFINITY, "derivative {bad}");
            assert_eq!(step_factor(t.error), 0.2);
        }
        assert_eq!(step_factor(f64::NAN), 0.2);
        // A finite but overflowing solution (|y| = inf from finite derivatives) as well.
        let f = |_: f64, _: &Vec4| [f64::MAX, 0.0, 0.0, 0.0];
        let t = dopri5_step(&f, &y0, &f(0.0, &y0), 1e10, 1e-10);
        assert_eq!(t.error, f64::INFINITY);
    }

    /// The factors' shortcuts past the clamp give what the formulas give, bit for bit, over
    /// errors from 1e-12 to 1e6 (and at the shortcuts' edges).
    #[test]
    fn the_step_factor_shortcuts_change_no_bit() {
        let mut errors: Vec<f64> = (0..=1800).map(|k| 10f64.powf(-12.0 + k as f64 / 100.0)).collect();
        errors.extend([1e-4, 2500.0, 5e-3, 100.0, 0.0]);
        for e in errors {
            let dp = if e == 0.0 { 5.0 } else { (0.9 * e.powf(-0.2)).clamp(0.2, 5.0) };
            let bs = if e == 0.0 { 5.0 } else { (0.9 * e.cbrt().recip()).clamp(0.2, 5.0) };
            assert_eq!(step_factor(e).to_bits(), dp.to_bits(), "Dormand-Prince at {e:e}");
            assert_eq!(Method::BogackiShampine32.step_factor(e).to_bits(), bs.to_bits(), "Bogacki-Shampine at {e:e}");
        }
    }

    /// The continuous solutions reproduce both ends of the step and have the orders they are
    /// said to have: halving the step divides Dormand-Prince's error at theta = 0.3 and 0.5 and
    /// 0.8 by about 2^5 (local order 5, global 4) and the Hermite cubic's by about 2^4.
    #[test]
    fn dense_output_meets_the_ends_and_has_its_order() {
        let f = |s: f64, y: &Vec4| [y[1], -y[0], (3.0 * s).cos(), -4.0 * y[2]];
        let y0 = [1.0, 0.0, 0.0, 0.0];
        let k1 = f(0.0, &y0);
        for method in [Method::DormandPrince54, Method::BogackiShampine32] {
            let trial = method.step(&f, &y0, &k1, 0.1, 1.0);
            let start = method.interpolate(&y0, &k1, &trial, 0.1, 0.0);
            let end = method.interpolate(&y0, &k1, &trial, 0.1, 1.0);
            for i in 0..4 {
                assert!((start[i] - y0[i]).abs() < 1e-15, "{method:?} start");
                assert!((end[i] - trial.y[i]).abs() < 1e-15, "{method:?} end");
            }
        }
        // Components 0, 1: the oscillator (cos, -sin); 2: sin(3 s)/3.
        let exact = |s: f64| [s.cos(), -s.sin(), (3.0 * s).sin() / 3.0];
        for (method, expected) in [(Method::DormandPrince54, 32.0), (Method::BogackiShampine32, 16.0)] {
            for theta in [0.3, 0.5, 0.8] {
                let err = |h: f64| {
                    let trial = method.step(&f, &y0, &k1, h, 1.0);
                    let y = method.interpolate(&y0, &k1, &trial, h, theta);
                    let e = exact(theta * h);
                    (0..3).map(|i| (y[i] - e[i]).abs()).fold(0.0, f64::max)
                };
                let ratio = err(0.04) / err(0.02);
                assert!(
                    ratio > 0.75 * expected && ratio < 1.3 * expected,
                    "{method:?} at theta {theta}: error ratio {ratio} (expected about {expected})"
                );
            }
        }
    }

    /// Bogacki-Shampine: local error ~ h^4 (third order), its estimate ~ h^3 (the embedded
    /// second-order solution), and each stage at its own time.
    #[test]
    fn bogacki_shampine_has_third_order_and_a_second_order_estimate() {
        let f = |s: f64, y: &Vec4| [y[1], -y[0], (3.0 * s).cos(), -4.0 * y[2]];
        let y0 = [1.0, 0.0, 0.0, 0.0];
        // Components 0, 1: the oscillator; 2: the time-only integral sin(3h)/3.
        let err = |h: f64| {
            let t = bs23_step(&f, &y0, &f(0.0, &y0), h, 1.0);
            let e = [h.cos(), -h.sin(), (3.0 * h).sin() / 3.0];
            (0..3).map(|i| (t.y[i] - e[i]).abs()).fold(0.0, f64::max)
        };
        let ratio = err(0.02) / err(0.01);
        assert!(ratio > 13.0 && ratio < 19.0, "local error ratio {ratio} (16 for third order)");
        let estimate = |h: f64| bs23_step(&f, &y0, &f(0.0, &y0), h, 1.0).error;
        let ratio = estimate(0.02) / estimate(0.01);
        assert!(ratio > 6.5 && ratio < 9.5, "estimate ratio {ratio} (8 for an h^3 estimate)");
        // The estimate bounds the true error at these steps (it is the lower-order solution's).
        assert!(estimate(0.01) > err(0.01));
    }

    #[test]
    fn bogacki_shampine_rejects_non_finite_trials() {
        let y0 = [1.0, 0.0, 0.0, 0.0];
        let f = |_: f64, y: &Vec4| if y[0] != 1.0 { [f64::NAN, 0.0, 0.0, 0.0] } else { [1.0, 0.0, 0.0, 0.0] };
        let t = bs23_step(&f, &y0, &f(0.0, &y0), 1e-3, 1e-10);
        assert_eq!(t.error, f64::INFINITY);
        assert_eq!(Method::BogackiShampine32.step_factor(t.error), 0.2);
        // The step factor follows the estimate's order: an error 8 times the limit asks for half
        // the step (times the safety factor).
        assert!((Method::BogackiShampine32.step_factor(8.0) - 0.45).abs() < 1e-12);
    }
}
