//! Student's t distribution for the held-out decision and the fit's intervals: its tail
//! probability and its quantile for any real degrees of freedom (the intervals of a fit with few
//! windows need the exact quantile: an expansion around the normal one is 3 % too small at 2
//! degrees of freedom). The distribution is `statrs`'s; this module keeps the names and
//! conventions the callers use (NaN for arguments outside the domain).

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Student's t with `dof` degrees of freedom, centred at 0 with scale 1; `None` unless `dof > 0`.
fn standard_t(dof: f64) -> Option<StudentsT> {
    StudentsT::new(0.0, 1.0, dof).ok()
}

/// The regularised incomplete beta function `I_x(a, b)`, `a, b > 0`, `0 <= x <= 1`.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    statrs::function::beta::beta_reg(a, b, x)
}

/// `P(T > t)` for Student's t with `dof > 0` degrees of freedom; NaN for `dof <= 0`.
pub fn student_t_tail(t: f64, dof: f64) -> f64 {
    standard_t(dof).map_or(f64::NAN, |d| d.sf(t))
}

/// The `p` quantile of Student's t with `dof > 0` degrees of freedom (any real `dof`); NaN for
/// `p` outside (0, 1) or `dof <= 0`.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if !(p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    standard_t(dof).map_or(f64::NAN, |d| d.inverse_cdf(p))
}

/// The 97.5 % quantile of Student's t (the half-width factor of a two-sided 95 % interval).
pub fn student_t_975(dof: f64) -> f64 {
    student_t_quantile(0.975, dof)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn tails_match_the_published_tables() {
        // One-sided critical values of the tables: P(T > t) = alpha.
        for (t, dof, alpha) in [(1.812_461, 10.0, 0.05), (2.845_340, 20.0, 0.005), (6.313_752, 1.0, 0.05)] {
            let got = student_t_tail(t, dof);
            assert!((got - alpha).abs() < 1e-6 * alpha.max(0.01), "t {t}, dof {dof}: {got} vs {alpha}");
            assert!((student_t_tail(-t, dof) - (1.0 - alpha)).abs() < 1e-6);
        }
        assert_eq!(student_t_tail(0.0, 3.0), 0.5);
        assert!(student_t_tail(1.0, 0.0).is_nan());
        // I_x(a, b) at known points: I_x(1, 1) = x, I_x(2, 1) = x^2; the ends of the interval.
        assert!((incomplete_beta(1.0, 1.0, 0.3) - 0.3).abs() < 1e-14);
        assert!((incomplete_beta(2.0, 1.0, 0.3) - 0.09).abs() < 1e-14);
        assert_eq!((incomplete_beta(2.0, 3.0, 0.0), incomplete_beta(2.0, 3.0, 1.0)), (0.0, 1.0));
    }

    #[test]
    fn quantiles_match_the_published_tables() {
        // Two-sided 95 % critical values (tables of Student's t, 7 significant digits).
        for (dof, t) in [
            (1.0, 12.706_20),
            (2.0, 4.302_653),
            (3.0, 3.182_446),
            (5.0, 2.570_582),
            (10.0, 2.228_139),
            (30.0, 2.042_272),
            (100.0, 1.983_972),
        ] {
            let got = student_t_975(dof);
            assert!((got - t).abs() < 6e-6 * t, "dof {dof}: {got} vs {t}");
        }
        // Other levels (one-sided 90 %, 95 %, 99.5 %).
        for (p, dof, t) in [(0.95, 5.0, 2.015_048), (0.995, 10.0, 3.169_273), (0.9, 30.0, 1.310_415)] {
            let got = student_t_quantile(p, dof);
            assert!((got - t).abs() < 6e-6 * t, "p {p}, dof {dof}: {got} vs {t}");
        }
        assert!((student_t_quantile(0.025, 10.0) + 2.228_139).abs() < 1e-5);
    }

    #[test]
    fn the_numerical_inverse_matches_the_closed_form_for_four_degrees_of_freedom() {
        // For 4 degrees of freedom: t = 2 sqrt(q - 1), q = cos(acos(sqrt(a)) / 3) / sqrt(a),
        // a = 4 p (1 - p). Not used by the quantile function, so it checks the tail and its
        // inversion.
        for p in [0.6, 0.75, 0.9, 0.975, 0.995, 0.9999] {
            let a: f64 = 4.0 * p * (1.0 - p);
            let q = (a.sqrt().acos() / 3.0).cos() / a.sqrt();
            let exact = 2.0 * (q - 1.0).sqrt();
            let got = student_t_quantile(p, 4.0);
            assert!((got - exact).abs() < 1e-11 * exact, "p {p}: {got} vs {exact}");
        }
    }

    #[test]
    fn the_tail_inverts_the_closed_forms_for_one_and_two_degrees_of_freedom() {
        for p in [0.55, 0.8, 0.975, 0.999] {
            for dof in [1.0, 2.0] {
                let t = student_t_quantile(p, dof);
                let tail = student_t_tail(t, dof);
                assert!((tail - (1.0 - p)).abs() < 1e-13, "dof {dof}, p {p}: tail {tail}");
            }
        }
    }

    /// `P(0 < T < t)` by quadrature, independent of the incomplete beta and of ln Gamma: with
    /// `t = sqrt(dof) tan(phi)` the density becomes `cos(phi)^(dof - 1)`, and with
    /// `phi = pi/2 (1 - w^2)` it is smooth at pi/2 too (for dof >= 1): Simpson's rule over `w`,
    /// normalised by the integral up to pi/2.
    fn central_probability_by_quadrature(t: f64, dof: f64) -> f64 {
        let g = |w: f64| (0.5 * PI * (1.0 - w * w)).cos().max(0.0).powf(dof - 1.0) * PI * w;
        let simpson = |a: f64, b: f64| {
            let n = 20_000;
            let h = (b - a) / n as f64;
            let inner: f64 = (1..n).map(|i| g(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 }).sum();
            (g(a) + inner + g(b)) * h / 3.0
        };
        let w_t = (1.0 - 2.0 * (t / dof.sqrt()).atan() / PI).sqrt();
        0.5 * simpson(w_t, 1.0) / simpson(0.0, 1.0)
    }

    #[test]
    fn quantiles_for_non_integer_degrees_of_freedom_match_quadrature() {
        for dof in [1.5, 2.5, 3.3, 4.7, 7.5, 12.25, 48.6] {
            for p in [0.9, 0.975] {
                let t = student_t_quantile(p, dof);
                let central = central_probability_by_quadrature(t, dof);
                assert!((central - (p - 0.5)).abs() < 1e-9, "dof {dof}, p {p}: t {t}, P(0<T<t) {central}");
            }
            // Between its integer neighbours.
            let (below, above) = (student_t_975(dof.floor()), student_t_975(dof.ceil()));
            let t = student_t_975(dof);
            assert!(t < below && t > above, "dof {dof}: {t} not in ({above}, {below})");
        }
        // Below one degree of freedom (heavier tails than Cauchy's).
        assert!(student_t_975(0.5) > student_t_975(1.0));
        assert!((student_t_tail(student_t_975(0.5), 0.5) - 0.025).abs() < 1e-13);
    }

    #[test]
    fn invalid_arguments_give_nan() {
        assert!(student_t_quantile(1.0, 5.0).is_nan());
        assert!(student_t_quantile(0.975, 0.0).is_nan());
        assert!(student_t_quantile(f64::NAN, 5.0).is_nan());
    }
}
